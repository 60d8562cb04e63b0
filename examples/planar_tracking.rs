//! A first tracking run on the planar 2R model: 0.02 rad at 3 and 2.5 Hz for 0.2 s with the
//! default controller; prints what every mesh saw (contact losses, force reversals).
//! `cargo run --release --example planar_tracking`

use rbr::mechanism::Mechanism;
use rbr::scenario::{self, Tracking};
use std::path::Path;

fn main() {
    let model =
        rbr::model::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("models/planar-2dof.toml"))
            .expect("shipped model");
    let design = rbr::design::design(&model).expect("design");
    let mech = Mechanism::from_design(&model, &design).expect("layout");
    let run = scenario::track(
        &mech,
        &Tracking::sinusoid(vec![0.02, 0.02], vec![3.0, 2.5], 0.2),
    )
    .expect("a stable run");
    println!(
        "time step {:.3e} s, largest tracking error {:.3e} rad, peak motor command {:.3} of its limit",
        run.dt, run.max_error, run.peak_torque_fraction
    );
    println!("joint torque reversals: {:?}", run.torque_reversals);
    for (m, (losses, reversals)) in mech
        .train
        .meshes
        .iter()
        .zip(run.contact_losses.iter().zip(&run.force_reversals))
    {
        println!(
            "{:<40} contact losses {losses:>4}  force reversals {reversals:>4}",
            m.name
        );
    }
}
