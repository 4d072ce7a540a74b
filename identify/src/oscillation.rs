//! The steady-state oscillation of the speed: a least-squares sinusoid fit shared by several
//! records (one frequency, each record its own level, trend, amplitude and phase).
//!
//! Each basis function is the central difference of a stroke-level function, so the fit
//! models exactly what the differenced speed contains and the amplitude it returns is that of
//! the true speed oscillation, with no correction for the differentiator's gain.

use nalgebra::{SMatrix, SVector, Vector4};

use super::dataset::SpeedSample;
use super::error::IdentifyError;

/// Explained power of the best sinusoid, in units of the noise variance, below which there is
/// no oscillation to speak of (pure noise reaches about 2·ln(grid size) ≈ 15).
const MIN_DETECTION_RATIO: f64 = 50.0;

/// Fewest whole periods a window must hold at the lowest frequency searched.
const MIN_PERIODS: f64 = 3.0;

/// Grid points per main-lobe half-width (π / window length) of the periodogram.
const GRID_PER_LOBE: f64 = 4.0;

/// Offsets, in main lobes (2π / window length), of the frequencies that sample the noise
/// around the oscillation.
const NOISE_LOBES: [f64; 4] = [3.0, 4.0, 5.0, 6.0];

/// Golden-section iterations refining the grid's best frequency.
const REFINE_ITERATIONS: usize = 60;

/// Longest window whose whole frequency grid is searched, s. The grid's spacing is a fraction
/// of the main lobe 2π / span and each point costs a pass over every sample, so searching it
/// all costs span² (3 s for one 10 s record at 1 kHz, 15 s for 20 s); longer windows are
/// searched coarse to fine ([`coarse_band`]), at a cost linear in their length.
const FULL_SEARCH_SPAN_S: f64 = 4.0;

/// Half-width of the band each finer pass of the coarse-to-fine search looks in, in main lobes
/// (2π / span) of the pass before it: the coarser pass's minimum lies well inside its own
/// main lobe around the oscillation.
const REFINE_LOBES: f64 = 2.0;

/// One record's share of the fit at the common frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct WindowFit {
    /// Mean of the fitted non-oscillating part over the window, mm/s.
    pub mean_speed: f64,
    /// Amplitude A_0 of the speed oscillation with the noise's share removed, mm/s.
    pub amplitude: f64,
    /// Coefficient of cos ωτ in the speed (τ from the step), mm/s: eq. 9's step response puts
    /// −k1·u_E there, while ringing left from before the step has a phase of its own.
    pub in_phase: f64,
    /// Coefficient of sin ωτ in the speed, mm/s: where a ramped step's oscillation puts part of
    /// its −k1·u_E·g (see the paper method's eq. 10).
    pub quadrature: f64,
}

/// The common oscillation found in a set of steady windows.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Oscillation {
    /// Frequency, rad/s.
    pub omega: f64,
    /// Standard error of the frequency, rad/s: from the curvature of the residual sum of
    /// squares at its minimum, var ω ≈ 2σ² / RSS''(ω), σ² the residual variance.
    pub omega_std: f64,
    /// Per-window level and amplitude, in the order of the windows given.
    pub windows: Vec<WindowFit>,
}

/// Fits one sinusoid frequency, searched in (ω_min, `omega_max`), to all windows.
pub(crate) fn fit_oscillation(
    windows: &[&[SpeedSample]],
    omega_max: f64,
) -> Result<Oscillation, IdentifyError> {
    fit_oscillation_searching(windows, omega_max, FULL_SEARCH_SPAN_S)
}

/// [`fit_oscillation`] with windows longer than `full_search_span_s` searched coarse to fine.
fn fit_oscillation_searching(
    windows: &[&[SpeedSample]],
    omega_max: f64,
    full_search_span_s: f64,
) -> Result<Oscillation, IdentifyError> {
    let spans: Vec<f64> = windows.iter().map(|w| span(w)).collect();
    let shortest = spans.iter().copied().fold(f64::INFINITY, f64::min);
    let longest = spans.iter().copied().fold(0.0, f64::max);
    if windows.is_empty() || shortest <= 0.0 {
        return Err(IdentifyError::degenerate(
            "no steady window to look for an oscillation in",
        ));
    }
    let omega_min = 2.0 * std::f64::consts::PI * MIN_PERIODS / shortest;
    if omega_max <= omega_min {
        return Err(IdentifyError::degenerate(format!(
            "steady windows of {shortest:.3} s and the speed filter leave no frequency band \
             to search ({omega_min:.1}..{omega_max:.1} rad/s)"
        )));
    }
    let centred: Vec<Window<'_>> = windows.iter().map(|w| Window::new(w)).collect();
    let total_rss = |omega: f64| centred.iter().map(|w| w.solve(omega).1).sum::<f64>();

    let step = std::f64::consts::PI / longest / GRID_PER_LOBE;
    // The grid is the same however much of it is searched, so a long record's minimum is the
    // one the whole grid has wherever that lies inside the band.
    let (band_low, band_high) = if longest <= full_search_span_s {
        (omega_min, omega_max)
    } else {
        coarse_band(windows, omega_min, omega_max, longest, full_search_span_s)
    };
    let mut best = (omega_min, f64::INFINITY);
    let mut omega = omega_min;
    while omega <= omega_max {
        if omega >= band_low && omega <= band_high {
            let rss = total_rss(omega);
            if rss < best.1 {
                best = (omega, rss);
            }
        }
        omega += step;
    }
    let omega = golden_minimum(
        &total_rss,
        (best.0 - step).max(omega_min),
        (best.0 + step).min(omega_max),
    );

    let rss = total_rss(omega);
    let baseline: f64 = centred.iter().map(|w| w.baseline_rss).sum();
    let n: usize = windows.iter().map(|w| w.len()).sum();
    let dof = n.saturating_sub(4 * windows.len()).max(1) as f64;
    let ratio = (baseline - rss) / (rss / dof);
    if !ratio.is_finite() || ratio < MIN_DETECTION_RATIO {
        return Err(IdentifyError::NoOscillation {
            ratio,
            needed: MIN_DETECTION_RATIO,
        });
    }
    let fits = centred
        .iter()
        .map(|w| {
            let (theta, _) = w.solve(omega);
            let power = theta[2] * theta[2] + theta[3] * theta[3];
            WindowFit {
                mean_speed: theta[0] + theta[1] * w.trend_mean,
                amplitude: (power - w.noise_power(omega)).max(0.0).sqrt(),
                in_phase: theta[2],
                quadrature: theta[3],
            }
        })
        .collect();
    // A probe a tenth of a grid step either side resolves the parabola of the minimum.
    let probe = step / 10.0;
    let curvature =
        (total_rss(omega + probe) - 2.0 * rss + total_rss(omega - probe)) / probe.powi(2);
    let omega_std = if curvature > 0.0 {
        (2.0 * rss / dof / curvature).sqrt()
    } else {
        f64::INFINITY
    };
    Ok(Oscillation {
        omega,
        omega_std,
        windows: fits,
    })
}

/// The band around the oscillation in which the whole windows' grid is searched: the grid
/// searched first on each window's first `full_search_span_s` or less (halving the longest
/// until it fits), then on prefixes twice as long, each pass within [`REFINE_LOBES`] main
/// lobes of the one before. Every pass looks at a fixed number of grid points but the first,
/// which is bounded by the span, so the passes together cost twice one pass over the samples.
fn coarse_band(
    windows: &[&[SpeedSample]],
    omega_min: f64,
    omega_max: f64,
    longest: f64,
    full_search_span_s: f64,
) -> (f64, f64) {
    let halvings = (longest / full_search_span_s).log2().ceil().max(1.0) as i32;
    let (mut low, mut high) = (omega_min, omega_max);
    for pass in 0..halvings {
        let span = longest / 2.0_f64.powi(halvings - pass);
        let prefixes: Vec<Window<'_>> = windows
            .iter()
            .map(|w| Window::new(prefix(w, span)))
            .collect();
        let step = std::f64::consts::PI / span / GRID_PER_LOBE;
        let mut best = (low, f64::INFINITY);
        let mut omega = low;
        while omega <= high {
            let rss = prefixes.iter().map(|w| w.solve(omega).1).sum::<f64>();
            if rss < best.1 {
                best = (omega, rss);
            }
            omega += step;
        }
        let half = REFINE_LOBES * 2.0 * std::f64::consts::PI / span;
        low = (best.0 - half).max(omega_min);
        high = (best.0 + half).min(omega_max);
    }
    (low, high)
}

/// The samples of a window within `span` of its first.
fn prefix(w: &[SpeedSample], span: f64) -> &[SpeedSample] {
    let Some(first) = w.first() else {
        return w;
    };
    &w[..w.partition_point(|s| s.tau - first.tau <= span)]
}

/// Time covered by a window, s.
fn span(w: &[SpeedSample]) -> f64 {
    match (w.first(), w.last()) {
        (Some(first), Some(last)) => last.tau - first.tau,
        _ => 0.0,
    }
}

/// A window with its trend centred and its no-oscillation residual precomputed.
struct Window<'a> {
    samples: &'a [SpeedSample],
    centre: f64,
    trend_mean: f64,
    yy: f64,
    baseline_rss: f64,
}

impl<'a> Window<'a> {
    fn new(samples: &'a [SpeedSample]) -> Self {
        let n = samples.len() as f64;
        let centre = samples.iter().map(|s| s.tau).sum::<f64>() / n;
        let trend = |s: &SpeedSample| s.difference(|t| (t - centre).powi(2));
        let trend_mean = samples.iter().map(trend).sum::<f64>() / n;
        let yy = samples.iter().map(|s| s.speed * s.speed).sum::<f64>();
        // Level and trend alone: a 2×2 least-squares fit.
        let (mut s11, mut s12, mut s22, mut y1, mut y2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for s in samples {
            let b = trend(s);
            s11 += 1.0;
            s12 += b;
            s22 += b * b;
            y1 += s.speed;
            y2 += b * s.speed;
        }
        let det = s11 * s22 - s12 * s12;
        let baseline_rss = if det.abs() > f64::EPSILON * s11 * s22 {
            let c0 = (s22 * y1 - s12 * y2) / det;
            let c1 = (s11 * y2 - s12 * y1) / det;
            yy - c0 * y1 - c1 * y2
        } else {
            yy - y1 * y1 / s11
        };
        Window {
            samples,
            centre,
            trend_mean,
            yy,
            baseline_rss,
        }
    }

    /// Least-squares coefficients (level, trend, cos-like, sin-like) and the residual sum of
    /// squares at frequency `omega`.
    fn solve(&self, omega: f64) -> (Vector4<f64>, f64) {
        let fit = least_squares_on_speeds(self.samples, |s| {
            Vector4::new(
                1.0,
                s.difference(|t| (t - self.centre).powi(2)),
                s.difference(|t| (omega * t).sin() / omega),
                s.difference(|t| -(omega * t).cos() / omega),
            )
        });
        match fit {
            Some((theta, aty)) => (theta, self.yy - theta.dot(&aty)),
            None => (Vector4::zeros(), self.yy),
        }
    }
}

/// Least squares of the speed readings on `regressors` (one vector per reading) by the normal
/// equations: the coefficients and the regressors' inner products with the speeds, or `None`
/// when the normal matrix is singular.
pub(crate) fn least_squares_on_speeds<'a, const N: usize>(
    samples: impl IntoIterator<Item = &'a SpeedSample>,
    regressors: impl Fn(&SpeedSample) -> SVector<f64, N>,
) -> Option<(SVector<f64, N>, SVector<f64, N>)> {
    let mut ata = SMatrix::<f64, N, N>::zeros();
    let mut aty = SVector::<f64, N>::zeros();
    for s in samples {
        let b = regressors(s);
        ata += b * b.transpose();
        aty += b * s.speed;
    }
    let theta = ata.cholesky()?.solve(&aty);
    Some((theta, aty))
}

impl Window<'_> {
    /// Expected c² + s² that noise alone puts into a sinusoid fit at `omega`: the mean fitted
    /// power at frequencies a few main lobes away on both sides, where the noise spectrum is
    /// nearly the same but the oscillation is absent. Subtracting it removes the upward bias
    /// of an amplitude taken as √(c² + s²) from noisy data.
    fn noise_power(&self, omega: f64) -> f64 {
        let lobe = 2.0 * std::f64::consts::PI / span(self.samples);
        let mut total = 0.0;
        let mut n = 0;
        for k in NOISE_LOBES {
            for side in [-1.0, 1.0] {
                let probe = omega + side * k * lobe;
                if probe > lobe {
                    let (theta, _) = self.solve(probe);
                    total += theta[2] * theta[2] + theta[3] * theta[3];
                    n += 1;
                }
            }
        }
        if n == 0 {
            0.0
        } else {
            total / f64::from(n)
        }
    }
}

/// Minimum of a function on [lo, hi] by golden-section search.
fn golden_minimum(f: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let r = (5.0_f64.sqrt() - 1.0) / 2.0;
    let mut x1 = hi - r * (hi - lo);
    let mut x2 = lo + r * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..REFINE_ITERATIONS {
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - r * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + r * (hi - lo);
            f2 = f(x2);
        }
    }
    (lo + hi) / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::central_difference;

    #[test]
    fn finds_frequency_and_amplitude_of_a_sampled_sinusoid() {
        let tau: Vec<f64> = (0..2000).map(|i| 1.0 + i as f64 * 1e-3).collect();
        // Stroke whose speed is 20 + 0.3·cos(80 τ + 0.4).
        let y: Vec<f64> = tau
            .iter()
            .map(|t| 20.0 * t + 0.3 * (80.0 * t + 0.4).sin() / 80.0)
            .collect();
        let speed = central_difference(&tau, &y, 5);
        let osc = fit_oscillation(&[&speed], 300.0).expect("oscillation");
        assert!((osc.omega - 80.0).abs() < 1e-6, "omega {}", osc.omega);
        // The noise probes a few lobes away see a sliver of the tone's leakage (~1e-5).
        assert!(
            (osc.windows[0].amplitude - 0.3).abs() < 1e-4,
            "{:?}",
            osc.windows[0]
        );
        assert!(
            (osc.windows[0].mean_speed - 20.0).abs() < 1e-6,
            "{:?}",
            osc.windows[0]
        );
    }

    /// Uniform pseudo-noise in [-0.5, 0.5) (splitmix64).
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            (z ^ (z >> 31)) as f64 / u64::MAX as f64 - 0.5
        }
    }

    #[test]
    fn long_windows_searched_coarse_to_fine_give_the_whole_grid_s_fit() {
        // Two steady windows of 20 s and 12 s at 200 Hz: a speed oscillation at eq. 9's ω with
        // a ripple of half its size at 25 Hz, in quantised and noisy strokes (0.813 µm counts).
        let mut noise = uniform(3);
        let mut window = |seconds: f64, speed: f64, amplitude: f64, phase: f64| {
            let tau: Vec<f64> = (0..(seconds * 200.0) as usize)
                .map(|i| 1.0 + i as f64 / 200.0)
                .collect();
            let ripple = 2.0 * std::f64::consts::PI * 25.0;
            let y: Vec<f64> = tau
                .iter()
                .map(|t| {
                    let stroke = speed * t
                        + amplitude * (79.96 * t + phase).sin() / 79.96
                        + amplitude / 2.0 * (ripple * t).sin() / ripple;
                    (stroke / 0.000813 + 2.0 * noise()).round() * 0.000813
                })
                .collect();
            central_difference(&tau, &y, 1)
        };
        let long = window(20.0, 30.0, 0.4, 0.3);
        let shorter = window(12.0, -20.0, 0.25, 2.0);
        let windows = [long.as_slice(), shorter.as_slice()];
        let coarse_to_fine = fit_oscillation(&windows, 300.0).expect("oscillation");
        let whole_grid =
            fit_oscillation_searching(&windows, 300.0, f64::INFINITY).expect("oscillation");
        assert_eq!(coarse_to_fine, whole_grid);
        assert!((whole_grid.omega - 79.96).abs() < 0.01, "{whole_grid:?}");
    }

    #[test]
    fn a_steady_speed_without_oscillation_is_reported() {
        let tau: Vec<f64> = (0..2000).map(|i| i as f64 * 1e-3).collect();
        // A constant speed plus white pseudo-noise (splitmix64), which has no dominant tone.
        let mut state = 7_u64;
        let mut uniform = move || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            (z ^ (z >> 31)) as f64 / u64::MAX as f64 - 0.5
        };
        let y: Vec<f64> = tau.iter().map(|t| 5.0 * t + 1e-4 * uniform()).collect();
        let speed = central_difference(&tau, &y, 5);
        let err = fit_oscillation(&[&speed], 300.0).expect_err("noise only");
        assert!(matches!(err, IdentifyError::NoOscillation { .. }), "{err}");
    }
}
