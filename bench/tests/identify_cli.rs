//! `bench identify` end to end: a record no leg can have made is refused by the binary in one
//! error line, with bench's error exit and no model file.

use std::path::PathBuf;
use std::process::Command;

/// The shipped platform config (a 200 mm stroke).
const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

/// A scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bench-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

#[test]
fn a_record_whose_counts_alternate_by_2_pow_31_is_refused_in_one_line_and_no_model_is_written() {
    let dir = scratch("identify-cli");
    let record = dir.join("alternating.csv");
    let mut text = String::from("t_s,voltage_v,count\n");
    for i in 0..2000 {
        let voltage = if i < 200 { 0 } else { 12 };
        let count = if i % 2 == 0 { i32::MIN } else { i32::MAX };
        text.push_str(&format!("{:.3},{voltage},{count}\n", f64::from(i) * 1e-3));
    }
    std::fs::write(&record, text).expect("write record");
    let model = dir.join("model.toml");
    let _ = std::fs::remove_file(&model);

    let run = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(["identify", "--config", SHIPPED])
        .arg(&record)
        .arg("--out")
        .arg(&model)
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("bench runs");

    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    let line = lines[0];
    assert!(line.starts_with("bench: error: "), "{line}");
    assert!(line.contains("alternating.csv: row 2: "), "{line}");
    assert!(line.contains("200 mm stroke"), "{line}");
    assert!(
        run.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&run.stdout)
    );
    assert!(!model.exists(), "a model was written");
    let _ = std::fs::remove_dir_all(&dir);
}
