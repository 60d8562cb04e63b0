//! Tracking runs in rapier with the RBR torque distribution.

use nalgebra::Vector3;
use rbr::mechanism::Mechanism;
use rbr::scenario::{self, Sinusoid, Tracking};
use std::path::Path;

fn mechanism(name: &str) -> Mechanism {
    let m = rbr::model::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("models")
            .join(format!("{name}.toml")),
    )
    .unwrap();
    let d = rbr::design::design(&m).unwrap();
    Mechanism::from_design(&m, &d).unwrap()
}

#[test]
fn holding_the_design_posture_under_gravity_keeps_every_mesh_loaded() {
    // Computed torque + PD with the preload distribution, no motion asked: the arm holds
    // its posture under gravity (the static preload start is an exact equilibrium) and no
    // mesh leaves its flank.
    let mech = mechanism("planar-2dof");
    let run = scenario::track(
        &mech,
        &Tracking {
            trajectory: Sinusoid {
                amplitude: vec![0.0, 0.0],
                frequency: vec![3.0, 2.5],
            },
            duration: 0.2,
            bandwidth: 5.0,
            control_period: 1e-3,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            steps_per_period: 20.0,
            preload_hold: 0.05,
        },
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
    // Two steps per period of the stiffest mesh mode: explicit integration blows up.
    let mech = mechanism("planar-2dof");
    let err = scenario::track(
        &mech,
        &Tracking {
            trajectory: Sinusoid {
                amplitude: vec![0.1, 0.1],
                frequency: vec![3.0, 2.5],
            },
            duration: 0.05,
            bandwidth: 5.0,
            control_period: 1e-3,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            steps_per_period: 1.0,
            preload_hold: 0.05,
        },
    )
    .unwrap_err();
    let text = err.to_string();
    eprintln!("{text}");
    assert!(
        text.contains("diverged at t = ") && (text.contains("gear `") || text.contains("joint `")),
        "{text}"
    );
    assert!(err.time > 0.0 && err.time < 0.05);
}
