//! How far a command's simulation work has got, for a progress bar: time steps taken
//! against time steps planned, counted process-wide (runs on any thread add to them).
//! Each scenario plans its runs' steps when it starts them ([`plan`]); a command that knows
//! its whole work beforehand (`rbr verify`) plans it at once ([`plan_up_front`]), and the
//! scenarios' own plans are then not counted again. Every step taken counts once.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

static PLANNED: AtomicU64 = AtomicU64::new(0);
static TAKEN: AtomicU64 = AtomicU64::new(0);
static UP_FRONT: AtomicBool = AtomicBool::new(false);

fn add(steps: f64) {
    PLANNED.fetch_add(steps.round().max(0.0) as u64, Ordering::Relaxed);
}

/// A scenario's `steps` time steps, counted unless the command planned up front.
pub fn plan(steps: f64) {
    if !UP_FRONT.load(Ordering::Relaxed) {
        add(steps);
    }
}

/// The whole command's time steps, planned before its first run; later [`plan`] calls
/// are then estimates already counted.
pub fn plan_up_front(steps: f64) {
    add(steps);
    UP_FRONT.store(true, Ordering::Relaxed);
}

/// Steps of a run no plan foresaw (a rerun that depends on a verdict), counted always.
pub fn extend(steps: f64) {
    add(steps);
}

/// Steps planned that a run will not take (it stopped early), counted as taken.
pub fn skip(steps: f64) {
    TAKEN.fetch_add(steps.round().max(0.0) as u64, Ordering::Relaxed);
}

/// Count one time step taken.
pub(super) fn step_taken() {
    TAKEN.fetch_add(1, Ordering::Relaxed);
}

/// Steps taken and steps planned so far.
pub fn steps() -> (u64, u64) {
    (
        TAKEN.load(Ordering::Relaxed),
        PLANNED.load(Ordering::Relaxed),
    )
}
