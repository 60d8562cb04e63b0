//! Structure matrices of an n-dof RBR mechanism with n+1 inputs (paper §2–4).
//!
//! A structure matrix `A` (n x (n+1)) maps motor torques to joint torques, `tau = A xi`.
//! Only its *pattern* (which elements are non-zero) is chosen here: column k is the
//! transmission line of motor k and its non-zeros are the joints `first..=last` it drives
//! (C3). The motor sits on the axis of joint `first` (`g`, `s`, `e`, … in labels).

use serde::Serialize;
use std::fmt;

mod paper;

/// Highest number of joints supported by enumeration and design.
pub use crate::spec::MAX_DOF;

/// Letters naming the joint axis a motor sits on, joint 1 first: ground, shoulder, elbow
/// (the paper's), then wrist 1, wrist 2 (pitch) and flange for joints 4–6.
pub const AXIS_LETTERS: [&str; MAX_DOF] = ["g", "s", "e", "w", "p", "f"];

/// The joints one transmission line drives: rows `first..=last` of its column (0-based).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, schemars::JsonSchema,
)]
pub struct LineSpan {
    /// Joint whose axis carries the motor (first non-zero row).
    pub first: usize,
    /// Last joint the line drives (last non-zero row).
    pub last: usize,
}

impl LineSpan {
    /// Whether the line drives joint `j`.
    pub fn covers(&self, j: usize) -> bool {
        self.first <= j && j <= self.last
    }
    /// Number of joints driven (non-zeros of the column).
    pub fn len(&self) -> usize {
        self.last - self.first + 1
    }
}

/// A structure-matrix pattern satisfying C1–C4, columns in canonical order
/// (motor joint ascending, then longer lines first).
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, schemars::JsonSchema)]
pub struct StructurePattern {
    /// Label such as `g^2s^2-7` (paper's numbering for n = 2, 3).
    pub label: String,
    /// Number of joints n.
    pub dof: usize,
    /// Column k: the span of transmission line k.
    pub lines: Vec<LineSpan>,
}

impl StructurePattern {
    /// Number of non-zero elements of A.
    pub fn nnz(&self) -> usize {
        self.lines.iter().map(LineSpan::len).sum()
    }
    /// Whether element (j, k) of A is structurally non-zero.
    pub fn is_nonzero(&self, j: usize, k: usize) -> bool {
        self.lines[k].covers(j)
    }
    /// Rows of 0/1, joint 1 first.
    pub fn rows(&self) -> Vec<Vec<u8>> {
        (0..self.dof)
            .map(|j| self.lines.iter().map(|l| l.covers(j) as u8).collect())
            .collect()
    }
    /// Joint (1-based) carrying each motor.
    pub fn motor_joints(&self) -> Vec<usize> {
        self.lines.iter().map(|l| l.first + 1).collect()
    }
    /// Number of lines driving both joints i and j: the terms of element (i, j) of `A W A^T`.
    pub fn coupling_count(&self, i: usize, j: usize) -> usize {
        self.lines
            .iter()
            .filter(|l| l.covers(i) && l.covers(j))
            .count()
    }
    /// Pattern written as rows of `#` and `0` separated by `/`, as printed in the paper.
    pub fn rows_text(&self) -> String {
        self.rows()
            .iter()
            .map(|r| {
                r.iter()
                    .map(|&b| if b == 1 { '#' } else { '0' })
                    .collect::<String>()
            })
            .collect::<Vec<_>>()
            .join("/")
    }
    /// Series name from the motor locations, e.g. `g^2se`.
    pub fn series(&self) -> String {
        series_name(&self.lines)
    }
}

fn series_name(lines: &[LineSpan]) -> String {
    let mut s = String::new();
    for (j, letter) in AXIS_LETTERS.iter().enumerate() {
        let count = lines.iter().filter(|l| l.first == j).count();
        match count {
            0 => {}
            1 => s.push_str(letter),
            c => s.push_str(&format!("{letter}^{c}")),
        }
    }
    s
}

/// Why a pattern cannot be an RBR structure matrix, or cannot match a given M_p.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub enum Inadmissible {
    /// Axiom 1: M_p(i, j) != 0 but no line drives both joints, so (A W A^T)(i, j) = 0.
    NoCoupling { i: usize, j: usize },
    /// Axiom 2: M_p(i, j) = 0 but exactly one line drives both joints, so its single
    /// term in (A W A^T)(i, j) cannot vanish.
    SingleCoupling { i: usize, j: usize },
    /// Not enough unknowns: non-zeros of A must exceed the equations of M_p = A W A^T
    /// that are not trivially satisfied.
    TooFewUnknowns { nnz: usize, equations: usize },
}

impl fmt::Display for Inadmissible {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Inadmissible::NoCoupling { i, j } => write!(
                f,
                "Axiom 1: M_p({},{}) is non-zero but no transmission line drives both joints {} and {}",
                i + 1,
                j + 1,
                i + 1,
                j + 1
            ),
            Inadmissible::SingleCoupling { i, j } => write!(
                f,
                "Axiom 2: M_p({},{}) is zero but exactly one transmission line drives both joints, so its term cannot cancel",
                i + 1,
                j + 1
            ),
            Inadmissible::TooFewUnknowns { nnz, equations } => write!(
                f,
                "count rule: {nnz} non-zeros of A are not more than the {equations} equations of M_p = A W A^T"
            ),
        }
    }
}

/// Off-diagonal elements of M_p that are zero, as unordered pairs (0-based, i < j).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub struct ZeroElements {
    pairs: Vec<(usize, usize)>,
}

impl ZeroElements {
    /// From (i, j) pairs in any order; (i, i) pairs are rejected by the caller's validation.
    pub fn new(pairs: impl IntoIterator<Item = (usize, usize)>) -> Self {
        let mut pairs: Vec<_> = pairs
            .into_iter()
            .map(|(i, j)| (i.min(j), i.max(j)))
            .collect();
        pairs.sort_unstable();
        pairs.dedup();
        ZeroElements { pairs }
    }
    /// Whether M_p(i, j) is zero.
    pub fn contains(&self, i: usize, j: usize) -> bool {
        self.pairs.binary_search(&(i.min(j), i.max(j))).is_ok()
    }
    /// The zero pairs, sorted.
    pub fn pairs(&self) -> &[(usize, usize)] {
        &self.pairs
    }
}

/// Counts behind an admissible pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub struct Admissibility {
    /// Non-zeros of A (unknowns).
    pub nnz: usize,
    /// Equations of M_p = A W A^T that are not trivially satisfied.
    pub equations: usize,
    /// Expected dimension of the solution family: nnz - equations.
    pub free_parameters: usize,
}

/// Axioms 1 and 2 with the count rule, applied per element of M_p.
pub fn admissibility(
    p: &StructurePattern,
    zeros: &ZeroElements,
) -> Result<Admissibility, Inadmissible> {
    let n = p.dof;
    let mut trivial = 0;
    for i in 0..n {
        for j in i + 1..n {
            let c = p.coupling_count(i, j);
            match (zeros.contains(i, j), c) {
                (false, 0) => return Err(Inadmissible::NoCoupling { i, j }),
                (true, 1) => return Err(Inadmissible::SingleCoupling { i, j }),
                (true, 0) => trivial += 1,
                _ => {}
            }
        }
    }
    let equations = n * (n + 1) / 2 - trivial;
    let nnz = p.nnz();
    if nnz <= equations {
        return Err(Inadmissible::TooFewUnknowns { nnz, equations });
    }
    Ok(Admissibility {
        nnz,
        equations,
        free_parameters: nnz - equations,
    })
}

/// Every span of an n-joint chain in canonical order (first ascending, longer first).
fn all_spans(n: usize) -> Vec<LineSpan> {
    let mut v = Vec::new();
    for first in 0..n {
        for last in (first..n).rev() {
            v.push(LineSpan { first, last });
        }
    }
    v
}

/// C2: every n x n submatrix left after deleting one column is structurally non-singular,
/// i.e. after deleting any line the joints can still be matched to distinct lines.
///
/// One matching of all joints is found greedily (each joint in order takes the free line
/// covering it that ends first, exact for interval patterns); a line can be deleted iff
/// it is unmatched or reachable from an unmatched line by an alternating path.
fn every_deletion_nonsingular(n: usize, lines: &[LineSpan]) -> bool {
    let k = lines.len();
    let mut rows_of = [0u32; MAX_DOF + 1];
    for (c, l) in lines.iter().enumerate() {
        rows_of[c] = ((1u32 << (l.last + 1)) - 1) & !((1u32 << l.first) - 1);
    }
    let mut matched_line = [0usize; MAX_DOF];
    let mut free = (1u32 << k) - 1;
    for (row, m) in matched_line.iter_mut().enumerate().take(n) {
        let ends_first = (0..k)
            .filter(|&c| free & (1 << c) != 0 && rows_of[c] & (1 << row) != 0)
            .min_by_key(|&c| lines[c].last);
        match ends_first {
            Some(c) => {
                *m = c;
                free &= !(1 << c);
            }
            None => return false,
        }
    }
    let mut reach = free;
    loop {
        let rows = (0..k)
            .filter(|&c| reach & (1 << c) != 0)
            .fold(0, |acc, c| acc | rows_of[c]);
        let next = (0..n)
            .filter(|&r| rows & (1 << r) != 0)
            .fold(reach, |acc, r| acc | 1 << matched_line[r]);
        if next == reach {
            return reach == (1u32 << k) - 1;
        }
        reach = next;
    }
}

/// All patterns for `dof` joints (1..=MAX_DOF) satisfying C1–C4, each once up to column
/// order, labelled and in label order.
pub fn enumerate(dof: usize) -> Vec<StructurePattern> {
    assert!((1..=MAX_DOF).contains(&dof), "dof must be 1..={MAX_DOF}");
    let spans = all_spans(dof);
    // Subtrees by the second line (the first is always a line from joint 1), shared out
    // over the available cores; the result is sorted afterwards, so it does not depend
    // on the split.
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .min(8);
    let roots: Vec<(usize, usize)> = (0..spans.len())
        .filter(|&a| spans[a].first == 0)
        .flat_map(|a| (a..spans.len()).map(move |b| (a, b)))
        .collect();
    let found: Vec<Vec<LineSpan>> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|t| {
                let (spans, roots) = (&spans, &roots);
                scope.spawn(move || {
                    let mut found = Vec::new();
                    for &(a, b) in roots.iter().skip(t).step_by(threads) {
                        let mut current = Vec::with_capacity(dof + 1);
                        let mut coverage = vec![0usize; dof];
                        push(spans[a], &mut current, &mut coverage);
                        extend_from(dof, spans, b, &mut current, &mut coverage, &mut found);
                    }
                    found
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("enumeration worker"))
            .collect()
    });
    label_all(dof, found)
}

/// Add span `idx` to `current`, then continue the depth-first search from it.
fn extend_from(
    n: usize,
    spans: &[LineSpan],
    idx: usize,
    current: &mut Vec<LineSpan>,
    coverage: &mut [usize],
    found: &mut Vec<Vec<LineSpan>>,
) {
    push(spans[idx], current, coverage);
    extend(n, spans, idx, current, coverage, found);
    let s = current.pop().expect("pushed above");
    for c in &mut coverage[s.first..=s.last] {
        *c -= 1;
    }
}

/// Append a line and count the joints it drives.
fn push(s: LineSpan, current: &mut Vec<LineSpan>, coverage: &mut [usize]) {
    current.push(s);
    for c in &mut coverage[s.first..=s.last] {
        *c += 1;
    }
}

/// Depth-first over non-decreasing span indices (a multiset = C4).
fn extend(
    n: usize,
    spans: &[LineSpan],
    from: usize,
    current: &mut Vec<LineSpan>,
    coverage: &mut [usize],
    found: &mut Vec<Vec<LineSpan>>,
) {
    if current.len() == n + 1 {
        if coverage.iter().all(|&c| c >= 2) && every_deletion_nonsingular(n, current) {
            found.push(current.clone());
        }
        return;
    }
    for (idx, &s) in spans.iter().enumerate().skip(from) {
        // Joints above s.first are final: each needs two lines (C1), and together one line
        // more than their number (C2 with any of those lines deleted).
        let above = current.iter().take_while(|l| l.first < s.first).count();
        if (s.first > 0 && above <= s.first) || coverage[..s.first].iter().any(|&c| c < 2) {
            break; // spans are ordered by `first`: later ones leave even more joints above
        }
        // Joints from s.first down need one line more than their number, from the lines
        // already reaching them and the ones still to come (s among them).
        let remaining = n + 1 - current.len();
        let reaching = current.iter().filter(|l| l.last >= s.first).count();
        if reaching + remaining < n - s.first + 1 {
            continue;
        }
        extend_from(n, spans, idx, current, coverage, found);
    }
}

/// Label patterns: the paper's numbering for n = 2, 3 (Tables 1 and 2); otherwise series
/// in order of motor locations (more motors nearer the base first), and within a series
/// by non-zeros descending, then line ends descending (joint 1's lines first).
fn label_all(dof: usize, found: Vec<Vec<LineSpan>>) -> Vec<StructurePattern> {
    let mut keyed: Vec<(u64, Vec<LineSpan>)> =
        found.into_iter().map(|l| (sort_key(dof, &l), l)).collect();
    keyed.sort_unstable_by_key(|e| e.0);
    let mut out = Vec::with_capacity(keyed.len());
    let mut number = 0;
    let mut series = (u64::MAX, String::new());
    for (key, lines) in keyed {
        let motors = key >> 42;
        if motors != series.0 {
            series = (motors, series_name(&lines));
            number = 0;
        }
        number += 1;
        out.push(StructurePattern {
            label: format!("{}-{number}", series.1),
            dof,
            lines,
        });
    }
    out
}

/// Label order packed in a u64: motor joints (series), the paper's position, non-zeros
/// descending, line ends descending; 3 bits a joint number (n <= 6, n + 1 <= 7 lines).
fn sort_key(dof: usize, lines: &[LineSpan]) -> u64 {
    let pack =
        |values: &mut dyn Iterator<Item = usize>| values.fold(0u64, |acc, v| acc << 3 | v as u64);
    let firsts = pack(&mut lines.iter().map(|l| l.first));
    let paper = match paper::rank(dof, lines) {
        (0, i) => i as u64,
        _ => 0xfff,
    };
    let sparsity = 63 - lines.iter().map(LineSpan::len).sum::<usize>() as u64;
    let ends = pack(&mut lines.iter().map(|l| 7 - l.last));
    firsts << 42 | paper << 30 | sparsity << 24 | ends
}

/// Patterns admissible for an M_p with the given zero off-diagonal elements, ranked:
/// sparsest first, then motors nearest the base (smallest sum of motor joints), then label.
pub fn admissible(dof: usize, zeros: &ZeroElements) -> Vec<(StructurePattern, Admissibility)> {
    let mut v: Vec<_> = enumerate(dof)
        .into_iter()
        .enumerate()
        .filter_map(|(order, p)| admissibility(&p, zeros).ok().map(|a| (order, p, a)))
        .collect();
    v.sort_by_key(|(order, p, a)| {
        let motor_sum: usize = p.lines.iter().map(|l| l.first).sum();
        (a.nnz, motor_sum, *order)
    });
    v.into_iter().map(|(_, p, a)| (p, a)).collect()
}

/// Look a pattern up by label for `dof` joints.
pub fn by_label(dof: usize, label: &str) -> Option<StructurePattern> {
    enumerate(dof).into_iter().find(|p| p.label == label)
}

/// The paper's printed Tables 1 and 2 as (label, rows text), for tests and docs.
pub fn paper_table(dof: usize) -> &'static [(&'static str, &'static str)] {
    paper::table(dof)
}

/// Every set of zero off-diagonal elements of an n x n M_p, by size then lexicographic:
/// the columns of the paper's Tables 3 and 4.
pub fn zero_sets(dof: usize) -> Vec<ZeroElements> {
    let pairs: Vec<(usize, usize)> = (0..dof)
        .flat_map(|i| (i + 1..dof).map(move |j| (i, j)))
        .collect();
    let mut sets: Vec<Vec<(usize, usize)>> = (0..1u64 << pairs.len())
        .map(|bits| {
            pairs
                .iter()
                .enumerate()
                .filter(|(b, _)| bits >> b & 1 == 1)
                .map(|(_, &p)| p)
                .collect()
        })
        .collect();
    sets.sort_by(|a, b| a.len().cmp(&b.len()).then(a.cmp(b)));
    sets.into_iter().map(ZeroElements::new).collect()
}

/// The paper's printed admissibility table (Table 3 for n = 2, Table 4 for n = 3): per
/// series, the pattern numbers in each column of [`zero_sets`].
pub fn printed_admissibility_table(
    dof: usize,
) -> &'static [(&'static str, &'static [&'static [usize]])] {
    match dof {
        2 => paper::TABLE_3_PRINTED,
        3 => paper::TABLE_4_PRINTED,
        _ => &[],
    }
}

/// Number of a pattern within its series (the `7` of `g^2s^2-7`).
pub fn number_in_series(p: &StructurePattern) -> usize {
    p.label
        .rsplit('-')
        .next()
        .and_then(|v| v.parse().ok())
        .expect("labels end in -number")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn c2_implies_c1_and_rejects_uncovered_rows() {
        // [##0; #0#] is g^2s-2; [##0; ##0] leaves joint 2 with only motor 1 and 2 … and
        // deleting column 1 keeps row 2 covered, but deleting both-row lines is singular.
        let ok = [
            LineSpan { first: 0, last: 1 },
            LineSpan { first: 0, last: 0 },
            LineSpan { first: 1, last: 1 },
        ];
        assert!(every_deletion_nonsingular(2, &ok));
        let bad = [
            LineSpan { first: 0, last: 1 },
            LineSpan { first: 0, last: 0 },
            LineSpan { first: 0, last: 0 },
        ];
        assert!(!every_deletion_nonsingular(2, &bad));
    }
}
