//! The meshes and motors of a mechanism as force elements on its rapier [`World`]: which
//! generalized coordinates give each mesh's deflection, the mesh loads and energy, the
//! static mesh forces for given motor torques, the preloaded deflection, and the drive's
//! stiffness and natural frequencies.

use crate::sim::drive::{Flank, MeshElement, MeshLoad};
use crate::sim::world::{World, full_mass_matrix, gear_coordinate};
use crate::train::mechanism::Mechanism;
use nalgebra::{DVector, Vector3};

/// One mesh as it runs: which coordinates give its gears' rotations relative to the carrier.
#[derive(Clone, Debug)]
struct MeshRuntime {
    gears: (usize, usize),
    carrier: usize,
    /// alpha_g/c = own coordinate (if free) + coeff . theta, for gears a and b.
    coeff: (Vec<f64>, Vec<f64>),
    /// Generalized index of each gear's own coordinate, if free.
    own: (Option<usize>, Option<usize>),
    /// alpha at the reference state (the mesh centred in its backlash band).
    alpha0: (f64, f64),
    element: MeshElement,
    /// `g = d delta / d p` (m per rad, generalized coordinates): the mesh's generalized
    /// force is `-f g`.
    jacobian: DVector<f64>,
    /// `g . p0`: the displacement is `g . p - offset`, m.
    offset: f64,
}

/// The meshes and motors of a mechanism as force elements acting on a [`World`].
#[derive(Clone, Debug)]
pub struct DriveTrain {
    meshes: Vec<MeshRuntime>,
    n: usize,
}

/// A mode of a linearized, damped drive ([`DriveTrain::slowest_mode`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlowestMode {
    /// Decay rate `-Re s`, 1/s.
    pub decay: f64,
    /// Damped frequency `|Im s| / 2 pi`, Hz (zero for a mode that does not oscillate).
    pub frequency: f64,
}

impl DriveTrain {
    /// Force elements for the mechanism, the reference state being the generalized
    /// positions `p0` (every mesh centred in its backlash band there).
    pub fn new(
        mech: &Mechanism,
        p0: &DVector<f64>,
    ) -> Result<DriveTrain, crate::train::LayoutError> {
        let n = mech.arm.dof();
        let theta0: Vec<f64> = p0.iter().take(n).copied().collect();
        let posed = mech.arm.pose(&theta0);
        let own = |g: usize| gear_coordinate(mech, g);
        let mut meshes = Vec::new();
        for m in &mech.train.meshes {
            let (ga, gb) = (m.a.0, m.b.0);
            let ca = crate::train::bearing_relative_to_carrier(
                &mech.arm,
                &posed,
                &mech.train,
                ga,
                m.carrier,
            )?;
            let cb = crate::train::bearing_relative_to_carrier(
                &mech.arm,
                &posed,
                &mech.train,
                gb,
                m.carrier,
            )?;
            let rb = mech.train.gears[gb].wheels[m.b.1].pitch_radius();
            // Damping from the damping ratio of the two gears' axial inertias on the line of action.
            let damping = 2.0 * m.damping_ratio * (m.stiffness * mech.train.mesh_inertia(m)).sqrt();
            let element = MeshElement {
                ratio: m.ratio,
                radius_b: rb,
                backlash: m.backlash,
                stiffness: m.stiffness,
                damping,
            };
            let mut rt = MeshRuntime {
                gears: (ga, gb),
                carrier: m.carrier,
                coeff: (ca, cb),
                own: (own(ga), own(gb)),
                alpha0: (0.0, 0.0),
                element,
                jacobian: DVector::zeros(p0.len()),
                offset: 0.0,
            };
            rt.jacobian = rt.displacement_jacobian(n, p0.len());
            rt.offset = rt.jacobian.dot(p0);
            rt.alpha0 = (
                relative(&rt.coeff.0, rt.own.0, p0, n),
                relative(&rt.coeff.1, rt.own.1, p0, n),
            );
            meshes.push(rt);
        }
        Ok(DriveTrain { meshes, n })
    }

    /// Loads of every mesh for generalized positions and velocities.
    pub fn loads(&self, p: &DVector<f64>, v: &DVector<f64>) -> Vec<MeshLoad> {
        self.meshes
            .iter()
            .map(|m| {
                let a = relative(&m.coeff.0, m.own.0, p, self.n) - m.alpha0.0;
                let b = relative(&m.coeff.1, m.own.1, p, self.n) - m.alpha0.1;
                let (ra, rb) = (
                    relative(&m.coeff.0, m.own.0, v, self.n),
                    relative(&m.coeff.1, m.own.1, v, self.n),
                );
                m.element.load(a, b, ra, rb)
            })
            .collect()
    }

    /// Elastic energy stored in the meshes, J.
    pub fn energy(&self, p: &DVector<f64>) -> f64 {
        self.meshes
            .iter()
            .map(|m| {
                m.element.energy(
                    relative(&m.coeff.0, m.own.0, p, self.n) - m.alpha0.0,
                    relative(&m.coeff.1, m.own.1, p, self.n) - m.alpha0.1,
                )
            })
            .sum()
    }

    /// Apply mesh loads to the world: each gear about its axis, the opposite sum on the
    /// carrier (no net torque).
    pub fn apply(&self, world: &mut World, loads: &[MeshLoad]) {
        for (m, l) in self.meshes.iter().zip(loads) {
            let ua = world.body_axis(world.gears[m.gears.0], &Vector3::z());
            let ub = world.body_axis(world.gears[m.gears.1], &Vector3::z());
            let (ta, tb) = (ua * l.torque_a, ub * l.torque_b);
            world.add_torque(world.gears[m.gears.0], &ta);
            world.add_torque(world.gears[m.gears.1], &tb);
            world.add_torque(world.links[m.carrier], &(-(ta + tb)));
        }
    }
}

/// A gear's rotation (or rate) relative to a carrier from generalized positions (or velocities).
fn relative(coeff: &[f64], own: Option<usize>, p: &DVector<f64>, n: usize) -> f64 {
    let joints: f64 = coeff.iter().zip(p.iter().take(n)).map(|(c, x)| c * x).sum();
    joints + own.map_or(0.0, |i| p[i])
}

impl DriveTrain {
    /// Highest mesh frequency (rad/s): `sqrt(k / m_eff)` over the meshes, with m_eff the two
    /// gears' axial inertias reduced to the line of action.
    pub fn highest_mesh_frequency(&self, mech: &Mechanism) -> f64 {
        mech.train
            .meshes
            .iter()
            .map(|m| (m.stiffness / mech.train.mesh_inertia(m)).sqrt())
            .fold(0.0, f64::max)
    }
}

/// Static mesh forces (N, along each line of action) when the motors apply `xi` (N m) and
/// the arm is held: each gear body's mesh torques balance the motor torque on it.
pub fn static_mesh_forces(mech: &Mechanism, xi: &[f64]) -> Vec<f64> {
    mesh_forces(mech, xi, &vec![0.0; mech.train.gears.len()])
}

/// Mesh forces (N, along each line of action) when the motors apply `xi` (N m) and every
/// gear g needs `inertia_torque[g]` (N m about its axis, `J_g alpha_g`) for its own
/// acceleration: walking each line from its rotor, a gear's mesh torques balance the torque
/// it receives less what its own inertia takes.
pub fn mesh_forces(mech: &Mechanism, xi: &[f64], inertia_torque: &[f64]) -> Vec<f64> {
    let t = &mech.train;
    let mut force = vec![0.0; t.meshes.len()];
    for (k, motor) in t.motors.iter().enumerate() {
        // Torque on the current driving body from everything before it, less its inertia.
        let mut torque_in = xi[k] - inertia_torque[motor.rotor];
        let mut body = motor.rotor;
        for (i, m) in t
            .meshes
            .iter()
            .enumerate()
            .filter(|(_, m)| m.line == motor.line)
        {
            assert_eq!(m.a.0, body, "meshes of a line are in drive order");
            let rb = t.gears[m.b.0].wheels[m.b.1].pitch_radius();
            // Balance on gear a: torque_in + f rb ratio = 0.
            force[i] = -torque_in / (rb * m.ratio);
            // Torque the mesh puts on gear b: -f rb.
            torque_in = -force[i] * rb - inertia_torque[m.b.0];
            body = m.b.0;
        }
    }
    force
}

/// Each gear's angular rate about its own axis (absolute, rigid meshes) per joint rate at
/// joint angles q: rows gears, columns joints (rad/s per rad/s). Its own spin relative to
/// its bearing link (`relative`, from [`crate::train::gear_rates`] at q) plus the
/// bearing link's rotation about the gear's axis.
pub fn gear_spin_rates(
    mech: &Mechanism,
    q: &[f64],
    relative: nalgebra::DMatrix<f64>,
) -> nalgebra::DMatrix<f64> {
    let posed = mech.arm.pose(q);
    let mut c = relative;
    for (g, gear) in mech.train.gears.iter().enumerate() {
        let u = (posed.link_poses[gear.bearing] * gear.origin.isometry()).rotation * Vector3::z();
        for j in 0..gear.bearing {
            c[(g, j)] += posed.axes[j].dot(&u);
        }
    }
    c
}

/// Gear angles (relative to their laid-out angles, generalized-position order) that put
/// every mesh at its static deflection for `forces`: `delta = f/c + sign(f) b/2`, solved
/// from each line's fixed last gear back to its rotor.
pub fn preload_displacement(mech: &Mechanism, forces: &[f64]) -> DVector<f64> {
    let n = mech.arm.dof();
    let t = &mech.train;
    let free = t.free_gears();
    let mut angle = vec![0.0; t.gears.len()];
    for (i, m) in t.meshes.iter().enumerate().rev() {
        let rb = t.gears[m.b.0].wheels[m.b.1].pitch_radius();
        let delta = forces[i] / m.stiffness + forces[i].signum() * m.backlash / 2.0;
        // delta = rb (q_b - ratio q_a)
        angle[m.a.0] = (angle[m.b.0] - delta / rb) / m.ratio;
    }
    let mut dp = DVector::zeros(n + free.len());
    for (c, &g) in free.iter().enumerate() {
        dp[n + c] = angle[g];
    }
    dp
}

impl MeshRuntime {
    /// `d delta / d p` over `size` generalized coordinates (n joints first), m per rad.
    fn displacement_jacobian(&self, n: usize, size: usize) -> DVector<f64> {
        let e = &self.element;
        let mut g = DVector::zeros(size);
        for j in 0..n {
            g[j] = e.radius_b * (self.coeff.1[j] - e.ratio * self.coeff.0[j]);
        }
        if let Some(i) = self.own.1 {
            g[i] += e.radius_b;
        }
        if let Some(i) = self.own.0 {
            g[i] -= e.radius_b * e.ratio;
        }
        g
    }
}

impl DriveTrain {
    /// Stiffness matrix of the meshes in contact (N m/rad, generalized coordinates):
    /// `sum_m k_m g_m g_m^T`, `g_m = d delta_m / d p`.
    pub fn stiffness_matrix(&self, size: usize) -> nalgebra::DMatrix<f64> {
        let mut k = nalgebra::DMatrix::zeros(size, size);
        for m in &self.meshes {
            k += &m.jacobian * m.jacobian.transpose() * m.element.stiffness;
        }
        k
    }

    /// Damping matrix of the meshes in contact (N m s/rad, generalized coordinates):
    /// `sum_m d_m g_m g_m^T`.
    pub fn damping_matrix(&self, size: usize) -> nalgebra::DMatrix<f64> {
        let mut c = nalgebra::DMatrix::zeros(size, size);
        for m in &self.meshes {
            c += &m.jacobian * m.jacobian.transpose() * m.element.damping;
        }
        c
    }

    /// Slowest decay rate (1/s) of the drive linearized at joint angles q: that of
    /// [`Self::slowest_mode`].
    pub fn slowest_decay(
        &self,
        mech: &Mechanism,
        q: &[f64],
        stiffness: &[f64],
        damping: &[f64],
    ) -> f64 {
        self.slowest_mode(mech, q, stiffness, damping).decay
    }

    /// The slowest-decaying mode of the drive linearized at joint angles q, every mesh in
    /// contact, with springs `stiffness` (N m/rad) on the first coordinates (the joints)
    /// and dampers `damping` (N m s/rad) on every generalized coordinate added: the root s
    /// of `det(M s^2 + C s + K) = 0` with the least `-Re s`. Its decay is zero where a
    /// motion is left free or undamped.
    pub fn slowest_mode(
        &self,
        mech: &Mechanism,
        q: &[f64],
        stiffness: &[f64],
        damping: &[f64],
    ) -> SlowestMode {
        let m = full_mass_matrix(mech, q);
        let size = m.nrows();
        let mut k = self.stiffness_matrix(size);
        let mut c = self.damping_matrix(size);
        for (j, &s) in stiffness.iter().enumerate() {
            k[(j, j)] += s;
        }
        for (i, &d) in damping.iter().enumerate() {
            c[(i, i)] += d;
        }
        let m_inv = m
            .cholesky()
            .expect("the mass matrix is positive definite")
            .inverse();
        // First-order form x = (p, v): x' = [[0, I], [-M^-1 K, -M^-1 C]] x.
        let mut state = nalgebra::DMatrix::zeros(2 * size, 2 * size);
        state.view_mut((0, size), (size, size)).fill_with_identity();
        state
            .view_mut((size, 0), (size, size))
            .copy_from(&(-&m_inv * k));
        state
            .view_mut((size, size), (size, size))
            .copy_from(&(-&m_inv * c));
        let slowest = state
            .complex_eigenvalues()
            .iter()
            .copied()
            .min_by(|a, b| (-a.re).total_cmp(&-b.re))
            .expect("a drive has coordinates");
        SlowestMode {
            decay: (-slowest.re).max(0.0),
            frequency: slowest.im.abs() / (2.0 * std::f64::consts::PI),
        }
    }

    /// Natural frequencies (rad/s, ascending) of the drive with every mesh in contact at
    /// joint angles q: `K v = w^2 M v`. The first n are the arm's free motions (zero).
    pub fn natural_frequencies(&self, mech: &Mechanism, q: &[f64]) -> Vec<f64> {
        let m = full_mass_matrix(mech, q);
        let k = self.stiffness_matrix(m.nrows());
        let l = m
            .cholesky()
            .expect("the mass matrix is positive definite")
            .l();
        let l_inv = l.clone().try_inverse().expect("invertible");
        let a = &l_inv * k * l_inv.transpose();
        let mut w: Vec<f64> = a
            .symmetric_eigen()
            .eigenvalues
            .iter()
            .map(|&v| v.max(0.0).sqrt())
            .collect();
        w.sort_by(f64::total_cmp);
        w
    }
}

/// The mesh forces of one linearly implicit step.
///
/// Each mesh in contact during the step carries `f = c (pen + dt (theta r' - beta r)) + d r'`
/// (N, along its line of action): `pen` the penetration beyond the backlash band at the
/// step's start, `r`, `r'` the mesh rate (m/s) at its start and end. With the generalized
/// velocity at the end `v' = v_free - dt M^-1 G^T f` (`v_free`: the velocity the step gives
/// without mesh forces), the forces of the meshes in contact solve
/// `(W^-1 + dt G M^-1 G^T) f = W^-1 c_0 + G v_free`, `W = c theta dt + d`,
/// `c_0 = c (pen - beta dt r)`. Which meshes are in contact is settled by an active set: a
/// mesh whose force would pull leaves it, a mesh that would end the step beyond its band
/// (entering from inside it, or crossing it) joins it on the flank it reaches.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct ImplicitWeights {
    /// Weight of the end rate in the elastic force (1: backward Euler).
    pub theta: f64,
    /// Weight of the start rate taken off (0: backward Euler; `theta` makes the step
    /// preserve the linear mesh oscillator's energy).
    pub beta: f64,
}

impl DriveTrain {
    /// Mesh loads (forces and torques) of a linearly implicit step of `dt` s from positions
    /// `p` and velocities `v`, `v_free` being the velocities at the step's end without mesh
    /// forces, `world` giving `M^-1` (its last factorization). A load's `delta` is the
    /// state at the step's start; its flank is the one that carries the step's force.
    pub fn implicit_loads(
        &self,
        world: &World,
        p: &DVector<f64>,
        v: &DVector<f64>,
        v_free: &DVector<f64>,
        dt: f64,
        weights: ImplicitWeights,
    ) -> Vec<MeshLoad> {
        let count = self.meshes.len();
        let size = p.len();
        // Y = M^-1 G^T, D = G Y (m^2/(kg m^2) = 1/kg on the lines of action).
        let mut y = nalgebra::DMatrix::from_fn(size, count, |r, c| self.meshes[c].jacobian[r]);
        world.solve_mass(&mut y);
        let d = nalgebra::DMatrix::from_fn(count, count, |i, j| {
            self.meshes[i].jacobian.dot(&y.column(j))
        });
        let delta: Vec<f64> = self
            .meshes
            .iter()
            .map(|m| m.jacobian.dot(p) - m.offset)
            .collect();
        let rate: Vec<f64> = self.meshes.iter().map(|m| m.jacobian.dot(v)).collect();
        let free: Vec<f64> = self.meshes.iter().map(|m| m.jacobian.dot(v_free)).collect();
        let half = |i: usize| self.meshes[i].element.backlash / 2.0;
        // Flank of each mesh in contact (+1, -1), 0 if not.
        let mut flank: Vec<f64> = (0..count)
            .map(|i| {
                if delta[i].abs() > half(i) {
                    delta[i].signum()
                } else {
                    0.0
                }
            })
            .collect();
        let gain = |i: usize| {
            let e = &self.meshes[i].element;
            e.stiffness * weights.theta * dt + e.damping
        };
        let constant = |i: usize, s: f64| {
            let e = &self.meshes[i].element;
            e.stiffness * (delta[i] - s * half(i) - weights.beta * dt * rate[i])
        };
        let mut force = vec![0.0; count];
        for _ in 0..4 * count + 4 {
            let active: Vec<usize> = (0..count).filter(|&i| flank[i] != 0.0).collect();
            let a = nalgebra::DMatrix::from_fn(active.len(), active.len(), |r, c| {
                let (i, j) = (active[r], active[c]);
                dt * d[(i, j)] + if i == j { 1.0 / gain(i) } else { 0.0 }
            });
            let rhs = DVector::from_iterator(
                active.len(),
                active
                    .iter()
                    .map(|&i| constant(i, flank[i]) / gain(i) + free[i]),
            );
            let f = a
                .cholesky()
                .map(|c| c.solve(&rhs))
                .unwrap_or_else(|| DVector::zeros(active.len()));
            force.fill(0.0);
            for (r, &i) in active.iter().enumerate() {
                force[i] = f[r];
            }
            let mut changed = false;
            for i in 0..count {
                if flank[i] != 0.0 {
                    if flank[i] * force[i] < 0.0 {
                        flank[i] = 0.0;
                        changed = true;
                    }
                } else {
                    let end_rate =
                        free[i] - dt * active.iter().map(|&j| d[(i, j)] * force[j]).sum::<f64>();
                    let end = delta[i] + dt * end_rate;
                    if end.abs() > half(i) {
                        flank[i] = end.signum();
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        self.meshes
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let f = if flank[i] * force[i] > 0.0 {
                    force[i]
                } else {
                    0.0
                };
                MeshLoad {
                    delta: delta[i],
                    force: f,
                    flank: if f > 0.0 {
                        Flank::Positive
                    } else if f < 0.0 {
                        Flank::Negative
                    } else {
                        Flank::None
                    },
                    torque_a: f * m.element.radius_b * m.element.ratio,
                    torque_b: -f * m.element.radius_b,
                }
            })
            .collect()
    }
}
