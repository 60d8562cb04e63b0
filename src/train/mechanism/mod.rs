//! The mechanism file: a URDF with the primary links and every gear as a link, plus the
//! gear meshes and motors as extension elements in the `rbr:` namespace
//! (`urn:rbr:gear-train:1`). Standard URDF parsers read the links and joints and skip
//! the extension; rbr reads both with its own XML pass (urdf-rs drops unknown elements).
//!
//! Extension schema (all lengths m, torques N m, angles rad):
//! - `<rbr:gear link line role bearing fixed mass inertia="ixx iyy izz">` with
//!   `<rbr:wheel teeth module kind="spur|bevel" axial_offset/>` children;
//! - `<rbr:mesh name line gear_a wheel_a gear_b wheel_b carrier ratio backlash stiffness
//!   damping_ratio/>`: `ratio` = rate of gear_b over rate of gear_a, both relative to the
//!   carrier about their own axes; backlash on the pitch circle; stiffness N/m;
//! - `<rbr:motor name line rotor stator direction torque_max preload/>`;
//! - `<rbr:design structure posture="q1 q2 …"/>`.

mod read;
mod write;

use crate::arm::PrimaryArm;
use crate::design::Design;
use crate::error::{InputError, Result};
use crate::model::Model;
use crate::train::GearTrain;
pub use read::{load, parse};

/// Namespace URI of the extension elements.
pub const NAMESPACE: &str = "urn:rbr:gear-train:1";

/// The mechanism: primary arm, design posture and gear train.
#[derive(Clone, Debug, PartialEq)]
pub struct Mechanism {
    /// Robot name.
    pub name: String,
    /// Structure label of the design.
    pub structure: String,
    /// The primary arm.
    pub arm: PrimaryArm,
    /// Design posture, rad.
    pub posture: Vec<f64>,
    /// Gears, meshes, motors.
    pub train: GearTrain,
}

impl Mechanism {
    /// Lay out the gear train of a design on the model's primary arm.
    pub fn from_design(model: &Model, design: &Design) -> Result<Mechanism> {
        let (arm, posture) = model.arm.clone().ok_or_else(|| {
            InputError::new(
                "the gear train is laid out on the primary arm, but the model gives M_p only",
            )
            .in_file(&model.path)
            .field("primary")
            .fix("describe the arm with `urdf` and `posture` in [primary]")
        })?;
        let train = crate::train::layout(
            design,
            &arm,
            &posture,
            &model.gears,
            &model.ratings(&design.a()),
            &model.axis_tolerances,
        )
            .map_err(|e| InputError::new(e.message).in_file(&model.path).field("gears").fix("change the tooth limits, tolerance, modules or idler count in [gears], or the arm's geometry"))?;
        let arm = PrimaryArm {
            name: model.name.clone(),
            ..arm
        };
        Ok(Mechanism {
            name: model.name.clone(),
            structure: design.label.clone(),
            arm,
            posture,
            train,
        })
    }
}
