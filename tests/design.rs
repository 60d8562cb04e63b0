//! The design method against the paper's example (§5–6, Eqs. (28)–(38), Tables 5–6),
//! closed forms, the inertia-match optimum, and random constructive cases.

use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rbr::design::structures;
use rbr::design::{self, Design};
use rbr::model::{self, Model};
use std::path::Path;
mod common;

const PAPER_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/chen-yao-3dof-mp.toml");

fn paper_with_k2(k2: f64) -> Design {
    let text = std::fs::read_to_string(PAPER_MODEL)
        .unwrap()
        .replace("share_ratio = 1.0", &format!("share_ratio = {k2:?}"));
    design::design(&model::parse(&text).unwrap()).unwrap()
}

fn paper() -> Design {
    design::design(&model::load(Path::new(PAPER_MODEL)).unwrap()).unwrap()
}

/// M_p of Eq. (32), kg m^2, and I_m = 1e-5 kg m^2.
const M: [[f64; 3]; 3] = [
    [20000e-7, -7000e-7, -9000e-7],
    [-7000e-7, 30000e-7, 0.0],
    [-9000e-7, 0.0, 40000e-7],
];
const I_M: f64 = 1e-5;

/// Eqs. (28a)–(28g) with the corrections of the seed's typos (M_p(1,2)^2 in (28f), 1/I_m
/// in (28g)); signs of Tables 5 (d) and 6 (a). Returns (b21, b31, b33, a11, a22, a33, a44).
fn closed_form(k2: f64) -> [f64; 7] {
    let (m11, m12, m13, m22, m33) = (M[0][0], M[0][1], M[0][2], M[1][1], M[2][2]);
    let b21 = m12 * m33 / ((k2 + 1.0) * m13 * m13);
    let b31 = m33 / ((k2 + 1.0) * m13);
    let b33 = -k2 * m13 / m12;
    let a11 = ((k2 + 1.0) * m13 * m13 / (I_M * m33)).sqrt();
    let a22 = -(m11 / I_M - (k2 + 1.0) * m13 * m13 / (I_M * m33)).sqrt();
    let a33 = (m12 * m12 * m33 / (k2 * (k2 + 1.0) * I_M * m13 * m13)).sqrt();
    let a44 = (m22 / I_M - m12 * m12 * m33 / (k2 * I_M * m13 * m13)).sqrt();
    [b21, b31, b33, a11, a22, a33, a44]
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn eq33_range_of_k2() {
    // Eqs. (30) (with M_p(1,3)^2) and (31): 0.81 < k^2 < 8.88.
    let lo = M[0][1].powi(2) * M[2][2] / (M[0][2].powi(2) * M[1][1]);
    let hi = M[0][0] * M[2][2] / M[0][2].powi(2) - 1.0;
    assert!((lo - 0.8066).abs() < 5e-5 && (hi - 8.8765).abs() < 5e-5);
    let d = paper();
    assert_eq!(d.label, "g^2s^2-7");
    let f = &d.free[0];
    assert_eq!(
        (f.joint, f.line, f.reference_line),
        (3, 3, 1),
        "the paper's k = A(3,3)/A(3,1)"
    );
    let (a, b) = (f.range.0.unwrap(), f.range.1.unwrap());
    assert!(rel(a, lo) < 1e-6, "lower {a} vs {lo}");
    assert!(rel(b, hi) < 1e-6, "upper {b} vs {hi}");
    assert_eq!(format!("{a:.2} < k^2 < {b:.2}"), "0.81 < k^2 < 8.88");
    assert!(
        f.lower_limit.contains("A(2,4)"),
        "a44 vanishes at the lower end (28g)"
    );
    assert!(
        f.upper_limit.contains("A(1,2)"),
        "a22 vanishes at the upper end (28e)"
    );
}

#[test]
fn eqs34_to_38_for_k2_equal_1() {
    let d = paper();
    let a = d.a();
    let inner = design::from_rows(&d.inner);
    let [b21, b31, b33, a11, a22, a33, a44] = closed_form(1.0);
    // Exact values (DESIGN.md §3) and the closed form.
    for (got, want, exact) in [
        (inner[(1, 0)], b21, -1.7284),
        (inner[(2, 0)], b31, -2.2222),
        (inner[(2, 2)], b33, -1.2857),
        (d.outer[0], a11, 6.3640),
        (d.outer[1], a22, -12.6293),
        (d.outer[2], a33, 10.9994),
        (d.outer[3], a44, 7.6174),
    ] {
        assert!(rel(got, want) < 1e-9, "{got} vs closed form {want}");
        assert!((got - exact).abs() < 5e-5, "{got} vs {exact}");
    }
    // Printed digits of Eqs. (34), (36).
    let printed_inner = [(1, 0, -1.73), (2, 0, -2.22), (2, 2, -1.29)];
    for (j, k, v) in printed_inner {
        assert!((inner[(j, k)] - v).abs() <= 0.005, "b{}{}", j + 1, k + 1);
    }
    for (k, v) in [6.36, -12.63, 11.00, 7.62].into_iter().enumerate() {
        assert!((d.outer[k] - v).abs() <= 0.005, "a{}{}", k + 1, k + 1);
    }
    // Eq. (35), Eq. (37): the inner matrix's fixed ones and the pattern.
    assert_eq!(inner[(0, 0)], 1.0);
    assert_eq!(inner[(0, 1)], 1.0);
    assert_eq!(inner[(1, 2)], 1.0);
    assert_eq!(inner[(1, 3)], 1.0);
    // Eq. (38): A = A_i A_o. The paper prints products of its rounded factors
    // (-14.12 = 6.36 x -2.22, -14.19 = 11.00 x -1.29); the exact A(3,1) = A(3,3) = -14.1421.
    let printed = [
        [6.36, -12.63, 0.0, 0.0],
        [-11.00, 0.0, 11.00, 7.62],
        [-14.12, 0.0, -14.19, 0.0],
    ];
    let rounded_product = |j: usize, k: usize| {
        (d.outer[k] * 100.0).round() / 100.0 * (inner[(j, k)] * 100.0).round() / 100.0
    };
    for j in 0..3 {
        for k in 0..4 {
            assert!(
                (rounded_product(j, k) - printed[j][k]).abs() <= 0.006,
                "A({},{}) printed",
                j + 1,
                k + 1
            );
        }
    }
    assert!((a[(2, 2)] + 14.1421).abs() < 5e-5 && (a[(2, 0)] + 14.1421).abs() < 5e-5);
    assert!((a[(1, 0)] + 10.9994).abs() < 5e-5);
    assert!(d.residual < 1e-12);
}

#[test]
fn eq38_times_input_inertia_gives_eq32_back() {
    // Eq. (6) with the printed (rounded) A: A A^T I_m = M_p within the rounding of A.
    let a = DMatrix::from_row_slice(
        3,
        4,
        &[
            6.36, -12.63, 0.0, 0.0, -11.00, 0.0, 11.00, 7.62, -14.12, 0.0, -14.19, 0.0,
        ],
    );
    let m = &a * a.transpose() * I_M;
    let mp = DMatrix::from_fn(3, 3, |i, j| M[i][j]);
    assert!((&m - &mp).amax() < 0.005 * 4e-3, "{m}");
}

#[test]
fn closed_form_across_the_k2_range() {
    for k2 in [0.85, 1.0, 2.0, 4.5, 8.5] {
        let d = paper_with_k2(k2);
        let inner = design::from_rows(&d.inner);
        let cf = closed_form(k2);
        let got = [
            inner[(1, 0)],
            inner[(2, 0)],
            inner[(2, 2)],
            d.outer[0],
            d.outer[1],
            d.outer[2],
            d.outer[3],
        ];
        for (g, w) in got.iter().zip(cf) {
            assert!(rel(*g, w) < 1e-9, "k^2 = {k2}: {g} vs {w}");
        }
        assert!(d.backlash_free);
    }
}

#[test]
fn k2_outside_eq33_is_rejected_with_the_range() {
    let text = std::fs::read_to_string(PAPER_MODEL)
        .unwrap()
        .replace("share_ratio = 1.0", "share_ratio = 10.0");
    let err = design::design(&model::parse(&text).unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("outside the feasible range") || err.contains("beyond a boundary"),
        "{err}"
    );
    assert!(err.contains("8.87"), "names the bound: {err}");
}

#[test]
fn table5_inner_sign_combinations() {
    let d = paper();
    let t = d.inner_signs.as_ref().unwrap();
    assert_eq!(t.elements, vec!["b21", "b31", "b33"]);
    // Table 5 (a)-(d): sign(b21 b31 / b33) = - (Eq. 10).
    assert_eq!(
        t.cancelling,
        vec![
            vec![1, 1, -1],
            vec![1, -1, 1],
            vec![-1, 1, 1],
            vec![-1, -1, -1]
        ]
    );
    // M_p(1,2), M_p(1,3) < 0 select case (d), Eqs. (11)-(13).
    assert_eq!(t.matching, vec![vec![-1, -1, -1]]);
    assert_eq!(d.chosen_inner_signs, vec![-1, -1, -1]);
}

#[test]
fn table6_outer_sign_combinations_with_corrected_eq24() {
    let d = paper();
    // Table 6 (a), (b); Eqs. (22), (23), and (24) corrected: sign(a11) = +sign(a44).
    let expected = vec![vec![1, -1, 1, 1], vec![-1, 1, -1, -1]];
    assert_eq!(d.outer_signs.row_rule, expected);
    assert_eq!(d.outer_signs.exact, expected);
    let s: Vec<f64> = d.outer.iter().map(|v| v.signum()).collect();
    assert_eq!(s, vec![1.0, -1.0, 1.0, 1.0], "case (a) chosen");
    assert_eq!(s[0], s[3], "Eq. (24) as corrected");
    assert_eq!(s[0], -s[1]);
    assert_eq!(s[0], s[2]);
}

#[test]
fn null_vector_has_the_motor_directions_signs() {
    let d = paper();
    assert!(d.backlash_free && d.row_rule_holds);
    let v = &d.null_vector;
    let ratios: Vec<f64> = v.iter().map(|x| x / v[0]).collect();
    let expected = [1.0, 0.504, -1.0, 2.888];
    for (r, e) in ratios.iter().zip(expected) {
        assert!((r - e).abs() < 1e-3, "{ratios:?}");
    }
    let a = d.a();
    assert!(
        (&a * DVector::from_column_slice(v)).amax() < 1e-12 * a.amax(),
        "A v = 0"
    );
    let signs: Vec<i8> = v.iter().map(|x| x.signum() as i8).collect();
    assert_eq!(signs, vec![1, 1, -1, 1], "Eq. (21)");
}

#[test]
fn inertia_match_identity_and_acceleration_capacity() {
    let d = paper();
    let mp = d.m_p_matrix();
    let gg = design::acceleration_ellipsoid(&mp, &d.a(), &d.input_inertia);
    let target = mp.clone().try_inverse().unwrap() / (4.0 * I_M);
    assert!(
        (&gg - &target).amax() < 1e-9 * target.amax(),
        "G G^T = M_p^-1 / (4 I)"
    );
    assert!(d.acceleration.identity_residual < 1e-12);
    // Capacity: sqrt of the smallest eigenvalue of M_p^-1 / (4 I).
    let lmin = target.symmetric_eigen().eigenvalues.min();
    assert!(rel(d.acceleration.capacity, lmin.sqrt()) < 1e-9);
}

/// Smallest eigenvalue of a symmetric matrix.
fn lambda_min(m: &DMatrix<f64>) -> f64 {
    m.clone().symmetric_eigen().eigenvalues.min()
}

#[test]
fn perturbed_ratios_never_give_a_larger_acceleration_ellipsoid() {
    // Loewner order: G G^T at the inertia match dominates that of any other A.
    for model_path in [
        PAPER_MODEL,
        concat!(env!("CARGO_MANIFEST_DIR"), "/models/planar-2dof.toml"),
    ] {
        let m = model::load(Path::new(model_path)).unwrap();
        let d = design::design(&m).unwrap();
        let (mp, a, w) = (d.m_p_matrix(), d.a(), d.input_inertia.clone());
        let best = design::acceleration_ellipsoid(&mp, &a, &w);
        let scale = best.amax();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut candidates: Vec<DMatrix<f64>> = vec![&a * 0.7, &a * 1.4];
        for _ in 0..300 {
            let eps = rng.random_range(0.001..0.5);
            candidates.push(a.map(|v| v * (1.0 + eps * rng.random_range(-1.0..1.0))));
        }
        for c in &candidates {
            let other = design::acceleration_ellipsoid(&mp, c, &w);
            assert!(
                lambda_min(&(&best - &other)) > -1e-9 * scale,
                "a perturbed design accelerates more"
            );
        }
        let scaled = design::acceleration_ellipsoid(&mp, &(&a * 1.4), &w);
        assert!(
            lambda_min(&(&best - &scaled)) > 1e-6 * scale,
            "scaling by 1.4 is strictly worse"
        );
    }
}

#[test]
fn log_centre_criterion_without_given_parameters() {
    let text = std::fs::read_to_string(PAPER_MODEL).unwrap().replace(
        "free = [{ joint = 3, line = 3, reference_line = 1, share_ratio = 1.0 }]",
        "",
    );
    let d = design::design(&model::parse(&text).unwrap()).unwrap();
    assert_eq!(d.criterion, design::Criterion::LogCentre);
    let f = &d.free[0];
    let centre = (f.range.0.unwrap() * f.range.1.unwrap()).sqrt();
    assert!(
        rel(f.share_ratio, centre) < 2e-3,
        "{} vs {centre}",
        f.share_ratio
    ); // centred on boundaries resolved to 1e-3
    assert!(d.residual < 1e-12 && d.backlash_free);
}

#[test]
fn structure_chosen_when_not_given() {
    let text = std::fs::read_to_string(PAPER_MODEL)
        .unwrap()
        .replace("structure = \"g^2s^2-7\"", "")
        .replace(
            "free = [{ joint = 3, line = 3, reference_line = 1, share_ratio = 1.0 }]",
            "",
        );
    let d = design::design(&model::parse(&text).unwrap()).unwrap();
    assert_eq!(
        d.label, "g^2s^2-7",
        "sparsest admissible, motors nearest the base"
    );
    let two = design::design(
        &model::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/models/planar-2dof.toml"
        )))
        .unwrap(),
    )
    .unwrap();
    assert_eq!(two.label, "g^2s-2");
    assert!(two.backlash_free && two.residual < 1e-12);
}

/// Random A with the pattern, M_p = A W A^T, motor directions from A's null vector: the
/// solver must find a design (not necessarily this A) that matches and is backlash-free.
#[test]
fn constructive_designs_for_every_admissible_structure_n2_to_n4() {
    let mut rng = ChaCha8Rng::seed_from_u64(2000);
    let mut tried = 0;
    for n in 2..=4 {
        for p in structures::enumerate(n) {
            let k = n + 1;
            let w: Vec<f64> = (0..k).map(|_| rng.random_range(0.5..2.0) * 1e-5).collect();
            let a = DMatrix::from_fn(n, k, |j, c| {
                if p.is_nonzero(j, c) {
                    let s = if rng.random_range(0.0..1.0) < 0.5 {
                        -1.0
                    } else {
                        1.0
                    };
                    s * rng.random_range(2.0..20.0)
                } else {
                    0.0
                }
            });
            let wm = DMatrix::from_diagonal(&DVector::from_column_slice(&w));
            let mp = &a * &wm * a.transpose();
            let zeros = design::zero_elements(&mp);
            if structures::admissibility(&p, &zeros).is_err() {
                continue;
            }
            let direction: Vec<i8> = design::family::signed_minors(&a)
                .iter()
                .map(|v| v.signum() as i8)
                .collect();
            let m = Model {
                path: "constructive".into(),
                name: format!("random-{}", p.label),
                m_p: mp.clone(),
                input_inertia: w.clone(),
                direction: direction.clone(),
                arm: None,
                reading: None,
                axis_tolerances: Default::default(),
                structure: Some(p.label.clone()),
                free: vec![],
                gear_match: true,
                gears: Default::default(),
                torque_max: None,
                preload_fraction: 0.05,
                plant: None,
                verify: Default::default(),
            };
            tried += 1;
            let d = design::design(&m).unwrap_or_else(|e| panic!("{}: {e}", p.label));
            assert!(d.residual < 1e-9, "{}: residual {}", p.label, d.residual);
            assert!(d.backlash_free, "{}", p.label);
            let signs: Vec<i8> = d.null_vector.iter().map(|v| v.signum() as i8).collect();
            assert_eq!(signs, direction, "{}", p.label);
            let da = d.a();
            for j in 0..n {
                for c in 0..k {
                    assert_eq!(
                        da[(j, c)] != 0.0,
                        p.is_nonzero(j, c),
                        "{}: pattern kept",
                        p.label
                    );
                }
            }
        }
    }
    eprintln!("{tried} structures designed from random A (n = 2..4)");
    assert!(tried > 300, "{tried} structures designed");
}

#[test]
fn the_ranking_passes_over_a_design_whose_preload_ring_overloads_the_motors() {
    // so101-3dof: the sparsest structure, g^3e-5, has a null vector whose smallest share is
    // 0.0024 of its largest, so holding that motor at its preload (5 % of its limit) would
    // take 425 x that preload on another motor. The ranking takes the next structure whose
    // ring fits (largest / smallest share at most 1 / 0.05 = 20); named, g^3e-5 is designed.
    let mut m = common::model("so101-3dof");
    let d = design::design(&m).unwrap();
    let share = |d: &Design| {
        let a: Vec<f64> = d.null_vector.iter().map(|x| x.abs()).collect();
        a.iter().copied().fold(f64::INFINITY, f64::min) / a.iter().copied().fold(0.0, f64::max)
    };
    assert_ne!(d.label, "g^3e-5");
    assert!(
        share(&d) >= m.preload_fraction,
        "{}: {}",
        d.label,
        share(&d)
    );
    assert!(
        d.passed_over
            .iter()
            .any(|(l, why)| l == "g^3e-5" && why.contains("preload"))
    );
    m.structure = Some("g^3e-5".into());
    let named = design::design(&m).unwrap();
    assert!(share(&named) < m.preload_fraction, "{}", share(&named));
}
