//! The `platform-ctl` binary: kinematics subcommands, config errors and port errors.

use std::path::PathBuf;
use std::process::{Command, Output};

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

fn platform_ctl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_platform-ctl"))
        .args(args)
        .env_remove("RUST_LOG")
        .output()
        .expect("binary runs")
}

/// `subcommand` under the shipped config with `flag value`, asking for JSON.
fn shipped_json(subcommand: &str, flag: &str, value: &str) -> Output {
    platform_ctl(&[subcommand, "--config", SHIPPED, flag, value, "--json"])
}

fn stdout_json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("platform-ctl-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn ik_of_the_home_pose_gives_six_equal_legs_at_the_emulators_power_up_stroke() {
    let out = shipped_json("ik", "--pose", "0,0,350,0,0,0");
    let v = stdout_json(&out);
    let legs = numbers(&v["legs_mm"]);
    let strokes = numbers(&v["stroke_mm"]);
    assert_eq!((legs.len(), strokes.len()), (6, 6));
    for (l, s) in legs.iter().zip(&strokes) {
        assert!((l - legs[0]).abs() < 1e-9);
        assert!(
            (l - s - 300.0).abs() < 1e-9,
            "leg = stroke + retracted length"
        );
        assert!(
            (s - 96.305076).abs() < 1e-5,
            "the config's power_up_stroke_mm"
        );
    }
}

#[test]
fn ik_of_an_unreachable_pose_exits_non_zero_naming_the_leg_and_limit() {
    let out = shipped_json("ik", "--pose", "0,0,600,0,0,0");
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("leg 1") && err.contains("200.00 mm limit"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one clear line: {err}");
}

#[test]
fn fk_of_the_legs_ik_gives_recovers_the_pose() {
    let pose = ["12", "-8", "360", "3", "-2", "5"];
    let ik = stdout_json(&shipped_json("ik", "--pose", &pose.join(",")));
    let legs: Vec<String> = numbers(&ik["legs_mm"])
        .iter()
        .map(|l| format!("{l:.12}"))
        .collect();
    let fk = stdout_json(&shipped_json("fk", "--legs", &legs.join(",")));
    let p = &fk["pose"];
    let got = [
        p["x"].as_f64().unwrap(),
        p["y"].as_f64().unwrap(),
        p["z"].as_f64().unwrap(),
        p["roll_deg"].as_f64().unwrap(),
        p["pitch_deg"].as_f64().unwrap(),
        p["yaw_deg"].as_f64().unwrap(),
    ];
    for (g, want) in got.iter().zip(pose) {
        let want: f64 = want.parse().unwrap();
        assert!((g - want).abs() < 1e-6, "{got:?}");
    }
    assert!(fk["iterations"].as_u64().unwrap() >= 1);
    assert!(fk["residual_mm"].as_f64().unwrap() < 1e-9);
}

/// `ik` of the home pose under the shipped config with `from` replaced by `to`, saved as
/// `name`; returns the output, the file and its text.
fn ik_with_edited_config(name: &str, from: &str, to: &str) -> (Output, PathBuf, String) {
    let text = std::fs::read_to_string(SHIPPED).unwrap().replace(from, to);
    let path = scratch(name);
    std::fs::write(&path, &text).unwrap();
    let out = platform_ctl(&[
        "ik",
        "--config",
        path.to_str().unwrap(),
        "--pose",
        "0,0,350,0,0,0",
    ]);
    (out, path, text)
}

#[test]
fn a_malformed_config_is_reported_by_its_key() {
    let (out, _, _) = ik_with_edited_config(
        "bad.toml",
        "base_radius_mm = 300.0",
        "base_radius_mm = -300.0",
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("geometry.base_radius_mm"), "{err}");
}

#[test]
fn a_config_of_the_wrong_type_is_reported_once_with_its_line() {
    let (out, path, text) = ik_with_edited_config("wrong-type.toml", "kp = 2.0", "kp = \"fast\"");
    let line = text.lines().position(|l| l.starts_with("kp = ")).unwrap() + 1;
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    // One line naming the file, the line and the key, not toml's five-line snippet.
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with(&format!(
            "platform-ctl: error: {}: line {line}, column 6: control.kp: invalid type",
            path.display()
        )),
        "{err}"
    );
    assert_eq!(err.matches("invalid type").count(), 1, "{err}");
}

#[test]
fn a_port_that_does_not_exist_fails_with_one_line_naming_it() {
    let out = run_without_port("no-port.csv", "1", &["--step", "dz=50"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/dev/does-not-exist"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn an_unreachable_step_is_refused_before_the_port_is_opened() {
    let out = run_without_port("unreachable.csv", "1", &["--step", "dz=250"]);
    let err = refused_before_the_port(&out, "dz=250");
    assert!(err.contains("leg") && err.contains("limit"), "{err}");
}

#[test]
fn a_port_list_must_match_the_controllers() {
    let out = platform_ctl(&["status", "--config", SHIPPED, "--port", "/dev/a,/dev/b"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("2 ports") && err.contains("3 controllers"),
        "{err}"
    );
}

/// Asserts the help `args` print (with success) contains every one of `needles`.
fn assert_help_contains(args: &[&str], needles: &[&str]) {
    let out = platform_ctl(args);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for needle in needles {
        assert!(help.contains(needle), "`{needle}` missing from:\n{help}");
    }
}

#[test]
fn run_help_documents_the_designed_controller_and_the_move_limits() {
    assert_help_contains(
        &["run", "--help"],
        &[
            "--gains",
            "designed",
            "planned move",
            "--max-speed <MM_S>",
            "--max-accel <MM_S2>",
        ],
    );
}

/// `run` for `duration` on a port that does not exist, telemetry to `name`, with `extra`
/// arguments.
fn run_without_port(name: &str, duration: &str, extra: &[&str]) -> Output {
    let telemetry = scratch(name);
    let mut args = vec![
        "run",
        "--config",
        SHIPPED,
        "--port",
        "/dev/does-not-exist",
        "--duration",
        duration,
        "--telemetry",
        telemetry.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    platform_ctl(&args)
}

/// Stderr of a run refused with exit 1 before it opened the port; `what` names the case.
fn refused_before_the_port(out: &Output, what: &str) -> String {
    assert_eq!(out.status.code(), Some(1), "{what}");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !err.contains("does-not-exist"),
        "{what}: the port was not opened: {err}"
    );
    err
}

/// The planned move's length the designed run prints before opening the port, s.
fn planned_move_s(out: &Output) -> f64 {
    let stdout = String::from_utf8_lossy(&out.stdout);
    stdout
        .split("planned move of ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no planned move in {stdout}"))
}

#[test]
fn move_limits_override_the_designed_plan_and_a_slower_plan_takes_longer() {
    let designed = run_without_port("d.csv", "1", &["--step", "dz=50", "--gains", "designed"]);
    let slow = run_without_port(
        "s.csv",
        "1",
        &[
            "--step",
            "dz=50",
            "--gains",
            "designed",
            "--max-speed",
            "20",
            "--max-accel",
            "200",
        ],
    );
    // Both got as far as the port: the plan was made first.
    for out in [&designed, &slow] {
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("/dev/does-not-exist"), "{err}");
    }
    let (fast_s, slow_s) = (planned_move_s(&designed), planned_move_s(&slow));
    assert!(fast_s > 0.5 && fast_s < 1.5, "designed move {fast_s} s");
    assert!(slow_s > 2.0 * fast_s, "{slow_s} s vs {fast_s} s");
}

#[test]
fn move_limits_without_a_planned_move_or_out_of_range_are_refused_before_the_port() {
    for extra in [
        &["--step", "dz=50", "--max-speed", "20"][..],
        &["--step", "dz=50", "--gains", "designed", "--max-accel", "0"][..],
    ] {
        let out = run_without_port("l.csv", "1", extra);
        let err = refused_before_the_port(&out, &format!("{extra:?}"));
        assert!(err.contains("--max-"), "{extra:?}: {err}");
    }
}

#[test]
fn an_unreachable_designed_step_is_refused_before_the_port_is_opened() {
    let out = run_without_port("u.csv", "1", &["--step", "dz=250", "--gains", "designed"]);
    let err = refused_before_the_port(&out, "designed dz=250");
    assert!(err.contains("leg") && err.contains("limit"), "{err}");
}

/// `run` with `--duration` given as `duration`, on a port that does not exist.
fn run_for(name: &str, duration: &str) -> (Output, PathBuf, std::time::Duration) {
    let telemetry = scratch(name);
    let _ = std::fs::remove_file(&telemetry);
    let started = std::time::Instant::now();
    let out = run_without_port(name, duration, &["--step", "dz=50", "--gains", "designed"]);
    (out, telemetry, started.elapsed())
}

#[test]
fn a_duration_that_is_not_finite_positive_and_bounded_is_refused_before_any_io() {
    // `inf` and `1e9` used to sample the trajectory forever before anything checked them;
    // NaN and 0 got as far as creating the telemetry file and opening the port; -1 was taken
    // for a flag. Each is the argument itself at fault: a usage error, exit 2, like the rest.
    for (i, d) in ["inf", "1e9", "NaN", "0", "-1"].into_iter().enumerate() {
        let (out, telemetry, took) = run_for(&format!("duration-{i}.csv"), d);
        assert_eq!(out.status.code(), Some(2), "{d}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{d}: {err}");
        assert!(
            err.starts_with("platform-ctl: usage: ")
                && err.contains("--duration")
                && err.contains("3600")
                && err.contains("--help"),
            "{d}: {err}"
        );
        assert!(!telemetry.exists(), "{d}: no telemetry file was created");
        assert!(
            took < std::time::Duration::from_secs(10),
            "{d}: took {took:?}"
        );
    }
}

#[test]
fn help_lists_the_exit_codes_and_a_usage_error_exits_2() {
    assert_help_contains(
        &["--help"],
        &[
            "Exit status:",
            "  1  refused",
            "  2  usage",
            "  3  a safety rule",
            "  4  the final duty 0",
        ],
    );
    let out = platform_ctl(&["run", "--no-such-flag"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        err.lines().collect::<Vec<_>>(),
        ["platform-ctl: usage: unexpected argument '--no-such-flag' found (see 'platform-ctl --help')"],
        "one line and the pointer to --help"
    );
}

/// Stderr of a command refused with exit 1 and one line, nothing on stdout.
fn refused_in_one_line(out: &Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{what}: {err}");
    assert!(out.stdout.is_empty(), "{what}: {err}");
    assert_eq!(err.lines().count(), 1, "{what}: {err}");
    assert!(err.starts_with("platform-ctl: error: "), "{what}: {err}");
    err
}

#[test]
fn ik_refuses_an_angle_past_half_a_turn_and_a_plate_below_the_base_naming_them() {
    for (pose, named) in [
        ("0,0,350,0,0,1e308", "yaw 1e308° is beyond ±180°"),
        ("0,0,350,190,0,0", "roll 190° is beyond ±180°"),
        ("0,0,350,0,-180.5,0", "pitch -180.5° is beyond ±180°"),
        ("0,0,-350,0,0,0", "z -350 mm is at or below the base"),
        ("0,0,0,0,0,0", "z 0 mm is at or below the base"),
    ] {
        let err = refused_in_one_line(&shipped_json("ik", "--pose", pose), pose);
        assert!(err.contains(named), "{pose}: {err}");
    }
    // Half a turn is an angle a pose has (the legs cannot reach it: refused as unreachable).
    let out = shipped_json("ik", "--pose", "0,0,350,0,0,180");
    let err = refused_in_one_line(&out, "yaw 180");
    assert!(err.contains("leg") && err.contains("limit"), "{err}");
}

#[test]
fn fk_refuses_leg_lengths_outside_the_legs_range_naming_the_leg() {
    for (legs, named) in [
        (
            "1000,396.3,396.3,396.3,396.3,396.3",
            "leg 1 length 1000 mm is outside the leg's range 300 to 500 mm",
        ),
        (
            "396.3,396.3,396.3,299.99,396.3,396.3",
            "leg 4 length 299.99 mm",
        ),
        (
            "396.3,396.3,396.3,396.3,396.3,500.01",
            "leg 6 length 500.01 mm",
        ),
    ] {
        let err = refused_in_one_line(&shipped_json("fk", "--legs", legs), legs);
        assert!(err.contains(named), "{legs}: {err}");
    }
}

#[test]
fn run_refuses_move_limits_the_legs_cannot_meet_and_out_of_range_poses_before_the_port() {
    for (extra, named) in [
        (
            &[
                "--step",
                "dz=50",
                "--gains",
                "designed",
                "--max-speed",
                "1e308",
            ][..],
            "--max-speed 1e308 is outside the 1 to ",
        ),
        (
            &[
                "--step",
                "dz=50",
                "--gains",
                "designed",
                "--max-accel",
                "1e-300",
            ][..],
            "--max-accel 1e-300 is outside the 1 to ",
        ),
        (
            &["--move", "0,0,350,0,0,200"][..],
            "yaw 200° is beyond ±180°",
        ),
        (
            &["--move", "0,0,-350,0,0,0"][..],
            "z -350 mm is at or below the base",
        ),
        (
            &["--step", "droll=400"][..],
            "step `droll=400`: 400° is beyond ±180°",
        ),
    ] {
        let out = run_without_port("bounds.csv", "1", extra);
        let err = refused_before_the_port(&out, &format!("{extra:?}"));
        assert_eq!(err.lines().count(), 1, "{extra:?}: {err}");
        assert!(err.contains(named), "{extra:?}: {err}");
    }
}

/// `follow` on a port that does not exist, taking datagrams on `listen`, with `extra`
/// arguments.
fn follow_with(listen: &str, extra: &[&str]) -> Output {
    let telemetry = scratch("follow.csv");
    let mut args = vec![
        "follow",
        "--config",
        SHIPPED,
        "--port",
        "/dev/does-not-exist",
        "--listen",
        listen,
        "--duration",
        "1",
        "--telemetry",
        telemetry.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    platform_ctl(&args)
}

#[test]
fn follow_refuses_motion_limits_the_legs_cannot_meet_naming_the_flag_and_range() {
    for (extra, named) in [
        (
            &["--max-speed", "1e308"][..],
            "--max-speed 1e308 is outside the 1 to ",
        ),
        (
            &["--max-speed", "1e-300"][..],
            "--max-speed 1e-300 is outside",
        ),
        (
            &["--max-accel", "1e9"][..],
            "--max-accel 1e9 is outside the 1 to ",
        ),
        (
            &["--max-jerk", "1e-300"][..],
            "--max-jerk 1e-300 is outside the 1 to ",
        ),
        (&["--max-jerk", "1e12"][..], "--max-jerk 1e12 is outside"),
        (&["--max-speed", "NaN"][..], "--max-speed NaN is outside"),
    ] {
        let out = follow_with("127.0.0.1:0", extra);
        let err = refused_before_the_port(&out, &format!("{extra:?}"));
        assert_eq!(err.lines().count(), 1, "{extra:?}: {err}");
        assert!(err.contains(named), "{extra:?}: {err}");
        assert!(err.contains("the legs can do"), "{extra:?}: {err}");
    }
}

#[test]
fn follow_takes_a_bare_port_to_listen_on_as_loopback_and_documents_it() {
    // A bare port gets as far as the controllers' port: the address was taken.
    let out = follow_with("0", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/dev/does-not-exist"), "{err}");
    let out = follow_with("not an address", &[]);
    let err = refused_before_the_port(&out, "bad --listen");
    assert!(err.contains("--listen not an address"), "{err}");
    assert_help_contains(&["follow", "--help"], &["PORT` alone for 127.0.0.1"]);
}
