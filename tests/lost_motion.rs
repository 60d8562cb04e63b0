//! The `lost-motion` scenario: the locked-input curve of the conventional drive against its
//! meshes' play worked out by a linear program (SciPy), the RBR drive's verdict holding
//! and failing without preload, and the static equilibria against a dynamic ramp in rapier.

mod common;

use rbr::sim::locked::{LockedDrive, dynamic_ramp};
use rbr::sim::{Allocation, Conditions, LoadCycle, Prepared};
use std::process::{Command, Output};

const RBR: &str = env!("CARGO_BIN_EXE_rbr");

fn rbr(args: &[&str]) -> Output {
    Command::new(RBR).args(args).output().expect("run rbr")
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    })
}

fn locked_verdict(j: &serde_json::Value) -> serde_json::Value {
    j["verdicts"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["id"] == "locked-backlash")
        .expect("the locked-backlash verdict")
        .clone()
}

/// The range (arcmin) of joint j's angle over which every mesh of `mech` stays inside its
/// band with every rotor fixed at its laid-out angle: max - min of q_j subject to
/// `|g_m . x| <= b_m / 2`, by SciPy's `linprog` (HiGHS).
fn play_by_linear_program(mech: &rbr::train::mechanism::Mechanism, j: usize) -> f64 {
    let p0 = rbr::sim::world::design_positions(mech);
    let drive = rbr::sim::drive_train::DriveTrain::new(mech, &p0).unwrap();
    let rotors: Vec<usize> = mech
        .train
        .motors
        .iter()
        .map(|m| rbr::sim::world::gear_coordinate(mech, m.rotor).unwrap())
        .collect();
    let free: Vec<usize> = (0..p0.len()).filter(|i| !rotors.contains(i)).collect();
    let rows: Vec<Vec<f64>> = drive
        .displacement_maps()
        .map(|(g, _, _)| free.iter().map(|&i| g[i]).collect())
        .collect();
    let half: Vec<f64> = drive.elements().map(|e| e.backlash / 2.0).collect();
    let column = free.iter().position(|&i| i == j).unwrap();
    let problem = serde_json::json!({ "rows": rows, "half": half, "column": column });
    let script = r#"
import json, sys
import numpy as np
from scipy.optimize import linprog
p = json.load(sys.stdin)
g = np.array(p["rows"]); h = np.array(p["half"])
a = np.vstack([g, -g]); b = np.concatenate([h, h])
c = np.zeros(g.shape[1]); c[p["column"]] = 1.0
bounds = [(None, None)] * g.shape[1]
lo = linprog(c, A_ub=a, b_ub=b, bounds=bounds, method="highs")
hi = linprog(-c, A_ub=a, b_ub=b, bounds=bounds, method="highs")
assert lo.status == 0 and hi.status == 0, (lo.message, hi.message)
print(json.dumps(-hi.fun - lo.fun))
"#;
    let python = std::env::var("RBR_PYTHON").unwrap_or_else(|_| "python3".into());
    let mut child = Command::new(python)
        .args(["-c", script])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("python with scipy (.ci/run installs it)");
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(problem.to_string().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "linprog failed");
    let width: f64 = serde_json::from_slice(&out.stdout).unwrap();
    rbr::verify::arcmin(width)
}

#[test]
fn the_conventional_locked_backlash_is_its_meshes_play_and_the_rbr_drive_has_none() {
    // With every rotor fixed, the conventional drive's joint can turn, unloaded, over the
    // range in which every mesh stays inside its band: the locked curve's width at zero
    // torque is that range, worked out here by a linear program over the mechanism's mesh
    // displacement maps. The RBR drive's curve closes at zero torque (preloaded meshes are
    // elastic), so its verdict holds; without preload its meshes open and it fails.
    let dir = common::tempdir().unwrap();
    let out = common::paper_mechanism(dir.path());
    let o = rbr(&[
        "simulate",
        out.to_str().unwrap(),
        "--scenario",
        "lost-motion",
        "--json",
        "--no-log",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j = json(&o);
    // The conventional drive is the baseline `rbr design -o` wrote beside the mechanism.
    let file = out.join("mechanism.urdf");
    let mech = rbr::train::mechanism::load(&file).unwrap();
    let baseline = rbr::sim::Baseline::beside(&file, &mech).unwrap();
    let conventional = baseline.mech;
    assert_eq!(j["lost_motion"]["removed_line"], baseline.removed_line);
    assert_eq!(baseline.removed_line, rbr::sim::conventional(&mech).1);
    let joints = j["lost_motion"]["joints"].as_array().unwrap();
    assert_eq!(joints.len(), mech.arm.dof());
    // T is the smaller of the two rated torques.
    for joint in joints {
        let rated = |key: &str| joint[key].as_f64().unwrap();
        assert_eq!(
            rated("torque_Nm"),
            rated("rbr_rated_Nm").min(rated("conventional_rated_Nm"))
        );
    }
    for (k, joint) in joints.iter().enumerate() {
        let conv = joint["conventional"]["locked"]["backlash_arcmin"]
            .as_f64()
            .unwrap();
        let play = play_by_linear_program(&conventional, k);
        assert!(play > 0.0);
        assert!(
            (conv - play).abs() <= 1e-4 * play,
            "joint {k}: locked backlash {conv} arcmin, play {play} arcmin"
        );
        let rbr = joint["rbr"]["locked"]["backlash_arcmin"].as_f64().unwrap();
        assert!(rbr <= 1e-6 * conv, "joint {k}: {rbr} vs {conv}");
        assert!(
            joint["rbr"]["locked"]["preload_capacity_Nm"]
                .as_f64()
                .unwrap()
                > 0.0
        );
        assert!(
            joint["rbr"]["servo"]["lost_motion_arcmin"]
                .as_f64()
                .is_some()
        );
    }
    assert_eq!(locked_verdict(&j)["state"], "holds");

    let o = rbr(&[
        "simulate",
        out.to_str().unwrap(),
        "--scenario",
        "lost-motion",
        "--inject",
        "no-preload",
        "--json",
        "--no-log",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let j = json(&o);
    let v = locked_verdict(&j);
    assert_eq!(v["state"], "fails", "{v}");
    for joint in j["lost_motion"]["joints"].as_array().unwrap() {
        assert_eq!(joint["rbr"]["locked"]["preload_capacity_Nm"], 0.0);
    }
}

/// How far a dynamic locked ramp's curve lies from the static equilibria: as drawn (for
/// each static level, the distance to the nearest point of the dynamic curve within 0.05
/// of a quarter of it, deflection over the static curve's largest and torque over T; the
/// largest such distance), and at equal torque (the largest difference in deflection at a
/// static level, over the static curve's largest).
fn dynamic_against_static(p: &Prepared, cycle: &LoadCycle) -> (f64, f64) {
    let mut locked = LockedDrive::new(&p.mech, Allocation::Redundant, &p.conditions);
    let dynamic = dynamic_ramp(p, Allocation::Redundant, cycle).unwrap();
    let levels = (LoadCycle::quarters() * 100.0).round() as usize;
    let statics: Vec<(f64, f64)> = (0..=levels)
        .map(|i| {
            let s = i as f64 / 100.0;
            let mut load = nalgebra::DVector::zeros(locked.positions().len());
            load[cycle.joint] = cycle.peak * LoadCycle::level(s);
            locked.settle(&load, 1e-9 * cycle.peak).unwrap();
            (s, locked.joint_deflection(cycle.joint))
        })
        .collect();
    let largest = statics.iter().map(|x| x.1.abs()).fold(0.0, f64::max);
    let (mut drawn, mut equal): (f64, f64) = (0.0, 0.0);
    for &(s, angle) in &statics {
        let from = dynamic.partition_point(|&(x, _)| x < s - 0.05);
        let to = dynamic.partition_point(|&(x, _)| x <= s + 0.05);
        let nearest = dynamic[from..to]
            .iter()
            .map(|&(x, a)| {
                let torque = LoadCycle::level(x) - LoadCycle::level(s);
                (((a - angle) / largest).powi(2) + torque.powi(2)).sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        drawn = drawn.max(nearest);
        let k = dynamic
            .partition_point(|&(x, _)| x < s)
            .min(dynamic.len() - 1);
        equal = equal.max((dynamic[k].1 - angle).abs() / largest);
    }
    (drawn, equal)
}

#[test]
fn the_static_locked_curve_is_a_slow_dynamic_ramp() {
    // The locked test is computed as static equilibria. On the paper's train (RBR drive,
    // every joint) a dynamic ramp in rapier, the rotors held by stiff springs, each quarter
    // 50 periods of the drive's lowest mesh mode, agrees with it within 2 % of the largest
    // deflection, and so does one twice as slow: the curve does not change when slower.
    // A ramp of one period a quarter excites the drive's modes and does not agree.
    let mech = common::mechanism("chen-yao-3dof");
    let p = Prepared::new(&mech, &Conditions::default());
    let period = 1.0 / p.modes.lowest;
    for j in 0..mech.arm.dof() {
        let peak = rbr::verify::rated_torque(&p, j);
        let cycle = |quarter: f64| LoadCycle {
            joint: j,
            peak,
            segment: quarter,
        };
        let slow = dynamic_against_static(&p, &cycle(50.0 * period));
        let slower = dynamic_against_static(&p, &cycle(100.0 * period));
        eprintln!(
            "joint {j}: as drawn {:.4} (50 periods a quarter), {:.4} (100); at equal torque {:.4}, {:.4}",
            slow.0, slower.0, slow.1, slower.1
        );
        assert!(slow.0 <= 0.02, "joint {j}: {slow:?}");
        assert!(slower.0 <= 0.02, "joint {j}: {slower:?}");
        // Twice as slow is much closer at equal torque (a lag that shrinks with the rate,
        // at least by 1/sqrt(2)): the static curve is the limit.
        assert!(slower.1 < 0.7 * slow.1, "joint {j}: {slower:?} vs {slow:?}");
        if j == 0 {
            let fast = dynamic_against_static(&p, &cycle(period));
            assert!(fast.0 > 0.02, "a fast ramp agrees: {fast:?}");
        }
    }
}

#[test]
fn a_servo_run_that_loses_the_posture_is_not_read() {
    // On the double pendulum the PD loop does not hold T: both servo runs end more than
    // half a turn off the posture (`LOST_POSTURE`), so their curves are not read — null
    // servo figures, the table saying why — while the locked test stands. On the paper's
    // arm both hold and are read (the test above).
    let dir = common::tempdir().unwrap();
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/double-pendulum.toml");
    let out = common::designed(dir.path(), "dp", std::path::Path::new(model));
    let args = [
        "simulate",
        out.to_str().unwrap(),
        "--scenario",
        "lost-motion",
        "--no-log",
    ];
    let o = rbr(&[&args[..], &["--json"]].concat());
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j = json(&o);
    let l = &j["lost_motion"];
    for run in ["servo_rbr", "servo_conventional"] {
        assert!(l[run]["stopped"].is_null(), "{}", l[run]);
        let error = l[run]["max_error"].as_f64().unwrap();
        assert!(error > rbr::verify::LOST_POSTURE, "{run}: {error} rad");
    }
    for joint in l["joints"].as_array().unwrap() {
        assert!(joint["rbr"]["servo"].is_null(), "{joint}");
        assert!(joint["conventional"]["servo"].is_null(), "{joint}");
        assert!(
            joint["rbr"]["locked"]["lost_motion_arcmin"]
                .as_f64()
                .unwrap()
                > 0.0
        );
    }
    let o = rbr(&args);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("(not read: the servo run lost the posture)")
            && text.contains("lost the posture (more than 3.14 rad off)"),
        "{text}"
    );
}

#[test]
fn the_conventional_rated_torque_is_the_most_its_motors_add_within_their_limits() {
    // The closed form against a bisection on the motor commands `A^-1 (tau_hold + t e_j)`
    // within +-limit, each direction, on two arms that hold gravity at their postures; and
    // with the limits at a thousandth the motors cannot hold the arm, and the figure falls back
    // to the torque without gravity.
    for name in ["planar-2dof", "ur5e-3dof"] {
        let (model, _, mech) = common::mechanism_of(name);
        let rotor_only = rbr::design::design(&model).unwrap();
        let baseline = rbr::sim::Baseline::of_design(&model, &rotor_only, &mech).unwrap();
        for weak in [false, true] {
            let mut conventional = baseline.mech.clone();
            if weak {
                for m in &mut conventional.train.motors {
                    m.torque_max *= 1e-3;
                }
            }
            let prepared = Prepared::new(&conventional, &Conditions::default());
            let q = &conventional.posture;
            let a =
                rbr::train::structure_matrix(&conventional.arm, q, &conventional.train).unwrap();
            let inverse = a.try_inverse().unwrap();
            let gravity = rbr::train::mechanism::gravity_torques(
                &conventional,
                q,
                &rbr::train::mechanism::standard_gravity(),
            );
            let fits = |hold: &nalgebra::DVector<f64>, k: usize, t: f64| {
                let mut tau = hold.clone();
                tau[k] += t;
                let xi = &inverse * tau;
                (0..xi.len()).all(|m| xi[m].abs() <= conventional.train.motors[m].torque_max)
            };
            let reach = |hold: &nalgebra::DVector<f64>, k: usize, sign: f64| {
                if !fits(hold, k, 0.0) {
                    return 0.0;
                }
                let (mut lo, mut hi) = (0.0, 1e6);
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if fits(hold, k, sign * mid) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                lo
            };
            let holds = fits(&-&gravity, 0, 0.0);
            assert_eq!(
                holds, !weak,
                "{name}: the motors hold the arm at full limits only"
            );
            for k in 0..inverse.nrows() {
                let hold = if holds {
                    -&gravity
                } else {
                    gravity.map(|_| 0.0)
                };
                let bisected = reach(&hold, k, 1.0).min(reach(&hold, k, -1.0));
                let closed = rbr::verify::conventional_rated_torque(&prepared, k);
                eprintln!(
                    "{name} (limits x{}): joint {k}: {closed:.6} N m",
                    if weak { 1e-3 } else { 1.0 }
                );
                assert!(bisected > 0.0);
                assert!(
                    (closed - bisected).abs() <= 1e-9 * bisected,
                    "{name}: joint {k}: {closed} against {bisected}"
                );
            }
        }
    }
}
