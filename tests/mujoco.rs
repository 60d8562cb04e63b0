//! A second engine: MuJoCo (PyPI `mujoco`, installed by .ci/run) reads the emitted
//! mechanism, each mesh a fixed tendon carrying rbr's contact law at geometric stiffness, and
//! replays rbr's logged `reversal` (`--log-every 1`) over 20 horizons of 20 ms, each started
//! from rbr's logged state, explicitly at a twentieth of the stiffest two-gear mesh
//! oscillator's period (`tests/tools/check_mujoco.py`).
//!
//! Bounds, stated before the comparison: rbr's mesh forces within 1 % of each mesh's peak,
//! per-mesh smallest force within 0.5 %, equal contact-loss counts, and the script's own
//! tendon kinematics reproducing rbr's logged deflections to 1e-12 m. The check must fail
//! when the mechanism's mesh stiffness is changed by 5 % in MuJoCo.

use std::path::{Path, PathBuf};
use std::process::Command;
mod common;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The MuJoCo figures of a logged `reversal` of `models/<name>.toml`.
fn replay(python: &std::ffi::OsStr, dir: &Path, name: &str, extra: &[&str]) -> serde_json::Value {
    let out = dir.join(name);
    let rbr = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_rbr"))
            .args(args)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "rbr {args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    if !out.join("mechanism.urdf").exists() {
        let model = root().join(format!("models/{name}.toml"));
        rbr(&[
            "design",
            model.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        let logs = dir.join(format!("{name}-logs"));
        rbr(&[
            "simulate",
            out.to_str().unwrap(),
            "--scenario",
            "reversal",
            "--log-every",
            "1",
            "--log-dir",
            logs.to_str().unwrap(),
        ]);
    }
    let mcap = dir
        .join(format!("{name}-logs"))
        .join(name)
        .join("reversal.mcap");
    let o = Command::new(python)
        .arg(root().join("tests/tools/check_mujoco.py"))
        .arg(out.join("mechanism.urdf"))
        .arg(&mcap)
        .arg("--json")
        .args(extra)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "check_mujoco.py: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    eprintln!("{name} {extra:?}: {v}");
    v
}

#[test]
fn mujoco_replays_rbr_reversals_within_the_bounds() {
    let Some(python) = std::env::var_os("RBR_PYTHON") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set RBR_PYTHON (see .ci/run)"
        );
        eprintln!("RBR_PYTHON not set: skipping the MuJoCo check (run .ci/run for it)");
        return;
    };
    let dir = common::tempdir().unwrap();
    for name in ["chen-yao-3dof", "double-pendulum"] {
        let v = replay(&python, dir.path(), name, &[]);
        let f = |k: &str| v[k].as_f64().unwrap();
        assert!(f("offset_residual_m") <= 1e-12, "{name}: tendon kinematics");
        assert!(
            f("worst_force_error") <= 0.01,
            "{name}: forces within 1 % of each peak"
        );
        assert!(
            f("smallest_force_error") <= 0.005,
            "{name}: smallest forces within 0.5 %"
        );
        assert_eq!(
            v["contact_losses"]["mujoco"], v["contact_losses"]["rbr"],
            "{name}: contact losses"
        );
        // The negative control: 5 % stiffer meshes in MuJoCo break the force bound.
        let stiff = replay(
            &python,
            dir.path(),
            name,
            &["--stiffness-scale", "1.05", "--horizons", "3"],
        );
        assert!(
            stiff["worst_force_error_after_start"].as_f64().unwrap() > 0.01,
            "{name}: the check fails for meshes 5 % stiffer"
        );
    }
}
