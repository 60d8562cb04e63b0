//! The meshes and motors of a mechanism as force elements on its rapier [`World`]: which
//! generalized coordinates give each mesh's deflection, the mesh loads and energy, the
//! static mesh forces for given motor torques, the preloaded deflection, and the drive's
//! stiffness and natural frequencies.

use crate::sim::drive::{MeshElement, MeshLoad};
use crate::sim::world::{World, apply_motor_torques, full_mass_matrix, gear_coordinate};
use crate::train::GearTrain;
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
}

/// The meshes and motors of a mechanism as force elements acting on a [`World`].
#[derive(Clone, Debug)]
pub struct DriveTrain {
    meshes: Vec<MeshRuntime>,
    n: usize,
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
            };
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

impl World {
    /// The drive's forces for the next step: the last step's torques cleared, then the
    /// meshes' `loads` and the motors' `torques` (N m about each rotor's axis).
    pub fn apply_drive(
        &mut self,
        drive: &DriveTrain,
        train: &GearTrain,
        loads: &[MeshLoad],
        torques: &[f64],
    ) {
        self.reset_torques();
        drive.apply(self, loads);
        apply_motor_torques(self, train, torques);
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

impl DriveTrain {
    /// Stiffness matrix of the meshes in contact (N m/rad, generalized coordinates):
    /// `sum_m k_m g_m g_m^T`, `g_m = d delta_m / d p`.
    pub fn stiffness_matrix(&self, size: usize) -> nalgebra::DMatrix<f64> {
        let mut k = nalgebra::DMatrix::zeros(size, size);
        for m in &self.meshes {
            let e = &m.element;
            let mut g = DVector::zeros(size);
            for j in 0..self.n {
                g[j] = e.radius_b * (m.coeff.1[j] - e.ratio * m.coeff.0[j]);
            }
            if let Some(i) = m.own.1 {
                g[i] += e.radius_b;
            }
            if let Some(i) = m.own.0 {
                g[i] -= e.radius_b * e.ratio;
            }
            k += &g * g.transpose() * e.stiffness;
        }
        k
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
