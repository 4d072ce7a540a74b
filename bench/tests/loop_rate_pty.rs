//! `bench loop-rate` against the `plant-emulator` binary on a pty at 115200 baud, for about a
//! second: the measurement runs, counts its cycles and gives finite, ordered figures. (How fast
//! is not asserted: that is a figure to report, not a property of the code.)
//!
//! The emulator binary is found in this test's target directory: `cargo build -p
//! plant-emulator` (or a workspace build) puts it there.

mod common;

use std::path::PathBuf;
use std::process::Command;

use bench::host::loop_rate::{run_loop_rate, LoopRateArgs};

use common::{scratch, start_emulator, SHIPPED};

/// The vendor library's cycle script in the repository.
const VENDOR_SCRIPT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../tests/vendor/basicmicro_loop_rate.py"
);

#[test]
fn a_second_against_the_emulator_counts_cycles_and_gives_ordered_finite_figures() {
    let dir = scratch("loop-rate");
    let link = dir.join("bus");
    let _emulator = start_emulator(&link);
    let report = run_loop_rate(&LoopRateArgs {
        port: link.to_str().expect("utf-8 path").to_owned(),
        duration: 1.0,
        config: PathBuf::from(SHIPPED),
        beside_vendor: false,
        python: "python3".to_owned(),
        vendor_script: PathBuf::from(VENDOR_SCRIPT),
        rt_priority: 0,
        spin_us: 0,
        sequential_writes: false,
    })
    .expect("loop-rate runs");
    let r = &report.rate;
    assert!(r.cycles > 0);
    // Nothing on this link loses or spoils a reply: every cycle must succeed.
    assert_eq!(r.failed_cycles, 0, "{r:?}");
    assert!(r.elapsed_s >= 1.0);
    assert!(r.rate_hz.is_finite() && r.rate_hz > 0.0);
    assert!((r.rate_hz - r.cycles as f64 / r.elapsed_s).abs() < 1e-9);
    assert!(r.min_s > 0.0 && r.min_s <= r.median_s, "{r:?}");
    assert!(r.median_s <= r.p99_s && r.p99_s <= r.max_s, "{r:?}");
    assert!(r.max_s.is_finite());
    // The emulator's line is a UART at 115200 baud: no cycle beats the wire time of its bytes.
    assert!(r.min_s >= report.limit.cycle_s, "{r:?}");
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

#[test]
fn beside_the_vendor_library_both_run_the_cycle_and_neither_beats_the_wire() {
    if !hil_cli::ci::vendor_python_or_skip() {
        return;
    }
    let dir = scratch("loop-rate-vendor");
    let link = dir.join("bus");
    let _emulator = start_emulator(&link);
    let report = run_loop_rate(&LoopRateArgs {
        port: link.to_str().expect("utf-8 path").to_owned(),
        duration: 0.5,
        config: PathBuf::from(SHIPPED),
        beside_vendor: true,
        python: "python3".to_owned(),
        vendor_script: PathBuf::from(VENDOR_SCRIPT),
        rt_priority: 0,
        spin_us: 0,
        sequential_writes: false,
    })
    .expect("loop-rate runs beside the vendor library");
    let table = report.beside_vendor.expect("the side-by-side table");
    // Ours with the shipped config's pipelined writes, ours one at a time, the vendor's.
    assert_eq!(table.sides.len(), 3);
    assert!(table.sides[0].limit.cycle_s < table.limit.cycle_s);
    for side in &table.sides {
        let r = &side.rate;
        assert!(r.cycles > 0, "{}: {r:?}", side.name);
        assert_eq!(r.failed_cycles, 0, "{}: {r:?}", side.name);
        // However each client splits its writes, a cycle takes at least its bytes' wire time.
        assert!(r.min_s >= side.limit.cycle_s, "{}: {r:?}", side.name);
        assert!(side.cpu_per_cycle_s > 0.0, "{}", side.name);
    }
    let text = table.to_string();
    assert!(
        text.contains("roboclaw-driver") && text.contains("basicmicro"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
