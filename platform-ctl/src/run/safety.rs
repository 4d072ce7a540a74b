//! Why a run stops early (docs/architecture.md, "Safety"), the monitor of the rules the loop
//! checks each cycle, and the reachability check made before any motion.

use std::time::Duration;

use thiserror::Error;

use crate::config::Config;
use crate::control::ControlError;
use crate::geometry::Geometry;
use crate::kinematics::IkError;
use crate::motion::Trajectory;
use crate::run::bus::BusError;
use crate::run::telemetry::TelemetryError;

/// Samples per control period when the whole trajectory is checked before motion.
pub const REACH_SAMPLES_PER_PERIOD: u32 = 4;

/// What callers branch on when a run stopped (named in snake case in the summary file).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum StopKind {
    /// The operator asked to stop (Ctrl-C).
    Interrupted,
    /// Too many failed cycles in a row: the link is dead.
    Link,
    /// Too many missed deadlines in a row.
    Deadline,
    /// A leg setpoint or measurement left its stroke.
    Stroke,
    /// The controller rejected its input.
    Control,
    /// Telemetry could not be written.
    Telemetry,
}

/// Why a run stopped before the end of its trajectory; the motors were sent duty 0.
#[derive(Debug, Error)]
pub enum StopReason {
    /// The stop flag was raised (Ctrl-C).
    #[error("interrupted")]
    Interrupted,
    /// `count` cycles in a row failed; `last` is the failure of the last one.
    #[error("{count} failed cycles in a row, last: {last}")]
    FailedCycles {
        /// Failed cycles in the streak.
        count: u32,
        /// The last cycle's failure.
        last: BusError,
    },
    /// `count` cycles in a row took more than two periods: the loop ran at under half its rate.
    #[error("{count} cycles in a row took more than two control periods")]
    MissedDeadlines {
        /// Overruns in the streak.
        count: u32,
    },
    /// So long without a duty command that the armed serial timeout came within reach.
    #[error(
        "{gap_ms:.1} ms without a duty command, over the {limit_ms:.0} ms limit \
         (half the armed serial timeout)"
    )]
    CommandGap {
        /// Time since the last acknowledged duty command, ms.
        gap_ms: f64,
        /// The limit, ms.
        limit_ms: f64,
    },
    /// A setpoint asked a leg to leave its stroke.
    #[error("setpoint out of stroke at t = {time_s:.3} s: {source}")]
    SetpointOutOfStroke {
        /// Time of the cycle, s.
        time_s: f64,
        /// The leg and limit.
        source: IkError,
    },
    /// A leg was measured outside its stroke.
    #[error("measurement out of stroke at t = {time_s:.3} s: {source}")]
    MeasurementOutOfStroke {
        /// Time of the cycle, s.
        time_s: f64,
        /// The leg and limit.
        source: IkError,
    },
    /// The controller rejected a cycle's input.
    #[error("control: {0}")]
    Control(#[from] ControlError),
    /// A telemetry row could not be written.
    #[error("telemetry: {0}")]
    Telemetry(#[from] TelemetryError),
}

impl StopReason {
    /// The category of this stop.
    pub fn kind(&self) -> StopKind {
        match self {
            Self::Interrupted => StopKind::Interrupted,
            Self::FailedCycles { .. } => StopKind::Link,
            Self::MissedDeadlines { .. } | Self::CommandGap { .. } => StopKind::Deadline,
            Self::SetpointOutOfStroke { .. } | Self::MeasurementOutOfStroke { .. } => {
                StopKind::Stroke
            }
            Self::Control(_) => StopKind::Control,
            Self::Telemetry(_) => StopKind::Telemetry,
        }
    }
}

/// The safety rules checked every cycle: a streak of failed cycles, a streak of cycles that
/// took more than two periods, and the gap since the last acknowledged duty command.
#[derive(Debug, Clone)]
pub struct SafetyMonitor {
    max_failed: u32,
    max_slow: u32,
    /// Longest time allowed between two acknowledged duty commands, s.
    max_command_gap_s: f64,
    period_s: f64,
    failed_streak: u32,
    slow_streak: u32,
    /// When the last duty command was acknowledged: a gap that nears the armed serial timeout
    /// stops the run before the controllers stop on their own.
    last_command: Option<Duration>,
}

impl SafetyMonitor {
    /// The limits of `config`'s `[safety]` at its control period.
    pub fn new(config: &Config) -> Self {
        Self {
            max_failed: config.safety.max_failed_cycles,
            max_slow: config.safety.max_missed_deadlines,
            max_command_gap_s: config.safety.command_gap_ms() as f64 / 1e3,
            period_s: config.control_period_s(),
            failed_streak: 0,
            slow_streak: 0,
            last_command: None,
        }
    }

    /// Notes that a duty command was acknowledged at `at`.
    pub fn command_acknowledged(&mut self, at: Duration) {
        self.last_command = Some(at);
    }

    /// The stop reason when more than the allowed gap has passed since the last command.
    pub fn command_gap(&self, now: Duration) -> Option<StopReason> {
        let gap_s = now.saturating_sub(self.last_command?).as_secs_f64();
        (gap_s > self.max_command_gap_s).then_some(StopReason::CommandGap {
            gap_ms: gap_s * 1e3,
            limit_ms: self.max_command_gap_s * 1e3,
        })
    }

    /// Counts a cycle that failed with `failure` (or succeeded): the stop reason when the
    /// streak of failed cycles reaches the limit.
    pub fn cycle_failed(&mut self, failure: Option<BusError>) -> Option<StopReason> {
        let Some(e) = failure else {
            self.failed_streak = 0;
            return None;
        };
        self.failed_streak += 1;
        tracing::warn!(error = %e, streak = self.failed_streak, "cycle failed");
        (self.failed_streak >= self.max_failed).then_some(StopReason::FailedCycles {
            count: self.failed_streak,
            last: e,
        })
    }

    /// Counts a cycle of `cycle_s`: the stop reason when the streak of cycles longer than
    /// two periods reaches the limit.
    pub fn cycle_time(&mut self, cycle_s: f64) -> Option<StopReason> {
        // An overrun alone is weather: the law gets the measured time and the command-gap
        // rule guards the serial timeout. What threatens control is a loop that keeps
        // running at under half its rate, so only cycles longer than two periods count
        // towards the streak that stops the run.
        if cycle_s > 2.0 * self.period_s {
            self.slow_streak += 1;
            if self.slow_streak >= self.max_slow {
                return Some(StopReason::MissedDeadlines {
                    count: self.slow_streak,
                });
            }
        } else {
            self.slow_streak = 0;
        }
        None
    }
}

/// A trajectory that leaves the workspace somewhere in the run.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[error("trajectory unreachable at t = {time_s:.3} s: {source}")]
pub struct Unreachable {
    /// First sampled time at which a leg leaves its stroke, s.
    pub time_s: f64,
    /// The leg and limit.
    pub source: IkError,
}

/// Checks every leg stays in its stroke over `0..=duration_s`, sampled
/// [`REACH_SAMPLES_PER_PERIOD`] times per control period plus the end itself.
pub fn check_reachable(
    geometry: &Geometry,
    trajectory: &dyn Trajectory,
    duration_s: f64,
    period_s: f64,
) -> Result<(), Unreachable> {
    let h = period_s / f64::from(REACH_SAMPLES_PER_PERIOD);
    let samples = (duration_s.max(0.0) / h).ceil() as u64;
    let check = |time_s: f64| {
        geometry
            .strokes(&trajectory.pose_at(time_s))
            .map(|_| ())
            .map_err(|source| Unreachable { time_s, source })
    };
    for k in 0..=samples {
        check((k as f64 * h).min(duration_s))?;
    }
    // The hold after the trajectory's own end is reached only when the run lasts that long.
    if trajectory.duration() <= duration_s {
        check(trajectory.duration())?;
    }
    Ok(())
}
