//! Which verdicts gate a verification's exit status and the bounds they are held to: a
//! model's `[verify]` table, validated against the verdicts' kinds. Without a table every
//! verdict is required at its default bound.

use super::verdicts::{KINDS, Kind};
use crate::error::InputError;
use crate::model::VerifySection;
use std::path::Path;

/// One verdict's rule.
#[derive(Clone, Debug, PartialEq)]
pub struct Rule {
    /// The verdict's identifier ([`Kind::id`]).
    pub id: &'static str,
    /// Whether its failure fails the verification (exit 1); otherwise it is reported only.
    pub required: bool,
    /// The bound its figure is held to, in its unit (fractions for `%`).
    pub bound: f64,
}

/// The rules of every verdict, in the order of the verdict table.
#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    /// One rule per verdict kind.
    pub rules: Vec<Rule>,
}

impl Default for Policy {
    /// Every verdict required, at its default bound.
    fn default() -> Self {
        Policy {
            rules: KINDS
                .iter()
                .map(|k| Rule {
                    id: k.id,
                    required: true,
                    bound: k.bound,
                })
                .collect(),
        }
    }
}

impl Policy {
    /// The bound of a verdict of this kind.
    pub fn bound(&self, kind: &Kind) -> f64 {
        self.rule(kind.id).map_or(kind.bound, |r| r.bound)
    }

    /// Whether the verdict `id` gates the exit status.
    pub fn required(&self, id: &str) -> bool {
        self.rule(id).is_none_or(|r| r.required)
    }

    fn rule(&self, id: &str) -> Option<&Rule> {
        self.rules.iter().find(|r| r.id == id)
    }

    /// The policy of a model's `[verify]` table (`file` names the model file in errors).
    /// With `require` given, the verdicts it lists gate and the others are reported; else
    /// every verdict gates but those under `report`. A bound is written with its unit
    /// (`"3 ×"` or `"3 x"` for a ratio, `"2 %"` for a deviation or a share), and only
    /// verdicts whose figure is a ratio, a deviation or a share take one.
    pub fn from_section(section: &VerifySection, file: &Path) -> Result<Policy, InputError> {
        let err = |field: String, message: String, fix: String| {
            InputError::new(message).field(field).fix(fix).in_file(file)
        };
        let ids = KINDS.iter().map(|k| k.id).collect::<Vec<_>>().join(", ");
        // The verdict named `id` in the field `field`.
        let kind_of = |field: String, id: &str| {
            KINDS.iter().copied().find(|k| k.id == id).ok_or_else(|| {
                err(
                    field,
                    format!("unknown verdict `{id}`"),
                    format!("name one of: {ids}"),
                )
            })
        };
        let listed = |list: &str, names: &[String]| -> Result<Vec<&'static str>, InputError> {
            let mut out: Vec<&'static str> = Vec::new();
            for (i, id) in names.iter().enumerate() {
                let k = kind_of(format!("verify.{list}[{i}]"), id)?;
                if out.contains(&k.id) {
                    return Err(err(
                        format!("verify.{list}[{i}]"),
                        format!("`{id}` is listed twice"),
                        "name each verdict once".into(),
                    ));
                }
                out.push(k.id);
            }
            Ok(out)
        };
        let require = section
            .require
            .as_deref()
            .map(|r| listed("require", r))
            .transpose()?;
        if require.as_ref().is_some_and(|r| r.is_empty()) {
            return Err(err(
                "verify.require".into(),
                "lists no verdict: the verification could then fail only by a run that stops".into(),
                "name the verdicts that gate the exit status, e.g. require = [\"backlash-free\"], or leave `require` out to gate on all".into(),
            ));
        }
        let report = listed("report", &section.report)?;
        if let Some((i, both)) = report
            .iter()
            .enumerate()
            .find(|(_, id)| require.as_ref().is_some_and(|r| r.contains(id)))
        {
            return Err(err(
                format!("verify.report[{i}]"),
                format!("`{both}` is both required and reported"),
                "list it under `require` (it gates the exit status) or under `report` (it is shown only), not both".into(),
            ));
        }
        let mut policy = Policy::default();
        for rule in &mut policy.rules {
            rule.required = match &require {
                Some(r) => r.contains(&rule.id),
                None => !report.contains(&rule.id),
            };
        }
        for (id, value) in &section.bound {
            let field = format!("verify.bound.{id}");
            let kind = kind_of(field.clone(), id)?;
            let bound = bound_of(kind, value).map_err(|(message, fix)| err(field, message, fix))?;
            policy
                .rules
                .iter_mut()
                .find(|r| r.id == kind.id)
                .expect("a rule per kind")
                .bound = bound;
        }
        Ok(policy)
    }
}

/// A bound as written (`"3 ×"`, `"2 %"`) in the kind's unit: the value (a fraction for
/// `%`), or what is wrong and the fix.
fn bound_of(kind: &Kind, value: &toml::Value) -> Result<f64, (String, String)> {
    let example = match kind.unit {
        "%" => format!("\"{} %\"", 100.0 * kind.bound),
        _ => format!("\"{} ×\"", kind.bound),
    };
    if !kind.adjustable {
        let fixed = match (kind.unit, kind.at_least) {
            ("meshes", true) => format!("at least {} mesh losing contact", kind.bound),
            (unit, _) => format!("{} {unit}", kind.bound),
        };
        return Err((
            format!(
                "the bound of `{}` ({fixed}) is the claim itself and cannot be changed",
                kind.id
            ),
            format!(
                "remove it; to keep `{}` from gating the exit status, list it under `report`",
                kind.id
            ),
        ));
    }
    let Some(text) = value.as_str() else {
        return Err((
            format!("a bound is written with its unit, got {value}"),
            format!(
                "write it as a string with the unit {}, e.g. {example}",
                kind.unit
            ),
        ));
    };
    let text = text.trim();
    let split = text
        .find(|c: char| !(c.is_ascii_digit() || ".eE+-".contains(c)))
        .unwrap_or(text.len());
    let (number, unit) = (text[..split].trim(), text[split..].trim());
    let x: f64 = number.parse().map_err(|_| {
        (
            format!("`{text}` does not start with a number"),
            format!("write e.g. {example}"),
        )
    })?;
    let unit_ok = match kind.unit {
        "×" => unit == "×" || unit == "x",
        other => unit == other,
    };
    if !unit_ok {
        let what = if kind.unit == "%" && kind.at_least {
            "a share in %"
        } else if kind.unit == "%" {
            "a deviation in %"
        } else {
            "a ratio (× or x)"
        };
        return Err((
            format!(
                "the bound of `{}` is {what}; `{text}` has {}",
                kind.id,
                if unit.is_empty() {
                    "no unit".to_string()
                } else {
                    format!("the unit `{unit}`")
                }
            ),
            format!("write e.g. {example}"),
        ));
    }
    if !(x.is_finite() && x > 0.0) {
        return Err((
            format!("the bound `{text}` must be a positive number"),
            format!("write e.g. {example}"),
        ));
    }
    Ok(if kind.unit == "%" { x / 100.0 } else { x })
}
