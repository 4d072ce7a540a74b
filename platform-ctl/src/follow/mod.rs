//! Following a live pose stream (`platform-ctl follow`): datagrams parsed and checked on a
//! receiver thread ([`stream`]), the newest valid target reached each cycle by a jerk-limited
//! motion ([`Follower`]), through the same control loop, safety and telemetry as `run`
//! ([`Runner::follow`]).

pub mod compare;
mod follower;
pub mod parse;
pub mod stream;
pub mod workspace;

use std::fmt;
use std::io;

pub use compare::{fit_lag, two_sine_heave, LagFit};
pub use follower::{
    FollowCounters, FollowLimitError, FollowLimits, Follower, StreamState,
    DEFAULT_STREAM_TIMEOUT_MS, FOLLOW_LIMIT_SHARE, MIN_FOLLOW_LIMITS,
};
pub use parse::{parse_datagram, InputKind, Rejection};
pub use stream::{Ingest, Received, Shared, SharedFeed, StreamStats, TargetFeed};
pub use workspace::{OutOfWorkspace, Target, Workspace, DEFAULT_MAX_JOINT_ANGLE_DEG};

use crate::control::LegSetpoint;
use crate::plan::MAX_RUN_S;
use crate::pose::{PerLeg, LEGS};
use crate::run::bus::LegBus;
use crate::run::clock::Clock;
use crate::run::safety::StopReason;
use crate::run::telemetry::{TelemetryError, TelemetryRow};
use crate::run::{write_closing, write_opening};
use crate::run::{LoopEnd, RunError, RunOptions, Runner, SetpointSource};

/// Header of the target log: the follower's target at every cycle.
pub const TARGET_LOG_HEADER: &str = "t_s,state,target_x_mm,target_y_mm,target_z_mm,\
target_roll_rad,target_pitch_rad,target_yaw_rad,target_stroke_mm_1,target_stroke_mm_2,\
target_stroke_mm_3,target_stroke_mm_4,target_stroke_mm_5,target_stroke_mm_6";

/// How far the legs followed their setpoints, over the rows kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracking {
    /// RMS of measured − setpoint stroke over every leg and cycle, mm.
    pub rms_mm: f64,
    /// Largest |measured − setpoint|, mm.
    pub max_mm: f64,
    /// Largest |applied voltage| per leg, V.
    pub peak_v: PerLeg,
}

impl Tracking {
    /// The figures of `rows` (failed cycles left out), or `None` without a measured row.
    pub fn of(rows: &[TelemetryRow]) -> Option<Self> {
        let (mut sum, mut n, mut max) = (0.0, 0_u64, 0.0_f64);
        let mut peak_v = [0.0_f64; LEGS];
        for r in rows.iter().filter(|r| !r.failed) {
            for (k, peak) in peak_v.iter_mut().enumerate() {
                let e = r.measured_mm[k] - r.setpoint_mm[k];
                if e.is_finite() {
                    sum += e * e;
                    n += 1;
                    max = max.max(e.abs());
                }
                *peak = peak.max(r.applied_v[k].abs());
            }
        }
        (n > 0).then(|| Self {
            rms_mm: (sum / n as f64).sqrt(),
            max_mm: max,
            peak_v,
        })
    }
}

/// The result of a follow run that started.
#[derive(Debug)]
pub struct FollowReport {
    /// How the loop ended (completed: the duration ran).
    pub end: LoopEnd,
    /// The stream's counters, rate and jitter.
    pub stream: StreamStats,
    /// The follower's counters.
    pub follower: FollowCounters,
    /// Leg tracking over the rows kept (`None` for a run without a duration).
    pub tracking: Option<Tracking>,
}

impl fmt::Display for FollowReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_opening(f, "follow", &self.end)?;
        let s = &self.stream;
        write!(
            f,
            "stream: received {}, accepted {}, clamped {}, rejected {} (",
            s.received,
            s.accepted,
            s.clamped,
            s.rejected_total()
        )?;
        for (k, reason) in Rejection::ALL.iter().enumerate() {
            let sep = if k == 0 { "" } else { ", " };
            // The reason names never contain another's name followed by a space and a digit, so
            // [`PrintedStream::parse`] reads each back unambiguously.
            write!(f, "{sep}{} {}", reason.name(), s.rejected[k])?;
        }
        writeln!(
            f,
            "), rate {:.1} Hz, jitter {:.2} ms, longest gap {:.1} ms",
            s.rate_hz, s.jitter_ms, s.max_gap_ms
        )?;
        let c = &self.follower;
        writeln!(
            f,
            "follower: targets taken {}, stream lost {}, resumed {}, motion errors {}",
            c.targets_taken, c.losses, c.resumed, c.trajectory_errors
        )?;
        if let Some(t) = &self.tracking {
            let peak = t.peak_v.iter().copied().fold(0.0, f64::max);
            writeln!(
                f,
                "legs: setpoint error rms {:.3} mm, max {:.3} mm, peak {:.2} V",
                t.rms_mm, t.max_mm, peak
            )?;
        }
        write_closing(f, &self.end)
    }
}

/// The stream line of a printed [`FollowReport`], read back (for the end-to-end tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PrintedStream {
    /// Datagrams received.
    pub received: u64,
    /// Datagrams accepted.
    pub accepted: u64,
    /// Accepted datagrams that were clamped.
    pub clamped: u64,
    /// Rejected datagrams by reason, in [`Rejection::ALL`] order.
    pub rejected: [u64; Rejection::ALL.len()],
}

impl PrintedStream {
    /// Reads the `stream: received N, accepted N, ...` line of a report's text.
    pub fn parse(text: &str) -> Option<Self> {
        let line = text.lines().find_map(|l| l.strip_prefix("stream: "))?;
        let figure = |name: &str| -> Option<u64> {
            let at = line.find(&format!("{name} "))? + name.len() + 1;
            let digits: String = line[at..]
                .chars()
                .take_while(char::is_ascii_digit)
                .collect();
            digits.parse().ok()
        };
        let mut rejected = [0; Rejection::ALL.len()];
        for (slot, reason) in rejected.iter_mut().zip(Rejection::ALL) {
            *slot = figure(reason.name())?;
        }
        Some(Self {
            received: figure("received")?,
            accepted: figure("accepted")?,
            clamped: figure("clamped")?,
            rejected,
        })
    }
}

/// The follower with its target written to a log each cycle.
struct Logged<'f, 'l, F: TargetFeed> {
    follower: &'f mut Follower<F>,
    log: Option<&'l mut dyn io::Write>,
}

impl<F: TargetFeed> SetpointSource for Logged<'_, '_, F> {
    fn setpoint(&mut self, t: f64) -> Result<LegSetpoint, StopReason> {
        let setpoint = self.follower.setpoint(t)?;
        if let Some(log) = self.log.as_mut() {
            let target = self.follower.target();
            let p = target.pose.to_array();
            let s = target.strokes;
            let state = match self.follower.state() {
                StreamState::Waiting => "waiting",
                StreamState::Following => "following",
                StreamState::Lost => "lost",
            };
            writeln!(
                log,
                "{t},{state},{},{},{},{},{},{},{},{},{},{},{},{}",
                p[0], p[1], p[2], p[3], p[4], p[5], s[0], s[1], s[2], s[3], s[4], s[5]
            )
            .map_err(|e| StopReason::Telemetry(TelemetryError::Io(e)))?;
        }
        Ok(setpoint)
    }
}

impl<B, C, W> Runner<'_, B, C, W>
where
    B: LegBus + ?Sized,
    C: Clock + ?Sized,
    W: io::Write,
{
    /// Follows `follower`'s stream: the start-up, loop, safety stops and telemetry of
    /// [`Runner::run`], for `options.duration_s` (infinite: until a stop). `stream` gives the
    /// stream's counters for the report; `targets` gets the target of every cycle
    /// ([`TARGET_LOG_HEADER`], written here first).
    pub fn follow<F: TargetFeed>(
        self,
        follower: &mut Follower<F>,
        stream: &Shared,
        mut targets: Option<&mut dyn io::Write>,
        options: &RunOptions,
    ) -> Result<FollowReport, RunError> {
        // Rows for the tracking figures: the whole run when it is bounded (as `run`'s limit),
        // none for a run until Ctrl-C, which must not grow.
        let history_rows = if options.duration_s.is_finite() && options.duration_s <= MAX_RUN_S {
            (options.duration_s * self.config().control.rate_hz).ceil() as usize + 2
        } else {
            0
        };
        if let Some(log) = targets.as_mut() {
            writeln!(log, "{TARGET_LOG_HEADER}").map_err(|e| RunError::Telemetry(e.into()))?;
        }
        let mut source = Logged {
            follower,
            log: targets,
        };
        let ran = self.run_source(&mut source, options, history_rows)?;
        let mut end = ran.end;
        if let Some(log) = source.log.as_mut() {
            if let Err(e) = log.flush() {
                tracing::error!(error = %e, "flushing the target log failed");
                end.flush_failure.get_or_insert(TelemetryError::Io(e));
            }
        }
        stream.shut_down();
        Ok(FollowReport {
            end,
            stream: stream.stats(),
            follower: source.follower.counters(),
            tracking: Tracking::of(&ran.history),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::bus::BoardSetup;
    use crate::run::{Outcome, RunCounters};

    #[test]
    fn the_printed_stream_line_reads_back_as_it_was() {
        let report = FollowReport {
            end: LoopEnd {
                outcome: Outcome::Completed,
                boards: vec![BoardSetup::new(
                    0x80,
                    "USB Roboclaw 2x15a v4.1.34".to_owned(),
                    (32768, 32768),
                    655360,
                )],
                counters: RunCounters::default(),
                stop_failure: None,
                flush_failure: None,
            },
            stream: StreamStats {
                received: 120,
                accepted: 100,
                clamped: 3,
                rejected: [1, 2, 3, 4, 5, 5, 6],
                rate_hz: 50.0,
                jitter_ms: 1.0,
                max_gap_ms: 22.0,
            },
            follower: FollowCounters::default(),
            tracking: None,
        };
        let text = report.to_string();
        assert_eq!(
            PrintedStream::parse(&text),
            Some(PrintedStream {
                received: 120,
                accepted: 100,
                clamped: 3,
                rejected: [1, 2, 3, 4, 5, 5, 6],
            }),
            "{text}"
        );
        assert!(text.contains("cycles 0, failed cycles 0"), "{text}");
        assert!(
            text.contains("controller 0x80: USB Roboclaw 2x15a v4.1.34 (firmware 4.1.34: 32-bit status); duty accel M1 32768, M2 32768 found, set to 655360"),
            "{text}"
        );
        assert_eq!(PrintedStream::parse("follow completed\n"), None);
    }
}
