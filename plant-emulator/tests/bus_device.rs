//! The emulated controllers on the in-memory bus, in virtual time: serial timeout, speed loop,
//! leg mapping, faults at P = 1, determinism and the trace.

use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use plant_emulator::{
    wire_time, Config, Direction, Emulator, EmulatorConfig, Fault, FaultConfig, Faults, LegId,
    SimBus, TraceRecord, VirtualTime, Wiring,
};
use roboclaw_driver::{
    Client, ClientBuilder, DrainStats, ErrorKind, LegacyStatus, Request, Stats, Status,
    StatusWidth, StatusWord,
};

const TIMEOUT: Duration = Duration::from_millis(20);

fn config() -> EmulatorConfig {
    EmulatorConfig::from_toml_str(include_str!("../../config/platform.toml")).expect("repo config")
}

fn client_with(faults: FaultConfig) -> (Client<SimBus>, VirtualTime) {
    let emulator = Emulator::new(&config(), Wiring::SharedBus, Faults::new(faults)).expect("ok");
    let time = VirtualTime::new();
    let bus = SimBus::new(emulator, time.clone(), 115_200);
    let client = ClientBuilder::new().timeout(TIMEOUT).retries(0).build(bus);
    (client, time)
}

fn client() -> (Client<SimBus>, VirtualTime) {
    client_with(FaultConfig::default())
}

/// A `Write` that appends to a shared buffer, so a test can read the trace back.
#[derive(Clone, Default)]
struct Shared(Arc<Mutex<Vec<u8>>>);

impl Write for Shared {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().expect("not poisoned").extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn config_maps_each_channel_to_its_leg() {
    let (mut c, time) = client();
    c.duty_m1m2(0x81, 0, 32767).expect("acked");
    time.advance_to(Duration::from_millis(500));
    c.transport_mut().sync();
    let plant = c.transport().emulator().devices().plant();
    for leg in LegId::ALL {
        let moved = plant.stroke_mm(leg) - Config::default().power_up_stroke_mm;
        if leg.number() == 4 {
            assert!(moved > 10.0, "leg 4 (0x81 M2) moved {moved} mm");
        } else {
            assert_eq!(moved, 0.0, "leg {} moved", leg.number());
        }
    }
}

#[test]
fn serial_timeout_stops_both_motors_within_timeout_plus_10_ms() {
    let (mut c, time) = client();
    c.set_serial_timeout(0x80, Duration::from_millis(300))
        .expect("acked");
    c.duty_m1m2(0x80, 20000, -20000).expect("acked");
    let last_command = time.now();
    // Watch the controller without sending anything (a read would re-arm the timeout). The
    // duties ramp up at the default duty acceleration first, so a stop is a zero after driving.
    let mut stopped_at = None;
    let mut driving = false;
    let mut t = last_command;
    while t < last_command + Duration::from_millis(400) {
        t += Duration::from_micros(100);
        c.transport_mut().emulator_mut().advance_to(t);
        let ctl = c
            .transport()
            .emulator()
            .devices()
            .controller(0x80)
            .expect("0x80");
        let at_rest = ctl.channels.iter().all(|ch| ch.duty == 0);
        if driving && at_rest {
            stopped_at = Some(t);
            break;
        }
        driving |= !at_rest;
    }
    let stopped_at = stopped_at.expect("the motors stopped");
    let after = stopped_at - last_command;
    assert!(
        after >= Duration::from_millis(300),
        "stopped early, after {after:?}"
    );
    assert!(
        after <= Duration::from_millis(310),
        "stopped late, after {after:?}"
    );
    let plant = c.transport().emulator().devices().plant();
    assert_eq!(plant.applied_voltage(LegId::new(1).expect("leg")), 0.0);
    assert_eq!(plant.applied_voltage(LegId::new(2).expect("leg")), 0.0);
    time.advance_to(t);
    assert_eq!(c.read_pwms(0x80).expect("pwms"), (0, 0));
    // The manual's cmd 90 has no serial-timeout bit and E-Stop is the S3/S4/S5 input: the
    // stopped controller reads like the unarmed one beside it.
    let stopped = c.read_status(0x80).expect("status");
    assert!(!stopped.contains(Status::E_STOP), "{stopped:?}");
    assert_eq!(stopped, c.read_status(0x81).expect("status"));
    // A new motion command resumes (ramping at the default duty acceleration).
    c.duty_m1(0x80, 10000).expect("acked");
    time.advance(Duration::from_millis(40));
    assert_eq!(c.read_pwms(0x80).expect("pwms"), (10000, 0));
}

#[test]
fn traffic_keeps_the_serial_timeout_from_firing() {
    let (mut c, time) = client();
    c.set_serial_timeout(0x80, Duration::from_millis(100))
        .expect("acked");
    c.duty_m1(0x80, 12000).expect("acked");
    for step in 1..=50u32 {
        time.advance_to(Duration::from_millis(20) * step);
        c.read_encoders(0x80).expect("answered");
    }
    assert_eq!(c.read_pwms(0x80).expect("pwms").0, 12000);
}

#[test]
fn speed_command_runs_the_velocity_loop_to_the_target() {
    let (mut c, time) = client();
    c.speed_m1(0x80, 20_000).expect("acked");
    time.advance_to(Duration::from_secs(1));
    c.transport_mut().sync();
    let avg = c.read_average_speeds(0x80).expect("speeds").0;
    assert!((avg - 20_000).abs() < 1_000, "average speed {avg}");
    let duty = c.read_pwms(0x80).expect("pwms").0;
    assert!(duty > 0 && duty < 32767, "duty {duty}");
    let speed = c.read_speed_m1(0x80).expect("speed");
    assert!((speed - 20_000).abs() < 2_000, "speed {speed}");
}

#[test]
fn distance_moves_on_both_channels_travel_their_own_distances_at_their_accel() {
    let both = |accel: Option<u32>| {
        let (m1_speed, m1_distance, m2_speed, m2_distance) = (20_000, 5_000, -10_000, 3_000);
        let buffer = roboclaw_driver::BufferMode::Immediate;
        match accel {
            None => Request::SpeedDistanceM1M2 {
                m1_speed,
                m1_distance,
                m2_speed,
                m2_distance,
                buffer,
            },
            Some(accel) => Request::SpeedAccelDistanceM1M2 {
                accel,
                m1_speed,
                m1_distance,
                m2_speed,
                m2_distance,
                buffer,
            },
        }
    };
    let mut early = Vec::new();
    for accel in [None, Some(10_000)] {
        let (mut c, time) = client();
        c.write(0x80, &both(accel)).expect("acked");
        time.advance_to(Duration::from_millis(100));
        early.push(c.read_encoders(0x80).expect("counts").0);
        time.advance_to(Duration::from_secs(6));
        c.transport_mut().sync();
        let (m1, m2) = c.read_encoders(0x80).expect("counts");
        assert!((5_000..7_000).contains(&m1), "{accel:?}: M1 travelled {m1}");
        assert!(
            (-4_500..=-3_000).contains(&m2),
            "{accel:?}: M2 travelled {m2}"
        );
    }
    // Cmd 43 starts at full speed; cmd 46 at 10,000 counts/s² covers at most 50 counts in 0.1 s.
    assert!(early[1] <= 50, "cmd 46 in 0.1 s: {}", early[1]);
    assert!(early[0] > 500, "cmd 43 in 0.1 s: {}", early[0]);
}

#[test]
fn buffered_distance_move_ends_and_the_buffer_reads_idle() {
    let (mut c, time) = client();
    let r = Request::SpeedAccelDistanceM1 {
        accel: 100_000,
        speed: 20_000,
        distance: 5_000,
        buffer: roboclaw_driver::BufferMode::Immediate,
    };
    c.write(0x80, &r).expect("acked");
    time.advance_to(Duration::from_millis(50));
    assert_eq!(
        c.read_buffers(0x80).expect("buffers").0,
        0,
        "running the last move"
    );
    time.advance_to(Duration::from_secs(2));
    c.transport_mut().sync();
    assert_eq!(c.read_buffers(0x80).expect("buffers"), (0x80, 0x80));
    let (m1, _) = c.read_encoders(0x80).expect("counts");
    assert!((5_000..7_000).contains(&m1), "travelled {m1} counts");
}

#[test]
fn dropped_replies_time_out_after_the_read_timeout() {
    let (mut c, time) = client_with(FaultConfig {
        drop: 1.0,
        ..FaultConfig::default()
    });
    let before = time.now();
    let err = c.read_encoders(0x80).expect_err("dropped");
    assert_eq!(err.kind(), ErrorKind::Timeout);
    // Exactly the request's wire time (2 bytes), the whole timeout and the drain's quiet
    // interval after the failed attempt: the bus waits what the client asks, unrounded.
    assert_eq!(
        time.now() - before,
        wire_time(2, 115_200) + TIMEOUT + c.drain_quiet()
    );
    assert_eq!(c.transport().reply_counts(), (1, 1));
}

#[test]
fn corrupted_replies_are_rejected_by_the_client() {
    let (mut c, _) = client_with(FaultConfig {
        corrupt: 1.0,
        seed: 7,
        ..FaultConfig::default()
    });
    let err = c
        .read_encoders(0x80)
        .expect_err("a flipped bit must not pass");
    assert_eq!(err.kind(), ErrorKind::Crc, "{err}");
    let err = c
        .duty_m1(0x80, 100)
        .expect_err("a flipped ack is not an ack");
    assert_eq!(err.kind(), ErrorKind::BadAck, "{err}");
}

fn feed_one(faults: FaultConfig, request: Request) -> plant_emulator::OutFrame {
    let mut emu = Emulator::new(&config(), Wiring::SharedBus, Faults::new(faults)).expect("ok");
    let mut bytes = Vec::new();
    request.encode(0x80, &mut bytes);
    let mut out = emu.feed(0, &bytes, Duration::from_millis(1)).expect("fed");
    assert_eq!(out.len(), 1);
    out.remove(0)
}

#[test]
fn each_fault_at_probability_one_does_what_it_is_named() {
    let req = Request::ReadEncoders;
    let clean = feed_one(FaultConfig::default(), req);
    assert_eq!(clean.fault, Fault::None);
    assert_eq!(clean.wire, clean.sent);

    let dropped = feed_one(
        FaultConfig {
            drop: 1.0,
            ..Default::default()
        },
        req,
    );
    assert_eq!(dropped.fault, Fault::Dropped);
    assert!(dropped.wire.is_empty());

    let corrupt = feed_one(
        FaultConfig {
            corrupt: 1.0,
            ..Default::default()
        },
        req,
    );
    let Fault::Corrupted { index, mask } = corrupt.fault else {
        panic!("not corrupted: {:?}", corrupt.fault);
    };
    assert_eq!(mask.count_ones(), 1);
    let diff: Vec<usize> = (0..corrupt.sent.len())
        .filter(|&i| corrupt.wire[i] != corrupt.sent[i])
        .collect();
    assert_eq!(diff, [index]);
    assert_eq!(corrupt.wire[index] ^ corrupt.sent[index], mask);

    let garbage = feed_one(
        FaultConfig {
            garbage: 1.0,
            ..Default::default()
        },
        req,
    );
    assert!((1..=4).contains(&garbage.garbage));
    assert_eq!(&garbage.wire[garbage.garbage..], garbage.sent.as_slice());
    assert!(garbage.wire[..garbage.garbage].iter().all(|&b| b != 0xFF));

    let stall = FaultConfig {
        stall: Duration::from_millis(5),
        stall_p: 1.0,
        ..Default::default()
    };
    let stalled = feed_one(stall, req);
    assert_eq!(
        stalled.stall,
        Some((stalled.sent.len() / 2, Duration::from_millis(5)))
    );
    assert_eq!(stalled.wire, stalled.sent);
}

#[test]
fn a_stall_longer_than_the_timeout_fails_the_read_on_the_bus() {
    let (mut c, _) = client_with(FaultConfig {
        stall: Duration::from_millis(50),
        stall_p: 1.0,
        ..FaultConfig::default()
    });
    let err = c.read_encoders(0x80).expect_err("stalled past the timeout");
    assert_eq!(err.kind(), ErrorKind::Timeout);
}

/// Every fault on, at 10 % each, from `seed`.
fn every_fault(seed: u64) -> FaultConfig {
    FaultConfig {
        seed,
        drop: 0.1,
        corrupt: 0.1,
        garbage: 0.1,
        stall: Duration::from_millis(2),
        stall_p: 0.1,
    }
}

/// Runs 200 cycles of reads and duties with every fault on; returns the trace.
fn faulty_run(seed: u64) -> Vec<u8> {
    let faults = every_fault(seed);
    let sink = Shared::default();
    let emulator = Emulator::new(&config(), Wiring::SharedBus, Faults::new(faults))
        .expect("ok")
        .with_trace(Box::new(sink.clone()));
    let time = VirtualTime::new();
    let bus = SimBus::new(emulator, time.clone(), 115_200);
    let mut c = ClientBuilder::new().timeout(TIMEOUT).retries(2).build(bus);
    for cycle in 0..200u32 {
        for a in [0x80, 0x81, 0x82] {
            let _ = c.read_encoders(a);
            let _ = c.duty_m1m2(a, 15000, -15000);
        }
        time.advance_to(Duration::from_millis(10) * (cycle + 1));
    }
    let bytes = sink.0.lock().expect("not poisoned").clone();
    bytes
}

/// What the client saw of one transaction: its outcome, when it ended on the virtual clock,
/// and the client's counters after it.
type Step = (Result<(i32, i32), ErrorKind>, Duration, DrainStats, Stats);

/// 300 encoder reads of every controller with every fault on, each step as the client saw it.
fn faulty_client_run(seed: u64) -> Vec<Step> {
    let faults = every_fault(seed);
    let emulator = Emulator::new(&config(), Wiring::SharedBus, Faults::new(faults)).expect("ok");
    let time = VirtualTime::new();
    let bus = SimBus::new(emulator, time.clone(), 115_200);
    let mut c = ClientBuilder::new().timeout(TIMEOUT).retries(2).build(bus);
    let mut steps = Vec::new();
    for _ in 0..100 {
        for a in [0x80, 0x81, 0x82] {
            let result = c.read_encoders(a).map_err(|e| e.kind());
            steps.push((result, time.now(), c.drain_stats(), c.stats()));
        }
    }
    steps
}

#[test]
fn a_client_over_the_bus_with_faults_repeats_its_retries_drains_and_timing_exactly() {
    let a = faulty_client_run(42);
    let b = faulty_client_run(42);
    assert_eq!(a, b);
    let (_, _, drains, stats) = a.last().copied().expect("steps");
    assert!(stats.retries > 0, "faults made the client retry");
    assert!(
        drains.drained_bytes > 0,
        "drains found late bytes: {drains:?}"
    );
    assert!(
        a.iter()
            .any(|s| matches!(s.0, Err(ErrorKind::Timeout | ErrorKind::Crc))),
        "some reads failed all their attempts"
    );
    // A faulty line gives only the errors of lost or spoiled replies.
    assert!(
        a.iter().all(|s| matches!(
            s.0,
            Ok(_) | Err(ErrorKind::Timeout | ErrorKind::Crc | ErrorKind::Protocol)
        )),
        "{:?}",
        a.iter().map(|s| s.0).collect::<Vec<_>>()
    );
    assert_ne!(a, faulty_client_run(43));
}

#[test]
fn same_seed_gives_identical_bytes_and_another_seed_does_not() {
    let a = faulty_run(42);
    let b = faulty_run(42);
    let c = faulty_run(43);
    assert!(!a.is_empty());
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn trace_lines_parse_and_mark_every_fault() {
    let trace = String::from_utf8(faulty_run(5)).expect("utf-8");
    let records: Vec<TraceRecord> = trace
        .lines()
        .map(|l| TraceRecord::parse(l).expect("parses"))
        .collect();
    let outs: Vec<&TraceRecord> = records.iter().filter(|r| r.dir == Direction::Out).collect();
    let ins = records.iter().filter(|r| r.dir == Direction::In).count();
    assert_eq!(
        ins,
        outs.len(),
        "every request to a known address is answered or dropped"
    );
    for fault in ["none", "dropped", "corrupted", "delivered"] {
        assert!(
            outs.iter().any(|r| r.fault.as_deref() == Some(fault)),
            "no {fault}"
        );
    }
    for r in &outs {
        match r.fault.as_deref() {
            Some("none") => assert_eq!(r.wire, r.sent),
            Some("dropped") => assert!(r.wire.is_empty()),
            Some("corrupted") => assert_ne!(r.wire, r.sent),
            Some("delivered") => assert!(r.wire.ends_with(&r.sent)),
            other => panic!("unknown fault {other:?}"),
        }
    }
    // The value of a clean encoder reply is the decoded counts.
    let enc = outs
        .iter()
        .find(|r| r.cmd == 78 && r.fault.as_deref() == Some("none"))
        .expect("a clean cmd 78");
    assert!(enc.value.starts_with("Encoders{m1:"), "{}", enc.value);
}

#[test]
fn plant_is_brought_to_every_polled_time_without_accumulating_lag() {
    // What 1 kHz polling needs of the emulator: each poll brings the plant to the polled time
    // (to within one integration sub-step), so no lag builds up over a run. How fast it does
    // so is a benchmark (`cargo bench -p plant-emulator --bench plant`), not a test.
    let mut emu = Emulator::new(&config(), Wiring::SharedBus, Faults::none()).expect("ok");
    let mut bytes = Vec::new();
    Request::DutyM1M2 {
        m1: 20000,
        m2: -20000,
    }
    .encode(0x80, &mut bytes);
    emu.feed(0, &bytes, Duration::ZERO).expect("fed");
    let substep = emu.devices().plant().substep();
    // Poll times off the sub-step grid as well as on it.
    for poll in 1..=300u32 {
        let due = Duration::from_micros(1000 * u64::from(poll) + u64::from(poll % 7) * 13);
        emu.advance_to(due);
        let plant_t = emu.devices().plant().state_time();
        assert!(
            plant_t <= due,
            "poll {poll}: state at {plant_t:?} is ahead of {due:?}"
        );
        assert!(
            due - plant_t < substep,
            "poll {poll}: state at {plant_t:?} lags {due:?} by a sub-step or more"
        );
    }
}

#[test]
fn encoder_wraps_past_the_top_of_u32_and_latches_overflow() {
    let (mut c, time) = client();
    c.set_encoder_m1(0x80, -100).expect("acked");
    // 0xFFFFFF9C counting up wraps through 0xFFFFFFFF to 0.
    c.duty_m1(0x80, 32767).expect("acked");
    time.advance_to(Duration::from_millis(100));
    let (count, status) = c.read_encoder_m1(0x80).expect("answered");
    assert!(count > 0, "count {count} did not wrap");
    assert!(status.contains(roboclaw_driver::EncoderStatus::OVERFLOW));
    let (_, again) = c.read_encoder_m1(0x80).expect("answered");
    assert!(
        !again.contains(roboclaw_driver::EncoderStatus::OVERFLOW),
        "latch clears on read"
    );
}

#[test]
fn version_and_velocity_pid_read_back_through_the_client() {
    let (mut c, _) = client();
    assert_eq!(
        c.read_version(0x82).expect("version"),
        plant_emulator::VERSION
    );
    let pid = roboclaw_driver::VelocityPid {
        p: 3,
        i: 2,
        d: 1,
        qpps: 60_000,
    };
    c.set_velocity_pid_m2(0x82, pid).expect("acked");
    assert_eq!(c.read_velocity_pid_m2(0x82).expect("pid"), pid);
    assert_ne!(c.read_velocity_pid_m1(0x82).expect("pid"), pid);
}

#[test]
fn queued_moves_count_in_the_buffer_and_immediate_replaces_them() {
    let (mut c, time) = client();
    let mv = |buffer| Request::SpeedDistanceM1 {
        speed: 10_000,
        distance: 50_000,
        buffer,
    };
    c.write(0x80, &mv(roboclaw_driver::BufferMode::Queue))
        .expect("acked");
    c.write(0x80, &mv(roboclaw_driver::BufferMode::Queue))
        .expect("acked");
    c.write(0x80, &mv(roboclaw_driver::BufferMode::Queue))
        .expect("acked");
    time.advance_to(Duration::from_millis(10));
    assert_eq!(
        c.read_buffers(0x80).expect("buffers").0,
        2,
        "two behind the running one"
    );
    c.write(0x80, &mv(roboclaw_driver::BufferMode::Immediate))
        .expect("acked");
    assert_eq!(
        c.read_buffers(0x80).expect("buffers").0,
        0,
        "only the new one"
    );
}

#[test]
fn duty_with_acceleration_ramps_at_the_given_rate() {
    let (mut c, time) = client();
    // 32767 duty units per second: half scale after 0.5 s.
    c.write(
        0x80,
        &Request::DutyAccelM1 {
            duty: 32767,
            accel: 32767,
        },
    )
    .expect("acked");
    let start = time.now();
    time.advance_to(start + Duration::from_millis(500));
    let (m1, _) = c.read_pwms(0x80).expect("pwms");
    assert!((16_000..16_900).contains(&m1), "duty {m1} after 0.5 s");
}

#[test]
fn reverse_duty_reads_a_negative_current() {
    // Manual, "49 - Read Motor Currents", as Basicmicro's libraries decode it: signed 10 mA.
    let (mut c, time) = client();
    c.duty_m1m2(0x80, -16000, 16000).expect("acked");
    time.advance_to(Duration::from_millis(200));
    let (m1, m2) = c.read_currents(0x80).expect("currents");
    assert!(m1 < 0.0, "reverse M1 current {m1} A");
    assert!(m2 > 0.0, "forward M2 current {m2} A");
}

#[test]
fn every_speed_read_is_a_multiple_of_300_counts_per_second() {
    // Manual, cmds 18/19, 30/31 and 79: pulses counted over 1/300 s, so steps of 300 counts/s.
    let (mut c, time) = client();
    c.duty_m1m2(0x80, 9000, -23000).expect("acked");
    let mut moving = 0;
    for step in 1..=40u32 {
        time.advance_to(Duration::from_millis(7) * step);
        let (i1, i2) = c.read_instant_speeds(0x80).expect("speeds");
        let reads = [
            c.read_speed_m1(0x80).expect("speed"),
            c.read_speed_m2(0x80).expect("speed"),
            i1,
            i2,
            raw_speed(&mut c, Request::ReadRawSpeedM1),
            raw_speed(&mut c, Request::ReadRawSpeedM2),
        ];
        for speed in reads {
            assert_eq!(speed % 300, 0, "speed {speed} at step {step}");
        }
        if reads.iter().all(|&s| s != 0) {
            moving += 1;
        }
    }
    assert!(moving > 20, "the legs moved in only {moving} of 40 samples");
}

fn raw_speed(c: &mut Client<SimBus>, request: Request) -> i32 {
    match c.read(0x80, &request).expect("raw speed") {
        roboclaw_driver::Reply::Speed { speed, .. } => speed,
        other => panic!("not a speed: {other:?}"),
    }
}

#[test]
fn main_battery_below_its_minimum_stops_the_motors_and_warns() {
    // Manual, "Battery Settings" and "90 - Read Status": below the minimum the motors stop
    // while the condition lasts, and cmd 90 shows Main Voltage Low.
    let (mut c, time) = client();
    let supply_tenths = 120; // the repo config's 12.0 V supply
    c.write(
        0x80,
        &Request::SetMainBatteryLimits {
            min: supply_tenths + 10,
            max: 340,
            auto_offset: None,
        },
    )
    .expect("acked");
    // Legacy cmd 2 on the next board: (13 V − 6) × 5 = 35.
    c.write(0x81, &Request::SetMinMainBatteryLegacy(35))
        .expect("acked");
    for address in [0x80, 0x81] {
        c.duty_m1m2(address, 20000, -20000).expect("acked");
    }
    time.advance_to(Duration::from_millis(100));
    for address in [0x80, 0x81] {
        assert_eq!(c.read_pwms(address).expect("pwms"), (0, 0), "{address:#x}");
        let status = c.read_status(address).expect("status");
        assert!(
            status.contains(Status::MAIN_BATTERY_LOW_WARNING),
            "{address:#x}: {status:?}"
        );
    }
    // The board beside them, at its default limits, drives.
    c.duty_m1(0x82, 20000).expect("acked");
    // At the factory 655360 duty counts/s the ramp to 20000 takes 30.5 ms.
    time.advance(Duration::from_millis(40));
    assert_eq!(c.read_pwms(0x82).expect("pwms").0, 20000);
    assert!(!c
        .read_status(0x82)
        .expect("status")
        .contains(Status::MAIN_BATTERY_LOW_WARNING));
    // With the minimum back under the supply, a motion command drives again.
    c.write(
        0x80,
        &Request::SetMainBatteryLimits {
            min: 60,
            max: 340,
            auto_offset: None,
        },
    )
    .expect("acked");
    c.duty_m1(0x80, 10000).expect("acked");
    time.advance(Duration::from_millis(40));
    assert_eq!(c.read_pwms(0x80).expect("pwms").0, 10000);
}

#[test]
fn firmware_4_1_33_answers_cmd_90_in_16_bits_and_names_its_version() {
    // Manual, "21 - Read Firmware Version" and "90 - Read Status": before 4.1.34 the status
    // word is 16 bits, in the layout of the older libraries.
    let mut config = config();
    config.settings.firmware = "4.1.33".to_owned();
    let emulator = Emulator::new(
        &config,
        Wiring::SharedBus,
        Faults::new(FaultConfig::default()),
    )
    .expect("ok");
    let time = VirtualTime::new();
    let bus = SimBus::new(emulator, time.clone(), 115_200);
    let mut c = ClientBuilder::new().timeout(TIMEOUT).retries(0).build(bus);
    assert_eq!(
        c.read_version(0x80).expect("version"),
        "USB Roboclaw 2x15a v4.1.33"
    );
    c.write(
        0x80,
        &Request::SetMainBatteryLimits {
            min: 130,
            max: 340,
            auto_offset: None,
        },
    )
    .expect("acked");
    assert_eq!(
        c.read_status_with_width(0x80, StatusWidth::Bits16)
            .expect("16-bit status"),
        StatusWord::Bits16(LegacyStatus::MAIN_BATTERY_LOW_WARNING)
    );
    assert_eq!(
        c.read_status_with_width(0x81, StatusWidth::Bits16)
            .expect("16-bit status"),
        StatusWord::Bits16(LegacyStatus::empty())
    );
    // A read sized for 32 bits gets 2 bytes and a CRC, then nothing: it times out.
    let err = c.read_status(0x80).expect_err("times out");
    assert_eq!(err.kind(), ErrorKind::Timeout, "{err}");
    // The default firmware answers 32 bits, to both reads.
    let (mut c, _) = client();
    assert_eq!(
        c.read_version(0x80).expect("version"),
        plant_emulator::VERSION
    );
    assert_eq!(
        c.read_status_with_width(0x80, StatusWidth::Bits32)
            .expect("32-bit status"),
        StatusWord::Bits32(c.read_status(0x80).expect("status"))
    );
}

#[test]
fn two_reads_sent_together_to_two_controllers_garble_each_other_on_the_shared_bus() {
    use roboclaw_driver::{parse_reply, Command, Transport};
    let (mut c, _) = client();
    // Counts with ones in every byte: zeros would survive the wired AND unchanged.
    c.set_encoder_m1(0x80, 0x3C5A_A53C).expect("set");
    c.set_encoder_m2(0x80, 0x5AA5_C33C).expect("set");
    c.set_encoder_m1(0x81, 0x7E81_18E7).expect("set");
    c.set_encoder_m2(0x81, 0x6699_0FF0).expect("set");
    // The second controller hears its request land two bytes into the first one's reply.
    let bus = c.transport_mut();
    bus.write_all(&[0x80, 78, 0x81, 78]).expect("write");
    let mut got = Vec::new();
    let mut buf = [0u8; 64];
    loop {
        let n = bus.read(&mut buf, TIMEOUT).expect("read");
        if n == 0 {
            break;
        }
        got.extend_from_slice(&buf[..n]);
    }
    assert_eq!(c.transport().collisions(), 1);
    assert!(
        got.len() >= 10,
        "the line carried bytes all along: {got:02X?}"
    );
    let first = parse_reply(0x80, Command::ReadEncoders, &got[..10]);
    let second = parse_reply(0x81, Command::ReadEncoders, &got[got.len() - 10..]);
    assert!(
        first.is_err() && second.is_err(),
        "neither reply checks: {first:?} {second:?} from {got:02X?}"
    );
}

#[test]
fn a_burst_of_duty_writes_to_three_controllers_is_acknowledged_whole_and_applied() {
    let (mut c, _) = client();
    let writes: Vec<(u8, Request)> = [(0x80, 1000), (0x81, -2000), (0x82, 3000)]
        .into_iter()
        .map(|(address, duty)| {
            (
                address,
                Request::DutyM1M2 {
                    m1: duty,
                    m2: -duty,
                },
            )
        })
        .collect();
    c.write_pipelined(&writes).expect("acknowledged");
    assert_eq!(c.transport().collisions(), 0);
    assert_eq!(c.stats().retries, 0);
    assert_eq!(c.stats().transactions, 3);
    // The duty ramps at the default duty acceleration; after 100 ms every one is there.
    c.transport().time().advance(Duration::from_millis(100));
    for (address, request) in &writes {
        let Request::DutyM1M2 { m1, m2 } = *request else {
            unreachable!()
        };
        assert_eq!(
            c.read_pwms(*address).expect("pwms"),
            (m1, m2),
            "{address:#04X}"
        );
    }
}
