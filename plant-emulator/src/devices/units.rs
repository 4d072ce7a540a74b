//! The units of the compatibility commands and the battery readings.

use roboclaw_driver::MAX_DUTY;

/// Full scale of the 7-bit compatibility commands 0-13.
pub(super) const SEVEN_BIT_MAX: f64 = 127.0;
/// Stop value of the 7-bit drive commands 6, 7, 12 and 13.
pub(super) const SEVEN_BIT_STOP: f64 = 64.0;
/// 0.1 V per unit of the battery readings and limits.
pub(super) const TENTHS: f64 = 10.0;

/// A 7-bit command value as a duty: (v − zero) / (127 − zero) of full scale.
pub(super) fn seven_bit(v: u8, zero: f64) -> i16 {
    unit_duty((f64::from(v.min(127)) - zero) / (SEVEN_BIT_MAX - zero))
}

/// A 7-bit mixed-mode value centred on 64, as −1..1.
pub(super) fn centred(v: u8) -> f64 {
    (f64::from(v.min(127)) - SEVEN_BIT_STOP) / (SEVEN_BIT_MAX - SEVEN_BIT_STOP)
}

/// A fraction of full scale (clamped to ±1) as a duty.
pub(super) fn unit_duty(fraction: f64) -> i16 {
    (fraction.clamp(-1.0, 1.0) * f64::from(MAX_DUTY)).round() as i16
}

/// Volts as 0.1 V units, saturated to u16.
pub(super) fn tenths(volts: f64) -> u16 {
    (volts * TENTHS).round().clamp(0.0, f64::from(u16::MAX)) as u16
}
