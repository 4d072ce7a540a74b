//! The `plant-emulator` binary on a pty for the bench's end-to-end tests.
//!
//! The emulator binary is found in this test's target directory: `cargo build -p
//! plant-emulator` (or a workspace build) puts it there.

use std::path::{Path, PathBuf};

use plant_emulator::process::{beside_test_executable, EmulatorProcess, StderrTo, READY_LIMIT};

/// The shipped platform config.
pub const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

/// The emulator on the shipped config, its pty linked at `link` at 115200 baud, after it
/// printed `ready`; killed on drop.
pub fn start_emulator(link: &Path) -> EmulatorProcess {
    let bin = beside_test_executable().expect("the plant-emulator binary");
    EmulatorProcess::spawn(
        &bin,
        [
            "--config",
            SHIPPED,
            "--link",
            link.to_str().expect("utf-8 path"),
            "--baud",
            "115200",
        ],
        StderrTo::Null,
        READY_LIMIT,
    )
    .expect("emulator prints `ready`")
}

/// A scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bench-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}
