//! A tracking run on a shipped model (default: planar-2dof): prints the drive's modes and
//! what every mesh saw (contact losses, force reversals, smallest force).
//! `cargo run --release --example planar_tracking [MODEL] [AMPLITUDE] [DURATION]`

use rbr::sim::{self, Allocation, Conditions, Prepared, Sinusoid};
use rbr::train::mechanism::Mechanism;
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("planar-2dof", String::as_str);
    let amp: f64 = args.get(2).map_or(0.05, |a| a.parse().unwrap());
    let duration: f64 = args.get(3).map_or(0.3, |a| a.parse().unwrap());
    let base: f64 = args.get(4).map_or(5.0, |a| a.parse().unwrap());
    let model = rbr::model::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/{name}.toml")),
    )
    .expect("shipped model");
    let design = rbr::design::design(&model).expect("design");
    let mech = Mechanism::from_design(&model, &design).expect("layout");
    let prepared = Prepared::new(&mech, &Conditions::default());
    println!(
        "mesh modes {:?}, dt {:.3e} s ({})",
        prepared.modes,
        prepared.dt,
        prepared.step.binding()
    );
    let n = mech.arm.dof();
    let traj = Sinusoid {
        amplitude: vec![amp; n],
        frequency: (0..n).map(|j| base * (1.0 + 0.2 * j as f64)).collect(),
        ramp: 0.05,
    };
    let t0 = std::time::Instant::now();
    let run = sim::track(&prepared, traj, Allocation::Redundant, duration).expect("a stable run");
    println!("wall {:?}", t0.elapsed());
    println!(
        "largest tracking error {:.3e} rad (rms {:.3e}), peak motor command {:.3} of its limit",
        run.max_error, run.rms_error, run.peak_torque_fraction
    );
    println!("joint torque reversals: {:?}", run.torque_reversals);
    for (i, m) in mech.train.meshes.iter().enumerate() {
        println!(
            "{:<40} contact losses {:>4}  force reversals {:>4} min force {:.3} N",
            m.name, run.contact_losses[i], run.force_reversals[i], run.min_force[i]
        );
    }
}
