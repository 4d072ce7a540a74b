//! platform-ctl: per-leg control, motion planning and the safe run loop of the six-leg Stewart
//! platform, over the platform model of `platform-model`.
//!
//! The same code drives real RoboClaw controllers, `plant-emulator` on a pty, and the
//! in-memory bus of the bench; it talks to hardware only through the driver and encoder traits.
//!
//! - [`control`]: the control-laws crate (eq. 17 PID per leg, dead-zone compensation, gain
//!   design, the designed controller, the near-limit servo), re-exported.
//! - [`motion`]: trajectories (step, ramp, sine, CSV, planned move) and what a run is asked for.
//! - [`follow`]: following a live pose stream (parsing, workspace, jerk-limited motion).
//! - [`plan`](mod@plan): what a run executes, from the config, the motion and the controller choice.
//! - [`run`](mod@run): the loop, the buses, safety, telemetry, summary, metrics and homing.

pub mod follow;
pub mod motion;
pub mod plan;
pub mod run;

// The platform's description and kinematics are the model crate's; re-exported so a user of
// platform-ctl needs one import path.
pub use platform_model::{config, geometry, kinematics, pose};
// The control laws are a crate of their own; re-exported under the path their users know.
pub use control_laws as control;

pub use control::designed::DesignedController;
pub use motion::{CsvTrajectory, LegLimits, LegMotion, PlannedMove, Ramp, Sine, Step, Trajectory};
pub use plan::{
    plan, plan_trajectory, ControllerChoice, Motion, PlanError, PlanErrorKind, RunPlan, RunRequest,
};
pub use platform_model::{
    Config, ConfigError, ConfigErrorKind, Dimensions, FkError, FkErrorKind, FkOptions, FkSolution,
    Geometry, GeometryError, IkError, IkErrorKind, LegChannel, ModelSource, PerLeg, PortListError,
    Pose, StrokeLimit, LEGS,
};
pub use run::metrics::{step_metrics, StepMetrics, StepSpec};
pub use run::safety::{check_reachable, StopKind, StopReason, Unreachable};
pub use run::summary::Summary;
pub use run::telemetry::{TelemetryReader, TelemetryRow, TelemetryWriter};
pub use run::{
    BusError, BusErrorKind, ClientBus, Clock, CyclicBus, HardwareLifecycle, LegBus, Outcome,
    PortsBus, RunCounters, RunError, RunOptions, RunReport, Runner, WallClock,
};
