//! Input `platform-ctl run` must refuse: a malformed config, a trajectory that leaves the
//! workspace, a port that does not exist, a port where nothing answers. Each gives a clear
//! message and a non-zero exit, and the emulator's trace shows no motor ever driven.

use std::time::Duration;

use stewart_hil_tests::trace::{self, drives_motor};
use stewart_hil_tests::{as_strs, Finished, PlatformCtl, Rig};

/// Longest a refused run may take.
const LIMIT: Duration = Duration::from_secs(20);

/// Runs a 1 s heave step with `step` on `port` (the emulator's when `None`) against an
/// emulator on the rig's config; returns the run and every request the emulator received.
fn run_against_emulator(
    rig: &Rig,
    step: &str,
    port: Option<&str>,
    emulator_args: &[&str],
) -> (Finished, Vec<trace::Sent>) {
    let emulator = rig.emulator(emulator_args).expect("emulator ready");
    let port = port.map_or_else(|| emulator.port(), str::to_owned);
    let args = rig.run_args(&port, step, "1");
    let done = PlatformCtl::run(rig.scratch.dir(), &as_strs(&args), LIMIT).expect("run ends");
    emulator.terminate().expect("emulator stops");
    let sent = trace::requests(&rig.trace().expect("trace")).expect("requests decode");
    (done, sent)
}

#[test]
fn a_malformed_config_is_refused_naming_the_key_before_anything_is_sent() {
    let cases: [(&str, (&str, &str), &[&str]); 3] = [
        (
            "cfg-range",
            ("rate_hz = 100.0", "rate_hz = -100.0"),
            &["control.rate_hz", "-100"],
        ),
        (
            "cfg-type",
            ("kp = 2.0", "kp = \"two\""),
            &["kp", "expected f64"],
        ),
        (
            "cfg-unknown",
            ("kd = 0.05", "kd = 0.05\nkdd = 0.01"),
            &["kdd"],
        ),
    ];
    for (name, edit, named) in cases {
        // The emulator validates the same schema, so it runs on the good config and
        // platform-ctl is given the malformed one.
        let rig = Rig::new(name, &[]).expect("rig");
        let bad = Rig::new(&format!("{name}-bad"), &[edit]).expect("bad rig");
        let emulator = rig.emulator(&[]).expect("emulator ready");
        let args = bad.run_args(&emulator.port(), "dz=50", "1");
        let done = PlatformCtl::run(rig.scratch.dir(), &as_strs(&args), LIMIT).expect("run ends");
        emulator.terminate().expect("emulator stops");
        let sent = trace::requests(&rig.trace().expect("trace")).expect("requests decode");
        done.assert_refused(named);
        // The TOML error names the file and the line, on that one line.
        assert!(done.stderr.contains("platform.toml"), "{}", done.output());
        if name != "cfg-range" {
            assert!(done.stderr.contains("line "), "{}", done.output());
        }
        assert!(sent.is_empty(), "{name}: nothing sent, got {sent:?}");
    }
}

#[test]
fn a_trajectory_leaving_the_workspace_is_refused_before_any_motion_naming_the_leg_and_limit() {
    let rig = Rig::new("unreachable", &[]).expect("rig");
    let (done, sent) = run_against_emulator(&rig, "dz=500", None, &[]);
    done.assert_refused(&["unreachable", "leg 1", "200.00 mm limit"]);
    assert!(
        sent.is_empty(),
        "refused before the port was touched: {sent:?}"
    );
}

#[test]
fn a_port_that_does_not_exist_is_refused_naming_it() {
    let rig = Rig::new("no-port", &[]).expect("rig");
    let missing = rig.scratch.path("no-such-tty");
    let missing = missing.display().to_string();
    let (done, sent) = run_against_emulator(&rig, "dz=50", Some(&missing), &[]);
    done.assert_refused(&[&format!("cannot open port {missing}")]);
    assert!(sent.is_empty(), "nothing reached the emulator: {sent:?}");
}

#[test]
fn a_port_where_nothing_answers_fails_start_up_with_the_timeout_and_never_drives_a_motor() {
    let rig = Rig::new("silent", &[]).expect("rig");
    // Every reply dropped: the controllers hear the host but it hears nothing back.
    let (done, sent) = run_against_emulator(&rig, "dz=50", None, &["--drop", "1"]);
    done.assert_refused(&["start-up", "timed out", "0x80"]);
    assert!(!sent.is_empty(), "the host did try the port");
    let driven: Vec<_> = sent.iter().filter(|s| drives_motor(&s.request)).collect();
    assert!(driven.is_empty(), "only duty 0 may be sent: {driven:?}");
}
