//! A notch filter that keeps a control law's output off a lightly damped mode of the plant.

/// A second-order notch at one frequency, unity gain at DC, for one signal sampled at a fixed
/// period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Notch {
    b: [f64; 3],
    a: [f64; 2],
    /// Last two inputs and outputs, once primed.
    state: Option<([f64; 2], [f64; 2])>,
}

impl Notch {
    /// A notch at `omega` rad/s for a signal sampled every `period_s`, its poles at radius
    /// `pole_radius` (0-1: nearer 1 is narrower); `None` when the frequency is at or past
    /// the sampling's Nyquist limit or the radius is out of range.
    pub fn new(omega: f64, period_s: f64, pole_radius: f64) -> Option<Self> {
        let theta = omega * period_s;
        let valid = theta.is_finite()
            && theta > 0.0
            && theta < std::f64::consts::PI
            && (0.0..1.0).contains(&pole_radius);
        if !valid {
            return None;
        }
        let c = theta.cos();
        let r = pole_radius;
        let a = [-2.0 * r * c, r * r];
        // Unity gain at DC: a held offset passes unchanged.
        let g = (1.0 + a[0] + a[1]) / (2.0 - 2.0 * c);
        Some(Self {
            b: [g, -2.0 * c * g, g],
            a,
            state: None,
        })
    }

    /// Forgets the signal's history: the next sample primes the filter as if it had held.
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// Filters one sample.
    pub fn apply(&mut self, x: f64) -> f64 {
        let ([x1, x2], [y1, y2]) = self.state.unwrap_or(([x; 2], [x; 2]));
        let y = self.b[0] * x + self.b[1] * x1 + self.b[2] * x2 - self.a[0] * y1 - self.a[1] * y2;
        self.state = Some(([x, x1], [y, y1]));
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 0.01;

    /// The amplitude of the notch's steady response to a unit sine at `omega` rad/s.
    fn gain_at(omega: f64) -> f64 {
        let mut n = Notch::new(80.0, T, 0.85).unwrap();
        let mut peak: f64 = 0.0;
        for k in 0..2000 {
            let y = n.apply((omega * k as f64 * T).sin());
            if k >= 1000 {
                peak = peak.max(y.abs());
            }
        }
        peak
    }

    #[test]
    fn a_held_offset_passes_unchanged_and_the_notch_frequency_does_not() {
        let mut n = Notch::new(80.0, T, 0.85).unwrap();
        for _ in 0..50 {
            assert!((n.apply(1.5) - 1.5).abs() < 1e-12);
        }
        assert!(gain_at(80.0) < 0.01, "{}", gain_at(80.0));
        // The hold's own band (a few rad/s) passes nearly whole.
        assert!((gain_at(6.0) - 1.0).abs() < 0.02, "{}", gain_at(6.0));
    }

    #[test]
    fn a_reset_primes_the_filter_on_the_next_sample() {
        let mut n = Notch::new(80.0, T, 0.85).unwrap();
        for _ in 0..20 {
            n.apply(-2.0);
        }
        n.reset();
        assert!((n.apply(0.7) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn a_frequency_the_sampling_cannot_hold_or_a_bad_radius_gives_no_notch() {
        assert!(Notch::new(400.0, T, 0.85).is_none());
        assert!(Notch::new(0.0, T, 0.85).is_none());
        assert!(Notch::new(80.0, T, 1.0).is_none());
        assert!(Notch::new(f64::NAN, T, 0.85).is_none());
    }
}
