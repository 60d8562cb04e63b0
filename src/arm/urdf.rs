//! Reading the primary arm from a URDF: the chain of revolute joints from the root link,
//! each link's inertia checked.

use super::{ArmJoint, ArmLink, Pose, PrimaryArm, RigidInertia};
use crate::error::{InputError, Result};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::path::Path;

/// Read a primary arm from a URDF file (errors name the file and the element).
pub fn load_urdf(path: &Path) -> Result<PrimaryArm> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError::new(format!("cannot read the URDF: {e}")).in_file(path))?;
    parse_urdf(&text).map_err(|e| e.in_file(path))
}

fn pose_of(p: &urdf_rs::Pose) -> Pose {
    Pose {
        xyz: p.xyz.0,
        rpy: p.rpy.0,
    }
}

/// Parse a primary-arm URDF: a single chain of revolute (or continuous) joints from the
/// root link.
pub fn parse_urdf(text: &str) -> Result<PrimaryArm> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| {
        InputError::new(format!("URDF does not parse: {e}"))
            .fix("check the XML and the URDF elements")
    })?;
    let link_names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
    for j in &robot.joints {
        for (role, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !link_names.contains(&l.as_str()) {
                return Err(InputError::new(format!("{role} link `{l}` is not defined"))
                    .field(format!("joint `{}`", j.name))
                    .fix("add the <link> or correct the name"));
            }
        }
    }
    let roots: Vec<&str> = link_names
        .iter()
        .copied()
        .filter(|l| !robot.joints.iter().any(|j| j.child.link == *l))
        .collect();
    if roots.len() != 1 {
        return Err(InputError::new(format!(
            "expected one root link, found {}: {}",
            roots.len(),
            roots.join(", ")
        ))
        .fix("the primary arm must be one chain from a base link"));
    }
    let mut links = Vec::new();
    let mut joints = Vec::new();
    let mut current = roots[0].to_string();
    loop {
        let link = robot
            .links
            .iter()
            .find(|l| l.name == current)
            .expect("checked above");
        let inertial = RigidInertia {
            mass: link.inertial.mass.value,
            com: Vector3::from(link.inertial.origin.xyz.0),
            inertia: {
                let i = &link.inertial.inertia;
                let r = UnitQuaternion::from_euler_angles(
                    link.inertial.origin.rpy.0[0],
                    link.inertial.origin.rpy.0[1],
                    link.inertial.origin.rpy.0[2],
                )
                .to_rotation_matrix();
                let local = Matrix3::new(
                    i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
                );
                r.matrix() * local * r.matrix().transpose()
            },
        };
        if !links.is_empty() {
            inertial.check().map_err(|why| {
                InputError::new(format!("invalid inertial: {why}"))
                    .field(format!("link `{current}`"))
            })?;
        }
        links.push(ArmLink {
            name: current.clone(),
            inertial,
        });
        let children: Vec<&urdf_rs::Joint> = robot
            .joints
            .iter()
            .filter(|j| j.parent.link == current)
            .collect();
        match children.as_slice() {
            [] => break,
            [j] => {
                if !matches!(
                    j.joint_type,
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
                ) {
                    return Err(InputError::new(format!(
                        "joint type {:?} in the primary chain",
                        j.joint_type
                    ))
                    .field(format!("joint `{}`", j.name))
                    .fix("the equivalent open-loop chain has revolute joints only"));
                }
                let axis = Vector3::from(j.axis.xyz.0);
                if !(axis.norm() > 1e-9) {
                    return Err(InputError::new("zero axis")
                        .field(format!("joint `{}`", j.name))
                        .fix("give a non-zero <axis xyz>"));
                }
                joints.push(ArmJoint {
                    name: j.name.clone(),
                    origin: pose_of(&j.origin),
                    axis,
                    limit: [
                        j.limit.lower,
                        j.limit.upper,
                        j.limit.effort,
                        j.limit.velocity,
                    ],
                    damping: j.dynamics.as_ref().map_or(0.0, |d| d.damping),
                });
                current = j.child.link.clone();
            }
            many => {
                return Err(InputError::new(format!(
                    "link `{current}` has {} child joints",
                    many.len()
                ))
                .fix("the primary arm must be a single chain"));
            }
        }
    }
    if joints.is_empty() || joints.len() > crate::spec::MAX_DOF {
        return Err(InputError::new(format!(
            "the chain has {} joints; rbr handles 1 to {}",
            joints.len(),
            crate::spec::MAX_DOF
        )));
    }
    Ok(PrimaryArm {
        name: robot.name,
        links,
        joints,
    })
}
