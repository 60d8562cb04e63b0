//! The meshes and motors of a mechanism as force elements on its rapier [`World`]: which
//! generalized coordinates give each mesh's deflection, the mesh loads and energy, the
//! static mesh forces for given motor torques, the preloaded deflection, and the drive's
//! stiffness and natural frequencies.

use crate::sim::drive::{MeshElement, MeshLoad};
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

/// A mode of the drive with every mesh in contact ([`DriveTrain::modes`]).
#[derive(Clone, Debug, PartialEq)]
pub struct DriveMode {
    /// Angular frequency, rad/s.
    pub omega: f64,
    /// The mode shape over the generalized coordinates, mass-normalized (`phi^T M phi = 1`).
    pub shape: DVector<f64>,
    /// Physical damping ratio (modal, from the meshes' dampers).
    pub physical_damping: f64,
    /// The meshes' weights averaged by their share of the mode's strain energy.
    pub weight: f64,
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
                inertia: mech.train.mesh_inertia(m),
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
    /// Each mesh's displacement map and force element, in the mechanism's order: its
    /// displacement is `delta = g . p - offset` (m), `g` (m per rad) over the generalized
    /// coordinates `p`.
    pub fn displacement_maps(&self) -> impl Iterator<Item = (&DVector<f64>, f64, &MeshElement)> {
        self.meshes
            .iter()
            .map(|m| (&m.jacobian, m.offset, &m.element))
    }

    /// The meshes as force elements, in the mechanism's order.
    pub fn elements(&self) -> impl Iterator<Item = &MeshElement> {
        self.meshes.iter().map(|m| &m.element)
    }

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

    /// The modes of the drive with every mesh in contact at joint angles q (ascending; the
    /// first n are the arm's free motions), each with its physical damping ratio and its
    /// stiffness-weighted mean of the meshes' `weight` (e.g. each mesh's `theta - beta`):
    /// `sum_m w_m k_m (g_m . phi)^2 / omega^2`, phi mass-normalized.
    pub fn modes(&self, mech: &Mechanism, q: &[f64], weight: &[f64]) -> Vec<DriveMode> {
        let m = full_mass_matrix(mech, q);
        let size = m.nrows();
        let k = self.stiffness_matrix(size);
        let c = self.damping_matrix(size);
        let l = m
            .cholesky()
            .expect("the mass matrix is positive definite")
            .l();
        let l_inv = l.try_inverse().expect("invertible");
        let eig = (&l_inv * k * l_inv.transpose()).symmetric_eigen();
        let mut modes: Vec<DriveMode> = (0..size)
            .map(|i| {
                let phi = l_inv.transpose() * eig.eigenvectors.column(i);
                let omega = eig.eigenvalues[i].max(0.0).sqrt();
                let stiffness: f64 = self
                    .meshes
                    .iter()
                    .zip(weight)
                    .map(|(mesh, w)| w * mesh.element.stiffness * mesh.jacobian.dot(&phi).powi(2))
                    .sum();
                DriveMode {
                    omega,
                    shape: phi.clone(),
                    physical_damping: if omega > 0.0 {
                        (phi.transpose() * &c * &phi)[0] / (2.0 * omega)
                    } else {
                        0.0
                    },
                    weight: if omega > 0.0 {
                        stiffness / (omega * omega)
                    } else {
                        0.0
                    },
                }
            })
            .collect();
        modes.sort_by(|a, b| a.omega.total_cmp(&b.omega));
        modes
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

/// The linearly implicit mesh step: its weights, derived from requirements on what the step
/// may damp.
///
/// Each mesh carries `f = law(pen + dt (theta r' - beta r), r')` (N, along its line of
/// action; [`MeshElement::force`]): `pen` its displacement at the step's start, `r`, `r'`
/// its rate (m/s) at the step's start and end. With `theta + beta = 1` and
/// `theta - beta = eps` the elastic force is the trapezoidal one plus a numerical dashpot
/// of about `eps dt c`. The requirements, stated before any run was compared:
///
/// 1. *Resolved modes keep their physical damping*: every mode the step resolves (below
///    `1/(20 dt)`) is damped numerically by at most `numerical_damping` (a tenth) of its
///    physical damping ratio. A mode's damping ratio is a weighted mean of its meshes'
///    dashpots, so it suffices that each mesh's numerical dashpot is at most that fraction
///    of its physical one: `eps = numerical_damping d / (dt c)` (at most 1).
/// 2. *Unresolved modes decay*: `|lambda| < 1` for every `omega dt` ([`amplification`]) —
///    true for any `eps >= 0` on a damped mesh.
/// 3. *Impacts keep the contact law's restitution*: a mesh entering contact mid-step with a
///    contact too short for the step to resolve (its own oscillator, [`MeshElement`]'s
///    `inertia`) rebounds with `theta + beta = 1` at exactly `beta / theta` of its entry
///    rate, whatever the instant of entry (`theta + beta < 1` is superelastic, `> 1`
///    plastic), while the physical impact rebounds at [`MeshElement::restitution`]. So for
///    the steps of an impact (`impact_steps`, from the mesh's first loaded step) the mesh
///    takes the `eps` with which the step's own impact of that mesh rebounds at the
///    physical restitution ([`impact`]); a contact that lasts takes requirement 1's.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct ImplicitWeights {
    /// The largest numerical dashpot of a lasting contact as a fraction of its physical
    /// damping.
    pub numerical_damping: f64,
}

/// A mesh's weights in the implicit step (`theta - beta`; `theta + beta = 1`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshWeights {
    /// `theta - beta` of a lasting contact.
    pub lasting: f64,
    /// `theta - beta` while an impact lasts.
    pub impact: f64,
    /// Steps the impact weights apply from a mesh's first loaded step: the steps the
    /// step's own impact of this mesh stays loaded, and the step it lets go.
    pub impact_steps: u32,
}

impl ImplicitWeights {
    /// `theta - beta` of a lasting contact of a mesh (requirement 1).
    pub fn lasting(&self, e: &MeshElement, dt: f64) -> f64 {
        (self.numerical_damping * e.damping / (dt * e.stiffness)).clamp(0.0, 1.0)
    }

    /// The weights of a mesh at step `dt` (s).
    pub fn of_mesh(&self, e: &MeshElement, dt: f64) -> MeshWeights {
        let lasting = self.lasting(e, dt);
        let target = e.restitution();
        let rebound = |eps: f64| impact(e, dt, eps);
        let (e0, steps0) = rebound(lasting);
        if e0.0 <= target {
            // The step resolves the impact well enough: its own damping takes as much.
            return MeshWeights {
                lasting,
                impact: lasting,
                impact_steps: steps0,
            };
        }
        // The mean rebound falls as eps grows (to 0 at eps = 1): bisect.
        let (mut lo, mut hi) = (lasting, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if rebound(mid).0.0 > target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let eps = 0.5 * (lo + hi);
        MeshWeights {
            lasting,
            impact: eps,
            impact_steps: rebound(eps).1,
        }
    }
}

/// The implicit step's own impact of a mesh's contact oscillator (mass `inertia`, the
/// mesh's stiffness and damping) on one flank at step `dt` (s) with `theta - beta = eps`:
/// the mean restitution over entry instants spread evenly through a step, and the most
/// steps an impact stayed loaded plus the step it let go. A linear problem: the entry rate sets only the scale.
pub fn impact(e: &MeshElement, dt: f64, eps: f64) -> (Restitution, u32) {
    let (theta, beta) = ((1.0 + eps) / 2.0, (1.0 - eps) / 2.0);
    let (c, d, m) = (e.stiffness, e.damping, e.inertia);
    let gain = c * theta * dt + d;
    const ENTRIES: usize = 16;
    let mut total = 0.0;
    let mut longest = 0;
    for k in 0..ENTRIES {
        // Approaching at 1 m/s, the flank reached `phase` of a step after the start.
        let phase = (k as f64 + 0.5) / ENTRIES as f64;
        let (mut x, mut v) = (-phase * dt, 1.0);
        let mut loaded = 0;
        // Far longer than any impact of a mesh with positive stiffness.
        for _ in 0..100_000 {
            let c0 = c * (x - beta * dt * v);
            let f = ((c0 + gain * v) / (1.0 + gain * dt / m)).max(0.0);
            let end = v - dt * f / m;
            x += dt * end;
            v = end;
            if f > 0.0 {
                loaded += 1;
            } else if loaded > 0 {
                break;
            }
        }
        total += -v;
        longest = longest.max(loaded);
    }
    (Restitution(total / ENTRIES as f64), longest + 1)
}

/// A coefficient of restitution: exit rate over entry rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Restitution(pub f64);

/// The scheme's discrete eigenvalues for a linear oscillator of angular frequency `omega`
/// (rad/s) and damping ratio `zeta` at step `dt` (s) with weights `(theta, beta)`, as the
/// amplitude factor per step `|lambda|` and the phase per step `arg lambda` (rad). From
/// `v' (1 + theta H + 2 zeta omega dt) = v (1 + beta H) - dt omega^2 x`, `x' = x + dt v'`.
pub fn amplification(omega: f64, zeta: f64, dt: f64, theta: f64, beta: f64) -> (f64, f64) {
    let h = (omega * dt).powi(2);
    let den = 1.0 + theta * h + 2.0 * zeta * omega * dt;
    // [x', dt v'] = T [x, dt v] with T = [[1 - h/den, (1 + beta h)/den], [-h/den, (1 + beta h)/den]].
    let (a, b) = (1.0 - h / den, (1.0 + beta * h) / den);
    let (c, d) = (-h / den, b);
    let (trace, det) = (a + d, a * d - b * c);
    let disc = trace * trace / 4.0 - det;
    if disc < 0.0 {
        (det.sqrt(), (-disc).sqrt().atan2(trace / 2.0))
    } else {
        // Real eigenvalues: the slower-decaying one.
        let l = (trace / 2.0).abs() + disc.sqrt();
        (
            l,
            if trace < 0.0 {
                std::f64::consts::PI
            } else {
                0.0
            },
        )
    }
}

/// The damping ratio of a discrete eigenvalue `|lambda| e^{i phase}`:
/// `-ln|lambda| / |ln lambda|` (the ratio a continuous mode decaying and turning as much per
/// step would have).
pub fn damping_ratio_of(magnitude: f64, phase: f64) -> f64 {
    let decay = -magnitude.ln();
    decay / (decay * decay + phase * phase).sqrt()
}

impl DriveTrain {
    /// Mesh loads (forces and torques) of a linearly implicit step of `dt` s from positions
    /// `p` and velocities `v`, `v_free` being the velocities at the step's end without mesh
    /// forces, `world` giving `M^-1` (its last factorization), `eps` each mesh's
    /// `theta - beta` for the step ([`ImplicitWeights`]; `theta + beta = 1`).
    ///
    /// With `v' = v_free - dt M^-1 G^T f` each flank s of mesh i carries
    /// `f_is = max(0, s phi_is)`, `phi_is = c_i (delta_i - s b_i/2 - beta_i dt r_i) + W_i r'_i`,
    /// `W_i = c_i theta_i dt + d_i`: force >= 0, force - s phi >= 0, their product 0 — one
    /// linear complementarity problem over every flank, with the positive definite matrix
    /// `diag(W^-1) + dt [[D, -D], [-D, D]]`, `D = G M^-1 G^T` ([`crate::sim::contact`]).
    /// `basis` (two flags per mesh: + flank, - flank) starts the pivoting and keeps the
    /// solution's loaded flanks for the next step. A load's `delta` is the state at the
    /// step's start; its flank is the one that carries the step's force. Also returned: the
    /// velocities at the step's end that the solution gives, `v'` (rad/s).
    #[allow(clippy::too_many_arguments)]
    pub fn implicit_loads(
        &self,
        world: &World,
        p: &DVector<f64>,
        v: &DVector<f64>,
        v_free: &DVector<f64>,
        dt: f64,
        eps: &[f64],
        basis: &mut Vec<bool>,
    ) -> Result<(Vec<MeshLoad>, DVector<f64>), crate::sim::contact::ContactFailure> {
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
        let mut gain = vec![0.0; count];
        let mut elastic = vec![(0.0, 0.0); count];
        let mut free = vec![0.0; count];
        for (i, m) in self.meshes.iter().enumerate() {
            let e = &m.element;
            let (theta, beta) = ((1.0 + eps[i]) / 2.0, (1.0 - eps[i]) / 2.0);
            gain[i] = e.stiffness * theta * dt + e.damping;
            let rate = m.jacobian.dot(v);
            free[i] = m.jacobian.dot(v_free);
            let c0 = |s: f64| e.stiffness * (delta[i] - s * e.backlash / 2.0 - beta * dt * rate);
            elastic[i] = (c0(1.0), c0(-1.0));
        }
        let (force, _) =
            crate::sim::contact::MeshProblem::new(&d, dt, &gain, &elastic, &free).solve(basis)?;
        // v' = v_free - dt Y f.
        let v_end = v_free - &y * DVector::from_column_slice(&force) * dt;
        let loads = self
            .meshes
            .iter()
            .enumerate()
            .map(|(i, m)| m.element.load_with_force(delta[i], force[i]))
            .collect();
        Ok((loads, v_end))
    }
}
