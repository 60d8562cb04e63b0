//! Mesh contact as a linear complementarity problem (LCP).
//!
//! Find `z >= 0` with `w = M z + q >= 0` and `z_i w_i = 0` for every i. For a P-matrix `M`
//! (every principal minor positive: a symmetric positive definite matrix, or any matrix
//! whose symmetric part is positive definite) the problem has exactly one solution for
//! every `q`, and Murty's least-index principal pivoting method finds it in finitely many
//! pivots from any starting basis (Murty 1974; Cottle, Pang & Stone, *The Linear
//! Complementarity Problem*, 1992, sec. 4.2). A start other than `z = 0` is the same method
//! run on a principal pivot transform of `M`, again a P-matrix, so a warm start keeps the
//! guarantee.
//!
//! The method: the basis `B` (the indices where `z` may be non-zero) gives `z_B` from
//! `M_BB z_B = -q_B` and `w = M z + q`; if some basic value is negative, the least index
//! with a negative value (`z_i` for i in B, `w_i` otherwise) changes sides; else the
//! solution is found.

use nalgebra::{DMatrix, DVector};

/// Why a contact problem was not solved.
#[derive(Clone, Debug, PartialEq)]
pub enum ContactFailure {
    /// A principal submatrix was singular: `M` is not a P-matrix.
    Singular {
        /// Size of the basis whose submatrix was singular.
        basis: usize,
    },
    /// The pivot limit was reached (Murty's method terminates for a P-matrix; reaching the
    /// limit means `M` is not one, or rounding cycles).
    PivotLimit {
        /// Pivots taken.
        pivots: usize,
    },
    /// The problem data are not finite.
    NotFinite,
}

impl std::fmt::Display for ContactFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ContactFailure::Singular { basis } => write!(
                f,
                "the mesh contact problem's matrix is singular on {basis} loaded flanks (not a P-matrix)"
            ),
            ContactFailure::PivotLimit { pivots } => write!(
                f,
                "the mesh contact problem did not settle within {pivots} pivots"
            ),
            ContactFailure::NotFinite => write!(f, "the mesh contact problem is not finite"),
        }
    }
}

/// A solved LCP.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// `z >= 0`.
    pub z: DVector<f64>,
    /// `w = M z + q >= 0`.
    pub w: DVector<f64>,
    /// Principal pivots taken from the starting basis.
    pub pivots: usize,
}

/// Relative rounding allowance of the sign tests: a value counts as negative only below
/// `-TOLERANCE` times its scale (`|q|_inf` for w, `|q|_inf / M_ii` for `z_i`). Far below
/// any force the meshes resolve (1e-12 of the largest free penetration rate), and above
/// the rounding of a solve with condition numbers up to ~1e3.
pub const TOLERANCE: f64 = 1e-12;

/// Solve `LCP(M, q)` by Murty's least-index principal pivoting, starting from `basis`
/// (`true`: z may be non-zero there) and leaving the solution's basis in it.
pub fn solve(
    m: &DMatrix<f64>,
    q: &DVector<f64>,
    basis: &mut [bool],
) -> Result<Solution, ContactFailure> {
    let size = q.len();
    assert_eq!(m.shape(), (size, size), "M is square and matches q");
    assert_eq!(basis.len(), size, "a basis flag per index");
    if !(m.iter().all(|x| x.is_finite()) && q.iter().all(|x| x.is_finite())) {
        return Err(ContactFailure::NotFinite);
    }
    let scale = q.amax().max(f64::MIN_POSITIVE);
    let limit = pivot_limit(size);
    let mut pivots = 0;
    loop {
        let active: Vec<usize> = (0..size).filter(|&i| basis[i]).collect();
        let mut z = DVector::zeros(size);
        if !active.is_empty() {
            let sub =
                DMatrix::from_fn(active.len(), active.len(), |r, c| m[(active[r], active[c])]);
            let rhs = DVector::from_iterator(active.len(), active.iter().map(|&i| -q[i]));
            let zb = sub
                .lu()
                .solve(&rhs)
                .filter(|x| x.iter().all(|v| v.is_finite()))
                .ok_or(ContactFailure::Singular {
                    basis: active.len(),
                })?;
            for (r, &i) in active.iter().enumerate() {
                z[i] = zb[r];
            }
        }
        let mut w = m * &z + q;
        for &i in &active {
            w[i] = 0.0;
        }
        let violated = (0..size).find(|&i| {
            if basis[i] {
                z[i] < -TOLERANCE * scale / m[(i, i)].abs().max(f64::MIN_POSITIVE)
            } else {
                w[i] < -TOLERANCE * scale
            }
        });
        match violated {
            None => {
                z.apply(|x| *x = x.max(0.0));
                w.apply(|x| *x = x.max(0.0));
                return Ok(Solution { z, w, pivots });
            }
            Some(i) => {
                if pivots == limit {
                    return Err(ContactFailure::PivotLimit { pivots });
                }
                basis[i] = !basis[i];
                pivots += 1;
            }
        }
    }
}

/// The most pivots allowed for a problem of `size` indices: far above what warm-started
/// steps take (a few), far below Murty's worst case (`2^size`), which a P-matrix problem of
/// a physical train does not approach.
pub fn pivot_limit(size: usize) -> usize {
    20 * size + 100
}

/// The contact problem of `count` meshes in one implicit step, in forces along the lines of
/// action (N) and rates (m/s).
///
/// `coupling` is `D = G M^-1 G^T` (1/kg); mesh i's force, while flank s (+1, -1) carries
/// it, is `phi_is = elastic_is + gain_i r'_i` (N: `elastic_is` the part fixed at the
/// step's start, `gain_i` (N s/m) the weight of its end rate), with the end rates
/// `r' = free - dt D f`. Flank + carries `max(0, phi_i+)`, flank - `max(0, -phi_i-)`.
/// Variables `z = (f_0+, f_0-, f_1+, ...)`: `w_i+ = (f_i+ - phi_i+) / gain_i`,
/// `w_i- = (f_i- + phi_i-) / gain_i`, so `M = diag(1/gain) + dt [[D, -D], [-D, D]]` (per
/// mesh pair) — positive definite when D's symmetric part is positive semidefinite.
pub struct MeshProblem {
    /// The LCP matrix.
    pub m: DMatrix<f64>,
    /// The LCP vector.
    pub q: DVector<f64>,
}

impl MeshProblem {
    /// The problem of meshes with coupling `D` (1/kg), step `dt` (s), and per mesh
    /// `gain` (N s/m), the start-of-step parts `(elastic_i+, elastic_i-)` (N) and the free
    /// rates (m/s).
    pub fn new(
        coupling: &DMatrix<f64>,
        dt: f64,
        gain: &[f64],
        elastic: &[(f64, f64)],
        free: &[f64],
    ) -> MeshProblem {
        let count = gain.len();
        let m = DMatrix::from_fn(2 * count, 2 * count, |r, c| {
            let (i, j) = (r / 2, c / 2);
            let same = if r % 2 == c % 2 { 1.0 } else { -1.0 };
            same * dt * coupling[(i, j)] + if r == c { 1.0 / gain[i] } else { 0.0 }
        });
        let mut q = DVector::zeros(2 * count);
        for i in 0..count {
            q[2 * i] = -(elastic[i].0 / gain[i] + free[i]);
            q[2 * i + 1] = elastic[i].1 / gain[i] + free[i];
        }
        MeshProblem { m, q }
    }

    /// The mesh forces (N, + flank positive) and the LCP's solution, pivoting from `basis`
    /// (two flags per mesh: +, -) and leaving the solution's basis in it; an empty basis
    /// starts from the flanks that would push with no mesh force acting (`q < 0`).
    pub fn solve(&self, basis: &mut Vec<bool>) -> Result<(Vec<f64>, Solution), ContactFailure> {
        let count = self.q.len() / 2;
        if basis.len() != 2 * count {
            *basis = (0..2 * count).map(|k| self.q[k] < 0.0).collect();
        }
        let s = solve(&self.m, &self.q, basis)?;
        let forces = (0..count).map(|i| s.z[2 * i] - s.z[2 * i + 1]).collect();
        Ok((forces, s))
    }
}
