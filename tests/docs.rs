//! The docs cannot drift from the code: every relative link resolves, every `rbr` flag they
//! mention exists, the JSON fields they document exist in the committed schemas, the
//! committed schemas are those the output types give, and real outputs validate against
//! them. Each check is also shown failing on a made-up case.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const RBR: &str = env!("CARGO_BIN_EXE_rbr");

/// The project's Markdown: README.md, docs/, and the READMEs of arms/ and logs/.
fn markdown_files() -> Vec<PathBuf> {
    let root = Path::new(ROOT);
    let mut files = vec![
        root.join("README.md"),
        root.join("arms/README.md"),
        root.join("logs/README.md"),
    ];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The text outside fenced code blocks, and the lines inside them.
fn split_fences(text: &str) -> (Vec<&str>, Vec<&str>) {
    let (mut prose, mut code) = (Vec::new(), Vec::new());
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if fenced {
            code.push(line);
        } else {
            prose.push(line);
        }
    }
    (prose, code)
}

/// Inline code spans of a line (text between single backticks).
fn code_spans(line: &str) -> Vec<&str> {
    line.split('`').skip(1).step_by(2).collect()
}

/// A line with its code spans removed.
fn without_spans(line: &str) -> String {
    line.split('`').step_by(2).collect::<Vec<_>>().join("")
}

/// GitHub's anchor for a heading: lower case, punctuation dropped, spaces as hyphens.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// Anchors of a Markdown file's headings.
fn anchors(text: &str) -> BTreeSet<String> {
    split_fences(text)
        .0
        .iter()
        .filter(|l| l.starts_with('#'))
        .map(|l| slug(l.trim_start_matches('#')))
        .collect()
}

/// The links of `text` (in `file`) whose file or anchor does not exist.
fn broken_links(file: &Path, text: &str) -> Vec<String> {
    let dir = file.parent().expect("a file in a folder");
    let mut broken = Vec::new();
    for line in split_fences(text).0 {
        let line = without_spans(line);
        let mut rest = line.as_str();
        while let Some(i) = rest.find("](") {
            rest = &rest[i + 2..];
            let Some(end) = rest.find(')') else { break };
            let target = rest[..end].split_whitespace().next().unwrap_or("");
            rest = &rest[end..];
            if target.contains("://") || target.starts_with("mailto:") || target.is_empty() {
                continue;
            }
            let (path, anchor) = target.split_once('#').unwrap_or((target, ""));
            let target_file = if path.is_empty() {
                file.to_path_buf()
            } else {
                dir.join(path)
            };
            if !target_file.exists() {
                broken.push(format!(
                    "{}: {target}: no file {}",
                    file.display(),
                    target_file.display()
                ));
            } else if !anchor.is_empty()
                && target_file.extension().is_some_and(|x| x == "md")
                && !anchors(&read(&target_file)).contains(anchor)
            {
                broken.push(format!(
                    "{}: {target}: no heading #{anchor}",
                    file.display()
                ));
            }
        }
    }
    broken
}

#[test]
fn every_relative_link_resolves() {
    let broken: Vec<String> = markdown_files()
        .iter()
        .flat_map(|f| broken_links(f, &read(f)))
        .collect();
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
    // And the check finds a missing file and a missing heading.
    let readme = Path::new(ROOT).join("README.md");
    let made_up =
        "See [the physics](docs/no-such-page.md) and [speed](docs/speed.md#no-such-heading).";
    assert_eq!(broken_links(&readme, made_up).len(), 2, "{made_up}");
    assert_eq!(
        slug(" Verdicts and their bounds"),
        "verdicts-and-their-bounds"
    );
    assert_eq!(slug("`rbr verify --json`"), "rbr-verify---json");
}

/// rbr's subcommands.
const SUBCOMMANDS: [&str; 5] = ["structures", "design", "verify", "simulate", "schema"];

/// The `--flags` a help text lists.
fn flags_in(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut rest = text;
    while let Some(i) = rest.find("--") {
        rest = &rest[i + 2..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
            .collect();
        if name.chars().next().is_some_and(|c| c.is_ascii_alphabetic()) {
            out.insert(format!("--{name}"));
        }
    }
    out
}

/// `rbr SUB --help`'s flags for each subcommand (and "" for `rbr --help`).
fn rbr_flags() -> Vec<(String, BTreeSet<String>)> {
    std::iter::once("")
        .chain(SUBCOMMANDS)
        .map(|sub| {
            let args: Vec<&str> = [sub, "--help"]
                .into_iter()
                .filter(|a| !a.is_empty())
                .collect();
            let o = Command::new(RBR).args(&args).output().expect("rbr --help");
            assert!(o.status.success(), "rbr {sub} --help");
            (
                sub.to_string(),
                flags_in(&String::from_utf8_lossy(&o.stdout)),
            )
        })
        .collect()
}

/// Flags of other tools that the docs may mention on their own (cargo's, the rerun viewer's).
const OTHER_TOOLS_FLAGS: [&str; 12] = [
    "--release",
    "--include-ignored",
    "--nocapture",
    "--no-default-features",
    "--message-format",
    "--bench",
    "--no-run",
    "--locked",
    "--timeline-type",
    "--headless",
    "--screenshot-to",
    "--window-size",
];

/// Flags the docs give `rbr` that its help does not list: in every command line `rbr SUB
/// …` (also `cargo run --release -- SUB …`) the flags after SUB must be SUB's; a code span
/// that is a flag alone must be one of some subcommand's (or another tool's, listed).
fn unknown_flags(name: &str, text: &str, known: &[(String, BTreeSet<String>)]) -> Vec<String> {
    let of = |sub: &str| known.iter().find(|(s, _)| s == sub).map(|(_, f)| f);
    let any: BTreeSet<&String> = known.iter().flat_map(|(_, f)| f).collect();
    let (prose, code) = split_fences(text);
    let mut pieces: Vec<String> = code.iter().map(|l| l.to_string()).collect();
    pieces.extend(prose.iter().flat_map(|l| code_spans(l)).map(String::from));
    let mut unknown = Vec::new();
    for piece in &pieces {
        let piece = piece.split(" # ").next().unwrap_or("");
        if piece.trim_start().starts_with("--") {
            let flag = flags_in(piece.trim_start().split_whitespace().next().unwrap_or(""));
            for f in flag {
                if !any.contains(&f) && !OTHER_TOOLS_FLAGS.contains(&f.as_str()) {
                    unknown.push(format!("{name}: `{piece}`: {f} is no rbr flag"));
                }
            }
            continue;
        }
        for command in piece.split(['|', ';']).flat_map(|c| c.split("&&")) {
            let words: Vec<&str> = command.split_whitespace().collect();
            let start = words.iter().position(|w| {
                *w == "rbr" || w.ends_with("/rbr") || *w == "--" && words.first() == Some(&"cargo")
            });
            let Some(start) = start else { continue };
            let Some(sub) = words.get(start + 1).copied() else {
                continue;
            };
            let Some(own) = of(sub) else { continue };
            let global = of("").expect("rbr --help");
            for f in words[start + 2..].iter().flat_map(|w| flags_in(w)) {
                if !own.contains(&f) && !global.contains(&f) {
                    unknown.push(format!(
                        "{name}: `{}`: rbr {sub} has no {f}",
                        command.trim()
                    ));
                }
            }
        }
    }
    unknown
}

#[test]
fn every_rbr_flag_the_docs_mention_exists() {
    let known = rbr_flags();
    let unknown: Vec<String> = markdown_files()
        .iter()
        .flat_map(|f| unknown_flags(&f.display().to_string(), &read(f), &known))
        .collect();
    assert!(unknown.is_empty(), "{}", unknown.join("\n"));
    // And the check finds a made-up flag in a command, in a fenced block and alone.
    let made_up = "Run `rbr verify --no-log --fast` or\n```sh\ncargo run --release -- design m.toml --svg\n```\nwith `--turbo`.";
    assert_eq!(
        unknown_flags("made-up", made_up, &known).len(),
        3,
        "{made_up}"
    );
    assert!(
        unknown_flags(
            "ok",
            "`rbr verify --no-log` `cargo build --release`",
            &known
        )
        .is_empty()
    );
}

/// `rbr schema OUTPUT`.
fn schema(output: &str) -> String {
    let o = Command::new(RBR)
        .args(["schema", output])
        .output()
        .expect("rbr schema");
    assert!(o.status.success(), "rbr schema {output}");
    String::from_utf8(o.stdout).expect("UTF-8")
}

fn committed_schema(output: &str) -> PathBuf {
    Path::new(ROOT).join(format!("docs/schema/{output}.schema.json"))
}

#[test]
fn the_committed_schemas_are_those_of_the_output_types() {
    for output in ["verify", "design"] {
        let path = committed_schema(output);
        assert!(
            read(&path) == schema(output),
            "{} is stale: regenerate it with `cargo run --release -- schema {output} > docs/schema/{output}.schema.json`",
            path.display()
        );
    }
}

/// Where the schema describes a documented field path (`a.b`, `a[].b`): every name found
/// as a property, following `$ref`s and array items.
fn has_field(schema: &serde_json::Value, path: &str) -> bool {
    let defs = &schema["$defs"];
    let resolve = |v: &serde_json::Value| -> Vec<serde_json::Value> {
        // A node and the schemas it stands for: its $ref, array items, anyOf/oneOf branches.
        let mut out = Vec::new();
        let mut todo = vec![v.clone()];
        while let Some(n) = todo.pop() {
            let v = &n;
            if let Some(r) = v["$ref"].as_str() {
                todo.push(defs[r.trim_start_matches("#/$defs/")].clone());
            }
            if v["items"].is_object() {
                todo.push(v["items"].clone());
            }
            for key in ["anyOf", "oneOf", "allOf"] {
                todo.extend(v[key].as_array().into_iter().flatten().cloned());
            }
            out.push(n.clone());
        }
        out
    };
    let mut nodes = vec![schema.clone()];
    for name in path.split('.').map(|n| n.trim_end_matches("[]")) {
        nodes = nodes
            .iter()
            .flat_map(resolve)
            .filter_map(|n| n["properties"].get(name).cloned())
            .collect();
        if nodes.is_empty() {
            return false;
        }
    }
    true
}

/// The field paths a page documents for an output: the first column of the tables under a
/// heading that names the output's command (`rbr verify --json`, `rbr design --json`).
fn documented_fields(text: &str, command: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut under = false;
    for line in split_fences(text).0 {
        if line.starts_with('#') {
            under = line.contains(command);
        } else if under && line.starts_with('|') && !line.starts_with("|---") {
            let first = line.split('|').nth(1).unwrap_or("");
            out.extend(code_spans(first).iter().map(|s| s.to_string()));
        }
    }
    out
}

#[test]
fn every_documented_json_field_is_in_the_schema() {
    let page = read(&Path::new(ROOT).join("docs/cli.md"));
    for (output, command) in [
        ("verify", "rbr verify --json"),
        ("design", "rbr design --json"),
    ] {
        let schema: serde_json::Value = serde_json::from_str(&schema(output)).unwrap();
        let fields = documented_fields(&page, command);
        assert!(
            fields.len() >= 5,
            "docs/cli.md documents `{command}` in a table: {fields:?}"
        );
        let missing: Vec<&String> = fields.iter().filter(|f| !has_field(&schema, f)).collect();
        assert!(
            missing.is_empty(),
            "docs/cli.md documents fields of `{command}` that it does not have: {missing:?}"
        );
        // And the check finds a made-up field.
        assert!(!has_field(&schema, "verdicts[].pass") && !has_field(&schema, "no_such_field"));
    }
}

/// RBR_PYTHON: the CI venv's interpreter with jsonschema (required in CI).
fn python() -> Option<std::ffi::OsString> {
    let p = std::env::var_os("RBR_PYTHON");
    if p.is_none() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set RBR_PYTHON (see .ci/run)"
        );
        eprintln!("RBR_PYTHON not set: skipping the schema validation (run .ci/run for it)");
    }
    p
}

/// tests/tools/check_schema.py on an output: whether it conforms, and what it printed.
fn validates(python: &std::ffi::OsStr, output: &str, json: &str, dir: &Path) -> (bool, String) {
    let file = dir.join(format!("{output}-{}.json", json.len()));
    std::fs::write(&file, json).unwrap();
    let o = Command::new(python)
        .arg(Path::new(ROOT).join("tests/tools/check_schema.py"))
        .arg(committed_schema(output))
        .arg(&file)
        .output()
        .expect("run python");
    let text =
        String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
    assert!(
        matches!(o.status.code(), Some(0 | 1)),
        "check_schema.py: {text}"
    );
    (o.status.success(), text)
}

fn rbr_json(args: &[&str]) -> String {
    let o = Command::new(RBR).args(args).output().expect("run rbr");
    assert!(
        matches!(o.status.code(), Some(0 | 1)),
        "rbr {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).expect("UTF-8")
}

#[test]
fn real_outputs_validate_against_the_committed_schemas() {
    let Some(python) = python() else { return };
    let dir = common::tempdir().unwrap();
    let paper = Path::new(ROOT).join("models/chen-yao-3dof.toml");
    let paper = paper.to_str().unwrap();
    let verify = rbr_json(&["verify", paper, "--json", "--no-log"]);
    let mechanism = common::paper_mechanism(dir.path());
    let simulate = rbr_json(&[
        "simulate",
        mechanism.to_str().unwrap(),
        "--scenario",
        "accel",
        "--json",
        "--no-log",
    ]);
    let mut outputs = vec![("verify", verify.clone()), ("verify", simulate)];
    for model in [
        "chen-yao-3dof",
        "chen-yao-3dof-mp",
        "so101-3dof",
        "double-pendulum",
    ] {
        let m = Path::new(ROOT).join(format!("models/{model}.toml"));
        outputs.push((
            "design",
            rbr_json(&["design", m.to_str().unwrap(), "--json"]),
        ));
    }
    for (output, json) in &outputs {
        let (ok, text) = validates(&python, output, json, dir.path());
        assert!(ok, "{text}");
    }
    // And the validation finds an output that is not of the schema: a verdict state it does
    // not know, a field missing.
    let mut bad: serde_json::Value = serde_json::from_str(&verify).unwrap();
    bad["verdicts"][0]["state"] = "passes".into();
    bad.as_object_mut().unwrap().remove("dt");
    let (ok, text) = validates(&python, "verify", &bad.to_string(), dir.path());
    assert!(
        !ok && text.contains("'passes'") && text.contains("'dt'"),
        "{text}"
    );
}

/// The rows of docs/ci.md's verdict table: (id, default bound cell, settable cell).
fn policy_rows(text: &str) -> Vec<(String, String, String)> {
    split_fences(text)
        .0
        .iter()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            (
                cells[1].trim_matches('`').to_string(),
                cells[4].to_string(),
                cells[5].to_string(),
            )
        })
        .collect()
}

/// Where docs/ci.md's table disagrees with the verdicts' kinds (ids in order, default
/// bounds, which bounds a policy may set).
fn policy_table_errors(text: &str) -> Vec<String> {
    let rows = policy_rows(text);
    let ids: Vec<&str> = rows.iter().map(|r| r.0.as_str()).collect();
    let kinds: Vec<&str> = rbr::verify::KINDS.iter().map(|k| k.id).collect();
    let mut errors = Vec::new();
    if ids != kinds {
        errors.push(format!("ids {ids:?}, the verdicts' {kinds:?}"));
    }
    for (k, (id, bound, settable)) in rbr::verify::KINDS.iter().zip(&rows) {
        let number = if k.unit == "%" {
            100.0 * k.bound
        } else {
            k.bound
        };
        if !bound.contains(&format!("{number} ")) {
            errors.push(format!(
                "{id}: default bound `{bound}`, the code's {number} {}",
                k.unit
            ));
        }
        if settable.starts_with("yes") != k.adjustable {
            errors.push(format!(
                "{id}: settable `{settable}`, the code's {}",
                k.adjustable
            ));
        }
    }
    errors
}

#[test]
fn the_policy_table_is_that_of_the_verdicts() {
    let text = read(&Path::new(ROOT).join("docs/ci.md"));
    let errors = policy_table_errors(&text);
    assert!(errors.is_empty(), "docs/ci.md: {}", errors.join("; "));
    // And the check finds a wrong default bound and a wrong settable cell.
    let wrong = text.replace("| ≤ 2 × | yes (×) |", "| ≤ 3 × | no |");
    assert_ne!(wrong, text, "the fail-safe row as written");
    assert_eq!(
        policy_table_errors(&wrong).len(),
        2,
        "{:?}",
        policy_table_errors(&wrong)
    );
}
