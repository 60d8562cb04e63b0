//! Human-readable reports of each stage's artifact.

use crate::design::structures::{Admissibility, StructurePattern};
use crate::design::{Criterion, Design};
use std::fmt::Write;

/// A matrix as aligned rows, each indented.
pub fn matrix(rows: &[Vec<f64>], indent: &str, fmt: impl Fn(f64) -> String) -> String {
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| r.iter().map(|&v| fmt(v)).collect())
        .collect();
    let width = cells.iter().flatten().map(String::len).max().unwrap_or(0);
    cells
        .iter()
        .map(|r| {
            let line: Vec<String> = r.iter().map(|c| format!("{c:>width$}")).collect();
            format!("{indent}[ {} ]\n", line.join("  "))
        })
        .collect()
}

fn fixed(digits: usize) -> impl Fn(f64) -> String {
    move |v| format!("{:.*}", digits, if v == 0.0 { 0.0 } else { v })
}

fn sci(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.4e}")
    }
}

fn sign_char(s: i8) -> &'static str {
    if s > 0 { "+" } else { "-" }
}

fn signs_row(s: &[i8]) -> String {
    s.iter().map(|&x| format!("{:>5}", sign_char(x))).collect()
}

/// Letter of the i-th row of a sign table: (a), (b), …
fn case(i: usize) -> String {
    format!("({})", (b'a' + (i % 26) as u8) as char)
}

/// The pattern list of `rbr structures`.
pub fn structures(list: &[(StructurePattern, Option<Admissibility>)]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:>4} {:>5}  {:<16} pattern (rows, # = non-zero)",
        "label", "nnz", "free", "motor joints"
    );
    for (p, a) in list {
        let joints: Vec<String> = p.motor_joints().iter().map(|j| j.to_string()).collect();
        let free = a.map_or("-".to_string(), |a| a.free_parameters.to_string());
        let _ = writeln!(
            s,
            "{:<12} {:>4} {:>5}  {:<16} {}",
            p.label,
            p.nnz(),
            free,
            joints.join(" "),
            p.rows_text()
        );
    }
    let _ = writeln!(s, "{} pattern(s)", list.len());
    s
}

/// The full design report.
pub fn design(d: &Design) -> String {
    let mut s = String::new();
    let n = d.pattern.len();
    let k = n + 1;
    let _ = writeln!(
        s,
        "rbr design: {}  ({}-dof, {} unidirectional motors)",
        d.model, n, k
    );
    let _ = writeln!(s);
    let _ = writeln!(s, "Primary inertia M_p at the design posture (kg m^2):");
    s += &matrix(&d.m_p, "  ", sci);
    let _ = writeln!(
        s,
        "Input-link inertias w (kg m^2): {}",
        d.input_inertia
            .iter()
            .map(|v| sci(*v))
            .collect::<Vec<_>>()
            .join("  ")
    );
    let _ = writeln!(
        s,
        "Motor directions (sign of each motor's torque on its input link): {}",
        d.direction
            .iter()
            .map(|&x| sign_char(x))
            .collect::<Vec<_>>()
            .join(" ")
    );
    let _ = writeln!(s);
    let joints: Vec<String> = d.motor_joints.iter().map(|j| j.to_string()).collect();
    let _ = writeln!(
        s,
        "1. Structure {}: motors on the axes of joints {}",
        d.label,
        joints.join(", ")
    );
    for (label, why) in &d.passed_over {
        let _ = writeln!(s, "   (passed over {label}: {why})");
    }
    let pattern: Vec<Vec<f64>> = d
        .pattern
        .iter()
        .map(|r| r.iter().map(|&b| f64::from(b)).collect())
        .collect();
    s += &matrix(&pattern, "   ", |v| {
        if v == 1.0 { "#".into() } else { "0".into() }
    });
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "2. Inner signs (Table 5): combinations that let M_p's zero elements cancel"
    );
    match &d.inner_signs {
        Some(t) => {
            let _ = writeln!(
                s,
                "       {}",
                t.elements
                    .iter()
                    .map(|e| format!("{e:>5}"))
                    .collect::<String>()
            );
            for (i, c) in t.cancelling.iter().enumerate() {
                let tag = if t.matching.contains(c) {
                    "  matches the signs of M_p"
                } else {
                    ""
                };
                let chosen = if *c == d.chosen_inner_signs {
                    ", chosen"
                } else {
                    ""
                };
                let _ = writeln!(s, "   {:<4}{}{tag}{chosen}", case(i), signs_row(c));
            }
        }
        None => {
            let _ = writeln!(
                s,
                "   (too many inner elements to list; chosen signs: {})",
                signs_row(&d.chosen_inner_signs)
            );
        }
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "3. Outer signs (Table 6): signs of a_kk by the row rule (every joint gets partial torques of both signs)"
    );
    let names: String = (1..=k)
        .map(|i| format!("{:>5}", format!("a{i}{i}")))
        .collect();
    let _ = writeln!(s, "       {names}");
    let chosen: Vec<i8> = d.outer.iter().map(|v| v.signum() as i8).collect();
    for (i, c) in d.outer_signs.row_rule.iter().enumerate() {
        let exact = if d.outer_signs.exact.contains(c) {
            "  exact rule holds"
        } else {
            "  exact rule fails"
        };
        let tag = if *c == chosen { ", chosen" } else { "" };
        let _ = writeln!(s, "   {:<4}{}{exact}{tag}", case(i), signs_row(c));
    }
    let _ = writeln!(
        s,
        "   exact rule: the null vector of A has exactly the motor directions' signs"
    );
    let _ = writeln!(s);
    let _ = writeln!(s, "4-5. Gear ratios from the inertia match M_p = A W A^T");
    for f in &d.free {
        let how = match d.criterion {
            Criterion::Given => "given",
            Criterion::LogCentre => {
                "log-centre criterion: geometric centre of its range, or one decade inside a one-sided range"
            }
        };
        let _ = writeln!(
            s,
            "   free parameter {} = w{} A({},{})^2 / (w{} A({},{})^2) = {:.6}  ({how})",
            f.symbol(),
            f.line,
            f.joint,
            f.line,
            f.reference_line,
            f.joint,
            f.reference_line,
            f.share_ratio
        );
        let lo = f.range.0.map_or("0".to_string(), |v| format!("{v:.6}"));
        let hi = f.range.1.map_or("inf".to_string(), |v| format!("{v:.6}"));
        let _ = writeln!(
            s,
            "     feasible range {lo} < {} < {hi}  (others held)",
            f.symbol()
        );
        let _ = writeln!(s, "     below: {}", f.lower_limit);
        let _ = writeln!(s, "     above: {}", f.upper_limit);
    }
    let _ = writeln!(s, "   inner matrix A_i:");
    s += &matrix(&d.inner, "     ", fixed(4));
    let _ = writeln!(
        s,
        "   outer matrix A_o = diag({})",
        d.outer
            .iter()
            .map(|v| format!("{v:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        s,
        "   structure matrix A = A_i A_o (N m on joint j per N m of motor k):"
    );
    s += &matrix(&d.structure_matrix, "     ", fixed(4));
    let _ = writeln!(
        s,
        "   residual max|A W A^T - M_p| / max M_p(i,i) = {:.1e}",
        d.residual
    );
    let _ = writeln!(s);
    let nv: Vec<String> = d.null_vector.iter().map(|v| format!("{v:.4}")).collect();
    let _ = writeln!(
        s,
        "Backlash-free: {} - null vector of A ({}) {} the motor directions' signs; row rule {}",
        if d.backlash_free { "yes" } else { "NO" },
        nv.join(", "),
        if d.backlash_free {
            "has"
        } else {
            "does not have"
        },
        if d.row_rule_holds { "holds" } else { "fails" }
    );
    let _ = writeln!(s);
    let acc = &d.acceleration;
    let _ = writeln!(
        s,
        "Acceleration at the design posture (input-link inertias only):"
    );
    let _ = writeln!(s, "   M_tot = M_p + A W A^T (kg m^2):");
    s += &matrix(&acc.m_tot, "     ", sci);
    let _ = writeln!(s, "   G = M_tot^-1 A (rad/s^2 per N m of motor torque):");
    s += &matrix(&acc.g, "     ", fixed(2));
    let _ = writeln!(
        s,
        "   acceleration capacity sigma_min(G) = {:.2} rad/s^2 per N m",
        acc.capacity
    );
    let _ = writeln!(
        s,
        "   inertia-match identity G W G^T = M_p^-1 / 4: max relative deviation {:.1e}",
        acc.identity_residual
    );
    s
}

/// The primary arm as read: chain, merged bodies, repairs, warnings, and the relation of
/// every pair of consecutive joint axes (angle, common-normal distance).
pub fn primary_arm(model: &crate::model::Model) -> String {
    let Some((arm, q)) = &model.arm else {
        return String::new();
    };
    let mut s = String::from("Primary arm:\n");
    if let Some(r) = &model.reading {
        let _ = writeln!(
            s,
            "  chain from link `{}` to link `{}`: {} joints ({})",
            r.base,
            r.tip,
            arm.dof(),
            arm.joints
                .iter()
                .map(|j| format!("`{}`", j.name))
                .collect::<Vec<_>>()
                .join(", ")
        );
        for m in &r.merged {
            let _ = writeln!(s, "  {m}");
        }
        for m in &r.repaired {
            let _ = writeln!(s, "  inertia repaired: {m}");
        }
        for w in &r.warnings {
            let _ = writeln!(s, "  warning: {w}");
        }
    }
    let tol = &model.axis_tolerances;
    let _ = writeln!(
        s,
        "  consecutive axes (tolerances {:.1e} rad, {:.1e} m):",
        tol.angle, tol.distance
    );
    for pair in crate::arm::axis_pairs(arm, q, tol) {
        let _ = writeln!(s, "    {}", pair.describe(arm));
    }
    s
}

/// How a match's sweeps over the lines ended.
fn search_end(converged: bool) -> &'static str {
    if converged {
        "until no line gained"
    } else {
        "stopped at the most allowed, still gaining"
    }
}

/// A match's factors on the rotor-only ratios, to 4 decimals.
fn factors(xs: &[f64]) -> String {
    xs.iter()
        .map(|x| format!("{x:.4}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The gear-aware match: the chosen scale of the first-stage ratios, the capacities and
/// how the motors hold the arm.
pub fn gear_match(gm: &crate::train::matching::GearMatch) -> String {
    let mut s = format!(
        "Gear-aware inertia match: every first-stage ratio x{:.4}, then each line's alone \
         ({} sweeps, {}): x[{}] on the rotor-only ratios: capacity of the laid-out \
         train {:.1} rad/s^2 per N m, usable {} (every motor between its preload \
         and its limit, gravity held; holding the arm at rest takes at most {:.2} of a \
         limit); the paper's rotor-only match: {:.1} rad/s^2 per N m, usable {}\n",
        gm.scale,
        gm.sweeps,
        search_end(gm.converged),
        factors(&gm.line_scales),
        gm.capacity,
        crate::train::matching::usable_text(gm.usable),
        gm.holding.fraction,
        gm.rotor_match_capacity,
        crate::train::matching::usable_text(gm.rotor_match_usable)
    );
    s += "  scale  capacity (rad/s^2 per N m)  usable (rad/s^2)\n";
    for (x, c, u) in &gm.samples {
        s += &format!(
            "  {x:6.3}  {c:8.1}  {}\n",
            crate::train::matching::usable_text(*u)
        );
    }
    s
}

/// The conventional baseline: the line it leaves out and where its ratios come from.
pub fn baseline(b: &crate::sim::Baseline) -> String {
    baseline_line(b.removed_line, b.matched.as_ref(), &b.ratios)
}

/// [`baseline`] from the line left out, the baseline's own match (if any) and where its
/// ratios come from.
fn baseline_line(
    removed_line: usize,
    matched: Option<&crate::train::matching::BaselineMatch>,
    ratios: &str,
) -> String {
    use crate::train::matching::usable_text;
    let head =
        format!("Conventional baseline: line {removed_line} left out, a two-way motor per joint");
    match matched {
        Some(m) => format!(
            "{head}; its own inertia match ({} sweeps, {}): x[{}] on lines {} of the \
             rotor-only ratios: capacity {:.1} rad/s^2 per N m, usable {} (every motor within \
             +-its limit, gravity held; at the rotor-only ratios {})\n",
            m.sweeps,
            search_end(m.converged),
            factors(&m.line_scales),
            m.lines
                .iter()
                .map(|l| l.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            m.capacity,
            usable_text(m.usable),
            usable_text(m.rotor_match_usable),
        ),
        None => format!("{head}, at {ratios}\n"),
    }
}

/// The gear-train part of the summary: gears, meshes, the graph-derived structure matrix
/// against the design, and the secondary links' inertia.
pub fn gear_train(
    m: &crate::train::mechanism::Mechanism,
    checks: &crate::train::TrainChecks,
) -> String {
    use crate::train::GearRole;
    let mut s = String::new();
    let t = &m.train;
    let q: Vec<String> = m.posture.iter().map(|v| format!("{v:.4}")).collect();
    let _ = writeln!(
        s,
        "Gear train of {} (structure {}) at the design posture q = ({}) rad",
        m.name,
        m.structure,
        q.join(", ")
    );
    let _ = writeln!(
        s,
        "{} gear bodies, {} meshes, {} motors\n",
        t.gears.len(),
        t.meshes.len(),
        t.motors.len()
    );
    for motor in &t.motors {
        let _ = writeln!(
            s,
            "Line {}: motor on link `{}`, direction {}, torque limit {:.3} N m, preload {:.3} N m",
            motor.line,
            m.arm.links[motor.stator].name,
            if motor.direction > 0 { "+" } else { "-" },
            motor.torque_max,
            motor.preload
        );
        let _ = writeln!(
            s,
            "  {:<22} {:<9} {:<10} {:<28} {:>9}",
            "gear", "role", "bearing", "teeth x module (mm)", "mass (kg)"
        );
        for g in t.gears.iter().filter(|g| g.line == motor.line) {
            let role = match g.role {
                GearRole::Rotor => "rotor",
                GearRole::Compound => "compound",
                GearRole::Idler => "idler",
                GearRole::Transfer => "transfer",
            };
            let wheels: Vec<String> = g
                .wheels
                .iter()
                .map(|w| format!("{}x{}", w.teeth, w.module * 1e3))
                .collect();
            let bearing = format!(
                "{}{}",
                m.arm.links[g.bearing].name,
                if g.fixed { " (fixed)" } else { "" }
            );
            let _ = writeln!(
                s,
                "  {:<22} {:<9} {:<10} {:<28} {:>9.4}",
                g.name,
                role,
                bearing,
                wheels.join(" + "),
                g.mass
            );
        }
        let _ = writeln!(
            s,
            "  meshes (ratio = rate of the driven gear over the driving one, relative to the carrier):"
        );
        for mesh in t.meshes.iter().filter(|x| x.line == motor.line) {
            let _ = writeln!(
                s,
                "    {:<40} carrier {:<10} ratio {:>9.5}  backlash {:>5.1} um  stiffness {:.3e} N/m",
                mesh.name,
                m.arm.links[mesh.carrier].name,
                mesh.ratio,
                mesh.backlash * 1e6,
                mesh.stiffness
            );
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(
        s,
        "Structure matrix of the gear train (from the graph: fundamental circuits and coaxial conditions):"
    );
    s += &matrix(&crate::design::rows(&checks.graph_a), "  ", fixed(4));
    let _ = writeln!(
        s,
        "  largest relative deviation from the designed A: {:.3}% (tooth-ratio tolerance {:.2}% per stage)",
        checks.deviation * 100.0,
        checks.tolerance * 100.0
    );
    let _ = writeln!(
        s,
        "  largest difference from the product of the realized tooth ratios: {:.1e}",
        checks.graph_vs_teeth
    );
    let _ = writeln!(
        s,
        "\nJoint-space inertia of the secondary links (rotors, gears), kg m^2:"
    );
    s += &matrix(&crate::design::rows(&checks.secondary), "  ", sci);
    let _ = writeln!(s, "M_p + secondary, kg m^2:");
    s += &matrix(&crate::design::rows(&checks.total), "  ", sci);
    s
}

/// A verdict's state as the table shows it.
fn state(x: &crate::verify::Verdict) -> &'static str {
    match x.state {
        crate::verify::State::Holds => "holds",
        crate::verify::State::Fails => "FAILS",
        crate::verify::State::NotApplicable => "n/a",
    }
}

/// The conditions every run shares and how the reversal trajectory was chosen: set for the
/// runs (derived from the mechanism), not findings.
fn conditions(v: &crate::verify::Verification) -> String {
    let mut s = String::from(
        "Conditions (derived from the mechanism for the runs, not findings):
",
    );
    s += &format!(
        "  controller bandwidth {:.2} Hz ({}); PD, 5 kHz updates; gravity on
",
        v.bandwidth,
        if v.bandwidth < crate::sim::Conditions::default().bandwidth * (1.0 - 1e-9) {
            format!(
                "lowest geometric mesh mode / {:.0}",
                crate::sim::Conditions::default().mode_margin
            )
        } else {
            "the most asked for".to_string()
        }
    );
    s += &format!(
        "  mesh modes: lowest {:.1} Hz ({} x the bandwidth), stiffest {:.0} Hz, at the geometric mesh stiffness
",
        v.modes.lowest,
        significant(v.modes.lowest / v.bandwidth, 3),
        v.modes.stiffest,
    );
    let t = &v.time_step;
    s += &format!(
        "  time step {:.3e} s, set by {}: the least of controller period / {:.0} ({:.3e} s), lowest mesh period / {:.0} ({:.3e} s){}, dividing the controller period; meshes {}
  backlash {:.1}-{:.1} um on every mesh
",
        v.dt,
        t.binding(),
        t.control_period / t.control,
        t.control,
        1.0 / (v.modes.lowest * t.lowest_mode),
        t.lowest_mode,
        t.stiffest_mode.map_or(String::new(), |c| format!(
            ", stiffest mesh period / {:.0} ({c:.3e} s)",
            1.0 / (v.modes.stiffest * c)
        )),
        match v.mesh_scheme {
            crate::sim::MeshScheme::Explicit => "explicit",
            crate::sim::MeshScheme::Implicit(_) => "linearly implicit",
        },
        v.backlash.0 * 1e6,
        v.backlash.1 * 1e6
    );
    if let Some(d) = &v.step_damping {
        let pct = |x: f64| format!("{:.3} %", 100.0 * x);
        s += &format!(
            "  step damping: lowest mesh mode {:.1} Hz damped {} physically, {} numerically; at the resolution limit 1/(20 dt) = {:.0} Hz {} numerically; {} mesh modes below it, {}; impacts: restitution {:.3}-{:.3}, theta - beta {:.2e}-{:.2e} (lasting contacts {:.2e}-{:.2e})
",
            d.lowest_mode_hz,
            pct(d.lowest_mode_physical),
            pct(d.lowest_mode_numerical),
            d.resolved_limit_hz,
            pct(d.resolved_limit_numerical),
            d.resolved_modes,
            match (d.resolved_physical_min, d.resolved_worst_fraction) {
                (Some(p), Some(f)) => format!(
                    "least physical damping {}, numerical at most {:.3} of physical",
                    pct(p),
                    f
                ),
                _ => "none to compare".to_string(),
            },
            d.restitution.0,
            d.restitution.1,
            d.impact_weights.0,
            d.impact_weights.1,
            d.lasting_weights.0,
            d.lasting_weights.1,
        );
    }
    if let Some(r) = &v.reversal {
        let list = |x: &[f64], digits: usize| {
            x.iter()
                .map(|a| format!("{a:.digits$}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        s += &format!(
            "  reversal: amplitudes [{}] rad at [{}] Hz for {:.3} s; largest motor command {:.2} of its limit (rigid model; chosen at {:.2})
",
            list(&r.trajectory.amplitude, 4),
            list(&r.trajectory.frequency, 2),
            r.duration,
            r.preview.peak_command,
            crate::verify::REVERSAL_TORQUE
        );
        s += &format!(
            "  gravity torque at the posture [{}] N m; joint torque reversals on the rigid model {:?} (at least {} each wanted)
",
            list(&r.gravity_torque, 3),
            r.preview.torque_reversals,
            crate::verify::REVERSALS_REQUIRED
        );
        if let Some(why) = &r.shortfall {
            s += &format!(
                "  the motors cannot reverse every joint's torque: {why}
"
            );
        }
    }
    if let Some(pt) = &v.preload_threshold {
        s += &format!(
            "  preload needed: reversal stays backlash-free down to {} of the designed preload{} (found in {} runs, {:.1} s wall; to a factor {:.3}, from 1/1024 of the verified preload up){}
",
            crate::verify::preload_fraction(pt.holds_at),
            pt.fails_at.map_or(" and without any".to_string(), |f| format!(
                ", not at {}",
                crate::verify::preload_fraction(f)
            )),
            pt.runs.len(),
            pt.wall_s,
            crate::verify::PRELOAD_RESOLUTION,
            if pt.monotone {
                ""
            } else {
                "; not monotone: a run with more preload did not hold (see preload_threshold.runs)"
            }
        );
    }
    if let Some(st) = &v.structure {
        let h = &st.hold;
        s += &format!(
            "  structure probes: joints held by springs at the lowest mesh mode, dampers alpha M_ii on every coordinate, alpha {:.1} /s (the held drive's slowest decay {:.1} /s); holding torque averaged from {:.3} s after the ramp, over 4 lowest-mode periods
",
            h.alpha,
            h.decay,
            h.settling
        );
    }
    if !v.plant.is_ideal() {
        let p = &v.plant;
        s += &format!(
            "  plant (--plant realistic; the controller keeps its model): mesh loss {:.1} % per mesh, bearing friction coefficient {} at {} x the smallest pitch radius{}, {}-count joint and {}-count motor encoders, {} controller period(s) of latency, plant {:+.0} % heavier than the model\n",
            p.mesh_loss * 100.0,
            p.bearing_friction,
            crate::sim::plant::BORE_RATIO,
            if p.bearing_viscous {
                ", grease drag"
            } else {
                ""
            },
            p.joint_counts,
            p.motor_counts,
            p.latency,
            p.inertia_error * 100.0
        );
    }
    if v.faults.any() {
        s += &format!(
            "  INJECTED FAULT (plant changed, controller not told): {}
",
            faults(&v.faults)
        );
    }
    s
}

/// Each run's steps, simulated and wall time, and how fast it ran against real time.
fn runs(v: &crate::verify::Verification) -> String {
    let mut list: Vec<(String, &crate::sim::RunTiming)> = Vec::new();
    if let Some(t) = &v.tracking {
        list.push(("reversal".into(), &t.reversal.timing));
        if let Some(c) = &t.conventional {
            list.push(("conventional".into(), &c.timing));
        }
        if let Some(c) = &t.conventional_without_backlash {
            list.push(("conv. no backlash".into(), &c.timing));
        }
        for (k, f) in t.failures.iter().flatten().enumerate() {
            list.push((format!("failure-motor{}", k + 1), &f.timing));
        }
    }
    if let Some(l) = &v.lost_motion {
        list.push(("lost-motion-servo".into(), &l.servo_rbr.timing));
        list.push(("l.-m.-servo-conv.".into(), &l.servo_conventional.timing));
    }
    for (family, timing) in [
        ("accel", v.accel.as_ref().map(|a| &a.timing)),
        ("structure", v.structure.as_ref().map(|s| &s.timing)),
    ] {
        for (k, t) in timing.into_iter().flatten().enumerate() {
            list.push((format!("{family}-motor{}", k + 1), t));
        }
    }
    if list.is_empty() {
        return String::new();
    }
    let mut s = String::from("\nRuns (dt, steps, simulated, wall, simulated / wall):\n");
    for (name, t) in list {
        s += &format!(
            "  {name:<18} {:.3e} s  {:>9} steps  {:.3} s  {:.2} s wall  {:.3}x real time\n",
            t.dt_s,
            t.steps,
            t.simulated_s,
            t.wall_s,
            t.simulated_s / t.wall_s.max(f64::MIN_POSITIVE)
        );
    }
    s
}

/// The injected faults in the words of `--inject`.
pub fn faults(f: &crate::sim::Faults) -> String {
    let mut parts = Vec::new();
    if let Some(line) = f.reversed_line {
        parts.push(format!("the motor of line {line} pushes the other way"));
    }
    if f.no_preload {
        parts.push("no preload (null-space multiplier held at 0)".to_string());
    }
    if f.backlash_scale != 1.0 {
        parts.push(format!("every backlash x{}", f.backlash_scale));
    }
    if f.preload_scale != 1.0 {
        parts.push(format!("every motor's preload x{}", f.preload_scale));
    }
    parts.join("; ")
}

/// The verdict table of a verification, then each verdict's detail.
pub fn verification(v: &crate::verify::Verification) -> String {
    let mut s = format!("{} ({}): simulated in rapier3d-f64\n\n", v.model, v.label);
    s += &conditions(v);
    s += "\n";
    let width = v
        .verdicts
        .iter()
        .map(|x| x.name.len())
        .max()
        .unwrap_or(0)
        .max(7);
    s += &format!(
        "{:<width$}  {:<6}  {:>18}  {:>18}  {}\n",
        "verdict", "", "figure", "bound", "gate"
    );
    let other_condition = |x: &crate::verify::Verdict| x.fails() && x.within_bound;
    for x in &v.verdicts {
        s += &format!(
            "{:<width$}  {:<6}  {:>18}  {:>18}  {}\n",
            x.name,
            format!("{}{}", state(x), if other_condition(x) { "*" } else { "" }),
            quantity(x.figure, &x.unit),
            quantity(x.bound, &x.unit),
            gate(x)
        );
    }
    if v.verdicts.iter().any(other_condition) {
        s += "* the figure is within its bound; the verdict fails on another of its conditions (a run stopped, a mesh never loaded: its detail says which)\n";
    }
    s += "\n";
    for x in &v.verdicts {
        s += &format!("- {} [{}, {}]: {}\n", x.name, x.id, gate(x), x.detail);
        if !x.reason.is_empty() {
            s += &format!("  not applicable: {}\n", x.reason);
        }
    }
    if let Some(e) = &v.explanation {
        s += &explanation(e);
    }
    if let Some(l) = &v.lost_motion {
        s += &lost_motion(l);
    }
    s += &runs(v);
    if let Some(gm) = &v.gear_match {
        // The headline only: the scan is in `rbr design -o`'s summary.txt.
        s += "\n";
        s += gear_match(gm).lines().next().unwrap_or_default();
        s += "\n";
    }
    if let Some(t) = &v.tracking
        && let Some(ratios) = &t.baseline_ratios
    {
        s += &baseline_line(t.removed_line, v.baseline_match.as_ref(), ratios);
    }
    let count = |st| v.verdicts.iter().filter(|x| x.state == st).count();
    let reported_failing = v
        .verdicts
        .iter()
        .filter(|x| x.fails() && !x.required)
        .count();
    s += &format!(
        "\n{} of {} verdicts hold, {} fail{}, {} not applicable ({:.1} s wall)\n",
        count(crate::verify::State::Holds),
        v.verdicts.len(),
        count(crate::verify::State::Fails),
        if reported_failing > 0 {
            format!(" ({reported_failing} of them reported only, not gating)")
        } else {
            String::new()
        },
        count(crate::verify::State::NotApplicable),
        v.wall_time
    );
    s
}

/// The lost-motion table: per joint, both drives, locked and servo.
pub fn lost_motion(l: &crate::verify::LostMotion) -> String {
    let mut s = format!(
        "\nLost motion at the design posture: torque on one joint at a time, 0 -> +T -> 0 -> -T -> 0, T the torque both drives add at rest within their motors' limits (the smaller of the two); locked: every rotor locked, {} static levels per quarter, the drive carrying the test torque alone; servo: the controller holding the posture against gravity, {:.3} s per quarter; conventional: line {} removed\n",
        l.levels_per_quarter, l.servo_quarter_s, l.removed_line
    );
    s += &format!(
        "  {:<16} {:>10}  {:<13} {:<7} {:>10} {:>12} {:>12} {:>12} {:>16}\n",
        "joint",
        "T (N m)",
        "drive",
        "test",
        "backlash",
        "lost motion",
        "K near 0",
        "K near T",
        "preload capacity"
    );
    s += &format!(
        "  {:<16} {:>10}  {:<13} {:<7} {:>10} {:>12} {:>12} {:>12} {:>16}\n",
        "", "", "", "", "(arcmin)", "(arcmin)", "(N m/arcmin)", "(N m/arcmin)", "(N m)"
    );
    for j in &l.joints {
        let rows = [
            ("RBR", "locked", Some(&j.rbr.locked)),
            ("RBR", "servo", j.rbr.servo.as_ref()),
            ("conventional", "locked", Some(&j.conventional.locked)),
            ("conventional", "servo", j.conventional.servo.as_ref()),
        ];
        for (i, (drive, test, f)) in rows.iter().enumerate() {
            let (name, torque) = if i == 0 {
                (j.joint.clone(), format!("{:.4}", j.torque))
            } else {
                (String::new(), String::new())
            };
            let cells = match f {
                Some(f) => format!(
                    "{:>10} {:>12} {:>12} {:>12} {:>16}",
                    compact(f.backlash_arcmin),
                    compact(f.lost_motion_arcmin),
                    compact(f.stiffness_zero),
                    compact(f.stiffness_rated),
                    f.preload_capacity.map_or(String::new(), compact)
                ),
                None => format!(
                    "  (not read: the servo run {})",
                    if drive == &"RBR" {
                        &l.servo_rbr
                    } else {
                        &l.servo_conventional
                    }
                    .stopped
                    .as_ref()
                    .map_or("lost the posture".to_string(), |_| "stopped".to_string())
                ),
            };
            s += &format!("  {name:<16} {torque:>10}  {drive:<13} {test:<7} {cells}\n");
        }
    }
    for (drive, r) in [
        ("RBR", &l.servo_rbr),
        ("conventional", &l.servo_conventional),
    ] {
        s += &format!(
            "  servo run, {drive}: {} saturated updates, peak command {:.2} of a limit, largest joint error {:.3e} rad{}{}\n",
            r.saturated,
            r.peak_torque_fraction,
            r.max_error,
            if r.stopped.is_none() && !crate::verify::servo_held(r) {
                format!(
                    "; lost the posture (more than {:.2} rad off): its curves are not read",
                    crate::verify::LOST_POSTURE
                )
            } else {
                String::new()
            },
            r.stopped
                .as_ref()
                .map_or(String::new(), |w| format!("; stopped: {w}"))
        );
    }
    s += &format!(
        "  T, the smaller of the two drives' rated torques (N m): {}\n",
        l.joints
            .iter()
            .map(|j| format!(
                "{} {} (RBR {}, conventional {})",
                j.joint,
                compact(j.torque),
                compact(j.rbr_rated),
                compact(j.conventional_rated)
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
    if let Some(p) = &l.plot {
        s += &format!("  datasheet plot: {}\n", p.display());
    }
    s
}

/// The ablations of `--explain`: each change's largest error against the verified RBR
/// drive's and the conventional drive's without backlash.
fn explanation(e: &crate::verify::Explanation) -> String {
    let mut s = format!(
        "\nWhy the RBR drive tracks as it does (--explain, {:.1} s wall): largest error {:.3e} rad, the conventional drive without backlash {:.3e} rad{}\n",
        e.wall_s,
        e.rbr_error,
        e.without_backlash_error,
        if e.rbr_error > e.without_backlash_error {
            format!(
                ": the gap to explain, {:.3e} rad",
                e.rbr_error - e.without_backlash_error
            )
        } else {
            ": no extra cost to explain".to_string()
        }
    );
    for a in e.ablations.iter().chain([&e.rigid_without_backlash]) {
        s += &format!(
            "  {}: {:.3e} rad{} (dt {:.3e} s, lowest mesh mode {:.1} Hz; {} saturated updates, peak command {:.2} of a limit{})\n",
            a.change,
            a.run.max_error,
            a.gap_closed.map_or(String::new(), |g| format!(
                ", closes {:.0} % of the gap",
                100.0 * g
            )),
            a.dt,
            a.lowest_mode_hz,
            a.run.saturated,
            a.run.peak_torque_fraction,
            a.run
                .stopped
                .as_ref()
                .map_or(String::new(), |w| format!("; stopped: {w}"))
        );
    }
    if let Some(r) = e.rigid_cost {
        s += &format!(
            "  with rigid meshes the RBR drive tracks at {r:.2} x the conventional drive without backlash\n"
        );
    }
    s
}

/// Whether a verdict gates the exit status (`required`) or is shown only (`reported`), as
/// the model's `[verify]` policy says.
fn gate(x: &crate::verify::Verdict) -> &'static str {
    if x.required { "required" } else { "reported" }
}

/// A verdict's figure or bound in its unit, to sensible precision: ratios to 3 significant
/// digits (`6.56 ×`), relative deviations in percent to 2 (`0.44 %`), counts as integers.
fn quantity(x: f64, unit: &str) -> String {
    match unit {
        "%" => format!("{} %", significant(100.0 * x, 2)),
        "events" | "meshes" => {
            let n = x.round() as i64;
            let one = if unit == "meshes" { "mesh" } else { "event" };
            format!("{n} {}", if n == 1 { one } else { unit })
        }
        "of limit" => format!("{x:.2} of limit"),
        _ => format!("{} {unit}", compact(x)),
    }
}

/// Three significant digits, in exponent form below 0.001.
fn compact(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-3 {
        format!("{x:.2e}")
    } else {
        significant(x, 3)
    }
}

/// x to n significant digits (no exponent for the magnitudes verdicts have).
fn significant(x: f64, n: i32) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let decimals = (n - 1 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.decimals$}")
}

/// What one run's log says: the run, its conditions and the verdicts drawn from it.
pub fn run_verdicts(v: &crate::verify::Verification, run: &str) -> String {
    let mut s = format!(
        "{} ({}), run `{run}`\n\nconditions: dt {:.3e} s, controller bandwidth {:.1} Hz, lowest mesh mode {:.1} Hz, backlash {:.1}-{:.1} um on every mesh, gravity on\n\n",
        v.model,
        v.label,
        v.dt,
        v.bandwidth,
        v.modes.lowest,
        v.backlash.0 * 1e6,
        v.backlash.1 * 1e6
    );
    if v.faults.any() {
        s += &format!(
            "INJECTED FAULT (plant changed, controller not told): {}\n\n",
            faults(&v.faults)
        );
    }
    if !v.plant.is_ideal() {
        s += "plant: realistic (friction, encoders, latency, inertia mismatch; see docs/physics.md)\n\n";
    }
    let own: Vec<_> = v.verdicts.iter().filter(|x| x.concerns(run)).collect();
    if own.is_empty() {
        s += "no verdict is drawn from this run alone\n";
    }
    for x in own {
        s += &format!(
            "{} {}: {} (bound {})\n  {}\n",
            state(x),
            x.name,
            quantity(x.figure, &x.unit),
            quantity(x.bound, &x.unit),
            x.detail
        );
        if !x.reason.is_empty() {
            s += &format!("  not applicable: {}\n", x.reason);
        }
    }
    s
}

/// The run logs written: per run its files, samples and size.
pub fn logs(written: &[(String, crate::logs::Written)]) -> String {
    let mut s = String::from(
        "Run logs (replay with `rerun FILE.mcap` or `rerun FILE.rrd`; plots in the .png):\n",
    );
    for (name, w) in written {
        let rrd = w
            .rrd
            .as_ref()
            .map_or(String::new(), |p| format!(", {}", p.display()));
        s += &format!(
            "  {name:<18} {}{rrd}, {} ({} samples, MCAP {} bytes)\n",
            w.mcap.display(),
            w.png.display(),
            w.samples,
            w.mcap_bytes
        );
    }
    s
}
