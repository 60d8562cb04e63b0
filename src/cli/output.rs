//! Output directories: every file of a stage written together or not at all.

use crate::cli::report;
use crate::design::Design;
use crate::error::{InputError, Result};
use crate::model::Model;
use crate::train;
use crate::train::matching;
use crate::train::mechanism::Mechanism;
use std::path::{Path, PathBuf};

/// What `write_design` wrote.
pub struct Written {
    /// Paths of the files.
    pub files: Vec<PathBuf>,
    /// The gear-train part of the summary.
    pub summary_tail: String,
}

/// Apply the gear-aware match the model asks for, lay out the mechanism and write
/// `design.json` (the paper's rotor-only match), `gear_match.json` (when matched),
/// `mechanism.urdf` (the matched train), `conventional.urdf` (its conventional baseline,
/// [`Baseline::of_design`](crate::sim::Baseline::of_design)) and `summary.txt` into `dir`. The files are written into a fresh sibling directory that then
/// replaces `dir`, so a failure leaves no partial output. An existing `dir` is replaced
/// only if it is empty or holds a previous rbr output (a `mechanism.urdf`).
pub fn write_design(dir: &Path, model: &Model, rotor_match: &Design) -> Result<Written> {
    let (design, gear_match) = matching::matched(model, rotor_match)?;
    let design = &design;
    let mech = Mechanism::from_design(model, design)?;
    let (arm, q) = (&mech.arm, &mech.posture);
    let checks = train::check(
        arm,
        q,
        &mech.train,
        &design.a(),
        model.gears.teeth.tolerance,
    )
    .map_err(|e| {
        InputError::new(e.message)
            .in_file(&model.path)
            .field("gears")
    })?;
    let mut tail = report::primary_arm(model);
    if !tail.is_empty() {
        tail += "\n";
    }
    if let Some(gm) = &gear_match {
        tail += &report::gear_match(gm);
        tail += "\n";
    }
    let baseline = crate::sim::Baseline::of_design(model, rotor_match, &mech)?;
    tail += &report::baseline(&baseline);
    tail += &report::gear_train(&mech, &checks);
    let summary = format!("{}\n{}", report::design(rotor_match), tail);
    let mut files = vec![("design.json", pretty_json(rotor_match))];
    if let Some(gm) = &gear_match {
        files.push(("gear_match.json", pretty_json(gm)));
    }
    files.push(("mechanism.urdf", mech.to_urdf()));
    files.push((crate::sim::CONVENTIONAL_FILE, baseline.mech.to_urdf()));
    files.push(("summary.txt", summary));
    let io = |e: std::io::Error, p: &Path| {
        InputError::new(format!("cannot write: {e}"))
            .in_file(p)
            .fix("choose a directory you can write to with -o")
    };
    if dir.exists() {
        let ours = dir.join("mechanism.urdf").exists()
            || std::fs::read_dir(dir)
                .map_err(|e| io(e, dir))?
                .next()
                .is_none();
        if !ours {
            return Err(InputError::new(
                "exists and is not an rbr output directory (no mechanism.urdf); not replacing it",
            )
            .in_file(dir)
            .field("-o")
            .fix("give a new or empty directory"));
        }
    }
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let staging = dir.with_file_name(format!(".{name}.rbr-partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).map_err(|e| io(e, &staging))?;
    let result = (|| {
        for (file, text) in &files {
            std::fs::write(staging.join(file), text).map_err(|e| io(e, &staging.join(file)))?;
        }
        if dir.exists() {
            std::fs::remove_dir_all(dir).map_err(|e| io(e, dir))?;
        }
        std::fs::rename(&staging, dir).map_err(|e| io(e, dir))
    })();
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
    }
    result?;
    Ok(Written {
        files: files.iter().map(|(f, _)| dir.join(f)).collect(),
        summary_tail: tail,
    })
}

/// Pretty JSON with a final newline.
fn pretty_json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).expect("serializable") + "\n"
}
