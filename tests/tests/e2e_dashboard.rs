//! `platform-ctl run --dashboard` against `plant-emulator`, both the real binaries, with the
//! page opened in headless Chromium: the numbers it shows update while the run goes on, agree
//! with the telemetry rows of the cycles they name, and end on the run's stop with the run's
//! last seconds plotted; screenshots of the page during and after the run are saved in
//! `<target>/tmp/`. Skipped, saying so, where no `chromium` is installed, except in CI
//! (`CI=true`), where that fails.

use std::path::Path;
use std::time::Duration;

use nix::sys::signal::Signal;
use platform_ctl::TelemetryRow;
use stewart_hil_tests::browser::{text_of, Chromium};
use stewart_hil_tests::stream::wait_for_line;
use stewart_hil_tests::{as_strs, PlatformCtl, Rig};

/// Long enough for two page loads during the run on a loaded machine.
const DURATION_S: &str = "12";
/// The move: 20 mm of heave from the home pose (z 350 mm).
const MOVE: &str = "0,0,370,0,0,0";
/// How long the run may take from start to exit, the hold after it included.
const RUN_LIMIT: Duration = Duration::from_secs(180);
/// The page runs this long (virtual time) before its DOM is read: several 50 ms polls.
const BUDGET_MS: u32 = 1500;
/// Shown with 3 decimals: a displayed number is within half a unit of the last place of the
/// telemetry's.
const SHOWN_TOLERANCE: f64 = 0.000_51;

fn number(dom: &str, id: &str) -> f64 {
    let text = text_of(dom, id).unwrap_or_else(|| panic!("no #{id} in the page"));
    text.parse()
        .unwrap_or_else(|_| panic!("#{id} shows `{text}`, not a number"))
}

fn close(dom: &str, id: &str, expected: f64, what: &str) {
    let shown = number(dom, id);
    assert!(
        (shown - expected).abs() <= SHOWN_TOLERANCE,
        "#{id} shows {shown}, telemetry has {expected} ({what})"
    );
}

/// Checks every number the page shows for a cycle against that cycle's telemetry row.
fn assert_agrees(dom: &str, rows: &[TelemetryRow]) -> u64 {
    let cycle: u64 = number(dom, "cycle") as u64;
    let row = rows
        .iter()
        .find(|r| r.cycle == cycle)
        .unwrap_or_else(|| panic!("the page shows cycle {cycle}, the telemetry has no such row"));
    close(dom, "time", row.time_s, "time");
    for leg in 0..6 {
        let n = leg + 1;
        close(dom, &format!("sp-{n}"), row.setpoint_mm[leg], "setpoint");
        close(dom, &format!("meas-{n}"), row.measured_mm[leg], "measured");
        close(
            dom,
            &format!("err-{n}"),
            row.setpoint_mm[leg] - row.measured_mm[leg],
            "error",
        );
    }
    let ids = [
        "pose-x",
        "pose-y",
        "pose-z",
        "pose-roll",
        "pose-pitch",
        "pose-yaw",
    ];
    match row.pose {
        Some(pose) => {
            let values = [
                pose.x,
                pose.y,
                pose.z,
                pose.roll.to_degrees(),
                pose.pitch.to_degrees(),
                pose.yaw.to_degrees(),
            ];
            for (id, value) in ids.iter().zip(values) {
                close(dom, id, value, "pose");
            }
        }
        // A cycle without an estimate (a failed read) shows none, never a stale one.
        None => {
            for id in ids {
                assert_eq!(text_of(dom, id), Some("–"), "#{id} of cycle {cycle}");
            }
        }
    }
    assert_eq!(number(dom, "retries") as u64, row.retries, "retries");
    let failed_so_far = rows.iter().filter(|r| r.cycle <= cycle && r.failed).count() as u64;
    assert_eq!(number(dom, "failed") as u64, failed_so_far, "failed cycles");
    assert!(number(dom, "rate") > 0.0, "a cycle rate is shown");
    assert!(number(dom, "p99") > 0.0, "a cycle-time p99 is shown");
    // The page polled more than once in its budget.
    assert!(number(dom, "updates") >= 2.0, "the page updated");
    cycle
}

#[test]
fn the_dashboard_shows_the_run_live_in_a_browser_and_agrees_with_its_telemetry() {
    let rig = Rig::new(
        "dashboard",
        // The page is checked here, not timing: a browser starting beside the loop and the
        // emulator on two shared cores must not stop the run by a reply timeout, the
        // failed-cycle rule or the command-gap rule.
        &[
            ("timeout_ms = 20 ", "timeout_ms = 200 "),
            ("serial_timeout_ms = 300", "serial_timeout_ms = 20000"),
            ("max_failed_cycles = 3 ", "max_failed_cycles = 1000 "),
        ],
    )
    .unwrap();
    let dir = rig.scratch.dir().to_path_buf();
    let Some(chromium) = Chromium::find(&dir) else {
        assert!(
            !hil_cli::ci::in_ci(),
            "CI and no `chromium` on PATH: .ci/run installs it"
        );
        eprintln!("skipped: no `chromium` on PATH (apt-get install chromium)");
        return;
    };
    let emulator = rig.emulator(&[]).unwrap();
    let mut args = rig.run_args(&emulator.port(), "dz=50", DURATION_S);
    // A slow planned move in place of the raw step: on a loaded machine a loop slowed by the
    // browser then still tracks, where a step at full voltage could drive a leg to its end.
    let step = args.iter().position(|a| a == "--step").expect("--step");
    args.splice(
        step..step + 2,
        ["--move", MOVE, "--max-speed", "10", "--max-accel", "40"].map(str::to_owned),
    );
    // Held until the test is done with the page; SIGINT ends the hold.
    args.extend(["--dashboard", "127.0.0.1:0", "--dashboard-hold", "120"].map(str::to_owned));
    let ctl = PlatformCtl::spawn(&dir, &as_strs(&args)).unwrap();
    let stdout = dir.join("ctl.stdout");
    let line = wait_for_line(&stdout, "dashboard http://", Duration::from_secs(30)).unwrap();
    let url = line.trim_start_matches("dashboard ").to_owned();

    let during_1 = chromium.dump_dom("during-1", &url, BUDGET_MS).unwrap();
    // Kept after the test, in cargo's scratch directory for integration tests.
    let shots = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let live = shots.join("dashboard-live.png");
    chromium.screenshot("live", &url, BUDGET_MS, &live).unwrap();
    let during_2 = chromium.dump_dom("during-2", &url, BUDGET_MS).unwrap();
    for dom in [&during_1, &during_2] {
        assert_eq!(text_of(dom, "stop"), Some("running"), "{dom}");
        assert_eq!(text_of(dom, "command"), Some("run"));
        assert_eq!(
            text_of(dom, "source"),
            Some("trajectory (move to 0,0,370,0,0,0)")
        );
    }

    // The run's end: the report's last line, then the page holds the final state.
    wait_for_line(&stdout, "cycle time p99", RUN_LIMIT).unwrap();
    let after = chromium.dump_dom("after", &url, BUDGET_MS).unwrap();
    let screenshot = shots.join("dashboard-final.png");
    chromium
        .screenshot("final", &url, BUDGET_MS, &screenshot)
        .unwrap();
    ctl.signal(Signal::SIGINT).unwrap();
    let finished = ctl.wait(RUN_LIMIT).unwrap();
    emulator.kill().unwrap();
    assert_eq!(finished.code(), Some(0), "{}", finished.output());
    let rows = rig.rows().unwrap();

    let first = assert_agrees(&during_1, &rows);
    let second = assert_agrees(&during_2, &rows);
    assert!(
        second > first,
        "the page shows cycle {first}, then {second}: it did not update"
    );
    let last = assert_agrees(&after, &rows);
    assert_eq!(
        last,
        rows.last().unwrap().cycle,
        "the final state is the last cycle"
    );
    assert_eq!(text_of(&after, "stop"), Some("completed"));
    // Opened after the run, the page plots the run's last seconds the server kept, not only
    // what it polled itself (the same final cycle, over and over).
    let plotted = number(&after, "plotted");
    let span = number(&after, "plotted-span");
    assert!(
        plotted >= 50.0 && span >= 5.0,
        "the final page plots {plotted} cycles over {span} s"
    );
    assert_eq!(text_of(&after, "status"), Some("completed"));
    let scheduling = finished
        .stdout
        .lines()
        .find_map(|l| l.strip_prefix("scheduling: "))
        .expect("the scheduling line");
    assert_eq!(text_of(&after, "scheduling"), Some(scheduling));
    for shot in [&live, &screenshot] {
        let png = std::fs::read(shot).unwrap();
        assert!(png.starts_with(b"\x89PNG"), "{} is a PNG", shot.display());
        eprintln!("screenshot: {}", shot.display());
    }
}
