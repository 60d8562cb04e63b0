//! Structure matrices: the paper's Tables 1–4 and the enumeration for n = 1..6.

use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rbr::design::structures::{self, LineSpan, ZeroElements};
use std::collections::BTreeSet;

/// Canonical multiset of spans (first ascending, longer first).
fn canonical(mut v: Vec<LineSpan>) -> Vec<LineSpan> {
    v.sort_by(|a, b| a.first.cmp(&b.first).then(b.last.cmp(&a.last)));
    v
}

/// Independent enumeration: every assignment of a span to each of the n+1 columns (C3),
/// C1 by counting, C2 by the numerical rank of a matrix with random non-zeros on the
/// pattern (structural rank = rank for generic values), C4 by canonical de-duplication.
fn brute_force(n: usize) -> BTreeSet<Vec<LineSpan>> {
    let spans: Vec<LineSpan> = (0..n)
        .flat_map(|f| (f..n).map(move |l| LineSpan { first: f, last: l }))
        .collect();
    let k = n + 1;
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut out = BTreeSet::new();
    let total = spans.len().pow(k as u32);
    for code in 0..total {
        let mut c = code;
        let mut cols = Vec::with_capacity(k);
        for _ in 0..k {
            cols.push(spans[c % spans.len()]);
            c /= spans.len();
        }
        if cols.windows(2).any(|w| {
            (w[0].first, std::cmp::Reverse(w[0].last)) > (w[1].first, std::cmp::Reverse(w[1].last))
        }) {
            continue; // only canonical orderings: each multiset once
        }
        let c1 = (0..n).all(|j| cols.iter().filter(|s| s.covers(j)).count() >= 2);
        if !c1 {
            continue;
        }
        let a: DMatrix<f64> = DMatrix::from_fn(n, k, |j, c| {
            if cols[c].covers(j) {
                rng.random_range(0.5..2.0)
            } else {
                0.0
            }
        });
        let c2 = (0..k).all(|del| a.clone().remove_column(del).determinant().abs() > 1e-9);
        if c2 {
            out.insert(canonical(cols));
        }
    }
    out
}

#[test]
fn enumeration_matches_brute_force_for_n_up_to_4() {
    for n in 1..=4 {
        let ours: BTreeSet<Vec<LineSpan>> = structures::enumerate(n)
            .into_iter()
            .map(|p| p.lines)
            .collect();
        let reference = brute_force(n);
        assert_eq!(ours, reference, "n = {n}");
        assert_eq!(
            structures::enumerate(n).len(),
            ours.len(),
            "n = {n}: no pattern listed twice"
        );
    }
}

#[test]
fn counts_for_n_1_to_6() {
    // n = 2, 3: Chang & Tsai's 4 and 34 (paper §2); n = 1..4 are also checked against
    // the brute force above; n = 5, 6 are the values printed in docs/method.md.
    let counts: Vec<usize> = (1..=6).map(|n| structures::enumerate(n).len()).collect();
    assert_eq!(counts, vec![1, 4, 34, 442, 7670, 165476]);
}

#[test]
fn every_pattern_satisfies_c1_to_c4() {
    for n in 1..=5 {
        let all = structures::enumerate(n);
        let mut seen = BTreeSet::new();
        for p in &all {
            assert_eq!(p.lines.len(), n + 1);
            for j in 0..n {
                assert!(
                    p.lines.iter().filter(|l| l.covers(j)).count() >= 2,
                    "C1 {}",
                    p.label
                );
            }
            assert!(
                seen.insert(canonical(p.lines.clone())),
                "C4: {} twice",
                p.label
            );
        }
        let labels: BTreeSet<&str> = all.iter().map(|p| p.label.as_str()).collect();
        assert_eq!(labels.len(), all.len(), "labels unique for n = {n}");
    }
}

#[test]
fn table1_and_table2_labels_and_patterns() {
    for (n, expected) in [(2usize, 4usize), (3, 34)] {
        let all = structures::enumerate(n);
        let printed = structures::paper_table(n);
        assert_eq!(printed.len(), expected);
        assert_eq!(all.len(), expected);
        for (p, (label, rows)) in all.iter().zip(printed) {
            assert_eq!(p.label, *label);
            // Same pattern as printed, up to the order of columns.
            let printed_rows: Vec<&str> = rows.split('/').collect();
            let mut printed_cols: Vec<String> = (0..n + 1)
                .map(|k| {
                    printed_rows
                        .iter()
                        .map(|r| r.as_bytes()[k] as char)
                        .collect()
                })
                .collect();
            let ours_rows: Vec<String> = p.rows_text().split('/').map(str::to_string).collect();
            let mut ours_cols: Vec<String> = (0..n + 1)
                .map(|k| ours_rows.iter().map(|r| r.as_bytes()[k] as char).collect())
                .collect();
            printed_cols.sort();
            ours_cols.sort();
            assert_eq!(ours_cols, printed_cols, "{label}");
        }
    }
    let p = structures::by_label(3, "g^2s^2-7").unwrap();
    assert_eq!(p.rows_text(), "##00/#0##/#0#0"); // the form of Eq. (3)
    assert_eq!(p.motor_joints(), vec![1, 1, 2, 2]);
}

#[test]
fn labels_beyond_n3_follow_the_documented_scheme() {
    let all = structures::enumerate(4);
    assert_eq!(all[0].label, "g^5-1");
    assert_eq!(all[0].rows_text(), "#####/#####/#####/#####");
    // Within a series: non-zeros never increase.
    for w in all.windows(2) {
        if w[0].series() == w[1].series() {
            assert!(
                w[0].nnz() >= w[1].nnz(),
                "{} before {}",
                w[0].label,
                w[1].label
            );
        }
    }
    let six = structures::enumerate(6);
    assert!(
        six.iter().any(|p| p.label.starts_with("g^2sewpf-")),
        "joint letters g s e w p f"
    );
}

fn admissible_labels(n: usize, zeros: &[(usize, usize)]) -> Vec<String> {
    structures::admissible(n, &ZeroElements::new(zeros.iter().copied()))
        .into_iter()
        .map(|(p, _)| p.label)
        .collect()
}

#[test]
fn table3_reproduced() {
    let mut nonzero = admissible_labels(2, &[]);
    nonzero.sort();
    assert_eq!(nonzero, vec!["g^2s-1", "g^2s-2", "g^3-1", "g^3-2"]);
    let mut zero = admissible_labels(2, &[(0, 1)]);
    zero.sort();
    assert_eq!(zero, vec!["g^2s-1", "g^3-1", "g^3-2"]);
    // g^2s-2 fails for M_p(1,2) = 0 because only line 1 couples joints 1 and 2 (Axiom 2).
    let p = structures::by_label(2, "g^2s-2").unwrap();
    assert!(matches!(
        structures::admissibility(&p, &ZeroElements::new([(0, 1)])),
        Err(structures::Inadmissible::SingleCoupling { i: 0, j: 1 })
    ));
}

#[test]
fn table4_text_claims_26_admissible_for_zero_m23_sparsest_g2s2_7_and_g2se_4() {
    let list = structures::admissible(3, &ZeroElements::new([(1, 2)]));
    assert_eq!(list.len(), 26);
    let sparsest: Vec<&str> = list
        .iter()
        .filter(|(_, a)| a.nnz == 7)
        .map(|(p, _)| p.label.as_str())
        .collect();
    assert_eq!(sparsest, vec!["g^2s^2-7", "g^2se-4"]);
    assert!(list.iter().all(|(_, a)| a.nnz >= 7));
    // Preferred: motors nearer the base (joints 1,1,2,2 against 1,1,2,3).
    assert_eq!(list[0].0.label, "g^2s^2-7");
    assert_eq!(
        list[0].1.free_parameters, 1,
        "one free parameter: the paper's k"
    );
}

#[test]
fn admissibility_doc_is_current() {
    let doc = rbr::cli::tables::admissibility_comparison();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/admissibility-tables.md");
    if std::env::var_os("RBR_BLESS").is_some() {
        std::fs::write(path, &doc).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == doc,
        "docs/admissibility-tables.md is stale: run RBR_BLESS=1 cargo test --release admissibility_doc"
    );
    // Table 3 agrees with the print; Table 4 differs only where the print breaks its axioms.
    assert!(rbr::cli::tables::admissibility_differences(2).is_empty());
    let diffs = rbr::cli::tables::admissibility_differences(3);
    assert!(!diffs.is_empty());
    assert!(
        diffs
            .iter()
            .any(|d| d.label == "g^2s^2-5" && d.column == "non-zero M_p" && d.printed)
    );
}
