//! Each leg's estimate of eq. 9's a and k2 from its own cycles of full drive and braking.

use platform_model::ActuatorModel;

use super::NearLimitTuning;

/// Least squares on eq. 9's first-order part, a' = −a·v + k2·U_E, regularised toward the
/// model: relative corrections (p, q) with a = a₀(1 + p), k2 = k2₀(1 + q).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Estimate {
    s11: f64,
    s12: f64,
    s22: f64,
    r1: f64,
    r2: f64,
    /// The last period it can pair with the next one.
    last: Option<Interval>,
}

impl Estimate {
    /// Adds one sample: acceleration `accel` at speed `v` under effective voltage `u_e`.
    pub(super) fn add(&mut self, model: &ActuatorModel, accel: f64, v: f64, u_e: f64) {
        let (f1, f2) = (-model.a * v, model.k2 * u_e);
        let residual = accel - (f1 + f2);
        self.s11 += f1 * f1;
        self.s12 += f1 * f2;
        self.s22 += f2 * f2;
        self.r1 += f1 * residual;
        self.r2 += f2 * residual;
    }

    /// The model corrected by the samples so far; `full_v` is the effective voltage of a
    /// full-voltage sample, the unit of the model's weight.
    pub(super) fn model(
        &self,
        prior: &ActuatorModel,
        full_v: f64,
        tuning: &NearLimitTuning,
    ) -> ActuatorModel {
        let lambda = tuning.prior_samples * (prior.k2 * full_v).powi(2);
        let (a11, a12, a22) = (self.s11 + lambda, self.s12, self.s22 + lambda);
        let det = a11 * a22 - a12 * a12;
        if det.abs() < f64::MIN_POSITIVE {
            return *prior;
        }
        let (lo, hi) = (
            tuning.estimate_min_correction,
            tuning.estimate_max_correction,
        );
        let p = ((a22 * self.r1 - a12 * self.r2) / det).clamp(lo, hi);
        let q = ((a11 * self.r2 - a12 * self.r1) / det).clamp(lo, hi);
        ActuatorModel {
            a: prior.a * (1.0 + p),
            k2: prior.k2 * (1.0 + q),
            ..*prior
        }
    }
}

/// One period between a leg's reads while it drove or braked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Interval {
    /// Mean speed over the period, mm/s.
    pub(super) mean_speed: f64,
    /// Mean effective voltage (eq. 14) over it, V.
    pub(super) mean_effective_v: f64,
    /// Its length, s.
    pub(super) length_s: f64,
    /// Whether the reads at both its ends were certain.
    pub(super) certain: bool,
}

impl Estimate {
    /// Takes the period that just ended (`None` while the leg holds): two periods in a row,
    /// read with certainty and fast enough, give one sample of the acceleration between them.
    pub(super) fn observe(
        &mut self,
        interval: Option<Interval>,
        model: &ActuatorModel,
        tuning: &NearLimitTuning,
    ) {
        if let (Some(now), Some(before)) = (interval, self.last) {
            let speed = 0.5 * (now.mean_speed + before.mean_speed);
            if now.certain && before.certain && speed.abs() > tuning.estimate_min_speed_mm_s {
                let accel =
                    (now.mean_speed - before.mean_speed) / (0.5 * (now.length_s + before.length_s));
                let u_e = 0.5 * (now.mean_effective_v + before.mean_effective_v);
                self.add(model, accel, speed, u_e);
            }
        }
        self.last = interval;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_recovers_a_and_k2_from_the_legs_own_motion() {
        let tuning = NearLimitTuning::default();
        let prior = ActuatorModel::paper();
        let truth = ActuatorModel {
            a: prior.a * 0.8,
            k2: prior.k2 * 1.1,
            ..prior
        };
        let mut e = Estimate::default();
        // Accelerations of eq. 9's first-order part at a spread of speeds and voltages, many
        // enough that the model's weight no longer pulls the estimate.
        for (v, u) in [
            (5.0, 10.0),
            (20.0, 10.0),
            (40.0, 10.0),
            (60.0, -10.6),
            (30.0, -10.6),
        ] {
            for _ in 0..100 {
                e.add(&prior, -truth.a * v + truth.k2 * u, v, u);
            }
        }
        let got = e.model(&prior, 10.0, &tuning);
        assert!((got.a / truth.a - 1.0).abs() < 0.02, "{got:?}");
        assert!((got.k2 / truth.k2 - 1.0).abs() < 0.02, "{got:?}");
        // With no samples the model stands.
        assert_eq!(Estimate::default().model(&prior, 10.0, &tuning), prior);
    }
}
