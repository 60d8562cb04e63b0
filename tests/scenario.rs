//! Scenario runs in rapier with the RBR torque distribution: the reversal trajectory keeps
//! every mesh on its flank while every joint torque reverses; the conventional baseline
//! (one line removed, two-way motors) loses contact; probes measure A and M_tot^-1 A.

use rbr::sim::{self, Allocation, Conditions, Prepared, Sinusoid};
use rbr::verify;
mod common;
use common::{mechanism, mechanism_of};

fn no_progress(_: &str) {}

#[test]
fn holding_the_design_posture_under_gravity_keeps_every_mesh_loaded() {
    // Computed torque + PD with the preload distribution, no motion asked: the arm holds
    // its posture under gravity (the static preload start is an equilibrium) to 1e-7 rad,
    // far below one count of a 17-bit joint encoder (4.8e-5 rad), and no mesh leaves its
    // flank. (The implicit step at 100 us moves it by 3e-9 rad, the explicit one at 6.5 us
    // by less than 1e-9 rad, as the preload multiplier settles.)
    let mech = mechanism("planar-2dof");
    let p = Prepared::new(&mech, &Conditions::default());
    let run = sim::track(&p, Sinusoid::hold(2), Allocation::Redundant, 0.1).unwrap();
    assert!(run.max_error < 1e-7, "{run:?}");
    assert!(
        run.contact_losses.iter().all(|&c| c == 0) && run.force_reversals.iter().all(|&c| c == 0),
        "{run:?}"
    );
    assert_eq!(run.saturated, 0);
    assert!(run.peak_torque_fraction > 0.0 && run.peak_torque_fraction < 1.0);
}

#[test]
fn a_diverging_run_stops_naming_the_time_and_the_quantity() {
    // Explicit meshes, one step per period of the stiffest mesh mode: the run blows up.
    let mech = mechanism("planar-2dof");
    let conditions = Conditions {
        mesh_scheme: sim::MeshScheme::Explicit,
        steps_per_period: 1.0,
        ..Conditions::default()
    };
    let p = Prepared::new(&mech, &conditions);
    let traj = Sinusoid {
        amplitude: vec![0.05, 0.05],
        frequency: vec![5.0, 6.0],
        ramp: 0.01,
    };
    let err = sim::track(&p, traj, Allocation::Redundant, 0.05).unwrap_err();
    let text = err.to_string();
    eprintln!("{text}");
    assert!(
        text.contains("diverged at t = ") && (text.contains("gear `") || text.contains("joint `")),
        "{text}"
    );
    assert!(err.time > 0.0 && err.time < 0.05);
}

#[test]
fn meshes_keep_their_geometric_stiffness_and_the_time_step_divides_the_controller_period() {
    // The paper's train: lowest mesh mode about 160 Hz, stiffest 48 kHz. Implicit meshes:
    // dt is the controller period / 4 (the lowest mode's period / 20 is longer), not 1/20
    // of the stiffest period as the explicit scheme needs.
    let mech = mechanism("chen-yao-3dof");
    let c = Conditions::default();
    let p = Prepared::new(&mech, &c);
    assert!(
        p.modes.lowest > c.mode_margin * c.bandwidth && p.modes.stiffest > 100.0 * p.modes.lowest,
        "{:?}",
        p.modes
    );
    assert!(
        (p.dt - c.control_period / c.steps_per_control).abs() < 1e-15,
        "{}",
        p.dt
    );
    assert_eq!(p.step.binding(), "the controller period");
    assert!(p.step.lowest_mode > p.dt && p.step.stiffest_mode.is_none());
    for (s, g) in p.mech.train.meshes.iter().zip(&mech.train.meshes) {
        assert!(
            s.stiffness == g.stiffness && s.backlash == g.backlash,
            "{}",
            g.name
        );
    }
    // The explicit scheme: 1/20 of the stiffest period, shortened to divide the period.
    let e = Prepared::new(
        &mech,
        &Conditions {
            mesh_scheme: sim::MeshScheme::Explicit,
            ..Conditions::default()
        },
    );
    let steps = c.control_period / e.dt;
    assert!((steps - steps.round()).abs() < 1e-6, "{steps}");
    assert!(e.dt <= 1.0 / (20.0 * p.modes.stiffest) && e.dt > 0.99 / (20.0 * p.modes.stiffest));
    assert_eq!(e.step.binding(), "the stiffest mesh mode (explicit scheme)");
}

#[test]
fn reversal_is_backlash_free_and_the_conventional_baseline_is_not() {
    // Paper's 3-dof design and the planar 2-dof model: during `reversal` every joint's
    // resultant torque reverses at least 4 times, some motor uses at least half its range,
    // and no mesh loses contact or reverses its force. The conventional drive (one line
    // removed, n two-way motors) on the same trajectory loses contact on meshes of every
    // joint whose torque reverses.
    for name in ["chen-yao-3dof", "planar-2dof"] {
        let mech = mechanism(name);
        let p = Prepared::new(&mech, &Conditions::default());
        let baseline = rbr::sim::Baseline::at_rbr_ratios(&mech);
        let t = verify::tracking(&p, false, Some(&baseline), &no_progress, None).unwrap();
        let r = &t.reversal;
        eprintln!(
            "{name}: reversals {:?}, peak {:.3}, error {:.3e}; conventional losses {:?}, error {:.3e}",
            r.torque_reversals,
            r.peak_torque_fraction,
            r.max_error,
            t.conventional.as_ref().unwrap().contact_losses,
            t.conventional.as_ref().unwrap().max_error
        );
        assert!(r.torque_reversals.iter().all(|&k| k >= 4), "{name}: {r:?}");
        assert!(r.peak_torque_fraction >= 0.5, "{name}: {r:?}");
        assert!(r.contact_losses.iter().all(|&k| k == 0), "{name}: {r:?}");
        assert!(r.force_reversals.iter().all(|&k| k == 0), "{name}: {r:?}");
        assert!(
            r.min_force.iter().all(|&f| f > 0.0 && f.is_finite()),
            "{name}: {r:?}"
        );
        let c = t.conventional.as_ref().unwrap();
        assert!(c.torque_reversals.iter().all(|&k| k >= 4), "{name}: {c:?}");
        assert!(c.contact_losses.iter().any(|&k| k > 0), "{name}: {c:?}");
        assert!(
            c.max_error > 2.0 * r.max_error,
            "{name}: {} vs {}",
            c.max_error,
            r.max_error
        );
    }
}

#[test]
fn probes_measure_the_structure_matrix_and_the_acceleration_map() {
    // Held joints: the springs' torque balances A xi_probe (statics: the teeth's ratios)
    // within 1% of the designed A. Free joints: accelerations within 1% of M_tot^-1 A xi.
    let (_, design, mech) = mechanism_of("chen-yao-3dof");
    let p = Prepared::new(&mech, &Conditions::default());
    let s = verify::structure(&p, &design.a(), None).unwrap();
    eprintln!("measured A {:?}, deviation {:.3e}", s.measured, s.deviation);
    assert!(s.deviation < 0.01, "{s:?}");
    let a = verify::accel(&p, None).unwrap();
    eprintln!(
        "acceleration error {:.3e}, capacity {:.2} vs {:.2}",
        a.acceleration_error, a.capacity_measured, a.capacity_theory
    );
    assert!(a.acceleration_error < 0.01, "{a:?}");
    assert!((a.capacity_measured - a.capacity_theory).abs() < 0.01 * a.capacity_theory);
}

#[test]
fn the_held_probe_damps_the_drive_against_the_clamped_arm() {
    // The SO-101 held at its joints: the gears then swing against the clamped arm in modes
    // below the free drive's lowest mesh mode (8.95 Hz against 21.2 Hz), which dampers on the
    // joints alone leave at the meshes' own damping. The hold's dampers on every coordinate
    // decay every mode of the linearized held drive at least 10x faster, and the measured A
    // is within the 1 % the verdict asks. Failure path: the same springs and time, dampers
    // on the joints alone (critical for M_tot,jj), and motor 3's column misses by over 1 %.
    let (_, design, mech) = mechanism_of("so101");
    let p = Prepared::new(&mech, &Conditions::default());
    let hold = sim::Hold::new(&p);
    let drive =
        sim::drive_train::DriveTrain::new(&mech, &sim::world::design_positions(&mech)).unwrap();
    let m_tot = rbr::train::total_inertia(&mech.arm, &mech.posture, &mech.train).unwrap();
    let w = 2.0 * std::f64::consts::PI * p.modes.lowest;
    let size = sim::world::full_mass_matrix(&mech, &mech.posture).nrows();
    let joints_only = sim::Hold {
        damping: (0..size)
            .map(|i| {
                if i < mech.arm.dof() {
                    2.0 * m_tot[(i, i)] * w
                } else {
                    0.0
                }
            })
            .collect(),
        ..hold.clone()
    };
    let slowest = drive.slowest_mode(
        &mech,
        &mech.posture,
        &joints_only.stiffness,
        &joints_only.damping,
    );
    let joints_only_decay = slowest.decay;
    let zeta = slowest.decay
        / slowest
            .decay
            .hypot(2.0 * std::f64::consts::PI * slowest.frequency);
    eprintln!(
        "slowest decay: hold {:.2} /s, joints-only dampers {:.2} /s ({:.2} Hz, {:.4} of critical; free lowest mesh mode {:.2} Hz)",
        hold.decay, joints_only_decay, slowest.frequency, zeta, p.modes.lowest
    );
    assert!(hold.decay > 10.0 * joints_only_decay, "{hold:?}");
    // The mode those dampers leave: a gear mode against the clamped arm, below the free
    // drive's lowest mesh mode, under 1 % of critical.
    assert!(
        slowest.frequency > 0.0 && slowest.frequency < p.modes.lowest && zeta < 0.01,
        "{slowest:?}"
    );
    let s = verify::structure(&p, &design.a(), None).unwrap();
    eprintln!("deviation {:.3e}", s.deviation);
    assert!(s.deviation < 0.01, "{s:?}");
    let motor = 2;
    let probe = sim::probe(&p, motor, Some(&joints_only), &mut |_| {}).unwrap();
    let column = design.a().column(motor).into_owned();
    let missed = probe
        .holding_torque
        .as_deref()
        .unwrap()
        .iter()
        .zip(column.iter())
        .map(|(h, a)| (-h / probe.torque - a).abs())
        .fold(0.0, f64::max)
        / column.amax();
    eprintln!(
        "joints-only dampers: column {} misses by {missed:.3e}",
        motor + 1
    );
    assert!(missed > 0.01, "{probe:?}");
}

#[test]
fn encoder_noise_about_zero_torque_is_not_a_reversal() {
    // articulated-3dof held at its posture on the realistic plant: joint 1 (vertical axis)
    // needs no torque, so its commanded torque is encoder noise about zero. Without the
    // band of one encoder count's feedback torque it flipped sign thousands of times
    // (4132 in a 1.35 s reversal run); with it, holding reverses no joint's torque. On
    // the ideal plant the band is zero and the reversal trajectory's torques reverse as
    // planned.
    let mech = mechanism("articulated-3dof");
    let realistic = Prepared::new(
        &mech,
        &Conditions {
            plant: rbr::sim::Plant::realistic(),
            ..Conditions::default()
        },
    );
    let held = sim::track(&realistic, Sinusoid::hold(3), Allocation::Redundant, 0.3).unwrap();
    assert_eq!(held.torque_reversals, vec![0, 0, 0], "{held:?}");
    let ideal = Prepared::new(&mech, &Conditions::default());
    let traj = verify::reversal_plan(&ideal).trajectory;
    let run = sim::track(&ideal, traj, Allocation::Redundant, 0.6).unwrap();
    assert!(run.torque_reversals.iter().any(|&r| r >= 2), "{run:?}");
}

#[test]
fn the_reversal_plan_says_when_the_motors_cannot_hold_the_arm() {
    // so101-3dof with structure g^3e-5 named (the ranking now passes it over) and its
    // rotor-only ratios (the gear-aware match would even out the null vector): one motor's
    // share of the null vector is 0.0024 of the largest, so its preload ring alone
    // overloads the 0.05 N m motors at rest; the paper's design holds its arm.
    let mut m = common::model("so101-3dof");
    m.structure = Some("g^3e-5".into());
    m.gear_match = false;
    let d = rbr::design::design(&m).unwrap();
    let mech = rbr::train::mechanism::Mechanism::from_design(&m, &d).unwrap();
    let weak = Prepared::new(&mech, &Conditions::default());
    let why = verify::reversal_plan(&weak).shortfall.expect("a shortfall");
    assert!(
        why.contains("the motors cannot hold the arm")
            && why.contains("share of the null vector is 0.0024"),
        "{why}"
    );
    // Its accel probes start from rest and see the arm fall: they measure no usable
    // capacity (the capacity verdict reports such an alternative unmeasured).
    let probes = verify::accel(&weak, None).unwrap();
    let why = probes.usable().expect_err("a fall measures nothing");
    assert!(
        probes.holding.fraction > 1.0 && probes.acceleration_error > 1.0,
        "holding {}, probe error {}",
        probes.holding.fraction,
        probes.acceleration_error
    );
    assert!(why.contains("saw the arm fall"), "{why}");
    let paper = Prepared::new(&mechanism("chen-yao-3dof"), &Conditions::default());
    assert!(verify::reversal_plan(&paper).shortfall.is_none());
    assert!(verify::accel(&paper, None).unwrap().usable().is_ok());
}

#[test]
fn an_injected_backlash_scale_reaches_the_conventional_drive_once() {
    // `--inject backlash:2` doubles every backlash of the plant, the conventional drives'
    // (derived from the plant) included: its conventional run is the one of the same
    // mechanism with every backlash doubled by hand and no fault. Applied twice (the
    // derived drive prepared again as a designed one), its backlash would be 4x.
    let mech = mechanism("double-pendulum");
    let faults = sim::Faults {
        backlash_scale: 2.0,
        ..sim::Faults::default()
    };
    let injected = Prepared::new(
        &mech,
        &Conditions {
            faults,
            ..Conditions::default()
        },
    );
    let mut doubled = mech.clone();
    for m in &mut doubled.train.meshes {
        m.backlash *= 2.0;
    }
    let by_hand = Prepared::new(&doubled, &Conditions::default());
    let run = |p: &Prepared, m: &rbr::train::mechanism::Mechanism| {
        let baseline = rbr::sim::Baseline::at_rbr_ratios(m);
        verify::tracking(p, false, Some(&baseline), &no_progress, None).unwrap()
    };
    // The injected plant's baseline is the doubled drive less a line: the fault is applied
    // to it once.
    assert!(rbr::sim::Baseline::at_rbr_ratios(&mech).is_rbr_without_line(&injected));
    assert!(!rbr::sim::Baseline::at_rbr_ratios(&mech).is_rbr_without_line(&by_hand));
    let (a, b) = (run(&injected, &mech), run(&by_hand, &doubled));
    let (ca, cb) = (a.conventional.unwrap(), b.conventional.unwrap());
    eprintln!(
        "conventional largest error: injected {:.6e}, by hand {:.6e} rad",
        ca.max_error, cb.max_error
    );
    assert!(
        (ca.max_error - cb.max_error).abs() <= 1e-9 * cb.max_error,
        "{ca:?} vs {cb:?}"
    );
    assert_eq!(ca.contact_losses, cb.contact_losses);
    assert_eq!(a.reversal.max_error, b.reversal.max_error);
}
