//! The `[plant]` and `[actuator]` sections of `config/platform.toml`, validated at load.
//!
//! Other sections of the file belong to other crates and are ignored here. Every required key
//! must be present; only the optional disturbances (measurement noise, speed ripple) default to
//! off. Validation errors name the offending key, e.g. `plant.a must be > 0`.

use std::path::{Path, PathBuf};

use serde::Deserialize;

/// Largest count magnitude an f64 holds exactly (2^53); strokes must stay below it in counts.
const MAX_EXACT_COUNTS: f64 = 9_007_199_254_740_992.0;

/// The sections of the platform config this crate reads.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Config {
    /// The leg model of eq. 9 / eq. 15 and its disturbances.
    pub plant: PlantConfig,
    /// The actuator: stroke, calibration line (eq. 8), supply and dead zone (eq. 14).
    pub actuator: ActuatorConfig,
}

/// The `[plant]` section: constants of eq. 9 (defaults from eq. 16) and emulator settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct PlantConfig {
    /// Pole of the first-order part of eq. 9, in 1/s.
    pub a: f64,
    /// Natural frequency of the undamped second-order part of eq. 9, in rad/s.
    pub omega: f64,
    /// Gain of the second-order part of eq. 9, in mm/s per V.
    pub k1: f64,
    /// Gain of the first-order part of eq. 9, in mm/s² per V.
    pub k2: f64,
    /// Fixed integration sub-step, in microseconds.
    pub substep_us: u32,
    /// Stroke at power-up, in mm; the encoders read 0 here.
    pub power_up_stroke_mm: f64,
    /// Motor winding resistance for the current estimate, in ohms (assumed).
    pub winding_resistance_ohm: f64,
    /// Back-EMF per unit of leg speed for the current estimate, in V per mm/s (assumed).
    pub back_emf_v_per_mm_s: f64,
    /// Optional Gaussian noise on the measured stroke (and so on the encoder count).
    #[serde(default)]
    pub noise: NoiseConfig,
    /// Optional steady speed ripple added to the leg's motion.
    #[serde(default)]
    pub ripple: RippleConfig,
}

/// `[plant.noise]`: seeded Gaussian measurement noise; off when `std_mm` is 0.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
pub struct NoiseConfig {
    /// Standard deviation of the noise on the measured stroke, in mm (0 = off).
    #[serde(default)]
    pub std_mm: f64,
    /// Seed of the noise sequence; the same seed gives the same noise bit for bit.
    #[serde(default)]
    pub seed: u64,
}

/// `[plant.ripple]`: a steady sinusoidal speed ripple proportional to the effective voltage.
///
/// The paper saw a steady oscillation "with increased noise" on top of eq. 9; this lets a
/// scenario add one at a frequency of its choice. Off when `mm_s_per_v` is 0.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
pub struct RippleConfig {
    /// Ripple amplitude per volt of effective voltage, in mm/s per V (0 = off).
    #[serde(default)]
    pub mm_s_per_v: f64,
    /// Ripple frequency, in Hz; must be > 0 when the ripple is on.
    #[serde(default)]
    pub hz: f64,
}

/// The `[actuator]` section: geometry of the stroke, eq. 8, the supply and eq. 14.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ActuatorConfig {
    /// Joint-to-joint length at stroke 0, in mm (used by the kinematics, not the plant).
    pub retracted_length_mm: f64,
    /// Usable stroke, in mm; the end stops sit at 0 and here.
    pub stroke_mm: f64,
    /// Eq. 8 slope: mm of stroke per encoder count.
    pub mm_per_count: f64,
    /// Eq. 8 intercept: stroke at count 0 of the calibration, in mm.
    pub offset_mm: f64,
    /// Motor supply in volts; duty ±32767 is ±supply.
    pub supply_v: f64,
    /// Lower edge of the dead zone of eq. 14, in volts.
    pub dead_zone_low_v: f64,
    /// Upper edge of the dead zone of eq. 14, in volts.
    pub dead_zone_high_v: f64,
}

/// Why a config could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}: {source}")]
    Io {
        /// The file that was asked for.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The text is not valid TOML or lacks a key or has a key of the wrong type.
    #[error("config is not valid: {0}")]
    Parse(#[from] toml::de::Error),
    /// A key has a value outside its allowed range.
    #[error("{key} must be {requirement} (got {value})")]
    Invalid {
        /// Dotted name of the key, e.g. `plant.a`.
        key: &'static str,
        /// What the value must satisfy, e.g. `> 0`.
        requirement: &'static str,
        /// The value found, as text.
        value: String,
    },
}

/// What kind of config error happened, for callers that branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConfigErrorKind {
    /// The file could not be read.
    Io,
    /// The text could not be parsed into the expected sections.
    Parse,
    /// A value is out of range.
    Invalid,
}

impl ConfigError {
    /// The kind of this error.
    pub fn kind(&self) -> ConfigErrorKind {
        match self {
            Self::Io { .. } => ConfigErrorKind::Io,
            Self::Parse(_) => ConfigErrorKind::Parse,
            Self::Invalid { .. } => ConfigErrorKind::Invalid,
        }
    }
}

impl Default for PlantConfig {
    /// Eq. 16's constants, the repository's sub-step and assumed current-estimate constants.
    fn default() -> Self {
        Self {
            a: 12.79,
            omega: 6394.0_f64.sqrt(),
            k1: 312.0 / 6394.0,
            k2: 74.75,
            substep_us: 100,
            power_up_stroke_mm: 96.305076,
            winding_resistance_ohm: 2.0,
            back_emf_v_per_mm_s: 0.16,
            noise: NoiseConfig::default(),
            ripple: RippleConfig::default(),
        }
    }
}

impl Default for ActuatorConfig {
    /// Eq. 8's calibration line, eq. 14's dead zone, a 12 V supply and the assumed 200 mm stroke.
    fn default() -> Self {
        Self {
            retracted_length_mm: 300.0,
            stroke_mm: 200.0,
            mm_per_count: 0.000813,
            offset_mm: 7.8485,
            supply_v: 12.0,
            dead_zone_low_v: -1.365,
            dead_zone_high_v: 1.9353,
        }
    }
}

impl Default for Config {
    /// The defaults of both sections, equal to the repository's `config/platform.toml`.
    fn default() -> Self {
        Self {
            plant: PlantConfig::default(),
            actuator: ActuatorConfig::default(),
        }
    }
}

/// The text of the config file at `path`.
pub(crate) fn read_config_text(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.to_path_buf(),
        source,
    })
}

impl Config {
    /// Parses and validates the `[plant]` and `[actuator]` sections of a platform config text.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// Reads, parses and validates a platform config file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        Self::from_toml_str(&read_config_text(path.as_ref())?)
    }

    /// Checks every value against its allowed range; the error names the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let p = &self.plant;
        let act = &self.actuator;
        positive("plant.a", p.a)?;
        positive("plant.omega", p.omega)?;
        non_negative("plant.k1", p.k1)?;
        non_negative("plant.k2", p.k2)?;
        if p.substep_us == 0 {
            return Err(invalid("plant.substep_us", "> 0", p.substep_us));
        }
        positive("plant.winding_resistance_ohm", p.winding_resistance_ohm)?;
        non_negative("plant.back_emf_v_per_mm_s", p.back_emf_v_per_mm_s)?;
        non_negative("plant.noise.std_mm", p.noise.std_mm)?;
        non_negative("plant.ripple.mm_s_per_v", p.ripple.mm_s_per_v)?;
        finite("plant.ripple.hz", p.ripple.hz)?;
        if p.ripple.mm_s_per_v > 0.0 && p.ripple.hz <= 0.0 {
            return Err(invalid(
                "plant.ripple.hz",
                "> 0 when plant.ripple.mm_s_per_v > 0",
                p.ripple.hz,
            ));
        }
        finite("actuator.retracted_length_mm", act.retracted_length_mm)?;
        positive("actuator.stroke_mm", act.stroke_mm)?;
        positive("actuator.mm_per_count", act.mm_per_count)?;
        if act.stroke_mm / act.mm_per_count >= MAX_EXACT_COUNTS {
            return Err(invalid(
                "actuator.mm_per_count",
                "large enough that the stroke spans fewer than 2^53 counts",
                act.mm_per_count,
            ));
        }
        finite("actuator.offset_mm", act.offset_mm)?;
        positive("actuator.supply_v", act.supply_v)?;
        finite("actuator.dead_zone_low_v", act.dead_zone_low_v)?;
        if act.dead_zone_low_v > 0.0 {
            return Err(invalid(
                "actuator.dead_zone_low_v",
                "<= 0",
                act.dead_zone_low_v,
            ));
        }
        finite("actuator.dead_zone_high_v", act.dead_zone_high_v)?;
        if act.dead_zone_high_v < 0.0 {
            return Err(invalid(
                "actuator.dead_zone_high_v",
                ">= 0",
                act.dead_zone_high_v,
            ));
        }
        finite("plant.power_up_stroke_mm", p.power_up_stroke_mm)?;
        if p.power_up_stroke_mm < 0.0 || p.power_up_stroke_mm > act.stroke_mm {
            return Err(invalid(
                "plant.power_up_stroke_mm",
                "within [0, actuator.stroke_mm]",
                p.power_up_stroke_mm,
            ));
        }
        Ok(())
    }
}

/// A validation error naming `key`, the rule it breaks and its value.
pub(crate) fn invalid(
    key: &'static str,
    requirement: &'static str,
    value: impl ToString,
) -> ConfigError {
    ConfigError::Invalid {
        key,
        requirement,
        value: value.to_string(),
    }
}

/// Requires `value` finite, else names `key`.
pub(crate) fn finite(key: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, "finite", value))
    }
}

fn positive(key: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(key, "> 0", value))
    }
}

/// Requires `value` finite and >= 0, else names `key`.
pub(crate) fn non_negative(key: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(key, ">= 0", value))
    }
}
