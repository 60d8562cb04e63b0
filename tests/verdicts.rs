//! Verdicts that can come out either way, shown on synthetic run statistics.

mod common;

use rbr::sim::RunStats;
use rbr::verify::{
    ACCELERATION, Alternative, BACKLASH_COST, CAPACITY, FAIL_SAFE, MeshNames, Probes,
    REVERSALS_REQUIRED, STRUCTURE_MATRIX, State, Structure, acceleration_verdict, backlash_cost,
    backlash_free, capacity_verdict, fail_safe, structure_verdict,
};

fn run(contact_losses: usize, min_force: [f64; 3], reversals: usize) -> RunStats {
    RunStats {
        duration: 0.5,
        torque_reversals: vec![reversals; 2],
        contact_losses: vec![0, contact_losses, 0],
        force_reversals: vec![0; 3],
        min_force: min_force.to_vec(),
        max_error: 1e-3,
        max_error_time: 0.2,
        rms_error: 5e-4,
        saturated: 0,
        peak_torque_fraction: 0.6,
        stopped: None,
        timing: Default::default(),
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
    assert!(ok.holds(), "{}", ok.detail);
    // The margin names the worst mesh: m1 at 4 N of its 5 N preload force.
    assert!(ok.detail.contains("0.80 (m1)"), "{}", ok.detail);
    let lost = backlash_free(
        &run(1, [4.0, 8.0, 3.0], 7),
        &preload,
        meshes(&names()),
        (2e-5, 4e-5),
    );
    assert!(lost.fails() && lost.figure == 1.0, "a contact loss fails");
    assert!(ok.within_bound && !lost.within_bound);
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
        idle.fails()
            && idle
                .detail
                .contains("meshes never loaded: line 1: 1 of 2 (most: m2, 1)"),
        "a mesh that never carries load proves nothing: {}",
        idle.detail
    );
    assert!(idle.within_bound, "no event: it fails on another condition");
    let calm = backlash_free(
        &run(0, [4.0, 8.0, 3.0], REVERSALS_REQUIRED - 1),
        &preload,
        meshes(&names()),
        (2e-5, 4e-5),
    );
    assert_eq!(
        calm.state,
        State::NotApplicable,
        "joint torques that barely reverse test nothing"
    );
    assert!(calm.reason.contains("reversed"), "{}", calm.reason);
    // A contact lost all the same fails it, reversals or not.
    let calm_lost = backlash_free(
        &run(1, [4.0, 8.0, 3.0], REVERSALS_REQUIRED - 1),
        &preload,
        meshes(&names()),
        (2e-5, 4e-5),
    );
    assert!(calm_lost.fails());
}

fn with_error(max_error: f64) -> RunStats {
    RunStats {
        max_error,
        ..run(0, [4.0, 8.0, 3.0], 7)
    }
}

#[test]
fn backlash_cost_says_what_share_of_backlash_the_rbr_drive_removes() {
    let bound = BACKLASH_COST.bound;
    // Conventional 6 mrad, 2 mrad of it without backlash: backlash costs 4 mrad. An RBR
    // drive at 2.5 mrad removes 3.5 of them (87.5 %) and holds; one at 3.5 mrad removes
    // 2.5 (62.5 %) and fails, though its error is well under the conventional one's.
    let (conv, clean) = (with_error(6e-3), with_error(2e-3));
    let good = backlash_cost(&conv, &clean, &with_error(2.5e-3), bound);
    assert!(
        good.holds() && (good.figure - 0.875).abs() < 1e-12,
        "{good:?}"
    );
    assert!(
        good.detail.contains("backlash makes 67 % of it"),
        "{}",
        good.detail
    );
    assert!(
        good.detail.contains("E_rbr / E_0: 1.25 x"),
        "{}",
        good.detail
    );
    let poor = backlash_cost(&conv, &clean, &with_error(3.5e-3), bound);
    assert!(
        poor.fails() && (poor.figure - 0.625).abs() < 1e-12,
        "{poor:?}"
    );
    // An RBR drive worse than the conventional one removes a negative share.
    let worse = backlash_cost(&conv, &clean, &with_error(9e-3), bound);
    assert!(worse.fails() && worse.figure < 0.0, "{worse:?}");
    // Backlash 5 % of the conventional error: too little to measure, not applicable
    // whatever the RBR drive does; none at all (removing it raised the error) too.
    for without in [5.7e-3, 6.5e-3] {
        let small = backlash_cost(&conv, &with_error(without), &with_error(1e-3), bound);
        assert_eq!(small.state, State::NotApplicable, "{small:?}");
        assert!(
            small.reason.contains("less than the 10 %"),
            "{}",
            small.reason
        );
    }
    // A conventional drive that saturated its motors makes the comparison not applicable,
    // with its saturated updates and peak command.
    let mut saturated = with_error(6e-3);
    (saturated.saturated, saturated.peak_torque_fraction) = (12, 1.3);
    let v = backlash_cost(&saturated, &clean, &with_error(2.5e-3), bound);
    assert_eq!(v.state, State::NotApplicable, "{v:?}");
    assert!(
        v.reason.contains("on 12 updates (peak command 1.30"),
        "{}",
        v.reason
    );
    // A model's bound moves the verdict: 62.5 % holds against 60 %.
    assert!(backlash_cost(&conv, &clean, &with_error(3.5e-3), 0.6).holds());
    // A run that stopped fails it, applicable or not.
    let mut stopped = with_error(2e-3);
    stopped.stopped = Some("diverged".into());
    assert!(backlash_cost(&conv, &stopped, &with_error(2.5e-3), bound).fails());
    let mut stopped_small = with_error(5.7e-3);
    stopped_small.stopped = Some("diverged".into());
    assert!(backlash_cost(&conv, &stopped_small, &with_error(1e-3), bound).fails());
}

#[test]
fn fail_safe_fails_when_a_failure_doubles_the_error_of_the_remaining_lines() {
    let names = names();
    let bases = [with_error(2e-3), with_error(3e-3)];
    let ok = fail_safe(
        0.3,
        0.1,
        &[with_error(3e-3), with_error(5e-3)],
        &bases,
        meshes(&names),
        FAIL_SAFE.bound,
    );
    assert!(ok.holds(), "{}", ok.detail);
    let bad = fail_safe(
        0.3,
        0.1,
        &[with_error(3e-3), with_error(7e-3)],
        &bases,
        meshes(&names),
        FAIL_SAFE.bound,
    );
    assert!(
        bad.fails() && bad.detail.contains("motor 2's"),
        "{}",
        bad.detail
    );
    // Why, from when the worst error comes: within the loop's settling time, the failure's
    // own transient; later, the failed line's gears.
    let at = |t: f64| RunStats {
        max_error_time: t,
        ..with_error(7e-3)
    };
    let early = fail_safe(
        0.3,
        0.1,
        &[with_error(3e-3), at(0.35)],
        &bases,
        meshes(&names),
        FAIL_SAFE.bound,
    );
    assert!(
        early
            .detail
            .starts_with("motor 2's largest error comes 50 ms after it stops, within"),
        "{}",
        early.detail
    );
    let late = fail_safe(
        0.3,
        0.1,
        &[with_error(3e-3), at(0.5)],
        &bases,
        meshes(&names),
        FAIL_SAFE.bound,
    );
    assert!(
        late.detail
            .contains("past the PD loop's settling time (100 ms)"),
        "{}",
        late.detail
    );
}

fn probes(error: f64, capacity: f64) -> Probes {
    Probes {
        g_measured: vec![vec![1.0]],
        g_theory: vec![vec![1.0]],
        capacity_measured: capacity,
        capacity_theory: capacity,
        holding: rbr::train::matching::Holding {
            commands: vec![0.1],
            fraction: 0.1,
        },
        usable_measured: 0.9 * capacity,
        usable_theory: 0.9 * capacity,
        acceleration_error: error,
        timing: vec![],
    }
}

#[test]
fn probe_verdicts_fail_past_one_percent() {
    let s = |d: f64| Structure {
        measured: vec![],
        designed: vec![],
        deviation: d,
        timing: vec![],
        hold: rbr::sim::Hold {
            stiffness: vec![],
            damping: vec![],
            alpha: 1.0,
            decay: 1.0,
            settling: 1.0,
        },
    };
    assert!(structure_verdict(&s(0.004), STRUCTURE_MATRIX.bound).holds());
    assert!(structure_verdict(&s(0.012), STRUCTURE_MATRIX.bound).fails());
    assert!(acceleration_verdict(&probes(0.001, 1.0), ACCELERATION.bound).holds());
    assert!(acceleration_verdict(&probes(0.65, 1.0), ACCELERATION.bound).fails());
}

#[test]
fn capacity_fails_when_a_design_the_match_did_not_choose_is_better() {
    let alt = |design: &str, measured: Option<f64>| Alternative {
        design: design.into(),
        measured,
        theory: measured,
        holding: measured.map(|_| 0.1),
        note: if measured.is_none() {
            "ratio out of range".into()
        } else {
            String::new()
        },
    };
    let alternatives = [
        alt("rotor-only match", Some(900.0)),
        alt("line 1 ratio x1.3", Some(1260.0)),
        alt("next structure g^3-2", None),
    ];
    // Usable capacities: 0.9 x 1414 = 1272.6 beats 1260; 0.9 x 1300 = 1170 does not.
    let ok = capacity_verdict(&probes(0.0, 1414.0), &alternatives, CAPACITY.bound);
    assert!(
        ok.holds() && ok.detail.contains("not measured"),
        "{}",
        ok.detail
    );
    let beaten = capacity_verdict(&probes(0.0, 1300.0), &alternatives, CAPACITY.bound);
    assert!(
        beaten.fails() && beaten.detail.contains("(line 1 ratio x1.3)"),
        "{}",
        beaten.detail
    );
    // Within the match's resolution (0.1 %) a better alternative is a tie: 1259.1 against
    // 1260 holds, 1257.3 does not.
    assert!(capacity_verdict(&probes(0.0, 1399.0), &alternatives, CAPACITY.bound).holds());
    assert!(capacity_verdict(&probes(0.0, 1397.0), &alternatives, CAPACITY.bound).fails());
    let alone = capacity_verdict(&probes(0.0, 1300.0), &alternatives[2..], CAPACITY.bound);
    assert_eq!(alone.state, State::NotApplicable);
    // The largest capacity is worth nothing when the motors cannot hold the arm.
    let mut falls = probes(0.0, 2000.0);
    falls.usable_measured = -0.2;
    let v = capacity_verdict(&falls, &alternatives, CAPACITY.bound);
    assert!(
        v.fails() && v.detail.contains("cannot hold"),
        "{}",
        v.detail
    );
    // Nor is what the probes fit when the motors cannot hold the arm (holding above 1 of
    // a limit): the probes start from a fall, and a design that falls fails however large
    // the fitted capacity.
    let mut fell = probes(5171.0, 2000.0);
    fell.holding.fraction = 1.52;
    fell.usable_theory = -16.2;
    let why = fell.usable().expect_err("nothing measured");
    assert!(
        why.contains("cannot hold the arm at rest: holding takes 1.52 of a limit")
            && why.contains("(usable capacity in theory -16.2 rad/s^2)")
            && why.contains("saw the arm fall"),
        "{why}"
    );
    let v = capacity_verdict(&fell, &alternatives, CAPACITY.bound);
    assert!(
        v.fails() && v.figure == 0.0 && v.detail.contains("saw the arm fall"),
        "{}",
        v.detail
    );
    assert!(probes(0.0, 2000.0).usable().is_ok());
    // A flat set of reachable accelerations (G rank-deficient) reaches none in some
    // direction: zero, not "0.0 short".
    assert_eq!(
        rbr::train::matching::usable_text(0.0),
        "none (the accelerations span fewer than every direction)"
    );
}

#[test]
fn a_stopped_run_fails_the_verification_whatever_the_policy_reports() {
    let mech = common::mechanism("chen-yao-3dof");
    let mut v = rbr::verify::simulate(
        &mech,
        &rbr::sim::Baseline::at_rbr_ratios(&mech),
        rbr::verify::Scenario::Reversal,
        &rbr::sim::Faults::default(),
        &rbr::sim::Plant::ideal(),
        &rbr::verify::Policy::default(),
        &|_| {},
        None,
    )
    .unwrap();
    assert!(v.passed() && v.stopped_runs().is_empty());
    // Every verdict reported only, and the run stopped: still not passed.
    for x in &mut v.verdicts {
        x.required = false;
    }
    assert!(v.passed(), "reported verdicts do not gate");
    // Not shown: a required verdict not applicable is listed (exit 3), a reported one not.
    v.verdicts[0].state = State::NotApplicable;
    assert!(v.unshown().is_empty(), "reported");
    v.verdicts[0].required = true;
    assert_eq!(v.unshown().len(), 1);
    v.verdicts[0].required = false;
    v.verdicts[0].state = State::Holds;
    v.tracking.as_mut().unwrap().reversal.stopped =
        Some("the rate of gear `g` is 1e6 rad/s".into());
    assert_eq!(
        v.stopped_runs(),
        ["reversal: the rate of gear `g` is 1e6 rad/s"]
    );
    assert!(!v.passed());
    // A verdict failing with its figure inside the bound is marked in the table.
    let report = rbr::cli::report::verification(&v);
    assert!(!report.contains("FAILS*"), "{report}");
    v.verdicts[0].state = State::Fails;
    let report = rbr::cli::report::verification(&v);
    let row = report
        .lines()
        .find(|l| l.starts_with("backlash-free"))
        .unwrap();
    assert!(row.contains("FAILS*"), "{report}");
    assert!(
        report.contains("* the figure is within its bound"),
        "{report}"
    );
}
