//! What a model file carries for the later stages: the joint limit, the motors' ratings,
//! the gear-train settings and the plant profile. Every stage may read these; they import no stage.

use serde::{Deserialize, Serialize};

/// Largest number of joints rbr designs for (n+1 <= 7 motors).
pub const MAX_DOF: usize = 6;

/// Standard modules (ISO 54, series 1), m.
pub const STANDARD_MODULES: [f64; 11] = [
    0.5e-3, 0.6e-3, 0.8e-3, 1.0e-3, 1.25e-3, 1.5e-3, 2.0e-3, 2.5e-3, 3.0e-3, 4.0e-3, 5.0e-3,
];

/// Choices for laying out gear trains (model file `[gears]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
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

/// The plant profile of every run (the controller is the same; it is not told).
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Plant {
    /// Mesh loss: each mesh's sliding friction takes this fraction of the power it carries
    /// (a Coulomb torque `loss/2 |F| r` on each of its gears against its rotation).
    pub mesh_loss: f64,
    /// Rolling-bearing friction coefficient of every gear bearing, at a bore radius of
    /// `sim::plant::BORE_RATIO` times the gear's smallest pitch radius, under its mesh forces and
    /// weight.
    pub bearing_friction: f64,
    /// Viscous (grease) drag of every gear bearing: the torque that equals the dry friction
    /// under the gear's own weight at `sim::plant::VISCOUS_REFERENCE_RATE`.
    pub bearing_viscous: bool,
    /// Joint encoder counts per revolution (0: exact angles).
    pub joint_counts: u32,
    /// Motor encoder counts per revolution; the rotor rates are differenced over one
    /// controller period (0: exact rates).
    pub motor_counts: u32,
    /// Controller periods between the sensor reading and the command taking effect.
    pub latency: usize,
    /// The plant's inertias and masses over those of the controller's model, less 1
    /// (0.05: the plant is 5 % heavier than the controller believes).
    pub inertia_error: f64,
}

impl Plant {
    /// The controller's own model: no friction beyond the URDF's joint damping, exact
    /// sensors, no latency, exact inertias.
    pub fn ideal() -> Plant {
        Plant {
            mesh_loss: 0.0,
            bearing_friction: 0.0,
            bearing_viscous: false,
            joint_counts: 0,
            motor_counts: 0,
            latency: 0,
            inertia_error: 0.0,
        }
    }

    /// A plant as built: spur meshes at 99 % efficiency (KHK Gear Technical Reference gives
    /// 98-99.5 % for ground spur gears), deep-groove ball bearings at friction coefficient
    /// 0.0015 (SKF rolling bearings catalogue), grease drag, 17-bit joint and 14-bit motor
    /// encoders, one controller period of latency, and a plant 5 % heavier than the model.
    pub fn realistic() -> Plant {
        Plant {
            mesh_loss: 0.01,
            bearing_friction: 0.0015,
            bearing_viscous: true,
            joint_counts: 1 << 17,
            motor_counts: 1 << 14,
            latency: 1,
            inertia_error: 0.05,
        }
    }

    /// Whether this is the ideal plant.
    pub fn is_ideal(&self) -> bool {
        *self == Plant::ideal()
    }

    /// An angle (rad) as an encoder of `counts` per revolution reads it.
    pub fn quantize(angle: f64, counts: u32) -> f64 {
        if counts == 0 {
            return angle;
        }
        let step = 2.0 * std::f64::consts::PI / f64::from(counts);
        (angle / step).round() * step
    }
}
