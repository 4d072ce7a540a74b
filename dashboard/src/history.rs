//! The last seconds of the run, kept by the server so that a page opened mid-run, or after the
//! run, plots them at once instead of starting from its first poll.

use std::collections::VecDeque;

use serde::Serialize;

use crate::{PoseView, Snapshot, LEGS};

/// Seconds of the run kept for a newly opened page: the plots' window.
pub const HISTORY_S: f64 = 10.0;

/// One recorded cycle: what the plots draw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Cycle index (the telemetry's `cycle`).
    pub cycle: u64,
    /// Time of the cycle since the start of the run, s.
    pub time_s: f64,
    /// Setpoint minus measured length per leg, mm.
    pub error_mm: [f64; LEGS],
    /// Pose estimate, `None` when it was refused that cycle.
    pub pose: Option<PoseView>,
}

/// The recorded cycles of the last [`HISTORY_S`] seconds, oldest first.
#[derive(Debug, Default)]
pub struct History {
    samples: VecDeque<Sample>,
}

impl History {
    /// Records `snapshot` unless its cycle is the latest one recorded (the run has not moved
    /// on, or has ended), and forgets what is older than [`HISTORY_S`] before it. Whether it
    /// was recorded.
    pub fn record(&mut self, snapshot: &Snapshot) -> bool {
        if self.samples.back().map(|s| s.cycle) == Some(snapshot.cycle) {
            return false;
        }
        self.samples.push_back(Sample {
            cycle: snapshot.cycle,
            time_s: snapshot.time_s,
            error_mm: snapshot.error_mm,
            pose: snapshot.pose,
        });
        let oldest = snapshot.time_s - HISTORY_S;
        while self.samples.front().is_some_and(|s| s.time_s < oldest) {
            self.samples.pop_front();
        }
        true
    }

    /// The samples, oldest first.
    pub fn samples(&self) -> impl ExactSizeIterator<Item = &Sample> {
        self.samples.iter()
    }
}
