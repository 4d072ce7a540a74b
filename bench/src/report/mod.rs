//! The report folder of `bench paper`: telemetry CSVs, the metrics CSV and text table, PNG and
//! SVG plots like the paper's Figs. 6-11, and `index.html` showing them together.

pub mod html;
pub mod plots;
pub mod table;
pub mod text;

use std::fs;
use std::path::{Path, PathBuf};

use platform_ctl::{Summary, TelemetryRow, LEGS};
use thiserror::Error;

use html::Figure;
use plots::{Chart, PlotError, Series};
use sim_rig::{ControllerKind, Scenario};
use table::{Line, Source};

/// Sub-folder of the telemetry CSVs.
pub const TELEMETRY_DIR: &str = "telemetry";
/// Sub-folder of the plots.
pub const PLOTS_DIR: &str = "plots";
/// The metrics CSV.
pub const METRICS_CSV: &str = "metrics.csv";
/// The text table, as printed.
pub const TABLE_TXT: &str = "table.txt";
/// The page.
pub const INDEX_HTML: &str = "index.html";

/// Why the report could not be written.
#[derive(Debug, Error)]
pub enum ReportError {
    /// A file or folder could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// File or folder.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The metrics CSV failed.
    #[error("metrics CSV: {0}")]
    Csv(#[from] csv::Error),
    /// A plot failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// One run as the report shows it.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// Experiment.
    pub scenario: Scenario,
    /// Controller.
    pub controller: ControllerKind,
    /// Virtual time or HIL.
    pub source: Source,
    /// Telemetry CSV bytes as written by the runner.
    pub telemetry_csv: Vec<u8>,
    /// The same telemetry, parsed.
    pub rows: Vec<TelemetryRow>,
    /// Step figures of the run.
    pub summary: Summary,
}

impl RunRecord {
    /// `dz_paper-fit_virtual`: the stem of this run's files.
    pub fn stem(&self) -> String {
        format!(
            "{}_{}_{}",
            self.scenario.name(),
            self.controller.name(),
            self.source.name()
        )
    }

    /// `paper-fit (virtual)`: this run in legends.
    pub fn label(&self) -> String {
        format!("{} ({})", self.controller.name(), self.source.name())
    }
}

/// Everything `bench paper` reports.
#[derive(Debug, Clone)]
pub struct PaperReport {
    /// Paragraphs above the table (how the runs were made, the gains, the targets).
    pub intro: Vec<String>,
    /// The table, in display order.
    pub lines: Vec<Line>,
    /// The runs, each with its telemetry.
    pub runs: Vec<RunRecord>,
    /// Further tables below the step figures: a heading and preformatted text each.
    pub sections: Vec<(String, String)>,
}

/// Draws `chart` with its x axis scaled as `scale` into `plots_dir` (the report's
/// [`PLOTS_DIR`]) as `stem.png` and `stem.svg`: the figure as the page shows it and the two
/// files written.
pub fn plot_figure(
    chart: &Chart,
    plots_dir: &Path,
    stem: &str,
    scale: plots::XScale,
) -> Result<(Figure, [PathBuf; 2]), PlotError> {
    let files = plots::render_scaled(chart, &plots_dir.join(stem), scale)?;
    let figure = Figure {
        caption: chart.title.clone(),
        png: format!("{PLOTS_DIR}/{stem}.png"),
        svg: format!("{PLOTS_DIR}/{stem}.svg"),
    };
    Ok((figure, files))
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    fs::write(path, bytes).map_err(io_err(path))
}

/// Leg-length error (setpoint minus measured) of every actuator against time (Figs. 6, 7, 9,
/// 10).
fn leg_error_chart(run: &RunRecord) -> Chart {
    let series = (0..LEGS)
        .map(|i| Series {
            name: format!("actuator {}", i + 1),
            points: run
                .rows
                .iter()
                .filter(|r| !r.failed)
                .map(|r| (r.time_s, r.setpoint_mm[i] - r.measured_mm[i]))
                .collect(),
            dashed: false,
        })
        .collect();
    Chart {
        title: format!(
            "{}, leg-length error of each actuator, {}",
            scenario_title(run.scenario),
            run.label()
        ),
        x_label: "time (s)".to_owned(),
        y_label: "setpoint − measured length (mm)".to_owned(),
        series,
    }
}

/// Actuator 1's displacement from its start against time, with each controller's setpoint
/// (Figs. 8, 11).
fn actuator_one_chart(scenario: Scenario, runs: &[&RunRecord]) -> Chart {
    let mut series = Vec::new();
    let mut setpoints_shown: Vec<ControllerKind> = Vec::new();
    for run in runs {
        let Some(first) = run.rows.iter().find(|r| !r.failed) else {
            continue;
        };
        let origin = first.measured_mm[0];
        if !setpoints_shown.contains(&run.controller) {
            setpoints_shown.push(run.controller);
            series.push(Series {
                name: format!("setpoint, {}", run.controller.name()),
                points: run
                    .rows
                    .iter()
                    .map(|r| (r.time_s, r.setpoint_mm[0] - origin))
                    .collect(),
                dashed: true,
            });
        }
        series.push(Series {
            name: run.label(),
            points: run
                .rows
                .iter()
                .filter(|r| !r.failed)
                .map(|r| (r.time_s, r.measured_mm[0] - origin))
                .collect(),
            dashed: false,
        });
    }
    Chart {
        title: format!("{}, actuator 1 displacement", scenario_title(scenario)),
        x_label: "time (s)".to_owned(),
        y_label: "displacement (mm)".to_owned(),
        series,
    }
}

/// The moved pose axis (from FK) against time, with the step's target.
fn pose_chart(scenario: Scenario, runs: &[&RunRecord]) -> Chart {
    let axis = scenario.axis();
    let mut series = Vec::new();
    let mut end = 0.0_f64;
    let mut origin_seen = None;
    for run in runs {
        let poses: Vec<(f64, f64)> = run
            .rows
            .iter()
            .filter_map(|r| r.pose.map(|p| (r.time_s, p.to_array()[axis])))
            .collect();
        let Some(&(_, origin)) = poses.first() else {
            continue;
        };
        origin_seen = Some(origin);
        end = end.max(poses.last().map_or(0.0, |p| p.0));
        series.push(Series {
            name: run.label(),
            points: poses.iter().map(|&(t, v)| (t, v - origin)).collect(),
            dashed: false,
        });
    }
    if origin_seen.is_some() {
        series.insert(
            0,
            Series {
                name: format!("target {:+} mm", sim_rig::STEP_MM),
                points: vec![(0.0, sim_rig::STEP_MM), (end, sim_rig::STEP_MM)],
                dashed: true,
            },
        );
    }
    Chart {
        title: format!(
            "{}, platform {} from the pose estimate (FK)",
            scenario_title(scenario),
            platform_ctl::run::summary::AXIS_NAMES[axis]
        ),
        x_label: "time (s)".to_owned(),
        y_label: format!(
            "{} − {}₀ (mm)",
            platform_ctl::run::summary::AXIS_NAMES[axis],
            platform_ctl::run::summary::AXIS_NAMES[axis]
        ),
        series,
    }
}

fn scenario_title(scenario: Scenario) -> String {
    format!("50 mm step in {}", &scenario.name()[1..])
}

/// Writes the report into `dir` (created if needed); returns every file written, the page
/// last.
pub fn write_report(dir: &Path, report: &PaperReport) -> Result<Vec<PathBuf>, ReportError> {
    let telemetry_dir = dir.join(TELEMETRY_DIR);
    let plots_dir = dir.join(PLOTS_DIR);
    for d in [dir, &telemetry_dir, &plots_dir] {
        fs::create_dir_all(d).map_err(io_err(d))?;
    }
    let mut written = Vec::new();
    let mut links = Vec::new();
    for run in &report.runs {
        let name = format!("{}.csv", run.stem());
        let path = telemetry_dir.join(&name);
        write_file(&path, &run.telemetry_csv)?;
        links.push(format!("{TELEMETRY_DIR}/{name}"));
        written.push(path);
    }
    let metrics = dir.join(METRICS_CSV);
    let mut csv_bytes = Vec::new();
    table::write_csv(&report.lines, &mut csv_bytes)?;
    write_file(&metrics, &csv_bytes)?;
    links.insert(0, METRICS_CSV.to_owned());
    written.push(metrics);
    let text = dir.join(TABLE_TXT);
    write_file(&text, table::render_text(&report.lines).as_bytes())?;
    links.insert(1, TABLE_TXT.to_owned());
    written.push(text);

    let mut figures = Vec::new();
    let mut plot = |chart: &Chart, stem: String| -> Result<(), ReportError> {
        let (figure, files) = plot_figure(chart, &plots_dir, &stem, plots::XScale::Linear)?;
        figures.push(figure);
        written.extend(files);
        Ok(())
    };
    for scenario in Scenario::ALL {
        let runs: Vec<&RunRecord> = report
            .runs
            .iter()
            .filter(|r| r.scenario == scenario)
            .collect();
        if runs.is_empty() {
            continue;
        }
        for run in &runs {
            plot(&leg_error_chart(run), format!("{}_leg_errors", run.stem()))?;
        }
        plot(
            &actuator_one_chart(scenario, &runs),
            format!("{}_actuator1", scenario.name()),
        )?;
        plot(
            &pose_chart(scenario, &runs),
            format!("{}_pose", scenario.name()),
        )?;
    }
    let page = dir.join(INDEX_HTML);
    let html = html::render(
        "Stewart platform: the paper's experiments on the emulated platform",
        &report.intro,
        &report.lines,
        &report.sections,
        &links,
        &figures,
    );
    write_file(&page, html.as_bytes())?;
    written.push(page);
    Ok(written)
}
