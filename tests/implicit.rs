//! The linearly implicit mesh scheme against the explicit one at a small step, both at the
//! meshes' geometric stiffness, on the paper's train: a short reversal run and a motor
//! failure (the drive then conventional, its lines rattling in their backlash).

use rbr::sim::{Allocation, Conditions, MeshScheme, Prepared, Tracker};
mod common;
use common::mechanism;
use common::runs::{Record, compare, record};

#[test]
fn implicit_meshes_match_the_explicit_scheme_at_a_small_step() {
    let mech = mechanism("chen-yao-3dof");
    let implicit = Prepared::new(&mech, &Conditions::default());
    let explicit = Prepared::new(
        &mech,
        &Conditions {
            mesh_scheme: MeshScheme::Explicit,
            ..Conditions::default()
        },
    );
    eprintln!(
        "dt: implicit {:.3e} s ({}), explicit {:.3e} s ({})",
        implicit.dt,
        implicit.step.binding(),
        explicit.dt,
        explicit.step.binding()
    );
    assert!(implicit.dt >= 50.0 * explicit.dt);
    let traj = rbr::verify::reversal_plan(&implicit).trajectory;
    // Reversal, 60 ms: every mesh stays on its flank, so forces compare instant by instant.
    let reversal = |p: &Prepared| {
        let mut t = Tracker::new(p, traj.clone(), Allocation::Redundant);
        record(&mut t, 0.06)
    };
    let (run, reference) = (reversal(&implicit), reversal(&explicit));
    let d = compare("reversal", &run, &reference);
    assert!(d.force < 0.01, "mesh forces within 1 % of their peaks");
    assert!(
        d.error < 0.02 && d.rms_error < 0.02,
        "joint errors within 2 %"
    );
    assert_eq!(run.stats.contact_losses, reference.stats.contact_losses);
    assert_eq!(run.stats.force_reversals, reference.stats.force_reversals);

    // Motor 3 fails at 20 ms; 50 ms of the conventional drive that is left, every line
    // crossing its backlash as its torque reverses. Rattling is chaotic: the instant of
    // each bounce, and so the force at a given instant, is not converged even in the
    // explicit reference, so what converges is compared: the mean mesh forces (momentum
    // passed through each mesh), the band crossings (force reversals) in total, which
    // meshes lose contact, and the joint errors. The reference's own spread is measured
    // alongside, by halving its step, and the force and error bounds are the requirement
    // on top of that spread.
    let failure = |p: &Prepared| {
        let mut t = Tracker::new(p, traj.clone(), Allocation::Redundant);
        t.run(0.02, &mut |_| {}).unwrap();
        let mut f = t.fork();
        f.fail_motor(2);
        record(&mut f, 0.07)
    };
    let half = Prepared::new(
        &mech,
        &Conditions {
            mesh_scheme: MeshScheme::Explicit,
            steps_per_period: 2.0 * Conditions::default().steps_per_period,
            ..Conditions::default()
        },
    );
    let (run, reference, refined) = (failure(&implicit), failure(&explicit), failure(&half));
    let spread = compare("failure, explicit at half its step", &refined, &reference);
    let d = compare("failure of motor 3", &run, &reference);
    assert!(
        d.mean_force < 0.01 + spread.mean_force,
        "mean mesh forces within 1 % of their peaks"
    );
    assert!(
        d.error < 0.02 + spread.error && d.rms_error < 0.02 + spread.rms_error,
        "joint errors within 2 %"
    );
    // Band crossings: the total over the meshes within 25 % (a rattling count of some 60
    // crossings scatters by about sqrt(60)/60 = 13 % from chaos alone; 25 % is two such).
    let crossings = |r: &Record| r.stats.force_reversals.iter().sum::<usize>();
    assert!(crossings(&reference) > 20, "the lines rattle");
    assert!(
        crossings(&run).abs_diff(crossings(&reference)) * 4 <= crossings(&reference),
        "{} band crossings vs {} ({} at half the step)",
        crossings(&run),
        crossings(&reference),
        crossings(&refined)
    );
    let losing =
        |r: &Record| -> Vec<bool> { r.stats.contact_losses.iter().map(|&c| c > 0).collect() };
    assert_eq!(
        losing(&run),
        losing(&reference),
        "the same meshes lose contact"
    );
}

/// The implicit step's weights against the requirements they were derived from
/// (`ImplicitWeights`), on the paper's train and two third-party arms: resolved modes damped
/// numerically by at most a tenth of their physical damping, every mode decaying, impacts
/// rebounding at the contact law's restitution — and the checks failing for weights that
/// break them.
#[test]
fn the_step_damps_what_its_requirements_allow() {
    use rbr::sim::drive_train::{DriveTrain, ImplicitWeights, amplification, impact};
    use rbr::sim::mesh_step::step_damping;
    for name in ["chen-yao-3dof", "double-pendulum", "so101-3dof"] {
        let mech = mechanism(name);
        let p = Prepared::new(&mech, &Conditions::default());
        let drive = DriveTrain::new(&p.mech, &rbr::sim::world::design_positions(&p.mech)).unwrap();
        let MeshScheme::Implicit(weights) = p.conditions.mesh_scheme else {
            panic!("runs use the implicit scheme");
        };
        let d = step_damping(&p.mech, &drive, &weights, p.dt);
        eprintln!("{name}: {d:?}");
        assert!(
            d.resolved_modes > 0 && d.resolved_worst_fraction.is_some(),
            "{name}: modes to judge"
        );
        // Requirement 1. The weights hold each mesh's numerical dashpot to a tenth of its
        // physical one to first order in omega dt; the amplification factor is exact, so
        // the bound allows the second-order term at the resolution limit (omega dt = pi/10:
        // (omega dt)^2 / 8 = 1.2 %).
        if let Some(f) = d.resolved_worst_fraction {
            assert!(
                f <= 0.1 * 1.013,
                "{name}: resolved modes damped {f} of physical"
            );
        }
        let coarse = ImplicitWeights {
            numerical_damping: 1.0,
        };
        let d_coarse = step_damping(&p.mech, &drive, &coarse, p.dt);
        if let Some(f) = d_coarse.resolved_worst_fraction {
            assert!(
                f > 0.5,
                "{name}: the check fails for a dashpot as large as the physical one: {f}"
            );
        }
        let mut calibrated = 0;
        for e in drive.elements() {
            let w = weights.of_mesh(e, p.dt);
            // Requirement 2: every mode of the mesh decays, up to 1e4 x its own frequency.
            for k in 0..60 {
                let omega = e.contact_frequency() * 10f64.powf(-2.0 + 6.0 * k as f64 / 59.0);
                let (theta, beta) = ((1.0 + w.lasting) / 2.0, (1.0 - w.lasting) / 2.0);
                let (magnitude, _) = amplification(omega, e.damping_ratio(), p.dt, theta, beta);
                assert!(
                    magnitude < 1.0,
                    "{name}: a mode at {omega} rad/s does not decay"
                );
            }
            // Requirement 3: the step's own impact rebounds at the law's restitution
            // (bisected to 1e-12 of eps; a resolved impact rebounds at most at it).
            let target = e.restitution();
            let (rebound, steps) = impact(e, p.dt, w.impact);
            assert!(
                steps >= 2,
                "an impact is loaded for a step and lets go the next"
            );
            // The law's restitution is the limit of the step's own impact as dt -> 0 (the
            // contact resolved, no numerical dashpot).
            let (resolved, _) = impact(
                e,
                2.0 * std::f64::consts::PI / e.contact_frequency() / 400.0,
                0.0,
            );
            assert!(
                (resolved.0 - target).abs() < 0.01,
                "{name}: {} vs {target}",
                resolved.0
            );
            if w.impact > w.lasting {
                calibrated += 1;
                assert!(
                    (rebound.0 - target).abs() < 1e-6,
                    "{name}: {} vs {target}",
                    rebound.0
                );
                // Without it an unresolved impact is (nearly) elastic.
                let (elastic, _) = impact(e, p.dt, w.lasting);
                assert!(
                    elastic.0 > target + 0.05,
                    "{name}: {} vs {target}",
                    elastic.0
                );
            }
        }
        assert!(
            calibrated > 0,
            "{name}: the step cannot resolve some impacts"
        );
        eprintln!("{name}: {calibrated} meshes take impact weights");
    }
}
