//! The end-of-run summary as JSON (`--summary-json FILE`): the figures of the printed report
//! in a form scripts read, written once the loop has ended.

use std::fs;
use std::path::{Path, PathBuf};

use serde::Serialize;
use thiserror::Error;

use crate::follow::FollowReport;
use crate::pose::LEGS;
use crate::run::metrics::{MetricsError, StepMetrics};
use crate::run::report::{Outcome, RunReport};
use crate::run::runner::LoopEnd;
use crate::run::safety::StopKind;
use crate::run::summary::AXIS_NAMES;

/// Why a run stopped, as the summary file gives it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StopJson {
    /// The stop's category.
    pub kind: StopKind,
    /// The stop reason as printed.
    pub message: String,
}

/// Cycle times from a cycle's start to its telemetry row, ms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CycleTimeJson {
    /// Mean.
    pub mean: f64,
    /// 99th percentile (nearest rank) of the cycles kept, `None` without one.
    pub p99: Option<f64>,
    /// Longest.
    pub max: f64,
}

/// Step figures of one leg (mm) or one pose axis (mm, or degrees for an angle).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FiguresJson {
    /// Leg number, 1 to 6 (legs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub leg: Option<usize>,
    /// Settling time, s; `None` when not settled or without figures.
    pub settling_s: Option<f64>,
    /// Overshoot in the step's direction.
    #[serde(rename = "overshoot_mm")]
    pub overshoot: Option<f64>,
    /// Target minus the mean of the record's tail.
    #[serde(rename = "steady_state_error_mm")]
    pub steady_state_error: Option<f64>,
    /// Largest |applied voltage|, V (legs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_v: Option<f64>,
    /// Why there are no step figures, when there are none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl FiguresJson {
    fn of(metrics: &Result<StepMetrics, MetricsError>) -> Self {
        match metrics {
            Ok(m) => Self {
                leg: None,
                settling_s: m.settling_time,
                overshoot: Some(m.overshoot),
                steady_state_error: Some(m.steady_state_error),
                peak_v: None,
                error: None,
            },
            Err(e) => Self {
                leg: None,
                settling_s: None,
                overshoot: None,
                steady_state_error: None,
                peak_v: None,
                error: Some(e.to_string()),
            },
        }
    }
}

/// The summary of a run, a follow or the move of a homing, as the summary file holds it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SummaryJson {
    /// `completed` or `stopped`.
    pub outcome: &'static str,
    /// Why it stopped, `None` when it completed.
    pub stop: Option<StopJson>,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles that overran their period.
    pub missed_deadlines: u64,
    /// Cycles with a transaction that failed after its retries.
    pub failed_cycles: u64,
    /// Retries the bus spent.
    pub retries: u64,
    /// Cycles per second achieved.
    pub achieved_rate_hz: f64,
    /// Cycle times, ms.
    pub cycle_time_ms: CycleTimeJson,
    /// Six legs in leg order.
    pub legs: Vec<FiguresJson>,
    /// The moved pose axis by name (`x` … `yaw`; angles in degrees), empty without figures.
    pub pose: serde_json::Map<String, serde_json::Value>,
    /// The final duty 0 failed (a motor may still be driving): the error.
    pub stop_failure: Option<String>,
    /// The telemetry flush failed: the error.
    pub flush_failure: Option<String>,
    /// `follow` only: stream, follower and tracking figures.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub follow: Option<serde_json::Value>,
    /// The scheduling the loop's thread had (`SCHED_FIFO priority 50`, or why not), where the
    /// caller knows it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scheduling: Option<String>,
}

impl SummaryJson {
    /// The loop's end with six legs of `legs` figures; `p99_s` is the printed cycle-time p99.
    fn of_end(end: &LoopEnd, legs: Vec<FiguresJson>, p99_s: Option<f64>) -> Self {
        let c = &end.counters;
        let (outcome, stop) = match &end.outcome {
            Outcome::Completed => ("completed", None),
            Outcome::Stopped(reason) => (
                "stopped",
                Some(StopJson {
                    kind: reason.kind(),
                    message: reason.to_string(),
                }),
            ),
        };
        Self {
            outcome,
            stop,
            cycles: c.cycles,
            missed_deadlines: c.missed_deadlines,
            failed_cycles: c.failed_cycles,
            retries: c.retries,
            achieved_rate_hz: c.achieved_rate_hz(),
            cycle_time_ms: CycleTimeJson {
                mean: c.mean_cycle_s() * 1e3,
                p99: p99_s.map(|s| s * 1e3),
                max: c.max_cycle_s * 1e3,
            },
            legs,
            pose: serde_json::Map::new(),
            stop_failure: end.stop_failure.as_ref().map(ToString::to_string),
            flush_failure: end.flush_failure.as_ref().map(ToString::to_string),
            follow: None,
            scheduling: None,
        }
    }

    /// The summary of a trajectory run (or a homing's move home).
    pub fn of_run(report: &RunReport, p99_s: Option<f64>) -> Self {
        let s = &report.summary;
        let legs = (0..LEGS)
            .map(|i| FiguresJson {
                leg: Some(i + 1),
                peak_v: Some(s.peak_v[i]),
                ..FiguresJson::of(&s.legs[i])
            })
            .collect();
        let mut json = Self::of_end(&report.end, legs, p99_s);
        if let Some(axis) = &s.pose {
            let mut figures = FiguresJson::of(&axis.metrics);
            let mut value = if axis.axis < 3 {
                serde_json::to_value(&figures)
            } else {
                // Angles in degrees, as printed.
                for v in [&mut figures.overshoot, &mut figures.steady_state_error] {
                    *v = v.map(f64::to_degrees);
                }
                serde_json::to_value(&figures).map(degrees_keys)
            }
            .unwrap_or_default();
            if let Some(object) = value.as_object_mut() {
                object.remove("leg");
            }
            json.pose.insert(AXIS_NAMES[axis.axis].to_owned(), value);
        }
        json
    }

    /// The summary of a follow: no step figures, the legs' peak voltages and the stream.
    pub fn of_follow(report: &FollowReport, p99_s: Option<f64>) -> Self {
        let legs = (0..LEGS)
            .map(|i| FiguresJson {
                leg: Some(i + 1),
                settling_s: None,
                overshoot: None,
                steady_state_error: None,
                peak_v: report.tracking.map(|t| t.peak_v[i]),
                error: Some("a followed stream has no step".to_owned()),
            })
            .collect();
        let mut json = Self::of_end(&report.end, legs, p99_s);
        let s = &report.stream;
        let c = &report.follower;
        json.follow = Some(serde_json::json!({
            "stream": {
                "received": s.received,
                "accepted": s.accepted,
                "clamped": s.clamped,
                "rejected": s.rejected_total(),
                "rate_hz": s.rate_hz,
                "jitter_ms": s.jitter_ms,
                "max_gap_ms": s.max_gap_ms,
            },
            "follower": {
                "targets_taken": c.targets_taken,
                "losses": c.losses,
                "resumed": c.resumed,
                "trajectory_errors": c.trajectory_errors,
            },
            "tracking": report.tracking.map(|t| serde_json::json!({
                "rms_mm": t.rms_mm,
                "max_mm": t.max_mm,
            })),
        }));
        json
    }

    /// Writes the summary to `path` as pretty JSON.
    pub fn write(&self, path: &Path) -> Result<(), SummaryFileError> {
        let error = |source: std::io::Error| SummaryFileError {
            path: path.to_path_buf(),
            source,
        };
        let mut text = serde_json::to_string_pretty(self).map_err(|e| error(e.into()))?;
        text.push('\n');
        fs::write(path, text).map_err(error)
    }
}

/// Renames the `_mm` keys of an angle's figures to `_deg`.
fn degrees_keys(value: serde_json::Value) -> serde_json::Value {
    match value {
        serde_json::Value::Object(map) => map
            .into_iter()
            .map(|(k, v)| match k.strip_suffix("_mm") {
                Some(stem) => (format!("{stem}_deg"), v),
                None => (k, v),
            })
            .collect(),
        other => other,
    }
}

/// The summary file could not be written.
#[derive(Debug, Error)]
#[error("cannot write the run summary {}: {source}", .path.display())]
pub struct SummaryFileError {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub source: std::io::Error,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::motion::Step;
    use crate::run::report::RunCounters;
    use crate::run::safety::StopReason;
    use crate::run::summary::Summary;

    #[test]
    fn a_stopped_run_names_its_stop_and_has_six_legs() {
        let config = Config::shipped();
        let geometry = config.geometry().unwrap();
        let home = geometry.home_pose();
        let step = Step::new(home, home, 0.0).unwrap();
        let report = RunReport {
            end: LoopEnd {
                outcome: Outcome::Stopped(StopReason::MissedDeadlines { count: 10 }),
                boards: Vec::new(),
                counters: RunCounters {
                    cycles: 40,
                    missed_deadlines: 12,
                    elapsed_s: 0.4,
                    max_cycle_s: 0.03,
                    total_cycle_s: 0.4,
                    ..RunCounters::default()
                },
                stop_failure: None,
                flush_failure: None,
            },
            summary: Summary::compute(&[], &step, &geometry, 1.0),
        };
        let json = serde_json::to_value(SummaryJson::of_run(&report, Some(0.025))).unwrap();
        assert_eq!(json["outcome"], "stopped");
        assert_eq!(json["stop"]["kind"], "deadline");
        assert_eq!(
            json["stop"]["message"],
            "10 cycles in a row took more than two control periods"
        );
        assert_eq!(json["cycles"], 40);
        assert_eq!(json["missed_deadlines"], 12);
        assert_eq!(json["cycle_time_ms"]["p99"], 25.0);
        assert_eq!(json["cycle_time_ms"]["mean"], 10.0);
        let legs = json["legs"].as_array().unwrap();
        assert_eq!(legs.len(), 6);
        assert_eq!(legs[5]["leg"], 6);
        assert!(legs[0]["settling_s"].is_null() && legs[0]["error"].is_string());
    }

    #[test]
    fn an_unwritable_file_is_named_in_the_error() {
        let json = SummaryJson {
            outcome: "completed",
            stop: None,
            cycles: 0,
            missed_deadlines: 0,
            failed_cycles: 0,
            retries: 0,
            achieved_rate_hz: 0.0,
            cycle_time_ms: CycleTimeJson {
                mean: 0.0,
                p99: None,
                max: 0.0,
            },
            legs: Vec::new(),
            pose: serde_json::Map::new(),
            stop_failure: None,
            flush_failure: None,
            follow: None,
            scheduling: None,
        };
        let path = Path::new("/nonexistent-dir/summary.json");
        let err = json.write(path).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("cannot write the run summary /nonexistent-dir/summary.json: "),
            "{err}"
        );
    }
}
