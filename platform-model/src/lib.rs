//! platform-model: the one home of the Stewart platform's description and of the seed paper's
//! model. Pure: no I/O but reading the config file, no logging, no threads.
//!
//! - [`config`]: the schema of `config/platform.toml`, validated once, errors naming the key.
//! - [`geometry`] (eqs. 1-4), [`pose`], [`kinematics`] (IK eqs. 5-7, FK, Jacobian).
//! - [`calibration`] (eq. 8), [`actuator`] (eqs. 9, 15, 16), [`deadzone`] (eq. 14),
//!   [`duty`] (duty ↔ volts), [`duty_ramp`] (the board's duty ramp), [`channel`] (M1/M2 of a
//!   controller), [`bisect`] (the root finder).

pub mod actuator;
pub mod bisect;
pub mod calibration;
pub mod channel;
pub mod config;
pub mod deadzone;
pub mod duty;
pub mod duty_ramp;
pub mod geometry;
pub mod kinematics;
pub mod pose;

pub use actuator::{ActuatorModel, StrokeTransferFunction};
pub use bisect::{bisect, try_bisect, Bracket};
pub use calibration::{
    Calibration, CalibrationError, CalibrationErrorKind, CalibrationFit, EQ8_MM_PER_COUNT,
    EQ8_OFFSET_MM,
};
pub use channel::Channel;
pub use config::{
    parse_firmware, ActuatorConfig, Config, ConfigError, ConfigErrorKind, ControlConfig,
    ControllerConfig, EmulatorSettings, GeometryConfig, LegChannel, LinkConfig, ModelSource,
    NoiseConfig, PlantConfig, PortListError, RippleConfig, SafetyConfig, DEFAULT_DUTY_ACCEL,
    DEFAULT_FIRMWARE,
};
pub use deadzone::DeadZone;
pub use duty::{duty_to_volts, saturate, volts_to_duty, DUTY_FULL_SCALE};
pub use geometry::{Dimensions, Geometry, GeometryError};
pub use kinematics::{
    FkError, FkErrorKind, FkOptions, FkSolution, IkError, IkErrorKind, StrokeLimit,
};
pub use pose::{PerLeg, Pose, PoseError, LEGS, MAX_ANGLE_RAD, POSE_COMPONENTS};
