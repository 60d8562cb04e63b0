//! Tooth numbers: a gear ratio realized by one or more stages of integer tooth counts.
//!
//! A stage's ratio is `driven / driver` (driver speed over driven speed, i.e. the torque
//! gain); a train's ratio is the product over its stages. Signs are realized elsewhere
//! (external or internal meshes, idlers, bevel placement).

pub use crate::spec::ToothLimits;
use serde::{Deserialize, Serialize};

/// One stage: a driver gear and the gear it drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Stage {
    /// Teeth of the driving gear.
    pub driver: u32,
    /// Teeth of the driven gear.
    pub driven: u32,
}

impl Stage {
    /// `driven / driver`.
    pub fn ratio(&self) -> f64 {
        f64::from(self.driven) / f64::from(self.driver)
    }
    /// Hunting teeth: no common factor, so every tooth meets every tooth of the mate.
    pub fn hunting(&self) -> bool {
        gcd(self.driver, self.driven) == 1
    }
}

/// Stages realizing a ratio magnitude.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Train {
    /// Stages in order from the driving end.
    pub stages: Vec<Stage>,
}

impl Train {
    /// Realized ratio magnitude.
    pub fn ratio(&self) -> f64 {
        self.stages.iter().map(Stage::ratio).product()
    }
    /// Relative error against `target`.
    pub fn error(&self, target: f64) -> f64 {
        error(&self.stages, target)
    }
}

/// Relative error of the stages' ratio against `target`.
fn error(stages: &[Stage], target: f64) -> f64 {
    (stages.iter().map(Stage::ratio).product::<f64>() - target).abs() / target
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// A ratio no train within the limits meets; `best` is the closest one found.
#[derive(Clone, Debug, PartialEq)]
pub struct Unreachable {
    /// Target magnitude.
    pub target: f64,
    /// The closest train within the limits.
    pub best: Train,
}

/// Preference among trains that meet the tolerance: fewer stages, then hunting teeth on
/// every stage, then smaller error, then fewer teeth in all.
fn preference(stages: &[Stage], target: f64) -> (usize, bool, f64, u32) {
    let teeth: u32 = stages.iter().map(|s| s.driver + s.driven).sum();
    (
        stages.len(),
        !stages.iter().all(Stage::hunting),
        error(stages, target),
        teeth,
    )
}

/// Single stages for `target` (> 0) within the limits, best first, at most `keep`.
pub fn single_stages(target: f64, limits: &ToothLimits, keep: usize) -> Vec<Stage> {
    let mut v: Vec<Stage> = (limits.min..=limits.max)
        .filter_map(|driver| {
            let driven = (f64::from(driver) * target).round();
            (driven >= f64::from(limits.min) && driven <= f64::from(limits.max)).then(|| Stage {
                driver,
                driven: driven as u32,
            })
        })
        .filter(|s| (s.ratio() - target).abs() / target <= limits.tolerance)
        .collect();
    v.sort_by(|a, b| {
        preference(&[*a], target)
            .partial_cmp(&preference(&[*b], target))
            .expect("finite")
    });
    v.dedup();
    v.truncate(keep);
    v
}

/// The preferred train for a ratio magnitude, or the closest one if none meets the
/// tolerance within `max_stages`.
pub fn realize(target: f64, limits: &ToothLimits) -> Result<Train, Unreachable> {
    assert!(
        target.is_finite() && target > 0.0,
        "ratio magnitude must be positive"
    );
    let mut best: Option<Train> = None;
    for stages in 1..=limits.max_stages {
        let found = search(target, stages, limits, &mut best);
        if let Some(t) = found {
            return Ok(t);
        }
    }
    Err(Unreachable {
        target,
        best: best.unwrap_or(Train { stages: vec![] }),
    })
}

/// Best train with exactly `stages` stages meeting the tolerance; tracks the closest seen.
fn search(
    target: f64,
    stages: usize,
    limits: &ToothLimits,
    closest: &mut Option<Train>,
) -> Option<Train> {
    let (lo, hi) = (f64::from(limits.min), f64::from(limits.max));
    let mut found: Option<Train> = None;
    // A candidate is copied only when kept.
    let mut closest_error = closest.as_ref().map_or(f64::INFINITY, |c| c.error(target));
    let mut consider = |t: &[Stage], found: &mut Option<Train>| {
        let e = error(t, target);
        if e < closest_error {
            closest_error = e;
            *closest = Some(Train { stages: t.to_vec() });
        }
        if e <= limits.tolerance
            && found
                .as_ref()
                .is_none_or(|f| preference(t, target) < preference(&f.stages, target))
        {
            *found = Some(Train { stages: t.to_vec() });
        }
    };
    if stages == 1 {
        for driver in limits.min..=limits.max {
            let driven = (f64::from(driver) * target).round().clamp(lo, hi) as u32;
            consider(&[Stage { driver, driven }], &mut found);
        }
        return found;
    }
    // Earlier stages near the geometric share of the ratio; the last one solved exactly.
    let share = target.powf(1.0 / stages as f64);
    let mut prefix = Vec::new();
    fn recurse(
        target: f64,
        left: usize,
        share: f64,
        limits: &ToothLimits,
        prefix: &mut Vec<Stage>,
        consider: &mut dyn FnMut(&[Stage]),
    ) {
        let (lo, hi) = (f64::from(limits.min), f64::from(limits.max));
        let so_far: f64 = prefix.iter().map(Stage::ratio).product();
        let rest = target / so_far;
        if left == 1 {
            for driver in limits.min..=limits.max {
                let driven = (f64::from(driver) * rest).round().clamp(lo, hi) as u32;
                prefix.push(Stage { driver, driven });
                consider(prefix);
                prefix.pop();
            }
            return;
        }
        // Beyond two stages, leading stages use small pinions only (bounded search).
        let top = if prefix.len() + left > 2 {
            limits.max.min(limits.min + 30)
        } else {
            limits.max
        };
        for driver in limits.min..=top {
            let ideal = f64::from(driver) * share;
            for delta in -2i32..=2 {
                let driven = ideal.round() + f64::from(delta);
                if driven < lo || driven > hi {
                    continue;
                }
                prefix.push(Stage {
                    driver,
                    driven: driven as u32,
                });
                recurse(target, left - 1, share, limits, prefix, consider);
                prefix.pop();
            }
        }
    }
    let mut sink = |t: &[Stage]| consider(t, &mut found);
    recurse(target, stages, share, limits, &mut prefix, &mut sink);
    found
}
