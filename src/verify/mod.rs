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

mod scenarios;
mod verdicts;

use crate::design::Design;
use crate::logs::LogBook;
use crate::sim::{self, Conditions, Divergence, Prepared};
use crate::train;
use crate::train::mechanism::Mechanism;
pub use scenarios::{Probes, Structure, Tracking, accel, reversal_trajectory, structure, tracking};
use serde::Serialize;
use verdicts::verdicts;
pub use verdicts::{MeshNames, REVERSALS_REQUIRED, Verdict, backlash_free};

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
    pub geometric_modes: sim::Modes,
    /// Mesh modes as simulated, Hz.
    pub simulated_modes: sim::Modes,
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
    pub gear_match: Option<crate::train::matching::GearMatch>,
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
    /// Mesh modes as simulated, Hz.
    pub simulated_modes: &'a sim::Modes,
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
            simulated_modes: &v.simulated_modes,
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
        crate::train::matching::matched(model, design).map_err(VerifyError::Input)?;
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
        let m =
            Mechanism::from_design(model, &crate::train::matching::scaled_design(design, scale))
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
            let a = train::structure_matrix(&mech.arm, &mech.posture, &mech.train)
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
