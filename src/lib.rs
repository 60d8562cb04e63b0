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
