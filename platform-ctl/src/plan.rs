//! What a run executes, decided once for the CLI and the bench: a config, what the platform is
//! asked to do ([`Motion`]) and which control law does it ([`ControllerChoice`]) become the
//! trajectory and the [`RunOptions`] that [`crate::run()`] takes, checked before any I/O.

use std::path::PathBuf;

use thiserror::Error;

use crate::config::{Config, ConfigError, ModelSource};
#[cfg(doc)]
use crate::control::designed::DESIGNED_PEAK_SHARE;
use crate::control::designed::{full_voltage_limits, DesignedController};
use crate::control::{ControlError, FeedForward, Gains, NearLimitParams};
use crate::motion::{
    CsvTrajectory, LegLimits, PlannedMove, Step, Trajectory, TrajectoryError, MOVE_LIMITS,
};
use crate::pose::{Pose, Short};
use crate::run::link::{
    busiest_link, busiest_link_with, operation_worst_case, OperationWorstCase,
    RAMPED_WRITE_COMMAND, WRITE_COMMAND,
};
use crate::run::safety::{check_reachable, Unreachable};
use crate::run::{RunError, RunOptions};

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
    check_reachable(
        &geometry,
        trajectory.as_ref(),
        duration_s,
        config.control_period_s(),
    )?;
    Ok(RunPlan {
        trajectory,
        options: law.options(duration_s, request.homed),
        designed,
        planned_move_s,
        limits: planned.then_some(limits),
    })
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
    check_reachable(
        &geometry,
        trajectory.as_ref(),
        duration_s,
        config.control_period_s(),
    )?;
    Ok(RunPlan {
        trajectory,
        options: law.options(duration_s, homed),
        designed: law.designed,
        planned_move_s: None,
        limits: None,
    })
}

/// Refuses a run length that is not finite, > 0 and at most [`MAX_RUN_S`].
fn check_run_length(duration_s: f64) -> Result<(), PlanError> {
    if duration_s.is_finite() && duration_s > 0.0 && duration_s <= MAX_RUN_S {
        Ok(())
    } else {
        Err(PlanError::Duration(duration_s))
    }
}

/// Refuses a control rate whose cycle bytes take longer than a period on the busiest link.
pub fn check_link(config: &Config) -> Result<(), PlanError> {
    check_link_writing(config, false)
}

/// [`check_link_writing`] for the cycle `controller` runs: near-limit's may write cmd 54.
fn check_link_for(config: &Config, controller: ControllerChoice) -> Result<(), PlanError> {
    check_link_writing(config, controller == ControllerChoice::NearLimit)
}

/// As [`check_link`], for a cycle whose duty writes may all carry their own duty
/// accelerations (`ramped`: cmd 54, as `--gains near-limit` brakes).
pub fn check_link_writing(config: &Config, ramped: bool) -> Result<(), PlanError> {
    check_operation_worst_case(config)?;
    let write = if ramped {
        RAMPED_WRITE_COMMAND
    } else {
        WRITE_COMMAND
    };
    let limit = busiest_link_with(config, write);
    if config.control.rate_hz > limit.rate_hz {
        return Err(PlanError::LinkTooSlow {
            rate_hz: config.control.rate_hz,
            limit_hz: limit.rate_hz,
            baud: limit.baud,
            byte_times: limit.byte_times(),
            controllers: limit.controllers,
        });
    }
    Ok(())
}

/// Refuses link settings with which one bus operation could outlast the command-gap limit
/// ([`operation_worst_case`]): the loop checks for a stop, a signal or a gap between
/// operations, so it then notices a gap at most that much late, still before the controllers'
/// own serial timeout.
pub fn check_operation_worst_case(config: &Config) -> Result<(), PlanError> {
    let worst = operation_worst_case(config);
    let limit_ms = config.safety.command_gap_ms();
    if worst.worst_ms() > limit_ms as f64 {
        return Err(PlanError::LinkWorstCase {
            timeout_ms: config.link.timeout_ms,
            retries: config.link.retries,
            worst,
            limit_ms,
        });
    }
    Ok(())
}

impl RunPlan {
    /// Where the designed controller's model came from, when it was chosen.
    pub fn model_source(&self) -> Option<ModelSource> {
        self.designed.map(|d| d.model_source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

    fn shipped() -> Config {
        Config::load(SHIPPED).unwrap()
    }

    fn request(motion: Motion, controller: ControllerChoice) -> RunRequest {
        RunRequest {
            motion,
            controller,
            max_speed: None,
            max_acceleration: None,
            duration_s: 10.0,
            homed: false,
        }
    }

    fn dz(mm: f64) -> Motion {
        Motion::Step([0.0, 0.0, mm, 0.0, 0.0, 0.0])
    }

    #[test]
    fn a_designed_step_is_a_planned_move_with_both_feed_forward_terms() {
        let config = shipped();
        let home = config.geometry().unwrap().home_pose();
        let plan = plan(&config, &request(dz(50.0), ControllerChoice::Designed)).unwrap();
        let t = plan.trajectory.as_ref();
        assert_eq!(t.pose_at(0.0), home);
        assert_eq!(t.pose_at(t.duration()).z, home.z + 50.0);
        let move_s = plan.planned_move_s.unwrap();
        assert!(move_s > 0.5 && move_s < 1.5, "{move_s}");
        let motion = t.leg_motion_at(move_s / 4.0).unwrap();
        assert!(motion.acceleration.iter().all(|a| a.abs() > 1.0));
        let designed = plan.designed.unwrap();
        assert_eq!(plan.options.gains, designed.gains);
        assert_eq!(plan.limits, Some(designed.limits));
        assert_eq!(plan.options.duration_s, 10.0);
        assert!(!plan.options.homed);
        // u_ff = (a·v + acc)/k2: both the velocity and the acceleration terms are there.
        let ff = plan.options.feed_forward.unwrap();
        let m = config.actuator_model();
        assert!((ff.voltage(1.0, 0.0) - m.a / m.k2).abs() < 1e-12);
        assert!((ff.voltage(0.0, 1.0) - 1.0 / m.k2).abs() < 1e-12);
    }

    #[test]
    fn config_gains_keep_a_raw_step_and_plain_gains_have_no_feed_forward() {
        let config = shipped();
        let raw = plan(&config, &request(dz(50.0), ControllerChoice::ConfigGains)).unwrap();
        assert!(raw.planned_move_s.is_none() && raw.designed.is_none());
        assert_eq!(raw.trajectory.pose_at(0.0).z, raw.trajectory.pose_at(5.0).z);
        assert_eq!(raw.options.gains.kp, config.control.kp);
        assert!(raw.options.feed_forward.is_some());
        let gains = Gains {
            kp: 1.0,
            ki: 0.1,
            kd: 0.01,
        };
        let plain = plan(&config, &request(dz(50.0), ControllerChoice::Plain(gains))).unwrap();
        assert_eq!(plain.options.gains, gains);
        assert!(plain.options.feed_forward.is_none());
    }

    #[test]
    fn a_move_starts_at_home_arrives_at_its_target_and_keeps_the_default_limits() {
        let config = shipped();
        let home = config.geometry().unwrap().home_pose();
        let to = Pose::new(10.0, 0.0, 360.0, 0.0, 0.0, 0.05);
        let plan = plan(
            &config,
            &request(Motion::MoveTo(to), ControllerChoice::ConfigGains),
        )
        .unwrap();
        let t = plan.trajectory.as_ref();
        assert_eq!(t.pose_at(0.0), home);
        assert_eq!(t.pose_at(t.duration() + 1.0), to);
        assert!(plan.planned_move_s.unwrap() > 0.0);
        assert_eq!(plan.limits, Some(MOVE_LIMITS));
    }

    #[test]
    fn an_unreachable_target_is_refused_as_unreachable() {
        for controller in [ControllerChoice::Designed, ControllerChoice::ConfigGains] {
            let err = plan(&shipped(), &request(dz(500.0), controller))
                .err()
                .expect("refused");
            assert_eq!(err.kind(), PlanErrorKind::Unreachable, "{err}");
        }
    }

    #[test]
    fn a_duration_that_is_not_finite_positive_and_bounded_is_refused() {
        for d in [f64::INFINITY, f64::NAN, 0.0, -1.0, 1e9, MAX_RUN_S + 1.0] {
            let mut r = request(dz(50.0), ControllerChoice::Designed);
            r.duration_s = d;
            let err = plan(&shipped(), &r).err().expect("refused");
            assert!(matches!(err, PlanError::Duration(_)), "{d}: {err}");
        }
        let mut r = request(dz(50.0), ControllerChoice::Designed);
        r.duration_s = MAX_RUN_S;
        assert!(plan(&shipped(), &r).is_ok());
    }

    #[test]
    fn leg_limits_apply_only_to_a_planned_move_and_must_be_positive() {
        let mut r = request(dz(50.0), ControllerChoice::ConfigGains);
        r.max_speed = Some(20.0);
        let err = plan(&shipped(), &r).err().expect("refused");
        assert!(matches!(err, PlanError::LimitsWithoutPlannedMove), "{err}");
        let mut r = request(dz(50.0), ControllerChoice::Designed);
        r.max_acceleration = Some(f64::NAN);
        let err = plan(&shipped(), &r).err().expect("refused");
        assert!(matches!(err, PlanError::InvalidLimit { .. }), "{err}");
        // One limit given keeps the designed default for the other.
        let mut r = request(dz(50.0), ControllerChoice::Designed);
        r.max_speed = Some(10.0);
        let slow = plan(&shipped(), &r).unwrap();
        let default = plan(&shipped(), &request(dz(50.0), ControllerChoice::Designed)).unwrap();
        let (l, d) = (slow.limits.unwrap(), default.limits.unwrap());
        assert_eq!(l.max_speed, 10.0);
        assert_eq!(l.max_acceleration, d.max_acceleration);
        assert!(slow.planned_move_s.unwrap() > 2.0 * default.planned_move_s.unwrap());
    }

    #[test]
    fn a_rate_above_what_the_shared_link_carries_is_refused_naming_both_numbers() {
        let text = std::fs::read_to_string(SHIPPED).unwrap().replacen(
            "rate_hz = 100.0",
            "rate_hz = 1000000.0",
            1,
        );
        let config = Config::from_toml_str(&text).unwrap();
        let err = plan(&config, &request(dz(50.0), ControllerChoice::Designed))
            .err()
            .expect("refused");
        let PlanError::LinkTooSlow {
            limit_hz,
            byte_times,
            ..
        } = err
        else {
            panic!("{err}");
        };
        // 3 × (cmd 78: 2 + 10 bytes, cmd 34: 8 + 1) = 63 bytes, of which the first two acks
        // travel while the next duty frame goes out: 61 byte times = 5.30 ms at 115200 baud.
        assert_eq!(byte_times, 61);
        assert!((limit_hz - 188.85).abs() < 0.01, "{limit_hz}");
        let text = err.to_string();
        assert!(text.contains("1000000") && text.contains("188.9"), "{text}");
        // One write at a time, every byte costs its own time.
        let mut sequential = config.clone();
        sequential.link.pipelined_writes = false;
        let err = check_link(&sequential).expect_err("refused");
        assert!(err.to_string().contains("182.9"), "{err}");
        // Near-limit's braking cycles may carry cmd 54 (16 bytes) to every controller: 85 byte
        // times, 7.38 ms, so 150 Hz fits the designed cycle but not near-limit's.
        let mut at_150 = shipped();
        at_150.control.rate_hz = 150.0;
        assert!(check_link(&at_150).is_ok());
        let err = check_link_writing(&at_150, true).expect_err("refused");
        let PlanError::LinkTooSlow { byte_times, .. } = err else {
            panic!("{err}");
        };
        assert_eq!(byte_times, 85);
        let near_limit = plan(&at_150, &request(dz(50.0), ControllerChoice::NearLimit));
        assert!(matches!(near_limit, Err(PlanError::LinkTooSlow { .. })));
        assert!(plan(&at_150, &request(dz(50.0), ControllerChoice::Designed)).is_ok());
        // One controller per port carries three times the rate.
        let mut config = config;
        config.set_ports("/dev/a,/dev/b,/dev/c").unwrap();
        config.control.rate_hz = 500.0;
        assert!(check_link(&config).is_ok());
    }

    #[test]
    fn a_given_trajectory_keeps_its_shape_with_each_controllers_gains_and_feed_forward() {
        let config = shipped();
        let home = config.geometry().unwrap().home_pose();
        let sine = || Box::new(crate::motion::Sine::new(home, 2, 5.0, 1.0, 2, 0.5).unwrap());
        let designed =
            plan_trajectory(&config, sine(), ControllerChoice::Designed, 3.0, false).unwrap();
        // Followed as given: no planned move even with the designed controller.
        assert!(designed.planned_move_s.is_none() && designed.limits.is_none());
        assert_eq!(designed.trajectory.pose_at(1.25).z, home.z + 5.0);
        let d = designed.designed.unwrap();
        assert_eq!(designed.options.gains, d.gains);
        assert!(designed.options.feed_forward.is_some());
        let config_gains =
            plan_trajectory(&config, sine(), ControllerChoice::ConfigGains, 3.0, false).unwrap();
        assert_eq!(config_gains.options.gains.kp, config.control.kp);
        assert!(config_gains.options.feed_forward.is_some());
        let gains = Gains {
            kp: 1.0,
            ki: 0.1,
            kd: 0.01,
        };
        let plain =
            plan_trajectory(&config, sine(), ControllerChoice::Plain(gains), 3.0, false).unwrap();
        assert_eq!(plain.options.gains, gains);
        assert!(plain.options.feed_forward.is_none());
        // A sine out of the legs' stroke is refused before any I/O, as a step is.
        let far = Box::new(crate::motion::Sine::new(home, 2, 500.0, 1.0, 2, 0.0).unwrap());
        let err = plan_trajectory(&config, far, ControllerChoice::Designed, 3.0, false)
            .err()
            .expect("refused");
        assert_eq!(err.kind(), PlanErrorKind::Unreachable, "{err}");
        let err = plan_trajectory(&config, sine(), ControllerChoice::Designed, 0.0, false)
            .err()
            .expect("refused");
        assert!(matches!(err, PlanError::Duration(_)), "{err}");
    }

    #[test]
    fn the_shipped_link_keeps_a_bus_operations_worst_case_inside_the_command_gap() {
        let config = shipped();
        let worst = operation_worst_case(&config);
        assert_eq!(worst.controllers, 3);
        assert_eq!(worst.attempts, 2);
        assert_eq!(worst.attempt_ms, 22.0);
        assert_eq!(worst.worst_ms(), 132.0);
        check_operation_worst_case(&config).unwrap();
        check_link(&config).unwrap();
    }

    #[test]
    fn an_operation_that_could_outlast_the_command_gap_is_refused_on_a_shared_port_only() {
        let mut config = shipped();
        config.link.timeout_ms = 40;
        match check_link(&config).unwrap_err() {
            PlanError::LinkWorstCase {
                worst, limit_ms, ..
            } => {
                assert_eq!((worst.controllers, worst.attempts, limit_ms), (3, 2, 150));
                assert_eq!(worst.worst_ms(), 252.0);
            }
            other => panic!("expected LinkWorstCase, got {other}"),
        }
        // One port per controller: 1 transaction x 2 attempts x 42 ms = 84 ms.
        config.set_ports("/dev/a,/dev/b,/dev/c").unwrap();
        let worst = operation_worst_case(&config);
        assert_eq!((worst.controllers, worst.worst_ms()), (1, 84.0));
        check_operation_worst_case(&config).unwrap();
        // Back on one port: 23 ms gives 3 x 2 x 25 = 150 ms, at the limit; 24 ms is over.
        config.set_ports("/dev/a").unwrap();
        config.link.timeout_ms = 23;
        check_operation_worst_case(&config).unwrap();
        config.link.timeout_ms = 24;
        assert!(check_operation_worst_case(&config).is_err());
        // The limit is half the serial timeout.
        config.safety.serial_timeout_ms = 400;
        check_operation_worst_case(&config).unwrap();
    }

    #[test]
    fn a_missing_csv_is_a_trajectory_error() {
        let err = plan(
            &shipped(),
            &request(
                Motion::Csv("/nonexistent/t.csv".into()),
                ControllerChoice::ConfigGains,
            ),
        )
        .err()
        .expect("refused");
        assert!(matches!(err, PlanError::Trajectory(_)), "{err}");
    }

    #[test]
    fn leg_limits_beyond_what_the_legs_can_do_are_refused_naming_the_limit_and_range() {
        let config = shipped();
        let highest = highest_move_limits(&config);
        let designed = DesignedController::for_config(&config).unwrap().limits;
        // The designed controller's own peaks are within the range.
        assert!(designed.max_speed < highest.max_speed);
        assert!(designed.max_acceleration < highest.max_acceleration);
        for (k, name) in ["max_speed", "max_acceleration"].into_iter().enumerate() {
            let high = [highest.max_speed, highest.max_acceleration][k];
            for value in [1e308, 1e12, 1e6, high * (1.0 + 1e-12), 0.999, 1e-300] {
                let mut r = request(dz(50.0), ControllerChoice::Designed);
                *[&mut r.max_speed, &mut r.max_acceleration][k] = Some(value);
                let err = plan(&config, &r).err().expect("refused");
                let PlanError::LimitOutOfRange {
                    name: named,
                    min,
                    max,
                    ..
                } = err
                else {
                    panic!("{value}: {err}");
                };
                assert_eq!((named, min, max), (name, 1.0, high), "{value}");
            }
            for value in [1.0, high] {
                let mut r = request(dz(50.0), ControllerChoice::Designed);
                *[&mut r.max_speed, &mut r.max_acceleration][k] = Some(value);
                assert!(plan(&config, &r).is_ok(), "{name} {value}");
            }
        }
        let mut r = request(dz(50.0), ControllerChoice::Designed);
        r.max_speed = Some(1e308);
        let text = plan(&config, &r).err().expect("refused").to_string();
        assert!(
            text.starts_with("leg limit `max_speed` = 1e308 is outside the 1 to 1"),
            "{text}"
        );
    }

    #[test]
    fn a_trajectory_below_the_base_is_refused_before_any_io() {
        // The plate mirrored through the base plane has the same leg lengths as home.
        let dir = std::env::temp_dir().join(format!("plan-below-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("below.csv");
        std::fs::write(
            &path,
            "t,x,y,z,roll,pitch,yaw\n0,0,0,-350,0,0,0\n1,0,0,-350,0,0,0\n",
        )
        .unwrap();
        let err = plan(
            &shipped(),
            &request(Motion::Csv(path), ControllerChoice::ConfigGains),
        )
        .err()
        .expect("refused");
        assert!(matches!(err, PlanError::Trajectory(_)), "{err}");
        assert!(err.to_string().contains("line 2"), "{err}");
        assert!(err.to_string().contains("below the base"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
