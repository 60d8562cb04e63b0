//! Shipped models for the integration tests.
#![allow(dead_code)] // each test crate uses part of it

use rbr::design::Design;
use rbr::model::Model;
use rbr::train::mechanism::Mechanism;
use std::path::Path;

pub mod runs;

/// `models/<name>.toml`, validated.
pub fn model(name: &str) -> Model {
    rbr::model::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("models")
            .join(format!("{name}.toml")),
    )
    .unwrap()
}

/// The model, its design (gear-aware match applied as the model asks) and its mechanism
/// (gear train laid out).
pub fn mechanism_of(name: &str) -> (Model, Design, Mechanism) {
    let m = model(name);
    let d = rbr::design::design(&m).unwrap();
    let (d, _) = rbr::train::matching::matched(&m, &d).unwrap();
    let mech = Mechanism::from_design(&m, &d).unwrap();
    (m, d, mech)
}

/// Only the mechanism of `models/<name>.toml`.
pub fn mechanism(name: &str) -> Mechanism {
    mechanism_of(name).2
}

/// The paper's mechanism written by `rbr design -o` into `dir/paper` (the directory).
pub fn paper_mechanism(dir: &Path) -> std::path::PathBuf {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/chen-yao-3dof.toml");
    designed(dir, "paper", &model)
}

/// `rbr design MODEL -o DIR/NAME`: the emitted mechanism's directory.
pub fn designed(dir: &Path, name: &str, model: &Path) -> std::path::PathBuf {
    let out = dir.join(name);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_rbr"))
        .args([
            "design",
            model.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// A fresh, empty directory for one test under cargo's `CARGO_TARGET_TMPDIR` (inside the
/// target directory), removed when dropped. Tests use this instead of a temp-file crate so
/// that rbr has no dev-dependency that could change the features of shared dependencies.
pub struct TempDir(std::path::PathBuf);

impl TempDir {
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A new [`TempDir`], unique within the test process (process id and a counter).
pub fn tempdir() -> std::io::Result<TempDir> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!(
        "rbr-test-{}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    ));
    if dir.exists() {
        std::fs::remove_dir_all(&dir)?;
    }
    std::fs::create_dir_all(&dir)?;
    Ok(TempDir(dir))
}

/// Motor torques (N m) of the null-space preload alone: the signed null vector of the
/// structure matrix at the design posture, scaled so its least torque is the largest motor
/// preload (no joint torque).
pub fn preload_torques(mech: &Mechanism) -> Vec<f64> {
    let a = rbr::train::structure_matrix(&mech.arm, &mech.posture, &mech.train).unwrap();
    let direction: Vec<i8> = mech.train.motors.iter().map(|m| m.direction).collect();
    let xi0 = rbr::design::null_vector(&a, &direction);
    let preload = mech
        .train
        .motors
        .iter()
        .map(|m| m.preload)
        .fold(0.0, f64::max);
    (&xi0 * (preload / xi0.amin())).iter().copied().collect()
}
