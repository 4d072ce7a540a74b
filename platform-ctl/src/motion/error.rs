//! Errors building a trajectory, and the parameter checks that raise them.

use std::io;

use super::CSV_HEADER;
use crate::pose::{Pose, PoseError};

/// What went wrong building a trajectory, for callers that branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A parameter (time, limit, pose) is out of range.
    InvalidParameter,
    /// The trajectory file could not be read.
    Io,
    /// The trajectory file's content is malformed.
    Format,
    /// The inverse kinematics failed somewhere along the path.
    Kinematics,
}

/// Errors building a trajectory.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// A parameter is not finite or out of range.
    #[error("trajectory parameter `{name}` = {value} is out of range")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// The file could not be opened or read.
    #[error("reading trajectory: {0}")]
    Io(#[from] io::Error),
    /// The header is not `t,x,y,z,roll,pitch,yaw`.
    #[error("line 1: trajectory header must be `{}`, found `{found}`", CSV_HEADER.join(","))]
    Header {
        /// The header found.
        found: String,
    },
    /// A row could not be read (wrong field count, bad UTF-8, ...).
    #[error("line {line}: {message}")]
    Row {
        /// 1-based line number.
        line: u64,
        /// What the CSV reader reported.
        message: String,
    },
    /// A field is not a finite number.
    #[error("line {line}: `{column}` = `{value}` is not a finite number")]
    Field {
        /// 1-based line number.
        line: u64,
        /// Column name.
        column: &'static str,
        /// The text found.
        value: String,
    },
    /// A row's pose is one no plate can have (an angle beyond ±180°, at or below the base).
    #[error("line {line}: {source}")]
    Pose {
        /// 1-based line number.
        line: u64,
        /// What is wrong with the pose.
        source: PoseError,
    },
    /// Times must increase strictly from row to row.
    #[error("line {line}: time {t} s does not come after the previous row's {previous} s")]
    NotTimeOrdered {
        /// 1-based line number.
        line: u64,
        /// This row's time, s.
        t: f64,
        /// The previous row's time, s.
        previous: f64,
    },
    /// The file has a header but no rows.
    #[error("trajectory file has no rows")]
    Empty,
    /// The inverse kinematics failed at a point of the planned path.
    #[error("inverse kinematics failed at {fraction:.4} of the path: {source}")]
    Kinematics {
        /// Path parameter s in [0, 1] where it failed.
        fraction: f64,
        /// The kinematics error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl TrajectoryError {
    /// The class of this error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Self::InvalidParameter { .. } => ErrorKind::InvalidParameter,
            Self::Io(_) => ErrorKind::Io,
            Self::Header { .. }
            | Self::Row { .. }
            | Self::Field { .. }
            | Self::Pose { .. }
            | Self::NotTimeOrdered { .. }
            | Self::Empty => ErrorKind::Format,
            Self::Kinematics { .. } => ErrorKind::Kinematics,
        }
    }
}

pub(super) fn check(name: &'static str, value: f64, ok: bool) -> Result<(), TrajectoryError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(TrajectoryError::InvalidParameter { name, value })
    }
}

pub(super) fn check_pose(name: &'static str, pose: &Pose) -> Result<(), TrajectoryError> {
    match pose.to_array().into_iter().find(|v| !v.is_finite()) {
        Some(value) => Err(TrajectoryError::InvalidParameter { name, value }),
        None => Ok(()),
    }
}
