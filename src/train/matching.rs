//! Gear-aware inertia match, the stage between the gear train and the mechanism.
//!
//! The paper's match (Eq. 6, `M_p = A W A^T`) counts only the input links (rotors). The
//! laid-out train adds its own gears (motor idlers, compound stages, transfer gears and
//! idlers on the links), whose inertia moves the optimum. This stage scales every
//! first-stage ratio a_kk by one factor s (`A -> s A`: the inner matrix, the null vector
//! and every sign are kept), lays the train out again for each s, and keeps the s that
//! maximizes the acceleration capacity `sigma_min(M_tot^-1 A)` of the laid-out train,
//! `M_tot` including every gear. With massless gears the optimum is s = 1, the paper's
//! match (DESIGN.md §3's Loewner-order result).

use crate::design::{self, Design};
use crate::error::Result;
use crate::model::Model;
use crate::train;
use crate::train::mechanism::Mechanism;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Smallest and largest scale searched.
const SCALE_RANGE: (f64, f64) = (0.5, 4.0);
/// Ratio between neighbouring scales of the coarse search.
const GRID_STEP: f64 = 1.1;
/// Relative width at which the golden-section refinement stops.
const TOLERANCE: f64 = 1e-4;

/// What the gear-aware match found.
#[derive(Clone, Debug, Serialize)]
pub struct GearMatch {
    /// Chosen factor s on every first-stage ratio (1 = the paper's rotor-only match).
    pub scale: f64,
    /// Capacity of the laid-out train at `scale`, rad/s^2 per N m.
    pub capacity: f64,
    /// Capacity of the laid-out train of the rotor-only match (s = 1), rad/s^2 per N m.
    pub rotor_match_capacity: f64,
    /// The scaled structure matrix `s A` (rows joints), N m on the joint per N m of motor.
    pub structure_matrix: Vec<Vec<f64>>,
    /// The structure matrix of the laid-out train at `scale`, from its gear graph (the
    /// realized teeth; rows joints).
    pub train_structure_matrix: Vec<Vec<f64>>,
    /// `M_tot` of the laid-out train at `scale` and the design posture: M_p plus every
    /// secondary link, kg m^2 (rows joints).
    pub total_inertia: Vec<Vec<f64>>,
    /// Coarse search: (s, capacity) for every scale whose train could be laid out.
    pub samples: Vec<(f64, f64)>,
}

/// `G = M_tot^-1 A` of a laid-out train at its design posture (rad/s^2 per N m), with A
/// and `M_tot` (M_p plus every secondary link) from the train itself.
pub fn capacity_map(mech: &Mechanism) -> DMatrix<f64> {
    let q = &mech.posture;
    let a = train::structure_matrix(&mech.arm, q, &mech.train).expect("analysed train");
    let m_tot = train::total_inertia(&mech.arm, q, &mech.train).expect("analysed train");
    m_tot.lu().solve(&a).expect("M_tot is positive definite")
}

/// Acceleration capacity of a laid-out train: the smallest singular value of
/// [`capacity_map`], rad/s^2 per N m.
pub fn capacity(mech: &Mechanism) -> f64 {
    capacity_map(mech).singular_values().min()
}

/// The design with every element of A (every first-stage ratio a_kk) scaled by `scale`;
/// its acceleration analysis and inertia-match residual are those of the scaled A with
/// the input links only.
pub fn scaled_design(d: &Design, scale: f64) -> Design {
    rescaled_design(d, &vec![scale; d.outer.len()])
}

/// The design with line k's first-stage ratio a_kk (column k of A) scaled by `scales[k]`;
/// analysed as [`scaled_design`].
pub fn rescaled_design(d: &Design, scales: &[f64]) -> Design {
    let mut s = d.clone();
    let mut a = d.a();
    for (k, x) in scales.iter().enumerate() {
        a.column_mut(k).scale_mut(*x);
    }
    s.structure_matrix = design::rows(&a);
    s.outer = d.outer.iter().zip(scales).map(|(x, k)| x * k).collect();
    let m_p = d.m_p_matrix();
    let w = DMatrix::from_diagonal(&DVector::from_column_slice(&d.input_inertia));
    s.residual = (&a * w * a.transpose() - &m_p).amax() / m_p.diagonal().max();
    s.acceleration = design::acceleration(&m_p, &a, &d.input_inertia);
    s
}

/// Capacity of the design scaled by `s`, if its train can be laid out.
fn scaled_capacity(model: &Model, d: &Design, s: f64) -> Option<f64> {
    Mechanism::from_design(model, &scaled_design(d, s))
        .ok()
        .map(|m| capacity(&m))
}

/// Find the scale of the first-stage ratios that maximizes the laid-out train's capacity:
/// a geometric grid over [`SCALE_RANGE`], then golden-section search between the best
/// grid point's neighbours. Returns the scaled design and what was found. An error only
/// if the rotor-only match itself cannot be laid out.
pub fn gear_match(model: &Model, d: &Design) -> Result<(Design, GearMatch)> {
    let rotor_match_capacity = capacity(&Mechanism::from_design(model, d)?);
    let mut grid = vec![SCALE_RANGE.0];
    while grid.last().expect("non-empty") * GRID_STEP <= SCALE_RANGE.1 {
        grid.push(grid.last().expect("non-empty") * GRID_STEP);
    }
    let samples: Vec<(f64, f64)> = grid
        .iter()
        .filter_map(|&s| scaled_capacity(model, d, s).map(|c| (s, c)))
        .collect();
    let (mut best, mut best_capacity) = (1.0, rotor_match_capacity);
    if let Some(&(s, c)) = samples.iter().max_by(|x, y| x.1.total_cmp(&y.1)) {
        if c > best_capacity {
            (best, best_capacity) = (s, c);
        }
    }
    // Golden-section search on ln s between the grid neighbours of the best point; a scale
    // whose train cannot be laid out counts as zero capacity.
    let f = |ln_s: f64| scaled_capacity(model, d, ln_s.exp()).unwrap_or(0.0);
    let (mut lo, mut hi) = (
        (best / GRID_STEP).max(SCALE_RANGE.0).ln(),
        (best * GRID_STEP).min(SCALE_RANGE.1).ln(),
    );
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    let (mut x1, mut x2) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    while hi - lo > TOLERANCE {
        if f1 >= f2 {
            (hi, x2, f2) = (x2, x1, f1);
            x1 = hi - phi * (hi - lo);
            f1 = f(x1);
        } else {
            (lo, x1, f1) = (x1, x2, f2);
            x2 = lo + phi * (hi - lo);
            f2 = f(x2);
        }
    }
    for (x, c) in [(x1, f1), (x2, f2)] {
        if c > best_capacity {
            (best, best_capacity) = (x.exp(), c);
        }
    }
    let scaled = scaled_design(d, best);
    let mech = Mechanism::from_design(model, &scaled)?;
    let q = &mech.posture;
    let a = train::structure_matrix(&mech.arm, q, &mech.train).expect("analysed train");
    let m_tot = train::total_inertia(&mech.arm, q, &mech.train).expect("analysed train");
    let gm = GearMatch {
        scale: best,
        capacity: best_capacity,
        rotor_match_capacity,
        structure_matrix: scaled.structure_matrix.clone(),
        train_structure_matrix: design::rows(&a),
        total_inertia: design::rows(&m_tot),
        samples,
    };
    Ok((scaled, gm))
}

/// The design a model's mechanism is built from: the gear-aware match of `d` when the
/// model asks for it (`[design] gear_match`, default true), otherwise `d` itself.
pub fn matched(model: &Model, d: &Design) -> Result<(Design, Option<GearMatch>)> {
    if model.gear_match {
        let (d, m) = gear_match(model, d)?;
        Ok((d, Some(m)))
    } else {
        Ok((d.clone(), None))
    }
}
