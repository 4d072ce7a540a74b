//! `--summary-json` through the real binaries over the emulator: the file a `run` and a `home`
//! write holds the figures of the summary they print, number for number.

use std::time::Duration;

use serde_json::Value;
use stewart_hil_tests::{as_strs, Counters, PlatformCtl, Rig};

/// Longest a run or a homing may take from start to exit.
const LIMIT: Duration = Duration::from_secs(60);

/// A figure as printed: `decimals` places, or the line's word for a missing one.
fn shown(v: &Value, decimals: usize) -> String {
    format!("{:.*}", decimals, v.as_f64().expect("a number"))
}

/// The printed step figures (`settling 0.947 s, overshoot ...`) rebuilt from `figures`.
fn figures_text(figures: &Value, unit: &str) -> String {
    if let Some(error) = figures.get("error") {
        return format!("no step figures ({})", error.as_str().unwrap());
    }
    let key = |name: &str| format!("{name}_{unit}");
    let settling = match &figures["settling_s"] {
        Value::Null => "not settled".to_owned(),
        s => format!("settling {} s", shown(s, 3)),
    };
    format!(
        "{settling}, overshoot {} {unit}, steady-state error {} {unit}",
        shown(&figures[key("overshoot")], 4),
        shown(&figures[key("steady_state_error")], 4)
    )
}

/// Asserts the summary file of `what` (`run`, or the move home) says what `stdout` printed.
fn assert_agree(stdout: &str, json: &Value, what: &str) {
    let line = |text: String| {
        assert!(
            stdout.lines().any(|l| l == text),
            "printed summary lacks `{text}`:\n{stdout}\n{json:#}"
        );
    };
    match json["outcome"].as_str().unwrap() {
        "completed" => {
            assert!(json["stop"].is_null(), "{json:#}");
            line(format!("{what} completed"));
        }
        "stopped" => line(format!(
            "{what} stopped: {}",
            json["stop"]["message"].as_str().unwrap()
        )),
        other => panic!("outcome {other}"),
    }
    let counters = Counters::parse(stdout).expect("counters line");
    assert_eq!(json["cycles"], counters.cycles, "{json:#}");
    assert_eq!(json["failed_cycles"], counters.failed_cycles, "{json:#}");
    assert_eq!(json["retries"], counters.retries, "{json:#}");
    assert_eq!(
        json["missed_deadlines"], counters.missed_deadlines,
        "{json:#}"
    );
    let legs = json["legs"].as_array().expect("legs");
    assert_eq!(legs.len(), 6);
    for (i, leg) in legs.iter().enumerate() {
        assert_eq!(leg["leg"], i + 1);
        line(format!(
            "leg {}: {}, peak {} V",
            i + 1,
            figures_text(leg, "mm"),
            shown(&leg["peak_v"], 2)
        ));
    }
    let pose = json["pose"].as_object().expect("pose");
    assert_eq!(pose.len(), 1, "{json:#}");
    for (axis, figures) in pose {
        let unit = if ["x", "y", "z"].contains(&axis.as_str()) {
            "mm"
        } else {
            "deg"
        };
        line(format!("pose {axis}: {}", figures_text(figures, unit)));
    }
    let time = &json["cycle_time_ms"];
    line(format!(
        "cycle time mean {} ms, max {} ms",
        shown(&time["mean"], 2),
        shown(&time["max"], 2)
    ));
    let kept = stdout
        .lines()
        .find_map(|l| l.strip_prefix("cycle time p99 "))
        .expect("p99 line");
    assert!(
        kept.starts_with(&format!("{} ms over ", shown(&time["p99"], 3))),
        "{kept} vs {json:#}"
    );
    line(format!(
        "scheduling: {}",
        json["scheduling"].as_str().expect("scheduling")
    ));
}

fn summary(path: &std::path::Path, done: &stewart_hil_tests::Finished) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("summary {}: {e}\n{}", path.display(), done.output()));
    serde_json::from_str(&text).expect("summary is JSON")
}

#[test]
fn a_runs_summary_file_holds_the_figures_it_printed() {
    let rig = Rig::new("summary-run", &[]).expect("rig");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let path = rig.scratch.dir().join("summary.json");
    let mut args = rig.run_args(&emulator.port(), "dz=50", "3");
    args.extend(["--summary-json".to_owned(), path.display().to_string()]);
    let done = PlatformCtl::run(rig.scratch.dir(), &as_strs(&args), LIMIT).expect("run ends");
    emulator.terminate().expect("emulator stops");
    let json = summary(&path, &done);
    assert_agree(&done.stdout, &json, "run");
    if json["outcome"] == "completed" {
        assert!(done.status.success(), "{}", done.output());
        assert!(json["pose"]["z"]["settling_s"].is_number(), "{json:#}");
    }
}

#[test]
fn a_homings_summary_file_holds_the_figures_of_the_move_home() {
    let rig = Rig::new("summary-home", &[]).expect("rig");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let path = rig.scratch.dir().join("home.json");
    let args = [
        "home",
        "--config",
        &rig.config.display().to_string(),
        "--port",
        &emulator.port(),
        "--rt-priority",
        "0",
        "--summary-json",
        &path.display().to_string(),
    ];
    let done = PlatformCtl::run(rig.scratch.dir(), &args, LIMIT).expect("home ends");
    emulator.terminate().expect("emulator stops");
    assert!(done.stdout.contains("end stops found"), "{}", done.output());
    assert_agree(&done.stdout, &summary(&path, &done), "run");
}

#[test]
fn a_summary_file_that_cannot_be_written_is_named_and_fails_the_run() {
    let rig = Rig::new("summary-unwritable", &[]).expect("rig");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let path = rig.scratch.dir().join("missing-dir").join("summary.json");
    let mut args = rig.run_args(&emulator.port(), "dz=5", "0.5");
    args.extend(["--summary-json".to_owned(), path.display().to_string()]);
    let done = PlatformCtl::run(rig.scratch.dir(), &as_strs(&args), LIMIT).expect("run ends");
    emulator.terminate().expect("emulator stops");
    assert_ne!(done.code(), Some(0), "{}", done.output());
    let said = format!(
        "platform-ctl: error: cannot write the run summary {}: ",
        path.display()
    );
    assert!(done.stderr.contains(&said), "{}", done.output());
}
