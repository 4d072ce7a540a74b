//! The `roboclaw` binary against a pty: one where nothing answers, and one with a device side.

mod common;

use std::os::fd::AsFd;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{raw_pty, Device};

const BIN: &str = env!("CARGO_BIN_EXE_roboclaw");

#[test]
fn encoders_on_a_silent_port_times_out_after_its_retries_and_exits_non_zero() {
    let pty = raw_pty();
    let (timeout_ms, retries) = (200u64, 2u32);
    let started = Instant::now();
    let out = Command::new(BIN)
        .args(["--port", &pty.path, "--timeout-ms", &timeout_ms.to_string()])
        .args(["--retries", &retries.to_string(), "encoders"])
        .output()
        .unwrap();
    let elapsed = started.elapsed();
    assert_eq!(out.status.code(), Some(1), "a failed transaction exits 1");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1, "one clear line: {stderr}");
    assert!(stderr.starts_with("roboclaw: "), "{stderr}");
    assert!(stderr.contains("timed out"), "{stderr}");
    assert!(stderr.contains("0x80"), "{stderr}");

    // It tried exactly 1 + retries times, each waiting one timeout, and then gave up.
    let mut sent = [0u8; 64];
    let n = nix::unistd::read(pty.master.as_fd(), &mut sent).unwrap();
    assert_eq!(
        &sent[..n],
        [0x80, 0x4E].repeat(1 + retries as usize).as_slice()
    );
    let budget = Duration::from_millis(timeout_ms * u64::from(1 + retries));
    assert!(
        elapsed >= budget,
        "gave up after {elapsed:?}, before {budget:?}"
    );
    // Generous slack for process start-up on a loaded machine; the point is it does not hang.
    assert!(
        elapsed < budget + Duration::from_secs(5),
        "took {elapsed:?}"
    );
}

#[test]
fn cli_reads_and_drives_a_device_side_controller() {
    let pty = raw_pty();
    let _device = Device::spawn(pty.master, vec![0x80, 0x82]);
    let run_coded = |args: &[&str]| {
        let out = Command::new(BIN)
            .args(["--port", &pty.path, "--timeout-ms", "100", "--retries", "0"])
            .args(args)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        (out.status.code(), stdout, stderr)
    };
    let run = |args: &[&str]| {
        let (code, stdout, stderr) = run_coded(args);
        (code == Some(0), stdout, stderr)
    };

    let (ok, stdout, stderr) = run(&["--json", "encoders"]);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["m1"], 0);
    assert_eq!(v["address"], "0x80");

    let (ok, stdout, _) = run(&["--address", "0x82", "version"]);
    assert!(ok);
    assert_eq!(stdout.trim(), "USB Roboclaw 2x7a v4.1.34");

    let (ok, stdout, _) = run(&["status"]);
    assert!(ok);
    assert!(stdout.contains("MAIN_BATTERY_LOW_WARNING"), "{stdout}");

    // Refused while parsing the arguments (clap's usage exit code 2), before the port is used:
    // one line that names the value and the range and points to --help.
    let (code, stdout, stderr) = run_coded(&["duty", "m1", "-32768"]);
    assert_eq!(code, Some(2), "duty -32768 must be refused: {stderr}");
    assert_eq!(stdout, "");
    assert_eq!(
        stderr.lines().collect::<Vec<_>>(),
        ["roboclaw: usage: invalid value '-32768' for '<VALUE>': -32768 is not in -32767..=32767 (see 'roboclaw --help')"],
        "{stderr}"
    );

    let (ok, stdout, stderr) = run(&["duty-accel", "m2", "1234"]);
    assert!(ok, "{stderr}");
    assert_eq!(stdout.trim(), "m2 default duty accel 1234");
    let (ok, stdout, stderr) = run(&["--json", "settings"]);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["default_duty_accel"], serde_json::json!([0, 1234]));
    assert_eq!(v["default_speed"], serde_json::json!([100, 200]));
    assert_eq!(v["pin_modes"], serde_json::json!([0, 1, 2]));
    assert_eq!(v["deadband"]["forward"], 30);
    assert_eq!(v["encoder_modes"], serde_json::json!([0x81, 0]));
    assert_eq!(v["config"], 3);

    let (ok, stdout, _) = run(&["--json", "scan"]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let found: Vec<_> = v["controllers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["address"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(found, ["0x80", "0x82"]);
}

#[test]
fn logs_to_a_pipe_carry_no_colour_codes() {
    // stderr is a pipe here, as in `roboclaw ... 2>log`; the retries log at debug level.
    let pty = raw_pty();
    let out = Command::new(BIN)
        .env("RUST_LOG", "debug")
        .env_remove("NO_COLOR")
        .args(["--port", &pty.path, "--timeout-ms", "20", "--retries", "1"])
        .arg("encoders")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("retrying"),
        "no log lines to check: {stderr}"
    );
    assert!(
        !out.stderr.windows(2).any(|w| w == b"\x1b["),
        "ANSI escape codes in piped logs: {stderr:?}"
    );
}
