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
    let twists: Vec<_> = (0..n).map(|j| posed.twist(j)).collect();
    let mut jac = DMatrix::zeros(6, n);
    for (g, gear) in train.gears.iter().enumerate() {
        let pose = posed.link_poses[gear.bearing] * gear.origin.isometry();
        let spatial = gear.rigid_inertia().spatial_at(&pose);
        let spin = arm::twist(&(pose.rotation * Vector3::z()), &pose.translation.vector);
        for j in 0..n {
            let mut col = spin * c[(g, j)];
            if j < gear.bearing {
                col += twists[j];
            }
            jac.set_column(j, &col);
        }
        // m += J^T S J
        m.quadform(1.0, &spatial, &jac, 1.0);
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
/// that `M_tot q'' + c = tau + gravity`.
pub fn velocity_torques(
    primary: &PrimaryArm,
    q: &[f64],
    qd: &[f64],
    train: &GearTrain,
) -> Result<DVector<f64>, LayoutError> {
    velocity_torques_at(primary, q, qd, train, &total_inertia(primary, q, train)?)
}

/// [`velocity_torques`] given `m = M_tot(q)`, from [`inertia_derivatives`].
pub fn velocity_torques_at(
    primary: &PrimaryArm,
    q: &[f64],
    qd: &[f64],
    train: &GearTrain,
    m: &DMatrix<f64>,
) -> Result<DVector<f64>, LayoutError> {
    let v = DVector::from_column_slice(qd);
    if v.norm() == 0.0 {
        return Ok(DVector::zeros(primary.dof()));
    }
    Ok(velocity_torques_from(
        &inertia_derivatives(primary, q, train, m)?,
        &v,
    ))
}

/// The partial derivatives `dM_tot/dq_k` at posture q (kg m^2/rad, one matrix per joint),
/// given `m = M_tot(q)`: forward differences, step 1e-6 rad (n more evaluations of M_tot).
pub fn inertia_derivatives(
    primary: &PrimaryArm,
    q: &[f64],
    train: &GearTrain,
    m: &DMatrix<f64>,
) -> Result<Vec<DMatrix<f64>>, LayoutError> {
    const H: f64 = 1e-6;
    let mut p = q.to_vec();
    (0..primary.dof())
        .map(|k| {
            p[k] = q[k] + H;
            let dm = (total_inertia(primary, &p, train)? - m) / H;
            p[k] = q[k];
            Ok(dm)
        })
        .collect()
}

/// Coriolis and centrifugal torques (N m) at joint rates qd (rad/s) from the inertia's
/// derivatives `dm` ([`inertia_derivatives`]): `c = sum_k qd_k (dM/dq_k) qd - 1/2
/// [qd^T (dM/dq_i) qd]_i`.
pub fn velocity_torques_from(dm: &[DMatrix<f64>], qd: &DVector<f64>) -> DVector<f64> {
    let mut c = DVector::zeros(qd.len());
    for (k, dm) in dm.iter().enumerate() {
        let dm_v = dm * qd;
        c += &dm_v * qd[k];
        c[k] -= 0.5 * qd.dot(&dm_v);
    }
    c
}
