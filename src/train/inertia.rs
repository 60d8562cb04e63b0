//! Inertia of the secondary links (rotors and gears) reflected to the joints, the total
//! joint-space inertia `M_tot = M_p + secondary` of the rigid-mesh model and its Coriolis
//! and centrifugal torques.

use super::*;
use crate::arm::{self, PrimaryArm};
use nalgebra::{DMatrix, DVector, Vector3};

/// Joint-space inertia of all secondary links (rotors and gears) at posture q, kg m^2:
/// each gear's spatial velocity is its bearing link's plus its own spin, linear in the
/// joint rates.
pub fn secondary_inertia(
    primary: &PrimaryArm,
    q: &[f64],
    train: &GearTrain,
) -> Result<DMatrix<f64>, LayoutError> {
    Ok(inertia_from_rates(
        primary,
        q,
        train,
        &gear_rates(primary, q, train)?,
    ))
}

/// Joint-space inertia of the secondary links (kg m^2) from already analysed gear rates
/// `c` (from [`gear_rates`] at the same posture q).
pub fn inertia_from_rates(
    primary: &PrimaryArm,
    q: &[f64],
    train: &GearTrain,
    c: &DMatrix<f64>,
) -> DMatrix<f64> {
    let n = primary.dof();
    let posed = primary.pose(q);
    let mut m = DMatrix::zeros(n, n);
    for (g, gear) in train.gears.iter().enumerate() {
        let pose = posed.link_poses[gear.bearing] * gear.origin.isometry();
        let spatial = gear.rigid_inertia().spatial_at(&pose);
        let spin = arm::twist(&(pose.rotation * Vector3::z()), &pose.translation.vector);
        let mut jac = DMatrix::zeros(6, n);
        for j in 0..n {
            let mut col = spin * c[(g, j)];
            if j < gear.bearing {
                col += posed.twist(j);
            }
            jac.set_column(j, &col);
        }
        let s = DMatrix::from_fn(6, 6, |a, b| spatial[(a, b)]);
        m += jac.transpose() * s * &jac;
    }
    m
}

/// Joint-space inertia of the whole mechanism at posture q: `M_p + secondary links`,
/// kg m^2 (the rigid-mesh model of the drive).
pub fn total_inertia(
    primary: &PrimaryArm,
    q: &[f64],
    train: &GearTrain,
) -> Result<DMatrix<f64>, LayoutError> {
    Ok(primary.mass_matrix(q) + secondary_inertia(primary, q, train)?)
}

/// Coriolis and centrifugal joint torques of the rigid-mesh model at posture q (rad) and
/// joint rates qd (rad/s), N m: `c = Mdot qd - 1/2 d(qd^T M qd)/dq` with `M = M_tot(q)`, so
/// that `M_tot q'' + c = tau + gravity`. The derivatives of M_tot are central differences
/// (step 1e-6 rad).
pub fn velocity_torques(
    primary: &PrimaryArm,
    q: &[f64],
    qd: &[f64],
    train: &GearTrain,
) -> Result<DVector<f64>, LayoutError> {
    const H: f64 = 1e-6;
    let n = primary.dof();
    let v = DVector::from_column_slice(qd);
    let at = |dir: &DVector<f64>, h: f64| {
        let p: Vec<f64> = q.iter().zip(dir.iter()).map(|(x, d)| x + h * d).collect();
        total_inertia(primary, &p, train)
    };
    // d M / d q_k along the unit vector e, times 2H.
    let diff =
        |e: &DVector<f64>| -> Result<DMatrix<f64>, LayoutError> { Ok(at(e, H)? - at(e, -H)?) };
    let speed = v.norm();
    let mut c = DVector::zeros(n);
    if speed == 0.0 {
        return Ok(c);
    }
    c += diff(&(&v / speed))? * &v * (speed / (2.0 * H));
    for i in 0..n {
        let dm = diff(&DVector::from_fn(n, |k, _| f64::from(u8::from(k == i))))?;
        c[i] -= 0.5 * v.dot(&(dm * &v)) / (2.0 * H);
    }
    Ok(c)
}
