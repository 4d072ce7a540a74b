//! control-laws: the per-leg control laws of the six-leg Stewart platform, over the model of
//! `platform-model`. Pure: no I/O, no threads, no logging; a law takes one cycle's setpoints
//! and measured lengths and gives the voltages and duties to send.
//!
//! - [`pid`]: eq. 17 with feed-forward; [`legs`]: six of them with dead-zone compensation
//!   ([`compensation`], the inverse of eq. 14) and an optional [`notch`].
//! - [`design`]: pole placement of eq. 17 on eq. 9's model; [`designed`]: the designed
//!   controller of a config.
//! - [`near_limit`]: the near-limit step servo, eq. 17 holding; [`law`]: the one a run uses.

pub mod compensation;
pub mod design;
pub mod designed;
pub mod law;
pub mod legs;
pub mod near_limit;
pub mod notch;
pub mod pid;

pub use compensation::DeadZoneCompensation;
pub use design::{closed_loop_polynomial, place_poles, ClosedLoopPoles};
pub use designed::{DesignedController, LegLimits};
pub use law::LegLaw;
pub use legs::{LegCommand, LegController, LegControllerConfig, LegSetpoint};
pub use near_limit::{NearLimitController, NearLimitParams};
pub use pid::{FeedForward, Gains, Pid, PidInput, PidParams, PidTerms};

/// A leg law's output for one cycle: the six legs' command, or why the cycle's input was refused.
pub type CycleResult = Result<LegCommand, ControlError>;

/// What went wrong in the control layer, for callers that branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A parameter or model is out of range (fix the config).
    InvalidConfig,
    /// A cycle's input (period, setpoint, measurement) is not usable.
    InvalidInput,
    /// The requested design cannot be realised with the controller structure.
    Unrealisable,
}

/// Errors of the control layer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A controller parameter is not finite or out of range.
    #[error("control parameter `{name}` = {value} is out of range")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// Dead-zone edges must straddle zero and the blend band must be non-negative.
    #[error("dead zone low {low_v} V / high {high_v} V / blend {blend_v} V is invalid")]
    InvalidDeadZone {
        /// Negative edge, V.
        low_v: f64,
        /// Positive edge, V.
        high_v: f64,
        /// Blend band half-width, V.
        blend_v: f64,
    },
    /// The control period must be positive and finite.
    #[error("control period {dt} s is not positive and finite")]
    InvalidPeriod {
        /// The period given, s.
        dt: f64,
    },
    /// A cycle input is NaN or infinite.
    #[error("control input `{name}` is not finite ({value})")]
    NonFiniteInput {
        /// Which input.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A per-leg cycle input is NaN or infinite.
    #[error("leg {leg}: control input `{name}` is not finite ({value})")]
    NonFiniteLegInput {
        /// Leg number, 1-based.
        leg: usize,
        /// Which input.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// The requested closed-loop poles cannot be placed with eq. 17.
    #[error("gain design not realisable: {reason}")]
    Unrealisable {
        /// Why.
        reason: &'static str,
    },
}

impl ControlError {
    /// The class of this error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Self::InvalidParameter { .. } | Self::InvalidDeadZone { .. } => {
                ErrorKind::InvalidConfig
            }
            Self::InvalidPeriod { .. }
            | Self::NonFiniteInput { .. }
            | Self::NonFiniteLegInput { .. } => ErrorKind::InvalidInput,
            Self::Unrealisable { .. } => ErrorKind::Unrealisable,
        }
    }
}
