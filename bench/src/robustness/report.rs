//! The report of `bench robustness`: the text tables as printed, the runs CSV, the CDF charts
//! and the page.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use platform_ctl::LEGS;

use super::{Group, RobustnessError, RunRow, Study, MOVING_LEG_MM, PLOTS_DIR, RUNS_CSV, TABLE_TXT};
use crate::report::html::{escape, push_table, Figure};
use crate::report::plots::{Chart, Series, XScale};
use crate::report::text::right_aligned;
use crate::report::{plot_figure, INDEX_HTML};
use crate::stats::Percentiles;
use sim_rig::{ControllerKind, Scenario};

/// A figure for tables: 3 decimals, `inf` for a share that did not settle, `–` for none.
fn shown(v: Option<f64>) -> String {
    match v {
        None => "–".to_owned(),
        Some(x) if x.is_infinite() => "inf".to_owned(),
        Some(x) => format!("{x:.3}"),
    }
}

fn share(part: usize, whole: usize) -> String {
    if whole == 0 {
        "–".to_owned()
    } else {
        format!("{:.1} %", 100.0 * part as f64 / whole as f64)
    }
}

/// Column headings of the four percentile columns of `what`.
const PERCENTILE_HEADINGS: [&str; 4] = ["p5", "p50", "p95", "max"];

/// Column headings of a table: `first`, then the percentiles of the ratio and of the overshoot
/// (the last `omit` overshoot columns left out), then `last`.
fn columns(first: &[&str], omit: usize, last: &[&str]) -> Vec<String> {
    let mut out: Vec<String> = first.iter().map(|&c| c.to_owned()).collect();
    out.extend(PERCENTILE_HEADINGS.map(|p| format!("ratio {p}")));
    let overshoot = PERCENTILE_HEADINGS.len() - omit;
    out.extend(
        PERCENTILE_HEADINGS[..overshoot]
            .iter()
            .map(|p| format!("overshoot {p}")),
    );
    out.extend(last.iter().map(|&c| c.to_owned()));
    out
}

/// Column headings of the summary table.
pub fn summary_columns() -> Vec<String> {
    columns(
        &[
            "scenario",
            "controller",
            "runs",
            "stopped/failed",
            "unsettled",
        ],
        0,
        &["unsettled legs (all)"],
    )
}

/// Cells of one group's row, in [`summary_columns`] order. The ratios are of the worst moving
/// leg, the overshoots (mm) the largest of all legs, per completed run.
pub fn summary_cells(g: &Group) -> Vec<String> {
    let mut cells = vec![
        g.scenario.name().to_owned(),
        g.controller.name().to_owned(),
        g.runs.to_string(),
        share(g.runs - g.completed, g.runs),
        share(g.unsettled, g.completed),
    ];
    cells.extend(percentile_cells(&g.ratio));
    cells.extend(percentile_cells(&g.overshoot_mm));
    cells.push(share(g.unsettled_legs.0, g.unsettled_legs.1));
    cells
}

/// p5, p50, p95 and max as table cells ("–" for each when there is nothing to rank).
fn percentile_cells(x: &Option<Percentiles>) -> [String; 4] {
    let p = |f: fn(&Percentiles) -> f64| shown(x.as_ref().map(f));
    [p(|p| p.p5), p(|p| p.p50), p(|p| p.p95), p(|p| p.max)]
}

/// Column headings of the all-legs table (no overshoot max column).
pub fn all_legs_columns() -> Vec<String> {
    columns(&["scenario", "controller", "legs"], 1, &[])
}

/// Cells of one group's all-legs row, in [`all_legs_columns`] order.
pub fn all_legs_cells(g: &Group) -> Vec<String> {
    let mut cells = vec![
        g.scenario.name().to_owned(),
        g.controller.name().to_owned(),
        g.unsettled_legs.1.to_string(),
    ];
    cells.extend(percentile_cells(&g.ratio_all_legs));
    // The all-legs table has no overshoot max column.
    cells.extend(
        percentile_cells(&g.overshoot_all_legs_mm)
            .into_iter()
            .take(3),
    );
    cells
}

/// The text report: the ranges, both tables and the reasons runs did not complete.
pub fn render_text(study: &Study) -> String {
    let mut out = String::new();
    for p in intro(study) {
        out.push_str(&p);
        out.push('\n');
    }
    out.push('\n');
    out.push_str("Per run: worst moving leg's settling/limit, largest leg overshoot (mm)\n");
    let rows: Vec<Vec<String>> = study.groups.iter().map(summary_cells).collect();
    out.push_str(&right_aligned(&summary_columns(), &rows));
    out.push('\n');
    out.push_str("Every leg of every completed run (the small dy legs included)\n");
    let rows: Vec<Vec<String>> = study.groups.iter().map(all_legs_cells).collect();
    out.push_str(&right_aligned(&all_legs_columns(), &rows));
    let reasons = reason_lines(study);
    if !reasons.is_empty() {
        out.push('\n');
        out.push_str("Runs that did not complete\n");
        for r in reasons {
            out.push_str(&r);
            out.push('\n');
        }
    }
    out
}

fn reason_lines(study: &Study) -> Vec<String> {
    let mut out = Vec::new();
    for g in &study.groups {
        for (reason, n) in &g.not_completed {
            out.push(format!(
                "{}/{}: {n} × {reason}",
                g.scenario.name(),
                g.controller.name()
            ));
        }
    }
    out
}

/// The paragraphs above the tables: how the runs were made and what the figures mean.
pub fn intro(study: &Study) -> Vec<String> {
    let samples = study
        .rows
        .iter()
        .map(|r| r.sample.index + 1)
        .max()
        .unwrap_or(0);
    let mut out = vec![
        format!(
            "Model mismatch Monte Carlo: {samples} sampled plants (seed {}), every controller on the paper's 50 mm steps, {} s of deterministic virtual time per run (the same for every controller: paper-fit settles in about 6 s, and a common record length keeps the settling figures comparable), {} runs in {:.1} s of wall time on {} threads.",
            study.seed,
            study.duration_s,
            study.rows.len(),
            study.wall.as_secs_f64(),
            study.threads,
        ),
        "The controllers are made from the config's model; each sample's emulated plant, duty ramp, link and encoders differ from it, drawn independently:".to_owned(),
    ];
    out.extend(
        study
            .ranges
            .describe()
            .into_iter()
            .map(|d| format!("  {d}")),
    );
    out.push(format!(
        "ratio: a leg's 2 % settling time over the physical limit of that leg's move on the sampled plant (bang-bang at full voltage with braking, through the sampled duty ramp); per run the worst of the legs moving more than {MOVING_LEG_MM} mm, infinite (inf) if one of them did not settle within the run. overshoot: the largest of the six legs', mm. Percentiles over completed runs; runs a safety rule stopped, or that failed on the bus, are counted apart by reason."
    ));
    out
}

pub(super) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RobustnessError + '_ {
    move |source| RobustnessError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(String::new, |x| format!("{x}"))
}

/// Writes every run as one CSV row: the sample's draws, then the figures.
pub fn write_runs_csv<W: std::io::Write>(rows: &[RunRow], out: W) -> Result<(), csv::Error> {
    let mut w = csv::Writer::from_writer(out);
    let mut head: Vec<String> = [
        "sample",
        "scenario",
        "controller",
        "outcome",
        "reason",
        "a_factor",
        "k2_factor",
        "omega_factor",
        "k1_factor",
        "dead_zone_low_out_v",
        "dead_zone_high_out_v",
        "duty_accel_factor",
        "duty_accel",
        "latency_ms",
        "noise_std_mm",
        "noise_seed",
        "worst_moving_ratio",
        "max_overshoot_mm",
        "pose_settling_s",
        "pose_overshoot_mm",
    ]
    .map(str::to_owned)
    .to_vec();
    for leg in 1..=LEGS {
        for what in [
            "change_mm",
            "limit_s",
            "settling_s",
            "ratio",
            "overshoot_mm",
        ] {
            head.push(format!("leg{leg}_{what}"));
        }
    }
    head.push("note".to_owned());
    w.write_record(&head)?;
    for r in rows {
        let s = &r.sample;
        let mut rec = vec![
            s.index.to_string(),
            r.scenario.name().to_owned(),
            r.controller.name().to_owned(),
            r.outcome.name().to_owned(),
            r.outcome.reason().to_owned(),
            s.a.to_string(),
            s.k2.to_string(),
            s.omega.to_string(),
            s.k1.to_string(),
            s.dead_zone_low_out_v.to_string(),
            s.dead_zone_high_out_v.to_string(),
            s.duty_accel_factor.to_string(),
            r.duty_accel.to_string(),
            s.latency_ms.to_string(),
            s.noise_std_mm.to_string(),
            s.noise_seed.to_string(),
            opt(r.worst_moving_ratio()),
            opt(r.max_overshoot_mm()),
            opt(r.pose_settling_s),
            opt(r.pose_overshoot_mm),
        ];
        for l in &r.legs {
            rec.extend([
                l.change_mm.to_string(),
                l.limit_s.to_string(),
                opt(l.settling_s),
                opt(l.ratio),
                opt(l.overshoot_mm),
            ]);
        }
        rec.push(r.note.clone());
        w.write_record(&rec)?;
    }
    w.flush()?;
    Ok(())
}

/// Empirical CDF of `values`' finite entries as a step line; the entries that are not finite
/// (runs that did not settle) keep the curve below 1.
fn cdf_points(values: &[f64]) -> Vec<(f64, f64)> {
    let n = values.len();
    let mut finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    finite.sort_by(f64::total_cmp);
    let mut points = Vec::with_capacity(2 * finite.len());
    for (i, &x) in finite.iter().enumerate() {
        points.push((x, i as f64 / n as f64));
        points.push((x, (i + 1) as f64 / n as f64));
    }
    points
}

/// One CDF chart of a per-run figure, a line per scenario and controller (dy dashed).
fn cdf_chart(study: &Study, title: &str, x_label: &str, f: fn(&RunRow) -> Option<f64>) -> Chart {
    let series = study
        .groups
        .iter()
        .map(|g| {
            let values: Vec<f64> = study
                .rows
                .iter()
                .filter(|r| r.scenario == g.scenario && r.controller == g.controller)
                .filter_map(f)
                .collect();
            Series {
                name: format!("{} {}", g.scenario.name(), g.controller.name()),
                points: cdf_points(&values),
                dashed: g.scenario == Scenario::Dy,
            }
        })
        .collect();
    Chart {
        title: title.to_owned(),
        x_label: x_label.to_owned(),
        y_label: "share of completed runs".to_owned(),
        series,
    }
}

/// The charts of the report: a CDF of the ratio per controller (their scales differ by far),
/// and one of the overshoot.
pub fn charts(study: &Study) -> Vec<(String, Chart)> {
    let mut out = Vec::new();
    let mut kinds: Vec<ControllerKind> = Vec::new();
    for g in &study.groups {
        if !kinds.contains(&g.controller) {
            kinds.push(g.controller);
        }
    }
    for kind in kinds {
        let only = Study {
            groups: study
                .groups
                .iter()
                .filter(|g| g.controller == kind)
                .cloned()
                .collect(),
            ..study.clone()
        };
        out.push((
            format!("ratio_cdf_{}", kind.name()),
            cdf_chart(
                &only,
                &format!(
                    "{}: settling / physical limit, worst leg moving > {MOVING_LEG_MM} mm",
                    kind.name()
                ),
                "settling time / limit on the sampled plant",
                RunRow::worst_moving_ratio,
            ),
        ));
    }
    out.push((
        "overshoot_cdf".to_owned(),
        cdf_chart(
            study,
            "largest leg overshoot",
            "overshoot (mm)",
            RunRow::max_overshoot_mm,
        ),
    ));
    out
}

/// The page: the intro, both tables, the reasons, the files and the plots.
pub fn render_html(study: &Study, files: &[String], figures: &[Figure]) -> String {
    let title = "Stewart platform: controllers under model mismatch (virtual time)";
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    let _ = writeln!(h, "<title>{}</title>", escape(title));
    h.push_str(
        "<style>\nbody{font-family:sans-serif;margin:2em;max-width:1100px}\n\
         table{border-collapse:collapse;font-size:0.9em}\n\
         td,th{border:1px solid #bbb;padding:2px 6px}\ntd.n{text-align:right}\n\
         img{max-width:100%;border:1px solid #ddd}\n</style>\n</head>\n<body>\n",
    );
    let _ = writeln!(h, "<h1>{}</h1>", escape(title));
    for p in intro(study) {
        let _ = writeln!(h, "<p>{}</p>", escape(&p));
    }
    h.push_str("<h2>Per run: worst moving leg's settling/limit, largest leg overshoot (mm)</h2>\n");
    let rows: Vec<Vec<String>> = study.groups.iter().map(summary_cells).collect();
    push_table(&mut h, &summary_columns(), &rows, 2);
    h.push_str("<h2>Every leg of every completed run (the small dy legs included)</h2>\n");
    let rows: Vec<Vec<String>> = study.groups.iter().map(all_legs_cells).collect();
    push_table(&mut h, &all_legs_columns(), &rows, 2);
    let reasons = reason_lines(study);
    if !reasons.is_empty() {
        h.push_str("<h2>Runs that did not complete</h2>\n<ul>\n");
        for r in reasons {
            let _ = writeln!(h, "<li>{}</li>", escape(&r));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("<h2>Files</h2>\n<ul>\n");
    for f in files {
        let f = escape(f);
        let _ = writeln!(h, "<li><a href=\"{f}\">{f}</a></li>");
    }
    h.push_str("</ul>\n<h2>Plots</h2>\n");
    for fig in figures {
        let (png, svg, caption) = (escape(&fig.png), escape(&fig.svg), escape(&fig.caption));
        let _ = writeln!(
            h,
            "<h3>{caption}</h3>\n<p><a href=\"{svg}\"><img src=\"{png}\" alt=\"{caption}\"></a></p>"
        );
    }
    h.push_str("</body>\n</html>\n");
    h
}

/// Writes the report folder (created if needed): the runs CSV, the text table, the plots and
/// the page; returns every file written, the page last.
pub fn write_study(dir: &Path, study: &Study) -> Result<Vec<PathBuf>, RobustnessError> {
    let plots_dir = dir.join(PLOTS_DIR);
    for d in [dir, plots_dir.as_path()] {
        std::fs::create_dir_all(d).map_err(io_err(d))?;
    }
    let mut written = Vec::new();
    let csv_path = dir.join(RUNS_CSV);
    let file = std::fs::File::create(&csv_path).map_err(io_err(&csv_path))?;
    write_runs_csv(&study.rows, std::io::BufWriter::new(file))?;
    written.push(csv_path);
    let text_path = dir.join(TABLE_TXT);
    std::fs::write(&text_path, render_text(study)).map_err(io_err(&text_path))?;
    written.push(text_path);
    let mut figures = Vec::new();
    for (stem, chart) in charts(study) {
        // A chart with no finite point (every run stopped or unsettled) has nothing to draw.
        if chart.series.iter().all(|s| s.points.is_empty()) {
            continue;
        }
        let (figure, files) = plot_figure(&chart, &plots_dir, &stem, XScale::Linear)?;
        figures.push(figure);
        written.extend(files);
    }
    let page = dir.join(INDEX_HTML);
    let files = [RUNS_CSV.to_owned(), TABLE_TXT.to_owned()];
    std::fs::write(&page, render_html(study, &files, &figures)).map_err(io_err(&page))?;
    written.push(page);
    Ok(written)
}
