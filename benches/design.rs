//! Benchmarks: structure enumeration for n = 6 and the paper's design (issue targets:
//! under 100 ms and under 1 ms in release on the 2-core build machine).

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;

fn enumerate_n6(c: &mut Criterion) {
    c.bench_function("enumerate structures n=6", |b| {
        b.iter(|| black_box(rbr::structures::enumerate(6)).len())
    });
}

fn design_paper(c: &mut Criterion) {
    let model = rbr::model::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/chen-yao-3dof.toml"
    )))
    .expect("shipped model");
    c.bench_function("design chen-yao-3dof", |b| {
        b.iter(|| black_box(rbr::design::design(&model).expect("design")))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(4));
    targets = enumerate_n6, design_paper
}
criterion_main!(benches);
