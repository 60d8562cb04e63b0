//! Reference trajectories of the tracking runs.

use nalgebra::DVector;
use serde::Serialize;
use std::f64::consts::PI;

/// A smooth trajectory about the design posture, starting at rest:
/// `q_j(t) = q*_j + a_j h(t) sin(2 pi f_j t)`, `h` a quintic ramp from 0 to 1 over `ramp` s.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct Sinusoid {
    /// Amplitudes, rad.
    pub amplitude: Vec<f64>,
    /// Frequencies, Hz.
    pub frequency: Vec<f64>,
    /// Ramp-in time, s.
    pub ramp: f64,
}

impl Sinusoid {
    /// No motion: hold the design posture.
    pub fn hold(n: usize) -> Self {
        Sinusoid {
            amplitude: vec![0.0; n],
            frequency: vec![1.0; n],
            ramp: 0.0,
        }
    }

    /// Offset from the design posture (rad), rate and acceleration at time t (s).
    pub fn at(&self, t: f64) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
        let (h, h1, h2) = if t >= self.ramp {
            (1.0, 0.0, 0.0)
        } else {
            // At rest before the start.
            let x = (t / self.ramp).max(0.0);
            let r = self.ramp;
            (
                x * x * x * (10.0 - 15.0 * x + 6.0 * x * x),
                30.0 * x * x * (1.0 - x) * (1.0 - x) / r,
                60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (r * r),
            )
        };
        let n = self.amplitude.len();
        let mut q = DVector::zeros(n);
        let mut v = DVector::zeros(n);
        let mut a = DVector::zeros(n);
        for j in 0..n {
            let w = 2.0 * PI * self.frequency[j];
            let (s, c) = (w * t).sin_cos();
            let amp = self.amplitude[j];
            q[j] = amp * h * s;
            v[j] = amp * (h1 * s + h * w * c);
            a[j] = amp * (h2 * s + 2.0 * h1 * w * c - h * w * w * s);
        }
        (q, v, a)
    }
}

/// The load cycle of a lost-motion test: an external torque on one joint ramped linearly
/// `0 -> +T -> 0 -> -T -> 0`, each quarter lasting `segment` s, then a tail up to
/// [`LoadCycle::TAIL`] T and back to 0 at the same rate. The tail passes `+3 %` of T once
/// more on a branch coming from `-T`, so that every figure of the curve is read on a
/// branch the ramp has been driving for a while (not from the cycle's start at rest).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct LoadCycle {
    /// Joint (index) the torque acts on.
    pub joint: usize,
    /// Peak torque T, N m.
    pub peak: f64,
    /// Duration of each quarter (0 to T, T to 0, ...), s.
    pub segment: f64,
}

impl LoadCycle {
    /// The tail after the last return to zero, as a fraction of T.
    pub const TAIL: f64 = 0.05;

    /// Length of the cycle in quarters.
    pub fn quarters() -> f64 {
        4.0 + 2.0 * Self::TAIL
    }

    /// Duration of the whole cycle, s.
    pub fn duration(&self) -> f64 {
        Self::quarters() * self.segment
    }

    /// The torque as a fraction of T at cycle position `s` (quarters from the start).
    pub fn level(s: f64) -> f64 {
        if s <= 1.0 {
            s.max(0.0)
        } else if s <= 3.0 {
            2.0 - s
        } else if s <= 4.0 + Self::TAIL {
            s - 4.0
        } else {
            (4.0 + 2.0 * Self::TAIL - s).max(0.0)
        }
    }

    /// The torque (N m) at time t (s) from the cycle's start.
    pub fn torque(&self, t: f64) -> f64 {
        self.peak * Self::level(t / self.segment)
    }
}

/// Load cycles on the joints in turn, each starting where the one before ends.
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct LoadSequence {
    /// The cycles, in the order they run.
    pub cycles: Vec<LoadCycle>,
}

impl LoadSequence {
    /// When cycle k starts, s.
    pub fn start(&self, k: usize) -> f64 {
        self.cycles[..k].iter().map(LoadCycle::duration).sum()
    }

    /// Duration of every cycle, s.
    pub fn duration(&self) -> f64 {
        self.start(self.cycles.len())
    }

    /// The joint loaded at time t (s) and its torque (N m); None after the last cycle.
    pub fn torque(&self, t: f64) -> Option<(usize, f64)> {
        let mut start = 0.0;
        for c in &self.cycles {
            if t < start + c.duration() {
                return Some((c.joint, c.torque(t - start)));
            }
            start += c.duration();
        }
        None
    }
}
