//! The plant as the near-limit servo's predictions see it: eq. 9's first-order part through
//! eq. 14's dead zone, driven by the board's duty ramp (platform-model's, the emulator's too),
//! integrated in fixed steps.

use platform_model::duty_ramp::Ramp;
use platform_model::{ActuatorModel, DeadZone};

use super::NearLimitTuning;

/// A leg's predicted state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct LegState {
    /// Length, mm.
    pub(super) x: f64,
    /// Speed, mm/s.
    pub(super) v: f64,
    /// The board's applied voltage, V.
    pub(super) level: f64,
}

/// A command standing for a while.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Held {
    /// The command.
    pub(super) command: Ramp,
    /// How long it stands, s.
    pub(super) span_s: f64,
}

/// Eq. 9's first-order part, v' = −a·v + k2·U_E, stepped exactly under a zero-order hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Predictor {
    model: ActuatorModel,
    dead_zone: DeadZone,
    /// The board's default ramp rate, V/s.
    rate: f64,
    step_s: f64,
    horizon_s: f64,
    decay: f64,
    gain: f64,
}

impl Predictor {
    /// The plant of `model` behind `dead_zone`, its board ramping at `rate` V/s by default.
    pub(super) fn new(
        model: ActuatorModel,
        dead_zone: DeadZone,
        rate: f64,
        tuning: &NearLimitTuning,
    ) -> Self {
        let a = model.a;
        let step_s = tuning.predict_step_s;
        let decay = (-a * step_s).exp();
        Self {
            model,
            dead_zone,
            rate,
            step_s,
            horizon_s: tuning.predict_horizon_s,
            decay,
            // Exact zero-order hold of v' = −a v + k2 U_E over one step.
            gain: model.k2 / a * (1.0 - decay),
        }
    }

    /// The board's default ramp toward `goal`.
    pub(super) fn default_ramp(&self, goal: f64) -> Ramp {
        Ramp {
            goal,
            rate: self.rate,
        }
    }

    /// One step: the board ramps as `command` says, the leg responds.
    fn step(&self, s: LegState, command: Ramp) -> LegState {
        let level = command.level_after(s.level, self.step_s);
        let u_e = self.dead_zone.effective(level);
        let v_next = s.v * self.decay + self.gain * u_e;
        LegState {
            x: s.x + 0.5 * (s.v + v_next) * self.step_s,
            v: v_next,
            level,
        }
    }

    /// The state after `first` and then `second`.
    pub(super) fn state_after(&self, mut s: LegState, first: Held, second: Held) -> LegState {
        let n1 = (first.span_s / self.step_s).round() as usize;
        let n2 = (second.span_s / self.step_s).round() as usize;
        for k in 0..n1 + n2 {
            let command = if k < n1 {
                first.command
            } else {
                second.command
            };
            s = self.step(s, command);
        }
        s
    }

    /// Mean effective voltage (eq. 14) over `first` and then `second` from board level
    /// `level`.
    pub(super) fn mean_effective(&self, mut level: f64, first: Held, second: Held) -> f64 {
        let mut sum = 0.0;
        let mut n = 0_usize;
        for held in [first, second] {
            for _ in 0..(held.span_s / self.step_s).round() as usize {
                level = held.command.level_after(level, self.step_s);
                sum += self.dead_zone.effective(level);
                n += 1;
            }
        }
        if n == 0 {
            self.dead_zone.effective(level)
        } else {
            sum / n as f64
        }
    }

    /// Where the leg comes to rest when `brake` ramps the board from `s` on, released
    /// (ramped back to 0 V at the board's rate) at the point where that release stops the leg
    /// as the drive leaves the dead zone: eq. 17 then takes over a leg at rest, neither one
    /// still coasting in nor one the brake is pushing back.
    pub(super) fn braked_stop(&self, mut s: LegState, direction: f64, brake: Ramp) -> f64 {
        let horizon = (self.horizon_s / self.step_s) as usize;
        let rate = self.rate;
        let mut command = brake;
        let (a, k2) = (self.model.a, self.model.k2);
        for _ in 0..horizon {
            if command.goal != 0.0 {
                // Released now, the board ramps the brake's effective voltage E₀ to 0 in
                // τ = E₀/rate, and the first-order part of eq. 9 leaves the leg a speed of
                // v₀e^(−aτ) − k2·rate·(1 − e^(−aτ)(1 + aτ))/a²: release once that is 0, so the
                // leg stops as the drive leaves the dead zone, neither coasting nor pushed back.
                let braking_v = -self.dead_zone.effective(s.level) * direction;
                let tau = braking_v.max(0.0) / rate;
                let removed = k2 * rate * ((a * tau).exp() - 1.0 - a * tau) / (a * a);
                if s.v * direction <= 0.0 || (tau > 0.0 && s.v * direction <= removed) {
                    command = self.default_ramp(0.0);
                }
            }
            s = self.step(s, command);
            if command.goal == 0.0 && self.dead_zone.effective(s.level) == 0.0 {
                // No drive from here on: eq. 9's first-order part coasts v/a further, back
                // the way it came if the brake outlasted the stop. Where it rests, not where
                // it first stopped, is what must be the target: a leg stopped on the target
                // with the brake still on is pushed back off it while the board ramps.
                return s.x + s.v / self.model.a;
            }
        }
        s.x
    }
}
