//! `bench loop-rate`'s measurement over the emulator's in-memory bus in virtual time, where a
//! cycle costs exactly its bytes' wire time (plus any reply latency), so the figures can be
//! pinned exactly; and the wire-time limit taken from the driver's command table.

mod errors;

use errors::assert_error;
use std::time::Duration;

use bench::host::loop_rate::{
    measure, transaction_bytes, LoopRateError, LoopRateErrorKind, WireLimit,
};
use plant_emulator::{Emulator, EmulatorConfig, FaultConfig, Faults, SimBus, VirtualTime, Wiring};
use platform_ctl::{ClientBus, Config};
use roboclaw_driver::{ClientBuilder, Command};

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");
const BAUD: u32 = 115_200;
const REPLY_TIMEOUT: Duration = Duration::from_millis(20);
/// Consecutive failed cycles that end a measurement (the shipped `[safety]` value).
const MAX_FAILED: u32 = 3;

fn bus(latency: Duration, faults: Faults) -> (ClientBus<SimBus>, VirtualTime) {
    bus_writing(latency, faults, true)
}

/// A bus over the shipped config, its duty writes pipelined or one at a time.
fn bus_writing(
    latency: Duration,
    faults: Faults,
    pipelined: bool,
) -> (ClientBus<SimBus>, VirtualTime) {
    let emulator_config = EmulatorConfig::load(SHIPPED).expect("shipped config");
    let emulator = Emulator::new(&emulator_config, Wiring::SharedBus, faults).expect("emulator");
    let time = VirtualTime::new();
    let sim = SimBus::new(emulator, time.clone(), BAUD).with_latency(latency);
    let client = ClientBuilder::new()
        .timeout(REPLY_TIMEOUT)
        .retries(2)
        .build(sim);
    let mut config = Config::load(SHIPPED).expect("shipped config");
    config.link.pipelined_writes = pipelined;
    let bus = ClientBus::new(client, &config).expect("bus");
    (bus, time)
}

#[test]
fn one_cycle_needs_63_bytes_at_10_bits_each_on_a_shared_link_of_three_controllers() {
    assert_eq!(transaction_bytes(Command::ReadEncoders), (2, 10));
    assert_eq!(transaction_bytes(Command::DutyM1M2), (8, 1));
    let limit = WireLimit::new(3, BAUD, false);
    assert_eq!(limit.bytes, 63);
    assert_eq!(limit.overlapped, 0);
    assert_eq!(limit.reply_bytes, 33);
    assert!((limit.cycle_s - 630.0 / 115_200.0).abs() < 1e-15);
    assert!((limit.rate_hz - 115_200.0 / 630.0).abs() < 1e-9);
    assert!((limit.reply_s() - 330.0 / 115_200.0).abs() < 1e-15);
    // Pipelined, the first two acks travel while the next duty frame goes out.
    let pipelined = WireLimit::new(3, BAUD, true);
    assert_eq!((pipelined.bytes, pipelined.overlapped), (63, 2));
    assert!((pipelined.cycle_s - 610.0 / 115_200.0).abs() < 1e-15);
}

#[test]
fn in_virtual_time_every_cycle_takes_exactly_the_wire_time_of_its_bytes() {
    for pipelined in [false, true] {
        let (mut bus, clock) = bus_writing(Duration::ZERO, Faults::none(), pipelined);
        let rate = measure(&mut bus, &clock, Duration::from_secs(1), MAX_FAILED).expect("measure");
        let limit = WireLimit::new(3, BAUD, pipelined);
        assert_eq!(rate.failed_cycles, 0);
        assert!(rate.last_failure.is_none());
        // Whole nanoseconds per frame: a cycle is at most a few ns short of the exact wire time.
        for t in [rate.min_s, rate.median_s, rate.p99_s, rate.max_s] {
            assert!(
                (t - limit.cycle_s).abs() < 50e-9,
                "pipelined {pipelined}: cycle {t} s"
            );
        }
        assert_eq!(rate.cycles, (1.0 / limit.cycle_s).ceil() as u64);
        assert!((rate.rate_hz - limit.rate_hz).abs() / limit.rate_hz < 1e-3);
    }
}

#[test]
fn reply_latency_adds_once_per_round_trip() {
    let latency = Duration::from_micros(100);
    // Three reads and three writes each waiting the latency before its reply; pipelined, the
    // writes wait it once together (each ack's latency passes while the next frame goes out).
    for (pipelined, round_trips) in [(false, 6.0), (true, 4.0)] {
        let (mut bus, clock) = bus_writing(latency, Faults::none(), pipelined);
        let rate =
            measure(&mut bus, &clock, Duration::from_millis(200), MAX_FAILED).expect("measure");
        let want = WireLimit::new(3, BAUD, pipelined).cycle_s + round_trips * latency.as_secs_f64();
        assert!(
            (rate.median_s - want).abs() < 50e-9,
            "pipelined {pipelined}: median {}",
            rate.median_s
        );
        assert!((rate.max_s - want).abs() < 50e-9, "max {}", rate.max_s);
    }
}

#[test]
fn dropped_replies_cost_a_retry_and_show_in_the_spread() {
    let faults = Faults::new(FaultConfig {
        seed: 7,
        drop: 0.02,
        ..FaultConfig::default()
    });
    let (mut bus, clock) = bus(Duration::ZERO, faults);
    let rate = measure(&mut bus, &clock, Duration::from_secs(1), MAX_FAILED).expect("measure");
    let limit = WireLimit::new(3, BAUD, true);
    assert!((rate.median_s - limit.cycle_s).abs() < 50e-9);
    // A retried transaction waits out the reply timeout first.
    assert!(
        rate.max_s >= REPLY_TIMEOUT.as_secs_f64(),
        "max {}",
        rate.max_s
    );
    assert!(rate.rate_hz < limit.rate_hz);
}

#[test]
fn a_dead_link_ends_the_measurement_after_the_failed_cycle_streak() {
    let faults = Faults::new(FaultConfig {
        drop: 1.0,
        ..FaultConfig::default()
    });
    let (mut bus, clock) = bus(Duration::ZERO, faults);
    let err = measure(&mut bus, &clock, Duration::from_secs(1), MAX_FAILED).unwrap_err();
    assert_error!(
        err,
        LoopRateErrorKind::Link,
        LoopRateError::FailedCycles {
            count: MAX_FAILED,
            ..
        }
    );
    assert!(err.to_string().contains("reading encoders"), "{err}");
    // Every reply is dropped, so the closing duty 0 cannot be acknowledged either: said, too.
    assert!(
        err.to_string().contains("stopping the motors failed too"),
        "{err}"
    );
}

#[test]
fn a_zero_duration_is_refused() {
    let (mut bus, clock) = bus(Duration::ZERO, Faults::none());
    let err = measure(&mut bus, &clock, Duration::ZERO, MAX_FAILED).unwrap_err();
    assert_eq!(err.kind(), LoopRateErrorKind::Invalid);
}
