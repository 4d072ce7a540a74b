//! The loop in process on the emulator's in-memory bus and virtual time, as the bench runs it:
//! the heave step reaches its target, and a run is reproducible bit for bit.

use std::time::Duration;

use plant_emulator::{Emulator, EmulatorConfig, Faults, SimBus, VirtualTime, Wiring};
use platform_ctl::run::telemetry::read_all;
use platform_ctl::{
    plan, ClientBus, Config, ControllerChoice, CyclicBus, Motion, RunRequest, Runner,
    TelemetryWriter,
};
use roboclaw_driver::Client;

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

/// One virtual-time run of a 50 mm heave step; returns the telemetry bytes and the report.
fn heave_run() -> (Vec<u8>, platform_ctl::RunReport) {
    let config = Config::load(SHIPPED).unwrap();
    let emulator_config = EmulatorConfig::load(SHIPPED).unwrap();
    let emulator = Emulator::new(&emulator_config, Wiring::SharedBus, Faults::none()).unwrap();
    let mut time = VirtualTime::new();
    let timeout = Duration::from_millis(config.link.timeout_ms);
    let sim = SimBus::new(emulator, time.clone(), config.link.baud);
    let client = Client::builder()
        .timeout(timeout)
        .retries(config.link.retries)
        .build(sim);
    let mut bus = ClientBus::new(client, &config).unwrap();
    let planned = plan(
        &config,
        &RunRequest {
            motion: Motion::Step([0.0, 0.0, 50.0, 0.0, 0.0, 0.0]),
            controller: ControllerChoice::ConfigGains,
            max_speed: None,
            max_acceleration: None,
            duration_s: 3.0,
            homed: false,
        },
    )
    .unwrap();
    let (trajectory, options) = (planned.trajectory, planned.options);
    let mut telemetry = TelemetryWriter::new(Vec::new()).unwrap();
    let report = Runner::builder(&config)
        .bus(&mut bus)
        .clock(&mut time)
        .telemetry(&mut telemetry)
        .build()
        .and_then(|runner| runner.run(trajectory.as_ref(), &options))
        .unwrap();
    (telemetry.into_inner().unwrap(), report)
}

#[test]
fn heave_step_in_virtual_time_reaches_the_target_and_repeats_bit_for_bit() {
    let (bytes, report) = heave_run();
    assert!(report.end.outcome.is_completed(), "{report}");
    let rows = read_all(bytes.as_slice()).unwrap();
    assert_eq!(rows.len() as u64, report.end.counters.cycles);
    assert_eq!(
        report.end.counters.cycles, 300,
        "100 Hz for 3 s of virtual time"
    );
    assert_eq!(report.end.counters.missed_deadlines, 0);
    let last = rows.last().unwrap();
    for i in 0..6 {
        let step = last.setpoint_mm[i] - rows[0].measured_mm[i];
        assert!(step.abs() > 20.0);
        let error = last.setpoint_mm[i] - last.measured_mm[i];
        assert!(error.abs() < 0.02 * step.abs(), "leg {}: {error}", i + 1);
    }
    let (again, _) = heave_run();
    assert!(bytes == again, "same inputs, same telemetry");
}

#[test]
fn each_controllers_counts_are_stamped_when_its_board_took_them() {
    // Three controllers polled in turn at 115200 baud: each board takes its counts when its
    // 2-byte cmd 78 request has landed and replies with 10 bytes, so the n-th controller's
    // legs were read 12 byte times after the one before.
    let config = Config::load(SHIPPED).unwrap();
    let emulator_config = EmulatorConfig::load(SHIPPED).unwrap();
    let emulator = Emulator::new(&emulator_config, Wiring::SharedBus, Faults::none()).unwrap();
    let time = VirtualTime::new();
    time.advance_to(Duration::from_millis(40));
    let sim = SimBus::new(emulator, time.clone(), config.link.baud);
    let client = Client::builder()
        .timeout(Duration::from_millis(config.link.timeout_ms))
        .build(sim);
    let mut bus = ClientBus::new(client, &config).unwrap();
    let start = time.now();
    let sampled = bus.read_counts_sampled(&|| time.now()).unwrap();
    let byte_s = 10.0 / f64::from(config.link.baud);
    let after: Vec<f64> = sampled
        .at
        .iter()
        .map(|at| (*at - start).as_secs_f64() / byte_s)
        .collect();
    for (leg, bytes) in after.iter().enumerate() {
        let expected = 2.0 + 12.0 * (leg / 2) as f64;
        assert!(
            (bytes - expected).abs() < 0.01,
            "leg {} read {bytes} byte times after the start, expected {expected}",
            leg + 1
        );
    }
    assert!(
        sampled
            .spread
            .iter()
            .all(|s| s.as_secs_f64() < 0.01 * byte_s),
        "on a link that keeps its baud the instant is known: {:?}",
        sampled.spread
    );
    assert_eq!(sampled.counts, bus.read_counts().unwrap());
}
