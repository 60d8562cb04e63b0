//! The design's torque allocation: joint torques distributed over the n+1 motors by the
//! pseudo-inverse of A plus the signed null vector with the smallest multiplier that keeps
//! every motor at its preload in its own direction (the paper's redundant drive).

use nalgebra::{DMatrix, DVector};

/// Motor torques for joint torques `tau` (N m) with structure matrix `a`.
#[derive(Clone, Debug, PartialEq)]
pub struct Distribution {
    /// Commanded motor torques (before limits), N m.
    pub xi: DVector<f64>,
    /// The null-space multiplier used.
    pub lambda: f64,
    /// Motors whose command exceeds their limit.
    pub saturated: usize,
}

/// `xi = A^+ tau + lambda xi_0` (`pinv` = A^+), `xi_0` the null vector with the motor directions' signs,
/// lambda the smallest value keeping every motor at or above its preload in its own
/// direction. Requires `direction[k] * xi_0[k] > 0` for all k (a backlash-free A).
pub fn distribute(
    pinv: &DMatrix<f64>,
    xi0: &DVector<f64>,
    direction: &[f64],
    preload: &[f64],
    torque_max: &[f64],
    tau: &DVector<f64>,
) -> Distribution {
    let base = pinv * tau;
    let lambda = (0..base.len())
        .map(|k| (preload[k] - direction[k] * base[k]) / (direction[k] * xi0[k]))
        .fold(f64::NEG_INFINITY, f64::max);
    let xi = base + xi0 * lambda;
    let saturated = (0..xi.len())
        .filter(|&k| direction[k] * xi[k] > torque_max[k])
        .count();
    Distribution {
        xi,
        lambda,
        saturated,
    }
}
