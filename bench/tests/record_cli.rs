//! `bench record-step` end to end: the binary records a step from the `plant-emulator` binary
//! on a pty (115200 baud) into a CSV that `bench identify`'s reader accepts, and refuses a
//! voltage the supply cannot give before it touches the port.
//!
//! The emulator binary is found in this test's target directory: `cargo build -p
//! plant-emulator` (or a workspace build) puts it there.

mod common;

use std::path::Path;
use std::process::Command;

use identify::StepRecord;

use common::{scratch, start_emulator, SHIPPED};

fn record_step(port: &Path, voltage: &str, out: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(["record-step", "--config", SHIPPED])
        .args(["--port", port.to_str().expect("utf-8 path")])
        .args(["--leg", "2", "--voltage", voltage, "--duration", "0.3"])
        .args(["--out", out.to_str().expect("utf-8 path")])
        .output()
        .expect("bench runs")
}

#[test]
fn a_step_recorded_from_the_emulator_binary_is_a_record_identify_reads() {
    let dir = scratch("record-cli");
    let link = dir.join("bus");
    let _emulator = start_emulator(&link);
    let out = dir.join("step.csv");
    let run = record_step(&link, "8", &out);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("written to"), "{stdout}");

    let record = StepRecord::from_csv_path(&out).expect("identify reads the CSV");
    let step = record.step().expect("one step from rest");
    assert!((step.voltage_v - 8.0).abs() < 12.0 / 32767.0);
    assert!(step.index >= 1, "rows at rest before the step");
    let first = record.samples[step.index];
    let last = record.samples.last().expect("rows");
    assert!(last.t_s - first.t_s >= 0.3);
    // +8 V drives leg 2 outward: its count climbs (about 30 mm/s, 37 000 counts/s).
    assert!(
        last.count > first.count + 1000,
        "{} -> {}",
        first.count,
        last.count
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_voltage_beyond_the_supply_is_refused_before_the_port_is_opened() {
    let dir = scratch("record-cli-refused");
    let out = dir.join("step.csv");
    // No emulator: the port does not exist, so getting past validation would fail differently.
    let run = record_step(&dir.join("no-such-port"), "-13", &out);
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("voltage_v = -13"), "{stderr}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}
