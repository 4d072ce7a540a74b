//! The sections of `config/platform.toml`, as written in the file: mm, s, V and degrees.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::actuator::ActuatorModel;
use crate::deadzone::DeadZone;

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

impl ActuatorConfig {
    /// The dead zone of eq. 14 from the two edges.
    pub fn dead_zone(&self) -> DeadZone {
        DeadZone {
            low_v: self.dead_zone_low_v,
            high_v: self.dead_zone_high_v,
        }
    }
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
    /// Whether a cycle's duty writes to the controllers sharing a port go out back to back,
    /// their acks read after the last (one round trip instead of one per controller).
    #[serde(default = "pipelined_writes_default")]
    pub pipelined_writes: bool,
}

/// `[link] pipelined_writes` when the config does not say.
fn pipelined_writes_default() -> bool {
    true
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
    /// Default duty acceleration every controller is set to at start-up (cmds 68/69, read
    /// back by 81), duty counts per second: cmds 32-34, which the loop drives with, ramp at it,
    /// so the run does not depend on what a board's NVM holds.
    #[serde(default = "ControlConfig::default_duty_accel")]
    pub duty_accel: u32,
    /// The least lateness of the next cycle the near-limit servo plans a drive command to
    /// survive, ms: a host that is not real-time wakes the loop late now and then, and a drive
    /// command stands until the next one lands (docs/model.md "Late cycles").
    #[serde(default = "ControlConfig::default_late_reserve_ms")]
    pub late_reserve_ms: f64,
}

impl ControlConfig {
    /// The fastest duty acceleration the manual documents, [`DEFAULT_DUTY_ACCEL`].
    pub fn default_duty_accel() -> u32 {
        DEFAULT_DUTY_ACCEL
    }

    /// 10 ms: in virtual time, with 2 % of cycles late by up to 15 ms (this project's 2-core
    /// VM under its own test suite), the largest overshoot of 600 runs is 0.20 mm (0.28 mm with
    /// 5 ms); through the binaries this VM now and then wakes a cycle 20 ms late.
    pub fn default_late_reserve_ms() -> f64 {
        10.0
    }
}

/// Fault limits (`[safety]`, docs/architecture.md "Safety").
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// Consecutive failed cycles that stop the run.
    pub max_failed_cycles: u32,
    /// Consecutive cycles longer than two control periods that stop the run.
    pub max_missed_deadlines: u32,
    /// Serial timeout armed with cmd 14, ms: a multiple of 100 in 100..=25500.
    pub serial_timeout_ms: u64,
}

impl SafetyConfig {
    /// The command-gap limit, ms: half the armed serial timeout, so that a loop held up this
    /// long still stops the run before the controllers stop on their own.
    pub fn command_gap_ms(&self) -> u64 {
        self.serial_timeout_ms / 2
    }
}

/// `[plant]`: the identified actuator model of eq. 9 (constants of eq. 16 by default) and how
/// the emulator integrates and disturbs it.
///
/// a, omega, k1 and k2 are what design, feed-forward and the emulator share; the other keys are
/// the emulator's and default to the values in [`PlantConfig::default`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// Pole of the first-order velocity part, 1/s.
    pub a: f64,
    /// Natural frequency of the undamped second-order part, rad/s.
    pub omega: f64,
    /// Gain of the second-order part, mm/s per V.
    pub k1: f64,
    /// Gain of the first-order part, mm/s² per V.
    pub k2: f64,
    /// The emulator's fixed integration sub-step, µs.
    #[serde(default = "PlantConfig::default_substep_us")]
    pub substep_us: u32,
    /// Motor winding resistance for the emulator's current estimate, ohms (assumed).
    #[serde(default = "PlantConfig::default_winding_resistance_ohm")]
    pub winding_resistance_ohm: f64,
    /// Back-EMF per unit of leg speed for the current estimate, V per mm/s (assumed).
    #[serde(default = "PlantConfig::default_back_emf_v_per_mm_s")]
    pub back_emf_v_per_mm_s: f64,
    /// `[plant.noise]`: seeded Gaussian noise on the measured stroke; off by default.
    #[serde(default)]
    pub noise: NoiseConfig,
    /// `[plant.ripple]`: a steady speed ripple; off by default.
    #[serde(default)]
    pub ripple: RippleConfig,
}

impl PlantConfig {
    fn default_substep_us() -> u32 {
        100
    }

    fn default_winding_resistance_ohm() -> f64 {
        2.0
    }

    fn default_back_emf_v_per_mm_s() -> f64 {
        0.16
    }

    /// The identified model in this section.
    pub fn model(&self) -> ActuatorModel {
        ActuatorModel {
            a: self.a,
            omega: self.omega,
            k1: self.k1,
            k2: self.k2,
        }
    }
}

impl Default for PlantConfig {
    /// Eq. 16's constants, a 100 µs sub-step and the assumed current-estimate constants.
    fn default() -> Self {
        let m = ActuatorModel::paper();
        Self {
            a: m.a,
            omega: m.omega,
            k1: m.k1,
            k2: m.k2,
            substep_us: Self::default_substep_us(),
            winding_resistance_ohm: Self::default_winding_resistance_ohm(),
            back_emf_v_per_mm_s: Self::default_back_emf_v_per_mm_s(),
            noise: NoiseConfig::default(),
            ripple: RippleConfig::default(),
        }
    }
}

/// `[plant.noise]`: seeded Gaussian measurement noise; off when `std_mm` is 0.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseConfig {
    /// Standard deviation of the noise on the measured stroke, mm (0 = off).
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
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RippleConfig {
    /// Ripple amplitude per volt of effective voltage, mm/s per V (0 = off).
    #[serde(default)]
    pub mm_s_per_v: f64,
    /// Ripple frequency, Hz; must be > 0 when the ripple is on.
    #[serde(default)]
    pub hz: f64,
}

/// Firmware version the emulated controllers report by default.
pub const DEFAULT_FIRMWARE: &str = "4.1.34";
/// Factory default duty acceleration of the emulated controllers, duty counts per second.
///
/// The RoboClaw user manual gives no factory value for cmds 68/69. Basicmicro's application
/// note "Understanding Acceleration and Deceleration Values" gives 655360 as the factory
/// "Default Acceleration" of Motion Studio: 0 to full duty (32767) in 50 ms, -100 % to +100 %
/// in 100 ms (manual, cmds 52-54: 655359 takes -100 % to +100 % in 100 ms).
pub const DEFAULT_DUTY_ACCEL: u32 = 655_360;

/// `[emulator]`: readings of a controller that the plant does not model, and the emulated
/// boards' factory duty acceleration; all optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EmulatorSettings {
    /// Logic battery voltage reported by cmd 25, V.
    pub logic_battery_v: f64,
    /// Board temperature reported by cmds 82/83, °C.
    pub temperature_c: f64,
    /// Firmware version `MAJOR.MINOR.PATCH` the controllers emulate: cmd 21's text follows
    /// it, and before 4.1.34 cmd 90 answers 16 bits.
    pub firmware: String,
    /// Factory default duty acceleration (cmds 68/69, read by 81, restored by 80), duty counts
    /// per second, at which cmds 32-34 ramp the applied duty; see [`DEFAULT_DUTY_ACCEL`].
    pub default_duty_accel: u32,
}

impl Default for EmulatorSettings {
    /// A 5.0 V logic supply (a USB-powered board), a 25.0 °C board, firmware 4.1.34, the
    /// vendor's factory duty acceleration.
    fn default() -> Self {
        Self {
            logic_battery_v: 5.0,
            temperature_c: 25.0,
            firmware: DEFAULT_FIRMWARE.to_owned(),
            default_duty_accel: DEFAULT_DUTY_ACCEL,
        }
    }
}

impl EmulatorSettings {
    /// The firmware version as (major, minor, patch), `None` when it is not three numbers.
    pub fn firmware_version(&self) -> Option<(u16, u16, u16)> {
        parse_firmware(&self.firmware)
    }
}

/// Parses `MAJOR.MINOR.PATCH` (decimal numbers up to 65535).
pub fn parse_firmware(text: &str) -> Option<(u16, u16, u16)> {
    let mut parts = text.split('.').map(|p| {
        (!p.is_empty() && p.bytes().all(|b| b.is_ascii_digit()))
            .then(|| p.parse::<u16>().ok())
            .flatten()
    });
    let version = (parts.next()??, parts.next()??, parts.next()??);
    parts.next().is_none().then_some(version)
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

/// The whole of `platform.toml`: every binary reads this one schema and uses the sections it needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
    /// `[plant]`; `None` when the section is absent (eq. 16's model is used then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<PlantConfig>,
    /// `[emulator]`, read by the emulator only.
    #[serde(default)]
    pub emulator: EmulatorSettings,
}
