//! The gear train: every gear body of every transmission line, its teeth, axis, bearing
//! link and the meshes between gears with their carriers; built from a design and the
//! primary arm (paper step 6), and analysed back into a structure matrix and the
//! reflected inertia of the secondary links.
//!
//! Indexing: joint j (0-based) connects link j to link j+1 (link 0 is the base). Line k
//! driving joints f..=l has its motor on link f (the stator), its rotor on an axis parallel
//! to joint f's, a transfer gear on each joint axis it crosses (on joint j's axis, borne by
//! link j), and its last gear fixed to link l+1. Between the axes of joints j and j+1 the
//! carrier is link j+1: a bevel pair when the axes intersect at right angles, a spur pair
//! with idlers across parallel axes.
//!
//! Kinematic sign convention: a mesh's `ratio` is `w_b/c . u_b = ratio * w_a/c . u_a`, the
//! rotation rates of both gears relative to the carrier about their own axes `u`.

mod graph;
mod inertia;
mod layout;
pub mod matching;
pub mod mechanism;
pub mod teeth;

pub use crate::arm::Pose;
use crate::arm::RigidInertia;
pub use graph::{
    TrainChecks, bearing_relative_to_carrier, check, gear_rates, realized_structure_matrix,
    structure_matrix,
};
pub use inertia::{
    inertia_derivatives, inertia_from_rates, secondary_inertia, total_inertia, velocity_torques,
    velocity_torques_at, velocity_torques_from,
};
pub use layout::layout;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The toothed wheel kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum WheelKind {
    /// External spur gear.
    Spur,
    /// Bevel gear (any shaft angle from 10 to 170 degrees).
    Bevel,
}

/// One toothed wheel on a gear body.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Wheel {
    /// Number of teeth.
    pub teeth: u32,
    /// Module, m.
    pub module: f64,
    /// Kind.
    pub kind: WheelKind,
    /// Offset of the wheel's mid-plane along the body's axis (z), m.
    pub axial_offset: f64,
}

impl Wheel {
    /// A spur wheel.
    pub fn spur(teeth: u32, module: f64, axial_offset: f64) -> Self {
        Wheel {
            teeth,
            module,
            kind: WheelKind::Spur,
            axial_offset,
        }
    }
    /// Pitch radius, m.
    pub fn pitch_radius(&self) -> f64 {
        self.module * f64::from(self.teeth) / 2.0
    }
}

/// What a gear body does in its line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum GearRole {
    /// The input link: the motor's rotor with its pinion.
    Rotor,
    /// An intermediate compound gear of a multi-stage reduction.
    Compound,
    /// An idler (center distance and sign).
    Idler,
    /// The transfer gear on a joint axis (joint 1-based).
    Transfer,
}

/// A gear body (a secondary link).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Gear {
    /// URDF link name.
    pub name: String,
    /// Transmission line, 1-based.
    pub line: usize,
    /// Role.
    pub role: GearRole,
    /// Primary link bearing it (index, 0 = base).
    pub bearing: usize,
    /// Gear frame in the bearing link's frame; the gear turns about its frame's z axis.
    pub origin: Pose,
    /// Fixed to its bearing link (the line's last gear).
    pub fixed: bool,
    /// Its wheels.
    pub wheels: Vec<Wheel>,
    /// kg.
    pub mass: f64,
    /// Principal moments about the gear frame's x, y, z axes at its origin, kg m^2.
    pub inertia: [f64; 3],
}

impl Gear {
    /// As a rigid inertia in the gear frame.
    pub fn rigid_inertia(&self) -> RigidInertia {
        RigidInertia {
            mass: self.mass,
            com: Vector3::zeros(),
            inertia: Matrix3::from_diagonal(&Vector3::from(self.inertia)),
        }
    }
}

/// A gear mesh: wheel `wheel_a` of gear `a` drives wheel `wheel_b` of gear `b`, both
/// relative to the carrier link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct GearMesh {
    /// Name.
    pub name: String,
    /// Line, 1-based.
    pub line: usize,
    /// Gear index (into `GearTrain::gears`) and wheel index of the driving side.
    pub a: (usize, usize),
    /// The driven side.
    pub b: (usize, usize),
    /// Carrier: the primary link holding both axes.
    pub carrier: usize,
    /// Kinematic ratio `w_b/c . u_b / (w_a/c . u_a)` (sign included).
    pub ratio: f64,
    /// Circumferential backlash on the pitch circle, m.
    pub backlash: f64,
    /// Mesh stiffness along the line of action, N/m.
    pub stiffness: f64,
    /// Damping ratio of the mesh.
    pub damping_ratio: f64,
}

/// A unidirectional motor between a rotor and its stator link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Motor {
    /// Name.
    pub name: String,
    /// Line, 1-based.
    pub line: usize,
    /// Rotor gear index.
    pub rotor: usize,
    /// Stator link index.
    pub stator: usize,
    /// +1 or -1: the sign of the torque on the rotor about its axis.
    pub direction: i8,
    /// Largest torque, N m.
    pub torque_max: f64,
    /// Preload torque, N m (kept at or above it in its direction).
    pub preload: f64,
}

/// All gears, meshes and motors of a mechanism.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct GearTrain {
    /// Gear bodies.
    pub gears: Vec<Gear>,
    /// Meshes.
    pub meshes: Vec<GearMesh>,
    /// Motors.
    pub motors: Vec<Motor>,
}

impl GearTrain {
    /// Indices of the gears that turn on their bearings (not fixed to them), in train order:
    /// the gear coordinates of the simulation and the columns of the gear-rate analysis.
    pub fn free_gears(&self) -> Vec<usize> {
        (0..self.gears.len())
            .filter(|&g| !self.gears[g].fixed)
            .collect()
    }

    /// The two gears' axial inertias reduced to a mesh's line of action, kg:
    /// `1 / (r_a^2 / J_a + r_b^2 / J_b)` (r: pitch radii of the meshing wheels).
    pub fn mesh_inertia(&self, m: &GearMesh) -> f64 {
        let (ga, gb) = (&self.gears[m.a.0], &self.gears[m.b.0]);
        let ra = ga.wheels[m.a.1].pitch_radius();
        let rb = gb.wheels[m.b.1].pitch_radius();
        1.0 / (ra * ra / ga.inertia[2] + rb * rb / gb.inertia[2])
    }

    /// The train without transmission line `line` (1-based): its gears, meshes and motor
    /// removed, indices renumbered, lines kept as named.
    pub fn without_line(&self, line: usize) -> GearTrain {
        let keep: Vec<usize> = (0..self.gears.len())
            .filter(|&g| self.gears[g].line != line)
            .collect();
        let index = |g: usize| keep.iter().position(|&k| k == g).expect("kept gear");
        GearTrain {
            gears: keep.iter().map(|&g| self.gears[g].clone()).collect(),
            meshes: self
                .meshes
                .iter()
                .filter(|m| m.line != line)
                .map(|m| GearMesh {
                    a: (index(m.a.0), m.a.1),
                    b: (index(m.b.0), m.b.1),
                    ..m.clone()
                })
                .collect(),
            motors: self
                .motors
                .iter()
                .filter(|m| m.line != line)
                .map(|m| Motor {
                    rotor: index(m.rotor),
                    ..m.clone()
                })
                .collect(),
        }
    }
}

/// A ratio the layout cannot realize.
#[derive(Clone, Debug, PartialEq)]
pub struct LayoutError {
    /// What and where.
    pub message: String,
}

fn err(message: String) -> LayoutError {
    LayoutError { message }
}
