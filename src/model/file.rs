//! The model file as written (`models/<name>.toml`): its tables and fields with their
//! defaults, before validation. Units: SI (kg m^2, N m, rad).

use crate::arm::{AxisTolerances, BeyondTip};
use crate::spec::GearSettings;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The file as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// Short name, used for log and output folders.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The primary links (equivalent open-loop chain).
    pub primary: PrimarySection,
    /// One entry per transmission line, in column order of A.
    pub motors: MotorsSection,
    /// Optional design choices.
    #[serde(default)]
    pub design: DesignSection,
    /// Gear-train layout choices (all optional).
    #[serde(default)]
    pub gears: GearSettings,
    /// The plant profile of the tracking runs (optional; `rbr verify --plant` overrides).
    pub plant: Option<PlantSection>,
    /// Which verdicts of `rbr verify` gate its exit status, and their bounds (optional;
    /// validated by `verify::Policy::from_section`, which owns the verdicts).
    #[serde(default)]
    pub verify: VerifySection,
}

/// `[verify]`: the verify policy, as written.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct VerifySection {
    /// Verdicts (by id) whose failure exits 1; the others are reported. Default: all.
    pub require: Option<Vec<String>>,
    /// Verdicts shown but never gating.
    #[serde(default)]
    pub report: Vec<String>,
    /// Bounds by verdict id, each a string with its unit: `"3 ×"`, `"2 %"`.
    #[serde(default)]
    pub bound: std::collections::BTreeMap<String, toml::Value>,
}

/// `[plant]`: a profile, each of its values overridable.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// `ideal` (default) or `realistic`.
    pub profile: Option<String>,
    /// Fraction of each mesh's power lost to sliding friction.
    pub mesh_loss: Option<f64>,
    /// Rolling-bearing friction coefficient of the gear bearings.
    pub bearing_friction: Option<f64>,
    /// Grease drag in the gear bearings.
    pub bearing_viscous: Option<bool>,
    /// Joint encoder counts per revolution (0: exact).
    pub joint_counts: Option<u32>,
    /// Motor encoder counts per revolution (0: exact).
    pub motor_counts: Option<u32>,
    /// Controller periods of latency.
    pub latency: Option<usize>,
    /// The plant's inertias over the model's, less 1.
    pub inertia_error: Option<f64>,
}

/// `[primary]`: the primary links, as M_p at the design posture or as a URDF and a
/// design posture.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PrimarySection {
    /// M_p, rows of n numbers, in units of `mass_matrix_scale` kg m^2.
    pub mass_matrix: Option<Vec<Vec<f64>>>,
    /// kg m^2 per unit of `mass_matrix` (default 1; the paper writes 1e-7).
    #[serde(default = "one")]
    pub mass_matrix_scale: f64,
    /// URDF of the primary arm (path relative to the model file); M_p is computed from it.
    pub urdf: Option<PathBuf>,
    /// Design posture, joint angles in rad (with `urdf`), one per joint from base to tip.
    pub posture: Option<Vec<f64>>,
    /// Base link of the arm (with `urdf`; default: the URDF's root link).
    pub base: Option<String>,
    /// Tip link of the arm (with `urdf`; default: the end of the unique chain of moving
    /// joints below the base).
    pub tip: Option<String>,
    /// Links hanging off the chain behind a moving joint (past the tip, or beside the
    /// chain): `lump` them into the body they hang from at their joints' zero position
    /// (default), or `drop` them.
    #[serde(default)]
    pub beyond_tip: BeyondTip,
    /// Replace an invalid link inertia (not positive definite, singular, or breaking the
    /// triangle inequality) by the nearest valid one and report it (default false: an
    /// error naming the link).
    #[serde(default)]
    pub repair_inertia: bool,
    /// Angle tolerance of the axis classification, rad (default 1e-5).
    #[serde(default = "default_angle_tolerance")]
    pub axis_angle_tolerance: f64,
    /// Distance tolerance of the axis classification, m (default 1e-6).
    #[serde(default = "default_distance_tolerance")]
    pub axis_distance_tolerance: f64,
}

fn default_angle_tolerance() -> f64 {
    AxisTolerances::default().angle
}

fn default_distance_tolerance() -> f64 {
    AxisTolerances::default().distance
}

fn one() -> f64 {
    1.0
}

/// `[motors]`: per transmission line k = 1..n+1.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MotorsSection {
    /// Inertia of input link k (rotor and first gear) about its own axis, kg m^2.
    pub input_inertia: Vec<f64>,
    /// Direction of motor k's torque on its input link, +1 or -1 along the link's axis.
    pub direction: Vec<i32>,
    /// Largest torque of each motor, N m (default: from the URDF's `effort` limits, else
    /// 1 N m each; see `Model::ratings`).
    pub torque_max: Option<Vec<f64>>,
    /// Preload as a fraction of the largest torque (default 0.05, at most 0.10).
    #[serde(default = "default_preload")]
    pub preload_fraction: f64,
}

fn default_preload() -> f64 {
    0.05
}

/// `[design]`: choices the designer may fix; the rest is chosen by rbr.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSection {
    /// Structure label, e.g. `g^2s^2-7`; default: the best admissible one.
    pub structure: Option<String>,
    /// Values for the free parameters of the solution family.
    #[serde(default)]
    pub free: Vec<FreeChoice>,
    /// Scale the first-stage ratios so the laid-out train, gears included, has the largest
    /// acceleration capacity (default true; false keeps the paper's rotor-only match).
    #[serde(default = "yes")]
    pub gear_match: bool,
}

/// A model without a `[design]` table gets every documented default (the same as an
/// empty table).
impl Default for DesignSection {
    fn default() -> Self {
        toml::from_str("").expect("every field of [design] has a default")
    }
}

fn yes() -> bool {
    true
}

/// A free parameter fixed by the designer: the inertia share ratio
/// `w_line A(joint,line)^2 / (w_ref A(joint,ref)^2)` (the paper's k^2 for joint 3,
/// lines 3 over 1, with equal input inertias).
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FreeChoice {
    /// Joint, 1-based.
    pub joint: usize,
    /// Transmission line (column of A), 1-based.
    pub line: usize,
    /// Reference line, 1-based.
    pub reference_line: usize,
    /// Value of the share ratio (> 0).
    pub share_ratio: f64,
}
