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

use crate::sim::drive::MeshLoad;
use crate::sim::drive_train::{DriveTrain, ImplicitWeights};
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
    /// The implicit scheme used by runs: theta 0.62, beta 0.38. A linear mesh oscillator's
    /// amplitude then shrinks per step by `sqrt((1 + beta H) / (1 + theta H))`,
    /// `H = (omega dt)^2`: a resolved mode (H small) gets a numerical damping ratio of
    /// about `0.12 omega dt` (0.013 for a 167 Hz mode at 100 us), an unresolved one loses at
    /// most 22 % of its amplitude per step. Chosen by `tests/implicit.rs` on the paper's
    /// train at dt 100 us against the explicit scheme at 1 us: (0.65, 0.35) damps a
    /// ~600 Hz force ripple 1.09 % of its mesh's peak off (bound 1 %); (0.6, 0.4) makes a
    /// rattling line's impacts too elastic (44 band crossings against 59, bound 25 %);
    /// (0.62, 0.38) gives 0.95 % and 46. (0.8, 0.2) and backward Euler (1, 0) make
    /// impacts ever less elastic and joint errors 5-8 % off; (0.25, 0.25) goes unstable.
    pub fn implicit() -> MeshScheme {
        MeshScheme::Implicit(ImplicitWeights {
            theta: 0.62,
            beta: 0.38,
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
}

impl MeshStepper {
    /// A stepper starting at rest (the first step's free acceleration is gravity's).
    pub fn new(scheme: MeshScheme) -> MeshStepper {
        MeshStepper { scheme, last: None }
    }

    /// The mesh loads for the step of `dt` s about to be taken from positions `p` and
    /// velocities `v`, every other force of the step already applied to `world`.
    pub fn loads(
        &self,
        drive: &DriveTrain,
        world: &World,
        p: &DVector<f64>,
        v: &DVector<f64>,
        dt: f64,
    ) -> Vec<MeshLoad> {
        let MeshScheme::Implicit(weights) = self.scheme else {
            return drive.loads(p, v);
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
        drive.implicit_loads(world, p, v, &v_free, dt, weights)
    }

    /// Apply the mesh loads and take the step.
    pub fn step(&mut self, drive: &DriveTrain, world: &mut World, loads: &[MeshLoad]) {
        super::progress::step_taken();
        drive.apply(world, loads);
        if matches!(self.scheme, MeshScheme::Implicit(_)) {
            let applied = world.applied_forces(false);
            world.step();
            self.last = Some((world.accelerations(), applied));
        } else {
            world.step();
        }
    }
}
