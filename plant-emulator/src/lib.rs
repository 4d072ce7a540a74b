//! plant-emulator: the identified actuator model of the seed paper, stepped in virtual time.
//!
//! - [`config`]: the `[plant]` and `[actuator]` sections of `config/platform.toml`.
//! - [`plant`]: six legs of eq. 9 integrated to length (eq. 15) with the dead zone of eq. 14,
//!   end stops, RoboClaw-like encoders, optional seeded noise and ripple. Pure: no I/O, no
//!   threads, no wall clock.

pub mod config;
pub mod plant;

pub use config::{
    ActuatorConfig, Config, ConfigError, ConfigErrorKind, NoiseConfig, PlantConfig, RippleConfig,
};
pub use plant::{
    effective_voltage, voltage_from_duty, LegId, LegReading, Plant, PlantError, PlantErrorKind,
    DUTY_FULL_SCALE, LEG_COUNT,
};
