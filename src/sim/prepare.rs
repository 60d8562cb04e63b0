//! The drive prepared for simulation: the run conditions, the bandwidth the lowest mesh
//! mode allows, the time step, and the derived mechanisms (conventional drive, a line
//! removed).

use crate::sim::MeshScheme;
use crate::sim::drive_train::DriveTrain;
use crate::sim::world;
use crate::train;
use crate::train::mechanism::Mechanism;
use nalgebra::Vector3;
use serde::Serialize;
use std::f64::consts::PI;

/// Conditions every run of a mechanism shares.
#[derive(Clone, Debug)]
pub struct Conditions {
    /// Gravity, m/s^2 (world; joint 1 of the shipped arms is vertical).
    pub gravity: Vector3<f64>,
    /// Closed-loop bandwidth of the PD part, Hz: at most the one asked for, and at most
    /// the drive's lowest geometric mesh mode over `mode_margin` (set by [`Prepared::new`]).
    pub bandwidth: f64,
    /// Controller period, s.
    pub control_period: f64,
    /// How mesh forces enter a step.
    pub mesh_scheme: MeshScheme,
    /// Time steps per controller period.
    pub steps_per_control: f64,
    /// Time steps per period of the lowest mesh mode.
    pub steps_per_mode: f64,
    /// Explicit scheme: time steps per period of the stiffest mesh mode.
    pub steps_per_period: f64,
    /// The bandwidth is at most the lowest mesh mode over this.
    pub mode_margin: f64,
    /// Time constant (s) over which the null-space preload multiplier may fall.
    pub preload_hold: f64,
    /// The null-space preload multiplier held at this value instead (N m per unit of the
    /// null vector; raised only at an update whose preloads need more): the ablation that
    /// shows what its time variation costs the tracking. None: it follows the command.
    pub constant_multiplier: Option<f64>,
    /// Faults injected into the plant (the controller is not told, but for the preload).
    pub faults: Faults,
    /// How the plant departs from the controller's model (friction, sensors, latency,
    /// inertia).
    pub plant: crate::sim::Plant,
}

/// Faults injected into the plant, the controller not told (but for the preload, its own
/// setting): the negative controls that show the verdicts can fail.
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Faults {
    /// Transmission line (1-based) whose motor pushes against its rated direction: the
    /// plant applies the negative of what a sound motor would.
    pub reversed_line: Option<usize>,
    /// The null-space preload multiplier held at 0 (`xi = A^+ tau`).
    pub no_preload: bool,
    /// Every mesh's backlash scaled by this (1: as designed).
    pub backlash_scale: f64,
    /// Every motor's preload (the least torque it is held at) scaled by this (1: as
    /// designed). The preload is the controller's own setting, so here the controller does
    /// distribute with the scaled preload: the drive as set up with less (or more) of it.
    /// The reversal trajectory is still planned for the designed preload, so a run under
    /// this fault follows the verified run's trajectory.
    pub preload_scale: f64,
}

impl Default for Faults {
    /// No fault.
    fn default() -> Self {
        Faults {
            reversed_line: None,
            no_preload: false,
            backlash_scale: 1.0,
            preload_scale: 1.0,
        }
    }
}

impl Faults {
    /// The mechanism as the plant has it under these faults (every backlash scaled; the
    /// preload is scaled where the controller reads it, [`Faults::preload_scale`]).
    fn plant_of(&self, mech: &Mechanism) -> Mechanism {
        let mut out = mech.clone();
        for m in &mut out.train.meshes {
            m.backlash *= self.backlash_scale;
        }
        out
    }

    /// Whether the plant has backlash (not removed by `backlash:0`).
    pub fn has_backlash(&self) -> bool {
        self.backlash_scale != 0.0
    }

    /// Whether any fault is injected.
    pub fn any(&self) -> bool {
        *self != Faults::default()
    }
}

impl Default for Conditions {
    /// Gravity 9.81 m/s^2 along -z, bandwidth up to 5 Hz and at most the lowest mesh mode
    /// over 20 (10 x is the least allowed; 20 x halves the compliance error the rigid-model
    /// feedforward leaves), 5 kHz control, implicit meshes with 2 steps per controller
    /// period and 20 per lowest mesh period (20 per stiffest period for the explicit
    /// scheme), 50 ms preload hold.
    fn default() -> Self {
        Conditions {
            gravity: crate::train::mechanism::standard_gravity(),
            bandwidth: 5.0,
            control_period: 2e-4,
            mesh_scheme: MeshScheme::implicit(),
            steps_per_control: 2.0,
            steps_per_mode: 20.0,
            steps_per_period: 20.0,
            mode_margin: 20.0,
            preload_hold: 0.05,
            constant_multiplier: None,
            faults: Faults::default(),
            plant: crate::sim::Plant::ideal(),
        }
    }
}

/// Lowest and highest mesh mode of a drive, every mesh in contact, at the design posture.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Modes {
    /// Hz.
    pub lowest: f64,
    /// Hz.
    pub stiffest: f64,
}

/// The drive's mesh modes (Hz) at the design posture (the arm's n free motions left out).
pub fn mesh_modes(mech: &Mechanism) -> Modes {
    let drive = DriveTrain::new(mech, &world::design_positions(mech)).expect("analysed train");
    let w = drive.natural_frequencies(mech, &mech.posture);
    let n = mech.arm.dof();
    Modes {
        lowest: w[n.min(w.len() - 1)] / (2.0 * PI),
        stiffest: w[w.len() - 1] / (2.0 * PI),
    }
}

/// A mechanism ready to simulate: its meshes as stiff as their geometry says, the
/// bandwidth its lowest mesh mode allows, and the time step.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The mechanism as simulated (backlash scaled by an injected fault, if any; the
    /// motors' preloads as designed).
    pub mech: Mechanism,
    /// Mesh modes at the design posture.
    pub modes: Modes,
    /// Time step, s: the least of the bounds in `step`.
    pub dt: f64,
    /// What bounds the time step.
    pub step: TimeStep,
    /// Shared conditions.
    pub conditions: Conditions,
}

/// The bounds on the time step (s), each a fraction of a time the run must resolve.
///
/// The time to cross a backlash band does not bound it: from rest under its line's motor
/// force a mesh crosses in 1.5-11 us on the shipped trains (`sqrt(2 b m_eff / F)`), close
/// to the stiffest mesh periods, so resolving it would bring back the explicit step. The
/// implicit scheme instead settles within each step which meshes enter or leave their
/// band, and its accuracy test checks that band crossings are counted as with the explicit
/// scheme at 1 us.
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct TimeStep {
    /// The controller period over `steps_per_control`.
    pub control: f64,
    /// The lowest mesh mode's period over `steps_per_mode`.
    pub lowest_mode: f64,
    /// Explicit scheme only: the stiffest mesh mode's period over `steps_per_period`.
    pub stiffest_mode: Option<f64>,
    /// The controller period, s (the step divides it).
    pub control_period: f64,
}

impl TimeStep {
    /// The least bound, s.
    fn least(&self) -> f64 {
        [
            Some(self.control),
            Some(self.lowest_mode),
            self.stiffest_mode,
        ]
        .into_iter()
        .flatten()
        .fold(f64::INFINITY, f64::min)
    }

    /// The time step: the least bound, shortened to divide the controller period.
    pub fn dt(&self) -> f64 {
        self.control_period / (self.control_period / self.least() * (1.0 - 1e-9)).ceil()
    }

    /// Which bound sets the time step.
    pub fn binding(&self) -> &'static str {
        let least = self.least();
        if self.stiffest_mode == Some(least) {
            "the stiffest mesh mode (explicit scheme)"
        } else if self.lowest_mode == least {
            "the lowest mesh mode"
        } else {
            "the controller period"
        }
    }
}

impl Prepared {
    /// Prepare a mechanism: the bandwidth (that asked for, or less so that the lowest
    /// mesh mode is `mode_margin` times it) and the time step.
    pub fn new(mech: &Mechanism, conditions: &Conditions) -> Prepared {
        let modes = mesh_modes(mech);
        // A drive whose lowest mesh mode is below mode_margin x the bandwidth asked for
        // gets the bandwidth its meshes allow.
        let conditions = Conditions {
            bandwidth: conditions
                .bandwidth
                .min(modes.lowest / conditions.mode_margin),
            ..conditions.clone()
        };
        let mech = conditions.faults.plant_of(mech);
        Prepared::stepped(mech, modes, conditions)
    }

    /// The mechanism with each motor's preload as the controller holds it (scaled by an
    /// injected `preload:X`): for what is judged or drawn against the preload in effect
    /// (holding, usable capacity, the margin, the logs' preload lines).
    pub fn controlled_mech(&self) -> Mechanism {
        let mut out = self.mech.clone();
        for m in &mut out.train.motors {
            m.preload *= self.conditions.faults.preload_scale;
        }
        out
    }

    /// A prepared mechanism with the time step its modes and conditions ask for.
    fn stepped(mech: Mechanism, modes: Modes, conditions: Conditions) -> Prepared {
        let step = TimeStep {
            control: conditions.control_period / conditions.steps_per_control,
            lowest_mode: 1.0 / modes.lowest / conditions.steps_per_mode,
            control_period: conditions.control_period,
            stiffest_mode: (conditions.mesh_scheme == MeshScheme::Explicit)
                .then(|| 1.0 / modes.stiffest / conditions.steps_per_period),
        };
        Prepared {
            dt: step.dt(),
            step,
            mech,
            modes,
            conditions,
        }
    }

    /// Prepare a mechanism derived from this one's plant whose mesh modes differ (stiffer
    /// meshes, lighter gears) with the same conditions, the bandwidth included, and the
    /// time step its own modes ask for. The faults are not applied again.
    pub fn restepped(&self, mech: Mechanism) -> Prepared {
        let modes = mesh_modes(&mech);
        Prepared::stepped(mech, modes, self.conditions.clone())
    }

    /// Prepare a designed mechanism (faults not yet applied) with the conditions and time
    /// step of `reference` (for comparisons on equal terms).
    pub fn like(mech: &Mechanism, reference: &Prepared) -> Prepared {
        reference.derived(reference.conditions.faults.plant_of(mech))
    }

    /// Prepare a mechanism derived from this one's plant (`self.mech`, faults already
    /// applied: its conventional drive, a line removed, backlash removed) with the same
    /// conditions and time step. The faults are not applied again.
    pub fn derived(&self, mech: Mechanism) -> Prepared {
        Prepared {
            modes: mesh_modes(&mech),
            mech,
            dt: self.dt,
            step: self.step.clone(),
            conditions: self.conditions.clone(),
        }
    }
}

/// The file `rbr design -o` writes the conventional baseline to, beside `mechanism.urdf`.
pub const CONVENTIONAL_FILE: &str = "conventional.urdf";

/// The conventional drive an RBR drive is judged against: the same arm and train with one
/// transmission line left out and n two-way motors; laid out from a model it has its own
/// inertia-matched first-stage ratios ([`baseline_match`]), read from a mechanism file
/// alone those of the file beside it (`conventional.urdf`) or else the RBR drive's.
///
/// [`baseline_match`]: crate::train::matching::baseline_match
#[derive(Clone, Debug)]
pub struct Baseline {
    /// The conventional mechanism as designed (faults not applied).
    pub mech: Mechanism,
    /// The RBR train's line left out (1-based).
    pub removed_line: usize,
    /// Its own match; None where it keeps the ratios it was read with.
    pub matched: Option<crate::train::matching::BaselineMatch>,
    /// Where its first-stage ratios come from, in words.
    pub ratios: String,
}

impl Baseline {
    /// The baseline of the designed RBR mechanism `mech` at its own ratios ([`conventional`]).
    pub fn at_rbr_ratios(mech: &Mechanism) -> Baseline {
        let (mech, removed_line) = conventional(mech);
        Baseline {
            mech,
            removed_line,
            matched: None,
            ratios: "the RBR drive's ratios".into(),
        }
    }

    /// The baseline of the RBR mechanism `rbr` laid out from `model`'s rotor-only design
    /// `rotor_only`: with the gear-aware match the model asks for, its own
    /// ([`baseline_match`]); without it, the rotor-only ratios as the RBR drive's. The line
    /// left out is [`conventional`]'s.
    ///
    /// [`baseline_match`]: crate::train::matching::baseline_match
    pub fn of_design(
        model: &crate::model::Model,
        rotor_only: &crate::design::Design,
        rbr: &Mechanism,
    ) -> crate::error::Result<Baseline> {
        if !model.gear_match {
            return Ok(Baseline::at_rbr_ratios(rbr));
        }
        let removed_line = conventional(rbr).1;
        let (mech, m) =
            crate::train::matching::baseline_match(model, rotor_only, rbr, removed_line)?;
        Ok(Baseline {
            mech,
            removed_line,
            matched: Some(m),
            ratios: "its own inertia match".into(),
        })
    }

    /// The baseline of the mechanism read from `file`: `conventional.urdf` beside it (as
    /// `rbr design -o` writes it, with the baseline's own match) if there is one, else the
    /// mechanism's own train with a line left out ([`Baseline::at_rbr_ratios`]). An error
    /// names the file where it is not `rbr` with one line left out.
    pub fn beside(file: &std::path::Path, rbr: &Mechanism) -> crate::error::Result<Baseline> {
        let path = file.with_file_name(CONVENTIONAL_FILE);
        if !path.exists() {
            return Ok(Baseline::at_rbr_ratios(rbr));
        }
        let fix = "write both files with one `rbr design -o DIR`, or remove it to judge against the mechanism's own train with a line left out";
        let mech = crate::train::mechanism::load(&path).map_err(|mut e| {
            e.message = format!(
                "the conventional baseline beside the mechanism: {}",
                e.message
            );
            e.fix.get_or_insert_with(|| fix.to_string());
            e
        })?;
        let lines = |m: &Mechanism| m.train.motors.iter().map(|x| x.line).collect::<Vec<_>>();
        let (ours, theirs) = (lines(rbr), lines(&mech));
        let missing: Vec<usize> = ours
            .iter()
            .copied()
            .filter(|l| !theirs.contains(l))
            .collect();
        let extra: Vec<usize> = theirs
            .iter()
            .copied()
            .filter(|l| !ours.contains(l))
            .collect();
        let wrong = if mech.arm != rbr.arm {
            Some("its arm differs".to_string())
        } else if mech.posture != rbr.posture {
            Some("its design posture differs".to_string())
        } else if !extra.is_empty() {
            Some(format!("it has lines {extra:?} that the mechanism has not"))
        } else if missing.len() != 1 || theirs.len() != rbr.arm.dof() {
            Some(format!(
                "it leaves out lines {missing:?} and has {} motors for {} joints",
                theirs.len(),
                rbr.arm.dof()
            ))
        } else if crate::train::structure_matrix(&mech.arm, &mech.posture, &mech.train)
            .map_or(true, |a| a.try_inverse().is_none())
        {
            Some("its structure matrix at the posture is singular: its n motors cannot drive every joint".to_string())
        } else {
            None
        };
        if let Some(wrong) = wrong {
            return Err(crate::error::InputError::new(format!(
                "is not the conventional drive of {}: it must hold the same arm and posture and every transmission line of it but one, and {wrong}",
                file.display()
            ))
            .in_file(&path)
            .fix(fix));
        }
        Ok(Baseline {
            mech,
            removed_line: missing[0],
            matched: None,
            ratios: format!("the train of {}", path.display()),
        })
    }

    /// The baseline with every backlash removed.
    pub fn without_backlash(&self) -> Baseline {
        let mut out = self.clone();
        for m in &mut out.mech.train.meshes {
            m.backlash = 0.0;
        }
        out
    }

    /// The motor of `rbr` (index) whose line the baseline leaves out.
    pub fn removed_motor(&self, rbr: &Mechanism) -> usize {
        rbr.train
            .motors
            .iter()
            .position(|m| m.line == self.removed_line)
            .expect("the removed line has a motor")
    }

    /// The baseline prepared with the faults and conditions of the RBR drive `rbr` (the same
    /// controller, its bandwidth included) and its time step, for runs on equal terms; a
    /// shorter one where the baseline's own mesh modes ask for it.
    pub fn prepared(&self, rbr: &Prepared) -> Prepared {
        let own = rbr.restepped(rbr.conditions.faults.plant_of(&self.mech));
        if own.dt < rbr.dt {
            own
        } else {
            rbr.derived(own.mech)
        }
    }

    /// Whether the baseline is the RBR drive `rbr` with its line left out at the RBR
    /// drive's ratios: then its run is also the bound of that motor's failure.
    pub fn is_rbr_without_line(&self, rbr: &Prepared) -> bool {
        rbr.conditions.faults.plant_of(&self.mech).train
            == rbr.mech.train.without_line(self.removed_line)
    }
}

/// The conventional baseline of an RBR mechanism: the same arm and gear train with one
/// transmission line removed, the one whose removal leaves the best-conditioned n x n
/// structure matrix (largest smallest-to-largest singular value ratio). Returns the
/// mechanism and the removed line (1-based).
pub fn conventional(mech: &Mechanism) -> (Mechanism, usize) {
    let a = train::structure_matrix(&mech.arm, &mech.posture, &mech.train).expect("analysed train");
    let conditioning = |k: usize| {
        let cols: Vec<usize> = (0..a.ncols()).filter(|&c| c != k).collect();
        let s = a.select_columns(&cols).singular_values();
        s.min() / s.max()
    };
    let k = (0..a.ncols())
        .max_by(|&x, &y| conditioning(x).total_cmp(&conditioning(y)))
        .expect("motors");
    (without_motor(mech, k), mech.train.motors[k].line)
}

/// The conventional drive of the lines other than motor k's (index): the same arm and gear
/// train with motor k's transmission line removed.
pub fn without_motor(mech: &Mechanism, k: usize) -> Mechanism {
    let mut out = mech.clone();
    out.train = mech.train.without_line(mech.train.motors[k].line);
    out
}
