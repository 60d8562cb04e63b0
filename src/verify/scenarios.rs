//! The scenarios' runs: the reversal trajectory, tracking runs (with forks for the motor
//! failures), and the motor probes that measure the acceleration map and the structure
//! matrix.

use crate::design::rows;
use crate::logs::LogBook;
use crate::parallel;
use crate::sim::{self, Allocation, Divergence, Prepared, RunStats, Sinusoid, Tracker};
use crate::train::mechanism::Mechanism;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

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
        if sim::rigid_peak_command(p, &with(mid), duration) < REVERSAL_TORQUE {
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
    f: impl FnOnce(&mut dyn FnMut(&sim::Sample)) -> T,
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
    /// Transmission line of each mesh of the RBR train.
    pub mesh_lines: Vec<usize>,
    /// Transmission line of each mesh of the conventional train.
    pub conventional_mesh_lines: Vec<usize>,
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
    let (conv_mech, removed_line) = sim::conventional(&p.mech);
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
        let m = sim::without_motor(&p.mech, k);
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
        let (failed, bases) = failure_runs(
            p,
            forks,
            duration,
            baseline_motor,
            conventional.as_ref(),
            &conventional_run,
            logs,
        )?;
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
        mesh_lines: p.mech.train.meshes.iter().map(|m| m.line).collect(),
        conventional_mesh_lines: conv_mech.train.meshes.iter().map(|m| m.line).collect(),
    })
}

/// Every forked failure run to the end, and the conventional drive of the lines that remain
/// after each motor's failure (the baseline's own run reused for its motor), on every core.
fn failure_runs(
    p: &Prepared,
    forks: Vec<Tracker>,
    duration: f64,
    baseline_motor: usize,
    conventional: Option<&RunStats>,
    conventional_run: &(dyn Fn(usize, Option<&LogBook>) -> Result<RunStats, Divergence> + Sync),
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
                    .cloned()
                    .expect("the baseline runs with the failures")
            } else {
                others.next().expect("one run per other motor")
            }
        })
        .collect();
    Ok((failed, bases))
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
fn probes(p: &Prepared, held: bool, logs: Option<&LogBook>) -> Result<Vec<sim::Probe>, Divergence> {
    let scenario_name = if held { "structure" } else { "accel" };
    let jobs = (0..p.mech.train.motors.len())
        .map(|k| {
            move || {
                logged(
                    logs,
                    &format!("{scenario_name}-motor{}", k + 1),
                    &p.mech,
                    |o| sim::probe(p, k, held, o),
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
