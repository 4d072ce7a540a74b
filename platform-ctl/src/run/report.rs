//! How a run ended and what it measured: the outcome, the cycle counters, the summary, and the
//! report printed at the end of a run.

use std::fmt;

use thiserror::Error;

use crate::run::metrics::StepMetrics;
use crate::run::runner::LoopEnd;
use crate::run::safety::StopReason;
use crate::run::summary::{Figures, Summary, AXIS_NAMES};

/// How a run ended.
#[derive(Debug)]
pub enum Outcome {
    /// The whole duration ran.
    Completed,
    /// A safety rule stopped the run.
    Stopped(StopReason),
}

impl Outcome {
    /// Whether the run completed.
    pub fn is_completed(&self) -> bool {
        matches!(self, Self::Completed)
    }
}

/// Counters of one run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunCounters {
    /// Cycles started (each wrote one telemetry row).
    pub cycles: u64,
    /// Cycles in which a transaction still failed after its retries.
    pub failed_cycles: u64,
    /// Retries the bus spent.
    pub retries: u64,
    /// Cycles that overran their period.
    pub missed_deadlines: u64,
    /// Cycles whose pose estimate (FK of the measured strokes) was refused.
    pub pose_estimate_failures: u64,
    /// Time from the first cycle to the end of the last, s.
    pub elapsed_s: f64,
    /// Longest cycle from its start to its telemetry row (bus round trips included), s.
    pub max_cycle_s: f64,
    /// Sum of the cycle times, s (divide by `cycles` for the mean).
    pub total_cycle_s: f64,
}

impl RunCounters {
    /// Mean cycle time from its start to its telemetry row, s.
    pub fn mean_cycle_s(&self) -> f64 {
        if self.cycles > 0 {
            self.total_cycle_s / self.cycles as f64
        } else {
            0.0
        }
    }

    /// Cycles per second actually achieved.
    pub fn achieved_rate_hz(&self) -> f64 {
        if self.elapsed_s > 0.0 {
            self.cycles as f64 / self.elapsed_s
        } else {
            0.0
        }
    }
}

/// The result of a run that started.
#[derive(Debug)]
pub struct RunReport {
    /// How the loop ended.
    pub end: LoopEnd,
    /// Step-response summary per leg and for the moved pose axis.
    pub summary: Summary,
}

impl fmt::Display for RunReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_opening(f, "run", &self.end)?;
        for (i, leg) in self.summary.legs.iter().enumerate() {
            writeln!(
                f,
                "leg {}: {}, peak {:.2} V",
                i + 1,
                Figures(leg, "mm"),
                self.summary.peak_v[i]
            )?;
        }
        if let Some(axis) = &self.summary.pose {
            let (unit, shown) = if axis.axis < 3 {
                ("mm", axis.metrics.clone())
            } else {
                // Angles are shown in degrees at the edge.
                (
                    "deg",
                    axis.metrics.clone().map(|m| StepMetrics {
                        overshoot: m.overshoot.to_degrees(),
                        steady_state_error: m.steady_state_error.to_degrees(),
                        peak_abs: m.peak_abs.to_degrees(),
                        ..m
                    }),
                )
            };
            writeln!(
                f,
                "pose {}: {}",
                AXIS_NAMES[axis.axis],
                Figures(&shown, unit)
            )?;
        } else if self.end.counters.cycles > 0 {
            writeln!(
                f,
                "pose: no figures (no cycle gave a pose estimate: refused in {} of {} cycles)",
                self.end.counters.pose_estimate_failures, self.end.counters.cycles
            )?;
        }
        write_closing(f, &self.end)
    }
}

/// The opening lines of a printed report (shared by `run` and `follow`): how `what` ended and
/// what start-up found on each controller.
pub(crate) fn write_opening(f: &mut fmt::Formatter<'_>, what: &str, end: &LoopEnd) -> fmt::Result {
    match &end.outcome {
        Outcome::Completed => writeln!(f, "{what} completed")?,
        Outcome::Stopped(reason) => writeln!(f, "{what} stopped: {reason}")?,
    }
    for board in &end.boards {
        writeln!(f, "{board}")?;
    }
    Ok(())
}

/// The closing lines of a printed report (shared by `run` and `follow`): the counters, and
/// whether the final stop or the telemetry flush failed.
pub(crate) fn write_closing(f: &mut fmt::Formatter<'_>, end: &LoopEnd) -> fmt::Result {
    write_counters(f, &end.counters)?;
    if let Some(e) = &end.stop_failure {
        writeln!(f, "final stop failed: {e}")?;
    }
    if let Some(e) = &end.flush_failure {
        writeln!(f, "telemetry flush failed: {e}")?;
    }
    Ok(())
}

/// The counters lines of a printed report: cycles, failures, retries, deadlines, rate, refused
/// pose estimates, cycle time (shared by `run` and `follow`).
fn write_counters(f: &mut fmt::Formatter<'_>, c: &RunCounters) -> fmt::Result {
    writeln!(
        f,
        "cycles {}, failed cycles {}, retries {}, missed deadlines {}, achieved rate {:.1} Hz",
        c.cycles,
        c.failed_cycles,
        c.retries,
        c.missed_deadlines,
        c.achieved_rate_hz()
    )?;
    if c.pose_estimate_failures > 0 {
        writeln!(
            f,
            "pose estimate refused in {} of {} cycles (no pose in those telemetry rows)",
            c.pose_estimate_failures, c.cycles
        )?;
    }
    writeln!(
        f,
        "cycle time mean {:.2} ms, max {:.2} ms",
        c.mean_cycle_s() * 1e3,
        c.max_cycle_s * 1e3
    )
}

/// The counters line of a printed [`RunReport`], read back: how the bench and the end-to-end
/// tests take a run's figures from `platform-ctl`'s standard output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PrintedCounters {
    /// Cycles run.
    pub cycles: u64,
    /// Failed cycles.
    pub failed_cycles: u64,
    /// Retries.
    pub retries: u64,
    /// Missed deadlines.
    pub missed_deadlines: u64,
}

/// A printed report without the named figure on its counters line.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("the run summary has no `{0}` figure")]
pub struct MissingFigure(pub &'static str);

impl PrintedCounters {
    /// Reads the counters line (`cycles N, failed cycles N, retries N, missed deadlines N, ...`)
    /// from a report's text.
    pub fn parse(text: &str) -> Result<Self, MissingFigure> {
        let line = text
            .lines()
            .find(|l| l.starts_with("cycles "))
            .ok_or(MissingFigure("cycles"))?;
        let figure = |name: &'static str| {
            line.split(", ")
                .find_map(|part| part.strip_prefix(name)?.strip_prefix(' '))
                .and_then(|v| v.trim().parse().ok())
                .ok_or(MissingFigure(name))
        };
        Ok(Self {
            cycles: figure("cycles")?,
            failed_cycles: figure("failed cycles")?,
            retries: figure("retries")?,
            missed_deadlines: figure("missed deadlines")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::motion::Step;

    fn report_with(pose_estimate_failures: u64, cycles: u64) -> RunReport {
        let config = Config::shipped();
        let geometry = config.geometry().unwrap();
        let home = geometry.home_pose();
        let step = Step::new(home, home, 0.0).unwrap();
        RunReport {
            end: LoopEnd {
                outcome: Outcome::Completed,
                boards: Vec::new(),
                counters: RunCounters {
                    cycles,
                    pose_estimate_failures,
                    ..RunCounters::default()
                },
                stop_failure: None,
                flush_failure: None,
            },
            summary: Summary::compute(&[], &step, &geometry, 1.0),
        }
    }

    #[test]
    fn refused_pose_estimates_are_counted_in_the_report_not_dropped() {
        let text = report_with(7, 100).to_string();
        assert!(
            text.contains("pose estimate refused in 7 of 100 cycles"),
            "{text}"
        );
        // With no estimate at all the pose line says why instead of vanishing.
        assert!(
            text.contains(
                "pose: no figures (no cycle gave a pose estimate: refused in 7 of 100 cycles)"
            ),
            "{text}"
        );
        let clean = report_with(0, 100).to_string();
        assert!(!clean.contains("pose estimate refused"), "{clean}");
    }

    #[test]
    fn the_printed_counters_read_back_as_they_were() {
        let mut report = report_with(0, 1234);
        report.end.counters.failed_cycles = 5;
        report.end.counters.retries = 17;
        report.end.counters.missed_deadlines = 3;
        let read = PrintedCounters::parse(&report.to_string()).unwrap();
        assert_eq!(
            read,
            PrintedCounters {
                cycles: 1234,
                failed_cycles: 5,
                retries: 17,
                missed_deadlines: 3,
            }
        );
        assert_eq!(
            PrintedCounters::parse("run completed\n"),
            Err(MissingFigure("cycles"))
        );
    }
}
