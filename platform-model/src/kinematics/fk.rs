//! Forward kinematics: the pose whose legs have given strokes, by Newton's method on the analytic
//! Jacobian, refusing every answer the mechanism cannot take.

use std::f64::consts::FRAC_PI_2;

use nalgebra::Vector6;
use thiserror::Error;

use super::ik::{max_abs, pose_is_finite};
use super::rotation::{wrap_angle, Trig};
use crate::geometry::Geometry;
use crate::pose::{PerLeg, Pose, Short};

/// Stopping rules of the forward kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkOptions {
    /// Newton steps allowed before giving up.
    pub max_iterations: u32,
    /// Converged when every leg's length matches its target within this, mm.
    pub tolerance_mm: f64,
}

impl Default for FkOptions {
    fn default() -> Self {
        // Newton converges quadratically: from home to anywhere in the workspace it needs about
        // five steps, so 25 leaves room for poor starts while still failing fast on bad ones.
        // 1e-11 mm is about a hundred ulps of a 400 mm leg, still well above rounding.
        Self {
            max_iterations: 25,
            tolerance_mm: 1e-11,
        }
    }
}

/// A pose found by the forward kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkSolution {
    /// The plate pose, angles wrapped to (−π, π].
    pub pose: Pose,
    /// Newton steps taken from the start pose.
    pub iterations: u32,
    /// Max |leg length from IK of `pose` − target length|, mm.
    pub residual_mm: f64,
}

/// What callers of the forward kinematics branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FkErrorKind {
    /// A stroke or the start pose is not finite, or a leg length outside the leg's range.
    InvalidInput,
    /// Newton's method ran out of iterations.
    NotConverged,
    /// The Jacobian is (numerically) singular at an iterate.
    Singular,
    /// It converged to a pose that is not the platform's physical branch.
    WrongBranch,
    /// The final pose does not reproduce the legs within tolerance.
    Mismatch,
}

/// Why the forward kinematics refused to return a pose.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum FkError {
    /// The stroke of leg `leg` (1-based) is NaN or infinite.
    #[error("leg {leg} stroke {stroke_mm} mm is not finite")]
    NonFiniteStroke {
        /// The leg, 1-based.
        leg: usize,
        /// Its stroke, mm.
        stroke_mm: f64,
    },
    /// Leg `leg` (1-based) was given a joint-to-joint length no leg of the platform has.
    #[error(
        "leg {leg} length {} mm is outside the leg's range {} to {} mm",
        Short(*length_mm),
        Short(*min_mm),
        Short(*max_mm)
    )]
    LegOutOfRange {
        /// The leg, 1-based.
        leg: usize,
        /// The length given, mm.
        length_mm: f64,
        /// The retracted length, mm.
        min_mm: f64,
        /// The retracted length plus the stroke, mm.
        max_mm: f64,
    },
    /// The start pose has a NaN or infinite component.
    #[error("start pose is not finite: {0:?}")]
    NonFiniteStart(Pose),
    /// No convergence within the allowed iterations.
    #[error("no convergence after {iterations} iterations (residual {residual_mm:.3e} mm)")]
    NotConverged {
        /// Newton steps taken.
        iterations: u32,
        /// Max |leg error| at the last iterate, mm.
        residual_mm: f64,
    },
    /// The Jacobian lost rank at an iterate.
    #[error("singular Jacobian at iteration {iterations}, pose {pose:?}")]
    SingularJacobian {
        /// Newton steps taken before it.
        iterations: u32,
        /// The iterate where it happened.
        pose: Pose,
    },
    /// Converged on a mirror or flipped solution that the mechanism cannot take.
    #[error("implausible branch: {reason} at {pose:?}")]
    WrongBranch {
        /// The pose it converged to.
        pose: Pose,
        /// Why it is implausible.
        reason: &'static str,
    },
    /// The converged pose, re-checked by IK, misses the target legs.
    #[error("pose {pose:?} reproduces the legs only within {residual_mm:.3e} mm")]
    Mismatch {
        /// The pose found.
        pose: Pose,
        /// Max |leg error| by IK, mm.
        residual_mm: f64,
    },
}

impl FkError {
    /// The category of this error.
    pub fn kind(&self) -> FkErrorKind {
        match self {
            Self::NonFiniteStroke { .. } | Self::LegOutOfRange { .. } | Self::NonFiniteStart(_) => {
                FkErrorKind::InvalidInput
            }
            Self::NotConverged { .. } => FkErrorKind::NotConverged,
            Self::SingularJacobian { .. } => FkErrorKind::Singular,
            Self::WrongBranch { .. } => FkErrorKind::WrongBranch,
            Self::Mismatch { .. } => FkErrorKind::Mismatch,
        }
    }
}

/// Below this ratio of smallest to largest pivot (on the column-scaled Jacobian) the Newton step
/// is meaningless: the legs no longer determine the pose.
const SINGULAR_PIVOT_RATIO: f64 = 1e-10;

/// A leg shorter than this, mm, has no direction: its Jacobian row is undefined.
const MIN_LEG_LENGTH_MM: f64 = 1e-9;

impl Geometry {
    /// The pose of six joint-to-joint leg `lengths`, mm, by [`Geometry::forward`] from home;
    /// a length outside `retracted..=retracted + stroke` is refused naming its leg (a NaN
    /// one too).
    pub fn forward_lengths(&self, lengths: &PerLeg) -> Result<FkSolution, FkError> {
        let min_mm = self.retracted_length_mm();
        let max_mm = min_mm + self.stroke_mm();
        for (k, &length_mm) in lengths.iter().enumerate() {
            if !(min_mm..=max_mm).contains(&length_mm) {
                return Err(FkError::LegOutOfRange {
                    leg: k + 1,
                    length_mm,
                    min_mm,
                    max_mm,
                });
            }
        }
        self.forward(&lengths.map(|l| l - min_mm), &self.home_pose())
    }

    /// The pose whose legs have `strokes`, found by Newton's method from `start` with the
    /// default [`FkOptions`].
    pub fn forward(&self, strokes: &PerLeg, start: &Pose) -> Result<FkSolution, FkError> {
        self.forward_with(strokes, start, &FkOptions::default())
    }

    /// The pose whose legs have `strokes`, by Newton's method from `start` under `options`.
    ///
    /// Refuses (never returns a pose) when it does not converge, when the Jacobian is
    /// singular, or when it lands on a branch the mechanism cannot take: plate at or below the
    /// base, tilted past 90°, or across a singularity from home (Jacobian determinant of the
    /// other sign). Newton's method is local: warm-start from the last known pose, since from a
    /// start far away it can still reach another assembly mode that passes these checks.
    pub fn forward_with(
        &self,
        strokes: &PerLeg,
        start: &Pose,
        options: &FkOptions,
    ) -> Result<FkSolution, FkError> {
        for (k, &stroke_mm) in strokes.iter().enumerate() {
            if !stroke_mm.is_finite() {
                return Err(FkError::NonFiniteStroke {
                    leg: k + 1,
                    stroke_mm,
                });
            }
        }
        if !pose_is_finite(start) {
            return Err(FkError::NonFiniteStart(*start));
        }
        let retracted = self.retracted_length_mm();
        let target: PerLeg = strokes.map(|s| s + retracted);
        // Angle columns are scaled by the plate radius so that every column is in mm per mm of
        // joint travel; the pivot test then measures rank, not units.
        let scale = self.dimensions().platform_radius_mm;

        let mut q = Vector6::from(start.to_array());
        let mut iterations = 0;
        loop {
            let pose = Pose::from_array(q.into());
            let trig = Trig::of(&pose);
            let vectors = self.leg_vectors_with(&pose, &trig.rotation());
            let lengths: PerLeg = std::array::from_fn(|k| vectors[k].norm());
            let residual = Vector6::from_fn(|k, _| lengths[k] - target[k]);
            let residual_mm = max_abs(residual.iter().copied());
            if residual_mm <= options.tolerance_mm {
                return self.accept(pose, iterations, &target, options);
            }
            if iterations >= options.max_iterations || !residual_mm.is_finite() {
                return Err(FkError::NotConverged {
                    iterations,
                    residual_mm,
                });
            }
            if lengths.iter().any(|&l| l < MIN_LEG_LENGTH_MM) {
                return Err(FkError::SingularJacobian { iterations, pose });
            }
            let jacobian = self.scaled_jacobian(&trig, &vectors, &lengths, scale);
            let lu = jacobian.full_piv_lu();
            let pivots = lu.u().diagonal().abs();
            let (min_pivot, max_pivot) = (pivots.min(), pivots.max());
            if min_pivot.is_nan() || min_pivot <= SINGULAR_PIVOT_RATIO * max_pivot {
                return Err(FkError::SingularJacobian { iterations, pose });
            }
            let Some(step) = lu.solve(&(-residual)) else {
                return Err(FkError::SingularJacobian { iterations, pose });
            };
            for k in 3..6 {
                q[k] += step[k] / scale;
            }
            for k in 0..3 {
                q[k] += step[k];
            }
            iterations += 1;
        }
    }

    /// Wraps the angles of a converged pose, rejects non-physical branches, and re-checks the
    /// legs by IK.
    pub(super) fn accept(
        &self,
        pose: Pose,
        iterations: u32,
        target: &PerLeg,
        options: &FkOptions,
    ) -> Result<FkSolution, FkError> {
        if !pose_is_finite(&pose) {
            return Err(FkError::NotConverged {
                iterations,
                residual_mm: f64::NAN,
            });
        }
        let pose = Pose {
            roll: wrap_angle(pose.roll),
            pitch: wrap_angle(pose.pitch),
            yaw: wrap_angle(pose.yaw),
            ..pose
        };
        if pose.z <= 0.0 {
            return Err(FkError::WrongBranch {
                pose,
                reason: "plate at or below the base (z <= 0)",
            });
        }
        if pose.roll.abs() >= FRAC_PI_2 || pose.pitch.abs() >= FRAC_PI_2 {
            return Err(FkError::WrongBranch {
                pose,
                reason: "plate tilted 90° or more",
            });
        }
        // Assembly modes are separated by singular configurations, where det J = 0; the
        // mechanism cannot cross one under control, so a solution whose determinant has the
        // opposite sign to home's is another assembly mode, not where the plate is.
        let det = self.leg_length_jacobian(&pose).determinant();
        if det * self.home_jacobian_det() <= 0.0 {
            return Err(FkError::WrongBranch {
                pose,
                reason:
                    "another assembly mode (Jacobian determinant has the opposite sign to home's)",
            });
        }
        let lengths = self.leg_lengths(&pose);
        let residual_mm = max_abs(lengths.iter().zip(target).map(|(l, t)| l - t));
        if residual_mm.is_nan() || residual_mm > options.tolerance_mm {
            return Err(FkError::Mismatch { pose, residual_mm });
        }
        Ok(FkSolution {
            pose,
            iterations,
            residual_mm,
        })
    }
}
