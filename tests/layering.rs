//! The pipeline's stages import only earlier stages: the order in `src/lib.rs`'s diagram.

use std::path::{Path, PathBuf};

/// Stages in pipeline order; modules of equal rank may not import each other either way
/// unless they are the same stage.
const STAGES: [(&str, usize); 11] = [
    ("error", 0),
    ("spec", 0),
    ("parallel", 0),
    ("arm", 1),
    ("model", 2),
    ("design", 3),
    ("train", 4),
    ("sim", 5),
    ("logs", 6),
    ("verify", 7),
    ("cli", 8),
];

fn rank(stage: &str) -> Option<usize> {
    STAGES.iter().find(|(s, _)| *s == stage).map(|(_, r)| *r)
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("src") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Every `crate::X` that a file of stage `stage` names, with a later stage's X.
fn later_stage_paths(stage: &str, text: &str) -> Vec<String> {
    let Some(own) = rank(stage) else {
        return Vec::new();
    };
    let mut found = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if rank(&name).is_some_and(|r| r > own) {
                found.push(format!(
                    "line {}: {stage} -> {name}: {}",
                    n + 1,
                    line.trim()
                ));
            }
        }
    }
    found
}

#[test]
fn no_stage_imports_a_later_stage() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    assert!(files.len() > 20, "read {} files", files.len());
    let mut bad = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(&src).expect("below src");
        let first = rel.components().next().expect("a component");
        let stage = first.as_os_str().to_string_lossy();
        let stage = stage.trim_end_matches(".rs");
        let text = std::fs::read_to_string(f).expect("source");
        for b in later_stage_paths(stage, &text) {
            bad.push(format!("{}: {b}", rel.display()));
        }
    }
    assert!(
        bad.is_empty(),
        "imports of later stages:\n{}",
        bad.join("\n")
    );
}

#[test]
fn a_backward_import_is_found() {
    let text = "use crate::arm::Pose;\nuse crate::verify::Verdict;\n";
    let found = later_stage_paths("train", text);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(found[0].contains("train -> verify"), "{found:?}");
    assert!(later_stage_paths("cli", text).is_empty());
}
