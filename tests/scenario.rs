//! Tracking runs in rapier with the RBR torque distribution.

use rbr::scenario::{self, Tracking};
mod common;
use common::mechanism;

#[test]
fn holding_the_design_posture_under_gravity_keeps_every_mesh_loaded() {
    // Computed torque + PD with the preload distribution, no motion asked: the arm holds
    // its posture under gravity (the static preload start is an exact equilibrium) and no
    // mesh leaves its flank.
    let mech = mechanism("planar-2dof");
    let run = scenario::track(
        &mech,
        &Tracking::sinusoid(vec![0.0, 0.0], vec![3.0, 2.5], 0.2),
    )
    .unwrap();
    assert!(run.max_error < 1e-9, "{run:?}");
    assert!(
        run.contact_losses.iter().all(|&c| c == 0) && run.force_reversals.iter().all(|&c| c == 0),
        "{run:?}"
    );
    assert_eq!(run.saturated, 0);
    assert!(run.peak_torque_fraction > 0.0 && run.peak_torque_fraction < 1.0);
}

#[test]
fn a_diverging_run_stops_naming_the_time_and_the_quantity() {
    // One step per period of the stiffest mesh mode: explicit integration blows up.
    let mech = mechanism("planar-2dof");
    let tracking = Tracking {
        steps_per_period: 1.0,
        ..Tracking::sinusoid(vec![0.1, 0.1], vec![3.0, 2.5], 0.05)
    };
    let err = scenario::track(&mech, &tracking).unwrap_err();
    let text = err.to_string();
    eprintln!("{text}");
    assert!(
        text.contains("diverged at t = ") && (text.contains("gear `") || text.contains("joint `")),
        "{text}"
    );
    assert!(err.time > 0.0 && err.time < 0.05);
}
