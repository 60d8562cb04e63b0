//! Simulated runs of a mechanism in rapier: the drive prepared for simulation (mesh
//! stiffness, time step), trajectory tracking with the RBR torque distribution (or a
//! conventional one), and the probes that measure the structure matrix and the
//! acceleration map.
//!
//! Controller (every `control_period`): computed torque with the rigid-mesh model
//! `M_tot = M_p + secondary links` and gravity, plus PD on the joint angles; joint torques
//! `tau` are distributed over the motors by `xi = A^+ tau + lambda xi_0` with the smallest
//! lambda that keeps every motor at or above its preload in its own direction *and* every
//! mesh of its line loaded by at least that preload after the line's gears have taken the
//! torque for their own acceleration (gear-inertia feedforward). Lambda may fall no faster
//! than the `preload_hold` time constant (abrupt drops of the internal preload ring the
//! drive). Each motor applies only its own direction, clamped to its limit.

use crate::drive::{self, Flank, MeshLoad, MotorElement};
use crate::geartrain;
use crate::mechanism::Mechanism;
use crate::simulation::{self, DriveTrain, World};
use nalgebra::{DMatrix, DVector, Vector3};
use serde::Serialize;
use std::f64::consts::PI;

/// Conditions every run of a mechanism shares.
#[derive(Clone, Debug)]
pub struct Conditions {
    /// Gravity, m/s^2 (world; joint 1 of the shipped arms is vertical).
    pub gravity: Vector3<f64>,
    /// Closed-loop bandwidth of the PD part, Hz.
    pub bandwidth: f64,
    /// Controller period, s.
    pub control_period: f64,
    /// Time steps per period of the drive's stiffest mode.
    pub steps_per_period: f64,
    /// The lowest mesh mode is kept at least this many times the bandwidth when meshes
    /// are softened for speed.
    pub mode_margin: f64,
    /// Time constant (s) over which the null-space preload multiplier may fall.
    pub preload_hold: f64,
}

impl Default for Conditions {
    /// Gravity 9.81 m/s^2 along -z, 5 Hz bandwidth, 5 kHz control, 20 steps per stiffest
    /// period, lowest mesh mode at 20 x bandwidth (10 x is the least allowed; 20 x halves
    /// the compliance error the rigid-model feedforward leaves), 50 ms preload hold.
    fn default() -> Self {
        Conditions {
            gravity: Vector3::new(0.0, 0.0, -9.81),
            bandwidth: 5.0,
            control_period: 2e-4,
            steps_per_period: 20.0,
            mode_margin: 20.0,
            preload_hold: 0.05,
        }
    }
}

/// Lowest and highest mesh mode of a drive, every mesh in contact, at the design posture.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Modes {
    /// Hz.
    pub lowest: f64,
    /// Hz.
    pub stiffest: f64,
}

/// The drive's mesh modes (Hz) at the design posture (the arm's n free motions left out).
pub fn mesh_modes(mech: &Mechanism) -> Modes {
    let drive = DriveTrain::new(mech, &simulation::design_positions(mech)).expect("analysed train");
    let w = drive.natural_frequencies(mech, &mech.posture);
    let n = mech.arm.dof();
    Modes {
        lowest: w[n.min(w.len() - 1)] / (2.0 * PI),
        stiffest: w[w.len() - 1] / (2.0 * PI),
    }
}

/// A mechanism ready to simulate: meshes as stiff as their geometry says, or softened so
/// that no mesh's own frequency `sqrt(c / m_eff)` exceeds a cap, the cap chosen so that
/// the lowest mesh mode sits at `mode_margin x bandwidth`; the time step from the
/// stiffest remaining mode.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The mechanism as simulated (mesh stiffnesses possibly softened).
    pub mech: Mechanism,
    /// Mesh modes with the geometric stiffness.
    pub geometric: Modes,
    /// Mesh modes as simulated.
    pub simulated: Modes,
    /// Cap on each mesh's own frequency (rad/s), if softened.
    pub frequency_cap: Option<f64>,
    /// Time step, s.
    pub dt: f64,
    /// Shared conditions.
    pub conditions: Conditions,
}

/// The mechanism with every mesh's stiffness capped at `cap^2 m_eff` (cap in rad/s).
fn capped(mech: &Mechanism, cap: f64) -> Mechanism {
    let mut out = mech.clone();
    for (m, geometric) in out.train.meshes.iter_mut().zip(&mech.train.meshes) {
        m.stiffness = m
            .stiffness
            .min(cap * cap * mech.train.mesh_inertia(geometric));
    }
    out
}

impl Prepared {
    /// Prepare a mechanism: soften (only if its lowest mesh mode is above the margin) and
    /// choose dt.
    pub fn new(mech: &Mechanism, conditions: &Conditions) -> Prepared {
        let geometric = mesh_modes(mech);
        let target = conditions.mode_margin * conditions.bandwidth;
        let cap = (geometric.lowest > target).then(|| {
            // The lowest mode rises with the cap: bisect on log(cap).
            let (mut lo, mut hi) = (target * 2.0 * PI, geometric.stiffest * 2.0 * PI * 2.0);
            for _ in 0..40 {
                let mid = (lo * hi).sqrt();
                if mesh_modes(&capped(mech, mid)).lowest < target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            hi
        });
        Self::with_cap(mech, conditions, cap, geometric)
    }

    /// Prepare a mechanism with the same mesh softening as `reference` (for comparisons
    /// on equal terms).
    pub fn like(mech: &Mechanism, reference: &Prepared) -> Prepared {
        Self::with_cap(
            mech,
            &reference.conditions,
            reference.frequency_cap,
            mesh_modes(mech),
        )
    }

    fn with_cap(
        mech: &Mechanism,
        conditions: &Conditions,
        cap: Option<f64>,
        geometric: Modes,
    ) -> Prepared {
        let mech = cap.map_or_else(|| mech.clone(), |c| capped(mech, c));
        let simulated = mesh_modes(&mech);
        Prepared {
            dt: 1.0 / simulated.stiffest / conditions.steps_per_period,
            mech,
            geometric,
            simulated,
            frequency_cap: cap,
            conditions: conditions.clone(),
        }
    }
}

/// The conventional baseline of an RBR mechanism: the same arm and gear train with one
/// transmission line removed, the one whose removal leaves the best-conditioned n x n
/// structure matrix (largest smallest-to-largest singular value ratio). Returns the
/// mechanism and the removed line (1-based).
pub fn conventional(mech: &Mechanism) -> (Mechanism, usize) {
    let a =
        geartrain::structure_matrix(&mech.arm, &mech.posture, &mech.train).expect("analysed train");
    let conditioning = |k: usize| {
        let cols: Vec<usize> = (0..a.ncols()).filter(|&c| c != k).collect();
        let s = a.select_columns(&cols).singular_values();
        s.min() / s.max()
    };
    let k = (0..a.ncols())
        .max_by(|&x, &y| conditioning(x).total_cmp(&conditioning(y)))
        .expect("motors");
    (without_motor(mech, k), mech.train.motors[k].line)
}

/// The conventional drive of the lines other than motor k's (index): the same arm and gear
/// train with motor k's transmission line removed.
pub fn without_motor(mech: &Mechanism, k: usize) -> Mechanism {
    let mut out = mech.clone();
    out.train = mech.train.without_line(mech.train.motors[k].line);
    out
}

/// A smooth trajectory about the design posture, starting at rest:
/// `q_j(t) = q*_j + a_j h(t) sin(2 pi f_j t)`, `h` a quintic ramp from 0 to 1 over `ramp` s.
#[derive(Clone, Debug, Serialize)]
pub struct Sinusoid {
    /// Amplitudes, rad.
    pub amplitude: Vec<f64>,
    /// Frequencies, Hz.
    pub frequency: Vec<f64>,
    /// Ramp-in time, s.
    pub ramp: f64,
}

impl Sinusoid {
    /// No motion: hold the design posture.
    pub fn hold(n: usize) -> Self {
        Sinusoid {
            amplitude: vec![0.0; n],
            frequency: vec![1.0; n],
            ramp: 0.0,
        }
    }

    /// Offset from the design posture (rad), rate and acceleration at time t (s).
    pub fn at(&self, t: f64) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
        let (h, h1, h2) = if t >= self.ramp {
            (1.0, 0.0, 0.0)
        } else {
            // At rest before the start.
            let x = (t / self.ramp).max(0.0);
            let r = self.ramp;
            (
                x * x * x * (10.0 - 15.0 * x + 6.0 * x * x),
                30.0 * x * x * (1.0 - x) * (1.0 - x) / r,
                60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (r * r),
            )
        };
        let n = self.amplitude.len();
        let mut q = DVector::zeros(n);
        let mut v = DVector::zeros(n);
        let mut a = DVector::zeros(n);
        for j in 0..n {
            let w = 2.0 * PI * self.frequency[j];
            let (s, c) = (w * t).sin_cos();
            let amp = self.amplitude[j];
            q[j] = amp * h * s;
            v[j] = amp * (h1 * s + h * w * c);
            a[j] = amp * (h2 * s + 2.0 * h1 * w * c - h * w * w * s);
        }
        (q, v, a)
    }
}

/// How the controller shares joint torques among the motors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Allocation {
    /// n+1 one-way motors, null-space preload (RBR).
    Redundant,
    /// n two-way motors, `xi = A^-1 tau` (conventional drive).
    Conventional,
}

/// The controller's state and fixed data.
#[derive(Clone, Debug)]
struct Controller {
    a: DMatrix<f64>,
    pinv: DMatrix<f64>,
    xi0: DVector<f64>,
    dir: Vec<f64>,
    preload: Vec<f64>,
    limit: Vec<f64>,
    allocation: Allocation,
    held_lambda: f64,
    kp: f64,
    kd: f64,
    /// Per mesh: static force per unit torque of its line's motor, N per N m.
    unit_force: Vec<f64>,
    /// Per mesh: the motor (index) of its line.
    mesh_motor: Vec<usize>,
    /// Generalized-coordinate index of each rotor (its angle relative to its stator).
    rotor_coord: Vec<usize>,
    /// Joint rates from rotor rates, `(A^T)^+` (only working motors).
    rate_map: DMatrix<f64>,
    /// The torque command is held for this long (s); the feedforward is taken at the middle
    /// of the hold.
    hold_lead: f64,
}

/// What the controller asks for at one update.
#[derive(Clone, Debug)]
struct Command {
    /// Joint torques, N m.
    tau: DVector<f64>,
    /// Motor torque commands, N m.
    xi: DVector<f64>,
    /// Desired joint angles, rad.
    desired: DVector<f64>,
}

impl Controller {
    fn new(mech: &Mechanism, allocation: Allocation, c: &Conditions) -> Controller {
        let (bandwidth, control_period) = (c.bandwidth, c.control_period);
        let q0 = &mech.posture;
        let a = geartrain::structure_matrix(&mech.arm, q0, &mech.train).expect("analysed train");
        let direction: Vec<i8> = mech.train.motors.iter().map(|m| m.direction).collect();
        let (pinv, xi0) = match allocation {
            Allocation::Redundant => (
                a.clone().pseudo_inverse(1e-12).expect("full row rank"),
                crate::design::null_vector(&a, &direction),
            ),
            Allocation::Conventional => (
                a.clone()
                    .try_inverse()
                    .expect("a non-singular conventional drive"),
                DVector::zeros(a.ncols()),
            ),
        };
        let wc = 2.0 * PI * bandwidth;
        let train = &mech.train;
        let rotor_coord = train
            .motors
            .iter()
            .map(|m| simulation::gear_coordinate(mech, m.rotor).expect("rotors turn"))
            .collect();
        let mesh_motor = train
            .meshes
            .iter()
            .map(|m| {
                train
                    .motors
                    .iter()
                    .position(|mo| mo.line == m.line)
                    .expect("a motor per line")
            })
            .collect();
        let unit_force = simulation::static_mesh_forces(mech, &vec![1.0; train.motors.len()]);
        Controller {
            rate_map: pinv.transpose(),
            pinv,
            xi0,
            dir: direction.iter().map(|&d| f64::from(d)).collect(),
            preload: mech.train.motors.iter().map(|m| m.preload).collect(),
            limit: mech.train.motors.iter().map(|m| m.torque_max).collect(),
            allocation,
            held_lambda: f64::NEG_INFINITY,
            kp: wc * wc,
            kd: 2.0 * 0.8 * wc,
            unit_force,
            mesh_motor,
            rotor_coord,
            hold_lead: control_period / 2.0,
            a,
        }
    }

    /// Joint rates (rad/s) as the motors' encoders see them: `(A^T)^+` of the working
    /// rotors' rates relative to their stators. Rate feedback from the rotors is collocated
    /// with the motor torques, so it damps the drive's compliant modes instead of exciting
    /// them.
    fn joint_rates(&self, v: &DVector<f64>) -> DVector<f64> {
        let rotor_rates = DVector::from_iterator(
            self.rotor_coord.len(),
            self.rotor_coord.iter().map(|&i| v[i]),
        );
        &self.rate_map * rotor_rates
    }

    /// Motor k stops: the other n form a conventional drive, `xi = A_rest^-1 tau` (zero
    /// for motor k), driven both ways; the joint rates come from their rotors.
    fn fail(&mut self, k: usize) {
        let mut a = self.a.clone();
        a.column_mut(k).fill(0.0);
        // With column k zero, A^+ is A_rest^-1 with a zero row k (A_rest is non-singular:
        // the null vector of A has no zero element).
        self.pinv = a
            .clone()
            .pseudo_inverse(1e-12)
            .expect("the rest is non-singular");
        self.rate_map = self.pinv.transpose();
        self.xi0.fill(0.0);
        self.allocation = Allocation::Conventional;
    }

    /// Joint torques for the reference at time t (computed torque with the rigid-mesh model:
    /// `M_tot` with every gear, Coriolis and centrifugal terms, gravity; plus PD), and the
    /// gears' inertia torques (N m about each gear's axis) for that acceleration. The
    /// reference acceleration is taken half a control period ahead, at the middle of the
    /// interval the command is held for.
    fn joint_torques(
        &self,
        mech: &Mechanism,
        gravity: &Vector3<f64>,
        traj: &Sinusoid,
        q: &DVector<f64>,
        v: &DVector<f64>,
        t: f64,
    ) -> (DVector<f64>, Vec<f64>, DVector<f64>) {
        let (_, _, da) = traj.at(t + self.hold_lead);
        let (dq, dv, _) = traj.at(t);
        let desired = DVector::from_column_slice(&mech.posture) + dq;
        let acc = da + (&desired - q) * self.kp + (dv - v) * self.kd;
        let (tau, inertia) = rigid_torques(mech, gravity, q, v, &acc);
        (tau, inertia, desired)
    }

    /// Motor commands for joint torques tau; `dt_update` s since the last update.
    fn distribute(
        &mut self,
        mech: &Mechanism,
        tau: &DVector<f64>,
        inertia: &[f64],
        dt_update: f64,
        hold: f64,
    ) -> DVector<f64> {
        if self.allocation == Allocation::Conventional {
            return &self.pinv * tau;
        }
        // Each motor's preload, raised by what its line's gears take before each mesh.
        let free_inertia = simulation::mesh_forces(mech, &vec![0.0; self.dir.len()], inertia);
        let mut need = self.preload.clone();
        for (i, &k) in self.mesh_motor.iter().enumerate() {
            let extra = -self.dir[k] * free_inertia[i] / self.unit_force[i];
            need[k] = need[k].max(self.preload[k] + extra);
        }
        let d = drive::distribute(&self.pinv, &self.xi0, &self.dir, &need, &self.limit, tau);
        let decay = (-dt_update / hold).exp();
        self.held_lambda = d
            .lambda
            .max(self.held_lambda * decay + d.lambda * (1.0 - decay));
        &d.xi + &self.xi0 * (self.held_lambda - d.lambda)
    }
}

/// Joint torques (N m) of the rigid-mesh model for joint accelerations `acc` (rad/s^2) at
/// posture q (rad) and rates v (rad/s), and every gear's inertia torque for `acc` (N m
/// about its axis): `M_tot acc + c(q, v) - gravity`.
fn rigid_torques(
    mech: &Mechanism,
    gravity: &Vector3<f64>,
    q: &DVector<f64>,
    v: &DVector<f64>,
    acc: &DVector<f64>,
) -> (DVector<f64>, Vec<f64>) {
    let qs = q.as_slice();
    let rates = geartrain::gear_rates(&mech.arm, qs, &mech.train).expect("analysed train");
    let m_tot = mech.arm.mass_matrix(qs)
        + geartrain::inertia_from_rates(&mech.arm, qs, &mech.train, &rates);
    let tau = m_tot * acc
        + geartrain::velocity_torques(&mech.arm, qs, v.as_slice(), &mech.train)
            .expect("analysed train")
        - simulation::gravity_torques(mech, qs, gravity);
    let spin = simulation::gear_spin_rates(mech, qs, rates) * acc;
    let inertia = mech
        .train
        .gears
        .iter()
        .enumerate()
        .map(|(g, gear)| gear.inertia[2] * spin[g])
        .collect();
    (tau, inertia)
}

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

/// What a run measured.
#[derive(Clone, Debug, Serialize)]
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
    /// RMS tracking error over joints and controller updates, rad.
    pub rms_error: f64,
    /// Controller updates with a motor command beyond its limit.
    pub saturated: usize,
    /// Largest motor command relative to its limit.
    pub peak_torque_fraction: f64,
}

impl RunStats {
    fn new(n: usize, meshes: usize) -> Self {
        RunStats {
            duration: 0.0,
            torque_reversals: vec![0; n],
            contact_losses: vec![0; meshes],
            force_reversals: vec![0; meshes],
            min_force: vec![f64::INFINITY; meshes],
            max_error: 0.0,
            rms_error: 0.0,
            saturated: 0,
            peak_torque_fraction: 0.0,
        }
    }
}

/// What a run compares each instant with: the last sign of each joint torque, the last
/// flank of each mesh and the last flank it was loaded on.
#[derive(Clone, Debug)]
struct Edges {
    torque_sign: Vec<f64>,
    flank: Vec<Flank>,
    loaded: Vec<Flank>,
}

/// A tracking run in progress.
pub struct Tracker<'a> {
    prepared: &'a Prepared,
    trajectory: Sinusoid,
    world: World,
    drive: DriveTrain,
    controller: Controller,
    motors: Vec<MotorElement>,
    step: usize,
    /// Step at which the statistics started (0, or the fork's instant).
    start_step: usize,
    every: usize,
    command: Command,
    applied: Vec<f64>,
    joint_torque: DVector<f64>,
    edges: Edges,
    squared_error: f64,
    updates: usize,
    stats: RunStats,
}

/// A world at the design posture with every mesh at its static deflection for the motor
/// torques `xi` (N m): an equilibrium when `xi` holds the arm.
fn preloaded_world(p: &Prepared, xi: &DVector<f64>) -> World {
    let mech = &p.mech;
    let start = simulation::preload_displacement(
        mech,
        &simulation::static_mesh_forces(mech, xi.as_slice()),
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
        Self::assemble(
            prepared,
            trajectory,
            world,
            controller,
            0,
            Command { tau, xi, desired },
        )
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
            motors: mech
                .train
                .motors
                .iter()
                .map(|m| MotorElement {
                    direction: f64::from(m.direction),
                    torque_max: m.torque_max,
                    unidirectional,
                })
                .collect(),
            drive: DriveTrain::new(mech, &simulation::design_positions(mech))
                .expect("analysed train"),
            every: ((prepared.conditions.control_period / prepared.dt).round() as usize).max(1),
            applied: vec![0.0; mech.train.motors.len()],
            joint_torque: DVector::zeros(n),
            edges: Edges {
                torque_sign: vec![0.0; n],
                flank: vec![Flank::None; meshes],
                loaded: vec![Flank::None; meshes],
            },
            squared_error: 0.0,
            updates: 0,
            stats: RunStats::new(n, meshes),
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
        world.displace(&(self.world.positions() - simulation::design_positions(mech)));
        world.set_velocities(&self.world.velocities());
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
        fork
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
            let loads = self.drive.loads(&p, &v);
            if self.step % self.every == 0 {
                let q = p.rows(0, n).into_owned();
                let qd = self.controller.joint_rates(&v);
                let (tau, inertia, desired) =
                    self.controller
                        .joint_torques(mech, &c.gravity, &self.trajectory, &q, &qd, t);
                let xi = self.controller.distribute(
                    mech,
                    &tau,
                    &inertia,
                    self.every as f64 * dt,
                    c.preload_hold,
                );
                self.command = Command { tau, xi, desired };
                self.update_motors();
                let error = &q - &self.command.desired;
                self.stats.max_error = self.stats.max_error.max(error.amax());
                self.squared_error += error.norm_squared() / n as f64;
                self.updates += 1;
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
            self.world
                .apply_drive(&self.drive, &mech.train, &loads, &self.applied);
            self.world.step();
            self.step += 1;
        }
        Ok(())
    }

    fn update_motors(&mut self) {
        let xi = &self.command.xi;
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

    /// What the run measured since it started (or was forked).
    pub fn stats(&self) -> RunStats {
        RunStats {
            duration: (self.step - self.start_step) as f64 * self.prepared.dt,
            rms_error: (self.squared_error / self.updates.max(1) as f64).sqrt(),
            ..self.stats.clone()
        }
    }
}

/// Largest motor command relative to its limit over a trajectory on the rigid model (the
/// arm exactly on the reference), sampled at 1 kHz: what a run will roughly ask for.
pub fn rigid_peak_command(p: &Prepared, trajectory: &Sinusoid, duration: f64) -> f64 {
    let mech = &p.mech;
    let c = &p.conditions;
    let mut controller = Controller::new(mech, Allocation::Redundant, c);
    let q0 = DVector::from_column_slice(&mech.posture);
    let samples = (duration * 1000.0).ceil() as usize;
    let mut peak = 0.0f64;
    for s in 0..=samples {
        let t = s as f64 * 1e-3;
        let (dq, dv, _) = trajectory.at(t);
        let (tau, inertia, _) =
            controller.joint_torques(mech, &c.gravity, trajectory, &(&q0 + dq), &dv, t);
        let xi = controller.distribute(mech, &tau, &inertia, 1e-3, c.preload_hold);
        for k in 0..xi.len() {
            peak = peak.max(xi[k].abs() / controller.limit[k]);
        }
    }
    peak
}

/// Run a tracking scenario from the start to `duration` s with no observer.
pub fn track(
    prepared: &Prepared,
    trajectory: Sinusoid,
    allocation: Allocation,
    duration: f64,
) -> Result<RunStats, Divergence> {
    let mut tracker = Tracker::new(prepared, trajectory, allocation);
    tracker.run(duration, &mut |_| {})?;
    Ok(tracker.stats())
}

/// A run that stopped because the simulation diverged.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    /// Simulated time, s.
    pub time: f64,
    /// The first bad quantity.
    pub quantity: String,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.quantity == INTERRUPTED {
            write!(f, "the run was interrupted at t = {:.6} s", self.time)
        } else {
            write!(
                f,
                "the simulation diverged at t = {:.6} s: {}",
                self.time, self.quantity
            )
        }
    }
}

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
fn check_finite(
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

/// What a motor-torque probe measured.
#[derive(Clone, Debug, Serialize)]
pub struct Probe {
    /// The probing motor (0-based).
    pub motor: usize,
    /// Probe torque on it, N m (in its own direction).
    pub torque: f64,
    /// Free joints: fitted joint accelerations, rad/s^2.
    pub acceleration: Option<Vec<f64>>,
    /// Held joints: average holding torque that balances the probe, N m.
    pub holding_torque: Option<Vec<f64>>,
}

/// Probe one motor from rest at the design posture: the motors hold the arm against
/// gravity with every motor at its preload (the start is a static equilibrium), and motor
/// `motor` adds a probe torque ramped in over two periods of the lowest mesh mode
/// (quasi-static for the drive). With `held` (probe 5 % of the motor's limit), critically
/// damped springs at half the lowest mesh mode hold every joint at the design posture and
/// their torque, averaged over the last four of eight lowest-mode periods, is returned.
/// Otherwise (probe 0.5 %, so the posture and M barely change) the joints move freely and
/// `q - q* = g S2(t) + c r(t)` is fitted per joint over eight periods (S2 the double
/// integral of the ramp r; c the drive's quasi-static deflection); g is the acceleration.
pub fn probe(
    p: &Prepared,
    motor: usize,
    held: bool,
    observer: &mut dyn FnMut(&Sample),
) -> Result<Probe, Divergence> {
    let mech = &p.mech;
    let c = &p.conditions;
    let n = mech.arm.dof();
    let q0 = mech.posture.clone();
    let controller = Controller::new(mech, Allocation::Redundant, c);
    let hold = drive::distribute(
        &controller.pinv,
        &controller.xi0,
        &controller.dir,
        &controller.preload,
        &controller.limit,
        &(-simulation::gravity_torques(mech, &q0, &c.gravity)),
    );
    let mut world = preloaded_world(p, &hold.xi);
    let drive = DriveTrain::new(mech, &simulation::design_positions(mech)).expect("analysed train");
    let period = 1.0 / p.simulated.lowest;
    let (ramp_time, duration) = (2.0 * period, 8.0 * period);
    let ramp = |t: f64| {
        let x = (t / ramp_time).min(1.0);
        x * x * (3.0 - 2.0 * x)
    };
    // Free joints: a small probe keeps the posture (and so M) nearly constant over the fit.
    let fraction = if held { 0.05 } else { 0.005 };
    let torque = fraction * mech.train.motors[motor].torque_max * controller.dir[motor];
    let m_tot = geartrain::total_inertia(&mech.arm, &q0, &mech.train).expect("analysed train");
    let w_hold = 2.0 * PI * p.simulated.lowest / 2.0;
    let spring: Vec<(f64, f64)> = (0..n)
        .map(|j| {
            let m = m_tot[(j, j)];
            (m * w_hold * w_hold, 2.0 * m * w_hold)
        })
        .collect();
    let steps = (duration / p.dt).round() as usize;
    let average_from = ((duration - 4.0 * period) / p.dt).round() as usize;
    let every = ((c.control_period / p.dt).round() as usize).max(1);
    let desired = DVector::from_column_slice(&q0);
    let (mut s1, mut s2) = (0.0, 0.0);
    // Normal equations of the fit q - q* = g S2(t) + c r(t) per joint (c: the drive's
    // quasi-static deflection under the probe).
    let mut normal = nalgebra::Matrix2::zeros();
    let mut rhs = vec![nalgebra::Vector2::zeros(); n];
    let mut holding = DVector::zeros(n);
    let mut pos = world.positions();
    for step in 0..steps {
        let t = step as f64 * p.dt;
        let vel = world.velocities();
        check_finite(mech, t, &pos, &vel)?;
        let theta: Vec<f64> = pos.iter().take(n).copied().collect();
        let mut xi = &controller.pinv * (-simulation::gravity_torques(mech, &theta, &c.gravity))
            + &controller.xi0 * hold.lambda;
        xi[motor] += torque * ramp(t);
        let loads = drive.loads(&pos, &vel);
        world.apply_drive(&drive, &mech.train, &loads, xi.as_slice());
        if step % every == 0 {
            let tau = &controller.a * &xi;
            observer(&Sample {
                time: t,
                positions: &pos,
                velocities: &vel,
                desired: &desired,
                joint_torque_command: &tau,
                joint_torque: &tau,
                motor_command: &xi,
                motor_applied: xi.as_slice(),
                meshes: &loads,
            });
        }
        if held {
            let posed = mech.arm.pose(&theta);
            for j in 0..n {
                let tau = -spring[j].0 * (pos[j] - q0[j]) - spring[j].1 * vel[j];
                let axis = posed.axes[j] * tau;
                world.add_torque(world.links[j + 1], &axis);
                world.add_torque(world.links[j], &(-axis));
                if step >= average_from {
                    holding[j] += tau;
                }
            }
        }
        world.step();
        s1 += ramp(t) * p.dt;
        s2 += s1 * p.dt;
        pos = world.positions();
        let basis = nalgebra::Vector2::new(s2, ramp(t + p.dt));
        normal += basis * basis.transpose();
        for j in 0..n {
            rhs[j] += basis * (pos[j] - q0[j]);
        }
    }
    let averaged = (steps - average_from) as f64;
    Ok(Probe {
        motor,
        torque,
        acceleration: (!held).then(|| {
            let inv = normal.try_inverse().expect("independent basis");
            rhs.iter().map(|r| (inv * r)[0]).collect()
        }),
        holding_torque: held.then(|| (holding / averaged).iter().copied().collect()),
    })
}
