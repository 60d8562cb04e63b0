//! Real arms as others publish them (`arms/third-party/`): chain selection, fixed links
//! merged, files as published, axis geometry with tolerances, a gear stage for every axis
//! relation, inertia data from exporters, model defaults, and Pinocchio as an independent
//! reader of the emitted mechanisms.

mod common;

use rbr::arm::{self, AxisPair, AxisRelation, AxisTolerances, BeyondTip, ChainChoice};
use rbr::train;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Every shipped model with a URDF arm.
const URDF_MODELS: [&str; 8] = [
    "chen-yao-3dof",
    "planar-2dof",
    "articulated-3dof",
    "double-pendulum",
    "so101-3dof",
    "so101",
    "ur5e-3dof",
    "ur5e",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn urdf_text(arm: &str) -> String {
    let file = match arm {
        "ur5e" => "arms/third-party/ur5e/ur5e.urdf",
        "so101" => "arms/third-party/so101/so101_new_calib.urdf",
        "double_pendulum" => "arms/third-party/double_pendulum/double_pendulum.urdf",
        other => panic!("no arm {other}"),
    };
    std::fs::read_to_string(root().join(file)).unwrap()
}

fn read(text: &str, choice: &ChainChoice) -> Result<(arm::PrimaryArm, arm::ArmReading), String> {
    arm::parse_urdf_with(text, choice).map_err(|e| e.to_string())
}

fn choice(base: Option<&str>, tip: Option<&str>) -> ChainChoice {
    ChainChoice {
        base: base.map(str::to_string),
        tip: tip.map(str::to_string),
        ..ChainChoice::default()
    }
}

/// A model file in a temporary directory next to a copy of the arm's URDF (as `text`).
fn model_with(dir: &Path, urdf: &str, primary: &str, motors: usize) -> PathBuf {
    std::fs::write(dir.join("arm.urdf"), urdf).unwrap();
    let ones = vec!["1.0e-6"; motors].join(", ");
    let dirs: Vec<&str> = (0..motors)
        .map(|k| if k % 2 == 0 { "1" } else { "-1" })
        .collect();
    let text = format!(
        "name = \"t\"\n[primary]\nurdf = \"arm.urdf\"\n{primary}\n[motors]\ninput_inertia = [{ones}]\ndirection = [{}]\n",
        dirs.join(", ")
    );
    let path = dir.join("model.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn default_chain_runs_from_the_root_to_the_end_of_the_moving_joints() {
    let (ur, r) = read(&urdf_text("ur5e"), &ChainChoice::default()).unwrap();
    assert_eq!((r.base.as_str(), r.tip.as_str()), ("world", "wrist_3_link"));
    let names: Vec<&str> = ur.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint"
        ]
    );
    // The SO-101's gripper jaw is the end of its unique chain of moving joints.
    let (so, r) = read(&urdf_text("so101"), &ChainChoice::default()).unwrap();
    assert_eq!(so.dof(), 6);
    assert_eq!(r.tip, "moving_jaw_so101_v1_link");
}

#[test]
fn base_and_tip_choose_the_chain() {
    let (ur, r) = read(
        &urdf_text("ur5e"),
        &choice(Some("base_link"), Some("forearm_link")),
    )
    .unwrap();
    assert_eq!(ur.dof(), 3);
    assert_eq!(r.base, "base_link");
    let (so, _) = read(&urdf_text("so101"), &choice(None, Some("gripper_link"))).unwrap();
    assert_eq!(so.dof(), 5);
    // The chosen chain's M_p does not depend on where on the base side it starts.
    let (a, _) = read(&urdf_text("ur5e"), &choice(None, Some("forearm_link"))).unwrap();
    let q = [0.3, -1.2, 1.4];
    assert!((a.mass_matrix(&q) - ur.mass_matrix(&q)).amax() < 1e-12);
}

#[test]
fn wrong_base_or_tip_names_the_field_and_the_links() {
    let t = urdf_text("ur5e");
    let e = read(&t, &choice(None, Some("hand"))).unwrap_err();
    assert!(
        e.contains("primary.tip") && e.contains("no link `hand`") && e.contains("forearm_link"),
        "{e}"
    );
    let e = read(&t, &choice(Some("palm"), None)).unwrap_err();
    assert!(
        e.contains("primary.base") && e.contains("no link `palm`"),
        "{e}"
    );
    let e = read(&t, &choice(Some("forearm_link"), Some("upper_arm_link"))).unwrap_err();
    assert!(
        e.contains("tip `upper_arm_link` is not below base `forearm_link`"),
        "{e}"
    );
}

#[test]
fn a_branch_before_the_default_tip_lists_the_candidates() {
    // A second moving joint on the SO-101's gripper: two chains below gripper_link.
    let t = urdf_text("so101").replace(
        "</robot>",
        r#"<link name="second_jaw"><inertial><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
<joint name="second" type="revolute"><parent link="gripper_link"/><child link="second_jaw"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"#,
    );
    let e = read(&t, &ChainChoice::default()).unwrap_err();
    assert!(
        e.contains("branches at link `gripper_link`")
            && e.contains("moving_jaw_so101_v1_link")
            && e.contains("second_jaw")
            && e.contains("primary.tip"),
        "{e}"
    );
    // Naming the tip resolves it; the other branch is lumped at zero, or dropped.
    let (arm, r) = read(&t, &choice(None, Some("second_jaw"))).unwrap();
    assert_eq!(arm.dof(), 6);
    assert!(
        r.merged
            .iter()
            .any(|m| m.contains("moving_jaw_so101_v1_link") && m.contains("at zero")),
        "{:?}",
        r.merged
    );
    let dropped = ChainChoice {
        beyond_tip: BeyondTip::Drop,
        ..choice(None, Some("second_jaw"))
    };
    let (arm_d, r) = read(&t, &dropped).unwrap();
    assert!(
        r.merged.iter().any(|m| m.contains("left out")),
        "{:?}",
        r.merged
    );
    let lumped_mass = arm.links[5].inertial.mass;
    assert!(arm_d.links[5].inertial.mass < lumped_mass - 1e-3);
}

#[test]
fn prismatic_and_mimic_joints_in_the_chain_are_refused() {
    let t = urdf_text("so101");
    let e = read(
        &t.replace(
            "name=\"elbow_flex\" type=\"revolute\"",
            "name=\"elbow_flex\" type=\"prismatic\"",
        ),
        &ChainChoice::default(),
    )
    .unwrap_err();
    assert!(
        e.contains("joint `elbow_flex`") && e.contains("Prismatic"),
        "{e}"
    );
    let mimic = t.replace(
        "<joint name=\"elbow_flex\" type=\"revolute\">",
        "<joint name=\"elbow_flex\" type=\"revolute\"><mimic joint=\"shoulder_lift\"/>",
    );
    let e = read(&mimic, &ChainChoice::default()).unwrap_err();
    assert!(
        e.contains("joint `elbow_flex`") && e.contains("mimic"),
        "{e}"
    );
    // A mimic joint past the tip is only lumped.
    assert!(read(&mimic, &choice(None, Some("upper_arm_link"))).is_ok());
}

#[test]
fn fixed_links_are_merged_with_their_inertia_about_the_body_frame() {
    let (ur, r) = read(&urdf_text("ur5e"), &ChainChoice::default()).unwrap();
    // wrist_3_link (0.365 kg as published) with its massless flange, tool0 and ft_frame.
    assert!(
        r.merged
            .iter()
            .any(|m| m.contains("joint `wrist_3_joint`") && m.contains("`tool0`")),
        "{:?}",
        r.merged
    );
    let w3 = &ur.links[6].inertial;
    assert!((w3.mass - 0.365).abs() < 1e-9, "{}", w3.mass);
    // Merging a link through a fixed joint gives the same M_p as the link itself carrying
    // the lumped inertia: a weight welded to the double pendulum's second link.
    let t = urdf_text("double_pendulum");
    let (whole, _) = read(&t, &ChainChoice::default()).unwrap();
    let split = t.replace(
        "</robot>",
        r#"<link name="weight"><inertial><origin xyz="0.01 0.02 0.03"/><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="2e-4" iyz="0" izz="3e-4"/></inertial></link>
<joint name="weld" type="fixed"><parent link="link2"/><child link="weight"/><origin xyz="0 0.05 0.1" rpy="0.3 0 0"/></joint>
</robot>"#,
    );
    let (merged, _) = read(&split, &ChainChoice::default()).unwrap();
    let q = [0.3, 0.6];
    let d = merged.mass_matrix(&q) - whole.mass_matrix(&q);
    // The weight's own contribution, by hand: a rigid body at the weld frame in link 2.
    let mut heavy = whole.clone();
    let x = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(0.0, 0.05, 0.1),
        nalgebra::UnitQuaternion::from_euler_angles(0.3, 0.0, 0.0),
    );
    let w = arm::RigidInertia {
        mass: 0.2,
        com: (x * nalgebra::Point3::new(0.01, 0.02, 0.03)).coords,
        inertia: x.rotation.to_rotation_matrix().matrix()
            * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-4, 2e-4, 3e-4))
            * x.rotation.to_rotation_matrix().matrix().transpose(),
    };
    heavy.links = vec![
        heavy.links[0].clone(),
        heavy.links[1].clone(),
        arm::ArmLink {
            name: "weight".into(),
            inertial: w,
        },
    ];
    // M_p of weight alone on link 2 (link 2's own mass removed by difference).
    let only_weight = {
        let mut a = whole.clone();
        a.links[1].inertial.mass = 1e-30;
        a.links[1].inertial.inertia *= 1e-30;
        a.links[2] = heavy.links[2].clone();
        let mut b = whole.clone();
        b.links[1].inertial.mass = 1e-30;
        b.links[1].inertial.inertia *= 1e-30;
        b.links[2].inertial.mass = 1e-30;
        b.links[2].inertial.inertia *= 1e-30;
        a.mass_matrix(&q) - b.mass_matrix(&q)
    };
    assert!(
        (&d - &only_weight).amax() < 1e-12 * d.amax().max(1e-9),
        "{d} vs {only_weight}"
    );
}

#[test]
fn a_moving_body_without_mass_is_named() {
    let t = urdf_text("double_pendulum");
    let i = t.find("name=\"link2\"").unwrap();
    let j = i + t[i..].find("</inertial>").unwrap() + "</inertial>".len();
    let k = i + t[i..].find("<inertial>").unwrap();
    let massless = format!("{}{}", &t[..k], &t[j..]);
    let e = read(&massless, &ChainChoice::default()).unwrap_err();
    assert!(
        e.contains("joint `joint2`") && e.contains("no mass") && e.contains("link `link2`"),
        "{e}"
    );
    // Base-side links need no inertial.
    let i = t.find("name=\"base_link\"").unwrap();
    let j = i + t[i..].find("</inertial>").unwrap() + "</inertial>".len();
    let k = i + t[i..].find("<inertial>").unwrap();
    assert!(read(&format!("{}{}", &t[..k], &t[j..]), &ChainChoice::default()).is_ok());
}

#[test]
fn files_as_published_load() {
    let t = urdf_text("so101");
    let (reference, _) = read(&t, &choice(None, Some("gripper_link"))).unwrap();
    let q = [0.2, 0.4, -0.6, 0.5, 0.3];
    let m = reference.mass_matrix(&q);
    // CRLF line ends, `/` in names, unknown elements, a <limit> without velocity or effort.
    let variants = [
        t.replace('\n', "\r\n"),
        t.replace("shoulder_link", "arm/shoulder_link"),
        t.replace("</robot>", "<gazebo reference=\"x\"><plugin name=\"p\"/></gazebo><transmission name=\"t\"><type>x</type></transmission></robot>"),
    ];
    for v in &variants {
        let (a, _) = read(v, &choice(None, Some("gripper_link"))).unwrap();
        assert!((a.mass_matrix(&q) - &m).amax() < 1e-15, "variant differs");
    }
    let no_velocity = regex_free_strip(&t, " velocity=\"");
    let (a, r) = read(&no_velocity, &choice(None, Some("gripper_link"))).unwrap();
    assert!((a.mass_matrix(&q) - &m).amax() < 1e-15);
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("joint `elbow_flex`") && w.contains("velocity")),
        "{:?}",
        r.warnings
    );
    let no_effort = regex_free_strip(&t, " effort=\"");
    let (_, r) = read(&no_effort, &choice(None, Some("gripper_link"))).unwrap();
    assert!(
        r.warnings.iter().any(|w| w.contains("effort")),
        "{:?}",
        r.warnings
    );
    // The mesh files the URDF names are absent here and never opened.
    assert!(t.contains(".stl"));
}

/// The text with every attribute starting with `attr` (e.g. ` velocity="`) removed.
fn regex_free_strip(t: &str, attr: &str) -> String {
    let mut out = String::new();
    let mut rest = t;
    while let Some(i) = rest.find(attr) {
        out += &rest[..i];
        let after = &rest[i + attr.len()..];
        rest = &after[after.find('"').unwrap() + 1..];
    }
    out + rest
}

#[test]
fn axes_classify_as_the_designer_meant() {
    let tol = AxisTolerances::default();
    let (so, _) = read(&urdf_text("so101"), &choice(None, Some("gripper_link"))).unwrap();
    let pairs = arm::axis_pairs(&so, &[0.0; 5], &tol);
    let rel: Vec<AxisRelation> = pairs.iter().map(|p| p.relation).collect();
    assert_eq!(
        rel,
        [
            AxisRelation::Skew,
            AxisRelation::Parallel,
            AxisRelation::Parallel,
            AxisRelation::Intersecting
        ]
    );
    assert!(pairs[0].perpendicular && pairs[3].perpendicular);
    assert!(
        (pairs[0].distance - 0.0304).abs() < 1e-4,
        "{}",
        pairs[0].distance
    );
    // The export's rounding (rpy 1.5708 for pi/2) leaves axes 3.7e-6 rad off: a tighter
    // angle tolerance sees them as they are.
    let tight = AxisTolerances { angle: 1e-7, ..tol };
    let strict = arm::axis_pairs(&so, &[0.0; 5], &tight);
    assert!(!strict[3].perpendicular);
    // Exact relations, and a pair well off any: the classification itself.
    let z = nalgebra::Vector3::z();
    let o = nalgebra::Vector3::zeros();
    let p = |x: f64, y: f64, zz: f64| nalgebra::Vector3::new(x, y, zz);
    assert_eq!(
        AxisPair::new(0, (o, z), (p(0.1, 0.0, 0.0), z), &tol).relation,
        AxisRelation::Parallel
    );
    assert_eq!(
        AxisPair::new(0, (o, z), (p(0.0, 0.0, 0.3), z), &tol).relation,
        AxisRelation::Coaxial
    );
    let tilted = nalgebra::Vector3::new(0.0, 0.5f64.sin(), 0.5f64.cos());
    let i = AxisPair::new(0, (o, z), (p(0.0, 0.0, 0.2), tilted), &tol);
    assert_eq!(i.relation, AxisRelation::Intersecting);
    assert!((i.angle - 0.5).abs() < 1e-12 && !i.perpendicular);
    let s = AxisPair::new(0, (o, z), (p(0.02, 0.0, 0.2), nalgebra::Vector3::y()), &tol);
    assert_eq!(s.relation, AxisRelation::Skew);
    assert!((s.distance - 0.02).abs() < 1e-15 && s.perpendicular);
}

#[test]
fn every_shipped_arm_gets_a_train_whose_graph_gives_its_realized_ratios() {
    for name in URDF_MODELS {
        let (m, _, mech) = common::mechanism_of(name);
        let (arm, q) = m.arm.clone().unwrap();
        let graph = train::structure_matrix(&arm, &q, &mech.train).unwrap();
        let realized = train::realized_structure_matrix(arm.dof(), &mech.train);
        let err = (&graph - &realized).amax() / realized.amax();
        assert!(err <= 1e-12, "{name}: graph vs realized {err:.3e}");
    }
}

#[test]
fn skew_and_oblique_axes_get_their_stages() {
    // The SO-101's shoulder: a bevel pair onto an intermediate shaft, spur across 30.4 mm.
    let (_, _, so) = common::mechanism_of("so101-3dof");
    assert!(
        so.train.gears.iter().any(|g| g.name.ends_with("_shaft")),
        "intermediate shaft"
    );
    // Joint 2 of the planar arm tilted by 30 degrees about the line joining the joints:
    // the axes still intersect... no: move it to intersect at 60 degrees instead.
    let (m, d, _) = common::mechanism_of("articulated-3dof");
    let (mut arm, q) = m.arm.clone().unwrap();
    let pairs = arm::axis_pairs(&arm, &q, &m.axis_tolerances);
    assert_eq!(pairs[0].relation, AxisRelation::Intersecting);
    // Tilt joint 2's axis by 30 degrees about the common normal: still intersecting, at 60.
    arm.joints[1].origin.rpy[0] += std::f64::consts::FRAC_PI_6;
    let pairs = arm::axis_pairs(&arm, &q, &m.axis_tolerances);
    assert_eq!(pairs[0].relation, AxisRelation::Intersecting);
    assert!(!pairs[0].perpendicular);
    let t = train::layout(
        &d,
        &arm,
        &q,
        &m.gears,
        &m.ratings(&d.a()),
        &m.axis_tolerances,
    )
    .unwrap();
    let graph = train::structure_matrix(&arm, &q, &t).unwrap();
    let realized = train::realized_structure_matrix(arm.dof(), &t);
    assert!((&graph - &realized).amax() / realized.amax() <= 1e-12);
    // Moved 50 mm off as well: skew, still laid out.
    arm.joints[1].origin.xyz[0] = 0.05;
    assert_eq!(
        arm::axis_pairs(&arm, &q, &m.axis_tolerances)[0].relation,
        AxisRelation::Skew
    );
    let t = train::layout(
        &d,
        &arm,
        &q,
        &m.gears,
        &m.ratings(&d.a()),
        &m.axis_tolerances,
    )
    .unwrap();
    let graph = train::structure_matrix(&arm, &q, &t).unwrap();
    let realized = train::realized_structure_matrix(arm.dof(), &t);
    assert!((&graph - &realized).amax() / realized.amax() <= 1e-12);
}

#[test]
fn an_axis_pair_no_stage_handles_is_named() {
    let (m, d, _) = common::mechanism_of("articulated-3dof");
    let (arm0, q) = m.arm.clone().unwrap();
    // Axes 3 degrees apart, intersecting: no bevel pair at so small a shaft angle.
    let mut arm = arm0.clone();
    let tilt = std::f64::consts::FRAC_PI_2 - 3f64.to_radians();
    arm.joints[1].origin.rpy[0] -= tilt;
    let pairs = arm::axis_pairs(&arm, &q, &m.axis_tolerances);
    let small = pairs[0].angle.min(std::f64::consts::PI - pairs[0].angle);
    assert!(small < 5f64.to_radians(), "{:.2} deg", small.to_degrees());
    assert_eq!(pairs[0].relation, AxisRelation::Intersecting);
    let e = train::layout(
        &d,
        &arm,
        &q,
        &m.gears,
        &m.ratings(&d.a()),
        &m.axis_tolerances,
    )
    .unwrap_err();
    assert!(
        e.message.contains("joints 1 and 2") && e.message.contains("shaft angle"),
        "{}",
        e.message
    );
    // Coaxial consecutive joints: no stage joins them.
    let mut arm = arm0.clone();
    arm.joints[1] = arm.joints[0].clone();
    arm.joints[1].name = "copy".into();
    arm.joints[1].origin = rbr::arm::Pose {
        xyz: [0.0, 0.0, 0.1],
        rpy: [0.0, 0.0, 0.0],
    };
    let pairs = arm::axis_pairs(&arm, &q, &m.axis_tolerances);
    assert_eq!(pairs[0].relation, AxisRelation::Coaxial);
    let e = train::layout(
        &d,
        &arm,
        &q,
        &m.gears,
        &m.ratings(&d.a()),
        &m.axis_tolerances,
    )
    .unwrap_err();
    assert!(
        e.message.contains("one line") && e.message.contains("joints 1 and 2"),
        "{}",
        e.message
    );
}

#[test]
fn invalid_link_inertia_is_named_or_repaired() {
    let t = urdf_text("double_pendulum");
    // An exporter's flipped product of inertia: link1's ixz from 1.8738E-05 to a value
    // that breaks positive definiteness.
    let bad = t.replace("ixz=\"1.8738E-05\"", "ixz=\"-3.9E-04\"");
    let e = read(&bad, &ChainChoice::default()).unwrap_err();
    assert!(
        e.contains("link `link1`")
            && e.contains("positive definite")
            && e.contains("repair_inertia"),
        "{e}"
    );
    let repair = ChainChoice {
        repair_inertia: true,
        ..ChainChoice::default()
    };
    let (arm, r) = read(&bad, &repair).unwrap();
    assert!(
        r.repaired.iter().any(|m| m.contains("link `link1`")),
        "{:?}",
        r.repaired
    );
    arm.links[1].inertial.check().unwrap();
    // A zero moment (singular) and a triangle violation too.
    let singular = t.replace("izz=\"3.6421E-05\"", "izz=\"0\"");
    let e = read(&singular, &ChainChoice::default()).unwrap_err();
    assert!(e.contains("link `link1`"), "{e}");
    let (arm, _) = read(&singular, &repair).unwrap();
    arm.links[1].inertial.check().unwrap();
    // A valid inertia is its own nearest valid one.
    let (good, r) = read(&t, &repair).unwrap();
    assert!(r.repaired.is_empty());
    let i = &good.links[1].inertial;
    assert!((i.nearest_valid_inertia() - i.inertia).amax() < 1e-18);
    // The repair: second moments (1.5, 1.5, -0.5) of moments (1, 1, 3) clamped at (nearly)
    // zero, i.e. moments (1.5, 1.5, 3), a flat disc.
    let tri = arm::RigidInertia {
        mass: 1.0,
        com: nalgebra::Vector3::zeros(),
        inertia: nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, 3.0)),
    };
    let fixed = tri.nearest_valid_inertia();
    let d = fixed.diagonal();
    assert!(
        (d[0] - 1.5).abs() < 1e-5 && (d[1] - 1.5).abs() < 1e-5 && (d[2] - 3.0).abs() < 1e-12,
        "{d}"
    );
}

#[test]
fn documented_defaults_hold_with_or_without_their_table() {
    let dir = common::tempdir().unwrap();
    let urdf = std::fs::read_to_string(root().join("arms/planar-2dof.urdf")).unwrap();
    let bare = model_with(dir.path(), &urdf, "posture = [0.0, 1.0]", 3);
    let m = rbr::model::load(&bare).unwrap();
    let text = std::fs::read_to_string(&bare).unwrap();
    let with_tables = dir.path().join("tables.toml");
    std::fs::write(
        &with_tables,
        format!("{text}[design]\n[gears]\n[gears.teeth]\n"),
    )
    .unwrap();
    let t = rbr::model::load(&with_tables).unwrap();
    for m in [&m, &t] {
        assert!(m.gear_match, "[design] gear_match defaults to true");
        assert!(m.structure.is_none() && m.free.is_empty());
        assert_eq!(m.gears, rbr::spec::GearSettings::default());
        assert_eq!(m.gears.modules.len(), 11);
        assert_eq!(m.gears.motor_module, 0.0005);
        assert_eq!(m.gears.density, 7850.0);
        assert_eq!(m.gears.face_width_modules, 6.0);
        assert_eq!(m.gears.backlash_modules, 0.04);
        assert_eq!(m.gears.stiffness_per_width, 1.4e10);
        assert_eq!(m.gears.damping_ratio, 0.05);
        assert_eq!(m.gears.max_idlers, 3);
        assert_eq!(
            (
                m.gears.teeth.min,
                m.gears.teeth.max,
                m.gears.teeth.max_stages
            ),
            (12, 150, 3)
        );
        assert_eq!(m.gears.teeth.tolerance, 0.005);
        // No torque_max: the largest common limit keeping each joint within its URDF
        // effort (planar-2dof: 50 and 30 N m), `min_j effort_j / sum_k |A_jk|`.
        assert!(m.torque_max.is_none() && m.preload_fraction == 0.05);
        let d = rbr::design::design(m).unwrap();
        let a = d.a();
        let expect = (0..2)
            .map(|j| [50.0, 30.0][j] / a.row(j).iter().map(|x| x.abs()).sum::<f64>())
            .fold(f64::INFINITY, f64::min);
        assert!(
            m.ratings(&a)
                .iter()
                .all(|r| r.torque_max == expect && (r.preload - 0.05 * expect).abs() < 1e-15),
            "{expect}"
        );
        assert_eq!(m.axis_tolerances, AxisTolerances::default());
        assert_eq!(
            (m.axis_tolerances.angle, m.axis_tolerances.distance),
            (1e-5, 1e-6)
        );
    }
    // The double pendulum, without a [design] table, gets its gear-aware match written.
    let out = dir.path().join("dp");
    let o = Command::new(env!("CARGO_BIN_EXE_rbr"))
        .args([
            "design",
            root().join("models/double-pendulum.toml").to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("gear_match.json").exists());
}

#[test]
fn model_errors_for_the_chain_name_the_model_field() {
    let dir = common::tempdir().unwrap();
    let t = urdf_text("ur5e");
    let path = model_with(dir.path(), &t, "tip = \"hand\"\nposture = [0, 0, 0]", 4);
    let e = rbr::model::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("model.toml") && e.contains("primary.tip") && e.contains("arm.urdf"),
        "{e}"
    );
    let path = model_with(
        dir.path(),
        &t,
        "tip = \"forearm_link\"\nposture = [0, 0]",
        4,
    );
    let e = rbr::model::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("primary.posture") && e.contains("2 angles given for 3 joints"),
        "{e}"
    );
    let path = model_with(
        dir.path(),
        &t,
        "posture = [0, 0, 0]\naxis_angle_tolerance = -1",
        4,
    );
    let e = rbr::model::load(&path).unwrap_err().to_string();
    assert!(e.contains("primary.axis_angle_tolerance"), "{e}");
    // A posture outside the URDF's joint limits (UR5e: +-2 pi) is named with the limits.
    let path = model_with(
        dir.path(),
        &t,
        "tip = \"forearm_link\"\nposture = [0, 7, 0]",
        4,
    );
    let e = rbr::model::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("primary.posture")
            && e.contains(
                "posture angle 2 = 7 rad is outside joint `shoulder_lift_joint`'s limits"
            ),
        "{e}"
    );
    // Through the command line: exit code 2, the file and field named.
    let o = Command::new(env!("CARGO_BIN_EXE_rbr"))
        .args([
            "design",
            model_with(dir.path(), &t, "tip = \"hand\"\nposture = [0]", 4)
                .to_str()
                .unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("primary.tip"));
}

#[test]
fn pinocchio_reads_every_emitted_mechanism_as_rbr_does() {
    // Pinocchio (PyPI `pin`), installed by .ci/run; RBR_PYTHON names its interpreter.
    let Some(python) = std::env::var_os("RBR_PYTHON") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set RBR_PYTHON (see .ci/run)"
        );
        eprintln!("RBR_PYTHON not set: skipping the Pinocchio check (run .ci/run for it)");
        return;
    };
    let dir = common::tempdir().unwrap();
    let script = root().join("tests/tools/check_pinocchio.py");
    for name in URDF_MODELS {
        let out = dir.path().join(name);
        let o = Command::new(env!("CARGO_BIN_EXE_rbr"))
            .args([
                "design",
                root().join(format!("models/{name}.toml")).to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let c = Command::new(&python)
            .arg(&script)
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            c.status.success(),
            "{name}: {}{}",
            String::from_utf8_lossy(&c.stdout),
            String::from_utf8_lossy(&c.stderr)
        );
        eprintln!("{name}: {}", String::from_utf8_lossy(&c.stdout).trim());
    }
    // The check can fail: a mechanism whose M_tot does not match what rbr wrote.
    let out = dir.path().join("ur5e-3dof");
    let json = std::fs::read_to_string(out.join("gear_match.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let x = v["total_inertia"][0][0].as_f64().unwrap();
    v["total_inertia"][0][0] = serde_json::json!(x * (1.0 + 1e-6));
    std::fs::write(out.join("gear_match.json"), v.to_string()).unwrap();
    let c = Command::new(&python)
        .arg(&script)
        .arg(&out)
        .output()
        .unwrap();
    assert!(!c.status.success(), "a 1e-6 change must fail the check");
}

#[test]
fn accelerations_of_a_damped_third_party_arm_match_theory_within_one_percent() {
    // The double pendulum's URDF has joint damping (0.05 N m s/rad) and light motors: the
    // probe is sized to keep the posture and compensates the damping, so the measured
    // accelerations match M_tot^-1 A xi; without the compensation they missed by 65 %.
    let model = rbr::model::load(&root().join("models/double-pendulum.toml")).unwrap();
    let d = rbr::design::design(&model).unwrap();
    let (d, _) = train::matching::matched(&model, &d).unwrap();
    let mech = train::mechanism::Mechanism::from_design(&model, &d).unwrap();
    assert!(
        mech.arm.joints.iter().all(|j| j.damping > 0.0),
        "damped joints"
    );
    let p = rbr::sim::Prepared::new(&mech, &rbr::sim::Conditions::default());
    let probes = rbr::verify::accel(&p, None).unwrap();
    assert!(
        probes.acceleration_error < 0.01,
        "{}: {:?} vs {:?}",
        probes.acceleration_error,
        probes.g_measured,
        probes.g_theory
    );
    assert!(rbr::verify::acceleration_verdict(&probes, rbr::verify::ACCELERATION.bound).holds());
}

#[test]
fn a_plant_table_sets_the_profile_and_overrides_its_values() {
    let dir = common::tempdir().unwrap();
    let urdf = std::fs::read_to_string(root().join("arms/planar-2dof.urdf")).unwrap();
    let path = model_with(dir.path(), &urdf, "posture = [0.0, 1.0]", 3);
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        rbr::model::load(&path).unwrap().plant.is_none(),
        "no table, no plant"
    );
    let with = |table: &str| {
        std::fs::write(&path, format!("{text}[plant]\n{table}\n")).unwrap();
        rbr::model::load(&path)
    };
    let p = with("profile = \"realistic\"\nlatency = 2\nmesh_loss = 0.02")
        .unwrap()
        .plant
        .unwrap();
    assert_eq!(
        p,
        rbr::spec::Plant {
            latency: 2,
            mesh_loss: 0.02,
            ..rbr::spec::Plant::realistic()
        }
    );
    assert_eq!(with("").unwrap().plant, Some(rbr::spec::Plant::ideal()));
    for (table, field) in [
        ("profile = \"rough\"", "plant.profile"),
        ("mesh_loss = 0.5", "plant.mesh_loss"),
        ("latency = 50", "plant.latency"),
        ("inertia_error = -2", "plant.inertia_error"),
    ] {
        let e = with(table).unwrap_err().to_string();
        assert!(
            e.contains(field) && e.contains("model.toml"),
            "{table}: {e}"
        );
    }
}
