//! `bench loop-rate` against the `plant-emulator` binary on a pty at 115200 baud, for about a
//! second: the measurement runs, counts its cycles and gives finite, ordered figures. (How fast
//! is not asserted: that is a figure to report, not a property of the code.)
//!
//! The emulator binary is found in this test's target directory: `cargo build -p
//! plant-emulator` (or a workspace build) puts it there.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use bench::loop_rate::{run_loop_rate, LoopRateArgs};

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

fn emulator_binary() -> PathBuf {
    // target/<profile>/deps/<this test> -> target/<profile>/plant-emulator
    let exe = std::env::current_exe().expect("test path");
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    let bin = dir.join("plant-emulator");
    assert!(
        bin.exists(),
        "{} is missing: build it with `cargo build -p plant-emulator`",
        bin.display()
    );
    bin
}

/// The emulator on a pty linked at `link`, after it printed `ready`; killed on drop.
struct Emulator(Child);

impl Emulator {
    fn start(link: &Path) -> Self {
        let mut child = Command::new(emulator_binary())
            .args(["--config", SHIPPED])
            .args(["--link", link.to_str().expect("utf-8 path")])
            .args(["--baud", "115200"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("emulator starts");
        let stdout = child.stdout.take().expect("stdout");
        let mut line = String::new();
        BufReader::new(stdout)
            .read_line(&mut line)
            .expect("ready line");
        assert!(line.starts_with("ready"), "emulator said {line:?}");
        Self(child)
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bench-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

#[test]
fn a_second_against_the_emulator_counts_cycles_and_gives_ordered_finite_figures() {
    let dir = scratch("loop-rate");
    let link = dir.join("bus");
    let _emulator = Emulator::start(&link);
    let report = run_loop_rate(&LoopRateArgs {
        port: link.to_str().expect("utf-8 path").to_owned(),
        duration: 1.0,
        config: PathBuf::from(SHIPPED),
    })
    .expect("loop-rate runs");
    let r = &report.rate;
    assert!(r.cycles > 0);
    assert!(r.failed_cycles < r.cycles, "{r:?}");
    assert!(r.elapsed_s >= 1.0);
    assert!(r.rate_hz.is_finite() && r.rate_hz > 0.0);
    assert!((r.rate_hz - r.cycles as f64 / r.elapsed_s).abs() < 1e-9);
    assert!(r.min_s > 0.0 && r.min_s <= r.median_s, "{r:?}");
    assert!(r.median_s <= r.p99_s && r.p99_s <= r.max_s, "{r:?}");
    assert!(r.max_s.is_finite());
    // The shipped config: three controllers sharing the link at 115200 baud.
    assert_eq!(report.limit.bytes, 63);
    assert_eq!(report.limit.baud, 115_200);
    let text = report.to_string();
    for line in ["achieved", "cycle time", "wire limit", "replies alone"] {
        assert!(text.contains(line), "report lacks {line:?}:\n{text}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_cli_refuses_a_port_list_that_does_not_match_the_controllers() {
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(["loop-rate", "--config", SHIPPED])
        .args(["--port", "/dev/null/a,/dev/null/b", "--duration", "1"])
        .output()
        .expect("bench runs");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("2 ports but the config has 3"), "{stderr}");
}
