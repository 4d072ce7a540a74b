//! Spawning the emulator binary on a pty and talking raw bytes to it.

#![allow(dead_code)] // each test file uses its own part

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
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

/// A running emulator binary.
pub struct Emu {
    pub child: Child,
    pub ready_line: String,
}

impl Emu {
    /// Starts the binary with `args` and waits for its `ready` line.
    pub fn spawn(args: &[&str]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_plant-emulator"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn plant-emulator");
        let stdout = child.stdout.take().expect("piped stdout");
        let mut line = String::new();
        BufReader::new(stdout)
            .read_line(&mut line)
            .expect("read the ready line");
        Self {
            child,
            ready_line: line,
        }
    }

    /// Sends SIGTERM and waits for the exit; true when it exited successfully.
    pub fn terminate(mut self) -> bool {
        let pid = Pid::from_raw(i32::try_from(self.child.id()).expect("pid fits"));
        kill(pid, Signal::SIGTERM).expect("send SIGTERM");
        let status = self.child.wait().expect("wait for the emulator");
        std::mem::forget(self);
        status.success()
    }
}

impl Drop for Emu {
    fn drop(&mut self) {
        let pid = Pid::from_raw(self.child.id() as i32);
        let _ = kill(pid, Signal::SIGTERM);
        let _ = self.child.wait();
    }
}

/// Opens the pty at `path` raw.
pub fn open(path: &Path) -> SerialTransport {
    SerialTransport::open(path.to_str().expect("utf-8 path"), 115_200).expect("open the pty")
}

/// Reads whatever arrives until `quiet` passes with nothing new (or `limit` passes).
pub fn read_reply(port: &mut SerialTransport, quiet: Duration, limit: Duration) -> Vec<u8> {
    let start = Instant::now();
    let mut out = Vec::new();
    let mut buf = [0u8; 256];
    while start.elapsed() < limit {
        let n = port.read(&mut buf, quiet).expect("read the pty");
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
