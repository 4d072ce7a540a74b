//! Desired plate motion over time: steps, ramps, sines, recorded CSV paths and leg-limited moves
//! (what a run is asked for becomes one of these in [`crate::plan`](mod@crate::plan)).
//!
//! A trajectory gives the pose at any time; `duration` is when it reaches its final pose, after
//! which it holds that pose. Where a trajectory knows them it also gives the pose velocity and
//! the setpoint leg velocities and accelerations (for feed-forward); otherwise the loop can
//! differentiate the IK of `pose_at` numerically.

mod csv;
mod error;
mod planned;
mod shapes;
#[cfg(test)]
mod tests;

use crate::pose::{PerLeg, Pose};

pub use self::csv::{CsvTrajectory, CSV_HEADER};
pub use error::{ErrorKind, TrajectoryError};
pub use planned::{
    LegLimits, PlannedMove, MOVE_LIMITS, MOVE_MAX_ACCELERATION_MM_S2, MOVE_MAX_SPEED_MM_S,
    PLAN_PATH_SAMPLES, PLAN_TIME_SAMPLES,
};
pub use shapes::{lerp_pose, Ramp, Sine, Step};

/// Setpoint leg velocities and accelerations at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegMotion {
    /// Leg velocities, mm/s.
    pub velocity: PerLeg,
    /// Leg accelerations, mm/s².
    pub acceleration: PerLeg,
}

/// A desired plate motion.
pub trait Trajectory {
    /// The desired pose at time `t` (s from the start of the run).
    fn pose_at(&self, t: f64) -> Pose;
    /// Time at which the final pose is reached, s; after it the pose is held.
    fn duration(&self) -> f64;
    /// Pose velocity (mm/s, rad/s in [`Pose::to_array`] order) where the trajectory knows it.
    fn pose_velocity_at(&self, _t: f64) -> Option<[f64; 6]> {
        None
    }
    /// Setpoint leg velocities and accelerations where the trajectory knows them.
    fn leg_motion_at(&self, _t: f64) -> Option<LegMotion> {
        None
    }
}
