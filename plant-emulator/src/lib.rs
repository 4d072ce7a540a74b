//! plant-emulator: the identified actuator model of the seed paper, stepped in virtual time.
//!
//! - [`config`]: the plant's sections of `config/platform.toml` (platform-model's schema).
//! - [`plant`]: six legs of eq. 9 integrated to length (eq. 15) with the dead zone of eq. 14,
//!   end stops, RoboClaw-like encoders, optional seeded noise and ripple. Pure: no I/O, no
//!   threads, no wall clock.
//! - [`device_config`]: `[[controllers]]` and `[emulator]`, the controllers' part of the config.
//! - [`controller`] / [`devices`]: emulated RoboClaws answering the driver's typed requests.
//! - [`faults`], [`trace`], [`emulator`]: timestamped bytes in, one buffer per reply out.
//! - [`line`]: when each byte a client wrote lands on a UART line at its baud.
//! - [`limits`]: the bounds of the line and fault parameters, and their parsers.
//! - [`bus`]: the in-memory bus in virtual time, a driver `Transport`.
//! - `process` (feature `process`): the binary as a child process that printed `ready`.

pub mod bus;
pub mod config;
pub mod controller;
pub mod device_config;
pub mod devices;
pub mod emulator;
pub mod faults;
pub mod limits;
pub mod line;
pub mod plant;
#[cfg(feature = "process")]
pub mod process;
pub mod trace;

pub use bus::{wire_time, SimBus, VirtualTime};
pub use config::{
    ActuatorConfig, Config, ConfigError, ConfigErrorKind, NoiseConfig, PlantConfig, RippleConfig,
};
pub use device_config::{ControllerConfig, EmulatorConfig, EmulatorSettings};
pub use devices::{Devices, VERSION};
pub use emulator::{Emulator, EmulatorError, EmulatorErrorKind, Wiring};
pub use faults::{Fault, FaultConfig, FaultConfigError, Faults, OutFrame};
pub use line::{ReplyLine, UartLine};
pub use plant::{LegId, LegReading, Plant, PlantError, PlantErrorKind, LEG_COUNT};
// Duty full scale is the platform model's (duty ↔ volts); re-exported for the emulator's users.
pub use platform_model::DUTY_FULL_SCALE;
pub use trace::{Direction, TraceRecord};
