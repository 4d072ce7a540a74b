//! What a run executes, decided once for the CLI and the bench: a config, what the platform is
//! asked to do ([`Motion`]) and which control law does it ([`ControllerChoice`]) become the
//! trajectory and the [`RunOptions`] that [`crate::Runner::run`] takes, checked before any
//! I/O; a followed stream's law and limits likewise ([`plan_follow`]).

mod follow;
mod link;

use std::path::PathBuf;

use thiserror::Error;

use crate::config::{Config, ConfigError, ModelSource};
#[cfg(doc)]
use crate::control::designed::DESIGNED_PEAK_SHARE;
use crate::control::designed::{full_voltage_limits, DesignedController};
use crate::control::{ControlError, FeedForward, Gains, NearLimitParams};
use crate::follow::FollowLimitError;
use crate::geometry::Geometry;
use crate::motion::{
    CsvTrajectory, LegLimits, PlannedMove, Step, Trajectory, TrajectoryError, MOVE_LIMITS,
};
use crate::pose::{Pose, Short};
use crate::run::link::{busiest_link, OperationWorstCase};
use crate::run::safety::{check_reachable, Unreachable};
use crate::run::{RunError, RunOptions};

pub use follow::{plan_follow, FollowPlan, FollowRequest};
use link::check_link_for;
pub use link::{check_link, check_link_writing, check_operation_worst_case};

/// Longest run a plan accepts, s: one hour. The loop keeps every cycle's row for the end-of-run
/// summary (about 0.3 kB a cycle), so an unbounded run would exhaust memory; live motion of
/// unbounded length is `follow`'s job.
pub const MAX_RUN_S: f64 = 3600.0;

/// The lowest leg limits a planned move may be given: 1 mm/s and 1 mm/s² (below them a move
/// across the stroke outlasts the longest run).
pub const MIN_MOVE_LIMITS: LegLimits = LegLimits {
    max_speed: 1.0,
    max_acceleration: 1.0,
};

/// The highest peak leg speed and acceleration of a planned move, as a share of what a leg does
/// at full voltage: 15/8, the quintic time scaling's peak-to-mean speed ratio. A plan peaking
/// higher asks for more than the full-voltage speed on average over its move, which no leg of
/// the plant can follow; the designed controller's share ([`DESIGNED_PEAK_SHARE`]) is below it.
pub const MAX_MOVE_PEAK_SHARE: f64 = 15.0 / 8.0;

/// The highest leg limits a planned move on `config` may be given: [`MAX_MOVE_PEAK_SHARE`] of
/// the full-voltage speed and acceleration of its actuator model (eqs. 9 and 14).
pub fn highest_move_limits(config: &Config) -> LegLimits {
    let full = full_voltage_limits(&config.actuator, &config.actuator_model());
    LegLimits {
        max_speed: MAX_MOVE_PEAK_SHARE * full.max_speed,
        max_acceleration: MAX_MOVE_PEAK_SHARE * full.max_acceleration,
    }
}

/// What the platform is asked to do, from the home pose at t = 0.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// A step from home by this offset (mm, rad in [`Pose::to_array`] order).
    Step([f64; 6]),
    /// A straight leg-limited move from home to this pose.
    MoveTo(Pose),
    /// Timed poses from a CSV file, followed as given.
    Csv(PathBuf),
}

/// Which control law runs the motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControllerChoice {
    /// `[control]`'s eq. 17 gains with the model's feed-forward; a step is a raw step.
    ConfigGains,
    /// The designed controller: pole-placement gains, a planned move even for a step, and
    /// velocity and acceleration feed-forward.
    Designed,
    /// Plain eq. 17 with these gains and no feed-forward (the paper's set-up).
    Plain(Gains),
    /// The near-limit step servo: a step stays a raw step, each leg driven at full voltage and
    /// braked onto it re-planned every cycle, the designed gains holding.
    NearLimit,
}

/// Everything a run is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRequest {
    /// The motion.
    pub motion: Motion,
    /// The control law.
    pub controller: ControllerChoice,
    /// Peak leg speed of a planned move in place of the controller's default, mm/s.
    pub max_speed: Option<f64>,
    /// Peak leg acceleration of a planned move in place of the controller's default, mm/s².
    pub max_acceleration: Option<f64>,
    /// Length of the run, s: finite, > 0 and at most [`MAX_RUN_S`].
    pub duration_s: f64,
    /// The encoders already count absolutely (after `home`).
    pub homed: bool,
}

/// The trajectory and options of a run, and what was decided on the way.
pub struct RunPlan {
    /// The motion as a trajectory.
    pub trajectory: Box<dyn Trajectory>,
    /// Gains, feed-forward, duration.
    pub options: RunOptions,
    /// The designed controller, when it was chosen.
    pub designed: Option<DesignedController>,
    /// Length of the planned move, s, when the motion is one.
    pub planned_move_s: Option<f64>,
    /// The leg limits of the planned move, when the motion is one.
    pub limits: Option<LegLimits>,
}

/// Why a run could not be planned; nothing was opened or moved.
#[derive(Debug, Error)]
pub enum PlanError {
    /// The duration is not a usable number of seconds.
    #[error("duration {0} s must be finite, > 0 and at most {MAX_RUN_S} s")]
    Duration(f64),
    /// Leg limits were given for a motion that is not a planned move.
    #[error("leg limits apply to a planned move: a move, or a step with the designed controller")]
    LimitsWithoutPlannedMove,
    /// A leg limit is not a positive number.
    #[error("leg limit `{name}` = {value} must be a positive number")]
    InvalidLimit {
        /// Which limit.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A leg limit outside what the legs can do.
    #[error(
        "leg limit `{name}` = {} is outside the {} to {} the legs can do",
        Short(*value),
        Short(*min),
        Short(*max)
    )]
    LimitOutOfRange {
        /// Which limit.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The lowest allowed ([`MIN_MOVE_LIMITS`]).
        min: f64,
        /// The highest allowed ([`highest_move_limits`]).
        max: f64,
    },
    /// The config cannot be used (geometry).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The gains or the feed-forward cannot be made from the config's model.
    #[error("control law: {0}")]
    Control(#[from] ControlError),
    /// The trajectory cannot be built.
    #[error("trajectory: {0}")]
    Trajectory(#[from] TrajectoryError),
    /// The control law cannot be made from the config.
    #[error(transparent)]
    Run(#[from] RunError),
    /// A follow limit outside what the legs can do.
    #[error(transparent)]
    FollowLimit(#[from] FollowLimitError),
    /// The trajectory leaves the workspace.
    #[error(transparent)]
    Unreachable(#[from] Unreachable),
    /// A bus operation whose every transaction on the busiest port spends all its attempts
    /// would hold the loop past the command-gap limit between two of its checks.
    #[error(
        "link.timeout_ms {timeout_ms} and link.retries {retries}: one bus operation on {} \
         ({} transactions, each up to {} attempts of {:.0} ms) can take {:.0} ms, over the \
         {limit_ms} ms command-gap limit (half of safety.serial_timeout_ms)",
        .worst.port,
        .worst.controllers,
        .worst.attempts,
        .worst.attempt_ms,
        .worst.worst_ms()
    )]
    LinkWorstCase {
        /// `[link] timeout_ms`.
        timeout_ms: u64,
        /// `[link] retries`.
        retries: u32,
        /// The operation's worst case on the busiest port.
        worst: OperationWorstCase,
        /// The command-gap limit, ms.
        limit_ms: u64,
    },
    /// The control rate asks more of the busiest link than its baud rate carries.
    #[error(
        "control.rate_hz {rate_hz} Hz is above the {limit_hz:.1} Hz that {baud} baud carries for \
         the {byte_times} byte times a cycle needs on the busiest link ({controllers} controllers)"
    )]
    LinkTooSlow {
        /// The config's rate, Hz.
        rate_hz: f64,
        /// What the link carries, Hz.
        limit_hz: f64,
        /// The link's baud rate.
        baud: u32,
        /// Byte times a cycle needs on it (acks sent while a duty frame goes out count none).
        byte_times: usize,
        /// Controllers on it.
        controllers: usize,
    },
}

/// What callers of [`PlanError`] branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum PlanErrorKind {
    /// A request or config value is unusable.
    Invalid,
    /// The motion leaves the workspace.
    Unreachable,
}

impl PlanError {
    /// The category of this error.
    pub fn kind(&self) -> PlanErrorKind {
        match self {
            Self::Unreachable(_) => PlanErrorKind::Unreachable,
            Self::Trajectory(e) if e.kind() == crate::motion::ErrorKind::Kinematics => {
                PlanErrorKind::Unreachable
            }
            _ => PlanErrorKind::Invalid,
        }
    }
}

/// The trajectory and options that carry out `request` on `config`, checked reachable over the
/// whole run at the control period.
pub fn plan(config: &Config, request: &RunRequest) -> Result<RunPlan, PlanError> {
    let duration_s = request.duration_s;
    check_run_length(duration_s)?;
    let highest = highest_move_limits(config);
    for (name, given, min, max) in [
        (
            "max_speed",
            request.max_speed,
            MIN_MOVE_LIMITS.max_speed,
            highest.max_speed,
        ),
        (
            "max_acceleration",
            request.max_acceleration,
            MIN_MOVE_LIMITS.max_acceleration,
            highest.max_acceleration,
        ),
    ] {
        if let Some(value) = given {
            if !(value.is_finite() && value > 0.0) {
                return Err(PlanError::InvalidLimit { name, value });
            }
            if !(min..=max).contains(&value) {
                return Err(PlanError::LimitOutOfRange {
                    name,
                    value,
                    min,
                    max,
                });
            }
        }
    }
    let overridden = request.max_speed.is_some() || request.max_acceleration.is_some();
    check_link_for(config, request.controller)?;
    let geometry = config.geometry()?;
    let home = geometry.home_pose();
    // The pose aimed at, or the file of poses to follow.
    let aim: Result<Pose, &PathBuf> = match &request.motion {
        Motion::Step(delta) => {
            let mut to = home.to_array();
            for (t, d) in to.iter_mut().zip(delta) {
                *t += d;
            }
            Ok(Pose::from_array(to))
        }
        Motion::MoveTo(to) => Ok(*to),
        Motion::Csv(path) => Err(path),
    };
    let planned = matches!(
        (&request.motion, request.controller),
        (Motion::MoveTo(_), _) | (Motion::Step(_), ControllerChoice::Designed)
    );
    if !planned && overridden {
        return Err(PlanError::LimitsWithoutPlannedMove);
    }

    let law = control_law(config, request.controller, duration_s)?;
    let default_limits = law.default_limits;
    let limits = LegLimits {
        max_speed: request.max_speed.unwrap_or(default_limits.max_speed),
        max_acceleration: request
            .max_acceleration
            .unwrap_or(default_limits.max_acceleration),
    };
    let designed = law.designed.map(|d| d.with_limits(limits));
    let (trajectory, planned_move_s): (Box<dyn Trajectory>, Option<f64>) = match aim {
        Err(path) => (Box::new(CsvTrajectory::from_path(path)?), None),
        Ok(to) if planned => {
            let plan = PlannedMove::plan(home, to, 0.0, limits, &|p: &Pose| geometry.strokes(p))?;
            let s = plan.move_duration();
            (Box::new(plan), Some(s))
        }
        Ok(to) => (Box::new(Step::new(home, to, 0.0)?), None),
    };
    reachable(
        config,
        &geometry,
        RunPlan {
            trajectory,
            options: law.options(duration_s, request.homed),
            designed,
            planned_move_s,
            limits: planned.then_some(limits),
        },
    )
}

/// `plan` once its trajectory is checked reachable over the whole run at the control period.
fn reachable(config: &Config, geometry: &Geometry, plan: RunPlan) -> Result<RunPlan, PlanError> {
    check_reachable(
        geometry,
        plan.trajectory.as_ref(),
        plan.options.duration_s,
        config.control_period_s(),
    )?;
    Ok(plan)
}

/// What the near-limit servo is told of `config`'s plant and loop: the model and dead zone,
/// the duty acceleration start-up sets on the boards, and as the latency from an encoder read
/// to its duty landing the wire time of a whole cycle on the busiest link (the loop reads every
/// controller, then writes every duty).
pub fn near_limit_params(config: &Config) -> NearLimitParams {
    NearLimitParams {
        model: config.actuator_model(),
        dead_zone: config.actuator.dead_zone(),
        supply_v: config.actuator.supply_v,
        duty_accel: config.control.duty_accel,
        latency_s: busiest_link(config).cycle_s,
        period_s: config.control_period_s(),
        late_reserve_s: config.control.late_reserve_ms * 1e-3,
    }
}

/// What a controller choice gives a run, whatever the motion.
struct ControlLaw {
    designed: Option<DesignedController>,
    gains: Gains,
    feed_forward: Option<FeedForward>,
    /// The limits of a planned move unless the request overrides them.
    default_limits: LegLimits,
    near_limit: Option<NearLimitParams>,
}

impl ControlLaw {
    /// The run options of this law for `duration_s`.
    fn options(&self, duration_s: f64, homed: bool) -> RunOptions {
        RunOptions {
            duration_s,
            homed,
            gains: self.gains,
            feed_forward: self.feed_forward,
            near_limit: self.near_limit,
        }
    }
}

fn control_law(
    config: &Config,
    controller: ControllerChoice,
    duration_s: f64,
) -> Result<ControlLaw, PlanError> {
    Ok(match controller {
        ControllerChoice::Designed | ControllerChoice::NearLimit => {
            let near_limit = controller == ControllerChoice::NearLimit;
            let d = DesignedController::for_config(config)?;
            ControlLaw {
                designed: Some(d),
                gains: d.gains,
                feed_forward: Some(d.feed_forward()?),
                default_limits: d.limits,
                near_limit: near_limit.then(|| near_limit_params(config)),
            }
        }
        ControllerChoice::ConfigGains => {
            let o = RunOptions::with_config_gains(config, duration_s)?;
            ControlLaw {
                designed: None,
                gains: o.gains,
                feed_forward: o.feed_forward,
                default_limits: MOVE_LIMITS,
                near_limit: None,
            }
        }
        ControllerChoice::Plain(gains) => ControlLaw {
            designed: None,
            gains,
            feed_forward: None,
            default_limits: MOVE_LIMITS,
            near_limit: None,
        },
    })
}

/// The run of a trajectory built by the caller, followed as given like a `--trajectory` file
/// (no planned move, whatever the controller), checked reachable over the whole run.
pub fn plan_trajectory(
    config: &Config,
    trajectory: Box<dyn Trajectory>,
    controller: ControllerChoice,
    duration_s: f64,
    homed: bool,
) -> Result<RunPlan, PlanError> {
    check_run_length(duration_s)?;
    check_link_for(config, controller)?;
    let geometry = config.geometry()?;
    let law = control_law(config, controller, duration_s)?;
    let options = law.options(duration_s, homed);
    reachable(
        config,
        &geometry,
        RunPlan {
            trajectory,
            options,
            designed: law.designed,
            planned_move_s: None,
            limits: None,
        },
    )
}

/// Refuses a run length that is not finite, > 0 and at most [`MAX_RUN_S`].
fn check_run_length(duration_s: f64) -> Result<(), PlanError> {
    if duration_s.is_finite() && duration_s > 0.0 && duration_s <= MAX_RUN_S {
        Ok(())
    } else {
        Err(PlanError::Duration(duration_s))
    }
}

impl RunPlan {
    /// Where the designed controller's model came from, when it was chosen.
    pub fn model_source(&self) -> Option<ModelSource> {
        self.designed.map(|d| d.model_source)
    }
}

#[cfg(test)]
mod tests;
