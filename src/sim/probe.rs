//! Motor-torque probes: a small torque on one motor at a time, at rest at the design
//! posture, from which the structure matrix and the acceleration map are measured.

use super::controller::Controller;
use super::tracking::{check_finite, preloaded_world};
use super::{Allocation, Divergence, MeshStepper, Prepared, Sample};
use crate::sim::drive;
use crate::sim::drive_train::DriveTrain;
use crate::sim::world;
use crate::train;
use nalgebra::DVector;
use serde::Serialize;
use std::f64::consts::PI;

/// What a motor-torque probe measured.
#[derive(Clone, Debug, Serialize)]
pub struct Probe {
    /// The probing motor (0-based).
    pub motor: usize,
    /// Probe torque on it, N m (in its own direction).
    pub torque: f64,
    /// Free joints: fitted joint accelerations, rad/s^2.
    pub acceleration: Option<Vec<f64>>,
    /// Held joints: average holding torque that balances the probe, N m.
    pub holding_torque: Option<Vec<f64>>,
    /// Time step, steps, simulated and wall time.
    pub timing: super::RunTiming,
}

/// Largest joint excursion a free probe may cause over its fit, rad: M changes by about
/// this fraction, well inside the 1 % the accelerations are held to.
pub const PROBE_EXCURSION: f64 = 1e-3;

/// Probe torque magnitude on `motor`, N m: held, 5 % of its limit; free, 0.5 % of its
/// limit or less, so that `M_tot^-1 A xi` moves no joint more than [`PROBE_EXCURSION`]
/// over `duration` (s).
fn probe_torque(
    mech: &crate::train::mechanism::Mechanism,
    motor: usize,
    held: bool,
    duration: f64,
) -> f64 {
    let limit = mech.train.motors[motor].torque_max;
    if held {
        return 0.05 * limit;
    }
    let g = crate::train::matching::capacity_map(mech)
        .column(motor)
        .amax();
    (0.005 * limit).min(2.0 * PROBE_EXCURSION / (g * duration * duration))
}

/// Probe one motor from rest at the design posture: the motors hold the arm against
/// gravity with every motor at its preload (the start is a static equilibrium), and motor
/// `motor` adds a probe torque ramped in over two periods of the lowest mesh mode
/// (quasi-static for the drive). With `held` (probe 5 % of the motor's limit), critically
/// damped springs at half the lowest mesh mode hold every joint at the design posture and
/// their torque, averaged over the last four of eight lowest-mode periods, is returned.
/// Otherwise (probe sized by [`probe_torque`], so the posture and M barely change) the
/// joints move freely, the controller cancelling the URDF's joint damping, and
/// `q - q* = g S2(t) + c r(t)` is fitted per joint over eight periods (S2 the double
/// integral of the ramp r; c the drive's quasi-static deflection); g is the acceleration.
pub fn probe(
    p: &Prepared,
    motor: usize,
    held: bool,
    observer: &mut dyn FnMut(&Sample),
) -> Result<Probe, Divergence> {
    let wall = std::time::Instant::now();
    let mech = &p.mech;
    let c = &p.conditions;
    let n = mech.arm.dof();
    let q0 = mech.posture.clone();
    let controller = Controller::new(mech, Allocation::Redundant, c);
    let hold = drive::distribute(
        &controller.pinv,
        &controller.xi0,
        &controller.dir,
        &controller.preload,
        &controller.limit,
        &(-crate::train::mechanism::gravity_torques(mech, &q0, &c.gravity)),
    );
    let lambda = if c.faults.no_preload {
        0.0
    } else {
        hold.lambda
    };
    let motors = drive::MotorElement::of_train(&mech.train, true, &c.faults);
    let mut world = preloaded_world(p, &(&hold.xi + &controller.xi0 * (lambda - hold.lambda)));
    let drive = DriveTrain::new(mech, &world::design_positions(mech)).expect("analysed train");
    let mut stepper = MeshStepper::new(c.mesh_scheme);
    let period = 1.0 / p.modes.lowest;
    let (ramp_time, duration) = (2.0 * period, 8.0 * period);
    let ramp = |t: f64| {
        let x = (t / ramp_time).min(1.0);
        x * x * (3.0 - 2.0 * x)
    };
    let torque = probe_torque(mech, motor, held, duration) * controller.dir[motor];
    let m_tot = train::total_inertia(&mech.arm, &q0, &mech.train).expect("analysed train");
    let w_hold = 2.0 * PI * p.modes.lowest / 2.0;
    let spring: Vec<(f64, f64)> = (0..n)
        .map(|j| {
            let m = m_tot[(j, j)];
            (m * w_hold * w_hold, 2.0 * m * w_hold)
        })
        .collect();
    if held {
        world.hold_joints(&spring, &q0);
    }
    let steps = (duration / p.dt).round() as usize;
    let average_from = ((duration - 4.0 * period) / p.dt).round() as usize;
    let every = ((c.control_period / p.dt).round() as usize).max(1);
    let desired = DVector::from_column_slice(&q0);
    let (mut s1, mut s2) = (0.0, 0.0);
    // Normal equations of the fit q - q* = g S2(t) + c r(t) per joint (c: the drive's
    // quasi-static deflection under the probe).
    let mut normal = nalgebra::Matrix2::zeros();
    let mut rhs = vec![nalgebra::Vector2::zeros(); n];
    let mut holding = DVector::zeros(n);
    let mut pos = world.positions();
    for step in 0..steps {
        let t = step as f64 * p.dt;
        let vel = world.velocities();
        check_finite(mech, t, &pos, &vel)?;
        let theta: Vec<f64> = pos.iter().take(n).copied().collect();
        // Gravity and the URDF's joint damping compensated: the probe alone accelerates.
        let damping = DVector::from_iterator(
            n,
            mech.arm
                .joints
                .iter()
                .enumerate()
                .map(|(j, joint)| joint.damping * vel[j]),
        );
        let mut xi = &controller.pinv
            * (damping - crate::train::mechanism::gravity_torques(mech, &theta, &c.gravity))
            + &controller.xi0 * lambda;
        xi[motor] += torque * ramp(t);
        let applied: Vec<f64> = (0..xi.len()).map(|k| motors[k].applied(xi[k])).collect();
        world.reset_torques();
        world::apply_motor_torques(&mut world, &mech.train, &applied);
        if held && step >= average_from {
            // The holding springs' torque (rapier applies it, implicitly).
            for j in 0..n {
                holding[j] += -spring[j].0 * (pos[j] - q0[j]) - spring[j].1 * vel[j];
            }
        }
        let loads = stepper.loads(&drive, &world, &pos, &vel, p.dt);
        if step % every == 0 {
            let tau = &controller.a * &xi;
            observer(&Sample {
                time: t,
                positions: &pos,
                velocities: &vel,
                desired: &desired,
                joint_torque_command: &tau,
                joint_torque: &tau,
                motor_command: &xi,
                motor_applied: &applied,
                meshes: &loads,
            });
        }
        stepper.step(&drive, &mut world, &loads);
        s1 += ramp(t) * p.dt;
        s2 += s1 * p.dt;
        pos = world.positions();
        let basis = nalgebra::Vector2::new(s2, ramp(t + p.dt));
        normal += basis * basis.transpose();
        for j in 0..n {
            rhs[j] += basis * (pos[j] - q0[j]);
        }
    }
    let averaged = (steps - average_from) as f64;
    Ok(Probe {
        motor,
        torque,
        acceleration: (!held).then(|| {
            let inv = normal.try_inverse().expect("independent basis");
            rhs.iter().map(|r| (inv * r)[0]).collect()
        }),
        holding_torque: held.then(|| (holding / averaged).iter().copied().collect()),
        timing: super::RunTiming {
            dt_s: p.dt,
            steps,
            simulated_s: steps as f64 * p.dt,
            wall_s: wall.elapsed().as_secs_f64(),
        },
    })
}
