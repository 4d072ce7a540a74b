//! Inverse kinematics (seed paper eqs. 5-7): leg vectors, lengths and strokes of a pose, checked
//! against the stroke range.

use std::fmt;

use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

use super::rotation::plate_rotation;
use crate::geometry::Geometry;
use crate::pose::{PerLeg, Pose, PoseError, LEGS};

/// Which end of the stroke a leg would pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StrokeLimit {
    /// Below the retracted end; the value is the limit, mm (0).
    Min(f64),
    /// Beyond the extended end; the value is the limit, mm (the usable stroke).
    Max(f64),
}

/// What callers of the inverse kinematics branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum IkErrorKind {
    /// A leg would leave its stroke.
    Unreachable,
    /// No plate can have the pose: a component not finite, an angle beyond ±180° or the plate
    /// at or below the base.
    InvalidPose,
}

/// A pose the legs cannot reach, or a stroke outside the actuator's range.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum IkError {
    /// Leg `leg` (1-based) would need `stroke_mm`, beyond `limit`.
    #[error("{}", UnreachableDisplay { leg: *leg, stroke_mm: *stroke_mm, limit: *limit })]
    Unreachable {
        /// The leg, 1-based.
        leg: usize,
        /// The stroke it would need, mm.
        stroke_mm: f64,
        /// The limit it passes.
        limit: StrokeLimit,
    },
    /// No plate can have the pose, whatever its legs.
    #[error(transparent)]
    InvalidPose(#[from] PoseError),
}

struct UnreachableDisplay {
    leg: usize,
    stroke_mm: f64,
    limit: StrokeLimit,
}

impl fmt::Display for UnreachableDisplay {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (side, limit) = match self.limit {
            StrokeLimit::Min(v) => ("below", v),
            StrokeLimit::Max(v) => ("above", v),
        };
        write!(
            f,
            "leg {} needs stroke {:.2} mm, {side} the {limit:.2} mm limit",
            self.leg, self.stroke_mm
        )
    }
}

impl IkError {
    /// The category of this error.
    pub fn kind(&self) -> IkErrorKind {
        match self {
            Self::Unreachable { .. } => IkErrorKind::Unreachable,
            Self::InvalidPose { .. } => IkErrorKind::InvalidPose,
        }
    }
}

/// Whether every component of `pose` is finite (what Newton's iterates need; their angles may
/// wind past ±180° on the way).
pub(super) fn pose_is_finite(pose: &Pose) -> bool {
    pose.to_array().iter().all(|v| v.is_finite())
}

/// Largest |value|, or NaN if any value is NaN (`f64::max` would skip it and hide a failure).
pub(super) fn max_abs(values: impl Iterator<Item = f64>) -> f64 {
    values.fold(0.0, |m: f64, v| {
        if m.is_nan() || v.is_nan() {
            f64::NAN
        } else {
            m.max(v.abs())
        }
    })
}

impl Geometry {
    /// V_i = M + T·M_i − F_i for every leg, in the base frame, mm (eqs. 5-6).
    pub fn leg_vectors(&self, pose: &Pose) -> [Vector3<f64>; LEGS] {
        self.leg_vectors_with(pose, &plate_rotation(pose))
    }

    pub(super) fn leg_vectors_with(&self, pose: &Pose, t: &Matrix3<f64>) -> [Vector3<f64>; LEGS] {
        let centre = Vector3::new(pose.x, pose.y, pose.z);
        let (base, plate) = (self.base_joints(), self.platform_joints());
        // Eq. 6: {M_i}^F = {M}^F + T·{M_i}^M; eq. 5: V_i = {M_i}^F − {F_i}^F.
        std::array::from_fn(|k| centre + t * plate[k] - base[k])
    }

    /// Joint-to-joint length |V_i| of every leg at `pose`, mm (eqs. 5-7), without limits.
    pub fn leg_lengths(&self, pose: &Pose) -> PerLeg {
        let v = self.leg_vectors(pose);
        std::array::from_fn(|k| v[k].norm())
    }

    /// Stroke (length − retracted length) every leg needs for `pose`, mm, checked against the
    /// stroke range; a pose no plate can have ([`Pose::check`]) is refused first.
    pub fn strokes(&self, pose: &Pose) -> Result<PerLeg, IkError> {
        pose.check()?;
        let lengths = self.leg_lengths(pose);
        let retracted = self.retracted_length_mm();
        let strokes = lengths.map(|l| l - retracted);
        self.check_strokes(&strokes)?;
        Ok(strokes)
    }

    /// Checks every stroke against `0..=stroke_mm`, naming the first leg outside it.
    pub fn check_strokes(&self, strokes: &PerLeg) -> Result<(), IkError> {
        let max = self.stroke_mm();
        for (k, &stroke_mm) in strokes.iter().enumerate() {
            let leg = k + 1;
            // NaN counts as below the range: it must not pass both comparisons.
            if stroke_mm.is_nan() || stroke_mm < 0.0 {
                return Err(IkError::Unreachable {
                    leg,
                    stroke_mm,
                    limit: StrokeLimit::Min(0.0),
                });
            }
            if stroke_mm > max {
                return Err(IkError::Unreachable {
                    leg,
                    stroke_mm,
                    limit: StrokeLimit::Max(max),
                });
            }
        }
        Ok(())
    }

    /// The largest angle, rad, between a leg and the base normal and between a leg and the plate
    /// normal, over all legs at `pose`.
    pub fn max_joint_angles(&self, pose: &Pose) -> (f64, f64) {
        let t = plate_rotation(pose);
        let plate_normal = t.column(2).into_owned();
        let base_normal = Vector3::z();
        self.leg_vectors_with(pose, &t)
            .iter()
            .fold((0.0, 0.0), |(base, plate), v| {
                (
                    f64::max(base, v.angle(&base_normal)),
                    f64::max(plate, v.angle(&plate_normal)),
                )
            })
    }
}
