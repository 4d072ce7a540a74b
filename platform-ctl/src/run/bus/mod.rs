//! The hardware the control loop drives: six encoders to read and six motors to command,
//! spread over RoboClaw controllers on one shared link or on several ports.
//!
//! Two traits, as a hardware interface with a lifecycle has them: [`HardwareLifecycle`] is
//! what start-up does once before the first cycle (configure the boards, arm their serial
//! timeout, activate with the counts) and every exit does after the last (stop all), and
//! [`CyclicBus`] is what each cycle does (read the legs, write the duties). [`LegBus`] is
//! both, for a caller that runs a whole run.
//!
//! [`ClientBus`] talks to every controller through one sync [`roboclaw_driver::Client`] (a
//! TTL bus, a single pty, or the bench's in-memory transport); [`PortsBus`] polls several
//! ports at once with the async client, so a cycle costs the slowest port's round trips, not
//! the sum of them. Both run the same operations, written once, on each port.

use std::time::Duration;

use roboclaw_driver::Firmware;

use crate::pose::LEGS;

mod client_bus;
mod error;
mod port;
mod ports_bus;
mod slot;

pub use client_bus::ClientBus;
pub use encoder_io::{count_delta, SampledCounts};
pub use error::{BusError, BusErrorKind, BusOp};
pub use ports_bus::{PortsBus, MAX_PORTS};
pub use slot::{slots_from_config, ControllerSlot};

/// The least reply timeout of the start-up's reads (version text, duty accelerations): they
/// come before the serial timeout is armed and before any motion, so the cycle's bound on a
/// transaction does not apply, and the version's 50 bytes take 4.3 ms of wire at 115200 baud
/// alone.
pub const SET_UP_TIMEOUT: Duration = Duration::from_millis(50);

/// What is done to the hardware once around the cycles: configure, arm and activate before
/// the first, deactivate after the last (and after any failure on the way).
pub trait HardwareLifecycle {
    /// Configure: reads every controller's firmware version and default duty acceleration,
    /// and sets the latter to `duty_accel` where it differs (checked by reading it back).
    fn set_up_boards(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError>;
    /// Arm: every controller's serial watchdog (cmd 14), so a loop that stops talking stops
    /// the motors.
    fn arm_serial_timeout(&mut self, timeout: Duration) -> Result<(), BusError>;
    /// Activate: sets every leg's encoder count (to the home pose's, or the end stops').
    fn set_counts(&mut self, counts: &[i32; LEGS]) -> Result<(), BusError>;
    /// Deactivate: sends duty 0 to every channel; tries every controller even when one fails
    /// and reports the first failure.
    fn stop_all(&mut self) -> Result<(), BusError>;
}

/// What the loop does with the hardware each cycle: read every leg, write every duty.
pub trait CyclicBus {
    /// Reads every leg's encoder count.
    fn read_counts(&mut self) -> Result<[i32; LEGS], BusError> {
        self.read_counts_sampled(&|| Duration::ZERO)
            .map(|s| s.counts)
    }
    /// Reads every leg's encoder count and when its board took it, as `now` (the runner's
    /// clock) tells time.
    fn read_counts_sampled(
        &mut self,
        now: &dyn Fn() -> Duration,
    ) -> Result<SampledCounts, BusError>;
    /// Commands every leg's duty (±32767 = ±supply) at the boards' default duty acceleration.
    fn write_duties(&mut self, duties: &[i16; LEGS]) -> Result<(), BusError> {
        self.write_ramped_duties(duties, &[None; LEGS])
    }
    /// Commands every leg's duty, ramped at its own duty acceleration where one is given
    /// (cmd 54 to a controller with one, cmd 34 to the others).
    fn write_ramped_duties(
        &mut self,
        duties: &[i16; LEGS],
        accels: &[Option<u32>; LEGS],
    ) -> Result<(), BusError>;
    /// Retries spent by the bus since it was opened.
    fn retries(&self) -> u64;
}

/// Six encoders and six motors, in leg order (index 0 is leg 1): the cycle's reads and
/// writes with the lifecycle around them.
pub trait LegBus: HardwareLifecycle + CyclicBus {}

impl<B: HardwareLifecycle + CyclicBus + ?Sized> LegBus for B {}

impl<B: HardwareLifecycle + ?Sized> HardwareLifecycle for &mut B {
    fn set_up_boards(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError> {
        (**self).set_up_boards(duty_accel)
    }
    fn arm_serial_timeout(&mut self, timeout: Duration) -> Result<(), BusError> {
        (**self).arm_serial_timeout(timeout)
    }
    fn set_counts(&mut self, counts: &[i32; LEGS]) -> Result<(), BusError> {
        (**self).set_counts(counts)
    }
    fn stop_all(&mut self) -> Result<(), BusError> {
        (**self).stop_all()
    }
}

impl<B: CyclicBus + ?Sized> CyclicBus for &mut B {
    fn read_counts_sampled(
        &mut self,
        now: &dyn Fn() -> Duration,
    ) -> Result<SampledCounts, BusError> {
        (**self).read_counts_sampled(now)
    }
    fn write_ramped_duties(
        &mut self,
        duties: &[i16; LEGS],
        accels: &[Option<u32>; LEGS],
    ) -> Result<(), BusError> {
        (**self).write_ramped_duties(duties, accels)
    }
    fn retries(&self) -> u64 {
        (**self).retries()
    }
}

/// What start-up found on one controller, and what it set.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BoardSetup {
    /// Packet serial address.
    pub address: u8,
    /// Cmd 21's text.
    pub version: String,
    /// The firmware it names, and the status width that gives.
    pub firmware: Firmware,
    /// Default duty accelerations (M1, M2) the board held, duty counts per second.
    pub found_duty_accel: (u32, u32),
    /// The default duty acceleration both channels run at now.
    pub duty_accel: u32,
}

impl BoardSetup {
    /// The board's facts from its version text and duty accelerations as found and as set.
    pub fn new(address: u8, version: String, found: (u32, u32), duty_accel: u32) -> Self {
        Self {
            address,
            firmware: Firmware::from_version_text(&version),
            version,
            found_duty_accel: found,
            duty_accel,
        }
    }

    /// Whether start-up changed the duty acceleration.
    pub fn changed_duty_accel(&self) -> bool {
        self.found_duty_accel != (self.duty_accel, self.duty_accel)
    }
}

impl std::fmt::Display for BoardSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "controller {:#04X}: {}",
            self.address,
            self.version.trim_end()
        )?;
        write!(f, " ({})", self.firmware)?;
        let (m1, m2) = self.found_duty_accel;
        if self.changed_duty_accel() {
            write!(
                f,
                "; duty accel M1 {m1}, M2 {m2} found, set to {}",
                self.duty_accel
            )
        } else {
            write!(f, "; duty accel {} as found", self.duty_accel)
        }
    }
}
