//! The platform description read from `config/platform.toml`, validated once at load.
//!
//! Degrees appear only here: [`Config::dimensions`] hands the geometry its half-angles in
//! radians. Sections this crate does not read are ignored; unknown keys inside the sections it
//! reads are errors, so typos are caught. `[plant]` is shared with the emulator: this crate reads
//! only the identified model in it (a, omega, k1, k2) and ignores the emulator's other keys.

use std::fmt;
use std::path::{Path, PathBuf};

use encoder_io::{Calibration, Channel};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::control::ActuatorModel;
use crate::geometry::{Dimensions, Geometry};
use crate::pose::LEGS;

/// Packet serial addresses a RoboClaw can take (modes 7..14 select 0x80..0x87).
pub const ROBOCLAW_ADDRESSES: std::ops::RangeInclusive<u8> = 0x80..=0x87;

/// The RoboClaw serial timeout (cmd 14) is one byte in units of 100 ms.
pub const SERIAL_TIMEOUT_UNIT_MS: u64 = 100;

/// Largest serial timeout cmd 14 can arm: 255 units of 100 ms.
pub const SERIAL_TIMEOUT_MAX_MS: u64 = 255 * SERIAL_TIMEOUT_UNIT_MS;

/// Joint circles and home height (`[geometry]`), as written in the file: mm and degrees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometryConfig {
    /// rf, radius of the base joint circle, mm.
    pub base_radius_mm: f64,
    /// rm, radius of the plate joint circle, mm.
    pub platform_radius_mm: f64,
    /// λf, degrees.
    pub base_half_angle_deg: f64,
    /// λm, degrees.
    pub platform_half_angle_deg: f64,
    /// Plate centre above the base centre at the home pose, mm.
    pub home_height_mm: f64,
}

/// The legs' actuator (`[actuator]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorConfig {
    /// Joint-to-joint length at stroke 0, mm.
    pub retracted_length_mm: f64,
    /// Usable stroke, mm.
    pub stroke_mm: f64,
    /// Eq. 8 slope, mm per encoder count.
    pub mm_per_count: f64,
    /// Eq. 8 intercept: stroke at count 0, mm.
    pub offset_mm: f64,
    /// Motor supply, V: duty ±32767 is ±supply.
    pub supply_v: f64,
    /// Lower edge of the eq. 14 dead zone, V (≤ 0).
    pub dead_zone_low_v: f64,
    /// Upper edge of the eq. 14 dead zone, V (≥ 0).
    pub dead_zone_high_v: f64,
}

/// One RoboClaw and the legs on its two channels (`[[controllers]]`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Packet serial address, 0x80..=0x87.
    pub address: u8,
    /// Serial port the controller is on.
    pub port: String,
    /// Leg (1..=6) driven by channel M1.
    pub m1_leg: usize,
    /// Leg (1..=6) driven by channel M2.
    pub m2_leg: usize,
}

/// The serial link (`[link]`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    /// Baud rate.
    pub baud: u32,
    /// Time allowed for each reply, ms.
    pub timeout_ms: u64,
    /// Extra attempts after the first.
    pub retries: u32,
}

/// The per-leg controller (`[control]`, eq. 17).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Control loop rate, Hz.
    pub rate_hz: f64,
    /// Proportional gain, V/mm.
    pub kp: f64,
    /// Integral gain, V/(mm·s).
    pub ki: f64,
    /// Derivative gain, V·s/mm.
    pub kd: f64,
    /// Time constant of the derivative's first-order filter, s.
    pub derivative_filter_s: f64,
    /// Anti-windup clamp on the integral's contribution, V.
    pub integral_limit_v: f64,
    /// Whether to add the inverse of eq. 14 before saturation.
    pub dead_zone_compensation: bool,
}

/// Fault limits (`[safety]`, DESIGN §8).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// Consecutive failed cycles that stop the run.
    pub max_failed_cycles: u32,
    /// Consecutive overrun cycles that stop the run.
    pub max_missed_deadlines: u32,
    /// Serial timeout armed with cmd 14, ms: a multiple of 100 in 100..=25500.
    pub serial_timeout_ms: u64,
}

/// The identified actuator model in `[plant]` (eqs. 9, 16), as design and feed-forward use it.
///
/// Not `deny_unknown_fields`: the rest of `[plant]` (sub-step, power-up stroke, current
/// estimate, disturbances) belongs to the emulator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantModelConfig {
    /// Pole of the first-order velocity part, 1/s.
    pub a: f64,
    /// Natural frequency of the undamped second-order part, rad/s.
    pub omega: f64,
    /// Gain of the second-order part, mm/s per V.
    pub k1: f64,
    /// Gain of the first-order part, mm/s² per V.
    pub k2: f64,
}

/// Where the actuator model used for design and feed-forward comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelSource {
    /// The config's `[plant]` section.
    PlantSection,
    /// Eq. 16's constants, because the config has no `[plant]` section.
    PaperFallback,
}

impl fmt::Display for ModelSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::PlantSection => "the config's [plant] section",
            Self::PaperFallback => "eq. 16's constants (the config has no [plant] section)",
        })
    }
}

/// The sections of `platform.toml` that platform-ctl reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// `[geometry]`.
    pub geometry: GeometryConfig,
    /// `[actuator]`.
    pub actuator: ActuatorConfig,
    /// `[[controllers]]`, in file order.
    pub controllers: Vec<ControllerConfig>,
    /// `[link]`.
    pub link: LinkConfig,
    /// `[control]`.
    pub control: ControlConfig,
    /// `[safety]`.
    pub safety: SafetyConfig,
    /// The identified model of `[plant]`; `None` when the section is absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<PlantModelConfig>,
}

/// Where a leg's motor and encoder are: which controller, which channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LegChannel {
    /// The controller's packet serial address.
    pub address: u8,
    /// The channel on that controller.
    pub channel: Channel,
}

/// What callers of [`Config::load`] branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConfigErrorKind {
    /// The file could not be read.
    Io,
    /// The text is not valid TOML or does not match the expected shape.
    Parse,
    /// A value breaks a rule.
    Invalid,
}

/// A config that could not be read, parsed or validated.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// toml rejected the text; its message names the key, line and column.
    #[error("{}{source}", Origin(path.as_deref()))]
    Parse {
        /// The file, when the text came from one.
        path: Option<PathBuf>,
        /// toml's error.
        source: toml::de::Error,
    },
    /// A value breaks a rule; `key` is its dotted path, e.g. `controllers[1].m2_leg`.
    #[error("{}{key}: {reason}", Origin(path.as_deref()))]
    Invalid {
        /// The file, when the text came from one.
        path: Option<PathBuf>,
        /// Dotted path of the offending key (array indices 0-based).
        key: String,
        /// The rule it breaks, with the value.
        reason: String,
    },
}

/// Prefix "path: " when the text came from a file.
struct Origin<'a>(Option<&'a Path>);

impl fmt::Display for Origin<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(path) => write!(f, "{}: ", path.display()),
            None => Ok(()),
        }
    }
}

impl ConfigError {
    /// The category of this error.
    pub fn kind(&self) -> ConfigErrorKind {
        match self {
            Self::Read { .. } => ConfigErrorKind::Io,
            Self::Parse { .. } => ConfigErrorKind::Parse,
            Self::Invalid { .. } => ConfigErrorKind::Invalid,
        }
    }

    /// The dotted key a validation error names, if it is one.
    pub fn key(&self) -> Option<&str> {
        match self {
            Self::Invalid { key, .. } => Some(key),
            _ => None,
        }
    }

    fn invalid(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            path: None,
            key: key.into(),
            reason: reason.into(),
        }
    }

    fn in_file(mut self, file: &Path) -> Self {
        match &mut self {
            Self::Parse { path, .. } | Self::Invalid { path, .. } => *path = Some(file.to_owned()),
            Self::Read { .. } => {}
        }
        self
    }
}

/// Requires `value` finite and `ok`, else names `key` and the rule.
fn check(key: &str, value: f64, ok: bool, rule: &str) -> Result<(), ConfigError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            format!("must be {rule} (got {value})"),
        ))
    }
}

impl Config {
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
        let config: Config =
            toml::from_str(text).map_err(|source| ConfigError::Parse { path: None, source })?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every rule, naming the key of the first one broken.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_geometry()?;
        self.validate_actuator()?;
        self.validate_controllers()?;
        self.validate_link()?;
        self.validate_control()?;
        self.validate_safety()?;
        self.validate_plant()?;
        self.validate_home_pose()
    }

    fn validate_geometry(&self) -> Result<(), ConfigError> {
        let g = &self.geometry;
        check(
            "geometry.base_radius_mm",
            g.base_radius_mm,
            g.base_radius_mm > 0.0,
            "> 0",
        )?;
        check(
            "geometry.platform_radius_mm",
            g.platform_radius_mm,
            g.platform_radius_mm > 0.0,
            "> 0",
        )?;
        // λ = 0 puts both joints of a pair on one point; λ = 30° merges neighbouring pairs.
        for (key, value) in [
            ("geometry.base_half_angle_deg", g.base_half_angle_deg),
            (
                "geometry.platform_half_angle_deg",
                g.platform_half_angle_deg,
            ),
        ] {
            check(
                key,
                value,
                value > 0.0 && value < 30.0,
                "in (0, 30) degrees",
            )?;
        }
        check(
            "geometry.home_height_mm",
            g.home_height_mm,
            g.home_height_mm > 0.0,
            "> 0",
        )
    }

    fn validate_actuator(&self) -> Result<(), ConfigError> {
        let a = &self.actuator;
        check(
            "actuator.retracted_length_mm",
            a.retracted_length_mm,
            a.retracted_length_mm > 0.0,
            "> 0",
        )?;
        check("actuator.stroke_mm", a.stroke_mm, a.stroke_mm > 0.0, "> 0")?;
        check(
            "actuator.mm_per_count",
            a.mm_per_count,
            a.mm_per_count != 0.0,
            "non-zero",
        )?;
        check("actuator.offset_mm", a.offset_mm, true, "finite")?;
        check("actuator.supply_v", a.supply_v, a.supply_v > 0.0, "> 0")?;
        check(
            "actuator.dead_zone_low_v",
            a.dead_zone_low_v,
            a.dead_zone_low_v <= 0.0 && a.dead_zone_low_v > -a.supply_v,
            "in (-supply_v, 0]",
        )?;
        check(
            "actuator.dead_zone_high_v",
            a.dead_zone_high_v,
            a.dead_zone_high_v >= 0.0 && a.dead_zone_high_v < a.supply_v,
            "in [0, supply_v)",
        )
    }

    fn validate_controllers(&self) -> Result<(), ConfigError> {
        if self.controllers.is_empty() {
            return Err(ConfigError::invalid(
                "controllers",
                "at least one [[controllers]] entry is required",
            ));
        }
        // Which controller key first claimed each leg, leg 1 first.
        let mut claimed: [Option<String>; LEGS] = Default::default();
        for (i, c) in self.controllers.iter().enumerate() {
            if !ROBOCLAW_ADDRESSES.contains(&c.address) {
                return Err(ConfigError::invalid(
                    format!("controllers[{i}].address"),
                    format!("{:#04x} outside 0x80..=0x87", c.address),
                ));
            }
            if c.port.trim().is_empty() {
                return Err(ConfigError::invalid(
                    format!("controllers[{i}].port"),
                    "must not be empty",
                ));
            }
            // Two controllers may share an address on different ports (USB links are point to
            // point), but not on one port.
            if let Some(j) = self.controllers[..i]
                .iter()
                .position(|o| o.address == c.address && o.port == c.port)
            {
                return Err(ConfigError::invalid(
                    format!("controllers[{i}].address"),
                    format!(
                        "{:#04x} on {} already used by controllers[{j}]",
                        c.address, c.port
                    ),
                ));
            }
            for (field, leg) in [("m1_leg", c.m1_leg), ("m2_leg", c.m2_leg)] {
                let key = format!("controllers[{i}].{field}");
                if !(1..=LEGS).contains(&leg) {
                    return Err(ConfigError::invalid(
                        key,
                        format!("leg {leg} out of 1..={LEGS}"),
                    ));
                }
                if let Some(first) = &claimed[leg - 1] {
                    return Err(ConfigError::invalid(
                        key,
                        format!("leg {leg} already driven by {first}"),
                    ));
                }
                claimed[leg - 1] = Some(key);
            }
        }
        if let Some(missing) = claimed.iter().position(Option::is_none) {
            return Err(ConfigError::invalid(
                "controllers",
                format!("leg {} is driven by no controller", missing + 1),
            ));
        }
        Ok(())
    }

    fn validate_link(&self) -> Result<(), ConfigError> {
        if self.link.baud == 0 {
            return Err(ConfigError::invalid("link.baud", "must be > 0"));
        }
        if self.link.timeout_ms == 0 {
            return Err(ConfigError::invalid("link.timeout_ms", "must be > 0"));
        }
        Ok(())
    }

    fn validate_control(&self) -> Result<(), ConfigError> {
        let c = &self.control;
        check("control.rate_hz", c.rate_hz, c.rate_hz > 0.0, "> 0")?;
        for (key, value) in [
            ("control.kp", c.kp),
            ("control.ki", c.ki),
            ("control.kd", c.kd),
            ("control.derivative_filter_s", c.derivative_filter_s),
            ("control.integral_limit_v", c.integral_limit_v),
        ] {
            check(key, value, value >= 0.0, ">= 0")?;
        }
        Ok(())
    }

    fn validate_safety(&self) -> Result<(), ConfigError> {
        let s = &self.safety;
        if s.max_failed_cycles == 0 {
            return Err(ConfigError::invalid(
                "safety.max_failed_cycles",
                "must be >= 1",
            ));
        }
        if s.max_missed_deadlines == 0 {
            return Err(ConfigError::invalid(
                "safety.max_missed_deadlines",
                "must be >= 1",
            ));
        }
        let t = s.serial_timeout_ms;
        if t == 0 || t > SERIAL_TIMEOUT_MAX_MS || t % SERIAL_TIMEOUT_UNIT_MS != 0 {
            return Err(ConfigError::invalid(
                "safety.serial_timeout_ms",
                format!(
                    "{t} ms is not a multiple of {SERIAL_TIMEOUT_UNIT_MS} in \
                     {SERIAL_TIMEOUT_UNIT_MS}..={SERIAL_TIMEOUT_MAX_MS} (cmd 14 takes one byte of 100 ms)"
                ),
            ));
        }
        // The controllers must not time out between two commands of a healthy loop.
        let period_ms = 1000.0 / self.control.rate_hz;
        if (t as f64) <= period_ms {
            return Err(ConfigError::invalid(
                "safety.serial_timeout_ms",
                format!("{t} ms must exceed the control period ({period_ms:.1} ms)"),
            ));
        }
        Ok(())
    }

    fn validate_plant(&self) -> Result<(), ConfigError> {
        let Some(p) = &self.plant else {
            return Ok(());
        };
        check("plant.a", p.a, p.a > 0.0, "> 0")?;
        check("plant.omega", p.omega, p.omega > 0.0, "> 0")?;
        check("plant.k1", p.k1, p.k1 >= 0.0, ">= 0")?;
        // The feed-forward divides by k2 and the design needs a plant that answers.
        check("plant.k2", p.k2, p.k2 > 0.0, "> 0")
    }

    fn validate_home_pose(&self) -> Result<(), ConfigError> {
        let geometry = self.geometry()?;
        geometry.strokes(&geometry.home_pose()).map_err(|e| {
            ConfigError::invalid(
                "geometry.home_height_mm",
                format!("home pose unreachable: {e}"),
            )
        })?;
        Ok(())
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

    /// The actuator model for design and feed-forward: `[plant]`'s a, omega, k1, k2, or eq. 16's
    /// constants when the config has no `[plant]` section (see [`Config::model_source`]).
    pub fn actuator_model(&self) -> ActuatorModel {
        match &self.plant {
            Some(p) => ActuatorModel {
                a: p.a,
                k2: p.k2,
                k1: p.k1,
                omega: p.omega,
            },
            None => ActuatorModel::paper(),
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

    fn shipped_text() -> String {
        std::fs::read_to_string(SHIPPED).unwrap()
    }

    /// The shipped config with `from` replaced by `to` (which must occur exactly once).
    fn edited(from: &str, to: &str) -> String {
        let text = shipped_text();
        assert_eq!(
            text.matches(from).count(),
            1,
            "`{from}` must occur once in the shipped config"
        );
        text.replacen(from, to, 1)
    }

    fn invalid_key(text: &str) -> (String, String) {
        let err = Config::from_toml_str(text).unwrap_err();
        assert_eq!(err.kind(), ConfigErrorKind::Invalid, "{err}");
        (err.key().unwrap().to_owned(), err.to_string())
    }

    #[test]
    fn shipped_config_loads() {
        let config = Config::load(SHIPPED).unwrap();
        assert_eq!(config.controllers.len(), 3);
        assert_eq!(config.geometry.base_radius_mm, 300.0);
        assert_eq!(config.link.baud, 115_200);
        assert_eq!(config.safety.serial_timeout_ms, 300);
        assert!(config.control.dead_zone_compensation);
        let d = config.dimensions();
        assert!((d.base_half_angle_rad - 15f64.to_radians()).abs() < 1e-15);
    }

    #[test]
    fn plant_power_up_stroke_equals_the_home_pose_stroke() {
        // DESIGN §9: the emulator's encoders read 0 at this stroke, which must be the home pose.
        let raw: toml::Table = shipped_text().parse().unwrap();
        let power_up = raw["plant"]["power_up_stroke_mm"].as_float().unwrap();
        let geometry = Config::load(SHIPPED).unwrap().geometry().unwrap();
        let strokes = geometry.strokes(&geometry.home_pose()).unwrap();
        for (k, s) in strokes.iter().enumerate() {
            assert!(
                (s - power_up).abs() < 1e-3,
                "leg {}: home stroke {s} vs power-up {power_up}",
                k + 1
            );
        }
    }

    #[test]
    fn shipped_legs_follow_the_default_channel_map() {
        // DESIGN §6: leg i is on 0x80 + (i − 1)/2, M1 for odd i and M2 for even i.
        let config = Config::load(SHIPPED).unwrap();
        for leg in 1..=LEGS {
            let lc = config.leg_channel(leg).unwrap();
            assert_eq!(lc.address, 0x80 + ((leg - 1) / 2) as u8);
            assert_eq!(
                lc.channel,
                if leg % 2 == 1 {
                    Channel::M1
                } else {
                    Channel::M2
                }
            );
            assert_eq!(config.leg_of(lc.address, lc.channel), Some(leg));
            assert_eq!(
                config.leg_on_port("/dev/ttyACM0", lc.address, lc.channel),
                Some(leg)
            );
        }
        assert_eq!(config.leg_channel(7), None);
        assert_eq!(config.leg_of(0x83, Channel::M1), None);
    }

    #[test]
    fn calibration_comes_from_the_actuator_section() {
        let c = Config::load(SHIPPED).unwrap().calibration();
        assert_eq!(c, Calibration::new(0.000813, 7.8485));
    }

    #[test]
    fn missing_file_is_an_io_error_naming_the_path() {
        let err = Config::load("/nonexistent/platform.toml").unwrap_err();
        assert_eq!(err.kind(), ConfigErrorKind::Io);
        assert!(err.to_string().contains("/nonexistent/platform.toml"));
    }

    #[test]
    fn typo_in_a_known_section_is_a_parse_error_naming_the_key_and_line() {
        let text = edited("base_radius_mm = 300.0", "bse_radius_mm = 300.0");
        let err = Config::from_toml_str(&text).unwrap_err();
        assert_eq!(err.kind(), ConfigErrorKind::Parse);
        let msg = err.to_string();
        assert!(msg.contains("bse_radius_mm"), "{msg}");
        assert!(msg.contains("line"), "{msg}");
    }

    #[test]
    fn wrong_type_is_a_parse_error() {
        let text = edited("baud = 115200", "baud = \"fast\"");
        let err = Config::from_toml_str(&text).unwrap_err();
        assert_eq!(err.kind(), ConfigErrorKind::Parse);
        assert!(err.to_string().contains("baud"), "{err}");
    }

    #[test]
    fn missing_section_is_a_parse_error() {
        let text = shipped_text();
        let start = text.find("[safety]").unwrap();
        let err = Config::from_toml_str(&text[..start]).unwrap_err();
        assert_eq!(err.kind(), ConfigErrorKind::Parse);
        assert!(err.to_string().contains("safety"), "{err}");
    }

    #[test]
    fn unknown_sections_are_ignored() {
        let text = format!("{}\n[scenario]\nname = \"x\"\n", shipped_text());
        assert!(Config::from_toml_str(&text).is_ok());
    }

    #[test]
    fn invalid_value_in_a_file_names_the_file_and_the_key() {
        let path =
            std::env::temp_dir().join(format!("platform-ctl-config-{}.toml", std::process::id()));
        std::fs::write(
            &path,
            edited("base_radius_mm = 300.0", "base_radius_mm = -1.0"),
        )
        .unwrap();
        let err = Config::load(&path).unwrap_err();
        std::fs::remove_file(&path).unwrap();
        let msg = err.to_string();
        assert!(
            msg.starts_with(&format!("{}: geometry.base_radius_mm", path.display())),
            "{msg}"
        );
    }

    #[test]
    fn non_positive_base_radius_is_rejected() {
        let (key, msg) = invalid_key(&edited("base_radius_mm = 300.0", "base_radius_mm = 0.0"));
        assert_eq!(key, "geometry.base_radius_mm");
        assert_eq!(msg, "geometry.base_radius_mm: must be > 0 (got 0)");
    }

    #[test]
    fn non_positive_platform_radius_is_rejected() {
        let (key, _) = invalid_key(&edited(
            "platform_radius_mm = 150.0",
            "platform_radius_mm = -5.0",
        ));
        assert_eq!(key, "geometry.platform_radius_mm");
    }

    #[test]
    fn half_angle_outside_0_to_30_degrees_is_rejected() {
        let (key, _) = invalid_key(&edited(
            "base_half_angle_deg = 15.0",
            "base_half_angle_deg = 30.0",
        ));
        assert_eq!(key, "geometry.base_half_angle_deg");
        let (key, _) = invalid_key(&edited(
            "platform_half_angle_deg = 15.0",
            "platform_half_angle_deg = 0.0",
        ));
        assert_eq!(key, "geometry.platform_half_angle_deg");
    }

    #[test]
    fn non_positive_home_height_is_rejected() {
        let (key, _) = invalid_key(&edited("home_height_mm = 350.0", "home_height_mm = 0.0"));
        assert_eq!(key, "geometry.home_height_mm");
    }

    #[test]
    fn unreachable_home_pose_is_rejected_naming_the_leg() {
        let (key, msg) = invalid_key(&edited("home_height_mm = 350.0", "home_height_mm = 600.0"));
        assert_eq!(key, "geometry.home_height_mm");
        assert!(msg.contains("leg 1 needs stroke"), "{msg}");
    }

    #[test]
    fn non_positive_actuator_lengths_are_rejected() {
        let (key, _) = invalid_key(&edited(
            "retracted_length_mm = 300.0",
            "retracted_length_mm = 0.0",
        ));
        assert_eq!(key, "actuator.retracted_length_mm");
        let (key, _) = invalid_key(&edited("stroke_mm = 200.0", "stroke_mm = -1.0"));
        assert_eq!(key, "actuator.stroke_mm");
    }

    #[test]
    fn zero_calibration_slope_is_rejected() {
        let (key, _) = invalid_key(&edited("mm_per_count = 0.000813", "mm_per_count = 0.0"));
        assert_eq!(key, "actuator.mm_per_count");
    }

    #[test]
    fn non_finite_offset_is_rejected() {
        let (key, _) = invalid_key(&edited("offset_mm = 7.8485", "offset_mm = nan"));
        assert_eq!(key, "actuator.offset_mm");
    }

    #[test]
    fn non_positive_supply_is_rejected() {
        let (key, _) = invalid_key(&edited("supply_v = 12.0", "supply_v = 0.0"));
        assert_eq!(key, "actuator.supply_v");
    }

    #[test]
    fn dead_zone_edges_on_the_wrong_side_of_zero_are_rejected() {
        let (key, _) = invalid_key(&edited("dead_zone_low_v = -1.365", "dead_zone_low_v = 0.5"));
        assert_eq!(key, "actuator.dead_zone_low_v");
        let (key, _) = invalid_key(&edited(
            "dead_zone_high_v = 1.9353",
            "dead_zone_high_v = -0.1",
        ));
        assert_eq!(key, "actuator.dead_zone_high_v");
        let (key, _) = invalid_key(&edited(
            "dead_zone_high_v = 1.9353",
            "dead_zone_high_v = 12.0",
        ));
        assert_eq!(key, "actuator.dead_zone_high_v");
    }

    #[test]
    fn leg_out_of_range_is_rejected_naming_controller_and_channel() {
        let (key, msg) = invalid_key(&edited("m2_leg = 4", "m2_leg = 7"));
        assert_eq!(key, "controllers[1].m2_leg");
        assert_eq!(msg, "controllers[1].m2_leg: leg 7 out of 1..=6");
    }

    #[test]
    fn duplicate_leg_is_rejected_naming_both_places() {
        let (key, msg) = invalid_key(&edited("m1_leg = 3", "m1_leg = 2"));
        assert_eq!(key, "controllers[1].m1_leg");
        assert!(
            msg.contains("leg 2 already driven by controllers[0].m2_leg"),
            "{msg}"
        );
    }

    #[test]
    fn duplicate_leg_on_one_controller_is_rejected() {
        let (key, _) = invalid_key(&edited("m2_leg = 6", "m2_leg = 5"));
        assert_eq!(key, "controllers[2].m2_leg");
    }

    #[test]
    fn leg_driven_by_no_controller_is_rejected() {
        let text = shipped_text();
        let third = text.rfind("[[controllers]]").unwrap();
        let link = text.find("[link]").unwrap();
        let without_third = format!("{}{}", &text[..third], &text[link..]);
        let (key, msg) = invalid_key(&without_third);
        assert_eq!(key, "controllers");
        assert!(msg.contains("leg 5 is driven by no controller"), "{msg}");
    }

    #[test]
    fn empty_controller_list_is_rejected() {
        let text = shipped_text();
        let first = text.find("[[controllers]]").unwrap();
        let link = text.find("[link]").unwrap();
        // A top-level key must come before the first table header.
        let (key, _) = invalid_key(&format!(
            "controllers = []\n{}{}",
            &text[..first],
            &text[link..]
        ));
        assert_eq!(key, "controllers");
    }

    #[test]
    fn address_outside_packet_serial_range_is_rejected() {
        let (key, msg) = invalid_key(&edited("address = 0x82", "address = 0x90"));
        assert_eq!(key, "controllers[2].address");
        assert!(msg.contains("0x90 outside 0x80..=0x87"), "{msg}");
    }

    #[test]
    fn duplicate_address_on_one_port_is_rejected() {
        let (key, msg) = invalid_key(&edited("address = 0x81", "address = 0x80"));
        assert_eq!(key, "controllers[1].address");
        assert!(msg.contains("already used by controllers[0]"), "{msg}");
    }

    #[test]
    fn same_address_on_different_ports_is_accepted() {
        let text = edited(
            "address = 0x81\nport = \"/dev/ttyACM0\"",
            "address = 0x80\nport = \"/dev/ttyACM1\"",
        );
        let config = Config::from_toml_str(&text).unwrap();
        assert_eq!(
            config.leg_on_port("/dev/ttyACM1", 0x80, Channel::M2),
            Some(4)
        );
        assert_eq!(
            config.leg_on_port("/dev/ttyACM0", 0x80, Channel::M2),
            Some(2)
        );
    }

    #[test]
    fn empty_port_is_rejected() {
        let (key, _) = invalid_key(&edited(
            "address = 0x81\nport = \"/dev/ttyACM0\"",
            "address = 0x81\nport = \"\"",
        ));
        assert_eq!(key, "controllers[1].port");
    }

    #[test]
    fn zero_baud_and_zero_timeout_are_rejected() {
        let (key, _) = invalid_key(&edited("baud = 115200", "baud = 0"));
        assert_eq!(key, "link.baud");
        let (key, _) = invalid_key(&edited("timeout_ms = 20", "timeout_ms = 0"));
        assert_eq!(key, "link.timeout_ms");
    }

    #[test]
    fn non_positive_rate_is_rejected() {
        let (key, _) = invalid_key(&edited("rate_hz = 100.0", "rate_hz = 0.0"));
        assert_eq!(key, "control.rate_hz");
    }

    #[test]
    fn negative_gains_and_limits_are_rejected() {
        for (from, to, want) in [
            ("kp = 2.0", "kp = -2.0", "control.kp"),
            ("ki = 0.5", "ki = -0.5", "control.ki"),
            ("kd = 0.05", "kd = -0.05", "control.kd"),
            (
                "derivative_filter_s = 0.01",
                "derivative_filter_s = -0.01",
                "control.derivative_filter_s",
            ),
            (
                "integral_limit_v = 3.0",
                "integral_limit_v = inf",
                "control.integral_limit_v",
            ),
        ] {
            assert_eq!(invalid_key(&edited(from, to)).0, want);
        }
    }

    #[test]
    fn zero_fault_streak_limits_are_rejected() {
        let (key, _) = invalid_key(&edited("max_failed_cycles = 3", "max_failed_cycles = 0"));
        assert_eq!(key, "safety.max_failed_cycles");
        let (key, _) = invalid_key(&edited(
            "max_missed_deadlines = 10",
            "max_missed_deadlines = 0",
        ));
        assert_eq!(key, "safety.max_missed_deadlines");
    }

    /// The shipped config without its `[plant]` section.
    fn without_plant() -> String {
        let text = shipped_text();
        let start = text.find("[plant]").unwrap();
        let end = text.find("[[controllers]]").unwrap();
        format!("{}{}", &text[..start], &text[end..])
    }

    #[test]
    fn the_model_comes_from_plant_and_the_emulators_keys_there_are_ignored() {
        // [plant] also holds substep_us, power_up_stroke_mm, ... which are the emulator's.
        let text = edited("\na = 12.79", "\na = 10.5");
        let config = Config::from_toml_str(&text).unwrap();
        assert_eq!(config.model_source(), ModelSource::PlantSection);
        let m = config.actuator_model();
        assert_eq!(
            (m.a, m.k2, m.k1, m.omega),
            (10.5, 74.75, 0.04879575, 79.96249)
        );
    }

    #[test]
    fn without_a_plant_section_the_model_falls_back_to_eq_16_and_says_so() {
        let config = Config::from_toml_str(&without_plant()).unwrap();
        assert_eq!(config.plant, None);
        assert_eq!(config.model_source(), ModelSource::PaperFallback);
        assert_eq!(config.actuator_model(), ActuatorModel::paper());
        assert!(config
            .model_source()
            .to_string()
            .contains("no [plant] section"));
    }

    #[test]
    fn a_malformed_plant_value_is_an_error_naming_its_key() {
        let err = Config::from_toml_str(&edited("\nk2 = 74.75", "\nk2 = \"fast\"")).unwrap_err();
        assert_eq!(err.kind(), ConfigErrorKind::Parse);
        assert!(err.to_string().contains("k2"), "{err}");
        let err = Config::from_toml_str(&edited("\nk1 = 0.04879575", "\n")).unwrap_err();
        assert_eq!(err.kind(), ConfigErrorKind::Parse);
        assert!(
            err.to_string().contains("k1"),
            "a missing key is named: {err}"
        );
        for (from, to, want) in [
            ("\na = 12.79", "\na = 0.0", "plant.a"),
            ("\nomega = 79.96249", "\nomega = -1.0", "plant.omega"),
            ("\nk1 = 0.04879575", "\nk1 = -0.1", "plant.k1"),
            ("\nk2 = 74.75", "\nk2 = nan", "plant.k2"),
        ] {
            assert_eq!(invalid_key(&edited(from, to)).0, want);
        }
    }

    #[test]
    fn serial_timeout_must_fit_cmd_14() {
        for bad in ["0", "250", "25600"] {
            let (key, _) = invalid_key(&edited(
                "serial_timeout_ms = 300",
                &format!("serial_timeout_ms = {bad}"),
            ));
            assert_eq!(key, "safety.serial_timeout_ms", "{bad}");
        }
        assert!(Config::from_toml_str(&edited(
            "serial_timeout_ms = 300",
            "serial_timeout_ms = 25500"
        ))
        .is_ok());
    }

    #[test]
    fn serial_timeout_shorter_than_the_control_period_is_rejected() {
        let (key, msg) = invalid_key(&edited("rate_hz = 100.0", "rate_hz = 2.0"));
        assert_eq!(key, "safety.serial_timeout_ms");
        assert!(msg.contains("control period (500.0 ms)"), "{msg}");
    }

    #[test]
    fn one_port_serves_every_controller_and_a_list_gives_each_its_own() {
        let mut config = Config::from_toml_str(&shipped_text()).unwrap();
        config.set_ports("/dev/ttyA").unwrap();
        assert!(config.controllers.iter().all(|c| c.port == "/dev/ttyA"));
        config.set_ports("a, b ,c").unwrap();
        let ports: Vec<&str> = config.controllers.iter().map(|c| c.port.as_str()).collect();
        assert_eq!(ports, ["a", "b", "c"]);
    }

    #[test]
    fn a_port_list_of_the_wrong_length_or_with_an_empty_entry_is_refused_untouched() {
        let mut config = Config::from_toml_str(&shipped_text()).unwrap();
        let before = config.clone();
        assert_eq!(
            config.set_ports("a,b"),
            Err(PortListError::Count {
                given: 2,
                controllers: 3
            })
        );
        assert_eq!(
            config.set_ports("a,,c"),
            Err(PortListError::EmptyEntry("a,,c".to_owned()))
        );
        assert_eq!(config, before);
    }
}
