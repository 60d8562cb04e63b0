//! The locked-input test of a drive as a sequence of static equilibria: every rotor held
//! where the drive's preload puts it (a conventional drive has none: its meshes centred in
//! their bands), an external torque on the joints, and at each torque level the mesh
//! contact problem solved for every other coordinate, joints and idlers alike.
//!
//! A static equilibrium minimizes the meshes' elastic energy less the load's work,
//! `U(p) = sum_m E_m(g_m . p - offset_m) - Q . p` over the free coordinates, with
//! `E_m(delta) = c_m (|delta| - b_m/2)^2 / 2` outside the band and 0 inside: convex and
//! piecewise quadratic. Inside a band the energy is flat, so an equilibrium is not unique
//! there; the quasi-static path takes the one nearest the last (a slow load moves nothing
//! it need not), found by adding `eps |p - p_last|^2 / 2` with `eps` far below every
//! stiffness ([`PROXIMAL`]). That is what makes the curve of a drive with play a
//! hysteresis loop. Gravity is not part of the test: as on a test bench, the drive carries
//! the test torque alone (the arm's weight taken off it); the posture gives the geometry.

use super::{Allocation, Conditions};
use crate::sim::drive::MeshElement;
use crate::sim::drive_train::{self, DriveTrain};
use crate::sim::world::{self, gear_coordinate};
use crate::train::mechanism::Mechanism;
use nalgebra::{DMatrix, DVector};

/// The proximal weight relative to the largest diagonal of the drive's stiffness matrix
/// (every mesh in contact): small enough that it moves a loaded equilibrium by a fraction
/// of about 1e-9 times the stiffness ratio between coordinates (1e-5 at a ratio of 1e4),
/// large enough to keep the Newton matrix factorizable in f64.
pub const PROXIMAL: f64 = 1e-9;

/// Newton iterations allowed per torque level: a piecewise quadratic converges in as many
/// as the contact set takes to settle, a handful per level in practice.
const MAX_ITERATIONS: usize = 200;

/// A drive with its rotors locked, at the equilibrium of the last load applied.
#[derive(Clone, Debug)]
pub struct LockedDrive {
    /// Per mesh: displacement map `g` (m/rad over the generalized coordinates) and offset (m).
    maps: Vec<(DVector<f64>, f64)>,
    elements: Vec<MeshElement>,
    /// Generalized coordinates that move (joints, idlers, every gear but the rotors).
    free: Vec<usize>,
    /// Generalized coordinates of the locked rotors, in motor order.
    rotors: Vec<usize>,
    /// The present equilibrium, generalized positions (rad).
    p: DVector<f64>,
    /// The rotors' locked state: the start of the test.
    start: DVector<f64>,
    eps: f64,
    /// The largest diagonal of the meshes' stiffness matrix over the free coordinates, N m/rad.
    stiffest: f64,
    n: usize,
}

/// A locked-input equilibrium that was not found.
#[derive(Clone, Debug, PartialEq)]
pub struct NoEquilibrium {
    /// Why.
    pub reason: String,
}

impl std::fmt::Display for NoEquilibrium {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.reason)
    }
}

impl LockedDrive {
    /// The drive of `mech` with its rotors locked at rest at the design posture: an RBR
    /// drive (`Allocation::Redundant`) where its motors put them holding no joint torque
    /// at their preload (as its controller distributes, faults included: none under
    /// `no-preload`), every mesh at its static deflection; a conventional drive with every
    /// mesh centred in its band.
    pub fn new(mech: &Mechanism, allocation: Allocation, c: &Conditions) -> LockedDrive {
        let n = mech.arm.dof();
        let p0 = world::design_positions(mech);
        let mut controller = super::controller::Controller::new(mech, allocation, c);
        let xi = controller.distribute(
            mech,
            &DVector::zeros(n),
            &vec![0.0; mech.train.gears.len()],
            0.0,
            c.preload_hold,
        );
        // No motor torque (a conventional drive, or no preload): every mesh centred.
        let start = if xi.iter().all(|&x| x == 0.0) {
            p0.clone()
        } else {
            &p0 + drive_train::preload_displacement(
                mech,
                &drive_train::static_mesh_forces(mech, xi.as_slice()),
            )
        };
        let drive = DriveTrain::new(mech, &p0).expect("analysed train");
        let maps: Vec<(DVector<f64>, f64)> = drive
            .displacement_maps()
            .map(|(g, offset, _)| (g.clone(), offset))
            .collect();
        let elements: Vec<MeshElement> = drive.elements().copied().collect();
        let rotors: Vec<usize> = mech
            .train
            .motors
            .iter()
            .map(|m| gear_coordinate(mech, m.rotor).expect("rotors turn"))
            .collect();
        let free: Vec<usize> = (0..p0.len()).filter(|i| !rotors.contains(i)).collect();
        let stiffest = free
            .iter()
            .map(|&i| {
                maps.iter()
                    .zip(&elements)
                    .map(|((g, _), e)| e.stiffness * g[i] * g[i])
                    .sum::<f64>()
            })
            .fold(0.0, f64::max);
        LockedDrive {
            maps,
            elements,
            free,
            rotors,
            p: start.clone(),
            start,
            eps: PROXIMAL * stiffest,
            stiffest,
            n,
        }
    }

    /// The present equilibrium's generalized positions (rad).
    pub fn positions(&self) -> &DVector<f64> {
        &self.p
    }

    /// Joint angles less the design posture's at the present equilibrium, rad.
    pub fn joint_deflection(&self, j: usize) -> f64 {
        self.p[j] - self.start[j]
    }

    /// Mesh displacements (m) and forces (N) at the present equilibrium.
    pub fn mesh_states(&self) -> Vec<(f64, f64)> {
        self.maps
            .iter()
            .zip(&self.elements)
            .map(|((g, offset), e)| {
                let delta = g.dot(&self.p) - offset;
                (delta, e.force(delta, 0.0))
            })
            .collect()
    }

    /// Every mesh's load (displacement, force, flank, torques) at the present equilibrium.
    pub fn mesh_loads(&self) -> Vec<crate::sim::drive::MeshLoad> {
        self.mesh_states()
            .iter()
            .zip(&self.elements)
            .map(|(&(delta, force), e)| e.load_with_force(delta, force))
            .collect()
    }

    /// The torque (N m) each lock holds its rotor with, in motor order: the meshes'
    /// generalized forces on the rotors, balanced.
    pub fn lock_torques(&self) -> Vec<f64> {
        let states = self.mesh_states();
        self.rotors
            .iter()
            .map(|&r| {
                self.maps
                    .iter()
                    .zip(&states)
                    .map(|((g, _), (_, f))| f * g[r])
                    .sum()
            })
            .collect()
    }

    /// Move to the equilibrium under external generalized forces `load` (N m, joints
    /// first; zero on gears), from the present one (the quasi-static path). Converged
    /// when every free coordinate's residual is below `tolerance` (N m). Returns the
    /// Newton iterations taken.
    pub fn settle(&mut self, load: &DVector<f64>, tolerance: f64) -> Result<usize, NoEquilibrium> {
        let last = self.p.clone();
        let size = self.free.len();
        // The residual on the free coordinates at p, and the scale of the terms it sums
        // (what round-off leaves of it: 1e-12 of that).
        let residual = |p: &DVector<f64>| -> (DVector<f64>, f64) {
            let mut r = DVector::zeros(size);
            let mut scale: f64 = 0.0;
            for ((g, offset), e) in self.maps.iter().zip(&self.elements) {
                let force = e.force(g.dot(p) - offset, 0.0);
                if force != 0.0 {
                    for (row, &i) in self.free.iter().enumerate() {
                        r[row] += force * g[i];
                        scale = scale.max((force * g[i]).abs());
                    }
                }
            }
            for (row, &i) in self.free.iter().enumerate() {
                r[row] += self.eps * (p[i] - last[i]) - load[i];
            }
            (r, scale)
        };
        for iteration in 0..MAX_ITERATIONS {
            let (gradient, scale) = residual(&self.p);
            if gradient.amax() <= tolerance.max(1e-12 * scale) {
                return Ok(iteration);
            }
            let mut hessian = DMatrix::identity(size, size) * self.eps;
            for ((g, offset), e) in self.maps.iter().zip(&self.elements) {
                if e.force(g.dot(&self.p) - offset, 0.0) != 0.0 {
                    let gf = DVector::from_iterator(size, self.free.iter().map(|&i| g[i]));
                    hessian.ger(e.stiffness, &gf, &gf, 1.0);
                }
            }
            let step = hessian
                .cholesky()
                .ok_or_else(|| NoEquilibrium {
                    reason: "the locked drive's stiffness matrix is not positive definite".into(),
                })?
                .solve(&(-&gradient));
            // Exact line search on the convex, piecewise quadratic objective: its slope
            // along the step, `residual . step`, rises through zero once; by the slope's
            // sign (not the objective's values, which round-off swamps near the solution).
            let at = |t: f64| {
                let mut trial = self.p.clone();
                for (row, &i) in self.free.iter().enumerate() {
                    trial[i] += t * step[row];
                }
                trial
            };
            let slope = |t: f64| residual(&at(t)).0.dot(&step);
            let t = if slope(1.0) <= 0.0 {
                1.0
            } else {
                let (mut lo, mut hi) = (0.0, 1.0);
                for _ in 0..40 {
                    let mid = 0.5 * (lo + hi);
                    if slope(mid) <= 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                0.5 * (lo + hi)
            };
            self.p = at(t);
        }
        let (gradient, scale) = residual(&self.p);
        Err(NoEquilibrium {
            reason: format!(
                "no locked-input equilibrium within {MAX_ITERATIONS} Newton iterations (residual {:.3e} N m, above {:.3e} N m)",
                gradient.amax(),
                tolerance.max(1e-12 * scale)
            ),
        })
    }

    /// Return to the test's start (the rotors' locked state, no load).
    pub fn reset(&mut self) {
        self.p = self.start.clone();
    }

    /// The torque (N m) on joint j at which the first mesh loaded at the start unloads,
    /// in either direction, from the linear response of the start's contact set (exact:
    /// the equilibrium is linear in the torque until a mesh leaves the set). 0 if a mesh
    /// is unloaded at the start or the loaded meshes leave the joint free; None if no
    /// mesh's force changes with the torque.
    pub fn preload_capacity(&self, j: usize) -> Option<f64> {
        let size = self.free.len();
        let at_start = LockedDrive {
            p: self.start.clone(),
            ..self.clone()
        };
        let states = at_start.mesh_states();
        if states.iter().any(|(_, f)| *f == 0.0) {
            return Some(0.0);
        }
        let mut k = DMatrix::zeros(size, size);
        let free_part =
            |g: &DVector<f64>| DVector::from_iterator(size, self.free.iter().map(|&i| g[i]));
        for ((g, _), e) in self.maps.iter().zip(&self.elements) {
            let gf = free_part(g);
            k.ger(e.stiffness, &gf, &gf, 1.0);
        }
        let mut unit = DVector::zeros(size);
        let row = self.free.iter().position(|&i| i == j).expect("joints move");
        unit[row] = 1.0;
        let Some(response) = k.cholesky().map(|c| c.solve(&unit)) else {
            return Some(0.0);
        };
        let mut first = None::<f64>;
        for (((g, _), e), (_, f)) in self.maps.iter().zip(&self.elements).zip(&states) {
            let rate = e.stiffness * free_part(g).dot(&response);
            if rate != 0.0 {
                let t = (f / rate).abs();
                first = Some(first.map_or(t, |x| x.min(t)));
            }
        }
        first
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.n
    }
}

/// Stiffness of the rotors' locks in [`dynamic_ramp`] relative to the stiffest free coordinate's
/// own (the largest diagonal of the meshes' stiffness matrix): a lock that gives way by a
/// thousandth of what the meshes do.
pub const LOCK_STIFFNESS: f64 = 1e3;

/// The locked-input test as a dynamic run in rapier, to check the static equilibria
/// against: the world at the design posture without gravity, every rotor held at its
/// locked angle by a stiff implicit spring ([`LOCK_STIFFNESS`]), the meshes stepped as in
/// every run, the cycle's torque on its joint; no controller. Returns the joint's
/// deflection (rad) at every step, with the cycle position (quarters).
pub fn dynamic_ramp(
    p: &super::Prepared,
    allocation: Allocation,
    cycle: &super::LoadCycle,
) -> Result<Vec<(f64, f64)>, super::Divergence> {
    let mech = &p.mech;
    let locked = LockedDrive::new(mech, allocation, &p.conditions);
    let p0 = world::design_positions(mech);
    let mut w = world::World::new(mech, &mech.posture, nalgebra::Vector3::zeros(), p.dt, 1);
    w.displace(&(&locked.start - &p0));
    let stiffness = LOCK_STIFFNESS * locked.stiffest;
    let rest: Vec<f64> = locked.rotors.iter().map(|&r| locked.start[r]).collect();
    w.hold_coordinates(&locked.rotors, &vec![stiffness; rest.len()], &rest);
    w.factor_mass();
    let drive = DriveTrain::new(mech, &p0).expect("analysed train");
    let mut stepper = super::MeshStepper::new(p.conditions.mesh_scheme);
    let steps = (cycle.duration() / p.dt).round() as usize;
    let mut out = Vec::with_capacity(steps);
    for step in 0..steps {
        let t = step as f64 * p.dt;
        let (pos, vel) = (w.positions(), w.velocities());
        out.push((
            t / cycle.segment,
            pos[cycle.joint] - locked.start[cycle.joint],
        ));
        w.reset_torques();
        w.add_joint_torque(cycle.joint, cycle.torque(t + p.dt / 2.0));
        let loads = stepper
            .loads(&drive, &w, &pos, &vel, p.dt)
            .map_err(|e| super::Divergence::contact(t, &e))?;
        stepper.step(&drive, &mut w, &loads);
    }
    Ok(out)
}
