//! The platform description read from `config/platform.toml`: one schema for every binary,
//! validated once at load with one set of rules.
//!
//! Degrees appear only here: [`Config::dimensions`] hands the geometry its half-angles in
//! radians. Unknown sections and unknown keys are errors, so typos are caught. Values that
//! follow from others (the home pose's stroke) are computed, never configured.

mod error;
mod sections;
#[cfg(test)]
mod tests;
mod validate;

use std::path::Path;

use thiserror::Error;

pub use error::{ConfigError, ConfigErrorKind};
pub use sections::{
    parse_firmware, ActuatorConfig, Config, ControlConfig, ControllerConfig, EmulatorSettings,
    GeometryConfig, LinkConfig, ModelSource, NoiseConfig, PlantConfig, RippleConfig, SafetyConfig,
    DEFAULT_DUTY_ACCEL, DEFAULT_FIRMWARE,
};

use crate::actuator::ActuatorModel;
use crate::calibration::Calibration;
use crate::channel::Channel;
use crate::deadzone::DeadZone;
use crate::geometry::{Dimensions, Geometry};

/// Packet serial addresses a RoboClaw can take (modes 7..14 select 0x80..0x87).
pub const ROBOCLAW_ADDRESSES: std::ops::RangeInclusive<u8> = 0x80..=0x87;

/// The RoboClaw serial timeout (cmd 14) is one byte in units of 100 ms.
pub const SERIAL_TIMEOUT_UNIT_MS: u64 = 100;

/// Largest serial timeout cmd 14 can arm: 255 units of 100 ms.
pub const SERIAL_TIMEOUT_MAX_MS: u64 = 255 * SERIAL_TIMEOUT_UNIT_MS;

/// Longest `[link] timeout_ms`: a reply later than a second is a board that is not there.
pub const LINK_TIMEOUT_MAX_MS: u64 = 1000;

/// Most `[link] retries`: past a few, a retry only delays the stop a dead link calls for.
pub const LINK_RETRIES_MAX: u32 = 10;

/// The repository's `config/platform.toml`, as shipped.
pub const SHIPPED_TOML: &str = include_str!("../../../config/platform.toml");

impl Config {
    /// The repository's `config/platform.toml` (the defaults tests and benches start from).
    pub fn shipped() -> Self {
        Self::from_toml_str(SHIPPED_TOML)
            .expect("config/platform.toml is valid: platform-model's tests load it")
    }

    /// Reads, parses and validates the config at `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|e| e.in_file(path))
    }

    /// Parses and validates config text.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let config: Config = toml::from_str(text).map_err(|e| ConfigError::parse(text, &e))?;
        config.validate()?;
        Ok(config)
    }

    /// The platform's dimensions in mm and radians.
    pub fn dimensions(&self) -> Dimensions {
        Dimensions {
            base_radius_mm: self.geometry.base_radius_mm,
            platform_radius_mm: self.geometry.platform_radius_mm,
            base_half_angle_rad: self.geometry.base_half_angle_deg.to_radians(),
            platform_half_angle_rad: self.geometry.platform_half_angle_deg.to_radians(),
            home_height_mm: self.geometry.home_height_mm,
            retracted_length_mm: self.actuator.retracted_length_mm,
            stroke_mm: self.actuator.stroke_mm,
        }
    }

    /// The geometry with its joint positions, from `[geometry]` and `[actuator]`.
    pub fn geometry(&self) -> Result<Geometry, ConfigError> {
        Geometry::new(self.dimensions()).map_err(|e| {
            let key = match e.field {
                "base_radius_mm" | "platform_radius_mm" | "home_height_mm" => {
                    format!("geometry.{}", e.field)
                }
                "base_half_angle_rad" => "geometry.base_half_angle_deg".to_owned(),
                "platform_half_angle_rad" => "geometry.platform_half_angle_deg".to_owned(),
                other => format!("actuator.{other}"),
            };
            ConfigError::invalid(key, e.requirement)
        })
    }

    /// The actuator model: `[plant]`'s a, omega, k1, k2, or eq. 16's constants when the config
    /// has no `[plant]` section (see [`Config::model_source`]).
    pub fn actuator_model(&self) -> ActuatorModel {
        self.plant_section().model()
    }

    /// `[plant]` as given, or eq. 16's model with the emulator's defaults when it is absent.
    pub fn plant_section(&self) -> PlantConfig {
        self.plant.clone().unwrap_or_default()
    }

    /// The dead zone of eq. 14 from `[actuator]`.
    pub fn dead_zone(&self) -> DeadZone {
        self.actuator.dead_zone()
    }

    /// The stroke every leg has at the home pose, mm: the IK of `[geometry]` (all six are equal,
    /// the layout being 3-fold symmetric). The emulator powers up here.
    pub fn home_stroke_mm(&self) -> Result<f64, ConfigError> {
        let geometry = self.geometry()?;
        let strokes = geometry.strokes(&geometry.home_pose()).map_err(|e| {
            ConfigError::invalid(
                "geometry.home_height_mm",
                format!("home pose unreachable: {e}"),
            )
        })?;
        Ok(strokes[0])
    }

    /// Where [`Config::actuator_model`] comes from.
    pub fn model_source(&self) -> ModelSource {
        if self.plant.is_some() {
            ModelSource::PlantSection
        } else {
            ModelSource::PaperFallback
        }
    }

    /// The calibration line of eq. 8 from `[actuator]`.
    pub fn calibration(&self) -> Calibration {
        Calibration::new(self.actuator.mm_per_count, self.actuator.offset_mm)
    }

    /// The controller and channel that drive `leg` (1-based), if any does.
    pub fn leg_channel(&self, leg: usize) -> Option<LegChannel> {
        self.controllers.iter().find_map(|c| {
            if c.m1_leg == leg {
                Some(LegChannel {
                    address: c.address,
                    channel: Channel::M1,
                })
            } else if c.m2_leg == leg {
                Some(LegChannel {
                    address: c.address,
                    channel: Channel::M2,
                })
            } else {
                None
            }
        })
    }

    /// The leg (1-based) that `channel` of the controller at `address` drives, if any.
    ///
    /// With controllers sharing an address on different ports, the first in file order wins;
    /// use [`Config::leg_on_port`] to tell them apart.
    pub fn leg_of(&self, address: u8, channel: Channel) -> Option<usize> {
        self.controllers
            .iter()
            .find(|c| c.address == address)
            .map(|c| Self::leg_on(c, channel))
    }

    /// The leg (1-based) that `channel` of the controller at (`port`, `address`) drives, if any.
    pub fn leg_on_port(&self, port: &str, address: u8, channel: Channel) -> Option<usize> {
        self.controllers
            .iter()
            .find(|c| c.address == address && c.port == port)
            .map(|c| Self::leg_on(c, channel))
    }

    fn leg_on(c: &ControllerConfig, channel: Channel) -> usize {
        match channel {
            Channel::M1 => c.m1_leg,
            Channel::M2 => c.m2_leg,
        }
    }

    /// The control period, s.
    pub fn control_period_s(&self) -> f64 {
        1.0 / self.control.rate_hz
    }

    /// Points the controllers at the ports of a `--port` list: one path for all, or one per
    /// controller in file order (comma-separated).
    pub fn set_ports(&mut self, list: &str) -> Result<(), PortListError> {
        let ports: Vec<&str> = list.split(',').map(str::trim).collect();
        if ports.iter().any(|p| p.is_empty()) {
            return Err(PortListError::EmptyEntry(list.to_owned()));
        }
        match ports.len() {
            1 => {
                for c in &mut self.controllers {
                    c.port = ports[0].to_owned();
                }
            }
            n if n == self.controllers.len() => {
                for (c, p) in self.controllers.iter_mut().zip(&ports) {
                    c.port = (*p).to_owned();
                }
            }
            given => {
                return Err(PortListError::Count {
                    given,
                    controllers: self.controllers.len(),
                })
            }
        }
        Ok(())
    }
}

/// Where a leg's motor and encoder are: which controller, which channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LegChannel {
    /// The controller's packet serial address.
    pub address: u8,
    /// The channel on that controller.
    pub channel: Channel,
}

/// A `--port` list that does not fit the config's controllers.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum PortListError {
    /// An entry of the list is empty (`a,,b`, a trailing comma).
    #[error("--port `{0}` has an empty entry")]
    EmptyEntry(String),
    /// Neither one port nor one per controller.
    #[error("--port lists {given} ports but the config has {controllers} controllers")]
    Count {
        /// Ports in the list.
        given: usize,
        /// Controllers in the config.
        controllers: usize,
    },
}
