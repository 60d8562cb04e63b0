//! rbr: drive-train design of redundant-drive backlash-free (RBR) robotic mechanisms
//! (Chen & Yao, 2000), from structure matrices to gear ratios, gear trains and their
//! verification in simulation.
//!
//! Pipeline stages, one module each: [`structures`] (admissible structure-matrix
//! patterns), [`model`] (model files), [`design`] (signs and gear ratios), [`geartrain`]
//! and [`teeth`] (the gear train laid out on the arm), [`matching`] (the
//! gear-aware inertia match), [`mechanism`] (the URDF with its
//! gear-mesh elements), [`simulation`] and [`drive`] (the mechanism in rapier, meshes with
//! backlash, motors), [`scenario`] (prepared drive, tracking runs, probes), [`verify`]
//! (named scenarios and verdicts), [`report`] (text and JSON output).

pub mod arm;
pub mod design;
pub mod drive;
pub mod error;
pub mod geartrain;
pub mod logs;
pub mod matching;
pub mod mechanism;
pub mod model;
pub mod output;
pub mod report;
pub mod scenario;
pub mod simulation;
pub mod structures;
pub mod teeth;
pub mod verify;
