//! Hardening through the real binaries on a pty: every stop signal ends `run`, `follow` and
//! `home` with duty 0 acknowledged; a board that hangs mid-transaction cannot make the loop deaf
//! to them; link settings, durations and holds are bounded at the edge; an interrupted `home`
//! and an operator-ended `follow` exit as documented; error lines stay one printable line; and
//! a telemetry pipe whose reader pauses holds up no cycle and loses no row.

use std::io::{BufRead as _, BufReader};
use std::thread::sleep;
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;
use roboclaw_driver::Request;
use stewart_hil_tests::trace;
use stewart_hil_tests::{as_strs, Counters, EmulatorProcess, Finished, PlatformCtl, Rig};

/// Longest a run may take to start moving the legs.
const MOTION_LIMIT: Duration = Duration::from_secs(15);
/// Longest a stopped run may take to exit.
const EXIT_LIMIT: Duration = Duration::from_secs(15);
/// Exit status of a refusal before motion.
const EXIT_ERROR: i32 = 1;
/// Exit status of a usage error.
const EXIT_USAGE: i32 = 2;
/// Exit status of a run stopped after motion with every duty 0 acknowledged.
const EXIT_STOPPED: i32 = 3;
/// Exit status of a stop not acknowledged.
const EXIT_STOP_UNCONFIRMED: i32 = 4;

/// Every controller's last duty command in the trace is 0 on both channels, after it was
/// driven, and nothing drove a motor after the last stop.
fn assert_left_at_duty_0(rig: &Rig, what: &str) {
    let sent = trace::requests(&rig.trace().expect("trace")).expect("requests decode");
    let duties = trace::duty_pairs(&sent);
    for (address, _) in rig.legs().expect("legs").controllers {
        let pairs = duties.get(&address).map(Vec::as_slice).unwrap_or_default();
        assert!(
            pairs.iter().any(|&(m1, m2)| m1 != 0 || m2 != 0),
            "{what}: {address:#04X} was driven"
        );
        assert_eq!(
            pairs.last(),
            Some(&(0, 0)),
            "{what}: the last duty to {address:#04X} is 0"
        );
    }
    assert!(
        trace::stopped_after_last_motion(&sent),
        "{what}: nothing drove after the stop"
    );
}

/// Stderr holds no panic and no backtrace.
fn assert_no_panic(done: &Finished) {
    for word in ["panicked", "RUST_BACKTRACE", "stack backtrace"] {
        assert!(!done.stderr.contains(word), "{}", done.output());
    }
}

/// Starts `args` against a fresh emulator, waits for motion and a little more, sends `sig`.
fn signalled(rig: &Rig, args: &[String], sig: Signal) -> (Finished, EmulatorProcess) {
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let ctl = PlatformCtl::spawn(rig.scratch.dir(), &as_strs(args)).expect("platform-ctl");
    trace::wait_for_motion(&rig.trace, MOTION_LIMIT).expect("the legs move");
    sleep(Duration::from_millis(300));
    ctl.signal(sig).expect("signal sent");
    let done = ctl.wait(EXIT_LIMIT).expect("platform-ctl exits");
    (done, emulator)
}

#[test]
fn sighup_sigquit_and_sigterm_end_a_run_as_ctrl_c_does() {
    for sig in [Signal::SIGHUP, Signal::SIGQUIT, Signal::SIGTERM] {
        let rig = Rig::new(&format!("signal-{sig}"), &[]).expect("rig");
        let args = rig.run_args(&rig.link.display().to_string(), "dz=50", "20");
        let (done, emulator) = signalled(&rig, &args, sig);
        assert_eq!(done.code(), Some(EXIT_STOPPED), "{sig}: {}", done.output());
        assert_eq!(
            done.stderr.trim_end(),
            "platform-ctl: stopped: interrupted",
            "{sig}"
        );
        let counters = Counters::parse(&done.stdout).expect("summary printed");
        assert_eq!(
            rig.rows().expect("telemetry").len() as u64,
            counters.cycles,
            "{sig}: every row flushed"
        );
        emulator.terminate().expect("emulator stops");
        assert_left_at_duty_0(&rig, sig.as_ref());
    }
}

#[test]
fn an_endless_follow_ended_by_sighup_exits_0_at_duty_0() {
    let rig = Rig::new("follow-hup", &[]).expect("rig");
    let link = rig.link.display().to_string();
    let mut args = rig.follow_args(&link, "1");
    // Endless: no --duration.
    let at = args.iter().position(|a| a == "--duration").expect("flag");
    args.drain(at..at + 2);
    args.extend(["--rt-priority", "0"].map(str::to_owned));
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let ctl = PlatformCtl::spawn(rig.scratch.dir(), &as_strs(&args)).expect("platform-ctl");
    // The follower holds home with the loop running: duty commands flow (zero or not).
    let begun = Instant::now();
    while trace::read_so_far(&rig.trace)
        .map(|r| {
            r.iter()
                .filter(|r| r.cmd == roboclaw_driver::Command::DutyM1M2.number())
                .count()
        })
        .unwrap_or(0)
        < 60
    {
        assert!(begun.elapsed() < MOTION_LIMIT, "the loop started");
        sleep(Duration::from_millis(50));
    }
    ctl.signal(Signal::SIGHUP).expect("signal sent");
    let done = ctl.wait(EXIT_LIMIT).expect("platform-ctl exits");
    assert_eq!(done.code(), Some(0), "{}", done.output());
    assert!(done.stderr.is_empty(), "{}", done.output());
    emulator.terminate().expect("emulator stops");
    let sent = trace::requests(&rig.trace().expect("trace")).expect("requests decode");
    let last = trace::duty_pairs(&sent);
    for (address, pairs) in last {
        assert_eq!(pairs.last(), Some(&(0, 0)), "{address:#04X} left at duty 0");
    }
}

#[test]
fn home_interrupted_while_it_seeks_exits_3_naming_homing_at_duty_0() {
    let rig = Rig::new("home-int", &[]).expect("rig");
    let args = [
        "home",
        "--config",
        &rig.config.display().to_string(),
        "--port",
        &rig.link.display().to_string(),
        "--rt-priority",
        "0",
    ]
    .map(str::to_owned)
    .to_vec();
    let (done, emulator) = signalled(&rig, &args, Signal::SIGINT);
    assert_eq!(done.code(), Some(EXIT_STOPPED), "{}", done.output());
    assert_eq!(
        done.stderr.trim_end(),
        "platform-ctl: stopped: homing: interrupted",
        "{}",
        done.output()
    );
    emulator.terminate().expect("emulator stops");
    assert_left_at_duty_0(&rig, "home");
}

#[test]
fn a_board_that_hangs_mid_run_cannot_make_the_loop_deaf_to_a_signal() {
    let rig = Rig::new("hung-board", &[]).expect("rig");
    let link = rig.link.display().to_string();
    let args = rig.run_args(&link, "dz=50", "20");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let ctl = PlatformCtl::spawn(rig.scratch.dir(), &as_strs(&args)).expect("platform-ctl");
    trace::wait_for_motion(&rig.trace, MOTION_LIMIT).expect("the legs move");
    sleep(Duration::from_millis(300));
    emulator.signal(Signal::SIGSTOP).expect("emulator stopped");
    ctl.signal(Signal::SIGINT).expect("SIGINT sent");
    let sent = Instant::now();
    let done = ctl.wait(EXIT_LIMIT);
    let took = sent.elapsed();
    emulator.signal(Signal::SIGCONT).expect("emulator resumed");
    let done = done.expect("platform-ctl exits");
    // The final duty 0 cannot reach a board that does not answer: exit 4, said on stderr.
    assert_eq!(
        done.code(),
        Some(EXIT_STOP_UNCONFIRMED),
        "{}",
        done.output()
    );
    assert!(
        done.stderr
            .contains("the final duty 0 was not acknowledged"),
        "{}",
        done.output()
    );
    assert_no_panic(&done);
    // One bus operation's worst case is inside 150 ms, the stop's own attempts as long
    // again; a loop that sat in one transaction took 20-25 s here with `timeout_ms = 5000`.
    assert!(
        took < Duration::from_secs(3),
        "exited {took:?} after SIGINT"
    );
    emulator.terminate().expect("emulator stops");
}

/// `run` on a port that does not exist with the rig's config edited by `edits`.
fn refused_run(name: &str, edits: &[(&str, &str)]) -> Finished {
    let rig = Rig::new(name, edits).expect("rig");
    let args = rig.run_args("/dev/does-not-exist", "dz=10", "1");
    PlatformCtl::run(rig.scratch.dir(), &as_strs(&args), EXIT_LIMIT).expect("run ends")
}

#[test]
fn link_settings_that_could_hold_the_loop_past_the_command_gap_are_refused_at_the_edge() {
    let cases: [(&str, (&str, &str), &[&str]); 4] = [
        (
            "retries-huge",
            ("retries = 1 ", "retries = 4294967295 "),
            &["link.retries", "4294967295", "0..=10"],
        ),
        (
            "timeout-huge",
            ("timeout_ms = 20 ", "timeout_ms = 5000 "),
            &["link.timeout_ms", "5000"],
        ),
        (
            "attempts-over-gap",
            ("timeout_ms = 20 ", "timeout_ms = 100 "),
            &["link.timeout_ms", "200 ms", "150 ms"],
        ),
        // Each attempt fits, three of them on the shared port do not.
        (
            "operation-over-gap",
            ("timeout_ms = 20 ", "timeout_ms = 40 "),
            &["link.timeout_ms 40", "3 transactions", "252 ms", "150 ms"],
        ),
    ];
    for (name, edit, says) in cases {
        let done = refused_run(name, &[edit]);
        assert_eq!(done.code(), Some(EXIT_ERROR), "{name}: {}", done.output());
        assert_eq!(done.stderr.lines().count(), 1, "{name}: {}", done.output());
        assert!(
            !done.stderr.contains("cannot open port"),
            "{name}: refused before the port: {}",
            done.output()
        );
        for s in says {
            assert!(
                done.stderr.contains(s),
                "{name}: says `{s}`: {}",
                done.output()
            );
        }
    }
}

#[test]
fn out_of_range_durations_and_holds_are_usage_errors_not_panics() {
    let rig = Rig::new("bounds", &[]).expect("rig");
    let config = rig.config.display().to_string();
    let telemetry = rig.telemetry.display().to_string();
    let base = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = [
            "run",
            "--config",
            &config,
            "--port",
            "/dev/does-not-exist",
            "--step",
            "dz=10",
            "--telemetry",
            &telemetry,
        ]
        .map(str::to_owned)
        .to_vec();
        v.extend(extra.iter().map(|s| (*s).to_owned()));
        v
    };
    let cases: [(&[&str], &str); 4] = [
        (
            &[
                "--duration",
                "1",
                "--dashboard",
                "127.0.0.1:0",
                "--dashboard-hold",
                "1e20",
            ],
            "--dashboard-hold",
        ),
        (&["--duration", "-1"], "--duration"),
        (&["--duration", "0"], "--duration"),
        (&["--duration", "1e9"], "--duration"),
    ];
    for (extra, flag) in cases {
        let args = base(extra);
        let done = PlatformCtl::run(rig.scratch.dir(), &as_strs(&args), EXIT_LIMIT).expect("ends");
        assert_eq!(
            done.code(),
            Some(EXIT_USAGE),
            "{extra:?}: {}",
            done.output()
        );
        assert_eq!(
            done.stderr.lines().count(),
            1,
            "{extra:?}: {}",
            done.output()
        );
        assert!(
            done.stderr.starts_with("platform-ctl: usage: ") && done.stderr.contains(flag),
            "{extra:?}: {}",
            done.output()
        );
        assert_no_panic(&done);
    }
}

#[test]
fn error_lines_echo_input_as_one_short_printable_line() {
    let rig = Rig::new("echo", &[]).expect("rig");
    let config = rig.config.display().to_string();
    let telemetry = rig.telemetry.display().to_string();
    // A trajectory whose header holds a quoted newline and a NUL byte.
    let forged = rig.scratch.path("forged.csv");
    std::fs::write(
        &forged,
        b"\"t\nplatform-ctl: error: forged\",x\0,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n",
    )
    .expect("write the trajectory");
    let args = [
        "run",
        "--config",
        &config,
        "--port",
        "/dev/does-not-exist",
        "--trajectory",
        &forged.display().to_string(),
        "--duration",
        "1",
        "--telemetry",
        &telemetry,
    ];
    let done = PlatformCtl::run(rig.scratch.dir(), &args, EXIT_LIMIT).expect("ends");
    assert_eq!(done.code(), Some(EXIT_ERROR), "{}", done.output());
    assert_eq!(done.stderr.lines().count(), 1, "{}", done.output());
    assert!(
        !done.stderr.trim_end().chars().any(char::is_control),
        "{:?}",
        done.stderr
    );

    // A 10 MB config value comes back as a line a person can read.
    let huge = Rig::new(
        "echo-huge",
        &[(
            "baud = 115200",
            &format!("baud = \"{}\"", "9".repeat(10_000_000)),
        )],
    )
    .expect("rig");
    let args = huge.run_args("/dev/does-not-exist", "dz=10", "1");
    let done = PlatformCtl::run(huge.scratch.dir(), &as_strs(&args), EXIT_LIMIT).expect("ends");
    assert_eq!(done.code(), Some(EXIT_ERROR), "{}", &done.stderr[..200]);
    assert_eq!(done.stderr.lines().count(), 1);
    assert!(
        done.stderr.len() < 1000,
        "{} bytes: {}",
        done.stderr.len(),
        &done.stderr[..200]
    );
    assert!(done.stderr.contains("characters ...]"), "{}", done.stderr);
}

#[test]
fn a_telemetry_pipe_whose_reader_pauses_holds_up_no_cycle_and_loses_no_row() {
    let rig = Rig::new("fifo", &[]).expect("rig");
    let fifo = rig.scratch.path("telemetry.fifo");
    nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::from_bits_truncate(0o600)).expect("mkfifo");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let mut args = rig.run_args(&emulator.port(), "dz=50", "6");
    let at = args.iter().position(|a| a == "--telemetry").expect("flag") + 1;
    args[at] = fifo.display().to_string();
    let ctl = PlatformCtl::spawn(rig.scratch.dir(), &as_strs(&args)).expect("platform-ctl");
    // The reader takes the header, then pauses 3 s (past the pipe's 64 KiB), then reads on.
    let reader = std::thread::spawn(move || {
        let mut lines = BufReader::new(std::fs::File::open(&fifo).expect("open the fifo")).lines();
        let header = lines.next().expect("a header").expect("read");
        sleep(Duration::from_secs(3));
        let mut rows = 0_usize;
        for line in lines {
            line.expect("read");
            rows += 1;
        }
        (header, rows)
    });
    let done = ctl
        .wait(Duration::from_secs(30))
        .expect("platform-ctl exits");
    let (header, rows) = reader.join().expect("reader");
    assert_eq!(done.code(), Some(0), "{}", done.output());
    assert!(header.starts_with("t_s,cycle,"), "{header}");
    let counters = Counters::parse(&done.stdout).expect("summary printed");
    assert_eq!(rows as u64, counters.cycles, "the reader got every row");
    emulator.terminate().expect("emulator stops");

    // No gap between two duty frames to any board near the 150 ms command-gap limit.
    let sent = trace::requests(&rig.trace().expect("trace")).expect("requests decode");
    for (address, _) in rig.legs().expect("legs").controllers {
        let at: Vec<u64> = sent
            .iter()
            .filter(|s| s.addr == address && matches!(s.request, Request::DutyM1M2 { .. }))
            .map(|s| s.t_us)
            .collect();
        let worst = at.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0);
        assert!(
            worst < 150_000,
            "{address:#04X}: {worst} µs between duty frames"
        );
    }
    assert!(
        trace::stopped_after_last_motion(&sent),
        "the run ended at duty 0"
    );
}
