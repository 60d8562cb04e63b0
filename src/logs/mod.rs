//! Run logs, one set per scenario run under `<dir>/<model>/<run>.*`:
//! - `.mcap`: ROS 2 messages in CDR (zstd chunks, summary and index), which the Rerun
//!   viewer and Foxglove decode into 3-D and plots (topics in `logs/README.md`);
//! - `.rrd`: a Rerun recording (with the `rerun` cargo feature, on by default);
//! - `.png`: joint torques, motor torques and mesh forces over time.
//!
//! Time is simulation time from the run's start (s); the MCAP stamps are that time in ns
//! (before 1990, so Rerun puts them on a duration timeline). A run is recorded at every
//! `every`-th controller update. Files are written as `<name>.partial` and renamed when
//! finished, also when the run stopped early (divergence, interruption), so what is left
//! is always complete and readable.

mod book;
pub mod cdr;
pub mod plot;
#[cfg(feature = "rerun")]
mod rrd;

use crate::sim::Sample;
use crate::sim::drive::Flank;
use crate::sim::world;
use crate::train::mechanism::Mechanism;
pub use book::LogBook;
use cdr::Cdr;
use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Where and how often runs are logged.
#[derive(Clone, Debug)]
pub struct LogConfig {
    /// Root directory; runs go to `<dir>/<model>/`.
    pub dir: PathBuf,
    /// Record every this many controller updates (1 = every update, 5 kHz).
    pub every: usize,
}

/// Default decimation: every 10th controller update (500 Hz).
pub const DEFAULT_EVERY: usize = 10;

impl LogConfig {
    /// The directory for a model's runs, created and checked writable: an error names it.
    pub fn model_dir(&self, model: &str) -> std::io::Result<PathBuf> {
        let d = self.dir.join(model);
        std::fs::create_dir_all(&d)?;
        let probe = d.join(".rbr-write-test");
        std::fs::write(&probe, b"")?;
        std::fs::remove_file(&probe)?;
        Ok(d)
    }
}

/// One named time series per channel, for the plot.
#[derive(Default)]
pub struct Series {
    /// Sample times, s.
    pub time: Vec<f64>,
    /// Resultant joint torques `A xi_applied`, N m, per joint.
    pub joint_torque: Vec<Vec<f64>>,
    /// Applied motor torques, N m, per motor.
    pub motor_torque: Vec<Vec<f64>>,
    /// Mesh contact forces, N, per mesh.
    pub mesh_force: Vec<Vec<f64>>,
}

/// Channel ids of the MCAP file.
struct Channels {
    description: u16,
    tf_static: u16,
    tf: u16,
    /// Primary joints: angle, rate, resultant torque.
    joint_states: u16,
    /// Free gears: angle and rate relative to the bearing link, torque from meshes and motor.
    gear_states: u16,
    torque_command: u16,
    motor_command: u16,
    motor_applied: u16,
    /// Every mesh's force (N), deflection (m) and flank (+1, 0, -1).
    mesh_force: u16,
    mesh_deflection: u16,
    mesh_flank: u16,
    verdicts: u16,
}

/// A moving frame of the mechanism, a primary joint or a free gear: the child link's pose
/// in its parent link is `origin * rotation(axis, p[coordinate])`, p the generalized
/// positions (rad).
struct Frame {
    parent: String,
    child: String,
    origin: Isometry3<f64>,
    axis: Unit<Vector3<f64>>,
    coordinate: usize,
}

impl Frame {
    fn pose(&self, p: &nalgebra::DVector<f64>) -> Isometry3<f64> {
        self.origin * UnitQuaternion::from_axis_angle(&self.axis, p[self.coordinate])
    }
}

/// Every moving frame: the primary joints in chain order, then the free gears in train order.
fn moving_frames(mech: &Mechanism) -> Vec<Frame> {
    let links = &mech.arm.links;
    let joints = mech.arm.joints.iter().enumerate().map(|(j, joint)| Frame {
        parent: links[j].name.clone(),
        child: links[j + 1].name.clone(),
        origin: joint.origin.isometry(),
        axis: joint.unit_axis(),
        coordinate: j,
    });
    let gears = mech.train.gears.iter().enumerate().filter_map(|(g, gear)| {
        world::gear_coordinate(mech, g).map(|c| Frame {
            parent: links[gear.bearing].name.clone(),
            child: gear.name.clone(),
            origin: gear.origin.isometry(),
            axis: Vector3::z_axis(),
            coordinate: c,
        })
    });
    joints.chain(gears).collect()
}

/// Names of what is logged, and the moving frames, from the mechanism.
struct Names {
    joints: Vec<String>,
    frames: Vec<Frame>,
    /// `<gear>_joint` of every free gear, in the order of the gear frames.
    gear_joints: Vec<String>,
    /// What acts on the gear of every gear frame about its axis, found once per run.
    gear_loads: Vec<GearLoads>,
}

/// The meshes and motor acting on one gear: `(mesh, gear is its side a)`, and the motor
/// whose rotor it is.
struct GearLoads {
    meshes: Vec<(usize, bool)>,
    motor: Option<usize>,
}

impl GearLoads {
    fn of(mech: &Mechanism, g: usize) -> GearLoads {
        let t = &mech.train;
        GearLoads {
            meshes: t
                .meshes
                .iter()
                .enumerate()
                .filter(|(_, m)| m.a.0 == g || m.b.0 == g)
                .map(|(i, m)| (i, m.a.0 == g))
                .collect(),
            motor: t.motors.iter().position(|m| m.rotor == g),
        }
    }

    /// Torque on the gear about its own axis, N m: from its meshes and, for a rotor, its
    /// motor.
    fn torque(&self, s: &Sample) -> f64 {
        let meshes: f64 = self
            .meshes
            .iter()
            .map(|&(i, a)| {
                if a {
                    s.meshes[i].torque_a
                } else {
                    s.meshes[i].torque_b
                }
            })
            .sum();
        meshes + self.motor.map_or(0.0, |k| s.motor_applied[k])
    }
}

/// The logs of one run being written.
pub struct RunLog {
    base: PathBuf,
    mech: Mechanism,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: Channels,
    names: Names,
    sequence: u32,
    every: usize,
    updates: usize,
    series: Series,
    /// Whether the robot description and static transforms are written (at the first
    /// sample, so a forked run's file starts where its data does).
    started: bool,
    #[cfg(feature = "rerun")]
    rrd: rrd::Recording,
}

/// Where a run's files were written.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Written {
    /// The MCAP file.
    pub mcap: PathBuf,
    /// The Rerun recording, if built with the `rerun` feature.
    pub rrd: Option<PathBuf>,
    /// The plot.
    pub png: PathBuf,
    /// Samples recorded.
    pub samples: usize,
    /// Bytes of the MCAP file.
    pub mcap_bytes: u64,
}

fn partial(p: &Path) -> PathBuf {
    let mut s = p.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

fn io_err<E: std::fmt::Display>(what: &Path) -> impl FnOnce(E) -> std::io::Error + '_ {
    move |e| std::io::Error::other(format!("{}: {e}", what.display()))
}

impl RunLog {
    /// Start the logs of run `run` of a mechanism in `dir` (`<dir>/<run>.*`), writing the
    /// robot description and the static transforms at t = 0.
    pub fn create(
        dir: &Path,
        run: &str,
        mech: &Mechanism,
        every: usize,
    ) -> std::io::Result<RunLog> {
        let base = dir.join(run);
        let path = base.with_extension("mcap");
        let file = File::create(partial(&path)).map_err(io_err(&path))?;
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .profile("ros2")
            .library(format!("rbr {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(io_err(&path))?;
        let metadata = BTreeMap::from([
            ("model".to_string(), mech.name.clone()),
            ("structure".to_string(), mech.structure.clone()),
            ("run".to_string(), run.to_string()),
            (
                "rbr_version".to_string(),
                env!("CARGO_PKG_VERSION").to_string(),
            ),
            (
                "time".to_string(),
                "simulation time from the run's start; header stamps and log times in ns"
                    .to_string(),
            ),
        ]);
        w.write_metadata(&mcap::records::Metadata {
            name: "rbr".into(),
            metadata,
        })
        .map_err(io_err(&path))?;
        let mut add = |schema: &str,
                       text: String,
                       topic: &str,
                       meta: &[(&str, String)]|
         -> std::io::Result<u16> {
            let s = w
                .add_schema(schema, "ros2msg", text.as_bytes())
                .map_err(io_err(&path))?;
            let meta: BTreeMap<String, String> = meta
                .iter()
                .map(|(k, v)| (k.to_string(), v.clone()))
                .collect();
            w.add_channel(s, topic, "cdr", &meta).map_err(io_err(&path))
        };
        let js = "sensor_msgs/msg/JointState";
        let fa = "std_msgs/msg/Float64MultiArray";
        let names = |v: &mut dyn Iterator<Item = &str>| v.collect::<Vec<_>>().join(",");
        let t = &mech.train;
        let motor_names = names(&mut t.motors.iter().map(|m| m.name.as_str()));
        let joint_names = names(&mut mech.arm.joints.iter().map(|j| j.name.as_str()));
        let array = |unit: &str, names: &str| {
            vec![("unit", unit.to_string()), ("names", names.to_string())]
        };
        let description = add(
            "std_msgs/msg/String",
            cdr::string_schema(),
            "/robot_description",
            &[],
        )?;
        let tf_static = add(
            "tf2_msgs/msg/TFMessage",
            cdr::tf_message_schema(),
            "/tf_static",
            &[],
        )?;
        let tf = add(
            "tf2_msgs/msg/TFMessage",
            cdr::tf_message_schema(),
            "/tf",
            &[],
        )?;
        let joint_states = add(js, cdr::joint_state_schema(), "/joint_states", &[])?;
        let gear_states = add(js, cdr::joint_state_schema(), "/gear_states", &[])?;
        let torque_command = add(
            fa,
            cdr::float64_multi_array_schema(),
            "/joints/torque_command_Nm",
            &array("N m", &joint_names),
        )?;
        let motor_command = add(
            fa,
            cdr::float64_multi_array_schema(),
            "/motors/command_Nm",
            &array("N m", &motor_names),
        )?;
        let motor_applied = add(
            fa,
            cdr::float64_multi_array_schema(),
            "/motors/applied_Nm",
            &array("N m", &motor_names),
        )?;
        // The meshes in train order, each named with its line in the channel metadata.
        let mesh_names = names(&mut t.meshes.iter().map(|m| m.name.as_str()));
        let mesh_lines = t
            .meshes
            .iter()
            .map(|m| m.line.to_string())
            .collect::<Vec<_>>()
            .join(",");
        let mut mesh_channel = |quantity: &str, unit: &str| {
            let mut meta = array(unit, &mesh_names);
            meta.push(("lines", mesh_lines.clone()));
            add(
                fa,
                cdr::float64_multi_array_schema(),
                &format!("/meshes/{quantity}"),
                &meta,
            )
        };
        let mesh_force = mesh_channel("force_N", "N")?;
        let mesh_deflection = mesh_channel("deflection_m", "m")?;
        let mesh_flank = mesh_channel("flank", "+1 positive, 0 in the backlash band, -1 negative")?;
        let verdicts = add(
            "std_msgs/msg/String",
            cdr::string_schema(),
            "/verdicts",
            &[],
        )?;
        let channels = Channels {
            description,
            tf_static,
            tf,
            joint_states,
            gear_states,
            torque_command,
            motor_command,
            motor_applied,
            mesh_force,
            mesh_deflection,
            mesh_flank,
            verdicts,
        };
        let frames = moving_frames(mech);
        let names = Names {
            joints: mech.arm.joints.iter().map(|j| j.name.clone()).collect(),
            gear_joints: frames[mech.arm.dof()..]
                .iter()
                .map(|f| format!("{}_joint", f.child))
                .collect(),
            gear_loads: (0..t.gears.len())
                .filter(|&g| world::gear_coordinate(mech, g).is_some())
                .map(|g| GearLoads::of(mech, g))
                .collect(),
            frames,
        };
        let log = RunLog {
            #[cfg(feature = "rerun")]
            rrd: rrd::Recording::create(
                &base.with_extension("rrd"),
                run,
                mech,
                moving_frames(mech).iter().map(|f| f.child.as_str()),
            )?,
            base,
            mech: mech.clone(),
            mcap: w,
            channels,
            sequence: 0,
            every: every.max(1),
            updates: 0,
            started: false,
            series: Series {
                joint_torque: vec![Vec::new(); mech.arm.dof()],
                motor_torque: vec![Vec::new(); t.motors.len()],
                mesh_force: vec![Vec::new(); t.meshes.len()],
                ..Series::default()
            },
            names,
        };
        Ok(log)
    }

    /// The robot description and the fixed gears' transforms, at time t.
    fn start(&mut self, t: f64) -> std::io::Result<()> {
        self.started = true;
        let mech = &self.mech;
        let urdf = mech.to_urdf();
        let links = &mech.arm.links;
        let fixed: Vec<(&str, &str, Isometry3<f64>)> = mech
            .train
            .gears
            .iter()
            .filter(|g| g.fixed)
            .map(|g| {
                (
                    links[g.bearing].name.as_str(),
                    g.name.as_str(),
                    g.origin.isometry(),
                )
            })
            .collect();
        let tf_static = tf_message(t, &fixed);
        let (d, s) = (self.channels.description, self.channels.tf_static);
        self.write(d, t, Cdr::new().string(&urdf).finish())?;
        self.write(s, t, tf_static)
    }

    fn write(&mut self, channel: u16, t: f64, data: Vec<u8>) -> std::io::Result<()> {
        let ns = (t * 1e9).round() as u64;
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        let path = self.base.with_extension("mcap");
        self.mcap
            .write_to_known_channel(&header, &data)
            .map_err(io_err(&path))
    }

    /// Record a controller update (every `every`-th one is written).
    pub fn record(&mut self, s: &Sample) -> std::io::Result<()> {
        self.updates += 1;
        if (self.updates - 1) % self.every != 0 {
            return Ok(());
        }
        let t = s.time;
        let mech = &self.mech;
        let n = mech.arm.dof();
        let p = s.positions;
        let v = s.velocities;
        let frames = &self.names.frames;
        let poses: Vec<Isometry3<f64>> = frames.iter().map(|f| f.pose(p)).collect();
        let tf: Vec<(&str, &str, Isometry3<f64>)> = frames
            .iter()
            .zip(&poses)
            .map(|(f, x)| (f.parent.as_str(), f.child.as_str(), *x))
            .collect();
        let gear_frames = &frames[n..];
        let gear_pos: Vec<f64> = gear_frames.iter().map(|f| p[f.coordinate]).collect();
        let gear_vel: Vec<f64> = gear_frames.iter().map(|f| v[f.coordinate]).collect();
        let gear_torque: Vec<f64> = self.names.gear_loads.iter().map(|l| l.torque(s)).collect();
        let joint_state = |names: &[String], pos: &[f64], vel: &[f64], eff: &[f64]| {
            Cdr::new()
                .header(t, "")
                .strings(names)
                .f64s(pos)
                .f64s(vel)
                .f64s(eff)
                .finish()
        };
        let array = |label: &str, data: &[f64]| Cdr::new().multi_array(label, data).finish();
        let q: Vec<f64> = p.rows(0, n).iter().copied().collect();
        let qd: Vec<f64> = v.rows(0, n).iter().copied().collect();
        let tau: Vec<f64> = s.joint_torque.iter().copied().collect();
        let tau_cmd: Vec<f64> = s.joint_torque_command.iter().copied().collect();
        let xi_cmd: Vec<f64> = s.motor_command.iter().copied().collect();
        let delta: Vec<f64> = s.meshes.iter().map(|m| m.delta).collect();
        let force: Vec<f64> = s.meshes.iter().map(|m| m.force).collect();
        let flank: Vec<f64> = s.meshes.iter().map(|m| flank_value(m.flank)).collect();
        let c = &self.channels;
        let mut msgs = vec![
            (c.tf, tf_message(t, &tf)),
            (
                c.joint_states,
                joint_state(&self.names.joints, &q, &qd, &tau),
            ),
            (
                c.gear_states,
                joint_state(&self.names.gear_joints, &gear_pos, &gear_vel, &gear_torque),
            ),
            (
                c.torque_command,
                array("joint torque command, N m", &tau_cmd),
            ),
            (c.motor_command, array("motor torque command, N m", &xi_cmd)),
            (
                c.motor_applied,
                array("motor torque applied, N m", s.motor_applied),
            ),
        ];
        msgs.push((c.mesh_force, array("mesh force, N", &force)));
        msgs.push((c.mesh_deflection, array("mesh deflection, m", &delta)));
        msgs.push((c.mesh_flank, array("mesh flank, +1/0/-1", &flank)));
        if !self.started {
            self.start(t)?;
        }
        for (ch, data) in msgs {
            self.write(ch, t, data)?;
        }
        #[cfg(feature = "rerun")]
        self.rrd.record(s, &poses, &tau, &force, &flank);
        let sr = &mut self.series;
        sr.time.push(t);
        for (j, x) in tau.iter().enumerate() {
            sr.joint_torque[j].push(*x);
        }
        for (k, x) in s.motor_applied.iter().enumerate() {
            sr.motor_torque[k].push(*x);
        }
        for (i, x) in force.iter().enumerate() {
            sr.mesh_force[i].push(*x);
        }
        Ok(())
    }

    /// Finish the run's files: the verdicts (JSON in the MCAP, `verdicts_text` in the
    /// recording) at the last time, the MCAP summary, the plot titled `title`; then rename
    /// the files into place.
    pub fn finish(
        mut self,
        verdicts_json: &str,
        verdicts_text: &str,
        title: &str,
    ) -> std::io::Result<Written> {
        let t_end = self.series.time.last().copied().unwrap_or(0.0);
        if !self.started {
            self.start(t_end)?;
        }
        let ch = self.channels.verdicts;
        self.write(ch, t_end, Cdr::new().string(verdicts_json).finish())?;
        let mcap_path = self.base.with_extension("mcap");
        self.mcap.finish().map_err(io_err(&mcap_path))?;
        drop(self.mcap);
        std::fs::rename(partial(&mcap_path), &mcap_path)?;
        // The image encoder goes by the extension: the partial plot ends in .png too.
        let png = self.base.with_extension("png");
        let png_partial = self.base.with_extension("partial.png");
        plot::draw(&png_partial, title, &self.series, &self.mech).map_err(io_err(&png))?;
        std::fs::rename(&png_partial, &png)?;
        #[cfg(feature = "rerun")]
        let rrd = Some(self.rrd.finish(verdicts_text)?);
        #[cfg(not(feature = "rerun"))]
        let rrd = {
            let _ = verdicts_text;
            None
        };
        Ok(Written {
            mcap_bytes: std::fs::metadata(&mcap_path)?.len(),
            mcap: mcap_path,
            rrd,
            png,
            samples: self.series.time.len(),
        })
    }
}

/// Contact flank as a number: +1 positive, 0 none, -1 negative.
pub fn flank_value(f: Flank) -> f64 {
    match f {
        Flank::Positive => 1.0,
        Flank::None => 0.0,
        Flank::Negative => -1.0,
    }
}

/// A tf2_msgs/TFMessage of (parent, child, pose of child in parent) at time t.
fn tf_message(t: f64, frames: &[(&str, &str, Isometry3<f64>)]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.u32(frames.len() as u32);
    for (parent, child, x) in frames {
        let (tr, r) = (x.translation.vector, x.rotation);
        c.header(t, parent)
            .string(child)
            .f64(tr.x)
            .f64(tr.y)
            .f64(tr.z)
            .f64(r.i)
            .f64(r.j)
            .f64(r.k)
            .f64(r.w);
    }
    c.finish()
}
