fn main() {
    let arm = rbr::arm::load_urdf(std::path::Path::new("arms/chen-yao-3dof.urdf")).unwrap();
    let q = [0.0, 0.0, std::f64::consts::PI];
    println!(
        "M:{:e}",
        arm.mass_matrix(&q) * 1e7
            - nalgebra::DMatrix::from_row_slice(
                3,
                3,
                &[
                    20000., -7000., -9000., -7000., 30000., 0., -9000., 0., 40000.
                ]
            )
    );
    for l in &arm.links[1..] {
        println!("{} {:?}", l.name, l.inertial.check());
    }
}
