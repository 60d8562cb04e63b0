//! Why the RBR drive tracks as it does (`rbr verify --explain`): `reversal` rerun with one
//! property of the drive or of its controller changed at a time, each set against the gap
//! between the RBR drive's largest error and that of the conventional drive without
//! backlash.

use super::scenarios::Tracking;
use crate::sim::{self, Allocation, Conditions, Divergence, Prepared, RunStats};
use crate::train::mechanism::Mechanism;
use serde::Serialize;

/// Rigid meshes: every mesh this many times stiffer (its damping ratio kept), so every mesh
/// mode 10 x higher and the drive's compliance a hundredth: far enough that what is left
/// of the error is not the meshes'.
pub const STIFFER: f64 = 100.0;

/// The extra line's gears (every gear of the line the conventional drive leaves out but its
/// motor's rotor) at this fraction of their mass and inertia: what they add to the drive's
/// inertia becomes 1 % of it, while the line's meshes stay well-conditioned. The rotor
/// keeps its inertia: one that light puts its line's mesh modes past what the 5 kHz
/// controller's rotor-rate feedback can follow (on the double pendulum the run then
/// saturates its motors on 1077 updates and loses the arm, 1.28 rad off), which is not what
/// the gears cost.
pub const LIGHTER: f64 = 0.01;

/// One rerun of `reversal` with one change.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Ablation {
    /// What was changed.
    pub change: String,
    /// Its time step, s (the changed drive's own modes may ask for a shorter one).
    pub dt: f64,
    /// Lowest mesh mode of the changed drive, Hz.
    pub lowest_mode_hz: f64,
    /// The run.
    pub run: RunStats,
    /// Share of the gap `E_rbr - E_0` this change closes: `(E_rbr - E_a) / (E_rbr - E_0)`
    /// (1: it tracks as well as the conventional drive without backlash; 0: no change;
    /// None where the RBR drive already tracks at least as well, no gap, or where this run
    /// or the verified one stopped).
    pub gap_closed: Option<f64>,
}

/// The ablations of a verification.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Explanation {
    /// The verified RBR drive's largest tracking error, rad.
    pub rbr_error: f64,
    /// The conventional drive's without backlash, rad.
    pub without_backlash_error: f64,
    /// (a) rigid meshes, (b) a constant null-space multiplier, (c) the extra line's gears
    /// light.
    pub ablations: Vec<Ablation>,
    /// The conventional drive without backlash rerun with rigid meshes too (every mesh
    /// [`STIFFER`] x stiffer, as (a)): what it tracks like when neither drive is compliant
    /// (`gap_closed` None).
    pub rigid_without_backlash: Ablation,
    /// The two drives compared with rigid meshes, `E_a / E_0,rigid`: (a)'s largest error over
    /// that run's (at or below 1: with rigid meshes the RBR drive tracks at least as well;
    /// None where a run stopped).
    pub rigid_cost: Option<f64>,
    /// Wall time of the reruns, s.
    pub wall_s: f64,
}

/// `reversal` of `p` on the trajectory of `t`, to its end (a run that stops keeps what it
/// counted up to the stop).
fn rerun(p: &Prepared, allocation: Allocation, t: &Tracking) -> Result<RunStats, Divergence> {
    sim::progress::extend(t.plan.duration / p.dt);
    sim::track_recorded(p, t.plan.trajectory.clone(), allocation, t.plan.duration)
}

/// Every mesh of `mech` [`STIFFER`] x stiffer.
fn rigid(mech: &Mechanism) -> Mechanism {
    let mut stiff = mech.clone();
    for m in &mut stiff.train.meshes {
        m.stiffness *= STIFFER;
    }
    stiff
}

/// The three ablations of the verified drive `p` (its tracking runs `t`) and the
/// conventional `baseline` without backlash with rigid meshes, on every core.
pub fn explain(
    p: &Prepared,
    baseline: &sim::Baseline,
    t: &Tracking,
    progress: &dyn Fn(&str),
) -> Result<Explanation, Divergence> {
    let wall = std::time::Instant::now();
    let stiff = rigid(&p.mech);
    let mut light = p.mech.clone();
    let rotor = p
        .mech
        .train
        .motors
        .iter()
        .find(|m| m.line == t.removed_line)
        .map(|m| m.rotor);
    for (_, g) in light
        .train
        .gears
        .iter_mut()
        .enumerate()
        .filter(|(i, g)| g.line == t.removed_line && Some(*i) != rotor)
    {
        g.mass *= LIGHTER;
        g.inertia = g.inertia.map(|x| x * LIGHTER);
    }
    let mut changes = vec![
        (
            format!("rigid meshes: every mesh {STIFFER} x stiffer"),
            p.restepped(stiff),
        ),
        (
            format!(
                "the extra line's gears light: line {}'s but its rotor at {LIGHTER} x their mass and inertia",
                t.removed_line
            ),
            p.restepped(light),
        ),
    ];
    // The multiplier the run's own controller would hold (its faults kept: a scaled preload
    // needs less); under `no-preload` it is held at 0 already and the rerun is the verified
    // run.
    let l = if p.conditions.faults.any() {
        sim::rigid_preview_with(p, &p.conditions, &t.plan.trajectory, t.plan.duration)
            .multiplier_max
    } else {
        t.plan.preview.multiplier_max
    }
    .unwrap_or(0.0);
    changes.insert(
        1,
        (
            if !p.conditions.faults.no_preload {
                format!(
                    "a constant null-space multiplier: held at {l:.4} N m, the largest the rigid model's commands hold over the trajectory"
                )
            } else {
                "a constant null-space multiplier: held at 0 already (no-preload)".to_string()
            },
            Prepared {
                conditions: Conditions {
                    constant_multiplier: Some(l),
                    ..p.conditions.clone()
                },
                ..p.clone()
            },
        ),
    );
    // The baseline as the tracking runs had it, without backlash and with rigid meshes.
    let conventional = p.restepped(rigid(&baseline.without_backlash().prepared(p).mech));
    progress(&format!(
        "explain: reversal rerun {} times, one change each, and the conventional drive without backlash with rigid meshes",
        changes.len()
    ));
    let jobs = changes
        .iter()
        .map(|(_, prepared)| (prepared, Allocation::Redundant))
        .chain(std::iter::once((&conventional, Allocation::Conventional)))
        .map(|(prepared, allocation)| move || rerun(prepared, allocation, t))
        .collect();
    let mut runs = crate::parallel(jobs);
    let rigid_without_backlash = Ablation {
        change: format!(
            "the conventional drive without backlash, rigid meshes too: every mesh {STIFFER} x stiffer"
        ),
        dt: conventional.dt,
        lowest_mode_hz: conventional.modes.lowest,
        run: runs.pop().expect("the conventional rerun")?,
        gap_closed: None,
    };
    let rbr_error = t.reversal.max_error;
    let without_backlash_error = t
        .conventional_without_backlash
        .as_ref()
        .or(t.conventional.as_ref())
        .map_or(f64::NAN, |r| r.max_error);
    let mut ablations = Vec::new();
    for ((change, prepared), run) in changes.into_iter().zip(runs) {
        let run = run?;
        ablations.push(Ablation {
            gap_closed: (rbr_error > without_backlash_error
                && run.stopped.is_none()
                && t.reversal.stopped.is_none())
            .then(|| (rbr_error - run.max_error) / (rbr_error - without_backlash_error)),
            change,
            dt: prepared.dt,
            lowest_mode_hz: prepared.modes.lowest,
            run,
        });
    }
    let rigid_cost = (ablations[0].run.stopped.is_none()
        && rigid_without_backlash.run.stopped.is_none())
    .then(|| ablations[0].run.max_error / rigid_without_backlash.run.max_error);
    Ok(Explanation {
        rbr_error,
        without_backlash_error,
        ablations,
        rigid_without_backlash,
        rigid_cost,
        wall_s: wall.elapsed().as_secs_f64(),
    })
}
