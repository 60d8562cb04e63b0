//! Bevel pairs between intersecting axes, at any shaft angle.

use super::*;

/// Module of the bevel pairs: the first standard module of at least 1 mm.
pub(super) fn bevel_module(s: &GearSettings) -> f64 {
    s.modules
        .iter()
        .copied()
        .find(|&m| m >= 1e-3)
        .unwrap_or(s.modules[0])
}

/// Teeth of a one-stage bevel pair of ratio |gamma|.
pub(super) fn bevel_teeth(
    b: &Builder,
    line: usize,
    joints: &str,
    gamma: f64,
) -> Result<Stage, LayoutError> {
    teeth::single_stages(gamma.abs(), &b.s.teeth, 1)
        .first()
        .copied()
        .ok_or_else(|| {
            err(format!(
                "line {line}: bevel ratio |{gamma:.4}| between {joints} needs more than one stage of {}..{} teeth",
                b.s.teeth.min, b.s.teeth.max
            ))
        })
}

/// A bevel pair from gear `from` (axis `(o, za)`) to a new gear on axis `(o, zb)` with the
/// apex at o, borne by `bearing`; returns the new gear. `s_b` = +1 puts the new wheel on
/// the +zb side of the apex (shaft angle = the angle between za and zb), -1 on the other
/// (the supplementary angle); the kinematic ratio is `-s_b N_a/N_b` (wheel a on the +za
/// side). Pitch cones: `tan delta_a = sin S / (N_b/N_a + cos S)`, each wheel's centre at
/// `r / tan delta` from the apex (for S = 90 degrees, wheel a's at r_b, b's at r_a).
#[allow(clippy::too_many_arguments)]
pub(super) fn bevel_pair(
    b: &mut Builder,
    line: usize,
    joints: &str,
    from: usize,
    (o, za): (Vector3<f64>, Vector3<f64>),
    (ob, zb): (Vector3<f64>, Vector3<f64>),
    stage: Stage,
    s_b: f64,
    carrier: usize,
    name: String,
    role: GearRole,
    bearing: usize,
) -> Result<usize, LayoutError> {
    let module = bevel_module(b.s);
    let (na, nb) = (f64::from(stage.driver), f64::from(stage.driven));
    let (ra, rb) = (module * na / 2.0, module * nb / 2.0);
    let s_a = 1.0;
    // Shaft angle between the wheels' apex-outward directions s_a za and s_b zb.
    let cos_s = (s_a * s_b * za.dot(&zb)).clamp(-1.0, 1.0);
    let sin_s = za.cross(&zb).norm();
    let shaft = cos_s.acos();
    if !(shaft.to_degrees() >= 10.0 && shaft.to_degrees() <= 170.0) {
        return Err(err(format!(
            "line {line}: the axes of {joints} meet at {:.2} deg; a bevel pair needs a shaft angle between 10 and 170 deg",
            shaft.to_degrees()
        )));
    }
    // Centre distances from the apex along each axis: r_a / tan delta_a, r_b / tan delta_b.
    let (da, db) = if cos_s.abs() < 1e-12 {
        (rb, ra)
    } else {
        ((rb + ra * cos_s) / sin_s, (ra + rb * cos_s) / sin_s)
    };
    let ca = o + za * (s_a * da);
    let cb = ob + zb * (s_b * db);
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
        role,
        name,
        bearing,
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
        -s_a * s_b * na / nb,
    );
    Ok(id)
}
