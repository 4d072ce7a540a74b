//! The `near-limit` controller: a per-leg time-optimal step servo re-planned every cycle from
//! the measured state. A leg that must move drives at full supply voltage, brakes when the
//! model (eqs. 9 and 14, the board's duty ramp and the cycle's latency) says the braking must
//! start, re-solves each braking cycle for the latest the brake can still wait (a ramp toward
//! the full reverse that the board runs by itself, cmds 52-54, released where ramping back
//! into the dead zone brings the leg to rest on the target), and hands over to eq. 17 (the
//! designed gains with dead-zone compensation) once it has nearly stopped. Because every
//! braking cycle starts from the measured position and speed, a plant that brakes weaker or
//! stronger than the model is corrected within the move, and a faster plant's speed is used:
//! nothing of the move is fixed in time.

mod brake;
mod estimate;
mod predictor;
mod servo;
#[cfg(test)]
mod tests;
mod timing;
mod tuning;

use platform_model::duty_ramp::{self, Ramp};
use platform_model::{saturate, volts_to_duty, ActuatorModel, DeadZone, PerLeg, LEGS};

use crate::legs::{LegCommand, LegController, LegSetpoint};
use crate::{ControlError, CycleResult};
use predictor::Predictor;
use servo::{Cycle, LegRead, LegServo};
use timing::{Lateness, ReadTiming};

pub use platform_model::duty_ramp::MAX_DUTY_ACCEL;
pub use tuning::NearLimitTuning;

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
    /// The least time a drive command is assumed to stand past its period, should the next
    /// cycle come late, s; the largest lateness the loop has measured lately raises it.
    pub late_reserve_s: f64,
}

impl NearLimitParams {
    /// The ramp rate the board applies, V/s (infinite for an instant step).
    fn ramp_v_per_s(&self) -> f64 {
        duty_ramp::board_rate(self.duty_accel, self.supply_v)
    }

    fn validate(&self) -> Result<(), ControlError> {
        let m = &self.model;
        for (name, value, ok) in [
            ("a", m.a, m.a > 0.0),
            ("k2", m.k2, m.k2 > 0.0),
            ("supply_v", self.supply_v, self.supply_v > 0.0),
            ("latency_s", self.latency_s, self.latency_s >= 0.0),
            ("period_s", self.period_s, self.period_s > 0.0),
            (
                "late_reserve_s",
                self.late_reserve_s,
                self.late_reserve_s >= 0.0,
            ),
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

/// Six near-limit servos over eq. 17 for the hold.
#[derive(Debug, Clone, PartialEq)]
pub struct NearLimitController {
    params: NearLimitParams,
    tuning: NearLimitTuning,
    hold: LegController,
    legs: [LegServo; LEGS],
    late: Lateness,
    reads: [ReadTiming; LEGS],
}

impl NearLimitController {
    /// Servos at rest, holding with `hold` (eq. 17 with dead-zone compensation), tuned as
    /// [`NearLimitTuning::DEFAULT`].
    pub fn new(params: NearLimitParams, hold: LegController) -> Result<Self, ControlError> {
        params.validate()?;
        Ok(Self {
            params,
            tuning: NearLimitTuning::DEFAULT,
            hold,
            legs: [LegServo::at_rest(params.ramp_v_per_s()); LEGS],
            late: Lateness::default(),
            reads: [ReadTiming::default(); LEGS],
        })
    }

    /// The same servos tuned as `tuning`.
    pub fn with_tuning(self, tuning: NearLimitTuning) -> Self {
        Self { tuning, ..self }
    }

    /// Plans with the duty acceleration the boards run at (as start-up read it back), which
    /// may differ from the one asked for.
    pub fn set_duty_accel(&mut self, duty_accel: u32) {
        self.params.duty_accel = duty_accel;
    }

    /// Folds one cycle's measured time from encoder read to duty acknowledgement, s, into the
    /// latency the predictions use (a link slower than its wire time, a USB bridge, a busy
    /// host: what the loop measures is what the board sees).
    pub fn observe_latency(&mut self, latency_s: f64) {
        if latency_s.is_finite() && latency_s >= 0.0 {
            let l = &mut self.params.latency_s;
            *l += self.tuning.latency_weight * (latency_s - *l);
        }
    }

    /// Takes how long after this cycle's start each leg's count was taken and the width of
    /// the span it can have been taken in, s: a leg's speed is its move over the time between
    /// its own reads, and its command lands the latency less that after its read.
    pub fn observe_reads(&mut self, after_start_s: &[f64; LEGS], spread_s: &[f64; LEGS]) {
        for (i, reads) in self.reads.iter_mut().enumerate() {
            reads.observe(after_start_s[i], spread_s[i], &self.tuning);
        }
    }

    /// Each leg's phase, leg 1 first.
    pub fn phases(&self) -> [Phase; LEGS] {
        self.legs.map(|l| l.phase.kind())
    }

    /// One control period of `dt` seconds, as [`LegController::update`]: eq. 17's command,
    /// with every moving leg's replaced by its servo's.
    pub fn update(&mut self, setpoint: &LegSetpoint, measured: &PerLeg, dt: f64) -> CycleResult {
        let mut command = self.hold.update(setpoint, measured, dt)?;
        let p = self.params;
        let reserve_s = self
            .late
            .reserve(dt, p.period_s, self.tuning.late_decay, p.late_reserve_s);
        let nominal = Predictor::new(p.model, p.dead_zone, p.ramp_v_per_s(), &self.tuning);
        let cycle = Cycle {
            params: &p,
            tuning: &self.tuning,
            dt,
            reserve_s,
            nominal: &nominal,
        };
        for (i, leg) in self.legs.iter_mut().enumerate() {
            let read = LegRead {
                x: measured[i],
                wanted: setpoint.length[i],
                read: self.reads[i].read,
            };
            let sent = match leg.step(&cycle, read) {
                None => nominal.default_ramp(command.applied_v[i]),
                Some(ramp) => {
                    // The hold law starts afresh when the leg is handed to it.
                    self.hold.reset_leg(i);
                    send(&mut command, i, ramp, &p)
                }
            };
            leg.sent(sent, dt);
        }
        Ok(command)
    }
}

/// Puts a servo's `ramp` into leg `i`'s place in `command`; returns the ramp the board runs.
fn send(command: &mut LegCommand, i: usize, ramp: Ramp, p: &NearLimitParams) -> Ramp {
    let supply = p.supply_v;
    let applied = saturate(ramp.goal, supply);
    command.applied_v[i] = applied;
    command.effective_v[i] = p.dead_zone.effective(applied);
    command.duty[i] = volts_to_duty(applied, supply);
    command.saturated[i] = applied.abs() >= supply;
    let ramp = Ramp {
        goal: applied,
        ..ramp
    };
    if ramp.rate < p.ramp_v_per_s() {
        command.duty_accel[i] = Some(duty_ramp::rate_to_accel(ramp.rate, supply));
    }
    ramp
}
