//! When each cycle of the loop runs (docs/architecture.md, "One control cycle"): a grid of
//! period boundaries from the start, laid afresh from the end of a cycle that overran.

use std::time::Duration;

/// What the scheduler made of one cycle's timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleTiming {
    /// Time from the cycle's start to the end of its work, s.
    pub cycle_s: f64,
    /// The work ended past the boundary the cycle ran up to: a missed deadline.
    pub overran: bool,
}

/// The loop's period grid.
#[derive(Debug, Clone, Copy)]
pub struct Scheduler {
    period: Duration,
    start: Duration,
    /// The period boundary the current cycle runs up to.
    next: Duration,
}

impl Scheduler {
    /// A grid of `period_s` starting at `start` (the clock's reading when the loop begins).
    pub fn new(period_s: f64, start: Duration) -> Self {
        // At least 1 ns: the config requires a positive finite rate.
        let period = Duration::from_nanos((period_s * 1e9).round().max(1.0) as u64);
        Self {
            period,
            start,
            next: start,
        }
    }

    /// Time of `now` from the start of the loop, s.
    pub fn elapsed_s(&self, now: Duration) -> f64 {
        now.saturating_sub(self.start).as_secs_f64()
    }

    /// Closes the cycle that started at `began` and finished its work at `worked`, and moves
    /// the boundary the next cycle sleeps until.
    pub fn end_cycle(&mut self, began: Duration, worked: Duration) -> CycleTiming {
        let cycle_s = worked.saturating_sub(began).as_secs_f64();
        self.next += self.period;
        let overran = worked > self.next;
        if overran {
            // The next cycle starts at once and the period grid is laid afresh from it:
            // one slow cycle costs one missed deadline, not a burst of late catch-up
            // cycles, and a loop whose cycle outgrows its period runs at the rate its
            // cycle allows instead of skipping to the next boundary (half the rate for a
            // cycle just over a period).
            self.next = worked;
        }
        CycleTiming { cycle_s, overran }
    }

    /// When the next cycle starts.
    pub fn next_start(&self) -> Duration {
        self.next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn an_on_time_cycle_keeps_the_grid_and_an_overrun_lays_it_afresh() {
        let mut s = Scheduler::new(0.01, ms(100));
        assert_eq!(s.elapsed_s(ms(105)), 0.005);
        let on_time = s.end_cycle(ms(100), ms(103));
        assert!(!on_time.overran);
        assert_eq!(s.next_start(), ms(110));
        // Ends at 125 ms, past the 120 ms boundary: the next cycle starts at once.
        let late = s.end_cycle(ms(110), ms(125));
        assert!(late.overran);
        assert!((late.cycle_s - 0.015).abs() < 1e-12);
        assert_eq!(s.next_start(), ms(125));
        assert!(!s.end_cycle(ms(125), ms(126)).overran);
        assert_eq!(s.next_start(), ms(135));
    }
}
