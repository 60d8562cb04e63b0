//! The scenarios' runs: the reversal trajectory, tracking runs (with forks for the motor
//! failures), and the motor probes that measure the acceleration map and the structure
//! matrix.

use super::verdicts::REVERSALS_REQUIRED;
use crate::design::rows;
use crate::logs::LogBook;
use crate::parallel;
use crate::sim::{
    self, Allocation, Baseline, Divergence, Prepared, RigidPreview, RunStats, Sinusoid, Tracker,
};
use crate::train::mechanism::Mechanism;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use std::f64::consts::PI;

/// Ramp-in of the reversal trajectory, in periods of `f_0`: the controller's bandwidth
/// sets how fast the arm may be started.
const REVERSAL_RAMP_PERIODS: f64 = 1.0;
/// Largest motor command of the reversal trajectory relative to its limit (rigid model):
/// room left for the feedback and the preload.
pub const REVERSAL_TORQUE: f64 = 0.6;
/// Periods of `f_0` after the ramp: a torque swinging about a gravity offset changes sign
/// twice a period, so 3.25 periods leave room over [`REVERSALS_REQUIRED`].
const REVERSAL_PERIODS: f64 = 3.25;
/// Inertial torque swing asked of each joint, first try, as a multiple of the torque
/// holding it against gravity (above 1 its torque changes sign).
const GRAVITY_SWING: f64 = 1.5;

/// How the `reversal` trajectory was chosen for a mechanism: conditions of every tracking
/// run, not findings.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct ReversalPlan {
    /// `q_j = q*_j + a_j h(t) sin(2 pi f_j t)`: `f_j = f_0 (1 + 0.2 (j-1))`, `f_0` the
    /// controller bandwidth; `a_j = s + k_j |g_j| / (M_tot,jj w_j^2)` (an inertial swing of
    /// `k_j` times joint j's gravity torque `g_j`, plus a common `s` bisected so that the
    /// largest motor command of the rigid model is [`REVERSAL_TORQUE`] of its limit),
    /// each within the joint's URDF range.
    pub trajectory: Sinusoid,
    /// Ramp ([`REVERSAL_RAMP_PERIODS`] periods of `f_0`) plus [`REVERSAL_PERIODS`] periods
    /// of `f_0`, s.
    pub duration: f64,
    /// Torque gravity exerts on each joint at the design posture, N m.
    pub gravity_torque: Vec<f64>,
    /// The rigid model along the trajectory: peak command, joint torque reversals.
    pub preview: RigidPreview,
    /// Why some joint's torque does not reverse [`REVERSALS_REQUIRED`] times within the
    /// motors' limits (None: every joint's does).
    pub shortfall: Option<String>,
}

/// The `reversal` trajectory for a prepared mechanism: every joint's torque reversing at
/// least [`REVERSALS_REQUIRED`] times on the rigid model, gravity included, where the
/// motors' limits and the joints' ranges allow it.
pub fn reversal_plan(p: &Prepared) -> ReversalPlan {
    let mech = &p.mech;
    let n = mech.arm.dof();
    let f0 = p.conditions.bandwidth;
    let frequency: Vec<f64> = (0..n).map(|j| f0 * (1.0 + 0.2 * j as f64)).collect();
    let ramp = REVERSAL_RAMP_PERIODS / f0;
    let duration = ramp + REVERSAL_PERIODS / f0;
    let q = &mech.posture;
    let gravity = crate::train::mechanism::gravity_torques(mech, q, &p.conditions.gravity);
    let m_tot = crate::train::total_inertia(&mech.arm, q, &mech.train).expect("analysed train");
    // Room to the nearer URDF limit (no limit where lower >= upper, as URDFs write
    // continuous joints).
    let room: Vec<f64> = mech
        .arm
        .joints
        .iter()
        .zip(q)
        .map(|(j, &x)| {
            let [lower, upper, ..] = j.limit;
            if lower < upper {
                (x - lower).min(upper - x).max(0.0)
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let mut swing = vec![GRAVITY_SWING; n];
    let mut chosen = None;
    for _attempt in 0..4 {
        let base: Vec<f64> = (0..n)
            .map(|j| {
                let w = 2.0 * PI * frequency[j];
                swing[j] * gravity[j].abs() / (m_tot[(j, j)] * w * w)
            })
            .collect();
        let with = |scale: f64, s: f64| Sinusoid {
            amplitude: (0..n).map(|j| (scale * base[j] + s).min(room[j])).collect(),
            frequency: frequency.clone(),
            ramp,
        };
        let peak = |t: &Sinusoid| sim::rigid_preview(p, t, duration).peak_command;
        // The gravity swings alone may ask too much: then scale them down to fit.
        let traj = if peak(&with(1.0, 0.0)) >= REVERSAL_TORQUE {
            let scale = bisect(|x| peak(&with(x, 0.0)) < REVERSAL_TORQUE);
            with(scale, 0.0)
        } else {
            with(1.0, bisect(|s| peak(&with(1.0, s)) < REVERSAL_TORQUE))
        };
        let preview = sim::rigid_preview(p, &traj, duration);
        let lacking: Vec<usize> = (0..n)
            .filter(|&j| preview.torque_reversals[j] < REVERSALS_REQUIRED)
            .collect();
        let done = lacking.is_empty();
        for &j in &lacking {
            swing[j] *= 2.0;
        }
        chosen = Some((traj, preview, lacking));
        if done {
            break;
        }
    }
    let (trajectory, preview, lacking) = chosen.expect("one attempt");
    // Even at rest the motors may not hold the arm: the preload ring alone can exceed
    // their limits when one motor's share of the null vector is small.
    let at_rest = sim::rigid_preview(p, &Sinusoid::hold(n), duration).peak_command;
    let overload = (at_rest > 1.0).then(|| {
        let a = crate::train::structure_matrix(&mech.arm, q, &mech.train).expect("analysed train");
        let direction: Vec<i8> = mech.train.motors.iter().map(|m| m.direction).collect();
        let xi0 = crate::design::null_vector(&a, &direction);
        let k = xi0.iamin();
        format!(
            "the motors cannot hold the arm at its posture: at rest the rigid model commands {:.2} of a motor's limit (gravity held, every motor at its preload); motor {}'s share of the null vector is {:.4} of the largest, so keeping it at its preload takes a preload ring {:.0} times its preload on the others; ",
            at_rest,
            k + 1,
            xi0[k].abs() / xi0.amax(),
            xi0.amax() / xi0[k].abs()
        )
    });
    let shortfall = (!lacking.is_empty()).then(|| {
        overload.clone().unwrap_or_default()
            + &lacking
            .iter()
            .map(|&j| {
                format!(
                    "joint `{}` reverses its torque {} times (at least {REVERSALS_REQUIRED} needed): holding it against gravity takes {:.3} N m, and within {:.0} % of the motors' limits{} (amplitude {:.4} rad at {:.2} Hz) its torque ranges over [{:.3}, {:.3}] N m",
                    mech.arm.joints[j].name,
                    preview.torque_reversals[j],
                    gravity[j].abs(),
                    REVERSAL_TORQUE * 100.0,
                    if trajectory.amplitude[j] >= room[j] { " and the joint's range" } else { "" },
                    trajectory.amplitude[j],
                    trajectory.frequency[j],
                    preview.torque_range[j].0,
                    preview.torque_range[j].1
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    });
    ReversalPlan {
        trajectory,
        duration,
        gravity_torque: gravity.iter().copied().collect(),
        preview,
        shortfall,
    }
}

/// The largest x in [0, 1] (to 1e-9) for which `ok(x)` holds, `ok` monotone; 0 if none.
fn bisect(ok: impl Fn(f64) -> bool) -> f64 {
    if ok(1.0) {
        return 1.0;
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    // 2^-16: the scale to 1.5e-5 of its range.
    for _ in 0..16 {
        let mid = 0.5 * (lo + hi);
        if ok(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Run `f` with an observer logging run `name` of `mech` into `logs`, if given.
pub(super) fn logged<T>(
    logs: Option<&LogBook>,
    name: &str,
    mech: &Mechanism,
    f: impl FnOnce(&mut dyn FnMut(&sim::Sample)) -> T,
) -> T {
    match logs {
        Some(book) => book.run(name, mech, f),
        None => f(&mut |_| {}),
    }
}

/// What the tracking scenarios measured.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Tracking {
    /// The reversal trajectory and how it was chosen.
    pub plan: ReversalPlan,
    /// `reversal`.
    pub reversal: RunStats,
    /// `failure`: per motor, statistics from its failure on.
    pub failures: Option<Vec<RunStats>>,
    /// Per motor: `conventional` on the lines other than that motor's, statistics over the
    /// same window (from the failure on): its failure's bound.
    pub failure_baselines: Option<Vec<RunStats>>,
    /// When the motor fails, s.
    pub failure_time: f64,
    /// `conventional`.
    pub conventional: Option<RunStats>,
    /// `conventional` with every backlash removed: how well the conventional drive would
    /// track without backlash, the backlash-cost verdict's `E_0` (None where the plant has
    /// no backlash: `conventional` is then that run).
    pub conventional_without_backlash: Option<RunStats>,
    /// Line removed for the conventional baseline (1-based).
    pub removed_line: usize,
    /// Where the baseline's first-stage ratios come from, in words (its own inertia match,
    /// the RBR drive's ratios, or the train of a `conventional.urdf`); None without a
    /// conventional run.
    pub baseline_ratios: Option<String>,
    /// Mesh names of the RBR train.
    pub meshes: Vec<String>,
    /// Mesh names of the conventional train.
    pub conventional_meshes: Vec<String>,
    /// Transmission line of each mesh of the RBR train.
    pub mesh_lines: Vec<usize>,
    /// Transmission line of each mesh of the conventional train.
    pub conventional_mesh_lines: Vec<usize>,
}

/// Run `reversal` (forking at half-way into every single-motor `failure` if `failures`,
/// each judged against the conventional drive of the lines that remain) and, with a
/// `baseline`, `conventional` on it, on every core.
pub fn tracking(
    p: &Prepared,
    failures: bool,
    baseline: Option<&Baseline>,
    progress: &dyn Fn(&str),
    logs: Option<&LogBook>,
) -> Result<Tracking, Divergence> {
    tracking_on(p, reversal_plan(p), failures, baseline, progress, logs)
}

/// Time steps of the runs [`tracking`] makes for a trajectory of `duration` (s): reversal,
/// the baseline (with and without backlash), and for each motor its failure's second half
/// and the conventional drive of the other lines (the baseline's own run reused for its
/// motor where the baseline is that drive).
pub fn tracking_steps(
    p: &Prepared,
    duration: f64,
    failures: bool,
    baseline: Option<&Baseline>,
) -> f64 {
    let motors = p.mech.train.motors.len() as f64;
    let reused = baseline.is_some_and(|b| b.is_rbr_without_line(p));
    let runs = 1.0
        + f64::from(u8::from(baseline.is_some()))
            * if p.conditions.faults.has_backlash() {
                2.0
            } else {
                1.0
            }
        + if failures {
            motors * 0.5 + motors - f64::from(u8::from(reused))
        } else {
            0.0
        };
    runs * duration / p.dt
}

/// [`tracking`] on a reversal plan already made.
pub fn tracking_on(
    p: &Prepared,
    plan: ReversalPlan,
    failures: bool,
    baseline: Option<&Baseline>,
    progress: &dyn Fn(&str),
    logs: Option<&LogBook>,
) -> Result<Tracking, Divergence> {
    let (traj, duration) = (plan.trajectory.clone(), plan.duration);
    // Without a baseline, the line it would leave out, for the mesh names.
    let (conv_mech, removed_line) = match baseline {
        Some(b) => (b.mech.clone(), b.removed_line),
        None => sim::conventional(&p.mech),
    };
    let motors = p.mech.train.motors.len();
    // The baseline's run from half-way is also the bound of its motor's failure where the
    // baseline is that drive (the RBR drive's ratios).
    let reused = baseline
        .filter(|b| b.is_rbr_without_line(p))
        .map(|b| b.removed_motor(&p.mech));
    let half = duration / 2.0;
    let planned = tracking_steps(p, duration, failures, baseline);
    sim::progress::plan(planned);
    let taken_before = sim::progress::steps().0;
    progress(&format!(
        "reversal{}: {duration:.3} s simulated, dt {:.3e} s",
        if baseline.is_some() {
            " and conventional"
        } else {
            ""
        },
        p.dt
    ));
    // A conventional drive, its statistics over the whole run and from half-way (the
    // failures' window); the baseline's run is logged.
    let conventional_run = |pc: Prepared, logs: Option<&LogBook>| {
        logged(logs, "conventional", &pc.mech, |observer| {
            let mut tracker = Tracker::new(&pc, traj.clone(), Allocation::Conventional);
            let mut first = tracker.stats();
            first.stopped =
                Divergence::recorded(tracker.run(half, observer))?.map(|d| d.to_string());
            if first.stopped.is_none() {
                first = tracker.stats();
                tracker.restart_stats();
            }
            let stop = if first.stopped.is_none() {
                Divergence::recorded(tracker.run(duration, observer))?
            } else {
                None
            };
            let mut late = tracker.stats();
            late.stopped = stop.map(|d| d.to_string());
            if first.stopped.is_some() {
                // Stopped before half-way: no window after it.
                return Ok::<_, Divergence>((first.clone(), first));
            }
            Ok::<_, Divergence>((first.then(&late), late))
        })
    };
    // The conventional drive without backlash, unless the plant has none.
    let without_backlash = baseline.is_some() && p.conditions.faults.has_backlash();
    // The baselines on other threads while reversal runs here.
    let (reversal_part, conventional, conventional_without_backlash) = std::thread::scope(|s| {
        let conv = s.spawn(|| baseline.map(|b| conventional_run(b.prepared(p), logs)));
        let clean = s.spawn(|| {
            baseline
                .filter(|_| without_backlash)
                .map(|b| conventional_without_backlash(p, b, &traj, duration))
        });
        let reversal = logged(logs, "reversal", &p.controlled_mech(), |observer| {
            // A run that stops (diverges) keeps what it counted up to the stop.
            let mut tracker = Tracker::new(p, traj.clone(), Allocation::Redundant);
            let mut stop = Divergence::recorded(tracker.run(half, observer))?;
            let at = tracker.time();
            let forks: Vec<Tracker> = (0..if failures && stop.is_none() {
                motors
            } else {
                0
            })
                .map(|k| {
                    let mut f = tracker.fork();
                    f.fail_motor(k);
                    f
                })
                .collect();
            if stop.is_none() {
                stop = Divergence::recorded(tracker.run(duration, observer))?;
            }
            let mut stats = tracker.stats();
            stats.stopped = stop.map(|d| d.to_string());
            Ok::<_, Divergence>((stats, forks, at))
        });
        (
            reversal,
            conv.join().expect("conventional run"),
            clean.join().expect("conventional run without backlash"),
        )
    });
    let (reversal, forks, failure_time) = reversal_part?;
    let conventional_without_backlash = conventional_without_backlash.transpose()?;
    let conventional = conventional.transpose()?;
    let (conventional, conventional_late) = conventional.unzip();
    let (failures, failure_baselines) = if failures && !forks.is_empty() {
        progress(&format!(
            "failure: {} runs of {:.3} s from t = {failure_time:.3} s, and the conventional drives of the remaining lines",
            forks.len(),
            duration - failure_time
        ));
        let (failed, bases) = failure_runs(
            p,
            forks,
            duration,
            reused.zip(conventional_late.as_ref()),
            &conventional_run,
            logs,
        )?;
        (Some(failed), Some(bases))
    } else {
        (None, None)
    };
    // Runs that stopped early (and the failures a reversal stopped before half-way never
    // forked) leave planned steps untaken: count them as done.
    let taken = (sim::progress::steps().0 - taken_before) as f64;
    sim::progress::skip(planned - taken);
    Ok(Tracking {
        plan,
        reversal,
        failures,
        failure_baselines,
        failure_time,
        conventional,
        conventional_without_backlash,
        removed_line,
        baseline_ratios: baseline.map(|b| b.ratios.clone()),
        meshes: p.mech.train.meshes.iter().map(|m| m.name.clone()).collect(),
        conventional_meshes: conv_mech
            .train
            .meshes
            .iter()
            .map(|m| m.name.clone())
            .collect(),
        mesh_lines: p.mech.train.meshes.iter().map(|m| m.line).collect(),
        conventional_mesh_lines: conv_mech.train.meshes.iter().map(|m| m.line).collect(),
    })
}

/// `conventional` with every backlash removed, over the whole trajectory (not logged; a
/// run that stops keeps what it counted up to the stop).
fn conventional_without_backlash(
    p: &Prepared,
    baseline: &Baseline,
    trajectory: &Sinusoid,
    duration: f64,
) -> Result<RunStats, Divergence> {
    sim::track_recorded(
        &baseline.without_backlash().prepared(p),
        trajectory.clone(),
        Allocation::Conventional,
        duration,
    )
}

/// Every forked failure run to the end, and the conventional drive of the lines that remain
/// after each motor's failure over the same window (`reused`: a motor whose such run is
/// already at hand, the baseline's), on every core.
fn failure_runs(
    p: &Prepared,
    forks: Vec<Tracker>,
    duration: f64,
    reused: Option<(usize, &RunStats)>,
    conventional_run: &(
         dyn Fn(Prepared, Option<&LogBook>) -> Result<(RunStats, RunStats), Divergence> + Sync
     ),
    logs: Option<&LogBook>,
) -> Result<(Vec<RunStats>, Vec<RunStats>), Divergence> {
    let motors = p.mech.train.motors.len();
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
                .filter(|&k| reused.is_none_or(|(r, _)| k != r))
                .map(Job::Conventional),
        )
        .collect();
    let runs = parallel(
        jobs.into_iter()
            .map(|job| {
                let conventional_run = &conventional_run;
                move || match job {
                    Job::Failure(k, mut f) => {
                        logged(
                            logs,
                            &format!("failure-motor{}", k + 1),
                            &p.controlled_mech(),
                            |o| {
                                // A run that stops keeps what it counted up to the stop.
                                let stop = Divergence::recorded(f.run(duration, o))?;
                                let mut stats = f.stats();
                                stats.stopped = stop.map(|d| d.to_string());
                                Ok(stats)
                            },
                        )
                    }
                    Job::Conventional(k) => {
                        conventional_run(p.derived(sim::without_motor(&p.mech, k)), None)
                            .map(|(_, late)| late)
                    }
                }
            })
            .collect(),
    )
    .into_iter()
    .collect::<Result<Vec<_>, _>>()?;
    let (failed, mut others) = (runs[..motors].to_vec(), runs[motors..].to_vec().into_iter());
    let bases = (0..motors)
        .map(|k| {
            if let Some((r, run)) = reused
                && r == k
            {
                run.clone()
            } else {
                others.next().expect("one run per other motor")
            }
        })
        .collect();
    Ok((failed, bases))
}

/// Accelerations and holding torques measured by motor probes.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Probes {
    /// Measured acceleration map G = dqdd/dxi, rows joints, columns motors (rad/s^2 per N m).
    pub g_measured: Vec<Vec<f64>>,
    /// `M_tot^-1 A` with the train's structure matrix, same units.
    pub g_theory: Vec<Vec<f64>>,
    /// Smallest singular value of the measured G (acceleration capacity), rad/s^2 per N m.
    pub capacity_measured: f64,
    /// Same of the theoretical G.
    pub capacity_theory: f64,
    /// How the motors hold the arm at rest at the design posture (the probes' start).
    pub holding: crate::train::matching::Holding,
    /// Usable capacity ([`usable`](crate::train::matching::usable)) of the measured G,
    /// rad/s^2 (negative: the motors cannot hold the arm). Whether the probes measured
    /// anything at all is [`Probes::usable`]'s to say: read it through that.
    pub usable_measured: f64,
    /// Same of the theoretical capacity.
    pub usable_theory: f64,
    /// Largest per-probe `|measured - theory|_inf / |theory|_inf`.
    pub acceleration_error: f64,
    /// Per probe (motor): time step, steps, simulated and wall time.
    pub timing: Vec<sim::RunTiming>,
}

impl Probes {
    /// The usable capacity the probes measured, rad/s^2 (negative: the drive cannot hold
    /// the arm), or why they measured none. A free probe starts from rest with the motors
    /// holding the arm; where they cannot (holding above 1 of a limit) the arm falls, and
    /// what the probe fits is the fall, not the drive's response to its torque.
    pub fn usable(&self) -> Result<f64, String> {
        if self.holding.fraction > 1.0 {
            Err(format!(
                "its motors cannot hold the arm at rest: holding takes {:.2} of a limit (usable capacity in theory {:.1} rad/s^2); started from rest, its accel probes saw the arm fall ({:.0} x off M_tot^-1 A xi)",
                self.holding.fraction, self.usable_theory, self.acceleration_error
            ))
        } else if !self.usable_measured.is_finite() {
            Err("its accel probes gave no finite accelerations".into())
        } else {
            Ok(self.usable_measured)
        }
    }
}

fn probes_from(mech: &Mechanism, probes: &[sim::Probe]) -> Probes {
    let theory = crate::train::matching::capacity_map(mech);
    let n = mech.arm.dof();
    let mut g = DMatrix::zeros(n, probes.len());
    let mut error = 0.0f64;
    for (k, pr) in probes.iter().enumerate() {
        let acc = DVector::from_column_slice(pr.acceleration.as_deref().expect("free probe"));
        g.set_column(k, &(&acc / pr.torque));
        let th = theory.column(k);
        error = error.max((g.column(k) - th).amax() / th.amax());
    }
    let holding = crate::train::matching::holding(mech);
    let (measured, theory_capacity) = (g.singular_values().min(), theory.singular_values().min());
    Probes {
        usable_measured: crate::train::matching::usable(mech, &g),
        usable_theory: crate::train::matching::usable(mech, &theory),
        holding,
        capacity_measured: measured,
        capacity_theory: theory_capacity,
        g_measured: rows(&g),
        g_theory: rows(&theory),
        acceleration_error: error,
        timing: probes.iter().map(|p| p.timing.clone()).collect(),
    }
}

/// Structure matrix measured with held joints.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Structure {
    /// Measured A (rows joints), N m per N m.
    pub measured: Vec<Vec<f64>>,
    /// Designed A.
    pub designed: Vec<Vec<f64>>,
    /// Largest deviation from the designed A, per column (one motor's probe): the largest
    /// difference over the column's largest element.
    pub deviation: f64,
    /// Per probe (motor): time step, steps, simulated and wall time.
    pub timing: Vec<sim::RunTiming>,
    /// How the joints were held.
    pub hold: sim::Hold,
}

/// Deviation of `m` from `d` per column, as the accel probes' error is measured: a probe
/// of motor k measures column k, and its error is a fraction of that column's size (the
/// cross-talk of a column's large elements into its small ones through the held arm).
fn deviation(m: &DMatrix<f64>, d: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .zip(d.column_iter())
        .map(|(x, y)| (x - y).amax() / y.amax())
        .fold(0.0, f64::max)
}

/// One probe per motor, on every core, logged as `<scenario>-motor<k>`.
fn probes(
    p: &Prepared,
    hold: Option<&sim::Hold>,
    logs: Option<&LogBook>,
) -> Result<Vec<sim::Probe>, Divergence> {
    let scenario_name = if hold.is_some() { "structure" } else { "accel" };
    let motors = p.mech.train.motors.len();
    sim::progress::plan(motors as f64 * sim::probe_steps(p, hold));
    let jobs = (0..motors)
        .map(|k| {
            move || {
                logged(
                    logs,
                    &format!("{scenario_name}-motor{}", k + 1),
                    &p.controlled_mech(),
                    |o| sim::probe(p, k, hold, o),
                )
            }
        })
        .collect();
    parallel(jobs).into_iter().collect()
}

/// The `accel` scenario: one free probe per motor.
pub fn accel(p: &Prepared, logs: Option<&LogBook>) -> Result<Probes, Divergence> {
    Ok(probes_from(&p.controlled_mech(), &probes(p, None, logs)?))
}

/// The `structure` scenario: one held probe per motor, compared with `designed` (rows).
pub fn structure(
    p: &Prepared,
    designed: &DMatrix<f64>,
    logs: Option<&LogBook>,
) -> Result<Structure, Divergence> {
    let hold = sim::Hold::new(p);
    let probes = probes(p, Some(&hold), logs)?;
    let n = p.mech.arm.dof();
    let mut a = DMatrix::zeros(n, probes.len());
    for (k, pr) in probes.iter().enumerate() {
        let h = DVector::from_column_slice(pr.holding_torque.as_deref().expect("held probe"));
        a.set_column(k, &(-h / pr.torque));
    }
    Ok(Structure {
        timing: probes.iter().map(|p| p.timing.clone()).collect(),
        deviation: deviation(&a, designed),
        measured: rows(&a),
        designed: rows(designed),
        hold,
    })
}
