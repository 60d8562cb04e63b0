//! Reading a mechanism file back: the URDF's links and joints and the `rbr:` extension
//! elements, each checked, errors naming the element and attribute.

use super::{Mechanism, NAMESPACE};
use crate::arm::{ArmJoint, ArmLink, Pose, PrimaryArm, RigidInertia};
use crate::error::{InputError, Result};
use crate::train::{Gear, GearMesh, GearRole, GearTrain, Motor, Wheel, WheelKind};
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

/// Read a mechanism URDF written by [`Mechanism::to_urdf`] (or by hand in its schema).
pub fn load(path: &Path) -> Result<Mechanism> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError::new(format!("cannot read the mechanism file: {e}")).in_file(path)
    })?;
    parse(&text).map_err(|e| e.in_file(path))
}

fn attr<'a>(n: &roxmltree::Node<'a, '_>, name: &str) -> Result<&'a str> {
    n.attribute(name).ok_or_else(|| {
        InputError::new(format!("missing attribute `{name}`")).field(element_name(n))
    })
}

fn element_name(n: &roxmltree::Node) -> String {
    let tag = n.tag_name().name();
    match n.attribute("name").or(n.attribute("link")) {
        Some(v) => format!("<{tag} {v}>"),
        None => format!("<{tag}>"),
    }
}

fn parse_f64s(n: &roxmltree::Node, name: &str, count: usize) -> Result<Vec<f64>> {
    let raw = attr(n, name)?;
    let v: std::result::Result<Vec<f64>, _> = raw.split_whitespace().map(str::parse).collect();
    match v {
        Ok(v) if v.len() == count || count == 0 => Ok(v),
        _ => Err(InputError::new(format!(
            "attribute `{name}` = \"{raw}\" is not {} number(s)",
            if count == 0 {
                "a list of".to_string()
            } else {
                count.to_string()
            }
        ))
        .field(element_name(n))),
    }
}

fn parse_f64(n: &roxmltree::Node, name: &str) -> Result<f64> {
    Ok(parse_f64s(n, name, 1)?[0])
}

fn parse_usize(n: &roxmltree::Node, name: &str) -> Result<usize> {
    let raw = attr(n, name)?;
    raw.parse().map_err(|_| {
        InputError::new(format!(
            "attribute `{name}` = \"{raw}\" is not a whole number"
        ))
        .field(element_name(n))
    })
}

fn child<'a, 'i>(n: &roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    n.children().find(|c| {
        c.is_element() && c.tag_name().name() == tag && c.tag_name().namespace().is_none()
    })
}

fn pose_of(n: Option<roxmltree::Node>) -> Result<Pose> {
    match n {
        None => Ok(Pose {
            xyz: [0.0; 3],
            rpy: [0.0; 3],
        }),
        Some(o) => {
            let xyz = if o.has_attribute("xyz") {
                parse_f64s(&o, "xyz", 3)?
            } else {
                vec![0.0; 3]
            };
            let rpy = if o.has_attribute("rpy") {
                parse_f64s(&o, "rpy", 3)?
            } else {
                vec![0.0; 3]
            };
            Ok(Pose {
                xyz: [xyz[0], xyz[1], xyz[2]],
                rpy: [rpy[0], rpy[1], rpy[2]],
            })
        }
    }
}

fn inertial_of(link: &roxmltree::Node) -> Result<RigidInertia> {
    let Some(inertial) = child(link, "inertial") else {
        return Err(InputError::new("no <inertial>").field(element_name(link)));
    };
    let origin = pose_of(child(&inertial, "origin"))?;
    let mass = parse_f64(
        &child(&inertial, "mass")
            .ok_or_else(|| InputError::new("no <mass>").field(element_name(link)))?,
        "value",
    )?;
    let i = child(&inertial, "inertia")
        .ok_or_else(|| InputError::new("no <inertia>").field(element_name(link)))?;
    let g = |k: &str| parse_f64(&i, k);
    let local = Matrix3::new(
        g("ixx")?,
        g("ixy")?,
        g("ixz")?,
        g("ixy")?,
        g("iyy")?,
        g("iyz")?,
        g("ixz")?,
        g("iyz")?,
        g("izz")?,
    );
    let r = origin.isometry().rotation.to_rotation_matrix();
    let inertia = if origin.rpy == [0.0; 3] {
        local
    } else {
        r.matrix() * local * r.matrix().transpose()
    };
    Ok(RigidInertia {
        mass,
        com: Vector3::from(origin.xyz),
        inertia,
    })
}

/// Parse mechanism URDF text.
pub fn parse(text: &str) -> Result<Mechanism> {
    let doc = roxmltree::Document::parse(text)
        .map_err(|e| InputError::new(format!("the mechanism file is not XML: {e}")))?;
    let robot = doc.root_element();
    let gear_nodes: Vec<_> = robot.children().filter(|n| ext(n, "gear")).collect();
    let gear_names: Vec<&str> = gear_nodes
        .iter()
        .map(|n| attr(n, "link"))
        .collect::<Result<_>>()?;
    let file = File {
        links: robot.children().filter(|n| std_el(n, "link")).collect(),
        joints: robot.children().filter(|n| std_el(n, "joint")).collect(),
        gear_names,
    };
    for g in &file.gear_names {
        if file.link_named(g).is_none() {
            return Err(InputError::new(format!("gear `{g}` has no <link>"))
                .field(format!("<rbr:gear {g}>")));
        }
    }
    let (arm_links, arm_joints) = file.primary_chain()?;
    let link_index = |name: &str, what: &str, owner: &str| -> Result<usize> {
        arm_links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| {
                InputError::new(format!("{what} `{name}` is not a primary link"))
                    .field(owner.to_string())
            })
    };
    let gears = gear_nodes
        .iter()
        .map(|n| file.gear(n, &link_index))
        .collect::<Result<Vec<_>>>()?;
    let gear_index = |name: &str, what: &str, owner: &str| -> Result<usize> {
        gears
            .iter()
            .position(|g: &Gear| g.name == name)
            .ok_or_else(|| {
                InputError::new(format!("{what} `{name}` is not a gear link"))
                    .field(owner.to_string())
                    .fix("name a link declared by an <rbr:gear>")
            })
    };
    let meshes = robot
        .children()
        .filter(|n| ext(n, "mesh"))
        .map(|n| mesh(&n, &gears, &gear_index, &link_index))
        .collect::<Result<Vec<_>>>()?;
    let motors = robot
        .children()
        .filter(|n| ext(n, "motor"))
        .map(|n| motor(&n, &gears, &gear_index, &link_index))
        .collect::<Result<Vec<_>>>()?;
    let design = robot.children().find(|n| ext(n, "design")).ok_or_else(|| {
        InputError::new("no <rbr:design> element")
            .fix("a mechanism file written by `rbr design -o` has one")
    })?;
    let posture = parse_f64s(&design, "posture", 0)?;
    if posture.len() != arm_joints.len() {
        return Err(InputError::new(format!(
            "posture has {} angles for {} joints",
            posture.len(),
            arm_joints.len()
        ))
        .field("<rbr:design>"));
    }
    Ok(Mechanism {
        name: attr(&robot, "name")?.to_string(),
        structure: attr(&design, "structure")?.to_string(),
        arm: PrimaryArm {
            name: attr(&robot, "name")?.to_string(),
            links: arm_links,
            joints: arm_joints,
        },
        posture,
        train: GearTrain {
            gears,
            meshes,
            motors,
        },
    })
}

/// An `rbr:` extension element named `tag`.
fn ext(n: &roxmltree::Node, tag: &str) -> bool {
    n.is_element() && n.tag_name().name() == tag && n.tag_name().namespace() == Some(NAMESPACE)
}

/// A standard URDF element named `tag`.
fn std_el(n: &roxmltree::Node, tag: &str) -> bool {
    n.is_element() && n.tag_name().name() == tag && n.tag_name().namespace().is_none()
}

/// Index of a named link or gear, or an error naming the element that refers to it.
type IndexOf<'f> = dyn Fn(&str, &str, &str) -> Result<usize> + 'f;

/// The URDF elements of a mechanism file.
struct File<'a, 'i> {
    links: Vec<roxmltree::Node<'a, 'i>>,
    joints: Vec<roxmltree::Node<'a, 'i>>,
    gear_names: Vec<&'a str>,
}

impl<'a, 'i> File<'a, 'i> {
    fn link_named(&self, name: &str) -> Option<&roxmltree::Node<'a, 'i>> {
        self.links
            .iter()
            .find(|l| l.attribute("name") == Some(name))
    }

    fn joint_of_child(&self, c: &str) -> Option<&roxmltree::Node<'a, 'i>> {
        self.joints
            .iter()
            .find(|j| child(j, "child").and_then(|n| n.attribute("link")) == Some(c))
    }

    fn is_gear(&self, link: &str) -> bool {
        self.gear_names.contains(&link)
    }

    /// The primary chain: the links that are not gears, from the root, and their joints.
    fn primary_chain(&self) -> Result<(Vec<ArmLink>, Vec<ArmJoint>)> {
        let roots: Vec<_> = self
            .links
            .iter()
            .filter(|l| !self.is_gear(l.attribute("name").unwrap_or("")))
            .filter(|l| {
                self.joint_of_child(l.attribute("name").unwrap_or(""))
                    .is_none()
            })
            .collect();
        if roots.len() != 1 {
            return Err(InputError::new(format!(
                "expected one root link among the primary links, found {}",
                roots.len()
            )));
        }
        let mut arm_links = vec![ArmLink {
            name: attr(roots[0], "name")?.to_string(),
            inertial: inertial_of(roots[0])?,
        }];
        let mut arm_joints = Vec::new();
        loop {
            let parent = arm_links.last().expect("root").name.clone();
            let next: Vec<_> = self
                .joints
                .iter()
                .filter(|j| {
                    child(j, "parent").and_then(|n| n.attribute("link")) == Some(parent.as_str())
                })
                .filter(|j| {
                    !self.is_gear(
                        child(j, "child")
                            .and_then(|n| n.attribute("link"))
                            .unwrap_or(""),
                    )
                })
                .collect();
            let Some(j) = next.first() else { break };
            if next.len() > 1 {
                return Err(InputError::new(format!(
                    "primary link `{parent}` has {} primary child joints",
                    next.len()
                )));
            }
            let child_name = child(j, "child")
                .and_then(|n| n.attribute("link"))
                .ok_or_else(|| InputError::new("no <child link>").field(element_name(j)))?;
            let link = self.link_named(child_name).ok_or_else(|| {
                InputError::new(format!("child link `{child_name}` is not defined"))
                    .field(element_name(j))
            })?;
            arm_joints.push(primary_joint(j)?);
            arm_links.push(ArmLink {
                name: child_name.to_string(),
                inertial: inertial_of(link)?,
            });
        }
        Ok((arm_links, arm_joints))
    }

    /// A gear from its `<rbr:gear>` element and the joint that attaches its link.
    fn gear(&self, n: &roxmltree::Node, link_index: &IndexOf) -> Result<Gear> {
        let name = attr(n, "link")?.to_string();
        let owner = format!("<rbr:gear {name}>");
        let joint = self.joint_of_child(&name).ok_or_else(|| {
            InputError::new(format!("gear link `{name}` has no joint")).field(owner.clone())
        })?;
        let bearing_name = child(joint, "parent")
            .and_then(|p| p.attribute("link"))
            .unwrap_or("");
        let bearing = link_index(bearing_name, "bearing link", &owner)?;
        let inertia = parse_f64s(n, "inertia", 3)?;
        let role = match attr(n, "role")? {
            "rotor" => GearRole::Rotor,
            "compound" => GearRole::Compound,
            "idler" => GearRole::Idler,
            "transfer" => GearRole::Transfer,
            other => return Err(InputError::new(format!("unknown role `{other}`")).field(owner)),
        };
        let mut wheels = Vec::new();
        for w in n.children().filter(|c| ext(c, "wheel")) {
            let kind = match attr(&w, "kind")? {
                "spur" => WheelKind::Spur,
                "bevel" => WheelKind::Bevel,
                other => {
                    return Err(
                        InputError::new(format!("unknown wheel kind `{other}`")).field(owner)
                    );
                }
            };
            let teeth = parse_usize(&w, "teeth")? as u32;
            wheels.push(Wheel {
                teeth,
                module: parse_f64(&w, "module")?,
                kind,
                axial_offset: parse_f64(&w, "axial_offset")?,
            });
        }
        Ok(Gear {
            name,
            line: parse_usize(n, "line")?,
            role,
            bearing,
            origin: pose_of(child(joint, "origin"))?,
            fixed: joint.attribute("type") == Some("fixed"),
            wheels,
            mass: parse_f64(n, "mass")?,
            inertia: [inertia[0], inertia[1], inertia[2]],
        })
    }
}

/// A primary joint: origin, axis (URDF default x), limits and damping.
fn primary_joint(j: &roxmltree::Node) -> Result<ArmJoint> {
    let axis = child(j, "axis")
        .map(|a| parse_f64s(&a, "xyz", 3))
        .transpose()?
        .unwrap_or(vec![1.0, 0.0, 0.0]);
    let limit = match child(j, "limit") {
        Some(l) => [
            parse_f64(&l, "lower")?,
            parse_f64(&l, "upper")?,
            parse_f64(&l, "effort")?,
            parse_f64(&l, "velocity")?,
        ],
        None => [0.0; 4],
    };
    let damping = child(j, "dynamics")
        .filter(|d| d.has_attribute("damping"))
        .map(|d| parse_f64(&d, "damping"))
        .transpose()?
        .unwrap_or(0.0);
    Ok(ArmJoint {
        name: attr(j, "name")?.to_string(),
        origin: pose_of(child(j, "origin"))?,
        axis: Vector3::new(axis[0], axis[1], axis[2]),
        limit,
        damping,
    })
}

/// A mesh from its `<rbr:mesh>` element; stiffness and backlash checked.
fn mesh(
    n: &roxmltree::Node,
    gears: &[Gear],
    gear_index: &IndexOf,
    link_index: &IndexOf,
) -> Result<GearMesh> {
    let name = attr(n, "name")?.to_string();
    let owner = format!("<rbr:mesh {name}>");
    let a = (
        gear_index(attr(n, "gear_a")?, "gear_a", &owner)?,
        parse_usize(n, "wheel_a")?,
    );
    let b = (
        gear_index(attr(n, "gear_b")?, "gear_b", &owner)?,
        parse_usize(n, "wheel_b")?,
    );
    for (g, w) in [a, b] {
        if w >= gears[g].wheels.len() {
            return Err(
                InputError::new(format!("gear `{}` has no wheel {w}", gears[g].name)).field(owner),
            );
        }
    }
    let stiffness = parse_f64(n, "stiffness")?;
    if !(stiffness.is_finite() && stiffness > 0.0) {
        return Err(
            InputError::new(format!("stiffness {stiffness} must be positive (N/m)")).field(owner),
        );
    }
    let backlash = parse_f64(n, "backlash")?;
    if !(backlash.is_finite() && backlash >= 0.0) {
        return Err(
            InputError::new(format!("backlash {backlash} must be zero or positive (m)"))
                .field(owner),
        );
    }
    Ok(GearMesh {
        line: parse_usize(n, "line")?,
        a,
        b,
        carrier: link_index(attr(n, "carrier")?, "carrier", &owner)?,
        ratio: parse_f64(n, "ratio")?,
        backlash,
        stiffness,
        damping_ratio: parse_f64(n, "damping_ratio")?,
        name,
    })
}

/// A motor from its `<rbr:motor>` element; its rotor must turn.
fn motor(
    n: &roxmltree::Node,
    gears: &[Gear],
    gear_index: &IndexOf,
    link_index: &IndexOf,
) -> Result<Motor> {
    let name = attr(n, "name")?.to_string();
    let owner = format!("<rbr:motor {name}>");
    let rotor = gear_index(attr(n, "rotor")?, "rotor", &owner)?;
    if gears[rotor].fixed {
        return Err(InputError::new(format!(
            "rotor `{}` is fixed to its link",
            gears[rotor].name
        ))
        .field(owner)
        .fix("a motor turns its rotor: give the rotor a continuous joint"));
    }
    let direction = match attr(n, "direction")? {
        "1" => 1,
        "-1" => -1,
        other => {
            return Err(
                InputError::new(format!("direction `{other}` must be 1 or -1")).field(owner),
            );
        }
    };
    Ok(Motor {
        line: parse_usize(n, "line")?,
        rotor,
        stator: link_index(attr(n, "stator")?, "stator", &owner)?,
        direction,
        torque_max: parse_f64(n, "torque_max")?,
        preload: parse_f64(n, "preload")?,
        name,
    })
}
