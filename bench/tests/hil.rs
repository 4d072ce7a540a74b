//! `bench paper --hil` end to end: the real `plant-emulator` on a pty at 115200 baud and the
//! real `platform-ctl run`, in real time (about 10 s per run).
//!
//! Ignored by default because it needs the two binaries built and takes real time:
//!
//!     cargo build -p plant-emulator -p platform-ctl
//!     cargo test -p bench --test hil -- --ignored
//!
//! `BENCH_BIN_DIR` names another folder holding them (e.g. target/release).

use std::path::PathBuf;

use bench::hil::{locate_binaries, run_hil};
use bench::scenario::{run_virtual, Scenario, Setup, DURATION_S};

#[test]
#[ignore = "needs the plant-emulator and platform-ctl binaries; runs 20 s in real time"]
fn hil_paper_fit_runs_match_virtual_time() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let config = root.join("config/platform.toml");
    let bin_dir = std::env::var_os("BENCH_BIN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target/debug"));
    let bins = locate_binaries(Some(&bin_dir)).expect("binaries built");
    let setup = Setup::load(&config).expect("config");
    let controller = setup.paper_fit();
    let mut done = Vec::new();
    let records = run_hil(&setup, &config, &[controller], &bins, &mut |what| {
        done.push(what.to_owned())
    })
    .expect("HIL runs");
    assert_eq!(done, ["dz paper-fit", "dy paper-fit"]);
    for record in &records {
        // Real time on a shared machine (and a debug build): an overrun cycle is skipped, not
        // caught up, so the cycle count varies; the run must still cover the whole duration
        // with every transaction answered.
        let last = record.rows.last().expect("rows");
        assert!(
            last.time_s > DURATION_S - 0.1,
            "{}: ends at {} s",
            record.stem(),
            last.time_s
        );
        assert!(
            record.rows.iter().all(|r| !r.failed),
            "{}: failed cycles",
            record.stem()
        );
        let hil = record.summary.pose.as_ref().expect("pose").metrics.clone();
        let hil = hil.expect("figures");
        let virt = run_virtual(&setup, record.scenario, &controller, DURATION_S).expect("run");
        let virt = virt
            .report
            .summary
            .pose
            .expect("pose")
            .metrics
            .expect("figures");
        let (th, tv) = (
            hil.settling_time.expect("HIL settles"),
            virt.settling_time.expect("virtual settles"),
        );
        assert!((th - tv).abs() < 0.5, "{}: {th} s vs {tv} s", record.stem());
        assert!(
            (hil.overshoot - virt.overshoot).abs() < 0.5,
            "{}: {} mm vs {} mm",
            record.stem(),
            hil.overshoot,
            virt.overshoot
        );
    }
    assert!(records.iter().any(|r| r.scenario == Scenario::Dy));
}
