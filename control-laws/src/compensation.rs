//! Dead-zone compensation: the inverse of eq. 14 (platform-model's [`DeadZone`]), blended near
//! zero so a settled loop does not chatter between the edges.

use platform_model::DeadZone;

use crate::ControlError;

/// Default half-width of the blend band around U_E = 0, V.
pub const DEFAULT_BLEND_V: f64 = 0.05;

/// The actuator's dead zone (eq. 14) and its inverse used to linearise the loop.
///
/// Outside a small band `|U_E| < blend_v` the compensation is the exact inverse of eq. 14
/// (`V = U_E + high` for `U_E > 0`, `V = U_E + low` for `U_E < 0`). Inside the band it blends
/// linearly from 0 to the edge, because a bare inverse jumps by `high − low` ≈ 3.3 V when the
/// controller output crosses zero, so the noise of a settled loop would make the motor chatter
/// between the two edges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZoneCompensation {
    zone: DeadZone,
    blend_v: f64,
}

impl DeadZoneCompensation {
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
            zone: DeadZone { low_v, high_v },
            blend_v,
        })
    }

    /// The dead zone measured in the seed paper (eq. 14) with the default blend band.
    pub fn paper() -> Self {
        Self {
            zone: DeadZone::PAPER,
            blend_v: DEFAULT_BLEND_V,
        }
    }

    /// The dead zone compensated.
    pub fn zone(&self) -> DeadZone {
        self.zone
    }

    /// Negative edge, V.
    pub fn low_v(&self) -> f64 {
        self.zone.low_v
    }

    /// Positive edge, V.
    pub fn high_v(&self) -> f64 {
        self.zone.high_v
    }

    /// Half-width of the blend band around zero, V.
    pub fn blend_v(&self) -> f64 {
        self.blend_v
    }

    /// Eq. 14: the effective voltage the actuator responds to when `applied_v` is applied.
    pub fn effective(&self, applied_v: f64) -> f64 {
        self.zone.effective(applied_v)
    }

    /// Inverse of eq. 14: the voltage to apply so that the actuator sees `effective_v`.
    ///
    /// Exact outside the blend band; continuous and monotonic everywhere.
    pub fn compensate(&self, effective_v: f64) -> f64 {
        let u = effective_v;
        let (low_v, high_v) = (self.zone.low_v, self.zone.high_v);
        if u.abs() >= self.blend_v || u == 0.0 {
            // Also the whole band when it has zero width.
            self.zone.inverse(u)
        } else if u > 0.0 {
            // 0 < u < blend: the line from (0, 0) to (blend, blend + high).
            u * (self.blend_v + high_v) / self.blend_v
        } else {
            u * (self.blend_v - low_v) / self.blend_v
        }
    }

    /// The largest effective voltage reachable with a supply of `supply_v` (positive direction).
    pub fn max_effective(&self, supply_v: f64) -> f64 {
        self.zone.max_effective(supply_v)
    }

    /// The most negative effective voltage reachable with a supply of `supply_v`.
    pub fn min_effective(&self, supply_v: f64) -> f64 {
        self.zone.min_effective(supply_v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compensation_is_the_exact_inverse_of_eq_14_outside_the_blend_band() {
        let dz = DeadZoneCompensation::paper();
        for u in [-10.0, -3.0, -0.5, -0.051, 0.051, 0.2, 4.0, 10.0] {
            let v = dz.compensate(u);
            assert!((dz.effective(v) - u).abs() < 1e-12, "u = {u}, v = {v}");
        }
        assert!((dz.compensate(1.0) - 2.9353).abs() < 1e-12);
        assert!((dz.compensate(-1.0) + 2.365).abs() < 1e-12);
    }

    #[test]
    fn compensation_blends_continuously_through_zero() {
        let dz = DeadZoneCompensation::paper();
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
        let dz = DeadZoneCompensation::new(-1.0, 2.0, 0.0).expect("valid edges");
        assert_eq!(dz.compensate(0.0), 0.0);
        assert_eq!(dz.compensate(1e-9), 2.0 + 1e-9);
        assert_eq!(dz.compensate(-1e-9), -1.0 - 1e-9);
    }

    #[test]
    fn edges_on_the_wrong_side_of_zero_are_rejected() {
        for (low, high, blend) in [
            (0.5, 2.0, 0.05),
            (-1.0, -0.5, 0.05),
            (-1.0, 2.0, -0.1),
            (f64::NAN, 2.0, 0.05),
        ] {
            let err = DeadZoneCompensation::new(low, high, blend).unwrap_err();
            assert!(
                matches!(err, ControlError::InvalidDeadZone { .. }),
                "({low}, {high}, {blend}): {err}"
            );
        }
    }
}
