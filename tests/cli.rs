//! The `rbr` command line: outputs, JSON shapes, and errors on bad input (exit code 2,
//! message naming the file and the field).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;

const RBR: &str = env!("CARGO_BIN_EXE_rbr");
const PAPER_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/chen-yao-3dof-mp.toml");

fn rbr(args: &[&str]) -> Output {
    Command::new(RBR).args(args).output().expect("run rbr")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn structures_json_lists_table2() {
    let o = rbr(&["structures", "--dof", "3", "--json"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let list = v.as_array().unwrap();
    assert_eq!(list.len(), 34);
    assert_eq!(list[0]["label"], "g^4-1");
    assert_eq!(list[33]["label"], "g^2se-8");
    let g2s2_7 = list.iter().find(|p| p["label"] == "g^2s^2-7").unwrap();
    assert_eq!(
        g2s2_7["pattern"],
        serde_json::json!([[1, 1, 0, 0], [1, 0, 1, 1], [1, 0, 1, 0]])
    );
    assert_eq!(g2s2_7["nnz"], 7);
}

#[test]
fn structures_admissible_with_zero_element() {
    let o = rbr(&["structures", "--dof", "3", "--zero", "2,3"]);
    assert!(o.status.success());
    let text = stdout(&o);
    let rows: Vec<&str> = text
        .lines()
        .skip(1)
        .filter(|l| l.starts_with('g'))
        .collect();
    assert_eq!(rows.len(), 26);
    assert!(rows[0].starts_with("g^2s^2-7"));
    assert!(rows[1].starts_with("g^2se-4"));
    assert!(text.contains("26 pattern(s)"));
    let table = stdout(&rbr(&["structures", "--dof", "3", "--table"]));
    assert!(
        table.contains("| **count** | 29 | 26 | 22 | 26 | 20 | 23 | 20 | 19 |"),
        "{table}"
    );
}

#[test]
fn design_report_prints_the_paper_design() {
    let o = rbr(&["design", PAPER_MODEL]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for needle in [
        "Structure g^2s^2-7",
        "0.806584 < rho[3: 3/1] < 8.876543",
        "-1.7284",
        "-2.2222",
        "-1.2857",
        "diag(6.3640, -12.6293, 10.9994, 7.6174)",
        "-14.1421",
        "Backlash-free: yes",
        "(d)     -    -    -  matches the signs of M_p, chosen",
        "(a)     +    -    +    +  exact rule holds, chosen",
        "rad/s^2 per N m",
    ] {
        assert!(text.contains(needle), "missing `{needle}` in\n{text}");
    }
}

#[test]
fn design_json_has_the_documented_fields() {
    let o = rbr(&["design", PAPER_MODEL, "--json"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["label"], "g^2s^2-7");
    assert_eq!(v["model"], "chen-yao-3dof-mp");
    for key in [
        "structure_matrix",
        "null_vector",
        "inner",
        "outer",
        "free",
        "backlash_free",
        "acceleration",
    ] {
        assert!(!v[key].is_null(), "{key}");
    }
    assert_eq!(v["structure_matrix"].as_array().unwrap().len(), 3);
    let free = &v["free"][0];
    assert_eq!(free["share_ratio"], 1.0);
    let range = free["range"].as_array().unwrap();
    assert!((range[0].as_f64().unwrap() - 0.80658).abs() < 1e-4);
    assert!((range[1].as_f64().unwrap() - 8.87654).abs() < 1e-4);
}

/// Write a model text into a fresh directory; returns (dir guard, path).
fn model_file(text: &str) -> (common::TempDir, PathBuf) {
    let dir = common::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

fn paper_text() -> String {
    std::fs::read_to_string(PAPER_MODEL).unwrap()
}

/// Runs `rbr design` on a modified paper model; expects exit 2 and the needles.
fn rejected(text: &str, needles: &[&str]) {
    let (_dir, path) = model_file(text);
    let o = rbr(&["design", path.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "exit code for:\n{text}\nstderr: {err}"
    );
    assert!(
        stdout(&o).is_empty(),
        "nothing printed on stdout: {}",
        stdout(&o)
    );
    assert!(
        err.contains(path.to_str().unwrap()),
        "names the file: {err}"
    );
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}

const M_P: &str = "mass_matrix = [\n  [20000, -7000, -9000],\n  [-7000, 30000,     0],\n  [-9000,     0, 40000],\n]";

#[test]
fn bad_mass_matrices_are_rejected() {
    let t = paper_text();
    assert!(t.contains(M_P), "test fixture matches the shipped model");
    rejected(
        &t.replace(
            M_P,
            "mass_matrix = [[20000, -7000, -9000], [-7000, 30000], [-9000, 0, 40000]]",
        ),
        &["primary.mass_matrix", "square"],
    );
    rejected(
        &t.replace(
            M_P,
            "mass_matrix = [[20000, -7000, -9000], [-7000, 30000, 5], [-9000, 0, 40000]]",
        ),
        &["primary.mass_matrix", "not symmetric"],
    );
    rejected(
        &t.replace(
            M_P,
            "mass_matrix = [[20000, -70000, -9000], [-70000, 30000, 0], [-9000, 0, 40000]]",
        ),
        &["primary.mass_matrix", "positive definite"],
    );
    rejected(
        &t.replace(
            M_P,
            "mass_matrix = [[nan, -7000, -9000], [-7000, 30000, 0], [-9000, 0, 40000]]",
        ),
        &["primary.mass_matrix", "NaN"],
    );
    rejected(
        &t.replace(
            M_P,
            "mass_matrix = [[inf, -7000, -9000], [-7000, 30000, 0], [-9000, 0, 40000]]",
        ),
        &["primary.mass_matrix", "inf"],
    );
    let seven: Vec<String> = (0..7)
        .map(|i| {
            format!(
                "[{}]",
                (0..7)
                    .map(|j| if i == j { "1" } else { "0" })
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect();
    rejected(
        &t.replace(M_P, &format!("mass_matrix = [{}]", seven.join(", "))),
        &["primary.mass_matrix", "1 to 6 joints"],
    );
    rejected(
        &t.replace("mass_matrix_scale = 1e-7", "mass_matrix_scale = -1"),
        &["primary.mass_matrix_scale"],
    );
}

#[test]
fn bad_motors_are_rejected() {
    let t = paper_text();
    rejected(
        &t.replace(
            "input_inertia = [1e-5, 1e-5, 1e-5, 1e-5]",
            "input_inertia = [1e-5, 1e-5, 1e-5]",
        ),
        &["motors.input_inertia", "expected 4"],
    );
    rejected(
        &t.replace(
            "input_inertia = [1e-5, 1e-5, 1e-5, 1e-5]",
            "input_inertia = [1e-5, 0.0, 1e-5, 1e-5]",
        ),
        &["motors.input_inertia", "positive"],
    );
    rejected(
        &t.replace(
            "input_inertia = [1e-5, 1e-5, 1e-5, 1e-5]",
            "input_inertia = [1e-5, nan, 1e-5, 1e-5]",
        ),
        &["motors.input_inertia"],
    );
    rejected(
        &t.replace("direction = [1, 1, -1, 1]", "direction = [1, 1, -1]"),
        &["motors.direction", "expected 4"],
    );
    rejected(
        &t.replace("direction = [1, 1, -1, 1]", "direction = [1, 0, -1, 1]"),
        &["motors.direction", "+1 or -1"],
    );
}

#[test]
fn bad_design_choices_are_rejected() {
    let t = paper_text();
    rejected(
        &t.replace("structure = \"g^2s^2-7\"", "structure = \"g^9-1\""),
        &[
            "design.structure",
            "unknown structure label",
            "rbr structures --dof 3",
        ],
    );
    // g^2s^2-5 has no line driving joints 1 and 3, but M_p(1,3) != 0.
    rejected(
        &t.replace("structure = \"g^2s^2-7\"", "structure = \"g^2s^2-5\""),
        &["design.structure", "Axiom 1", "--zero 2,3"],
    );
    rejected(
        &t.replace("share_ratio = 1.0", "share_ratio = 20.0"),
        &["design.free", "8.87"],
    );
    rejected(
        &t.replace("structure = \"g^2s^2-7\"", ""),
        &["design.free", "without a structure"],
    );
    rejected(
        &t.replace("share_ratio = 1.0", "share_ratio = -1.0"),
        &["design.free[0]", "positive"],
    );
    rejected(
        &t.replace("joint = 3, line = 3", "joint = 4, line = 3"),
        &["design.free[0]", "joint 4"],
    );
    rejected(
        &t.replace("joint = 3, line = 3", "joint = 3, line = 2"),
        &["structural zero"],
    );
}

#[test]
fn malformed_and_missing_files_are_rejected() {
    let t = paper_text();
    rejected(
        &t.replace("[motors]", "[motors"),
        &["malformed model file", "line"],
    );
    rejected(
        &t.replace("[motors]", "[motors]\ntorque = 3"),
        &["malformed model file", "torque"],
    );
    rejected(
        &t.replace("name = \"chen-yao-3dof-mp\"", ""),
        &["malformed model file", "name"],
    );
    let missing = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/no-such-model.toml");
    let o = rbr(&["design", missing.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no-such-model.toml") && stderr(&o).contains("cannot read"));
}

#[test]
fn bad_command_line_arguments_exit_2() {
    for args in [
        vec!["structures", "--dof", "7"],
        vec!["structures", "--dof", "0"],
        vec!["structures", "--dof", "3", "--zero", "2,2"],
        vec!["structures", "--dof", "3", "--zero", "1;3"],
        vec!["structures", "--dof", "3", "--zero", "1,4"],
        vec!["structures", "--dof", "4", "--table"],
        vec!["frobnicate"],
    ] {
        let o = rbr(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).is_empty());
    }
}

const PAPER_URDF_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/chen-yao-3dof.toml");

fn verdicts(o: &Output) -> Vec<serde_json::Value> {
    let v: serde_json::Value = serde_json::from_str(&stdout(o)).expect("JSON verification");
    let list = v["verdicts"].as_array().expect("an array").clone();
    for x in &list {
        assert!(x["name"].is_string(), "{x}");
        assert!(
            ["holds", "fails", "not_applicable"].contains(&x["state"].as_str().unwrap()),
            "{x}"
        );
        assert!(x["bound"].is_number(), "{x}");
        assert_eq!(
            x["state"] == "not_applicable",
            !x["reason"].as_str().unwrap().is_empty(),
            "a verdict is not applicable exactly when it gives its reason: {x}"
        );
    }
    list
}

fn verdict<'a>(list: &'a [serde_json::Value], name: &str) -> &'a serde_json::Value {
    list.iter()
        .find(|x| x["name"] == name)
        .unwrap_or_else(|| panic!("no verdict {name}"))
}

/// Exit 1 when a required verdict fails, else 3 when a required one is not applicable, else 0.
fn exits_by_the_verdicts(o: &Output, list: &[serde_json::Value]) {
    let required = |state: &str| {
        list.iter()
            .any(|x| x["state"] == state && x["required"] == true)
    };
    assert_eq!(
        o.status.code(),
        Some(if required("fails") {
            1
        } else if required("not_applicable") {
            3
        } else {
            0
        }),
        "{}",
        stderr(o)
    );
}

#[test]
fn verify_runs_every_scenario_and_exits_by_the_verdicts() {
    // The paper's model: every verdict present with its figure; the physics ones hold (no
    // contact lost, the baseline's lost, A and the accelerations within 1 %); the exit status
    // follows the verdicts; the logs of every scenario's runs are left behind.
    let dir = common::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let o = rbr(&[
        "verify",
        PAPER_URDF_MODEL,
        "--json",
        "--log-dir",
        logs.to_str().unwrap(),
    ]);
    let list = verdicts(&o);
    eprintln!("{}", stderr(&o));
    assert_eq!(list.len(), rbr::verify::KINDS.len());
    for name in rbr::verify::KINDS.map(|k| k.name) {
        eprintln!("{}", verdict(&list, name));
    }
    for name in [
        "backlash-free",
        "baseline loses contact",
        "backlash cost removed",
        "structure matrix",
        "acceleration",
    ] {
        let v = verdict(&list, name);
        assert_eq!(v["state"], "holds", "{name}: {v}");
    }
    assert_eq!(verdict(&list, "backlash-free")["figure"], 0.0);
    exits_by_the_verdicts(&o, &list);
    assert!(stderr(&o).contains("dt "), "progress shows the time step");
    let mut runs = vec!["reversal".to_string(), "conventional".to_string()];
    for k in 1..=4 {
        for s in ["failure", "accel", "structure"] {
            runs.push(format!("{s}-motor{k}"));
        }
    }
    let exts: &[&str] = if cfg!(feature = "rerun") {
        &["mcap", "rrd", "png"]
    } else {
        &["mcap", "png"]
    };
    for run in &runs {
        for ext in exts {
            let f = logs.join(format!("chen-yao-3dof/{run}.{ext}"));
            assert!(f.is_file(), "{} written", f.display());
            assert!(
                stderr(&o).contains(&f.display().to_string()),
                "listed: {}",
                f.display()
            );
        }
    }
}

const DOUBLE_PENDULUM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/double-pendulum.toml");

/// `rbr verify MODEL --inject FAULT --json --no-log`: the verdicts and the run's figures.
fn injected(model: &str, fault: &str) -> (Output, Vec<serde_json::Value>) {
    let o = rbr(&["verify", model, "--inject", fault, "--json", "--no-log"]);
    let list = verdicts(&o);
    exits_by_the_verdicts(&o, &list);
    (o, list)
}

#[test]
fn negative_controls_make_the_verdicts_fail() {
    // On the paper's model and on a third-party arm: a motor pushing the other way and a
    // missing preload must make backlash-free fail with contact losses counted; no backlash
    // must make the baseline stop losing contact. Each such run exits 1.
    for model in [PAPER_URDF_MODEL, DOUBLE_PENDULUM] {
        for fault in ["motor-direction:2", "no-preload"] {
            let (o, list) = injected(model, fault);
            let v = verdict(&list, "backlash-free");
            assert_eq!(v["state"], "fails", "{model} {fault}: {v}");
            assert!(v["figure"].as_f64().unwrap() >= 1.0, "{v}");
            let json: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
            let losses: u64 = json["tracking"]["reversal"]["contact_losses"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap())
                .sum();
            assert!(losses > 0, "{model} {fault}: contact losses counted");
            assert_eq!(o.status.code(), Some(1));
        }
        let (o, list) = injected(model, "backlash:0");
        let v = verdict(&list, "baseline loses contact");
        assert_eq!(v["state"], "fails", "{model} backlash:0: {v}");
        assert_eq!(v["figure"], 0.0);
        assert_eq!(o.status.code(), Some(1));
    }
}

#[test]
fn the_preload_search_brackets_the_preload_reversal_needs() {
    // `rbr verify` reports the smallest fraction of the designed preload at which reversal
    // stayed backlash-free and the largest below it at which it did not, within the
    // search's resolution 2^(1/9). On two arms whose threshold lies inside the search, the
    // emitted mechanism with its preload scaled (`--inject preload:X`) loses contact in
    // reversal a tenth below the bracket and holds a tenth above it.
    let planar = concat!(env!("CARGO_MANIFEST_DIR"), "/models/planar-2dof.toml");
    for model in [DOUBLE_PENDULUM, planar] {
        let o = rbr(&["verify", model, "--json", "--no-log"]);
        let json: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        let t = &json["preload_threshold"];
        let holds = t["holds_at"].as_f64().expect("searched");
        let fails = t["fails_at"].as_f64().expect("a preload that fails");
        assert!(0.0 < fails && fails < holds && holds < 1.0, "{model}: {t}");
        assert!(
            holds / fails <= rbr::verify::PRELOAD_RESOLUTION * (1.0 + 1e-9),
            "{t}"
        );
        assert_eq!(t["monotone"], true, "{t}");
        let dir = common::tempdir().unwrap();
        let out = common::designed(dir.path(), "design", std::path::Path::new(model));
        let reversal = |x: f64| {
            let o = rbr(&[
                "simulate",
                out.to_str().unwrap(),
                "--scenario",
                "reversal",
                "--inject",
                &format!("preload:{x}"),
                "--json",
                "--no-log",
            ]);
            let list = verdicts(&o);
            exits_by_the_verdicts(&o, &list);
            verdict(&list, "backlash-free")["state"].clone()
        };
        assert_eq!(reversal(0.9 * fails), "fails", "{model} below {fails}");
        assert_eq!(reversal(1.1 * holds), "holds", "{model} above {holds}");
    }
}

#[test]
fn the_backlash_cost_verdict_measures_the_share_of_backlash_the_rbr_drive_removes() {
    // Its figure is (E_conv - E_rbr) / (E_conv - E_0) from the three runs' largest errors,
    // the conventional drive rerun without backlash for E_0. On the double pendulum the RBR
    // drive tracks worse than the conventional one: the share is negative and fails. The
    // run without backlash is the conventional run of `--inject backlash:0` (the plant
    // changed another way: there by the fault, here mesh by mesh); there backlash costs
    // nothing, nothing is rerun, and the verdict is not applicable (the run exits 1: its
    // baseline loses no contact).
    let o = rbr(&["verify", DOUBLE_PENDULUM, "--json", "--no-log"]);
    let list = verdicts(&o);
    let v = verdict(&list, "backlash cost removed");
    let json: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let error = |run: &str| json["tracking"][run]["max_error"].as_f64().expect(run);
    let (with, without, rbr_error) = (
        error("conventional"),
        error("conventional_without_backlash"),
        error("reversal"),
    );
    assert!(without < 0.9 * with, "{without} vs {with}");
    let share = (with - rbr_error) / (with - without);
    assert!((v["figure"].as_f64().unwrap() - share).abs() < 1e-12, "{v}");
    assert!(share < 0.0 && v["state"] == "fails", "{v}");
    let detail = v["detail"].as_str().unwrap();
    assert!(
        detail.contains(&format!(
            "backlash makes {:.0} % of it",
            100.0 * (1.0 - without / with)
        )) && detail.contains(&format!("E_rbr / E_0: {:.2} x", rbr_error / without)),
        "{v}"
    );
    assert!(
        json["explanation"].is_null(),
        "a plain verify explains nothing"
    );
    let (o, list) = injected(DOUBLE_PENDULUM, "backlash:0");
    let json: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let removed = json["tracking"]["conventional"]["max_error"]
        .as_f64()
        .unwrap();
    assert!(
        (removed - without).abs() <= 1e-9 * without,
        "{removed} vs {without}"
    );
    assert!(json["tracking"]["conventional_without_backlash"].is_null());
    let v = verdict(&list, "backlash cost removed");
    assert_eq!(v["state"], "not_applicable", "{v}");
    assert!(
        v["reason"]
            .as_str()
            .unwrap()
            .contains("backlash makes 0.0 %"),
        "{v}"
    );
}

#[test]
fn explain_reruns_reversal_with_one_change_at_a_time() {
    // `--explain` on two models: three reruns of reversal, each with its figures. Scaling
    // every mesh's stiffness by 100 scales the stiffness matrix alone, so every mesh mode
    // of the rigid-mesh drive is exactly 10 x the verified one's; the constant multiplier
    // and the light extra line change the run (their errors differ from the verified
    // one's); the share of the gap each closes follows from the errors.
    for model in [PAPER_URDF_MODEL, DOUBLE_PENDULUM] {
        let o = rbr(&["verify", model, "--explain", "--json", "--no-log"]);
        let json: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        let e = &json["explanation"];
        let ablations = e["ablations"].as_array().expect("ablations");
        assert_eq!(ablations.len(), 3, "{e}");
        let (rbr_error, clean) = (
            e["rbr_error"].as_f64().unwrap(),
            e["without_backlash_error"].as_f64().unwrap(),
        );
        let tracking = &json["tracking"];
        assert_eq!(
            rbr_error,
            tracking["reversal"]["max_error"].as_f64().unwrap()
        );
        assert_eq!(
            clean,
            tracking["conventional_without_backlash"]["max_error"]
                .as_f64()
                .unwrap()
        );
        let (lowest, dt) = (
            json["modes"]["lowest"].as_f64().unwrap(),
            json["dt"].as_f64().unwrap(),
        );
        let rigid = &ablations[0];
        assert!(
            rigid["change"]
                .as_str()
                .unwrap()
                .starts_with("rigid meshes")
        );
        let ratio = rigid["lowest_mode_hz"].as_f64().unwrap() / lowest;
        assert!(
            (ratio - rbr::verify::STIFFER.sqrt()).abs() < 1e-6,
            "{model}: {ratio}"
        );
        // The constant multiplier changes the controller alone: same drive, same step, the
        // multiplier the reversal plan's rigid preview reports.
        let constant = &ablations[1];
        assert_eq!(constant["dt"].as_f64(), Some(dt), "{constant}");
        assert_eq!(
            constant["lowest_mode_hz"].as_f64(),
            Some(lowest),
            "{constant}"
        );
        let held = tracking["plan"]["preview"]["multiplier_max"]
            .as_f64()
            .unwrap();
        assert!(
            constant["change"]
                .as_str()
                .unwrap()
                .contains(&format!("held at {held:.4} N m")),
            "{constant}"
        );
        for a in ablations {
            let error = a["run"]["max_error"].as_f64().unwrap();
            assert!(a["run"]["stopped"].is_null(), "{a}");
            assert!(error.is_finite() && error > 0.0, "{a}");
            assert!((error - rbr_error).abs() > 1e-3 * rbr_error, "{model}: {a}");
            if rbr_error > clean {
                let closed = (rbr_error - error) / (rbr_error - clean);
                assert!(
                    (a["gap_closed"].as_f64().unwrap() - closed).abs() < 1e-12,
                    "{a}"
                );
            } else {
                assert!(a["gap_closed"].is_null(), "{a}");
            }
        }
        // The conventional drive without backlash rerun rigid too: its modes 10 x those of
        // the conventional run, and the rigid RBR drive's error set against it.
        let conventional = &e["rigid_without_backlash"];
        assert!(conventional["run"]["stopped"].is_null(), "{conventional}");
        assert!(conventional["gap_closed"].is_null(), "{conventional}");
        let cost = rigid["run"]["max_error"].as_f64().unwrap()
            / conventional["run"]["max_error"].as_f64().unwrap();
        assert!(
            (e["rigid_cost"].as_f64().unwrap() - cost).abs() < 1e-12 * cost,
            "{e}"
        );
        assert!(
            conventional["run"]["max_error"].as_f64().unwrap() < clean,
            "{model}: rigid meshes track better than compliant ones: {conventional}"
        );
    }
}

#[test]
fn bad_faults_are_refused_with_exit_2() {
    for (fault, expect) in [
        ("motor-direction:9", "motors 1 to 4"),
        ("motor-direction:x", "not a motor number"),
        ("backlash:-1", "at least 0"),
        ("preload:x", "not a number"),
        ("preload:-0.5", "at least 0"),
        ("sideways", "unknown fault"),
    ] {
        let o = rbr(&["verify", PAPER_URDF_MODEL, "--inject", fault, "--no-log"]);
        assert_eq!(o.status.code(), Some(2), "{fault}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(expect) && stderr(&o).contains("--inject"),
            "{fault}: {}",
            stderr(&o)
        );
    }
}

#[test]
fn simulate_reads_an_emitted_mechanism_and_runs_one_scenario() {
    let dir = common::tempdir().unwrap();
    let out = common::paper_mechanism(dir.path());
    let o = rbr(&[
        "simulate",
        out.to_str().unwrap(),
        "--scenario",
        "reversal",
        "--json",
        "--no-log",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let list = verdicts(&o);
    assert_eq!(verdict(&list, "backlash-free")["state"], "holds");
    // The trajectory's torque use is a condition of the run, reported with it.
    let json: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let peak = json["reversal"]["preview"]["peak_command"]
        .as_f64()
        .unwrap();
    assert!((peak - rbr::verify::REVERSAL_TORQUE).abs() < 0.01, "{peak}");
    // Each run reports its time step, steps, simulated and wall time.
    let timing = &json["tracking"]["reversal"]["timing"];
    let (dt, steps) = (
        timing["dt_s"].as_f64().unwrap(),
        timing["steps"].as_f64().unwrap(),
    );
    assert!(dt > 0.0 && steps > 1000.0, "{timing}");
    assert!((timing["simulated_s"].as_f64().unwrap() - dt * steps).abs() < 1e-9 * steps);
    assert!(timing["wall_s"].as_f64().unwrap() > 0.0, "{timing}");
    // The URDF file itself works too; an unknown scenario is refused by the parser.
    let urdf = out.join("mechanism.urdf");
    let o = rbr(&["simulate", urdf.to_str().unwrap(), "--scenario", "sideways"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("reversal"), "{}", stderr(&o));
}

#[test]
fn simulate_rejects_bad_mechanism_files_with_exit_2() {
    let dir = common::tempdir().unwrap();
    let out = common::paper_mechanism(dir.path());
    let text = std::fs::read_to_string(out.join("mechanism.urdf")).unwrap();
    // A mesh naming a missing link, a non-positive stiffness.
    let first_mesh = |attribute: &str, value: &str| {
        let mesh = text.find("<rbr:mesh").unwrap();
        let key = format!("{attribute}=\"");
        let start = text[mesh..].find(&key).unwrap() + mesh + key.len();
        let end = text[start..].find('"').unwrap() + start;
        format!("{}{value}{}", &text[..start], &text[end..])
    };
    let missing = first_mesh("carrier", "nowhere");
    let soft = first_mesh("stiffness", "-1");
    for (bad, expect) in [(missing, "nowhere"), (soft, "stiffness")] {
        let f = dir.path().join("bad.urdf");
        std::fs::write(&f, bad).unwrap();
        let o = rbr(&[
            "simulate",
            f.to_str().unwrap(),
            "--scenario",
            "accel",
            "--no-log",
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(
            stderr(&o).contains(expect) && stderr(&o).contains("bad.urdf"),
            "{}",
            stderr(&o)
        );
    }
    let o = rbr(&[
        "simulate",
        dir.path().join("absent").to_str().unwrap(),
        "--scenario",
        "accel",
        "--no-log",
    ]);
    assert_eq!(o.status.code(), Some(2));
    // A `conventional.urdf` beside the mechanism that is not it with one line left out
    // (here the RBR train itself, every line kept), or no mechanism file at all, is
    // refused, naming that file, what is wrong and the way out.
    for (bad, expect) in [
        (
            text.as_str(),
            "every transmission line of it but one, and it leaves out lines []",
        ),
        ("<robot", "the conventional baseline beside the mechanism"),
    ] {
        std::fs::write(out.join("conventional.urdf"), bad).unwrap();
        let o = rbr(&[
            "simulate",
            out.to_str().unwrap(),
            "--scenario",
            "accel",
            "--no-log",
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let err = stderr(&o);
        assert!(
            err.contains("conventional.urdf")
                && err.contains(expect)
                && err.contains("rbr design -o"),
            "{err}"
        );
    }
}

#[test]
fn simulate_judges_against_the_baseline_beside_the_mechanism() {
    // `rbr design -o` writes the conventional baseline with its own match; `simulate`
    // judges against it, and against the mechanism's own train with a line left out once
    // it is gone: the conventional run then differs. The failures' bounds are the RBR
    // drive's remaining lines at its own ratios either way.
    let dir = common::tempdir().unwrap();
    let out = common::paper_mechanism(dir.path());
    let run = || {
        let o = rbr(&[
            "simulate",
            out.to_str().unwrap(),
            "--scenario",
            "failure",
            "--json",
            "--no-log",
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        j["tracking"].clone()
    };
    let own = run();
    assert!(
        own["baseline_ratios"]
            .as_str()
            .unwrap()
            .contains("conventional.urdf"),
        "{}",
        own["baseline_ratios"]
    );
    std::fs::remove_file(out.join("conventional.urdf")).unwrap();
    let rbr_ratios = run();
    assert_eq!(rbr_ratios["baseline_ratios"], "the RBR drive's ratios");
    assert_eq!(own["removed_line"], rbr_ratios["removed_line"]);
    let error = |t: &serde_json::Value| t["conventional"]["max_error"].as_f64().unwrap();
    eprintln!(
        "conventional largest error: own match {:.4e}, RBR ratios {:.4e} rad",
        error(&own),
        error(&rbr_ratios)
    );
    assert!((error(&own) - error(&rbr_ratios)).abs() > 1e-3 * error(&own));
    let bounds = |t: &serde_json::Value| -> Vec<f64> {
        t["failure_baselines"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["max_error"].as_f64().unwrap())
            .collect()
    };
    // Equal: with its own ratios the baseline's run is not taken for its motor's bound.
    assert_eq!(bounds(&own), bounds(&rbr_ratios));
}

#[test]
fn the_realistic_plant_changes_the_runs_and_is_reported() {
    // The same mechanism and trajectory on the ideal and the realistic plant: friction,
    // encoders, latency and a 5 % heavier plant must make the tracking error larger, and
    // the report states the profile.
    let dir = common::tempdir().unwrap();
    let out = common::paper_mechanism(dir.path());
    let run = |plant: &str| {
        let o = rbr(&[
            "simulate",
            out.to_str().unwrap(),
            "--scenario",
            "reversal",
            "--plant",
            plant,
            "--json",
            "--no-log",
        ]);
        let json: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("JSON");
        (o, json)
    };
    let (_, ideal) = run("ideal");
    let (o, real) = run("realistic");
    let error = |j: &serde_json::Value| j["tracking"]["reversal"]["max_error"].as_f64().unwrap();
    assert!(
        error(&real) > 1.2 * error(&ideal),
        "realistic {} vs ideal {}",
        error(&real),
        error(&ideal)
    );
    assert_eq!(real["plant"]["latency"], 1);
    assert_eq!(real["plant"]["inertia_error"], 0.05);
    assert_eq!(ideal["plant"]["latency"], 0);
    let list = verdicts(&o);
    exits_by_the_verdicts(&o, &list);
    let text = rbr(&[
        "simulate",
        out.to_str().unwrap(),
        "--scenario",
        "reversal",
        "--plant",
        "realistic",
        "--no-log",
    ]);
    assert!(
        stdout(&text).contains("plant (--plant realistic"),
        "{}",
        stdout(&text)
    );
}

/// A reader that closes the pipe early (`rbr … | head -1`) ends rbr quietly: no panic on
/// the broken pipe, and the exit is the closed pipe's (SIGPIPE), not a crash's.
#[test]
fn a_closed_pipe_ends_rbr_quietly() {
    use std::io::Read;
    use std::os::unix::process::ExitStatusExt;
    let mut child = Command::new(RBR)
        .args(["structures", "--dof", "6"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run rbr");
    let mut first = [0u8; 16];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    // Dropping our end closes the pipe while rbr is still printing.
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert!(
        !err.contains("panicked") && !err.contains("Broken pipe"),
        "{err}"
    );
    assert!(
        out.status.success() || out.status.signal() == Some(libc::SIGPIPE),
        "{:?}",
        out.status
    );
}

/// The paper's model (with its URDF) plus `extra`, written into a fresh directory.
fn paper_urdf_model_with(extra: &str) -> (common::TempDir, PathBuf) {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/arms/chen-yao-3dof.urdf");
    let text = std::fs::read_to_string(PAPER_URDF_MODEL)
        .unwrap()
        .replace("\"../arms/chen-yao-3dof.urdf\"", &format!("{urdf:?}"));
    model_file(&format!("{text}\n{extra}\n"))
}

#[test]
fn a_bad_verify_policy_exits_2_naming_the_field_before_any_run() {
    for (policy, needles) in [
        (
            "[verify]\nrequire = [\"backlash-free\", \"speed\"]",
            &["verify.require[1]", "unknown verdict `speed`", "fail-safe"][..],
        ),
        (
            "[verify]\nreport = [\"fail-safe\", \"fail-safe\"]",
            &["verify.report[1]", "listed twice"],
        ),
        (
            "[verify]\nrequire = [\"capacity\"]\nreport = [\"capacity\"]",
            &["verify.report", "both required and reported"],
        ),
        (
            "[verify]\nbound = { fail-safe = \"3 %\" }",
            &["verify.bound.fail-safe", "a ratio", "the unit `%`"],
        ),
        (
            "[verify]\nbound = { structure-matrix = \"2 x\" }",
            &["verify.bound.structure-matrix", "a deviation in %"],
        ),
        (
            "[verify]\nbound = { acceleration = 0.02 }",
            &["verify.bound.acceleration", "with its unit", "\"1 %\""],
        ),
        (
            "[verify]\nbound = { backlash-free = \"1 x\" }",
            &["verify.bound.backlash-free", "the claim itself", "report"],
        ),
        (
            "[verify]\nbound = { backlash-cost = \"-2 %\" }",
            &["verify.bound.backlash-cost", "positive"],
        ),
        (
            "[verify]\nbound = { backlash-cost = \"2 x\" }",
            &["verify.bound.backlash-cost", "a share in %", "\"80 %\""],
        ),
        (
            "[verify]\nbound = { speed = \"2 x\" }",
            &["verify.bound.speed", "unknown verdict"],
        ),
        ("[verify]\ngate = [\"fail-safe\"]", &["gate"]),
        (
            "[verify]\nrequire = []",
            &["verify.require", "lists no verdict"],
        ),
    ] {
        let (dir, path) = paper_urdf_model_with(policy);
        let logs = dir.path().join("logs");
        let o = rbr(&[
            "verify",
            path.to_str().unwrap(),
            "--log-dir",
            logs.to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{policy}: {err}");
        assert!(
            err.contains(path.to_str().unwrap()),
            "names the file: {err}"
        );
        for n in needles {
            assert!(err.contains(n), "{policy}: `{n}` not in: {err}");
        }
        assert!(stdout(&o).is_empty(), "{policy}: {}", stdout(&o));
        assert!(!logs.exists(), "{policy}: no run, no logs");
        // `rbr design` reads the same model and refuses it the same way, writing nothing.
        let out = dir.path().join("out");
        let o = rbr(&[
            "design",
            path.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{policy}: {}", stderr(&o));
        assert!(stderr(&o).contains(needles[0]), "{policy}: {}", stderr(&o));
        assert!(!out.exists(), "{policy}: nothing written");
    }
}

#[test]
fn a_verify_policy_chooses_what_gates_and_the_bounds() {
    // Without backlash the baseline cannot lose contact: it fails and the run exits 1 under
    // the default policy (`negative_controls_make_the_verdicts_fail`). Reported, it is shown
    // failing and no longer gates; with no backlash to remove the backlash cost and the
    // locked-input backlash are not applicable, which would exit 3, so they are reported
    // too, the backlash cost's bound set; fail-safe,
    // which fails at its default bound here (the error is no longer backlash), holds at a
    // bound any finite figure meets: 1e6 x.
    let loose = "[verify]\nreport = [\"baseline\", \"backlash-cost\", \"locked-backlash\"]\n\
                 bound = { backlash-cost = \"50 %\", fail-safe = \"1e6 x\", structure-matrix = \"2 %\" }";
    let (_dir, path) = paper_urdf_model_with(loose);
    let path = path.to_str().unwrap();
    let o = rbr(&[
        "verify",
        path,
        "--inject",
        "backlash:0",
        "--json",
        "--no-log",
    ]);
    let list = verdicts(&o);
    exits_by_the_verdicts(&o, &list);
    let baseline = verdict(&list, "baseline loses contact");
    assert_eq!(baseline["state"], "fails", "{baseline}");
    assert_eq!(baseline["required"], false, "{baseline}");
    assert_eq!(baseline["id"], "baseline");
    let cost = verdict(&list, "backlash cost removed");
    assert_eq!(
        (cost["bound"].as_f64(), &cost["state"], &cost["required"]),
        (Some(0.5), &"not_applicable".into(), &false.into()),
        "{cost}"
    );
    let locked = verdict(&list, "locked-input backlash");
    assert_eq!(locked["state"], "not_applicable", "{locked}");
    let safe = verdict(&list, "fail-safe");
    assert_eq!(
        (safe["bound"].as_f64(), &safe["state"]),
        (Some(1e6), &"holds".into()),
        "{safe}"
    );
    assert_eq!(
        verdict(&list, "structure matrix")["bound"].as_f64(),
        Some(0.02)
    );
    for x in &list {
        assert_eq!(
            x["required"],
            !["baseline", "backlash-cost", "locked-backlash"].contains(&x["id"].as_str().unwrap()),
            "{x}"
        );
    }
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // The same policy gating the baseline: exit 1, and the text table says which gate.
    let (_dir, strict) = paper_urdf_model_with("[verify]\nrequire = [\"baseline\"]");
    let o = rbr(&[
        "verify",
        strict.to_str().unwrap(),
        "--inject",
        "backlash:0",
        "--no-log",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let text = stdout(&o);
    let row = |name: &str| {
        text.lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no row {name} in:\n{text}"))
            .to_string()
    };
    assert!(
        row("baseline loses contact").ends_with("required"),
        "{text}"
    );
    assert!(row("fail-safe").ends_with("reported"), "{text}");
    assert!(
        stderr(&o).contains("verdicts failing: baseline loses contact"),
        "{}",
        stderr(&o)
    );
    assert!(
        !stderr(&o).contains("fail-safe"),
        "a reported verdict does not gate: {}",
        stderr(&o)
    );
}

#[test]
fn progress_is_a_bar_on_a_terminal_and_timestamped_lines_off_it() {
    let dir = common::tempdir().unwrap();
    let mech = common::paper_mechanism(dir.path());
    let mech = mech.to_str().unwrap();
    let args = ["simulate", mech, "--scenario", "reversal", "--no-log"];
    // Off a terminal (this test's pipes): each phase as a line with the wall time, no bar
    // (and, with the periodic share of the steps put off, nothing else).
    let o = Command::new(RBR)
        .args(args)
        .env("RBR_PROGRESS_EVERY", "1e6")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let err = stderr(&o);
    let phases: Vec<&str> = err.lines().filter(|l| l.starts_with('[')).collect();
    assert!(
        phases
            .iter()
            .any(|l| l.contains(" s] reversal: 0.850 s simulated")),
        "{err}"
    );
    assert!(!err.contains("steps planned"), "no bar in a log: {err}");
    // A stage longer than `RBR_PROGRESS_EVERY` seconds adds the share of the steps taken.
    let o = Command::new(RBR)
        .args(args)
        .env("RBR_PROGRESS_EVERY", "0.1")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let shares: Vec<f64> = stderr(&o)
        .lines()
        .filter_map(|l| {
            l.split("] ")
                .nth(1)?
                .strip_suffix(" % of the steps planned")
        })
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(shares.len() >= 2, "{}", stderr(&o));
    assert!(
        shares.windows(2).all(|w| w[0] <= w[1]) && shares.iter().all(|&x| x <= 100.0),
        "{shares:?}"
    );
    // On a terminal (a pseudo-terminal from util-linux's `script`): the bar as well.
    let in_terminal = |command: &str| {
        Command::new("script")
            .args(["-q", "-e", "-c", command, "/dev/null"])
            .output()
    };
    if !in_terminal("true").is_ok_and(|o| o.status.success()) {
        eprintln!("no pseudo-terminal from `script` here: skipping the terminal half");
        return;
    }
    let quoted: Vec<String> = std::iter::once(RBR)
        .chain(args)
        .map(|a| format!("'{}'", a.replace('\'', "'\\''")))
        .collect();
    let script = in_terminal(&quoted.join(" ")).expect("script");
    let screen = stdout(&script);
    assert_eq!(script.status.code(), Some(0), "{screen}");
    assert!(
        screen.contains("% of the steps planned") && screen.contains(" left: "),
        "{screen}"
    );
}

#[test]
fn a_required_verdict_not_shown_exits_3_with_its_reason_last() {
    // The double pendulum's joints confined to ±0.1 mrad about the design posture: the
    // reversal's swings cannot turn gravity's torque round, so backlash-free is not shown.
    let dir = common::tempdir().unwrap();
    let out = dir.path().join("dp");
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/double-pendulum.toml");
    let o = rbr(&["design", model, "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // Its two joints are written unlimited (lower = upper = 0), in chain order; the
    // conventional baseline beside it holds the same arm.
    for file in ["mechanism.urdf", "conventional.urdf"] {
        let urdf = out.join(file);
        let text = std::fs::read_to_string(&urdf).unwrap();
        let confined = text
            .replacen(
                "lower=\"0.0\" upper=\"0.0\"",
                "lower=\"0.2999\" upper=\"0.3001\"",
                1,
            )
            .replacen(
                "lower=\"0.0\" upper=\"0.0\"",
                "lower=\"0.5999\" upper=\"0.6001\"",
                1,
            );
        assert_ne!(confined, text, "the joints as emitted");
        std::fs::write(&urdf, confined).unwrap();
    }
    let args = [
        "simulate",
        out.to_str().unwrap(),
        "--scenario",
        "reversal",
        "--no-log",
    ];
    let o = rbr(&[&args[..], &["--json"]].concat());
    let list = verdicts(&o);
    assert_eq!(verdict(&list, "backlash-free")["state"], "not_applicable");
    exits_by_the_verdicts(&o, &list);
    assert_eq!(o.status.code(), Some(3));
    let err = stderr(&o);
    let last = err.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("required verdicts not shown (not applicable): backlash-free [backlash-free]: the joint torques reversed"),
        "{err}"
    );
    // The paper's mechanism shows it: exit 0 (`progress_is_a_bar_…` runs the same scenario).
}
