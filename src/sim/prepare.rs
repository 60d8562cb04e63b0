//! The drive prepared for simulation: the run conditions, the mesh stiffness cap that puts
//! the lowest mesh mode at its multiple of the bandwidth, the time step, and the derived
//! mechanisms (conventional drive, a line removed).

use crate::sim::drive_train::DriveTrain;
use crate::sim::world;
use crate::train;
use crate::train::mechanism::Mechanism;
use nalgebra::Vector3;
use serde::Serialize;
use std::f64::consts::PI;

/// Conditions every run of a mechanism shares.
#[derive(Clone, Debug)]
pub struct Conditions {
    /// Gravity, m/s^2 (world; joint 1 of the shipped arms is vertical).
    pub gravity: Vector3<f64>,
    /// Closed-loop bandwidth of the PD part, Hz: at most the one asked for, and at most
    /// the drive's lowest geometric mesh mode over `mode_margin` (set by [`Prepared::new`]).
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
    /// Faults injected into the plant (the controller is not told).
    pub faults: Faults,
    /// How the plant departs from the controller's model (friction, sensors, latency,
    /// inertia).
    pub plant: crate::sim::Plant,
}

/// Faults injected into the plant, the controller not told: the negative controls that
/// show the verdicts can fail.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Faults {
    /// Transmission line (1-based) whose motor pushes against its rated direction: the
    /// plant applies the negative of what a sound motor would.
    pub reversed_line: Option<usize>,
    /// The null-space preload multiplier held at 0 (`xi = A^+ tau`).
    pub no_preload: bool,
    /// Every mesh's backlash scaled by this (1: as designed).
    pub backlash_scale: f64,
}

impl Default for Faults {
    /// No fault.
    fn default() -> Self {
        Faults {
            reversed_line: None,
            no_preload: false,
            backlash_scale: 1.0,
        }
    }
}

impl Faults {
    /// Whether any fault is injected.
    pub fn any(&self) -> bool {
        *self != Faults::default()
    }
}

impl Default for Conditions {
    /// Gravity 9.81 m/s^2 along -z, bandwidth up to 5 Hz, 5 kHz control, 20 steps per
    /// stiffest period, lowest mesh mode at 20 x bandwidth (10 x is the least allowed; 20 x
    /// halves the compliance error the rigid-model feedforward leaves), 50 ms preload hold.
    fn default() -> Self {
        Conditions {
            gravity: Vector3::new(0.0, 0.0, -9.81),
            bandwidth: 5.0,
            control_period: 2e-4,
            steps_per_period: 20.0,
            mode_margin: 20.0,
            preload_hold: 0.05,
            faults: Faults::default(),
            plant: crate::sim::Plant::ideal(),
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
    let drive = DriveTrain::new(mech, &world::design_positions(mech)).expect("analysed train");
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
    /// Prepare a mechanism: the bandwidth (that asked for, or less so that the lowest
    /// geometric mesh mode is `mode_margin` times it), the softening (only if the lowest
    /// mesh mode is above that) and dt.
    pub fn new(mech: &Mechanism, conditions: &Conditions) -> Prepared {
        let geometric = mesh_modes(mech);
        // A drive whose lowest mesh mode is below mode_margin x the bandwidth asked for
        // gets the bandwidth its meshes allow.
        let conditions = &Conditions {
            bandwidth: conditions
                .bandwidth
                .min(geometric.lowest / conditions.mode_margin),
            ..conditions.clone()
        };
        let target = conditions.mode_margin * conditions.bandwidth;
        let cap = (geometric.lowest > target * (1.0 + 1e-9)).then(|| {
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
        let mut mech = cap.map_or_else(|| mech.clone(), |c| capped(mech, c));
        let simulated = mesh_modes(&mech);
        for m in &mut mech.train.meshes {
            m.backlash *= conditions.faults.backlash_scale;
        }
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
    let a = train::structure_matrix(&mech.arm, &mech.posture, &mech.train).expect("analysed train");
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
