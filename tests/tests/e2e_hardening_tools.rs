//! The tools beside the control binary, probed with bad or careless input, the real binaries on
//! a pty: `plant-emulator` refuses line and fault parameters its line model cannot hold (and a
//! baud no RoboClaw runs at) in one line, never panicking, and refuses a link another live
//! emulator serves; `roboclaw duty` arms the board's serial timeout so the motor stops by
//! itself; `roboclaw` refuses retries and timeouts that would let one command hang.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use plant_emulator::process::wait_or_kill;
use plant_emulator::Direction;
use roboclaw_driver::Request;
use stewart_hil_tests::trace;
use stewart_hil_tests::{binary, Rig, EMULATOR, ROBOCLAW};

/// Longest any of these commands may take; none of them waits on anything long.
const LIMIT: Duration = Duration::from_secs(30);
/// Exit status of a command line that does not parse (clap's usage error).
const EXIT_USAGE: i32 = 2;
/// Exit status of an error after parsing.
const EXIT_ERROR: i32 = 1;
/// Longest the trace may take to show the serial timeout firing.
const TIMEOUT_SEEN_LIMIT: Duration = Duration::from_secs(10);

/// How a short-lived command ended.
#[derive(Debug)]
struct Ended {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

impl Ended {
    /// The non-empty lines of stderr.
    fn stderr_lines(&self) -> Vec<&str> {
        self.stderr
            .lines()
            .filter(|l| !l.trim().is_empty())
            .collect()
    }
}

/// Runs `bin` with `args` to its end (killed after [`LIMIT`], which fails the test), with
/// backtraces asked for, so a panic could not hide.
fn run(bin: &str, args: &[&str]) -> Ended {
    let mut child = Command::new(binary(bin).expect("binary found or built"))
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .env_remove("RUST_LOG")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let status = wait_or_kill(&mut child, LIMIT).expect("wait");
    let status = status.unwrap_or_else(|| panic!("{bin} {args:?} still running after {LIMIT:?}"));
    let mut stdout = String::new();
    let mut stderr = String::new();
    if let Some(mut out) = child.stdout.take() {
        out.read_to_string(&mut stdout).expect("stdout");
    }
    if let Some(mut err) = child.stderr.take() {
        err.read_to_string(&mut stderr).expect("stderr");
    }
    Ended {
        code: status.code(),
        stdout,
        stderr,
    }
}

/// No panic message and no backtrace anywhere in what a command printed.
fn assert_no_panic(ended: &Ended) {
    for text in [&ended.stdout, &ended.stderr] {
        for sign in ["panicked", "RUST_BACKTRACE", "stack backtrace"] {
            assert!(!text.contains(sign), "{sign}: {ended:?}");
        }
    }
}

/// A usage refusal: exit 2, one line naming `flag` with the pointer to --help.
fn assert_usage_refusal(ended: &Ended, flag: &str) {
    assert_no_panic(ended);
    assert_eq!(ended.code, Some(EXIT_USAGE), "{ended:?}");
    let lines = ended.stderr_lines();
    assert_eq!(lines.len(), 1, "{ended:?}");
    assert!(lines[0].contains(": usage: invalid value"), "{ended:?}");
    assert!(lines[0].contains(flag), "names {flag}: {ended:?}");
    assert!(lines[0].ends_with(" --help')"), "{ended:?}");
}

fn emulator_args<'a>(rig: &'a Rig, link: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let config = rig.config.to_str().expect("utf-8 path");
    [&["--config", config, "--link", link][..], extra].concat()
}

#[test]
fn line_and_fault_parameters_beyond_the_line_model_are_refused_in_one_line_without_a_panic() {
    let rig = Rig::new("tools-emu-bounds", &[]).expect("rig");
    let link = rig.link.to_str().expect("utf-8 path");
    let cases: [(&[&str], &str); 9] = [
        (
            &["--baud", "115200", "--stall-ms", "18446744073709551615"],
            "--stall-ms",
        ),
        (
            &["--baud", "115200", "--stall-ms", "100000000"],
            "--stall-ms",
        ),
        (&["--baud", "0"], "--baud"),
        (&["--baud", "4294967295"], "--baud"),
        (&["--latency-us", "18446744073709551615"], "--latency-us"),
        (&["--spin-us", "1000000000"], "--spin-us"),
        (&["--drop", "2"], "--drop"),
        (&["--corrupt", "NaN"], "--corrupt"),
        (&["--rt-priority", "200"], "--rt-priority"),
    ];
    for (extra, flag) in cases {
        let ended = run(EMULATOR, &emulator_args(&rig, link, extra));
        assert_usage_refusal(&ended, flag);
        assert!(!ended.stdout.contains("ready"), "{ended:?}");
        assert!(
            std::fs::symlink_metadata(&rig.link).is_err(),
            "{extra:?}: no link made"
        );
    }
    let ended = run(
        EMULATOR,
        &emulator_args(&rig, link, &["--power-up-stroke", "1e9"]),
    );
    assert_no_panic(&ended);
    assert_eq!(ended.code, Some(EXIT_ERROR), "{ended:?}");
    assert_eq!(ended.stderr_lines().len(), 1, "{ended:?}");
    assert!(ended.stderr.contains("--power-up-stroke"), "{ended:?}");

    // One path twice in --links would lock itself out: said as what it is.
    let config = rig.config.to_str().expect("utf-8 path");
    let other = rig.scratch.path("other");
    let links = format!("{link},{link},{}", other.display());
    let ended = run(EMULATOR, &["--config", config, "--links", &links]);
    assert_no_panic(&ended);
    assert_eq!(ended.code, Some(EXIT_ERROR), "{ended:?}");
    assert_eq!(
        ended.stderr_lines(),
        [format!("plant-emulator: error: --links names {link} twice")],
        "{ended:?}"
    );
}

#[test]
fn at_the_longest_stall_two_reads_to_two_addresses_leave_the_emulator_answering() {
    let rig = Rig::new("tools-emu-stall", &[]).expect("rig");
    let emulator = rig
        .emulator(&["--stall-ms", "10000"])
        .expect("emulator ready");
    let port = emulator.port();
    // Each reply stalls mid-way for 10 s; the second controller answers over the first's
    // tail still due on the shared wire, and the line model merges the two.
    for address in ["0x80", "0x81"] {
        let ended = run(
            ROBOCLAW,
            &[
                "--port",
                &port,
                "--timeout-ms",
                "50",
                "--retries",
                "0",
                "--address",
                address,
                "encoders",
            ],
        );
        assert_no_panic(&ended);
        assert_eq!(ended.code, Some(EXIT_ERROR), "the reply stalls: {ended:?}");
    }
    let records = trace::read_so_far(&rig.trace).expect("trace");
    let answered: Vec<u8> = records
        .iter()
        .filter(|r| r.dir == Direction::Out)
        .map(|r| r.addr)
        .collect();
    assert_eq!(answered, [0x80, 0x81], "{records:?}");
    let status = emulator
        .terminate()
        .expect("the emulator still runs and stops");
    assert!(status.success(), "{status:?}");
    let stderr = std::fs::read_to_string(rig.link.with_extension("stderr")).expect("stderr");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn a_second_emulator_on_a_live_link_is_refused_while_the_first_keeps_answering() {
    let rig = Rig::new("tools-emu-twice", &[]).expect("rig");
    let first = rig.emulator(&[]).expect("first emulator ready");
    let port = first.port();
    let pty = std::fs::read_link(&rig.link).expect("the link points at the first's pty");
    let ended = run(EMULATOR, &emulator_args(&rig, &port, &["--baud", "115200"]));
    assert_no_panic(&ended);
    assert_eq!(ended.code, Some(EXIT_ERROR), "{ended:?}");
    let lines = ended.stderr_lines();
    assert_eq!(lines.len(), 1, "{ended:?}");
    assert!(lines[0].starts_with("plant-emulator: error: "), "{ended:?}");
    assert!(lines[0].contains(&port), "names the link: {ended:?}");
    assert!(
        lines[0].contains("served by another plant-emulator (pid "),
        "{ended:?}"
    );
    assert!(!ended.stdout.contains("ready"), "{ended:?}");
    assert_eq!(
        std::fs::read_link(&rig.link).expect("link"),
        pty,
        "the link still points at the first"
    );
    let version = run(
        ROBOCLAW,
        &["--port", &port, "--timeout-ms", "200", "version"],
    );
    assert_eq!(
        version.code,
        Some(0),
        "the first still answers: {version:?}"
    );
    assert!(version.stdout.contains("v4."), "{version:?}");

    // One that died leaves its link and lock behind; a new one takes them over.
    first.kill().expect("killed");
    assert!(
        std::fs::symlink_metadata(&rig.link).is_ok(),
        "stale link left"
    );
    let second = rig
        .emulator(&[])
        .expect("a dead emulator's link is taken over");
    let version = run(
        ROBOCLAW,
        &["--port", &port, "--timeout-ms", "200", "version"],
    );
    assert_eq!(version.code, Some(0), "{version:?}");
    second.terminate().expect("stops");
    assert!(
        std::fs::symlink_metadata(&rig.link).is_err(),
        "link removed"
    );
    assert!(
        !lock_file(&rig.link).exists(),
        "lock file removed with the link"
    );
}

fn lock_file(link: &Path) -> std::path::PathBuf {
    let mut name = link.as_os_str().to_owned();
    name.push(".lock");
    name.into()
}

#[test]
fn roboclaw_duty_arms_the_serial_timeout_first_so_the_motor_stops_by_itself() {
    let rig = Rig::new("tools-duty", &[]).expect("rig");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let port = emulator.port();
    let ended = run(ROBOCLAW, &["--port", &port, "duty", "m1", "5000"]);
    assert_no_panic(&ended);
    assert_eq!(ended.code, Some(0), "{ended:?}");
    assert!(ended.stdout.contains("serial timeout 300 ms"), "{ended:?}");

    // Nothing else talks to the board: its serial timeout must stop the motor.
    let started = Instant::now();
    let records = loop {
        let records = trace::read_so_far(&rig.trace).expect("trace");
        if !trace::serial_timeouts(&records).is_empty() {
            break records;
        }
        assert!(
            started.elapsed() < TIMEOUT_SEEN_LIMIT,
            "no serial timeout fired: {records:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    emulator.terminate().expect("emulator stops");
    let sent = trace::requests(&records).expect("requests decode");
    let requests: Vec<(u8, Request)> = sent.iter().map(|s| (s.addr, s.request)).collect();
    assert_eq!(
        requests,
        [
            (0x80, Request::SetSerialTimeout { tenths: 3 }),
            (0x80, Request::DutyM1(5000)),
        ],
        "armed before driving"
    );
    let timeouts = trace::serial_timeouts(&records);
    assert_eq!(timeouts.len(), 1, "{timeouts:?}");
    let (address, stopped_us) = timeouts[0];
    assert_eq!(address, 0x80);
    assert!(
        stopped_us > sent[1].t_us,
        "stopped after the duty: {records:?}"
    );
}

#[test]
fn roboclaw_refuses_retries_and_timeouts_that_would_let_one_command_hang() {
    let rig = Rig::new("tools-cli-bounds", &[]).expect("rig");
    // A port that does not exist: the refusal comes before the port is opened.
    let missing = rig.scratch.path("no-such-tty");
    let missing = missing.to_str().expect("utf-8 path");
    for (args, flag) in [
        (&["--retries", "4294967295"][..], "--retries"),
        (&["--retries", "11"], "--retries"),
        (&["--timeout-ms", "18446744073709551615"], "--timeout-ms"),
        (&["--timeout-ms", "1001"], "--timeout-ms"),
        (&["--timeout-ms", "0"], "--timeout-ms"),
        (&["--baud", "0"], "--baud"),
    ] {
        let ended = run(
            ROBOCLAW,
            &[&["--port", missing][..], args, &["encoders"]].concat(),
        );
        assert_usage_refusal(&ended, flag);
        assert_eq!(ended.stdout, "", "{ended:?}");
    }
    let ended = run(
        ROBOCLAW,
        &[
            "--port",
            missing,
            "duty",
            "m1",
            "5000",
            "--serial-timeout-ms",
            "50",
        ],
    );
    assert_usage_refusal(&ended, "--serial-timeout-ms");
}
