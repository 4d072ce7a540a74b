//! The response of a sweep: a sine fitted at a known frequency, the −3 dB bandwidth, unwrapped
//! phases, and eq. 16's open-loop stroke gain.

use std::fmt;

use nalgebra::{Matrix3, Vector3};
use platform_model::ActuatorModel;

use super::{ERROR_HZ, HALF_POWER_GAIN};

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

#[cfg(test)]
mod tests {
    use super::*;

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
}
