//! Design of one mechanism (paper §7, steps 1–5): structure, inner and outer signs, and
//! gear ratios from the generalized inertia match `M_p = A W A^T`.
//!
//! Conventions: `A(j,k)` is the torque on joint j (N m, about the joint axis, on the
//! distal link) per unit torque of motor k on its input link (N m, about the input link's
//! axis); `xi_k` has sign `direction[k]` when the motor pushes its own way.

pub mod allocation;
mod choice;
pub mod family;
pub mod signs;
pub mod structures;

use crate::error::{InputError, Result};
use crate::model::Model;
use choice::{Placed, place_centred, place_given};
use family::InertiaMatch;
use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use signs::{InnerSignTable, OuterSignTable, Sign};
use structures::{StructurePattern, ZeroElements};

/// Inner-sign branches tried per structure (each from up to two seeded starts).
const MAX_BRANCH_TRIALS: usize = 16;
/// Starts with random signs, when no listed sign combination gave a solution.
const FREE_STARTS: u64 = 8;

/// A free parameter of the design with its feasible range (others held at their values).
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct FreeParameter {
    /// Joint, 1-based.
    pub joint: usize,
    /// Line, 1-based.
    pub line: usize,
    /// Reference line, 1-based.
    pub reference_line: usize,
    /// `w_line A(joint,line)^2 / (w_ref A(joint,ref)^2)`, dimensionless.
    pub share_ratio: f64,
    /// Feasible open interval of the share ratio (None: no bound met up to 1e±8).
    pub range: (Option<f64>, Option<f64>),
    /// Condition failing below the range.
    pub lower_limit: String,
    /// Condition failing above the range.
    pub upper_limit: String,
}

impl FreeParameter {
    /// Symbol used in reports, e.g. `rho[3: 3/1]`.
    pub fn symbol(&self) -> String {
        format!("rho[{}: {}/{}]", self.joint, self.line, self.reference_line)
    }
}

/// How the free parameters were chosen.
#[derive(Clone, Copy, Debug, Serialize, PartialEq, Eq, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Criterion {
    /// Given in the model file.
    Given,
    /// Each share ratio at the geometric centre of its feasible range (largest margin to
    /// the nearest boundary in ratio terms), or one decade inside the finite bound of a
    /// range open towards 0 or infinity; iterated over all parameters.
    LogCentre,
}

/// Acceleration analysis of a design at the design posture (input links only).
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Acceleration {
    /// `M_tot = M_p + A W A^T`, kg m^2.
    pub m_tot: Vec<Vec<f64>>,
    /// `G = M_tot^{-1} A`: joint accelerations per motor torque, rad/s^2 per N m.
    pub g: Vec<Vec<f64>>,
    /// Smallest singular value of G: acceleration capacity, rad/s^2 per N m.
    pub capacity: f64,
    /// Largest relative deviation of `G W G^T` from `M_p^{-1} / 4` (inertia-match identity;
    /// for equal inertias I it is `G G^T = M_p^{-1} / (4 I)`).
    pub identity_residual: f64,
}

/// A complete design.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Design {
    /// Model name.
    pub model: String,
    /// Structure label.
    pub label: String,
    /// Pattern rows (0/1).
    pub pattern: Vec<Vec<u8>>,
    /// Joint (1-based) carrying each motor.
    pub motor_joints: Vec<usize>,
    /// M_p, kg m^2.
    pub m_p: Vec<Vec<f64>>,
    /// Input-link inertias, kg m^2.
    pub input_inertia: Vec<f64>,
    /// Motor directions.
    pub direction: Vec<i8>,
    /// Structure matrix A (N m on joint per N m of motor).
    pub structure_matrix: Vec<Vec<f64>>,
    /// Inner matrix A_i (1 at each column's first non-zero).
    pub inner: Vec<Vec<f64>>,
    /// Outer matrix diagonal a_kk (first-stage ratio of line k).
    pub outer: Vec<f64>,
    /// Null vector of A, largest component 1 in magnitude, signs = motor directions when
    /// backlash-free.
    pub null_vector: Vec<f64>,
    /// Exact backlash-free test: the null vector's signs equal the motor directions.
    pub backlash_free: bool,
    /// The paper's row rule: every joint receives partial torques of both signs.
    pub row_rule_holds: bool,
    /// Table 5 (inner signs), if listable.
    pub inner_signs: Option<InnerSignTable>,
    /// Signs of the chosen inner elements, in the order of `inner_signs.elements`.
    pub chosen_inner_signs: Vec<Sign>,
    /// Table 6 (outer signs).
    pub outer_signs: OuterSignTable,
    /// Free parameters and their ranges.
    pub free: Vec<FreeParameter>,
    /// How they were chosen.
    pub criterion: Criterion,
    /// Largest |A W A^T - M_p| relative to the largest diagonal element of M_p.
    pub residual: f64,
    /// Acceleration analysis.
    pub acceleration: Acceleration,
    /// Structures tried before this one, with why each was passed over.
    pub passed_over: Vec<(String, String)>,
}

/// Relative size below which an off-diagonal element of M_p counts as zero:
/// `|M_p(i,j)| <= ZERO_TOLERANCE * sqrt(M_p(i,i) M_p(j,j))`.
pub const ZERO_TOLERANCE: f64 = 1e-9;

/// Zero off-diagonal elements of a symmetric matrix (see [`ZERO_TOLERANCE`]).
pub fn zero_elements(m: &DMatrix<f64>) -> ZeroElements {
    let n = m.nrows();
    ZeroElements::new(
        (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .filter(|&(i, j)| m[(i, j)].abs() <= ZERO_TOLERANCE * (m[(i, i)] * m[(j, j)]).sqrt()),
    )
}

/// The structure the model names, resolved for its number of joints and checked
/// admissible for its M_p (Axioms 1 and 2); `None` when the model leaves it to rbr.
fn chosen_structure(model: &Model, zeros: &ZeroElements) -> Result<Option<StructurePattern>> {
    let Some(label) = &model.structure else {
        return Ok(None);
    };
    let n = model.dof();
    let p = structures::by_label(n, label).ok_or_else(|| {
        InputError::new(format!("unknown structure label `{label}` for {n} joints"))
            .in_file(&model.path)
            .field("design.structure")
            .fix(format!("list the labels with `rbr structures --dof {n}`"))
    })?;
    structures::admissibility(&p, zeros).map_err(|why| {
        InputError::new(format!(
            "structure {label} is not admissible for this M_p: {why}"
        ))
        .in_file(&model.path)
        .field("design.structure")
        .fix(format!(
            "choose one listed by `rbr structures --dof {n} --admissible{}`, or leave it out",
            zeros
                .pairs()
                .iter()
                .map(|(i, j)| format!(" --zero {},{}", i + 1, j + 1))
                .collect::<String>()
        ))
    })?;
    Ok(Some(p))
}

/// Design the mechanism of a model: its structure if given, otherwise the first
/// admissible structure (ranked sparsest, motors nearest the base) that has a
/// backlash-free inertia-matched solution whose preload ring fits the motors
/// ([`preload_fits`]).
pub fn design(model: &Model) -> Result<Design> {
    let zeros = zero_elements(&model.m_p);
    let candidates: Vec<StructurePattern> = match chosen_structure(model, &zeros)? {
        Some(p) => vec![p],
        None => structures::admissible(model.dof(), &zeros)
            .into_iter()
            .map(|(p, _)| p)
            .collect(),
    };
    if candidates.is_empty() {
        return Err(InputError::new(format!(
            "no {}-dof structure matrix is admissible for this M_p (Axioms 1 and 2)",
            model.dof()
        ))
        .in_file(&model.path)
        .field("primary.mass_matrix"));
    }
    let mut passed_over = Vec::new();
    // A structure the model names is designed as named; one chosen here must also let
    // every motor be held at its preload.
    let chosen = model.structure.is_none();
    let attempt = |p: &StructurePattern| {
        design_with(model, p, &zeros).and_then(|d| {
            if chosen {
                preload_fits(model, &d).map(|()| d)
            } else {
                Ok(d)
            }
        })
    };
    // Candidates in rank order, a batch per core at a time; the first that passes wins.
    let batch = std::thread::available_parallelism().map_or(1, |n| n.get());
    for chunk in candidates.chunks(batch) {
        let results = crate::parallel(chunk.iter().map(|p| move || attempt(p)).collect());
        for (p, result) in chunk.iter().zip(results) {
            match result {
                Ok(mut d) => {
                    d.passed_over = passed_over;
                    return Ok(d);
                }
                Err(why) => passed_over.push((p.label.clone(), why)),
            }
        }
    }
    let detail: Vec<String> = passed_over
        .iter()
        .map(|(l, w)| format!("{l}: {w}"))
        .collect();
    let (field, fix) = if !model.free.is_empty() {
        (
            "design.free",
            "choose share ratios inside the feasible range, or leave design.free out",
        )
    } else if model.structure.is_some() {
        (
            "design.structure",
            "choose another admissible structure, or leave design.structure out",
        )
    } else {
        ("primary.mass_matrix", "check M_p")
    };
    Err(
        InputError::new(format!("no feasible design: {}", detail.join("; ")))
            .in_file(&model.path)
            .field(field)
            .fix(fix),
    )
}

/// The design of the admissible structure ranked next after `d`'s (sparsest, motors
/// nearest the base first; wrapping round to the first) that has a backlash-free
/// inertia-matched solution for the model whose preload ring fits the motors; None if no
/// other structure has.
pub fn next_ranked(model: &Model, d: &Design) -> Option<Design> {
    let zeros = zero_elements(&model.m_p);
    let ranked: Vec<StructurePattern> = structures::admissible(model.dof(), &zeros)
        .into_iter()
        .map(|(p, _)| p)
        .collect();
    let at = ranked.iter().position(|p| p.label == d.label).unwrap_or(0);
    let free = Model {
        free: Vec::new(),
        ..model.clone()
    };
    ranked[at + 1..]
        .iter()
        .chain(&ranked[..at])
        .filter(|p| p.label != d.label)
        .find_map(|p| {
            design_with(&free, p, &zeros)
                .ok()
                .filter(|d| preload_fits(model, d).is_ok())
        })
}

/// Seeded starting points with the signs of `combo` on the inner elements.
fn start(
    im: &InertiaMatch,
    p: &StructurePattern,
    combo: Option<&[Sign]>,
    seed: u64,
) -> DVector<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let inner = signs::inner_entries(p);
    let per_row: Vec<usize> = (0..p.dof)
        .map(|j| (0..p.lines.len()).filter(|&k| p.is_nonzero(j, k)).count())
        .collect();
    DVector::from_iterator(
        im.unknowns(),
        im.entries().iter().map(|&(j, k)| {
            let magnitude = rng.random_range(0.4..1.0) / (per_row[j] as f64).sqrt();
            let sign = match (combo, inner.iter().position(|&e| e == (j, k))) {
                (Some(c), Some(i)) => f64::from(c[i]),
                (Some(_), None) => 1.0,
                (None, _) => {
                    if rng.random_range(0.0..1.0) < 0.5 {
                        -1.0
                    } else {
                        1.0
                    }
                }
            };
            sign * magnitude
        }),
    )
}

/// Inner signs of a solution (elements in [`signs::inner_entries`] order).
fn inner_signs_of(im: &InertiaMatch, p: &StructurePattern, x: &DVector<f64>) -> Vec<Sign> {
    let b = im.b_matrix(x);
    signs::inner_entries(p)
        .iter()
        .map(|&(j, k)| (b[(j, k)] * b[(p.lines[k].first, k)]).signum() as Sign)
        .collect()
}

/// One branch of the family: a solution and its inner signs.
struct Branch {
    x: DVector<f64>,
    inner: Vec<Sign>,
}

fn find_branches(
    im: &InertiaMatch,
    p: &StructurePattern,
    table: Option<&InnerSignTable>,
) -> Vec<Branch> {
    let mut branches: Vec<Branch> = Vec::new();
    let combos: Vec<Vec<Sign>> = table
        .map(|t| t.matching.iter().take(MAX_BRANCH_TRIALS).cloned().collect())
        .unwrap_or_default();
    for (i, c) in combos.iter().enumerate() {
        if let Some(x) =
            (0..2u64).find_map(|s| im.solve_from(start(im, p, Some(c), 1000 * i as u64 + s)))
        {
            add_branch(im, p, x, &mut branches);
        }
    }
    if branches.is_empty() {
        for s in 0..FREE_STARTS {
            if let Some(x) = im.solve_from(start(im, p, None, 7_000_000 + s)) {
                add_branch(im, p, x, &mut branches);
            }
        }
    }
    branches
}

/// Keep a solution if no element or null-vector component vanishes and its inner signs
/// are new.
fn add_branch(
    im: &InertiaMatch,
    p: &StructurePattern,
    x: DVector<f64>,
    branches: &mut Vec<Branch>,
) {
    let nv = im.null_vector_b(&x);
    if x.iter().any(|v| v.abs() < 1e-6) || nv.iter().any(|v| v.abs() < 1e-9 * nv.amax()) {
        return;
    }
    let inner = inner_signs_of(im, p, &x);
    if !branches.iter().any(|b| b.inner == inner) {
        branches.push(Branch { x, inner });
    }
}

/// Design with one structure; Err says why none exists.
pub fn design_with(
    model: &Model,
    p: &StructurePattern,
    zeros: &ZeroElements,
) -> std::result::Result<Design, String> {
    structures::admissibility(p, zeros).map_err(|e| e.to_string())?;
    let im = InertiaMatch::new(p, &model.m_p);
    let table = signs::inner_table(p, &model.m_p, zeros);
    if let Some(t) = &table {
        if t.matching.is_empty() {
            return Err("no sign combination of the inner matrix matches the signs of M_p".into());
        }
    }
    let branches = find_branches(&im, p, table.as_ref());
    if branches.is_empty() {
        return Err("no solution of M_p = A W A^T with this pattern was found".into());
    }
    let best = if model.free.is_empty() {
        place_centred(&im, branches)
    } else {
        let mut last_err = String::new();
        let mut found = None;
        for b in branches {
            match place_given(&im, p, model, b) {
                Ok(pl) => {
                    found = Some(pl);
                    break;
                }
                Err(e) => last_err = e,
            }
        }
        found.ok_or(last_err)?
    };
    Ok(finish(model, p, &im, table, best))
}

/// Whether every motor can be held at its preload within its limit: the preload ring
/// `lambda xi_0` that puts the null vector's smallest share at its preload puts its largest
/// share at `max|xi_0| / min|xi_0|` times that, which must not exceed `torque_max /
/// preload` (the model's `1 / preload_fraction`, 20 for 5 %).
fn preload_fits(model: &Model, d: &Design) -> std::result::Result<(), String> {
    let v = &d.null_vector;
    let (k, smallest) = v
        .iter()
        .map(|x| x.abs())
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("motors");
    let largest = v.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let allowed = 1.0 / model.preload_fraction;
    if largest > allowed * smallest {
        return Err(format!(
            "motor {}'s share of the null vector is {:.4} of the largest: holding it at its preload ({:.0} % of its limit) takes {:.0} x that preload on another motor, above its limit",
            k + 1,
            smallest / largest,
            model.preload_fraction * 100.0,
            largest / smallest
        ));
    }
    Ok(())
}

fn finish(
    model: &Model,
    p: &StructurePattern,
    im: &InertiaMatch,
    table: Option<InnerSignTable>,
    placed: Placed,
) -> Design {
    let w = &model.input_inertia;
    let n = p.dof;
    let k = n + 1;
    let mut a = im.structure_matrix(&placed.x, w);
    // Outer signs: make the null vector's signs the motor directions, a_11 > 0 (Table 6 (a)).
    let v = family::signed_minors(&a);
    for c in 0..k {
        let flip = (v[c].signum() as i8) != model.direction[c];
        if flip {
            a.column_mut(c).neg_mut();
        }
    }
    let outer: Vec<f64> = (0..k).map(|c| a[(p.lines[c].first, c)]).collect();
    let a_i = DMatrix::from_fn(n, k, |j, c| a[(j, c)] / outer[c]);
    let outer_signs = signs::outer_table(p, &a_i, &model.direction);
    for j in 0..n {
        for c in 0..k {
            if !p.is_nonzero(j, c) {
                a[(j, c)] = 0.0; // no -0.0 from the sign flips
            }
        }
    }
    let v = null_vector(&a, &model.direction);
    let backlash_free = v
        .iter()
        .zip(&model.direction)
        .all(|(x, &d)| x.signum() as i8 == d);
    let row_rule_holds = (0..n).all(|j| {
        let s: Vec<f64> = (0..k)
            .filter(|&c| p.is_nonzero(j, c))
            .map(|c| a[(j, c)] * f64::from(model.direction[c]))
            .collect();
        s.iter().any(|&x| x > 0.0) && s.iter().any(|&x| x < 0.0)
    });
    let wm = DMatrix::from_diagonal(&DVector::from_column_slice(w));
    let awat = &a * &wm * a.transpose();
    let residual = (&awat - &model.m_p).amax() / model.m_p.diagonal().amax();
    let free = placed
        .params
        .iter()
        .zip(&placed.targets)
        .zip(&placed.ranges)
        .map(|((pr, t), (lo, hi))| FreeParameter {
            joint: pr.joint + 1,
            line: pr.line + 1,
            reference_line: pr.reference + 1,
            share_ratio: t.exp(),
            range: (lo.rho, hi.rho),
            lower_limit: lo.reason.clone(),
            upper_limit: hi.reason.clone(),
        })
        .collect();
    Design {
        model: model.name.clone(),
        label: p.label.clone(),
        pattern: p.rows(),
        motor_joints: p.motor_joints(),
        m_p: rows(&model.m_p),
        input_inertia: w.clone(),
        direction: model.direction.clone(),
        acceleration: acceleration(&model.m_p, &a, w),
        structure_matrix: rows(&a),
        inner: rows(&a_i),
        outer,
        null_vector: v.iter().copied().collect(),
        backlash_free,
        row_rule_holds,
        inner_signs: table,
        chosen_inner_signs: placed.inner,
        outer_signs,
        free,
        criterion: if model.free.is_empty() {
            Criterion::LogCentre
        } else {
            Criterion::Given
        },
        residual,
        passed_over: Vec::new(),
    }
}

/// Null vector of A (n x (n+1)) scaled to largest magnitude 1 and oriented so that its
/// dot product with the motor directions is positive.
pub fn null_vector(a: &DMatrix<f64>, direction: &[i8]) -> DVector<f64> {
    let v = family::signed_minors(a);
    let dot: f64 = v
        .iter()
        .zip(direction)
        .map(|(x, &d)| x * f64::from(d))
        .sum();
    &v / (v.amax() * dot.signum())
}

/// Acceleration analysis of A for M_p (kg m^2) and input inertias w (kg m^2).
pub fn acceleration(m_p: &DMatrix<f64>, a: &DMatrix<f64>, w: &[f64]) -> Acceleration {
    let wm = DMatrix::from_diagonal(&DVector::from_column_slice(w));
    let m_tot = m_p + a * &wm * a.transpose();
    let g = m_tot
        .clone()
        .lu()
        .solve(a)
        .expect("M_tot is positive definite");
    let gwg = &g * &wm * g.transpose();
    let target = m_p.clone().try_inverse().expect("M_p is positive definite") / 4.0;
    let identity_residual = (&gwg - &target).amax() / target.amax();
    let capacity = g.clone().svd(false, false).singular_values.min();
    Acceleration {
        m_tot: rows(&m_tot),
        g: rows(&g),
        capacity,
        identity_residual,
    }
}

/// `G G^T` for A: the joint acceleration ellipsoid per unit motor torques (rad^2/s^4 per
/// N^2 m^2), used to compare designs in Loewner order.
pub fn acceleration_ellipsoid(m_p: &DMatrix<f64>, a: &DMatrix<f64>, w: &[f64]) -> DMatrix<f64> {
    let wm = DMatrix::from_diagonal(&DVector::from_column_slice(w));
    let m_tot = m_p + a * &wm * a.transpose();
    let g = m_tot.lu().solve(a).expect("M_tot is positive definite");
    &g * g.transpose()
}

impl Design {
    /// Structure matrix as a matrix.
    pub fn a(&self) -> DMatrix<f64> {
        from_rows(&self.structure_matrix)
    }
    /// M_p as a matrix.
    pub fn m_p_matrix(&self) -> DMatrix<f64> {
        from_rows(&self.m_p)
    }
}

/// Matrix from rows.
pub fn from_rows(r: &[Vec<f64>]) -> DMatrix<f64> {
    DMatrix::from_fn(r.len(), r.first().map_or(0, Vec::len), |i, j| r[i][j])
}

/// Rows of a matrix (the inverse of [`from_rows`]).
pub fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}
