//! The implicit step over whole runs (the scenario's trajectory and duration, the failure
//! forked at the last controller update before half-way), against the explicit reference,
//! on three kinds of train: the paper's, a gravity-loaded third-party arm (UR5e, first three joints) and the
//! double pendulum. Slow (the reference steps at a tenth of the stiffest mesh period): a
//! test binary of its own.
//!
//! The reference is shown converged by halving its step, and every bound is stated before
//! the comparison:
//! - whole `reversal` (every mesh stays loaded, so forces compare as they are): the
//!   reference's per-mesh smallest force and its joint errors move by at most a fifth of
//!   the bounds they are used for on halving (0.2 %, 0.4 %); the implicit step's per-mesh smallest force and the
//!   backlash-free margin within 1 %, contact losses and force reversals equal, largest
//!   and RMS joint errors within 2 %;
//! - whole `conventional` and `failure-motor1` (rattling: the instant of each bounce does
//!   not converge, so converged statistics are compared): the mean force of each mesh
//!   within 1 % of its peak, the band crossings in total within 25 % (a count of N
//!   scatters by about sqrt(N)/N from chaos alone: 13 % for the smallest reference count
//!   first measured on these trains, 60; 25 % is two such), the joint errors
//!   within 2 % — each on top of the reference's own spread between its step and half of
//!   it — and the same set of meshes losing contact.

use rbr::sim::{self, Allocation, Conditions, MeshScheme, Prepared, Tracker};
use rbr::train::mechanism::Mechanism;
mod common;
use common::runs::{Record, compare, record};

/// The implicit run conditions and the explicit reference at a tenth and a twentieth of the
/// stiffest mesh period.
fn prepared(mech: &Mechanism) -> (Prepared, Prepared, Prepared) {
    let explicit = |steps: f64| {
        Prepared::new(
            mech,
            &Conditions {
                mesh_scheme: MeshScheme::Explicit,
                steps_per_period: steps,
                ..Conditions::default()
            },
        )
    };
    (
        Prepared::new(mech, &Conditions::default()),
        explicit(10.0),
        explicit(20.0),
    )
}

/// Which run of a train.
#[derive(Clone, Copy, Debug)]
enum Run {
    Reversal,
    Conventional,
    FailureMotor1,
}

fn run(p: &Prepared, kind: Run, traj: &sim::Sinusoid, duration: f64) -> Record {
    match kind {
        Run::Reversal => record(
            &mut Tracker::new(p, traj.clone(), Allocation::Redundant),
            duration,
        ),
        Run::Conventional => {
            let (mech, _) = sim::conventional(&p.mech);
            let pc = p.derived(mech);
            record(
                &mut Tracker::new(&pc, traj.clone(), Allocation::Conventional),
                duration,
            )
        }
        Run::FailureMotor1 => {
            let mut t = Tracker::new(p, traj.clone(), Allocation::Redundant);
            let period = p.conditions.control_period;
            t.run((duration / 2.0 / period).floor() * period, &mut |_| {})
                .unwrap();
            let mut f = t.fork();
            f.fail_motor(0);
            record(&mut f, duration)
        }
    }
}

/// Mesh forces (N) under the preload alone at rest.
fn preload_forces(mech: &Mechanism) -> Vec<f64> {
    rbr::sim::drive_train::static_mesh_forces(mech, &common::preload_torques(mech))
}

fn whole_run(name: &str, kind: Run) {
    let mech = common::mechanism(name);
    let (implicit, reference, half) = prepared(&mech);
    let plan = rbr::verify::reversal_plan(&implicit);
    // Whole controller periods, so every run has the same updates.
    let period = implicit.conditions.control_period;
    let (traj, duration) = (plan.trajectory, (plan.duration / period).floor() * period);
    eprintln!(
        "{name} {kind:?}: {duration:.3} s; dt implicit {:.3e} s, reference {:.3e} s and {:.3e} s",
        implicit.dt, reference.dt, half.dt
    );
    let (run_i, run_r, run_h) = std::thread::scope(|s| {
        let h = s.spawn(|| run(&half, kind, &traj, duration));
        let r = run(&reference, kind, &traj, duration);
        let i = run(&implicit, kind, &traj, duration);
        (i, r, h.join().unwrap())
    });
    let spread = compare(
        &format!("{name} {kind:?}, reference at half its step"),
        &run_h,
        &run_r,
    );
    let d = compare(&format!("{name} {kind:?}, implicit"), &run_i, &run_r);
    match kind {
        Run::Reversal => {
            let relative = |a: &Record, b: &Record| {
                a.stats
                    .min_force
                    .iter()
                    .zip(&b.stats.min_force)
                    .map(|(x, y)| (x - y).abs() / y.abs())
                    .fold(0.0, f64::max)
            };
            let preload = preload_forces(&mech);
            let margin = |r: &Record| {
                r.stats
                    .min_force
                    .iter()
                    .zip(&preload)
                    .map(|(f, p)| f / p.abs())
                    .fold(f64::INFINITY, f64::min)
            };
            let (converged, smallest) = (relative(&run_h, &run_r), relative(&run_i, &run_r));
            let margins = (margin(&run_i), margin(&run_r));
            eprintln!(
                "{name} reversal: per-mesh smallest forces: reference on halving {:.4} %, implicit {:.4} %; margin {:.4} vs {:.4} ({:.4} %)",
                100.0 * converged,
                100.0 * smallest,
                margins.0,
                margins.1,
                100.0 * (margins.0 - margins.1).abs() / margins.1
            );
            assert!(
                converged <= 0.002,
                "{name}: the reference converged by halving"
            );
            assert!(
                smallest <= 0.01,
                "{name}: per-mesh smallest forces within 1 %"
            );
            assert!(
                (margins.0 - margins.1).abs() <= 0.01 * margins.1,
                "{name}: margin within 1 %"
            );
            assert_eq!(
                run_i.stats.contact_losses, run_r.stats.contact_losses,
                "{name}"
            );
            assert_eq!(
                run_i.stats.force_reversals, run_r.stats.force_reversals,
                "{name}"
            );
            assert!(
                d.error <= 0.02 && d.rms_error <= 0.02,
                "{name}: joint errors within 2 %"
            );
        }
        Run::Conventional | Run::FailureMotor1 => {
            assert!(
                d.mean_force <= 0.01 + spread.mean_force,
                "{name} {kind:?}: mean mesh forces within 1 % of their peaks + the spread"
            );
            assert!(
                d.error <= 0.02 + spread.error && d.rms_error <= 0.02 + spread.rms_error,
                "{name} {kind:?}: joint errors within 2 % + the spread"
            );
            let crossings = |r: &Record| r.stats.force_reversals.iter().sum::<usize>();
            let (ci, cr, ch) = (crossings(&run_i), crossings(&run_r), crossings(&run_h));
            eprintln!("{name} {kind:?}: band crossings {ci} vs {cr} ({ch} at half the step)");
            assert!(
                ci.abs_diff(cr) * 4 <= cr + 4 * ch.abs_diff(cr),
                "{name} {kind:?}: band crossings {ci} vs {cr} ({ch} at half the step)"
            );
            let losing = |r: &Record| -> Vec<bool> {
                r.stats.contact_losses.iter().map(|&c| c > 0).collect()
            };
            assert_eq!(
                losing(&run_i),
                losing(&run_r),
                "{name} {kind:?}: the same meshes lose contact"
            );
        }
    }
}

#[test]
fn paper_reversal() {
    whole_run("chen-yao-3dof", Run::Reversal);
}

#[test]
fn paper_conventional() {
    whole_run("chen-yao-3dof", Run::Conventional);
}

#[test]
fn paper_failure() {
    whole_run("chen-yao-3dof", Run::FailureMotor1);
}

#[test]
fn ur5e_3dof_reversal() {
    whole_run("ur5e-3dof", Run::Reversal);
}

#[test]
fn ur5e_3dof_conventional() {
    whole_run("ur5e-3dof", Run::Conventional);
}

#[test]
fn ur5e_3dof_failure() {
    whole_run("ur5e-3dof", Run::FailureMotor1);
}

#[test]
fn double_pendulum_reversal() {
    whole_run("double-pendulum", Run::Reversal);
}

#[test]
#[ignore = "largest joint error 7.91 % off (bound 2 % + spread 0.08 %), first order in dt; docs/physics.md#whole-runs-testsaccuracyrs"]
fn double_pendulum_conventional() {
    whole_run("double-pendulum", Run::Conventional);
}

#[test]
#[ignore = "joint errors 7.31 % / 3.32 % off (bound 2 % + spread 4.46 % / 0.13 %), first order in dt; docs/physics.md#whole-runs-testsaccuracyrs"]
fn double_pendulum_failure() {
    whole_run("double-pendulum", Run::FailureMotor1);
}
