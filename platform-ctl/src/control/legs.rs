//! Six per-leg PIDs (eq. 17) with dead-zone compensation (inverse of eq. 14) and duty output.

use super::deadzone::{saturate, volts_to_duty, DeadZone};
use super::pid::{FeedForward, Gains, Pid, PidInput, PidParams};
use super::ControlError;
use crate::pose::{PerLeg, LEGS};

/// How the six legs are controlled (the same settings for every leg, as in the paper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegControllerConfig {
    /// Eq. 17 gains.
    pub gains: Gains,
    /// Time constant of the derivative filter, s.
    pub derivative_filter_s: f64,
    /// Bound on the integral contribution, ±V.
    pub integral_limit_v: f64,
    /// Supply voltage: duty ±32767 is ±supply, V.
    pub supply_v: f64,
    /// Dead-zone compensation to add before saturation, or `None` to apply U_E directly.
    pub dead_zone: Option<DeadZone>,
    /// Velocity/acceleration feed-forward, or `None` for pure feedback.
    pub feed_forward: Option<FeedForward>,
}

/// One cycle's setpoint for the six legs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegSetpoint {
    /// Desired leg lengths, mm.
    pub length: PerLeg,
    /// Desired leg velocities, mm/s, when the trajectory knows them.
    pub velocity: Option<PerLeg>,
    /// Desired leg accelerations, mm/s², when the trajectory knows them.
    pub acceleration: Option<PerLeg>,
}

impl LegSetpoint {
    /// A setpoint of lengths only (no feed-forward information).
    pub fn lengths(length: PerLeg) -> Self {
        Self {
            length,
            velocity: None,
            acceleration: None,
        }
    }
}

/// One cycle's output for the six legs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegCommand {
    /// Effective voltage U_E asked of each leg by the PID (eq. 17), V.
    pub effective_v: PerLeg,
    /// Voltage applied after dead-zone compensation and saturation, V.
    pub applied_v: PerLeg,
    /// RoboClaw duty for each leg, ±32767.
    pub duty: [i16; LEGS],
    /// Whether each leg's PID output hit its limit.
    pub saturated: [bool; LEGS],
}

/// Six independent leg controllers (the paper applies one design to every actuator).
#[derive(Debug, Clone, PartialEq)]
pub struct LegController {
    config: LegControllerConfig,
    pids: [Pid; LEGS],
}

impl LegController {
    /// Six controllers at rest.
    ///
    /// The PID output is limited to the effective voltages the supply can deliver: with
    /// compensation, `supply − high` up and `−supply − low` down, so the applied voltage never
    /// exceeds the supply and the integral sees the saturation that really happens.
    pub fn new(config: LegControllerConfig) -> Result<Self, ControlError> {
        if !(config.supply_v.is_finite() && config.supply_v > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "supply_v",
                value: config.supply_v,
            });
        }
        let (output_min_v, output_max_v) = match config.dead_zone {
            Some(dz) => (
                dz.min_effective(config.supply_v),
                dz.max_effective(config.supply_v),
            ),
            None => (-config.supply_v, config.supply_v),
        };
        if output_min_v >= 0.0 || output_max_v <= 0.0 {
            return Err(ControlError::InvalidParameter {
                name: "supply_v (does not clear the dead zone)",
                value: config.supply_v,
            });
        }
        let params = PidParams {
            gains: config.gains,
            derivative_filter_s: config.derivative_filter_s,
            integral_limit_v: config.integral_limit_v,
            output_min_v,
            output_max_v,
        };
        let pid = Pid::new(params)?;
        Ok(Self {
            config,
            pids: core::array::from_fn(|_| pid.clone()),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &LegControllerConfig {
        &self.config
    }

    /// The PID of leg `index` (0-based), for inspection.
    pub fn pid(&self, index: usize) -> Option<&Pid> {
        self.pids.get(index)
    }

    /// Forget every leg's integral and derivative history.
    pub fn reset(&mut self) {
        for pid in &mut self.pids {
            pid.reset();
        }
    }

    /// One control period of `dt` seconds: setpoints and measured lengths to voltages and duties.
    pub fn update(
        &mut self,
        setpoint: &LegSetpoint,
        measured: &PerLeg,
        dt: f64,
    ) -> Result<LegCommand, ControlError> {
        check_finite("setpoint length", &setpoint.length)?;
        check_finite("measured length", measured)?;
        if let Some(v) = &setpoint.velocity {
            check_finite("setpoint velocity", v)?;
        }
        if let Some(a) = &setpoint.acceleration {
            check_finite("setpoint acceleration", a)?;
        }
        let mut command = LegCommand::default();
        for (i, pid) in self.pids.iter_mut().enumerate() {
            // Absent trajectory derivatives mean "not known": feedback alone acts.
            let velocity = setpoint.velocity.map_or(0.0, |v| v[i]);
            let acceleration = setpoint.acceleration.map_or(0.0, |a| a[i]);
            let feed_forward_v = self
                .config
                .feed_forward
                .map_or(0.0, |ff| ff.voltage(velocity, acceleration));
            let terms = pid.update(
                PidInput {
                    setpoint: setpoint.length[i],
                    measurement: measured[i],
                    setpoint_velocity: velocity,
                    feed_forward_v,
                },
                dt,
            )?;
            let applied = match self.config.dead_zone {
                Some(dz) => dz.compensate(terms.output),
                None => terms.output,
            };
            let applied = saturate(applied, self.config.supply_v);
            command.effective_v[i] = terms.output;
            command.applied_v[i] = applied;
            command.duty[i] = volts_to_duty(applied, self.config.supply_v);
            command.saturated[i] = terms.saturated;
        }
        Ok(command)
    }
}

fn check_finite(name: &'static str, values: &PerLeg) -> Result<(), ControlError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(ControlError::NonFiniteLegInput {
            leg: i + 1,
            name,
            value: values[i],
        }),
        None => Ok(()),
    }
}
