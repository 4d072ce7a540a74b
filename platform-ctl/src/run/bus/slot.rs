//! Where a controller sits on the bus (its address, port and legs), and when a read's counts
//! were taken on the wire.

use std::time::Duration;

use encoder_io::SampleWindow;
use roboclaw_driver::Request;

use crate::config::{Config, ControllerConfig};
use crate::pose::LEGS;
use crate::run::bus::{BusError, BusOp};
use crate::run::link;

/// The wire times of one cmd 78 transaction at a link's baud.
pub(super) fn read_window(baud: u32) -> SampleWindow {
    let (request, reply) = link::transaction_s(link::READ_COMMAND, baud);
    SampleWindow::new(
        Duration::from_secs_f64(request),
        Duration::from_secs_f64(reply),
    )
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

    #[test]
    fn an_on_time_read_at_115200_baud_is_stamped_as_its_2_byte_request_lands() {
        // Cmd 78 is 2 bytes out (173.6 µs at 10 bits a byte) and 10 back (868.1 µs).
        let sent = Duration::from_millis(10);
        let (at, spread) = read_window(115_200).taken(sent, sent + Duration::from_micros(1_042));
        assert!(spread < Duration::from_micros(2), "{spread:?}");
        let expected = sent + Duration::from_micros(174);
        assert!(at.abs_diff(expected) < Duration::from_micros(2), "{at:?}");
    }
}
