//! `bench paper --hil` end to end: the real `plant-emulator` on a pty at 115200 baud and the
//! real `platform-ctl run`, in real time (about 10 s per run); and the identification end to
//! end: `bench record-steps` and `bench identify` on the emulator in real time, then the
//! designed controller on the identified model.
//!
//! Ignored by default because it needs the two binaries built and takes real time; `.ci/run`
//! runs them after the workspace tests:
//!
//!     cargo build -p plant-emulator -p platform-ctl
//!     cargo test -p bench --test hil -- --ignored --test-threads=1
//!
//! One test at a time: two real-time runs side by side share the cores and miss deadlines.
//! `BENCH_BIN_DIR` names another folder holding them (an absolute path, e.g.
//! `$PWD/target/release`).

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use bench::host::hil::{
    locate_binaries, run_hil, HilBinaries, HIL_BAUD, READY_TIMEOUT, RT_PRIORITY,
};
use bench::mismatch::{mismatch_hil_rows, HostTiming, LIMIT_RATIO_TARGET, NEAR_LIMIT_OVERSHOOT_MM};
use identify::{ActuatorModel, DeadZone, ModelFile};
use plant_emulator::process::{newer_source, EmulatorProcess, StderrTo};
use platform_ctl::run::telemetry::read_all;
use platform_ctl::{Config, Summary};
use sim_rig::{Controller, PlantMismatch, Rig, Scenario, Setup, WakeReplay, DURATION_S};

/// The config, the binaries (target/debug or `BENCH_BIN_DIR`) and the setup.
fn rig() -> (PathBuf, HilBinaries, Setup) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let config = root.join("config/platform.toml");
    let bin_dir = std::env::var_os("BENCH_BIN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target/debug"));
    let bins = locate_binaries(Some(&bin_dir)).expect("binaries built");
    // Binaries left from before a change would measure old code against new virtual runs.
    for bin in [&bins.emulator, &bins.controller] {
        let newer = newer_source(bin).expect("dep-info reads");
        assert_eq!(newer, None, "{} is stale: cargo build it", bin.display());
    }
    let setup = Setup::load(&config).expect("config");
    (config, bins, setup)
}

/// Runs `controller` on both scenarios through the binaries and compares each pose figure
/// with the same run in virtual time, its late cycles replayed: settling within
/// `settling_s`, overshoot within `overshoot_mm`.
fn hil_matches_virtual(controller: Controller, settling_s: f64, overshoot_mm: f64) {
    let (config, bins, setup) = rig();
    let mut done = Vec::new();
    let records = run_hil(&setup, &config, &[controller], &bins, &mut |what| {
        done.push(what.to_owned())
    })
    .expect("HIL runs");
    let name = controller.kind().name();
    assert_eq!(done, [format!("dz {name}"), format!("dy {name}")]);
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
        // The virtual twin lives the HIL run's late cycles too (a host stall mid-move is
        // part of what the run did, not a difference of the link).
        let times: Vec<f64> = record.rows.iter().map(|r| r.time_s).collect();
        let replay = WakeReplay::from_cycle_times(&times, 1.0 / setup.config.control.rate_hz);
        // What a failure needs to be read: the host's late cycles and the link's retries.
        let host = format!(
            "{} late cycles {:?}, {} retries",
            replay.late_cycles().len(),
            replay
                .late_cycles()
                .iter()
                .map(|(due, began)| format!(
                    "{:.3}+{:.1}ms",
                    due.as_secs_f64(),
                    (*began - *due).as_secs_f64() * 1e3
                ))
                .collect::<Vec<_>>(),
            last.retries
        );
        let virt = Rig::new(&setup)
            .replay(replay)
            .run_scenario(record.scenario, &controller, DURATION_S)
            .expect("run");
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
        assert!(
            (th - tv).abs() < settling_s,
            "{}: {th} s vs {tv} s; {host}",
            record.stem()
        );
        assert!(
            (hil.overshoot - virt.overshoot).abs() < overshoot_mm,
            "{}: {} mm vs {} mm; {host}",
            record.stem(),
            hil.overshoot,
            virt.overshoot
        );
    }
    assert!(records.iter().any(|r| r.scenario == Scenario::Dy));
}

#[test]
#[ignore = "needs the plant-emulator and platform-ctl binaries; runs 20 s in real time"]
fn hil_paper_fit_runs_match_virtual_time() {
    let (_, _, setup) = rig();
    hil_matches_virtual(setup.paper_fit(), 0.5, 0.5);
}

#[test]
#[ignore = "needs the plant-emulator and platform-ctl binaries; runs 20 s in real time"]
fn hil_designed_runs_follow_the_same_planned_move_as_virtual_time() {
    // `platform-ctl run --gains designed` builds the in-process controller itself, so the
    // figures differ only by the real-time link, not by the trajectory's form.
    let (_, _, setup) = rig();
    hil_matches_virtual(setup.designed().expect("design"), 0.3, 0.2);
}

/// The share of a move's cycles that may start late (by more than a wake-up's jitter) for a
/// real-time run to judge the controller: the 2-5 % this VM usually shows, and a margin.
const LATE_SHARE: f64 = 0.08;

#[test]
#[ignore = "needs the plant-emulator and platform-ctl binaries; runs 20 s in real time"]
fn hil_near_limit_settles_every_leg_within_1_1_of_a_faster_plants_limit() {
    // The emulator's plant coasts 33 % farther than the model (a −25 %): the servo must use
    // its speed and still stop on the target, over the real pty link in real time. It plans
    // each drive command to survive a next cycle late by `[control] late_reserve_ms`; this
    // 2-core VM now and then wakes one 20 ms late, which near a short leg's switch carries it
    // past its band, and now and then goes through a spell in which a quarter of the cycles
    // come late (the controller is built for the 2-5 % the VM usually shows). Such a run says
    // nothing of the controller, so the case is run again (at most three times) until the
    // host kept within the reserve and the share, and judged then.
    let (config, bins, setup) = rig();
    let case = PlantMismatch::CASES
        .into_iter()
        .find(|m| m.name == "a-25%")
        .expect("case");
    let reserve_ms = setup.config.control.late_reserve_ms;
    let controllers = [setup.near_limit().expect("near-limit")];
    let mut tries = Vec::new();
    let (rows, work) = loop {
        let work = std::env::temp_dir().join(format!(
            "hil-near-limit-{}-{}",
            std::process::id(),
            tries.len()
        ));
        std::fs::create_dir_all(&work).expect("work dir");
        let rows = mismatch_hil_rows(&setup, &config, &controllers, &[case], &bins, &work)
            .expect("HIL runs");
        let late: Vec<HostTiming> = rows.iter().filter_map(|r| r.host).collect();
        assert_eq!(late.len(), rows.len(), "every HIL row measures its host");
        let kept = late
            .iter()
            .all(|h| h.late_ms <= reserve_ms && h.late_share <= LATE_SHARE);
        tries.push(late);
        if kept || tries.len() == 3 {
            break (rows, work);
        }
        std::fs::remove_dir_all(&work).expect("removing the work dir");
    };
    assert_eq!(rows.len(), Scenario::ALL.len());
    let mut missed = Vec::new();
    for r in &rows {
        match r.worst_ratio() {
            Some(ratio) if ratio <= LIMIT_RATIO_TARGET => {}
            Some(ratio) => missed.push(format!("{} at {ratio:.3} of the limit", r.scenario)),
            None => missed.push(format!("{}: a leg never settled", r.scenario)),
        }
        if r.worst_overshoot_mm() > NEAR_LIMIT_OVERSHOOT_MM {
            missed.push(format!(
                "{}: overshoot {:.3} mm",
                r.scenario,
                r.worst_overshoot_mm()
            ));
        }
    }
    // A judged run that missed keeps its telemetry for the reader.
    assert!(
        missed.is_empty(),
        "{missed:?} (host timing per try: {tries:?}; telemetry kept in {})",
        work.display()
    );
    std::fs::remove_dir_all(&work).expect("removing the work dir");
}

/// Length of the designed controller's dz run on the identified model, s.
const CAMPAIGN_RUN_S: f64 = 3.0;
/// The designed dz step must settle within this, s.
const CAMPAIGN_SETTLING_S: f64 = 1.0;
/// And overshoot by at most this, mm.
const CAMPAIGN_OVERSHOOT_MM: f64 = 0.5;

/// Runs a binary to completion, failing the test with its stderr when it fails; its stdout.
fn run_binary(cmd: &mut std::process::Command) -> String {
    let out = cmd.output().expect("spawn");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{cmd:?}: {}\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// A fresh emulator of the shipped plant on `link`, real-time, at the HIL baud.
fn emulator_on(bins: &HilBinaries, config: &Path, link: &Path) -> EmulatorProcess {
    let baud = HIL_BAUD.to_string();
    let priority = RT_PRIORITY.to_string();
    let args: [&OsStr; 8] = [
        "--config".as_ref(),
        config.as_os_str(),
        "--link".as_ref(),
        link.as_os_str(),
        "--baud".as_ref(),
        baud.as_ref(),
        "--rt-priority".as_ref(),
        priority.as_ref(),
    ];
    EmulatorProcess::spawn(&bins.emulator, args, StderrTo::Inherit, READY_TIMEOUT)
        .expect("emulator ready")
}

#[test]
#[ignore = "needs the plant-emulator and platform-ctl binaries; runs about 30 s in real time"]
fn hil_campaign_identifies_the_plant_and_its_designed_controller_settles_dz() {
    let (config, bins, _) = rig();
    let work = std::env::temp_dir().join(format!("bench-hil-campaign-{}", std::process::id()));
    std::fs::create_dir_all(&work).expect("work folder");
    let link = work.join("roboclaw");
    let records = work.join("records");
    let bench = env!("CARGO_BIN_EXE_bench");

    // The campaign, in real time on the pty, as a user would run it.
    let emulator = emulator_on(&bins, &config, &link);
    let said = run_binary(
        std::process::Command::new(bench)
            .arg("record-steps")
            .arg("--port")
            .arg(&link)
            .args(["--leg", "1"])
            .arg("--out")
            .arg(&records)
            .arg("--config")
            .arg(&config),
    );
    emulator.kill().expect("emulator stops");
    println!("{said}");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&records)
        .expect("records folder")
        .map(|e| e.expect("entry").path())
        .collect();
    files.sort();
    assert_eq!(files.len(), 6, "{files:?}");
    // The recorder said what ramp the board's duty commands have, and every record carries it.
    assert!(said.contains("default duty accel"), "{said}");
    for file in &files {
        let text = std::fs::read_to_string(file).expect("record");
        assert!(
            text.starts_with("# duty_accel_counts_s=655360 supply_v=12\n"),
            "{}: {}",
            file.display(),
            text.lines().next().unwrap_or("")
        );
    }

    let model_path = work.join("model.toml");
    let said = run_binary(
        std::process::Command::new(bench)
            .arg("identify")
            .args(&files)
            .arg("--config")
            .arg(&config)
            .arg("--out")
            .arg(&model_path),
    );
    println!("{said}");
    assert!(!said.contains("no model"), "both methods give a model");
    let text = std::fs::read_to_string(&model_path).expect("model written");
    let model: ModelFile = toml::from_str(&text).expect("model TOML");
    let truth = ActuatorModel::paper();
    let within = |name: &str, got: f64, want: f64, tolerance: f64| {
        let err = (got - want).abs() / want;
        assert!(
            err <= tolerance,
            "{name} = {got}, emulated {want} ({:.2} %)",
            err * 100.0
        );
    };
    within("a", model.plant.a, truth.a, 0.03);
    within("k2", model.plant.k2, truth.k2, 0.03);
    within("omega", model.plant.omega, truth.omega, 0.05);
    let k1_marked = text.contains("k1 not identified");
    assert!(
        k1_marked || (0.0..=0.1).contains(&model.plant.k1),
        "k1 = {}",
        model.plant.k1
    );
    let dz = DeadZone::PAPER;
    for (edge, got, want) in [
        ("low", model.dead_zone().low_v, dz.low_v),
        ("high", model.dead_zone().high_v, dz.high_v),
    ] {
        assert!(
            (got - want).abs() <= 0.1,
            "{edge} edge {got} V, emulated {want} V"
        );
    }

    // The shipped config with the identified [plant] and [actuator] values: what the design
    // is made from. The emulator keeps the shipped (true) plant.
    let mut identified = Config::load(&config).expect("config");
    let plant = identified.plant.as_mut().expect("[plant]");
    (plant.a, plant.omega, plant.k1, plant.k2) = (
        model.plant.a,
        model.plant.omega,
        model.plant.k1,
        model.plant.k2,
    );
    identified.actuator.dead_zone_low_v = model.actuator.dead_zone_low_v;
    identified.actuator.dead_zone_high_v = model.actuator.dead_zone_high_v;
    let identified_path = work.join("identified.toml");
    std::fs::write(
        &identified_path,
        toml::to_string(&identified).expect("config TOML"),
    )
    .expect("write config");
    let setup = Setup::from_config(identified).expect("identified setup");
    let controller = setup.designed().expect("design from the identified model");
    let (trajectory, _) = setup
        .plan(Scenario::Dz, &controller, CAMPAIGN_RUN_S)
        .expect("plan");

    let telemetry = work.join("dz.csv");
    let emulator = emulator_on(&bins, &config, &link);
    let said = run_binary(
        std::process::Command::new(&bins.controller)
            .arg("run")
            .arg("--config")
            .arg(&identified_path)
            .arg("--port")
            .arg(&link)
            .arg("--duration")
            .arg(CAMPAIGN_RUN_S.to_string())
            .arg("--telemetry")
            .arg(&telemetry)
            .arg("--step")
            .arg(Scenario::Dz.step_arg())
            .args(["--gains", "designed"]),
    );
    emulator.kill().expect("emulator stops");
    println!("{said}");
    let rows =
        read_all(std::fs::read(&telemetry).expect("telemetry").as_slice()).expect("telemetry rows");
    let geometry = setup.config.geometry().expect("geometry");
    let summary = Summary::compute(&rows, trajectory.as_ref(), &geometry, CAMPAIGN_RUN_S);
    let figures = summary.pose.expect("pose").metrics.expect("figures");
    let settling = figures.settling_time.expect("settles");
    println!(
        "designed dz=50 on the identified model: settles in {settling:.3} s, overshoot {:.3} mm",
        figures.overshoot
    );
    assert!(settling <= CAMPAIGN_SETTLING_S, "settles in {settling} s");
    assert!(
        figures.overshoot <= CAMPAIGN_OVERSHOOT_MM,
        "overshoot {} mm",
        figures.overshoot
    );
    std::fs::remove_dir_all(&work).expect("clean work folder");
}
