//! When each leg was read and how late the loop runs: a leg's speed is its move over the time
//! between its own reads, and its command lands the latency less that after its read.

use super::NearLimitTuning;

/// When a leg's count was taken, s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct ReadTime {
    /// How long after its cycle's start.
    pub(super) after_start_s: f64,
    /// How uncertain that is: half of what the span its board can have taken the count in
    /// exceeds the leg's usual span by.
    pub(super) blur_s: f64,
}

/// One leg's latest read and its usual read span.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ReadTiming {
    /// The latest read.
    pub(super) read: ReadTime,
    /// The span this leg's reads usually take, s (NaN before the first).
    usual_span_s: f64,
}

impl Default for ReadTiming {
    fn default() -> Self {
        Self {
            read: ReadTime::default(),
            usual_span_s: f64::NAN,
        }
    }
}

impl ReadTiming {
    /// Takes a read `at` s after the cycle's start within a span of `spread` s; a value not
    /// finite or negative is ignored. A link's usual span (a USB round trip, say) is where its
    /// reads usually are, and only a span wider than that leaves a read's instant in doubt.
    pub(super) fn observe(&mut self, at: f64, spread: f64, tuning: &NearLimitTuning) {
        if at.is_finite() && at >= 0.0 && spread.is_finite() && spread >= 0.0 {
            let usual = &mut self.usual_span_s;
            if usual.is_nan() {
                *usual = spread;
            }
            self.read = ReadTime {
                after_start_s: at,
                blur_s: 0.5 * (spread - *usual).max(0.0),
            };
            let follow = if spread > *usual {
                tuning.usual_span_rise
            } else {
                tuning.usual_span_fall
            };
            *usual += follow * (spread - *usual);
        }
    }
}

/// A leg's times this cycle, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct LegTimes {
    /// Since its last read.
    pub(super) since_read: f64,
    /// From its read to this cycle's command landing.
    pub(super) lag: f64,
    /// From the last command's landing to this read.
    pub(super) after_landing: f64,
}

/// The times of a leg read at `read` in a cycle `dt` after the one that read it at `last`,
/// commands landing `latency_s` after their cycle's start. A reply held up on the link moves
/// the read, and differencing at the cycles' times would count the delay as speed (2.8 ms
/// late at 50 mm/s: 0.14 mm).
pub(super) fn leg_times(dt: f64, read: ReadTime, last: ReadTime, latency_s: f64) -> LegTimes {
    let since_read = (dt + read.after_start_s - last.after_start_s).max(1e-6);
    LegTimes {
        since_read,
        lag: (latency_s - read.after_start_s).max(0.0),
        after_landing: (dt + read.after_start_s - latency_s).clamp(0.0, since_read),
    }
}

/// The largest recent lateness of a cycle beyond its period, s, fading each cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Lateness {
    late_s: f64,
}

impl Lateness {
    /// Takes a cycle of `dt` s against its period, and returns how long past its period a
    /// command may stand if the next cycle is late: that lateness, at least `least_s`.
    pub(super) fn reserve(&mut self, dt: f64, period_s: f64, decay: f64, least_s: f64) -> f64 {
        self.late_s = (dt - period_s).max(self.late_s * decay).max(0.0);
        self.late_s.max(least_s)
    }
}
