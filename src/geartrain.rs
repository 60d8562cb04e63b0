//! The gear train: every gear body of every transmission line, its teeth, axis, bearing
//! link and the meshes between gears with their carriers; built from a design and the
//! primary arm (paper step 6), and analysed back into a structure matrix and the
//! reflected inertia of the secondary links.
//!
//! Indexing: joint j (0-based) connects link j to link j+1 (link 0 is the base). Line k
//! driving joints f..=l has its motor on link f (the stator), its rotor on an axis parallel
//! to joint f's, a transfer gear on each joint axis it crosses (on joint j's axis, borne by
//! link j), and its last gear fixed to link l+1. Between the axes of joints j and j+1 the
//! carrier is link j+1: a bevel pair when the axes intersect at right angles, a spur pair
//! with idlers across parallel axes.
//!
//! Kinematic sign convention: a mesh's `ratio` is `w_b/c . u_b = ratio * w_a/c . u_a`, the
//! rotation rates of both gears relative to the carrier about their own axes `u`.

pub use crate::arm::Pose;
use crate::arm::{self, PrimaryArm, RigidInertia};
use crate::design::Design;
use crate::teeth::{self, Stage, ToothLimits};
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Standard modules (ISO 54, series 1), m.
pub const STANDARD_MODULES: [f64; 11] = [
    0.5e-3, 0.6e-3, 0.8e-3, 1.0e-3, 1.25e-3, 1.5e-3, 2.0e-3, 2.5e-3, 3.0e-3, 4.0e-3, 5.0e-3,
];

/// Choices for laying out gear trains (model file `[gears]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GearSettings {
    /// Modules to choose from, m (default: ISO 54 series 1, 0.5 to 5 mm).
    #[serde(default = "default_modules")]
    pub modules: Vec<f64>,
    /// Module of the motor stages (rotor to first transfer gear), m.
    #[serde(default = "default_motor_module")]
    pub motor_module: f64,
    /// Gear material density, kg/m^3 (default 7850, steel).
    #[serde(default = "default_density")]
    pub density: f64,
    /// Face width in modules (default 6).
    #[serde(default = "default_face")]
    pub face_width_modules: f64,
    /// Circumferential backlash in modules (default 0.04, about AGMA's normal class).
    #[serde(default = "default_backlash")]
    pub backlash_modules: f64,
    /// Mesh stiffness per face width, N/m per m (default 1.4e10: ISO 6336's 14 N/(mm um)).
    #[serde(default = "default_stiffness")]
    pub stiffness_per_width: f64,
    /// Mesh damping ratio (default 0.05).
    #[serde(default = "default_damping")]
    pub damping_ratio: f64,
    /// Tooth limits and ratio tolerance.
    #[serde(default)]
    pub teeth: ToothLimits,
    /// Largest number of idlers between two parallel axes (default 3).
    #[serde(default = "default_idlers")]
    pub max_idlers: usize,
}

fn default_modules() -> Vec<f64> {
    STANDARD_MODULES.to_vec()
}
fn default_motor_module() -> f64 {
    0.5e-3
}
fn default_density() -> f64 {
    7850.0
}
fn default_face() -> f64 {
    6.0
}
fn default_backlash() -> f64 {
    0.04
}
fn default_stiffness() -> f64 {
    1.4e10
}
fn default_damping() -> f64 {
    0.05
}
fn default_idlers() -> usize {
    3
}

impl Default for GearSettings {
    fn default() -> Self {
        toml::from_str("").expect("all fields have defaults")
    }
}

/// The toothed wheel kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WheelKind {
    /// External spur gear.
    Spur,
    /// Bevel gear (shaft angle 90 degrees).
    Bevel,
}

/// One toothed wheel on a gear body.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wheel {
    /// Number of teeth.
    pub teeth: u32,
    /// Module, m.
    pub module: f64,
    /// Kind.
    pub kind: WheelKind,
    /// Offset of the wheel's mid-plane along the body's axis (z), m.
    pub axial_offset: f64,
}

impl Wheel {
    /// A spur wheel.
    pub fn spur(teeth: u32, module: f64, axial_offset: f64) -> Self {
        Wheel {
            teeth,
            module,
            kind: WheelKind::Spur,
            axial_offset,
        }
    }
    /// Pitch radius, m.
    pub fn pitch_radius(&self) -> f64 {
        self.module * f64::from(self.teeth) / 2.0
    }
}

/// What a gear body does in its line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GearRole {
    /// The input link: the motor's rotor with its pinion.
    Rotor,
    /// An intermediate compound gear of a multi-stage reduction.
    Compound,
    /// An idler (center distance and sign).
    Idler,
    /// The transfer gear on a joint axis (joint 1-based).
    Transfer,
}

/// A gear body (a secondary link).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gear {
    /// URDF link name.
    pub name: String,
    /// Transmission line, 1-based.
    pub line: usize,
    /// Role.
    pub role: GearRole,
    /// Primary link bearing it (index, 0 = base).
    pub bearing: usize,
    /// Gear frame in the bearing link's frame; the gear turns about its frame's z axis.
    pub origin: Pose,
    /// Fixed to its bearing link (the line's last gear).
    pub fixed: bool,
    /// Its wheels.
    pub wheels: Vec<Wheel>,
    /// kg.
    pub mass: f64,
    /// Principal moments about the gear frame's x, y, z axes at its origin, kg m^2.
    pub inertia: [f64; 3],
}

impl Gear {
    /// As a rigid inertia in the gear frame.
    pub fn rigid_inertia(&self) -> RigidInertia {
        RigidInertia {
            mass: self.mass,
            com: Vector3::zeros(),
            inertia: Matrix3::from_diagonal(&Vector3::from(self.inertia)),
        }
    }
}

/// A gear mesh: wheel `wheel_a` of gear `a` drives wheel `wheel_b` of gear `b`, both
/// relative to the carrier link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GearMesh {
    /// Name.
    pub name: String,
    /// Line, 1-based.
    pub line: usize,
    /// Gear index (into `GearTrain::gears`) and wheel index of the driving side.
    pub a: (usize, usize),
    /// The driven side.
    pub b: (usize, usize),
    /// Carrier: the primary link holding both axes.
    pub carrier: usize,
    /// Kinematic ratio `w_b/c . u_b / (w_a/c . u_a)` (sign included).
    pub ratio: f64,
    /// Circumferential backlash on the pitch circle, m.
    pub backlash: f64,
    /// Mesh stiffness along the line of action, N/m.
    pub stiffness: f64,
    /// Damping ratio of the mesh.
    pub damping_ratio: f64,
}

/// A unidirectional motor between a rotor and its stator link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Motor {
    /// Name.
    pub name: String,
    /// Line, 1-based.
    pub line: usize,
    /// Rotor gear index.
    pub rotor: usize,
    /// Stator link index.
    pub stator: usize,
    /// +1 or -1: the sign of the torque on the rotor about its axis.
    pub direction: i8,
    /// Largest torque, N m.
    pub torque_max: f64,
    /// Preload torque, N m (kept at or above it in its direction).
    pub preload: f64,
}

/// All gears, meshes and motors of a mechanism.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GearTrain {
    /// Gear bodies.
    pub gears: Vec<Gear>,
    /// Meshes.
    pub meshes: Vec<GearMesh>,
    /// Motors.
    pub motors: Vec<Motor>,
}

impl GearTrain {
    /// Indices of the gears that turn on their bearings (not fixed to them), in train order:
    /// the gear coordinates of the simulation and the columns of the gear-rate analysis.
    pub fn free_gears(&self) -> Vec<usize> {
        (0..self.gears.len())
            .filter(|&g| !self.gears[g].fixed)
            .collect()
    }

    /// The two gears' axial inertias reduced to a mesh's line of action, kg:
    /// `1 / (r_a^2 / J_a + r_b^2 / J_b)` (r: pitch radii of the meshing wheels).
    pub fn mesh_inertia(&self, m: &GearMesh) -> f64 {
        let (ga, gb) = (&self.gears[m.a.0], &self.gears[m.b.0]);
        let ra = ga.wheels[m.a.1].pitch_radius();
        let rb = gb.wheels[m.b.1].pitch_radius();
        1.0 / (ra * ra / ga.inertia[2] + rb * rb / gb.inertia[2])
    }

    /// The train without transmission line `line` (1-based): its gears, meshes and motor
    /// removed, indices renumbered, lines kept as named.
    pub fn without_line(&self, line: usize) -> GearTrain {
        let keep: Vec<usize> = (0..self.gears.len())
            .filter(|&g| self.gears[g].line != line)
            .collect();
        let index = |g: usize| keep.iter().position(|&k| k == g).expect("kept gear");
        GearTrain {
            gears: keep.iter().map(|&g| self.gears[g].clone()).collect(),
            meshes: self
                .meshes
                .iter()
                .filter(|m| m.line != line)
                .map(|m| GearMesh {
                    a: (index(m.a.0), m.a.1),
                    b: (index(m.b.0), m.b.1),
                    ..m.clone()
                })
                .collect(),
            motors: self
                .motors
                .iter()
                .filter(|m| m.line != line)
                .map(|m| Motor {
                    rotor: index(m.rotor),
                    ..m.clone()
                })
                .collect(),
        }
    }
}

/// A ratio the layout cannot realize.
#[derive(Clone, Debug, PartialEq)]
pub struct LayoutError {
    /// What and where.
    pub message: String,
}

fn err(message: String) -> LayoutError {
    LayoutError { message }
}

/// Disc of pitch radius r and width b: (mass, axial moment, transverse moment about its centre).
fn disc(density: f64, r: f64, b: f64) -> (f64, f64, f64) {
    let m = density * PI * r * r * b;
    (m, m * r * r / 2.0, m * (3.0 * r * r + b * b) / 12.0)
}

/// Mass and principal moments of a body made of its wheels (discs on one axis).
fn body_inertia(wheels: &[Wheel], s: &GearSettings) -> (f64, [f64; 3]) {
    let mut mass = 0.0;
    let (mut axial, mut transverse) = (0.0, 0.0);
    for w in wheels {
        let b = s.face_width_modules * w.module;
        let (m, a, t) = disc(s.density, w.pitch_radius(), b);
        mass += m;
        axial += a;
        transverse += t + m * w.axial_offset * w.axial_offset;
    }
    (mass, [transverse, transverse, axial])
}

/// Rotation taking z to `axis`.
fn frame_for_axis(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::z(), axis)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI))
}

/// A unit vector perpendicular to `axis`, turned by `angle` about it.
fn radial(axis: &Vector3<f64>, angle: f64) -> Vector3<f64> {
    let seed = if axis.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e = (seed - axis * axis.dot(&seed)).normalize();
    UnitQuaternion::from_axis_angle(&Unit::new_normalize(*axis), angle) * e
}

/// Inputs of a motor: direction, torque limit and preload (N m).
#[derive(Clone, Copy, Debug)]
pub struct MotorRating {
    /// Largest torque, N m.
    pub torque_max: f64,
    /// Preload, N m.
    pub preload: f64,
}

/// Builder state: gears laid out in world coordinates at the design posture.
struct Builder<'a> {
    s: &'a GearSettings,
    posed: arm::Posed,
    gears: Vec<(Gear, Isometry3<f64>)>,
    meshes: Vec<GearMesh>,
}

/// Gears placed one after another on a straight line of centres (parallel axes).
struct Chain {
    /// Centre of the last gear placed, world, m.
    centre: Vector3<f64>,
    /// Direction of the line of centres (unit, perpendicular to the axes).
    dir: Vector3<f64>,
    /// Orientation of the next gear's frame (z along its axis).
    rot: UnitQuaternion<f64>,
    /// Pitch radius of the wheel the next gear meshes with, m.
    radius: f64,
}

impl Builder<'_> {
    /// Place the next gear of a chain: its first wheel meshes with the chain's last wheel.
    fn next_gear(
        &mut self,
        chain: &mut Chain,
        line: usize,
        role: GearRole,
        name: String,
        bearing: usize,
        wheels: Vec<Wheel>,
    ) -> usize {
        let r = wheels[0].pitch_radius();
        chain.centre += chain.dir * (chain.radius + r);
        chain.radius = r;
        let world = Isometry3::from_parts(Translation3::from(chain.centre), chain.rot);
        self.add_gear(line, role, name, bearing, world, wheels)
    }

    fn add_gear(
        &mut self,
        line: usize,
        role: GearRole,
        name: String,
        bearing: usize,
        world: Isometry3<f64>,
        wheels: Vec<Wheel>,
    ) -> usize {
        let origin = Pose::from_isometry(&(self.posed.link_poses[bearing].inverse() * world));
        self.gears.push((
            Gear {
                name,
                line,
                role,
                bearing,
                origin,
                fixed: false,
                wheels,
                // Set by `layout` once every wheel of the body is placed.
                mass: 0.0,
                inertia: [0.0; 3],
            },
            world,
        ));
        self.gears.len() - 1
    }

    fn add_mesh(
        &mut self,
        line: usize,
        a: (usize, usize),
        b: (usize, usize),
        carrier: usize,
        ratio: f64,
    ) {
        let wa = self.gears[a.0].0.wheels[a.1];
        let face = self.s.face_width_modules * wa.module;
        let name = format!("{}__{}", self.gears[a.0].0.name, self.gears[b.0].0.name);
        self.meshes.push(GearMesh {
            name,
            line,
            a,
            b,
            carrier,
            ratio,
            backlash: self.s.backlash_modules * wa.module,
            stiffness: self.s.stiffness_per_width * face,
            damping_ratio: self.s.damping_ratio,
        });
    }
}

/// Lay out the gear train of a design on the primary arm at its design posture.
pub fn layout(
    design: &Design,
    primary: &PrimaryArm,
    posture: &[f64],
    settings: &GearSettings,
    ratings: &[MotorRating],
) -> Result<GearTrain, LayoutError> {
    let n = primary.dof();
    let posed = primary.pose(posture);
    let a = design.a();
    let mut b = Builder {
        s: settings,
        posed,
        gears: Vec::new(),
        meshes: Vec::new(),
    };
    let mut motors = Vec::new();
    for (k, &(first, last)) in design_spans(design).iter().enumerate() {
        let line = k + 1;
        let z_f = b.posed.axes[first];
        // Transfer gear on joint `first`'s axis, borne by link `first`; lines sit at
        // different places along the axis.
        let t_world = Isometry3::from_parts(
            Translation3::from(b.posed.points[first] + z_f * axial_offset(k)),
            frame_for_axis(&z_f),
        );
        let first_train = teeth::realize(a[(first, k)].abs(), &settings.teeth).map_err(|u| {
            err(format!(
                "line {line}: first-stage ratio |A({},{line})| = {:.4} cannot be met within {} stages of {}..{} teeth (best {:.4})",
                first + 1,
                a[(first, k)].abs(),
                settings.teeth.max_stages,
                settings.teeth.min,
                settings.teeth.max,
                u.best.ratio()
            ))
        })?;
        let mut transfer = b.add_gear(
            line,
            GearRole::Transfer,
            format!("line{line}_j{}", first + 1),
            first,
            t_world,
            vec![],
        );
        motor_stages(
            &mut b,
            line,
            first,
            transfer,
            &first_train.stages,
            a[(first, k)].signum(),
            k,
        );
        let rotor = b
            .gears
            .iter()
            .rposition(|(g, _)| g.line == line && g.role == GearRole::Rotor)
            .expect("motor stages add a rotor");
        motors.push(Motor {
            name: format!("motor{line}"),
            line,
            rotor,
            stator: first,
            direction: design.direction[k],
            torque_max: ratings[k].torque_max,
            preload: ratings[k].preload,
        });
        for j in first..last {
            // Aim at the designed A(j+1,k) from the A(j,k) the teeth realized so far, so
            // that tooth-ratio errors do not accumulate along the line.
            let realized: f64 = b
                .meshes
                .iter()
                .filter(|m| m.line == line)
                .map(|m| 1.0 / m.ratio)
                .product();
            let gamma = a[(j + 1, k)] / realized;
            transfer = joint_stage(&mut b, line, j, transfer, gamma, k, n)?;
        }
        b.gears[transfer].0.fixed = true;
        // The last gear is fixed to the line's last link.
        let world = b.gears[transfer].1;
        b.gears[transfer].0.bearing = last + 1;
        b.gears[transfer].0.origin =
            Pose::from_isometry(&(b.posed.link_poses[last + 1].inverse() * world));
    }
    for (g, _) in &mut b.gears {
        let (mass, inertia) = body_inertia(&g.wheels, settings);
        g.mass = mass;
        g.inertia = inertia;
        if g.role == GearRole::Rotor {
            // The input link's inertia is the model's (rotor and pinion), about its axis.
            let w = design.input_inertia[g.line - 1];
            g.inertia = [0.6 * w, 0.6 * w, w];
        }
    }
    Ok(GearTrain {
        gears: b.gears.into_iter().map(|(g, _)| g).collect(),
        meshes: b.meshes,
        motors,
    })
}

/// (first, last) joint of every line (0-based).
fn design_spans(d: &Design) -> Vec<(usize, usize)> {
    let n = d.pattern.len();
    (0..n + 1)
        .map(|k| {
            let rows: Vec<usize> = (0..n).filter(|&j| d.pattern[j][k] == 1).collect();
            (rows[0], *rows.last().expect("every column has a non-zero"))
        })
        .collect()
}

/// Rotor, compound gears and an idler if needed, from the motor to the transfer gear on
/// joint `first`'s axis, all borne by link `first` (the stator). `sign` is the sign of
/// `a_kk = psi / phi_first`.
fn motor_stages(
    b: &mut Builder,
    line: usize,
    first: usize,
    transfer: usize,
    stages: &[Stage],
    sign: f64,
    k: usize,
) {
    let m = b.s.motor_module;
    let z = b.posed.axes[first];
    // Motors of different lines leave their transfer gears in directions 90 degrees apart.
    let dir = radial(&z, k as f64 * PI / 2.0 + 0.3);
    let t_world = b.gears[transfer].1;
    // Each external mesh between parallel, equally directed axes reverses the rotation;
    // a_kk's sign asks for an even (+) or odd (-) count of meshes.
    let meshes_without_idler = stages.len();
    let parity_sign = if meshes_without_idler % 2 == 0 {
        1.0
    } else {
        -1.0
    };
    let idler = parity_sign != sign;
    // Work outwards from the transfer gear: its wheel is the last stage's driven gear.
    let last = stages[stages.len() - 1];
    let t_wheel = Wheel::spur(last.driven, m, 0.0);
    b.gears[transfer].0.wheels.push(t_wheel);
    let mut towards = (transfer, b.gears[transfer].0.wheels.len() - 1);
    let mut chain = Chain {
        centre: t_world.translation.vector,
        dir,
        rot: t_world.rotation,
        radius: t_wheel.pitch_radius(),
    };
    if idler {
        let teeth = last.driver.max(b.s.teeth.min).max(20).min(b.s.teeth.max);
        let id = b.next_gear(
            &mut chain,
            line,
            GearRole::Idler,
            format!("line{line}_motor_idler"),
            first,
            vec![Wheel::spur(teeth, m, 0.0)],
        );
        // The idler drives the transfer gear (gear a drives b in the stage direction).
        pending_mesh(b, line, (id, 0), towards, first);
        towards = (id, 0);
    }
    for (i, st) in stages.iter().enumerate().rev() {
        let is_rotor = i == 0;
        let mut wheels = vec![Wheel::spur(st.driver, m, 0.0)];
        if !is_rotor {
            wheels.push(Wheel::spur(
                stages[i - 1].driven,
                m,
                -b.s.face_width_modules * m * 1.5,
            ));
        }
        let (role, name) = if is_rotor {
            (GearRole::Rotor, format!("line{line}_rotor"))
        } else {
            (GearRole::Compound, format!("line{line}_stage{i}"))
        };
        let id = b.next_gear(&mut chain, line, role, name, first, wheels);
        pending_mesh(b, line, (id, 0), towards, first);
        towards = (id, if is_rotor { 0 } else { 1 });
        if !is_rotor {
            // The next (outer) driver meshes with this body's large wheel, in its plane.
            let large = b.gears[id].0.wheels[1];
            chain.radius = large.pitch_radius();
            chain.centre += z * large.axial_offset;
        }
    }
    // Meshes were added from the transfer gear outwards; put them in drive order.
    let count = stages.len() + usize::from(idler);
    let start = b.meshes.len() - count;
    b.meshes[start..].reverse();
}

/// Mesh between two spur wheels on parallel, equally directed axes (external): ratio
/// `-N_a / N_b`.
fn pending_mesh(
    b: &mut Builder,
    line: usize,
    a: (usize, usize),
    to: (usize, usize),
    carrier: usize,
) {
    let na = f64::from(b.gears[a.0].0.wheels[a.1].teeth);
    let nb = f64::from(b.gears[to.0].0.wheels[to.1].teeth);
    b.add_mesh(line, a, to, carrier, -na / nb);
}

/// Stage from the transfer gear on joint j's axis to a new transfer gear on joint j+1's
/// axis, carrier link j+1; returns the new gear. `gamma = A(j+1,k) / A(j,k)`.
fn joint_stage(
    b: &mut Builder,
    line: usize,
    j: usize,
    from: usize,
    gamma: f64,
    k: usize,
    n: usize,
) -> Result<usize, LayoutError> {
    assert!(j + 1 < n);
    let (za, zb) = (b.posed.axes[j], b.posed.axes[j + 1]);
    let (pa, pb) = (b.posed.points[j], b.posed.points[j + 1]);
    let carrier = j + 1;
    let cross = za.cross(&zb);
    let name = format!("line{line}_j{}", j + 2);
    if cross.norm() < 1e-9 {
        // Parallel axes: one spur ratio stage, idlers to span the centre distance.
        let d_vec = (pb - pa) - za * za.dot(&(pb - pa));
        let d = d_vec.norm();
        let same = za.dot(&zb) > 0.0;
        let (stage, module, idlers) = spur_with_idlers(d, gamma, same, b.s).ok_or_else(|| {
            err(format!(
                "line {line}: ratio {gamma:.4} between the parallel axes of joints {} and {} ({:.1} mm apart) has no spur stage with at most {} idlers of {}..{} teeth and a standard module",
                j + 1,
                j + 2,
                d * 1e3,
                b.s.max_idlers,
                b.s.teeth.min,
                b.s.teeth.max
            ))
        })?;
        let e = d_vec / d;
        let off = axial_offset(k) + b.s.face_width_modules * module * 2.0;
        let from_world = b.gears[from].1;
        let wa = Wheel::spur(stage.driver, module, off);
        b.gears[from].0.wheels.push(wa);
        let mut prev = (from, b.gears[from].0.wheels.len() - 1);
        let mut chain = Chain {
            centre: from_world.translation.vector + za * off,
            dir: e,
            rot: frame_for_axis(&za),
            radius: wa.pitch_radius(),
        };
        for (i, &teeth) in idlers.iter().enumerate() {
            let id = b.next_gear(
                &mut chain,
                line,
                GearRole::Idler,
                format!("line{line}_j{}_idler{}", j + 1, i + 1),
                carrier,
                vec![Wheel::spur(teeth, module, 0.0)],
            );
            pending_mesh(b, line, prev, (id, 0), carrier);
            prev = (id, 0);
        }
        chain.rot = frame_for_axis(&zb);
        let id = b.next_gear(
            &mut chain,
            line,
            GearRole::Transfer,
            name,
            j + 1,
            vec![Wheel::spur(stage.driven, module, 0.0)],
        );
        let na = f64::from(b.gears[prev.0].0.wheels[prev.1].teeth);
        let sign = if same { -1.0 } else { 1.0 };
        b.add_mesh(
            line,
            prev,
            (id, 0),
            carrier,
            sign * na / f64::from(stage.driven),
        );
        return Ok(id);
    }
    // Intersecting axes at right angles: a bevel pair with its apex at the intersection.
    let w0 = pb - pa;
    let dist = w0.dot(&cross).abs() / cross.norm();
    if dist > 1e-9 || za.dot(&zb).abs() > 1e-9 {
        return Err(err(format!(
            "line {line}: the axes of joints {} and {} are neither parallel nor intersecting at right angles ({:.1} mm apart, {:.1} deg); rbr lays out spur and bevel pairs only",
            j + 1,
            j + 2,
            dist * 1e3,
            za.dot(&zb).clamp(-1.0, 1.0).acos().to_degrees()
        )));
    }
    // Intersection point o = pa + s za with (o - pb) parallel to zb.
    let s = (pb - pa).dot(&(za - zb * zb.dot(&za))) / (1.0 - za.dot(&zb).powi(2));
    let o = pa + za * s;
    let stage = teeth::single_stages(gamma.abs(), &b.s.teeth, 1).first().copied().ok_or_else(|| {
        err(format!("line {line}: bevel ratio |{gamma:.4}| between joints {} and {} needs more than one stage of {}..{} teeth", j + 1, j + 2, b.s.teeth.min, b.s.teeth.max))
    })?;
    let module =
        b.s.modules
            .iter()
            .copied()
            .find(|&m| m >= 1e-3)
            .unwrap_or(b.s.modules[0]);
    let (ra, rb) = (
        module * f64::from(stage.driver) / 2.0,
        module * f64::from(stage.driven) / 2.0,
    );
    // Kinematic ratio -s_a s_b N_a/N_b must have gamma's sign (ratio = 1/gamma).
    let s_a = 1.0;
    let s_b = -gamma.signum() * s_a;
    // Pitch circles touch: wheel a's centre lies r_b from the apex along its axis, wheel
    // b's r_a along its own. (Lines sharing an axis pair share this place: the layout does
    // not check collisions between lines.)
    let ca = o + za * (s_a * rb);
    let cb = o + zb * (s_b * ra);
    let from_world = b.gears[from].1;
    let wa = Wheel {
        teeth: stage.driver,
        module,
        kind: WheelKind::Bevel,
        axial_offset: (ca - from_world.translation.vector).dot(&za),
    };
    b.gears[from].0.wheels.push(wa);
    let wheel_a = b.gears[from].0.wheels.len() - 1;
    let world = Isometry3::from_parts(Translation3::from(cb), frame_for_axis(&zb));
    let id = b.add_gear(
        line,
        GearRole::Transfer,
        name,
        j + 1,
        world,
        vec![Wheel {
            teeth: stage.driven,
            module,
            kind: WheelKind::Bevel,
            axial_offset: 0.0,
        }],
    );
    b.add_mesh(
        line,
        (from, wheel_a),
        (id, 0),
        carrier,
        -s_a * s_b * f64::from(stage.driver) / f64::from(stage.driven),
    );
    Ok(id)
}

/// Where line k's gears sit along a shared joint axis, m (lines 12 mm apart).
fn axial_offset(k: usize) -> f64 {
    0.012 * k as f64 - 0.018
}

/// A spur stage of ratio |gamma| (driven/driver) between parallel axes d apart with idlers
/// of equal teeth: the number of idlers fixes the sign (`gamma` = 1 / kinematic ratio,
/// an external chain with i idlers has kinematic sign (-1)^(i+1), reversed for opposed
/// axes), the module and idler teeth make the centre distance exact:
/// `m (N_a + N_b + 2 i N_i) / 2 = d`. Of all such stages the lightest (wheels as discs of
/// equal face width in modules) is taken.
fn spur_with_idlers(
    d: f64,
    gamma: f64,
    same_direction: bool,
    s: &GearSettings,
) -> Option<(Stage, f64, Vec<u32>)> {
    let candidates = teeth::single_stages(gamma.abs(), &s.teeth, usize::MAX);
    let mut best: Option<(f64, Stage, f64, Vec<u32>)> = None;
    for idlers in 0..=s.max_idlers {
        let chain_sign =
            if idlers % 2 == 0 { -1.0 } else { 1.0 } * if same_direction { 1.0 } else { -1.0 };
        if chain_sign != gamma.signum() {
            continue;
        }
        for &m in &s.modules {
            let total = 2.0 * d / m;
            if (total - total.round()).abs() > 1e-6 * total {
                continue;
            }
            let total = total.round() as i64;
            for st in &candidates {
                let rest = total - i64::from(st.driver) - i64::from(st.driven);
                let ni = match idlers {
                    0 if rest == 0 => 0,
                    0 => continue,
                    i if rest > 0 && rest % (2 * i as i64) == 0 => rest / (2 * i as i64),
                    _ => continue,
                };
                if idlers > 0 && (ni < i64::from(s.teeth.min) || ni > i64::from(s.teeth.max)) {
                    continue;
                }
                // Mass of discs of width w m: proportional to m^3 (sum of N^2).
                let sq = |t: i64| (t * t) as f64;
                let mass = m.powi(3)
                    * (sq(i64::from(st.driver))
                        + sq(i64::from(st.driven))
                        + idlers as f64 * sq(ni));
                if best.as_ref().is_none_or(|b| mass < b.0) {
                    best = Some((mass, *st, m, vec![ni as u32; idlers]));
                }
            }
        }
    }
    best.map(|(_, st, m, idlers)| (st, m, idlers))
}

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
