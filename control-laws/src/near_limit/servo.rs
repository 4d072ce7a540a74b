//! One leg's servo: a state machine of hold, drive and brake, stepped once per cycle from the
//! leg's read.

use platform_model::duty_ramp::Ramp;
use platform_model::{ActuatorModel, DeadZone};

use super::brake::{self, BrakeProblem, DriveCommand};
use super::estimate::{Estimate, Interval};
use super::predictor::{Held, LegState, Predictor};
use super::timing::{leg_times, LegTimes, ReadTime};
use super::{NearLimitParams, NearLimitTuning, Phase};

/// Where a leg is in its move, with what that phase keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum ServoPhase {
    /// Eq. 17 holds (or tracks) the setpoint.
    Hold,
    /// Full supply voltage toward the target, `direction` (+1 or −1) the move's.
    Drive {
        /// +1 or −1: the move's direction.
        direction: f64,
    },
    /// Braking onto the target, re-solved each cycle.
    Brake {
        /// +1 or −1: the move's direction.
        direction: f64,
        /// Cycles in a row the leg has been slow.
        slow_cycles: u32,
    },
}

impl ServoPhase {
    /// The phase without its data.
    pub(super) fn kind(&self) -> Phase {
        match self {
            Self::Hold => Phase::Hold,
            Self::Drive { .. } => Phase::Drive,
            Self::Brake { .. } => Phase::Brake,
        }
    }
}

/// What every leg's step shares in one cycle.
#[derive(Debug, Clone, Copy)]
pub(super) struct Cycle<'a> {
    /// The servo's parameters, its latency as measured lately.
    pub(super) params: &'a NearLimitParams,
    /// Its tuning.
    pub(super) tuning: &'a NearLimitTuning,
    /// This cycle's period, s.
    pub(super) dt: f64,
    /// How long past its period a command may stand if the next cycle is late, s.
    pub(super) reserve_s: f64,
    /// The plant as the model has it.
    pub(super) nominal: &'a Predictor,
}

impl Cycle<'_> {
    /// The board's default ramp rate, V/s.
    fn full_rate(&self) -> f64 {
        self.params.ramp_v_per_s()
    }

    fn dead_zone(&self) -> &DeadZone {
        &self.params.dead_zone
    }
}

/// One leg's read this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct LegRead {
    /// Measured length, mm.
    pub(super) x: f64,
    /// The setpoint, mm.
    pub(super) wanted: f64,
    /// When it was read.
    pub(super) read: ReadTime,
}

/// One leg's servo state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct LegServo {
    pub(super) phase: ServoPhase,
    /// The last setpoint, mm (NaN before the first).
    target: f64,
    /// The board's applied voltage where the last command landed, V (host-side ramp model).
    level_v: f64,
    /// The command last sent.
    goal: Ramp,
    /// The command in force until the last one landed.
    prev_goal: Ramp,
    /// Last measured length, mm.
    last_mm: Option<f64>,
    /// When that length was read.
    last_read: ReadTime,
    /// The board's level at the last read, V.
    read_level_v: f64,
    /// This leg's estimate of a and k2.
    estimate: Estimate,
}

impl LegServo {
    /// A servo at rest, the board at 0 V ramping at `rate` V/s.
    pub(super) fn at_rest(rate: f64) -> Self {
        let at_rest = Ramp { goal: 0.0, rate };
        Self {
            phase: ServoPhase::Hold,
            target: f64::NAN,
            level_v: 0.0,
            goal: at_rest,
            prev_goal: at_rest,
            last_mm: None,
            last_read: ReadTime::default(),
            read_level_v: 0.0,
            estimate: Estimate::default(),
        }
    }

    /// One cycle: the leg's speed from its reads, its phase, and the command a moving leg
    /// sends instead of eq. 17's (`None` while eq. 17 holds).
    pub(super) fn step(&mut self, cycle: &Cycle<'_>, leg: LegRead) -> Option<Ramp> {
        let times = leg_times(cycle.dt, leg.read, self.last_read, cycle.params.latency_s);
        // The last command has been ramping since it landed, a latency after the last
        // cycle's start: the board's level now, at the encoder read.
        let level_now = self.goal.level_after(self.level_v, times.after_landing);
        let v = self.measure(cycle, &leg, &times, level_now);
        self.retarget(&leg, cycle.tuning);
        let state = LegState {
            x: leg.x,
            v,
            level: level_now,
        };
        let lag = Held {
            command: self.goal,
            span_s: times.lag,
        };
        self.advance(cycle, &leg, state, lag)
    }

    /// Takes the command sent this cycle, which lands after this one's.
    pub(super) fn sent(&mut self, command: Ramp, dt: f64) {
        self.level_v = self.goal.level_after(self.level_v, dt);
        self.prev_goal = self.goal;
        self.goal = command;
    }

    /// The leg's speed at its read, and what the period since the last read teaches the
    /// estimate of a and k2.
    fn measure(&mut self, cycle: &Cycle<'_>, leg: &LegRead, t: &LegTimes, level_now: f64) -> f64 {
        let p = cycle.params;
        let moving = self.phase != ServoPhase::Hold;
        let mut v = 0.0;
        if let Some(last) = self.last_mm {
            let blur = leg.read.blur_s;
            let last_blur = self.last_read.blur_s;
            let mean = (leg.x - last) / t.since_read;
            let u_mean = cycle.nominal.mean_effective(
                self.read_level_v,
                Held {
                    command: self.prev_goal,
                    span_s: t.since_read - t.after_landing,
                },
                Held {
                    command: self.goal,
                    span_s: t.after_landing,
                },
            );
            let certain = blur.max(last_blur) <= cycle.tuning.uncertain_read_s;
            let interval = Interval {
                mean_speed: mean,
                mean_effective_v: u_mean,
                length_s: t.since_read,
                certain,
            };
            self.estimate
                .observe(moving.then_some(interval), &p.model, cycle.tuning);
            // Where a read's instant is uncertain, the fastest the move allows: a leg
            // thought faster brakes sooner, one thought slower overshoots.
            let shortest = (t.since_read - blur - last_blur).max(0.5 * t.since_read);
            let fastest = (leg.x - last) / shortest;
            // The mean speed since the last read, carried half that time on by the model.
            let u_e = cycle.dead_zone().effective(level_now);
            v = fastest + 0.5 * t.since_read * (-p.model.a * fastest + p.model.k2 * u_e);
        }
        self.last_mm = Some(leg.x);
        self.last_read = leg.read;
        self.read_level_v = level_now;
        v
    }

    /// Starts a move when the setpoint jumps far from the leg and from the last target.
    fn retarget(&mut self, leg: &LegRead, tuning: &NearLimitTuning) {
        let threshold = tuning.move_threshold_mm;
        let moved_on = self.target.is_nan() || (self.target - leg.wanted).abs() > threshold;
        if moved_on && (leg.wanted - leg.x).abs() > threshold {
            self.phase = ServoPhase::Drive {
                direction: (leg.wanted - leg.x).signum(),
            };
        }
        self.target = leg.wanted;
    }

    /// The phase's step: drive on or start braking, brake on or hand over to eq. 17.
    fn advance(
        &mut self,
        cycle: &Cycle<'_>,
        leg: &LegRead,
        state: LegState,
        lag: Held,
    ) -> Option<Ramp> {
        let tuning = cycle.tuning;
        let problem = |direction: f64, predictor| BrakeProblem {
            predictor,
            state,
            lag,
            direction,
            target: leg.wanted,
            supply_v: cycle.params.supply_v,
            period_s: cycle.params.period_s,
            reserve_s: cycle.reserve_s,
            brake_share: tuning.brake_share,
            iterations: tuning.brake_iterations,
        };
        match self.phase {
            ServoPhase::Hold => None,
            ServoPhase::Drive { direction } => {
                let predictor = self.predictor(cycle);
                match brake::drive(&problem(direction, &predictor)) {
                    DriveCommand::Drive(ramp) => Some(ramp),
                    DriveCommand::Brake(ramp) => {
                        self.phase = ServoPhase::Brake {
                            direction,
                            slow_cycles: 0,
                        };
                        Some(ramp)
                    }
                }
            }
            ServoPhase::Brake {
                direction,
                slow_cycles,
            } => {
                let slow = state.v * direction < tuning.hold_speed_mm_s;
                let slow_cycles = if slow { slow_cycles + 1 } else { 0 };
                let close = (leg.wanted - leg.x).abs() < tuning.hold_distance_mm;
                let passed = (leg.wanted - leg.x) * direction <= 0.0;
                if passed || (slow && close) || slow_cycles > tuning.max_slow_cycles {
                    self.phase = ServoPhase::Hold;
                    None
                } else {
                    self.phase = ServoPhase::Brake {
                        direction,
                        slow_cycles,
                    };
                    let predictor = self.predictor(cycle);
                    Some(brake::brake(&problem(direction, &predictor)))
                }
            }
        }
    }

    /// The plant the brake is planned on. The plant's own damping is the part of eq. 9 a
    /// short drive identifies worst (a less damped plant looks like a stronger one): the
    /// predictions take less of it than the estimate, so a leg that coasts further than
    /// estimated is still stopped.
    fn predictor(&self, cycle: &Cycle<'_>) -> Predictor {
        let p = cycle.params;
        let full_effective = p.dead_zone.max_effective(p.supply_v);
        let estimate = self.estimate.model(&p.model, full_effective, cycle.tuning);
        let model = ActuatorModel {
            a: estimate.a * cycle.tuning.damping_share,
            ..estimate
        };
        Predictor::new(model, p.dead_zone, cycle.full_rate(), cycle.tuning)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> NearLimitParams {
        NearLimitParams {
            model: ActuatorModel::paper(),
            dead_zone: DeadZone::PAPER,
            supply_v: 12.0,
            duty_accel: 655_360,
            latency_s: 0.005,
            period_s: 0.01,
            late_reserve_s: 0.005,
        }
    }

    /// `servo`'s phase step for a leg read at `x` moving at `v` toward `wanted`.
    fn advance(servo: &mut LegServo, x: f64, v: f64, wanted: f64) -> Option<Ramp> {
        let (p, tuning) = (params(), NearLimitTuning::DEFAULT);
        let nominal = Predictor::new(p.model, p.dead_zone, p.ramp_v_per_s(), &tuning);
        let cycle = Cycle {
            params: &p,
            tuning: &tuning,
            dt: p.period_s,
            reserve_s: p.late_reserve_s,
            nominal: &nominal,
        };
        let leg = LegRead {
            x,
            wanted,
            read: ReadTime::default(),
        };
        let state = LegState { x, v, level: 0.0 };
        let lag = Held {
            command: servo.goal,
            span_s: 0.0,
        };
        servo.advance(&cycle, &leg, state, lag)
    }

    fn braking(direction: f64) -> LegServo {
        let mut servo = LegServo::at_rest(params().ramp_v_per_s());
        servo.phase = ServoPhase::Brake {
            direction,
            slow_cycles: 0,
        };
        servo
    }

    fn retarget(servo: &mut LegServo, x: f64, wanted: f64) {
        let leg = LegRead {
            x,
            wanted,
            read: ReadTime::default(),
        };
        servo.retarget(&leg, &NearLimitTuning::DEFAULT);
    }

    #[test]
    fn a_jump_of_the_setpoint_starts_a_move_toward_it_and_a_small_one_does_not() {
        let mut servo = LegServo::at_rest(240.0);
        retarget(&mut servo, 100.0, 100.5);
        assert_eq!(servo.phase, ServoPhase::Hold);
        retarget(&mut servo, 100.0, 60.0);
        assert_eq!(servo.phase, ServoPhase::Drive { direction: -1.0 });
        // The same target again, still far: the move goes on as it is (here, braking).
        let mut servo = braking(-1.0);
        servo.target = 60.0;
        retarget(&mut servo, 63.0, 60.0);
        assert_eq!(servo.phase, braking(-1.0).phase);
        // A target moved on by more than the threshold starts a new move from the leg.
        retarget(&mut servo, 63.0, 70.0);
        assert_eq!(servo.phase, ServoPhase::Drive { direction: 1.0 });
        // One moved on by less, with the leg far from it, does not.
        let mut servo = braking(1.0);
        servo.target = 70.0;
        retarget(&mut servo, 60.0, 70.5);
        assert_eq!(servo.phase, braking(1.0).phase);
    }

    #[test]
    fn a_braking_leg_goes_on_braking_until_it_is_slow_and_close() {
        // Fast, 2 mm short: braking goes on.
        let mut servo = braking(1.0);
        assert!(advance(&mut servo, 98.0, 20.0, 100.0).is_some());
        assert_eq!(servo.phase, braking(1.0).phase);
        // Slow but 0.5 mm short: braking goes on, counting the slow cycle.
        assert!(advance(&mut servo, 99.5, 1.0, 100.0).is_some());
        assert_eq!(
            servo.phase,
            ServoPhase::Brake {
                direction: 1.0,
                slow_cycles: 1
            }
        );
        // Slower than 4 mm/s and within 0.05 mm: eq. 17 takes it.
        let mut servo = braking(1.0);
        assert_eq!(advance(&mut servo, 99.96, 3.5, 100.0), None);
        assert_eq!(servo.phase, ServoPhase::Hold);
        // Close but fast: braking goes on, either way.
        for direction in [1.0, -1.0] {
            let mut servo = braking(direction);
            let close = 100.0 - 0.04 * direction;
            assert!(advance(&mut servo, close, 20.0 * direction, 100.0).is_some());
        }
        // Past the target, however fast: eq. 17 takes it, either way.
        for direction in [1.0, -1.0] {
            let mut servo = braking(direction);
            let past = 100.0 + 0.01 * direction;
            assert_eq!(advance(&mut servo, past, 20.0 * direction, 100.0), None);
            assert_eq!(servo.phase, ServoPhase::Hold);
        }
    }

    #[test]
    fn a_leg_creeping_short_of_its_target_is_handed_over_after_the_slow_cycles() {
        let max = NearLimitTuning::DEFAULT.max_slow_cycles;
        let mut servo = braking(1.0);
        for _ in 0..max {
            assert!(advance(&mut servo, 99.5, 1.0, 100.0).is_some());
        }
        assert_eq!(advance(&mut servo, 99.5, 1.0, 100.0), None);
        assert_eq!(servo.phase, ServoPhase::Hold);
        // A fast cycle in between starts the count again.
        let mut servo = braking(1.0);
        for _ in 0..max {
            advance(&mut servo, 99.5, 1.0, 100.0);
        }
        advance(&mut servo, 99.0, 20.0, 100.0);
        assert!(advance(&mut servo, 99.5, 1.0, 100.0).is_some());
    }
}
