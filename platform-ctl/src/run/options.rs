//! How a run is carried out ([`RunOptions`]) and why one could not start ([`RunError`]).

use thiserror::Error;

use crate::config::Config;
use crate::control::{ControlError, FeedForward, Gains, NearLimitParams};
use crate::run::bus::BusError;
use crate::run::safety::Unreachable;

/// How a run is carried out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOptions {
    /// Length of the run, s (cycles run while `t < duration_s`).
    pub duration_s: f64,
    /// The encoders already count absolutely: do not set them to the home count at start.
    pub homed: bool,
    /// Eq. 17 gains.
    pub gains: Gains,
    /// Feed-forward from the trajectory's leg velocities, or `None` for pure feedback.
    pub feed_forward: Option<FeedForward>,
    /// The near-limit step servo over eq. 17, or `None` for eq. 17 alone.
    pub near_limit: Option<NearLimitParams>,
}

impl RunOptions {
    /// Options for a run of `duration_s` with the config's `[control]` gains, feed-forward from
    /// the config's actuator model ([`Config::actuator_model`]), and the encoders set at start.
    pub fn with_config_gains(config: &Config, duration_s: f64) -> Result<Self, RunError> {
        Ok(Self {
            duration_s,
            homed: false,
            gains: Gains {
                kp: config.control.kp,
                ki: config.control.ki,
                kd: config.control.kd,
            },
            feed_forward: Some(FeedForward::of(&config.actuator_model())?),
            near_limit: None,
        })
    }
}

/// Why a run could not start; nothing moved.
#[derive(Debug, Error)]
pub enum RunError {
    /// The trajectory leaves the workspace.
    #[error(transparent)]
    Unreachable(#[from] Unreachable),
    /// The controller settings are invalid.
    #[error("control settings: {0}")]
    Control(#[from] ControlError),
    /// The config cannot be used (geometry, calibration).
    #[error("config: {0}")]
    Config(String),
    /// The run's own options are invalid.
    #[error("run option `{name}` = {value} is out of range")]
    InvalidOption {
        /// Option name.
        name: &'static str,
        /// Value given.
        value: f64,
    },
    /// Start-up on the bus failed (serial timeout or encoder set); the motors were stopped.
    #[error("start-up: {0}")]
    Bus(#[from] BusError),
    /// The telemetry header could not be written.
    #[error("telemetry: {0}")]
    Telemetry(#[from] crate::run::telemetry::TelemetryError),
}

/// What callers of [`RunError`] branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum RunErrorKind {
    /// The trajectory is outside the workspace.
    Unreachable,
    /// A setting is invalid.
    Invalid,
    /// The bus failed before motion.
    Bus,
    /// Telemetry failed before motion.
    Telemetry,
}

impl RunError {
    /// The category of this error.
    pub fn kind(&self) -> RunErrorKind {
        match self {
            Self::Unreachable(_) => RunErrorKind::Unreachable,
            Self::Control(_) | Self::Config(_) | Self::InvalidOption { .. } => {
                RunErrorKind::Invalid
            }
            Self::Bus(_) => RunErrorKind::Bus,
            Self::Telemetry(_) => RunErrorKind::Telemetry,
        }
    }
}
