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
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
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

/// Decay, as a fraction of their size at the probe ramp's end, that the held drive's
/// transients reach before its holding torque is averaged: 1e-4, so that a transient as
/// large as the probe itself leaves 0.01 % in a structure matrix held to 1 %.
pub const HOLD_SETTLED: f64 = 1e-4;

/// How the `structure` probe holds the arm: springs on the joints and viscous dampers on
/// every generalized coordinate (joints and gears), both acting through rapier's implicit
/// joint springs and damping. At rest the dampers carry nothing, so the holding torque is
/// the springs' alone; they only make the drive's transients die.
///
/// Held joints turn the drive's motions into modes of the gears against the clamped arm,
/// some below the free drive's lowest mesh mode (on the SO-101: 8.95 Hz against 21.2 Hz)
/// and, even with critical dampers on the joints, damped at 0.007 of critical: dampers on
/// the joints alone hardly reach them. Dampers `alpha M_ii` on every coordinate (M the full
/// mass matrix) are near mass-proportional damping, which decays every oscillating mode at
/// `alpha/2`; too large an `alpha` over-damps the slowest ones instead (their root
/// `w^2/alpha`), so `alpha` is the one giving the fastest slowest decay of the linearized
/// held drive.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Hold {
    /// Joint springs, N m/rad: `M_tot,jj w^2`, w the lowest mesh mode (rad/s).
    pub stiffness: Vec<f64>,
    /// Dampers on every generalized coordinate, N m s/rad: `alpha M_ii`.
    pub damping: Vec<f64>,
    /// `alpha`, 1/s.
    pub alpha: f64,
    /// Slowest decay rate of the linearized held drive (the URDF's joint damping and the
    /// meshes' included), 1/s.
    pub decay: f64,
    /// Time from the ramp's end for its transients to decay to [`HOLD_SETTLED`], s.
    pub settling: f64,
}

impl Hold {
    /// The hold for `p`'s mechanism at its design posture.
    pub fn new(p: &Prepared) -> Hold {
        let mech = &p.mech;
        let q0 = &mech.posture;
        let w = 2.0 * PI * p.modes.lowest;
        let m_tot = train::total_inertia(&mech.arm, q0, &mech.train).expect("analysed train");
        let m = world::full_mass_matrix(mech, q0);
        let stiffness: Vec<f64> = (0..mech.arm.dof()).map(|j| m_tot[(j, j)] * w * w).collect();
        let drive = DriveTrain::new(mech, &world::design_positions(mech)).expect("analysed train");
        let urdf: Vec<f64> = mech.arm.joints.iter().map(|j| j.damping).collect();
        let damping = |alpha: f64| -> Vec<f64> {
            (0..m.nrows())
                .map(|i| alpha * m[(i, i)] + urdf.get(i).copied().unwrap_or(0.0))
                .collect()
        };
        let decay = |alpha: f64| drive.slowest_decay(mech, q0, &stiffness, &damping(alpha));
        // On ln(alpha / w) over [-3, 2]: the slowest decay rises as alpha/2 and then falls
        // as w_min^2/alpha, one maximum.
        let (ln_alpha, decay) =
            crate::train::matching::golden_section(&|x| decay(w * x.exp()), -3.0, 2.0, 0.02);
        let alpha = w * ln_alpha.exp();
        Hold {
            stiffness,
            damping: damping(alpha),
            alpha,
            decay,
            settling: (1.0 / HOLD_SETTLED).ln() / decay,
        }
    }
}

/// A probe's ramp time, the time its averaging starts (held) and its duration, s: the
/// ramp over two periods of the lowest mesh mode, then a fit over eight (free) or, once
/// the held drive has settled, an average over four.
fn probe_times(p: &Prepared, hold: Option<&Hold>) -> (f64, f64, f64) {
    let period = 1.0 / p.modes.lowest;
    let ramp_time = 2.0 * period;
    match hold {
        Some(h) => (
            ramp_time,
            ramp_time + h.settling,
            ramp_time + h.settling + 4.0 * period,
        ),
        None => (ramp_time, 0.0, 8.0 * period),
    }
}

/// Time steps of one probe (see [`probe`]).
pub fn probe_steps(p: &Prepared, hold: Option<&Hold>) -> f64 {
    (probe_times(p, hold).2 / p.dt).round()
}

/// Probe one motor from rest at the design posture: the motors hold the arm against
/// gravity with every motor at its preload (the start is a static equilibrium), and motor
/// `motor` adds a probe torque ramped in over two periods of the lowest mesh mode
/// (quasi-static for the drive). With `hold` (probe 5 % of the motor's limit), the joints
/// are held at the design posture as [`Hold`] says; once the ramp's transients have
/// settled ([`Hold::settling`]) the springs' torque is averaged over four lowest-mode
/// periods and returned. Otherwise (probe sized by [`probe_torque`], so the posture and M
/// barely change) the joints move freely, the controller cancelling the URDF's joint
/// damping, and `q - q* = g S2(t) + c r(t)` is fitted per joint over eight periods (S2 the
/// double integral of the ramp r; c the drive's quasi-static deflection); g is the
/// acceleration.
pub fn probe(
    p: &Prepared,
    motor: usize,
    hold: Option<&Hold>,
    observer: &mut dyn FnMut(&Sample),
) -> Result<Probe, Divergence> {
    let wall = std::time::Instant::now();
    let mech = &p.mech;
    let c = &p.conditions;
    let n = mech.arm.dof();
    let q0 = mech.posture.clone();
    let held = hold.is_some();
    let controller = Controller::new(mech, Allocation::Redundant, c);
    let at_rest = drive::distribute(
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
        at_rest.lambda
    };
    let motors = drive::MotorElement::of_train(&mech.train, true, &c.faults);
    let mut world = preloaded_world(
        p,
        &(&at_rest.xi + &controller.xi0 * (lambda - at_rest.lambda)),
    );
    let drive = DriveTrain::new(mech, &world::design_positions(mech)).expect("analysed train");
    let mut stepper = MeshStepper::new(c.mesh_scheme);
    let (ramp_time, average_from, duration) = probe_times(p, hold);
    let ramp = |t: f64| {
        let x = (t / ramp_time).min(1.0);
        x * x * (3.0 - 2.0 * x)
    };
    let torque = probe_torque(mech, motor, held, duration) * controller.dir[motor];
    if let Some(h) = hold {
        world.hold_joints(&h.stiffness, &q0, &h.damping);
    }
    let steps = (duration / p.dt).round() as usize;
    let average_from = (average_from / p.dt).round() as usize;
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
        // Gravity and (free joints) the URDF's joint damping compensated: the probe alone
        // accelerates. Held, the URDF's damping is part of the hold's.
        let damping = DVector::from_iterator(
            n,
            mech.arm
                .joints
                .iter()
                .enumerate()
                .map(|(j, joint)| if held { 0.0 } else { joint.damping * vel[j] }),
        );
        let mut xi = &controller.pinv
            * (damping - crate::train::mechanism::gravity_torques(mech, &theta, &c.gravity))
            + &controller.xi0 * lambda;
        xi[motor] += torque * ramp(t);
        let applied: Vec<f64> = (0..xi.len()).map(|k| motors[k].applied(xi[k])).collect();
        world.reset_torques();
        world::apply_motor_torques(&mut world, &mech.train, &applied);
        if let Some(h) = hold.filter(|_| step >= average_from) {
            // The holding springs' torque (rapier applies it, implicitly; the dampers'
            // share averages to nothing at rest and is left out).
            for j in 0..n {
                holding[j] += -h.stiffness[j] * (pos[j] - q0[j]);
            }
        }
        let loads = stepper
            .loads(&drive, &world, &pos, &vel, p.dt)
            .map_err(|e| Divergence::contact(t, &e))?;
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
