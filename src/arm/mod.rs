//! The primary arm: the equivalent open-loop chain (base, links 1..n, revolute joints)
//! read from a URDF, its geometry at a posture, and its joint-space inertia M_p by the
//! composite-rigid-body algorithm.
//!
//! Frames follow URDF: a joint's frame is its parent link's frame moved by `origin`; the
//! child link's frame is the joint frame rotated by q about `axis`. Spatial vectors are
//! `[angular; linear]` about the world origin, f64 throughout, SI units.

mod axes;
mod urdf;

pub use axes::{AxisPair, AxisRelation, AxisTolerances, axis_pairs};
use nalgebra::{
    DMatrix, Isometry3, Matrix3, Matrix6, Translation3, Unit, UnitQuaternion, Vector3, Vector6,
};
pub use urdf::{
    ArmReading, BeyondTip, ChainChoice, load_urdf, parse_urdf, parse_urdf_with, read_urdf,
};

/// Rigid-body inertia of a link: mass (kg), centre of mass in the link frame (m), and
/// rotational inertia about the centre of mass in link-frame axes (kg m^2).
#[derive(Clone, Debug, PartialEq)]
pub struct RigidInertia {
    /// kg.
    pub mass: f64,
    /// Centre of mass, link frame, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, link-frame axes, kg m^2.
    pub inertia: Matrix3<f64>,
}

impl RigidInertia {
    /// Spatial inertia about the world origin (acting on `[omega; v_origin]`) when the
    /// link frame is at `pose`.
    pub fn spatial_at(&self, pose: &Isometry3<f64>) -> Matrix6<f64> {
        let r = pose.rotation.to_rotation_matrix();
        let c = pose * nalgebra::Point3::from(self.com);
        let i_c = r.matrix() * self.inertia * r.matrix().transpose();
        spatial_inertia(self.mass, &c.coords, &i_c)
    }

    /// Physical validity: mass > 0, inertia symmetric positive definite, and the
    /// principal moments satisfy the triangle inequality. Err names the failure.
    pub fn check(&self) -> std::result::Result<(), String> {
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return Err(format!("mass {} must be positive", self.mass));
        }
        if self
            .com
            .iter()
            .chain(self.inertia.iter())
            .any(|v| !v.is_finite())
        {
            return Err("inertial values must be finite".into());
        }
        let eig = self.inertia.symmetric_eigen().eigenvalues;
        let (a, b, c) = (eig[0], eig[1], eig[2]);
        let scale = eig.amax().max(f64::MIN_POSITIVE);
        if eig.min() <= 0.0 {
            return Err(format!(
                "inertia is not positive definite (principal moments {a:.3e}, {b:.3e}, {c:.3e} kg m^2)"
            ));
        }
        let tol = 1e-12 * scale;
        if a + b < c - tol || b + c < a - tol || a + c < b - tol {
            return Err(format!(
                "principal moments {a:.3e}, {b:.3e}, {c:.3e} kg m^2 violate the triangle inequality"
            ));
        }
        Ok(())
    }
}

impl RigidInertia {
    /// The valid rotational inertia nearest to this one, in the body's second moments of
    /// mass: `S = tr(I)/2 E - I` (principal values `a = int x^2 dm` etc.) is a mass
    /// distribution's exactly when S is positive semi-definite, which is positive
    /// definiteness and the triangle inequality of I together. S's principal values are
    /// clamped to at least 1e-6 of the largest (or `m (1 mm)^2` if none is positive), the
    /// principal axes kept (the nearest such S in the Frobenius norm), and I rebuilt as
    /// `tr(S) E - S`.
    pub fn nearest_valid_inertia(&self) -> Matrix3<f64> {
        let sym = (self.inertia + self.inertia.transpose()) / 2.0;
        let second = Matrix3::identity() * (sym.trace() / 2.0) - sym;
        let eig = second.symmetric_eigen();
        let largest = eig.eigenvalues.max();
        let floor = if largest > 0.0 {
            1e-6 * largest
        } else {
            self.mass * 1e-6
        };
        let d = eig.eigenvalues.map(|v| v.max(floor));
        let v = eig.eigenvectors;
        let s = v * Matrix3::from_diagonal(&d) * v.transpose();
        let i = Matrix3::identity() * s.trace() - s;
        (i + i.transpose()) / 2.0
    }
}

/// Spatial inertia about the world origin of mass m with centre c and rotational inertia
/// i_c about c (world axes).
pub fn spatial_inertia(m: f64, c: &Vector3<f64>, i_c: &Matrix3<f64>) -> Matrix6<f64> {
    let cx = c.cross_matrix();
    let mut s = Matrix6::zeros();
    s.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(i_c + m * cx.transpose() * cx));
    s.fixed_view_mut::<3, 3>(0, 3).copy_from(&(m * cx));
    s.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(m * cx.transpose()));
    s.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(Matrix3::identity() * m));
    s
}

/// Unit twist about an axis through a point (world): `[z; p x z]`.
pub fn twist(axis: &Vector3<f64>, point: &Vector3<f64>) -> Vector6<f64> {
    let v = point.cross(axis);
    Vector6::new(axis.x, axis.y, axis.z, v.x, v.y, v.z)
}

/// One primary link.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmLink {
    /// URDF link name.
    pub name: String,
    /// Its inertia.
    pub inertial: RigidInertia,
}

/// A pose as written in URDF: translation (m) and roll-pitch-yaw (rad).
#[derive(
    Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
pub struct Pose {
    /// m.
    pub xyz: [f64; 3],
    /// rad, URDF fixed-axis roll, pitch, yaw.
    pub rpy: [f64; 3],
}

impl Pose {
    /// As an isometry.
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.xyz[0], self.xyz[1], self.xyz[2]),
            UnitQuaternion::from_euler_angles(self.rpy[0], self.rpy[1], self.rpy[2]),
        )
    }
    /// From an isometry.
    pub fn from_isometry(x: &Isometry3<f64>) -> Self {
        let (r, p, y) = x.rotation.euler_angles();
        let t = x.translation.vector;
        Pose {
            xyz: [t.x, t.y, t.z],
            rpy: [r, p, y],
        }
    }
}

/// One revolute joint of the chain: joint j connects link j-1 to link j.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmJoint {
    /// URDF joint name.
    pub name: String,
    /// Joint frame in the parent link's frame.
    pub origin: Pose,
    /// Axis in the joint frame as written (non-zero; its direction is what counts).
    pub axis: Vector3<f64>,
    /// URDF limits: lower, upper (rad), effort (N m), velocity (rad/s).
    pub limit: [f64; 4],
    /// Viscous damping, N m s/rad (URDF `dynamics damping`, 0 if absent).
    pub damping: f64,
}

impl ArmJoint {
    /// Unit axis in the joint frame.
    pub fn unit_axis(&self) -> Unit<Vector3<f64>> {
        Unit::new_normalize(self.axis)
    }
}

/// The primary arm: links 0 (base) ..= n, joints 1 ..= n.
#[derive(Clone, Debug, PartialEq)]
pub struct PrimaryArm {
    /// Robot name.
    pub name: String,
    /// Base link first.
    pub links: Vec<ArmLink>,
    /// Joint j at index j-1.
    pub joints: Vec<ArmJoint>,
}

/// Geometry of the arm at a posture, world frame (= base frame).
#[derive(Clone, Debug)]
pub struct Posed {
    /// Pose of each link frame (base first).
    pub link_poses: Vec<Isometry3<f64>>,
    /// Unit axis of each joint, world.
    pub axes: Vec<Vector3<f64>>,
    /// A point on each joint axis (its frame origin), world, m.
    pub points: Vec<Vector3<f64>>,
}

impl Posed {
    /// Unit twist of joint j (0-based).
    pub fn twist(&self, j: usize) -> Vector6<f64> {
        twist(&self.axes[j], &self.points[j])
    }
}

impl PrimaryArm {
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Link poses and joint axes at posture q (rad).
    pub fn pose(&self, q: &[f64]) -> Posed {
        let mut link_poses = vec![Isometry3::identity()];
        let mut axes = Vec::new();
        let mut points = Vec::new();
        for (j, joint) in self.joints.iter().enumerate() {
            let frame = link_poses[j] * joint.origin.isometry();
            let axis = joint.unit_axis();
            axes.push(frame.rotation * axis.into_inner());
            points.push(frame.translation.vector);
            link_poses.push(frame * UnitQuaternion::from_axis_angle(&axis, q[j]));
        }
        Posed {
            link_poses,
            axes,
            points,
        }
    }

    /// Joint-space inertia at posture q (kg m^2), composite-rigid-body algorithm:
    /// `M(i,j) = S_i^T Ic_max(i,j) S_j` with Ic_k the spatial inertia of links k..n.
    pub fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        let posed = self.pose(q);
        let n = self.dof();
        let mut composite = vec![Matrix6::zeros(); n + 1];
        for k in (1..=n).rev() {
            let own = self.links[k].inertial.spatial_at(&posed.link_poses[k]);
            composite[k] = own
                + if k < n {
                    composite[k + 1]
                } else {
                    Matrix6::zeros()
                };
        }
        let s: Vec<Vector6<f64>> = (0..n).map(|j| posed.twist(j)).collect();
        DMatrix::from_fn(n, n, |i, j| {
            (s[i].transpose() * composite[i.max(j) + 1] * s[j])[0]
        })
    }
}

/// Least-change fit of the links' rotational inertias (about their centres of mass)
/// towards `M(q) = target`, masses and centres kept. M is linear in the inertia tensors;
/// the minimum-norm correction of their 6 entries per link is taken. The caller checks
/// the result (`mass_matrix`) and physical validity (`RigidInertia::check`).
pub fn fit_rotational_inertias(arm: &PrimaryArm, q: &[f64], target: &DMatrix<f64>) -> PrimaryArm {
    let n = arm.dof();
    let basis: [Matrix3<f64>; 6] = [
        Matrix3::new(1., 0., 0., 0., 0., 0., 0., 0., 0.),
        Matrix3::new(0., 0., 0., 0., 1., 0., 0., 0., 0.),
        Matrix3::new(0., 0., 0., 0., 0., 0., 0., 0., 1.),
        Matrix3::new(0., 1., 0., 1., 0., 0., 0., 0., 0.),
        Matrix3::new(0., 0., 1., 0., 0., 0., 1., 0., 0.),
        Matrix3::new(0., 0., 0., 0., 0., 1., 0., 1., 0.),
    ];
    let pairs: Vec<(usize, usize)> = (0..n).flat_map(|i| (i..n).map(move |j| (i, j))).collect();
    let unknowns = 6 * n;
    let m0 = arm.mass_matrix(q);
    let mut jac = DMatrix::zeros(pairs.len(), unknowns);
    for link in 1..=n {
        for (b, e) in basis.iter().enumerate() {
            // The same arm with only this inertia entry: M's derivative by that entry.
            let mut unit = arm.clone();
            for l in &mut unit.links {
                l.inertial.mass = 0.0;
                l.inertial.inertia = Matrix3::zeros();
            }
            unit.links[link].inertial.inertia = *e;
            let dm = unit.mass_matrix(q);
            for (r, &(i, j)) in pairs.iter().enumerate() {
                jac[(r, 6 * (link - 1) + b)] = dm[(i, j)];
            }
        }
    }
    let diff = target - &m0;
    let resid =
        nalgebra::DVector::from_iterator(pairs.len(), pairs.iter().map(|&(i, j)| diff[(i, j)]));
    // Minimum-norm least squares: elements no inertia entry can move (e.g. M(2,3) and
    // M(3,3) of two parallel joints both see only link 3's moment about their axis) keep
    // the residual of the masses and centres.
    let dx = jac
        .svd(true, true)
        .solve(&resid, 1e-12)
        .expect("SVD with both factors");
    let mut out = arm.clone();
    for link in 1..=n {
        for (b, e) in basis.iter().enumerate() {
            out.links[link].inertial.inertia += e * dx[6 * (link - 1) + b];
        }
    }
    out
}
