//! `--inject FAULT`: the negative controls, read from the command line.

use crate::error::InputError;
use crate::sim::Faults;

/// The faults `--inject` accepts, for help and errors.
pub const FORMS: &str = "motor-direction:K (motor K pushes the other way), no-preload, preload:X (every motor's preload xX), backlash:X (every backlash xX)";

/// The faults of every `--inject` argument for a drive of `motors` motors.
pub fn faults(specs: &[String], motors: usize) -> Result<Faults, InputError> {
    let mut f = Faults::default();
    for spec in specs {
        let bad = |why: String| {
            InputError::new(format!("`{spec}` is not a fault rbr can inject: {why}"))
                .field("--inject")
                .fix(format!("give one of {FORMS}"))
        };
        let (kind, value) = spec.split_once(':').unwrap_or((spec.as_str(), ""));
        match kind {
            "motor-direction" => {
                let k: usize = value
                    .parse()
                    .map_err(|_| bad(format!("`{value}` is not a motor number")))?;
                if !(1..=motors).contains(&k) {
                    return Err(bad(format!("the drive has motors 1 to {motors}")));
                }
                f.reversed_line = Some(k);
            }
            "no-preload" if value.is_empty() => f.no_preload = true,
            "backlash" | "preload" => {
                let x: f64 = value
                    .parse()
                    .map_err(|_| bad(format!("`{value}` is not a number")))?;
                if !(x.is_finite() && x >= 0.0) {
                    return Err(bad("the scale must be finite and at least 0".into()));
                }
                if kind == "backlash" {
                    f.backlash_scale = x;
                } else {
                    f.preload_scale = x;
                }
            }
            _ => return Err(bad("unknown fault".into())),
        }
    }
    Ok(f)
}
