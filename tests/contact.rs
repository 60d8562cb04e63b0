//! The implicit step's mesh contact problem: a case worked by hand, randomized problems
//! against complementarity and against enumeration of every flank state, a mesh that crosses
//! its whole band within one step, and problems the solver must refuse.

use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rbr::sim::contact::{self, ContactFailure, MeshProblem};

/// A massive rotor drives a light idler (line-of-action mass `m`) through mesh 1; the
/// idler's other mesh, 2, meets a fixed output and is open by a gap `0.7 dt v`, the idler
/// closing it at `v`. Mesh 1 is loaded by a penetration `p1`, both meshes start at rest
/// relative to the rotor, `theta = beta = 1/2`, no damping.
///
/// Worked by hand. With `W = c dt / 2`, `k = dt / m`, `S = f1 - f2` the idler's net force:
/// `r1' = -k S`, `r2' = v + k S`, and on their + flanks `f1 = c p1 - W k S`,
/// `f2 = -c g + W k S` (the trapezoidal penetrations `p + dt (r' - r) / 2`).
/// - Mesh 2 open: `f1 = c p1 / (1 + W k)`; it stays open if `-c g + W k f1 <= 0`.
/// - Both loaded: `S = c (p1 + g) / (1 + 2 W k)`, then `f1`, `f2` as above, if both >= 0.
///
/// c = 4e7 N/m, dt = 1e-4 s, m = 1e-3 kg: W = 2000 N s/m, k = 0.1 /kg, W k = 200;
/// p1 = 1 um: c p1 = 40 N, mesh 2 open gives f1 = 40/201 = 0.19900 N.
/// - v = 0.01 m/s: g = 0.7 um, c g = 28 N; open would need -28 + 200 x 0.199 = 11.8 <= 0:
///   no. Both: S = 68/401 = 0.169576 N, f1 = 40 - 33.9152 = 6.0848 N,
///   f2 = -28 + 33.9152 = 5.9152 N.
/// - v = 0.02 m/s: c g = 56 N; open: -56 + 39.8 < 0, so f1 = 0.19900 N, f2 = 0.
#[test]
fn a_loaded_mesh_feeding_a_light_idler_into_a_closing_mesh_is_worked_by_hand() {
    let (c, dt, m, p1) = (4e7, 1e-4, 1e-3, 1e-6);
    let b = 2e-5;
    // delta_1 = x_rotor - x_idler, delta_2 = x_idler: G = [-1, +1] on the idler.
    let coupling = DMatrix::from_row_slice(2, 2, &[1.0 / m, -1.0 / m, -1.0 / m, 1.0 / m]);
    let gain = [c * dt / 2.0; 2];
    for (v, f1, f2) in [(0.01, 6.0848, 5.9152), (0.02, 40.0 / 201.0, 0.0)] {
        let g = 0.7 * dt * v;
        // Mesh 1 at b/2 + p1, rate 0; mesh 2 at b/2 - g, rate v; theta = beta = 1/2.
        let elastic = |delta: f64, rate: f64| {
            (
                c * (delta - b / 2.0 - 0.5 * dt * rate),
                c * (delta + b / 2.0 - 0.5 * dt * rate),
            )
        };
        let problem = MeshProblem::new(
            &coupling,
            dt,
            &gain,
            &[elastic(b / 2.0 + p1, 0.0), elastic(b / 2.0 - g, v)],
            &[0.0, v],
        );
        let (forces, solution) = problem.solve(&mut Vec::new()).unwrap();
        eprintln!(
            "v = {v} m/s: forces {forces:?} N after {} pivots",
            solution.pivots
        );
        assert!(
            (forces[0] - f1).abs() < 1e-4,
            "mesh 1 {} vs {f1}",
            forces[0]
        );
        assert!(
            (forces[1] - f2).abs() < 1e-4,
            "mesh 2 {} vs {f2}",
            forces[1]
        );
    }
}

/// A random problem of `count` meshes on `size` coordinates: a random positive definite
/// mass matrix (with a small skew part, as rapier's augmented mass has), random mesh
/// jacobians, gains and start-of-step parts of either sign.
fn random_problem(rng: &mut ChaCha8Rng, count: usize, size: usize) -> MeshProblem {
    let l = DMatrix::from_fn(size, size, |_, _| rng.random_range(-1.0..1.0));
    let skew = DMatrix::from_fn(size, size, |_, _| rng.random_range(-1e-3..1e-3));
    let mass = &l * l.transpose() + DMatrix::identity(size, size) * 0.1 + &skew - skew.transpose();
    let inverse = mass.try_inverse().unwrap();
    let g = DMatrix::from_fn(count, size, |_, _| rng.random_range(-1.0..1.0));
    let coupling = &g * inverse * g.transpose();
    let gain: Vec<f64> = (0..count).map(|_| rng.random_range(0.1..10.0)).collect();
    let elastic: Vec<(f64, f64)> = (0..count)
        .map(|_| {
            let plus: f64 = rng.random_range(-5.0..5.0);
            (plus, plus + rng.random_range(0.0..3.0))
        })
        .collect();
    let free: Vec<f64> = (0..count).map(|_| rng.random_range(-2.0..2.0)).collect();
    MeshProblem::new(
        &coupling,
        rng.random_range(0.01..1.0),
        &gain,
        &elastic,
        &free,
    )
}

/// Every flank state (per mesh: +, -, neither) whose forces satisfy complementarity.
fn enumerated(problem: &MeshProblem) -> Vec<DVector<f64>> {
    let count = problem.q.len() / 2;
    let mut found = Vec::new();
    for state in 0..3usize.pow(count as u32) {
        let mut basis = vec![false; 2 * count];
        let mut s = state;
        for i in 0..count {
            match s % 3 {
                1 => basis[2 * i] = true,
                2 => basis[2 * i + 1] = true,
                _ => {}
            }
            s /= 3;
        }
        let active: Vec<usize> = (0..2 * count).filter(|&k| basis[k]).collect();
        let sub = DMatrix::from_fn(active.len(), active.len(), |r, c| {
            problem.m[(active[r], active[c])]
        });
        let rhs = DVector::from_iterator(active.len(), active.iter().map(|&k| -problem.q[k]));
        let zb = if active.is_empty() {
            DVector::zeros(0)
        } else if let Some(zb) = sub.lu().solve(&rhs) {
            zb
        } else {
            continue;
        };
        let mut z = DVector::zeros(2 * count);
        for (r, &k) in active.iter().enumerate() {
            z[k] = zb[r];
        }
        let w = &problem.m * &z + &problem.q;
        let tol = 1e-9 * problem.q.amax();
        if (0..2 * count).all(|k| z[k] >= -tol && (basis[k] || w[k] >= -tol)) {
            found.push(z);
        }
    }
    found
}

#[test]
fn random_problems_are_solved_to_complementarity_and_match_enumeration() {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let mut pivots = 0;
    for trial in 0..400 {
        let count = 1 + trial % 6;
        let size = count + rng.random_range(0..4usize);
        let problem = random_problem(&mut rng, count, size);
        // A warm start from a random basis must reach the same solution.
        let mut basis: Vec<bool> = (0..2 * count).map(|_| rng.random_bool(0.5)).collect();
        let (_, s) = problem.solve(&mut basis).unwrap();
        pivots = pivots.max(s.pivots);
        let scale = problem.q.amax();
        let w = &problem.m * &s.z + &problem.q;
        for k in 0..2 * count {
            assert!(s.z[k] >= 0.0, "trial {trial}: z[{k}] = {}", s.z[k]);
            assert!(w[k] >= -1e-9 * scale, "trial {trial}: w[{k}] = {}", w[k]);
            assert!(
                (s.z[k] * w[k]).abs() <= 1e-9 * scale * (1.0 + s.z.amax()),
                "trial {trial}: z w = {} at {k}",
                s.z[k] * w[k]
            );
        }
        if count <= 5 {
            let all = enumerated(&problem);
            assert_eq!(
                all.len(),
                1,
                "trial {trial}: one solution (a P-matrix problem)"
            );
            assert!(
                (&all[0] - &s.z).amax() <= 1e-9 * (1.0 + s.z.amax()),
                "trial {trial}"
            );
        }
    }
    eprintln!("400 random problems of 1-6 meshes; most pivots from a random basis: {pivots}");
}

/// One mesh between a fixed gear and a free one of line-of-action mass `m`, stepped with
/// the implicit scheme (`theta = beta = 1/2`, no damping): returns the force of each step
/// and the end state.
fn one_mesh_steps(delta: f64, rate: f64, steps: usize) -> (Vec<f64>, f64, f64) {
    let (c, dt, m, b) = (4e7, 1e-4, 0.01, 2e-5);
    let coupling = DMatrix::from_element(1, 1, 1.0 / m);
    let (mut x, mut v) = (delta, rate);
    let mut basis = Vec::new();
    let mut forces = Vec::new();
    for _ in 0..steps {
        let elastic = (
            c * (x - b / 2.0 - 0.5 * dt * v),
            c * (x + b / 2.0 - 0.5 * dt * v),
        );
        let problem = MeshProblem::new(&coupling, dt, &[c * dt / 2.0], &[elastic], &[v]);
        let (f, _) = problem.solve(&mut basis).unwrap();
        // A positive force pushes delta back: v' = v - dt f / m.
        v -= dt * f[0] / m;
        x += dt * v;
        forces.push(f[0]);
    }
    (forces, x, v)
}

#[test]
fn a_mesh_crossing_its_whole_band_in_one_step_loads_the_far_flank_without_gaining_energy() {
    // Loaded on the - flank by 0.1 um, leaving it at 0.5 m/s: one step moves 50 um, more
    // than the whole 20 um band.
    let (m, b) = (0.01, 2e-5);
    let (x0, v0) = (-b / 2.0 - 1e-7, 0.5);
    let forces = one_mesh_steps(x0, v0, 12).0;
    // Kinetic energy over the start's wherever a step carried no force (free flight: the
    // elastic energy is then zero).
    let flights: Vec<f64> = (1..=12)
        .filter(|&k| forces[k - 1] == 0.0)
        .map(|k| {
            let v = one_mesh_steps(x0, v0, k).2;
            (0.5 * m * v * v) / (0.5 * m * v0 * v0)
        })
        .collect();
    eprintln!("forces {forces:?} N; kinetic energy in free flight over the start's: {flights:?}");
    // Step 1: the - flank, still compressed at the step's start, pushes (a negative force)
    // and lets go; step 2: the + flank, beyond which the mesh now is, takes the impact.
    assert!(forces[0] <= 0.0, "step 1 on the - flank: {}", forces[0]);
    assert!(forces[1] > 0.0, "step 2 on the + flank: {}", forces[1]);
    assert!(!flights.is_empty(), "the mesh flies free between impacts");
    for e in &flights {
        assert!(*e <= 1.0 + 1e-9, "no energy made by crossing the band: {e}");
        assert!(*e >= 0.8, "nor most of it lost: {e}");
    }
}

#[test]
fn problems_that_are_not_p_matrix_problems_are_refused_with_the_reason() {
    // A singular matrix: no unique forces.
    let m = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
    let q = DVector::from_column_slice(&[-1.0, -1.0]);
    let err = contact::solve(&m, &q, &mut [true, true]).unwrap_err();
    assert_eq!(err, ContactFailure::Singular { basis: 2 });
    assert!(err.to_string().contains("singular"), "{err}");
    // A negative diagonal: pivoting cannot settle.
    let m = DMatrix::from_row_slice(1, 1, &[-1.0]);
    let q = DVector::from_column_slice(&[-1.0]);
    let err = contact::solve(&m, &q, &mut [false]).unwrap_err();
    assert!(matches!(err, ContactFailure::PivotLimit { .. }), "{err:?}");
    // Not finite data.
    let q = DVector::from_column_slice(&[f64::NAN]);
    let err = contact::solve(&DMatrix::identity(1, 1), &q, &mut [false]).unwrap_err();
    assert_eq!(err, ContactFailure::NotFinite);
}
