//! From RoboClaw duty to motor voltage, and the dead zone of eq. 14.

/// Duty that drives the motor at the full supply voltage (RoboClaw cmds 32-34).
pub const DUTY_FULL_SCALE: i16 = 32767;

/// Motor voltage for a RoboClaw duty: duty / 32767 × supply (DESIGN §5).
///
/// Duty −32768 is outside the controller's range and is taken as −32767, the most it can apply.
pub fn voltage_from_duty(duty: i16, supply_v: f64) -> f64 {
    let duty = duty.max(-DUTY_FULL_SCALE);
    f64::from(duty) / f64::from(DUTY_FULL_SCALE) * supply_v
}

/// Effective voltage u_E of eq. 14: zero inside the dead zone, shifted by its edge outside.
pub fn effective_voltage(applied_v: f64, dead_zone_low_v: f64, dead_zone_high_v: f64) -> f64 {
    if applied_v > dead_zone_high_v {
        applied_v - dead_zone_high_v
    } else if applied_v < dead_zone_low_v {
        applied_v - dead_zone_low_v
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_duty_is_full_supply_both_ways() {
        assert_eq!(voltage_from_duty(DUTY_FULL_SCALE, 12.0), 12.0);
        assert_eq!(voltage_from_duty(-DUTY_FULL_SCALE, 12.0), -12.0);
        assert_eq!(voltage_from_duty(i16::MIN, 12.0), -12.0);
        assert_eq!(voltage_from_duty(0, 12.0), 0.0);
    }

    #[test]
    fn dead_zone_of_eq_14_shifts_by_its_edges() {
        assert_eq!(effective_voltage(1.9353, -1.365, 1.9353), 0.0);
        assert_eq!(effective_voltage(-1.365, -1.365, 1.9353), 0.0);
        assert!((effective_voltage(6.0, -1.365, 1.9353) - 4.0647).abs() < 1e-12);
        assert!((effective_voltage(-12.0, -1.365, 1.9353) + 10.635).abs() < 1e-12);
    }
}
