//! How a run ends when something dies or is stopped, the real binaries on a pty: the emulator
//! killed mid-run, Ctrl-C (SIGINT) to `platform-ctl`, and `platform-ctl` killed outright; and
//! a killed emulator reads as a disconnected port in the driver.

use std::thread::sleep;
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;
use plant_emulator::Direction;
use roboclaw_driver::{Client, ErrorKind, Request, SerialTransport, Status};
use stewart_hil_tests::trace::{self, FAULT_NONE};
use stewart_hil_tests::{as_strs, Counters, PlatformCtl, Rig};

/// Longest a run may take to start moving the legs.
const MOTION_LIMIT: Duration = Duration::from_secs(15);
/// Longest a stopped run may take to exit.
const EXIT_LIMIT: Duration = Duration::from_secs(15);
/// The serial timeout the shipped config arms (`serial_timeout_ms`).
const SERIAL_TIMEOUT: Duration = Duration::from_millis(300);
/// The shipped `max_failed_cycles`.
const MAX_FAILED_CYCLES: usize = 3;
/// Counts in 0.05 mm (eq. 8: 0.000813 mm per count).
const COUNTS_AT_REST: i32 = 61;
/// Control period at the shipped 100 Hz, s.
const PERIOD_S: f64 = 0.01;

fn client(rig: &Rig) -> Client<SerialTransport> {
    Client::builder()
        .timeout(Duration::from_millis(50))
        .retries(2)
        .open(&rig.link.display().to_string(), 115_200)
        .expect("open the emulator's pty")
}

#[test]
fn emulator_killed_mid_run_stops_the_run_within_a_few_cycles_with_telemetry_flushed_and_the_reason()
{
    let rig = Rig::new("emu-killed", &[]).expect("rig");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let args = rig.run_args(&emulator.port(), "dz=50", "20");
    let ctl = PlatformCtl::spawn(rig.scratch.dir(), &as_strs(&args)).expect("platform-ctl");
    trace::wait_for_motion(&rig.trace, MOTION_LIMIT).expect("the legs move");
    sleep(Duration::from_millis(500));
    let killed = Instant::now();
    emulator.kill().expect("emulator killed");
    let done = ctl.wait(EXIT_LIMIT).expect("platform-ctl exits");
    let noticed = killed.elapsed();

    // The final duty 0 cannot reach a dead link: exit 4 says a motor may still be driving.
    assert_eq!(done.code(), Some(4), "{}", done.output());
    assert!(
        done.stderr
            .contains(&format!("{MAX_FAILED_CYCLES} failed cycles in a row")),
        "the reason is given: {}",
        done.output()
    );
    assert!(
        ["disconnected", "timed out", "serial port error"]
            .iter()
            .any(|reason| done.stderr.contains(reason)),
        "the reason names the link failure: {}",
        done.output()
    );
    assert!(
        noticed < Duration::from_secs(2),
        "exited {noticed:?} after the kill"
    );

    let counters = Counters::parse(&done.stdout).expect("summary printed");
    let rows = rig.rows().expect("telemetry flushed and readable");
    assert_eq!(
        rows.len() as u64,
        counters.cycles,
        "every cycle's row was flushed"
    );
    let first_failed = rows
        .iter()
        .position(|r| r.failed)
        .expect("failed cycles logged");
    assert!(first_failed > 20, "the run was going before the kill");
    assert_eq!(
        rows.len() - first_failed,
        MAX_FAILED_CYCLES,
        "it stopped at the first streak of {MAX_FAILED_CYCLES} failed cycles"
    );
    let last_good = &rows[first_failed - 1];
    let last = rows.last().expect("rows");
    assert!(
        last.time_s - last_good.time_s < (MAX_FAILED_CYCLES as f64 + 2.0) * PERIOD_S + 0.1,
        "noticed {} s after the last good cycle",
        last.time_s - last_good.time_s
    );
}

#[test]
fn sigint_to_platform_ctl_writes_duty_0_to_every_channel_before_it_exits() {
    let rig = Rig::new("sigint", &[]).expect("rig");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let args = rig.run_args(&emulator.port(), "dz=50", "20");
    let ctl = PlatformCtl::spawn(rig.scratch.dir(), &as_strs(&args)).expect("platform-ctl");
    trace::wait_for_motion(&rig.trace, MOTION_LIMIT).expect("the legs move");
    sleep(Duration::from_millis(200));
    ctl.signal(Signal::SIGINT).expect("SIGINT sent");
    let done = ctl.wait(EXIT_LIMIT).expect("platform-ctl exits");
    // Stopped by a safety rule (Ctrl-C) with every duty 0 acknowledged: exit 3.
    assert_eq!(done.code(), Some(3), "{}", done.output());
    assert!(done.stderr.contains("interrupted"), "{}", done.output());
    let counters = Counters::parse(&done.stdout).expect("summary printed");
    assert_eq!(
        rig.rows().expect("telemetry").len() as u64,
        counters.cycles,
        "telemetry flushed"
    );

    // What the controllers see after the exit: both motors of each at duty 0, once the stop
    // has ramped out at the factory duty acceleration (full duty to 0 in 50 ms).
    std::thread::sleep(std::time::Duration::from_millis(60));
    let mut port = client(&rig);
    for (address, _) in rig.legs().expect("legs").controllers {
        assert_eq!(port.read_pwms(address).expect("cmd 48"), (0, 0));
    }
    drop(port);
    emulator.terminate().expect("emulator stops");

    let records = rig.trace().expect("trace");
    let sent = trace::requests(&records).expect("requests decode");
    let duties = trace::duty_pairs(&sent);
    for (address, _) in rig.legs().expect("legs").controllers {
        let pairs = &duties[&address];
        assert!(
            pairs.iter().any(|&(m1, m2)| m1 != 0 || m2 != 0),
            "{address:#04X} was driven before the interrupt"
        );
        assert_eq!(
            pairs.last(),
            Some(&(0, 0)),
            "the last duty written to {address:#04X} is 0 on both channels"
        );
        // The stop was acknowledged: the request's reply went out intact.
        let stop_at = records
            .iter()
            .rposition(|r| {
                r.dir == Direction::In
                    && r.addr == address
                    && r.cmd == roboclaw_driver::Command::DutyM1M2.number()
            })
            .expect("the stop request");
        let reply = records[stop_at + 1..]
            .iter()
            .find(|r| r.dir == Direction::Out && r.addr == address)
            .expect("the stop was answered");
        assert_eq!(reply.fault.as_deref(), Some(FAULT_NONE));
    }
    assert!(
        trace::stopped_after_last_motion(&sent),
        "nothing drove a motor after the stop"
    );
}

#[test]
fn platform_ctl_killed_leaves_the_serial_timeout_to_stop_the_motors_within_its_armed_time() {
    let rig = Rig::new("sigkill", &[]).expect("rig");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let args = rig.run_args(&emulator.port(), "dz=50", "20");
    let ctl = PlatformCtl::spawn(rig.scratch.dir(), &as_strs(&args)).expect("platform-ctl");
    trace::wait_for_motion(&rig.trace, MOTION_LIMIT).expect("the legs move");
    sleep(Duration::from_millis(100));
    ctl.signal(Signal::SIGKILL).expect("SIGKILL sent");
    let done = ctl.wait(EXIT_LIMIT).expect("platform-ctl dies");
    assert_eq!(done.status.code(), None, "ended by the signal");

    // Leave the line quiet past the armed timeout, then ask the controllers. How long this
    // test waits says nothing about the emulator; its trace below says when the stop came.
    sleep(SERIAL_TIMEOUT + Duration::from_millis(60));
    let mut port = client(&rig);
    let addresses: Vec<u8> = rig
        .legs()
        .expect("legs")
        .controllers
        .iter()
        .map(|c| c.0)
        .collect();
    for &address in &addresses {
        assert_eq!(
            port.read_pwms(address).expect("cmd 48"),
            (0, 0),
            "{address:#04X} stopped both motors"
        );
        // The manual's cmd 90 has no serial-timeout bit, and E-Stop is the S3/S4/S5 input.
        let status = port.read_status(address).expect("cmd 90");
        assert!(
            !status.contains(Status::E_STOP),
            "{address:#04X} raised E-Stop on a serial timeout: {status:?}"
        );
    }
    // The legs coast to rest (eq. 9's first-order part decays with 1/a = 78 ms): half a
    // second later they creep less than 0.05 mm in 100 ms, where driven they ran ~6 mm.
    sleep(Duration::from_millis(500));
    let counts = |port: &mut Client<SerialTransport>| -> Vec<(i32, i32)> {
        addresses
            .iter()
            .map(|&a| port.read_encoders(a).expect("cmd 78"))
            .collect()
    };
    let before = counts(&mut port);
    sleep(Duration::from_millis(100));
    let after = counts(&mut port);
    for (b, a) in before.iter().zip(&after) {
        let creep = (a.0 - b.0).abs().max((a.1 - b.1).abs());
        assert!(
            creep < COUNTS_AT_REST,
            "still moving: {before:?} -> {after:?}"
        );
    }
    drop(port);
    emulator.terminate().expect("emulator stops");

    // In the emulator's own time: the host's last frame left motors driven, and each
    // controller's serial timeout fired the armed time after the last frame addressed to it.
    let records = rig.trace().expect("trace");
    let sent = trace::requests(&records).expect("requests decode");
    let host_frames = sent
        .iter()
        .position(|s| s.request == Request::ReadPwms)
        .expect("this test's first query is in the trace");
    let host = &sent[..host_frames];
    let duties = trace::duty_pairs(host);
    assert!(
        duties
            .values()
            .any(|pairs| pairs.last().is_some_and(|&(m1, m2)| m1 != 0 || m2 != 0)),
        "the host died with motors driven: {:?}",
        duties.values().map(|p| p.last()).collect::<Vec<_>>()
    );
    let fired = trace::serial_timeouts(&records);
    let timeout_us = SERIAL_TIMEOUT.as_micros() as u64;
    for &address in &addresses {
        let last_host = host
            .iter()
            .rfind(|s| s.addr == address)
            .expect("the host talked to every controller");
        let at: Vec<u64> = fired
            .iter()
            .filter(|&&(a, _)| a == address)
            .map(|&(_, t)| t)
            .collect();
        assert_eq!(at.len(), 1, "{address:#04X} timed out once: {fired:?}");
        let after = at[0]
            .checked_sub(last_host.t_us)
            .expect("fired after the frame");
        assert!(
            (timeout_us..=timeout_us + 10_000).contains(&after),
            "{address:#04X} timed out {after} µs after the host's last frame"
        );
        // The stop is what this test's first query saw: PWM 0 on both channels.
        let pwms = records
            .iter()
            .find(|r| {
                r.dir == Direction::Out
                    && r.addr == address
                    && r.cmd == roboclaw_driver::Command::ReadPwms.number()
            })
            .expect("cmd 48 answered");
        assert!(pwms.t_us > at[0], "asked after the stop");
        assert_eq!(pwms.value, "Pwms{m1:0,m2:0}");
    }
}

#[test]
fn a_killed_emulator_reads_as_a_disconnected_port_not_as_an_io_error() {
    let rig = Rig::new("emu-gone", &[]).expect("rig");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let mut port = client(&rig);
    port.read_status(0x80).expect("the emulator answers");
    emulator.kill().expect("emulator killed");
    let err = port.read_encoders(0x80).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Disconnected, "{err}");
    assert_eq!(
        port.stats().retries,
        0,
        "a port that is gone is not retried"
    );
}
