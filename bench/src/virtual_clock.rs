//! The runner's clock in virtual time, and the host timing it can be given: late wake-ups
//! drawn at random, or the wake-ups of a real-time run replayed.

use std::time::Duration;

use plant_emulator::VirtualTime;
use platform_ctl::Clock;
use rand::{RngExt as _, SeedableRng as _};
use rand_xorshift::XorShiftRng;

/// How the in-memory link and the host differ from ideal ones, beyond the config's `[link]`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinkOptions {
    /// Fixed delay before every reply ([`plant_emulator::SimBus::with_latency`]).
    pub latency: Duration,
    /// Host wake-ups that come late, as a busy or virtualised host's do.
    pub late_wakeups: Option<LateWakeups>,
    /// The wake-ups of a real-time run, replayed.
    pub replay: Option<WakeReplay>,
}

/// A share of the loop's sleeps that overrun their deadline by up to a bound: what a host
/// that is not real-time does to the loop (on this project's 2-core VM, 2-5 % of cycles late
/// by up to 15-20 ms).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateWakeups {
    /// Share of the sleeps that wake late, 0-1.
    pub share: f64,
    /// The longest overrun; each late one is drawn uniformly up to it.
    pub max: Duration,
    /// Seed of the draws: the same seed wakes the same cycles late by the same amounts.
    pub seed: u64,
}

/// Lateness under which a real-time cycle counts as on time: the jitter of a wake-up.
const REPLAY_ON_TIME: Duration = Duration::from_millis(1);

/// The late cycles of a real-time run, to be lived again in virtual time: a run through the
/// real binaries and its virtual twin then see the same host, and differ only by the link.
#[derive(Debug, Clone, PartialEq)]
pub struct WakeReplay {
    period: Duration,
    /// (the period boundary a cycle was due at, when it started), from the run's start, for
    /// every cycle that started later than [`REPLAY_ON_TIME`] after its boundary.
    late: Vec<(Duration, Duration)>,
}

impl WakeReplay {
    /// From the start times of a run's cycles (s from its start, as its telemetry has them)
    /// at a loop period of `period_s`: each cycle was due at the first boundary after the one
    /// before it began (the runner re-phases after an overrun, so a stall shows as one late
    /// cycle).
    pub fn from_cycle_times(times_s: &[f64], period_s: f64) -> Self {
        let period = Duration::from_secs_f64(period_s);
        let late = times_s
            .windows(2)
            .filter_map(|w| {
                // The boundary the earlier cycle belongs to; its start is never before it, so
                // a hair of rounding must not put it one slot back.
                let slot = (w[0] / period_s + 1e-6).floor();
                let due = Duration::from_secs_f64((slot + 1.0) * period_s);
                let began = Duration::from_secs_f64(w[1]);
                (began > due + REPLAY_ON_TIME).then_some((due, began))
            })
            .collect();
        Self { period, late }
    }

    /// The late cycles: (due, started), from the run's start.
    pub fn late_cycles(&self) -> &[(Duration, Duration)] {
        &self.late
    }
}

/// The runner's clock in virtual time: reads the bus's [`VirtualTime`], and sleeping moves it.
#[derive(Debug, Clone)]
pub struct VirtualClock {
    time: VirtualTime,
    late: Option<(LateWakeups, XorShiftRng)>,
    replay: Option<Replaying>,
}

/// A replay under way: the loop's start (known at its first sleep) and the next late cycle.
#[derive(Debug, Clone)]
struct Replaying {
    replay: WakeReplay,
    start: Option<Duration>,
    next: usize,
}

impl VirtualClock {
    /// A clock reading (and advancing) `time`, waking on time.
    pub fn new(time: VirtualTime) -> Self {
        Self {
            time,
            late: None,
            replay: None,
        }
    }

    /// The same clock, waking late as `late` says.
    pub fn with_late_wakeups(mut self, late: LateWakeups) -> Self {
        self.late = Some((late, XorShiftRng::seed_from_u64(late.seed)));
        self
    }

    /// The same clock, waking late where `replay`'s run did. The loop's first sleep is taken
    /// to end its first period, which a virtual cycle (a few ms of wire) always does.
    pub fn with_replay(mut self, replay: WakeReplay) -> Self {
        self.replay = Some(Replaying {
            replay,
            start: None,
            next: 0,
        });
        self
    }

    /// When the replayed run started the cycle due at `deadline`, if it was late.
    fn replayed_wake(&mut self, deadline: Duration) -> Option<Duration> {
        let r = self.replay.as_mut()?;
        let period = r.replay.period;
        let start = *r.start.get_or_insert(deadline.saturating_sub(period));
        let due = deadline.saturating_sub(start);
        let half = period / 2;
        let late = &r.replay.late;
        while r.next < late.len() && late[r.next].0 + half < due {
            r.next += 1;
        }
        let &(at, began) = late.get(r.next)?;
        (at <= due + half).then(|| {
            r.next += 1;
            start + began
        })
    }
}

impl Clock for VirtualClock {
    fn now(&self) -> Duration {
        self.time.now()
    }

    fn sleep_until(&mut self, deadline: Duration) {
        let overrun = match &mut self.late {
            Some((late, rng)) => {
                let late_now = rng.random_bool(late.share.clamp(0.0, 1.0));
                let by = rng.random_range(0.0..=1.0);
                if late_now {
                    late.max.mul_f64(by)
                } else {
                    Duration::ZERO
                }
            }
            None => Duration::ZERO,
        };
        let wake = (deadline + overrun).max(self.replayed_wake(deadline).unwrap_or_default());
        self.time.advance_to(wake);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn a_replay_keeps_the_late_cycles_of_a_run_and_when_each_was_due() {
        // On time, on time, a cycle stalled until 62 ms (due at 30), then re-phased to 70.
        let replay = WakeReplay::from_cycle_times(&[0.0, 0.0101, 0.0200, 0.062, 0.070], 0.01);
        assert_eq!(replay.late_cycles(), &[(ms(30), ms(62))]);
    }

    #[test]
    fn the_clock_wakes_where_the_replayed_run_did_and_on_time_elsewhere() {
        let replay = WakeReplay::from_cycle_times(&[0.0, 0.01, 0.02, 0.062, 0.070, 0.085], 0.01);
        assert_eq!(replay.late_cycles(), &[(ms(30), ms(62)), (ms(80), ms(85))]);
        let time = VirtualTime::new();
        // The loop starts 7 ms into virtual time (start-up traffic before it).
        time.advance_to(ms(7));
        let mut clock = VirtualClock::new(time.clone()).with_replay(replay);
        let mut wakes = Vec::new();
        // The runner's deadlines: each period boundary after the last wake.
        for slot in [1, 2, 3, 7, 8] {
            clock.sleep_until(ms(7) + ms(10 * slot));
            wakes.push(clock.now() - ms(7));
        }
        assert_eq!(wakes, [ms(10), ms(20), ms(62), ms(70), ms(85)]);
    }
}
