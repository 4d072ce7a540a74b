//! A finished recording and its summary lines.

use roboclaw_driver::Stats;

use super::plan::StepPlan;
use crate::dataset::StepRecord;

/// A finished recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The record: rows at rest (0 V), the step row, rows during the step.
    pub record: StepRecord,
    /// The record ended before its duration because the leg reached the travel limit.
    pub travel_limited: bool,
    /// Spread (largest less smallest) of the counts read over the second half of the rest:
    /// well above the noise means the leg was still coasting from an earlier move when the
    /// step began, and the rest was too short.
    pub rest_spread_counts: i64,
    /// How long the leg took to come to rest before the rest began, s.
    pub waited_s: f64,
    /// Encoder and speed reads that failed after the client's retries (each left a gap).
    pub failed_reads: u64,
    /// The client's transaction counters over the recording.
    pub stats: Stats,
}

/// A few lines about a recording: rows, sampling, travel, link counters.
pub fn summary(recording: &Recording, plan: &StepPlan) -> String {
    let samples = &recording.record.samples;
    let step = samples.iter().position(|s| s.voltage_v != 0.0);
    let mut lines = vec![format!(
        "{}: at rest after {:.3} s; {} rows ({} at rest, spread {} counts over its second \
         half), {} speed readings",
        recording.record.name,
        recording.waited_s,
        samples.len(),
        step.unwrap_or(samples.len()),
        recording.rest_spread_counts,
        recording.record.speeds.len()
    )];
    if let (Some(i), Some(last)) = (step, samples.last()) {
        let first = samples[i];
        let rows = samples.len() - i - 1;
        let span = last.t_s - first.t_s;
        let travel_mm = f64::from(last.count.wrapping_sub(first.count)) * plan.mm_per_count;
        lines.push(format!(
            "  step {:+.4} V (duty {}) for {span:.4} s: {rows} readings, every {:.3} ms on \
             average; travel {travel_mm:+.3} mm{}",
            first.voltage_v,
            plan.duty(),
            if rows > 0 {
                span / rows as f64 * 1e3
            } else {
                f64::NAN
            },
            if recording.travel_limited {
                " (ended at the travel limit)"
            } else {
                ""
            }
        ));
    }
    let s = recording.stats;
    lines.push(format!(
        "  link: {} transactions, {} retries, {} failed ({} of them encoder reads, skipped)",
        s.transactions, s.retries, s.failures, recording.failed_reads
    ));
    lines.push(String::new());
    lines.join("\n")
}
