//! Simulated runs of a mechanism: trajectory tracking with the RBR torque distribution,
//! and what every mesh saw.
//!
//! Controller: computed torque with the rigid-mesh model `M_tot = M_p + secondary links`
//! and gravity, plus PD, at the control rate; joint torques are distributed over the
//! motors by `xi = A^+ tau + lambda xi_0` (smallest preload-respecting lambda, held so that
//! it falls no faster than `preload_hold`: abrupt drops of the lines' internal preload ring
//! the drive); each motor applies only its own direction, clamped to its limit.

use crate::drive::{self, Flank, MotorElement};
use crate::geartrain;
use crate::mechanism::Mechanism;
use crate::simulation::{self, DriveTrain, World};
use nalgebra::{DMatrix, DVector, Vector3};

/// A smooth trajectory about the design posture: `q_j(t) = q*_j + a_j sin(2 pi f_j t)`.
#[derive(Clone, Debug)]
pub struct Sinusoid {
    /// Amplitudes, rad.
    pub amplitude: Vec<f64>,
    /// Frequencies, Hz.
    pub frequency: Vec<f64>,
}

impl Sinusoid {
    /// Offset from the design posture, rate and acceleration at time t (s).
    pub fn at(&self, t: f64) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
        let n = self.amplitude.len();
        let w: Vec<f64> = self
            .frequency
            .iter()
            .map(|f| 2.0 * std::f64::consts::PI * f)
            .collect();
        (
            DVector::from_fn(n, |j, _| self.amplitude[j] * (w[j] * t).sin()),
            DVector::from_fn(n, |j, _| self.amplitude[j] * w[j] * (w[j] * t).cos()),
            DVector::from_fn(n, |j, _| {
                -self.amplitude[j] * w[j] * w[j] * (w[j] * t).sin()
            }),
        )
    }
}

/// Settings of a tracking run.
#[derive(Clone, Debug)]
pub struct Tracking {
    /// Desired motion.
    pub trajectory: Sinusoid,
    /// Duration, s.
    pub duration: f64,
    /// Closed-loop bandwidth of the PD part, Hz.
    pub bandwidth: f64,
    /// Controller period, s.
    pub control_period: f64,
    /// Gravity, m/s^2 (world).
    pub gravity: Vector3<f64>,
    /// Steps per period of the drive's stiffest mode.
    pub steps_per_period: f64,
    /// Time constant (s) over which the null-space preload multiplier may fall.
    pub preload_hold: f64,
}

impl Tracking {
    /// A sinusoid about the design posture (amplitudes rad, frequencies Hz) for `duration`
    /// s with the defaults: 5 Hz bandwidth, 1 kHz control, gravity 9.81 m/s^2 along -z,
    /// 20 steps per period of the stiffest drive mode, 50 ms preload hold.
    pub fn sinusoid(amplitude: Vec<f64>, frequency: Vec<f64>, duration: f64) -> Self {
        Tracking {
            trajectory: Sinusoid {
                amplitude,
                frequency,
            },
            duration,
            bandwidth: 5.0,
            control_period: 1e-3,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            steps_per_period: 20.0,
            preload_hold: 0.05,
        }
    }
}

/// What a run measured.
#[derive(Clone, Debug)]
pub struct TrackingRun {
    /// Time step, s.
    pub dt: f64,
    /// Sign reversals of each joint's commanded resultant torque.
    pub torque_reversals: Vec<usize>,
    /// Per mesh: contact losses (loaded flank to none).
    pub contact_losses: Vec<usize>,
    /// Per mesh: force reversals (one flank to the other).
    pub force_reversals: Vec<usize>,
    /// Largest tracking error over the run, rad.
    pub max_error: f64,
    /// Controller updates with a motor at its limit.
    pub saturated: usize,
    /// Largest motor command relative to its limit.
    pub peak_torque_fraction: f64,
}

/// Run a tracking scenario on the mechanism, starting at rest at the design posture with
/// every mesh at its static preload deflection.
pub fn track(mech: &Mechanism, s: &Tracking) -> Result<TrackingRun, Divergence> {
    let n = mech.arm.dof();
    let q0 = mech.posture.clone();
    let a = geartrain::structure_matrix(&mech.arm, &q0, &mech.train).expect("analysed train");
    let pinv = a.clone().pseudo_inverse(1e-12).expect("full row rank");
    let direction: Vec<i8> = mech.train.motors.iter().map(|m| m.direction).collect();
    let xi0 = crate::design::null_vector(&a, &direction);
    let dir: Vec<f64> = direction.iter().map(|&d| f64::from(d)).collect();
    let preload: Vec<f64> = mech.train.motors.iter().map(|m| m.preload).collect();
    let limit: Vec<f64> = mech.train.motors.iter().map(|m| m.torque_max).collect();
    let motors: Vec<MotorElement> = mech
        .train
        .motors
        .iter()
        .map(|m| MotorElement {
            direction: f64::from(m.direction),
            torque_max: m.torque_max,
            unidirectional: true,
        })
        .collect();
    let drive = DriveTrain::new(mech, &simulation::design_positions(mech)).expect("drive");
    let omega = *drive.natural_frequencies(mech, &q0).last().expect("modes");
    let dt = 2.0 * std::f64::consts::PI / omega / s.steps_per_period;
    let wc = 2.0 * std::f64::consts::PI * s.bandwidth;
    let (kp, kd) = (wc * wc, 2.0 * 0.8 * wc);
    let model = |q: &[f64]| -> DMatrix<f64> {
        mech.arm.mass_matrix(q)
            + geartrain::secondary_inertia(&mech.arm, q, &mech.train).expect("analysed train")
    };
    let command = |q: &DVector<f64>, v: &DVector<f64>, t: f64| -> DVector<f64> {
        let (dq, dv, da) = s.trajectory.at(t);
        let qv: Vec<f64> = q.iter().copied().collect();
        let desired = DVector::from_vec(q0.clone()) + dq;
        let acc = da + (desired - q) * kp + (dv - v) * kd;
        model(&qv) * acc - simulation::gravity_torques(mech, &qv, &s.gravity)
    };
    // Start: static preload for the first command.
    let tau0 = command(&DVector::from_vec(q0.clone()), &DVector::zeros(n), 0.0);
    let xi_start = drive::distribute(&pinv, &xi0, &dir, &preload, &limit, &tau0).xi;
    let start = simulation::preload_displacement(
        mech,
        &simulation::static_mesh_forces(mech, xi_start.as_slice()),
    );
    let mut world = World::new(mech, &q0, s.gravity, dt, 1);
    world.displace(&start);
    let steps = (s.duration / dt).round() as usize;
    let every = ((s.control_period / dt).round() as usize).max(1);
    let meshes = mech.train.meshes.len();
    let (mut losses, mut reversals) = (vec![0; meshes], vec![0; meshes]);
    let mut last_flank: Vec<Flank> = vec![Flank::None; meshes];
    let mut last_loaded: Vec<Flank> = vec![Flank::None; meshes];
    let mut torque_sign = vec![0.0f64; n];
    let mut torque_reversals = vec![0; n];
    let (mut max_error, mut saturated, mut peak) = (0.0f64, 0, 0.0f64);
    let mut applied = vec![0.0; motors.len()];
    let mut held_lambda = f64::NEG_INFINITY;
    for step in 0..steps {
        let t = step as f64 * dt;
        let (p, v) = (world.positions(), world.velocities());
        check_finite(mech, t, &p, &v)?;
        if step % every == 0 {
            let (q, qd) = (p.rows(0, n).into_owned(), v.rows(0, n).into_owned());
            let tau = command(&q, &qd, t);
            for j in 0..n {
                let sign = tau[j].signum();
                if torque_sign[j] != 0.0 && sign != torque_sign[j] {
                    torque_reversals[j] += 1;
                }
                torque_sign[j] = sign;
            }
            let dist = drive::distribute(&pinv, &xi0, &dir, &preload, &limit, &tau);
            // Internal preload held: lambda never drops faster than the hold's time
            // constant (it rises at once when a motor needs it).
            let decay = (-(every as f64 * dt) / s.preload_hold).exp();
            held_lambda = dist
                .lambda
                .max(held_lambda * decay + dist.lambda * (1.0 - decay));
            let xi = &dist.xi + &xi0 * (held_lambda - dist.lambda);
            saturated += usize::from((0..xi.len()).any(|k| dir[k] * xi[k] > limit[k]));
            for (k, m) in motors.iter().enumerate() {
                applied[k] = m.applied(xi[k]);
                peak = peak.max(xi[k].abs() / limit[k]);
            }
            let (dq, _, _) = s.trajectory.at(t);
            let error = (&q - (DVector::from_vec(q0.clone()) + dq)).amax();
            max_error = max_error.max(error);
        }
        let loads = drive.loads(&p, &v);
        for (i, l) in loads.iter().enumerate() {
            if last_flank[i] != Flank::None && l.flank == Flank::None {
                losses[i] += 1;
            }
            if l.flank != Flank::None {
                if last_loaded[i] != Flank::None && last_loaded[i] != l.flank {
                    reversals[i] += 1;
                }
                last_loaded[i] = l.flank;
            }
            last_flank[i] = l.flank;
        }
        world.reset_torques();
        drive.apply(&mut world, &loads);
        simulation::apply_motor_torques(&mut world, &mech.train, &applied);
        world.step();
    }
    Ok(TrackingRun {
        dt,
        torque_reversals,
        contact_losses: losses,
        force_reversals: reversals,
        max_error,
        saturated,
        peak_torque_fraction: peak,
    })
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
        write!(
            f,
            "the simulation diverged at t = {:.6} s: {}",
            self.time, self.quantity
        )
    }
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
