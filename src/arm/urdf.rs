//! Reading the primary arm from a URDF as others publish it: the chain of revolute and
//! continuous joints between a base link and a tip link, every link attached by a fixed
//! joint merged into the moving body it rides on (inertia lumped about that body's frame,
//! as Pinocchio and KDL do), what hangs off the chain past the tip lumped at its zero
//! position or left out, and each link's inertia checked (or repaired on request).
//!
//! urdf-rs is the reader; before it, one XML pass accepts what the specification's own
//! readers accept and urdf-rs does not: a `<limit>` without `velocity` (or `effort`) is
//! read with 0 there and a warning (rbr uses neither). Mesh files are never opened.

use super::{ArmJoint, ArmLink, Pose, PrimaryArm, RigidInertia};
use crate::error::{InputError, Result};
use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// What to do with links that hang off the chain through a moving joint: past the tip
/// (a gripper, its jaws) or beside the chain.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum BeyondTip {
    /// Lumped into the body they hang from, at their joints' zero position (default).
    #[default]
    Lump,
    /// Left out (their mass is not part of the arm).
    Drop,
}

/// Which chain of a URDF is the primary arm, and how its links are taken (model file
/// `[primary]`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ChainChoice {
    /// Base link (default: the URDF's root).
    pub base: Option<String>,
    /// Tip link (default: the end of the unique chain of moving joints below the base).
    pub tip: Option<String>,
    /// Links off the chain behind a moving joint.
    pub beyond_tip: BeyondTip,
    /// Replace an invalid link inertia by the nearest valid one (default: an error).
    pub repair_inertia: bool,
}

/// What reading an arm's URDF did, for the report.
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct ArmReading {
    /// Where the chain starts and ends (link names).
    pub base: String,
    /// Tip link.
    pub tip: String,
    /// Bodies made of more than one link, links left out, links frozen at zero.
    pub merged: Vec<String>,
    /// Inertias replaced (`repair_inertia`), with their principal moments before and after.
    pub repaired: Vec<String>,
    /// Accepted with a warning.
    pub warnings: Vec<String>,
}

/// Read a primary arm from a URDF file with the default chain (errors name the file and
/// the element).
pub fn load_urdf(path: &Path) -> Result<PrimaryArm> {
    read_urdf(path, &ChainChoice::default()).map(|(arm, _)| arm)
}

/// Read a primary arm from a URDF file. Errors in the file name it; errors in the choice
/// of chain name their `primary.` field (and the URDF in the message), for the caller to
/// name the model file.
pub fn read_urdf(path: &Path, choice: &ChainChoice) -> Result<(PrimaryArm, ArmReading)> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError::new(format!("cannot read the URDF: {e}")).in_file(path))?;
    parse_urdf_with(&text, choice).map_err(|e| {
        if e.field
            .as_deref()
            .is_some_and(|f| f.starts_with("primary."))
        {
            InputError {
                message: format!("{} (URDF {})", e.message, path.display()),
                ..e
            }
        } else {
            e.in_file(path)
        }
    })
}

/// Parse a primary-arm URDF with the default chain.
pub fn parse_urdf(text: &str) -> Result<PrimaryArm> {
    parse_urdf_with(text, &ChainChoice::default()).map(|(arm, _)| arm)
}

fn pose_of(p: &urdf_rs::Pose) -> Pose {
    Pose {
        xyz: p.xyz.0,
        rpy: p.rpy.0,
    }
}

/// `<limit>` elements without `velocity` get `velocity="0"` (urdf-rs requires it, the
/// URDF readers of ROS do not); a missing `velocity` or `effort` is reported.
fn accept_published(text: &str) -> Result<(String, Vec<String>)> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        InputError::new(format!("URDF does not parse: {e}"))
            .fix("check the XML and the URDF elements")
    })?;
    let mut inserts = Vec::new();
    let mut warnings = Vec::new();
    for limit in doc.descendants().filter(|n| n.has_tag_name("limit")) {
        let Some(joint) = limit.parent().filter(|p| p.has_tag_name("joint")) else {
            continue;
        };
        let name = joint.attribute("name").unwrap_or("?");
        for attr in ["effort", "velocity"] {
            if !limit.has_attribute(attr) {
                warnings.push(format!(
                    "joint `{name}`: <limit> has no `{attr}`; read as 0 (rbr does not use it)"
                ));
            }
        }
        if !limit.has_attribute("velocity") {
            // Just after `<limit`.
            inserts.push(limit.range().start + "<limit".len());
        }
    }
    let mut out = text.to_string();
    for at in inserts.into_iter().rev() {
        out.insert_str(at, " velocity=\"0\"");
    }
    Ok((out, warnings))
}

/// The link's inertia in its own frame (the URDF gives it in the inertial origin's axes).
fn link_inertia(link: &urdf_rs::Link) -> RigidInertia {
    let i = &link.inertial.inertia;
    let o = &link.inertial.origin;
    let r =
        UnitQuaternion::from_euler_angles(o.rpy.0[0], o.rpy.0[1], o.rpy.0[2]).to_rotation_matrix();
    let local = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    RigidInertia {
        mass: link.inertial.mass.value,
        com: Vector3::from(o.xyz.0),
        inertia: r.matrix() * local * r.matrix().transpose(),
    }
}

/// A joint that moves (anything but `fixed`).
fn moves(j: &urdf_rs::Joint) -> bool {
    j.joint_type != urdf_rs::JointType::Fixed
}

/// The URDF as a tree of links.
struct Tree<'r> {
    robot: &'r urdf_rs::Robot,
    /// Child joints (indices) of every link.
    children: BTreeMap<&'r str, Vec<usize>>,
    /// The joint (index) whose child a link is.
    parent: BTreeMap<&'r str, usize>,
}

impl<'r> Tree<'r> {
    fn new(robot: &'r urdf_rs::Robot) -> Result<Tree<'r>> {
        let names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        let mut children: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
        let mut parent = BTreeMap::new();
        for (i, j) in robot.joints.iter().enumerate() {
            for (role, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
                if !names.contains(&l.as_str()) {
                    return Err(InputError::new(format!("{role} link `{l}` is not defined"))
                        .field(format!("joint `{}`", j.name))
                        .fix("add the <link> or correct the name"));
                }
            }
            if parent.insert(j.child.link.as_str(), i).is_some() {
                return Err(InputError::new(format!(
                    "link `{}` is the child of more than one joint",
                    j.child.link
                ))
                .field(format!("joint `{}`", j.name))
                .fix("a URDF is a tree: give every link one parent joint"));
            }
            children.entry(j.parent.link.as_str()).or_default().push(i);
        }
        Ok(Tree {
            robot,
            children,
            parent,
        })
    }

    fn joint(&self, i: usize) -> &'r urdf_rs::Joint {
        &self.robot.joints[i]
    }

    fn child_joints(&self, link: &str) -> &[usize] {
        self.children.get(link).map_or(&[], |v| v.as_slice())
    }

    fn link(&self, name: &str) -> Option<&'r urdf_rs::Link> {
        self.robot.links.iter().find(|l| l.name == name)
    }

    /// Whether a moving joint lies at or below joint i.
    fn moving_below(&self, i: usize) -> bool {
        let j = self.joint(i);
        moves(j)
            || self
                .child_joints(&j.child.link)
                .iter()
                .any(|&c| self.moving_below(c))
    }

    /// Links below `link` that end a chain of moving joints (child of a moving joint, no
    /// moving joint below them).
    fn chain_ends(&self, link: &str, entered_moving: bool, out: &mut Vec<String>) {
        let below: Vec<usize> = self
            .child_joints(link)
            .iter()
            .copied()
            .filter(|&c| self.moving_below(c))
            .collect();
        if below.is_empty() {
            if entered_moving {
                out.push(link.to_string());
            }
            return;
        }
        for c in below {
            let j = self.joint(c);
            self.chain_ends(&j.child.link, moves(j), out);
        }
    }

    /// The joints from `base` down to `tip` (indices, base first).
    fn path(&self, base: &str, tip: &str) -> Result<Vec<usize>> {
        let mut path = Vec::new();
        let mut at = tip;
        while at != base {
            let Some(&j) = self.parent.get(at) else {
                return Err(
                    InputError::new(format!("tip `{tip}` is not below base `{base}`"))
                        .field("primary.tip")
                        .fix("choose a tip link in the subtree of the base link"),
                );
            };
            path.push(j);
            at = self.joint(j).parent.link.as_str();
        }
        path.reverse();
        Ok(path)
    }

    /// The default tip: follow the unique child joint with moving joints below it; the
    /// tip is the last link entered through a moving joint. A branch is an error listing
    /// the candidate tips.
    fn default_tip(&self, base: &str) -> Result<String> {
        let mut at = base;
        let mut tip = None;
        loop {
            let below: Vec<usize> = self
                .child_joints(at)
                .iter()
                .copied()
                .filter(|&c| self.moving_below(c))
                .collect();
            match below.as_slice() {
                [] => break,
                [c] => {
                    let j = self.joint(*c);
                    at = j.child.link.as_str();
                    if moves(j) {
                        tip = Some(at);
                    }
                }
                _ => {
                    let mut ends = Vec::new();
                    self.chain_ends(at, false, &mut ends);
                    return Err(InputError::new(format!(
                        "the tree branches at link `{at}` into chains of moving joints; candidate tips: {}",
                        ends.join(", ")
                    ))
                    .field("primary.tip")
                    .fix("name the arm's last link as `tip` in [primary]"));
                }
            }
        }
        tip.map(str::to_string).ok_or_else(|| {
            InputError::new(format!("no moving joint below link `{base}`"))
                .field("primary.base")
                .fix("choose the base link of the arm")
        })
    }

    /// Every link of the subtree below joint `i` (its child link included) with its pose
    /// in the frame of joint i's parent link, moving joints at zero; `frozen` collects the
    /// moving joints passed.
    fn subtree(
        &self,
        i: usize,
        parent_to_link: Isometry3<f64>,
        out: &mut Vec<(&'r str, Isometry3<f64>)>,
        frozen: &mut Vec<String>,
    ) {
        let j = self.joint(i);
        let x = parent_to_link * pose_of(&j.origin).isometry();
        if moves(j) {
            frozen.push(j.name.clone());
        }
        out.push((j.child.link.as_str(), x));
        for &c in self.child_joints(&j.child.link) {
            self.subtree(c, x, out, frozen);
        }
    }
}

/// One moving body of the chain while it is assembled: its links with their poses in the
/// body frame.
struct Body<'r> {
    links: Vec<(&'r str, Isometry3<f64>)>,
}

/// Mass, centre and inertia of rigid parts, each at its pose in a common frame.
fn lumped(parts: &[(RigidInertia, Isometry3<f64>)]) -> RigidInertia {
    let mass: f64 = parts.iter().map(|(p, _)| p.mass).sum();
    let centre = |(p, x): &(RigidInertia, Isometry3<f64>)| x * nalgebra::Point3::from(p.com);
    let com = if mass > 0.0 {
        parts
            .iter()
            .map(|part| centre(part).coords * part.0.mass)
            .sum::<Vector3<f64>>()
            / mass
    } else {
        Vector3::zeros()
    };
    let mut inertia = Matrix3::zeros();
    for part in parts {
        let (p, x) = part;
        let r = x.rotation.to_rotation_matrix();
        let d = centre(part).coords - com;
        inertia += r.matrix() * p.inertia * r.matrix().transpose()
            + p.mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose());
    }
    RigidInertia {
        mass,
        com,
        inertia: (inertia + inertia.transpose()) / 2.0,
    }
}

/// Parse a primary-arm URDF: the chain between `choice.base` and `choice.tip`.
pub fn parse_urdf_with(text: &str, choice: &ChainChoice) -> Result<(PrimaryArm, ArmReading)> {
    let (text, warnings) = accept_published(text)?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| {
        InputError::new(format!("URDF does not parse: {e}"))
            .fix("check the XML and the URDF elements")
    })?;
    let tree = Tree::new(&robot)?;
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !tree.parent.contains_key(l))
        .collect();
    if roots.len() != 1 {
        return Err(InputError::new(format!(
            "expected one root link, found {}: {}",
            roots.len(),
            roots.join(", ")
        ))
        .fix("the primary arm must be one tree from a base link"));
    }
    let known = |name: &str, field: &str| -> Result<()> {
        if tree.link(name).is_some() {
            return Ok(());
        }
        let mut names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        names.sort();
        Err(InputError::new(format!("no link `{name}` in the URDF"))
            .field(format!("primary.{field}"))
            .fix(format!("name one of its links: {}", names.join(", "))))
    };
    let base = match &choice.base {
        Some(b) => {
            known(b, "base")?;
            b.clone()
        }
        None => roots[0].to_string(),
    };
    let tip = match &choice.tip {
        Some(t) => {
            known(t, "tip")?;
            t.clone()
        }
        None => tree.default_tip(&base)?,
    };
    let path = tree.path(&base, &tip)?;
    for &i in &path {
        let j = tree.joint(i);
        let what = match j.joint_type {
            urdf_rs::JointType::Fixed
            | urdf_rs::JointType::Revolute
            | urdf_rs::JointType::Continuous => None,
            ref other => Some(format!("joint type {other:?}")),
        };
        let what = what.or_else(|| {
            j.mimic
                .as_ref()
                .map(|m| format!("a mimic joint (of `{}`)", m.joint))
        });
        if let Some(what) = what {
            return Err(
                InputError::new(format!("{what} between base `{base}` and tip `{tip}`"))
                    .field(format!("joint `{}`", j.name))
                    .fix("the primary arm has revolute and continuous joints only; choose base and tip around them"),
            );
        }
    }
    let moving: Vec<usize> = path
        .iter()
        .copied()
        .filter(|&i| moves(tree.joint(i)))
        .collect();
    if moving.is_empty() || moving.len() > crate::spec::MAX_DOF {
        return Err(InputError::new(format!(
            "the chain from `{base}` to `{tip}` has {} moving joints; rbr handles 1 to {}",
            moving.len(),
            crate::spec::MAX_DOF
        ))
        .field("primary.tip")
        .fix("choose base and tip so that 1 to 6 revolute joints lie between them"));
    }
    // Bodies: 0 the base side, b the child of moving joint b. Path links go to the body of
    // the last moving joint before them; each joint's origin is taken in its parent body's
    // frame.
    let mut bodies: Vec<Body> = vec![Body {
        links: vec![(base.as_str(), Isometry3::identity())],
    }];
    let mut merged = Vec::new();
    let mut joints = Vec::new();
    let on_path: Vec<&str> = std::iter::once(base.as_str())
        .chain(path.iter().map(|&i| tree.joint(i).child.link.as_str()))
        .collect();
    for &i in &path {
        let j = tree.joint(i);
        let body = bodies.last_mut().expect("base body");
        let parent_pose = body
            .links
            .iter()
            .find(|(l, _)| *l == j.parent.link)
            .map(|(_, x)| *x)
            .expect("the parent link is on the path");
        if moves(j) {
            let axis = Vector3::from(j.axis.xyz.0);
            if !(axis.norm() > 1e-9) {
                return Err(InputError::new("zero axis")
                    .field(format!("joint `{}`", j.name))
                    .fix("give a non-zero <axis xyz>"));
            }
            // A joint on the body's own frame keeps its origin as written.
            let origin = if parent_pose == Isometry3::identity() {
                pose_of(&j.origin)
            } else {
                Pose::from_isometry(&(parent_pose * pose_of(&j.origin).isometry()))
            };
            joints.push(ArmJoint {
                name: j.name.clone(),
                origin,
                axis,
                limit: [
                    j.limit.lower,
                    j.limit.upper,
                    j.limit.effort,
                    j.limit.velocity,
                ],
                damping: j.dynamics.as_ref().map_or(0.0, |d| d.damping),
            });
            bodies.push(Body {
                links: vec![(j.child.link.as_str(), Isometry3::identity())],
            });
        } else {
            let x = parent_pose * pose_of(&j.origin).isometry();
            body.links.push((j.child.link.as_str(), x));
        }
    }
    // What hangs off the path: fixed parts always belong to their body; behind a moving
    // joint, lumped at zero or left out.
    for body in &mut bodies {
        let own = body.links.clone();
        for (link, x) in own {
            for &c in tree.child_joints(link) {
                let child = tree.joint(c).child.link.as_str();
                if on_path.contains(&child) {
                    continue;
                }
                // The whole subtree, every descendant with its pose.
                let mut parts = Vec::new();
                let mut frozen = Vec::new();
                tree.subtree(c, x, &mut parts, &mut frozen);
                if frozen.is_empty() {
                    body.links.extend(parts);
                } else if choice.beyond_tip == BeyondTip::Lump {
                    merged.push(format!(
                        "links {} lumped into the body of link `{}` with joint{} {} at zero",
                        names(&parts),
                        body.links[0].0,
                        if frozen.len() > 1 { "s" } else { "" },
                        frozen.join(", ")
                    ));
                    body.links.extend(parts);
                } else {
                    merged.push(format!(
                        "links {} (behind joint{} {}) left out",
                        names(&parts),
                        if frozen.len() > 1 { "s" } else { "" },
                        frozen.join(", ")
                    ));
                }
            }
        }
    }
    let mut repaired = Vec::new();
    let mut links = Vec::new();
    for (b, body) in bodies.iter().enumerate() {
        let mut parts = Vec::new();
        for &(name, x) in &body.links {
            let link = tree.link(name).expect("a URDF link");
            let mut inertial = link_inertia(link);
            // A link with no rotational inertia is a frame or a point mass (exporters give
            // dummy frames `mass 1e-9`, inertia 0): its mass counts, nothing to check.
            let point = inertial.inertia == Matrix3::zeros()
                && inertial.mass.is_finite()
                && inertial.mass >= 0.0;
            if b > 0 && !point {
                if let Err(why) = inertial.check() {
                    let repairable = inertial.mass.is_finite()
                        && inertial.mass > 0.0
                        && inertial.com.iter().all(|v| v.is_finite())
                        && inertial.inertia.iter().all(|v| v.is_finite());
                    if !(choice.repair_inertia && repairable) {
                        return Err(InputError::new(format!("invalid inertial: {why}"))
                            .field(format!("link `{name}`"))
                            .fix(if repairable {
                                "correct the <inertia> (exporters flip product-of-inertia signs), or set repair_inertia = true in [primary]"
                            } else {
                                "give the link a positive mass and finite values"
                            }));
                    }
                    let before = inertial.inertia.symmetric_eigen().eigenvalues;
                    inertial.inertia = inertial.nearest_valid_inertia();
                    let after = inertial.inertia.symmetric_eigen().eigenvalues;
                    repaired.push(format!(
                        "link `{name}`: {why}; principal moments {:.4e}, {:.4e}, {:.4e} -> {:.4e}, {:.4e}, {:.4e} kg m^2",
                        before[0], before[1], before[2], after[0], after[1], after[2]
                    ));
                }
            }
            parts.push((inertial, x));
        }
        let inertial = if parts.len() == 1 && parts[0].1 == Isometry3::identity() {
            parts.pop().expect("one part").0
        } else {
            lumped(&parts)
        };
        if b > 0 && !(inertial.mass > 0.0) {
            return Err(InputError::new(format!(
                "the body moved by joint `{}` has no mass (links {})",
                joints[b - 1].name,
                names(&body.links)
            ))
            .field(format!("link `{}`", body.links[0].0))
            .fix("give its links an <inertial> with their mass, or choose another tip"));
        }
        if body.links.len() > 1 {
            merged.push(format!(
                "body of {}: links {} ({:.4} kg)",
                if b == 0 {
                    "the base".to_string()
                } else {
                    format!("joint `{}`", joints[b - 1].name)
                },
                names(&body.links),
                inertial.mass
            ));
        }
        links.push(ArmLink {
            name: body.links[0].0.to_string(),
            inertial,
        });
    }
    let arm = PrimaryArm {
        name: robot.name.clone(),
        links,
        joints,
    };
    Ok((
        arm,
        ArmReading {
            base,
            tip,
            merged,
            repaired,
            warnings,
        },
    ))
}

fn names(links: &[(&str, Isometry3<f64>)]) -> String {
    links
        .iter()
        .map(|(l, _)| format!("`{l}`"))
        .collect::<Vec<_>>()
        .join(", ")
}
