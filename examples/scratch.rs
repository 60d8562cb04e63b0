use rbr::sim::{Allocation, Conditions, MeshScheme, Prepared, Tracker};
fn mech(path: &str) -> rbr::train::mechanism::Mechanism {
    let m = rbr::model::load(std::path::Path::new(path)).unwrap();
    let d = rbr::design::design(&m).unwrap();
    let (d, _) = rbr::train::matching::matched(&m, &d).unwrap();
    rbr::train::mechanism::Mechanism::from_design(&m, &d).unwrap()
}
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = mech(&a[1]);
    let scheme = if a[2] == "e" {
        MeshScheme::Explicit
    } else {
        MeshScheme::implicit()
    };
    let k: f64 = a[3].parse().unwrap();
    let c = Conditions {
        mesh_scheme: scheme,
        steps_per_control: k,
        steps_per_period: k,
        ..Conditions::default()
    };
    let p = Prepared::new(&m, &c);
    let base = Prepared::new(&m, &Conditions::default());
    let traj = rbr::verify::reversal_plan(&base).trajectory;
    let mut t = Tracker::new(&p, traj, Allocation::Redundant);
    let mut out = String::new();
    t.run(0.06, &mut |s| {
        let n = s.desired.len();
        let e = s.positions.rows(0, n) - s.desired;
        out += &format!("{:.6e}", s.time);
        for x in e.iter() {
            out += &format!(" {x:.6e}");
        }
        for l in s.meshes.iter().take(3) {
            out += &format!(" {:.6e}", l.force);
        }
        for r in s.velocities.iter().skip(n).take(2) {
            out += &format!(" {:.6e}", r);
        }
        out += "\n";
    })
    .unwrap();
    eprintln!("dt {:e} wall {:.2}", p.dt, t.stats().timing.wall_s);
    std::fs::write(&a[4], out).unwrap();
}
