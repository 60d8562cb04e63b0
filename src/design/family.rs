//! The solution family of the generalized inertia match `M_p = A W A^T` (paper Eq. (6))
//! for one structure pattern.
//!
//! Unknowns are the structural non-zeros of `B = D^{-1/2} A W^{1/2}` with
//! `D = diag(M_p)`, so that the equations read `B B^T = D^{-1/2} M_p D^{-1/2}` (unit
//! diagonal, dimensionless). The family has `nnz - equations` dimensions; it is
//! parametrized by inertia share ratios `rho = w_l A(j,l)^2 / (w_r A(j,r)^2) =
//! B(j,l)^2 / B(j,r)^2` (the part of joint j's reflected inertia carried by line l over the
//! part carried by line r), used as `phi = ln rho`.

use crate::design::structures::StructurePattern;
use nalgebra::{DMatrix, DVector};

/// Residual below which the equations count as solved (dimensionless, max norm).
pub const SOLVED: f64 = 1e-13;
/// A structural element smaller than this (dimensionless) counts as vanished.
const VANISHED: f64 = 1e-9;
/// Jacobian factorizations before a warm-started solve counts as failed (no solution
/// nearby); chord steps in between are bounded by three times as many.
const NEWTON_ITERATIONS: usize = 10;
/// Resolution of a reported range boundary in ln(rho) (relative resolution of rho).
pub const BOUNDARY_TOLERANCE: f64 = 1e-7;
/// A dimensionless element this small next to a boundary is what vanishes there (at a
/// fold it scales as the square root of the distance, ~3e-4 at the tolerance).
const VANISHING_NEAR_BOUNDARY: f64 = 1e-2;
/// Largest excursion of ln(rho) explored when looking for a boundary (e^±18 ≈ 1e8).
const PHI_SPAN: f64 = 18.0;

/// A free parameter of the family: `rho = w_line A(joint,line)^2 / (w_ref A(joint,ref)^2)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShareRatio {
    /// Joint, 0-based.
    pub joint: usize,
    /// Line (column), 0-based.
    pub line: usize,
    /// Reference line, 0-based.
    pub reference: usize,
}

/// Where and why a free parameter's feasible range ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Boundary {
    /// Value of rho at the boundary (exclusive), or None if none was met up to 1e±8.
    pub rho: Option<f64>,
    /// Which condition fails beyond it.
    pub reason: String,
}

/// The equations of one pattern and one M_p.
#[derive(Clone, Debug)]
pub struct InertiaMatch {
    dof: usize,
    lines: usize,
    /// (joint, line) of each unknown, column-major.
    entries: Vec<(usize, usize)>,
    /// (i, j), i <= j, of each non-trivial equation.
    equations: Vec<(usize, usize)>,
    /// Normalized M_p (unit diagonal).
    target: DMatrix<f64>,
    /// sqrt(diag M_p), kg^0.5 m.
    row_scale: DVector<f64>,
}

impl InertiaMatch {
    /// Equations for `pattern` and `m_p` (kg m^2).
    pub fn new(pattern: &StructurePattern, m_p: &DMatrix<f64>) -> Self {
        let n = pattern.dof;
        let entries = (0..n + 1)
            .flat_map(|k| {
                (0..n)
                    .filter(move |&j| pattern.is_nonzero(j, k))
                    .map(move |j| (j, k))
            })
            .collect();
        let equations = (0..n)
            .flat_map(|i| (i..n).map(move |j| (i, j)))
            .filter(|&(i, j)| pattern.coupling_count(i, j) > 0)
            .collect();
        let row_scale = m_p.diagonal().map(f64::sqrt);
        let target = DMatrix::from_fn(n, n, |i, j| m_p[(i, j)] / (row_scale[i] * row_scale[j]));
        InertiaMatch {
            dof: n,
            lines: n + 1,
            entries,
            equations,
            target,
            row_scale,
        }
    }

    /// Number of unknowns.
    pub fn unknowns(&self) -> usize {
        self.entries.len()
    }
    /// (joint, line) of each unknown.
    pub fn entries(&self) -> &[(usize, usize)] {
        &self.entries
    }
    /// Index of unknown (joint, line).
    pub fn index(&self, joint: usize, line: usize) -> Option<usize> {
        self.entries.iter().position(|&e| e == (joint, line))
    }

    /// B from the unknowns.
    pub fn b_matrix(&self, x: &DVector<f64>) -> DMatrix<f64> {
        let mut b = DMatrix::zeros(self.dof, self.lines);
        for (v, &(j, k)) in x.iter().zip(&self.entries) {
            b[(j, k)] = *v;
        }
        b
    }
    /// Structure matrix A from the unknowns and input inertias w (kg m^2).
    pub fn structure_matrix(&self, x: &DVector<f64>, w: &[f64]) -> DMatrix<f64> {
        let b = self.b_matrix(x);
        DMatrix::from_fn(self.dof, self.lines, |j, k| {
            b[(j, k)] * self.row_scale[j] / w[k].sqrt()
        })
    }

    /// Residual of each non-trivial equation (dimensionless).
    pub fn residual(&self, x: &DVector<f64>) -> DVector<f64> {
        let b = self.b_matrix(x);
        DVector::from_iterator(
            self.equations.len(),
            self.equations
                .iter()
                .map(|&(i, j)| b.row(i).dot(&b.row(j)) - self.target[(i, j)]),
        )
    }

    /// Jacobian of [`Self::residual`].
    pub fn jacobian(&self, x: &DVector<f64>) -> DMatrix<f64> {
        let b = self.b_matrix(x);
        let mut jac = DMatrix::zeros(self.equations.len(), self.entries.len());
        for (r, &(i, j)) in self.equations.iter().enumerate() {
            for (c, &(row, k)) in self.entries.iter().enumerate() {
                if row == i {
                    jac[(r, c)] += b[(j, k)];
                }
                if row == j {
                    jac[(r, c)] += b[(i, k)];
                }
            }
        }
        jac
    }

    /// Dimension of the family at x: unknowns minus the rank of the Jacobian.
    pub fn dimension(&self, x: &DVector<f64>) -> usize {
        self.unknowns() - rank(&self.jacobian(x))
    }

    /// Levenberg–Marquardt with minimum-norm steps from `x0`; a solution or None.
    pub fn solve_from(&self, x0: DVector<f64>) -> Option<DVector<f64>> {
        let mut x = x0;
        let mut f = self.residual(&x);
        let mut mu = 1e-3;
        for _ in 0..200 {
            if f.amax() < SOLVED {
                return Some(x);
            }
            let j = self.jacobian(&x);
            let jjt = &j * j.transpose();
            let m = jjt.nrows();
            let mut improved = false;
            for _ in 0..20 {
                let lhs = &jjt + DMatrix::identity(m, m) * mu;
                let Some(y) = lhs.lu().solve(&f) else { break };
                let x_new = &x - j.transpose() * y;
                let f_new = self.residual(&x_new);
                if f_new.norm() < f.norm() {
                    x = x_new;
                    f = f_new;
                    mu = (mu * 0.2).max(1e-15);
                    improved = true;
                    break;
                }
                mu *= 10.0;
            }
            if !improved {
                return None;
            }
        }
        (f.amax() < SOLVED).then_some(x)
    }

    /// ln(rho) of a share ratio at x.
    pub fn phi(&self, p: ShareRatio, x: &DVector<f64>) -> f64 {
        let (il, ir) = self.share_indices(p);
        (x[il].powi(2) / x[ir].powi(2)).ln()
    }

    /// Unknowns (line, reference) of a share ratio.
    fn share_indices(&self, p: ShareRatio) -> (usize, usize) {
        let il = self
            .index(p.joint, p.line)
            .expect("share ratio on a structural zero");
        let ir = self
            .index(p.joint, p.reference)
            .expect("share ratio on a structural zero");
        (il, ir)
    }

    fn phi_gradient(&self, p: ShareRatio, x: &DVector<f64>) -> DVector<f64> {
        let mut g = DVector::zeros(self.unknowns());
        let (il, ir) = self.share_indices(p);
        g[il] = 2.0 / x[il];
        g[ir] = -2.0 / x[ir];
        g
    }

    /// Candidate share ratios in preference order: last joint first; the reference is the
    /// joint's lowest-numbered line, the other line any later one.
    pub fn candidates(&self) -> Vec<ShareRatio> {
        let mut v = Vec::new();
        for joint in (0..self.dof).rev() {
            let lines: Vec<usize> = self
                .entries
                .iter()
                .filter(|e| e.0 == joint)
                .map(|e| e.1)
                .collect();
            for &line in &lines[1..] {
                v.push(ShareRatio {
                    joint,
                    line,
                    reference: lines[0],
                });
            }
        }
        v
    }

    /// Whether `params` parametrize the family at x (the equations plus the parameters
    /// determine every unknown locally).
    pub fn parametrizes(&self, params: &[ShareRatio], x: &DVector<f64>) -> bool {
        rank(&self.jacobian(x)) + params.len() == self.unknowns()
            && rank(&self.augmented_jacobian(params, x)) == self.unknowns()
    }

    /// Choose free parameters greedily from [`Self::candidates`].
    pub fn choose_parameters(&self, x: &DVector<f64>) -> Vec<ShareRatio> {
        let want = self.dimension(x);
        let base = rank(&self.jacobian(x));
        let mut chosen = Vec::new();
        for c in self.candidates() {
            if chosen.len() == want {
                break;
            }
            let mut trial = chosen.clone();
            trial.push(c);
            if rank(&self.augmented_jacobian(&trial, x)) == base + trial.len() {
                chosen = trial;
            }
        }
        chosen
    }

    fn augmented_jacobian(&self, params: &[ShareRatio], x: &DVector<f64>) -> DMatrix<f64> {
        let j = self.jacobian(x);
        let mut aug = DMatrix::zeros(j.nrows() + params.len(), self.unknowns());
        aug.rows_mut(0, j.nrows()).copy_from(&j);
        for (r, &p) in params.iter().enumerate() {
            aug.row_mut(j.nrows() + r)
                .copy_from(&self.phi_gradient(p, x).transpose());
        }
        aug
    }

    /// Newton on the equations plus `phi_p(x) = targets`, from `x0`; None if it does
    /// not converge (no solution nearby, e.g. beyond a fold of the family).
    pub fn solve_with(
        &self,
        params: &[ShareRatio],
        targets: &[f64],
        x0: &DVector<f64>,
    ) -> Option<DVector<f64>> {
        let g = |x: &DVector<f64>| -> Option<DVector<f64>> {
            let f = self.residual(x);
            let mut out = DVector::zeros(f.len() + params.len());
            out.rows_mut(0, f.len()).copy_from(&f);
            for (r, (&p, &t)) in params.iter().zip(targets).enumerate() {
                let phi = self.phi(p, x);
                if !phi.is_finite() {
                    return None;
                }
                out[f.len() + r] = phi - t;
            }
            Some(out)
        };
        let mut x = x0.clone();
        let mut gx = g(&x)?;
        // Chord iterations: the factorized Jacobian is kept while it still contracts the
        // residual at least fourfold per step, and refreshed otherwise.
        let mut factor: Option<(
            DMatrix<f64>,
            nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
        )> = None;
        let mut factorizations = 0;
        for _ in 0..3 * NEWTON_ITERATIONS {
            if gx.amax() < SOLVED {
                return Some(x);
            }
            let reused = factor.is_some();
            if !reused {
                factorizations += 1;
                if factorizations > NEWTON_ITERATIONS {
                    return None;
                }
            }
            let (jac, lu) = match factor.take() {
                Some(f) => f,
                None => {
                    let jac = self.augmented_jacobian(params, &x);
                    // More equations than unknowns (dependent rows): normal equations.
                    let lhs = if jac.is_square() {
                        jac.clone()
                    } else {
                        jac.transpose() * &jac
                    };
                    (jac, lhs.lu())
                }
            };
            let rhs = if jac.is_square() {
                gx.clone()
            } else {
                jac.transpose() * &gx
            };
            let step = lu.solve(&rhs)?;
            if reused {
                // A kept factor must contract at once; otherwise refresh it here.
                let x_new = &x - &step;
                match g(&x_new) {
                    Some(g_new) if g_new.norm() < 0.25 * gx.norm() || g_new.amax() < SOLVED => {
                        x = x_new;
                        gx = g_new;
                        factor = Some((jac, lu));
                    }
                    _ => {}
                }
                continue;
            }
            let mut t = 1.0;
            loop {
                let x_new = &x - &step * t;
                if let Some(g_new) = g(&x_new) {
                    if g_new.norm() < gx.norm() || g_new.amax() < SOLVED {
                        let contracted = t == 1.0 && g_new.norm() < 0.25 * gx.norm();
                        x = x_new;
                        gx = g_new;
                        if contracted {
                            factor = Some((jac, lu));
                        }
                        break;
                    }
                }
                t *= 0.5;
                if t < 1.0 / 256.0 {
                    return None;
                }
            }
        }
        (gx.amax() < SOLVED).then_some(x)
    }

    /// Null vector of A = B scaled: component k is `(-1)^k det(A without column k)`,
    /// exact for n x (n+1) matrices of full rank; returned for B (same signs as for A up
    /// to the positive column scaling W^{-1/2}).
    pub fn null_vector_b(&self, x: &DVector<f64>) -> DVector<f64> {
        signed_minors(&self.b_matrix(x))
    }

    /// Feasible range of parameter `which` with the others held, from solution x.
    /// Feasible means: every structural element keeps its sign (none vanishes), and every
    /// component of the null vector keeps its sign (the backlash-free condition).
    /// `tolerance` is the resolution of each boundary in ln(rho).
    pub fn range(
        &self,
        params: &[ShareRatio],
        targets: &[f64],
        which: usize,
        x: &DVector<f64>,
        tolerance: f64,
    ) -> (Boundary, Boundary) {
        let signs = signature(self, x);
        let down = self.walk(params, targets, which, x, &signs, -1.0, tolerance);
        let up = self.walk(params, targets, which, x, &signs, 1.0, tolerance);
        (down, up)
    }

    /// March parameter `which` in direction `dir` until the family ends, then close in on
    /// the end: near a fold the vanishing element x_e obeys x_e^2 ~ (phi* - phi), so the
    /// last two feasible points predict phi*; bisection where no prediction helps.
    fn walk(
        &self,
        params: &[ShareRatio],
        targets: &[f64],
        which: usize,
        x0: &DVector<f64>,
        signs: &(Vec<f64>, Vec<f64>),
        dir: f64,
        tolerance: f64,
    ) -> Boundary {
        let phi0 = targets[which];
        let mut t = targets.to_vec();
        // Err(None): no solution nearby (a fold); Err(Some(why)): a condition fails.
        let mut attempt = |phi: f64, from: &DVector<f64>| -> Result<DVector<f64>, Option<String>> {
            t[which] = phi;
            match self.solve_with(params, &t, from) {
                Some(xn) => violation(self, &xn, signs).map_or(Ok(xn), |why| Err(Some(why))),
                None => Err(None),
            }
        };
        let mut ok = (phi0, x0.clone());
        let mut previous: Option<(f64, DVector<f64>)> = None;
        // The nearest failed trial, why, and how far from a feasible point it was tried.
        let mut fail: Option<(f64, Option<String>, f64)> = None;
        let mut step = 0.25;
        let mut just_predicted = false;
        loop {
            let trial = match &fail {
                None => ok.0 + dir * step,
                Some((phi_fail, _, tried_from)) => {
                    let gap = (phi_fail - ok.0).abs();
                    if gap <= tolerance {
                        if *tried_from <= 10.0 * tolerance {
                            break;
                        }
                        // A failure seen from afar may be the solver's, not the family's:
                        // confirm it from next door.
                        let phi_fail = *phi_fail;
                        match attempt(phi_fail, &ok.1) {
                            Ok(x) => {
                                ok = (phi_fail, x);
                                fail = None;
                                step = 16.0 * tolerance;
                            }
                            Err(why) => fail = Some((phi_fail, why, gap)),
                        }
                        continue;
                    }
                    let predicted = previous.as_ref().and_then(|p| fold_prediction(p, &ok));
                    let phi_fail = *phi_fail;
                    match predicted {
                        // Just past a feasible prediction: closes the bracket if it was right.
                        _ if just_predicted => ok.0 + dir * tolerance * 0.5,
                        Some(p) if (p - ok.0) * dir > 0.0 && (phi_fail - p) * dir > 0.0 => {
                            p - dir * tolerance * 0.25
                        }
                        _ => 0.5 * (ok.0 + phi_fail),
                    }
                }
            };
            if fail.is_none() && (trial - phi0).abs() > PHI_SPAN {
                let (j, l) = self.entries[ok.1.iamin()];
                let towards = if dir < 0.0 { "0" } else { "infinity" };
                return Boundary {
                    rho: None,
                    reason: format!(
                        "none: rho tends to {towards} as A({},{}) tends to zero",
                        j + 1,
                        l + 1
                    ),
                };
            }
            let from_prediction = fail.is_some() && !just_predicted;
            match attempt(trial, &ok.1) {
                Ok(x) => {
                    let last = std::mem::replace(&mut ok, (trial, x));
                    // Keep well-separated points for the prediction.
                    if (trial - last.0).abs() > 10.0 * tolerance {
                        previous = Some(last);
                    }
                    step = (step * 2.0).min(1.0);
                    just_predicted = from_prediction;
                }
                Err(why) => {
                    fail = Some((trial, why, (trial - ok.0).abs()));
                    just_predicted = false;
                }
            }
        }
        // An element vanishing next to the boundary is the cause, whatever failed beyond.
        let reason = match fail {
            Some((_, Some(why), _)) if ok.1.amin() >= VANISHING_NEAR_BOUNDARY => why,
            _ => self.vanishing(&ok.1),
        };
        Boundary {
            rho: Some(ok.0.exp()),
            reason,
        }
    }

    /// Names what goes to zero at a fold of the family, from a point next to it: the
    /// smallest structural element (dimensionless) if it is small, otherwise the
    /// smallest null-vector component.
    fn vanishing(&self, x: &DVector<f64>) -> String {
        let i = x.iamin();
        if x[i].abs() < VANISHING_NEAR_BOUNDARY {
            let (j, l) = self.entries[i];
            return entry_vanishes(j, l);
        }
        let nv = self.null_vector_b(x);
        null_component_vanishes(nv.iamin())
    }
}

fn entry_vanishes(j: usize, l: usize) -> String {
    format!(
        "A({},{}) reaches zero (line {} would no longer drive joint {})",
        j + 1,
        l + 1,
        l + 1,
        j + 1
    )
}

fn null_component_vanishes(k: usize) -> String {
    format!(
        "null-vector component {} reaches zero (motor {} could not be preloaded in its direction: not backlash-free)",
        k + 1,
        k + 1
    )
}

/// Where the smallest element of the later point reaches zero if its square is linear
/// in phi through the two feasible points (exact at a fold of the family).
fn fold_prediction(p1: &(f64, DVector<f64>), p2: &(f64, DVector<f64>)) -> Option<f64> {
    let e = p2.1.iamin();
    let (h1, h2) = (p1.1[e].powi(2), p2.1[e].powi(2));
    (h1 > h2).then(|| p2.0 + h2 * (p2.0 - p1.0) / (h1 - h2))
}

/// Signs of the structural elements and of the null vector at x.
fn signature(m: &InertiaMatch, x: &DVector<f64>) -> (Vec<f64>, Vec<f64>) {
    (
        x.iter().map(|v| v.signum()).collect(),
        m.null_vector_b(x).iter().map(|v| v.signum()).collect(),
    )
}

fn violation(m: &InertiaMatch, x: &DVector<f64>, signs: &(Vec<f64>, Vec<f64>)) -> Option<String> {
    for (idx, (v, s)) in x.iter().zip(&signs.0).enumerate() {
        if v * s <= VANISHED {
            let (j, l) = m.entries[idx];
            return Some(entry_vanishes(j, l));
        }
    }
    let nv = m.null_vector_b(x);
    let scale = nv.amax();
    for (k, (v, s)) in nv.iter().zip(&signs.1).enumerate() {
        if v * s <= VANISHED * scale {
            return Some(null_component_vanishes(k));
        }
    }
    None
}

/// `(-1)^k det(M without column k)` for an n x (n+1) matrix: spans its null space.
pub fn signed_minors(m: &DMatrix<f64>) -> DVector<f64> {
    let k = m.ncols();
    DVector::from_iterator(
        k,
        (0..k).map(|c| {
            let sign = if c % 2 == 0 { 1.0 } else { -1.0 };
            sign * m.clone().remove_column(c).determinant()
        }),
    )
}

/// Numerical rank by singular values relative to the largest.
pub fn rank(m: &DMatrix<f64>) -> usize {
    if m.is_empty() {
        return 0;
    }
    let s = m.clone().svd(false, false).singular_values;
    let top = s.amax();
    s.iter().filter(|&&v| v > 1e-9 * top).count()
}
