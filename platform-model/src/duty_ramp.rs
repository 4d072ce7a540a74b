//! The board's duty ramp: a RoboClaw moves its applied duty toward the commanded one at a fixed
//! rate, on its own 1 ms ticks (cmds 32-34 at the default duty acceleration of cmds 68/69,
//! cmds 52-54 at a rate of their own; user manual, "52 - Drive M1 With Signed Duty And
//! Acceleration"). The emulator runs it on duty counts, the near-limit servo predicts it in
//! volts; both step it here.

use crate::duty::DUTY_FULL_SCALE;

/// The largest duty acceleration cmds 52-54 take (user manual: −100 % to +100 % in 100 ms).
pub const MAX_DUTY_ACCEL: u32 = 655_359;

/// `level` moved toward `goal` by at most `reach`.
pub fn toward(level: f64, goal: f64, reach: f64) -> f64 {
    if (goal - level).abs() <= reach {
        goal
    } else {
        level + reach.copysign(goal - level)
    }
}

/// Moves `now` toward `goal` by at most `accel`·`dt` (`accel` 0 = step): one tick of the
/// board's duty and speed ramps.
pub fn tick(now: f64, goal: f64, accel: u32, dt: f64) -> f64 {
    if accel == 0 {
        return goal;
    }
    toward(now, goal, f64::from(accel) * dt)
}

/// The ramp rate of a duty acceleration of `accel` duty counts/s at `supply_v`, V/s.
pub fn accel_to_rate(accel: u32, supply_v: f64) -> f64 {
    f64::from(accel) * supply_v / f64::from(DUTY_FULL_SCALE)
}

/// The rate a board set to duty acceleration `accel` ramps at, V/s (infinite for 0: a step).
pub fn board_rate(accel: u32, supply_v: f64) -> f64 {
    if accel == 0 {
        f64::INFINITY
    } else {
        accel_to_rate(accel, supply_v)
    }
}

/// The duty acceleration (cmds 52-54) of a ramp of `rate` V/s at `supply_v`, within
/// 1..=[`MAX_DUTY_ACCEL`]: 0 would step at once.
pub fn rate_to_accel(rate: f64, supply_v: f64) -> u32 {
    let counts = rate / supply_v * f64::from(DUTY_FULL_SCALE);
    counts.round().clamp(1.0, f64::from(MAX_DUTY_ACCEL)) as u32
}

/// A duty command as the board runs it until the next one lands: the applied voltage ramps
/// toward `goal` at `rate`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ramp {
    /// Voltage the ramp ends at, V.
    pub goal: f64,
    /// Ramp rate, V/s.
    pub rate: f64,
}

impl Ramp {
    /// The applied voltage `dt` seconds of this ramp after it stood at `level`, V.
    pub fn level_after(&self, level: f64, dt: f64) -> f64 {
        toward(level, self.goal, self.rate * dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tick_moves_by_at_most_accel_times_dt_and_lands_on_the_goal() {
        assert_eq!(tick(0.0, 100.0, 10_000, 1e-3), 10.0);
        assert_eq!(tick(0.0, -100.0, 10_000, 1e-3), -10.0);
        assert_eq!(tick(95.0, 100.0, 10_000, 1e-3), 100.0);
        assert_eq!(tick(105.0, 100.0, 10_000, 1e-3), 100.0);
        assert_eq!(tick(-50.0, 100.0, 0, 1e-3), 100.0);
    }

    #[test]
    fn toward_stops_exactly_on_the_goal_within_reach() {
        assert_eq!(toward(1.0, 1.5, 0.5), 1.5);
        assert_eq!(toward(1.0, 1.5, 0.25), 1.25);
        assert_eq!(toward(1.0, 0.0, 0.25), 0.75);
        assert_eq!(toward(1.0, 1.0, 0.0), 1.0);
    }

    #[test]
    fn rates_and_duty_accelerations_convert_both_ways() {
        // 655360 counts/s over 32767 counts = 12 V is 240 V/s.
        let rate = accel_to_rate(655_360, 12.0);
        assert!((rate - 655_360.0 * 12.0 / 32_767.0).abs() < 1e-9);
        assert_eq!(board_rate(655_360, 12.0), rate);
        assert_eq!(board_rate(0, 12.0), f64::INFINITY);
        assert_eq!(rate_to_accel(accel_to_rate(100_000, 12.0), 12.0), 100_000);
        assert_eq!(rate_to_accel(1e9, 12.0), MAX_DUTY_ACCEL);
        assert_eq!(rate_to_accel(0.0, 12.0), 1);
    }

    #[test]
    fn a_ramp_reaches_its_goal_at_its_rate() {
        let ramp = Ramp {
            goal: -12.0,
            rate: 240.0,
        };
        assert_eq!(ramp.level_after(0.0, 0.01), -2.4);
        assert_eq!(ramp.level_after(-11.0, 0.01), -12.0);
    }
}
