//! Poses of the moving plate and the six leg lengths they imply, and the range any pose of the
//! platform lies in.

use std::fmt;

use thiserror::Error;

/// Number of legs on the platform.
pub const LEGS: usize = 6;

/// Largest |roll|, |pitch| or |yaw| of a pose, rad: half a turn either way (±180°). Beyond
/// it an angle names an orientation it aliases to, not one a sender meant.
pub const MAX_ANGLE_RAD: f64 = std::f64::consts::PI;

/// Names of the pose components, in [`Pose::to_array`] order.
pub const POSE_COMPONENTS: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

/// One value per leg, leg 1 first (millimetres unless stated).
pub type PerLeg = [f64; LEGS];

/// Position and attitude of the plate relative to the base frame.
///
/// Translation in millimetres of the plate centre in the base frame (z is the height above the
/// base centre); roll about x, pitch about y, yaw about z in radians (docs/paper-notes.md, "Eq. 7: the angle names").
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// x of the plate centre, mm.
    pub x: f64,
    /// y of the plate centre, mm.
    pub y: f64,
    /// z of the plate centre above the base centre, mm.
    pub z: f64,
    /// Rotation about x, rad.
    pub roll: f64,
    /// Rotation about y, rad.
    pub pitch: f64,
    /// Rotation about z, rad.
    pub yaw: f64,
}

impl Pose {
    /// A pose from its six components in the order x, y, z (mm), roll, pitch, yaw (rad).
    pub const fn new(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Self {
        Self {
            x,
            y,
            z,
            roll,
            pitch,
            yaw,
        }
    }

    /// The components as an array in the order of [`Pose::new`].
    pub const fn to_array(&self) -> [f64; 6] {
        [self.x, self.y, self.z, self.roll, self.pitch, self.yaw]
    }

    /// A pose from an array in the order of [`Pose::new`].
    pub const fn from_array(a: [f64; 6]) -> Self {
        Self::new(a[0], a[1], a[2], a[3], a[4], a[5])
    }
}

/// A pose no plate of the platform can have, whatever its legs.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum PoseError {
    /// A component is NaN or infinite.
    #[error("pose component {component} is not finite ({value})")]
    NotFinite {
        /// Name of the component (`x`, `roll`, ...).
        component: &'static str,
        /// Its value.
        value: f64,
    },
    /// An angle beyond ±180°.
    #[error("pose {component} {}° is beyond ±180°", Short(value.to_degrees()))]
    AngleOutOfRange {
        /// `roll`, `pitch` or `yaw`.
        component: &'static str,
        /// Its value, rad.
        value: f64,
    },
    /// The plate centre at or below the base plane.
    #[error("pose z {} mm is at or below the base: the plate must be above it (z > 0)", Short(*z_mm))]
    BelowBase {
        /// The plate centre's height, mm.
        z_mm: f64,
    },
}

impl Pose {
    /// Checks the pose is one a plate can have: every component finite, every angle within
    /// ±180° ([`MAX_ANGLE_RAD`]) and the plate centre above the base (z > 0).
    ///
    /// The base and plate joints lie in their frames' z = 0 planes, so the plate mirrored
    /// through the base plane has the same leg lengths: only this rule tells it apart.
    pub fn check(&self) -> Result<(), PoseError> {
        for (component, value) in POSE_COMPONENTS.into_iter().zip(self.to_array()) {
            if !value.is_finite() {
                return Err(PoseError::NotFinite { component, value });
            }
        }
        for (component, value) in POSE_COMPONENTS[3..]
            .iter()
            .zip([self.roll, self.pitch, self.yaw])
        {
            if value.abs() > MAX_ANGLE_RAD {
                return Err(PoseError::AngleOutOfRange { component, value });
            }
        }
        if self.z <= 0.0 {
            return Err(PoseError::BelowBase { z_mm: self.z });
        }
        Ok(())
    }
}

/// A number for an error line: at most four significant decimals, in exponent form when very
/// large or small (an echoed 1e308 stays short).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Short(pub f64);

impl fmt::Display for Short {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        if v == 0.0 || !v.is_finite() || (1e-3..1e7).contains(&v.abs()) {
            let text = format!("{v:.4}");
            let text = if text.contains('.') {
                text.trim_end_matches('0').trim_end_matches('.')
            } else {
                &text
            };
            f.write_str(text)
        } else {
            let text = format!("{v:.4e}");
            let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, ""));
            let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
            write!(f, "{mantissa}e{exponent}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOME: Pose = Pose::new(0.0, 0.0, 350.0, 0.0, 0.0, 0.0);

    fn with(k: usize, v: f64) -> Pose {
        let mut a = HOME.to_array();
        a[k] = v;
        Pose::from_array(a)
    }

    #[test]
    fn angles_up_to_half_a_turn_either_way_pass() {
        for k in 3..6 {
            for deg in [180.0, -180.0, 179.999, 0.0] {
                assert_eq!(with(k, f64::to_radians(deg)).check(), Ok(()), "{k} {deg}");
            }
        }
        assert_eq!(HOME.check(), Ok(()));
    }

    #[test]
    fn an_angle_past_half_a_turn_is_refused_naming_it() {
        for (k, name) in [(3, "roll"), (4, "pitch"), (5, "yaw")] {
            for rad in [f64::to_radians(180.001), -f64::to_radians(180.001), 1e308] {
                let err = with(k, rad).check().unwrap_err();
                assert_eq!(
                    err,
                    PoseError::AngleOutOfRange {
                        component: name,
                        value: rad
                    }
                );
            }
        }
        let err = with(5, f64::to_radians(200.0)).check().unwrap_err();
        assert_eq!(err.to_string(), "pose yaw 200° is beyond ±180°");
    }

    #[test]
    fn a_plate_at_or_below_the_base_is_refused() {
        for z in [0.0, -0.0, -350.0, -1e-9] {
            assert_eq!(with(2, z).check(), Err(PoseError::BelowBase { z_mm: z }));
        }
        assert_eq!(with(2, 1e-9).check(), Ok(()));
        assert_eq!(
            with(2, -350.0).check().unwrap_err().to_string(),
            "pose z -350 mm is at or below the base: the plate must be above it (z > 0)"
        );
    }

    #[test]
    fn a_non_finite_component_is_refused_first_naming_it() {
        for (k, name) in POSE_COMPONENTS.iter().enumerate() {
            for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let err = with(k, v).check().unwrap_err();
                assert!(
                    matches!(err, PoseError::NotFinite { component, .. } if component == *name),
                    "{name}: {err:?}"
                );
            }
        }
        // Non-finite before out of range: a NaN z with a yaw of 1e308 names z.
        let mut p = with(2, f64::NAN);
        p.yaw = 1e308;
        assert!(matches!(
            p.check(),
            Err(PoseError::NotFinite { component: "z", .. })
        ));
    }

    #[test]
    fn short_numbers_stay_short_and_exact_ones_plain() {
        let cases = [
            (200.0, "200"),
            (-350.0, "-350"),
            (0.0, "0"),
            (1.234_56, "1.2346"),
            (0.001, "0.001"),
            (9_999_999.0, "9999999"),
            (10_000_000.0, "1e7"),
            (1e308, "1e308"),
            (-1e-300, "-1e-300"),
            (0.000_999, "9.99e-4"),
            (1.234_56e9, "1.2346e9"),
            (f64::INFINITY, "inf"),
        ];
        for (v, want) in cases {
            assert_eq!(Short(v).to_string(), want, "{v}");
        }
    }
}
