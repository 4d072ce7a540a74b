//! The host a simulated loop runs on: how the link and the host differ from ideal ones, and
//! [`HostClock`], which wakes a loop on any [`Clock`] as such a host would (late at random, or
//! where a real-time run woke).

use std::time::Duration;

use rand::{RngExt as _, SeedableRng as _};
use rand_xorshift::XorShiftRng;
use roboclaw_driver::Clock;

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
pub const ON_TIME: Duration = Duration::from_millis(1);

/// Each cycle of a run but the first, from its cycles' start times (s from its start): (when
/// it was due, when it started), s. A cycle is due a period after the one before it started:
/// the runner lays its period grid afresh after an overrun, so a stall shows as one late
/// cycle and the next is due a period after it.
pub fn due_and_started(times_s: &[f64], period_s: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
    times_s.windows(2).map(move |w| (w[0] + period_s, w[1]))
}

/// The wake-ups of a real-time run, to be lived again in virtual time: a run through the real
/// binaries and its virtual twin then see the same host, and differ only by the link.
#[derive(Debug, Clone, PartialEq)]
pub struct WakeReplay {
    period_s: f64,
    /// When each of the run's cycles started, s from the run's start.
    times_s: Vec<f64>,
}

impl WakeReplay {
    /// From the start times of a run's cycles (s from its start, as its telemetry has them)
    /// at a loop period of `period_s`.
    pub fn from_cycle_times(times_s: &[f64], period_s: f64) -> Self {
        Self {
            period_s,
            times_s: times_s.to_vec(),
        }
    }

    /// The cycles that started later than [`ON_TIME`] after they were due
    /// ([`due_and_started`]): (due, started), from the run's start.
    pub fn late_cycles(&self) -> Vec<(Duration, Duration)> {
        due_and_started(&self.times_s, self.period_s)
            .map(|(due, started)| {
                (
                    Duration::from_secs_f64(due),
                    Duration::from_secs_f64(started),
                )
            })
            .filter(|&(due, started)| started > due + ON_TIME)
            .collect()
    }
}

/// A clock whose wake-ups come as a host's do: over `C` (in simulation the bus's
/// [`roboclaw_driver::VirtualTime`]), each sleep ending on time, late at random, or where a
/// replayed run's did.
#[derive(Debug, Clone)]
pub struct HostClock<C> {
    inner: C,
    late: Option<(LateWakeups, XorShiftRng)>,
    replay: Option<Replaying>,
}

/// A replay under way: the loop's start (known at its first sleep) and the cycle the next
/// wake-up starts.
#[derive(Debug, Clone)]
struct Replaying {
    replay: WakeReplay,
    start: Option<Duration>,
    next: usize,
}

impl<C: Clock> HostClock<C> {
    /// A clock reading (and sleeping on) `inner`, waking on time.
    pub fn new(inner: C) -> Self {
        Self {
            inner,
            late: None,
            replay: None,
        }
    }

    /// A clock over `inner` waking as `link`'s host does (its late wake-ups and replay).
    pub fn for_link(inner: C, link: &LinkOptions) -> Self {
        let mut clock = Self::new(inner);
        if let Some(late) = link.late_wakeups {
            clock = clock.with_late_wakeups(late);
        }
        if let Some(replay) = &link.replay {
            clock = clock.with_replay(replay.clone());
        }
        clock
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

    /// When the replayed run started the cycle this wake-up at `deadline` starts, if that
    /// was later than the deadline by more than a wake-up's jitter: the n-th sleep of the loop
    /// starts its (n+1)-th cycle, in both runs.
    fn replayed_wake(&mut self, deadline: Duration) -> Option<Duration> {
        let r = self.replay.as_mut()?;
        let period = Duration::from_secs_f64(r.replay.period_s);
        let start = *r.start.get_or_insert(deadline.saturating_sub(period));
        r.next += 1;
        let began = start + Duration::from_secs_f64(*r.replay.times_s.get(r.next)?);
        (began > deadline + ON_TIME).then_some(began)
    }
}

impl<C: Clock> Clock for HostClock<C> {
    fn now(&self) -> Duration {
        self.inner.now()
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
        self.inner.sleep_until(wake);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use roboclaw_driver::VirtualTime;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn a_replay_keeps_the_late_cycles_of_a_run_and_when_each_was_due() {
        // On time, on time, a cycle stalled until 62 ms (due at 30), then one started at once
        // after it overran, and the grid laid from there.
        let replay =
            WakeReplay::from_cycle_times(&[0.0, 0.0101, 0.0200, 0.062, 0.0673, 0.0773], 0.01);
        assert_eq!(replay.late_cycles(), vec![(ms(30), ms(62))]);
    }

    #[test]
    fn the_clock_wakes_where_the_replayed_run_did_and_on_time_elsewhere() {
        // Woken 32 ms late at 62 ms; that cycle overran, so the next began at once (67.3 ms)
        // and the grid was laid from it; later a wake-up 2.7 ms late (90 ms, due 87.3).
        let starts = [0.0, 0.01, 0.02, 0.062, 0.0673, 0.0773, 0.09];
        let replay = WakeReplay::from_cycle_times(&starts, 0.01);
        let us = Duration::from_micros;
        assert_eq!(
            replay.late_cycles(),
            vec![(ms(30), ms(62)), (us(87_300), ms(90))]
        );
        let time = VirtualTime::new();
        // The loop starts 7 ms into virtual time (start-up traffic before it).
        time.advance_to(ms(7));
        let mut clock = HostClock::new(time.clone()).with_replay(replay);
        let mut wakes = Vec::new();
        // The twin's runner asks for the same deadlines: each boundary, and at once after the
        // overrun.
        for deadline in [ms(10), ms(20), ms(30), us(67_300), us(77_300), us(87_300)] {
            clock.sleep_until(ms(7) + deadline);
            wakes.push(clock.now() - ms(7));
        }
        assert_eq!(
            wakes,
            [ms(10), ms(20), ms(62), us(67_300), us(77_300), ms(90)]
        );
    }
}
