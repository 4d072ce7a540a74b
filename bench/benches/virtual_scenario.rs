//! How long the paper's 10 s dz scenario takes in process, in virtual time: the platform-ctl
//! runner at 100 Hz, six legs over the emulator's in-memory bus, with each controller.
//! Times faster than real time = 10 s / time per iteration (`bench virtual-speed` prints it).

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use sim_rig::{Rig, Scenario, Setup, DURATION_S};

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

fn paper_dz_scenario(c: &mut Criterion) {
    let setup = Setup::load(Path::new(SHIPPED)).expect("shipped config");
    let designed = setup.designed().expect("designed gains");
    let mut group = c.benchmark_group("paper_dz_10s_virtual");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    for (name, controller) in [("paper-fit", setup.paper_fit()), ("designed", designed)] {
        group.bench_function(name, |b| {
            b.iter(|| {
                let run = Rig::new(&setup)
                    .run_scenario(Scenario::Dz, &controller, DURATION_S)
                    .expect("scenario runs");
                black_box(run.report.end.counters.cycles)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, paper_dz_scenario);
criterion_main!(benches);
