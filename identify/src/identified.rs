//! What an identification takes (options) and gives (the model, its dead zone, its fit).

use std::fmt;

use platform_model::{ActuatorModel, DeadZone};

use super::dataset::{Calibration, StepRecord, Trace};
use super::error::IdentifyError;
use super::model::FitError;

/// Settings shared by both identification methods.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifyOptions {
    /// Counts to stroke (eq. 8).
    pub calibration: Calibration,
    /// Time after the step from which the response counts as steady, s: the oscillation and
    /// the mean speed are taken after it, eq. 12's points before it.
    pub settle_s: f64,
    /// Half-span of the central difference that turns stroke into speed, s: with h the nearest
    /// whole number of sample intervals (at least 1), speed_i = (y_{i+h} − y_{i−h}) /
    /// (t_{i+h} − t_{i−h}). It averages the quantisation noise over 2h samples; its low-pass
    /// effect is reproduced exactly in every model comparison.
    pub speed_half_span_s: f64,
    /// A step whose mean steady speed is below this is taken as stalled in the dead zone, mm/s.
    pub stall_speed_mm_s: f64,
    /// Known dead-zone edges: when set they are used as given instead of being fitted.
    pub dead_zone: Option<DeadZone>,
    /// How long before its request the controller counts pulses for one speed reading, s;
    /// 0 for a reading of the speed at the request (the emulator's). See
    /// [`BOARD_SPEED_WINDOW_S`](super::BOARD_SPEED_WINDOW_S).
    pub speed_window_s: f64,
    /// Usable stroke of the leg the records come from, mm: a record whose counts span more
    /// than it is refused ([`StepRecord::check_physical`]).
    pub stroke_mm: f64,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions {
            calibration: Calibration::EQ8,
            settle_s: 1.0,
            speed_half_span_s: 0.005,
            stall_speed_mm_s: 0.5,
            dead_zone: None,
            speed_window_s: 0.0,
            stroke_mm: platform_model::Config::shipped().actuator.stroke_mm,
        }
    }
}

/// Which method produced a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The seed paper's step-response characteristics (eqs. 8, 10-14).
    Paper,
    /// Levenberg-Marquardt prediction-error fit of the stroke of all records.
    LeastSquares,
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Method::Paper => f.write_str("paper (eqs. 8, 10-14)"),
            Method::LeastSquares => f.write_str("least squares (prediction error)"),
        }
    }
}

/// One record as the paper method saw it.
#[derive(Debug, Clone, PartialEq)]
pub struct StepSummary {
    /// Record name.
    pub record: String,
    /// Step voltage u_D, V.
    pub voltage_v: f64,
    /// Mean steady speed y_M, mm/s.
    pub mean_speed_mm_s: f64,
    /// Amplitude A_0 of the steady speed oscillation, mm/s (0 for a stalled step).
    pub amplitude_mm_s: f64,
    /// Amplitude of the oscillation left ringing from before the step, read at rest, mm/s
    /// (0 when the record has no speed readings over a long enough rest).
    pub ringing_mm_s: f64,
    /// Whether the step stalled inside the dead zone.
    pub stalled: bool,
}

/// A 95 % confidence interval, low to high.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub low: f64,
    /// Upper bound.
    pub high: f64,
}

impl fmt::Display for Interval {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{:.6}, {:.6}]", self.low, self.high)
    }
}

/// How well the records determine eq. 9's oscillatory part (ω, k1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Confidence {
    /// 95 % interval of ω, rad/s.
    pub omega: Interval,
    /// 95 % interval of k1, mm/s per V.
    pub k1: Interval,
    /// k1 as estimated, before any decision (mm/s per V).
    pub k1_estimate: f64,
    /// Whether k1's interval lies clear of 0. When it does not, the oscillation is not told
    /// apart from the noise: the model carries k1 = 0 (eq. 9's first-order part alone, which
    /// the design can use) and ω has no effect on it.
    pub k1_identified: bool,
}

/// An identified actuator: eq. 9's parameters, eq. 14's edges and how well they fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Identified {
    /// Method that produced it.
    pub method: Method,
    /// Eq. 9's parameters.
    pub plant: ActuatorModel,
    /// Eq. 14's edges.
    pub dead_zone: DeadZone,
    /// Fit errors over the records it was identified from.
    pub fit: FitError,
    /// Per-record characteristics (the paper method's; the least-squares fit keeps its start's).
    pub steps: Vec<StepSummary>,
    /// How well ω and k1 are determined.
    pub confidence: Confidence,
}

/// Converts and differentiates every record, checking the options first.
pub(crate) fn prepare(
    records: &[StepRecord],
    options: &IdentifyOptions,
) -> Result<Vec<Trace>, IdentifyError> {
    if records.is_empty() {
        return Err(IdentifyError::degenerate("no records given"));
    }
    if !(options.settle_s.is_finite() && options.settle_s > 0.0) {
        return Err(IdentifyError::degenerate(format!(
            "settle time {} s must be positive",
            options.settle_s
        )));
    }
    if !(options.speed_half_span_s.is_finite() && options.speed_half_span_s >= 0.0) {
        return Err(IdentifyError::degenerate(format!(
            "speed half-span {} s must be a non-negative time",
            options.speed_half_span_s
        )));
    }
    if !(options.speed_window_s.is_finite() && options.speed_window_s >= 0.0) {
        return Err(IdentifyError::degenerate(format!(
            "speed window {} s must be a non-negative time",
            options.speed_window_s
        )));
    }
    if !(options.stroke_mm.is_finite() && options.stroke_mm > 0.0) {
        return Err(IdentifyError::degenerate(format!(
            "stroke {} mm must be positive",
            options.stroke_mm
        )));
    }
    if let Some(dz) = options.dead_zone {
        if dz.low_v.is_nan() || dz.high_v.is_nan() || dz.low_v > dz.high_v {
            return Err(IdentifyError::degenerate(format!(
                "dead zone low edge {} V above high edge {} V",
                dz.low_v, dz.high_v
            )));
        }
    }
    records
        .iter()
        .map(|r| {
            r.check_physical(&options.calibration, options.stroke_mm)?;
            Trace::new(
                r,
                &options.calibration,
                options.speed_half_span_s,
                options.speed_window_s,
            )
        })
        .collect()
}
