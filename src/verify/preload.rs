//! How much preload the drive needs: the smallest fraction of the designed preload at which
//! `reversal` stays backlash-free, found by trisection. A condition of the design (the
//! set-up fixes the trajectory and the search fixes the resolution), not a verdict.

use crate::sim::{
    self, Allocation, Conditions, Divergence, Faults, Prepared, RunStats, Sinusoid, Tracker,
};
use serde::Serialize;

/// Rungs of the search's ladder: fractions 2^-k of the verified preload, k = LADDER .. 1
/// (down to 1/1024: a drive that holds with a thousandth of its preload is shown to
/// need none to speak of).
const LADDER: i32 = 10;
// The ladder is climbed two rungs at a time.
const _: () = assert!(LADDER % 2 == 0);

/// The threshold is found to within this factor (2^(1/3^ROUNDS)).
pub const RESOLUTION: f64 = 1.080_059_738_892_306;

/// Geometric trisection rounds after the ladder: each tries two fractions at once (one per
/// core on two cores) and keeps a third of the interval's logarithm, so two leave the
/// threshold within a factor 2^(1/9) (8 %): finer than a designer sets a preload, in two
/// run times.
const ROUNDS: usize = 2;

/// Parts of a run checked in turn for a contact loss or a force reversal: a run that loses
/// its backlash stops at the end of the part it did so in.
const PARTS: usize = 40;

/// A fraction of the designed preload to 3 significant digits (0 as 0).
pub fn fraction(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x >= 0.1 {
        format!("{x:.3}")
    } else if x >= 0.01 {
        format!("{x:.4}")
    } else {
        format!("{x:.2e}")
    }
}

/// One `reversal` run of the search.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct PreloadRun {
    /// Every motor's preload over its designed preload.
    pub fraction: f64,
    /// Whether the run stayed backlash-free: no contact loss, no force reversal, every
    /// mesh loaded, not stopped.
    pub holds: bool,
    /// Contact losses plus force reversals counted.
    pub events: usize,
    /// Simulated time, s (a run that lost its backlash stops early).
    pub simulated_s: f64,
    /// Why the run stopped, if it diverged or its contact problem failed.
    pub stopped: Option<String>,
}

/// The smallest preload at which `reversal` stays backlash-free.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct PreloadThreshold {
    /// The smallest fraction of the designed preload at which `reversal` held: a run of
    /// the search, or the verified run's own fraction (its fault's `preload_scale`, 1
    /// without one) if none of them held.
    pub holds_at: f64,
    /// The largest fraction tried below it at which it did not (None: it held at 0 too).
    pub fails_at: Option<f64>,
    /// Whether no run failed at a fraction above `holds_at` (the search assumes more
    /// preload never loses contact).
    pub monotone: bool,
    /// Every run, in the order tried.
    pub runs: Vec<PreloadRun>,
    /// Wall time of the search, s.
    pub wall_s: f64,
}

/// Whether a run kept every mesh on its flank and loaded and did not stop: the
/// backlash-free verdict's test without its count of torque reversals (every run of the
/// search follows the verified run's trajectory, whose reversals that verdict counted).
pub(super) fn backlash_free(r: &RunStats) -> bool {
    r.backlash_events() == 0
        && r.stopped.is_none()
        && r.min_force.iter().all(|f| f.is_finite() && *f > 0.0)
}

/// `reversal` with every motor's preload at `fraction` of its designed one (the fault
/// `preload:fraction`, the rest of `p`'s faults kept), stopped at the end of the first part
/// in which a mesh lost contact or changed flank.
fn run_at(
    p: &Prepared,
    fraction: f64,
    trajectory: &Sinusoid,
    duration: f64,
) -> Result<PreloadRun, Divergence> {
    let prepared = Prepared {
        conditions: Conditions {
            faults: Faults {
                preload_scale: fraction,
                ..p.conditions.faults.clone()
            },
            ..p.conditions.clone()
        },
        ..p.clone()
    };
    let mut tracker = Tracker::new(&prepared, trajectory.clone(), Allocation::Redundant);
    let (mut stopped, mut lost) = (None, false);
    for part in 1..=PARTS {
        let until = duration * part as f64 / PARTS as f64;
        stopped = Divergence::recorded(tracker.run(until, &mut |_| {}))?;
        lost = tracker.stats().backlash_events() > 0;
        if stopped.is_some() || lost {
            break;
        }
    }
    // The steps planned for the rest of a run that stopped early.
    sim::progress::skip((duration - tracker.time()) / p.dt);
    let mut r = tracker.stats();
    r.stopped = stopped.map(|d| d.to_string());
    Ok(PreloadRun {
        fraction,
        holds: !lost && backlash_free(&r),
        events: r.backlash_events(),
        simulated_s: r.duration,
        stopped: r.stopped,
    })
}

/// The smallest preload fraction at which `reversal` (its `trajectory` over `duration` s)
/// stays backlash-free, searched below the verified drive's (`p`, whose preload is its
/// fault's `preload_scale` s of the designed one, and held). Two runs at a time, on every
/// core:
/// 1. up the ladder s 2^-10, s 2^-9, ... s/2 until a run holds (a run that loses its
///    backlash stops early, so the ladder's failing rungs cost little);
/// 2. [`ROUNDS`] trisections of the last rung's factor of 2, geometric (the threshold to
///    a factor 2^(1/9), 8 %);
/// 3. if even s 2^-10 held, a run without preload.
///
/// Assumes a run that holds at some preload holds at every larger one; `monotone` says
/// whether the runs bore that out.
pub fn threshold(
    p: &Prepared,
    trajectory: &Sinusoid,
    duration: f64,
    progress: &dyn Fn(&str),
) -> Result<PreloadThreshold, Divergence> {
    let wall = std::time::Instant::now();
    let scale = p.conditions.faults.preload_scale;
    assert!(scale > 0.0, "a preload to search below");
    let mut runs: Vec<PreloadRun> = Vec::new();
    let pair =
        |runs: &mut Vec<PreloadRun>, points: [f64; 2], what: &str| -> Result<(), Divergence> {
            progress(&format!(
                "preload needed, {what}: reversal at {} and {} of the designed preload",
                fraction(points[0]),
                fraction(points[1])
            ));
            sim::progress::extend(2.0 * duration / p.dt);
            let jobs = points
                .iter()
                .map(|&x| move || run_at(p, x, trajectory, duration))
                .collect();
            for run in crate::parallel(jobs) {
                runs.push(run?);
            }
            Ok(())
        };
    let ladder: Vec<f64> = (1..=LADDER).rev().map(|k| scale * 0.5f64.powi(k)).collect();
    for rungs in ladder.chunks(2) {
        pair(&mut runs, [rungs[0], rungs[1]], "ladder")?;
        if runs.iter().any(|r| r.holds) {
            break;
        }
    }
    // The lowest fraction that held (the verified one if none did) and the highest that
    // failed below it.
    let bounds = |runs: &[PreloadRun]| {
        let hi = runs
            .iter()
            .filter(|r| r.holds)
            .map(|r| r.fraction)
            .fold(scale, f64::min);
        let lo = runs
            .iter()
            .filter(|r| !r.holds && r.fraction < hi)
            .map(|r| r.fraction)
            .fold(f64::NAN, f64::max);
        (hi, lo)
    };
    let (hi, lo) = bounds(&runs);
    if lo.is_nan() {
        progress("preload needed: reversal without preload");
        sim::progress::extend(duration / p.dt);
        runs.push(run_at(p, 0.0, trajectory, duration)?);
    } else {
        let (mut hi, mut lo) = (hi, lo);
        for round in 1..=ROUNDS {
            let r = hi / lo;
            pair(
                &mut runs,
                [lo * r.powf(1.0 / 3.0), lo * r.powf(2.0 / 3.0)],
                &format!("refinement {round}/{ROUNDS}"),
            )?;
            (hi, lo) = bounds(&runs);
        }
    }
    let (hi, lo) = bounds(&runs);
    Ok(PreloadThreshold {
        holds_at: hi,
        fails_at: (!lo.is_nan()).then_some(lo),
        monotone: !runs.iter().any(|r| !r.holds && r.fraction > hi),
        runs,
        wall_s: wall.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_stated_resolution_is_that_of_the_rounds() {
        let each_round = 2f64.powf(1.0 / 3f64.powi(super::ROUNDS as i32));
        assert!(
            (super::RESOLUTION - each_round).abs() < 1e-12,
            "{each_round}"
        );
    }
}
