//! The mechanism in rapier: the multibody built from the mechanism file accelerates as the
//! mechanism's own kinematics and inertias say (`full_mass_matrix`, built from twists and
//! spatial inertias, independently of rapier), meshes conserve energy, and the accel probe
//! matches M_tot^-1 A xi.

use nalgebra::{DVector, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rbr::sim::MeshScheme;
use rbr::sim::world::World;
mod common;
use common::mechanism;

#[test]
fn rapier_multibody_accelerates_as_the_mechanism_mass_matrix_says() {
    for name in [
        "planar-2dof",
        "chen-yao-3dof",
        "double-pendulum",
        "ur5e-3dof",
    ] {
        let mech = mechanism(name);
        let q = mech.posture.clone();
        let n = mech.arm.dof();
        let dt = 1e-5;
        let mut world = World::new(&mech, &q, Vector3::zeros(), dt, 1);
        let posed = mech.arm.pose(&q);
        let free: Vec<usize> = (0..mech.train.gears.len())
            .filter(|&g| !mech.train.gears[g].fixed)
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let tau = DVector::from_iterator(
            n + free.len(),
            (0..n + free.len()).map(|_| rng.random_range(-1e-3..1e-3)),
        );
        for j in 0..n {
            let t = posed.axes[j] * tau[j];
            world.add_torque(world.links[j + 1], &t);
            world.add_torque(world.links[j], &(-t));
        }
        for (c, &g) in free.iter().enumerate() {
            let gear = &mech.train.gears[g];
            let u = world.body_axis(world.gears[g], &Vector3::z());
            let t = u * tau[n + c];
            world.add_torque(world.gears[g], &t);
            world.add_torque(world.links[gear.bearing], &(-t));
        }
        world.step();
        let v = world.velocities();
        let expect = rbr::sim::world::full_mass_matrix(&mech, &q)
            .lu()
            .solve(&tau)
            .unwrap()
            * dt;
        let err = (&v - &expect).amax() / expect.amax();
        eprintln!("{name}: {} dofs, relative error {err:.2e}", v.len());
        assert!(
            err < 1e-6,
            "{name}: relative error {err}\nrapier {v}\nexpected {expect}"
        );
    }
}

#[test]
fn positions_start_at_the_design_posture() {
    let mech = mechanism("chen-yao-3dof");
    let world = World::new(&mech, &mech.posture, Vector3::zeros(), 1e-4, 1);
    let p = world.positions();
    for (j, q) in mech.posture.iter().enumerate() {
        assert!((p[j] - q).abs() < 1e-12, "joint {}: {} vs {q}", j + 1, p[j]);
    }
    assert!(
        p.iter().skip(mech.arm.dof()).all(|x| x.abs() < 1e-15),
        "gears at their laid-out angles"
    );
}

#[test]
fn meshes_conserve_energy_without_damping() {
    // No gravity, no damping: kinetic energy of the whole tree plus the meshes' elastic
    // energy stays constant while the gears rattle through their backlash and bounce.
    let mut mech = mechanism("planar-2dof");
    for m in &mut mech.train.meshes {
        m.damping_ratio = 0.0;
    }
    let dt = 2e-6;
    let mut world = World::new(&mech, &mech.posture, Vector3::zeros(), dt, 1);
    let p0 = world.positions();
    let drive = rbr::sim::drive_train::DriveTrain::new(&mech, &p0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let v0 = DVector::from_iterator(p0.len(), (0..p0.len()).map(|_| rng.random_range(-0.5..0.5)));
    world.set_velocities(&v0);
    let energy = |world: &World| {
        let (p, v) = (world.positions(), world.velocities());
        let theta: Vec<f64> = p.iter().take(mech.arm.dof()).copied().collect();
        let m = rbr::sim::world::full_mass_matrix(&mech, &theta);
        0.5 * (v.transpose() * m * &v)[0] + drive.energy(&p)
    };
    let e0 = energy(&world);
    let mut contacts = 0;
    for _ in 0..20_000 {
        let (p, v) = (world.positions(), world.velocities());
        let loads = drive.loads(&p, &v);
        contacts += loads.iter().filter(|l| l.force != 0.0).count();
        world.reset_torques();
        drive.apply(&mut world, &loads);
        world.step();
    }
    let e1 = energy(&world);
    assert!(
        contacts > 1000,
        "the meshes engaged ({contacts} contact-steps)"
    );
    eprintln!(
        "energy {e0:.6e} J -> {e1:.6e} J, drift {:.2e}, {contacts} contact-steps",
        (e1 - e0).abs() / e0
    );
    assert!((e1 - e0).abs() < 2e-3 * e0, "energy {e0} -> {e1}");
}

#[test]
fn accel_probe_matches_m_tot_inverse_a_xi() {
    // From rest at the design posture, meshes at their static preload deflection, gravity
    // on and compensated (A+ of the gravity load, following the posture), every motor
    // preloaded in its own direction, the URDF's joint damping cancelled, plus a smoothly
    // applied probe: the joint
    // accelerations match M_tot^-1 A xi_probe (M_tot = M_p + the secondary links, rigid
    // meshes) within 1% per joint. The probe rises over two periods of the drive's lowest
    // mesh mode and is fitted over eight (at least 50 ms), so the compliant drive follows
    // it quasi-statically; it is sized so that no joint moves more than 1e-3 rad.
    for name in [
        "planar-2dof",
        "chen-yao-3dof",
        "double-pendulum",
        "ur5e-3dof",
    ] {
        let mech = mechanism(name);
        let n = mech.arm.dof();
        let q = mech.posture.clone();
        let g = Vector3::new(0.0, 0.0, -9.81);
        let drive = rbr::sim::drive_train::DriveTrain::new(
            &mech,
            &rbr::sim::world::design_positions(&mech),
        )
        .unwrap();
        // 20 steps per period of the stiffest mode of the drive.
        let modes = drive.natural_frequencies(&mech, &q);
        let omega = *modes.last().unwrap();
        let dt = 2.0 * std::f64::consts::PI / omega / 20.0;
        let period = 2.0 * std::f64::consts::PI / modes[n];
        let (ramp_time, duration) = (2.0 * period, (8.0 * period).max(0.05));
        let a = rbr::train::structure_matrix(&mech.arm, &q, &mech.train).unwrap();
        let pinv = a.clone().pseudo_inverse(1e-12).unwrap();
        let direction: Vec<i8> = mech.train.motors.iter().map(|m| m.direction).collect();
        let dir: Vec<f64> = direction.iter().map(|&d| f64::from(d)).collect();
        let xi0 = rbr::design::null_vector(&a, &direction);
        // Holding torques for gravity with the smallest preload of 0.05 N m on every motor.
        let holding = rbr::sim::drive::distribute(
            &pinv,
            &xi0,
            &dir,
            &vec![0.05; n + 1],
            &vec![1.0; n + 1],
            &(-rbr::train::mechanism::gravity_torques(&mech, &q, &g)),
        );
        let (xi_base, lambda) = (holding.xi, holding.lambda);
        let m_tot = mech.arm.mass_matrix(&q)
            + rbr::train::secondary_inertia(&mech.arm, &q, &mech.train).unwrap();
        let unit = DVector::from_iterator(
            n + 1,
            [0.004, -0.003, -0.004, 0.003].into_iter().take(n + 1),
        );
        let reach =
            m_tot.clone().lu().solve(&(&a * &unit)).unwrap().amax() * duration * duration / 2.0;
        let xi_probe = unit * (1e-3 / reach).min(1.0);
        let xi = &xi_base + &xi_probe;
        assert!(
            (0..n + 1).all(|k| dir[k] * xi[k] > 0.0 && dir[k] * xi_base[k] > 0.0),
            "every motor pushes its own way: {xi}"
        );
        let theory = m_tot.lu().solve(&(&a * &xi_probe)).unwrap();
        // Two runs, with and without the probe, from the same preloaded start: the difference
        // of the joint angles is the probe's response (preload transient and gravity cancel);
        // fit it with c1 t + c2 t^2 over many joint-mode periods.
        // The controller's gravity compensation follows the posture in both runs.
        // The probe rises smoothly over two lowest-mode periods, so it excites no ringing.
        let ramp = |t: f64| {
            let x = (t / ramp_time).min(1.0);
            x * x * (3.0 - 2.0 * x)
        };
        let start_forces = rbr::sim::drive_train::static_mesh_forces(&mech, xi_base.as_slice());
        let start = rbr::sim::drive_train::preload_displacement(&mech, &start_forces);
        let run = |probe: &DVector<f64>| -> Vec<DVector<f64>> {
            let mut world = World::new(&mech, &q, g, dt, 1);
            world.displace(&start);
            let steps = (duration / dt) as usize;
            let mut out = Vec::with_capacity(steps);
            for _ in 0..steps {
                let (p, v) = (world.positions(), world.velocities());
                let loads = drive.loads(&p, &v);
                world.reset_torques();
                drive.apply(&mut world, &loads);
                let theta: Vec<f64> = p.iter().take(n).copied().collect();
                // The URDF's joint damping cancelled, as the accel probe does.
                let damping = DVector::from_iterator(
                    n,
                    mech.arm
                        .joints
                        .iter()
                        .enumerate()
                        .map(|(j, joint)| joint.damping * v[j]),
                );
                let torques = &pinv
                    * (damping - rbr::train::mechanism::gravity_torques(&mech, &theta, &g))
                    + &xi0 * lambda
                    + probe * ramp(out.len() as f64 * dt);
                rbr::sim::world::apply_motor_torques(&mut world, &mech.train, torques.as_slice());
                world.step();
                out.push(world.positions().rows(0, n).into_owned());
            }
            out
        };
        let (with, without) = (run(&xi_probe), run(&DVector::zeros(n + 1)));
        // theta_diff(t) = G xi_probe S2(t), S2 the double integral of the ramp: a one-parameter
        // least-squares fit per joint.
        let mut s1 = 0.0;
        let mut s2 = 0.0;
        let mut basis = Vec::with_capacity(with.len());
        for s in 0..with.len() {
            s1 += ramp(s as f64 * dt) * dt;
            s2 += s1 * dt;
            basis.push(s2);
        }
        let mut measured = DVector::zeros(n);
        for j in 0..n {
            let (num, den) = with
                .iter()
                .zip(&without)
                .zip(&basis)
                .fold((0.0, 0.0), |acc, ((a, b), x)| {
                    (acc.0 + (a[j] - b[j]) * x, acc.1 + x * x)
                });
            measured[j] = num / den;
        }
        for j in 0..n {
            let err = (measured[j] - theory[j]).abs() / theory[j].abs();
            eprintln!(
                "{name}: joint {}: measured {:.4} rad/s^2, theory {:.4}, error {:.2}% (dt {dt:.2e} s)",
                j + 1,
                measured[j],
                theory[j],
                err * 100.0
            );
            assert!(
                err < 0.01,
                "{name}: joint {}: measured {} vs theory {}",
                j + 1,
                measured[j],
                theory[j]
            );
        }
    }
}

#[test]
fn drive_modes_have_n_free_motions_and_bound_the_time_step() {
    // With every mesh in contact the drive is a linear elastic system whose only free
    // motions are the arm's n rigid-gear motions; the estimate per mesh used for the time
    // step bounds the stiffest mode within a factor of two.
    for name in [
        "planar-2dof",
        "chen-yao-3dof",
        "double-pendulum",
        "ur5e-3dof",
    ] {
        let mech = mechanism(name);
        let world = World::new(&mech, &mech.posture, Vector3::zeros(), 1e-5, 1);
        let p0 = world.positions();
        let drive = rbr::sim::drive_train::DriveTrain::new(&mech, &p0).unwrap();
        let w = drive.natural_frequencies(&mech, &mech.posture);
        let n = mech.arm.dof();
        let top = *w.last().unwrap();
        assert!(
            w[..n].iter().all(|&x| x < 1e-6 * top),
            "{name}: {:?}",
            &w[..n + 1]
        );
        // The mesh modes stand clear of the rigid ones (numerically zero).
        assert!(w[n] > 1e-5 * top, "{name}: lowest mesh mode {}", w[n]);
        let estimate = drive.highest_mesh_frequency(&mech);
        assert!(
            estimate > 0.5 * top && estimate < 2.0 * top,
            "{name}: estimate {estimate} vs stiffest mode {top}"
        );
        eprintln!(
            "{name}: lowest mesh mode {:.1} Hz, stiffest {:.1} Hz, per-mesh estimate {:.1} Hz",
            w[n] / (2.0 * std::f64::consts::PI),
            top / (2.0 * std::f64::consts::PI),
            estimate / (2.0 * std::f64::consts::PI)
        );
    }
}

/// The mechanism at its design posture with every motor holding the null-space preload
/// `xi` (N m) and the meshes at their static deflection under it, the arm moving at joint
/// rates `qd` (rad/s) and every free gear at the rate rigid meshes give it; no gravity.
fn preloaded_moving(
    mech: &rbr::train::mechanism::Mechanism,
    dt: f64,
    qd: &DVector<f64>,
) -> (World, rbr::sim::drive_train::DriveTrain, Vec<f64>) {
    let n = mech.arm.dof();
    let xi = common::preload_torques(mech);
    let start = rbr::sim::drive_train::preload_displacement(
        mech,
        &rbr::sim::drive_train::static_mesh_forces(mech, &xi),
    );
    let mut world = World::new(mech, &mech.posture, Vector3::zeros(), dt, 1);
    world.displace(&start);
    world.factor_mass();
    let drive =
        rbr::sim::drive_train::DriveTrain::new(mech, &rbr::sim::world::design_positions(mech))
            .unwrap();
    let rates = rbr::train::gear_rates(&mech.arm, &mech.posture, &mech.train).unwrap();
    let free: Vec<usize> = (0..mech.train.gears.len())
        .filter(|&g| !mech.train.gears[g].fixed)
        .collect();
    let mut v0 = DVector::zeros(n + free.len());
    v0.rows_mut(0, n).copy_from(qd);
    for (c, &g) in free.iter().enumerate() {
        v0[n + c] = (rates.row(g) * qd)[0];
    }
    world.set_velocities(&v0);
    (world, drive, xi)
}

#[test]
fn the_rate_correction_removes_most_of_rapiers_first_order_error() {
    // rapier takes velocity-dependent forces (joint damping; Coriolis, centrifugal and
    // gyroscopic terms) at a step's end rates, which makes the joints' motion first-order
    // accurate in dt; the rate correction moves them to the step's instant
    // (`World::correct_rates`). No gravity, every mesh held loaded by the preload, from
    // rest driven by joint torques `M_tot alpha (t/T)^2` (alpha_j = 60 (-1.5)^j rad/s^2,
    // T = 0.2 s: no jump in the forces at the start), implicit meshes at the run step dt
    // and dt/2: the joint angles at T, a trapezoidal mean over the last 25 ms (the mesh
    // vibrations out; a plain mean of the samples would be half a step late, itself a
    // first-order error). For a first-order step |q(dt) - q(dt/2)| is the dt/2 run's own
    // error. On two arms: the double pendulum (the URDF's joint damping, 0.05 N m s/rad;
    // planar) and the paper's (no damping; Coriolis and gyroscopic terms of rotors on
    // turning links). Bound: at most a third of rapier's own — rapier's own step put the
    // paper's whole `reversal` 5.41 % off in RMS joint error (docs/physics.md), against a
    // 2 % bound, so the correction must take away more than 1 - 2/5.41 of it.
    for name in ["double-pendulum", "chen-yao-3dof"] {
        let mech = mechanism(name);
        let n = mech.arm.dof();
        let dt = rbr::sim::Prepared::new(&mech, &rbr::sim::Conditions::default()).dt;
        let q = mech.posture.as_slice();
        let m_tot = rbr::train::total_inertia(&mech.arm, q, &mech.train).unwrap();
        let a = rbr::train::structure_matrix(&mech.arm, q, &mech.train).unwrap();
        let torque = m_tot * DVector::from_fn(n, |j, _| 60.0 * (-1.5f64).powi(j as i32));
        let distributed = a.pseudo_inverse(1e-12).unwrap() * torque;
        let duration = 0.2;
        let end = |dt: f64, corrected: bool| {
            let (mut world, drive, preload) = preloaded_moving(&mech, dt, &DVector::zeros(n));
            world.set_rate_correction(corrected);
            let mut stepper = rbr::sim::MeshStepper::new(MeshScheme::implicit());
            let steps = (duration / dt).round() as usize;
            let window = (0.025 / dt).round() as usize;
            let mut mean = DVector::zeros(n);
            for step in 0..steps {
                let (p, v) = (world.positions(), world.velocities());
                let s = (step as f64 * dt / duration).powi(2);
                let xi: Vec<f64> = preload
                    .iter()
                    .zip(distributed.iter())
                    .map(|(x, d)| x + s * d)
                    .collect();
                world.reset_torques();
                rbr::sim::world::apply_motor_torques(&mut world, &mech.train, &xi);
                let loads = stepper.loads(&drive, &world, &p, &v, dt).unwrap();
                assert!(
                    loads.iter().all(|l| l.force != 0.0),
                    "{name}: the preload keeps every mesh in contact"
                );
                stepper.step(&drive, &mut world, &loads);
                let after = step + 1;
                if after + window >= steps {
                    let ends = after + window == steps || after == steps;
                    let weight = if ends { 0.5 } else { 1.0 };
                    mean += world.positions().rows(0, n) * (weight / window as f64);
                }
            }
            mean
        };
        let error = |corrected: bool| (end(dt, corrected) - end(dt / 2.0, corrected)).norm();
        let (with, without) = (error(true), error(false));
        eprintln!(
            "{name}: |q(dt) - q(dt/2)| corrected {with:.3e} rad, rapier's own step {without:.3e} rad ({:.3} of it)",
            with / without
        );
        assert!(
            with <= without / 3.0,
            "{name}: the correction takes away at least two thirds of rapier's first-order error"
        );
    }
}

#[test]
fn implicit_meshes_conserve_energy_at_the_run_time_step() {
    // The paper's train at the time step runs use (implicit meshes, 50 us; its stiffest
    // mesh mode is 48 kHz), no gravity, no damping, every motor holding a constant torque
    // (the null-space preload, a conservative load: potential -xi . rotor angle), meshes
    // at their static deflection, the arm set moving with random joint rates (gears at the
    // rates of rigid meshes). Kinetic + mesh elastic + motor potential energy stays within
    // 2e-3 over 0.5 s.
    let mut mech = mechanism("chen-yao-3dof");
    for m in &mut mech.train.meshes {
        m.damping_ratio = 0.0;
    }
    for j in &mut mech.arm.joints {
        j.damping = 0.0;
    }
    let n = mech.arm.dof();
    let p = rbr::sim::Prepared::new(
        &mech,
        &rbr::sim::Conditions {
            gravity: Vector3::zeros(),
            ..rbr::sim::Conditions::default()
        },
    );
    let dt = p.dt;
    assert!(dt >= 5e-5, "the run time step, {dt} s");
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let qd = DVector::from_iterator(n, (0..n).map(|_| rng.random_range(-0.5..0.5)));
    let (mut world, drive, xi) = preloaded_moving(&mech, dt, &qd);
    let v0 = world.velocities();
    let rotor: Vec<usize> = mech
        .train
        .motors
        .iter()
        .map(|m| rbr::sim::world::gear_coordinate(&mech, m.rotor).unwrap())
        .collect();
    let energy = |world: &World| {
        let (p, v) = (world.positions(), world.velocities());
        let theta: Vec<f64> = p.iter().take(n).copied().collect();
        let m = rbr::sim::world::full_mass_matrix(&mech, &theta);
        let motors: f64 = rotor.iter().zip(&xi).map(|(&c, x)| x * p[c]).sum();
        0.5 * (v.transpose() * m * &v)[0] + drive.energy(&p) - motors
    };
    let e0 = energy(&world);
    let kinetic0 = {
        let m = rbr::sim::world::full_mass_matrix(&mech, &mech.posture);
        0.5 * (v0.transpose() * m * &v0)[0]
    };
    let mut stepper = rbr::sim::MeshStepper::new(rbr::sim::MeshScheme::implicit());
    let mut loaded = true;
    let mut worst: f64 = 0.0;
    for step in 0..(0.5 / dt).round() as usize {
        let (p, v) = (world.positions(), world.velocities());
        world.reset_torques();
        rbr::sim::world::apply_motor_torques(&mut world, &mech.train, &xi);
        let loads = stepper.loads(&drive, &world, &p, &v, dt).unwrap();
        loaded &= loads.iter().all(|l| l.force != 0.0);
        stepper.step(&drive, &mut world, &loads);
        if step % 100 == 0 {
            worst = worst.max((energy(&world) - e0).abs());
        }
    }
    let e1 = energy(&world);
    worst = worst.max((e1 - e0).abs());
    eprintln!(
        "kinetic energy {kinetic0:.4e} J; total {e0:.6e} J -> {e1:.6e} J; largest drift {:.2e} of the kinetic energy; every mesh loaded throughout: {loaded}",
        worst / kinetic0
    );
    assert!(loaded, "the preload keeps every mesh in contact");
    assert!(worst < 2e-3 * kinetic0, "energy drift {worst} J");
}

#[test]
fn an_excited_mesh_mode_decays_at_its_physical_damping() {
    // The paper's train, no gravity, every motor holding the null-space preload, the meshes
    // at their static deflection plus the lowest mesh mode's shape (scaled so every mesh
    // stays loaded: a linear problem). The mode's energy, from its coordinate
    // `eta = phi^T M (p - p_eq)` and rate, averaged over a period at the start and 0.5 s
    // later, decays at `2 sigma`, sigma = (zeta_physical + zeta_numerical) omega. The step
    // adds at most a tenth of the physical damping (`ImplicitWeights`), so
    // sigma / (zeta_physical omega) must lie in [0.95, 1.15]: 1 to 1.1, with 5 % for the
    // period average and the weak coupling of the modes by the meshes' non-proportional
    // damping. A step that damps as much numerically as physically fails the bound.
    let mech = mechanism("chen-yao-3dof");
    let n = mech.arm.dof();
    let p = rbr::sim::Prepared::new(
        &mech,
        &rbr::sim::Conditions {
            gravity: Vector3::zeros(),
            ..rbr::sim::Conditions::default()
        },
    );
    let dt = p.dt;
    let xi = common::preload_torques(&mech);
    let forces = rbr::sim::drive_train::static_mesh_forces(&mech, &xi);
    let equilibrium = rbr::sim::drive_train::preload_displacement(&mech, &forces);
    let drive =
        rbr::sim::drive_train::DriveTrain::new(&mech, &rbr::sim::world::design_positions(&mech))
            .unwrap();
    let modes = drive.modes(&mech, &mech.posture, &vec![0.0; drive.elements().count()]);
    // The arm's n free motions come first (numerically zero against the stiffest mode,
    // as `natural_frequencies` has them).
    let stiffest = modes.last().unwrap().omega;
    assert!(
        modes[n - 1].omega < 1e-6 * stiffest && modes[n].omega > 1e-5 * stiffest,
        "the arm's {n} free motions come first"
    );
    let mode = &modes[n];
    let mass = rbr::sim::world::full_mass_matrix(&mech, &mech.posture);
    // Each mesh's force in the mode against its static one.
    let p0 = rbr::sim::world::design_positions(&mech);
    let forces_at = |dp: &DVector<f64>| -> Vec<f64> {
        drive
            .loads(&(&p0 + dp), &DVector::zeros(p0.len()))
            .iter()
            .map(|l| l.force)
            .collect()
    };
    let static_forces = forces_at(&equilibrium);
    let unit = forces_at(&(&equilibrium + &mode.shape));
    let scale = static_forces
        .iter()
        .zip(&unit)
        .map(|(s, u)| 0.2 * s.abs() / (u - s).abs().max(f64::MIN_POSITIVE))
        .fold(f64::INFINITY, f64::min);
    let decay = |weights: rbr::sim::drive_train::ImplicitWeights| {
        let mut world = World::new(&mech, &mech.posture, Vector3::zeros(), dt, 1);
        let p_eq = world.positions() + &equilibrium;
        world.displace(&(&equilibrium + &mode.shape * scale));
        world.factor_mass();
        let mut stepper = rbr::sim::MeshStepper::new(rbr::sim::MeshScheme::Implicit(weights));
        let period = (2.0 * std::f64::consts::PI / mode.omega / dt).round() as usize;
        let total = (0.5 / dt).round() as usize;
        let mut energy = Vec::new();
        let mut loaded = true;
        for _ in 0..total + period {
            let (pos, vel) = (world.positions(), world.velocities());
            let eta = (mode.shape.transpose() * &mass * (&pos - &p_eq))[0];
            let rate = (mode.shape.transpose() * &mass * &vel)[0];
            energy.push(0.5 * (rate * rate + mode.omega.powi(2) * eta * eta));
            world.reset_torques();
            rbr::sim::world::apply_motor_torques(&mut world, &mech.train, &xi);
            let loads = stepper.loads(&drive, &world, &pos, &vel, dt).unwrap();
            loaded &= loads.iter().all(|l| l.force != 0.0);
            stepper.step(&drive, &mut world, &loads);
        }
        assert!(loaded, "every mesh stays loaded");
        let mean = |from: usize| energy[from..from + period].iter().sum::<f64>() / period as f64;
        let sigma = (mean(0) / mean(total)).ln() / (2.0 * total as f64 * dt);
        sigma / (mode.physical_damping * mode.omega)
    };
    let MeshScheme::Implicit(weights) = rbr::sim::MeshScheme::implicit() else {
        unreachable!()
    };
    let ratio = decay(weights);
    let coarse = decay(rbr::sim::drive_train::ImplicitWeights {
        numerical_damping: 1.0,
    });
    eprintln!(
        "lowest mesh mode {:.1} Hz, physical damping ratio {:.3e}: decay {ratio:.4} x the physical (with a dashpot as large as the physical: {coarse:.4} x)",
        mode.omega / (2.0 * std::f64::consts::PI),
        mode.physical_damping
    );
    assert!(
        (0.95..=1.15).contains(&ratio),
        "decay {ratio} x the physical"
    );
    assert!(
        coarse > 1.15,
        "the bound fails for a step damping as much as the physics: {coarse}"
    );
}
