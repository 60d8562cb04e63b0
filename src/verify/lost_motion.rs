//! The `lost-motion` scenario: backlash measured as a reducer's datasheet states it. At
//! the design posture, per joint and for the RBR drive and its conventional baseline (one
//! line removed, as `conventional`), an external torque on the joint runs the cycle
//! `0 -> +T -> 0 -> -T -> 0` ([`LoadCycle`]) and the joint's deflection is read against it:
//!
//! - *locked input*: every rotor held ([`LockedDrive`]), the curve a sequence of static
//!   equilibria at [`LEVELS_PER_QUARTER`] torque levels per quarter (the quasi-static
//!   limit of a slow ramp; gravity taken off the drive, as on a test bench);
//! - *servo*: in rapier, the run's controller holding the posture against gravity and the
//!   load (not told of it), distributing the motor torques as in `reversal`; each quarter
//!   lasts [`SERVO_SETTLING_TIMES`] settling times of its PD loop.
//!
//! T is the torque both drives can add on the joint at rest, gravity held: the smaller of
//! the RBR drive's (every motor between its preload and its limit, "rated" for this drive)
//! and the conventional drive's (every motor within +-its limit). The conventional
//! baseline has its own ratios, and a servo test at a torque its motors cannot hold would
//! measure the arm running away, not the drive.

use crate::logs::LogBook;
use crate::sim::locked::{LockedDrive, NoEquilibrium};
use crate::sim::{
    self, Allocation, Divergence, LoadCycle, LoadSequence, Prepared, RunStats, Sinusoid, Tracker,
};
use nalgebra::DVector;
use serde::Serialize;
use std::f64::consts::PI;

/// Torque levels of the locked test per quarter of the cycle: steps of 1 % of T, so the
/// levels the figures are read at (3 %, 10 %, 90 %, 100 %) are levels of the test.
pub const LEVELS_PER_QUARTER: usize = 100;

/// Lost motion is read at this fraction of T, either side (the catalogues' ±3 %).
pub const LOST_MOTION_LEVEL: f64 = 0.03;

/// Stiffness near zero is the slope from [`LOST_MOTION_LEVEL`] to this fraction of T.
pub const STIFFNESS_ZERO_TO: f64 = 0.1;

/// Stiffness near T is the slope from this fraction of T to T.
pub const STIFFNESS_RATED_FROM: f64 = 0.9;

// The tail must pass the lost-motion level.
const _: () = assert!(LoadCycle::TAIL > LOST_MOTION_LEVEL);

/// Each quarter of the servo cycle lasts this many 2 % settling times of the PD loop
/// ([`sim::settling_time`]), the least that lets the loop settle between the ramp's
/// corners: every figure is read at least 0.9 of a quarter after a corner, where the
/// transient from it has decayed to about 3 % (`exp(-0.9 * 4)`). The loop lags a ramp by
/// `2 zeta / w_c`, so on the servo curve the width at zero torque holds that lag, `zeta^2`
/// = 64 % of the deflection at T for a linear loop; the lost motion (a mean of both
/// branches) and the slopes (along one branch) do not. The cost sets the bound: the
/// servo runs are the scenario's time.
pub const SERVO_SETTLING_TIMES: f64 = 1.0;

/// A servo run whose largest joint error exceeds this (rad, half a turn) has lost the
/// posture it was to hold: past it the arm's load is no longer the posture's, so its
/// curves measure a runaway, not the drive under the loop, and are not read.
pub const LOST_POSTURE: f64 = std::f64::consts::PI;

/// Whether a servo run's curves are read: it did not stop and held the posture
/// ([`LOST_POSTURE`]).
pub fn servo_held(stats: &RunStats) -> bool {
    stats.stopped.is_none() && stats.max_error <= LOST_POSTURE
}

/// Radians to arc minutes.
pub fn arcmin(rad: f64) -> f64 {
    rad * 60.0 * 180.0 / PI
}

/// What one test of one drive on one joint shows, read off its curve.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Figures {
    /// The curve's width at zero torque: the deflection back at zero from +T less that
    /// back at zero from -T, arcmin.
    pub backlash_arcmin: f64,
    /// The distance between the curve's mid points at +3 % and -3 % of T (each the mean
    /// of the branch coming from +T and the one coming from -T), arcmin.
    pub lost_motion_arcmin: f64,
    /// Slope between 3 % and 10 % of T on the branches coming back from each peak, the
    /// mean of both sides, N m/arcmin.
    #[serde(rename = "stiffness_zero_Nm_per_arcmin")]
    #[schemars(rename = "stiffness_zero_Nm_per_arcmin")]
    pub stiffness_zero: f64,
    /// Slope between 90 % and 100 % of T on the branches going to each peak, the mean of
    /// both sides, N m/arcmin.
    #[serde(rename = "stiffness_rated_Nm_per_arcmin")]
    #[schemars(rename = "stiffness_rated_Nm_per_arcmin")]
    pub stiffness_rated: f64,
    /// Locked RBR drive only: the torque (N m, either direction) at which the first mesh
    /// loaded by the preload unloads (0: a mesh is unloaded at rest).
    #[serde(
        rename = "preload_capacity_Nm",
        skip_serializing_if = "Option::is_none"
    )]
    #[schemars(rename = "preload_capacity_Nm")]
    pub preload_capacity: Option<f64>,
}

/// One drive's two tests on one joint.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct DriveFigures {
    /// Every rotor locked.
    pub locked: Figures,
    /// The controller holding the posture (None: its run stopped or lost the posture,
    /// [`servo_held`]; see `servo_*` runs).
    pub servo: Option<Figures>,
}

/// One joint's lost-motion figures.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct JointLostMotion {
    /// Joint name.
    pub joint: String,
    /// T, the cycle's peak torque, N m: the smaller of the two rated torques.
    #[serde(rename = "torque_Nm")]
    #[schemars(rename = "torque_Nm")]
    pub torque: f64,
    /// The torque the RBR drive can add at rest ([`rated_torque`]), N m.
    #[serde(rename = "rbr_rated_Nm")]
    #[schemars(rename = "rbr_rated_Nm")]
    pub rbr_rated: f64,
    /// The torque the conventional drive can add at rest ([`conventional_rated_torque`]),
    /// N m.
    #[serde(rename = "conventional_rated_Nm")]
    #[schemars(rename = "conventional_rated_Nm")]
    pub conventional_rated: f64,
    /// The RBR drive.
    pub rbr: DriveFigures,
    /// The conventional drive (one line removed, n two-way motors).
    pub conventional: DriveFigures,
}

/// A drawn curve: (deflection arcmin, torque N m) in cycle order.
pub type Points = Vec<(f64, f64)>;

/// The curves of one joint, for the datasheet plot.
#[derive(Clone, Debug, Default)]
pub struct JointCurves {
    /// RBR, locked; conventional, locked; RBR, servo; conventional, servo.
    pub curves: [Points; 4],
}

/// What the `lost-motion` scenario measured.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct LostMotion {
    /// Per joint.
    pub joints: Vec<JointLostMotion>,
    /// Torque levels of the locked test per quarter of the cycle.
    pub levels_per_quarter: usize,
    /// Duration of a quarter of the servo cycle, s.
    pub servo_quarter_s: f64,
    /// The transmission line the conventional drive lacks (1-based).
    pub removed_line: usize,
    /// The RBR drive's servo run: every joint's cycle in turn.
    pub servo_rbr: RunStats,
    /// The conventional drive's servo run.
    pub servo_conventional: RunStats,
    /// Wall time of the locked tests, s.
    pub locked_wall_s: f64,
    /// The datasheet plot (a panel per joint, both drives, locked and servo), if logged.
    pub plot: Option<std::path::PathBuf>,
    /// The curves (not in JSON).
    #[serde(skip)]
    #[schemars(skip)]
    pub curves: Vec<JointCurves>,
}

/// Steps of the scenario's two servo runs, for the progress bar.
pub fn lost_motion_steps(p: &Prepared) -> f64 {
    let n = p.mech.arm.dof() as f64;
    2.0 * n * LoadCycle::quarters() * servo_quarter(p) / p.dt
}

fn servo_quarter(p: &Prepared) -> f64 {
    SERVO_SETTLING_TIMES * sim::settling_time(p.conditions.bandwidth)
}

/// Run the scenario on a prepared RBR mechanism against its conventional `baseline`; the
/// servo runs (and the locked curves, each level a sample at the servo cycle's pace) are
/// logged.
pub fn lost_motion(
    p: &Prepared,
    baseline: &sim::Baseline,
    progress: &dyn Fn(&str),
    logs: Option<&LogBook>,
) -> Result<LostMotion, Divergence> {
    let mech = &p.mech;
    let n = mech.arm.dof();
    let removed_line = baseline.removed_line;
    let pc = baseline.prepared(p);
    let rated: Vec<(f64, f64)> = (0..n)
        .map(|j| (rated_torque(p, j), conventional_rated_torque(&pc, j)))
        .collect();
    let torque: Vec<f64> = rated.iter().map(|&(r, c)| r.min(c)).collect();
    let quarter = servo_quarter(p);
    let sequence = LoadSequence {
        cycles: (0..n)
            .map(|j| LoadCycle {
                joint: j,
                peak: torque[j],
                segment: quarter,
            })
            .collect(),
    };
    sim::progress::plan(lost_motion_steps(p));
    progress(&format!(
        "lost-motion: locked input at {LEVELS_PER_QUARTER} levels per quarter, servo {:.3} s per quarter ({:.3} s simulated per drive)",
        quarter,
        sequence.duration()
    ));
    let wall = std::time::Instant::now();
    let locked_rbr = locked_tests(
        p,
        Allocation::Redundant,
        &sequence,
        logs,
        "lost-motion-locked",
    )
    .map_err(stopped)?;
    let locked_conv = locked_tests(
        &pc,
        Allocation::Conventional,
        &sequence,
        logs,
        "lost-motion-locked-conventional",
    )
    .map_err(stopped)?;
    let locked_wall_s = wall.elapsed().as_secs_f64();
    let sequence = &sequence;
    let mut runs = crate::parallel(
        [
            (p, Allocation::Redundant, "lost-motion-servo"),
            (
                &pc,
                Allocation::Conventional,
                "lost-motion-servo-conventional",
            ),
        ]
        .into_iter()
        .map(|(prepared, allocation, name)| {
            move || servo_test(prepared, allocation, sequence, logs, name)
        })
        .collect(),
    );
    let (servo_conv, conv_samples) = runs.pop().expect("two runs")?;
    let (servo_rbr, rbr_samples) = runs.pop().expect("two runs")?;
    let mut joints = Vec::new();
    let mut curves = Vec::new();
    for (j, cycle) in sequence.cycles.iter().enumerate() {
        let start = sequence.start(j);
        let servo_curve = |samples: &[(f64, f64)], stats: &RunStats| {
            // A run that stopped or lost the posture is not read (for any joint).
            servo_held(stats).then(|| cycle_curve(samples, j, start, cycle, &mech.posture))
        };
        let rbr_servo = servo_curve(&rbr_samples[j], &servo_rbr);
        let conv_servo = servo_curve(&conv_samples[j], &servo_conv);
        let rbr_locked = &locked_rbr.curves[j];
        let conv_locked = &locked_conv.curves[j];
        let mut rbr_figures = figures(&|s| level_angle(rbr_locked, s), cycle.peak);
        rbr_figures.preload_capacity = locked_rbr.capacity[j];
        joints.push(JointLostMotion {
            joint: mech.arm.joints[j].name.clone(),
            torque: cycle.peak,
            rbr_rated: rated[j].0,
            conventional_rated: rated[j].1,
            rbr: DriveFigures {
                locked: rbr_figures,
                servo: rbr_servo
                    .as_ref()
                    .map(|c| figures(&|s| timed_angle(c, s), cycle.peak)),
            },
            conventional: DriveFigures {
                locked: figures(&|s| level_angle(conv_locked, s), cycle.peak),
                servo: conv_servo
                    .as_ref()
                    .map(|c| figures(&|s| timed_angle(c, s), cycle.peak)),
            },
        });
        let levels = |angles: &[f64]| -> Points {
            angles
                .iter()
                .enumerate()
                .map(|(i, &a)| {
                    let s = i as f64 / LEVELS_PER_QUARTER as f64;
                    (arcmin(a), cycle.peak * LoadCycle::level(s))
                })
                .collect()
        };
        let timed = |c: &Option<Vec<(f64, f64)>>| -> Points {
            c.iter()
                .flatten()
                .map(|&(s, a)| (arcmin(a), cycle.peak * LoadCycle::level(s)))
                .collect()
        };
        curves.push(JointCurves {
            curves: [
                levels(rbr_locked),
                levels(conv_locked),
                timed(&rbr_servo),
                timed(&conv_servo),
            ],
        });
    }
    let plot = logs.and_then(|book| {
        book.file("lost-motion.png", |path| {
            datasheet(path, &mech.name, &joints, &curves, removed_line)
        })
    });
    Ok(LostMotion {
        plot,
        joints,
        levels_per_quarter: LEVELS_PER_QUARTER,
        servo_quarter_s: quarter,
        removed_line,
        servo_rbr,
        servo_conventional: servo_conv,
        locked_wall_s,
        curves,
    })
}

/// A locked test without an equilibrium stops the scenario like a run that diverged.
fn stopped(e: NoEquilibrium) -> Divergence {
    Divergence {
        time: 0.0,
        quantity: format!("the locked-input test found no equilibrium: {e}"),
    }
}

/// The torque (N m) the RBR drive can add on joint j at rest at the design posture,
/// gravity held, every motor between its preload (as designed) and its limit: the smaller
/// of the two directions. Where the motors cannot hold the arm at all, that without
/// gravity.
pub fn rated_torque(p: &Prepared, j: usize) -> f64 {
    let mech = &p.mech;
    let q = &mech.posture;
    let a = crate::train::structure_matrix(&mech.arm, q, &mech.train).expect("analysed train");
    let direction: Vec<i8> = mech.train.motors.iter().map(|m| m.direction).collect();
    let xi0 = crate::design::null_vector(&a, &direction);
    let pinv = a.clone().pseudo_inverse(1e-12).expect("full row rank");
    let dir: Vec<f64> = direction.iter().map(|&d| f64::from(d)).collect();
    let preload: Vec<f64> = mech.train.motors.iter().map(|m| m.preload).collect();
    let limit: Vec<f64> = mech.train.motors.iter().map(|m| m.torque_max).collect();
    let holding = -crate::train::mechanism::gravity_torques(mech, q, &p.conditions.gravity);
    let reach = |base: &DVector<f64>, sign: f64| {
        let fits = |t: f64| {
            let mut tau = base.clone();
            tau[j] += sign * t;
            sim::drive::distribute(&pinv, &xi0, &dir, &preload, &limit, &tau).saturated == 0
        };
        if !fits(0.0) {
            return 0.0;
        }
        let mut hi: f64 = (0..a.ncols())
            .map(|k| a[(j, k)].abs() * limit[k])
            .sum::<f64>()
            + base[j].abs();
        let mut lo = 0.0;
        // A finite limit bounds it; grow the bracket a bounded number of times.
        for _ in 0..60 {
            if !fits(hi) {
                break;
            }
            hi *= 2.0;
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if fits(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    };
    let with_gravity = reach(&holding, 1.0).min(reach(&holding, -1.0));
    if with_gravity > 0.0 {
        with_gravity
    } else {
        let none = DVector::zeros(holding.len());
        reach(&none, 1.0).min(reach(&none, -1.0))
    }
}

/// The torque (N m) the conventional drive (n two-way motors) can add on joint j at rest at
/// the design posture, gravity held, every motor within +-its limit: the smaller of the two
/// directions, in closed form (`xi = A^-1 (tau_hold + t e_j)`, each `|xi_k| <= limit_k`).
/// Where the motors cannot hold the arm at all, that without gravity.
pub fn conventional_rated_torque(p: &Prepared, j: usize) -> f64 {
    let mech = &p.mech;
    let q = &mech.posture;
    let a = crate::train::structure_matrix(&mech.arm, q, &mech.train).expect("analysed train");
    let inverse = a
        .try_inverse()
        .expect("the conventional drive's A is invertible");
    let limit: Vec<f64> = mech.train.motors.iter().map(|m| m.torque_max).collect();
    let holding = -crate::train::mechanism::gravity_torques(mech, q, &p.conditions.gravity);
    let reach = |base: &DVector<f64>| {
        let b = &inverse * base;
        let c = inverse.column(j);
        // Each motor bounds t in each direction; the smaller direction is the figure.
        (0..limit.len())
            .flat_map(|k| {
                [1.0, -1.0].map(|sign: f64| {
                    let rate = sign * c[k];
                    if rate.abs() < f64::MIN_POSITIVE {
                        f64::INFINITY
                    } else {
                        (limit[k] - rate.signum() * b[k]) / rate.abs()
                    }
                })
            })
            .fold(f64::INFINITY, f64::min)
            .max(0.0)
    };
    let with_gravity = reach(&holding);
    if with_gravity > 0.0 {
        with_gravity
    } else {
        reach(&DVector::zeros(holding.len()))
    }
}

/// The locked tests of one drive: per joint, the deflection at each level of the cycle
/// (rad) and, for the RBR drive, the preload capacity (N m).
struct LockedCurves {
    curves: Vec<Vec<f64>>,
    capacity: Vec<Option<f64>>,
}

fn locked_tests(
    p: &Prepared,
    allocation: Allocation,
    sequence: &LoadSequence,
    logs: Option<&LogBook>,
    name: &str,
) -> Result<LockedCurves, NoEquilibrium> {
    let mech = &p.mech;
    let mut drive = LockedDrive::new(mech, allocation, &p.conditions);
    let run = |observer: &mut dyn FnMut(&sim::Sample)| -> Result<LockedCurves, NoEquilibrium> {
        let mut out = LockedCurves {
            curves: Vec::new(),
            capacity: Vec::new(),
        };
        for (k, cycle) in sequence.cycles.iter().enumerate() {
            let j = cycle.joint;
            drive.reset();
            out.capacity.push(if allocation == Allocation::Redundant {
                drive.preload_capacity(j)
            } else {
                None
            });
            let count = (LoadCycle::quarters() * LEVELS_PER_QUARTER as f64).round() as usize;
            let mut angles = Vec::with_capacity(count + 1);
            for i in 0..=count {
                let s = i as f64 / LEVELS_PER_QUARTER as f64;
                let mut load = DVector::zeros(drive.positions().len());
                load[j] = cycle.peak * LoadCycle::level(s);
                drive.settle(&load, 1e-9 * cycle.peak)?;
                angles.push(drive.joint_deflection(j));
                let loads = drive.mesh_loads();
                let lock = drive.lock_torques();
                let joint_load = load.rows(0, drive.dof()).into_owned();
                observer(&sim::Sample {
                    time: sequence.start(k) + s * cycle.segment,
                    positions: drive.positions(),
                    velocities: &DVector::zeros(drive.positions().len()),
                    desired: &DVector::from_column_slice(&mech.posture),
                    joint_torque_command: &joint_load,
                    joint_torque: &joint_load,
                    motor_command: &DVector::from_column_slice(&lock),
                    motor_applied: &lock,
                    meshes: &loads,
                });
            }
            out.curves.push(angles);
        }
        Ok(out)
    };
    super::scenarios::logged(logs, name, mech, run)
}

/// One drive's servo test: every joint's cycle in turn, the controller holding the design
/// posture; per joint, its samples as (time from the run's start s, joint angle rad).
fn servo_test(
    p: &Prepared,
    allocation: Allocation,
    sequence: &LoadSequence,
    logs: Option<&LogBook>,
    name: &str,
) -> Result<(RunStats, Vec<Vec<(f64, f64)>>), Divergence> {
    let n = p.mech.arm.dof();
    let mut samples = vec![Vec::new(); n];
    let run = |observer: &mut dyn FnMut(&sim::Sample)| {
        let mut tracker =
            Tracker::new(p, Sinusoid::hold(n), allocation).with_load(sequence.clone());
        let stop = Divergence::recorded(tracker.run(sequence.duration(), &mut |s| {
            observer(s);
            if let Some((j, _)) = sequence.torque(s.time) {
                samples[j].push((s.time, s.positions[j]));
            }
        }))?;
        sim::progress::skip((sequence.duration() - tracker.time()) / p.dt);
        let mut stats = tracker.stats();
        stats.stopped = stop.map(|d| d.to_string());
        Ok(stats)
    };
    let stats = super::scenarios::logged(logs, name, &p.mech, run)?;
    Ok((stats, samples))
}

/// A joint's servo samples as (cycle position in quarters, deflection rad).
fn cycle_curve(
    samples: &[(f64, f64)],
    j: usize,
    start: f64,
    cycle: &LoadCycle,
    posture: &[f64],
) -> Vec<(f64, f64)> {
    samples
        .iter()
        .map(|&(t, q)| ((t - start) / cycle.segment, q - posture[j]))
        .collect()
}

/// The deflection at cycle position s (quarters) of a curve sampled at every level.
fn level_angle(angles: &[f64], s: f64) -> f64 {
    let x = s * LEVELS_PER_QUARTER as f64;
    let i = (x.floor() as usize).min(angles.len() - 2);
    let f = x - i as f64;
    angles[i] * (1.0 - f) + angles[i + 1] * f
}

/// The deflection at cycle position s (quarters) of a curve sampled in time (NaN for a
/// curve of fewer than two samples).
fn timed_angle(curve: &[(f64, f64)], s: f64) -> f64 {
    if curve.len() < 2 {
        return f64::NAN;
    }
    let i = curve
        .partition_point(|&(x, _)| x <= s)
        .clamp(1, curve.len() - 1);
    let ((s0, a0), (s1, a1)) = (curve[i - 1], curve[i]);
    if s1 > s0 {
        a0 + (a1 - a0) * (s - s0) / (s1 - s0)
    } else {
        a0
    }
}

/// The figures of a curve given as the deflection (rad) at each cycle position (quarters)
/// for peak torque T (N m). Positions: +T at 1, back to zero at 2, -T at 3, back to zero at
/// 4, the tail's +3 % at 4.03.
pub fn figures(angle: &dyn Fn(f64) -> f64, peak: f64) -> Figures {
    let lm = LOST_MOTION_LEVEL;
    let mid_plus = 0.5 * (angle(2.0 - lm) + angle(4.0 + lm));
    let mid_minus = 0.5 * (angle(2.0 + lm) + angle(4.0 - lm));
    // The slope (N m/arcmin) between cycle positions a and b.
    let slope = |a: f64, b: f64| {
        peak * (LoadCycle::level(a) - LoadCycle::level(b)).abs()
            / arcmin((angle(a) - angle(b)).abs())
    };
    let (near_zero, near_rated) = (STIFFNESS_ZERO_TO, 1.0 - STIFFNESS_RATED_FROM);
    Figures {
        backlash_arcmin: arcmin((angle(2.0) - angle(4.0)).abs()),
        lost_motion_arcmin: arcmin((mid_plus - mid_minus).abs()),
        stiffness_zero: 0.5 * (slope(2.0 - near_zero, 2.0 - lm) + slope(4.0 - near_zero, 4.0 - lm)),
        stiffness_rated: 0.5 * (slope(1.0 - near_rated, 1.0) + slope(3.0 - near_rated, 3.0)),
        preload_capacity: None,
    }
}

/// The datasheet plot: a panel per joint, torque against deflection, RBR and conventional
/// together; the locked tests in the first row, the servo tests (on their own scale) in
/// the second.
fn datasheet(
    path: &std::path::Path,
    model: &str,
    joints: &[JointLostMotion],
    curves: &[JointCurves],
    removed_line: usize,
) -> Result<(), String> {
    use crate::logs::plot::{Curve, hysteresis};
    let labels = ["RBR", "conventional"];
    let mut panels: Vec<(String, Vec<Curve>)> = Vec::new();
    for (test, offset) in [("locked input", 0), ("servo", 2)] {
        for (j, c) in joints.iter().zip(curves) {
            let figures = |d: &DriveFigures| {
                if offset == 0 {
                    Some(d.locked.backlash_arcmin)
                } else {
                    d.servo.as_ref().map(|f| f.backlash_arcmin)
                }
            };
            let width =
                |d: &DriveFigures| figures(d).map_or("-".to_string(), |b| format!("{b:.3}"));
            panels.push((
                format!(
                    "{} {test}: T = {:.3} N m; backlash {} / {} arcmin",
                    j.joint,
                    j.torque,
                    width(&j.rbr),
                    width(&j.conventional)
                ),
                labels
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| !c.curves[offset + k].is_empty())
                    .map(|(k, label)| Curve {
                        label: format!("{label}, {test}"),
                        colour: k,
                        points: c.curves[offset + k].clone(),
                    })
                    .collect(),
            ));
        }
    }
    hysteresis(
        path,
        &format!(
            "{model} — lost motion at the design posture, RBR against conventional (line {removed_line} removed)"
        ),
        &panels,
        joints.len(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quasi-static curve of a spring `k` (N m/rad) behind a play `b` (rad), the joint
    /// starting mid-play: each branch sits on the flank its last non-zero torque loaded.
    fn spring_behind_play(k: f64, b: f64, peak: f64) -> Vec<f64> {
        let count = (LoadCycle::quarters() * LEVELS_PER_QUARTER as f64).round() as usize;
        let mut side: f64 = 0.0;
        (0..=count)
            .map(|i| {
                let torque = peak * LoadCycle::level(i as f64 / LEVELS_PER_QUARTER as f64);
                if torque != 0.0 {
                    side = torque.signum();
                }
                torque / k + side * b / 2.0
            })
            .collect()
    }

    #[test]
    fn the_figures_of_a_spring_behind_a_play_are_the_play_and_the_spring() {
        let (k, b, peak) = (2.0e4, 3e-4, 50.0);
        let curve = spring_behind_play(k, b, peak);
        let f = figures(&|s| level_angle(&curve, s), peak);
        let per_arcmin = k / arcmin(1.0);
        assert!((f.backlash_arcmin - arcmin(b)).abs() < 1e-9 * arcmin(b));
        let lost = arcmin(b + 2.0 * LOST_MOTION_LEVEL * peak / k);
        assert!((f.lost_motion_arcmin - lost).abs() < 1e-9 * lost);
        assert!((f.stiffness_zero - per_arcmin).abs() < 1e-6 * per_arcmin);
        assert!((f.stiffness_rated - per_arcmin).abs() < 1e-6 * per_arcmin);
        // Without play the width is zero and lost motion only elastic.
        let elastic = spring_behind_play(k, 0.0, peak);
        let f = figures(&|s| level_angle(&elastic, s), peak);
        assert!(f.backlash_arcmin < 1e-12);
        assert!(f.lost_motion_arcmin < lost);
    }

    #[test]
    fn a_curve_sampled_in_time_reads_as_one_sampled_per_level() {
        let (k, b, peak) = (2.0e4, 3e-4, 50.0);
        let curve = spring_behind_play(k, b, peak);
        let timed: Vec<(f64, f64)> = curve
            .iter()
            .enumerate()
            .map(|(i, &a)| (i as f64 / LEVELS_PER_QUARTER as f64, a))
            .collect();
        let a = figures(&|s| level_angle(&curve, s), peak);
        let t = figures(&|s| timed_angle(&timed, s), peak);
        assert!((a.lost_motion_arcmin - t.lost_motion_arcmin).abs() < 1e-9);
        assert!((a.stiffness_rated - t.stiffness_rated).abs() < 1e-6 * a.stiffness_rated);
    }
}
