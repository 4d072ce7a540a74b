//! The emulator answers Basicmicro's own Python library (basicmicro 2.0.10), not only our
//! driver: `tests/vendor/basicmicro_check.py` drives it over the pty and checks every value.
//!
//! `.ci/run` installs the library from `tests/vendor/requirements.txt`. Without it the test
//! fails under CI (`CI` set) and is skipped with a message elsewhere.

use std::path::Path;
use std::process::Command;

use stewart_hil_tests::Rig;

#[test]
fn the_vendors_python_library_reads_and_drives_the_emulated_controllers() {
    if !hil_cli::ci::vendor_python_or_skip() {
        return;
    }
    let rig = Rig::new("vendor-library", &[]).expect("rig");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("vendor/basicmicro_check.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(emulator.port())
        .output()
        .expect("python3 runs");
    emulator.terminate().expect("emulator stops");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}{stderr}");
    assert!(
        stdout.contains("basicmicro: all calls answered"),
        "{stdout}"
    );
}
