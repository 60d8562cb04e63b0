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

pub mod contact;
mod controller;
pub mod drive;
pub mod drive_train;
pub mod locked;
pub mod mesh_step;
pub mod plant;
mod prepare;
mod probe;
pub mod progress;
mod tracking;
mod trajectory;
pub mod world;

pub use controller::{Allocation, settling_time};
pub use mesh_step::{MeshScheme, MeshStepper};
pub use plant::Plant;
pub use prepare::{
    Baseline, CONVENTIONAL_FILE, Conditions, Faults, Modes, Prepared, TimeStep, conventional,
    mesh_modes, without_motor,
};
pub use probe::{Hold, Probe, probe, probe_steps};
pub use tracking::{
    Divergence, RigidPreview, RunStats, RunTiming, Sample, Tracker, interrupt, rigid_preview,
    rigid_preview_with, track, track_recorded,
};
pub use trajectory::{LoadCycle, LoadSequence, Sinusoid};
