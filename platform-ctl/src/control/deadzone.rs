//! Dead-zone compensation (the inverse of eq. 14), saturation to the supply and duty conversion.

use super::ControlError;

/// Eq. 14: the applied voltage below which the leg does not retract, V.
pub const PAPER_DEAD_ZONE_LOW_V: f64 = -1.365;
/// Eq. 14: the applied voltage above which the leg extends, V (the text's 1.953 V is a typo).
pub const PAPER_DEAD_ZONE_HIGH_V: f64 = 1.9353;
/// Default half-width of the blend band around U_E = 0, V.
pub const DEFAULT_BLEND_V: f64 = 0.05;
/// Full-scale RoboClaw duty (cmd 32-34): ±32767 is ±100 % of the supply.
pub const DUTY_FULL_SCALE: i16 = 32767;

/// The actuator's dead zone (eq. 14) and its inverse used to linearise the loop.
///
/// Outside a small band `|U_E| < blend_v` the compensation is the exact inverse of eq. 14
/// (`V = U_E + high` for `U_E > 0`, `V = U_E + low` for `U_E < 0`). Inside the band it blends
/// linearly from 0 to the edge, because a bare inverse jumps by `high − low` ≈ 3.3 V when the
/// controller output crosses zero, so the noise of a settled loop would make the motor chatter
/// between the two edges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZone {
    low_v: f64,
    high_v: f64,
    blend_v: f64,
}

impl DeadZone {
    /// A dead zone from its edges (`low_v <= 0 <= high_v`) and the blend half-width (`>= 0`).
    pub fn new(low_v: f64, high_v: f64, blend_v: f64) -> Result<Self, ControlError> {
        let finite = low_v.is_finite() && high_v.is_finite() && blend_v.is_finite();
        if !finite || low_v > 0.0 || high_v < 0.0 || blend_v < 0.0 {
            return Err(ControlError::InvalidDeadZone {
                low_v,
                high_v,
                blend_v,
            });
        }
        Ok(Self {
            low_v,
            high_v,
            blend_v,
        })
    }

    /// The dead zone measured in the seed paper (eq. 14) with the default blend band.
    pub fn paper() -> Self {
        Self {
            low_v: PAPER_DEAD_ZONE_LOW_V,
            high_v: PAPER_DEAD_ZONE_HIGH_V,
            blend_v: DEFAULT_BLEND_V,
        }
    }

    /// Negative edge, V.
    pub fn low_v(&self) -> f64 {
        self.low_v
    }

    /// Positive edge, V.
    pub fn high_v(&self) -> f64 {
        self.high_v
    }

    /// Half-width of the blend band around zero, V.
    pub fn blend_v(&self) -> f64 {
        self.blend_v
    }

    /// Eq. 14: the effective voltage the actuator responds to when `applied_v` is applied.
    pub fn effective(&self, applied_v: f64) -> f64 {
        if applied_v > self.high_v {
            applied_v - self.high_v
        } else if applied_v < self.low_v {
            applied_v - self.low_v
        } else {
            0.0
        }
    }

    /// Inverse of eq. 14: the voltage to apply so that the actuator sees `effective_v`.
    ///
    /// Exact outside the blend band; continuous and monotonic everywhere.
    pub fn compensate(&self, effective_v: f64) -> f64 {
        let u = effective_v;
        if u >= self.blend_v && u > 0.0 {
            u + self.high_v
        } else if u <= -self.blend_v && u < 0.0 {
            u + self.low_v
        } else if u == 0.0 {
            // Also the whole band when it has zero width.
            0.0
        } else if u > 0.0 {
            // 0 < u < blend: the line from (0, 0) to (blend, blend + high).
            u * (self.blend_v + self.high_v) / self.blend_v
        } else {
            u * (self.blend_v - self.low_v) / self.blend_v
        }
    }

    /// The largest effective voltage reachable with a supply of `supply_v` (positive direction).
    pub fn max_effective(&self, supply_v: f64) -> f64 {
        (supply_v - self.high_v).max(0.0)
    }

    /// The most negative effective voltage reachable with a supply of `supply_v`.
    pub fn min_effective(&self, supply_v: f64) -> f64 {
        (-supply_v - self.low_v).min(0.0)
    }
}

/// Clamp an applied voltage to `±supply_v`.
pub fn saturate(v: f64, supply_v: f64) -> f64 {
    v.clamp(-supply_v, supply_v)
}

/// Applied voltage to RoboClaw duty: `round(V / supply × 32767)` clamped to ±32767.
pub fn volts_to_duty(v: f64, supply_v: f64) -> i16 {
    let full = f64::from(DUTY_FULL_SCALE);
    let duty = (v / supply_v * full).round().clamp(-full, full);
    // In range by the clamp above (NaN maps to 0 through `as`, but callers pass finite values).
    duty as i16
}

/// RoboClaw duty to the applied voltage it stands for.
pub fn duty_to_volts(duty: i16, supply_v: f64) -> f64 {
    let full = f64::from(DUTY_FULL_SCALE);
    f64::from(duty).clamp(-full, full) / full * supply_v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compensation_is_the_exact_inverse_of_eq_14_outside_the_blend_band() {
        let dz = DeadZone::paper();
        for u in [-10.0, -3.0, -0.5, -0.051, 0.051, 0.2, 4.0, 10.0] {
            let v = dz.compensate(u);
            assert!((dz.effective(v) - u).abs() < 1e-12, "u = {u}, v = {v}");
        }
        assert!((dz.compensate(1.0) - 2.9353).abs() < 1e-12);
        assert!((dz.compensate(-1.0) + 2.365).abs() < 1e-12);
    }

    #[test]
    fn compensation_blends_continuously_through_zero() {
        let dz = DeadZone::paper();
        assert_eq!(dz.compensate(0.0), 0.0);
        let b = dz.blend_v();
        assert!((dz.compensate(b) - (b + dz.high_v())).abs() < 1e-12);
        assert!((dz.compensate(-b) - (-b + dz.low_v())).abs() < 1e-12);
        // Half-way into the band it is half-way to the edge, not at the edge.
        assert!((dz.compensate(b / 2.0) - (b + dz.high_v()) / 2.0).abs() < 1e-12);
        // Monotonic across the whole range: no jump, no reversal.
        let mut prev = dz.compensate(-12.0);
        for i in 1..=24_000 {
            let u = -12.0 + f64::from(i) * 1e-3;
            let v = dz.compensate(u);
            assert!(v >= prev, "not monotonic at u = {u}");
            assert!(v - prev < 0.1, "jump at u = {u}");
            prev = v;
        }
    }

    #[test]
    fn zero_blend_band_is_the_bare_inverse() {
        let dz = DeadZone::new(-1.0, 2.0, 0.0).expect("valid edges");
        assert_eq!(dz.compensate(0.0), 0.0);
        assert_eq!(dz.compensate(1e-9), 2.0 + 1e-9);
        assert_eq!(dz.compensate(-1e-9), -1.0 - 1e-9);
    }

    #[test]
    fn effective_voltage_is_zero_inside_the_dead_zone() {
        let dz = DeadZone::paper();
        assert_eq!(dz.effective(1.9), 0.0);
        assert_eq!(dz.effective(-1.3), 0.0);
        assert!((dz.effective(12.0) - 10.0647).abs() < 1e-12);
        assert!((dz.effective(-12.0) + 10.635).abs() < 1e-12);
    }

    #[test]
    fn edges_on_the_wrong_side_of_zero_are_rejected() {
        assert!(DeadZone::new(0.5, 2.0, 0.05).is_err());
        assert!(DeadZone::new(-1.0, -0.5, 0.05).is_err());
        assert!(DeadZone::new(-1.0, 2.0, -0.1).is_err());
        assert!(DeadZone::new(f64::NAN, 2.0, 0.05).is_err());
    }

    #[test]
    fn reachable_effective_range_leaves_room_for_the_edges() {
        let dz = DeadZone::paper();
        assert!((dz.max_effective(12.0) - 10.0647).abs() < 1e-12);
        assert!((dz.min_effective(12.0) + 10.635).abs() < 1e-12);
    }

    #[test]
    fn duty_is_rounded_and_clamped_to_full_scale() {
        assert_eq!(volts_to_duty(12.0, 12.0), 32767);
        assert_eq!(volts_to_duty(-12.0, 12.0), -32767);
        assert_eq!(volts_to_duty(30.0, 12.0), 32767);
        assert_eq!(volts_to_duty(-30.0, 12.0), -32767);
        assert_eq!(volts_to_duty(6.0, 12.0), 16384); // 16383.5 rounds away from zero
        assert_eq!(volts_to_duty(0.0, 12.0), 0);
    }

    #[test]
    fn duty_to_volts_inverts_duty_within_one_count() {
        for v in [-12.0, -5.5, -0.01, 0.0, 0.3, 7.25, 12.0] {
            let back = duty_to_volts(volts_to_duty(v, 12.0), 12.0);
            assert!((back - v).abs() <= 12.0 / 32767.0, "v = {v}, back = {back}");
        }
        assert_eq!(duty_to_volts(i16::MIN, 12.0), -12.0);
    }

    #[test]
    fn saturation_clamps_to_the_supply() {
        assert_eq!(saturate(13.0, 12.0), 12.0);
        assert_eq!(saturate(-13.0, 12.0), -12.0);
        assert_eq!(saturate(3.0, 12.0), 3.0);
    }
}
