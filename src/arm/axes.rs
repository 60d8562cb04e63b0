//! How consecutive joint axes lie to each other: parallel, intersecting (at any angle) or
//! skew, decided with an angle and a distance tolerance so that exported values (1.5708
//! for pi/2, 3.14159 for pi, offsets of 1e-17 m) classify as the designer meant. The
//! relation between the axes of joints j and j+1 is fixed in link j+1, so it does not
//! depend on the posture.

use super::PrimaryArm;
use nalgebra::Vector3;
use serde::Serialize;

/// Tolerances of the classification (model file `[primary] axis_angle_tolerance`,
/// `axis_distance_tolerance`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct AxisTolerances {
    /// Largest angle between two lines that still counts as parallel, and the largest
    /// deviation from 90 degrees that counts as perpendicular, rad (default 1e-5).
    pub angle: f64,
    /// Largest common-normal distance that counts as intersecting (and between parallel
    /// lines, as coaxial), m (default 1e-6).
    pub distance: f64,
}

impl Default for AxisTolerances {
    fn default() -> Self {
        AxisTolerances {
            angle: 1e-5,
            distance: 1e-6,
        }
    }
}

/// The relation of two consecutive joint axes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum AxisRelation {
    /// Parallel lines apart (spur gears with idlers).
    Parallel,
    /// One line (no gear stage joins them).
    Coaxial,
    /// Intersecting at an angle (bevel pair).
    Intersecting,
    /// Neither parallel nor intersecting (bevel pair onto an intermediate shaft, then
    /// spur gears across the offset).
    Skew,
}

/// Two consecutive axes, world frame at the posture they were computed for.
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct AxisPair {
    /// The first joint (0-based); the second is the next one.
    pub joint: usize,
    /// Relation.
    pub relation: AxisRelation,
    /// Angle between the axis directions, rad, in [0, pi] (`cos = z_a . z_b`).
    pub angle: f64,
    /// Common-normal distance, m (between the lines when parallel).
    pub distance: f64,
    /// Whether the angle is 90 degrees within the tolerance.
    pub perpendicular: bool,
    /// Foot of the common normal on the first axis, m (a point of the axis when parallel).
    #[serde(skip)]
    pub foot_a: Vector3<f64>,
    /// Foot of the common normal on the second axis, m.
    #[serde(skip)]
    pub foot_b: Vector3<f64>,
}

impl AxisPair {
    /// Classify the lines `p_a + s z_a` and `p_b + t z_b` (unit directions).
    pub fn new(
        joint: usize,
        (pa, za): (Vector3<f64>, Vector3<f64>),
        (pb, zb): (Vector3<f64>, Vector3<f64>),
        tol: &AxisTolerances,
    ) -> AxisPair {
        let cos = za.dot(&zb).clamp(-1.0, 1.0);
        let angle = cos.acos();
        let line_angle = angle.min(std::f64::consts::PI - angle);
        let perpendicular = (angle - std::f64::consts::FRAC_PI_2).abs() <= tol.angle;
        if line_angle <= tol.angle {
            let d_vec = (pb - pa) - za * za.dot(&(pb - pa));
            let distance = d_vec.norm();
            return AxisPair {
                joint,
                relation: if distance <= tol.distance {
                    AxisRelation::Coaxial
                } else {
                    AxisRelation::Parallel
                },
                angle,
                distance,
                perpendicular,
                foot_a: pa,
                foot_b: pa + d_vec,
            };
        }
        let cross = za.cross(&zb);
        let distance = (pb - pa).dot(&cross).abs() / cross.norm();
        // Closest points: s on a, t on b.
        let denom = 1.0 - cos * cos;
        let s = (pb - pa).dot(&(za - zb * cos)) / denom;
        let t = (pa - pb).dot(&(zb - za * cos)) / denom;
        AxisPair {
            joint,
            relation: if distance <= tol.distance {
                AxisRelation::Intersecting
            } else {
                AxisRelation::Skew
            },
            angle,
            distance,
            perpendicular,
            foot_a: pa + za * s,
            foot_b: pb + zb * t,
        }
    }

    /// One line for the report: joints, relation, angle (deg) and distance (mm).
    pub fn describe(&self, arm: &PrimaryArm) -> String {
        let relation = match self.relation {
            AxisRelation::Parallel => "parallel",
            AxisRelation::Coaxial => "coaxial",
            AxisRelation::Intersecting if self.perpendicular => "intersecting (perpendicular)",
            AxisRelation::Intersecting => "intersecting",
            AxisRelation::Skew if self.perpendicular => "skew (perpendicular)",
            AxisRelation::Skew => "skew",
        };
        format!(
            "joints {} `{}` -> {} `{}`: {relation}, angle {:.6} deg, common normal {:.4} mm",
            self.joint + 1,
            arm.joints[self.joint].name,
            self.joint + 2,
            arm.joints[self.joint + 1].name,
            self.angle.to_degrees(),
            self.distance * 1e3
        )
    }
}

/// Every consecutive pair of joint axes of an arm at posture q.
pub fn axis_pairs(arm: &PrimaryArm, q: &[f64], tol: &AxisTolerances) -> Vec<AxisPair> {
    let posed = arm.pose(q);
    (0..arm.dof().saturating_sub(1))
        .map(|j| {
            AxisPair::new(
                j,
                (posed.points[j], posed.axes[j]),
                (posed.points[j + 1], posed.axes[j + 1]),
                tol,
            )
        })
        .collect()
}
