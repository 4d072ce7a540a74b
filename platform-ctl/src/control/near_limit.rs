//! The `near-limit` controller: a per-leg time-optimal step servo re-planned every cycle from
//! the measured state. A leg that must move drives at full supply voltage, brakes when the
//! model (eqs. 9 and 14, the board's duty ramp and the cycle's latency) says the braking must
//! start, re-solves each braking cycle for the latest the brake can still wait (or, once it
//! cannot, for the constant voltage that brings the leg to rest on the target), and hands
//! over to eq. 17 (the designed gains with dead-zone compensation) once it has nearly
//! stopped. Because every braking cycle starts from the measured position and speed, a plant
//! that brakes weaker or stronger than the model is corrected within the move, and a faster
//! plant's speed is used: nothing of the move is fixed in time.

use platform_model::{saturate, volts_to_duty, ActuatorModel, DeadZone, DUTY_FULL_SCALE};

use super::legs::{LegCommand, LegController, LegSetpoint};
use super::ControlError;
use crate::pose::{PerLeg, LEGS};

/// Share of the full reverse voltage the brake decision plans with: the rest is the reserve
/// that lets a braking cycle stop a plant braking up to ~20 % weaker than the model (k2 −15 %
/// with a −25 %). Chosen in virtual time over the mismatch cases of `bench paper`: 0.9 overshoots
/// on the weak plant, 0.7 costs 10-15 ms of every move.
pub const BRAKE_SHARE: f64 = 0.8;
/// The least lateness of the next cycle a braking leg's waiting command is planned to
/// survive while it still drives the leg on, s: that command stands until the next one lands,
/// and the board's ramp then needs 100 ms to reverse, so a waiting leg has no margin but this.
/// 15 ms: the late wake-ups of this project's 2-core VM (`bench/tests/near_limit.rs`); 10 ms
/// lets a few of them carry a leg 0.3-0.5 mm past its target on a plant with a −25 %.
pub const WAIT_LATE_RESERVE_S: f64 = 0.015;
/// Speed toward the target under which a braking leg near its target is handed to eq. 17,
/// mm/s.
pub const HOLD_SPEED_MM_S: f64 = 4.0;
/// Distance from the target within which a slow leg is handed to eq. 17, mm.
pub const HOLD_DISTANCE_MM: f64 = 0.05;
/// Cycles a leg may creep slower than [`HOLD_SPEED_MM_S`] short of its target before eq. 17
/// (whose integral overcomes a dead zone wider than the model's) takes it over.
pub const MAX_SLOW_CYCLES: u32 = 5;
/// A setpoint this far from the leg and from the last target starts a move, mm; smaller
/// changes (a trajectory moving on) are eq. 17's.
pub const MOVE_THRESHOLD_MM: f64 = 1.0;
/// Weight of each cycle's measured latency in the latency the predictions use.
const LATENCY_WEIGHT: f64 = 0.3;
/// Per-cycle decay of the largest lateness seen: it fades over about a second.
const LATE_DECAY: f64 = 0.99;
/// Integration step of the predictions: the board's ramp tick.
const PREDICT_STEP_S: f64 = 1e-3;
/// Longest prediction, s: a full-speed leg stops far sooner.
const PREDICT_HORIZON_S: f64 = 2.0;
/// Bisection steps on the braking voltage: 24 V / 2¹⁶ ≈ 0.4 mV.
const BRAKE_ITERATIONS: usize = 16;

/// Weight of the model in the estimate of a and k2, in samples of a full-voltage leg: the
/// leg's own motion outweighs it after a few cycles, and a leg that barely moves keeps it.
const PRIOR_SAMPLES: f64 = 2.0;
/// Speed under which a cycle teaches the estimate nothing, mm/s.
const ESTIMATE_MIN_SPEED_MM_S: f64 = 5.0;
/// The estimate stays within these relative corrections of the model.
const ESTIMATE_RANGE: (f64, f64) = (-0.5, 1.0);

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

/// Least squares on eq. 9's first-order part, a' = −a·v + k2·U_E, over the leg's own cycles
/// of full drive and braking, regularised toward the model: relative corrections (p, q) with
/// a = a₀(1 + p), k2 = k2₀(1 + q).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Estimate {
    s11: f64,
    s12: f64,
    s22: f64,
    r1: f64,
    r2: f64,
}

impl Estimate {
    /// Adds one sample: acceleration `accel` at speed `v` under effective voltage `u_e`.
    fn add(&mut self, model: &ActuatorModel, accel: f64, v: f64, u_e: f64) {
        let (f1, f2) = (-model.a * v, model.k2 * u_e);
        let residual = accel - (f1 + f2);
        self.s11 += f1 * f1;
        self.s12 += f1 * f2;
        self.s22 += f2 * f2;
        self.r1 += f1 * residual;
        self.r2 += f2 * residual;
    }

    /// The model corrected by the samples so far.
    fn model(&self, prior: &ActuatorModel, full_v: f64) -> ActuatorModel {
        let lambda = PRIOR_SAMPLES * (prior.k2 * full_v).powi(2);
        let (a11, a12, a22) = (self.s11 + lambda, self.s12, self.s22 + lambda);
        let det = a11 * a22 - a12 * a12;
        if det.abs() < f64::MIN_POSITIVE {
            return *prior;
        }
        let (lo, hi) = ESTIMATE_RANGE;
        let p = ((a22 * self.r1 - a12 * self.r2) / det).clamp(lo, hi);
        let q = ((a11 * self.r2 - a12 * self.r1) / det).clamp(lo, hi);
        ActuatorModel {
            a: prior.a * (1.0 + p),
            k2: prior.k2 * (1.0 + q),
            ..*prior
        }
    }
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
    /// The board's level at the last read, V, and the command in force until the last one
    /// landed.
    read_level_v: f64,
    prev_goal_v: f64,
    /// Mean speed and mean effective voltage over the last period, and its length, when that
    /// period was one of full drive or braking.
    last_interval: Option<(f64, f64, f64)>,
    /// This leg's estimate of a and k2.
    estimate: Estimate,
    /// Cycles in a row the braking leg has been slow.
    slow_cycles: u32,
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
        let level = ramp_toward(level, goal, self.ramp_step_v);
        let u_e = self.params.dead_zone.effective(level);
        let v_next = v * self.decay + self.gain * u_e;
        (x + 0.5 * (v + v_next) * PREDICT_STEP_S, v_next, level)
    }

    /// The board's level after `dt` more of ramping from `level` toward `goal`.
    fn ramped(&self, level: f64, goal: f64, dt: f64) -> f64 {
        ramp_toward(level, goal, self.params.ramp_v_per_s() * dt)
    }
}

/// `level` moved toward `goal` by at most `reach` (the board's duty ramp, in volts).
fn ramp_toward(level: f64, goal: f64, reach: f64) -> f64 {
    if (goal - level).abs() <= reach {
        goal
    } else {
        level + reach.copysign(goal - level)
    }
}

/// The `u` in `[lo, hi]` at which `rest(u)`, growing with `u`, reaches `target` (bisection;
/// an end of the range when it is not reached inside it).
fn solve_increasing(mut lo: f64, mut hi: f64, target: f64, rest: impl Fn(f64) -> f64) -> f64 {
    for _ in 0..BRAKE_ITERATIONS {
        let mid = 0.5 * (lo + hi);
        if rest(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Six near-limit servos over eq. 17 for the hold.
#[derive(Debug, Clone, PartialEq)]
pub struct NearLimitController {
    predictor_params: NearLimitParams,
    hold: LegController,
    legs: [LegServo; LEGS],
    /// Largest recent lateness of a cycle beyond its period, s (decaying).
    late_s: f64,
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
                read_level_v: 0.0,
                prev_goal_v: 0.0,
                last_interval: None,
                estimate: Estimate::default(),
                slow_cycles: 0,
            }; LEGS],
            late_s: 0.0,
        })
    }

    /// Plans with the duty acceleration the boards run at (as start-up read it back), which
    /// may differ from the one asked for.
    pub fn set_duty_accel(&mut self, duty_accel: u32) {
        self.predictor_params.duty_accel = duty_accel;
    }

    /// Folds one cycle's measured time from encoder read to duty acknowledgement, s, into the
    /// latency the predictions use (a link slower than its wire time, a USB bridge, a busy
    /// host: what the loop measures is what the board sees).
    pub fn observe_latency(&mut self, latency_s: f64) {
        if latency_s.is_finite() && latency_s >= 0.0 {
            let l = &mut self.predictor_params.latency_s;
            *l += LATENCY_WEIGHT * (latency_s - *l);
        }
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
        let p = self.predictor_params;
        self.late_s = (dt - p.period_s).max(self.late_s * LATE_DECAY).max(0.0);
        // How long past its period a drive command may stand if the next cycle is late.
        let reserve_s = self.late_s.max(p.late_reserve_s);
        let supply = p.supply_v;
        let nominal = Predictor::new(p);
        let full_effective = p.dead_zone.max_effective(supply);
        // The last command has been ramping since it landed, one latency after the previous
        // read.
        let after_landing = (dt - p.latency_s).max(0.0);
        for (i, leg) in self.legs.iter_mut().enumerate() {
            let x = measured[i];
            let wanted = setpoint.length[i];
            // The board's level now, at the encoder read.
            let level_now = nominal.ramped(leg.level_v, leg.goal_v, after_landing);
            let moving = leg.phase != Phase::Hold;
            let mut v = 0.0;
            if let Some(last) = leg.last_mm {
                let mean = (x - last) / dt;
                let u_mean = nominal.mean_effective(
                    leg.read_level_v,
                    (leg.prev_goal_v, dt - after_landing),
                    (leg.goal_v, after_landing),
                );
                if let Some((v0, u0, dt0)) = leg.last_interval.filter(|_| moving) {
                    let speed = 0.5 * (mean + v0);
                    if speed.abs() > ESTIMATE_MIN_SPEED_MM_S {
                        let accel = (mean - v0) / (0.5 * (dt + dt0));
                        leg.estimate
                            .add(&p.model, accel, speed, 0.5 * (u_mean + u0));
                    }
                }
                leg.last_interval = moving.then_some((mean, u_mean, dt));
                // The mean speed over the last period, carried half a period on by the model.
                let u_e = p.dead_zone.effective(level_now);
                v = mean + 0.5 * dt * (-p.model.a * mean + p.model.k2 * u_e);
            }
            leg.last_mm = Some(x);
            leg.read_level_v = level_now;
            let predictor = Predictor::new(NearLimitParams {
                model: leg.estimate.model(&p.model, full_effective),
                ..p
            });
            let moved_on = leg.target.is_nan() || (leg.target - wanted).abs() > MOVE_THRESHOLD_MM;
            if moved_on && (wanted - x).abs() > MOVE_THRESHOLD_MM {
                leg.phase = Phase::Drive;
                leg.direction = (wanted - x).signum();
            }
            leg.target = wanted;
            let state = (x, v, level_now);
            let dir = leg.direction;
            let lag = (leg.goal_v, p.latency_s);
            // Where the leg stops when `u` stands for `held_s` and then `brake` takes over.
            let full = supply * dir;
            let stop = |u: f64, held_s: f64, brake: f64| {
                predictor.braked_stop(
                    predictor.stop_state_after(state, lag, (u, held_s)),
                    dir,
                    (u, 0.0),
                    brake,
                )
            };
            // This period at `u`, then braking at the planned share.
            let plan = |u: f64| stop(u, p.period_s, -BRAKE_SHARE * full);
            // The same with the next cycle late by `reserve`, then braking with all the
            // reverse there is: a late cycle must not carry the leg past the target.
            let late_plan = |u: f64, reserve: f64| stop(u, p.period_s + reserve, -full);
            // The voltage for this period after which the planned brake lands on the target,
            // and after which a next cycle late by the reserve (`forward_s` at least, for a
            // voltage that still drives the leg on) stops short of it: the latest the brake
            // can wait.
            let latest = |forward_s: f64| {
                let on_time = solve_increasing(-supply, supply, wanted, plan);
                let late = solve_increasing(-supply, supply, wanted, |u| {
                    let forward = u * dir > 0.0;
                    late_plan(
                        u,
                        if forward {
                            reserve_s.max(forward_s)
                        } else {
                            reserve_s
                        },
                    )
                });
                if dir > 0.0 {
                    on_time.min(late)
                } else {
                    on_time.max(late)
                }
            };
            // The command of the cycle that switches from drive to brake, when this is it.
            let mut switching = None;
            if leg.phase == Phase::Drive {
                let past = |at: f64| (at - wanted) * dir >= 0.0;
                if past(plan(full)) || past(late_plan(full, reserve_s)) {
                    // Full drive would overshoot: the last drive period gets the voltage that
                    // lands the planned brake on the target, so the switch is not a whole
                    // period early.
                    switching = Some(latest(0.0));
                    leg.phase = Phase::Brake;
                }
            }
            if leg.phase == Phase::Brake {
                let slow = v * dir < HOLD_SPEED_MM_S;
                leg.slow_cycles = if slow { leg.slow_cycles + 1 } else { 0 };
                let close = (wanted - x).abs() < HOLD_DISTANCE_MM;
                let passed = (wanted - x) * dir <= 0.0;
                if passed || (slow && close) || leg.slow_cycles > MAX_SLOW_CYCLES {
                    leg.phase = Phase::Hold;
                }
            } else {
                leg.slow_cycles = 0;
            }
            let out = match (leg.phase, switching) {
                (Phase::Hold, _) => None,
                (Phase::Drive, _) => Some(supply * dir),
                (Phase::Brake, Some(u)) => Some(u),
                (Phase::Brake, None) => {
                    // The braking voltage from now that stops the leg on the target: the
                    // stop point grows with the voltage, whichever way the leg moves. Only
                    // braking or coasting: eq. 17 does the last creep.
                    let coast = if dir > 0.0 {
                        p.dead_zone.high_v
                    } else {
                        p.dead_zone.low_v
                    };
                    let (lo, hi) = if dir > 0.0 {
                        (-supply, coast)
                    } else {
                        (coast, supply)
                    };
                    let constant = solve_increasing(lo, hi, wanted, |u| {
                        predictor.braked_stop(state, dir, lag, u)
                    });
                    // A switch made early (the reserve, the cycle's grid, a plant braking harder
                    // than the model) would be paid for with a long shallow brake: while the
                    // planned brake can still wait, this period waits, and the brake comes
                    // late and hard. The command never rises again once braking has begun: a
                    // brake that may drive again chatters over the last millimetre.
                    let wait = latest(WAIT_LATE_RESERVE_S);
                    Some(if dir > 0.0 {
                        constant.max(wait.min(leg.goal_v))
                    } else {
                        constant.min(wait.max(leg.goal_v))
                    })
                }
            };
            let applied = match out {
                None => command.applied_v[i],
                Some(u) => {
                    // The hold law starts afresh when the leg is handed to it.
                    self.hold.reset_leg(i);
                    let applied = saturate(u, supply);
                    command.applied_v[i] = applied;
                    command.effective_v[i] = p.dead_zone.effective(applied);
                    command.duty[i] = volts_to_duty(applied, supply);
                    command.saturated[i] = applied.abs() >= supply;
                    applied
                }
            };
            leg.level_v = predictor.ramped(leg.level_v, leg.goal_v, dt);
            leg.prev_goal_v = leg.goal_v;
            leg.goal_v = applied;
        }
        Ok(command)
    }
}

impl Predictor {
    /// Where the leg comes to rest when `lag.0` is held for `lag.1`, then `brake` until the
    /// release point, then 0: the release starts when the speed left is what the braking
    /// removes while the board ramps the level back into the dead zone (half the deceleration
    /// over the ramp's time), so the leg comes to rest with the drive off and eq. 17 takes over
    /// a leg at rest instead of one the brake is pushing back.
    fn braked_stop(
        &self,
        (mut x, mut v, mut level): (f64, f64, f64),
        direction: f64,
        (first, first_s): (f64, f64),
        brake: f64,
    ) -> f64 {
        let first_steps = (first_s / PREDICT_STEP_S).round() as usize;
        let horizon = (PREDICT_HORIZON_S / PREDICT_STEP_S) as usize;
        let rate = self.params.ramp_v_per_s();
        let hold_steps = (self.params.period_s / PREDICT_STEP_S).round() as usize;
        let mut goal = brake;
        for k in 0..horizon {
            if k < first_steps {
                (x, v, level) = self.step(x, v, level, first);
                continue;
            }
            // A command holds until the next one lands: the release cannot start within
            // the period the brake is commanded for.
            if goal != 0.0 && k >= first_steps + hold_steps {
                let u_e = self.params.dead_zone.effective(level);
                let decel = (self.params.model.a * v - self.params.model.k2 * u_e) * direction;
                let release_s = level.abs() / rate;
                // Released at the release point, or at once if the brake already stopped it.
                if v * direction <= 0.0 || (decel > 0.0 && v * direction <= 0.5 * decel * release_s)
                {
                    goal = 0.0;
                }
            }
            (x, v, level) = self.step(x, v, level, goal);
            if goal == 0.0 && self.params.dead_zone.effective(level) == 0.0 {
                // No drive from here on: eq. 9's first-order part coasts v/a further, back
                // the way it came if the brake outlasted the stop. Where it rests, not where
                // it first stopped, is what must be the target: a leg stopped on the target
                // with the brake still on is pushed back off it while the board ramps.
                return x + v / self.params.model.a;
            }
        }
        x
    }

    /// Mean effective voltage (eq. 14) over `first.1 + second.1` seconds from board level
    /// `level`, ramping toward `first.0` and then `second.0`.
    fn mean_effective(&self, mut level: f64, first: (f64, f64), second: (f64, f64)) -> f64 {
        let mut sum = 0.0;
        let mut n = 0_usize;
        for (goal, span) in [first, second] {
            for _ in 0..(span / PREDICT_STEP_S).round() as usize {
                level = self.ramped(level, goal, PREDICT_STEP_S);
                sum += self.params.dead_zone.effective(level);
                n += 1;
            }
        }
        if n == 0 {
            self.params.dead_zone.effective(level)
        } else {
            sum / n as f64
        }
    }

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::designed::DESIGNED_POLES;
    use crate::control::{place_poles, DeadZoneCompensation, LegControllerConfig};

    const DT: f64 = 0.01;

    fn params() -> NearLimitParams {
        NearLimitParams {
            model: ActuatorModel::paper(),
            dead_zone: DeadZone {
                low_v: -1.365,
                high_v: 1.9353,
            },
            supply_v: 12.0,
            duty_accel: 655_360,
            latency_s: 0.005,
            period_s: DT,
            late_reserve_s: 0.005,
        }
    }

    fn controller(params: NearLimitParams) -> NearLimitController {
        let hold = LegController::new(LegControllerConfig {
            gains: place_poles(&params.model, &DESIGNED_POLES).unwrap(),
            derivative_filter_s: 0.01,
            integral_limit_v: 3.0,
            supply_v: 12.0,
            dead_zone: Some(DeadZoneCompensation::paper()),
            feed_forward: None,
        })
        .unwrap();
        NearLimitController::new(params, hold).unwrap()
    }

    /// Every leg from `start` toward `target` on a plant of `truth` (eq. 9's first-order part
    /// through eq. 14 and the board's ramp, 1 ms steps, commands landing 5 ms after the read);
    /// returns each cycle's leg-1 length and the phases seen.
    fn simulate(truth: NearLimitParams, target: f64, cycles: usize) -> (Vec<f64>, Vec<Phase>) {
        let mut c = controller(params());
        let plant = Predictor::new(truth);
        let (mut x, mut v, mut level, mut goal) = (0.0, 0.0, 0.0, 0.0);
        let (mut path, mut phases) = (Vec::new(), Vec::new());
        for _ in 0..cycles {
            path.push(x);
            let cmd = c
                .update(&LegSetpoint::lengths([target; LEGS]), &[x; LEGS], DT)
                .unwrap();
            phases.push(c.phases()[0]);
            for k in 0..10 {
                if k == 5 {
                    goal = cmd.applied_v[0];
                }
                (x, v, level) = plant.step(x, v, level, goal);
            }
        }
        (path, phases)
    }

    #[test]
    fn a_step_drives_brakes_and_holds_without_overshoot_on_the_model() {
        let (path, phases) = simulate(params(), 40.0, 150);
        assert_eq!(phases[0], Phase::Drive);
        assert!(phases.contains(&Phase::Brake));
        assert_eq!(*phases.last().unwrap(), Phase::Hold);
        let peak = path.iter().copied().fold(f64::MIN, f64::max);
        assert!(peak < 40.0 + 0.1, "overshoot: {peak}");
        assert!(
            (path.last().unwrap() - 40.0).abs() < 0.05,
            "{:?}",
            path.last()
        );
    }

    #[test]
    fn a_short_move_waits_to_brake_and_never_drives_harder_once_braking() {
        // A 6.7 mm move (dy's short leg): the switch is early by the reserve and the grid, and
        // the braking cycles wait instead of creeping in on a shallow brake.
        let mut c = controller(params());
        let plant = Predictor::new(params());
        let (mut x, mut v, mut level, mut goal) = (0.0, 0.0, 0.0, 0.0);
        let target = 6.7;
        let mut braking = Vec::new();
        let mut entered = None;
        for cycle in 0..60 {
            let cmd = c
                .update(&LegSetpoint::lengths([target; LEGS]), &[x; LEGS], DT)
                .unwrap();
            if c.phases()[0] == Phase::Brake {
                braking.push(cmd.applied_v[0]);
            }
            for k in 0..10 {
                if k == 5 {
                    goal = cmd.applied_v[0];
                }
                (x, v, level) = plant.step(x, v, level, goal);
                if (target - x).abs() > 0.02 * target {
                    entered = None;
                } else if entered.is_none() {
                    entered = Some(f64::from(cycle) * DT + f64::from(k + 1) * PREDICT_STEP_S);
                }
            }
        }
        assert!(braking.len() > 3, "{braking:?}");
        // A command may rise only to release the brake into the dead zone, never to drive
        // the leg on harder than the cycle before.
        let coast = params().dead_zone.high_v;
        assert!(
            braking.windows(2).all(|w| w[1] <= w[0] || w[1] < coast),
            "a braking command drove harder: {braking:?}"
        );
        // Some braking cycles still drive the leg on: the brake waited.
        assert!(
            braking.iter().filter(|&&u| u > 2.0).count() >= 2,
            "{braking:?}"
        );
        let entered = entered.expect("settles");
        // Here it enters the 2 % band at 0.264 s; a constant brake from the early switch on,
        // which this replaces, crept in at 0.270 s.
        assert!(entered < 0.267, "band entered at {entered} s");
    }

    #[test]
    fn a_plant_that_brakes_weaker_than_the_model_is_still_stopped_near_the_target() {
        let mut truth = params();
        truth.model.a *= 0.75;
        truth.model.k2 *= 0.85;
        let (path, _) = simulate(truth, 40.0, 200);
        let peak = path.iter().copied().fold(f64::MIN, f64::max);
        assert!(peak < 40.0 + 0.3, "overshoot: {peak}");
        assert!(
            (path.last().unwrap() - 40.0).abs() < 0.05,
            "{:?}",
            path.last()
        );
    }

    #[test]
    fn the_estimate_recovers_a_and_k2_from_the_legs_own_motion() {
        let prior = ActuatorModel::paper();
        let truth = ActuatorModel {
            a: prior.a * 0.8,
            k2: prior.k2 * 1.1,
            ..prior
        };
        let mut e = Estimate::default();
        // Accelerations of eq. 9's first-order part at a spread of speeds and voltages, many
        // enough that the model's weight no longer pulls the estimate.
        for (v, u) in [
            (5.0, 10.0),
            (20.0, 10.0),
            (40.0, 10.0),
            (60.0, -10.6),
            (30.0, -10.6),
        ] {
            for _ in 0..100 {
                e.add(&prior, -truth.a * v + truth.k2 * u, v, u);
            }
        }
        let got = e.model(&prior, 10.0);
        assert!((got.a / truth.a - 1.0).abs() < 0.02, "{got:?}");
        assert!((got.k2 / truth.k2 - 1.0).abs() < 0.02, "{got:?}");
        // With no samples the model stands.
        assert_eq!(Estimate::default().model(&prior, 10.0), prior);
    }

    #[test]
    fn a_setpoint_moving_by_less_than_the_threshold_stays_with_eq_17() {
        let mut c = controller(params());
        for k in 0..50 {
            let s = 0.05 * f64::from(k);
            c.update(&LegSetpoint::lengths([s; LEGS]), &[s; LEGS], DT)
                .unwrap();
            assert_eq!(c.phases(), [Phase::Hold; LEGS]);
        }
    }

    #[test]
    fn invalid_parameters_are_refused() {
        let mut p = params();
        p.model.a = 0.0;
        let hold = controller(params()).hold;
        assert!(matches!(
            NearLimitController::new(p, hold),
            Err(ControlError::InvalidParameter { name: "a", .. })
        ));
    }
}
