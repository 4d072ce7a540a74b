//! The sections of `config/platform.toml` the emulated controllers read: `[[controllers]]`
//! (address and leg map) and the optional `[emulator]` (readings the plant does not model),
//! together with the plant's own `[plant]` and `[actuator]`.

use std::collections::BTreeSet;
use std::path::Path;

use roboclaw_driver::command::{FIRST_ADDRESS, LAST_ADDRESS};
use serde::Deserialize;

use crate::config::{finite, invalid, non_negative, read_config_text, Config, ConfigError};
use crate::plant::LegId;

/// One `[[controllers]]` entry: a RoboClaw's address and the legs on its two channels.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct ControllerConfig {
    /// Packet-serial address, 0x80 to 0x87.
    pub address: u8,
    /// Serial port the real controller appears on (the emulator makes its own ptys instead).
    #[serde(default)]
    pub port: Option<String>,
    /// Leg (1 to 6) driven by channel M1.
    pub m1_leg: u8,
    /// Leg (1 to 6) driven by channel M2.
    pub m2_leg: u8,
}

/// `[emulator]`: readings of a controller that the plant does not model; all optional.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default)]
pub struct EmulatorSettings {
    /// Logic battery voltage reported by cmd 25, in volts.
    pub logic_battery_v: f64,
    /// Board temperature reported by cmds 82/83, in °C.
    pub temperature_c: f64,
}

impl Default for EmulatorSettings {
    /// A 5.0 V logic supply (a USB-powered board) and a 25.0 °C board.
    fn default() -> Self {
        Self {
            logic_battery_v: 5.0,
            temperature_c: 25.0,
        }
    }
}

/// Everything the emulator reads from the platform config.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorConfig {
    /// The plant's sections (`[plant]`, `[actuator]`).
    pub plant: Config,
    /// The controllers on the bus, in config order.
    pub controllers: Vec<ControllerConfig>,
    /// Readings the plant does not model.
    pub settings: EmulatorSettings,
}

#[derive(Deserialize)]
struct RawSections {
    controllers: Vec<ControllerConfig>,
    #[serde(default)]
    emulator: EmulatorSettings,
}

impl EmulatorConfig {
    /// Parses and validates a platform config text.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let plant = Config::from_toml_str(text)?;
        let raw: RawSections = toml::from_str(text)?;
        let config = Self {
            plant,
            controllers: raw.controllers,
            settings: raw.emulator,
        };
        config.validate()?;
        Ok(config)
    }

    /// Reads, parses and validates a platform config file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        Self::from_toml_str(&read_config_text(path.as_ref())?)
    }

    /// The repository's default layout: 0x80..0x82 driving legs 1-2, 3-4, 5-6, default plant.
    pub fn three_controllers(plant: Config) -> Self {
        let controllers = (0u8..3)
            .map(|i| ControllerConfig {
                address: FIRST_ADDRESS + i,
                port: None,
                m1_leg: 2 * i + 1,
                m2_leg: 2 * i + 2,
            })
            .collect();
        Self {
            plant,
            controllers,
            settings: EmulatorSettings::default(),
        }
    }

    /// Checks addresses (valid, distinct), legs (valid, each driven once) and the settings.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.plant.validate()?;
        if self.controllers.is_empty() {
            return Err(invalid("controllers", "at least one entry", "none"));
        }
        let mut addresses = BTreeSet::new();
        let mut legs = BTreeSet::new();
        for c in &self.controllers {
            if !(FIRST_ADDRESS..=LAST_ADDRESS).contains(&c.address) {
                return Err(invalid(
                    "controllers.address",
                    "within 0x80..=0x87",
                    c.address,
                ));
            }
            if !addresses.insert(c.address) {
                return Err(invalid("controllers.address", "distinct", c.address));
            }
            for (key, leg) in [
                ("controllers.m1_leg", c.m1_leg),
                ("controllers.m2_leg", c.m2_leg),
            ] {
                if LegId::new(leg).is_err() {
                    return Err(invalid(key, "a leg number 1 to 6", leg));
                }
                if !legs.insert(leg) {
                    return Err(invalid(key, "driven by one channel only", leg));
                }
            }
        }
        let s = &self.settings;
        non_negative("emulator.logic_battery_v", s.logic_battery_v)?;
        finite("emulator.temperature_c", s.temperature_c)?;
        Ok(())
    }
}
