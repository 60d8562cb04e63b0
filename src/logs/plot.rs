//! The picture of a run: joint torques, motor torques and mesh forces against time, one
//! panel each, as a PNG.

use super::Series;
use crate::train::mechanism::Mechanism;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is bundled, so registering it cannot fail.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// A line colour per series index.
fn colour(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

/// Draw the three panels into `path` (PNG, 1400 x 1200 px).
pub fn draw(path: &Path, title: &str, s: &Series, mech: &Mechanism) -> Result<(), String> {
    register_font();
    let root = BitMapBackend::new(path, (1400, 1200)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 26))
        .map_err(|e| e.to_string())?;
    let panels = root.split_evenly((3, 1));
    let t_end = s.time.last().copied().unwrap_or(0.0).max(1e-9);
    let t0 = s.time.first().copied().unwrap_or(0.0).min(t_end - 1e-9);
    let joint_names: Vec<String> = mech.arm.joints.iter().map(|j| j.name.clone()).collect();
    let motor_names: Vec<String> = mech.train.motors.iter().map(|m| m.name.clone()).collect();
    let mesh_names: Vec<String> = mech.train.meshes.iter().map(|m| m.name.clone()).collect();
    let specs: [(&str, &[Vec<f64>], &[String], bool); 3] = [
        (
            "resultant joint torque A xi (N m)",
            &s.joint_torque,
            &joint_names,
            true,
        ),
        (
            "applied motor torque (N m)",
            &s.motor_torque,
            &motor_names,
            true,
        ),
        (
            "mesh contact force (N; sign = flank, 0 = in backlash)",
            &s.mesh_force,
            &mesh_names,
            mesh_names.len() <= 8,
        ),
    ];
    for (area, (label, data, names, legend)) in panels.iter().zip(specs) {
        let (lo, hi) = data
            .iter()
            .flatten()
            .fold((0.0f64, 0.0f64), |(lo, hi), &x| (lo.min(x), hi.max(x)));
        let pad = 0.05 * (hi - lo).max(1e-9);
        let mut chart = ChartBuilder::on(area)
            .caption(label, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t_end, (lo - pad)..(hi + pad))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("simulation time (s)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
        for (i, ys) in data.iter().enumerate() {
            let c = colour(i);
            let series = chart
                .draw_series(LineSeries::new(
                    s.time.iter().copied().zip(ys.iter().copied()),
                    c.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?;
            if legend {
                series
                    .label(names[i].clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
            }
        }
        if legend {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .draw()
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// One curve of a hysteresis panel: its label, colour index and points (joint deflection
/// in arcmin, torque in N m).
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// Colour index ([`colour`]).
    pub colour: usize,
    /// (deflection arcmin, torque N m) in cycle order.
    pub points: Vec<(f64, f64)>,
}

/// Draw hysteresis curves like a reducer's datasheet into `path` (PNG): panels (title,
/// curves) row by row, `cols` to a row, torque against the joint's deflection.
pub fn hysteresis(
    path: &Path,
    title: &str,
    panels: &[(String, Vec<Curve>)],
    cols: usize,
) -> Result<(), String> {
    register_font();
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let root =
        BitMapBackend::new(path, (560 * cols as u32, 460 * rows as u32 + 50)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 24))
        .map_err(|e| e.to_string())?;
    for (area, (name, curves)) in root.split_evenly((rows, cols)).iter().zip(panels) {
        let all = curves.iter().flat_map(|c| c.points.iter().copied());
        let (x_lo, x_hi, y_lo, y_hi) = all
            .fold((0.0f64, 0.0f64, 0.0f64, 0.0f64), |(a, b, c, d), (x, y)| {
                (a.min(x), b.max(x), c.min(y), d.max(y))
            });
        let (xp, yp) = (
            0.05 * (x_hi - x_lo).max(1e-9),
            0.05 * (y_hi - y_lo).max(1e-9),
        );
        let mut chart = ChartBuilder::on(area)
            .caption(name, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d((x_lo - xp)..(x_hi + xp), (y_lo - yp)..(y_hi + yp))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("joint deflection (arcmin)")
            .y_desc("torque (N m)")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
        for c in curves {
            let colour = colour(c.colour);
            let style = colour.stroke_width(2);
            chart
                .draw_series(LineSeries::new(c.points.iter().copied(), style))
                .map_err(|e| e.to_string())?
                .label(c.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}
