//! Spawning the emulator binary on a pty and talking raw bytes to it.

#![allow(dead_code)] // each test file uses its own part

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use plant_emulator::process::{EmulatorProcess, StderrTo, READY_LIMIT};
use roboclaw_driver::{Request, SerialTransport, Transport};

/// The repository's platform config.
pub fn repo_config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/platform.toml")
}

/// A fresh scratch directory for one test.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("plant-emulator-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// The repository config with `replacements` (old line text, new line text) applied.
pub fn write_config(dir: &Path, replacements: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(repo_config()).expect("read repo config");
    for (old, new) in replacements {
        assert!(text.contains(old), "config has no `{old}`");
        text = text.replacen(old, new, 1);
    }
    let path = dir.join("platform.toml");
    std::fs::write(&path, text).expect("write test config");
    path
}

/// Starts the binary with `args` (its stderr on the test's) and waits for its `ready` line.
pub fn spawn(args: &[&str]) -> EmulatorProcess {
    EmulatorProcess::spawn(
        Path::new(env!("CARGO_BIN_EXE_plant-emulator")),
        args,
        StderrTo::Inherit,
        READY_LIMIT,
    )
    .expect("plant-emulator prints `ready`")
}

/// Sends SIGTERM and waits for the exit; true when it exited successfully.
pub fn terminate(emu: EmulatorProcess) -> bool {
    emu.terminate(Duration::from_secs(10))
        .expect("plant-emulator exits on SIGTERM")
        .success()
}

/// Opens the pty at `path` raw.
pub fn open(path: &Path) -> SerialTransport {
    SerialTransport::open(path.to_str().expect("utf-8 path"), 115_200).expect("open the pty")
}

/// Reads whatever arrives until `quiet` passes with nothing new after the first byte (or
/// `limit` passes).
pub fn read_reply(port: &mut SerialTransport, quiet: Duration, limit: Duration) -> Vec<u8> {
    let start = Instant::now();
    let mut out = Vec::new();
    let mut buf = [0u8; 256];
    while start.elapsed() < limit {
        // The first byte may take as long as the limit (a loaded host schedules the emulator
        // late); after it, `quiet` without a byte ends the reply.
        let wait = if out.is_empty() {
            limit.saturating_sub(start.elapsed())
        } else {
            quiet
        };
        let n = port.read(&mut buf, wait).expect("read the pty");
        if n == 0 {
            break;
        }
        out.extend_from_slice(&buf[..n]);
    }
    out
}

/// Sends `bytes` and returns the reply bytes that follow.
pub fn exchange(port: &mut SerialTransport, bytes: &[u8]) -> Vec<u8> {
    port.discard_input().expect("discard");
    port.write_all(bytes).expect("write the pty");
    read_reply(port, Duration::from_millis(30), Duration::from_millis(500))
}

/// Sends a typed request (framed by the driver) and returns the reply bytes.
pub fn request(port: &mut SerialTransport, address: u8, request: Request) -> Vec<u8> {
    let mut bytes = Vec::new();
    request.encode(address, &mut bytes);
    exchange(port, &bytes)
}

/// Hex with spaces ("80 10") to bytes.
pub fn h(text: &str) -> Vec<u8> {
    text.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).expect("hex byte"))
        .collect()
}
