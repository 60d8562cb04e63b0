//! Force elements of the drive train, independent of the physics engine: the gear mesh
//! with backlash (elastic, damped, never pulling: Modelica's ElastoBacklash), the
//! unidirectional motor, and the torque distribution over n+1 motors by the signed null
//! vector with the smallest preload-respecting multiplier.
//!
//! Mesh sign conventions: `alpha_a`, `alpha_b` are the rotations (rad) of the two gears
//! relative to the carrier about their own axes; the rigid mesh keeps
//! `alpha_b = ratio * alpha_a`. The mesh displacement along the line of action, on gear b's
//! pitch circle (m), is `delta = r_b (alpha_b - ratio alpha_a)`; positive delta closes the
//! backlash on the `+` flank.

use serde::Serialize;

pub use crate::design::allocation::{Distribution, distribute};

/// Which flank of the teeth carries the load.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub enum Flank {
    /// `delta > b/2`.
    Positive,
    /// Inside the backlash band: no contact.
    None,
    /// `delta < -b/2`.
    Negative,
}

/// A mesh as a force element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshElement {
    /// Kinematic ratio of the rigid mesh (rate of b over rate of a, relative to the carrier).
    pub ratio: f64,
    /// Pitch radius of gear b's wheel, m.
    pub radius_b: f64,
    /// Total backlash b on the pitch circle, m (the band is |delta| <= b/2).
    pub backlash: f64,
    /// Stiffness along the line of action, N/m.
    pub stiffness: f64,
    /// Damping along the line of action, N s/m.
    pub damping: f64,
}

/// The state and load of a mesh at one instant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct MeshLoad {
    /// Displacement along the line of action, m.
    pub delta: f64,
    /// Contact force along the line of action, N (sign = flank; zero in the band).
    pub force: f64,
    /// Loaded flank.
    pub flank: Flank,
    /// Torque on gear a about its axis, N m.
    pub torque_a: f64,
    /// Torque on gear b about its axis, N m.
    pub torque_b: f64,
}

impl MeshElement {
    /// Displacement (m) from the gears' rotations relative to the carrier (rad).
    pub fn displacement(&self, alpha_a: f64, alpha_b: f64) -> f64 {
        self.radius_b * (alpha_b - self.ratio * alpha_a)
    }

    /// Load for rotations (rad) and rates (rad/s) relative to the carrier. The elastic force
    /// `c (delta -/+ b/2)` acts outside the band; damping `d ddelta/dt` is limited to the
    /// elastic force's magnitude, so the contact never pulls and the force is continuous
    /// where contact begins. Torques follow from virtual work (`tau = -f ddelta/dalpha`);
    /// the carrier takes `-(tau_a u_a + tau_b u_b)`, so the element exerts no net torque.
    pub fn load(&self, alpha_a: f64, alpha_b: f64, rate_a: f64, rate_b: f64) -> MeshLoad {
        let delta = self.displacement(alpha_a, alpha_b);
        let rate = self.displacement(rate_a, rate_b);
        let half = self.backlash / 2.0;
        let (elastic, flank) = if delta > half {
            (self.stiffness * (delta - half), Flank::Positive)
        } else if delta < -half {
            (self.stiffness * (delta + half), Flank::Negative)
        } else {
            (0.0, Flank::None)
        };
        let damping = (self.damping * rate).clamp(-elastic.abs(), elastic.abs());
        let force = elastic + damping;
        MeshLoad {
            delta,
            force,
            flank,
            torque_a: force * self.radius_b * self.ratio,
            torque_b: -force * self.radius_b,
        }
    }

    /// Potential energy of the elastic part, J.
    pub fn energy(&self, alpha_a: f64, alpha_b: f64) -> f64 {
        let delta = self.displacement(alpha_a, alpha_b);
        let over = (delta.abs() - self.backlash / 2.0).max(0.0);
        0.5 * self.stiffness * over * over
    }
}

/// A unidirectional drive: it applies only `direction * clamp(direction * command, 0,
/// torque_max)`; a bidirectional one clamps to `[-torque_max, torque_max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorElement {
    /// +1 or -1.
    pub direction: f64,
    /// N m.
    pub torque_max: f64,
    /// One-way (RBR) or two-way (conventional).
    pub unidirectional: bool,
    /// An injected fault: the motor pushes against its rated direction (it applies the
    /// negative of what a sound one would).
    pub reversed: bool,
}

impl MotorElement {
    /// Torque applied for a command (N m on the rotor about its axis, stator reacting).
    pub fn applied(&self, command: f64) -> f64 {
        let sound = if self.unidirectional {
            self.direction * (self.direction * command).clamp(0.0, self.torque_max)
        } else {
            command.clamp(-self.torque_max, self.torque_max)
        };
        if self.reversed { -sound } else { sound }
    }

    /// The motors of a mechanism's train as the plant has them under `faults`.
    pub fn of_train(
        train: &crate::train::GearTrain,
        unidirectional: bool,
        faults: &crate::sim::Faults,
    ) -> Vec<MotorElement> {
        train
            .motors
            .iter()
            .map(|m| MotorElement {
                direction: f64::from(m.direction),
                torque_max: m.torque_max,
                unidirectional,
                reversed: faults.reversed_line == Some(m.line),
            })
            .collect()
    }
}
