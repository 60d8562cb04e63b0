//! How far the simulated plant departs from the controller's model: friction in the gear
//! train, encoder quantization, latency and an inertia mismatch (`--plant realistic`).

use crate::sim::drive::MeshLoad;
use crate::sim::world::{World, gear_coordinate};
pub use crate::spec::Plant;
use crate::train::mechanism::Mechanism;
use nalgebra::{DVector, Vector3};

/// A gear's bore radius over its smallest pitch radius (shafts are thinner than pinions).
pub const BORE_RATIO: f64 = 0.4;
/// Rate (rad/s) at which a gear bearing's grease drag equals its dry friction under the
/// gear's own weight.
pub const VISCOUS_REFERENCE_RATE: f64 = 100.0;

/// The gear train's friction as torques on a world: per free gear, a Coulomb torque (mesh
/// loss and bearing friction under its mesh forces and weight) and grease drag against its
/// rotation relative to its bearing link, the reaction on that link. The Coulomb part is
/// limited to what stops the gear within one step, so it never drives it backwards.
pub struct Friction {
    /// Per free gear: (gear index, bearing link, coordinate, bore radius m, weight N, axial
    /// inertia kg m^2).
    gears: Vec<(usize, usize, usize, f64, f64, f64)>,
    /// Per mesh: (gear a, wheel radius a, gear b, wheel radius b), radii m.
    meshes: Vec<(usize, f64, usize, f64)>,
}

impl Friction {
    /// The friction elements of a mechanism's train.
    pub fn new(mech: &Mechanism, gravity: &Vector3<f64>) -> Friction {
        let t = &mech.train;
        let gears = (0..t.gears.len())
            .filter_map(|g| {
                let gear = &t.gears[g];
                let c = gear_coordinate(mech, g)?;
                let smallest = gear
                    .wheels
                    .iter()
                    .map(|w| w.pitch_radius())
                    .fold(f64::INFINITY, f64::min);
                Some((
                    g,
                    gear.bearing,
                    c,
                    BORE_RATIO * smallest,
                    gear.mass * gravity.norm(),
                    gear.inertia[2],
                ))
            })
            .collect();
        let meshes = t
            .meshes
            .iter()
            .map(|m| {
                (
                    m.a.0,
                    t.gears[m.a.0].wheels[m.a.1].pitch_radius(),
                    m.b.0,
                    t.gears[m.b.0].wheels[m.b.1].pitch_radius(),
                )
            })
            .collect();
        Friction { gears, meshes }
    }

    /// Add the friction torques for rates `v` and mesh loads to the world (after the
    /// drive's torques, before the step of `dt` s).
    pub fn apply(
        &self,
        plant: &Plant,
        world: &mut World,
        v: &DVector<f64>,
        loads: &[MeshLoad],
        dt: f64,
    ) {
        let gears = world.gears.len();
        // Per gear: Coulomb torque magnitude from the mesh loss and its mesh forces.
        let mut coulomb = vec![0.0; gears];
        let mut force = vec![0.0; gears];
        for (&(a, ra, b, rb), l) in self.meshes.iter().zip(loads) {
            let f = l.force.abs();
            coulomb[a] += 0.5 * plant.mesh_loss * f * ra;
            coulomb[b] += 0.5 * plant.mesh_loss * f * rb;
            force[a] += f;
            force[b] += f;
        }
        for &(g, bearing, c, bore, weight, inertia) in &self.gears {
            let w = v[c];
            let dry = plant.bearing_friction * bore;
            let c_g = coulomb[g] + dry * (force[g] + weight);
            let viscous = if plant.bearing_viscous {
                dry * weight / VISCOUS_REFERENCE_RATE
            } else {
                0.0
            };
            let stop = inertia * w.abs() / dt;
            let torque = -w.signum() * c_g.min(stop) - viscous * w;
            let body = world.gears[g];
            let axis = world.body_axis(body, &Vector3::z()) * torque;
            world.add_torque(body, &axis);
            let link = world.links[bearing];
            world.add_torque(link, &(-axis));
        }
    }
}
