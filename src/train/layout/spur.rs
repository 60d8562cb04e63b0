//! Spur stages between parallel axes: the driving and driven wheels with idlers, straight
//! when the teeth span the centre distance exactly, bent at the first idler otherwise.

use super::*;

/// Spur gears with idlers from gear `from` (its axis the line `(pa, za)`) to a new
/// transfer gear on the parallel axis `(pb, zb)` of joint j+1, borne by link j+1 (the
/// carrier); the driving wheel sits `off` along za from the gear's frame. Returns the new
/// gear.
#[allow(clippy::too_many_arguments)]
pub(super) fn spur_stage(
    b: &mut Builder,
    line: usize,
    j: usize,
    from: usize,
    off: f64,
    (pa, za): (Vector3<f64>, Vector3<f64>),
    (pb, zb): (Vector3<f64>, Vector3<f64>),
    gamma: f64,
    name: String,
) -> Result<usize, LayoutError> {
    let (carrier, bearing) = (j + 1, j + 1);
    let joints = format!("joints {} and {}", j + 1, j + 2);
    let d_vec = (pb - pa) - za * za.dot(&(pb - pa));
    let d = d_vec.norm();
    let same = za.dot(&zb) > 0.0;
    let (stage, module, idlers) = spur_with_idlers(d, gamma, same, b.s).ok_or_else(|| {
        err(format!(
            "line {line}: ratio {gamma:.4} between the parallel axes of {joints} ({:.1} mm apart) has no spur stage with at most {} idlers of {}..{} teeth and a standard module",
            d * 1e3,
            b.s.max_idlers,
            b.s.teeth.min,
            b.s.teeth.max
        ))
    })?;
    let e = d_vec / d;
    let off = off + b.s.face_width_modules * module * 2.0;
    let from_world = b.gears[from].1;
    let wa = Wheel::spur(stage.driver, module, off);
    b.gears[from].0.wheels.push(wa);
    let mut prev = (from, b.gears[from].0.wheels.len() - 1);
    let start = from_world.translation.vector + za * off;
    let mut chain = Chain {
        centre: start,
        dir: e,
        rot: frame_for_axis(&za),
        radius: wa.pitch_radius(),
    };
    // Straight when the teeth span d exactly; otherwise bent at the first idler, the other
    // idlers in line with the last gear (a triangle of sides L0, L_rest, d).
    let ri = idlers.first().map_or(0.0, |&t| module * f64::from(t) / 2.0);
    let rb = module * f64::from(stage.driven) / 2.0;
    let l0 = wa.pitch_radius() + ri;
    let l_rest = 2.0 * ri * idlers.len().saturating_sub(1) as f64 + ri + rb;
    let bent = !idlers.is_empty() && (l0 + l_rest - d).abs() > 1e-9 * d;
    let end = start + e * d;
    for (i, &teeth) in idlers.iter().enumerate() {
        if bent {
            chain.dir = if i == 0 {
                let cos = ((l0 * l0 + d * d - l_rest * l_rest) / (2.0 * l0 * d)).clamp(-1.0, 1.0);
                let f = za.cross(&e).normalize();
                e * cos + f * (1.0 - cos * cos).sqrt()
            } else {
                (end - chain.centre).normalize()
            };
        }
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
    if bent {
        chain.dir = (end - chain.centre).normalize();
    }
    chain.rot = frame_for_axis(&zb);
    let id = b.next_gear(
        &mut chain,
        line,
        GearRole::Transfer,
        name,
        bearing,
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
    Ok(id)
}

/// A spur stage of ratio |gamma| (driven/driver) between parallel axes d apart with idlers
/// of equal teeth: the number of idlers fixes the sign (`gamma` = 1 / kinematic ratio,
/// an external chain with i idlers has kinematic sign (-1)^(i+1), reversed for opposed
/// axes), the module and idler teeth make the centre distance exact:
/// `m (N_a + N_b + 2 i N_i) / 2 = d`. Of all such stages the lightest (wheels as discs of
/// equal face width in modules) is taken.
pub(super) fn spur_with_idlers(
    d: f64,
    gamma: f64,
    same_direction: bool,
    s: &GearSettings,
) -> Option<(Stage, f64, Vec<u32>)> {
    let candidates = teeth::single_stages(gamma.abs(), &s.teeth, usize::MAX);
    let mut best: Option<(f64, Stage, f64, Vec<u32>)> = None;
    for idlers in 0..=s.max_idlers {
        if !sign_fits(idlers, same_direction, gamma) {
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
                let mass = chain_mass(m, st, idlers, ni as u32);
                if best.as_ref().is_none_or(|b| mass < b.0) {
                    best = Some((mass, *st, m, vec![ni as u32; idlers]));
                }
            }
        }
    }
    if best.is_none() {
        best = bent_spur_with_idlers(d, gamma, same_direction, s, &candidates);
    }
    best.map(|(_, st, m, idlers)| (st, m, idlers))
}

/// Whether an external chain with `idlers` idlers has gamma's sign: kinematic sign
/// (-1)^(i+1), reversed for opposed axes.
pub(super) fn sign_fits(idlers: usize, same_direction: bool, gamma: f64) -> bool {
    let chain_sign =
        if idlers % 2 == 0 { -1.0 } else { 1.0 } * if same_direction { 1.0 } else { -1.0 };
    chain_sign == gamma.signum()
}

/// Mass of a chain's discs of width proportional to the module: `m^3` times the sum of the
/// squared teeth (a common factor left out).
pub(super) fn chain_mass(m: f64, st: &Stage, idlers: usize, idler_teeth: u32) -> f64 {
    let sq = |t: u32| f64::from(t).powi(2);
    m.powi(3) * (sq(st.driver) + sq(st.driven) + idlers as f64 * sq(idler_teeth))
}

/// Largest bend of an idler chain at its first idler, rad: keeps the chain's gears clear of
/// each other.
const MAX_BEND: f64 = std::f64::consts::FRAC_PI_3;

/// When no straight chain spans `d` exactly: a chain bent at its first idler (the others in
/// line with the driven gear), which spans any d with
/// `|L0 - L_rest| < d < L0 + L_rest`, `L0 = r_a + r_i`, `L_rest = (2 i - 1) r_i + r_b`,
/// the driving and driven gears clear of each other (`d >= r_a + r_b + 2 m`) and the bend
/// at most [`MAX_BEND`]. Per module and stage the fewest idler teeth that reach; of all,
/// the lightest. (mass, stage, module, idler teeth).
pub(super) fn bent_spur_with_idlers(
    d: f64,
    gamma: f64,
    same_direction: bool,
    s: &GearSettings,
    candidates: &[Stage],
) -> Option<(f64, Stage, f64, Vec<u32>)> {
    let mut best: Option<(f64, Stage, f64, Vec<u32>)> = None;
    for idlers in 1..=s.max_idlers {
        if !sign_fits(idlers, same_direction, gamma) {
            continue;
        }
        for &m in &s.modules {
            for st in candidates {
                let (ra, rb) = (
                    m * f64::from(st.driver) / 2.0,
                    m * f64::from(st.driven) / 2.0,
                );
                if d < ra + rb + 2.0 * m {
                    continue;
                }
                let fits = |ni: u32| {
                    let ri = m * f64::from(ni) / 2.0;
                    let l0 = ra + ri;
                    let l_rest = (2 * idlers - 1) as f64 * ri + rb;
                    if !(d < l0 + l_rest && d > (l0 - l_rest).abs()) {
                        return false;
                    }
                    let cos = (l0 * l0 + d * d - l_rest * l_rest) / (2.0 * l0 * d);
                    cos.acos() <= MAX_BEND
                };
                let Some(ni) = (s.teeth.min..=s.teeth.max).find(|&ni| fits(ni)) else {
                    continue;
                };
                let mass = chain_mass(m, st, idlers, ni);
                if best.as_ref().is_none_or(|b| mass < b.0) {
                    best = Some((mass, *st, m, vec![ni; idlers]));
                }
            }
        }
    }
    best
}
