//! Time, once for every layer: the driver's reply deadlines, the emulator's bus, the control
//! loop and the bench all read a [`Clock`]; against hardware it is the [`WallClock`], in
//! simulation the shared [`VirtualTime`] (docs/architecture.md, "Time").

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

/// A source of monotonic time that a loop can wait on.
pub trait Clock {
    /// Time elapsed since the clock's epoch.
    fn now(&self) -> Duration;
    /// Block (or, in virtual time, advance) until `deadline` has been reached.
    fn sleep_until(&mut self, deadline: Duration);
}

/// Wall-clock time from a monotonic [`Instant`] taken at construction.
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    epoch: Instant,
}

impl WallClock {
    /// A clock whose epoch is now.
    pub fn new() -> Self {
        Self {
            epoch: Instant::now(),
        }
    }
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for WallClock {
    fn now(&self) -> Duration {
        self.epoch.elapsed()
    }

    fn sleep_until(&mut self, deadline: Duration) {
        let now = self.now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
    }
}

/// Monotonic wall-clock time since a process-wide epoch (the first call): the default
/// [`crate::Transport::now`].
pub fn wall_clock_now() -> Duration {
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    EPOCH.get_or_init(Instant::now).elapsed()
}

/// A shared virtual clock, in nanoseconds since the start of the run; clones share the time,
/// so a simulated bus and the loop driving it see one clock. Sleeping moves it.
#[derive(Debug, Clone, Default)]
pub struct VirtualTime(Arc<AtomicU64>);

impl VirtualTime {
    /// A clock at time zero.
    pub fn new() -> Self {
        Self::default()
    }

    /// The current virtual time.
    pub fn now(&self) -> Duration {
        Duration::from_nanos(self.0.load(Ordering::SeqCst))
    }

    /// Moves the time forward to `t`; a `t` in the past leaves it unchanged.
    pub fn advance_to(&self, t: Duration) {
        let nanos = u64::try_from(t.as_nanos()).unwrap_or(u64::MAX);
        self.0.fetch_max(nanos, Ordering::SeqCst);
    }

    /// Moves the time forward by `dt`.
    pub fn advance(&self, dt: Duration) {
        self.advance_to(self.now().saturating_add(dt));
    }
}

impl Clock for VirtualTime {
    fn now(&self) -> Duration {
        VirtualTime::now(self)
    }

    fn sleep_until(&mut self, deadline: Duration) {
        self.advance_to(deadline);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_clock_sleeps_at_least_until_the_deadline() {
        let mut clock = WallClock::new();
        let deadline = clock.now() + Duration::from_millis(5);
        clock.sleep_until(deadline);
        assert!(clock.now() >= deadline);
    }

    #[test]
    fn wall_clock_does_not_sleep_for_a_past_deadline() {
        let mut clock = WallClock::new();
        std::thread::sleep(Duration::from_millis(2));
        let before = clock.now();
        clock.sleep_until(Duration::ZERO);
        assert!(clock.now() - before < Duration::from_millis(50));
    }

    #[test]
    fn virtual_time_jumps_to_a_deadline_never_back_and_clones_share_it() {
        let mut time = VirtualTime::new();
        let seen = time.clone();
        Clock::sleep_until(&mut time, Duration::from_millis(10));
        assert_eq!(seen.now(), Duration::from_millis(10));
        Clock::sleep_until(&mut time, Duration::from_millis(3));
        assert_eq!(Clock::now(&seen), Duration::from_millis(10));
        seen.advance(Duration::from_millis(2));
        assert_eq!(time.now(), Duration::from_millis(12));
    }
}
