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

use crate::design::{Design, rows};
use crate::geartrain;
use crate::logs::LogBook;
use crate::mechanism::Mechanism;
use crate::parallel;
use crate::scenario::{
    self, Allocation, Conditions, Divergence, Prepared, RunStats, Sinusoid, Tracker,
};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// The scenarios `rbr simulate` runs one of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Scenario {
    /// Tracking with joint-torque reversals (RBR).
    Reversal,
    /// Motor probes from rest: joint accelerations.
    Accel,
    /// `reversal` with each motor stopping half-way in turn (and `conventional` for the bound).
    Failure,
    /// `reversal` on the drive with one line removed and two-way motors.
    Conventional,
    /// Motor probes with held joints: the structure matrix.
    Structure,
}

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

/// Run `f` with an observer logging run `name` of `mech` into `logs`, if given.
fn logged<T>(
    logs: Option<&LogBook>,
    name: &str,
    mech: &Mechanism,
    f: impl FnOnce(&mut dyn FnMut(&scenario::Sample)) -> T,
) -> T {
    match logs {
        Some(book) => book.run(name, mech, f),
        None => f(&mut |_| {}),
    }
}

/// What the tracking scenarios measured.
#[derive(Clone, Debug, Serialize)]
pub struct Tracking {
    /// The reversal trajectory.
    pub trajectory: Sinusoid,
    /// Its duration, s.
    pub duration: f64,
    /// `reversal`.
    pub reversal: RunStats,
    /// `failure`: per motor, statistics from its failure on.
    pub failures: Option<Vec<RunStats>>,
    /// Per motor: `conventional` on the lines other than that motor's (its failure's bound).
    pub failure_baselines: Option<Vec<RunStats>>,
    /// When the motor fails, s.
    pub failure_time: f64,
    /// `conventional`.
    pub conventional: Option<RunStats>,
    /// Line removed for the conventional baseline (1-based).
    pub removed_line: usize,
    /// Mesh names of the RBR train.
    pub meshes: Vec<String>,
    /// Mesh names of the conventional train.
    pub conventional_meshes: Vec<String>,
}

/// Run `reversal` (forking at half-way into every single-motor `failure` if `failures`,
/// each judged against the conventional drive of the lines that remain) and, if
/// `baseline`, `conventional`, on every core.
pub fn tracking(
    p: &Prepared,
    failures: bool,
    baseline: bool,
    progress: &dyn Fn(&str),
    logs: Option<&LogBook>,
) -> Result<Tracking, Divergence> {
    let (traj, duration) = reversal_trajectory(p);
    let (conv_mech, removed_line) = scenario::conventional(&p.mech);
    let motors = p.mech.train.motors.len();
    let baseline_motor = p
        .mech
        .train
        .motors
        .iter()
        .position(|m| m.line == removed_line)
        .expect("the removed line has a motor");
    let half = duration / 2.0;
    progress(&format!(
        "reversal{}: {duration:.3} s simulated, dt {:.3e} s",
        if baseline { " and conventional" } else { "" },
        p.dt
    ));
    // The conventional drive without motor k's line; the baseline's run is logged.
    let conventional_run = |k: usize, logs: Option<&LogBook>| {
        let m = scenario::without_motor(&p.mech, k);
        let pc = Prepared::like(&m, p);
        logged(logs, "conventional", &m, |observer| {
            let mut tracker = Tracker::new(&pc, traj.clone(), Allocation::Conventional);
            tracker.run(duration, observer).map(|()| tracker.stats())
        })
    };
    // The baseline on a second thread while reversal runs here.
    let (reversal_part, conventional) = std::thread::scope(|s| {
        let conv = s.spawn(|| baseline.then(|| conventional_run(baseline_motor, logs)));
        let reversal = logged(logs, "reversal", &p.mech, |observer| {
            let mut tracker = Tracker::new(p, traj.clone(), Allocation::Redundant);
            tracker.run(half, observer)?;
            let at = tracker.time();
            let forks: Vec<Tracker> = (0..if failures { motors } else { 0 })
                .map(|k| {
                    let mut f = tracker.fork();
                    f.fail_motor(k);
                    f
                })
                .collect();
            tracker.run(duration, observer)?;
            Ok::<_, Divergence>((tracker.stats(), forks, at))
        });
        (reversal, conv.join().expect("conventional run"))
    });
    let (reversal, forks, failure_time) = reversal_part?;
    let conventional = conventional.transpose()?;
    let (failures, failure_baselines) = if failures {
        progress(&format!(
            "failure: {} runs of {:.3} s from t = {failure_time:.3} s, and the conventional drives of the remaining lines",
            forks.len(),
            duration - failure_time
        ));
        enum Job<'a> {
            Failure(usize, Tracker<'a>),
            Conventional(usize),
        }
        let jobs: Vec<Job> = forks
            .into_iter()
            .enumerate()
            .map(|(k, f)| Job::Failure(k, f))
            .chain(
                (0..motors)
                    .filter(|&k| k != baseline_motor)
                    .map(Job::Conventional),
            )
            .collect();
        let runs = parallel(
            jobs.into_iter()
                .map(|job| {
                    let conventional_run = &conventional_run;
                    move || match job {
                        Job::Failure(k, mut f) => {
                            logged(logs, &format!("failure-motor{}", k + 1), &p.mech, |o| {
                                f.run(duration, o).map(|()| f.stats())
                            })
                        }
                        Job::Conventional(k) => conventional_run(k, None),
                    }
                })
                .collect(),
        )
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
        let (failed, mut others) = (runs[..motors].to_vec(), runs[motors..].to_vec().into_iter());
        let bases = (0..motors)
            .map(|k| {
                if k == baseline_motor {
                    conventional
                        .clone()
                        .expect("the baseline runs with the failures")
                } else {
                    others.next().expect("one run per other motor")
                }
            })
            .collect();
        (Some(failed), Some(bases))
    } else {
        (None, None)
    };
    Ok(Tracking {
        trajectory: traj,
        duration,
        reversal,
        failures,
        failure_baselines,
        failure_time,
        conventional,
        removed_line,
        meshes: p.mech.train.meshes.iter().map(|m| m.name.clone()).collect(),
        conventional_meshes: conv_mech
            .train
            .meshes
            .iter()
            .map(|m| m.name.clone())
            .collect(),
    })
}

/// Accelerations and holding torques measured by motor probes.
#[derive(Clone, Debug, Serialize)]
pub struct Probes {
    /// Measured acceleration map G = dqdd/dxi, rows joints, columns motors (rad/s^2 per N m).
    pub g_measured: Vec<Vec<f64>>,
    /// `M_tot^-1 A` with the train's structure matrix, same units.
    pub g_theory: Vec<Vec<f64>>,
    /// Smallest singular value of the measured G (acceleration capacity), rad/s^2 per N m.
    pub capacity_measured: f64,
    /// Same of the theoretical G.
    pub capacity_theory: f64,
    /// Largest per-probe `|measured - theory|_inf / |theory|_inf`.
    pub acceleration_error: f64,
}

fn probes_from(mech: &Mechanism, probes: &[scenario::Probe]) -> Probes {
    let theory = crate::matching::capacity_map(mech);
    let n = mech.arm.dof();
    let mut g = DMatrix::zeros(n, probes.len());
    let mut error = 0.0f64;
    for (k, pr) in probes.iter().enumerate() {
        let acc = DVector::from_column_slice(pr.acceleration.as_deref().expect("free probe"));
        g.set_column(k, &(&acc / pr.torque));
        let th = theory.column(k);
        error = error.max((g.column(k) - th).amax() / th.amax());
    }
    Probes {
        capacity_measured: g.singular_values().min(),
        capacity_theory: theory.singular_values().min(),
        g_measured: rows(&g),
        g_theory: rows(&theory),
        acceleration_error: error,
    }
}

/// Structure matrix measured with held joints.
#[derive(Clone, Debug, Serialize)]
pub struct Structure {
    /// Measured A (rows joints), N m per N m.
    pub measured: Vec<Vec<f64>>,
    /// Designed A.
    pub designed: Vec<Vec<f64>>,
    /// Largest deviation from the designed A: relative on its non-zeros, relative to its
    /// largest element on its zeros.
    pub deviation: f64,
}

/// Deviation of `m` from `d`: relative on non-zeros, relative to the largest |d| on zeros.
fn deviation(m: &DMatrix<f64>, d: &DMatrix<f64>) -> f64 {
    let scale = d.amax();
    m.iter()
        .zip(d.iter())
        .map(|(x, y)| {
            if *y != 0.0 {
                (x - y).abs() / y.abs()
            } else {
                x.abs() / scale
            }
        })
        .fold(0.0, f64::max)
}

/// One probe per motor, on every core, logged as `<scenario>-motor<k>`.
fn probes(
    p: &Prepared,
    held: bool,
    logs: Option<&LogBook>,
) -> Result<Vec<scenario::Probe>, Divergence> {
    let scenario_name = if held { "structure" } else { "accel" };
    let jobs = (0..p.mech.train.motors.len())
        .map(|k| {
            move || {
                logged(
                    logs,
                    &format!("{scenario_name}-motor{}", k + 1),
                    &p.mech,
                    |o| scenario::probe(p, k, held, o),
                )
            }
        })
        .collect();
    parallel(jobs).into_iter().collect()
}

/// The `accel` scenario: one free probe per motor.
pub fn accel(p: &Prepared, logs: Option<&LogBook>) -> Result<Probes, Divergence> {
    Ok(probes_from(&p.mech, &probes(p, false, logs)?))
}

/// The `structure` scenario: one held probe per motor, compared with `designed` (rows).
pub fn structure(
    p: &Prepared,
    designed: &DMatrix<f64>,
    logs: Option<&LogBook>,
) -> Result<Structure, Divergence> {
    let probes = probes(p, true, logs)?;
    let n = p.mech.arm.dof();
    let mut a = DMatrix::zeros(n, probes.len());
    for (k, pr) in probes.iter().enumerate() {
        let h = DVector::from_column_slice(pr.holding_torque.as_deref().expect("held probe"));
        a.set_column(k, &(-h / pr.torque));
    }
    Ok(Structure {
        deviation: deviation(&a, designed),
        measured: rows(&a),
        designed: rows(designed),
    })
}

/// Measured capacity of the design with every ratio scaled.
#[derive(Clone, Debug, Serialize)]
pub struct ScaledCapacity {
    /// Scale of every element of A.
    pub scale: f64,
    /// Measured and theoretical capacity, rad/s^2 per N m.
    pub measured: f64,
    /// Theory.
    pub theory: f64,
}

/// Everything `rbr verify` measured, and its verdicts.
#[derive(Clone, Debug, Serialize)]
pub struct Verification {
    /// Model name.
    pub model: String,
    /// Structure label.
    pub label: String,
    /// Mesh modes with the geometric stiffness, Hz.
    pub geometric_modes: scenario::Modes,
    /// Mesh modes as simulated, Hz.
    pub simulated_modes: scenario::Modes,
    /// Cap on each mesh's own frequency, rad/s (None: geometric stiffness).
    pub frequency_cap: Option<f64>,
    /// Time step, s.
    pub dt: f64,
    /// Controller bandwidth, Hz.
    pub bandwidth: f64,
    /// Backlash of every mesh, m (smallest, largest).
    pub backlash: (f64, f64),
    /// Tracking scenarios.
    pub tracking: Option<Tracking>,
    /// `accel`.
    pub accel: Option<Probes>,
    /// `structure`.
    pub structure: Option<Structure>,
    /// Capacity of the design scaled by 0.7 and 1.4.
    pub scaled: Option<Vec<ScaledCapacity>>,
    /// The gear-aware match the verified design came from (None: the rotor-only match).
    pub gear_match: Option<crate::matching::GearMatch>,
    /// The verdicts.
    pub verdicts: Vec<Verdict>,
    /// Wall time, s.
    pub wall_time: f64,
}

/// Error of a verification: bad input or a diverging run.
#[derive(Debug)]
pub enum VerifyError {
    /// The model cannot be laid out.
    Input(crate::error::InputError),
    /// A run diverged.
    Divergence(Divergence),
}

impl From<Divergence> for VerifyError {
    fn from(d: Divergence) -> Self {
        VerifyError::Divergence(d)
    }
}

/// Verify a design: apply the gear-aware match if the model asks for it, lay out the
/// train, prepare it, run every scenario and judge.
pub fn verify(
    model: &crate::model::Model,
    design: &Design,
    progress: &dyn Fn(&str),
    logs: Option<&LogBook>,
) -> Result<Verification, VerifyError> {
    let start = std::time::Instant::now();
    progress("gear-aware inertia match");
    let (design, gear_match) =
        crate::matching::matched(model, design).map_err(VerifyError::Input)?;
    let design = &design;
    let mech = Mechanism::from_design(model, design).map_err(VerifyError::Input)?;
    let p = Prepared::new(&mech, &Conditions::default());
    progress(&describe(&p));
    let mut v = Verification::new(&p);
    v.gear_match = gear_match;
    v.tracking = Some(tracking(&p, true, true, progress, logs)?);
    progress("accel and structure probes");
    v.accel = Some(accel(&p, logs)?);
    v.structure = Some(structure(&p, &design.a(), logs)?);
    let mut scaled = Vec::new();
    for scale in [0.7, 1.4] {
        progress(&format!("capacity of the design with every ratio x{scale}"));
        let m = Mechanism::from_design(model, &crate::matching::scaled_design(design, scale))
            .map_err(VerifyError::Input)?;
        let probes = accel(&Prepared::like(&m, &p), None)?;
        scaled.push(ScaledCapacity {
            scale,
            measured: probes.capacity_measured,
            theory: probes.capacity_theory,
        });
    }
    v.scaled = Some(scaled);
    v.verdicts = verdicts(&v, &p);
    v.wall_time = start.elapsed().as_secs_f64();
    Ok(v)
}

/// Run one named scenario on a mechanism (as read from its URDF) and judge what it can
/// show. `structure` compares with the train's own structure matrix (the file carries no
/// design); `failure` also runs `conventional` for its bound.
pub fn simulate(
    mech: &Mechanism,
    scenario: Scenario,
    progress: &dyn Fn(&str),
    logs: Option<&LogBook>,
) -> Result<Verification, Divergence> {
    let start = std::time::Instant::now();
    let p = Prepared::new(mech, &Conditions::default());
    progress(&describe(&p));
    let mut v = Verification::new(&p);
    match scenario {
        Scenario::Reversal => v.tracking = Some(tracking(&p, false, false, progress, logs)?),
        Scenario::Failure => v.tracking = Some(tracking(&p, true, true, progress, logs)?),
        Scenario::Conventional => v.tracking = Some(tracking(&p, false, true, progress, logs)?),
        Scenario::Accel => v.accel = Some(accel(&p, logs)?),
        Scenario::Structure => {
            let a = geartrain::structure_matrix(&mech.arm, &mech.posture, &mech.train)
                .expect("analysed train");
            v.structure = Some(structure(&p, &a, logs)?);
        }
    }
    v.verdicts = verdicts(&v, &p);
    v.wall_time = start.elapsed().as_secs_f64();
    Ok(v)
}

/// One line on a prepared mechanism: size, mesh modes, time step.
fn describe(p: &Prepared) -> String {
    let mech = &p.mech;
    format!(
        "{}: {} gears, {} meshes; lowest mesh mode {:.1} Hz geometric, {:.1} Hz simulated; stiffest {:.0} Hz -> dt {:.3e} s",
        mech.name,
        mech.train.gears.len(),
        mech.train.meshes.len(),
        p.geometric.lowest,
        p.simulated.lowest,
        p.simulated.stiffest,
        p.dt
    )
}

impl Verification {
    /// The prepared mechanism's facts, no scenario run yet.
    fn new(p: &Prepared) -> Verification {
        let mech = &p.mech;
        let backlash = mech
            .train
            .meshes
            .iter()
            .map(|m| m.backlash)
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), b| {
                (lo.min(b), hi.max(b))
            });
        Verification {
            model: mech.name.clone(),
            label: mech.structure.clone(),
            geometric_modes: p.geometric,
            simulated_modes: p.simulated,
            frequency_cap: p.frequency_cap,
            dt: p.dt,
            bandwidth: p.conditions.bandwidth,
            backlash,
            tracking: None,
            accel: None,
            structure: None,
            scaled: None,
            gear_match: None,
            verdicts: Vec::new(),
            wall_time: 0.0,
        }
    }

    /// Whether every verdict holds.
    pub fn passed(&self) -> bool {
        self.verdicts.iter().all(|v| v.pass)
    }
}

fn list(names: &[String], counts: impl Fn(usize) -> bool) -> String {
    let picked: Vec<&str> = (0..names.len())
        .filter(|&i| counts(i))
        .map(|i| names[i].as_str())
        .collect();
    if picked.is_empty() {
        "none".into()
    } else {
        picked.join(", ")
    }
}

/// Meshes that lost contact or reversed force in a run.
fn backlash_meshes(names: &[String], s: &RunStats) -> String {
    list(names, |i| s.contact_losses[i] + s.force_reversals[i] > 0)
}

/// The verdicts of a verification (those its scenarios support).
fn verdicts(v: &Verification, p: &Prepared) -> Vec<Verdict> {
    let mut out = Vec::new();
    let mut verdict = |name: &str, pass: bool, figure: f64, bound: f64, detail: String| {
        out.push(Verdict {
            name: name.into(),
            pass,
            figure,
            bound,
            detail,
        });
    };
    let ratio = v.simulated_modes.lowest / v.bandwidth;
    verdict(
        "mesh modes above the bandwidth",
        ratio >= p.conditions.mode_margin * (1.0 - 1e-9),
        ratio,
        p.conditions.mode_margin,
        format!(
            "lowest mesh mode / controller bandwidth: {:.1} Hz / {:.1} Hz (geometric stiffness: lowest {:.1} Hz, stiffest {:.0} Hz; simulated stiffest {:.0} Hz, dt {:.3e} s = 1/{:.0} of its period)",
            v.simulated_modes.lowest,
            v.bandwidth,
            v.geometric_modes.lowest,
            v.geometric_modes.stiffest,
            v.simulated_modes.stiffest,
            v.dt,
            p.conditions.steps_per_period
        ),
    );
    if let Some(t) = &v.tracking {
        let r = &t.reversal;
        verdict(
            "reversal uses the torque range",
            r.peak_torque_fraction >= 0.5,
            r.peak_torque_fraction,
            0.5,
            format!(
                "largest motor command / limit in reversal (amplitude {:.4} rad, {:?} Hz, {:.3} s)",
                t.trajectory.amplitude[0], t.trajectory.frequency, t.duration
            ),
        );
        let events: usize =
            r.contact_losses.iter().sum::<usize>() + r.force_reversals.iter().sum::<usize>();
        let fewest_reversals = r.torque_reversals.iter().copied().min().unwrap_or(0);
        let min_force = r.min_force.iter().copied().fold(f64::INFINITY, f64::min);
        verdict(
            "backlash-free",
            events == 0 && fewest_reversals >= 4,
            events as f64,
            0.0,
            format!(
                "contact losses + force reversals over {} meshes in reversal (joint torque reversals {:?}, at least 4 each; smallest mesh force {:.3} N; backlash {:.1}-{:.1} um; largest error {:.3e} rad)",
                r.contact_losses.len(),
                r.torque_reversals,
                min_force,
                v.backlash.0 * 1e6,
                v.backlash.1 * 1e6,
                r.max_error
            ),
        );
        if let Some(c) = &t.conventional {
            let conv_losing = c.contact_losses.iter().filter(|&&x| x > 0).count();
            verdict(
                "baseline loses contact",
                conv_losing > 0 && c.torque_reversals.iter().all(|&x| x > 0),
                conv_losing as f64,
                1.0,
                format!(
                    "meshes losing contact in conventional (line {} removed; joint torque reversals {:?}): {}",
                    t.removed_line,
                    c.torque_reversals,
                    backlash_meshes(&t.conventional_meshes, c)
                ),
            );
            let error_ratio = c.max_error / r.max_error;
            verdict(
                "baseline error / RBR error",
                error_ratio >= 5.0,
                error_ratio,
                5.0,
                format!(
                    "largest tracking error: conventional {:.3e} rad, RBR {:.3e} rad (rms {:.3e} / {:.3e})",
                    c.max_error, r.max_error, c.rms_error, r.rms_error
                ),
            );
            if let (Some(failures), Some(bases)) = (&t.failures, &t.failure_baselines) {
                // Worst ratio of a failure's error to its conventional drive's.
                let ratio = |k: usize| failures[k].max_error / bases[k].max_error;
                let worst = (0..failures.len())
                    .max_by(|&x, &y| ratio(x).total_cmp(&ratio(y)))
                    .expect("motors");
                verdict(
                    "fail-safe",
                    ratio(worst) <= FAIL_SAFE_FACTOR,
                    ratio(worst),
                    FAIL_SAFE_FACTOR,
                    format!(
                        "largest tracking error after a single motor stops at t = {:.3} s over that of the conventional drive of the remaining lines (the figure is motor {}'s); meshes then in backlash: {}",
                        t.failure_time,
                        worst + 1,
                        failures
                            .iter()
                            .zip(bases)
                            .enumerate()
                            .map(|(k, (f, b))| format!(
                                "motor {} fails: error {:.3e} rad (conventional drive of the other lines: {:.3e} rad), {} saturated updates, peak command {:.2} of the limit; in backlash: {}",
                                k + 1, f.max_error, b.max_error, f.saturated, f.peak_torque_fraction, backlash_meshes(&t.meshes, f)
                            ))
                            .collect::<Vec<_>>()
                            .join("; ")
                    ),
                );
            }
        }
    }
    if let Some(s) = &v.structure {
        verdict(
            "structure matrix",
            s.deviation <= 0.01,
            s.deviation,
            0.01,
            "largest deviation of the measured A (held joints, motor probes) from the designed A, relative".into(),
        );
    }
    if let Some(a) = &v.accel {
        verdict(
            "acceleration",
            a.acceleration_error <= 0.01,
            a.acceleration_error,
            0.01,
            format!(
                "largest |measured - M_tot^-1 A xi| / |M_tot^-1 A xi| over the accel probes; capacity (smallest singular value of G) {:.3} measured, {:.3} theory, rad/s^2 per N m",
                a.capacity_measured, a.capacity_theory
            ),
        );
        if let Some(scaled) = &v.scaled {
            let best = scaled.iter().map(|s| s.measured).fold(0.0, f64::max);
            verdict(
                "acceleration capacity",
                a.capacity_measured >= best,
                a.capacity_measured / best,
                1.0,
                format!(
                    "measured capacity of the design / best of its scalings: {:.3} vs {} rad/s^2 per N m (theory {:.3} vs {})",
                    a.capacity_measured,
                    scaled
                        .iter()
                        .map(|s| format!("x{}: {:.3}", s.scale, s.measured))
                        .collect::<Vec<_>>()
                        .join(", "),
                    a.capacity_theory,
                    scaled
                        .iter()
                        .map(|s| format!("{:.3}", s.theory))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            );
        }
    }
    out
}

/// After a failure the RBR drive is a conventional one with backlash, plus the failed
/// line's gears rattling in their backlash: its error may be up to this multiple of that of
/// the conventional drive of the remaining lines.
const FAIL_SAFE_FACTOR: f64 = 2.0;
