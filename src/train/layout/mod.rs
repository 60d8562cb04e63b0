//! Laying out a design's gear train on the primary arm (paper step 6): motor stages from
//! each rotor to the first joint axis of its line, then a stage across every pair of
//! consecutive joint axes it drives (bevel pair for intersecting perpendicular axes, spur
//! gears with idlers across parallel ones), teeth and module chosen so every centre
//! distance is exact.

mod bevel;
mod spur;

use super::*;
use crate::arm::{self, AxisPair, AxisRelation, AxisTolerances, PrimaryArm};
use crate::design::Design;
use crate::spec::{GearSettings, MotorRating};
use crate::train::teeth::{self, Stage};
use bevel::{bevel_module, bevel_pair, bevel_teeth};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use spur::{chain_mass, spur_stage, spur_with_idlers};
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
    tolerances: &AxisTolerances,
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
            transfer = joint_stage(&mut b, line, j, transfer, gamma, k, n, tolerances)?;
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
///
/// By the axes' relation (see [`AxisPair`]): parallel axes get spur gears with idlers,
/// intersecting axes a bevel pair with its apex at the intersection (any shaft angle), skew
/// axes a bevel pair onto an intermediate shaft parallel to joint j+1's axis through the
/// foot of the common normal on joint j's, then spur gears with idlers across the offset.
#[allow(clippy::too_many_arguments)]
fn joint_stage(
    b: &mut Builder,
    line: usize,
    j: usize,
    from: usize,
    gamma: f64,
    k: usize,
    n: usize,
    tol: &AxisTolerances,
) -> Result<usize, LayoutError> {
    assert!(j + 1 < n);
    let axis = (b.posed.points[j], b.posed.axes[j]);
    let mut from = from;
    let mut axis = axis;
    let mut gamma = gamma;
    let mut off = axial_offset(k);
    for used in 1.. {
        let failed = match direct_stage(b, line, j, from, axis, gamma, off, tol) {
            Ok(id) => return Ok(id),
            Err(e) => e,
        };
        if used >= b.s.teeth.max_stages {
            return Err(failed);
        }
        // One compound reduction on the carrier, then try again from its shaft.
        let Some((id, shaft, rest)) = reduction(b, line, j, from, axis, gamma, tol) else {
            return Err(failed);
        };
        (from, axis, gamma, off) = (id, shaft, rest, 0.0);
    }
    unreachable!("the loop returns")
}

/// A compound gear borne by the carrier (link j+1) on a shaft parallel to the `from` gear's
/// axis, one spur stage away, taking the first stage of a multi-stage realization of
/// |gamma|; the shaft is offset towards joint j+1's axis so that it keeps the relation of
/// the two axes (parallel stays parallel, intersecting stays intersecting). Returns the
/// gear, its shaft and the gamma left for the stage from it.
fn reduction(
    b: &mut Builder,
    line: usize,
    j: usize,
    from: usize,
    (pa, za): (Vector3<f64>, Vector3<f64>),
    gamma: f64,
    tol: &AxisTolerances,
) -> Option<(usize, (Vector3<f64>, Vector3<f64>), f64)> {
    let (pb, zb) = (b.posed.points[j + 1], b.posed.axes[j + 1]);
    let pair = AxisPair::new(j, (pa, za), (pb, zb), tol);
    let towards = match pair.relation {
        AxisRelation::Parallel | AxisRelation::Skew => pair.foot_b - pair.foot_a,
        AxisRelation::Intersecting => zb - za * za.dot(&zb),
        AxisRelation::Coaxial => return None,
    };
    let e = towards.try_normalize(1e-12)?;
    // The tooth search is thorough for reductions; a speed-up is a reduction reversed.
    let speed_up = gamma.abs() < 1.0;
    let target = if speed_up {
        1.0 / gamma.abs()
    } else {
        gamma.abs()
    };
    let train = teeth::realize(target, &b.s.teeth).ok()?;
    let first = *train.stages.first()?;
    let st = if speed_up {
        Stage {
            driver: first.driven,
            driven: first.driver,
        }
    } else {
        first
    };
    let m = bevel_module(b.s);
    let from_world = b.gears[from].1;
    let off = b.s.face_width_modules * m * 2.0 * b.gears[from].0.wheels.len() as f64;
    let wa = Wheel::spur(st.driver, m, off);
    b.gears[from].0.wheels.push(wa);
    let wheel_a = b.gears[from].0.wheels.len() - 1;
    let mut chain = Chain {
        centre: from_world.translation.vector + za * off,
        dir: e,
        rot: frame_for_axis(&za),
        radius: wa.pitch_radius(),
    };
    let id = b.next_gear(
        &mut chain,
        line,
        GearRole::Compound,
        {
            let prefix = format!("line{line}_j{}_reduction", j + 1);
            let before = b
                .gears
                .iter()
                .filter(|(g, _)| g.name.starts_with(&prefix))
                .count();
            format!("{prefix}{}", before + 1)
        },
        j + 1,
        vec![Wheel::spur(st.driven, m, 0.0)],
    );
    pending_mesh(b, line, (from, wheel_a), (id, 0), j + 1);
    let ratio = -f64::from(st.driver) / f64::from(st.driven);
    Some((id, (chain.centre, za), gamma * ratio))
}

/// One stage from gear `from` on the line `(pa, za)` to a new transfer gear on joint j+1's
/// axis (see [`joint_stage`]); Err, with the builder unchanged, if none realizes gamma.
#[allow(clippy::too_many_arguments)]
fn direct_stage(
    b: &mut Builder,
    line: usize,
    j: usize,
    from: usize,
    (pa, za): (Vector3<f64>, Vector3<f64>),
    gamma: f64,
    off: f64,
    tol: &AxisTolerances,
) -> Result<usize, LayoutError> {
    let (pb, zb) = (b.posed.points[j + 1], b.posed.axes[j + 1]);
    let pair = AxisPair::new(j, (pa, za), (pb, zb), tol);
    let name = format!("line{line}_j{}", j + 2);
    let joints = format!("joints {} and {}", j + 1, j + 2);
    match pair.relation {
        AxisRelation::Parallel => {
            spur_stage(b, line, j, from, off, (pa, za), (pb, zb), gamma, name)
        }
        AxisRelation::Coaxial => Err(err(format!(
            "line {line}: the axes of {joints} are one line ({:.3e} rad, {:.3e} m apart); no gear stage joins coaxial joints",
            pair.angle.min(PI - pair.angle),
            pair.distance
        ))),
        AxisRelation::Intersecting => {
            let stage = bevel_teeth(b, line, &joints, gamma)?;
            // Kinematic ratio -s_a s_b N_a/N_b must have gamma's sign (ratio = 1/gamma).
            let s_b = -gamma.signum();
            let apex = if pair.perpendicular {
                // Intersection o = pa + s za with (o - pb) parallel to zb.
                let s = (pb - pa).dot(&(za - zb * zb.dot(&za))) / (1.0 - za.dot(&zb).powi(2));
                pa + za * s
            } else {
                pair.foot_a
            };
            bevel_pair(
                b,
                line,
                &joints,
                from,
                (apex, za),
                (apex, zb),
                stage,
                s_b,
                j + 1,
                name,
                GearRole::Transfer,
                j + 1,
            )
        }
        AxisRelation::Skew => {
            // Intermediate shaft c: direction zb through the foot on a; the bevel pair a-c
            // (1:1) takes either sign, the spur stage c-b the rest of gamma.
            let module = bevel_module(b.s);
            let teeth = b.s.teeth.min.max(20).min(b.s.teeth.max);
            let stage = Stage {
                driver: teeth,
                driven: teeth,
            };
            let mut best: Option<(f64, f64)> = None;
            for s_c in [1.0, -1.0] {
                // Bevel kinematic ratio -s_c (1:1): the spur stage gets gamma_spur =
                // gamma * ratio_bevel.
                let gamma_spur = gamma * -s_c;
                let d = pair.distance;
                if let Some((st, m, idl)) = spur_with_idlers(d, gamma_spur, true, b.s) {
                    let mass = chain_mass(m, &st, idl.len(), idl.first().copied().unwrap_or(0));
                    if best.is_none_or(|(bm, _)| mass < bm) {
                        best = Some((mass, s_c));
                    }
                }
            }
            let Some((_, s_c)) = best else {
                return Err(err(format!(
                    "line {line}: the skew axes of {joints} ({:.1} mm apart, {:.3} deg) need a spur stage of ratio {:.4} across the offset, and none with at most {} idlers of {}..{} teeth and a standard module fits",
                    pair.distance * 1e3,
                    pair.angle.to_degrees(),
                    gamma.abs(),
                    b.s.max_idlers,
                    b.s.teeth.min,
                    b.s.teeth.max
                )));
            };
            let shaft = bevel_pair(
                b,
                line,
                &joints,
                from,
                (pair.foot_a, za),
                (pair.foot_a, zb),
                stage,
                s_c,
                j + 1,
                format!("line{line}_j{}_shaft", j + 2),
                GearRole::Compound,
                j + 1,
            )?;
            // The spur wheel beside the bevel wheel, away from the apex.
            let off = s_c * b.s.face_width_modules * module * 1.5;
            let c_point = b.gears[shaft].1.translation.vector;
            spur_stage(
                b,
                line,
                j,
                shaft,
                off,
                (c_point, zb),
                (pb, zb),
                gamma * -s_c,
                name,
            )
        }
    }
}

/// Where line k's gears sit along a shared joint axis, m (lines 12 mm apart).
fn axial_offset(k: usize) -> f64 {
    0.012 * k as f64 - 0.018
}
