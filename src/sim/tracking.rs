//! Tracking runs: the mechanism in rapier under the controller, forks and motor failures,
//! per-mesh contact statistics, and the divergence and Ctrl-C stops.

use super::controller::{Command, Controller};
use super::{Allocation, MeshStepper, Prepared, Sinusoid};
use crate::sim::drive::{Flank, MeshLoad, MotorElement};
use crate::sim::drive_train::DriveTrain;
use crate::sim::world::{self, World};
use crate::train::mechanism::Mechanism;
use nalgebra::DVector;
use serde::Serialize;

/// One recorded instant of a run (passed to an observer at every controller update).
pub struct Sample<'a> {
    /// Simulated time, s.
    pub time: f64,
    /// Generalized positions: joints, then free gears relative to their bearing links, rad.
    pub positions: &'a DVector<f64>,
    /// Generalized velocities, rad/s.
    pub velocities: &'a DVector<f64>,
    /// Desired joint angles, rad.
    pub desired: &'a DVector<f64>,
    /// Commanded joint torques, N m.
    pub joint_torque_command: &'a DVector<f64>,
    /// Resultant joint torques of the applied motor torques, `A xi_applied`, N m.
    pub joint_torque: &'a DVector<f64>,
    /// Motor torque commands, N m.
    pub motor_command: &'a DVector<f64>,
    /// Motor torques applied, N m.
    pub motor_applied: &'a [f64],
    /// Every mesh's state.
    pub meshes: &'a [MeshLoad],
}

/// How long a run took, simulated and on the wall.
#[derive(Clone, Debug, Default, PartialEq, Serialize, schemars::JsonSchema)]
pub struct RunTiming {
    /// Time step, s.
    pub dt_s: f64,
    /// Steps taken.
    pub steps: usize,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Wall time, s.
    pub wall_s: f64,
}

impl RunTiming {
    /// This run followed by `later`: steps and times added.
    pub fn then(&self, later: &RunTiming) -> RunTiming {
        RunTiming {
            dt_s: self.dt_s,
            steps: self.steps + later.steps,
            simulated_s: self.simulated_s + later.simulated_s,
            wall_s: self.wall_s + later.wall_s,
        }
    }
}

/// What a run measured.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct RunStats {
    /// Simulated time covered, s.
    pub duration: f64,
    /// Sign reversals of each joint's resultant torque `A xi_applied`.
    pub torque_reversals: Vec<usize>,
    /// Per mesh: contact losses (loaded flank to none).
    pub contact_losses: Vec<usize>,
    /// Per mesh: force reversals (one flank to the other).
    pub force_reversals: Vec<usize>,
    /// Per mesh: smallest contact force magnitude while loaded, N (infinite if never loaded).
    pub min_force: Vec<f64>,
    /// Largest tracking error, rad.
    pub max_error: f64,
    /// When it occurred, s from the run's start.
    pub max_error_time: f64,
    /// RMS tracking error over joints and controller updates, rad.
    pub rms_error: f64,
    /// Controller updates with a motor command beyond its limit.
    pub saturated: usize,
    /// Largest motor command relative to its limit.
    pub peak_torque_fraction: f64,
    /// Why the run stopped before its end, if it did (its statistics then cover the run
    /// up to the stop).
    pub stopped: Option<String>,
    /// Time step, steps, simulated and wall time.
    pub timing: RunTiming,
}

impl RunStats {
    /// Contact losses plus force reversals over every mesh: the events that open a
    /// mesh's backlash.
    pub fn backlash_events(&self) -> usize {
        self.contact_losses.iter().sum::<usize>() + self.force_reversals.iter().sum::<usize>()
    }

    /// The statistics of this run followed by `later` (its continuation, counted from
    /// where this one stopped): counts added, extremes taken, RMS weighted by duration.
    pub fn then(&self, later: &RunStats) -> RunStats {
        let add = |a: &[usize], b: &[usize]| a.iter().zip(b).map(|(x, y)| x + y).collect();
        let total = self.duration + later.duration;
        RunStats {
            duration: total,
            torque_reversals: add(&self.torque_reversals, &later.torque_reversals),
            contact_losses: add(&self.contact_losses, &later.contact_losses),
            force_reversals: add(&self.force_reversals, &later.force_reversals),
            min_force: self
                .min_force
                .iter()
                .zip(&later.min_force)
                .map(|(a, b)| a.min(*b))
                .collect(),
            max_error: self.max_error.max(later.max_error),
            max_error_time: if later.max_error > self.max_error {
                later.max_error_time
            } else {
                self.max_error_time
            },
            rms_error: ((self.rms_error.powi(2) * self.duration
                + later.rms_error.powi(2) * later.duration)
                / total.max(f64::MIN_POSITIVE))
            .sqrt(),
            saturated: self.saturated + later.saturated,
            peak_torque_fraction: self.peak_torque_fraction.max(later.peak_torque_fraction),
            stopped: self.stopped.clone().or_else(|| later.stopped.clone()),
            timing: self.timing.then(&later.timing),
        }
    }

    fn new(n: usize, meshes: usize) -> Self {
        RunStats {
            duration: 0.0,
            torque_reversals: vec![0; n],
            contact_losses: vec![0; meshes],
            force_reversals: vec![0; meshes],
            min_force: vec![f64::INFINITY; meshes],
            max_error: 0.0,
            max_error_time: 0.0,
            rms_error: 0.0,
            saturated: 0,
            peak_torque_fraction: 0.0,
            stopped: None,
            timing: RunTiming::default(),
        }
    }
}

/// What a run compares each instant with: the last sign of each joint torque, the last
/// flank of each mesh and the last flank it was loaded on.
#[derive(Clone, Debug)]
struct Edges {
    torque_sign: Vec<f64>,
    /// Per joint: a torque sign counts only beyond this magnitude (N m): the torque the
    /// controller's feedback puts out for one count of its encoders (zero with exact
    /// sensors), so sensor noise about zero is not a reversal.
    torque_band: Vec<f64>,
    flank: Vec<Flank>,
    loaded: Vec<Flank>,
}

/// A tracking run in progress.
pub struct Tracker<'a> {
    prepared: &'a Prepared,
    trajectory: Sinusoid,
    world: World,
    drive: DriveTrain,
    /// How the mesh forces enter each step.
    stepper: MeshStepper,
    controller: Controller,
    motors: Vec<MotorElement>,
    step: usize,
    /// Step at which the statistics started (0, or the fork's instant).
    start_step: usize,
    every: usize,
    command: Command,
    applied: Vec<f64>,
    /// Motor torques of the current step (N m), scratch.
    step_torques: Vec<f64>,
    joint_torque: DVector<f64>,
    edges: Edges,
    squared_error: f64,
    updates: usize,
    stats: RunStats,
    /// The plant's departures from the model: friction, sensors, latency.
    sensing: Sensing,
    /// Wall time spent in [`Tracker::run`] since the statistics started, s.
    wall: f64,
    /// External torques on the joints (a lost-motion test), from the run's start.
    load: Option<super::LoadSequence>,
}

/// What the realistic plant adds to a run: the train's friction, the encoders' last
/// readings and the commands still on their way to the motors.
#[derive(Clone)]
struct Sensing {
    friction: Option<std::sync::Arc<crate::sim::plant::Friction>>,
    /// Last rotor angle each motor encoder read (rad), for the rate by differencing.
    rotor_angles: Option<Vec<f64>>,
    /// Motor commands issued but not yet applied (oldest first).
    pending: std::collections::VecDeque<DVector<f64>>,
}

/// A world at the design posture with every mesh at its static deflection for the motor
/// torques `xi` (N m): an equilibrium when `xi` holds the arm.
pub(super) fn preloaded_world(p: &Prepared, xi: &DVector<f64>) -> World {
    let mech = &p.mech;
    let start = crate::sim::drive_train::preload_displacement(
        mech,
        &crate::sim::drive_train::static_mesh_forces(mech, xi.as_slice()),
    );
    let mut world = World::new(mech, &mech.posture, p.conditions.gravity, p.dt, 1);
    world.displace(&start);
    world
}

impl<'a> Tracker<'a> {
    /// Start at rest at the design posture, every mesh at its static deflection for the
    /// first command (an equilibrium when the trajectory starts at rest).
    pub fn new(prepared: &'a Prepared, trajectory: Sinusoid, allocation: Allocation) -> Self {
        let mech = &prepared.mech;
        let c = &prepared.conditions;
        let n = mech.arm.dof();
        let mut controller = Controller::new(mech, allocation, c);
        let q0 = DVector::from_column_slice(&mech.posture);
        let (tau, inertia, desired) =
            controller.joint_torques(mech, &c.gravity, &trajectory, &q0, &DVector::zeros(n), 0.0);
        let xi = controller.distribute(mech, &tau, &inertia, 0.0, c.preload_hold);
        let world = preloaded_world(prepared, &xi);
        let mut tracker = Self::assemble(
            prepared,
            trajectory,
            world,
            controller,
            0,
            Command { tau, xi, desired },
        );
        // The motors hold the preloaded start until the first update.
        for (a, (m, x)) in tracker
            .applied
            .iter_mut()
            .zip(tracker.motors.iter().zip(tracker.command.xi.iter()))
        {
            *a = m.applied(*x);
        }
        tracker
    }

    fn assemble(
        prepared: &'a Prepared,
        trajectory: Sinusoid,
        world: World,
        controller: Controller,
        step: usize,
        command: Command,
    ) -> Self {
        let mech = &prepared.mech;
        let (n, meshes) = (mech.arm.dof(), mech.train.meshes.len());
        let unidirectional = controller.allocation == Allocation::Redundant;
        Tracker {
            motors: MotorElement::of_train(
                &mech.train,
                unidirectional,
                &prepared.conditions.faults,
            ),
            drive: DriveTrain::new(mech, &world::design_positions(mech)).expect("analysed train"),
            stepper: MeshStepper::new(prepared.conditions.mesh_scheme),
            every: ((prepared.conditions.control_period / prepared.dt).round() as usize).max(1),
            applied: vec![0.0; mech.train.motors.len()],
            step_torques: Vec::new(),
            joint_torque: DVector::zeros(n),
            edges: Edges {
                torque_sign: vec![0.0; n],
                torque_band: sensor_torque_band(mech, &controller, &prepared.conditions),
                flank: vec![Flank::None; meshes],
                loaded: vec![Flank::None; meshes],
            },
            squared_error: 0.0,
            updates: 0,
            stats: RunStats::new(n, meshes),
            sensing: Sensing {
                friction: (!prepared.conditions.plant.is_ideal()).then(|| {
                    std::sync::Arc::new(crate::sim::plant::Friction::new(
                        mech,
                        &prepared.conditions.gravity,
                    ))
                }),
                rotor_angles: None,
                pending: std::collections::VecDeque::new(),
            },
            wall: 0.0,
            load: None,
            prepared,
            trajectory,
            world,
            controller,
            step,
            start_step: step,
            command,
        }
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.prepared.dt
    }

    /// A copy of the run from this instant (same state, fresh statistics).
    pub fn fork(&self) -> Tracker<'a> {
        let mech = &self.prepared.mech;
        let c = &self.prepared.conditions;
        let mut world = World::new(mech, &mech.posture, c.gravity, self.prepared.dt, 1);
        world.displace(&(self.world.positions() - world::design_positions(mech)));
        world.set_velocities(&self.world.velocities());
        // The implicit step's M^-1 at the fork's own configuration, not the design posture's.
        world.factor_mass();
        let mut fork = Self::assemble(
            self.prepared,
            self.trajectory.clone(),
            world,
            self.controller.clone(),
            self.step,
            self.command.clone(),
        );
        fork.motors = self.motors.clone();
        fork.applied = self.applied.clone();
        fork.edges = self.edges.clone();
        fork.sensing = self.sensing.clone();
        fork.stepper = self.stepper.clone();
        fork.load = self.load.clone();
        fork
    }

    /// The run with external torques on its joints (the controller not told): each of
    /// `load`'s cycles in turn, from the run's start.
    pub fn with_load(mut self, load: super::LoadSequence) -> Self {
        self.load = Some(load);
        self
    }

    /// Motor `k` stops (zero torque from now on); the controller, told at once, shares the
    /// joint torques among the other n motors, now driven both ways.
    pub fn fail_motor(&mut self, k: usize) {
        self.controller.fail(k);
        self.motors[k].torque_max = 0.0;
        for (i, m) in self.motors.iter_mut().enumerate() {
            if i != k {
                m.unidirectional = false;
            }
        }
    }

    /// Run until time `until` (s), calling `observer` at every controller update.
    pub fn run(&mut self, until: f64, observer: &mut dyn FnMut(&Sample)) -> Result<(), Divergence> {
        let wall = std::time::Instant::now();
        let result = self.steps_until(until, observer);
        self.wall += wall.elapsed().as_secs_f64();
        result
    }

    fn steps_until(
        &mut self,
        until: f64,
        observer: &mut dyn FnMut(&Sample),
    ) -> Result<(), Divergence> {
        let mech = &self.prepared.mech;
        let c = &self.prepared.conditions;
        let dt = self.prepared.dt;
        let n = mech.arm.dof();
        let start = self.time();
        let steps = ((until - start) / dt).round().max(0.0) as usize;
        for _ in 0..steps {
            let t = self.time();
            let (p, v) = (self.world.positions(), self.world.velocities());
            check_finite(mech, t, &p, &v)?;
            let update = self.step % self.every == 0;
            // The motor torques of this step: a step's forces act from half a step before
            // its instant to half a step after, so on the step where the commands change
            // the old and new torques act half of it each (the zero-order hold switches at
            // the update's instant, not half a step early).
            let mut torques = std::mem::take(&mut self.step_torques);
            torques.clone_from(&self.applied);
            if update {
                let q = p.rows(0, n).into_owned();
                // rapier's rates lag its positions by half a step (`v' = v + dt a`,
                // `p' = p + dt v'`: a leapfrog): the rates at this instant are half a
                // step of the last acceleration on.
                let v_now = &v + self.world.accelerations() * (dt / 2.0);
                let (q_read, v_read) = self.read_sensors(&p, &v_now);
                let qd = self.controller.joint_rates(&v_read);
                let (tau, inertia, desired) = self.controller.joint_torques(
                    mech,
                    &c.gravity,
                    &self.trajectory,
                    &q_read,
                    &qd,
                    t,
                );
                let xi = self.controller.distribute(
                    mech,
                    &tau,
                    &inertia,
                    self.every as f64 * dt,
                    c.preload_hold,
                );
                self.command = Command { tau, xi, desired };
                // The command takes effect `latency` updates later.
                self.sensing.pending.push_back(self.command.xi.clone());
                let effective = if self.sensing.pending.len() > c.plant.latency {
                    self.sensing.pending.pop_front().expect("queued")
                } else {
                    self.sensing.pending.front().expect("queued").clone()
                };
                self.update_motors(&effective);
                for (t, new) in torques.iter_mut().zip(&self.applied) {
                    *t = 0.5 * (*t + new);
                }
                let error = &q - &self.command.desired;
                if error.amax() > self.stats.max_error {
                    self.stats.max_error = error.amax();
                    self.stats.max_error_time = t;
                }
                self.squared_error += error.norm_squared() / n as f64;
                self.updates += 1;
            }
            self.world.reset_torques();
            world::apply_motor_torques(&mut self.world, &mech.train, &torques);
            self.step_torques = torques;
            // An external load acts over the step: its value at the step's middle.
            if let Some((j, torque)) = self.load.as_ref().and_then(|l| l.torque(t + dt / 2.0)) {
                self.world.add_joint_torque(j, torque);
            }
            if let Some(f) = &self.sensing.friction {
                // Friction under the meshes' loads at the step's start.
                f.apply(&c.plant, &mut self.world, &v, &self.drive.loads(&p, &v), dt);
            }
            let loads = self
                .stepper
                .loads(&self.drive, &self.world, &p, &v, dt)
                .map_err(|e| Divergence::contact(t, &e))?;
            if update {
                observer(&Sample {
                    time: t,
                    positions: &p,
                    velocities: &v,
                    desired: &self.command.desired,
                    joint_torque_command: &self.command.tau,
                    joint_torque: &self.joint_torque,
                    motor_command: &self.command.xi,
                    motor_applied: &self.applied,
                    meshes: &loads,
                });
            }
            self.count_mesh_states(&loads);
            self.stepper.step(&self.drive, &mut self.world, &loads);
            self.step += 1;
        }
        Ok(())
    }

    /// Joint angles and generalized rates as the controller reads them: the joint
    /// encoders' quantized angles, and each rotor's rate from its quantized angle
    /// differenced over one controller period (exact without encoders).
    fn read_sensors(&mut self, p: &DVector<f64>, v: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
        let plant = &self.prepared.conditions.plant;
        let n = self.prepared.mech.arm.dof();
        let q = DVector::from_iterator(
            n,
            p.iter()
                .take(n)
                .map(|&x| crate::sim::Plant::quantize(x, plant.joint_counts)),
        );
        if plant.motor_counts == 0 {
            return (q, v.clone());
        }
        let period = self.every as f64 * self.prepared.dt;
        let angles: Vec<f64> = self
            .controller
            .rotor_coord
            .iter()
            .map(|&i| crate::sim::Plant::quantize(p[i], plant.motor_counts))
            .collect();
        let mut rates = v.clone();
        if let Some(last) = &self.sensing.rotor_angles {
            for (k, &i) in self.controller.rotor_coord.iter().enumerate() {
                rates[i] = (angles[k] - last[k]) / period;
            }
        } else {
            for &i in &self.controller.rotor_coord {
                rates[i] = 0.0;
            }
        }
        self.sensing.rotor_angles = Some(angles);
        (q, rates)
    }

    fn update_motors(&mut self, xi: &DVector<f64>) {
        let limit = &self.controller.limit;
        self.stats.saturated += usize::from((0..xi.len()).any(|k| xi[k].abs() > limit[k]));
        for (k, m) in self.motors.iter().enumerate() {
            self.applied[k] = m.applied(xi[k]);
            self.stats.peak_torque_fraction =
                self.stats.peak_torque_fraction.max(xi[k].abs() / limit[k]);
        }
        self.joint_torque = &self.controller.a * DVector::from_column_slice(&self.applied);
        let last = &mut self.edges.torque_sign;
        for j in 0..self.joint_torque.len() {
            if self.joint_torque[j].abs() <= self.edges.torque_band[j] {
                continue;
            }
            let sign = self.joint_torque[j].signum();
            if last[j] != 0.0 && sign != last[j] {
                self.stats.torque_reversals[j] += 1;
            }
            last[j] = sign;
        }
    }

    fn count_mesh_states(&mut self, loads: &[MeshLoad]) {
        let e = &mut self.edges;
        for (i, l) in loads.iter().enumerate() {
            if e.flank[i] != Flank::None && l.flank == Flank::None {
                self.stats.contact_losses[i] += 1;
            }
            if l.flank != Flank::None {
                if e.loaded[i] != Flank::None && e.loaded[i] != l.flank {
                    self.stats.force_reversals[i] += 1;
                }
                e.loaded[i] = l.flank;
                self.stats.min_force[i] = self.stats.min_force[i].min(l.force.abs());
            }
            e.flank[i] = l.flank;
        }
    }

    /// Start the statistics afresh from this instant (the run itself goes on unchanged;
    /// a torque or flank change across the instant counts in the new statistics).
    pub fn restart_stats(&mut self) {
        let (n, meshes) = (
            self.stats.torque_reversals.len(),
            self.stats.min_force.len(),
        );
        self.stats = RunStats::new(n, meshes);
        self.start_step = self.step;
        self.squared_error = 0.0;
        self.updates = 0;
        self.wall = 0.0;
    }

    /// What the run measured since it started (or was forked).
    pub fn stats(&self) -> RunStats {
        RunStats {
            duration: (self.step - self.start_step) as f64 * self.prepared.dt,
            timing: RunTiming {
                dt_s: self.prepared.dt,
                steps: self.step - self.start_step,
                simulated_s: (self.step - self.start_step) as f64 * self.prepared.dt,
                wall_s: self.wall,
            },
            rms_error: (self.squared_error / self.updates.max(1) as f64).sqrt(),
            ..self.stats.clone()
        }
    }
}

/// Per joint, the torque (N m) the controller's feedback puts out for one count of its
/// encoders: `M_tot,jj (kp dq + kd dv_j)`, dq one joint-encoder count (rad), dv_j the joint
/// rate from one motor-encoder count on each rotor differenced over a controller period
/// (`sum_k |(A^T)^+_jk| dtheta / T`). Zero with exact sensors.
fn sensor_torque_band(
    mech: &Mechanism,
    controller: &Controller,
    c: &super::Conditions,
) -> Vec<f64> {
    let n = mech.arm.dof();
    let count = |counts: u32| {
        if counts == 0 {
            0.0
        } else {
            2.0 * std::f64::consts::PI / f64::from(counts)
        }
    };
    let (dq, dtheta) = (count(c.plant.joint_counts), count(c.plant.motor_counts));
    if dq == 0.0 && dtheta == 0.0 {
        return vec![0.0; n];
    }
    let m =
        crate::train::total_inertia(&mech.arm, &mech.posture, &mech.train).expect("analysed train");
    (0..n)
        .map(|j| {
            let dv: f64 = controller
                .rate_map
                .row(j)
                .iter()
                .map(|x| x.abs() * dtheta / c.control_period)
                .sum();
            m[(j, j)] * (controller.kp * dq + controller.kd * dv)
        })
        .collect()
}

/// What a trajectory asks of the rigid model (the arm exactly on the reference, sampled 50
/// times per period of its fastest joint, so a peak is missed by at most 0.2 %): roughly
/// what a run will.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct RigidPreview {
    /// Largest motor command relative to its limit.
    pub peak_command: f64,
    /// Sign reversals of each joint's torque (gravity included).
    pub torque_reversals: Vec<usize>,
    /// Smallest and largest torque of each joint, N m.
    pub torque_range: Vec<(f64, f64)>,
    /// Largest null-space preload multiplier the commands held (N m per unit of the null
    /// vector; the drive as designed, no fault; None if the allocation never set one).
    pub multiplier_max: Option<f64>,
}

/// The rigid model's motor commands and joint torques along a trajectory.
pub fn rigid_preview(p: &Prepared, trajectory: &Sinusoid, duration: f64) -> RigidPreview {
    // The drive as designed: the faults act on the runs, not on their plan.
    rigid_preview_with(
        p,
        &super::Conditions {
            faults: super::Faults::default(),
            ..p.conditions.clone()
        },
        trajectory,
        duration,
    )
}

/// [`rigid_preview`] of the controller under conditions `c` (its faults kept).
pub fn rigid_preview_with(
    p: &Prepared,
    c: &super::Conditions,
    trajectory: &Sinusoid,
    duration: f64,
) -> RigidPreview {
    let mech = &p.mech;
    let n = mech.arm.dof();
    let mut controller = Controller::new(mech, Allocation::Redundant, c);
    let q0 = DVector::from_column_slice(&mech.posture);
    let f_max = trajectory.frequency.iter().copied().fold(1e-3, f64::max);
    let period = 1.0 / (50.0 * f_max);
    let samples = (duration / period).ceil() as usize;
    let mut out = RigidPreview {
        peak_command: 0.0,
        torque_reversals: vec![0; n],
        torque_range: vec![(f64::INFINITY, f64::NEG_INFINITY); n],
        multiplier_max: None,
    };
    let mut sign = vec![0.0; n];
    for s in 0..=samples {
        let t = s as f64 * period;
        let (dq, dv, _) = trajectory.at(t);
        let (tau, inertia, _) =
            controller.joint_torques(mech, &c.gravity, trajectory, &(&q0 + dq), &dv, t);
        let xi = controller.distribute(mech, &tau, &inertia, period, c.preload_hold);
        if controller.held_lambda.is_finite() {
            out.multiplier_max = Some(
                out.multiplier_max
                    .map_or(controller.held_lambda, |m| m.max(controller.held_lambda)),
            );
        }
        for k in 0..xi.len() {
            out.peak_command = out.peak_command.max(xi[k].abs() / controller.limit[k]);
        }
        for j in 0..n {
            let now = tau[j].signum();
            if sign[j] != 0.0 && now != sign[j] {
                out.torque_reversals[j] += 1;
            }
            sign[j] = now;
            let (lo, hi) = out.torque_range[j];
            out.torque_range[j] = (lo.min(tau[j]), hi.max(tau[j]));
        }
    }
    out
}

/// Run a tracking scenario from the start to `duration` s with no observer.
pub fn track(
    prepared: &Prepared,
    trajectory: Sinusoid,
    allocation: Allocation,
    duration: f64,
) -> Result<RunStats, Divergence> {
    super::progress::extend(duration / prepared.dt);
    let mut tracker = Tracker::new(prepared, trajectory, allocation);
    tracker.run(duration, &mut |_| {})?;
    Ok(tracker.stats())
}

/// A tracking run from the start to `duration` s with no observer, whose steps the caller
/// has planned: a run that stops (diverges, or its contact problem fails) is kept with what
/// it counted up to the stop (`stopped` says why) and its remaining steps counted as done;
/// an interruption is still an error.
pub fn track_recorded(
    prepared: &Prepared,
    trajectory: Sinusoid,
    allocation: Allocation,
    duration: f64,
) -> Result<RunStats, Divergence> {
    let mut tracker = Tracker::new(prepared, trajectory, allocation);
    let stop = Divergence::recorded(tracker.run(duration, &mut |_| {}))?;
    super::progress::skip((duration - tracker.time()) / prepared.dt);
    let mut stats = tracker.stats();
    stats.stopped = stop.map(|d| d.to_string());
    Ok(stats)
}

/// A run that stopped: the simulation diverged, its mesh contact problem was not solved,
/// or it was interrupted.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    /// Simulated time, s.
    pub time: f64,
    /// The first bad quantity.
    pub quantity: String,
}

impl Divergence {
    /// A run stopped at time `t` (s) because the implicit step's mesh contact problem was
    /// not solved: a run never goes on with forces it could not compute.
    pub fn contact(t: f64, failure: &crate::sim::contact::ContactFailure) -> Divergence {
        Divergence {
            time: t,
            quantity: format!("{CONTACT}{failure}"),
        }
    }

    /// Whether the run was interrupted (Ctrl-C) rather than diverging.
    pub fn is_interrupt(&self) -> bool {
        self.quantity == INTERRUPTED
    }

    /// A run's outcome as a stop to record: None if it ran to its end, the divergence if it
    /// diverged; an interruption stays an error (it stops everything).
    pub fn recorded(run: Result<(), Divergence>) -> Result<Option<Divergence>, Divergence> {
        match run {
            Ok(()) => Ok(None),
            Err(d) if d.is_interrupt() => Err(d),
            Err(d) => Ok(Some(d)),
        }
    }
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.quantity == INTERRUPTED {
            write!(f, "the run was interrupted at t = {:.6} s", self.time)
        } else if let Some(why) = self.quantity.strip_prefix(CONTACT) {
            write!(f, "the run stopped at t = {:.6} s: {why}", self.time)
        } else {
            write!(
                f,
                "the simulation diverged at t = {:.6} s: {}",
                self.time, self.quantity
            )
        }
    }
}

/// How the quantity of a run stopped by its contact problem begins.
const CONTACT: &str = "mesh contact: ";

/// The quantity of a run stopped by [`interrupt`].
const INTERRUPTED: &str = "interrupted (Ctrl-C)";

static INTERRUPT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Ask every run to stop at its next step (e.g. on Ctrl-C): each returns a [`Divergence`]
/// naming the interruption, so its logs are closed as for any other stop.
pub fn interrupt() {
    INTERRUPT.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Largest joint or gear rate still taken as physical, rad/s.
const RATE_LIMIT: f64 = 1e5;

/// Names the first coordinate whose angle is not finite or whose rate is not finite or
/// beyond [`RATE_LIMIT`].
pub(super) fn check_finite(
    mech: &Mechanism,
    t: f64,
    p: &DVector<f64>,
    v: &DVector<f64>,
) -> Result<(), Divergence> {
    if INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
        return Err(Divergence {
            time: t,
            quantity: INTERRUPTED.into(),
        });
    }
    let bad = (0..p.len()).find(|&k| !p[k].is_finite() || !(v[k].abs() <= RATE_LIMIT));
    let Some(k) = bad else { return Ok(()) };
    let n = mech.arm.dof();
    let name = if k < n {
        format!("joint `{}`", mech.arm.joints[k].name)
    } else {
        let gear = mech
            .train
            .gears
            .iter()
            .filter(|g| !g.fixed)
            .nth(k - n)
            .expect("a coordinate per free gear");
        format!("gear `{}`", gear.name)
    };
    let quantity = if !p[k].is_finite() {
        format!("angle of {name} is {}", p[k])
    } else {
        format!(
            "rate of {name} is {:.3e} rad/s (limit {RATE_LIMIT:.0e})",
            v[k]
        )
    };
    Err(Divergence { time: t, quantity })
}
