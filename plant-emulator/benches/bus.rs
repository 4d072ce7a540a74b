//! How many times faster than real time the in-memory bus runs a control loop.
//!
//! One iteration is 10 s of virtual time at 100 Hz on the repository's three controllers:
//! per cycle 3 × cmd 78 (read both encoders) and 3 × cmd 34 (both duties) through the driver's
//! client at 115200 baud, then a sleep to the next period in virtual time.
//! Real-time factor = 10 s / time per iteration.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use plant_emulator::{Config, Emulator, EmulatorConfig, Faults, SimBus, VirtualTime, Wiring};
use roboclaw_driver::ClientBuilder;

/// Cycles in 10 s at 100 Hz.
const CYCLES: u32 = 1000;
/// The control period.
const PERIOD: Duration = Duration::from_millis(10);
/// Addresses of the three controllers.
const ADDRESSES: [u8; 3] = [0x80, 0x81, 0x82];

fn ten_seconds() -> i64 {
    let config = EmulatorConfig::three_controllers(Config::default());
    let emulator = Emulator::new(&config, Wiring::SharedBus, Faults::none()).expect("valid");
    let time = VirtualTime::new();
    let bus = SimBus::new(emulator, time.clone(), 115_200);
    let mut client = ClientBuilder::new()
        .timeout(Duration::from_millis(20))
        .retries(2)
        .build(bus);
    let mut sum = 0i64;
    for cycle in 0..CYCLES {
        let mut counts = [0i32; 6];
        for (i, &a) in ADDRESSES.iter().enumerate() {
            let (m1, m2) = client.read_encoders(a).expect("answered");
            counts[2 * i] = m1;
            counts[2 * i + 1] = m2;
        }
        // Drive the legs back and forth so the plant is busy.
        let duty: i16 = if (cycle / 100) % 2 == 0 {
            16000
        } else {
            -16000
        };
        for &a in &ADDRESSES {
            client.duty_m1m2(a, duty, duty).expect("acked");
        }
        sum += counts.iter().map(|&c| i64::from(c)).sum::<i64>();
        time.advance_to(PERIOD * (cycle + 1));
    }
    client.transport_mut().sync();
    sum
}

fn bus_cycle(c: &mut Criterion) {
    let mut group = c.benchmark_group("in-memory bus");
    group.sample_size(10);
    group.bench_function("10 s at 100 Hz, 6 legs, 3x cmd 78 + 3x cmd 34", |b| {
        b.iter(|| black_box(ten_seconds()))
    });
    group.finish();
}

criterion_group!(benches, bus_cycle);
criterion_main!(benches);
