//! Run logs: complete, deterministic, decoded by the real tools (the PyPI mcap reader with
//! ROS 2 support and the rerun command line, installed by .ci/run).

use rbr::logs::{LogBook, LogConfig};
use rbr::sim::{self, Allocation, Conditions, Prepared, Sinusoid};
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

fn rbr(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rbr"))
        .args(args)
        .output()
        .unwrap()
}

/// `rbr simulate MECH --scenario SCENARIO --log-dir LOGS`.
fn simulate_logged(mech: &Path, scenario: &str, logs: &Path) -> std::process::Output {
    rbr(&[
        "simulate",
        mech.to_str().unwrap(),
        "--scenario",
        scenario,
        "--log-dir",
        logs.to_str().unwrap(),
    ])
}

/// The interpreter of the venv .ci/run makes, and the rerun CLI next to it.
fn tools() -> Option<(PathBuf, PathBuf)> {
    let Some(python) = std::env::var_os("RBR_PYTHON") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set RBR_PYTHON (see .ci/run)"
        );
        eprintln!("RBR_PYTHON not set: skipping the check with the real tools (run .ci/run)");
        return None;
    };
    let python = PathBuf::from(python);
    let rerun = python.with_file_name("rerun");
    assert!(rerun.is_file(), "no rerun CLI at {}", rerun.display());
    Some((python, rerun))
}

#[test]
fn reversal_logs_decode_semantically_with_the_real_tools() {
    // What a user replays: every message decodes as its ROS 2 type; tf carries every link
    // and gear; the joint states at t = 0 are the design posture; no logged mesh state is in
    // its backlash band (RBR); rerun converts the MCAP into Transform3D and Scalars, and
    // rbr's own .rrd verifies and draws every gear.
    let dir = common::tempdir().unwrap();
    let mech_dir = common::paper_mechanism(dir.path());
    let logs = dir.path().join("logs");
    let o = simulate_logged(&mech_dir, "reversal", &logs);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let run_dir = logs.join("chen-yao-3dof");
    for ext in ["mcap", "png"] {
        let f = run_dir.join(format!("reversal.{ext}"));
        assert!(f.is_file(), "{} written", f.display());
        assert!(
            stdout.contains(&f.display().to_string()),
            "the report names {}",
            f.display()
        );
    }
    let rrd = run_dir.join("reversal.rrd");
    assert_eq!(rrd.is_file(), cfg!(feature = "rerun"));
    assert!(
        std::fs::read_dir(&run_dir).unwrap().all(|e| !e
            .unwrap()
            .path()
            .to_string_lossy()
            .contains("partial")),
        "no partial files left"
    );
    let png = std::fs::read(run_dir.join("reversal.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let Some((python, rerun)) = tools() else {
        return;
    };
    let mech = rbr::train::mechanism::load(&mech_dir.join("mechanism.urdf")).unwrap();
    let t = &mech.train;
    let expect = serde_json::json!({
        "mcap": run_dir.join("reversal.mcap"),
        "rrd": cfg!(feature = "rerun").then_some(rrd),
        "posture": mech.posture,
        "joints": mech.arm.joints.iter().map(|j| &j.name).collect::<Vec<_>>(),
        "links": mech.arm.links.iter().map(|l| &l.name).collect::<Vec<_>>(),
        "free_gears": t.gears.iter().filter(|g| !g.fixed).map(|g| &g.name).collect::<Vec<_>>(),
        "fixed_gears": t.gears.iter().filter(|g| g.fixed).map(|g| &g.name).collect::<Vec<_>>(),
        "meshes": t.meshes.iter().map(|m| &m.name).collect::<Vec<_>>(),
        "motors": t.motors.iter().map(|m| &m.name).collect::<Vec<_>>(),
        "mesh_lines": t.meshes.iter().map(|m| m.line).collect::<Vec<_>>(),
        "run": "reversal",
        "backlash_free": true,
    });
    let expect_path = dir.path().join("expect.json");
    std::fs::write(&expect_path, expect.to_string()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/tools/check_logs.py");
    let o = Command::new(python)
        .arg(script)
        .arg(&expect_path)
        .arg(rerun)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    eprintln!("{out}{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "the real tools reject the logs:\n{out}");
    assert!(out.contains("ok: converted /tf is Transform3D"));
}

#[test]
fn identical_input_gives_byte_identical_mcap() {
    let dir = common::tempdir().unwrap();
    let mech_dir = common::paper_mechanism(dir.path());
    let mut files = Vec::new();
    for run in ["a", "b"] {
        let logs = dir.path().join(run);
        let o = simulate_logged(&mech_dir, "accel", &logs);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        files.push(std::fs::read(logs.join("chen-yao-3dof/accel-motor1.mcap")).unwrap());
    }
    assert!(files[0].len() > 1000);
    assert!(files[0] == files[1], "the MCAP files differ");
}

#[test]
fn an_unwritable_log_directory_is_refused_before_simulating() {
    let dir = common::tempdir().unwrap();
    let mech_dir = common::paper_mechanism(dir.path());
    // A regular file where the log directory should be.
    let blocker = dir.path().join("not-a-dir");
    std::fs::write(&blocker, b"").unwrap();
    let start = std::time::Instant::now();
    let o = simulate_logged(&mech_dir, "reversal", &blocker);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--log-dir") && err.contains("not-a-dir"),
        "{err}"
    );
    assert!(!err.contains("reversal:"), "no simulation started: {err}");
    assert!(start.elapsed().as_secs() < 5);
}

#[test]
fn a_diverging_run_leaves_complete_readable_logs() {
    // The run blows up (explicit meshes, one step per stiffest period); its log is still
    // closed properly:
    // the MCAP has its summary and the messages up to the divergence.
    let mech = common::mechanism("planar-2dof");
    let p = Prepared::new(
        &mech,
        &Conditions {
            mesh_scheme: rbr::sim::MeshScheme::Explicit,
            steps_per_period: 1.0,
            ..Conditions::default()
        },
    );
    let traj = Sinusoid {
        amplitude: vec![0.05, 0.05],
        frequency: vec![5.0, 6.0],
        ramp: 0.01,
    };
    let dir = common::tempdir().unwrap();
    let book = LogBook::new(
        &LogConfig {
            dir: dir.path().to_path_buf(),
            every: 1,
        },
        &mech.name,
    )
    .unwrap();
    let err = book
        .run("reversal", &mech, |observer| {
            let mut tracker = sim::Tracker::new(&p, traj, Allocation::Redundant);
            tracker.run(0.05, observer)
        })
        .unwrap_err();
    let written = book
        .finish(&|run: &str| {
            (
                serde_json::json!({ "run": run, "stopped": err.to_string() }).to_string(),
                "stopped".to_string(),
            )
        })
        .unwrap();
    let w = &written[0].1;
    assert!(w.samples > 0);
    let bytes = std::fs::read(&w.mcap).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let stats = summary.stats.expect("statistics");
    assert!(stats.message_count > 8 * w.samples as u64);
    let last = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap().log_time)
        .max()
        .unwrap();
    assert!(
        (last as f64 * 1e-9) <= err.time + 1e-9,
        "messages end at the divergence"
    );
}

#[test]
fn ctrl_c_stops_the_run_and_leaves_complete_logs() {
    let dir = common::tempdir().unwrap();
    let mech_dir = common::paper_mechanism(dir.path());
    let logs = dir.path().join("logs");
    let child = Command::new(env!("CARGO_BIN_EXE_rbr"))
        .args([
            "simulate",
            mech_dir.to_str().unwrap(),
            "--scenario",
            "failure",
            "--log-dir",
        ])
        .arg(&logs)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let run_dir = logs.join("chen-yao-3dof");
    // Interrupt once the run is under way (its partial MCAP exists).
    let start = std::time::Instant::now();
    while !run_dir.join("reversal.mcap.partial").exists() {
        assert!(start.elapsed().as_secs() < 30, "the run never started");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    // `failure` runs for several seconds (reversal, four failures, the baselines).
    std::thread::sleep(std::time::Duration::from_millis(300));
    let ok = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("interrupted at t = "), "{err}");
    let bytes = std::fs::read(run_dir.join("reversal.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert!(summary.stats.expect("statistics").message_count > 10);
    assert!(run_dir.join("reversal.png").is_file());
    assert!(!run_dir.join("reversal.mcap.partial").exists());
}

#[test]
fn each_run_log_gets_the_verdicts_drawn_from_that_run() {
    let v = |runs: &[&str]| rbr::verify::Verdict {
        id: "x".into(),
        name: "x".into(),
        required: true,
        state: rbr::verify::State::Holds,
        reason: String::new(),
        figure: 0.0,
        bound: 0.0,
        within_bound: true,
        detail: String::new(),
        runs: runs.iter().map(|r| r.to_string()).collect(),
        unit: "×".into(),
        meshes: vec![],
    };
    let fail_safe = v(&["failure"]);
    assert!(fail_safe.concerns("failure-motor2"));
    assert!(!fail_safe.concerns("reversal"));
    assert!(!fail_safe.concerns("failures"));
    let ratio = v(&["reversal", "conventional"]);
    assert!(ratio.concerns("reversal") && ratio.concerns("conventional"));
    assert!(!ratio.concerns("accel-motor1"));
}
