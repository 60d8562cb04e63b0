//! Gear-aware inertia match, the stage between the gear train and the mechanism.
//!
//! The paper's match (Eq. 6, `M_p = A W A^T`) counts only the input links (rotors), and an
//! arm without weight. The laid-out train adds its own gears (motor idlers, compound
//! stages, transfer gears and idlers on the links), whose inertia moves the optimum, and
//! holding the arm against gravity takes part of every motor's torque. This stage scales
//! the first-stage ratios a_kk — all by one factor s (`A -> s A`), then each line's alone
//! (column k of A; every sign, so the null vector's signs, kept) — lays the train out
//! again for each, and keeps the ratios that maximize the usable capacity of the
//! laid-out train ([`usable`]: the acceleration it reaches in every direction with every
//! motor between its preload and its limit, gravity held, `M_tot` including every gear).
//! With massless gears, no gravity and the unit ball of motor torques the optimum is
//! s = 1, the paper's
//! match (DESIGN.md §3's Loewner-order result).

use crate::design::{self, Design, allocation};
use crate::error::Result;
use crate::model::Model;
use crate::train;
use crate::train::mechanism::Mechanism;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Smallest and largest scale searched: down to half the rotor-only ratios, and up to 16
/// times them for arms whose weight the rotor-only ratios cannot hold.
const SCALE_RANGE: (f64, f64) = (0.5, 16.0);
/// Ratio between neighbouring scales of the coarse search.
const GRID_STEP: f64 = 1.1;
/// Width (in ln of the scale) at which the golden-section refinement stops; also the
/// relative gain below which a line's ratio is not moved: designs whose usable
/// capacities differ by less are ties to the match.
pub const TOLERANCE: f64 = 1e-3;
/// Each line's ratio alone, relative to the common scale's: the range searched (down to
/// half, up to twice) and the grid points over it (geometric).
const LINE_RANGE: (f64, f64) = (0.5, 2.0);
const LINE_GRID: usize = 9;
/// Most sweeps over the lines, per line: a sweep moves one line (or several together), so
/// a search that must move every line a few times needs a few sweeps per line.
const LINE_SWEEPS_PER_LINE: usize = 4;

/// What the gear-aware match found.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct GearMatch {
    /// Chosen common factor s on every first-stage ratio (1 = the paper's rotor-only match).
    pub scale: f64,
    /// Each line's factor on its rotor-only first-stage ratio a_kk (column k of A):
    /// `scale`, then that line's own refinement.
    pub line_scales: Vec<f64>,
    /// Capacity of the laid-out train at `scale`, rad/s^2 per N m.
    pub capacity: f64,
    /// Usable capacity of the laid-out train at `scale` ([`capacities`]), rad/s^2.
    pub usable: f64,
    /// The motors holding the arm at rest at `scale`.
    pub holding: Holding,
    /// Capacity of the laid-out train of the rotor-only match (s = 1), rad/s^2 per N m.
    pub rotor_match_capacity: f64,
    /// Its usable capacity, rad/s^2 (negative: its motors cannot hold the arm).
    pub rotor_match_usable: f64,
    /// The scaled structure matrix `s A` (rows joints), N m on the joint per N m of motor.
    pub structure_matrix: Vec<Vec<f64>>,
    /// The structure matrix of the laid-out train at `scale`, from its gear graph (the
    /// realized teeth; rows joints).
    pub train_structure_matrix: Vec<Vec<f64>>,
    /// `M_tot` of the laid-out train at `scale` and the design posture: M_p plus every
    /// secondary link, kg m^2 (rows joints).
    pub total_inertia: Vec<Vec<f64>>,
    /// Coarse search of the common scale: (s, capacity in rad/s^2 per N m, usable
    /// capacity in rad/s^2) for every scale whose train could be laid out.
    pub samples: Vec<(f64, f64, f64)>,
    /// Sweeps over the lines the second step made, and whether it stopped because no line
    /// gained (rather than at `4 x lines` sweeps).
    pub sweeps: usize,
    pub converged: bool,
}

/// The motors holding a laid-out arm at rest at its design posture against
/// [`standard_gravity`](crate::train::mechanism::standard_gravity), by the design's
/// allocation ([`allocation::distribute`]: every motor at or above its preload).
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Holding {
    /// Each motor's command, N m in its own direction.
    pub commands: Vec<f64>,
    /// Largest command over its motor's limit (above 1: the motors cannot hold the arm).
    pub fraction: f64,
}

/// How the motors of a laid-out train hold its arm at rest at the design posture.
pub fn holding(mech: &Mechanism) -> Holding {
    let q = &mech.posture;
    let a = train::structure_matrix(&mech.arm, q, &mech.train).expect("analysed train");
    let motors = &mech.train.motors;
    let direction: Vec<i8> = motors.iter().map(|m| m.direction).collect();
    let dir: Vec<f64> = direction.iter().map(|&d| f64::from(d)).collect();
    let limit: Vec<f64> = motors.iter().map(|m| m.torque_max).collect();
    let preload: Vec<f64> = motors.iter().map(|m| m.preload).collect();
    let gravity = crate::train::mechanism::gravity_torques(
        mech,
        q,
        &crate::train::mechanism::standard_gravity(),
    );
    let pinv = a.clone().pseudo_inverse(1e-12).expect("full row rank");
    let xi0 = design::null_vector(&a, &direction);
    let d = allocation::distribute(&pinv, &xi0, &dir, &preload, &limit, &(-gravity));
    let commands: Vec<f64> = (0..limit.len()).map(|k| dir[k] * d.xi[k]).collect();
    Holding {
        fraction: (0..limit.len())
            .map(|k| commands[k] / limit[k])
            .fold(f64::NEG_INFINITY, f64::max),
        commands,
    }
}

/// Capacity (rad/s^2 per N m, [`capacity`]) and usable capacity (rad/s^2,
/// [`usable`]) of a laid-out train, from one analysis of its A and `M_tot`.
pub fn capacities(mech: &Mechanism) -> (f64, f64) {
    let q = &mech.posture;
    let a = train::structure_matrix(&mech.arm, q, &mech.train).expect("analysed train");
    let m_tot = train::total_inertia(&mech.arm, q, &mech.train).expect("analysed train");
    let g = m_tot
        .clone()
        .lu()
        .solve(&a)
        .expect("M_tot is positive definite");
    (g.singular_values().min(), usable_with(mech, &m_tot, &g))
}

/// Usable capacity for the acceleration map `g` (rad/s^2 per N m, rows joints, columns
/// motors: `M_tot^-1 A`, from theory or measured), rad/s^2: the largest joint
/// acceleration the drive reaches in every direction from rest at the design posture,
/// gravity held, with every motor between its preload and its limit in its own direction
/// (as a backlash-free drive must run). The reachable accelerations form the zonotope
/// `M_tot^-1 gravity + g xi`, `xi` in that box; this is the distance from zero to its
/// boundary, negative where zero lies outside it (the motors cannot hold the arm). It is
/// the paper's capacity `sigma_min(g)` (the image of the unit ball of motor torques)
/// with the motors' real bounds.
pub fn usable(mech: &Mechanism, g: &DMatrix<f64>) -> f64 {
    let m_tot =
        train::total_inertia(&mech.arm, &mech.posture, &mech.train).expect("analysed train");
    usable_with(mech, &m_tot, g)
}

/// [`usable`] with the train's `M_tot` (kg m^2) already at hand.
fn usable_with(mech: &Mechanism, m_tot: &DMatrix<f64>, g: &DMatrix<f64>) -> f64 {
    let mut centre = gravity_acceleration(mech, m_tot);
    let mut generators = DMatrix::zeros(g.nrows(), g.ncols());
    for (k, m) in mech.train.motors.iter().enumerate() {
        let d = f64::from(m.direction);
        centre += g.column(k) * (d * (m.torque_max + m.preload) / 2.0);
        generators.set_column(k, &(g.column(k) * ((m.torque_max - m.preload) / 2.0)));
    }
    inscribed_radius(&generators, &centre)
}

/// The joint accelerations gravity alone gives the arm at rest at its design posture,
/// `M_tot^-1 gravity` (rad/s^2): the centre the motors' accelerations are reached from.
fn gravity_acceleration(mech: &Mechanism, m_tot: &DMatrix<f64>) -> DVector<f64> {
    let gravity = crate::train::mechanism::gravity_torques(
        mech,
        &mech.posture,
        &crate::train::mechanism::standard_gravity(),
    );
    m_tot
        .clone()
        .lu()
        .solve(&gravity)
        .expect("M_tot is positive definite")
}

/// Signed distance from the origin to the boundary of the zonotope
/// `{centre + generators t : |t_k| <= 1}` in R^n (positive inside; 0 for a flat one, NaN
/// for non-finite input). Its facets are normal
/// to the spans of n-1 generators, so the distance is the least over those normals u of
/// `sum_k |u . g_k| - |u . centre|`.
pub fn inscribed_radius(generators: &DMatrix<f64>, centre: &DVector<f64>) -> f64 {
    let (n, m) = generators.shape();
    if generators
        .iter()
        .chain(centre.iter())
        .any(|x| !x.is_finite())
    {
        return f64::NAN;
    }
    let mut normals = Vec::new();
    if n == 1 {
        normals.push(DVector::from_element(1, 1.0));
    } else {
        // Every subset of n-1 generators, as the two (of n+1) or more left out; the
        // normal is the generalized cross product (cofactors) of the subset.
        for subset in subsets(m, n - 1) {
            let s = generators.select_columns(&subset);
            let u = DVector::from_iterator(
                n,
                (0..n).map(|i| {
                    let minor = s.clone().remove_row(i).determinant();
                    if i % 2 == 0 { minor } else { -minor }
                }),
            );
            let norm = u.norm();
            if norm > 1e-12 * generators.norm().powi(n as i32 - 1) {
                normals.push(u / norm);
            }
        }
    }
    // No facet normal: the generators span less than R^n and the zonotope is flat.
    if normals.is_empty() {
        return 0.0;
    }
    normals
        .iter()
        .map(|u| {
            let spread: f64 = generators.column_iter().map(|g| u.dot(&g).abs()).sum();
            spread - u.dot(centre).abs()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Every subset of `size` elements of 0..m, in lexicographic order.
fn subsets(m: usize, size: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut current = Vec::with_capacity(size);
    fn extend(from: usize, m: usize, size: usize, c: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if c.len() == size {
            out.push(c.clone());
            return;
        }
        for i in from..m {
            c.push(i);
            extend(i + 1, m, size, c, out);
            c.pop();
        }
    }
    extend(0, m, size, &mut current, &mut out);
    out
}

/// `G = M_tot^-1 A` of a laid-out train at its design posture (rad/s^2 per N m), with A
/// and `M_tot` (M_p plus every secondary link) from the train itself.
pub fn capacity_map(mech: &Mechanism) -> DMatrix<f64> {
    let q = &mech.posture;
    let a = train::structure_matrix(&mech.arm, q, &mech.train).expect("analysed train");
    let m_tot = train::total_inertia(&mech.arm, q, &mech.train).expect("analysed train");
    m_tot.lu().solve(&a).expect("M_tot is positive definite")
}

/// Acceleration capacity of a laid-out train: the smallest singular value of
/// [`capacity_map`], rad/s^2 per N m.
pub fn capacity(mech: &Mechanism) -> f64 {
    capacity_map(mech).singular_values().min()
}

/// The design with line k's first-stage ratio a_kk (column k of A) scaled by `scales[k]`;
/// its acceleration analysis and inertia-match residual are those of the scaled A with
/// the input links only.
pub fn rescaled_design(d: &Design, scales: &[f64]) -> Design {
    let mut s = d.clone();
    let mut a = d.a();
    for (k, x) in scales.iter().enumerate() {
        a.column_mut(k).scale_mut(*x);
    }
    s.structure_matrix = design::rows(&a);
    s.outer = d.outer.iter().zip(scales).map(|(x, k)| x * k).collect();
    let m_p = d.m_p_matrix();
    let w = DMatrix::from_diagonal(&DVector::from_column_slice(&d.input_inertia));
    s.residual = (&a * w * a.transpose() - &m_p).amax() / m_p.diagonal().max();
    s.acceleration = design::acceleration(&m_p, &a, &d.input_inertia);
    s
}

/// A usable capacity as text: rad/s^2, or what zero or a negative value means.
pub fn usable_text(u: f64) -> String {
    if u > 0.0 {
        format!("{u:.1} rad/s^2")
    } else if u == 0.0 {
        "none (the accelerations span fewer than every direction)".into()
    } else {
        format!(
            "none (the motors cannot hold the arm: {:.1} rad/s^2 short)",
            -u
        )
    }
}

/// Capacity and usable capacity of the design with line k's first-stage ratio scaled by
/// `scales[k]`, if its train can be laid out.
fn rescaled_capacity(model: &Model, d: &Design, scales: &[f64]) -> Option<(f64, f64)> {
    Mechanism::from_design(model, &rescaled_design(d, scales))
        .ok()
        .map(|m| capacities(&m))
}

/// The best of `f` (None: not laid out, ranks last) over `grid` (ln of a scale, ascending;
/// points evaluated in parallel), refined by golden-section search between the best
/// point's neighbours (within `bounds`) to [`TOLERANCE`]. Returns (ln x, f) and the grid's
/// values.
fn maximize(
    f: &(dyn Fn(f64) -> Option<(f64, f64)> + Sync),
    grid: &[f64],
    bounds: (f64, f64),
) -> ((f64, f64), Vec<Option<(f64, f64)>>) {
    let values = crate::parallel(grid.iter().map(|&x| move || f(x)).collect());
    let merit = |v: &Option<(f64, f64)>| v.map_or(f64::NEG_INFINITY, |(_, u)| u);
    let i = (0..grid.len())
        .max_by(|&a, &b| merit(&values[a]).total_cmp(&merit(&values[b])))
        .expect("a grid");
    let mut best = (grid[i], merit(&values[i]));
    let g = |x: f64| merit(&f(x));
    let step = if grid.len() > 1 {
        grid[1] - grid[0]
    } else {
        0.0
    };
    let (lo, hi) = (
        (grid[i] - step).max(bounds.0),
        (grid[i] + step).min(bounds.1),
    );
    let (x, u) = golden_section(&g, lo, hi, TOLERANCE);
    if u > best.1 {
        best = (x, u);
    }
    (best, values)
}

/// Golden-section search for the largest `f` on `[lo, hi]` (one maximum inside), down to a
/// bracket `tol` wide. Returns the better of the last two points (x, f(x)); the first on a tie.
pub fn golden_section(f: &dyn Fn(f64) -> f64, mut lo: f64, mut hi: f64, tol: f64) -> (f64, f64) {
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    let (mut x1, mut x2) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    while hi - lo > tol {
        if f1 >= f2 {
            (hi, x2, f2) = (x2, x1, f1);
            x1 = hi - phi * (hi - lo);
            f1 = f(x1);
        } else {
            (lo, x1, f1) = (x1, x2, f2);
            x2 = lo + phi * (hi - lo);
            f2 = f(x2);
        }
    }
    if f1 >= f2 { (x1, f1) } else { (x2, f2) }
}

/// What the match's search found: the line scales and the best objective.
struct Search {
    /// Common scale of the first step (1 where it did not gain over the start).
    scale: f64,
    /// Each line's factor on its rotor-only first-stage ratio.
    scales: Vec<f64>,
    /// The objective's coarse grid: (s, capacity, usable) for every scale laid out.
    samples: Vec<(f64, f64, f64)>,
    sweeps: usize,
    converged: bool,
}

/// The search of the match: one common scale s on every line's first-stage ratio over a
/// geometric grid on [`SCALE_RANGE`] refined by golden-section search, kept only if it
/// beats `start` (the objective at s = 1); then each line of `tuned` alone over
/// [`LINE_RANGE`] the same way, sweeping the lines until none gains (at most
/// [`LINE_SWEEPS_PER_LINE`] sweeps per tuned line). `objective(scales)` is (capacity,
/// usable capacity) of the train laid out at those scales, None where it cannot be.
fn search(
    lines: usize,
    tuned: &[usize],
    start: f64,
    objective: &(dyn Fn(&[f64]) -> Option<(f64, f64)> + Sync),
) -> Search {
    let bounds = (SCALE_RANGE.0.ln(), SCALE_RANGE.1.ln());
    let mut grid = vec![bounds.0];
    while grid.last().expect("non-empty") + GRID_STEP.ln() <= bounds.1 + 1e-12 {
        grid.push(grid.last().expect("non-empty") + GRID_STEP.ln());
    }
    let common = |ln_s: f64| objective(&vec![ln_s.exp(); lines]);
    let ((ln_s, mut best), values) = maximize(&common, &grid, bounds);
    let samples: Vec<(f64, f64, f64)> = grid
        .iter()
        .zip(&values)
        .filter_map(|(x, v)| v.map(|(c, u)| (x.exp(), c, u)))
        .collect();
    let mut scales = vec![1.0; lines];
    if best > start {
        scales.fill(ln_s.exp());
    } else {
        best = start;
    }
    let scale = scales[0];
    let line_grid: Vec<f64> = (0..LINE_GRID)
        .map(|i| {
            LINE_RANGE.0.ln()
                + (LINE_RANGE.1 / LINE_RANGE.0).ln() * i as f64 / (LINE_GRID - 1) as f64
        })
        .collect();
    // Each sweep finds every tuned line's best move from the same ratios, the lines in
    // parallel; then takes all the gaining moves together if that gains most, else the
    // best one alone.
    let (mut sweeps, mut converged) = (0, false);
    while sweeps < LINE_SWEEPS_PER_LINE * tuned.len() {
        sweeps += 1;
        let base = &scales;
        let moves: Vec<(f64, f64)> = crate::parallel(
            tuned
                .iter()
                .map(|&k| {
                    let line_grid = &line_grid;
                    move || {
                        let line = |ln_f: f64| {
                            let mut s = base.clone();
                            s[k] *= ln_f.exp();
                            objective(&s)
                        };
                        maximize(&line, line_grid, (line_grid[0], line_grid[LINE_GRID - 1])).0
                    }
                })
                .collect(),
        );
        // A line moves only for a gain above the search's resolution.
        let gaining: Vec<usize> = (0..tuned.len())
            .filter(|&i| moves[i].1 > best + TOLERANCE * best.abs())
            .collect();
        let Some(&top) = gaining
            .iter()
            .max_by(|&&a, &&b| moves[a].1.total_cmp(&moves[b].1))
        else {
            converged = true;
            break;
        };
        let mut together = scales.clone();
        for &i in &gaining {
            together[tuned[i]] *= moves[i].0.exp();
        }
        let combined = objective(&together).map_or(f64::NEG_INFINITY, |(_, u)| u);
        if gaining.len() > 1 && combined > moves[top].1 {
            scales = together;
            best = combined;
        } else {
            scales[tuned[top]] *= moves[top].0.exp();
            best = moves[top].1;
        }
    }
    Search {
        scale,
        scales,
        samples,
        sweeps,
        converged,
    }
}

/// Find the first-stage ratios that maximize the laid-out train's usable capacity
/// ([`search`] over every line, each point a train laid out anew). Returns the scaled
/// design and what was found. An error only if the rotor-only match itself cannot be laid
/// out.
pub fn gear_match(model: &Model, d: &Design) -> Result<(Design, GearMatch)> {
    let rotor = Mechanism::from_design(model, d)?;
    let (rotor_match_capacity, rotor_match_usable) = capacities(&rotor);
    let lines = d.outer.len();
    let all: Vec<usize> = (0..lines).collect();
    let found = search(lines, &all, rotor_match_usable, &|s| {
        rescaled_capacity(model, d, s)
    });
    let scales = found.scales;
    let scaled = rescaled_design(d, &scales);
    let mech = Mechanism::from_design(model, &scaled)?;
    let q = &mech.posture;
    let a = train::structure_matrix(&mech.arm, q, &mech.train).expect("analysed train");
    let m_tot = train::total_inertia(&mech.arm, q, &mech.train).expect("analysed train");
    let (capacity, usable) = capacities(&mech);
    let gm = GearMatch {
        scale: found.scale,
        line_scales: scales,
        capacity,
        usable,
        holding: holding(&mech),
        rotor_match_capacity,
        rotor_match_usable,
        structure_matrix: scaled.structure_matrix.clone(),
        train_structure_matrix: design::rows(&a),
        total_inertia: design::rows(&m_tot),
        samples: found.samples,
        sweeps: found.sweeps,
        converged: found.converged,
    };
    Ok((scaled, gm))
}

/// The conventional baseline's own match: the arm and train of the RBR mechanism `rbr`
/// with `removed_line` (1-based) left out, the same motors (each line's torque limit and
/// preload as in `rbr`) run two-way ([`usable_two_way`]), and the first-stage ratios of
/// the n lines that remain chosen by the same [`search`] from the same rotor-only design
/// `d` (not the RBR drive's matched ratios). The removed line is laid out at its rotor-only
/// ratio whatever the scales, so that it neither bounds nor rates the baseline. Returns
/// the laid-out baseline and what was found.
pub fn baseline_match(
    model: &Model,
    d: &Design,
    rbr: &Mechanism,
    removed_line: usize,
) -> Result<(Mechanism, BaselineMatch)> {
    let lines = d.outer.len();
    let laid_out = |scales: &[f64]| -> Result<Mechanism> {
        let mut s = scales.to_vec();
        s[removed_line - 1] = 1.0;
        let mut m = Mechanism::from_design(model, &rescaled_design(d, &s))?;
        m.train = m.train.without_line(removed_line);
        for motor in &mut m.train.motors {
            let own = rbr
                .train
                .motors
                .iter()
                .find(|x| x.line == motor.line)
                .expect("the RBR drive has every line");
            (motor.torque_max, motor.preload) = (own.torque_max, own.preload);
        }
        Ok(m)
    };
    let two_way = |m: &Mechanism| {
        let g = capacity_map(m);
        (g.singular_values().min(), usable_two_way(m, &g))
    };
    let start = two_way(&laid_out(&vec![1.0; lines])?).1;
    let tuned: Vec<usize> = (0..lines).filter(|&k| k + 1 != removed_line).collect();
    let found = search(lines, &tuned, start, &|s| {
        laid_out(s).ok().map(|m| two_way(&m))
    });
    let mech = laid_out(&found.scales)?;
    let (capacity, usable) = two_way(&mech);
    let m = BaselineMatch {
        removed_line,
        line_scales: tuned.iter().map(|&k| found.scales[k]).collect(),
        lines: tuned.iter().map(|&k| k + 1).collect(),
        capacity,
        usable,
        rotor_match_usable: start,
        sweeps: found.sweeps,
        converged: found.converged,
    };
    Ok((mech, m))
}

/// What the conventional baseline's own match found.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct BaselineMatch {
    /// The RBR train's line left out (1-based).
    pub removed_line: usize,
    /// The lines that remain (1-based), in order.
    pub lines: Vec<usize>,
    /// Each remaining line's factor on its rotor-only first-stage ratio.
    pub line_scales: Vec<f64>,
    /// Capacity of the laid-out baseline, rad/s^2 per N m.
    pub capacity: f64,
    /// Its usable capacity with two-way motors ([`usable_two_way`]), rad/s^2.
    pub usable: f64,
    /// The same at the rotor-only ratios, rad/s^2.
    pub rotor_match_usable: f64,
    /// Sweeps over the lines, and whether the last gained nothing.
    pub sweeps: usize,
    pub converged: bool,
}

/// Usable capacity of a conventional drive (n two-way motors, each within +-its limit)
/// for the acceleration map `g` (rad/s^2 per N m): the largest joint acceleration it
/// reaches in every direction from rest at the design posture, gravity held, rad/s^2 —
/// [`usable`] with the motors' box `[-limit, limit]` instead of `[preload, limit]`.
pub fn usable_two_way(mech: &Mechanism, g: &DMatrix<f64>) -> f64 {
    let m_tot =
        train::total_inertia(&mech.arm, &mech.posture, &mech.train).expect("analysed train");
    let centre = gravity_acceleration(mech, &m_tot);
    let mut generators = g.clone();
    for (k, m) in mech.train.motors.iter().enumerate() {
        generators.column_mut(k).scale_mut(m.torque_max);
    }
    inscribed_radius(&generators, &centre)
}

/// The design a model's mechanism is built from: the gear-aware match of `d` when the
/// model asks for it (`[design] gear_match`, default true), otherwise `d` itself.
pub fn matched(model: &Model, d: &Design) -> Result<(Design, Option<GearMatch>)> {
    if model.gear_match {
        let (d, m) = gear_match(model, d)?;
        Ok((d, Some(m)))
    } else {
        Ok((d.clone(), None))
    }
}
