//! The controller: computed torque with the rigid-mesh model (the URDF's joint damping
//! included), PD on the joint angles with
//! rotor-side rates, and the distribution of joint torques over the motors.

use super::{Conditions, Sinusoid};
use crate::sim::drive;
use crate::sim::world;
use crate::train;
use crate::train::mechanism::Mechanism;
use nalgebra::{DMatrix, DVector, Vector3};
use serde::Serialize;
use std::f64::consts::PI;

/// How the controller shares joint torques among the motors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub enum Allocation {
    /// n+1 one-way motors, null-space preload (RBR).
    Redundant,
    /// n two-way motors, `xi = A^-1 tau` (conventional drive).
    Conventional,
}

/// The controller's state and fixed data.
#[derive(Clone, Debug)]
pub(super) struct Controller {
    pub(super) a: DMatrix<f64>,
    pub(super) pinv: DMatrix<f64>,
    pub(super) xi0: DVector<f64>,
    pub(super) dir: Vec<f64>,
    pub(super) preload: Vec<f64>,
    pub(super) limit: Vec<f64>,
    pub(super) allocation: Allocation,
    pub(super) held_lambda: f64,
    /// The multiplier held constant (at least what each update's preloads need), if set.
    pub(super) constant_multiplier: Option<f64>,
    pub(super) kp: f64,
    pub(super) kd: f64,
    /// Per mesh: static force per unit torque of its line's motor, N per N m.
    pub(super) unit_force: Vec<f64>,
    /// Per mesh: the motor (index) of its line.
    pub(super) mesh_motor: Vec<usize>,
    /// Generalized-coordinate index of each rotor (its angle relative to its stator).
    pub(super) rotor_coord: Vec<usize>,
    /// Joint rates from rotor rates, `(A^T)^+` (only working motors).
    pub(super) rate_map: DMatrix<f64>,
    /// The torque command is held for this long (s); the feedforward is taken at the middle
    /// of the hold.
    pub(super) hold_lead: f64,
    /// An injected fault: the null-space multiplier held at 0.
    pub(super) no_preload: bool,
    /// The model's inertias and masses over the plant's (1 / (1 + inertia error)).
    pub(super) model_scale: f64,
}

/// What the controller asks for at one update.
#[derive(Clone, Debug)]
pub(super) struct Command {
    /// Joint torques, N m.
    pub(super) tau: DVector<f64>,
    /// Motor torque commands, N m.
    pub(super) xi: DVector<f64>,
    /// Desired joint angles, rad.
    pub(super) desired: DVector<f64>,
}

/// Damping ratio of the PD loop on the joint errors (its natural frequency is the
/// bandwidth).
pub const DAMPING_RATIO: f64 = 0.8;

/// 2 % settling time of the PD loop at `bandwidth` (Hz), s: `4 / (zeta w_c)`.
pub fn settling_time(bandwidth: f64) -> f64 {
    4.0 / (DAMPING_RATIO * 2.0 * PI * bandwidth)
}

impl Controller {
    pub(super) fn new(mech: &Mechanism, allocation: Allocation, c: &Conditions) -> Controller {
        let (bandwidth, control_period) = (c.bandwidth, c.control_period);
        let q0 = &mech.posture;
        let a = train::structure_matrix(&mech.arm, q0, &mech.train).expect("analysed train");
        let direction: Vec<i8> = mech.train.motors.iter().map(|m| m.direction).collect();
        let (pinv, xi0) = match allocation {
            Allocation::Redundant => (
                a.clone().pseudo_inverse(1e-12).expect("full row rank"),
                crate::design::null_vector(&a, &direction),
            ),
            Allocation::Conventional => (
                a.clone()
                    .try_inverse()
                    .expect("a non-singular conventional drive"),
                DVector::zeros(a.ncols()),
            ),
        };
        let wc = 2.0 * PI * bandwidth;
        let train = &mech.train;
        let rotor_coord = train
            .motors
            .iter()
            .map(|m| world::gear_coordinate(mech, m.rotor).expect("rotors turn"))
            .collect();
        let mesh_motor = train
            .meshes
            .iter()
            .map(|m| {
                train
                    .motors
                    .iter()
                    .position(|mo| mo.line == m.line)
                    .expect("a motor per line")
            })
            .collect();
        let unit_force =
            crate::sim::drive_train::static_mesh_forces(mech, &vec![1.0; train.motors.len()]);
        Controller {
            rate_map: pinv.transpose(),
            pinv,
            xi0,
            dir: direction.iter().map(|&d| f64::from(d)).collect(),
            preload: mech
                .train
                .motors
                .iter()
                .map(|m| m.preload * c.faults.preload_scale)
                .collect(),
            limit: mech.train.motors.iter().map(|m| m.torque_max).collect(),
            allocation,
            held_lambda: f64::NEG_INFINITY,
            constant_multiplier: c.constant_multiplier,
            kp: wc * wc,
            kd: 2.0 * DAMPING_RATIO * wc,
            unit_force,
            mesh_motor,
            rotor_coord,
            hold_lead: control_period / 2.0,
            no_preload: c.faults.no_preload,
            model_scale: 1.0 / (1.0 + c.plant.inertia_error),
            a,
        }
    }

    /// Joint rates (rad/s) as the motors' encoders see them: `(A^T)^+` of the working
    /// rotors' rates relative to their stators. Rate feedback from the rotors is collocated
    /// with the motor torques, so it damps the drive's compliant modes instead of exciting
    /// them.
    pub(super) fn joint_rates(&self, v: &DVector<f64>) -> DVector<f64> {
        let rotor_rates = DVector::from_iterator(
            self.rotor_coord.len(),
            self.rotor_coord.iter().map(|&i| v[i]),
        );
        &self.rate_map * rotor_rates
    }

    /// Motor k stops: the other n form a conventional drive, `xi = A_rest^-1 tau` (zero
    /// for motor k), driven both ways; the joint rates come from their rotors.
    pub(super) fn fail(&mut self, k: usize) {
        let mut a = self.a.clone();
        a.column_mut(k).fill(0.0);
        // With column k zero, A^+ is A_rest^-1 with a zero row k (A_rest is non-singular:
        // the null vector of A has no zero element).
        self.pinv = a
            .clone()
            .pseudo_inverse(1e-12)
            .expect("the rest is non-singular");
        self.rate_map = self.pinv.transpose();
        self.xi0.fill(0.0);
        self.allocation = Allocation::Conventional;
    }

    /// Joint torques for the reference at time t (computed torque with the rigid-mesh model:
    /// `M_tot` with every gear, Coriolis and centrifugal terms, gravity; plus PD), and the
    /// gears' inertia torques (N m about each gear's axis) for that acceleration. The
    /// reference acceleration is taken half a control period ahead, at the middle of the
    /// interval the command is held for.
    pub(super) fn joint_torques(
        &self,
        mech: &Mechanism,
        gravity: &Vector3<f64>,
        traj: &Sinusoid,
        q: &DVector<f64>,
        v: &DVector<f64>,
        t: f64,
    ) -> (DVector<f64>, Vec<f64>, DVector<f64>) {
        let (_, _, da) = traj.at(t + self.hold_lead);
        let (dq, dv, _) = traj.at(t);
        let desired = DVector::from_column_slice(&mech.posture) + dq;
        let acc = da + (&desired - q) * self.kp + (dv - v) * self.kd;
        let (tau, inertia) = rigid_torques(mech, gravity, q, v, &acc, self.model_scale);
        (tau, inertia, desired)
    }

    /// Motor commands for joint torques tau; `dt_update` s since the last update.
    pub(super) fn distribute(
        &mut self,
        mech: &Mechanism,
        tau: &DVector<f64>,
        inertia: &[f64],
        dt_update: f64,
        hold: f64,
    ) -> DVector<f64> {
        if self.allocation == Allocation::Conventional || self.no_preload {
            return &self.pinv * tau;
        }
        // Each motor's preload, raised by what its line's gears take before each mesh.
        let free_inertia =
            crate::sim::drive_train::mesh_forces(mech, &vec![0.0; self.dir.len()], inertia);
        let mut need = self.preload.clone();
        for (i, &k) in self.mesh_motor.iter().enumerate() {
            let extra = -self.dir[k] * free_inertia[i] / self.unit_force[i];
            need[k] = need[k].max(self.preload[k] + extra);
        }
        let d = drive::distribute(&self.pinv, &self.xi0, &self.dir, &need, &self.limit, tau);
        self.held_lambda = match self.constant_multiplier {
            Some(l) => d.lambda.max(l),
            None => {
                let decay = (-dt_update / hold).exp();
                d.lambda
                    .max(self.held_lambda * decay + d.lambda * (1.0 - decay))
            }
        };
        &d.xi + &self.xi0 * (self.held_lambda - d.lambda)
    }
}

/// Joint torques (N m) of the rigid-mesh model for joint accelerations `acc` (rad/s^2) at
/// posture q (rad) and rates v (rad/s), and every gear's inertia torque for `acc` (N m
/// about its axis): `s (M_tot acc + c(q, v) - gravity) + D v`, D the URDF's joint damping,
/// s the model's inertias over the plant's (1 when the model is exact).
fn rigid_torques(
    mech: &Mechanism,
    gravity: &Vector3<f64>,
    q: &DVector<f64>,
    v: &DVector<f64>,
    acc: &DVector<f64>,
    model_scale: f64,
) -> (DVector<f64>, Vec<f64>) {
    let qs = q.as_slice();
    let rates = train::gear_rates(&mech.arm, qs, &mech.train).expect("analysed train");
    let m_tot =
        mech.arm.mass_matrix(qs) + train::inertia_from_rates(&mech.arm, qs, &mech.train, &rates);
    let damping = DVector::from_iterator(
        v.len(),
        mech.arm
            .joints
            .iter()
            .zip(v.iter())
            .map(|(j, w)| j.damping * w),
    );
    let coriolis = train::velocity_torques_at(&mech.arm, qs, v.as_slice(), &mech.train, &m_tot)
        .expect("analysed train");
    let tau = (m_tot * acc + coriolis
        - crate::train::mechanism::gravity_torques(mech, qs, gravity))
        * model_scale
        + damping;
    let spin = crate::sim::drive_train::gear_spin_rates(mech, qs, rates) * acc;
    let inertia = mech
        .train
        .gears
        .iter()
        .enumerate()
        .map(|(g, gear)| model_scale * gear.inertia[2] * spin[g])
        .collect();
    (tau, inertia)
}
