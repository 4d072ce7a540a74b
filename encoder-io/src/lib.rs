//! encoder-io: the encoders as every bus reads them. A reading is six counts and when each
//! board took its count ([`SampledCounts`]), placed on the wire by [`SampleWindow`];
//! movement between readings is [`count_delta`], across the boards' `i32` wrap. Pure: the
//! buses in platform-ctl do the I/O and read through these.

use std::time::Duration;

use platform_model::LEGS;

/// Every leg's encoder count, and when its board took it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SampledCounts {
    /// Encoder counts, leg 1 first.
    pub counts: [i32; LEGS],
    /// When each leg's count was taken, on the runner's clock: the middle of the span in
    /// which its board can have taken it.
    pub at: [Duration; LEGS],
    /// That span's width: a transaction held up on the link, on the way out or back, leaves
    /// the instant uncertain by half of it.
    pub spread: [Duration; LEGS],
}

/// Counts moved from `prev` to `now`, taking the shorter way round the wrap of the boards'
/// `i32` counters.
///
/// Correct as long as the counter moved less than 2³¹ counts between the two readings.
pub fn count_delta(prev: i32, now: i32) -> i64 {
    i64::from(now.wrapping_sub(prev))
}

/// The wire times of one count-reading transaction: its request's bytes out and its reply's
/// bytes back, at the link's baud.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampleWindow {
    request: Duration,
    reply: Duration,
}

impl SampleWindow {
    /// The window of a transaction whose request takes `request` on the wire and whose reply
    /// takes `reply`.
    pub fn new(request: Duration, reply: Duration) -> Self {
        Self { request, reply }
    }

    /// When a board took the counts of a transaction sent at `sent` whose reply ended at
    /// `end`, and the width of the span it can have taken them in: after its request landed
    /// and before its reply began, or the whole transaction on a link faster than its baud
    /// (a pseudo-terminal).
    pub fn taken(&self, sent: Duration, end: Duration) -> (Duration, Duration) {
        let took = end.saturating_sub(sent);
        // The wire times are rounded to whole nanoseconds: a transaction that took them
        // exactly must not read as one faster than its baud.
        let (lo, hi) = if took + Duration::from_micros(1) >= self.request + self.reply {
            let lo = sent + self.request;
            (lo, end.saturating_sub(self.reply).max(lo))
        } else {
            (sent, end.max(sent))
        };
        (lo + (hi - lo) / 2, hi - lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn us(v: u64) -> Duration {
        Duration::from_micros(v)
    }

    #[test]
    fn a_read_is_stamped_in_the_middle_of_the_span_its_board_can_have_taken_it_in() {
        // At 115200 baud cmd 78 is 2 bytes out (173.6 µs) and 10 back (868.1 µs).
        let wire = SampleWindow::new(Duration::from_nanos(173_611), Duration::from_nanos(868_056));
        let sent = us(10_000);
        // On time: the board took the counts as the request landed.
        let (at, spread) = wire.taken(sent, sent + us(1_042));
        assert!(spread < us(2), "{spread:?}");
        assert!(at.abs_diff(sent + us(174)) < us(2), "{at:?}");
        // Held 3 ms on the way out or back: either end of those 3 ms.
        let (at, spread) = wire.taken(sent, sent + us(4_042));
        assert!(spread.abs_diff(us(3_000)) < us(2), "{spread:?}");
        assert!(at.abs_diff(sent + us(1_674)) < us(2), "{at:?}");
        // Faster than the baud (a pseudo-terminal): anywhere in the transaction.
        let (at, spread) = wire.taken(sent, sent + us(150));
        assert_eq!((at, spread), (sent + us(75), us(150)));
    }

    #[test]
    fn delta_of_plain_moves_is_the_difference() {
        assert_eq!(count_delta(100, 350), 250);
        assert_eq!(count_delta(350, 100), -250);
        assert_eq!(count_delta(-5, 5), 10);
    }

    #[test]
    fn delta_across_the_positive_wrap_is_small_and_positive() {
        assert_eq!(count_delta(i32::MAX - 2, i32::MIN + 3), 6);
    }

    #[test]
    fn delta_across_the_negative_wrap_is_small_and_negative() {
        assert_eq!(count_delta(i32::MIN + 1, i32::MAX - 1), -3);
    }

    proptest::proptest! {
        #[test]
        fn delta_undoes_a_wrapping_move(start: i32, step in -(1i64 << 31) + 1..(1i64 << 31)) {
            let moved = i32::try_from(step).unwrap();
            let now = start.wrapping_add(moved);
            proptest::prop_assert_eq!(count_delta(start, now), step);
        }
    }
}
