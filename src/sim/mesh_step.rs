//! How the mesh forces enter a rapier step.
//!
//! rapier integrates the multibody semi-implicitly (`v' = v + dt a`, `p' = p + dt v'`),
//! with `a` from the forces applied for the step. Explicit mesh forces (from the state at
//! the step's start) are stable only for dt well below the stiffest mesh period; the
//! implicit scheme gives each mesh the force a linearly implicit step would
//! ([`DriveTrain::implicit_loads`]), so dt is set by accuracy, not by the stiffest mode.
//!
//! The velocity the step would give without mesh forces, `v_free = v + dt a_free`, comes
//! from rapier's own last step: `a_free = a_last + M^-1 (F - F_last)`, `a_last` its
//! generalized accelerations, `F_last` the generalized forces applied for it (meshes
//! included) and `F` those applied for this one so far (motors, friction, holding springs).
//! What the step adds beyond the applied forces (gravity, Coriolis, joint damping) is
//! thereby taken from the last step, one step old.

use crate::sim::contact::ContactFailure;
use crate::sim::drive::{Flank, MeshLoad};
use crate::sim::drive_train::{DriveTrain, ImplicitWeights, MeshWeights};
use crate::sim::world::World;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// How mesh forces are integrated.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub enum MeshScheme {
    /// From the state at the step's start (the reference: dt a fraction of the stiffest
    /// mesh period).
    Explicit,
    /// Linearly implicit in each mesh's stiffness and damping.
    Implicit(ImplicitWeights),
}

impl MeshScheme {
    /// The implicit scheme used by runs: each mesh's numerical dashpot at most a tenth of
    /// its physical damping ([`ImplicitWeights`] states the requirement and the weights
    /// that follow from it).
    pub fn implicit() -> MeshScheme {
        MeshScheme::Implicit(ImplicitWeights {
            numerical_damping: 0.1,
        })
    }
}

/// Steps a world with its drive train under a [`MeshScheme`], carrying from step to step
/// what the implicit scheme needs.
#[derive(Clone, Debug)]
pub struct MeshStepper {
    /// The scheme.
    pub scheme: MeshScheme,
    /// rapier's generalized accelerations of the last step (rad/s^2) and the generalized
    /// forces applied for it (N m).
    last: Option<(DVector<f64>, DVector<f64>)>,
    /// The loaded flanks of the last step's contact problem (two per mesh: +, -), where the
    /// next one starts pivoting.
    basis: Vec<bool>,
    /// Each mesh's weights at the step (derived at the first step).
    weights: Vec<MeshWeights>,
    /// Each mesh's consecutive loaded steps on its present flank (saturating; a mesh loaded
    /// at the start counts as in a lasting contact).
    age: Vec<u32>,
    /// The implicit step's end-of-step velocities from its contact problem (rad/s).
    predicted: Option<DVector<f64>>,
    /// The flank each mesh was loaded on in the last step.
    flank: Vec<Flank>,
}

impl MeshStepper {
    /// A stepper starting at rest (the first step's free acceleration is gravity's).
    pub fn new(scheme: MeshScheme) -> MeshStepper {
        MeshStepper {
            scheme,
            last: None,
            basis: Vec::new(),
            weights: Vec::new(),
            age: Vec::new(),
            flank: Vec::new(),
            predicted: None,
        }
    }

    /// The mesh loads for the step of `dt` s about to be taken from positions `p` and
    /// velocities `v`, every other force of the step already applied to `world`; an error
    /// if the implicit step's contact problem could not be solved.
    pub fn loads(
        &mut self,
        drive: &DriveTrain,
        world: &World,
        p: &DVector<f64>,
        v: &DVector<f64>,
        dt: f64,
    ) -> Result<Vec<MeshLoad>, ContactFailure> {
        let MeshScheme::Implicit(weights) = self.scheme else {
            return Ok(drive.loads(p, v));
        };
        // From rest (no last step), the free acceleration is gravity's and the forces'.
        let mut change = world.applied_forces(self.last.is_none());
        if let Some((_, f_last)) = &self.last {
            change -= f_last;
        }
        let mut x = DMatrix::from_column_slice(v.len(), 1, change.as_slice());
        world.solve_mass(&mut x);
        let mut a_free = x.column(0).into_owned();
        if let Some((a_last, _)) = &self.last {
            a_free += a_last;
        }
        let v_free = v + a_free * dt;
        if self.weights.is_empty() {
            self.weights = drive.elements().map(|e| weights.of_mesh(e, dt)).collect();
            self.age = vec![u32::MAX; self.weights.len()];
        }
        let eps: Vec<f64> = self
            .weights
            .iter()
            .zip(&self.age)
            .map(|(w, &age)| {
                if age < w.impact_steps {
                    w.impact
                } else {
                    w.lasting
                }
            })
            .collect();
        let (loads, v_end) =
            drive.implicit_loads(world, p, v, &v_free, dt, &eps, &mut self.basis)?;
        self.predicted = Some(v_end);
        Ok(loads)
    }

    /// Apply the mesh loads and the rate correction ([`World::correct_rates`]) and take
    /// the step. The correction takes the rates half a step on: the implicit step's from
    /// its contact problem's end-of-step velocities, `(v' - v)/2` (an impact within the
    /// step included); the explicit step's from the last step's acceleration, `a dt/2` (its
    /// step resolves every mesh mode).
    pub fn step(&mut self, drive: &DriveTrain, world: &mut World, loads: &[MeshLoad]) {
        super::progress::step_taken();
        let (p, v) = (world.positions(), world.velocities());
        let dv_half = match self.predicted.take() {
            Some(v_end) => (v_end - &v) / 2.0,
            None => world.accelerations() * (world.dt() / 2.0),
        };
        world.correct_rates(&p, &v, &dv_half);
        drive.apply(world, loads);
        if !self.age.is_empty() {
            if self.flank.is_empty() {
                self.flank = loads.iter().map(|l| l.flank).collect();
            }
            for ((age, flank), l) in self.age.iter_mut().zip(&mut self.flank).zip(loads) {
                *age = if l.flank == Flank::None || l.flank != *flank {
                    u32::from(l.flank != Flank::None)
                } else {
                    age.saturating_add(1)
                };
                *flank = l.flank;
            }
        }
        if matches!(self.scheme, MeshScheme::Implicit(_)) {
            let applied = world.applied_forces(false);
            world.step();
            self.last = Some((world.accelerations(), applied));
        } else {
            world.step();
        }
    }
}

/// What the implicit step damps, at the design posture with every mesh in contact (lasting
/// contacts' weights), beside the physical damping: [`ImplicitWeights`]' requirement 1 as
/// the run sees it.
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct StepDamping {
    /// The lowest mesh mode, Hz.
    pub lowest_mode_hz: f64,
    /// Its physical damping ratio (modal: `phi^T C phi / (2 omega)`, phi mass-normalized).
    pub lowest_mode_physical: f64,
    /// Its numerical damping ratio: from the scheme's amplification factor at that mode,
    /// with the mode's stiffness-weighted `theta - beta`.
    pub lowest_mode_numerical: f64,
    /// The highest frequency the step resolves, `1 / (20 dt)`, Hz.
    pub resolved_limit_hz: f64,
    /// The numerical damping ratio of a mode there, with the largest `theta - beta` of a
    /// lasting contact.
    pub resolved_limit_numerical: f64,
    /// The smallest physical damping ratio of a mesh mode below the limit (None: no mesh
    /// mode is resolved).
    pub resolved_physical_min: Option<f64>,
    /// The largest numerical over physical damping ratio of a physically damped mesh mode
    /// below the limit (the requirement: at most the scheme's `numerical_damping`; None if
    /// there is none).
    pub resolved_worst_fraction: Option<f64>,
    /// Mesh modes below the limit.
    pub resolved_modes: usize,
    /// The meshes' restitution in an impact under the contact law (smallest, largest).
    pub restitution: (f64, f64),
    /// `theta - beta` of impacts (smallest, largest).
    pub impact_weights: (f64, f64),
    /// `theta - beta` of lasting contacts (smallest, largest).
    pub lasting_weights: (f64, f64),
}

/// What the implicit scheme `weights` damps on a mechanism's drive at step `dt` (s).
pub fn step_damping(
    mech: &crate::train::mechanism::Mechanism,
    drive: &DriveTrain,
    weights: &ImplicitWeights,
    dt: f64,
) -> StepDamping {
    use crate::sim::drive_train::{amplification, damping_ratio_of};
    let per_mesh: Vec<MeshWeights> = drive.elements().map(|e| weights.of_mesh(e, dt)).collect();
    let range = |x: &mut dyn Iterator<Item = f64>| {
        x.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
    };
    let lasting: Vec<f64> = per_mesh.iter().map(|w| w.lasting).collect();
    let numerical = |omega: f64, eps: f64| {
        let (magnitude, phase) =
            amplification(omega, 0.0, dt, (1.0 + eps) / 2.0, (1.0 - eps) / 2.0);
        damping_ratio_of(magnitude, phase)
    };
    let limit = 1.0 / (20.0 * dt);
    let n = mech.arm.dof();
    let modes: Vec<(f64, f64, f64)> = drive
        .modes(mech, &mech.posture, &lasting)
        .into_iter()
        .skip(n)
        .map(|m| (m.omega, m.physical_damping, numerical(m.omega, m.weight)))
        .collect();
    let (lowest, physical, num) = modes.first().copied().unwrap_or((0.0, 0.0, 0.0));
    let resolved: Vec<&(f64, f64, f64)> = modes
        .iter()
        .filter(|m| m.0 / (2.0 * std::f64::consts::PI) < limit)
        .collect();
    let max_lasting = lasting.iter().copied().fold(0.0, f64::max);
    StepDamping {
        lowest_mode_hz: lowest / (2.0 * std::f64::consts::PI),
        lowest_mode_physical: physical,
        lowest_mode_numerical: num,
        resolved_limit_hz: limit,
        resolved_limit_numerical: numerical(2.0 * std::f64::consts::PI * limit, max_lasting),
        resolved_physical_min: resolved.iter().map(|m| m.1).reduce(f64::min),
        resolved_worst_fraction: resolved
            .iter()
            .filter(|m| m.1 > 0.0)
            .map(|m| m.2 / m.1)
            .reduce(f64::max),
        resolved_modes: resolved.len(),
        restitution: range(&mut drive.elements().map(|e| e.restitution())),
        impact_weights: range(&mut per_mesh.iter().map(|w| w.impact)),
        lasting_weights: range(&mut lasting.iter().copied()),
    }
}
