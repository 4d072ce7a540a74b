//! The `designed` controller, defined once for the CLI (`run --gains designed`) and the bench:
//! pole-placement gains on the config's identified model (eqs. 9, 16, 17), a planned move (made
//! by platform-ctl's run plan) from the start to the target pose whose peak leg speed and
//! acceleration are a share of what a leg does at full voltage, and feed-forward of the plan's
//! leg velocity and acceleration.

use crate::{place_poles, ClosedLoopPoles, ControlError, FeedForward, Gains};
use platform_model::{ActuatorConfig, ActuatorModel, Config, ModelSource};

/// Leg limits a planned move must respect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegLimits {
    /// Largest leg speed, mm/s.
    pub max_speed: f64,
    /// Largest leg acceleration, mm/s².
    pub max_acceleration: f64,
}

/// Closed-loop poles of the `designed` controller (pole placement on the identified model,
/// eqs. 9 and 16, with eq. 17): a well-damped pair at 15 rad/s holds the tracking error of the
/// planned move, and a slow real pole at 1 rad/s keeps the integral gain small, so the integral
/// winds up little while the legs saturate near the plan's peak speed. Chosen in virtual time
/// over 10 s runs of both steps: triple poles fast enough to settle in 1 s (10-16 rad/s) need
/// so much kp and kd that the hold at the target breaks into a growing limit cycle through
/// the dead-zone compensation and eq. 9's undamped mode; slower ones overshoot by 0.8 mm.
pub const DESIGNED_POLES: ClosedLoopPoles = ClosedLoopPoles::RealAndPair {
    p: 1.0,
    wn: 15.0,
    zeta: 0.8,
};

/// Peak leg speed and acceleration of the planned move, as a share of the full-voltage figures
/// of the plant. Above 1 on purpose: the quintic time scaling spends most of the move below
/// its peak (its mean speed is 1/1.875 of the peak), so a plan peaking at 1.45 times the
/// full-voltage speed asks for no more than 77 % of it on average, and the feedback saturates
/// only briefly around the peak; a plan within the limits (share 0.9) needs 1.36 s on dz.
/// Measured in virtual time (`bench paper`) with the emulator applying each duty at once:
/// 1.35 settles dz in 0.969 s with 0.234 mm and dy with 0.265 mm of overshoot; 1.45 settles dz
/// in 0.951 s with 0.302 mm and dy with 0.388 mm, which leaves both targets (1.0 s, 0.5 mm) a
/// similar margin for the real-time link's jitter. With the emulator ramping cmd 34 at the
/// factory duty acceleration (655360 counts/s), 1.45 settles dz in 0.947 s with 0.301 mm and
/// dy in 0.539 s with 0.355 mm; a board set to 32768 counts/s does not settle at all.
pub const DESIGNED_PEAK_SHARE: f64 = 1.45;

/// Effective voltage (eq. 14) at full supply, V: the supply less the wider dead-zone edge.
pub fn full_effective_v(actuator: &ActuatorConfig) -> f64 {
    actuator.supply_v - actuator.dead_zone_high_v.max(-actuator.dead_zone_low_v)
}

/// What a leg can do at full supply voltage: the mean steady speed (k1 + k2/a)·U_E and the
/// acceleration from rest k2·U_E (eq. 9 with eq. 14's effective voltage U_E).
pub fn full_voltage_limits(actuator: &ActuatorConfig, model: &ActuatorModel) -> LegLimits {
    let u = full_effective_v(actuator);
    LegLimits {
        max_speed: (model.k1 + model.k2 / model.a) * u,
        max_acceleration: model.k2 * u,
    }
}

/// The designed controller of one config: its model, gains and planned-move limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignedController {
    /// The model the gains and the feed-forward are made from.
    pub model: ActuatorModel,
    /// Where [`DesignedController::model`] comes from.
    pub model_source: ModelSource,
    /// Eq. 17 gains placing the closed-loop poles at [`DESIGNED_POLES`].
    pub gains: Gains,
    /// Peak leg speed and acceleration of the planned move.
    pub limits: LegLimits,
}

impl DesignedController {
    /// The designed controller of `config`: [`DESIGNED_POLES`] on [`Config::actuator_model`],
    /// a planned move peaking at [`DESIGNED_PEAK_SHARE`] of [`full_voltage_limits`].
    pub fn for_config(config: &Config) -> Result<Self, ControlError> {
        let model = config.actuator_model();
        let gains = place_poles(&model, &DESIGNED_POLES)?;
        let full = full_voltage_limits(&config.actuator, &model);
        Ok(Self {
            model,
            model_source: config.model_source(),
            gains,
            limits: LegLimits {
                max_speed: DESIGNED_PEAK_SHARE * full.max_speed,
                max_acceleration: DESIGNED_PEAK_SHARE * full.max_acceleration,
            },
        })
    }

    /// The same controller with the planned move's limits replaced.
    pub fn with_limits(self, limits: LegLimits) -> Self {
        Self { limits, ..self }
    }

    /// The feed-forward that inverts the model's first-order velocity part.
    pub fn feed_forward(&self) -> Result<FeedForward, ControlError> {
        FeedForward::of(&self.model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop_polynomial;

    const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

    fn shipped_text() -> String {
        std::fs::read_to_string(SHIPPED).unwrap()
    }

    fn config(text: &str) -> Config {
        Config::from_toml_str(text).unwrap()
    }

    #[test]
    fn the_gains_place_the_designed_poles_on_the_configs_model() {
        let text = shipped_text().replacen("\na = 12.79", "\na = 11.0", 1);
        let designed = DesignedController::for_config(&config(&text)).unwrap();
        assert_eq!(designed.model.a, 11.0);
        assert_eq!(designed.model_source, ModelSource::PlantSection);
        let got = closed_loop_polynomial(&designed.model, &designed.gains);
        let want = DESIGNED_POLES.polynomial();
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-9, "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn the_full_voltage_speed_is_the_papers_measured_62_mm_s_less_the_wider_dead_zone() {
        // docs/model.md: (k1 + k2/a)·(12 − 1.365) ≈ 62.68 mm/s; the wider edge here is 1.9353 V.
        let c = config(&shipped_text());
        let limits = full_voltage_limits(&c.actuator, &ActuatorModel::paper());
        let u = 12.0 - 1.9353;
        assert!((full_effective_v(&c.actuator) - u).abs() < 1e-12);
        let per_volt = 62.68 / (12.0 - 1.365);
        assert!((limits.max_speed - per_volt * u).abs() < 0.05, "{limits:?}");
        assert!((limits.max_acceleration - 74.75 * u).abs() < 1e-9);
    }

    #[test]
    fn the_planned_move_peaks_at_the_share_of_the_full_voltage_figures() {
        let c = config(&shipped_text());
        let designed = DesignedController::for_config(&c).unwrap();
        let full = full_voltage_limits(&c.actuator, &c.actuator_model());
        assert!((designed.limits.max_speed - DESIGNED_PEAK_SHARE * full.max_speed).abs() < 1e-9);
        assert!(
            (designed.limits.max_acceleration - DESIGNED_PEAK_SHARE * full.max_acceleration).abs()
                < 1e-9
        );
    }
}
