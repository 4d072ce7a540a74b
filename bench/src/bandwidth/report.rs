//! The report of `bench bandwidth`: per axis and controller the figures of the sweep, the
//! tables as printed, the points CSV, the Bode charts and the page.

use std::path::Path;

use platform_ctl::control::designed::full_effective_v;

use super::response::bandwidth;
use super::{
    unwrap_phase_deg, Axis, Bandwidth, BandwidthArgs, BandwidthError, Point, Sweep, ERROR_HZ,
    MEASURE_MIN_PERIODS, MEASURE_MIN_S, POINTS_CSV, SETTLE_MIN_S, SUMMARY_TXT,
};
use crate::report::html::{self, HtmlTable};
use crate::report::plot_figure;
use crate::report::plots::{Chart, Series, XScale};
use sim_rig::{Setup, TrackingController};

/// The figures of one axis and controller.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisSummary {
    /// Axis.
    pub axis: Axis,
    /// Controller name.
    pub controller: &'static str,
    /// Amplitude, in the unit shown.
    pub amplitude: f64,
    /// The −3 dB bandwidth.
    pub bandwidth: Option<Bandwidth>,
    /// Largest gain of the sweep, dB, and its frequency, Hz.
    pub peak_gain: Option<(f64, f64)>,
    /// The point at [`ERROR_HZ`], if swept.
    pub at_error_hz: Option<Point>,
    /// Lowest frequency whose fit window had a leg at full supply voltage, Hz.
    pub first_saturated_hz: Option<f64>,
    /// Lowest frequency whose sine asks a leg for more than its full-voltage speed, Hz.
    pub first_over_speed_hz: Option<f64>,
    /// Lowest frequency whose sine asks open loop for more than the full effective voltage, Hz.
    pub first_over_voltage_hz: Option<f64>,
}

/// The points of `axis` and `controller`, by frequency.
fn series<'a>(points: &'a [Point], axis: Axis, controller: &str) -> Vec<&'a Point> {
    let mut s: Vec<&Point> = points
        .iter()
        .filter(|p| p.spec.axis == axis && p.controller == controller)
        .collect();
    s.sort_by(|a, b| a.spec.frequency_hz.total_cmp(&b.spec.frequency_hz));
    s
}

/// The figures of `axis` under `controller` from its points.
pub fn summarise(points: &[Point], axis: Axis, controller: &'static str) -> AxisSummary {
    let s = series(points, axis, controller);
    let response: Vec<(f64, f64)> = s.iter().map(|p| (p.spec.frequency_hz, p.gain)).collect();
    AxisSummary {
        axis,
        controller,
        amplitude: s.first().map_or(0.0, |p| axis.shown(p.spec.amplitude)),
        bandwidth: bandwidth(&response),
        peak_gain: s
            .iter()
            .max_by(|a, b| a.gain.total_cmp(&b.gain))
            .map(|p| (p.gain_db(), p.spec.frequency_hz)),
        at_error_hz: s
            .iter()
            .find(|p| (p.spec.frequency_hz - ERROR_HZ).abs() < 1e-9)
            .map(|p| **p),
        first_saturated_hz: s
            .iter()
            .find(|p| p.saturated_share > 0.0)
            .map(|p| p.spec.frequency_hz),
        first_over_speed_hz: s
            .iter()
            .find(|p| p.speed_demand > 1.0)
            .map(|p| p.spec.frequency_hz),
        first_over_voltage_hz: s
            .iter()
            .find(|p| p.voltage_demand > 1.0)
            .map(|p| p.spec.frequency_hz),
    }
}

fn hz_or_none(v: Option<f64>) -> String {
    v.map_or_else(|| "none".to_owned(), |hz| format!("{hz:.3}"))
}

/// Header of the summary table.
pub const SUMMARY_HEADER: [&str; 10] = [
    "axis",
    "controller",
    "amplitude",
    "-3 dB bandwidth",
    "peak gain dB @ Hz",
    "1 Hz RMS error",
    "1 Hz error %",
    "saturates from Hz",
    "over speed from Hz",
    "over voltage from Hz",
];

/// The summary's cells, one row per axis and controller.
pub fn summary_cells(summaries: &[AxisSummary]) -> Vec<Vec<String>> {
    summaries
        .iter()
        .map(|s| {
            let unit = s.axis.unit();
            vec![
                s.axis.name().to_owned(),
                s.controller.to_owned(),
                format!("{} {unit}", s.amplitude),
                s.bandwidth
                    .map_or_else(|| "none".to_owned(), |b| b.to_string()),
                s.peak_gain.map_or_else(
                    || "none".to_owned(),
                    |(db, hz)| format!("{db:+.2} @ {hz:.3}"),
                ),
                s.at_error_hz.map_or_else(
                    || "not swept".to_owned(),
                    |p| format!("{:.4} {unit}", s.axis.shown(p.rms_error)),
                ),
                s.at_error_hz.map_or_else(
                    || "not swept".to_owned(),
                    |p| format!("{:.1}", 100.0 * p.rms_error_share()),
                ),
                hz_or_none(s.first_saturated_hz),
                hz_or_none(s.first_over_speed_hz),
                hz_or_none(s.first_over_voltage_hz),
            ]
        })
        .collect()
}

/// Header of the per-point tables.
pub const POINT_HEADER: [&str; 8] = [
    "Hz",
    "gain dB",
    "phase deg",
    "RMS error",
    "peak V",
    "saturated %",
    "speed demand %",
    "voltage demand %",
];

/// The cells of one axis and controller's points, by frequency (phase unwrapped).
pub fn point_cells(points: &[Point], axis: Axis, controller: &str) -> Vec<Vec<String>> {
    let s = series(points, axis, controller);
    let phases = unwrap_phase_deg(&s.iter().map(|p| p.phase_deg).collect::<Vec<_>>());
    s.iter()
        .zip(phases)
        .map(|(p, phase)| {
            vec![
                format!("{:.3}", p.spec.frequency_hz),
                format!("{:+.2}", p.gain_db()),
                format!("{phase:.1}"),
                format!("{:.4} {}", axis.shown(p.rms_error), axis.unit()),
                format!("{:.2}", p.peak_applied_v),
                format!("{:.1}", 100.0 * p.saturated_share),
                format!("{:.0}", 100.0 * p.speed_demand),
                format!("{:.0}", 100.0 * p.voltage_demand),
            ]
        })
        .collect()
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> BandwidthError + '_ {
    |source| BandwidthError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes the raw points as CSV.
pub fn write_points_csv(path: &Path, points: &[Point]) -> Result<(), BandwidthError> {
    let mut w = csv::Writer::from_path(path)?;
    w.write_record([
        "axis",
        "controller",
        "frequency_hz",
        "amplitude",
        "unit",
        "gain",
        "gain_db",
        "phase_deg",
        "rms_error",
        "rms_error_pct",
        "peak_applied_v",
        "saturated_pct",
        "speed_demand_pct",
        "voltage_demand_pct",
        "settle_periods",
        "measure_periods",
    ])?;
    for p in points {
        let axis = p.spec.axis;
        w.write_record([
            axis.name().to_owned(),
            p.controller.to_owned(),
            p.spec.frequency_hz.to_string(),
            axis.shown(p.spec.amplitude).to_string(),
            axis.unit().to_owned(),
            p.gain.to_string(),
            p.gain_db().to_string(),
            p.phase_deg.to_string(),
            axis.shown(p.rms_error).to_string(),
            (100.0 * p.rms_error_share()).to_string(),
            p.peak_applied_v.to_string(),
            (100.0 * p.saturated_share).to_string(),
            (100.0 * p.speed_demand).to_string(),
            (100.0 * p.voltage_demand).to_string(),
            p.spec.settle_periods.to_string(),
            p.spec.measure_periods.to_string(),
        ])?;
    }
    w.flush().map_err(io_err(path))
}

/// The gain and phase charts of `axis`, one line per controller.
pub fn bode_charts(points: &[Point], axis: Axis, controllers: &[TrackingController]) -> [Chart; 2] {
    let mut gain = Vec::new();
    let mut phase = Vec::new();
    for c in controllers {
        let s = series(points, axis, c.name);
        gain.push(Series {
            name: c.name.to_owned(),
            points: s
                .iter()
                .map(|p| (p.spec.frequency_hz, p.gain_db()))
                .collect(),
            dashed: false,
        });
        let unwrapped = unwrap_phase_deg(&s.iter().map(|p| p.phase_deg).collect::<Vec<_>>());
        phase.push(Series {
            name: c.name.to_owned(),
            points: s
                .iter()
                .map(|p| p.spec.frequency_hz)
                .zip(unwrapped)
                .collect(),
            dashed: false,
        });
    }
    let span: Vec<f64> = points
        .iter()
        .filter(|p| p.spec.axis == axis)
        .map(|p| p.spec.frequency_hz)
        .collect();
    let (lo, hi) = span
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &f| {
            (a.min(f), b.max(f))
        });
    let amplitude = points
        .iter()
        .find(|p| p.spec.axis == axis)
        .map_or(0.0, |p| axis.shown(p.spec.amplitude));
    gain.push(Series {
        name: "-3 dB".to_owned(),
        points: vec![(lo, -3.01), (hi, -3.01)],
        dashed: true,
    });
    let what = format!("{axis} sine of {amplitude} {} about home", axis.unit());
    [
        Chart {
            title: format!("Gain, {what}"),
            x_label: "frequency (Hz, log)".to_owned(),
            y_label: "measured / commanded amplitude (dB)".to_owned(),
            series: gain,
        },
        Chart {
            title: format!("Phase, {what}"),
            x_label: "frequency (Hz, log)".to_owned(),
            y_label: "measured - commanded phase (deg)".to_owned(),
            series: phase,
        },
    ]
}

/// The sweep's explanation, for the page and the console.
pub(super) fn intro(
    setup: &Setup,
    args: &BandwidthArgs,
    sweep: &Sweep,
    jobs: usize,
) -> Vec<String> {
    let full = setup.full_voltage_limits();
    vec![
        format!(
            "Frequency response of the emulated platform per pose axis and controller, in deterministic virtual time: every point is one run of the platform-ctl runner over the driver's client on plant-emulator's in-memory bus, following a sine of one pose axis about the home pose ({} mm for x, y, z; {} deg for roll, pitch, yaw), faded in over its first period, planned as platform-ctl run --trajectory plans a file (followed as given: config = [control]'s gains with the model's feed-forward, designed = the designed gains with the model's feed-forward; no planned move).",
            args.amplitude, args.amplitude_deg
        ),
        format!(
            "Each run settles for at least {SETTLE_MIN_S} s (whole periods) and fits at least {MEASURE_MIN_S} s ({MEASURE_MIN_PERIODS} periods or more): sin, cos and an offset at the known frequency fitted by least squares to the commanded axis and to the axis of the pose estimated by forward kinematics each cycle; gain = measured / commanded amplitude, phase = measured - commanded. The -3 dB bandwidth is the first frequency where the gain falls below 1/sqrt(2), interpolated in dB against log frequency. The RMS error at {ERROR_HZ} Hz is commanded minus measured over the fit window."
        ),
        format!(
            "Large-signal limits: a leg does about {:.1} mm/s at full supply voltage and accelerates at about {:.0} mm/s^2 from rest (eqs. 9, 14, 16). 'speed demand' is the commanded sine's peak leg speed (leg-length Jacobian at home times amplitude times 2 pi f) over that speed; 'voltage demand' is the effective voltage that drives the largest leg's sine open loop (its amplitude over |eq. 16| at the frequency) over the full effective voltage ({:.2} V); 'saturated' is the share of the fit window's cycles with some leg at full supply voltage. Points where either is high measure the voltage limit, not the small-signal response.",
            full.max_speed, full.max_acceleration, full_effective_v(&setup.config.actuator)
        ),
        format!(
            "{} runs, {:.0} s of virtual time, took {:.1} s of wall time on {jobs} threads.",
            sweep.points.len(),
            sweep.virtual_s,
            sweep.wall_s
        ),
    ]
}

/// What the report folder shows of a finished sweep.
pub(super) struct Written<'a> {
    /// The sweep.
    pub sweep: &'a Sweep,
    /// Its controllers, in table order.
    pub controllers: &'a [TrackingController],
    /// Its axes, in table order.
    pub axes: &'a [Axis],
    /// The page's paragraphs.
    pub intro: &'a [String],
    /// The page's tables, the summary first.
    pub tables: &'a [HtmlTable],
    /// The summary table as printed.
    pub summary: &'a str,
}

/// Writes the points CSV, the summary, the Bode plots and `index.html` into `dir`.
pub(super) fn write_report(dir: &Path, report: &Written<'_>) -> Result<(), BandwidthError> {
    let Written {
        sweep,
        controllers,
        axes,
        intro,
        tables,
        summary,
    } = *report;
    let plots = dir.join(crate::report::PLOTS_DIR);
    std::fs::create_dir_all(&plots).map_err(io_err(&plots))?;
    write_points_csv(&dir.join(POINTS_CSV), &sweep.points)?;
    let summary_path = dir.join(SUMMARY_TXT);
    std::fs::write(&summary_path, summary).map_err(io_err(&summary_path))?;
    let mut figures = Vec::new();
    for &axis in axes {
        for (chart, kind) in bode_charts(&sweep.points, axis, controllers)
            .iter()
            .zip(["gain", "phase"])
        {
            let stem = format!("bode-{axis}-{kind}");
            figures.push(plot_figure(chart, &plots, &stem, XScale::Log)?.0);
        }
    }
    let page = html::render_tables(
        "Platform bandwidth (virtual time)",
        intro,
        tables,
        &[POINTS_CSV.to_owned(), SUMMARY_TXT.to_owned()],
        &figures,
    );
    let index = dir.join(crate::report::INDEX_HTML);
    std::fs::write(&index, page).map_err(io_err(&index))
}
