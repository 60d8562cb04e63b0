fn main() {
    let m = rbr::model::load(std::path::Path::new("models/chen-yao-3dof.toml")).unwrap();
    for _ in 0..3 {
        let t = std::time::Instant::now();
        let _d = rbr::design::design(&m).unwrap();
        eprintln!("total {:?}", t.elapsed());
    }
}
