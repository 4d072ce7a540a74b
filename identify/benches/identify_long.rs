//! How long `bench identify`'s two methods take on two 20,000-row step records (20 s at 1 kHz,
//! ±3 V, eq. 16's plant with 2 counts of noise, the dead zone known): the search for ω over
//! windows this long is what used to grow with the square of the record's length.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use identify::{
    ActuatorModel, Calibration, DeadZone, IdentifyOptions, Outcome, Sample, StepRecord,
};
use plant_emulator::faults::Rng;

/// Rows of each record.
const ROWS: usize = 20_000;
/// Sampling interval, s.
const DT: f64 = 1e-3;
/// Rows at rest before the step.
const REST_ROWS: usize = 250;

/// A step from rest at 100 mm to `u_d` volts, the counts with Gaussian noise of 2 counts.
fn record(u_d: f64, seed: u64) -> StepRecord {
    let plant = ActuatorModel::paper();
    let u_e = DeadZone::PAPER.effective(u_d);
    let cal = Calibration::EQ8;
    let mut rng = Rng::new(seed);
    let samples = (0..ROWS)
        .map(|i| {
            let tau = (i as f64 - REST_ROWS as f64) * DT;
            let stroke = 100.0 + plant.stroke_step_response(u_e, tau);
            let (u1, u2) = (rng.unit().max(f64::MIN_POSITIVE), rng.unit());
            let gaussian = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
            Sample {
                t_s: i as f64 * DT,
                voltage_v: if i >= REST_ROWS { u_d } else { 0.0 },
                count: ((stroke - cal.offset_mm) / cal.mm_per_count + 2.0 * gaussian).round()
                    as i32,
            }
        })
        .collect();
    StepRecord {
        name: format!("{u_d:+} V"),
        samples,
        speeds: Vec::new(),
        ramp: None,
    }
}

fn identify_20000_rows(c: &mut Criterion) {
    let records = [record(3.0, 1), record(-3.0, 2)];
    let options = IdentifyOptions {
        dead_zone: Some(DeadZone::PAPER),
        ..IdentifyOptions::default()
    };
    let mut group = c.benchmark_group("identify_2x20000_rows");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    group.bench_function("paper_and_least_squares", |b| {
        b.iter(|| {
            let outcome = Outcome::identify(&records, &options);
            black_box(outcome.least_squares.expect("a model").plant)
        })
    });
    group.finish();
}

criterion_group!(benches, identify_20000_rows);
criterion_main!(benches);
