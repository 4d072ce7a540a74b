//! IK per pose and FK per solve on the shipped platform geometry.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use platform_ctl::{Config, Geometry, Pose};

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

fn shipped_geometry() -> Geometry {
    let config = Config::load(SHIPPED).expect("the shipped config loads");
    config.geometry().expect("the shipped geometry is valid")
}

fn kinematics(c: &mut Criterion) {
    let geometry = shipped_geometry();
    let target = Pose::new(40.0, -30.0, 380.0, 0.10, -0.08, 0.15);
    let strokes = geometry
        .strokes(&target)
        .expect("the target pose is reachable");
    // One control period away at a brisk 50 mm/s and 0.5 rad/s: what a running estimator sees.
    let nearby = Pose::new(40.5, -30.5, 380.5, 0.105, -0.085, 0.155);

    c.bench_function("ik/strokes", |b| {
        b.iter(|| geometry.strokes(black_box(&target)))
    });
    c.bench_function("ik/leg_lengths", |b| {
        b.iter(|| geometry.leg_lengths(black_box(&target)))
    });
    c.bench_function("fk/warm_start_nearby", |b| {
        b.iter(|| geometry.forward(black_box(&strokes), black_box(&nearby)))
    });
    let home = geometry.home_pose();
    c.bench_function("fk/from_home", |b| {
        b.iter(|| geometry.forward(black_box(&strokes), black_box(&home)))
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
