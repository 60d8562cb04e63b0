//! Verification of a design in simulation: the named scenarios (`reversal`, `accel`,
//! `failure`, `conventional`, plus the structure-matrix probe and the capacity
//! comparison) and the verdicts drawn from them, each with its measured figure and bound,
//! holding, failing or not applicable (with the reason). What the set-up fixes — the
//! bandwidth, the trajectory, the probe sizes, dt — is reported as conditions.
//!
//! Scenarios, all from rest at the design posture with every mesh at its static preload
//! deflection, gravity on and compensated by the controller:
//! - `reversal`: the [`ReversalPlan`]: every joint's torque swung through zero against
//!   gravity where the motors allow it, the largest motor command 60 % of its limit.
//! - `failure`: `reversal`, motor k stopping half-way (for every k in turn).
//! - `conventional`: `reversal` on the same arm and train with one line removed and n
//!   two-way motors.
//! - `accel`: the holding torques plus a small probe on one motor at a time (0.5 % of its
//!   limit or less, so that no joint moves more than 1 mrad; in its own direction, ramped
//!   in smoothly; the URDF's joint damping compensated); the joint accelerations are fitted.
//! - `structure`: as `accel`, the joints held by springs and every coordinate damped
//!   ([`sim::Hold`]): the springs' average torque, once the drive has settled, balances
//!   `A xi_probe`.

mod explain;
mod lost_motion;
mod policy;
mod preload;
mod scenarios;
mod verdicts;

use crate::design::Design;
use crate::logs::LogBook;
use crate::sim::{self, Baseline, Conditions, Divergence, Prepared, RunStats};
use crate::train;
use crate::train::mechanism::Mechanism;
pub use explain::{Ablation, Explanation, LIGHTER, STIFFER};
pub use lost_motion::{
    DriveFigures, Figures, JointCurves, JointLostMotion, LEVELS_PER_QUARTER, LOST_MOTION_LEVEL,
    LOST_POSTURE, LostMotion, SERVO_SETTLING_TIMES, arcmin, conventional_rated_torque, lost_motion,
    lost_motion_steps, rated_torque, servo_held,
};
pub use policy::{Policy, Rule};
pub use preload::{
    PreloadRun, PreloadThreshold, RESOLUTION as PRELOAD_RESOLUTION, fraction as preload_fraction,
};
pub use scenarios::{
    Probes, REVERSAL_TORQUE, ReversalPlan, Structure, Tracking, accel, reversal_plan, structure,
    tracking, tracking_on, tracking_steps,
};
use serde::Serialize;
pub use verdicts::{
    ACCELERATION, BACKLASH_COST, BACKLASH_FREE, BACKLASH_SHARE_MIN, BASELINE_LOSES_CONTACT,
    CAPACITY, FAIL_SAFE, KINDS, LOCKED_BACKLASH, LOCKED_BACKLASH_BOUND, MeshNames,
    REVERSALS_REQUIRED, STRUCTURE_MATRIX, State, Verdict, acceleration as acceleration_verdict,
    backlash_cost, backlash_free, capacity as capacity_verdict, fail_safe, locked_backlash,
    structure_matrix as structure_verdict,
};
use verdicts::{Kind, verdicts};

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
    /// The datasheet test per joint, locked input and servo, RBR against conventional.
    LostMotion,
}

/// A design the match did not choose, its capacity measured in simulation like the
/// verified design's.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Alternative {
    /// What it is: `rotor-only match`, `line 2 ratio x1.3`, `next structure <label>`.
    pub design: String,
    /// Measured usable capacity ([`usable`](crate::train::matching::usable) of the
    /// measured G), rad/s^2; None if its train could not be laid out, its probe stopped
    /// or measured nothing ([`Probes::usable`]; `note` says why).
    pub measured: Option<f64>,
    /// Theoretical usable capacity of its laid-out train, rad/s^2.
    pub theory: Option<f64>,
    /// Largest motor command holding its arm at rest, over the motor's limit.
    pub holding: Option<f64>,
    /// Why it was not measured, if it was not.
    pub note: String,
}

/// Each first-stage ratio is perturbed alone by this fraction, up and down, for the
/// capacity comparison: well outside the tooth-ratio tolerance, inside any sane redesign.
pub const RATIO_PERTURBATION: f64 = 0.3;

/// Everything `rbr verify` measured, and its verdicts.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Verification {
    /// Model name.
    pub model: String,
    /// Structure label.
    pub label: String,
    /// Mesh modes (geometric stiffness, every mesh in contact), Hz.
    pub modes: sim::Modes,
    /// How mesh forces enter a step.
    pub mesh_scheme: sim::MeshScheme,
    /// What the implicit step damps beside the physical damping (None: explicit scheme).
    pub step_damping: Option<sim::mesh_step::StepDamping>,
    /// Time step, s.
    pub dt: f64,
    /// The bounds on the time step, s.
    pub time_step: sim::TimeStep,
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
    /// Designs the match did not choose, measured the same way (capacity verdict).
    pub alternatives: Option<Vec<Alternative>>,
    /// The reversal trajectory's conditions (amplitudes, frequencies, gravity torques).
    pub reversal: Option<ReversalPlan>,
    /// `lost-motion`: per joint, the hysteresis figures of both drives, locked and servo.
    pub lost_motion: Option<LostMotion>,
    /// The smallest preload at which `reversal` stays backlash-free (searched where
    /// backlash-free holds; a condition of the design, not a verdict).
    pub preload_threshold: Option<PreloadThreshold>,
    /// Why the RBR drive tracks as it does (`--explain`; None without it).
    pub explanation: Option<Explanation>,
    /// Faults injected into the plant (negative controls).
    pub faults: sim::Faults,
    /// The plant profile of the tracking runs.
    pub plant: sim::Plant,
    /// The gear-aware match the verified design came from (None: the rotor-only match).
    pub gear_match: Option<crate::train::matching::GearMatch>,
    /// The conventional baseline's own match ([`baseline_match`]; None where it keeps the
    /// ratios it was read with: the RBR drive's, those of a `conventional.urdf` beside the
    /// mechanism file, or the rotor-only ones of a model without the gear-aware match).
    ///
    /// [`baseline_match`]: crate::train::matching::baseline_match
    pub baseline_match: Option<crate::train::matching::BaselineMatch>,
    /// The verdicts.
    pub verdicts: Vec<Verdict>,
    /// Wall time, s.
    pub wall_time: f64,
}

/// What a run's own log says of it: the conditions shared by every run and the verdicts
/// drawn from that run.
#[derive(Clone, Debug, Serialize)]
pub struct RunVerdicts<'a> {
    /// The run's name.
    pub run: &'a str,
    /// Model name.
    pub model: &'a str,
    /// Structure label.
    pub structure: &'a str,
    /// Time step, s.
    pub dt: f64,
    /// Controller bandwidth, Hz.
    pub bandwidth: f64,
    /// Backlash of every mesh, m (smallest, largest).
    pub backlash: (f64, f64),
    /// Mesh modes, Hz.
    pub modes: &'a sim::Modes,
    /// Faults injected into the plant (negative controls).
    pub faults: &'a sim::Faults,
    /// The plant profile.
    pub plant: &'a sim::Plant,
    /// The verdicts drawn from this run.
    pub verdicts: Vec<&'a Verdict>,
}

impl<'a> RunVerdicts<'a> {
    /// The conditions and the verdicts of run `run` of a verification.
    pub fn of(v: &'a Verification, run: &'a str) -> RunVerdicts<'a> {
        RunVerdicts {
            run,
            model: &v.model,
            structure: &v.label,
            dt: v.dt,
            bandwidth: v.bandwidth,
            backlash: v.backlash,
            modes: &v.modes,
            faults: &v.faults,
            plant: &v.plant,
            verdicts: v.verdicts.iter().filter(|x| x.concerns(run)).collect(),
        }
    }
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
/// train, prepare it, run every scenario and judge; with `explain`, rerun `reversal` with
/// one change at a time ([`Explanation`]).
pub fn verify(
    model: &crate::model::Model,
    design: &Design,
    faults: &sim::Faults,
    plant: &sim::Plant,
    policy: &Policy,
    explain: bool,
    progress: &dyn Fn(&str),
    logs: Option<&LogBook>,
) -> Result<Verification, VerifyError> {
    let start = std::time::Instant::now();
    progress("gear-aware inertia match");
    let rotor_only = design;
    let (design, gear_match) =
        crate::train::matching::matched(model, design).map_err(VerifyError::Input)?;
    let design = &design;
    let mech = Mechanism::from_design(model, design).map_err(VerifyError::Input)?;
    let p = Prepared::new(
        &mech,
        &Conditions {
            faults: faults.clone(),
            plant: plant.clone(),
            ..Conditions::default()
        },
    );
    progress(&describe(&p));
    let mut v = Verification::new(&p);
    v.gear_match = gear_match;
    progress("the conventional baseline's own inertia match");
    let baseline = Baseline::of_design(model, rotor_only, &mech).map_err(VerifyError::Input)?;
    v.baseline_match = baseline.matched.clone();
    let plan = reversal_plan(&p);
    // Every run's steps, for the progress bar: the tracking runs, the free and held probes
    // per motor, and the capacity alternatives' free probes (their count as `alternatives`
    // makes them, their steps estimated by this train's).
    let motors = p.mech.train.motors.len() as f64;
    let free_probe = sim::probe_steps(&p, None);
    let alternatives_count = f64::from(u8::from(v.gear_match.is_some())) + 2.0 * motors + 1.0;
    sim::progress::plan_up_front(
        tracking_steps(&p, plan.duration, true, Some(&baseline))
            + lost_motion_steps(&p)
            + motors * (free_probe + sim::probe_steps(&p, Some(&sim::Hold::new(&p))))
            + alternatives_count * motors * free_probe,
    );
    let t = tracking_on(&p, plan, true, Some(&baseline), progress, logs)?;
    v.reversal = Some(t.plan.clone());
    v.tracking = Some(t);
    progress("accel and structure probes");
    v.accel = Some(accel(&p, logs)?);
    v.structure = Some(structure(&p, &design.a(), logs)?);
    v.lost_motion = Some(lost_motion(&p, &baseline, progress, logs)?);
    v.alternatives = Some(alternatives(
        model,
        rotor_only,
        design,
        v.gear_match.is_some(),
        &p,
        progress,
    )?);
    v.verdicts = verdicts(&v, &p, policy);
    restoring_preload(&mut v, &p, progress)?;
    preload_threshold(&mut v, &p, progress)?;
    if explain && let Some(t) = &v.tracking {
        v.explanation = Some(explain::explain(&p, &baseline, t, progress)?);
    }
    v.wall_time = start.elapsed().as_secs_f64();
    Ok(v)
}

/// Preload fractions (of each motor's limit) tried when backlash-free fails on a
/// non-ideal plant, up to the largest a model may ask for (`motors.preload_fraction` <= 0.10).
const PRELOAD_STEPS: [f64; 2] = [0.075, 0.1];

/// Where backlash-free fails on a non-ideal plant: rerun `reversal` with larger preloads
/// and say in its detail which (if any) restores it.
fn restoring_preload(
    v: &mut Verification,
    p: &Prepared,
    progress: &dyn Fn(&str),
) -> Result<(), Divergence> {
    let Some(t) = &v.tracking else { return Ok(()) };
    let Some(bf) = v.position(&BACKLASH_FREE) else {
        return Ok(());
    };
    // Under `no-preload` the controller ignores any preload: nothing to try.
    if p.conditions.plant.is_ideal() || !v.verdicts[bf].fails() || p.conditions.faults.no_preload {
        return Ok(());
    }
    let current = p
        .mech
        .train
        .motors
        .iter()
        .map(|m| m.preload * p.conditions.faults.preload_scale / m.torque_max)
        .fold(0.0, f64::max);
    let mut note = format!(
        "; no preload up to {:.0} % of the limit restores it",
        PRELOAD_STEPS[PRELOAD_STEPS.len() - 1] * 100.0
    );
    for fraction in PRELOAD_STEPS.iter().copied().filter(|&f| f > current) {
        progress(&format!(
            "reversal with the preload at {:.1} % of each motor's limit",
            fraction * 100.0
        ));
        let mut mech = p.mech.clone();
        for m in &mut mech.train.motors {
            m.preload = fraction * m.torque_max;
        }
        let prepared = Prepared {
            mech,
            conditions: sim::Conditions {
                faults: sim::Faults {
                    preload_scale: 1.0,
                    ..p.conditions.faults.clone()
                },
                ..p.conditions.clone()
            },
            ..p.clone()
        };
        sim::progress::extend(t.plan.duration / prepared.dt);
        let r = sim::track_recorded(
            &prepared,
            t.plan.trajectory.clone(),
            sim::Allocation::Redundant,
            t.plan.duration,
        )?;
        if preload::backlash_free(&r) {
            note = format!(
                "; a preload of {:.1} % of each motor's limit (now {:.1} %) restores it on this plant",
                fraction * 100.0,
                current * 100.0
            );
            break;
        }
    }
    v.verdicts[bf].detail += &note;
    Ok(())
}

/// Where backlash-free holds: the smallest preload at which it still does.
fn preload_threshold(
    v: &mut Verification,
    p: &Prepared,
    progress: &dyn Fn(&str),
) -> Result<(), Divergence> {
    let Some(t) = &v.tracking else { return Ok(()) };
    // Without preload (injected) there is nothing to search below.
    let f = &p.conditions.faults;
    if f.no_preload
        || f.preload_scale == 0.0
        || !v
            .position(&BACKLASH_FREE)
            .is_some_and(|bf| v.verdicts[bf].holds())
    {
        return Ok(());
    }
    v.preload_threshold = Some(preload::threshold(
        p,
        &t.plan.trajectory,
        t.plan.duration,
        progress,
    )?);
    Ok(())
}

/// The designs the capacity verdict compares with, each measured by `accel` on equal
/// terms (the verified design's conditions and time step): the paper's rotor-only match (if
/// the verified design is the gear-aware one), each first-stage ratio alone x(1 -/+
/// [`RATIO_PERTURBATION`]), and the matched design of the next-ranked admissible structure.
fn alternatives(
    model: &crate::model::Model,
    rotor_only: &Design,
    design: &Design,
    gear_matched: bool,
    p: &Prepared,
    progress: &dyn Fn(&str),
) -> Result<Vec<Alternative>, VerifyError> {
    use crate::train::matching;
    let mut candidates: Vec<(String, Result<Design, String>)> = Vec::new();
    if gear_matched {
        candidates.push(("rotor-only match".into(), Ok(rotor_only.clone())));
    }
    let lines = design.outer.len();
    for k in 0..lines {
        for factor in [1.0 - RATIO_PERTURBATION, 1.0 + RATIO_PERTURBATION] {
            let mut scales = vec![1.0; lines];
            scales[k] = factor;
            candidates.push((
                format!("line {} ratio x{factor:.1}", k + 1),
                Ok(matching::rescaled_design(design, &scales)),
            ));
        }
    }
    match crate::design::next_ranked(model, rotor_only) {
        Some(next) => {
            let label = format!("next structure {}", next.label);
            candidates.push((
                label,
                matching::matched(model, &next)
                    .map(|(d, _)| d)
                    .map_err(|e| e.message),
            ));
        }
        None => candidates.push((
            "next structure".into(),
            Err("no other admissible structure has a backlash-free design".into()),
        )),
    }
    let mut out = Vec::new();
    for (name, d) in candidates {
        progress(&format!("capacity of an alternative design: {name}"));
        let mech = d.and_then(|d| Mechanism::from_design(model, &d).map_err(|e| e.message));
        out.push(match mech {
            Ok(m) => match accel(&Prepared::like(&m, p), None) {
                // A probe that ran may still have measured nothing (see `Probes::usable`).
                Ok(probes) => {
                    let usable = probes.usable();
                    Alternative {
                        design: name,
                        measured: usable.as_ref().ok().copied(),
                        theory: Some(probes.usable_theory),
                        holding: Some(probes.holding.fraction),
                        note: usable.err().unwrap_or_default(),
                    }
                }
                // An alternative whose probe diverges is not measured (an interruption
                // still stops everything).
                Err(d) if !d.is_interrupt() => Alternative {
                    design: name,
                    measured: None,
                    theory: None,
                    holding: None,
                    note: format!("its accel probe stopped: {d}"),
                },
                Err(d) => return Err(d.into()),
            },
            Err(why) => Alternative {
                design: name,
                measured: None,
                theory: None,
                holding: None,
                note: why,
            },
        });
    }
    Ok(out)
}

/// Run one named scenario on a mechanism (as read from its URDF) and judge what it can
/// show, against the conventional `baseline`. `structure` compares with the train's own
/// structure matrix (the file carries no design); `failure` also runs `conventional` (the
/// failures' bounds are the RBR drive's remaining lines at its own ratios, the baseline's
/// run reused for one only where the baseline is that drive).
pub fn simulate(
    mech: &Mechanism,
    baseline: &Baseline,
    scenario: Scenario,
    faults: &sim::Faults,
    plant: &sim::Plant,
    policy: &Policy,
    progress: &dyn Fn(&str),
    logs: Option<&LogBook>,
) -> Result<Verification, Divergence> {
    let start = std::time::Instant::now();
    let p = Prepared::new(
        mech,
        &Conditions {
            faults: faults.clone(),
            plant: plant.clone(),
            ..Conditions::default()
        },
    );
    progress(&describe(&p));
    let mut v = Verification::new(&p);
    let run = |failures, with_baseline: bool| {
        tracking(
            &p,
            failures,
            with_baseline.then_some(baseline),
            progress,
            logs,
        )
        .map(|t| (Some(t.plan.clone()), Some(t)))
    };
    match scenario {
        Scenario::Reversal => (v.reversal, v.tracking) = run(false, false)?,
        Scenario::Failure => (v.reversal, v.tracking) = run(true, true)?,
        Scenario::Conventional => (v.reversal, v.tracking) = run(false, true)?,
        Scenario::Accel => v.accel = Some(accel(&p, logs)?),
        Scenario::LostMotion => v.lost_motion = Some(lost_motion(&p, baseline, progress, logs)?),
        Scenario::Structure => {
            let a = train::structure_matrix(&mech.arm, &mech.posture, &mech.train)
                .expect("analysed train");
            v.structure = Some(structure(&p, &a, logs)?);
        }
    }
    v.verdicts = verdicts(&v, &p, policy);
    v.wall_time = start.elapsed().as_secs_f64();
    Ok(v)
}

/// One line on a prepared mechanism: size, mesh modes, time step.
fn describe(p: &Prepared) -> String {
    let mech = &p.mech;
    format!(
        "{}: {} gears, {} meshes; mesh modes {:.1} Hz to {:.0} Hz; dt {:.3e} s, set by {}",
        mech.name,
        mech.train.gears.len(),
        mech.train.meshes.len(),
        p.modes.lowest,
        p.modes.stiffest,
        p.dt,
        p.step.binding()
    )
}

impl Verification {
    /// Where the verdict of this kind is in `verdicts`, if it was drawn.
    fn position(&self, kind: &Kind) -> Option<usize> {
        self.verdicts.iter().position(|x| x.name == kind.name)
    }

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
            modes: p.modes,
            mesh_scheme: p.conditions.mesh_scheme,
            step_damping: match p.conditions.mesh_scheme {
                sim::MeshScheme::Implicit(w) => Some(sim::mesh_step::step_damping(
                    mech,
                    &sim::drive_train::DriveTrain::new(mech, &sim::world::design_positions(mech))
                        .expect("analysed train"),
                    &w,
                    p.dt,
                )),
                sim::MeshScheme::Explicit => None,
            },
            dt: p.dt,
            time_step: p.step.clone(),
            bandwidth: p.conditions.bandwidth,
            backlash,
            tracking: None,
            baseline_match: None,
            accel: None,
            structure: None,
            alternatives: None,
            reversal: None,
            preload_threshold: None,
            lost_motion: None,
            explanation: None,
            faults: p.conditions.faults.clone(),
            plant: p.conditions.plant.clone(),
            gear_match: None,
            verdicts: Vec::new(),
            wall_time: 0.0,
        }
    }

    /// Whether no run stopped and no required verdict fails (each holds, is not
    /// applicable, or is only reported). A stopped run fails the verification whatever the
    /// policy reports: its verdicts were drawn from a run that did not finish.
    pub fn passed(&self) -> bool {
        self.stopped_runs().is_empty() && !self.verdicts.iter().any(|v| v.required && v.fails())
    }

    /// The required verdicts that are not applicable: claims the runs did not show either
    /// way (each with its reason). A verification with any exits 3: not shown is not holds.
    pub fn unshown(&self) -> Vec<&Verdict> {
        self.verdicts
            .iter()
            .filter(|v| v.required && v.state == State::NotApplicable)
            .collect()
    }

    /// The tracking runs that stopped (diverged, or were interrupted), each as `run: why`.
    pub fn stopped_runs<'a>(&'a self) -> Vec<String> {
        let Some(t) = &self.tracking else {
            return Vec::new();
        };
        let per_motor = |runs: &'a Option<Vec<RunStats>>, name: &'static str| {
            runs.iter()
                .flatten()
                .enumerate()
                .map(move |(k, r)| (format!("{name} {}", k + 1), r))
        };
        std::iter::once(("reversal".to_string(), &t.reversal))
            .chain(t.conventional.iter().map(|r| ("conventional".into(), r)))
            .chain(
                t.conventional_without_backlash
                    .iter()
                    .map(|r| ("conventional without backlash".into(), r)),
            )
            .chain(per_motor(&t.failures, "failure of motor"))
            .chain(per_motor(
                &t.failure_baselines,
                "conventional drive of the lines remaining without motor",
            ))
            .filter_map(|(name, r)| r.stopped.as_ref().map(|why| format!("{name}: {why}")))
            .collect()
    }
}
