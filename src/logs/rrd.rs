//! The Rerun recording of a run (`rerun` feature). Entities:
//! - `mechanism/<link>/<link>/...`: every primary link, nested as in the URDF, with its
//!   transform over time and a rod from its joint to the next one;
//!   `.../<gear>` every gear on its bearing link, its wheels as cylinders (pitch radius,
//!   face width), green while all its meshes are in contact, red when one is in backlash;
//! - `plots/joint_torque/<joint>` (N m), `plots/motor_torque/<motor>` (applied, N m) with
//!   `<motor>_preload` and `<motor>_limit` (constant, in the motor's direction),
//!   `plots/motor_command/<motor>` (N m), `plots/mesh_force/line<k>/<mesh>` (N) with
//!   `line<k>/zero`, `plots/mesh_flank/<mesh>` (+1, 0, -1): scalars over time;
//! - `verdicts`: the run's verdicts and conditions as a text document.
//!
//! Timeline `sim_time`: simulation time (s) from the run's start. The scalar series are
//! sent as columns when the recording closes (also after a run that stopped early). The
//! recording carries its blueprint, active on opening: the 3-D mechanism beside the
//! verdicts, joint torques beside motor torques with their preload and limit, and one plot
//! of mesh forces per transmission line with the zero line.

use crate::sim::Sample;
use crate::train::mechanism::Mechanism;
use nalgebra::Isometry3;
use rerun::{RecordingStream, RecordingStreamBuilder};
use std::path::{Path, PathBuf};

/// A recording being written.
pub struct Recording {
    rec: RecordingStream,
    path: PathBuf,
    /// Entity path of every link (base first) and of every gear.
    link_paths: Vec<String>,
    gear_paths: Vec<String>,
    /// Entity path of every moving frame, in the order of the poses `record` receives.
    moving_paths: Vec<String>,
    /// Per gear: whether it was last drawn in contact.
    gear_in_contact: Vec<Option<bool>>,
    /// Per gear: indices of its meshes.
    gear_meshes: Vec<Vec<usize>>,
    /// Sample times (s) and every scalar series (entity path, values), sent as columns
    /// when the recording closes.
    times: Vec<f64>,
    series: Vec<(String, Vec<f64>)>,
    /// Constant series (entity path, value) drawn over the recorded times.
    constants: Vec<(String, f64)>,
    mech: Mechanism,
}

fn err(path: &Path) -> impl FnOnce(rerun::RecordingStreamError) -> std::io::Error + '_ {
    move |e| std::io::Error::other(format!("{}: {e}", path.display()))
}

impl Recording {
    /// Start a recording saved to `path` (written as `<path>.partial` until finished); the
    /// poses `record` receives are those of the links or gears `moving` names, in order.
    pub fn create<'a>(
        path: &Path,
        run: &str,
        mech: &Mechanism,
        moving: impl Iterator<Item = &'a str>,
    ) -> std::io::Result<Recording> {
        let partial = super::partial(path);
        let lines: std::collections::BTreeSet<usize> =
            mech.train.meshes.iter().map(|m| m.line).collect();
        let rec = RecordingStreamBuilder::new("rbr")
            .recording_name(format!("{}/{run}", mech.name))
            .save(&partial)
            .map_err(|e| std::io::Error::other(format!("{}: {e}", path.display())))?;
        send_blueprint(&rec, mech, &lines)
            .map_err(|e| std::io::Error::other(format!("{}: {e}", path.display())))?;
        let links = &mech.arm.links;
        let mut link_paths = vec![format!("mechanism/{}", links[0].name)];
        for l in &links[1..] {
            let p = format!("{}/{}", link_paths.last().expect("base"), l.name);
            link_paths.push(p);
        }
        let t = &mech.train;
        let gear_paths: Vec<String> = t
            .gears
            .iter()
            .map(|g| format!("{}/{}", link_paths[g.bearing], g.name))
            .collect();
        let mut frame_paths = std::collections::HashMap::new();
        for (l, p) in links.iter().zip(&link_paths) {
            frame_paths.insert(l.name.clone(), p.clone());
        }
        for (g, p) in t.gears.iter().zip(&gear_paths) {
            frame_paths.insert(g.name.clone(), p.clone());
        }
        let moving_paths = moving.map(|c| frame_paths[c].clone()).collect();
        let gear_meshes = (0..t.gears.len())
            .map(|g| {
                t.meshes
                    .iter()
                    .enumerate()
                    .filter(|(_, m)| m.a.0 == g || m.b.0 == g)
                    .map(|(i, _)| i)
                    .collect()
            })
            .collect();
        let mut series = Vec::new();
        for j in &mech.arm.joints {
            series.push((format!("plots/joint_torque/{}", j.name), Vec::new()));
        }
        for m in &t.motors {
            series.push((format!("plots/motor_command/{}", m.name), Vec::new()));
            series.push((format!("plots/motor_torque/{}", m.name), Vec::new()));
        }
        for m in &t.meshes {
            series.push((
                format!("plots/mesh_force/line{}/{}", m.line, m.name),
                Vec::new(),
            ));
            series.push((format!("plots/mesh_flank/{}", m.name), Vec::new()));
        }
        // Constant lines: each motor's preload and limit in its direction, zero force.
        let mut constants: Vec<(String, f64)> = Vec::new();
        for m in &t.motors {
            let d = f64::from(m.direction);
            constants.push((
                format!("plots/motor_torque/{}_preload", m.name),
                d * m.preload,
            ));
            constants.push((
                format!("plots/motor_torque/{}_limit", m.name),
                d * m.torque_max,
            ));
        }
        for line in &lines {
            constants.push((format!("plots/mesh_force/line{line}/zero"), 0.0));
        }
        let r = Recording {
            times: Vec::new(),
            series,
            constants,
            rec,
            path: path.to_path_buf(),
            link_paths,
            gear_paths,
            moving_paths,
            gear_in_contact: vec![None; t.gears.len()],
            gear_meshes,
            mech: mech.clone(),
        };
        r.static_geometry()?;
        Ok(r)
    }

    /// Rods along the links, fixed gears' placement, coordinate convention.
    fn static_geometry(&self) -> std::io::Result<()> {
        let rec = &self.rec;
        let e = err(&self.path);
        rec.log_static("mechanism", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(e)?;
        let arm = &self.mech.arm;
        for (i, p) in self.link_paths.iter().enumerate() {
            if let Some(j) = arm.joints.get(i) {
                let to = j.origin.xyz;
                rec.log_static(
                    format!("{p}/rod"),
                    &rerun::LineStrips3D::new([[[0.0f32; 3], to.map(|x| x as f32)]])
                        .with_colors([rerun::Color::from_rgb(190, 190, 200)])
                        .with_radii([0.004f32]),
                )
                .map_err(err(&self.path))?;
            }
        }
        for (g, gear) in self.mech.train.gears.iter().enumerate() {
            if gear.fixed {
                rec.log_static(
                    self.gear_paths[g].as_str(),
                    &transform(&gear.origin.isometry()),
                )
                .map_err(err(&self.path))?;
            }
        }
        Ok(())
    }

    /// Log one recorded instant: the moving frames' poses, joint torques (N m),
    /// mesh forces (N) and flanks.
    pub fn record(
        &mut self,
        s: &Sample,
        poses: &[Isometry3<f64>],
        joint_torque: &[f64],
        mesh_force: &[f64],
        mesh_flank: &[f64],
    ) {
        // A recording that fails to log (e.g. a full disk) loses samples; the MCAP file,
        // written first, reports such errors.
        let rec = &self.rec;
        rec.set_duration_secs("sim_time", s.time);
        for (path, x) in self.moving_paths.iter().zip(poses) {
            let _ = rec.log(path.as_str(), &transform(x));
        }
        let mech = &self.mech;
        for (g, gear) in mech.train.gears.iter().enumerate() {
            let contact = self.gear_meshes[g].iter().all(|&i| mesh_flank[i] != 0.0);
            if self.gear_in_contact[g] != Some(contact) {
                self.gear_in_contact[g] = Some(contact);
                let colour = if contact {
                    rerun::Color::from_rgb(40, 170, 60)
                } else {
                    rerun::Color::from_rgb(220, 40, 40)
                };
                let wheels = &gear.wheels;
                let _ = rec.log(
                    format!("{}/wheels", self.gear_paths[g]),
                    &rerun::Cylinders3D::from_lengths_and_radii(
                        wheels.iter().map(|w| (w.module * 6.0) as f32),
                        wheels.iter().map(|w| w.pitch_radius() as f32),
                    )
                    .with_centers(wheels.iter().map(|w| [0.0, 0.0, w.axial_offset as f32]))
                    .with_colors(wheels.iter().map(|_| colour)),
                );
            }
        }
        // In the order the series were created.
        let values = joint_torque
            .iter()
            .copied()
            .chain(
                (0..mech.train.motors.len()).flat_map(|k| [s.motor_command[k], s.motor_applied[k]]),
            )
            .chain((0..mech.train.meshes.len()).flat_map(|i| [mesh_force[i], mesh_flank[i]]));
        for ((_, series), x) in self.series.iter_mut().zip(values) {
            series.push(x);
        }
        self.times.push(s.time);
    }

    /// Log the verdicts (text), flush, and move the file into place.
    pub fn finish(self, verdicts: &str) -> std::io::Result<PathBuf> {
        let constant: Vec<(String, Vec<f64>)> = self
            .constants
            .iter()
            .map(|(p, v)| (p.clone(), vec![*v; self.times.len()]))
            .collect();
        for (path, values) in self.series.iter().chain(&constant) {
            let time = rerun::TimeColumn::new_duration_secs("sim_time", self.times.iter().copied());
            let columns = rerun::Scalars::new(values.iter().copied())
                .columns_of_unit_batches()
                .map_err(|e| std::io::Error::other(format!("{}: {e}", self.path.display())))?;
            self.rec
                .send_columns(path.as_str(), [time], columns)
                .map_err(err(&self.path))?;
        }
        let e = err(&self.path);
        self.rec
            .log_static(
                "verdicts",
                &rerun::TextDocument::new(verdicts).with_media_type(rerun::MediaType::plain_text()),
            )
            .map_err(e)?;
        self.rec
            .flush_blocking()
            .map_err(|e| std::io::Error::other(format!("{}: {e}", self.path.display())))?;
        drop(self.rec);
        std::fs::rename(super::partial(&self.path), &self.path)?;
        Ok(self.path)
    }
}

/// Send the recording's blueprint, active on opening: [`blueprint`], its 3-D view's eye
/// placed by [`eye`]. The Rust blueprint API has no setter for a 3-D view's eye, so the
/// blueprint's messages are captured, the view's `EyeControls3D` property is logged into the
/// same blueprint store, and all are sent with the activation command last.
fn send_blueprint(
    rec: &RecordingStream,
    mech: &Mechanism,
    lines: &std::collections::BTreeSet<usize>,
) -> Result<(), String> {
    use rerun::blueprint::{BlueprintActivation, ContainerLike, Spatial3DView};
    use rerun::external::re_log_types::{LogMsg, StoreKind};
    use rerun::external::re_sdk_types::blueprint::archetypes::EyeControls3D;
    let view = ContainerLike::from(Spatial3DView::new("mechanism").with_origin("mechanism"));
    let ContainerLike::View(v) = &view else {
        unreachable!("a 3-D view")
    };
    let view_path = v.blueprint_path();
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let (capture, storage) = RecordingStreamBuilder::new("rbr")
        .memory()
        .map_err(|x| e(&x))?;
    blueprint(view, lines)
        .send(&capture, BlueprintActivation::default())
        .map_err(|x| e(&x))?;
    capture.flush_blocking().map_err(|x| e(&x))?;
    let mut messages = Vec::new();
    let mut activation = None;
    for msg in storage.take() {
        match msg {
            LogMsg::BlueprintActivationCommand(c) => activation = Some(c),
            m if m.store_id().kind() == StoreKind::Blueprint => messages.push(m),
            _ => {}
        }
    }
    let activation = activation.expect("a blueprint ends with its activation");
    let (position, target) = eye(mech);
    let (props, props_storage) =
        RecordingStreamBuilder::new(activation.blueprint_id.application_id().clone())
            .recording_id(activation.blueprint_id.recording_id().clone())
            .blueprint()
            .memory()
            .map_err(|x| e(&x))?;
    props.set_time_sequence("blueprint", 0);
    props
        .log(
            format!("{view_path}/EyeControls3D"),
            &EyeControls3D::new()
                .with_position(position)
                .with_look_target(target)
                .with_eye_up([0.0f32, 0.0, 1.0]),
        )
        .map_err(|x| e(&x))?;
    props.flush_blocking().map_err(|x| e(&x))?;
    messages.extend(
        props_storage
            .take()
            .into_iter()
            .filter(|m| matches!(m, LogMsg::ArrowMsg(..))),
    );
    rec.send_blueprint(messages, activation);
    Ok(())
}

/// Where the 3-D view looks from and at, m: the centre of the mechanism's bounding box at
/// the design posture (links and gears, wheels included), from 2.5 of its radius away,
/// in front, to the side and above.
fn eye(mech: &Mechanism) -> ([f32; 3], [f32; 3]) {
    let posed = mech.arm.pose(&mech.posture);
    let mut points: Vec<(nalgebra::Vector3<f64>, f64)> = posed
        .link_poses
        .iter()
        .map(|x| (x.translation.vector, 0.0))
        .collect();
    for g in &mech.train.gears {
        let x = posed.link_poses[g.bearing] * g.origin.isometry();
        let r = g
            .wheels
            .iter()
            .map(|w| w.pitch_radius())
            .fold(0.0, f64::max);
        points.push((x.translation.vector, r));
    }
    let lo = points
        .iter()
        .fold(nalgebra::Vector3::repeat(f64::INFINITY), |a, (p, r)| {
            a.inf(&p.add_scalar(-r))
        });
    let hi = points
        .iter()
        .fold(nalgebra::Vector3::repeat(f64::NEG_INFINITY), |a, (p, r)| {
            a.sup(&p.add_scalar(*r))
        });
    let centre = (lo + hi) / 2.0;
    let radius = ((hi - lo).norm() / 2.0).max(0.05);
    let from = centre + nalgebra::Vector3::new(1.0, -1.3, 0.8).normalize() * (2.5 * radius);
    let f = |v: nalgebra::Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
    (f(from), f(centre))
}

/// The layout a user sees on opening the recording: what the run claims — joint torques
/// reverse, motor torques and mesh forces do not. `mechanism` is the 3-D view.
fn blueprint(
    mechanism: rerun::blueprint::ContainerLike,
    lines: &std::collections::BTreeSet<usize>,
) -> rerun::blueprint::Blueprint {
    use rerun::blueprint::{
        Blueprint, BlueprintPanel, ContainerLike, Grid, Horizontal, SelectionPanel,
        TextDocumentView, TimePanel, TimeSeriesView, Vertical,
    };
    use rerun::external::re_sdk_types::blueprint::components::PanelState;
    let meshes: Vec<ContainerLike> = lines
        .iter()
        .map(|k| {
            TimeSeriesView::new(format!("line {k}: mesh forces (N), zero line"))
                .with_origin(format!("plots/mesh_force/line{k}"))
                .into()
        })
        .collect();
    Blueprint::new(
        Vertical::new([
            Horizontal::new([
                mechanism,
                Vertical::new([
                    TimeSeriesView::new("joint torques (N m)")
                        .with_origin("plots/joint_torque")
                        .into(),
                    TimeSeriesView::new("motor torques (N m), preload and limit")
                        .with_origin("plots/motor_torque")
                        .into(),
                ])
                .into(),
                TextDocumentView::new("verdicts and conditions of this run")
                    .with_origin("verdicts")
                    .into(),
            ])
            .with_column_shares([1.0, 1.4, 0.8])
            .into(),
            Grid::new(meshes).into(),
        ])
        .with_row_shares([3.0, 2.0]),
    )
    .with_auto_layout(false)
    .with_auto_views(false)
    // The views get the window: the blueprint tree, the selection and the streams stay
    // one click away (collapsed panels; the time bar stays).
    .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
    .with_time_panel(TimePanel::new().with_state(PanelState::Collapsed))
}

fn transform(x: &Isometry3<f64>) -> rerun::Transform3D {
    let t = x.translation.vector;
    let q = x.rotation;
    rerun::Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
    )
}
