//! What one step recording does: the leg, the step, its timings and limits.

use std::time::Duration;

use platform_model::Channel;
use platform_model::Config;
use roboclaw_driver::MAX_DUTY;

use super::error::{invalid, RecordError};
use super::{DEFAULT_MAX_TRAVEL_MM, DEFAULT_MAX_WAIT_S};

/// One step to record: where the leg is, the step, and how long.
#[derive(Debug, Clone, PartialEq)]
pub struct StepPlan {
    /// Leg number (1-6), for the record's name.
    pub leg: usize,
    /// Packet-serial address of the leg's controller.
    pub address: u8,
    /// The leg's channel on that controller.
    pub channel: Channel,
    /// Asked step voltage, V (the applied one is the nearest duty's, see [`StepPlan::duty`]).
    pub voltage_v: f64,
    /// Supply voltage: duty ±32767 is ± this, V.
    pub supply_v: f64,
    /// Rest at 0 V before the step, s (at least one reading is taken at rest).
    pub rest_s: f64,
    /// Longest wait for the leg to be at rest before the rest begins, s (0: no wait).
    pub max_wait_s: f64,
    /// Read the controller's speed (cmds 18/19) after every count, for the record.
    pub read_speeds: bool,
    /// Length of the step, s.
    pub duration_s: f64,
    /// Stroke per count (eq. 8 slope), mm, for the travel limit.
    pub mm_per_count: f64,
    /// End the record early once the leg has moved this far from where the step began, mm.
    pub max_travel_mm: Option<f64>,
    /// Serial timeout armed (cmd 14) before the first command, or `None` to leave it.
    pub serial_timeout: Option<Duration>,
    /// Default duty acceleration set on both channels (cmds 68/69) before the first step,
    /// duty counts/s, or `None` to leave the board's and only read it (cmd 81).
    pub duty_accel: Option<u32>,
    /// Encoder reads in a row that may fail (after the client's retries) before the record
    /// fails: one lost reading is weather and only leaves a longer gap between two rows, a
    /// streak is a dead link (the control loop's rule, docs/architecture.md, "Safety").
    pub max_failed_reads: u32,
}

impl StepPlan {
    /// The plan for `leg` (1-6) of `config`: its controller and channel, the supply, eq. 8's
    /// slope, the config's serial timeout and the default travel limit.
    pub fn from_config(
        config: &Config,
        leg: usize,
        voltage_v: f64,
        rest_s: f64,
        duration_s: f64,
    ) -> Result<Self, RecordError> {
        let at = config
            .leg_channel(leg)
            .ok_or(RecordError::NoSuchLeg { leg })?;
        let plan = Self {
            leg,
            address: at.address,
            channel: at.channel,
            voltage_v,
            supply_v: config.actuator.supply_v,
            rest_s,
            max_wait_s: DEFAULT_MAX_WAIT_S,
            read_speeds: true,
            duration_s,
            mm_per_count: config.actuator.mm_per_count,
            max_travel_mm: Some(DEFAULT_MAX_TRAVEL_MM),
            serial_timeout: Some(Duration::from_millis(config.safety.serial_timeout_ms)),
            duty_accel: Some(config.control.duty_accel),
            max_failed_reads: config.safety.max_failed_cycles,
        };
        plan.validate()?;
        Ok(plan)
    }

    /// Checks every value; the error names the first bad one.
    pub fn validate(&self) -> Result<(), RecordError> {
        if !(self.supply_v.is_finite() && self.supply_v > 0.0) {
            return invalid("supply_v", self.supply_v, "> 0");
        }
        if !(self.voltage_v.is_finite() && self.voltage_v.abs() <= self.supply_v) {
            return invalid("voltage_v", self.voltage_v, "within ± the supply");
        }
        if self.duty() == 0 {
            return invalid("voltage_v", self.voltage_v, "a non-zero duty");
        }
        if !(self.rest_s.is_finite() && self.rest_s >= 0.0) {
            return invalid("rest_s", self.rest_s, ">= 0");
        }
        if !(self.max_wait_s.is_finite() && self.max_wait_s >= 0.0) {
            return invalid("max_wait_s", self.max_wait_s, ">= 0");
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return invalid("duration_s", self.duration_s, "> 0");
        }
        if !(self.mm_per_count.is_finite() && self.mm_per_count > 0.0) {
            return invalid("mm_per_count", self.mm_per_count, "> 0");
        }
        if self.max_failed_reads == 0 {
            return invalid("max_failed_reads", 0.0, ">= 1");
        }
        if let Some(travel) = self.max_travel_mm {
            if !(travel.is_finite() && travel > 0.0) {
                return invalid("max_travel_mm", travel, "> 0");
            }
        }
        Ok(())
    }

    /// The step's duty: the voltage as a share of the supply, rounded (docs/paper-notes.md, "Drive signal").
    pub fn duty(&self) -> i16 {
        let duty = (self.voltage_v / self.supply_v * f64::from(MAX_DUTY)).round();
        // `validate` keeps |voltage| ≤ supply, so |duty| ≤ MAX_DUTY; the clamp guards the cast.
        duty.clamp(-f64::from(MAX_DUTY), f64::from(MAX_DUTY)) as i16
    }

    /// The voltage the step's duty applies, V: what the record's rows carry.
    pub fn applied_voltage_v(&self) -> f64 {
        f64::from(self.duty()) / f64::from(MAX_DUTY) * self.supply_v
    }

    pub(super) fn name(&self) -> String {
        format!("leg {} step {:+.3} V", self.leg, self.applied_voltage_v())
    }
}
