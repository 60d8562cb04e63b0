//! Laying out a design's gear train on the primary arm (paper step 6): motor stages from
//! each rotor to the first joint axis of its line, then a stage across every pair of
//! consecutive joint axes it drives (bevel pair for intersecting perpendicular axes, spur
//! gears with idlers across parallel ones), teeth and module chosen so every centre
//! distance is exact.

use super::*;
use crate::arm::{self, PrimaryArm};
use crate::design::Design;
use crate::spec::{GearSettings, MotorRating};
use crate::train::teeth::{self, Stage};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use std::f64::consts::PI;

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
