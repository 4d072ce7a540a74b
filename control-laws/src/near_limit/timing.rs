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

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-15
    }

    #[test]
    fn a_reads_blur_is_half_what_its_span_exceeds_the_usual_span_by() {
        let tuning = NearLimitTuning::DEFAULT;
        let mut t = ReadTiming::default();
        // The first span is the usual one.
        t.observe(1e-3, 0.2e-3, &tuning);
        assert_eq!(t.read.after_start_s, 1e-3);
        assert_eq!(t.read.blur_s, 0.0);
        // A wider span blurs the read and raises the usual span slowly...
        t.observe(2e-3, 3.2e-3, &tuning);
        assert_eq!(t.read.after_start_s, 2e-3);
        assert!(close(t.read.blur_s, 1.5e-3), "{t:?}");
        assert!(close(t.usual_span_s, 0.2e-3 + 0.02 * 3e-3), "{t:?}");
        // ...and a narrower one brings it down fast, with no blur.
        t.observe(0.0, 0.0, &tuning);
        assert_eq!(t.read.blur_s, 0.0);
        assert!(close(t.usual_span_s, 0.5 * 0.26e-3), "{t:?}");
    }

    #[test]
    fn a_read_not_finite_or_negative_is_ignored() {
        let tuning = NearLimitTuning::DEFAULT;
        let mut t = ReadTiming::default();
        t.observe(1e-3, 1e-3, &tuning);
        let before = t;
        for (at, spread) in [
            (f64::NAN, 1e-3),
            (-1e-3, 1e-3),
            (1e-3, f64::INFINITY),
            (1e-3, -1e-3),
        ] {
            t.observe(at, spread, &tuning);
            assert_eq!(t, before, "({at}, {spread})");
        }
    }

    fn read(after_start_ms: f64) -> ReadTime {
        ReadTime {
            after_start_s: after_start_ms * 1e-3,
            blur_s: 0.0,
        }
    }

    #[test]
    fn a_legs_times_run_from_its_own_reads() {
        // Read 2 ms into this cycle, on time in the last, commands landing 5 ms in.
        let t = leg_times(0.01, read(2.0), read(0.0), 0.005);
        assert!(close(t.since_read, 0.012) && close(t.lag, 0.003), "{t:?}");
        assert!(close(t.after_landing, 0.007), "{t:?}");
        // Read after the last command landed: no lag.
        let t = leg_times(0.01, read(7.0), read(0.0), 0.005);
        assert_eq!(t.lag, 0.0);
        assert!(close(t.after_landing, 0.012), "{t:?}");
        // The landing lies between the reads: before this one, after the last.
        let t = leg_times(0.01, read(0.0), read(0.0), 0.03);
        assert_eq!(t.after_landing, 0.0);
        let t = leg_times(0.01, read(0.0), read(9.0), 0.0);
        assert!(close(t.since_read, 0.001), "{t:?}");
        assert_eq!(t.after_landing, t.since_read);
        // Two reads at one instant are still apart.
        assert_eq!(leg_times(0.0, read(1.0), read(1.0), 0.0).since_read, 1e-6);
    }

    #[test]
    fn the_reserve_is_the_largest_recent_lateness_fading_and_at_least_the_least() {
        let mut late = Lateness::default();
        assert_eq!(late.reserve(0.01, 0.01, 0.99, 0.005), 0.005);
        assert_eq!(late.reserve(0.005, 0.01, 0.99, 0.005), 0.005);
        let late_by = late.reserve(0.025, 0.01, 0.99, 0.005);
        assert!(close(late_by, 0.015), "{late_by}");
        let faded = late.reserve(0.01, 0.01, 0.99, 0.005);
        assert!(close(faded, 0.015 * 0.99), "{faded}");
        assert_eq!(late.reserve(0.01, 0.01, 0.99, 0.02), 0.02);
    }
}
