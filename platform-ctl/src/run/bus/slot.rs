//! Where a controller sits on the bus (its address, port and legs), and when a read's counts
//! were taken on the wire.

use std::time::Duration;

use roboclaw_driver::Request;

use crate::config::{Config, ControllerConfig};
use crate::pose::LEGS;
use crate::run::bus::{BusError, BusOp};
use crate::run::link;

/// The wire times of one cmd 78 transaction at a link's baud.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct ReadWire {
    request: Duration,
    reply: Duration,
}

impl ReadWire {
    pub(super) fn at(baud: u32) -> Self {
        let (request, reply) = link::transaction_s(link::READ_COMMAND, baud);
        Self {
            request: Duration::from_secs_f64(request),
            reply: Duration::from_secs_f64(reply),
        }
    }

    /// When a board took the counts of a transaction sent at `sent` whose reply ended at
    /// `end`, and the width of the span it can have taken them in: after its request landed
    /// and before its reply began, or the whole transaction on a link faster than its baud
    /// (a pseudo-terminal).
    pub(super) fn taken(&self, sent: Duration, end: Duration) -> (Duration, Duration) {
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

/// One controller as the bus sees it: its address and the leg indices (0-based) of M1 and M2.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControllerSlot {
    /// Packet serial address.
    pub address: u8,
    /// Port it is on (for error messages).
    pub port: String,
    /// Leg index (0-based) of M1 and M2.
    pub legs: [usize; 2],
}

impl ControllerSlot {
    /// The slot for a controller of the config.
    pub fn from_config(c: &ControllerConfig) -> Self {
        Self {
            address: c.address,
            port: c.port.clone(),
            legs: [c.m1_leg - 1, c.m2_leg - 1],
        }
    }

    pub(super) fn error(&self, op: BusOp, source: roboclaw_driver::Error) -> BusError {
        BusError::Controller {
            address: self.address,
            port: self.port.clone(),
            legs: [self.legs[0] + 1, self.legs[1] + 1],
            op,
            source,
        }
    }

    /// A read-back of cmd 81 that does not show the duty acceleration just set: the board
    /// kept another value, which the run must not rely on.
    pub(super) fn check_kept(
        &self,
        read_back: (u32, u32),
        duty_accel: u32,
    ) -> Result<(), BusError> {
        if read_back == (duty_accel, duty_accel) {
            return Ok(());
        }
        Err(BusError::NotKept {
            address: self.address,
            port: self.port.clone(),
            legs: [self.legs[0] + 1, self.legs[1] + 1],
            wanted: duty_accel,
            read_back,
        })
    }

    pub(super) fn pair<T: Copy>(&self, values: &[T; LEGS]) -> (T, T) {
        (values[self.legs[0]], values[self.legs[1]])
    }

    /// This controller's duty write: cmd 34 when both its legs ramp at the default duty
    /// acceleration, else cmd 54 with `default_accel` for a leg that gives none.
    pub(super) fn duty_request(
        &self,
        duties: &[i16; LEGS],
        accels: &[Option<u32>; LEGS],
        default_accel: u32,
    ) -> Request {
        let (m1, m2) = self.pair(duties);
        match self.pair(accels) {
            (None, None) => Request::DutyM1M2 { m1, m2 },
            (a1, a2) => Request::DutyAccelM1M2 {
                m1_duty: m1,
                m1_accel: a1.unwrap_or(default_accel),
                m2_duty: m2,
                m2_accel: a2.unwrap_or(default_accel),
            },
        }
    }
}

/// The controllers of `config`, checked to cover every leg exactly once.
pub fn slots_from_config(config: &Config) -> Result<Vec<ControllerSlot>, BusError> {
    let slots: Vec<ControllerSlot> = config
        .controllers
        .iter()
        .map(ControllerSlot::from_config)
        .collect();
    let mut seen = [false; LEGS];
    for s in &slots {
        for &leg in &s.legs {
            match seen.get_mut(leg) {
                Some(flag) if !*flag => *flag = true,
                _ => {
                    return Err(BusError::Config(format!(
                        "leg {} is mapped twice or out of range",
                        leg + 1
                    )))
                }
            }
        }
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        return Err(BusError::Config(format!("leg {} has no controller", k + 1)));
    }
    Ok(slots)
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
        let wire = ReadWire::at(115_200);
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
}
