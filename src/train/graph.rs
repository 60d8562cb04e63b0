//! The gear train read back as a graph: the rotation rate of every gear per joint rate
//! (fundamental circuits of the meshes and the coaxial conditions), the structure matrix
//! it realizes, and the checks of a laid-out train against its design.

use super::*;
use crate::arm::{self, PrimaryArm};
use nalgebra::{DMatrix, Vector3};

/// Kinematic analysis of a gear train on its arm at posture q: the rotation rate of every
/// gear relative to its bearing link per joint rate, `qdot_gear = C thetadot` (rows:
/// gears; fixed gears have zero rows), from the meshes (fundamental circuits) and the
/// coaxial conditions. Err if a gear's bearing turns relative to a mesh carrier about an
/// axis other than the gear's own.
pub fn gear_rates(
    primary: &PrimaryArm,
    q: &[f64],
    train: &GearTrain,
) -> Result<DMatrix<f64>, LayoutError> {
    let n = primary.dof();
    let posed = primary.pose(q);
    let free = train.free_gears();
    let column = |g: usize| free.iter().position(|&f| f == g);
    let relative =
        |g: usize, carrier: usize| bearing_relative_to_carrier(primary, &posed, train, g, carrier);
    let rows = train.meshes.len();
    let mut k_mat = DMatrix::zeros(rows, free.len());
    let mut r_mat = DMatrix::zeros(rows, n);
    for (r, m) in train.meshes.iter().enumerate() {
        // w_b/c . u_b - ratio * w_a/c . u_a = 0
        let (ga, gb) = (m.a.0, m.b.0);
        let (ca, cb) = (relative(ga, m.carrier)?, relative(gb, m.carrier)?);
        if let Some(c) = column(gb) {
            k_mat[(r, c)] += 1.0;
        }
        if let Some(c) = column(ga) {
            k_mat[(r, c)] -= m.ratio;
        }
        for j in 0..n {
            r_mat[(r, j)] = -(cb[j] - m.ratio * ca[j]);
        }
    }
    let c = k_mat
        .clone()
        .lu()
        .solve(&r_mat)
        .filter(|_| k_mat.is_square())
        .ok_or_else(|| err("the meshes do not determine every gear's rotation".into()))?;
    let mut full = DMatrix::zeros(train.gears.len(), n);
    for (i, &g) in free.iter().enumerate() {
        full.set_row(g, &c.row(i));
    }
    Ok(full)
}

/// Rotation rate of gear g's bearing link relative to `carrier`, about the gear's axis, as
/// coefficients of the joint rates (`(w_bearing - w_carrier) . u_g = c . thetadot`). By
/// the coaxial condition the same coefficients relate the angles. Err if the bearing turns
/// relative to the carrier about another axis.
pub fn bearing_relative_to_carrier(
    primary: &PrimaryArm,
    posed: &arm::Posed,
    train: &GearTrain,
    g: usize,
    carrier: usize,
) -> Result<Vec<f64>, LayoutError> {
    let gear = &train.gears[g];
    let u = (posed.link_poses[gear.bearing] * gear.origin.isometry()).rotation * Vector3::z();
    let mut c = vec![0.0; primary.dof()];
    let (lo, hi, sign) = if gear.bearing > carrier {
        (carrier, gear.bearing, 1.0)
    } else {
        (gear.bearing, carrier, -1.0)
    };
    for (j, cj) in c.iter_mut().enumerate().take(hi).skip(lo) {
        let z = posed.axes[j];
        if z.cross(&u).norm() > 1e-9 {
            return Err(err(format!(
                "gear `{}` turns about an axis other than joint {}'s, which moves its bearing relative to the carrier",
                gear.name,
                j + 1
            )));
        }
        *cj = sign * z.dot(&u);
    }
    Ok(c)
}

/// Structure matrix from the gear-train graph: `A(j,k)` = rate of rotor k relative to its
/// stator per rate of joint j (virtual work: motor torque xi_k gives joint torques A xi).
pub fn structure_matrix(
    primary: &PrimaryArm,
    q: &[f64],
    train: &GearTrain,
) -> Result<DMatrix<f64>, LayoutError> {
    Ok(rotor_rates(&gear_rates(primary, q, train)?, train))
}

/// The rotors' rows of the gear rates: the structure matrix.
fn rotor_rates(c: &DMatrix<f64>, train: &GearTrain) -> DMatrix<f64> {
    DMatrix::from_fn(c.ncols(), train.motors.len(), |j, k| {
        c[(train.motors[k].rotor, j)]
    })
}

/// The structure matrix the realized teeth give, line by line from the stage ratios
/// (`A(first,k)` = product of the motor stages with the chain's sign, then each joint
/// stage's `1/ratio`), without the graph analysis.
pub fn realized_structure_matrix(n: usize, train: &GearTrain) -> DMatrix<f64> {
    let mut a = DMatrix::zeros(n, train.motors.len());
    for (k, motor) in train.motors.iter().enumerate() {
        let line = motor.line;
        let mut value = 1.0;
        let mut joint = motor.stator;
        for m in train.meshes.iter().filter(|m| m.line == line) {
            value /= m.ratio;
            if train.gears[m.b.0].role == GearRole::Transfer {
                a[(joint, k)] = value;
                joint += 1;
            }
        }
    }
    a
}

/// Checks of a laid-out gear train against its design.
#[derive(Clone, Debug)]
pub struct TrainChecks {
    /// Structure matrix from the graph analysis.
    pub graph_a: DMatrix<f64>,
    /// Largest |graph - designed| / |designed| over the structural non-zeros.
    pub deviation: f64,
    /// The tooth-ratio tolerance per stage.
    pub tolerance: f64,
    /// Largest |graph - product of tooth ratios|.
    pub graph_vs_teeth: f64,
    /// Joint-space inertia of the secondary links, kg m^2.
    pub secondary: DMatrix<f64>,
    /// M_p + secondary, kg m^2.
    pub total: DMatrix<f64>,
}

/// Analyse a gear train on its arm at the design posture against the designed A.
pub fn check(
    primary: &PrimaryArm,
    q: &[f64],
    train: &GearTrain,
    designed: &DMatrix<f64>,
    tolerance: f64,
) -> Result<TrainChecks, LayoutError> {
    let rates = gear_rates(primary, q, train)?;
    let graph_a = rotor_rates(&rates, train);
    let teeth_a = realized_structure_matrix(primary.dof(), train);
    let mut deviation = 0.0f64;
    for (g, d) in graph_a.iter().zip(designed.iter()) {
        if *d != 0.0 {
            deviation = deviation.max((g - d).abs() / d.abs());
        } else {
            deviation = deviation.max(g.abs());
        }
    }
    let secondary = inertia_from_rates(primary, q, train, &rates);
    let total = primary.mass_matrix(q) + &secondary;
    Ok(TrainChecks {
        graph_vs_teeth: (&graph_a - &teeth_a).amax(),
        graph_a,
        deviation,
        tolerance,
        secondary,
        total,
    })
}
