//! Six per-leg PIDs (eq. 17) with dead-zone compensation (inverse of eq. 14) and duty output.

use platform_model::{saturate, volts_to_duty};

use crate::compensation::DeadZoneCompensation;
use crate::notch::Notch;
use crate::pid::{FeedForward, Gains, Pid, PidInput, PidParams};
use crate::{ControlError, CycleResult};
use platform_model::{PerLeg, LEGS};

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
    pub dead_zone: Option<DeadZoneCompensation>,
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
    /// The duty acceleration each leg's duty is to ramp at (cmds 52-54), duty counts/s; `None`:
    /// the board's default one (cmds 32-34).
    pub duty_accel: [Option<u32>; LEGS],
}

/// Six independent leg controllers (the paper applies one design to every actuator).
#[derive(Debug, Clone, PartialEq)]
pub struct LegController {
    config: LegControllerConfig,
    pids: [Pid; LEGS],
    /// Each leg's notch on its output, when the plant has a mode to keep it off.
    notches: Option<[Notch; LEGS]>,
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
            notches: None,
        })
    }

    /// The same controller with every leg's output (U_E, before dead-zone compensation)
    /// through `notch`.
    pub fn with_notch(mut self, notch: Notch) -> Self {
        self.notches = Some([notch; LEGS]);
        self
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

    /// Forget leg `index`'s (0-based) integral and derivative history; other legs keep theirs.
    pub fn reset_leg(&mut self, index: usize) {
        if let Some(pid) = self.pids.get_mut(index) {
            pid.reset();
        }
        if let Some(notch) = self.notches.as_mut().and_then(|n| n.get_mut(index)) {
            notch.reset();
        }
    }

    /// One control period of `dt` seconds: setpoints and measured lengths to voltages and duties.
    pub fn update(&mut self, setpoint: &LegSetpoint, measured: &PerLeg, dt: f64) -> CycleResult {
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
            let output = match &mut self.notches {
                Some(notches) => notches[i].apply(terms.output),
                None => terms.output,
            };
            let applied = match self.config.dead_zone {
                Some(dz) => dz.compensate(output),
                None => output,
            };
            let applied = saturate(applied, self.config.supply_v);
            command.effective_v[i] = output;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::{place_poles, ClosedLoopPoles};
    use platform_model::ActuatorModel;

    const DT: f64 = 0.01;

    fn config(gains: Gains, feed_forward: Option<FeedForward>) -> LegControllerConfig {
        LegControllerConfig {
            gains,
            derivative_filter_s: 0.01,
            integral_limit_v: 3.0,
            supply_v: 12.0,
            dead_zone: Some(DeadZoneCompensation::paper()),
            feed_forward,
        }
    }

    fn designed() -> (Gains, FeedForward) {
        let model = ActuatorModel::paper();
        let gains = place_poles(&model, &ClosedLoopPoles::Triple { p: 8.0 }).expect("realisable");
        (gains, FeedForward::of(&model).expect("valid model"))
    }

    #[test]
    fn applied_voltage_is_the_compensated_effective_voltage_and_duty_follows() {
        let gains = Gains {
            kp: 1.0,
            ki: 0.0,
            kd: 0.0,
        };
        let mut controller = LegController::new(config(gains, None)).expect("valid");
        let setpoint = LegSetpoint::lengths([101.0, 99.0, 100.0, 150.0, 50.0, 100.5]);
        let cmd = controller
            .update(&setpoint, &[100.0; LEGS], DT)
            .expect("finite");
        assert_eq!(cmd.effective_v[0], 1.0);
        assert!((cmd.applied_v[0] - 2.9353).abs() < 1e-12);
        assert!((cmd.applied_v[1] + 2.365).abs() < 1e-12);
        assert_eq!(cmd.applied_v[2], 0.0);
        // Saturated: the effective voltage stops where the supply runs out.
        assert!((cmd.effective_v[3] - (12.0 - 1.9353)).abs() < 1e-12);
        assert_eq!(cmd.applied_v[3], 12.0);
        assert_eq!(cmd.duty[3], 32767);
        assert!((cmd.effective_v[4] - (-12.0 + 1.365)).abs() < 1e-12);
        assert_eq!(cmd.duty[4], -32767);
        assert!(cmd.saturated[3] && cmd.saturated[4] && !cmd.saturated[0]);
        assert_eq!(cmd.duty[0], volts_to_duty(2.9353, 12.0));
    }

    #[test]
    fn without_compensation_the_effective_voltage_is_applied_directly() {
        let gains = Gains {
            kp: 1.0,
            ki: 0.0,
            kd: 0.0,
        };
        let mut cfg = config(gains, None);
        cfg.dead_zone = None;
        let mut controller = LegController::new(cfg).expect("valid");
        let setpoint = LegSetpoint::lengths([101.0, 99.0, 100.0, 150.0, 50.0, 100.5]);
        let cmd = controller
            .update(&setpoint, &[100.0; LEGS], DT)
            .expect("finite");
        assert_eq!(cmd.applied_v, cmd.effective_v);
        assert_eq!(cmd.applied_v[3], 12.0);
    }

    #[test]
    fn feed_forward_acts_on_the_setpoint_velocity_and_acceleration() {
        let gains = Gains {
            kp: 0.0,
            ki: 0.0,
            kd: 0.0,
        };
        let ff = FeedForward::of(&ActuatorModel::paper()).expect("valid");
        let mut cfg = config(gains, Some(ff));
        cfg.dead_zone = None;
        let mut controller = LegController::new(cfg).expect("valid");
        let setpoint = LegSetpoint {
            length: [100.0; LEGS],
            velocity: Some([10.0, 0.0, 0.0, 0.0, 0.0, -10.0]),
            acceleration: Some([0.0, 74.75, 0.0, 0.0, 0.0, 0.0]),
        };
        let cmd = controller
            .update(&setpoint, &[100.0; LEGS], DT)
            .expect("finite");
        assert!((cmd.effective_v[0] - 10.0 * 12.79 / 74.75).abs() < 1e-12);
        assert!((cmd.effective_v[1] - 1.0).abs() < 1e-12);
        assert!((cmd.effective_v[5] + 10.0 * 12.79 / 74.75).abs() < 1e-12);
        assert_eq!(cmd.effective_v[2], 0.0);
    }

    #[test]
    fn a_non_finite_measurement_is_an_error_naming_the_leg() {
        let (gains, _) = designed();
        let mut controller = LegController::new(config(gains, None)).expect("valid");
        let mut measured = [100.0; LEGS];
        measured[3] = f64::NAN;
        let err = controller
            .update(&LegSetpoint::lengths([100.0; LEGS]), &measured, DT)
            .expect_err("NaN");
        assert!(matches!(
            err,
            ControlError::NonFiniteLegInput {
                leg: 4,
                name: "measured length",
                ..
            }
        ));
        assert_eq!(err.kind(), crate::ErrorKind::InvalidInput);
    }

    #[test]
    fn a_supply_that_cannot_clear_the_dead_zone_is_refused() {
        let (gains, _) = designed();
        let mut cfg = config(gains, None);
        cfg.supply_v = 1.5;
        assert!(matches!(
            LegController::new(cfg),
            Err(ControlError::InvalidParameter {
                name: "supply_v (does not clear the dead zone)",
                ..
            })
        ));
    }

    #[test]
    fn reset_clears_every_leg() {
        let (gains, _) = designed();
        let mut controller = LegController::new(config(gains, None)).expect("valid");
        controller
            .update(&LegSetpoint::lengths([100.1; LEGS]), &[100.0; LEGS], DT)
            .expect("finite");
        assert!(controller.pid(5).expect("leg 6").integral_v() > 0.0);
        controller.reset();
        assert!((0..LEGS).all(|i| controller.pid(i).expect("leg").integral_v() == 0.0));
    }
}
