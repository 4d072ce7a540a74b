//! `bench bandwidth`: the platform's frequency response per pose axis and controller, in
//! virtual time.
//!
//! Each point is one run of the real stack (the platform-ctl runner over the driver's client
//! on plant-emulator's in-memory bus, [`virtual_run`]) following a [`Sine`] of one pose
//! axis about the home pose, planned as `platform-ctl run --trajectory` plans a file
//! ([`Setup::plan_trajectory`]) for each of [`Setup::tracking_controllers`]. After the
//! settling periods, a sine, a cosine and an offset at the known frequency are fitted by least
//! squares to the commanded axis and to the axis of the pose estimated by forward kinematics
//! every cycle; their ratio is the gain and phase of the point.

mod report;
mod response;

use std::fmt;
use std::path::PathBuf;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use platform_ctl::control::designed::full_effective_v;
use platform_ctl::{Pose, Sine, LEGS};
use thiserror::Error;

use crate::record::DEFAULT_CONFIG;
use crate::report::html::HtmlTable;
use crate::report::plots::PlotError;
use crate::report::text::right_aligned;
use crate::study::{default_threads, run_jobs, virtual_run, StudyError};
use sim_rig::{LinkOptions, ScenarioError, Setup, TrackingController};

pub use report::{
    bode_charts, point_cells, summarise, summary_cells, write_points_csv, AxisSummary,
    POINT_HEADER, SUMMARY_HEADER,
};
pub use response::{
    bandwidth, fit_sine, stroke_gain, sweep_frequencies, unwrap_phase_deg, Bandwidth, SineFit,
};

/// Lowest frequency of the default sweep, Hz.
pub const MIN_HZ: f64 = 0.1;
/// Highest frequency of the default sweep, Hz.
pub const MAX_HZ: f64 = 10.0;
/// Log-spaced frequencies of the default sweep (1 Hz is added for the tracking error).
pub const DEFAULT_POINTS: usize = 20;
/// Frequency at which the tracking error is reported, Hz.
pub const ERROR_HZ: f64 = 1.0;
/// Default amplitude of x, y and z, mm: small signal. On the shipped config a 10 Hz sine of z
/// this size asks open loop for 92 % of the full effective voltage (eq. 16), and no leg
/// saturates in closed loop anywhere in the sweep; 1 mm saturates the legs from about 4.6 Hz.
/// It is still 250 encoder counts of leg travel.
pub const DEFAULT_AMPLITUDE_MM: f64 = 0.2;
/// Default amplitude of roll, pitch and yaw, degrees: on the shipped geometry roll and pitch
/// of this size move the busiest leg about as far as [`DEFAULT_AMPLITUDE_MM`] of z does.
pub const DEFAULT_AMPLITUDE_DEG: f64 = 0.08;
/// Shortest settling time before the fit window, s (whole periods, at least one): the slowest
/// closed-loop pole (the designed controller's 1 rad/s) has decayed to about 2 % by then.
pub const SETTLE_MIN_S: f64 = 4.0;
/// Shortest fit window, s (whole periods, at least [`MEASURE_MIN_PERIODS`]).
pub const MEASURE_MIN_S: f64 = 2.0;
/// Fewest periods in the fit window.
pub const MEASURE_MIN_PERIODS: u32 = 2;
/// Gain at the −3 dB bandwidth, 1/√2.
pub const HALF_POWER_GAIN: f64 = std::f64::consts::FRAC_1_SQRT_2;
/// Share of the supply at which an applied voltage counts as saturated.
const SATURATED_SHARE: f64 = 0.999;
/// Share of the fit window's cycles that must carry a pose estimate.
const MIN_POSE_SHARE: f64 = 0.9;

/// Default report folder.
pub const DEFAULT_OUT: &str = "report/bandwidth";
/// The raw points.
pub const POINTS_CSV: &str = "bandwidth.csv";
/// The summary table, as printed.
pub const SUMMARY_TXT: &str = "summary.txt";

/// A pose axis the sweep excites.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, clap::ValueEnum)]
pub enum Axis {
    /// Surge, mm.
    X,
    /// Sway, mm.
    Y,
    /// Heave, mm.
    Z,
    /// Roll, degrees.
    Roll,
    /// Pitch, degrees.
    Pitch,
    /// Yaw, degrees.
    Yaw,
}

impl Axis {
    /// All six, in [`Pose::to_array`] order.
    pub const ALL: [Axis; 6] = [
        Axis::X,
        Axis::Y,
        Axis::Z,
        Axis::Roll,
        Axis::Pitch,
        Axis::Yaw,
    ];

    /// Index in [`Pose::to_array`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Name in tables and file names.
    pub fn name(self) -> &'static str {
        ["x", "y", "z", "roll", "pitch", "yaw"][self.index()]
    }

    /// Whether the axis is an angle (shown in degrees, rad inside).
    pub fn is_angle(self) -> bool {
        self.index() >= 3
    }

    /// Unit shown, mm or deg.
    pub fn unit(self) -> &'static str {
        if self.is_angle() {
            "deg"
        } else {
            "mm"
        }
    }

    /// `value` (mm or rad) in the unit shown.
    pub fn shown(self, value: f64) -> f64 {
        if self.is_angle() {
            value.to_degrees()
        } else {
            value
        }
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Arguments of `bench bandwidth`.
#[derive(Debug, Clone, clap::Args)]
pub struct BandwidthArgs {
    /// Platform config (TOML).
    #[arg(long, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// Report folder to write.
    #[arg(long, default_value = DEFAULT_OUT)]
    pub out: PathBuf,
    /// Log-spaced frequencies from --min-hz to --max-hz (1 Hz is always added).
    #[arg(long, default_value_t = DEFAULT_POINTS)]
    pub points: usize,
    /// Lowest frequency, Hz.
    #[arg(long, default_value_t = MIN_HZ)]
    pub min_hz: f64,
    /// Highest frequency, Hz.
    #[arg(long, default_value_t = MAX_HZ)]
    pub max_hz: f64,
    /// Pose axes to sweep.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = Axis::ALL)]
    pub axes: Vec<Axis>,
    /// Sine amplitude of x, y and z, mm.
    #[arg(long, default_value_t = DEFAULT_AMPLITUDE_MM)]
    pub amplitude: f64,
    /// Sine amplitude of roll, pitch and yaw, degrees.
    #[arg(long, default_value_t = DEFAULT_AMPLITUDE_DEG)]
    pub amplitude_deg: f64,
    /// Runs at once (default: every core).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// Why a sweep could not be run or written.
#[derive(Debug, Error)]
pub enum BandwidthError {
    /// The sweep's settings are unusable.
    #[error("bandwidth: {0}")]
    Invalid(String),
    /// A run could not be planned or run.
    #[error("{axis} at {frequency_hz:.3} Hz, {controller}: {source}")]
    Run {
        /// Axis swept.
        axis: Axis,
        /// Controller.
        controller: &'static str,
        /// Frequency, Hz.
        frequency_hz: f64,
        /// What failed.
        source: Box<ScenarioError>,
    },
    /// A run stopped before its end.
    #[error("{axis} at {frequency_hz:.3} Hz, {controller}: the run stopped: {reason}")]
    Stopped {
        /// Axis swept.
        axis: Axis,
        /// Controller.
        controller: &'static str,
        /// Frequency, Hz.
        frequency_hz: f64,
        /// The safety rule that stopped it.
        reason: String,
    },
    /// Too few cycles of the fit window had a pose estimate.
    #[error(
        "{axis} at {frequency_hz:.3} Hz, {controller}: {got} of {want} cycles have a pose estimate"
    )]
    NoPose {
        /// Axis swept.
        axis: Axis,
        /// Controller.
        controller: &'static str,
        /// Frequency, Hz.
        frequency_hz: f64,
        /// Cycles with one.
        got: usize,
        /// Cycles in the window.
        want: usize,
    },
    /// The config could not be read.
    #[error(transparent)]
    Setup(#[from] ScenarioError),
    /// A report file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// File or folder.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The points CSV failed.
    #[error("points CSV: {0}")]
    Csv(#[from] csv::Error),
    /// A plot failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The progress bar's template was refused.
    #[error("progress bar: {0}")]
    Progress(#[from] indicatif::style::TemplateError),
}

/// One point of a sweep: an axis, its amplitude, a frequency, how long to settle and fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointSpec {
    /// Axis excited.
    pub axis: Axis,
    /// Amplitude, mm or rad.
    pub amplitude: f64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Periods before the fit window (the amplitude fades in over the first).
    pub settle_periods: u32,
    /// Periods in the fit window.
    pub measure_periods: u32,
}

impl PointSpec {
    /// The point at `frequency_hz` with [`SETTLE_MIN_S`] and [`MEASURE_MIN_S`] in whole periods.
    pub fn new(axis: Axis, amplitude: f64, frequency_hz: f64) -> Self {
        let periods = |s: f64, min: u32| ((s * frequency_hz).ceil() as u32).max(min);
        Self {
            axis,
            amplitude,
            frequency_hz,
            settle_periods: periods(SETTLE_MIN_S, 1),
            measure_periods: periods(MEASURE_MIN_S, MEASURE_MIN_PERIODS),
        }
    }

    /// Start of the fit window, s.
    pub fn window_start_s(&self) -> f64 {
        f64::from(self.settle_periods) / self.frequency_hz
    }

    /// Length of the run, s: the settling and fit periods.
    pub fn run_s(&self) -> f64 {
        f64::from(self.settle_periods + self.measure_periods) / self.frequency_hz
    }

    /// The sine about `home`, faded in over its first period.
    pub fn trajectory(&self, home: Pose) -> Result<Sine, platform_ctl::motion::TrajectoryError> {
        Sine::new(
            home,
            self.axis.index(),
            self.amplitude,
            self.frequency_hz,
            self.settle_periods + self.measure_periods,
            1.0 / self.frequency_hz,
        )
    }
}

/// The measured response at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// What was run.
    pub spec: PointSpec,
    /// Controller name.
    pub controller: &'static str,
    /// Measured amplitude over commanded amplitude.
    pub gain: f64,
    /// Measured phase less commanded phase, degrees, in (−180°, 180°].
    pub phase_deg: f64,
    /// RMS of commanded less measured axis over the fit window, mm or rad.
    pub rms_error: f64,
    /// Largest |applied voltage| of any leg in the fit window, V.
    pub peak_applied_v: f64,
    /// Share of the fit window's cycles with some leg at full supply voltage.
    pub saturated_share: f64,
    /// Peak leg speed the commanded sine asks for, over the full-voltage speed.
    pub speed_demand: f64,
    /// Effective voltage the commanded sine asks for open loop (eq. 16 at its frequency),
    /// over the full effective voltage.
    pub voltage_demand: f64,
}

impl Point {
    /// Gain in dB.
    pub fn gain_db(&self) -> f64 {
        20.0 * self.gain.log10()
    }

    /// The RMS error as a share of the amplitude.
    pub fn rms_error_share(&self) -> f64 {
        self.rms_error / self.spec.amplitude
    }
}

/// Runs one point with `controller` on `setup` and fits its response.
pub fn measure_point(
    setup: &Setup,
    controller: TrackingController,
    spec: PointSpec,
) -> Result<Point, BandwidthError> {
    let (axis, frequency_hz, name) = (spec.axis, spec.frequency_hz, controller.name);
    let run_err = |e: ScenarioError| BandwidthError::Run {
        axis,
        controller: name,
        frequency_hz,
        source: Box::new(e),
    };
    let geometry = setup
        .config
        .geometry()
        .map_err(|e| run_err(ScenarioError::Config(e)))?;
    let home = geometry.home_pose();
    let sine = spec
        .trajectory(home)
        .map_err(|e| run_err(ScenarioError::Trajectory(e)))?;
    let (trajectory, options) = setup
        .plan_trajectory(Box::new(sine), controller.choice, spec.run_s())
        .map_err(run_err)?;
    let run = virtual_run(
        setup,
        trajectory.as_ref(),
        &options,
        &LinkOptions::default(),
    )
    .map_err(run_err)?;
    if let platform_ctl::Outcome::Stopped(reason) = &run.report.end.outcome {
        return Err(BandwidthError::Stopped {
            axis,
            controller: name,
            frequency_hz,
            reason: reason.to_string(),
        });
    }

    let i = axis.index();
    let centre = home.to_array()[i];
    let start = spec.window_start_s();
    let window: Vec<_> = run.rows.iter().filter(|r| r.time_s >= start).collect();
    let mut commanded = Vec::with_capacity(window.len());
    let mut measured = Vec::with_capacity(window.len());
    let mut squared_error = 0.0;
    for row in &window {
        if let Some(pose) = row.pose {
            let c = trajectory.pose_at(row.time_s).to_array()[i] - centre;
            let m = pose.to_array()[i] - centre;
            commanded.push((row.time_s, c));
            measured.push((row.time_s, m));
            squared_error += (c - m) * (c - m);
        }
    }
    let no_pose = || BandwidthError::NoPose {
        axis,
        controller: name,
        frequency_hz,
        got: measured.len(),
        want: window.len(),
    };
    if window.is_empty() || (measured.len() as f64) < MIN_POSE_SHARE * window.len() as f64 {
        return Err(no_pose());
    }
    let (c, m) = fit_sine(&commanded, frequency_hz)
        .zip(fit_sine(&measured, frequency_hz))
        .ok_or_else(no_pose)?;
    let phase_deg = unwrap_phase_deg(&[(m.phase() - c.phase()).to_degrees()])[0];

    let supply = setup.config.actuator.supply_v;
    let mut peak_applied_v = 0.0_f64;
    let mut saturated = 0;
    for row in &window {
        let peak = row.applied_v.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        peak_applied_v = peak_applied_v.max(peak);
        if peak >= SATURATED_SHARE * supply {
            saturated += 1;
        }
    }
    // The legs' speeds for a unit pose velocity on the axis: column i of the leg-length
    // Jacobian at home (the IK of eqs. 1-7 differentiated).
    let jacobian = geometry.leg_length_jacobian(&home);
    let leg_rate = (0..LEGS).fold(0.0_f64, |a, leg| a.max(jacobian[(leg, i)].abs()));
    let leg_amplitude = leg_rate * spec.amplitude;
    let omega = std::f64::consts::TAU * frequency_hz;
    let voltage = leg_amplitude / stroke_gain(&setup.model(), omega);
    Ok(Point {
        spec,
        controller: name,
        gain: m.amplitude() / c.amplitude(),
        phase_deg,
        rms_error: (squared_error / measured.len() as f64).sqrt(),
        peak_applied_v,
        saturated_share: saturated as f64 / window.len() as f64,
        speed_demand: leg_amplitude * omega / setup.full_voltage_limits().max_speed,
        voltage_demand: voltage / full_effective_v(&setup.config.actuator),
    })
}

/// Runs every (controller, point) pair on `jobs` threads; results in the order given.
pub fn measure_all(
    setup: &Setup,
    work: &[(TrackingController, PointSpec)],
    jobs: usize,
    on_done: &(dyn Fn() + Sync),
) -> Result<Vec<Point>, BandwidthError> {
    run_jobs(
        work,
        jobs,
        |&(controller, spec)| measure_point(setup, controller, spec),
        on_done,
    )
    .map_err(|e| match e {
        StudyError::Job(e) => e,
        StudyError::Panicked => BandwidthError::Invalid("a run panicked".to_owned()),
        StudyError::Pool(e) => BandwidthError::Invalid(e.to_string()),
    })
}

/// The finished sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Every point, by axis, controller and frequency.
    pub points: Vec<Point>,
    /// One summary per axis and controller.
    pub summaries: Vec<AxisSummary>,
    /// Wall time of all runs, s.
    pub wall_s: f64,
    /// Virtual time of all runs, s.
    pub virtual_s: f64,
}

/// Runs `bench bandwidth`: prints the tables and writes the report folder.
pub fn run_bandwidth(args: &BandwidthArgs) -> Result<Sweep, BandwidthError> {
    let valid = args.min_hz.is_finite()
        && args.min_hz > 0.0
        && args.max_hz.is_finite()
        && args.max_hz >= args.min_hz;
    if !valid || args.points == 0 || args.axes.is_empty() {
        return Err(BandwidthError::Invalid(format!(
            "need 0 < --min-hz <= --max-hz, --points >= 1 and one axis (got {} Hz, {} Hz, {} points, {} axes)",
            args.min_hz,
            args.max_hz,
            args.points,
            args.axes.len()
        )));
    }
    for (name, a) in [
        ("--amplitude", args.amplitude),
        ("--amplitude-deg", args.amplitude_deg),
    ] {
        if !(a.is_finite() && a > 0.0) {
            return Err(BandwidthError::Invalid(format!("{name} {a} must be > 0")));
        }
    }
    let setup = Setup::load(&args.config)?;
    let controllers = setup.tracking_controllers();
    let frequencies = sweep_frequencies(args.min_hz, args.max_hz, args.points);
    let mut axes = args.axes.clone();
    axes.sort();
    axes.dedup();
    let mut work = Vec::new();
    for &axis in &axes {
        let amplitude = if axis.is_angle() {
            args.amplitude_deg.to_radians()
        } else {
            args.amplitude
        };
        for &c in &controllers {
            for &f in &frequencies {
                work.push((c, PointSpec::new(axis, amplitude, f)));
            }
        }
    }
    let jobs = args.jobs.unwrap_or_else(default_threads);
    let bar = ProgressBar::new(work.len() as u64);
    bar.set_style(ProgressStyle::with_template(
        "{bar:30} {pos}/{len} runs {elapsed}",
    )?);
    let started = Instant::now();
    let points = measure_all(&setup, &work, jobs, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    let virtual_s = points.iter().map(|p| p.spec.run_s()).sum();
    let summaries: Vec<AxisSummary> = axes
        .iter()
        .flat_map(|&axis| controllers.iter().map(move |c| (axis, c.name)))
        .map(|(axis, name)| summarise(&points, axis, name))
        .collect();
    let sweep = Sweep {
        points,
        summaries,
        wall_s,
        virtual_s,
    };

    let mut tables = Vec::new();
    for &axis in &axes {
        for c in &controllers {
            let caption = format!(
                "{axis}, {}: {} {} sine",
                c.name,
                axis.shown(
                    sweep
                        .points
                        .iter()
                        .find(|p| p.spec.axis == axis)
                        .map_or(0.0, |p| p.spec.amplitude)
                ),
                axis.unit()
            );
            let rows = point_cells(&sweep.points, axis, c.name);
            println!("{caption}\n{}", right_aligned(&POINT_HEADER, &rows));
            tables.push(HtmlTable {
                caption,
                header: POINT_HEADER.iter().map(|h| (*h).to_owned()).collect(),
                rows,
            });
        }
    }
    let summary_rows = summary_cells(&sweep.summaries);
    let summary = right_aligned(&SUMMARY_HEADER, &summary_rows);
    println!("{summary}");
    let intro = report::intro(&setup, args, &sweep, jobs);
    println!("{}", intro[intro.len() - 1]);
    tables.insert(
        0,
        HtmlTable {
            caption: "Bandwidth per axis and controller".to_owned(),
            header: SUMMARY_HEADER.iter().map(|h| (*h).to_owned()).collect(),
            rows: summary_rows,
        },
    );
    report::write_report(
        &args.out,
        &report::Written {
            sweep: &sweep,
            controllers: &controllers,
            axes: &axes,
            intro: &intro,
            tables: &tables,
            summary: &summary,
        },
    )?;
    println!(
        "report: {}",
        args.out.join(crate::report::INDEX_HTML).display()
    );
    Ok(sweep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::shipped_setup;

    #[test]
    fn a_slow_sine_on_the_shipped_config_passes_and_a_fast_one_is_attenuated() {
        let setup = shipped_setup();
        let controllers = setup.tracking_controllers();
        assert!(controllers.len() >= 2);
        for c in controllers {
            let slow = PointSpec {
                axis: Axis::Z,
                amplitude: DEFAULT_AMPLITUDE_MM,
                frequency_hz: 0.2,
                settle_periods: 1,
                measure_periods: 1,
            };
            let p = measure_point(&setup, c, slow).expect("slow run");
            assert!((p.gain - 1.0).abs() < 0.03, "{}: gain {}", c.name, p.gain);
            assert!(p.phase_deg.abs() < 5.0, "{}: phase {}", c.name, p.phase_deg);
            let fast = PointSpec {
                frequency_hz: 10.0,
                settle_periods: 10,
                measure_periods: 5,
                ..slow
            };
            let p = measure_point(&setup, c, fast).expect("fast run");
            assert!(p.gain < HALF_POWER_GAIN, "{}: gain {}", c.name, p.gain);
            assert!(
                p.phase_deg.abs() > 20.0,
                "{}: phase {}",
                c.name,
                p.phase_deg
            );
        }
    }
}
