//! Runs recorded at every controller update and compared with a reference run.

use rbr::sim::{self, Tracker};

/// What the comparison needs of a run, sampled at every controller update.
pub struct Record {
    /// Per sample, per mesh: force, N.
    pub forces: Vec<Vec<f64>>,
    /// Per sample: largest joint error, rad.
    pub errors: Vec<f64>,
    pub stats: sim::RunStats,
}

pub fn record(tracker: &mut Tracker, until: f64) -> Record {
    let mut forces = Vec::new();
    let mut errors = Vec::new();
    tracker
        .run(until, &mut |s| {
            forces.push(s.meshes.iter().map(|l| l.force).collect());
            let n = s.desired.len();
            errors.push((s.positions.rows(0, n) - s.desired).amax());
        })
        .unwrap();
    Record {
        forces,
        errors,
        stats: tracker.stats(),
    }
}

/// How far a run departs from the reference.
pub struct Departure {
    /// Largest difference of a mesh force at the same instant, over that mesh's peak.
    pub force: f64,
    /// Largest difference of a mesh's mean force, over that mesh's peak.
    pub mean_force: f64,
    /// Relative difference of the largest joint error.
    pub error: f64,
    /// Relative difference of the RMS joint error.
    pub rms_error: f64,
}

pub fn compare(name: &str, run: &Record, reference: &Record) -> Departure {
    let samples = reference.forces.len();
    assert_eq!(
        run.forces.len(),
        samples,
        "{name}: the same controller updates"
    );
    let meshes = reference.forces[0].len();
    let (mut force, mut mean_force) = (0.0f64, 0.0f64);
    let mut worst = (0, 0);
    for m in 0..meshes {
        let peak = (0..samples)
            .map(|s| reference.forces[s][m].abs())
            .fold(0.0, f64::max);
        let (at, diff) = (0..samples)
            .map(|s| (s, (run.forces[s][m] - reference.forces[s][m]).abs()))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let mean = |r: &Record| (0..samples).map(|s| r.forces[s][m]).sum::<f64>() / samples as f64;
        if diff / peak > force {
            worst = (m, at);
        }
        force = force.max(diff / peak);
        mean_force = mean_force.max((mean(run) - mean(reference)).abs() / peak);
    }
    let largest = |r: &Record| r.errors.iter().copied().fold(0.0, f64::max);
    let d = Departure {
        force,
        mean_force,
        error: (largest(run) - largest(reference)).abs() / largest(reference),
        rms_error: (run.stats.rms_error - reference.stats.rms_error).abs()
            / reference.stats.rms_error,
    };
    eprintln!(
        "{name}: mesh forces within {:.3} % of their peaks (mesh {} at update {}; means {:.3} %); largest joint error {:.4e} vs {:.4e} rad ({:.2} %), RMS {:.2} %\n  contact losses {:?}\n       reference {:?}\n  force reversals {:?}\n        reference {:?}\n  wall {:.2} s vs {:.2} s",
        d.force * 100.0,
        worst.0,
        worst.1,
        d.mean_force * 100.0,
        largest(run),
        largest(reference),
        d.error * 100.0,
        d.rms_error * 100.0,
        run.stats.contact_losses,
        reference.stats.contact_losses,
        run.stats.force_reversals,
        reference.stats.force_reversals,
        run.stats.timing.wall_s,
        reference.stats.timing.wall_s,
    );
    d
}
