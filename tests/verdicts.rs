//! Verdicts that can come out either way, shown on synthetic run statistics.

use rbr::sim::RunStats;
use rbr::verify::{MeshNames, REVERSALS_REQUIRED, backlash_free};

fn run(contact_losses: usize, min_force: [f64; 3], reversals: usize) -> RunStats {
    RunStats {
        duration: 0.5,
        torque_reversals: vec![reversals; 2],
        contact_losses: vec![0, contact_losses, 0],
        force_reversals: vec![0; 3],
        min_force: min_force.to_vec(),
        max_error: 1e-3,
        rms_error: 5e-4,
        saturated: 0,
        peak_torque_fraction: 0.6,
    }
}

fn names() -> Vec<String> {
    ["m1", "m2", "m3"].map(String::from).to_vec()
}

const LINES: [usize; 3] = [1, 1, 2];

fn meshes(names: &[String]) -> MeshNames<'_> {
    MeshNames {
        names,
        lines: &LINES,
    }
}

#[test]
fn backlash_free_holds_only_with_every_mesh_loaded_and_no_event() {
    let preload = [5.0, 10.0, 2.0];
    let ok = backlash_free(
        &run(0, [4.0, 8.0, 3.0], 7),
        &preload,
        meshes(&names()),
        (2e-5, 4e-5),
    );
    assert!(ok.pass, "{}", ok.detail);
    // The margin names the worst mesh: m1 at 4 N of its 5 N preload force.
    assert!(ok.detail.contains("0.80 (m1)"), "{}", ok.detail);
    let lost = backlash_free(
        &run(1, [4.0, 8.0, 3.0], 7),
        &preload,
        meshes(&names()),
        (2e-5, 4e-5),
    );
    assert!(!lost.pass && lost.figure == 1.0, "a contact loss fails");
    assert_eq!(lost.meshes, ["m2"], "the full list names the mesh");
    assert!(
        lost.detail.contains("line 1: 1 of 2 (most: m2, 1)"),
        "{}",
        lost.detail
    );
    let idle = backlash_free(
        &run(0, [4.0, f64::INFINITY, 3.0], 7),
        &preload,
        meshes(&names()),
        (2e-5, 4e-5),
    );
    assert!(
        !idle.pass
            && idle
                .detail
                .contains("meshes never loaded: line 1: 1 of 2 (most: m2, 1)"),
        "a mesh that never carries load proves nothing: {}",
        idle.detail
    );
    let calm = backlash_free(
        &run(0, [4.0, 8.0, 3.0], REVERSALS_REQUIRED - 1),
        &preload,
        meshes(&names()),
        (2e-5, 4e-5),
    );
    assert!(!calm.pass, "joint torques that barely reverse test nothing");
}
