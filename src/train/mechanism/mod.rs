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
use nalgebra::{DVector, Vector3};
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

/// Gravity in the base frame of every arm: 9.81 m/s^2 along -z (URDF's z up).
pub fn standard_gravity() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -9.81)
}

/// Generalized gravity torques on the primary joints (N m) for gravity `g` (m/s^2, world),
/// gears moving with their bearing links: `sum m J_v^T g` over links and gears.
pub fn gravity_torques(mech: &Mechanism, q: &[f64], g: &Vector3<f64>) -> DVector<f64> {
    let posed = mech.arm.pose(q);
    let n = mech.arm.dof();
    let mut tau = DVector::zeros(n);
    let mut add = |mass: f64, c: Vector3<f64>, upto: usize| {
        for j in 0..upto {
            tau[j] += posed.axes[j].cross(&(c - posed.points[j])).dot(&(g * mass));
        }
    };
    for i in 1..=n {
        let l = &mech.arm.links[i].inertial;
        add(
            l.mass,
            (posed.link_poses[i] * nalgebra::Point3::from(l.com)).coords,
            i,
        );
    }
    for gear in &mech.train.gears {
        let c = (posed.link_poses[gear.bearing] * gear.origin.isometry())
            .translation
            .vector;
        add(gear.mass, c, gear.bearing);
    }
    tau
}
