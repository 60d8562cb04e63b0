use rbr::mechanism::Mechanism;
use rbr::scenario::{Conditions, Prepared};
fn main() {
    let name = std::env::args().nth(1).unwrap_or("chen-yao-3dof".into());
    let model = rbr::model::load(std::path::Path::new(&format!("models/{name}.toml"))).unwrap();
    let design = rbr::design::design(&model).unwrap();
    let mech = Mechanism::from_design(&model, &design).unwrap();
    let p = Prepared::new(&mech, &Conditions::default());
    println!("{:?} {:?} dt {:.3e} cap {:?}", p.geometric, p.simulated, p.dt, p.frequency_cap);
    let q = &mech.posture;
    let a = rbr::geartrain::structure_matrix(&mech.arm, q, &mech.train).unwrap();
    let m_tot = mech.arm.mass_matrix(q) + rbr::geartrain::secondary_inertia(&mech.arm, q, &mech.train).unwrap();
    for k in 0..mech.train.motors.len() {
        let t0 = std::time::Instant::now();
        let pr = rbr::scenario::probe(&p, k, false).unwrap();
        let mut e = nalgebra::DVector::zeros(a.ncols()); e[k] = pr.torque;
        let th = m_tot.clone().lu().solve(&(&a * &e)).unwrap();
        println!("accel motor {k}: {:?} theory {:?} ({:?})", pr.acceleration.unwrap(), th.as_slice(), t0.elapsed());
        let t0 = std::time::Instant::now();
        let pr = rbr::scenario::probe(&p, k, true).unwrap();
        let h: Vec<f64> = pr.holding_torque.unwrap().iter().map(|x| -x / pr.torque).collect();
        println!("struct motor {k}: {:?} designed {:?} ({:?})", h, design.a().column(k).as_slice(), t0.elapsed());
    }
}
