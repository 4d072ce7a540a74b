//! The rules every value of the config must keep, checked once at load; the first rule broken
//! is reported with its dotted key.

use super::error::ConfigError;
use super::{
    ActuatorConfig, Config, PlantConfig, LINK_RETRIES_MAX, LINK_TIMEOUT_MAX_MS, ROBOCLAW_ADDRESSES,
    SERIAL_TIMEOUT_MAX_MS, SERIAL_TIMEOUT_UNIT_MS,
};
use crate::pose::LEGS;

/// Largest count magnitude an f64 holds exactly (2^53).
const MAX_EXACT_COUNTS: f64 = 9_007_199_254_740_992.0;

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
    /// Checks every rule, naming the key of the first one broken.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_geometry()?;
        self.validate_actuator()?;
        self.validate_controllers()?;
        self.validate_control()?;
        self.validate_safety()?;
        // After the serial timeout, which bounds what a transaction may take.
        self.validate_link()?;
        self.validate_plant()?;
        self.validate_emulator()?;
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
        self.actuator.validate()
    }

    fn validate_plant(&self) -> Result<(), ConfigError> {
        match &self.plant {
            Some(p) => p.validate(),
            None => Ok(()),
        }
    }
}

impl ActuatorConfig {
    /// Checks `[actuator]`'s rules, naming the key of the first one broken.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let a = self;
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
        // The emulator keeps counts in f64: the stroke must span fewer than 2^53 of them.
        check(
            "actuator.mm_per_count",
            a.mm_per_count,
            a.stroke_mm / a.mm_per_count.abs() < MAX_EXACT_COUNTS,
            "large enough that the stroke spans fewer than 2^53 counts",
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
}

impl Config {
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
        let t = self.link.timeout_ms;
        if t == 0 || t > LINK_TIMEOUT_MAX_MS {
            return Err(ConfigError::invalid(
                "link.timeout_ms",
                format!("{t} must be in 1..={LINK_TIMEOUT_MAX_MS}"),
            ));
        }
        let r = self.link.retries;
        if r > LINK_RETRIES_MAX {
            return Err(ConfigError::invalid(
                "link.retries",
                format!("{r} must be in 0..={LINK_RETRIES_MAX}"),
            ));
        }
        // No single transaction may outlast the command-gap rule (half the serial timeout):
        // a loop inside it could not stop the run before the controllers stop on their own.
        let attempt_worst_ms = (u64::from(r) + 1) * t;
        let gap_ms = self.safety.command_gap_ms();
        if attempt_worst_ms > gap_ms {
            return Err(ConfigError::invalid(
                "link.timeout_ms",
                format!(
                    "{t} ms for each of {} attempts ({attempt_worst_ms} ms) outlasts the \
                     {gap_ms} ms command-gap limit (half of safety.serial_timeout_ms)",
                    r + 1
                ),
            ));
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
            ("control.late_reserve_ms", c.late_reserve_ms),
        ] {
            check(key, value, value >= 0.0, ">= 0")?;
        }
        if c.duty_accel == 0 {
            // 0 would hold every duty command at its ramp's start: the legs never move.
            return Err(ConfigError::invalid("control.duty_accel", "must be > 0"));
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
}

impl PlantConfig {
    /// Checks `[plant]`'s rules, naming the key of the first one broken.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let p = self;
        check("plant.a", p.a, p.a > 0.0, "> 0")?;
        check("plant.omega", p.omega, p.omega > 0.0, "> 0")?;
        check("plant.k1", p.k1, p.k1 >= 0.0, ">= 0")?;
        // The feed-forward divides by k2 and the design needs a plant that answers.
        check("plant.k2", p.k2, p.k2 > 0.0, "> 0")?;
        if p.substep_us == 0 {
            return Err(ConfigError::invalid("plant.substep_us", "must be > 0"));
        }
        check(
            "plant.winding_resistance_ohm",
            p.winding_resistance_ohm,
            p.winding_resistance_ohm > 0.0,
            "> 0",
        )?;
        check(
            "plant.back_emf_v_per_mm_s",
            p.back_emf_v_per_mm_s,
            p.back_emf_v_per_mm_s >= 0.0,
            ">= 0",
        )?;
        check(
            "plant.noise.std_mm",
            p.noise.std_mm,
            p.noise.std_mm >= 0.0,
            ">= 0",
        )?;
        check(
            "plant.ripple.mm_s_per_v",
            p.ripple.mm_s_per_v,
            p.ripple.mm_s_per_v >= 0.0,
            ">= 0",
        )?;
        check(
            "plant.ripple.hz",
            p.ripple.hz,
            p.ripple.mm_s_per_v == 0.0 || p.ripple.hz > 0.0,
            "> 0 when plant.ripple.mm_s_per_v > 0",
        )
    }
}

impl Config {
    fn validate_emulator(&self) -> Result<(), ConfigError> {
        let e = &self.emulator;
        check(
            "emulator.logic_battery_v",
            e.logic_battery_v,
            e.logic_battery_v >= 0.0,
            ">= 0",
        )?;
        check("emulator.temperature_c", e.temperature_c, true, "finite")?;
        if e.default_duty_accel == 0 {
            // Manual, cmds 68/69: cmds 32-34 ramp at this rate; it names no "off" value.
            return Err(ConfigError::invalid(
                "emulator.default_duty_accel",
                "must be > 0 duty counts per second (655360 is the factory value)",
            ));
        }
        if e.firmware_version().is_none() {
            return Err(ConfigError::invalid(
                "emulator.firmware",
                format!(
                    "must be MAJOR.MINOR.PATCH, e.g. \"4.1.34\" (got {:?})",
                    e.firmware
                ),
            ));
        }
        Ok(())
    }

    fn validate_home_pose(&self) -> Result<(), ConfigError> {
        self.home_stroke_mm().map(|_| ())
    }
}
