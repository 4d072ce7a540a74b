//! platform-ctl: kinematics, per-leg control and safety for the six-leg Stewart platform.
//!
//! The same code drives real RoboClaw controllers, `plant-emulator` on a pty, and the
//! in-memory bus of the bench; it talks to hardware only through the driver and encoder traits.

pub mod bus;
pub mod clock;
pub mod config;
pub mod control;
pub mod designed;
pub mod geometry;
pub mod homing;
pub mod kinematics;
pub mod metrics;
pub mod pose;
pub mod runner;
pub mod safety;
pub mod scenario;
pub mod summary;
pub mod telemetry;
pub mod trajectory;

pub use bus::{BusError, BusErrorKind, ClientBus, LegBus, PortsBus};
pub use clock::{Clock, WallClock};
pub use config::{Config, ConfigError, ConfigErrorKind, LegChannel, ModelSource, PortListError};
pub use designed::{DesignError, DesignErrorKind, DesignedController};
pub use geometry::{Dimensions, Geometry, GeometryError};
pub use kinematics::{
    FkError, FkErrorKind, FkOptions, FkSolution, IkError, IkErrorKind, StrokeLimit,
};
pub use metrics::{step_metrics, StepMetrics, StepSpec};
pub use pose::{PerLeg, Pose, LEGS};
pub use runner::{run, GainSource, Outcome, RunCounters, RunError, RunOptions, RunReport};
pub use safety::{check_reachable, StopKind, StopReason, Unreachable};
pub use scenario::TrajectorySpec;
pub use summary::Summary;
pub use telemetry::{TelemetryReader, TelemetryRow, TelemetryWriter};
pub use trajectory::{CsvTrajectory, LegLimits, LegMotion, PlannedMove, Ramp, Step, Trajectory};
