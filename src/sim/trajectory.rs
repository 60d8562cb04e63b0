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
