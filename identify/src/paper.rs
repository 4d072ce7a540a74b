//! The seed paper's identification from step-response characteristics (eqs. 8, 10-14).
//!
//! 1. Stroke from counts (eq. 8); speed from the controller's readings when the record has
//!    them, else by central difference of the stroke.
//! 2. Steady state (τ ≥ settle): mean speed y_M and one sinusoid frequency common to all
//!    records by least squares; ω is that frequency (its interval from the fit's curvature),
//!    A_0 each record's amplitude (with the noise's share of the fitted power removed).
//! 3. Dead zone: on each side, the line y_M = G·(u_D − edge) through that side's steps; its
//!    zero crossing is the edge (eq. 14's constants).
//! 4. u_E from eq. 14; k1 (eq. 10) from each oscillation's part in phase with the step
//!    response (−k1·u_E on cos ωτ, or −k1·u_E·g on cos ω(τ − c) for a step through the board's
//!    duty ramp, see [`EffectiveInput::oscillation`]) less the ringing read at rest before the
//!    step, and
//!    k2/a = y_M/u_E − k1 (eq. 11), both as least-squares ratios over all steps; k1's interval
//!    from their scatter, and k1 = 0 when that interval holds 0.
//! 5. a from eq. 12 at every transient point whose exponential term is well resolved (the
//!    ringing taken out), taking the median over points and steps (robust to the speed
//!    noise); k2 = (k2/a)·a (eq. 13). After a ramped step only points past the ramp count, and
//!    τ is taken from the first-order part's delayed start (τ − d, d from
//!    [`EffectiveInput::first_order_delay`]): there the ramp response is the step response
//!    delayed by d exactly.
//!
//! Eqs. 11 and 12 as printed mix the speed with per-volt gains and drop a sign; we use the
//! forms that follow from eq. 9's step response
//! y(τ) = k1·u_E(1 − cos ωτ) + (k2/a)·u_E(1 − e^{−aτ}), with τ = t_i − t_0:
//! k2/a = y_M/u_E − k1 and a = −ln[(a/k2)(k1 + k2/a − y(t_i)/u_E − k1 cos ωτ)] / τ.

use platform_model::{ActuatorModel, DeadZone};

use super::dataset::{SpeedSample, StepRecord, Trace};
use super::error::{IdentifyError, Side};
use super::identified::{
    prepare, Confidence, Identified, IdentifyOptions, Interval, Method, StepSummary,
};
use super::model::{fit_error, EffectiveInput};
use super::oscillation::{fit_oscillation, least_squares_on_speeds};

/// Fewest speed samples a steady window must hold.
const MIN_STEADY_SAMPLES: usize = 50;

/// Eq. 12 uses points whose remaining exponential e^{−aτ} lies in this range: above it the
/// term is swamped by the filter's start-up, below it by noise.
const EXPONENTIAL_RANGE: (f64, f64) = (0.1, 0.9);

/// Passes that reselect eq. 12's points by time around the previous estimate of a.
const POLE_PASSES: usize = 4;

/// Fewest eq. 12 points the estimate of a must rest on.
const MIN_POLE_POINTS: usize = 10;

/// Two step voltages closer than this count as the same voltage for the dead-zone lines, V.
const DISTINCT_VOLTAGE_V: f64 = 0.01;

/// Identifies eq. 9's model and eq. 14's dead zone with the paper's method and default options.
pub fn identify_paper(records: &[StepRecord]) -> Result<Identified, IdentifyError> {
    identify_paper_with(records, &IdentifyOptions::default())
}

/// Identifies eq. 9's model and eq. 14's dead zone with the paper's method.
pub fn identify_paper_with(
    records: &[StepRecord],
    options: &IdentifyOptions,
) -> Result<Identified, IdentifyError> {
    let traces = prepare(records, options)?;
    let windows = traces
        .iter()
        .map(|tr| steady_window(tr, options.settle_s))
        .collect::<Result<Vec<_>, _>>()?;

    let plain_means: Vec<f64> = windows
        .iter()
        .map(|w| w.iter().map(|s| s.speed).sum::<f64>() / w.len() as f64)
        .collect();
    let moving: Vec<usize> = (0..traces.len())
        .filter(|&i| plain_means[i].abs() >= options.stall_speed_mm_s)
        .collect();
    if moving.is_empty() {
        return Err(IdentifyError::NoMotion {
            records: traces.len(),
            stall_speed_mm_s: options.stall_speed_mm_s,
        });
    }

    // ω and A_0 from the steady oscillation, searched where every window's difference filter
    // passes it with gain ≥ 2/π (ω·span ≤ π) and below its sampling's Nyquist frequency.
    let omega_max = moving
        .iter()
        .map(|&i| passband(windows[i]))
        .fold(f64::INFINITY, f64::min);
    let moving_windows: Vec<&[SpeedSample]> = moving.iter().map(|&i| windows[i]).collect();
    let osc = fit_oscillation(&moving_windows, omega_max)?;
    let omega = osc.omega;

    let mut steps: Vec<StepSummary> = traces
        .iter()
        .zip(&plain_means)
        .map(|(tr, &mean)| StepSummary {
            record: tr.name.clone(),
            voltage_v: tr.u_d,
            mean_speed_mm_s: mean,
            amplitude_mm_s: 0.0,
            ringing_mm_s: 0.0,
            stalled: true,
        })
        .collect();
    for (&i, fit) in moving.iter().zip(&osc.windows) {
        steps[i].mean_speed_mm_s = fit.mean_speed;
        steps[i].amplitude_mm_s = fit.amplitude;
        steps[i].stalled = false;
    }

    let dead_zone = match options.dead_zone {
        Some(dz) => dz,
        None => DeadZone {
            low_v: dead_zone_edge(&steps, Side::Negative)?,
            high_v: dead_zone_edge(&steps, Side::Positive)?,
        },
    };
    if dead_zone.low_v.is_nan() || dead_zone.high_v.is_nan() || dead_zone.low_v >= dead_zone.high_v
    {
        return Err(IdentifyError::degenerate(format!(
            "dead-zone edges cross: low {} V, high {} V",
            dead_zone.low_v, dead_zone.high_v
        )));
    }

    // Eq. 10 as a least-squares ratio over the moving steps, on the part of each oscillation
    // in phase with eq. 9's step response (−k1·u_E on cos ωτ): ringing left from before a
    // step has a phase of its own, and so only scatters this part, which gives k1's interval.
    let mut u_effective = Vec::with_capacity(moving.len());
    let mut inputs = Vec::with_capacity(moving.len());
    for &i in &moving {
        let s = &steps[i];
        let input = EffectiveInput::new(s.voltage_v, traces[i].ramp_v_per_s, &dead_zone);
        inputs.push(input);
        let u_e = input.u_e;
        if u_e == 0.0 || u_e.signum() != s.mean_speed_mm_s.signum() {
            return Err(IdentifyError::BadRecord {
                record: s.record.clone(),
                reason: format!(
                    "moves at {:.3} mm/s but its {} V step has effective voltage {u_e} V with \
                     the dead zone {}..{} V",
                    s.mean_speed_mm_s, s.voltage_v, dead_zone.low_v, dead_zone.high_v
                ),
            });
        }
        u_effective.push(u_e);
    }
    // Ringing left from before each step, read off its rest and carried on through the step
    // (the second-order part is undamped and linear), is taken out of the in-phase part.
    let ringing: Vec<Ringing> = moving
        .iter()
        .map(|&i| Ringing::at_rest(&traces[i], omega))
        .collect();
    for (&i, r) in moving.iter().zip(&ringing) {
        steps[i].ringing_mm_s = r.amplitude();
    }
    // A ramped step's oscillation is −k1·u_E·g·cos ω(τ − c) (g, c from its input's ramp; 1
    // and 0 for an instantaneous step): its part along cos ω(τ − c) over u_E·g is k1.
    let (in_phase, u_oscillating): (Vec<f64>, Vec<f64>) = osc
        .windows
        .iter()
        .zip(&ringing)
        .zip(&inputs)
        .map(|((w, r), input)| {
            let (gain, centre) = input.oscillation(omega);
            let (sin, cos) = (omega * centre).sin_cos();
            (
                -((w.in_phase - r.cos) * cos + (w.quadrature - r.sin) * sin),
                input.u_e * gain,
            )
        })
        .unzip();
    let (k1_estimate, k1_interval) = ratio_with_interval(&in_phase, &u_oscillating);
    let omega_half = T95_LARGE * osc.omega_std;
    let k1_identified = k1_interval.low > 0.0;
    let confidence = Confidence {
        omega: Interval {
            low: omega - omega_half,
            high: omega + omega_half,
        },
        k1: k1_interval,
        k1_estimate,
        k1_identified,
    };
    // Not told apart from the noise: eq. 9's first-order part alone, consistently in eqs. 11
    // and 12 as well.
    let k1 = if k1_identified { k1_estimate } else { 0.0 };
    // Eq. 11 as a least-squares ratio.
    let uu: f64 = u_effective.iter().map(|u| u * u).sum();
    let yu: f64 = moving
        .iter()
        .zip(&u_effective)
        .map(|(&i, u)| steps[i].mean_speed_mm_s * u)
        .sum();
    let k2_over_a = yu / uu - k1; // eq. 11
    if k2_over_a.is_nan() || k2_over_a <= 0.0 {
        return Err(IdentifyError::degenerate(format!(
            "k2/a = {k2_over_a} from eq. 11 is not positive"
        )));
    }

    // Eq. 12's remaining exponential at every transient point, each step with its own eq. 11
    // ratio.
    let mut points = Vec::new();
    let second_order = ActuatorModel {
        a: 1.0,
        omega,
        k1,
        k2: 0.0,
    };
    for (((&i, &u_e), ring), input) in moving.iter().zip(&u_effective).zip(&ringing).zip(&inputs) {
        let k2a_step = steps[i].mean_speed_mm_s / u_e - k1;
        if k2a_step.is_nan() || k2a_step <= 0.0 {
            return Err(IdentifyError::BadRecord {
                record: steps[i].record.clone(),
                reason: format!(
                    "mean speed {:.3} mm/s leaves k2/a = {k2a_step} by eq. 11: the first-order \
                     part would not move",
                    steps[i].mean_speed_mm_s
                ),
            });
        }
        for s in transient_speeds(&traces[i]) {
            // Eq. 12's exponential holds once the effective voltage is settled (from the step
            // on when it steps at once).
            if s.tau_lo <= input.settled_s().max(0.0) || s.tau >= options.settle_s {
                continue;
            }
            // The second-order part's speed per volt through the same difference:
            // k1·(1 − cos ωτ) for a step, its ramp response otherwise.
            let second = s.difference(|t| input.stroke(&second_order, t)) / u_e;
            let speed = s.speed - ring.through(s, omega);
            points.push(TransientPoint {
                tau: s.tau,
                half_span: (s.tau_hi - s.tau_lo) / 2.0,
                remaining: 1.0 - (speed / u_e - second) / k2a_step,
                input: *input,
            });
        }
    }
    let a = pole_from_transient(&points, options.settle_s)?;
    let k2 = k2_over_a * a; // eq. 13

    let plant = ActuatorModel { a, omega, k1, k2 };
    check_plant(&plant)?;
    Ok(Identified {
        method: Method::Paper,
        plant,
        dead_zone,
        fit: fit_error(&traces, &plant, &dead_zone),
        steps,
        confidence,
    })
}

/// Fewest speed readings at rest the ringing is read from.
const MIN_RINGING_SAMPLES: usize = 20;

/// Fewest periods of ω the rest must span for its ringing to be read.
const MIN_RINGING_PERIODS: f64 = 2.0;

/// The oscillation eq. 9's undamped second-order part carries over from before a step:
/// speed c·cos ωτ + s·sin ωτ (τ from the step), the same through the step as before it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Ringing {
    cos: f64,
    sin: f64,
}

impl Ringing {
    /// The ringing in the controller's speed readings before the step, by least squares on a
    /// level, cos ωτ and sin ωτ (each through the readings' window); none when the record has
    /// too few readings at rest or they span under [`MIN_RINGING_PERIODS`].
    fn at_rest(tr: &Trace, omega: f64) -> Self {
        let rest: Vec<&SpeedSample> = tr.rest_speed.iter().filter(|s| s.tau_hi <= 0.0).collect();
        let span = match (rest.first(), rest.last()) {
            (Some(first), Some(last)) => last.tau - first.tau,
            _ => 0.0,
        };
        if rest.len() < MIN_RINGING_SAMPLES
            || span * omega < 2.0 * std::f64::consts::PI * MIN_RINGING_PERIODS
        {
            return Self::default();
        }
        let fit = least_squares_on_speeds(rest, |s| {
            nalgebra::Vector3::new(
                1.0,
                s.difference(|t| (omega * t).sin() / omega),
                s.difference(|t| -(omega * t).cos() / omega),
            )
        });
        match fit {
            Some((theta, _)) => Self {
                cos: theta[1],
                sin: theta[2],
            },
            None => Self::default(),
        }
    }

    /// Amplitude, mm/s.
    fn amplitude(&self) -> f64 {
        self.cos.hypot(self.sin)
    }

    /// The ringing's speed as `sample` sees it (through its difference).
    fn through(&self, sample: &SpeedSample, omega: f64) -> f64 {
        self.cos * sample.difference(|t| (omega * t).sin() / omega)
            + self.sin * sample.difference(|t| -(omega * t).cos() / omega)
    }
}

/// Student's t at 97.5 % for 1 to 10 degrees of freedom (the number of steps less one).
const T95: [f64; 10] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
];

/// The 97.5 % normal quantile, for many degrees of freedom.
const T95_LARGE: f64 = 1.96;

/// Least-squares ratio y ≈ k·u through the origin and its 95 % interval from the scatter.
fn ratio_with_interval(y: &[f64], u: &[f64]) -> (f64, Interval) {
    let uu: f64 = u.iter().map(|u| u * u).sum();
    let k = y.iter().zip(u).map(|(y, u)| y * u).sum::<f64>() / uu;
    let n = y.len();
    let half = if n < 2 {
        f64::INFINITY
    } else {
        let ss: f64 = y.iter().zip(u).map(|(y, u)| (y - k * u).powi(2)).sum();
        let se = (ss / (n - 1) as f64 / uu).sqrt();
        T95.get(n - 2).copied().unwrap_or(T95_LARGE) * se
    };
    (
        k,
        Interval {
            low: k - half,
            high: k + half,
        },
    )
}

/// The speed the transient is read from: the controller's readings when the record has them
/// (their time stamps' jitter costs them little, see the dataset), else the stroke's central
/// difference.
fn transient_speeds(tr: &Trace) -> &[SpeedSample] {
    if tr.measured_speed.is_empty() {
        &tr.speed
    } else {
        &tr.measured_speed
    }
}

/// Highest frequency a window resolves, rad/s: where its difference filter's gain falls to
/// 2/π (ω · span = π) or its mean sampling interval's Nyquist frequency, whichever is lower.
fn passband(window: &[SpeedSample]) -> f64 {
    let n = window.len() as f64;
    let span = window.iter().map(|s| s.tau_hi - s.tau_lo).sum::<f64>() / n;
    let interval = match (window.first(), window.last()) {
        (Some(first), Some(last)) if window.len() > 1 => (last.tau - first.tau) / (n - 1.0),
        _ => f64::INFINITY,
    };
    (std::f64::consts::PI / span).min(std::f64::consts::PI / interval)
}

/// One transient speed sample seen through eq. 12: the share e^{−aτ} of the first-order
/// part's speed still to come, as measured (through the central difference).
struct TransientPoint {
    tau: f64,
    half_span: f64,
    remaining: f64,
    /// The step's effective input: its ramp delays the exponential.
    input: EffectiveInput,
}

impl TransientPoint {
    /// Time since the first-order part's effective start at pole `a`: τ less its input's delay
    /// (τ itself for an instantaneous step).
    fn elapsed(&self, a: f64) -> f64 {
        self.tau - self.input.first_order_delay(a)
    }
}

/// The pole a from eq. 12's points: a = −ln(e^{−aτ})/τ at each point, the median over all.
///
/// A first pass keeps the points whose measured remainder lies well inside (0, 1); selecting
/// on the noisy value itself biases a low, so later passes select by time instead (the points
/// where the previous estimate puts the remainder in that range), keep every point so chosen
/// (a remainder pushed to ≤ 0 by noise counts as an infinite pole, which the median absorbs)
/// and divide out the central difference's gain sinh(a·h)/(a·h) on the exponential.
fn pole_from_transient(points: &[TransientPoint], settle_s: f64) -> Result<f64, IdentifyError> {
    let (low, high) = EXPONENTIAL_RANGE;
    // The first pass takes a ramp's delay at its small-pole limit, the ramp's middle.
    let mut poles: Vec<f64> = points
        .iter()
        .filter(|p| p.remaining > low && p.remaining < high)
        .map(|p| -p.remaining.ln() / p.elapsed(0.0))
        .filter(|a| a.is_finite() && *a > 0.0)
        .collect();
    if poles.len() < MIN_POLE_POINTS {
        return Err(IdentifyError::degenerate(format!(
            "only {} transient points resolve the exponential for eq. 12 (need \
             {MIN_POLE_POINTS}): is the settle time {settle_s} s after the transient?",
            poles.len()
        )));
    }
    let mut a = median(&mut poles);
    for _ in 0..POLE_PASSES {
        let (tau_min, tau_max) = (-high.ln() / a, -low.ln() / a);
        let mut poles: Vec<f64> = points
            .iter()
            .filter(|p| (tau_min..=tau_max).contains(&p.elapsed(a)))
            .map(|p| {
                let x = a * p.half_span;
                let gain = x.sinh() / x;
                let remaining = p.remaining / gain;
                if remaining > 0.0 {
                    -remaining.ln() / p.elapsed(a)
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        if poles.len() < MIN_POLE_POINTS {
            break;
        }
        a = median(&mut poles);
    }
    Ok(a)
}

/// Speed samples wholly after the settle time: the controller's readings when the record has
/// them, else the stroke's central differences.
fn steady_window(tr: &Trace, settle_s: f64) -> Result<&[SpeedSample], IdentifyError> {
    let speeds = transient_speeds(tr);
    let start = speeds.partition_point(|s| s.tau_lo < settle_s);
    let window = &speeds[start..];
    if window.len() < MIN_STEADY_SAMPLES {
        return Err(IdentifyError::BadRecord {
            record: tr.name.clone(),
            reason: format!(
                "{} speed samples after the settle time {settle_s} s, need at least \
                 {MIN_STEADY_SAMPLES}: record longer steps",
                window.len()
            ),
        });
    }
    Ok(window)
}

/// The voltage at which one side's speed-vs-voltage line crosses zero.
fn dead_zone_edge(steps: &[StepSummary], side: Side) -> Result<f64, IdentifyError> {
    let points: Vec<(f64, f64)> = steps
        .iter()
        .filter(|s| {
            !s.stalled
                && match side {
                    Side::Negative => s.voltage_v < 0.0,
                    Side::Positive => s.voltage_v > 0.0,
                }
        })
        .map(|s| (s.voltage_v, s.mean_speed_mm_s))
        .collect();
    let mut voltages: Vec<f64> = points.iter().map(|p| p.0).collect();
    voltages.sort_by(f64::total_cmp);
    voltages.dedup_by(|a, b| (*a - *b).abs() < DISTINCT_VOLTAGE_V);
    if voltages.len() < 2 {
        return Err(IdentifyError::TooFewSteps {
            side,
            found: voltages.len(),
        });
    }
    let n = points.len() as f64;
    let mu = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let suu: f64 = points.iter().map(|p| (p.0 - mu).powi(2)).sum();
    let suy: f64 = points.iter().map(|p| (p.0 - mu) * (p.1 - my)).sum();
    let gain = suy / suu;
    if gain.is_nan() || gain <= 0.0 {
        return Err(IdentifyError::degenerate(format!(
            "{side} steps: speed does not grow with voltage (slope {gain} mm/s per V)"
        )));
    }
    Ok(mu - my / gain)
}

/// Median of a non-empty slice (reorders it).
fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    }
}

/// Rejects a plant with non-finite or unphysical parameters.
pub(crate) fn check_plant(p: &ActuatorModel) -> Result<(), IdentifyError> {
    let ok = [p.a, p.omega, p.k1, p.k2].iter().all(|x| x.is_finite())
        && p.a > 0.0
        && p.omega > 0.0
        && p.k1 >= 0.0
        && p.k2 > 0.0;
    if ok {
        Ok(())
    } else {
        Err(IdentifyError::degenerate(format!(
            "a = {}, ω = {}, k1 = {}, k2 = {}: need a, ω, k2 > 0 and k1 ≥ 0",
            p.a, p.omega, p.k1, p.k2
        )))
    }
}
