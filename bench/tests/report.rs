//! The report folder of `bench paper`: every file is there, the page references them, the
//! tables carry the figures; and the HIL edge's pure parts (config copy, missing binaries).

use std::fs;
use std::path::{Path, PathBuf};

use bench::host::hil::{config_with_gains, locate_binaries, HilErrorKind};
use bench::paper::{run_paper, PaperArgs};
use bench::report::plots::{render, Chart, Series};
use sim_rig::{ControllerKind, Scenario, Setup};

fn config_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/platform.toml")
}

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bench-{name}-{}", std::process::id()));
    if dir.exists() {
        fs::remove_dir_all(&dir).expect("clear scratch");
    }
    fs::create_dir_all(&dir).expect("scratch");
    dir
}

fn files_under(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for sub in ["", "plots", "telemetry"] {
        for entry in fs::read_dir(dir.join(sub)).expect("folder") {
            let entry = entry.expect("entry");
            if entry.file_type().expect("type").is_file() {
                let name = entry.file_name().to_string_lossy().into_owned();
                out.push(if sub.is_empty() {
                    name
                } else {
                    format!("{sub}/{name}")
                });
            }
        }
    }
    out.sort();
    out
}

#[test]
fn paper_report_folder_has_every_file_and_the_page_references_them() {
    let out = scratch("report");
    run_paper(&PaperArgs {
        config: config_path(),
        out: out.clone(),
        hil: false,
        bin_dir: None,
    })
    .expect("bench paper");
    let files = files_under(&out);
    for s in ["dz", "dy"] {
        for c in ["paper-fit", "designed"] {
            let telemetry = format!("telemetry/{s}_{c}_virtual.csv");
            assert!(files.contains(&telemetry), "{telemetry} in {files:?}");
            for ext in ["png", "svg"] {
                let plot = format!("plots/{s}_{c}_virtual_leg_errors.{ext}");
                assert!(files.contains(&plot), "{plot} in {files:?}");
            }
        }
        for kind in ["actuator1", "pose"] {
            for ext in ["png", "svg"] {
                let plot = format!("plots/{s}_{kind}.{ext}");
                assert!(files.contains(&plot), "{plot} in {files:?}");
            }
        }
    }
    let html = fs::read_to_string(out.join("index.html")).expect("index.html");
    for f in files.iter().filter(|f| f.as_str() != "index.html") {
        assert!(
            html.contains(&format!("\"{f}\"")),
            "index.html does not reference {f}"
        );
    }
    assert!(html.contains("<table>") && html.contains("paper-fit") && html.contains("designed"));
    // The mismatch table: every leg's settling over its plant's limit, per case.
    assert!(
        html.contains("Near the limit") && html.contains("a-25%") && html.contains("near-limit")
    );
    assert!(
        html.contains("FITTED"),
        "the page says the paper-fit gains were fitted"
    );

    for f in files.iter().filter(|f| f.ends_with(".png")) {
        let bytes = fs::read(out.join(f)).expect("png");
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{f} is a PNG");
    }
    for f in files.iter().filter(|f| f.ends_with(".svg")) {
        let text = fs::read_to_string(out.join(f)).expect("svg");
        assert!(
            text.contains("<svg") && text.contains("time (s)"),
            "{f} is a labelled SVG"
        );
    }
    let telemetry = fs::read(out.join("telemetry/dz_designed_virtual.csv")).expect("telemetry");
    let rows = platform_ctl::run::telemetry::read_all(telemetry.as_slice()).expect("parses");
    assert_eq!(rows.len(), 1000);

    let metrics = fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    let mut lines = metrics.lines();
    assert_eq!(
        lines.next(),
        Some("scenario,controller,source,signal,settling_2pct_s,overshoot_mm,steady_state_error_mm,peak_v,note")
    );
    let pose_rows: Vec<&str> = lines.filter(|l| l.contains(",virtual,pose ")).collect();
    assert_eq!(
        pose_rows.len(),
        Scenario::ALL.len() * ControllerKind::ALL.len(),
        "every scenario by every controller"
    );
    let table = fs::read_to_string(out.join("table.txt")).expect("table.txt");
    assert!(table.contains("bound") && table.contains("experiment") && table.contains("leg 6"));
    fs::remove_dir_all(&out).expect("clean up");
}

#[test]
fn charts_with_text_render_with_the_embedded_font() {
    // plotters' ab_glyph text path fails on a font family nobody registered, so drawing a
    // titled, labelled chart proves the embedded DejaVu Sans is used, whatever the machine has.
    let dir = scratch("chart");
    let chart = Chart {
        title: "a title".to_owned(),
        x_label: "time (s)".to_owned(),
        y_label: "mm".to_owned(),
        series: vec![Series {
            name: "line".to_owned(),
            points: vec![(0.0, 0.0), (1.0, 2.0)],
            dashed: false,
        }],
    };
    let [png, svg] = render(&chart, &dir.join("c")).expect("renders");
    assert!(fs::metadata(png).expect("png").len() > 1000);
    assert!(fs::read_to_string(svg).expect("svg").contains("a title"));
    let empty = Chart {
        series: vec![],
        ..chart
    };
    assert!(
        render(&empty, &dir.join("e")).is_err(),
        "nothing to draw is an error"
    );
    fs::remove_dir_all(&dir).expect("clean up");
}

#[test]
fn hil_config_copy_carries_the_controllers_gains_and_keeps_the_rest() {
    let text = fs::read_to_string(config_path()).expect("config");
    let setup = Setup::from_toml_str(&text).expect("setup");
    let paper_fit = setup.paper_fit();
    let copy = config_with_gains(&setup.config, &paper_fit).expect("copy");
    let reread = Setup::from_toml_str(&copy).expect("the copy is a valid config");
    let g = paper_fit.gains();
    assert_eq!(reread.config.control.kp, g.kp);
    assert_eq!(reread.config.control.ki, g.ki);
    assert_eq!(reread.config.control.kd, g.kd);
    assert_eq!(reread.config.geometry, setup.config.geometry);
    assert_eq!(reread.config.controllers, setup.config.controllers);
    assert_eq!(reread.emulator, setup.emulator);
}

#[test]
fn hil_names_the_missing_binary_and_how_to_build_it() {
    let dir = scratch("bins");
    let err = locate_binaries(Some(&dir)).expect_err("empty folder");
    assert_eq!(err.kind(), HilErrorKind::MissingBinary);
    let message = err.to_string();
    assert!(message.contains("plant-emulator"), "{message}");
    assert!(message.contains("cargo build --release"), "{message}");
    fs::write(dir.join("plant-emulator"), b"").expect("stand-in");
    let message = locate_binaries(Some(&dir))
        .expect_err("one missing")
        .to_string();
    assert!(message.contains("platform-ctl"), "{message}");
    fs::remove_dir_all(&dir).expect("clean up");
}
