//! The `near-limit` controller: a per-leg time-optimal step servo re-planned every cycle from
//! the measured state. A leg that must move drives at full supply voltage, brakes when the
//! model (eqs. 9 and 14, the board's duty ramp and the cycle's latency) says the braking must
//! start, solves each braking cycle anew for the constant voltage that brings it to rest on the
//! target, and hands over to eq. 17 (the designed gains with dead-zone compensation) once it
//! has nearly stopped. Because every braking cycle starts from the measured position and speed,
//! a plant that brakes weaker or stronger than the model is corrected within the move, and a
//! faster plant's speed is used: nothing of the move is fixed in time.

use platform_model::{saturate, volts_to_duty, ActuatorModel, DeadZone, DUTY_FULL_SCALE};

use super::legs::{LegCommand, LegController, LegSetpoint};
use super::ControlError;
use crate::pose::{PerLeg, LEGS};

/// Share of the full reverse voltage the brake decision plans with: the rest is the reserve
/// that lets a braking cycle stop a plant braking up to ~20 % weaker than the model (k2 −15 %
/// with a −25 %). Chosen in virtual time over the mismatch cases of `bench paper`: 0.9 overshoots
/// on the weak plant, 0.7 costs 10-15 ms of every move.
pub const BRAKE_SHARE: f64 = 0.8;
/// Speed toward the target under which a braking leg is handed to eq. 17, mm/s.
pub const HOLD_SPEED_MM_S: f64 = 4.0;
/// A setpoint this far from the leg and from the last target starts a move, mm; smaller
/// changes (a trajectory moving on) are eq. 17's.
pub const MOVE_THRESHOLD_MM: f64 = 1.0;
/// Integration step of the predictions: the board's ramp tick.
const PREDICT_STEP_S: f64 = 1e-3;
/// Longest prediction, s: a full-speed leg stops far sooner.
const PREDICT_HORIZON_S: f64 = 2.0;
/// Bisection steps on the braking voltage: 24 V / 2¹⁶ ≈ 0.4 mV.
const BRAKE_ITERATIONS: usize = 16;

/// What the near-limit servo knows of the plant and the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearLimitParams {
    /// Eq. 9's model (a and k2 are used; the k1 mode is a 6 µm ripple).
    pub model: ActuatorModel,
    /// Eq. 14's dead zone.
    pub dead_zone: DeadZone,
    /// Supply voltage, V.
    pub supply_v: f64,
    /// The board's duty acceleration (cmds 68/69), duty counts per second; 0 steps at once.
    pub duty_accel: u32,
    /// Time from a cycle's encoder read to its duty landing on the board, s.
    pub latency_s: f64,
    /// Nominal control period, s.
    pub period_s: f64,
}

impl NearLimitParams {
    /// The ramp rate the board applies, V/s (infinite for an instant step).
    fn ramp_v_per_s(&self) -> f64 {
        if self.duty_accel == 0 {
            f64::INFINITY
        } else {
            f64::from(self.duty_accel) * self.supply_v / f64::from(DUTY_FULL_SCALE)
        }
    }

    fn validate(&self) -> Result<(), ControlError> {
        let m = &self.model;
        for (name, value, ok) in [
            ("a", m.a, m.a > 0.0),
            ("k2", m.k2, m.k2 > 0.0),
            ("supply_v", self.supply_v, self.supply_v > 0.0),
            ("latency_s", self.latency_s, self.latency_s >= 0.0),
            ("period_s", self.period_s, self.period_s > 0.0),
        ] {
            if !(value.is_finite() && ok) {
                return Err(ControlError::InvalidParameter { name, value });
            }
        }
        Ok(())
    }
}

/// Where a leg is in its move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Eq. 17 holds (or tracks) the setpoint.
    Hold,
    /// Full supply voltage toward the target.
    Drive,
    /// Braking onto the target, re-solved each cycle.
    Brake,
}

/// One leg's servo state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LegServo {
    phase: Phase,
    /// Length the current move ends at, mm.
    target: f64,
    /// +1 or −1: the move's direction.
    direction: f64,
    /// The board's applied voltage where the last command landed, V (host-side ramp model).
    level_v: f64,
    /// The voltage last commanded, V.
    goal_v: f64,
    /// Last measured length, mm.
    last_mm: Option<f64>,
}

/// The plant as the predictions see it: eq. 9's first-order part through eq. 14, the ramp.
#[derive(Debug, Clone, Copy)]
struct Predictor {
    params: NearLimitParams,
    ramp_step_v: f64,
    decay: f64,
    gain: f64,
}

impl Predictor {
    fn new(params: NearLimitParams) -> Self {
        let a = params.model.a;
        let decay = (-a * PREDICT_STEP_S).exp();
        Self {
            params,
            ramp_step_v: params.ramp_v_per_s() * PREDICT_STEP_S,
            decay,
            // Exact zero-order hold of v' = −a v + k2 U_E over one step.
            gain: params.model.k2 / a * (1.0 - decay),
        }
    }

    /// One step: the board ramps toward `goal`, the leg responds; returns the new state.
    fn step(&self, x: f64, v: f64, level: f64, goal: f64) -> (f64, f64, f64) {
        let level = if (goal - level).abs() <= self.ramp_step_v {
            goal
        } else {
            level + self.ramp_step_v.copysign(goal - level)
        };
        let u_e = self.params.dead_zone.effective(level);
        let v_next = v * self.decay + self.gain * u_e;
        (x + 0.5 * (v + v_next) * PREDICT_STEP_S, v_next, level)
    }

    /// Where the leg stops (its speed toward `direction` reaches 0): `first` is held for
    /// `first_s`, then `then` until the stop; starts from length `x`, speed `v`, board level
    /// `level`. Past the horizon, where it is then.
    fn stop_at(
        &self,
        (mut x, mut v, mut level): (f64, f64, f64),
        direction: f64,
        (first, first_s): (f64, f64),
        then: f64,
    ) -> f64 {
        let first_steps = (first_s / PREDICT_STEP_S).round() as usize;
        let horizon = (PREDICT_HORIZON_S / PREDICT_STEP_S) as usize;
        for k in 0..horizon {
            let goal = if k < first_steps { first } else { then };
            (x, v, level) = self.step(x, v, level, goal);
            if k >= first_steps && v * direction <= 0.0 {
                break;
            }
        }
        x
    }

    /// The board's level after `dt` more of ramping from `level` toward `goal`.
    fn ramped(&self, level: f64, goal: f64, dt: f64) -> f64 {
        let reach = self.params.ramp_v_per_s() * dt;
        if (goal - level).abs() <= reach {
            goal
        } else {
            level + reach.copysign(goal - level)
        }
    }
}

/// Six near-limit servos over eq. 17 for the hold.
#[derive(Debug, Clone, PartialEq)]
pub struct NearLimitController {
    predictor_params: NearLimitParams,
    hold: LegController,
    legs: [LegServo; LEGS],
}

impl NearLimitController {
    /// Servos at rest, holding with `hold` (eq. 17 with dead-zone compensation).
    pub fn new(params: NearLimitParams, hold: LegController) -> Result<Self, ControlError> {
        params.validate()?;
        Ok(Self {
            predictor_params: params,
            hold,
            legs: [LegServo {
                phase: Phase::Hold,
                target: f64::NAN,
                direction: 1.0,
                level_v: 0.0,
                goal_v: 0.0,
                last_mm: None,
            }; LEGS],
        })
    }

    /// Each leg's phase, leg 1 first.
    pub fn phases(&self) -> [Phase; LEGS] {
        self.legs.map(|l| l.phase)
    }

    /// One control period of `dt` seconds, as [`LegController::update`].
    pub fn update(
        &mut self,
        setpoint: &LegSetpoint,
        measured: &PerLeg,
        dt: f64,
    ) -> Result<LegCommand, ControlError> {
        let mut command = self.hold.update(setpoint, measured, dt)?;
        let predictor = Predictor::new(self.predictor_params);
        let p = self.predictor_params;
        let supply = p.supply_v;
        for i in 0..LEGS {
            let leg = &mut self.legs[i];
            let x = measured[i];
            let wanted = setpoint.length[i];
            // The board's level now (at the encoder read): the last command has been ramping
            // since it landed, one latency after the previous read.
            let level_now = predictor.ramped(leg.level_v, leg.goal_v, (dt - p.latency_s).max(0.0));
            let v = match leg.last_mm {
                // The mean speed over the last period, carried half a period on by the model.
                Some(last) => {
                    let mean = (x - last) / dt;
                    let u_e = p.dead_zone.effective(level_now);
                    mean + 0.5 * dt * (-p.model.a * mean + p.model.k2 * u_e)
                }
                None => 0.0,
            };
            leg.last_mm = Some(x);
            let moved_on = leg.target.is_nan() || (leg.target - wanted).abs() > MOVE_THRESHOLD_MM;
            if moved_on && (wanted - x).abs() > MOVE_THRESHOLD_MM {
                leg.phase = Phase::Drive;
                leg.direction = (wanted - x).signum();
            }
            leg.target = wanted;
            let state = (x, v, level_now);
            let dir = leg.direction;
            let lag = (leg.goal_v, p.latency_s);
            if leg.phase == Phase::Drive {
                // Drive one more period, then brake at the planned share: still short?
                let full = supply * dir;
                let ahead = predictor.stop_at(
                    predictor.stop_state_after(state, lag, (full, p.period_s)),
                    dir,
                    (full, 0.0),
                    -BRAKE_SHARE * full,
                );
                if (ahead - wanted) * dir >= 0.0 {
                    leg.phase = Phase::Brake;
                }
            }
            if leg.phase == Phase::Brake && (v * dir < HOLD_SPEED_MM_S || (wanted - x) * dir <= 0.0)
            {
                leg.phase = Phase::Hold;
            }
            let out = match leg.phase {
                Phase::Hold => {
                    leg.level_v = predictor.ramped(leg.level_v, leg.goal_v, dt);
                    leg.goal_v = command.applied_v[i];
                    continue;
                }
                Phase::Drive => supply * dir,
                Phase::Brake => {
                    // The constant voltage from now that stops the leg on the target: the
                    // stop point grows with the voltage, whichever way the leg moves.
                    let (mut lo, mut hi) = (-supply, supply);
                    for _ in 0..BRAKE_ITERATIONS {
                        let mid = 0.5 * (lo + hi);
                        let stop = predictor.stop_at(state, dir, lag, mid);
                        if stop < wanted {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    0.5 * (lo + hi)
                }
            };
            // The hold law starts afresh when the leg is handed to it.
            self.hold.reset_leg(i);
            let applied = saturate(out, supply);
            leg.level_v = predictor.ramped(leg.level_v, leg.goal_v, dt);
            leg.goal_v = applied;
            command.applied_v[i] = applied;
            command.effective_v[i] = p.dead_zone.effective(applied);
            command.duty[i] = volts_to_duty(applied, supply);
            command.saturated[i] = applied.abs() >= supply;
        }
        Ok(command)
    }
}

impl Predictor {
    /// The state after holding `first` for `first_s` and then `second` for `second_s`.
    fn stop_state_after(
        &self,
        (mut x, mut v, mut level): (f64, f64, f64),
        (first, first_s): (f64, f64),
        (second, second_s): (f64, f64),
    ) -> (f64, f64, f64) {
        let n1 = (first_s / PREDICT_STEP_S).round() as usize;
        let n2 = (second_s / PREDICT_STEP_S).round() as usize;
        for k in 0..n1 + n2 {
            let goal = if k < n1 { first } else { second };
            (x, v, level) = self.step(x, v, level, goal);
        }
        (x, v, level)
    }
}
