//! Benchmarks. Targets: enumerating n = 6 in under 100 ms, the paper's design in under
//! 1 ms, design + layout + URDF of the paper's model under 50 ms; the paper's `reversal` at
//! real time or faster, `rbr verify` of the paper's model within 15 s, the UR5e at 0.3 x
//! real time (release, 2-core machine). Baselines in the same run: enumerating n = 5, one
//! bare solve of the inertia-match equations for the paper's pattern, and the bare rapier
//! step of each simulated mechanism.

use criterion::{Criterion, criterion_group, criterion_main};
use rbr::design::family::InertiaMatch;
use std::hint::black_box;
use std::path::Path;

fn enumeration(c: &mut Criterion) {
    c.bench_function("enumerate structures n=5 (baseline)", |b| {
        b.iter(|| black_box(rbr::design::structures::enumerate(5)).len())
    });
    c.bench_function("enumerate structures n=6", |b| {
        b.iter(|| black_box(rbr::design::structures::enumerate(6)).len())
    });
}

fn design(c: &mut Criterion) {
    let model = rbr::model::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/chen-yao-3dof.toml"
    )))
    .expect("shipped model");
    let label = model
        .structure
        .clone()
        .expect("the paper's model names its structure");
    let pattern = rbr::design::structures::by_label(3, &label).expect("a 3-dof label");
    let im = InertiaMatch::new(&pattern, &model.m_p);
    let start = nalgebra::DVector::from_element(im.unknowns(), 0.5);
    c.bench_function("inertia match, one solve (baseline)", |b| {
        b.iter(|| black_box(im.solve_from(start.clone())))
    });
    c.bench_function("design chen-yao-3dof", |b| {
        b.iter(|| black_box(rbr::design::design(&model).expect("design")))
    });
}

fn design_layout_emit(c: &mut Criterion) {
    let model = rbr::model::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/chen-yao-3dof.toml"
    )))
    .expect("shipped model");
    c.bench_function("design + gear train + URDF, chen-yao-3dof", |b| {
        b.iter(|| {
            let d = rbr::design::design(&model).expect("design");
            let m = rbr::train::mechanism::Mechanism::from_design(&model, &d).expect("layout");
            black_box(m.to_urdf()).len()
        })
    });
}

/// `rbr design MODEL -o DIR` on every shipped arm with a URDF (what the command runs: model
/// read, design, gear-aware match with its layouts, the train checked, four files
/// written), next to the design step alone of the same model as the baseline.
fn arms(c: &mut Criterion) {
    let mut group = c.benchmark_group("rbr design -o");
    group.sample_size(10);
    for name in [
        "chen-yao-3dof",
        "planar-2dof",
        "articulated-3dof",
        "double-pendulum",
        "so101-3dof",
        "so101",
        "ur5e-3dof",
        "ur5e",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join("models")
            .join(format!("{name}.toml"));
        let model = rbr::model::load(&path).expect("shipped model");
        group.bench_function(format!("{name}: design only (baseline)"), |b| {
            b.iter(|| black_box(rbr::design::design(&model).expect("design")))
        });
        let dir = tempfile::tempdir().expect("temp dir");
        let out = dir.path().join(name);
        group.bench_function(format!("{name}: rbr design -o"), |b| {
            b.iter(|| {
                let model = rbr::model::load(&path).expect("shipped model");
                let d = rbr::design::design(&model).expect("design");
                black_box(rbr::cli::output::write_design(&out, &model, &d).expect("written"))
                    .files
                    .len()
            })
        });
    }
    group.finish();
}

/// The mechanism `rbr verify` simulates for a shipped model: the gear-aware match applied,
/// the train laid out, prepared with the default conditions.
fn verified(name: &str) -> (rbr::model::Model, rbr::design::Design, rbr::sim::Prepared) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("models")
        .join(format!("{name}.toml"));
    let model = rbr::model::load(&path).expect("shipped model");
    let rotor_only = rbr::design::design(&model).expect("design");
    let (d, _) = rbr::train::matching::matched(&model, &rotor_only).expect("matched");
    let mech = rbr::train::mechanism::Mechanism::from_design(&model, &d).expect("layout");
    let p = rbr::sim::Prepared::new(&mech, &rbr::sim::Conditions::default());
    (model, rotor_only, p)
}

/// Simulation speed, each next to the bare rapier step of the same mechanism at the same
/// time step (no forces, no controller): 100 ms of `reversal` as `rbr verify` runs it (the
/// matched train, implicit meshes at their geometric stiffness, the planned trajectory),
/// for the paper's model and the 6-joint UR5e; and the whole `rbr verify` of the paper's
/// model without logs.
fn simulation(c: &mut Criterion) {
    let g = nalgebra::Vector3::new(0.0, 0.0, -9.81);
    let mut group = c.benchmark_group("simulation");
    group.sample_size(10);
    for name in ["chen-yao-3dof", "ur5e"] {
        let (_, _, p) = verified(name);
        let steps = 100;
        group.bench_function(
            format!(
                "{name}: bare rapier step x{steps}, dt {:.0e} s (baseline)",
                p.dt
            ),
            |b| {
                // From a fresh world each time: a world stepped on and on without its
                // drive falls, and its bodies come to rest and sleep.
                b.iter_batched(
                    || rbr::sim::world::World::new(&p.mech, &p.mech.posture, g, p.dt, 1),
                    |mut world| {
                        for _ in 0..steps {
                            world.step();
                        }
                        world
                    },
                    criterion::BatchSize::LargeInput,
                )
            },
        );
        let traj = rbr::verify::reversal_plan(&p).trajectory;
        group.bench_function(format!("{name}: reversal, 100 ms simulated"), |b| {
            b.iter(|| {
                rbr::sim::track(&p, traj.clone(), rbr::sim::Allocation::Redundant, 0.1)
                    .expect("stable")
            })
        });
        if name == "chen-yao-3dof" {
            // The same slice logged at the default decimation (MCAP, and .rrd with the
            // rerun feature; the PNG is drawn at the end of each run, outside the loop).
            let dir = tempfile::tempdir().expect("temporary directory");
            group.bench_function(format!("{name}: reversal, 100 ms simulated, logged"), |b| {
                b.iter(|| {
                    let mut log = rbr::logs::RunLog::create(
                        dir.path(),
                        "bench",
                        &p.mech,
                        rbr::logs::DEFAULT_EVERY,
                    )
                    .expect("writable");
                    let mut tracker =
                        rbr::sim::Tracker::new(&p, traj.clone(), rbr::sim::Allocation::Redundant);
                    tracker
                        .run(0.1, &mut |s| log.record(s).expect("written"))
                        .expect("stable");
                    log
                })
            });
        }
    }
    let (model, design, _) = verified("chen-yao-3dof");
    group.bench_function("chen-yao-3dof: rbr verify --no-log", |b| {
        b.iter(|| {
            rbr::verify::verify(
                &model,
                &design,
                &rbr::sim::Faults::default(),
                &rbr::sim::Plant::ideal(),
                &rbr::verify::Policy::default(),
                false,
                &|_| {},
                None,
            )
            .expect("verified")
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots().sample_size(20).measurement_time(std::time::Duration::from_secs(4));
    targets = enumeration, design, design_layout_emit, arms, simulation
}
criterion_main!(benches);
