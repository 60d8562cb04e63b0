//! From design to hardware: tooth numbers, the gear-train layout (paper step 6), the
//! structure matrix recomputed from the gear-train graph, the secondary links' inertia,
//! and the mechanism URDF (round trip, standard parsers, bad input).

use nalgebra::{DMatrix, DVector, Vector3};
use rbr::train::mechanism::{self, Mechanism};
use rbr::train::teeth::{self, ToothLimits};
use rbr::train::{self, GearRole, WheelKind};
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::mechanism_of;

const MODELS: [&str; 3] = ["chen-yao-3dof", "planar-2dof", "articulated-3dof"];

#[test]
fn tooth_numbers_meet_ratios_within_limits() {
    let limits = ToothLimits::default();
    for target in [
        1.0, 1.2857, 1.7284, 2.2222, 3.7, 6.364, 7.6174, 10.9994, 12.6293, 40.0, 0.31, 0.08,
    ] {
        let t = teeth::realize(target, &limits).unwrap();
        assert!(t.error(target) <= limits.tolerance, "{target}: {:?}", t);
        for s in &t.stages {
            assert!(
                (12..=150).contains(&s.driver) && (12..=150).contains(&s.driven),
                "{target}: {s:?}"
            );
        }
        // Fewer stages first: a single stage whenever one exists.
        let single = teeth::single_stages(target, &limits, 1);
        assert_eq!(t.stages.len() == 1, !single.is_empty(), "{target}");
    }
    // 12.63 > 150/12: two stages (Fig. 4's idler 14 makes a two-stage reduction too).
    assert_eq!(teeth::realize(12.6293, &limits).unwrap().stages.len(), 2);
    // Hunting teeth preferred: 2 = 2/1 has only common factors... unless none is close.
    let t = teeth::realize(1.2857, &limits).unwrap();
    assert!(t.stages[0].hunting(), "{t:?}");
    // Unreachable: the error names the best achievable train.
    let tight = ToothLimits {
        max_stages: 1,
        ..limits
    };
    let e = teeth::realize(0.01, &tight).unwrap_err();
    assert!(
        (e.best.ratio() - 12.0 / 150.0).abs() < 1e-12,
        "{:?}",
        e.best
    );
}

#[test]
fn gear_train_realizes_the_designed_structure_matrix() {
    for name in MODELS {
        let (m, d, mech) = mechanism_of(name);
        let (arm, q) = (&mech.arm, &mech.posture);
        let graph = train::structure_matrix(arm, q, &mech.train).unwrap();
        let teeth_a = train::realized_structure_matrix(arm.dof(), &mech.train);
        assert!(
            (&graph - &teeth_a).amax() < 1e-12 * teeth_a.amax(),
            "{name}: graph analysis = product of tooth ratios"
        );
        let designed = d.a();
        for (g, w) in graph.iter().zip(designed.iter()) {
            if *w == 0.0 {
                assert!(g.abs() < 1e-12, "{name}: structural zero kept");
            } else {
                assert!(
                    (g - w).abs() / w.abs() <= m.gears.teeth.tolerance,
                    "{name}: {g} vs designed {w}"
                );
            }
        }
        // Realized A is still backlash-free: null-vector signs = motor directions.
        let v = rbr::design::null_vector(&graph, &d.direction);
        let signs: Vec<i8> = v.iter().map(|x| x.signum() as i8).collect();
        assert_eq!(signs, d.direction, "{name}");
    }
}

#[test]
fn layout_geometry_teeth_and_centre_distances() {
    for name in MODELS {
        let (m, _, mech) = mechanism_of(name);
        let posed = mech.arm.pose(&mech.posture);
        let world = |g: usize| {
            posed.link_poses[mech.train.gears[g].bearing] * mech.train.gears[g].origin.isometry()
        };
        for g in &mech.train.gears {
            for w in &g.wheels {
                assert!(
                    (m.gears.teeth.min..=m.gears.teeth.max).contains(&w.teeth),
                    "{name}: {} has {} teeth",
                    g.name,
                    w.teeth
                );
                assert!(m.gears.modules.contains(&w.module) || w.module == m.gears.motor_module);
            }
            assert!(g.mass > 0.0 && g.inertia.iter().all(|&i| i > 0.0));
        }
        for mesh in &mech.train.meshes {
            let (xa, xb) = (world(mesh.a.0), world(mesh.b.0));
            let (wa, wb) = (
                mech.train.gears[mesh.a.0].wheels[mesh.a.1],
                mech.train.gears[mesh.b.0].wheels[mesh.b.1],
            );
            let (ua, ub) = (xa.rotation * Vector3::z(), xb.rotation * Vector3::z());
            // |ratio| = N_a / N_b
            assert!(
                (mesh.ratio.abs() - f64::from(wa.teeth) / f64::from(wb.teeth)).abs() < 1e-12,
                "{}",
                mesh.name
            );
            if wa.kind == WheelKind::Spur {
                assert!(
                    ua.cross(&ub).norm() < 1e-9,
                    "{}: spur axes parallel",
                    mesh.name
                );
                let d = xb.translation.vector - xa.translation.vector;
                let perp = (d - ua * ua.dot(&d)).norm();
                assert!(
                    (perp - (wa.pitch_radius() + wb.pitch_radius())).abs() < 1e-9,
                    "{}: centre distance {perp}",
                    mesh.name
                );
                // Both wheels in one plane.
                let plane_a = ua.dot(&xa.translation.vector) + wa.axial_offset;
                let plane_b = ua.dot(&xb.translation.vector) + ub.dot(&ua) * wb.axial_offset;
                assert!(
                    (plane_a - plane_b).abs() < 1e-9,
                    "{}: wheels in one plane",
                    mesh.name
                );
            } else {
                assert!(
                    ua.dot(&ub).abs() < 1e-12,
                    "{}: bevel axes at right angles",
                    mesh.name
                );
                // Pitch cones share their apex (the axes' intersection) and the pitch circles
                // touch: each wheel's centre is the mate's pitch radius from the apex.
                let (ca, cb) = (
                    xa.translation.vector + ua * wa.axial_offset,
                    xb.translation.vector + ub * wb.axial_offset,
                );
                let apex = ca - ua * ua.dot(&(ca - cb));
                assert!(
                    (apex - cb).cross(&ub).norm() < 1e-9,
                    "{}: apex on both axes",
                    mesh.name
                );
                assert!(
                    ((ca - apex).norm() - wb.pitch_radius()).abs() < 1e-9,
                    "{}",
                    mesh.name
                );
                assert!(
                    ((cb - apex).norm() - wa.pitch_radius()).abs() < 1e-9,
                    "{}",
                    mesh.name
                );
            }
        }
    }
}

#[test]
fn paper_structure_has_the_topology_of_eq3() {
    let (_, d, mech) = mechanism_of("chen-yao-3dof");
    assert_eq!(d.label, "g^2s^2-7");
    let t = &mech.train;
    let transfer_joints = |line: usize| -> Vec<(String, usize, bool)> {
        t.gears
            .iter()
            .filter(|g| g.line == line && g.role == GearRole::Transfer)
            .map(|g| (g.name.clone(), g.bearing, g.fixed))
            .collect()
    };
    // Line 1 (gears 6, 7, 3' of Fig. 1): joint axes 1, 2, 3; last gear fixed to link 3.
    let l1 = transfer_joints(1);
    assert_eq!(
        l1.iter().map(|g| g.0.as_str()).collect::<Vec<_>>(),
        vec!["line1_j1", "line1_j2", "line1_j3"]
    );
    assert_eq!((l1[2].1, l1[2].2), (3, true));
    // Line 1's joint-1-to-2 stage is a bevel pair (axes a, b intersect), 2-to-3 spur with idlers (gear 11).
    let kinds: Vec<(String, WheelKind)> = t
        .meshes
        .iter()
        .filter(|m| m.line == 1)
        .map(|m| (m.name.clone(), t.gears[m.a.0].wheels[m.a.1].kind))
        .collect();
    assert!(
        kinds
            .iter()
            .any(|(n, k)| n == "line1_j1__line1_j2" && *k == WheelKind::Bevel),
        "{kinds:?}"
    );
    assert!(
        t.gears
            .iter()
            .any(|g| g.line == 1 && g.role == GearRole::Idler && g.bearing == 2),
        "idler on link 2"
    );
    // Line 2 (gear 1 of link 1): joint 1 only, fixed to link 1. Lines 3, 4 start at joint 2.
    assert_eq!(transfer_joints(2), vec![("line2_j1".to_string(), 1, true)]);
    assert_eq!(
        t.motors.iter().map(|m| m.stator).collect::<Vec<_>>(),
        vec![0, 0, 1, 1],
        "g, g, s, s"
    );
    assert_eq!(transfer_joints(4), vec![("line4_j2".to_string(), 2, true)]);
    // Same products of ratios per element as Eq. (3): A(j,k) is the product of the
    // stage ratios from motor k to joint j.
    let a = train::realized_structure_matrix(3, t);
    let line_product = |line: usize, upto: &str| -> f64 {
        let mut v = 1.0;
        for m in t.meshes.iter().filter(|m| m.line == line) {
            v /= m.ratio;
            if t.gears[m.b.0].name == upto {
                return v;
            }
        }
        panic!("no gear {upto}")
    };
    assert_eq!(a[(0, 0)], line_product(1, "line1_j1"));
    assert_eq!(a[(1, 0)], line_product(1, "line1_j2"));
    assert_eq!(a[(2, 0)], line_product(1, "line1_j3"));
    assert_eq!(a[(2, 2)], line_product(3, "line3_j3"));
}

#[test]
fn rotor_spin_alone_reflects_a_w_a_transposed() {
    // With every gear massless except the rotors' axial inertia w, the secondary inertia
    // is A W A^T (the stators of the paper's arm never turn about the rotor axes). The
    // paper's rotor-only match, before the gear-aware scaling.
    let m = common::model("chen-yao-3dof");
    let mut mech = Mechanism::from_design(&m, &rbr::design::design(&m).unwrap()).unwrap();
    for g in &mut mech.train.gears {
        g.mass = 0.0;
        g.inertia = if g.role == GearRole::Rotor {
            [0.0, 0.0, m.input_inertia[g.line - 1]]
        } else {
            [0.0; 3]
        };
    }
    let sec = train::secondary_inertia(&mech.arm, &mech.posture, &mech.train).unwrap();
    let a = train::structure_matrix(&mech.arm, &mech.posture, &mech.train).unwrap();
    let w = DMatrix::from_diagonal(&DVector::from_column_slice(&m.input_inertia));
    let expect = &a * w * a.transpose();
    assert!(
        (&sec - &expect).amax() < 1e-12 * expect.amax(),
        "{sec} vs {expect}"
    );
    // and that is M_p to the tooth-ratio accuracy (the inertia match).
    assert!((&sec - &m.m_p).amax() < 0.02 * m.m_p.amax());
}

#[test]
fn secondary_inertia_equals_kinetic_energy_by_finite_differences() {
    // 1/2 qdot^T M_sec qdot = sum over gears of 1/2 m v^2 + 1/2 w^T I w, with each gear's
    // world pose differentiated numerically along a joint-space path.
    let (_, _, mech) = mechanism_of("articulated-3dof");
    let (arm, q0) = (&mech.arm, &mech.posture);
    let rates = train::gear_rates(arm, q0, &mech.train).unwrap();
    let qdot = [0.7, -0.4, 1.1];
    let h = 1e-6;
    let pose_at = |s: f64, g: usize| {
        let q: Vec<f64> = q0.iter().zip(qdot).map(|(a, b)| a + s * b).collect();
        let spin: f64 = (0..3).map(|j| rates[(g, j)] * qdot[j]).sum::<f64>() * s;
        let gear = &mech.train.gears[g];
        arm.pose(&q).link_poses[gear.bearing]
            * gear.origin.isometry()
            * nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin)
    };
    let mut energy = 0.0;
    for (g, gear) in mech.train.gears.iter().enumerate() {
        let (p0, p1) = (pose_at(-h, g), pose_at(h, g));
        let v = (p1.translation.vector - p0.translation.vector) / (2.0 * h);
        let dr = p1.rotation * p0.rotation.inverse();
        let w_world = dr.scaled_axis() / (2.0 * h);
        let r = pose_at(0.0, g).rotation.to_rotation_matrix();
        let i_world = r.matrix() * gear.rigid_inertia().inertia * r.matrix().transpose();
        energy +=
            0.5 * gear.mass * v.norm_squared() + 0.5 * (w_world.transpose() * i_world * w_world)[0];
    }
    let m = train::secondary_inertia(arm, q0, &mech.train).unwrap();
    let qd = DVector::from_column_slice(&qdot);
    let e_m = 0.5 * (qd.transpose() * m * &qd)[0];
    assert!((energy - e_m).abs() < 1e-6 * e_m, "{energy} vs {e_m}");
}

#[test]
fn mechanism_urdf_round_trips_exactly() {
    for name in MODELS {
        let (_, _, mech) = mechanism_of(name);
        let text = mech.to_urdf();
        let back = mechanism::parse(&text).unwrap();
        assert_eq!(
            back, mech,
            "{name}: reading the file back gives the identical mechanism"
        );
        assert_eq!(back.to_urdf(), text, "{name}: and the identical file");
        // urdf-rs (a standard parser, which skips the rbr: elements) reads every link and joint.
        let robot = urdf_rs::read_from_string(&text).unwrap();
        assert_eq!(
            robot.links.len(),
            mech.arm.links.len() + mech.train.gears.len()
        );
        assert_eq!(
            robot.joints.len(),
            mech.arm.joints.len() + mech.train.gears.len()
        );
    }
}

#[test]
fn standard_python_urdf_parser_reads_the_mechanism() {
    // yourdfpy (PyPI), installed by .ci/run; RBR_PYTHON names its interpreter.
    let Some(python) = std::env::var_os("RBR_PYTHON") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set RBR_PYTHON (see .ci/run)"
        );
        eprintln!("RBR_PYTHON not set: skipping the yourdfpy check (run .ci/run for it)");
        return;
    };
    let dir = common::tempdir().unwrap();
    for name in MODELS {
        let (_, _, mech) = mechanism_of(name);
        let path = dir.path().join(format!("{name}.urdf"));
        std::fs::write(&path, mech.to_urdf()).unwrap();
        let script = "import sys, yourdfpy\n\
u = yourdfpy.URDF.load(sys.argv[1], build_scene_graph=True, load_meshes=False)\n\
print(len(u.robot.links), len(u.robot.joints), len(u.actuated_joints))\n";
        let out = Command::new(&python)
            .arg("-c")
            .arg(script)
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let counts: Vec<usize> = String::from_utf8_lossy(&out.stdout)
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect();
        let movable = mech.arm.joints.len() + mech.train.gears.iter().filter(|g| !g.fixed).count();
        assert_eq!(
            counts,
            vec![
                mech.arm.links.len() + mech.train.gears.len(),
                mech.arm.joints.len() + mech.train.gears.len(),
                movable
            ],
            "{name}"
        );
    }
}

fn rbr(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rbr"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn design_output_directory_is_complete_and_deterministic() {
    let dir = common::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let model_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/chen-yao-3dof.toml");
    for out in [&a, &b] {
        let o = rbr(&[
            "design",
            model_path.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in [
        "design.json",
        "gear_match.json",
        "mechanism.urdf",
        "conventional.urdf",
        "summary.txt",
    ] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert_eq!(x, y, "{f} is deterministic");
    }
    let mech = mechanism::load(&a.join("mechanism.urdf")).unwrap();
    let graph = train::structure_matrix(&mech.arm, &mech.posture, &mech.train).unwrap();
    let read = |f: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(a.join(f)).unwrap()).unwrap()
    };
    let a_of = |v: &serde_json::Value| {
        rbr::design::from_rows(
            &serde_json::from_value::<Vec<Vec<f64>>>(v["structure_matrix"].clone()).unwrap(),
        )
    };
    // design.json is the paper's rotor-only match; the URDF realizes the gear-aware one,
    // each column (line) `line_scales[k]` times it.
    let (rotor_match, gear_match) = (read("design.json"), read("gear_match.json"));
    let designed = a_of(&gear_match);
    let scales: Vec<f64> = serde_json::from_value(gear_match["line_scales"].clone()).unwrap();
    let mut rescaled = a_of(&rotor_match);
    for (k, s) in scales.iter().enumerate() {
        rescaled.column_mut(k).scale_mut(*s);
    }
    assert!((&designed - rescaled).amax() < 1e-12 * designed.amax());
    assert!((&graph - &designed).abs().max() <= 0.005 * designed.amax());
    let summary = std::fs::read_to_string(a.join("summary.txt")).unwrap();
    assert!(
        summary.contains("Structure matrix of the gear train") && summary.contains("line1_rotor")
    );
    // Re-running into an rbr output directory replaces it.
    assert!(
        rbr(&[
            "design",
            model_path.to_str().unwrap(),
            "-o",
            a.to_str().unwrap()
        ])
        .status
        .success()
    );
}

fn partial_dirs(parent: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(parent)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .contains("rbr-partial")
        })
        .collect()
}

#[test]
fn failed_output_leaves_nothing_behind() {
    let dir = common::tempdir().unwrap();
    let out = dir.path().join("out");
    // A model with M_p only cannot be laid out.
    let mp = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/chen-yao-3dof-mp.toml");
    let o = rbr(&["design", mp.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("chen-yao-3dof-mp.toml") && err.contains("primary") && err.contains("urdf"),
        "{err}"
    );
    assert!(!out.exists());
    // A ratio the tooth limits cannot meet: error names the ratio; no directory.
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("models/chen-yao-3dof.toml"),
    )
    .unwrap()
    .replace("../arms/", &format!("{}/arms/", env!("CARGO_MANIFEST_DIR")))
        + "\n[gears]\nteeth = { min = 12, max = 40, max_stages = 1 }\n";
    let model_path = dir.path().join("tight.toml");
    std::fs::write(&model_path, text).unwrap();
    let o = rbr(&[
        "design",
        model_path.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("tight.toml")
            && err.contains("gears")
            && err.contains("ratio")
            && err.contains("best"),
        "{err}"
    );
    assert!(!out.exists() && partial_dirs(dir.path()).is_empty());
    // An existing directory that is not an rbr output is not touched.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/chen-yao-3dof.toml");
    let o = rbr(&[
        "design",
        good.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
}

fn mechanism_error(edit: impl Fn(String) -> String) -> String {
    let (_, _, mech) = mechanism_of("planar-2dof");
    let text = edit(mech.to_urdf());
    mechanism::parse(&text).unwrap_err().to_string()
}

#[test]
fn bad_mechanism_files_are_rejected_with_the_element_named() {
    let e =
        mechanism_error(|t| t.replacen("gear_b=\"line1_stage1\"", "gear_b=\"no_such_gear\"", 1));
    assert!(
        e.contains("<rbr:mesh line1_rotor__line1_stage1>") && e.contains("no_such_gear"),
        "{e}"
    );
    let e = mechanism_error(|t| {
        t.replacen(
            "name=\"line1_rotor_joint\" type=\"continuous\"",
            "name=\"line1_rotor_joint\" type=\"fixed\"",
            1,
        )
    });
    assert!(
        e.contains("<rbr:motor motor1>") && e.contains("fixed"),
        "{e}"
    );
    let e = mechanism_error(|t| {
        let i = t.find("stiffness=\"").unwrap() + "stiffness=\"".len();
        let j = i + t[i..].find('"').unwrap();
        format!("{}-5{}", &t[..i], &t[j..])
    });
    assert!(e.contains("stiffness") && e.contains("positive"), "{e}");
    let e = mechanism_error(|t| t.replacen("rotor=\"line2_rotor\"", "rotor=\"spinner\"", 1));
    assert!(
        e.contains("<rbr:motor motor2>") && e.contains("rotor `spinner` is not a gear link"),
        "{e}"
    );
    let e = mechanism_error(|t| t.replacen("stator=\"base\"", "stator=\"hull\"", 1));
    assert!(e.contains("stator `hull` is not a primary link"), "{e}");
    let e = mechanism_error(|t| t.replacen("carrier=\"base\"", "carrier=\"nowhere\"", 1));
    assert!(e.contains("carrier `nowhere`"), "{e}");
    assert!(mechanism_error(|t| t.replace("<robot", "<robot><")).contains("not XML"));
}

#[test]
fn velocity_torques_conserve_the_rigid_models_kinetic_energy() {
    // Free motion of the rigid-mesh model (no torque, no gravity): M_tot q'' = -c(q, q').
    // With c the Coriolis and centrifugal torques of M_tot(q), the kinetic energy
    // 1/2 q'^T M_tot q' stays constant; RK4 over 0.2 s keeps it to 1e-7 relative.
    let mech = common::mechanism("chen-yao-3dof");
    let (arm, train) = (&mech.arm, &mech.train);
    let accel = |q: &DVector<f64>, v: &DVector<f64>| -> DVector<f64> {
        let m = train::total_inertia(arm, q.as_slice(), train).unwrap();
        let c = train::velocity_torques(arm, q.as_slice(), v.as_slice(), train).unwrap();
        m.lu().solve(&(-c)).unwrap()
    };
    let energy = |q: &DVector<f64>, v: &DVector<f64>| {
        0.5 * v.dot(&(train::total_inertia(arm, q.as_slice(), train).unwrap() * v))
    };
    let mut q = DVector::from_column_slice(&mech.posture);
    let mut v = DVector::from_column_slice(&[3.0, -4.0, 5.0]);
    let e0 = energy(&q, &v);
    let h = 1e-3;
    let mut moved = 0.0f64;
    for _ in 0..200 {
        let (k1q, k1v) = (v.clone(), accel(&q, &v));
        let (k2q, k2v) = (
            &v + &k1v * (h / 2.0),
            accel(&(&q + &k1q * (h / 2.0)), &(&v + &k1v * (h / 2.0))),
        );
        let (k3q, k3v) = (
            &v + &k2v * (h / 2.0),
            accel(&(&q + &k2q * (h / 2.0)), &(&v + &k2v * (h / 2.0))),
        );
        let (k4q, k4v) = (&v + &k3v * h, accel(&(&q + &k3q * h), &(&v + &k3v * h)));
        q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
        v += (&k1v + &k2v * 2.0 + &k3v * 2.0 + &k4v) * (h / 6.0);
        moved = moved.max((&q - DVector::from_column_slice(&mech.posture)).amax());
    }
    let e1 = energy(&q, &v);
    assert!(moved > 0.5, "the arm moved {moved} rad");
    assert!((e1 - e0).abs() < 1e-7 * e0, "energy {e0} -> {e1}");
    // Without the Coriolis terms the energy drifts (the check can fail).
    let drift = {
        let (q0, v0) = (
            DVector::from_column_slice(&mech.posture),
            DVector::from_column_slice(&[3.0, -4.0, 5.0]),
        );
        let m0 = train::total_inertia(arm, q0.as_slice(), train).unwrap();
        let q1 = &q0 + &v0 * 0.2;
        (energy(&q1, &v0) - 0.5 * v0.dot(&(m0 * &v0))).abs() / e0
    };
    assert!(drift > 1e-3, "M_tot varies along the path ({drift})");
}

/// The usable capacity's zonotope radius against its definition: the least of the support
/// function `h(u) = u . c + sum_k |u . g_k|` over unit directions u, found by sampling and
/// then a shrinking random local search; and on a square whose radius is known.
#[test]
fn usable_capacity_is_the_inscribed_radius_of_the_reachable_accelerations() {
    use rand::{RngExt, SeedableRng};
    use rbr::train::matching::inscribed_radius;
    // The square [-1, 1]^2 shifted by (0.5, 0): 0.5 from its nearest side; shifted by
    // (3, 0) the origin lies 2 outside.
    let square = DMatrix::identity(2, 2);
    let r = inscribed_radius(&square, &DVector::from_vec(vec![0.5, 0.0]));
    assert!((r - 0.5).abs() < 1e-12, "{r}");
    let r = inscribed_radius(&square, &DVector::from_vec(vec![3.0, 0.0]));
    assert!((r + 2.0).abs() < 1e-12, "{r}");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for n in 2..=5 {
        let g = DMatrix::from_fn(n, n + 1, |_, _| rng.random_range(-1.0..1.0));
        let c = DVector::from_fn(n, |_, _| rng.random_range(-0.2..0.2));
        let r = inscribed_radius(&g, &c);
        let h = |u: &DVector<f64>| {
            let u = u / u.norm();
            u.dot(&c) + g.column_iter().map(|gk| u.dot(&gk).abs()).sum::<f64>()
        };
        let random = |rng: &mut rand_chacha::ChaCha8Rng| {
            DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0f64))
        };
        // Each facet is a local minimum of h on the sphere: refine the 30 best of 20 000
        // random directions.
        let mut starts: Vec<(f64, DVector<f64>)> = (0..20_000)
            .map(|_| {
                let v = random(&mut rng);
                (h(&v), v)
            })
            .collect();
        starts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut least = f64::INFINITY;
        for (mut best, mut u) in starts.into_iter().take(30) {
            let (mut step, mut misses) = (0.1, 0);
            while step > 1e-9 {
                let v = &u / u.norm() + random(&mut rng) * step;
                if h(&v) < best {
                    (u, best, misses) = (v.clone(), h(&v), 0);
                } else {
                    misses += 1;
                    if misses == 200 {
                        (step, misses) = (step / 2.0, 0);
                    }
                }
            }
            least = least.min(best);
        }
        // A search can only find a support value at or above the least one, and it finds
        // the least one here.
        assert!(
            r > 0.0 && least >= r - 1e-12,
            "n {n}: radius {r}, searched {least}"
        );
        assert!(least <= r + 1e-6, "n {n}: radius {r}, searched {least}");
    }
}

/// A flat zonotope (generators spanning less than the space) has no inner ball; a
/// non-finite measurement gives no capacity at all, never an infinite one.
#[test]
fn usable_capacity_of_a_flat_or_unmeasured_map_is_zero_or_nan() {
    use rbr::train::matching::inscribed_radius;
    let flat = DMatrix::from_row_slice(
        3,
        4,
        &[1.0, 0.0, 1.0, 2.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    assert_eq!(inscribed_radius(&flat, &DVector::zeros(3)), 0.0);
    let mut broken = DMatrix::identity(3, 4);
    broken[(1, 1)] = f64::NAN;
    assert!(inscribed_radius(&broken, &DVector::zeros(3)).is_nan());
}

/// The conventional baseline: the RBR train with one line left out, n two-way motors, its
/// first-stage ratios from the same match as the RBR drive's (not the RBR drive's own).
/// Its usable capacity against the closed form of an n x n drive (the box of motor torques
/// maps onto a parallelepiped, whose facet k lies `(tau_k - |(G^-1 c)_k|) / |row k of G^-1|`
/// from the origin); its ratios a local optimum of that capacity (no tuned line gains by
/// 5 % either way); and what `rbr design -o` writes as `conventional.urdf`.
#[test]
fn the_conventional_baseline_has_its_own_inertia_match() {
    use rbr::train::matching;
    for name in ["chen-yao-3dof", "planar-2dof", "ur5e-3dof"] {
        let (model, _, rbr_mech) = mechanism_of(name);
        let rotor_only = rbr::design::design(&model).unwrap();
        let b = rbr::sim::Baseline::of_design(&model, &rotor_only, &rbr_mech).unwrap();
        let m = b
            .matched
            .clone()
            .expect("the shipped models use the gear-aware match");
        let n = rbr_mech.arm.dof();
        assert_eq!(b.removed_line, rbr::sim::conventional(&rbr_mech).1);
        assert_eq!(b.mech.train.motors.len(), n);
        assert!(b.mech.train.gears.iter().all(|g| g.line != b.removed_line));
        assert!(!b.is_rbr_without_line(&rbr::sim::Prepared::new(
            &rbr_mech,
            &rbr::sim::Conditions::default()
        )));
        // The closed form of the two-way usable capacity.
        let q = &b.mech.posture;
        let a = train::structure_matrix(&b.mech.arm, q, &b.mech.train).unwrap();
        let m_tot = train::total_inertia(&b.mech.arm, q, &b.mech.train).unwrap();
        let g = m_tot.clone().lu().solve(&a).unwrap();
        let gravity = mechanism::gravity_torques(&b.mech, q, &mechanism::standard_gravity());
        let c = m_tot.lu().solve(&gravity).unwrap();
        let g_inv = g.clone().try_inverse().unwrap();
        let t = &g_inv * &c;
        let closed = (0..n)
            .map(|k| (b.mech.train.motors[k].torque_max - t[k].abs()) / g_inv.row(k).norm())
            .fold(f64::INFINITY, f64::min);
        let usable = matching::usable_two_way(&b.mech, &g);
        eprintln!(
            "{name}: line {} out, scales {:?}, usable {usable:.4} (closed form {closed:.4}), rotor-only {:.4} rad/s^2",
            b.removed_line, m.line_scales, m.rotor_match_usable
        );
        assert!(
            (usable - closed).abs() <= 1e-9 * closed.abs(),
            "{usable} vs {closed}"
        );
        // What the match reports is the train it returns; the search keeps only gains.
        assert!((m.usable - usable).abs() <= 1e-12 * usable.abs());
        assert!(m.usable >= m.rotor_match_usable);
        let at_rbr = rbr::sim::Baseline::at_rbr_ratios(&rbr_mech).mech;
        eprintln!(
            "{name}: at the RBR drive's ratios {:.4} rad/s^2",
            matching::usable_two_way(&at_rbr, &matching::capacity_map(&at_rbr))
        );
        // A local optimum of the match's objective.
        let scales_of = |line: usize, factor: f64| -> Vec<f64> {
            let mut s = vec![1.0; rotor_only.outer.len()];
            for (l, x) in m.lines.iter().zip(&m.line_scales) {
                s[l - 1] = *x;
            }
            s[line - 1] *= factor;
            s
        };
        for &line in &m.lines {
            for factor in [0.95, 1.05] {
                let d = matching::rescaled_design(&rotor_only, &scales_of(line, factor));
                let Ok(mut moved) = Mechanism::from_design(&model, &d) else {
                    continue;
                };
                moved.train = moved.train.without_line(b.removed_line);
                let u = matching::usable_two_way(&moved, &matching::capacity_map(&moved));
                assert!(
                    u <= m.usable * (1.0 + matching::TOLERANCE),
                    "{name}: line {line} x{factor} gains: {u} against {}",
                    m.usable
                );
            }
        }
    }
    // `rbr design -o` writes the same baseline beside the mechanism, and `Baseline::beside`
    // reads it back.
    let dir = common::tempdir().unwrap();
    let out = common::paper_mechanism(dir.path());
    let file = out.join("mechanism.urdf");
    let rbr_mech = mechanism::load(&file).unwrap();
    let read = rbr::sim::Baseline::beside(&file, &rbr_mech).unwrap();
    let (model, _, laid_out) = mechanism_of("chen-yao-3dof");
    let rotor_only = rbr::design::design(&model).unwrap();
    let b = rbr::sim::Baseline::of_design(&model, &rotor_only, &laid_out).unwrap();
    assert_eq!(read.removed_line, b.removed_line);
    assert_eq!(read.mech.to_urdf(), b.mech.to_urdf());
    assert!(read.ratios.contains("conventional.urdf"), "{}", read.ratios);
    // Without the file: the mechanism's own train with the line left out.
    std::fs::remove_file(out.join("conventional.urdf")).unwrap();
    let own = rbr::sim::Baseline::beside(&file, &rbr_mech).unwrap();
    assert_eq!(
        own.mech.train,
        rbr_mech.train.without_line(own.removed_line)
    );
}
