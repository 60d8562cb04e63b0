//! What a model file carries for the later stages: the joint limit, the motors' ratings and
//! the gear-train settings. Every stage may read these; they import no stage.

use serde::{Deserialize, Serialize};

/// Largest number of joints rbr designs for (n+1 <= 7 motors).
pub const MAX_DOF: usize = 6;

/// Standard modules (ISO 54, series 1), m.
pub const STANDARD_MODULES: [f64; 11] = [
    0.5e-3, 0.6e-3, 0.8e-3, 1.0e-3, 1.25e-3, 1.5e-3, 2.0e-3, 2.5e-3, 3.0e-3, 4.0e-3, 5.0e-3,
];

/// Choices for laying out gear trains (model file `[gears]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GearSettings {
    /// Modules to choose from, m (default: ISO 54 series 1, 0.5 to 5 mm).
    #[serde(default = "default_modules")]
    pub modules: Vec<f64>,
    /// Module of the motor stages (rotor to first transfer gear), m.
    #[serde(default = "default_motor_module")]
    pub motor_module: f64,
    /// Gear material density, kg/m^3 (default 7850, steel).
    #[serde(default = "default_density")]
    pub density: f64,
    /// Face width in modules (default 6).
    #[serde(default = "default_face")]
    pub face_width_modules: f64,
    /// Circumferential backlash in modules (default 0.04, about AGMA's normal class).
    #[serde(default = "default_backlash")]
    pub backlash_modules: f64,
    /// Mesh stiffness per face width, N/m per m (default 1.4e10: ISO 6336's 14 N/(mm um)).
    #[serde(default = "default_stiffness")]
    pub stiffness_per_width: f64,
    /// Mesh damping ratio (default 0.05).
    #[serde(default = "default_damping")]
    pub damping_ratio: f64,
    /// Tooth limits and ratio tolerance.
    #[serde(default)]
    pub teeth: ToothLimits,
    /// Largest number of idlers between two parallel axes (default 3).
    #[serde(default = "default_idlers")]
    pub max_idlers: usize,
}

fn default_modules() -> Vec<f64> {
    STANDARD_MODULES.to_vec()
}
fn default_motor_module() -> f64 {
    0.5e-3
}
fn default_density() -> f64 {
    7850.0
}
fn default_face() -> f64 {
    6.0
}
fn default_backlash() -> f64 {
    0.04
}
fn default_stiffness() -> f64 {
    1.4e10
}
fn default_damping() -> f64 {
    0.05
}
fn default_idlers() -> usize {
    3
}

impl Default for GearSettings {
    fn default() -> Self {
        toml::from_str("").expect("all fields have defaults")
    }
}

/// Limits of the search.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToothLimits {
    /// Fewest teeth on any gear (default 12).
    #[serde(default = "default_min")]
    pub min: u32,
    /// Most teeth on any gear (default 150).
    #[serde(default = "default_max")]
    pub max: u32,
    /// Largest relative error of a realized ratio (default 0.005).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Most stages for one ratio (default 3).
    #[serde(default = "default_stages")]
    pub max_stages: usize,
}

fn default_min() -> u32 {
    12
}
fn default_max() -> u32 {
    150
}
fn default_tolerance() -> f64 {
    0.005
}
fn default_stages() -> usize {
    3
}

impl Default for ToothLimits {
    fn default() -> Self {
        ToothLimits {
            min: default_min(),
            max: default_max(),
            tolerance: default_tolerance(),
            max_stages: default_stages(),
        }
    }
}

/// Inputs of a motor: direction, torque limit and preload (N m).
#[derive(Clone, Copy, Debug)]
pub struct MotorRating {
    /// Largest torque, N m.
    pub torque_max: f64,
    /// Preload, N m.
    pub preload: f64,
}
