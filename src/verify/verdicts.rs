//! The verdicts drawn from a verification's runs, each with its measured figure and bound.

use super::Alternative;
use super::Verification;
use super::lost_motion::{JointLostMotion, LostMotion};
use super::policy::Policy;
use super::scenarios::{Probes, Structure, Tracking};
use crate::sim::{Prepared, RunStats};
use serde::Serialize;

/// Whether a verdict holds, fails, or cannot be drawn from the runs (and why).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum State {
    /// The figure is within its bound.
    Holds,
    /// The figure is outside its bound.
    Fails,
    /// The runs cannot show it either way (see [`Verdict::reason`]).
    NotApplicable,
}

/// One verdict: what was checked, whether it holds, the measured figure and its bound.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Verdict {
    /// Identifier, as a model's `[verify]` policy names it (e.g. `fail-safe`).
    pub id: String,
    /// Short name.
    pub name: String,
    /// Whether its failure fails the verification (exit 1); a reported verdict is shown
    /// and never gates (the model's `[verify]` policy; default: every verdict required).
    pub required: bool,
    /// Holds, fails or not applicable.
    pub state: State,
    /// The measured figure (units in `unit` and `detail`); in JSON `null` where it is not a
    /// finite number (a capacity verdict with no alternative measured).
    #[schemars(with = "Option<f64>")]
    pub figure: f64,
    /// The bound it is held to.
    pub bound: f64,
    /// Whether the figure alone is within the bound: a verdict may fail with it inside, on
    /// another of its conditions (a run stopped, a mesh never loaded; its detail says which).
    pub within_bound: bool,
    /// What figure and bound mean, with units and the supporting numbers.
    pub detail: String,
    /// Why the verdict is not applicable (empty otherwise).
    pub reason: String,
    /// The runs it is drawn from (run names, or the family of runs `failure`, `accel`,
    /// `structure` for every `<family>-motor<k>`).
    pub runs: Vec<String>,
    /// Every mesh the verdict flags (losing contact, reversing force, in backlash, never
    /// loaded), by name; the detail summarizes them per transmission line.
    pub meshes: Vec<String>,
    /// What figure and bound count: `×` (a ratio), `%` (a relative deviation or a share,
    /// figure and bound as fractions), `events`, `meshes`.
    pub unit: String,
}

impl Verdict {
    /// Whether run `run` (a log's name, e.g. `failure-motor2`) is one this verdict is drawn
    /// from.
    pub fn concerns(&self, run: &str) -> bool {
        self.runs.iter().any(|r| {
            run == r
                || run
                    .strip_prefix(r.as_str())
                    .is_some_and(|rest| rest.starts_with('-'))
        })
    }

    /// Whether it holds.
    pub fn holds(&self) -> bool {
        self.state == State::Holds
    }

    /// Whether it fails.
    pub fn fails(&self) -> bool {
        self.state == State::Fails
    }

    /// Not applicable, for `reason` (the figure is kept as measured).
    fn not_applicable(mut self, reason: impl Into<String>) -> Verdict {
        self.state = State::NotApplicable;
        self.reason = reason.into();
        self
    }
}

/// What a verdict is: its name, what its figure counts, the runs it is drawn from and the
/// bound its figure is held to.
#[derive(Debug)]
pub struct Kind {
    /// Identifier for a model's `[verify]` policy.
    pub id: &'static str,
    /// Short name.
    pub name: &'static str,
    /// See [`Verdict::unit`].
    pub unit: &'static str,
    /// See [`Verdict::runs`].
    pub runs: &'static [&'static str],
    /// The bound the figure is held to unless a model's policy sets another (in `unit`;
    /// fractions for `%`).
    pub bound: f64,
    /// The figure holds at or above the bound (else at or below it).
    pub at_least: bool,
    /// Whether a model's policy may set the bound: ratios, deviations and shares may be; the counts
    /// (`events`, `meshes`) are the claim itself.
    pub adjustable: bool,
}

impl Kind {
    /// Whether `figure` is within `bound`.
    pub fn within(&self, figure: f64, bound: f64) -> bool {
        if self.at_least {
            figure >= bound
        } else {
            figure <= bound
        }
    }
}

pub const BACKLASH_FREE: Kind = Kind {
    id: "backlash-free",
    name: "backlash-free",
    unit: "events",
    runs: &["reversal"],
    bound: 0.0,
    at_least: false,
    adjustable: false,
};
pub const BASELINE_LOSES_CONTACT: Kind = Kind {
    id: "baseline",
    name: "baseline loses contact",
    unit: "meshes",
    runs: &["conventional"],
    bound: 1.0,
    at_least: true,
    adjustable: false,
};
pub const BACKLASH_COST: Kind = Kind {
    id: "backlash-cost",
    name: "backlash cost removed",
    unit: "%",
    runs: &["reversal", "conventional"],
    bound: BACKLASH_COST_BOUND,
    at_least: true,
    adjustable: true,
};
pub const LOCKED_BACKLASH: Kind = Kind {
    id: "locked-backlash",
    name: "locked-input backlash",
    unit: "×",
    runs: &["lost-motion"],
    bound: LOCKED_BACKLASH_BOUND,
    at_least: false,
    adjustable: true,
};
pub const FAIL_SAFE: Kind = Kind {
    id: "fail-safe",
    name: "fail-safe",
    unit: "×",
    runs: &["failure"],
    bound: FAIL_SAFE_FACTOR,
    at_least: false,
    adjustable: true,
};
pub const STRUCTURE_MATRIX: Kind = Kind {
    id: "structure-matrix",
    name: "structure matrix",
    unit: "%",
    runs: &["structure"],
    bound: PROBE_BOUND,
    at_least: false,
    adjustable: true,
};
pub const ACCELERATION: Kind = Kind {
    id: "acceleration",
    name: "acceleration",
    unit: "%",
    runs: &["accel"],
    bound: PROBE_BOUND,
    at_least: false,
    adjustable: true,
};
pub const CAPACITY: Kind = Kind {
    id: "capacity",
    name: "acceleration capacity",
    unit: "×",
    runs: &["accel"],
    bound: CAPACITY_BOUND,
    at_least: true,
    adjustable: true,
};

/// Every verdict a full verification draws, in the order of its table.
pub const KINDS: [&Kind; 8] = [
    &BACKLASH_FREE,
    &BASELINE_LOSES_CONTACT,
    &BACKLASH_COST,
    &LOCKED_BACKLASH,
    &FAIL_SAFE,
    &STRUCTURE_MATRIX,
    &ACCELERATION,
    &CAPACITY,
];

/// Meshes of a train: names and the transmission line of each.
#[derive(Clone, Copy)]
pub struct MeshNames<'a> {
    /// Mesh names.
    pub names: &'a [String],
    /// Line of each mesh.
    pub lines: &'a [usize],
}

impl MeshNames<'_> {
    /// The meshes with events, summarized per transmission line — `line k: c of n (most:
    /// <mesh>, e)` — or `none`; and their names.
    fn summary(&self, events: impl Fn(usize) -> usize) -> (String, Vec<String>) {
        let flagged: Vec<usize> = (0..self.names.len()).filter(|&i| events(i) > 0).collect();
        if flagged.is_empty() {
            return ("none".into(), Vec::new());
        }
        let lines: std::collections::BTreeSet<usize> =
            flagged.iter().map(|&i| self.lines[i]).collect();
        let text = lines
            .iter()
            .map(|&line| {
                let of_line: Vec<usize> = (0..self.names.len())
                    .filter(|&i| self.lines[i] == line)
                    .collect();
                let hit: Vec<usize> = of_line
                    .iter()
                    .copied()
                    .filter(|i| flagged.contains(i))
                    .collect();
                let most = *hit
                    .iter()
                    .max_by_key(|&&i| (events(i), std::cmp::Reverse(i)))
                    .expect("one");
                format!(
                    "line {line}: {} of {} (most: {}, {})",
                    hit.len(),
                    of_line.len(),
                    self.names[most],
                    events(most)
                )
            })
            .collect::<Vec<_>>()
            .join("; ");
        (
            text,
            flagged.iter().map(|&i| self.names[i].clone()).collect(),
        )
    }

    /// Meshes that lost contact or reversed force in a run, per line.
    fn backlash(&self, s: &RunStats) -> (String, Vec<String>) {
        self.summary(|i| s.contact_losses[i] + s.force_reversals[i])
    }
}

impl Verdict {
    /// It holds when `figure` is within `bound` (see [`Kind::within`]) and `others_hold`
    /// (the conditions besides the figure: no run stopped, every mesh loaded).
    fn new(kind: &Kind, others_hold: bool, figure: f64, bound: f64, detail: String) -> Verdict {
        let within_bound = kind.within(figure, bound);
        let pass = others_hold && within_bound;
        Verdict {
            within_bound,
            id: kind.id.into(),
            name: kind.name.into(),
            required: true,
            state: if pass { State::Holds } else { State::Fails },
            reason: String::new(),
            figure,
            bound,
            detail,
            runs: kind.runs.iter().map(|r| r.to_string()).collect(),
            unit: kind.unit.to_string(),
            meshes: Vec::new(),
        }
    }
}

/// The verdicts of a verification (those its scenarios support), each held to the
/// policy's bound and marked required or reported as it says.
pub(super) fn verdicts(v: &Verification, p: &Prepared, policy: &Policy) -> Vec<Verdict> {
    let mut out = Vec::new();
    if let Some(t) = &v.tracking {
        out.extend(tracking_verdicts(
            v,
            t,
            &preload_forces(&p.controlled_mech()),
            policy,
        ));
    }
    if let Some(l) = &v.lost_motion {
        out.push(locked_backlash(l, policy.bound(&LOCKED_BACKLASH)));
    }
    out.extend(probe_verdicts(v, policy));
    for x in &mut out {
        x.required = policy.required(&x.id);
    }
    out
}

/// Verdicts of the tracking runs: backlash-free, the conventional baseline, backlash cost
/// and fail-safe.
fn tracking_verdicts(
    v: &Verification,
    t: &Tracking,
    preload: &[f64],
    policy: &Policy,
) -> Vec<Verdict> {
    let r = &t.reversal;
    let meshes = MeshNames {
        names: &t.meshes,
        lines: &t.mesh_lines,
    };
    let mut out = vec![backlash_free(r, preload, meshes, v.backlash)];
    let untested = out[0].reason.clone();
    let Some(c) = &t.conventional else {
        return out;
    };
    out.push(baseline_loses_contact(t, c));
    // Without backlash to remove (`--inject backlash:0`) the conventional run is its own
    // run without backlash.
    let without = t.conventional_without_backlash.as_ref().unwrap_or(c);
    let cost = backlash_cost(c, without, r, policy.bound(&BACKLASH_COST));
    // The share measures what the backlash costs at torque reversals: none, nothing shown
    // (unless a run it reads stopped, which fails it).
    let stopped = [c, without, r].iter().any(|x| x.stopped.is_some());
    out.push(
        if untested.is_empty() || stopped || cost.state == State::NotApplicable {
            cost
        } else {
            cost.not_applicable(untested)
        },
    );
    if let (Some(failures), Some(bases)) = (&t.failures, &t.failure_baselines) {
        let settle = crate::sim::settling_time(v.bandwidth);
        out.push(fail_safe(
            t.failure_time,
            settle,
            failures,
            bases,
            meshes,
            policy.bound(&FAIL_SAFE),
        ));
    }
    out
}

/// The share of what backlash costs the conventional drive that the RBR drive removes, on
/// the same trajectory: `(E_conv - E_rbr) / (E_conv - E_0)` from the largest tracking
/// errors of the conventional drive (`conventional`), of the same drive without backlash
/// (`without`, `E_0`) and of the RBR drive (`rbr`): 1 when the RBR drive tracks as well as
/// a conventional drive without backlash, 0 when as badly as the one with it. At least
/// `bound` (default [`BACKLASH_COST_BOUND`]); not applicable when backlash makes less than
/// [`BACKLASH_SHARE_MIN`] of `E_conv` (there is then too little of it to measure), or when
/// either conventional run asked a motor for more than its limit (its error is then the
/// limits' as much as the backlash's).
pub fn backlash_cost(
    conventional: &RunStats,
    without: &RunStats,
    rbr: &RunStats,
    bound: f64,
) -> Verdict {
    let (c, w, r) = (conventional.max_error, without.max_error, rbr.max_error);
    let stopped: Vec<String> = [
        ("conventional", conventional),
        ("conventional without backlash", without),
        ("RBR", rbr),
    ]
    .iter()
    .filter_map(|(name, s)| {
        s.stopped
            .as_ref()
            .map(|why| format!("the {name} run stopped ({why}); "))
    })
    .collect();
    let share = 1.0 - w / c;
    let removed = (c - r) / (c - w);
    let verdict = Verdict::new(
        &BACKLASH_COST,
        stopped.is_empty(),
        if removed.is_finite() { removed } else { 0.0 },
        bound,
        format!(
            "{}(E_conv - E_rbr) / (E_conv - E_0) from the largest tracking errors: conventional E_conv {c:.3e} rad, the same without backlash E_0 {w:.3e} rad ({}), RBR E_rbr {r:.3e} rad (rms {:.3e}, {:.3e}, {:.3e}); the RBR drive against the conventional drive without backlash, E_rbr / E_0: {:.2} x; saturated updates {}, {}, {} (peak commands {:.2}, {:.2}, {:.2} of a limit)",
            stopped.concat(),
            backlash_share(c, w),
            conventional.rms_error,
            without.rms_error,
            rbr.rms_error,
            r / w,
            conventional.saturated,
            without.saturated,
            rbr.saturated,
            conventional.peak_torque_fraction,
            without.peak_torque_fraction,
            rbr.peak_torque_fraction
        ),
    );
    // With no backlash to remove the two runs are one.
    let runs: &[(&str, &RunStats)] = if std::ptr::eq(without, conventional) {
        &[("conventional", conventional)]
    } else {
        &[
            ("conventional", conventional),
            ("conventional without backlash", without),
        ]
    };
    let saturated: Vec<String> = runs
        .iter()
        .filter(|(_, s)| s.saturated > 0)
    .map(|(name, s)| {
        format!(
            "the {name} drive asked its motors for more than their limits on {} updates (peak command {:.2} of a limit)",
            s.saturated, s.peak_torque_fraction
        )
    })
    .collect();
    if !stopped.is_empty() {
        verdict
    } else if !saturated.is_empty() {
        verdict.not_applicable(format!(
            "{}: its error is then its motors' limits as much as its backlash",
            saturated.join(", and ")
        ))
    } else if !(share >= BACKLASH_SHARE_MIN) {
        verdict.not_applicable(format!(
            "backlash makes {:.1} % of the conventional drive's largest error ({c:.3e} rad against {w:.3e} rad without it), less than the {:.0} % needed to measure what removing it is worth",
            100.0 * share.max(0.0),
            100.0 * BACKLASH_SHARE_MIN
        ))
    } else {
        verdict
    }
}

/// What backlash makes of the conventional drive's largest error, from that error with
/// and without backlash (rad). Removing it may also leave the error larger (the other
/// errors no longer partly cancel it): then it makes none.
fn backlash_share(with: f64, without: f64) -> String {
    if without < with {
        format!(
            "backlash makes {:.0} % of it",
            100.0 * (1.0 - without / with)
        )
    } else {
        format!(
            "{:.0} % more than with it: backlash makes none of it",
            100.0 * (without / with - 1.0)
        )
    }
}

/// The share of backlash's cost the RBR drive must remove: at least 80 %. The drive exists
/// to remove what the backlash costs, and a drive that removed less than 80 % of it would
/// not be worth its extra line.
pub const BACKLASH_COST_BOUND: f64 = 0.8;

/// The backlash-cost verdict is not applicable when backlash makes less than this share of
/// the conventional drive's largest error: a share that small is within what the other
/// errors of the two drives (their compliance, their controllers' transients) move.
pub const BACKLASH_SHARE_MIN: f64 = 0.1;

/// Baseline loses contact: where the conventional drive's joint torques reverse, a mesh of
/// its (backlash-afflicted) lines must lose contact — the positive control of the contact
/// detector. Not applicable where its joint torques do not reverse.
fn baseline_loses_contact(t: &Tracking, c: &RunStats) -> Verdict {
    let conv_losing = c.contact_losses.iter().filter(|&&x| x > 0).count();
    let conventional = MeshNames {
        names: &t.conventional_meshes,
        lines: &t.conventional_mesh_lines,
    };
    let (losing, losing_names) = conventional.summary(|i| c.contact_losses[i]);
    let mut baseline = Verdict::new(
        &BASELINE_LOSES_CONTACT,
        true,
        conv_losing as f64,
        BASELINE_LOSES_CONTACT.bound,
        format!(
            "meshes losing contact in conventional (line {} removed; joint torque reversals {:?}, at least {REVERSALS_REQUIRED} each): {losing}",
            t.removed_line, c.torque_reversals
        ),
    );
    baseline.meshes = losing_names;
    let fewest = c.torque_reversals.iter().copied().min().unwrap_or(0);
    if fewest < REVERSALS_REQUIRED {
        baseline.not_applicable(format!(
            "the conventional drive's joint torques reversed {:?} times (at least {REVERSALS_REQUIRED} each needed)",
            c.torque_reversals
        ))
    } else {
        baseline
    }
}

/// Every torque reversal the backlash-free claim is tested against: each joint's torque
/// must reverse at least this often in the run.
pub const REVERSALS_REQUIRED: usize = 4;

/// Backlash-free: no contact loss and no force reversal on any mesh, *and* every mesh
/// loaded throughout (a mesh never loaded proves nothing); applicable when each joint's
/// torque reversed at least [`REVERSALS_REQUIRED`] times (or a mesh lost contact all the
/// same, which fails it). The figure is the count of events; the
/// detail reports the margin, the smallest mesh force over that mesh's force under the
/// preload alone (`preload`, N, per mesh; 1 = the preload's own level).
pub fn backlash_free(
    r: &RunStats,
    preload: &[f64],
    meshes: MeshNames,
    backlash: (f64, f64),
) -> Verdict {
    let events = r.backlash_events();
    let fewest_reversals = r.torque_reversals.iter().copied().min().unwrap_or(0);
    let loaded = |i: usize| r.min_force[i].is_finite() && r.min_force[i] > 0.0;
    let unloaded: Vec<usize> = (0..r.min_force.len()).filter(|&i| !loaded(i)).collect();
    let (unloaded_text, unloaded_names) = meshes.summary(|i| usize::from(!loaded(i)));
    let (events_text, event_names) = meshes.backlash(r);
    let min_force = r.min_force.iter().copied().fold(f64::INFINITY, f64::min);
    let (worst, margin) = worst_margin(r, preload).unwrap_or((0, f64::NAN));
    let stopped = r.stopped.as_ref().map_or(String::new(), |why| {
        format!("the run stopped ({why}); counted up to then: ")
    });
    let mut v = Verdict::new(
        &BACKLASH_FREE,
        unloaded.is_empty() && r.stopped.is_none(),
        events as f64,
        BACKLASH_FREE.bound,
        format!(
            "{stopped}contact losses + force reversals over {} meshes in reversal: {events_text} (joint torque reversals {:?}, at least {REVERSALS_REQUIRED} each; meshes never loaded: {unloaded_text}; smallest mesh force {:.3} N; smallest force / that mesh's force under the preload alone {:.2} ({}); backlash {:.1}-{:.1} um; largest error {:.3e} rad)",
            r.contact_losses.len(),
            r.torque_reversals,
            min_force,
            margin,
            meshes.names.get(worst).map_or("-", |m| m.as_str()),
            backlash.0 * 1e6,
            backlash.1 * 1e6,
            r.max_error
        ),
    );
    v.meshes = event_names.into_iter().chain(unloaded_names).collect();
    // A flank change shows even when the torques barely reverse; without reversals the
    // claim is untested.
    if v.fails() && (events > 0 || r.stopped.is_some()) || fewest_reversals >= REVERSALS_REQUIRED {
        v
    } else {
        v.not_applicable(format!(
            "the joint torques reversed {:?} times in reversal (at least {REVERSALS_REQUIRED} each needed)",
            r.torque_reversals
        ))
    }
}

/// The mesh with the least smallest force over its force under the preload alone
/// (`preload`, N), and that ratio (1 = the preload's own level).
fn worst_margin(r: &RunStats, preload: &[f64]) -> Option<(usize, f64)> {
    (0..r.min_force.len())
        .filter(|&i| preload.get(i).is_some_and(|p| p.abs() > 0.0))
        .map(|i| (i, r.min_force[i] / preload[i].abs()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Mesh forces (N) under the preload alone at rest: the null vector of the train's
/// structure matrix, scaled so that the least-loaded motor is at its preload.
fn preload_forces(mech: &crate::train::mechanism::Mechanism) -> Vec<f64> {
    let t = &mech.train;
    let a = crate::train::structure_matrix(&mech.arm, &mech.posture, t).expect("analysed train");
    let direction: Vec<i8> = t.motors.iter().map(|m| m.direction).collect();
    let xi0 = crate::design::null_vector(&a, &direction);
    let scale = t
        .motors
        .iter()
        .zip(xi0.iter())
        .map(|(m, x)| m.preload / x.abs())
        .fold(f64::INFINITY, f64::min);
    let xi: Vec<f64> = xi0.iter().map(|x| x * scale).collect();
    crate::sim::drive_train::static_mesh_forces(mech, &xi)
}

/// Fail-safe: the worst ratio of a failure's error to that of the conventional drive of
/// the lines that remain, at most `bound` (default [`FAIL_SAFE_FACTOR`]).
/// `failures[k]` and `bases[k]` cover the same window, from the failure at `failure_time`
/// (s) to the end.
pub fn fail_safe(
    failure_time: f64,
    settle: f64,
    failures: &[RunStats],
    bases: &[RunStats],
    meshes: MeshNames,
    bound: f64,
) -> Verdict {
    let ratio = |k: usize| failures[k].max_error / bases[k].max_error;
    let worst = (0..failures.len())
        .max_by(|&x, &y| ratio(x).total_cmp(&ratio(y)))
        .expect("motors");
    let mut in_backlash: Vec<String> = failures.iter().flat_map(|f| meshes.backlash(f).1).collect();
    in_backlash.sort();
    in_backlash.dedup();
    let stopped = |r: &RunStats| {
        r.stopped
            .as_ref()
            .map_or(String::new(), |why| format!(" (the run stopped: {why})"))
    };
    let any_stopped = failures.iter().chain(bases).any(|r| r.stopped.is_some());
    let mut v = Verdict::new(
        &FAIL_SAFE,
        !any_stopped,
        ratio(worst),
        bound,
        format!(
            "largest tracking error after a single motor stops at t = {:.3} s over that of the conventional drive of the remaining lines over the same window, from the failure to the end (the figure is motor {}'s); meshes then in backlash: {}",
            failure_time,
            worst + 1,
            failures
                .iter()
                .zip(bases)
                .enumerate()
                .map(|(k, (f, b))| format!(
                    "motor {} fails: error {:.3e} rad at {:.0} ms after the failure{} (conventional drive of the other lines, same window: {:.3e} rad at {:.0} ms{}), {} saturated updates, peak command {:.2} of the limit; in backlash: {}",
                    k + 1, f.max_error, (f.max_error_time - failure_time) * 1e3, stopped(f), b.max_error, (b.max_error_time - failure_time) * 1e3, stopped(b), f.saturated, f.peak_torque_fraction, meshes.backlash(f).0
                ))
                .collect::<Vec<_>>()
                .join("; ")
        ),
    );
    v.meshes = in_backlash;
    if v.fails() && !any_stopped {
        // Why: the worst error inside the loop's settling time is the failure's own
        // transient; later, it is what the failed line adds to the conventional drive.
        let f = &failures[worst];
        let after = f.max_error_time - failure_time;
        let why = if after <= settle {
            format!(
                "motor {}'s largest error comes {:.0} ms after it stops, within the PD loop's settling time ({:.0} ms): the transient of its torque and the preload vanishing at once",
                worst + 1,
                after * 1e3,
                settle * 1e3
            )
        } else {
            format!(
                "motor {}'s largest error comes {:.0} ms after it stops, past the PD loop's settling time ({:.0} ms): what the failed line's gears add, dragged by the joints through their backlash (in backlash: {})",
                worst + 1,
                after * 1e3,
                settle * 1e3,
                meshes.backlash(f).0
            )
        };
        v.detail = format!("{why}; {}", v.detail);
    }
    v
}

/// The locked-input backlash bound: the claim is that the play is gone and only elastic
/// deflection is left, so the RBR drive's curve may be at most a tenth as wide at zero
/// torque as the conventional drive's (whose width is its meshes' play referred to the
/// joint). Lost motion at ±3 % includes the elastic part for both drives: reported, not
/// judged.
pub const LOCKED_BACKLASH_BOUND: f64 = 0.1;

/// The RBR drive's locked-input backlash over the conventional drive's, the largest over
/// the joints: at most `bound` (default [`LOCKED_BACKLASH_BOUND`]). Not applicable where
/// the conventional drive shows no play (nothing to remove).
pub fn locked_backlash(l: &LostMotion, bound: f64) -> Verdict {
    let ratio =
        |j: &JointLostMotion| j.rbr.locked.backlash_arcmin / j.conventional.locked.backlash_arcmin;
    let per_joint = l
        .joints
        .iter()
        .map(|j| {
            format!(
                "`{}` {:.4} against {:.4} arcmin (preload capacity {})",
                j.joint,
                j.rbr.locked.backlash_arcmin,
                j.conventional.locked.backlash_arcmin,
                match j.rbr.locked.preload_capacity {
                    Some(c) => format!(
                        "{:.3} N m, {:.0} % of T = {:.3} N m",
                        c,
                        100.0 * c / j.torque,
                        j.torque
                    ),
                    None => "unbounded".into(),
                }
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    // Play is a width beyond the static solution's round-off, which is some 1e-10 of the
    // curve's elastic deflections: a millionth of the lost motion at ±3 % of T.
    let has_play = |j: &JointLostMotion| {
        j.conventional.locked.backlash_arcmin > 1e-6 * j.conventional.locked.lost_motion_arcmin
    };
    let without_play = l.joints.iter().find(|j| !has_play(j));
    // A ratio that is not a number fails (it is taken as infinite).
    let figure = l
        .joints
        .iter()
        .filter(|j| has_play(j))
        .map(|j| {
            let r = ratio(j);
            if r.is_nan() { f64::INFINITY } else { r }
        })
        .fold(0.0, f64::max);
    let v = Verdict::new(
        &LOCKED_BACKLASH,
        true,
        figure,
        bound,
        format!(
            "largest RBR locked-input backlash (every rotor locked, the hysteresis curve's width at zero torque) over the conventional drive's, per joint: {per_joint}"
        ),
    );
    match without_play {
        Some(j) => v.not_applicable(format!(
            "the conventional drive shows no play at joint `{}` (its locked-input backlash, {:.2e} arcmin, is round-off against its {:.3} arcmin of lost motion): there is no backlash to remove",
            j.joint, j.conventional.locked.backlash_arcmin, j.conventional.locked.lost_motion_arcmin
        )),
        None => v,
    }
}

/// Verdicts of the motor probes: structure matrix, accelerations, capacity.
fn probe_verdicts(v: &Verification, policy: &Policy) -> Vec<Verdict> {
    let mut out = Vec::new();
    if let Some(s) = &v.structure {
        out.push(structure_matrix(s, policy.bound(&STRUCTURE_MATRIX)));
    }
    if let Some(a) = &v.accel {
        out.push(acceleration(a, policy.bound(&ACCELERATION)));
        if let Some(alternatives) = &v.alternatives {
            out.push(capacity(a, alternatives, policy.bound(&CAPACITY)));
        }
    }
    out
}

/// Structure matrix and accelerations are held to 1 %: the tooth-ratio tolerance is
/// 0.5 % per stage and the probes' own bias (posture change, mesh compliance) about 0.1 %,
/// so a larger deviation is a modelling error, not rounding.
pub const PROBE_BOUND: f64 = 0.01;

/// The measured structure matrix against the designed one: within `bound` (a fraction;
/// default [`PROBE_BOUND`]).
pub fn structure_matrix(s: &Structure, bound: f64) -> Verdict {
    Verdict::new(
        &STRUCTURE_MATRIX,
        true,
        s.deviation,
        bound,
        "largest deviation of the measured A (held joints, a probe per motor) from the designed A, per column: over that column's largest element".into(),
    )
}

/// The measured accelerations against `M_tot^-1 A xi`: within `bound` (a fraction;
/// default [`PROBE_BOUND`]).
pub fn acceleration(a: &Probes, bound: f64) -> Verdict {
    Verdict::new(
        &ACCELERATION,
        true,
        a.acceleration_error,
        bound,
        format!(
            "largest |measured - M_tot^-1 A xi| / |M_tot^-1 A xi| over the accel probes; capacity (smallest singular value of G) {:.3} measured, {:.3} theory, rad/s^2 per N m",
            a.capacity_measured, a.capacity_theory
        ),
    )
}

/// The capacity verdict's bound: a design the match did not choose may beat the verified
/// one by no more than the match's own resolution ([`TOLERANCE`], 0.1 %), within which
/// the match counts designs as ties.
///
/// [`TOLERANCE`]: crate::train::matching::TOLERANCE
pub const CAPACITY_BOUND: f64 = 1.0 - crate::train::matching::TOLERANCE;

/// The design's measured usable capacity (the acceleration reached in every direction,
/// every motor between its preload and its limit, gravity held) against the best of the
/// designs the match did not choose, each measured the same way: at least `bound` of it
/// (default [`CAPACITY_BOUND`]).
pub fn capacity(a: &Probes, alternatives: &[Alternative], bound: f64) -> Verdict {
    let measured: Vec<(&str, f64)> = alternatives
        .iter()
        .filter_map(|x| x.measured.map(|m| (x.design.as_str(), m)))
        .collect();
    let (best_name, best) = measured
        .iter()
        .copied()
        .max_by(|x, y| x.1.total_cmp(&y.1))
        .unwrap_or(("-", f64::NAN));
    let own = a.usable();
    let ratio = match own {
        Ok(u) if u > 0.0 => u / best,
        _ => 0.0,
    };
    let list = alternatives
        .iter()
        .map(|x| match (x.measured, x.theory, x.holding) {
            (Some(m), Some(t), Some(h)) => format!(
                "{}: {} (theory {t:.1}; holding {h:.2} of a limit)",
                x.design,
                crate::train::matching::usable_text(m)
            ),
            _ => format!("{}: not measured ({})", x.design, x.note),
        })
        .collect::<Vec<_>>()
        .join("; ");
    let verdict = Verdict::new(
        &CAPACITY,
        true,
        ratio,
        bound,
        format!(
            "measured usable capacity of the design / best of {} designs the match did not choose ({best_name}): {} against {best:.1} rad/s^2 (theory {}; the acceleration reached in every direction from rest, gravity held, every motor between its preload and its limit; the unit-ball capacity sigma_min(G) {:.1} measured, {:.1} theory, rad/s^2 per N m; holding the arm at rest takes {:.2} of a limit); {list}",
            measured.len(),
            match &own {
                Ok(u) => crate::train::matching::usable_text(*u),
                Err(why) => format!("none ({why})"),
            },
            crate::train::matching::usable_text(a.usable_theory),
            a.capacity_measured,
            a.capacity_theory,
            a.holding.fraction
        ),
    );
    if measured.is_empty() {
        verdict.not_applicable("no alternative design could be measured")
    } else {
        verdict
    }
}

/// After a failure the RBR drive is a conventional one with backlash, plus the failed
/// line's gears rattling in their backlash: its error may be up to this multiple of that of
/// the conventional drive of the remaining lines.
pub const FAIL_SAFE_FACTOR: f64 = 2.0;

#[cfg(test)]
mod tests {
    #[test]
    fn backlash_makes_none_of_an_error_its_removal_does_not_lower() {
        assert_eq!(
            super::backlash_share(2.0e-3, 5.0e-4),
            "backlash makes 75 % of it"
        );
        assert_eq!(
            super::backlash_share(6.538e-1, 6.770e-1),
            "4 % more than with it: backlash makes none of it"
        );
    }
}
