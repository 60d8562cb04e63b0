//! Sign relations of the inner and outer structure matrices (paper §5, Tables 5 and 6).
//!
//! `A = A_i A_o`: the inner matrix `A_i` has 1 at each column's first non-zero and
//! `b_jk` elsewhere; the outer matrix `A_o = diag(a_kk)` holds each line's first-stage
//! ratio. `M_p = A_i diag(w_k a_kk^2) A_i^T` fixes which signs of the `b_jk` can match
//! M_p; the motor directions fix the signs of the `a_kk`.

use crate::design::structures::{StructurePattern, ZeroElements};
use nalgebra::DMatrix;
use serde::Serialize;

/// Inner-sign combinations are listed only up to this many free signs (2^16 combinations).
pub const MAX_LISTED_SIGNS: usize = 16;

/// A sign: +1 or -1.
pub type Sign = i8;

/// The `b_jk` of a pattern (0-based (joint, line)), column by column.
pub fn inner_entries(p: &StructurePattern) -> Vec<(usize, usize)> {
    p.lines
        .iter()
        .enumerate()
        .flat_map(|(k, l)| (l.first + 1..=l.last).map(move |j| (j, k)))
        .collect()
}

/// Name of an inner element, e.g. `b21` (1-based joint, line).
pub fn inner_name(j: usize, k: usize) -> String {
    format!("b{}{}", j + 1, k + 1)
}

/// Sign of inner element (j, k) under `combo` (1 at a column's first non-zero).
fn inner_sign(
    p: &StructurePattern,
    entries: &[(usize, usize)],
    combo: &[Sign],
    j: usize,
    k: usize,
) -> Sign {
    if p.lines[k].first == j {
        return 1;
    }
    let idx = entries
        .iter()
        .position(|&e| e == (j, k))
        .expect("structural non-zero");
    combo[idx]
}

/// Signs of the terms `w_k a_kk^2 b_ik b_jk` of element (i, j) of `A W A^T`.
fn term_signs(
    p: &StructurePattern,
    entries: &[(usize, usize)],
    combo: &[Sign],
    i: usize,
    j: usize,
) -> Vec<Sign> {
    (0..p.lines.len())
        .filter(|&k| p.is_nonzero(i, k) && p.is_nonzero(j, k))
        .map(|k| inner_sign(p, entries, combo, i, k) * inner_sign(p, entries, combo, j, k))
        .collect()
}

/// Whether a combination lets every zero element of M_p cancel (terms of both signs).
pub fn cancels_zeros(p: &StructurePattern, zeros: &ZeroElements, combo: &[Sign]) -> bool {
    let entries = inner_entries(p);
    zeros.pairs().iter().all(|&(i, j)| {
        let t = term_signs(p, &entries, combo, i, j);
        t.is_empty() || (t.contains(&1) && t.contains(&-1))
    })
}

/// Whether a combination can also give every non-zero off-diagonal M_p(i, j) its sign.
pub fn matches_signs(
    p: &StructurePattern,
    m_p: &DMatrix<f64>,
    zeros: &ZeroElements,
    combo: &[Sign],
) -> bool {
    let entries = inner_entries(p);
    let n = p.dof;
    cancels_zeros(p, zeros, combo)
        && (0..n).all(|i| {
            (i + 1..n).all(|j| {
                zeros.contains(i, j) || {
                    let s = m_p[(i, j)].signum() as Sign;
                    term_signs(p, &entries, combo, i, j).contains(&s)
                }
            })
        })
}

/// All sign combinations of `count` signs, `+` before `-`, first sign most significant.
pub fn all_combinations(count: usize) -> impl Iterator<Item = Vec<Sign>> {
    (0..1u64 << count).map(move |bits| {
        (0..count)
            .map(|i| {
                if bits >> (count - 1 - i) & 1 == 0 {
                    1
                } else {
                    -1
                }
            })
            .collect()
    })
}

/// Table 5 for a pattern: the inner combinations that cancel the zero elements, and
/// which of them also match the signs of M_p. None if there are too many to list.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct InnerSignTable {
    /// Element names, e.g. `["b21", "b31", "b33"]`.
    pub elements: Vec<String>,
    /// Combinations that cancel the zero elements of M_p (Table 5).
    pub cancelling: Vec<Vec<Sign>>,
    /// Of those, the ones that also give M_p's non-zero elements their signs.
    pub matching: Vec<Vec<Sign>>,
}

/// Table 5 of a pattern for M_p, or None above [`MAX_LISTED_SIGNS`] free signs.
pub fn inner_table(
    p: &StructurePattern,
    m_p: &DMatrix<f64>,
    zeros: &ZeroElements,
) -> Option<InnerSignTable> {
    let entries = inner_entries(p);
    if entries.len() > MAX_LISTED_SIGNS {
        return None;
    }
    let cancelling: Vec<_> = all_combinations(entries.len())
        .filter(|c| cancels_zeros(p, zeros, c))
        .collect();
    let matching = cancelling
        .iter()
        .filter(|c| matches_signs(p, m_p, zeros, c))
        .cloned()
        .collect();
    Some(InnerSignTable {
        elements: entries.iter().map(|&(j, k)| inner_name(j, k)).collect(),
        cancelling,
        matching,
    })
}

/// Table 6 for a design: outer sign combinations (signs of a_11 … a_(n+1)(n+1)).
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct OuterSignTable {
    /// By the paper's row rule: in every joint, the partial torques `A(j,k) xi_k` of the
    /// lines driving it are not all of one sign (necessary).
    pub row_rule: Vec<Vec<Sign>>,
    /// By the exact rule: the null vector of A has exactly the motor directions' signs
    /// (up to an overall sign), so a preload exists with every motor in its direction.
    pub exact: Vec<Vec<Sign>>,
}

/// Table 6 from the inner matrix `a_i` (n x (n+1)) and motor directions.
pub fn outer_table(p: &StructurePattern, a_i: &DMatrix<f64>, direction: &[i8]) -> OuterSignTable {
    let k = p.lines.len();
    let u = super::family::signed_minors(a_i);
    let mut row_rule = Vec::new();
    let mut exact = Vec::new();
    for sigma in all_combinations(k) {
        let by_rows = (0..p.dof).all(|j| {
            let partial: Vec<f64> = (0..k)
                .filter(|&c| p.is_nonzero(j, c))
                .map(|c| a_i[(j, c)].signum() * f64::from(sigma[c]) * f64::from(direction[c]))
                .collect();
            partial.iter().any(|&s| s > 0.0) && partial.iter().any(|&s| s < 0.0)
        });
        if by_rows {
            row_rule.push(sigma.clone());
        }
        // Null vector of A_i diag(sigma |a|) is diag(sigma/|a|) u: signs sigma_k sign(u_k).
        let signs: Vec<i8> = (0..k).map(|c| sigma[c] * u[c].signum() as i8).collect();
        let same = signs.iter().zip(direction).all(|(s, d)| s == d);
        let opposite = signs.iter().zip(direction).all(|(s, d)| *s == -d);
        if (same || opposite) && u.iter().all(|&v| v != 0.0) {
            exact.push(sigma);
        }
    }
    OuterSignTable { row_rule, exact }
}
