//! Primary arms from URDF: M_p by the composite-rigid-body algorithm against closed forms,
//! an independent Jacobian computation, and the paper's Eq. (32); bad URDF input.

use nalgebra::{DMatrix, Matrix3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rbr::arm::{self, PrimaryArm};
use std::path::Path;

mod common;
use common::model;

fn arm(name: &str) -> PrimaryArm {
    arm::load_urdf(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("arms")
            .join(name),
    )
    .unwrap()
}

/// Kinetic-energy form: M = sum_i m_i Jv_i^T Jv_i + Jw_i^T I_i Jw_i, with the Jacobians of
/// each link's centre of mass built from the joint axes (independent of the CRBA code path).
fn mass_matrix_by_jacobians(a: &PrimaryArm, q: &[f64]) -> DMatrix<f64> {
    let posed = a.pose(q);
    let n = a.dof();
    let mut m = DMatrix::zeros(n, n);
    for i in 1..=n {
        let pose = posed.link_poses[i];
        let link = &a.links[i].inertial;
        let c = (pose * nalgebra::Point3::from(link.com)).coords;
        let r = pose.rotation.to_rotation_matrix();
        let i_world: Matrix3<f64> = r.matrix() * link.inertia * r.matrix().transpose();
        let mut jv = DMatrix::zeros(3, n);
        let mut jw = DMatrix::zeros(3, n);
        for j in 0..i {
            let z = posed.axes[j];
            jw.set_column(j, &z);
            jv.set_column(j, &z.cross(&(c - posed.points[j])));
        }
        let iw = DMatrix::from_fn(3, 3, |a, b| i_world[(a, b)]);
        m += link.mass * jv.transpose() * &jv + jw.transpose() * iw * &jw;
    }
    m
}

#[test]
fn planar_2r_matches_the_closed_form() {
    let a = arm("planar-2dof.urdf");
    let (m1, m2, l1, c1, c2, i1, i2) = (1.2, 0.8, 0.30, 0.15, 0.12, 0.010, 0.004);
    for q2 in [-2.0f64, -0.3, 0.0, 1.0471975511965976, 2.5] {
        let m = a.mass_matrix(&[0.4, q2]);
        let m11 = i1 + i2 + m1 * c1 * c1 + m2 * (l1 * l1 + c2 * c2 + 2.0 * l1 * c2 * q2.cos());
        let m12 = i2 + m2 * (c2 * c2 + l1 * c2 * q2.cos());
        let m22 = i2 + m2 * c2 * c2;
        let expect = DMatrix::from_row_slice(2, 2, &[m11, m12, m12, m22]);
        assert!((&m - &expect).amax() < 1e-12, "q2 = {q2}: {m} vs {expect}");
    }
}

#[test]
fn crba_agrees_with_the_jacobian_form_on_every_shipped_arm() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for name in [
        "planar-2dof.urdf",
        "chen-yao-3dof.urdf",
        "articulated-3dof.urdf",
    ] {
        let a = arm(name);
        for _ in 0..20 {
            let q: Vec<f64> = (0..a.dof()).map(|_| rng.random_range(-3.0..3.0)).collect();
            let m = a.mass_matrix(&q);
            let r = mass_matrix_by_jacobians(&a, &q);
            assert!((&m - &r).amax() < 1e-12 * m.amax(), "{name} at {q:?}");
            assert!((&m - m.transpose()).amax() <= 1e-15 * m.amax(), "symmetric");
        }
    }
}

#[test]
fn chen_yao_arm_reproduces_eq32() {
    let a = arm("chen-yao-3dof.urdf");
    let m = a.mass_matrix(&[0.0, 0.0, std::f64::consts::PI]);
    let eq32 = DMatrix::from_row_slice(
        3,
        3,
        &[
            20000.0, -7000.0, -9000.0, -7000.0, 30000.0, 0.0, -9000.0, 0.0, 40000.0,
        ],
    ) * 1e-7;
    assert!((&m - &eq32).amax() < 1e-9 * eq32.amax(), "{m}");
    // Physically valid links (checked on load) and the paper's axes.
    for l in &a.links[1..] {
        l.inertial.check().unwrap();
    }
    let posed = a.pose(&[0.0, 0.0, std::f64::consts::PI]);
    assert!(
        (posed.axes[0] - Vector3::z()).norm() < 1e-15,
        "joint 1 vertical"
    );
    assert!(
        posed.axes[1].z.abs() < 1e-15 && posed.axes[2].z.abs() < 1e-15,
        "joints 2, 3 horizontal"
    );
    // The URDF model designs the same mechanism as the model giving Eq. (32) directly.
    let from_urdf = rbr::design::design(&model("chen-yao-3dof")).unwrap();
    let given = rbr::design::design(&model("chen-yao-3dof-mp")).unwrap();
    assert!((from_urdf.a() - given.a()).amax() < 1e-9 * given.a().amax());
}

#[test]
fn articulated_arm_has_a_different_zero_pattern_and_gets_its_own_structure() {
    let m = model("articulated-3dof");
    assert_eq!(m.m_p[(0, 1)], 0.0);
    assert_eq!(m.m_p[(0, 2)], 0.0);
    assert!(m.m_p[(1, 2)].abs() > 1e-3);
    let d = rbr::design::design(&m).unwrap();
    assert_ne!(d.label, "g^2s^2-7");
    let p = rbr::design::structures::by_label(3, &d.label).unwrap();
    assert_ne!(p.coupling_count(0, 1), 1, "Axiom 2 for the zero M_p(1,2)");
    assert!(d.residual < 1e-9 && d.backlash_free);
}

#[test]
fn inertia_fit_reaches_a_target() {
    let a = arm("chen-yao-3dof.urdf");
    let q = [0.2, -0.4, 2.9];
    let target = a.mass_matrix(&q) * 1.01;
    let fitted = arm::fit_rotational_inertias(&a, &q, &target);
    let m = fitted.mass_matrix(&q);
    // Elements that rotational inertias alone can reach are matched exactly.
    assert!((m[(0, 0)] - target[(0, 0)]).abs() < 1e-12);
    assert!((m[(0, 1)] - target[(0, 1)]).abs() < 1e-12);
}

fn write(dir: &common::TempDir, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn urdf_error(text: &str) -> String {
    let dir = common::tempdir().unwrap();
    let path = write(&dir, "arm.urdf", text);
    let e = arm::load_urdf(&path).unwrap_err().to_string();
    assert!(e.contains("arm.urdf"), "names the file: {e}");
    e
}

fn planar_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("arms/planar-2dof.urdf"))
        .unwrap()
}

#[test]
fn bad_urdfs_are_rejected_with_the_element_named() {
    let t = planar_text();
    assert!(urdf_error("<robot name='x'><link").contains("does not parse"));
    let e = urdf_error(&t.replace("<child link=\"fore\"/>", "<child link=\"forearm\"/>"));
    assert!(
        e.contains("joint `elbow`") && e.contains("child link `forearm` is not defined"),
        "{e}"
    );
    let e = urdf_error(&t.replace(
        "<origin xyz=\"0.30 0 0\"/><axis xyz=\"0 1 0\"/>",
        "<origin xyz=\"0.30 0 0\"/><axis xyz=\"0 0 0\"/>",
    ));
    assert!(
        e.contains("joint `elbow`") && e.contains("zero axis"),
        "{e}"
    );
    let e = urdf_error(&t.replace(
        "name=\"elbow\" type=\"revolute\"",
        "name=\"elbow\" type=\"prismatic\"",
    ));
    assert!(
        e.contains("joint `elbow`") && e.contains("Prismatic"),
        "{e}"
    );
    let e = urdf_error(&t.replace("<mass value=\"0.8\"/>", "<mass value=\"-0.8\"/>"));
    assert!(e.contains("link `fore`") && e.contains("mass"), "{e}");
    let e = urdf_error(&t.replace(
        "ixx=\"0.0005\" ixy=\"0\" ixz=\"0\" iyy=\"0.004\" iyz=\"0\" izz=\"0.004\"",
        "ixx=\"0.0005\" ixy=\"0\" ixz=\"0\" iyy=\"0.004\" iyz=\"0\" izz=\"0.0001\"",
    ));
    assert!(
        e.contains("link `fore`") && e.contains("triangle inequality"),
        "{e}"
    );
    let e = urdf_error(&t.replace("ixx=\"0.0005\" ixy=\"0\"", "ixx=\"-0.0005\" ixy=\"0\""));
    assert!(e.contains("positive definite"), "{e}");
}

#[test]
fn bad_postures_are_rejected() {
    let dir = common::tempdir().unwrap();
    let urdf = write(&dir, "arm.urdf", &planar_text());
    let base = "name = \"x\"\n[motors]\ninput_inertia = [1e-5, 1e-5, 1e-5]\ndirection = [1, -1, 1]\n[primary]\n";
    let cases = [
        (
            format!("urdf = {:?}\nposture = [0.0]", urdf.file_name().unwrap()),
            "primary.posture",
        ),
        (
            format!("urdf = {:?}", urdf.file_name().unwrap()),
            "primary.posture",
        ),
        (
            format!(
                "urdf = {:?}\nposture = [0.0, 1.0]\nmass_matrix = [[1.0, 0.0], [0.0, 1.0]]",
                urdf.file_name().unwrap()
            ),
            "not both",
        ),
        (
            "urdf = \"missing.urdf\"\nposture = [0.0, 1.0]".to_string(),
            "missing.urdf",
        ),
    ];
    for (primary, needle) in cases {
        let m = write(&dir, "m.toml", &format!("{base}{primary}\n"));
        let e = rbr::model::load(&m).unwrap_err().to_string();
        assert!(e.contains(needle), "{e}");
    }
}
