//! How far a command's simulation work has got, for a progress bar: steps taken against
//! steps planned, counted process-wide (runs on any thread add to them). A scenario plans
//! its runs' steps when it starts them; every step taken counts once.

use std::sync::atomic::{AtomicU64, Ordering};

static PLANNED: AtomicU64 = AtomicU64::new(0);
static TAKEN: AtomicU64 = AtomicU64::new(0);

/// Add `steps` time steps to the work planned.
pub fn plan(steps: f64) {
    PLANNED.fetch_add(steps.round().max(0.0) as u64, Ordering::Relaxed);
}

/// Count one time step taken.
pub(super) fn step_taken() {
    TAKEN.fetch_add(1, Ordering::Relaxed);
}

/// Steps taken and steps planned so far.
pub fn steps() -> (u64, u64) {
    (TAKEN.load(Ordering::Relaxed), PLANNED.load(Ordering::Relaxed))
}
