//! The board's default duty acceleration (cmds 81, 68, 69): read, set where it differs,
//! checked by reading it back.

use platform_model::Channel;
use roboclaw_driver::Clock;
use roboclaw_driver::{Motor, Transport, MAX_DUTY};

use super::error::{Phase, RecordError};
use super::plan::StepPlan;
use super::recorder::Recorder;

/// What the recorder found and left of a controller's default duty acceleration (cmds 81,
/// 68, 69).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DutyAccelSetup {
    /// The controller's address.
    pub address: u8,
    /// What the board held (M1, M2), duty counts/s.
    pub found: (u32, u32),
    /// What it holds now (M1, M2), read back, duty counts/s.
    pub in_effect: (u32, u32),
}

impl DutyAccelSetup {
    /// The acceleration in effect on `channel`, duty counts/s.
    pub fn on(&self, channel: Channel) -> u32 {
        match channel {
            Channel::M1 => self.in_effect.0,
            Channel::M2 => self.in_effect.1,
        }
    }
}

impl std::fmt::Display for DutyAccelSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ((m1, m2), (n1, n2)) = (self.found, self.in_effect);
        write!(
            f,
            "controller {:#04x}: default duty accel M1 {m1}, M2 {m2} duty counts/s",
            self.address
        )?;
        if self.found != self.in_effect {
            write!(f, " found, set to M1 {n1}, M2 {n2}")?;
        } else {
            write!(f, ", as found")?;
        }
        if n1 > 0 {
            let full_ms = f64::from(MAX_DUTY) / f64::from(n1) * 1e3;
            write!(f, " (M1: 0 to full duty in {full_ms:.1} ms)")?;
        }
        Ok(())
    }
}

impl<T: Transport, C: Clock> Recorder<T, C> {
    /// Reads the plan's controller's default duty accelerations (cmd 81) and, when the plan
    /// asks for one, sets it on both channels (cmds 68/69) where it differs, checked by reading
    /// it back; done once per controller, later calls give what the first found. Moves nothing.
    pub fn set_up_duty_accel(&mut self, plan: &StepPlan) -> Result<DutyAccelSetup, RecordError> {
        if let Some(done) = self.duty_accel.filter(|d| d.address == plan.address) {
            return Ok(done);
        }
        let link = |error| RecordError::Link {
            phase: Phase::DutyAccel,
            error,
        };
        let address = plan.address;
        let found = self
            .client
            .read_default_duty_accels(address)
            .map_err(link)?;
        let in_effect = match plan.duty_accel {
            Some(wanted) if found != (wanted, wanted) => {
                for motor in [Motor::M1, Motor::M2] {
                    self.client
                        .set_default_duty_accel(address, motor, wanted)
                        .map_err(link)?;
                }
                let read_back = self
                    .client
                    .read_default_duty_accels(address)
                    .map_err(link)?;
                if read_back != (wanted, wanted) {
                    return Err(RecordError::DutyAccelNotKept {
                        address,
                        wanted,
                        read_back,
                    });
                }
                read_back
            }
            _ => found,
        };
        let setup = DutyAccelSetup {
            address,
            found,
            in_effect,
        };
        self.duty_accel = Some(setup);
        Ok(setup)
    }
}
