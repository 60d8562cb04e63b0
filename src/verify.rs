//! Verification of a design in simulation: the named scenarios (`reversal`, `accel`,
//! `failure`, `conventional`, plus the structure-matrix probe and the capacity
//! comparison) and the verdicts drawn from them, each with its measured figure and bound.
//!
//! Scenarios, all from rest at the design posture with every mesh at its static preload
//! deflection, gravity on and compensated by the controller:
//! - `reversal`: `q_j = q*_j + a h(t) sin(2 pi f_j t)`, `f_j = f_0 (1 + 0.2 (j-1))`, `h` a
//!   quintic ramp over 0.1 s, for the ramp plus 2.25 periods of `f_0`; the amplitude `a` is
//!   chosen on the rigid model so that the largest motor command is 60 % of its limit.
//! - `failure`: `reversal`, motor k stopping half-way (for every k in turn).
//! - `conventional`: `reversal` on the same arm and train with one line removed and n
//!   two-way motors.
//! - `accel`: the holding torques plus a small probe on one motor at a time (5 % of its
//!   limit, in its own direction, ramped in smoothly); the joint accelerations are fitted.
//! - `structure`: as `accel`, the joints held by stiff springs: the springs' average torque
//!   balances `A xi_probe`.

use crate::design::Design;
use crate::geartrain;
use crate::mechanism::Mechanism;
use crate::scenario::{self, Allocation, Conditions, Divergence, Prepared, RunStats, Sinusoid, Tracker};
use crate::simulation::{self, DriveTrain, World};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use std::f64::consts::PI;

/// Names of the scenarios `rbr simulate` runs.
pub const SCENARIOS: [&str; 5] = ["reversal", "accel", "failure", "conventional", "structure"];

/// One verdict: what was checked, whether it holds, the measured figure and its bound.
#[derive(Clone, Debug, Serialize)]
pub struct Verdict {
    /// Short name.
    pub name: String,
    /// Whether it holds.
    pub pass: bool,
    /// The measured figure (units in `detail`).
    pub figure: f64,
    /// The bound it is held to.
    pub bound: f64,
    /// What figure and bound mean, with units and the supporting numbers.
    pub detail: String,
}

/// Base frequency of the reversal trajectory, Hz.
const REVERSAL_FREQUENCY: f64 = 5.0;
/// Ramp-in of the reversal trajectory, s.
const REVERSAL_RAMP: f64 = 0.1;
/// Largest motor command of the reversal trajectory relative to its limit (rigid model).
const REVERSAL_TORQUE: f64 = 0.6;

/// The `reversal` trajectory for a prepared mechanism and its duration (s).
pub fn reversal_trajectory(p: &Prepared) -> (Sinusoid, f64) {
    let n = p.mech.arm.dof();
    let frequency: Vec<f64> = (0..n)
        .map(|j| REVERSAL_FREQUENCY * (1.0 + 0.2 * j as f64))
        .collect();
    let duration = REVERSAL_RAMP + 2.25 / REVERSAL_FREQUENCY;
    let with = |a: f64| Sinusoid {
        amplitude: vec![a; n],
        frequency: frequency.clone(),
        ramp: REVERSAL_RAMP,
    };
    // Bisect the amplitude (rad) on the rigid model's peak command.
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if scenario::rigid_peak_command(p, &with(mid), duration) < REVERSAL_TORQUE {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (with(lo), duration)
}

/// The reversal run and its forks for the failure runs.
pub struct ReversalRuns {
    /// The unfailed run.
    pub reversal: RunStats,
    /// Per motor: the run after it failed (statistics from the failure on).
    pub failures: Vec<RunStats>,
    /// Failure time, s.
    pub failure_time: f64,
}

/// Run `reversal` and, from its state half-way, every single-motor failure (on both
/// cores). `observe` gets every sample of the reversal run.
pub fn reversal_and_failures(
    p: &Prepared,
    observe: &mut dyn FnMut(&scenario::Sample),
) -> Result<ReversalRuns, Divergence> {
    let (traj, duration) = reversal_trajectory(p);
    let mut tracker = Tracker::new(p, traj, Allocation::Redundant);
    let half = duration / 2.0;
    tracker.run(half, observe)?;
    let forks: Vec<Tracker> = (0..p.mech.train.motors.len())
        .map(|k| {
            let mut f = tracker.fork();
            f.fail_motor(k);
            f
        })
        .collect();
    let failure_time = tracker.time();
    let results = std::thread::scope(|s| {
        let main = s.spawn(move || {
            tracker.run(duration, observe).map(|()| tracker.stats().clone())
        });
        let mut failures = Vec::new();
        for mut f in forks {
            failures.push(f.run(duration, &mut |_| {}).map(|()| f.stats().clone()));
        }
        (main.join().expect("reversal run"), failures)
    });
    let _ = results;
    todo!()
}
