//! Step 5: the free parameters of the solution family placed — at the model's share ratios,
//! or log-centred in their feasible ranges (largest margin, in ratio terms, to the nearest
//! boundary).

use super::family::{self, Boundary, InertiaMatch, ShareRatio};
use super::signs::Sign;
use super::structures::StructurePattern;
use super::{Branch, inner_signs_of};
use crate::model::Model;
use nalgebra::DVector;

/// Centring sweeps over the free parameters.
const CENTRING_SWEEPS: usize = 4;
/// Resolution (in ln rho) of the boundaries used while centring, and the change below
/// which centring stops.
const CENTRING_TOLERANCE: f64 = 1e-3;
/// For a range open towards 0 or infinity: ln of the distance kept from the finite bound
/// (one decade).
const ONE_SIDED_MARGIN: f64 = std::f64::consts::LN_10;

/// A branch with its free parameters set.
pub(super) struct Placed {
    pub(super) x: DVector<f64>,
    pub(super) inner: Vec<Sign>,
    pub(super) params: Vec<ShareRatio>,
    pub(super) targets: Vec<f64>,
    pub(super) ranges: Vec<(Boundary, Boundary)>,
}

fn ranges(
    im: &InertiaMatch,
    params: &[ShareRatio],
    targets: &[f64],
    x: &DVector<f64>,
) -> Vec<(Boundary, Boundary)> {
    (0..params.len())
        .map(|i| im.range(params, targets, i, x, family::BOUNDARY_TOLERANCE))
        .collect()
}

/// Place a branch at the model's free parameters.
pub(super) fn place_given(
    im: &InertiaMatch,
    p: &StructurePattern,
    model: &Model,
    branch: Branch,
) -> std::result::Result<Placed, String> {
    let params: Vec<ShareRatio> = model
        .free
        .iter()
        .map(|f| ShareRatio {
            joint: f.joint - 1,
            line: f.line - 1,
            reference: f.reference_line - 1,
        })
        .collect();
    for r in &params {
        if im.index(r.joint, r.line).is_none() || im.index(r.joint, r.reference).is_none() {
            return Err(format!(
                "share ratio rho[{}: {}/{}] names a structural zero of A",
                r.joint + 1,
                r.line + 1,
                r.reference + 1
            ));
        }
    }
    if !im.parametrizes(&params, &branch.x) {
        return Err(format!(
            "the given free parameters do not determine the design: the family has {} free parameter(s); candidates are {}",
            im.dimension(&branch.x),
            im.candidates()
                .iter()
                .map(|r| format!("rho[{}: {}/{}]", r.joint + 1, r.line + 1, r.reference + 1))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let wanted: Vec<f64> = model.free.iter().map(|f| f.share_ratio.ln()).collect();
    // From the branch's own parameter values to the wanted ones: directly, or else in
    // continuation steps.
    let start: Vec<f64> = params.iter().map(|&p| im.phi(p, &branch.x)).collect();
    let t = wanted;
    let direct = im.solve_with(&params, &t, &branch.x);
    let x = match direct {
        Some(x) => x,
        None => {
            let steps = 8;
            let mut x = branch.x.clone();
            for s in 1..=steps {
                let f = s as f64 / steps as f64;
                let ts: Vec<f64> = start.iter().zip(&t).map(|(a, b)| a + f * (b - a)).collect();
                x = im.solve_with(&params, &ts, &x).ok_or_else(|| {
                    let r = ranges(im, &params, &start, &branch.x);
                    format!(
                        "the given share ratio(s) are outside the feasible range: {}",
                        describe_ranges(&params, &r)
                    )
                })?;
            }
            x
        }
    };
    let r = ranges(im, &params, &t, &x);
    if im
        .null_vector_b(&x)
        .iter()
        .zip(im.null_vector_b(&branch.x).iter())
        .any(|(a, b)| a * b <= 0.0)
        || x.iter().zip(branch.x.iter()).any(|(a, b)| a * b <= 0.0)
    {
        return Err(format!(
            "the given share ratio(s) lie beyond a boundary of the family: {}",
            describe_ranges(&params, &r)
        ));
    }
    Ok(Placed {
        inner: inner_signs_of(im, p, &x),
        x,
        params,
        targets: t,
        ranges: r,
    })
}

/// Log-centre the parameters of a solution: `sweeps` passes over all parameters, each
/// moved to the centre of its range (boundaries resolved to CENTRING_TOLERANCE).
/// Returns the solution, the parameter values and the coarse ranges of the last pass.
fn centre(
    im: &InertiaMatch,
    params: &[ShareRatio],
    mut x: DVector<f64>,
    mut t: Vec<f64>,
    sweeps: usize,
) -> (DVector<f64>, Vec<f64>, Vec<(Boundary, Boundary)>) {
    let mut coarse = Vec::new();
    for _ in 0..sweeps {
        let mut moved = 0.0f64;
        coarse.clear();
        for i in 0..params.len() {
            let (lo, hi) = im.range(params, &t, i, &x, CENTRING_TOLERANCE);
            let centre = match (lo.rho, hi.rho) {
                (Some(a), Some(b)) => Some(0.5 * (a.ln() + b.ln())),
                (Some(a), None) => Some(a.ln() + ONE_SIDED_MARGIN),
                (None, Some(b)) => Some(b.ln() - ONE_SIDED_MARGIN),
                (None, None) => None,
            };
            coarse.push((lo, hi));
            let Some(centre) = centre else { continue };
            let mut tn = t.clone();
            tn[i] = centre;
            if let Some(xn) = im.solve_with(params, &tn, &x) {
                moved = moved.max((centre - t[i]).abs());
                x = xn;
                t = tn;
            }
        }
        if moved < CENTRING_TOLERANCE {
            break;
        }
    }
    (x, t, coarse)
}

/// Smallest distance (in ln rho) from parameter values to their nearest boundary.
fn margin(targets: &[f64], ranges: &[(Boundary, Boundary)]) -> f64 {
    targets
        .iter()
        .zip(ranges)
        .map(|(t, (lo, hi))| {
            let d_lo = lo.rho.map_or(f64::INFINITY, |r| t - r.ln());
            let d_hi = hi.rho.map_or(f64::INFINITY, |r| r.ln() - t);
            d_lo.min(d_hi)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Log-centred placement: every branch gets one centring pass, the branch with the
/// largest margin to its boundaries gets the rest and its ranges at full resolution.
pub(super) fn place_centred(im: &InertiaMatch, branches: Vec<Branch>) -> Placed {
    let best = branches
        .into_iter()
        .map(|b| {
            let params = im.choose_parameters(&b.x);
            let t: Vec<f64> = params.iter().map(|&p| im.phi(p, &b.x)).collect();
            let (x, t, coarse) = centre(im, &params, b.x, t, 1);
            let m = margin(&t, &coarse);
            (m, x, t, params, b.inner)
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .expect("at least one branch");
    let (_, x, t, params, inner) = best;
    let (x, t, _) = centre(im, &params, x, t, CENTRING_SWEEPS - 1);
    let r = ranges(im, &params, &t, &x);
    Placed {
        x,
        inner,
        params,
        targets: t,
        ranges: r,
    }
}

fn describe_ranges(params: &[ShareRatio], r: &[(Boundary, Boundary)]) -> String {
    params
        .iter()
        .zip(r)
        .map(|(p, (lo, hi))| {
            format!(
                "rho[{}: {}/{}] in ({}, {})",
                p.joint + 1,
                p.line + 1,
                p.reference + 1,
                lo.rho.map_or("0".into(), |v| format!("{v:.6}")),
                hi.rho.map_or("inf".into(), |v| format!("{v:.6}"))
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}
