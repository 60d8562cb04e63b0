//! The drive train's force elements: the backlash mesh (energy, no pulling, zero net
//! torque), unidirectional motors, and the preload-respecting torque distribution.

use nalgebra::DVector;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rbr::sim::drive::{self, Flank, MeshElement, MotorElement};
use std::path::Path;

fn mesh() -> MeshElement {
    MeshElement {
        ratio: -0.6,
        radius_b: 0.03,
        backlash: 2e-5,
        stiffness: 4e7,
        damping: 50.0,
        inertia: 0.05,
    }
}

#[test]
fn no_force_inside_the_backlash_band() {
    let m = mesh();
    // delta = r_b (alpha_b - ratio alpha_a): choose alpha_b for |delta| < b/2.
    for d in [-0.99e-5, -3e-6, 0.0, 4e-6, 0.99e-5] {
        let alpha_a = 0.2;
        let alpha_b = m.ratio * alpha_a + d / m.radius_b;
        let l = m.load(alpha_a, alpha_b, 1.0, -3.0);
        assert_eq!((l.force, l.flank), (0.0, Flank::None), "delta {d}");
    }
}

#[test]
fn contact_never_pulls_and_is_continuous() {
    let m = mesh();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..10_000 {
        let alpha_a = rng.random_range(-1.0..1.0);
        let delta = rng.random_range(-1e-4..1e-4);
        let alpha_b = m.ratio * alpha_a + delta / m.radius_b;
        let (ra, rb) = (rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0));
        let l = m.load(alpha_a, alpha_b, ra, rb);
        // Each flank's spring and dashpot pushes or carries nothing: a + force is the +
        // flank's law, a - force the - flank's, and neither pulls.
        let rate = m.displacement(ra, rb);
        let plus = m.stiffness * (l.delta - m.backlash / 2.0) + m.damping * rate;
        let minus = m.stiffness * (l.delta + m.backlash / 2.0) + m.damping * rate;
        assert_eq!(l.force, plus.max(0.0) + minus.min(0.0));
        // No force deep in the band: only within d |rate| / c of a flank that closes.
        if l.delta.abs() < m.backlash / 2.0 - m.damping * rate.abs() / m.stiffness {
            assert_eq!((l.force, l.flank), (0.0, Flank::None));
        }
        // Continuous: Lipschitz in the state with constants c and d.
        let (h, hr) = (1e-9, 1e-3);
        let moved = m.force(l.delta + h, rate + hr);
        assert!((moved - l.force).abs() <= m.stiffness * h + m.damping * hr + 1e-9);
    }
    // At the edge of the band the force is the dashpot's push when closing, zero when
    // opening.
    let at_edge = m.ratio * 0.1 + (m.backlash / 2.0) / m.radius_b;
    let closing = m.load(0.1, at_edge, 0.0, 100.0);
    assert!((closing.force - m.damping * m.displacement(0.0, 100.0)).abs() < 1e-9);
    assert_eq!(m.load(0.1, at_edge, 0.0, -100.0).force, 0.0);
}

#[test]
fn elastic_torques_are_the_gradient_of_the_potential() {
    // Without damping, tau = -dV/dalpha for both gears (conservative element), and the
    // torques' virtual work over a rigid rotation of the pair (alpha_b = ratio alpha_a) is
    // zero: the mesh exerts no net work when it does not deform.
    let m = MeshElement {
        damping: 0.0,
        ..mesh()
    };
    let h = 1e-9;
    for (a, d) in [(0.3, 3e-5), (-0.7, -4e-5), (1.1, 7e-5)] {
        let b = m.ratio * a + d / m.radius_b;
        let l = m.load(a, b, 0.0, 0.0);
        let dva = (m.energy(a + h, b) - m.energy(a - h, b)) / (2.0 * h);
        let dvb = (m.energy(a, b + h) - m.energy(a, b - h)) / (2.0 * h);
        assert!(
            (l.torque_a + dva).abs() < 1e-6 * l.torque_a.abs().max(1e-9),
            "{} vs {}",
            l.torque_a,
            -dva
        );
        assert!((l.torque_b + dvb).abs() < 1e-6 * l.torque_b.abs().max(1e-9));
        assert!(
            (l.torque_a * 1.0 + l.torque_b * m.ratio).abs() < 1e-12,
            "no work along the rigid motion"
        );
    }
}

#[test]
fn unidirectional_motor_pushes_one_way_only() {
    let up = MotorElement {
        direction: 1.0,
        torque_max: 2.0,
        unidirectional: true,
        reversed: false,
    };
    let down = MotorElement {
        direction: -1.0,
        ..up
    };
    assert_eq!(
        (up.applied(1.5), up.applied(-1.0), up.applied(5.0)),
        (1.5, 0.0, 2.0)
    );
    assert_eq!(
        (down.applied(-1.5), down.applied(1.0), down.applied(-5.0)),
        (-1.5, 0.0, -2.0)
    );
    let both = MotorElement {
        unidirectional: false,
        ..up
    };
    assert_eq!((both.applied(-1.5), both.applied(-9.0)), (-1.5, -2.0));
    // An injected fault: the motor pushes against its rated direction.
    let reversed = MotorElement {
        reversed: true,
        ..up
    };
    assert_eq!((reversed.applied(1.5), reversed.applied(-1.0)), (-1.5, 0.0));
}

#[test]
fn distribution_gives_the_joint_torques_with_every_motor_preloaded() {
    let m = rbr::model::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("models/chen-yao-3dof-mp.toml"),
    )
    .unwrap();
    let d = rbr::design::design(&m).unwrap();
    let a = d.a();
    let pinv = a.clone().pseudo_inverse(1e-12).unwrap();
    let xi0 = DVector::from_column_slice(&d.null_vector);
    let dir: Vec<f64> = d.direction.iter().map(|&x| f64::from(x)).collect();
    let preload = vec![0.05; 4];
    let limit = vec![1.0; 4];
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..1000 {
        let tau = DVector::from_iterator(3, (0..3).map(|_| rng.random_range(-2.0..2.0)));
        let dist = drive::distribute(&pinv, &xi0, &dir, &preload, &limit, &tau);
        assert!((&a * &dist.xi - &tau).amax() < 1e-12, "A xi = tau");
        let margins: Vec<f64> = (0..4).map(|k| dir[k] * dist.xi[k] - preload[k]).collect();
        assert!(
            margins.iter().all(|&x| x > -1e-12),
            "every motor at or above its preload: {margins:?}"
        );
        assert!(
            margins.iter().any(|&x| x.abs() < 1e-12),
            "the smallest lambda: one motor exactly at its preload"
        );
        let expect = (0..4).filter(|&k| dir[k] * dist.xi[k] > limit[k]).count();
        assert_eq!(dist.saturated, expect);
    }
}

#[test]
fn encoders_read_to_their_count() {
    use rbr::sim::Plant;
    let step = 2.0 * std::f64::consts::PI / 16384.0;
    assert_eq!(Plant::quantize(0.3, 0), 0.3, "no encoder: exact");
    let q = Plant::quantize(0.3, 16384);
    assert!((q - 0.3).abs() <= step / 2.0 && q != 0.3);
    assert_eq!(Plant::quantize(q, 16384), q, "a reading reads as itself");
}
