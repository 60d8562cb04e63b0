use rbr::geartrain::*;
fn main() {
    for name in ["chen-yao-3dof", "planar-2dof", "articulated-3dof"] {
        let m = rbr::model::load(std::path::Path::new(&format!("models/{name}.toml"))).unwrap();
        let d = rbr::design::design(&m).unwrap();
        let (arm, q) = m.arm.clone().unwrap();
        let ratings = vec![
            MotorRating {
                torque_max: 1.0,
                preload: 0.05
            };
            d.direction.len()
        ];
        let t = match layout(&d, &arm, &q, &GearSettings::default(), &ratings) {
            Ok(t) => t,
            Err(e) => {
                println!("{name}: {}", e.message);
                continue;
            }
        };
        println!("{name}: {} gears {} meshes", t.gears.len(), t.meshes.len());
        for g in &t.gears {
            println!(
                "  {} role {:?} bearing {} fixed {} wheels {:?} mass {:.3}",
                g.name,
                g.role,
                g.bearing,
                g.fixed,
                g.wheels
                    .iter()
                    .map(|w| (w.teeth, w.module * 1e3))
                    .collect::<Vec<_>>(),
                g.mass
            );
        }
        let ag = structure_matrix(&arm, &q, &t).unwrap();
        let ar = realized_structure_matrix(arm.dof(), &t);
        println!("designed {:.4}graph {:.4}realized {:.4}", d.a(), ag, ar);
        println!("secondary {:.4e}", secondary_inertia(&arm, &q, &t).unwrap());
    }
}
