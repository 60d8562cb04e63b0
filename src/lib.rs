//! rbr: drive-train design of redundant-drive backlash-free (RBR) robotic mechanisms
//! (Chen & Yao, 2000), from structure matrices to gear ratios, gear trains and their
//! verification in simulation.
//!
//! # Pipeline
//!
//! Each stage is one module; it reads the artifact of the stage before it (and the
//! settings in [`spec`]) and never a later stage.
//!
//! ```text
//!  stage        input                         output artifact            module
//!  ─────────────────────────────────────────────────────────────────────────────────
//!  arm          URDF                          PrimaryArm, M_p(q) (CRBA)  arm/
//!  model        model file (TOML) + arm       Model                      model/
//!  design       Model                         Design                     design/
//!                 step 1 structure   admissible patterns, ranking     design/structures.rs
//!                 step 2 inner signs  Table 5                          design/signs.rs
//!                 step 3 outer signs  Table 6                          design/signs.rs
//!                 step 4 gear ratios  M_p = A W A^T, solution family   design/family.rs
//!                 step 5 free choice  share ratios, log-centre         design/mod.rs
//!  train        Model + Design                Mechanism                  train/
//!                 step 6 gear train   teeth, layout on the arm         train/teeth.rs, layout/
//!                 graph analysis      structure matrix, M_tot          train/graph.rs, inertia.rs
//!                 gear-aware match    first-stage ratios, all then     train/matching.rs
//!                                     each line alone
//!                 mechanism file      URDF + rbr: elements, out/in     train/mechanism/
//!  sim          Mechanism                     RunStats, Probe            sim/
//!                 force elements      meshes with backlash, motors     sim/drive.rs, drive_train.rs
//!                 rapier world        one multibody, every gear        sim/world.rs
//!                 runs                conditions, controller, tracker  sim/prepare.rs, controller.rs,
//!                                     probes, realistic plant          tracking.rs, probe.rs,
//!                                                                      plant.rs
//!  logs         runs' samples                 MCAP, .rrd, PNG            logs/
//!  verify       Model + Design, or Mechanism  Verification (verdicts)    verify/
//!  cli          every artifact                reports, output folders    cli/, main.rs
//! ```
//!
//! Shared by every stage: [`error`] (input errors naming file, field and fix), [`spec`]
//! (what a model file carries for later stages) and [`parallel`] (jobs on every core).

pub mod arm;
pub mod cli;
pub mod design;
pub mod error;
pub mod logs;
pub mod model;
pub mod sim;
pub mod spec;
pub mod train;
pub mod verify;

/// Run jobs on every core (at most `available_parallelism` threads), results in job order.
pub fn parallel<T: Send, F: FnOnce() -> T + Send>(jobs: Vec<F>) -> Vec<T> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len().max(1));
    let queue = std::sync::Mutex::new(jobs.into_iter().enumerate().collect::<Vec<_>>());
    let results = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let job = queue.lock().expect("queue").pop();
                    let Some((i, job)) = job else { break };
                    let r = job();
                    results.lock().expect("results").push((i, r));
                }
            });
        }
    });
    let mut r = results.into_inner().expect("results");
    r.sort_by_key(|(i, _)| *i);
    r.into_iter().map(|(_, t)| t).collect()
}
