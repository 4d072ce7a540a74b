//! `bench bandwidth`: the platform's frequency response per pose axis and controller, in
//! virtual time.
//!
//! Each point is one run of the real stack (the platform-ctl runner over the driver's client
//! on plant-emulator's in-memory bus, [`Rig::run`]) following a [`Sine`] of one pose
//! axis about the home pose, planned as `platform-ctl run --trajectory` plans a file
//! ([`Setup::plan_trajectory`]) for each of [`Setup::tracking_controllers`]. After the
//! settling periods, a sine, a cosine and an offset at the known frequency are fitted by least
//! squares to the commanded axis and to the axis of the pose estimated by forward kinematics
//! every cycle; their ratio is the gain and phase of the point.

use std::fmt::{self, Write as _};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::{Matrix3, Vector3};
use platform_ctl::control::designed::full_effective_v;
use platform_ctl::{Pose, Sine, LEGS};
use platform_model::ActuatorModel;
use thiserror::Error;

use crate::record::DEFAULT_CONFIG;
use crate::report::html::{self, Figure, HtmlTable};
use crate::report::plots::{render_log_x, Chart, PlotError, Series};
use sim_rig::{Rig, ScenarioError, Setup, TrackingController};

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

/// A sinusoid fitted at a known frequency: y ≈ s·sin(ωt) + c·cos(ωt) + offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SineFit {
    /// Coefficient of sin(ωt).
    pub sin: f64,
    /// Coefficient of cos(ωt).
    pub cos: f64,
    /// Constant term.
    pub offset: f64,
}

impl SineFit {
    /// Amplitude √(s² + c²).
    pub fn amplitude(&self) -> f64 {
        self.sin.hypot(self.cos)
    }

    /// Phase φ of A·sin(ωt + φ), rad.
    pub fn phase(&self) -> f64 {
        self.cos.atan2(self.sin)
    }
}

/// Least-squares fit of sin, cos and offset at `frequency_hz` to `(t, y)` samples; `None`
/// when the samples do not determine them (fewer than three, or all at one phase).
pub fn fit_sine(samples: &[(f64, f64)], frequency_hz: f64) -> Option<SineFit> {
    let omega = std::f64::consts::TAU * frequency_hz;
    let mut normal = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    for &(t, y) in samples {
        let basis = Vector3::new((omega * t).sin(), (omega * t).cos(), 1.0);
        normal += basis * basis.transpose();
        rhs += basis * y;
    }
    // Rounding leaves a rank-deficient normal matrix invertible: judge by its conditioning.
    let singular = normal.singular_values();
    if singular.min() <= 1e-9 * singular.max() {
        return None;
    }
    let solved = normal.lu().solve(&rhs)?;
    solved.iter().all(|v| v.is_finite()).then(|| SineFit {
        sin: solved[0],
        cos: solved[1],
        offset: solved[2],
    })
}

/// `n` frequencies log-spaced from `min_hz` to `max_hz`, with [`ERROR_HZ`] added when it lies
/// inside and is not one of them.
pub fn sweep_frequencies(min_hz: f64, max_hz: f64, n: usize) -> Vec<f64> {
    let mut f: Vec<f64> = match n {
        0 => Vec::new(),
        1 => vec![min_hz],
        _ => (0..n)
            .map(|k| min_hz * (max_hz / min_hz).powf(k as f64 / (n - 1) as f64))
            .collect(),
    };
    if (min_hz..=max_hz).contains(&ERROR_HZ) && !f.iter().any(|&x| (x - ERROR_HZ).abs() < 1e-9) {
        f.push(ERROR_HZ);
        f.sort_by(f64::total_cmp);
    }
    f
}

/// The −3 dB bandwidth of a sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bandwidth {
    /// The gain is below 1/√2 from the lowest frequency on.
    Below(f64),
    /// The gain first falls below 1/√2 at this frequency, Hz (interpolated).
    At(f64),
    /// The gain never falls below 1/√2 up to this frequency, Hz.
    Above(f64),
}

impl fmt::Display for Bandwidth {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Below(hz) => write!(f, "<{hz:.3} Hz"),
            Self::At(hz) => write!(f, "{hz:.3} Hz"),
            Self::Above(hz) => write!(f, ">{hz} Hz"),
        }
    }
}

/// The first frequency where the gain falls below 1/√2, interpolated linearly in dB against
/// log frequency between the two points around it; `points` are (Hz, gain) by frequency.
pub fn bandwidth(points: &[(f64, f64)]) -> Option<Bandwidth> {
    let db = |g: f64| 20.0 * g.log10();
    let target = db(HALF_POWER_GAIN);
    let &(first_hz, first_gain) = points.first()?;
    if first_gain < HALF_POWER_GAIN {
        return Some(Bandwidth::Below(first_hz));
    }
    for w in points.windows(2) {
        let ((f0, g0), (f1, g1)) = (w[0], w[1]);
        if g1 < HALF_POWER_GAIN {
            let s = (target - db(g0)) / (db(g1) - db(g0));
            let log_f = f0.log10() + s * (f1.log10() - f0.log10());
            return Some(Bandwidth::At(10f64.powf(log_f)));
        }
    }
    points.last().map(|&(hz, _)| Bandwidth::Above(hz))
}

/// Phases unwrapped along a sweep (degrees): each within 180° of the one before, the first
/// in (−180°, 180°].
pub fn unwrap_phase_deg(phases: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(phases.len());
    for &p in phases {
        let reference = out.last().copied().unwrap_or(0.0);
        out.push(p - 360.0 * ((p - reference) / 360.0).round());
    }
    out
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
    let run = Rig::new(setup)
        .run(trajectory.as_ref(), &options)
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

/// |Y_C(jω)/U_E(jω)| of eq. 16, mm per V: the stroke amplitude a sine of effective voltage
/// drives at `omega` rad/s.
pub fn stroke_gain(model: &ActuatorModel, omega: f64) -> f64 {
    let tf = model.stroke_transfer_function();
    let [n0, n1, n2] = tf.numerator;
    let [d0, d1, d2, d3] = tf.denominator;
    let w2 = omega * omega;
    let num = (n2 - n0 * w2).hypot(n1 * omega);
    let den = (d0 * w2 * w2 - d2 * w2).hypot(d3 * omega - d1 * w2 * omega);
    num / den
}

/// Runs every (controller, point) pair on `jobs` threads; results in the order given.
pub fn measure_all(
    setup: &Setup,
    work: &[(TrackingController, PointSpec)],
    jobs: usize,
    on_done: &(dyn Fn() + Sync),
) -> Result<Vec<Point>, BandwidthError> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Point, BandwidthError>>>> =
        Mutex::new((0..work.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, work.len().max(1)) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(controller, spec)) = work.get(k) else {
                    break;
                };
                let result = measure_point(setup, controller, spec);
                let failed = result.is_err();
                if let Ok(mut slots) = results.lock() {
                    slots[k] = Some(result);
                }
                on_done();
                if failed {
                    // Later runs would be thrown away with the sweep: stop taking them.
                    next.store(work.len(), Ordering::Relaxed);
                }
            });
        }
    });
    let slots = results
        .into_inner()
        .map_err(|_| BandwidthError::Invalid("a run panicked".to_owned()))?;
    let mut points = Vec::with_capacity(slots.len());
    for slot in slots.into_iter().flatten() {
        points.push(slot?);
    }
    if points.len() != work.len() {
        return Err(BandwidthError::Invalid("a run did not finish".to_owned()));
    }
    Ok(points)
}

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

/// A text table: `header` and `rows`, columns padded to their widest cell.
pub fn text_table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut widths: Vec<usize> = header.iter().map(|h| h.len()).collect();
    for row in rows {
        for (w, c) in widths.iter_mut().zip(row) {
            *w = (*w).max(c.chars().count());
        }
    }
    let mut out = String::new();
    let mut line = |cells: &mut dyn Iterator<Item = &str>| {
        let mut l = String::new();
        for (c, w) in cells.zip(&widths) {
            let _ = write!(l, "{c:>w$}  ");
        }
        out.push_str(l.trim_end());
        out.push('\n');
    };
    line(&mut header.iter().copied());
    for row in rows {
        line(&mut row.iter().map(String::as_str));
    }
    out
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

/// The sweep's explanation, for the page and the console.
fn intro(setup: &Setup, args: &BandwidthArgs, sweep: &Sweep, jobs: usize) -> Vec<String> {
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
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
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
            println!("{caption}\n{}", text_table(&POINT_HEADER, &rows));
            tables.push(HtmlTable {
                caption,
                header: POINT_HEADER.iter().map(|h| (*h).to_owned()).collect(),
                rows,
            });
        }
    }
    let summary_rows = summary_cells(&sweep.summaries);
    let summary = text_table(&SUMMARY_HEADER, &summary_rows);
    println!("{summary}");
    let intro = intro(&setup, args, &sweep, jobs);
    println!("{}", intro[intro.len() - 1]);
    tables.insert(
        0,
        HtmlTable {
            caption: "Bandwidth per axis and controller".to_owned(),
            header: SUMMARY_HEADER.iter().map(|h| (*h).to_owned()).collect(),
            rows: summary_rows,
        },
    );
    write_report(
        &args.out,
        &sweep,
        &controllers,
        &axes,
        &intro,
        &tables,
        &summary,
    )?;
    println!(
        "report: {}",
        args.out.join(crate::report::INDEX_HTML).display()
    );
    Ok(sweep)
}

/// Writes the points CSV, the summary, the Bode plots and `index.html` into `dir`.
fn write_report(
    dir: &Path,
    sweep: &Sweep,
    controllers: &[TrackingController],
    axes: &[Axis],
    intro: &[String],
    tables: &[HtmlTable],
    summary: &str,
) -> Result<(), BandwidthError> {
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
            render_log_x(chart, &plots.join(&stem))?;
            figures.push(Figure {
                caption: chart.title.clone(),
                png: format!("{}/{stem}.png", crate::report::PLOTS_DIR),
                svg: format!("{}/{stem}.svg", crate::report::PLOTS_DIR),
            });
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

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

    #[test]
    fn the_fit_recovers_a_known_sinusoid_with_offset_from_uneven_samples() {
        let (f, amp, phase, offset) = (1.7, 2.5, -0.9, 0.3);
        let samples: Vec<(f64, f64)> = (0..400)
            .map(|k| {
                // Uneven sample times, as a loop with jitter would give.
                let t = 0.37 + k as f64 * 0.01 + 0.003 * ((k * 7) % 5) as f64;
                let y = amp * (std::f64::consts::TAU * f * t + phase).sin() + offset;
                (t, y)
            })
            .collect();
        let fit = fit_sine(&samples, f).expect("determined");
        assert!((fit.amplitude() - amp).abs() < 1e-9, "{fit:?}");
        assert!((fit.phase() - phase).abs() < 1e-9, "{fit:?}");
        assert!((fit.offset - offset).abs() < 1e-9, "{fit:?}");
        // Too few samples determine nothing.
        assert!(fit_sine(&samples[..2], f).is_none());
    }

    #[test]
    fn the_bandwidth_is_interpolated_in_db_against_log_frequency() {
        // -0 dB at 1 Hz, -6.02 dB at 4 Hz: -3.01 dB lies half-way in log f, at 2 Hz.
        let b = bandwidth(&[(0.5, 1.0), (1.0, 1.0), (4.0, 0.5), (8.0, 0.9)]);
        let Some(Bandwidth::At(hz)) = b else {
            panic!("{b:?}")
        };
        assert!((hz - 2.0).abs() < 1e-3, "{hz}");
        assert_eq!(
            bandwidth(&[(0.1, 1.1), (10.0, 0.8)]),
            Some(Bandwidth::Above(10.0))
        );
        assert_eq!(
            bandwidth(&[(0.1, 0.5), (10.0, 0.1)]),
            Some(Bandwidth::Below(0.1))
        );
        assert_eq!(bandwidth(&[]), None);
        assert_eq!(Bandwidth::Above(10.0).to_string(), ">10 Hz");
    }

    #[test]
    fn the_sweep_is_log_spaced_with_one_hertz_added_and_phases_unwrap() {
        let f = sweep_frequencies(0.1, 10.0, 20);
        assert_eq!(f.len(), 21);
        assert!((f[0] - 0.1).abs() < 1e-12 && (f[20] - 10.0).abs() < 1e-9);
        assert!(f.contains(&ERROR_HZ));
        assert!(f.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(sweep_frequencies(0.1, 10.0, 3), vec![0.1, 1.0, 10.0]);
        let u = unwrap_phase_deg(&[-10.0, -170.0, 170.0, 100.0]);
        assert_eq!(u, vec![-10.0, -170.0, -190.0, -260.0]);
    }

    #[test]
    fn a_slow_sine_on_the_shipped_config_passes_and_a_fast_one_is_attenuated() {
        let setup = Setup::load(Path::new(SHIPPED)).expect("shipped config");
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
