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

use platform_model::{saturate, volts_to_duty, ActuatorModel, DeadZone, DUTY_FULL_SCALE};

use crate::legs::{LegController, LegSetpoint};
use crate::{ControlError, CycleResult};
use platform_model::{PerLeg, LEGS};

/// The largest duty acceleration cmds 52-54 take (user manual: −100 % to +100 % in 100 ms).
pub const MAX_DUTY_ACCEL: u32 = 655_359;

/// Share of the full reverse voltage the planned brake ramps toward: the rest is a reserve
/// for a plant braking weaker than the model. The planned brake is a ramp at the board's rate,
/// so only moves long enough to ramp that deep meet it: in virtual time over the mismatch
/// cases of `bench paper`, 1.0 and 0.8 settle alike (within 0.1 %), and 0.8 overshoots less on
/// a plant damped 25 % less than the model (0.108 against 0.160 mm).
pub const BRAKE_SHARE: f64 = 0.8;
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
/// leg's own motion outweighs it within a cycle or two, and a leg that barely moves keeps it.
/// Traced on a plant damped 25 % less than the model: with 1-2 samples the estimate is still
/// a 11.4-12.1 at the switch (true 9.6), with 0.25 it is nearer.
const PRIOR_SAMPLES: f64 = 0.25;
/// Share of the estimated damping a (eq. 9) the predictions use. Chosen in virtual time over
/// the mismatch cases of `bench paper`: 0.95 carries the 6.7 mm leg of a plant damped 25 %
/// less than the model out of its band (1.41 of its limit), 0.9 is at that cliff's edge, and
/// every 0.05 below costs about 1 % of each move.
const DAMPING_SHARE: f64 = 0.85;
/// Speed under which a cycle teaches the estimate nothing, mm/s.
const ESTIMATE_MIN_SPEED_MM_S: f64 = 5.0;
/// A read whose instant is uncertain by more than this (half of what its span exceeds the
/// leg's usual one by) feeds no sample to the estimate of a and k2, s.
const UNCERTAIN_READ_S: f64 = 0.5e-3;
/// How fast a leg's usual read span follows spans wider and narrower than it, per read: a
/// link's usual span (a USB round trip, say) is where its reads usually are, and only a span
/// wider than that leaves a read's instant in doubt.
const USUAL_SPAN_RISE: f64 = 0.02;
const USUAL_SPAN_FALL: f64 = 0.5;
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
            duty_accel_to_rate(self.duty_accel, self.supply_v)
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
    /// The command last sent.
    goal: Ramp,
    /// Last measured length, mm.
    last_mm: Option<f64>,
    /// How long after its cycle's start that length was read, and how uncertain that is, s.
    last_read_s: f64,
    last_blur_s: f64,
    /// The board's level at the last read, V, and the command in force until the last one
    /// landed.
    read_level_v: f64,
    prev_goal: Ramp,
    /// Mean speed and mean effective voltage over the last period, its length, and whether
    /// the reads at its ends were certain, when that period was one of full drive or braking.
    last_interval: Option<(f64, f64, f64, bool)>,
    /// This leg's estimate of a and k2.
    estimate: Estimate,
    /// Cycles in a row the braking leg has been slow.
    slow_cycles: u32,
}

/// A command as the board runs it until the next one lands: the applied voltage ramps toward
/// `goal` at `rate` V/s (cmds 32-34 at the default duty acceleration, or cmds 52-54 at their
/// own).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ramp {
    /// Voltage the ramp ends at, V.
    goal: f64,
    /// Ramp rate, V/s.
    rate: f64,
}

/// The plant as the predictions see it: eq. 9's first-order part through eq. 14, the ramp.
#[derive(Debug, Clone, Copy)]
struct Predictor {
    params: NearLimitParams,
    decay: f64,
    gain: f64,
}

impl Predictor {
    fn new(params: NearLimitParams) -> Self {
        let a = params.model.a;
        let decay = (-a * PREDICT_STEP_S).exp();
        Self {
            params,
            decay,
            // Exact zero-order hold of v' = −a v + k2 U_E over one step.
            gain: params.model.k2 / a * (1.0 - decay),
        }
    }

    /// The board's default ramp toward `goal`.
    fn default_ramp(&self, goal: f64) -> Ramp {
        Ramp {
            goal,
            rate: self.params.ramp_v_per_s(),
        }
    }

    /// One step: the board ramps as `command` says, the leg responds; returns the new state.
    fn step(&self, x: f64, v: f64, level: f64, command: Ramp) -> (f64, f64, f64) {
        let level = ramp_toward(level, command.goal, command.rate * PREDICT_STEP_S);
        let u_e = self.params.dead_zone.effective(level);
        let v_next = v * self.decay + self.gain * u_e;
        (x + 0.5 * (v + v_next) * PREDICT_STEP_S, v_next, level)
    }

    /// The board's level after `dt` more of `command` from `level`.
    fn ramped(&self, level: f64, command: Ramp, dt: f64) -> f64 {
        ramp_toward(level, command.goal, command.rate * dt)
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
    /// How long after this cycle's start each leg was read, and how uncertain that is (half
    /// of what the span its board can have taken the count in exceeds the usual one by), s.
    read_s: [f64; LEGS],
    blur_s: [f64; LEGS],
    /// Each leg's usual read span, s.
    usual_span_s: [f64; LEGS],
}

impl NearLimitController {
    /// Servos at rest, holding with `hold` (eq. 17 with dead-zone compensation).
    pub fn new(params: NearLimitParams, hold: LegController) -> Result<Self, ControlError> {
        params.validate()?;
        let at_rest = Ramp {
            goal: 0.0,
            rate: params.ramp_v_per_s(),
        };
        Ok(Self {
            predictor_params: params,
            hold,
            legs: [LegServo {
                phase: Phase::Hold,
                target: f64::NAN,
                direction: 1.0,
                level_v: 0.0,
                goal: at_rest,
                last_mm: None,
                last_read_s: 0.0,
                last_blur_s: 0.0,
                read_level_v: 0.0,
                prev_goal: at_rest,
                last_interval: None,
                estimate: Estimate::default(),
                slow_cycles: 0,
            }; LEGS],
            late_s: 0.0,
            read_s: [0.0; LEGS],
            blur_s: [0.0; LEGS],
            usual_span_s: [f64::NAN; LEGS],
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

    /// Takes how long after this cycle's start each leg's count was taken and the width of
    /// the span it can have been taken in, s: a leg's speed is its move over the time between
    /// its own reads, and its command lands the latency less that after its read.
    pub fn observe_reads(&mut self, after_start_s: &[f64; LEGS], spread_s: &[f64; LEGS]) {
        for i in 0..LEGS {
            let (at, spread) = (after_start_s[i], spread_s[i]);
            if at.is_finite() && at >= 0.0 && spread.is_finite() && spread >= 0.0 {
                let usual = &mut self.usual_span_s[i];
                if usual.is_nan() {
                    *usual = spread;
                }
                self.read_s[i] = at;
                self.blur_s[i] = 0.5 * (spread - *usual).max(0.0);
                let follow = if spread > *usual {
                    USUAL_SPAN_RISE
                } else {
                    USUAL_SPAN_FALL
                };
                *usual += follow * (spread - *usual);
            }
        }
    }

    /// Each leg's phase, leg 1 first.
    pub fn phases(&self) -> [Phase; LEGS] {
        self.legs.map(|l| l.phase)
    }

    /// One control period of `dt` seconds, as [`LegController::update`].
    pub fn update(&mut self, setpoint: &LegSetpoint, measured: &PerLeg, dt: f64) -> CycleResult {
        let mut command = self.hold.update(setpoint, measured, dt)?;
        let p = self.predictor_params;
        self.late_s = (dt - p.period_s).max(self.late_s * LATE_DECAY).max(0.0);
        // How long past its period a command may stand if the next cycle is late.
        let reserve_s = self.late_s.max(p.late_reserve_s);
        let supply = p.supply_v;
        let nominal = Predictor::new(p);
        let full_rate = p.ramp_v_per_s();
        let full_effective = p.dead_zone.max_effective(supply);
        for (i, leg) in self.legs.iter_mut().enumerate() {
            let x = measured[i];
            let wanted = setpoint.length[i];
            // This leg's read, its time since its last one, and its command's lag from it: a
            // reply held up on the link moves the read, and differencing at the cycle's
            // times would count the delay as speed (2.8 ms late at 50 mm/s: 0.14 mm).
            let (read_s, blur_s) = (self.read_s[i], self.blur_s[i]);
            let since_read = (dt + read_s - leg.last_read_s).max(1e-6);
            let lag_s = (p.latency_s - read_s).max(0.0);
            // The last command has been ramping since it landed, a latency after the last
            // cycle's start.
            let after_landing = (dt + read_s - p.latency_s).clamp(0.0, since_read);
            // The board's level now, at the encoder read.
            let level_now = nominal.ramped(leg.level_v, leg.goal, after_landing);
            let moving = leg.phase != Phase::Hold;
            let mut v = 0.0;
            if let Some(last) = leg.last_mm {
                let mean = (x - last) / since_read;
                let u_mean = nominal.mean_effective(
                    leg.read_level_v,
                    (leg.prev_goal, since_read - after_landing),
                    (leg.goal, after_landing),
                );
                let certain = blur_s.max(leg.last_blur_s) <= UNCERTAIN_READ_S;
                if let Some((v0, u0, dt0, certain0)) = leg.last_interval.filter(|_| moving) {
                    let speed = 0.5 * (mean + v0);
                    if certain && certain0 && speed.abs() > ESTIMATE_MIN_SPEED_MM_S {
                        let accel = (mean - v0) / (0.5 * (since_read + dt0));
                        leg.estimate
                            .add(&p.model, accel, speed, 0.5 * (u_mean + u0));
                    }
                }
                leg.last_interval = moving.then_some((mean, u_mean, since_read, certain));
                // Where a read's instant is uncertain, the fastest the move allows: a leg
                // thought faster brakes sooner, one thought slower overshoots.
                let shortest = (since_read - blur_s - leg.last_blur_s).max(0.5 * since_read);
                let fastest = (x - last) / shortest;
                // The mean speed since the last read, carried half that time on by the model.
                let u_e = p.dead_zone.effective(level_now);
                v = fastest + 0.5 * since_read * (-p.model.a * fastest + p.model.k2 * u_e);
            }
            leg.last_mm = Some(x);
            leg.last_read_s = read_s;
            leg.last_blur_s = blur_s;
            leg.read_level_v = level_now;
            // The plant's own damping is the part of eq. 9 a short drive identifies worst (a
            // less damped plant looks like a stronger one): the predictions take less of it
            // than the estimate, so a leg that coasts further than estimated is still stopped.
            let estimate = leg.estimate.model(&p.model, full_effective);
            let predictor = Predictor::new(NearLimitParams {
                model: ActuatorModel {
                    a: estimate.a * DAMPING_SHARE,
                    ..estimate
                },
                ..p
            });
            let moved_on = leg.target.is_nan() || (leg.target - wanted).abs() > MOVE_THRESHOLD_MM;
            if moved_on && (wanted - x).abs() > MOVE_THRESHOLD_MM {
                leg.phase = Phase::Drive;
                leg.direction = (wanted - x).signum();
            }
            leg.target = wanted;
            let dir = leg.direction;
            let full = supply * dir;
            let state = (x, v, level_now);
            let lag = (leg.goal, lag_s);
            // Where this cycle's command lands, and the levels it can bring the board to by the
            // next landing: braking toward the full reverse at up to the board's rate, or (once
            // the drive is at or below the dead zone) easing the brake off.
            let landing = nominal.ramped(level_now, leg.goal, lag_s);
            let reach = full_rate * p.period_s;
            let deepest = landing - reach * dir;
            let release_edge = if dir > 0.0 {
                landing.max(0.0).min(landing + reach)
            } else {
                landing.min(0.0).max(landing - reach)
            };
            // The command that brings the board to `end` at the next landing. A level past the
            // landing one in the braking direction is a ramp toward the full reverse (cmd 54 at
            // a rate of its own, cmd 34 at the board's): a next cycle that comes late finds the
            // leg braking harder, never driven on. Any other level is ramped to and held.
            let toward = |end: f64| -> Ramp {
                let brake_by = (landing - end) * dir;
                if brake_by > 0.0 {
                    Ramp {
                        goal: -full,
                        rate: (brake_by / p.period_s).min(full_rate),
                    }
                } else {
                    Ramp {
                        goal: end,
                        rate: full_rate,
                    }
                }
            };
            // Where the leg rests when `first` stands for `held_s` and then `brake` runs until
            // its release.
            let rest = |first: Ramp, held_s: f64, brake: Ramp| {
                predictor.braked_stop(
                    predictor.state_after(state, lag, (first, held_s)),
                    dir,
                    brake,
                )
            };
            let planned_brake = predictor.default_ramp(-BRAKE_SHARE * full);
            let all_brake = predictor.default_ramp(-full);
            // This period toward `end`, then braking at the planned share.
            let plan = |end: f64| rest(toward(end), p.period_s, planned_brake);
            // The same with the next cycle late by the reserve, then braking with all the
            // reverse there is.
            let late_plan = |end: f64| rest(toward(end), p.period_s + reserve_s, all_brake);
            let past = |at: f64| (at - wanted) * dir >= 0.0;
            // The level for the next landing after which the planned brake lands on the
            // target, and a late next cycle stops short of it: the latest the brake can wait.
            let latest = |hi: f64| {
                let (lo, hi) = if dir > 0.0 {
                    (deepest, hi)
                } else {
                    (hi, deepest)
                };
                let on_time = solve_increasing(lo, hi, wanted, plan);
                let late = solve_increasing(lo, hi, wanted, late_plan);
                if dir > 0.0 {
                    on_time.min(late)
                } else {
                    on_time.max(late)
                }
            };
            let mut out: Option<Ramp> = None;
            if leg.phase == Phase::Drive {
                // Full drive is `toward(full)`: the board's ramp up to the supply, held.
                if past(plan(full)) || past(late_plan(full)) {
                    leg.phase = Phase::Brake;
                    out = Some(toward(latest(full)));
                } else {
                    out = Some(toward(full));
                }
            } else if leg.phase == Phase::Brake {
                let slow = v * dir < HOLD_SPEED_MM_S;
                leg.slow_cycles = if slow { leg.slow_cycles + 1 } else { 0 };
                let close = (wanted - x).abs() < HOLD_DISTANCE_MM;
                let passed = (wanted - x) * dir <= 0.0;
                if passed || (slow && close) || leg.slow_cycles > MAX_SLOW_CYCLES {
                    leg.phase = Phase::Hold;
                } else {
                    // Braking never drives the leg harder than the board does now: the level
                    // may only fall toward the reverse or ease back to the dead zone.
                    out = Some(toward(latest(release_edge)));
                }
            }
            if leg.phase != Phase::Brake {
                leg.slow_cycles = 0;
            }
            let sent = match out {
                None => nominal.default_ramp(command.applied_v[i]),
                Some(ramp) => {
                    // The hold law starts afresh when the leg is handed to it.
                    self.hold.reset_leg(i);
                    let applied = saturate(ramp.goal, supply);
                    command.applied_v[i] = applied;
                    command.effective_v[i] = p.dead_zone.effective(applied);
                    command.duty[i] = volts_to_duty(applied, supply);
                    command.saturated[i] = applied.abs() >= supply;
                    let ramp = Ramp {
                        goal: applied,
                        ..ramp
                    };
                    if ramp.rate < full_rate {
                        command.duty_accel[i] = Some(rate_to_duty_accel(ramp.rate, supply));
                    }
                    ramp
                }
            };
            leg.level_v = predictor.ramped(leg.level_v, leg.goal, dt);
            leg.prev_goal = leg.goal;
            leg.goal = sent;
        }
        Ok(command)
    }
}

/// The ramp rate of a duty acceleration of `accel` duty counts/s, V/s.
fn duty_accel_to_rate(accel: u32, supply_v: f64) -> f64 {
    f64::from(accel) * supply_v / f64::from(DUTY_FULL_SCALE)
}

/// The duty acceleration (cmds 52-54) of a ramp of `rate` V/s, at least 1: 0 would step at
/// once.
fn rate_to_duty_accel(rate: f64, supply_v: f64) -> u32 {
    let counts = rate / supply_v * f64::from(DUTY_FULL_SCALE);
    counts.round().clamp(1.0, f64::from(MAX_DUTY_ACCEL)) as u32
}

impl Predictor {
    /// Where the leg comes to rest when `brake` ramps the board from the state on, released
    /// (ramped back to 0 V at the board's rate) at the point where that release stops the leg
    /// as the drive leaves the dead zone: eq. 17 then takes over a leg at rest, neither one
    /// still coasting in nor one the brake is pushing back.
    fn braked_stop(
        &self,
        (mut x, mut v, mut level): (f64, f64, f64),
        direction: f64,
        brake: Ramp,
    ) -> f64 {
        let horizon = (PREDICT_HORIZON_S / PREDICT_STEP_S) as usize;
        let rate = self.params.ramp_v_per_s();
        let mut command = brake;
        let (a, k2) = (self.params.model.a, self.params.model.k2);
        for _ in 0..horizon {
            if command.goal != 0.0 {
                // Released now, the board ramps the brake's effective voltage E₀ to 0 in
                // τ = E₀/rate, and the first-order part of eq. 9 leaves the leg a speed of
                // v₀e^(−aτ) − k2·rate·(1 − e^(−aτ)(1 + aτ))/a²: release once that is 0, so the
                // leg stops as the drive leaves the dead zone, neither coasting nor pushed back.
                let braking_v = -self.params.dead_zone.effective(level) * direction;
                let tau = braking_v.max(0.0) / rate;
                let removed = k2 * rate * ((a * tau).exp() - 1.0 - a * tau) / (a * a);
                if v * direction <= 0.0 || (tau > 0.0 && v * direction <= removed) {
                    command = self.default_ramp(0.0);
                }
            }
            (x, v, level) = self.step(x, v, level, command);
            if command.goal == 0.0 && self.params.dead_zone.effective(level) == 0.0 {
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
    /// `level`, running `first.0` and then `second.0`.
    fn mean_effective(&self, mut level: f64, first: (Ramp, f64), second: (Ramp, f64)) -> f64 {
        let mut sum = 0.0;
        let mut n = 0_usize;
        for (command, span) in [first, second] {
            for _ in 0..(span / PREDICT_STEP_S).round() as usize {
                level = self.ramped(level, command, PREDICT_STEP_S);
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

    /// The state after running `first` for `first_s` and then `second` for `second_s`.
    fn state_after(
        &self,
        (mut x, mut v, mut level): (f64, f64, f64),
        (first, first_s): (Ramp, f64),
        (second, second_s): (Ramp, f64),
    ) -> (f64, f64, f64) {
        let n1 = (first_s / PREDICT_STEP_S).round() as usize;
        let n2 = (second_s / PREDICT_STEP_S).round() as usize;
        for k in 0..n1 + n2 {
            let command = if k < n1 { first } else { second };
            (x, v, level) = self.step(x, v, level, command);
        }
        (x, v, level)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::designed::DESIGNED_POLES;
    use crate::LegCommand;
    use crate::{place_poles, DeadZoneCompensation, LegControllerConfig};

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

    /// The ramp the board runs for leg 1's command.
    fn board_ramp(cmd: &LegCommand, plant: &Predictor) -> Ramp {
        let rate = cmd.duty_accel[0].map_or(plant.params.ramp_v_per_s(), |a| {
            duty_accel_to_rate(a, plant.params.supply_v)
        });
        Ramp {
            goal: cmd.applied_v[0],
            rate,
        }
    }

    /// What a [`run_leg`] run saw: per cycle the leg's length at its read, the command and
    /// leg 1's phase after it; per 1 ms step the length and board level after it.
    struct Trace {
        reads: Vec<(f64, LegCommand, Phase)>,
        steps: Vec<(f64, f64)>,
    }

    /// `cycles` periods of every leg toward `target` under `c` on a plant of `truth` (eq. 9's
    /// first-order part through eq. 14 and the board's ramp, 1 ms steps): each cycle reads the
    /// legs `read(cycle).0` ms into it and tells `c` the read as the bus stamps it,
    /// `read(cycle).1` = (instant, span) ms; each command lands 5 ms into its cycle.
    fn run_leg(
        c: &mut NearLimitController,
        truth: NearLimitParams,
        target: f64,
        cycles: usize,
        read: impl Fn(usize) -> (usize, (f64, f64)),
    ) -> Trace {
        let plant = Predictor::new(truth);
        let (mut x, mut v, mut level) = (0.0, 0.0, 0.0);
        let mut goal = plant.default_ramp(0.0);
        let mut trace = Trace {
            reads: Vec::new(),
            steps: Vec::new(),
        };
        for cycle in 0..cycles {
            let (read_ms, (at, span)) = read(cycle);
            for k in 0..10 {
                if k == read_ms {
                    c.observe_reads(&[at * 1e-3; LEGS], &[span * 1e-3; LEGS]);
                    let sp = LegSetpoint::lengths([target; LEGS]);
                    let cmd = c.update(&sp, &[x; LEGS], DT).unwrap();
                    trace.reads.push((x, cmd, c.phases()[0]));
                }
                if k == 5 {
                    let (_, cmd, _) = trace.reads.last().expect("read before landing");
                    goal = board_ramp(cmd, &plant);
                }
                (x, v, level) = plant.step(x, v, level, goal);
                trace.steps.push((x, level));
            }
        }
        trace
    }

    /// Every leg from 0 toward `target` on a plant of `truth`, read on time as the cycle
    /// starts; returns each cycle's leg-1 length and the phases seen.
    fn simulate(truth: NearLimitParams, target: f64, cycles: usize) -> (Vec<f64>, Vec<Phase>) {
        let trace = run_leg(&mut controller(params()), truth, target, cycles, |_| {
            (0, (0.0, 0.0))
        });
        trace.reads.iter().map(|&(x, _, phase)| (x, phase)).unzip()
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
    fn a_short_move_brakes_on_a_ramp_of_its_own_and_never_drives_harder_once_braking() {
        // A 6.7 mm move (dy's short leg): the brake is a ramp toward the full reverse at the
        // rate the plan needs (cmds 52-54), released so the leg stops as the drive leaves the
        // dead zone.
        let target = 6.7;
        let trace = run_leg(&mut controller(params()), params(), target, 60, |_| {
            (0, (0.0, 0.0))
        });
        let mut own_ramps = 0;
        let mut braking_levels = Vec::new();
        for ((_, cmd, phase), steps) in trace.reads.iter().zip(trace.steps.chunks(10)) {
            if *phase == Phase::Brake {
                if cmd.duty_accel[0].is_some() {
                    assert_eq!(cmd.applied_v[0], -12.0, "an own ramp heads for the reverse");
                    own_ramps += 1;
                }
                braking_levels.extend(steps.iter().map(|&(_, level)| level));
            }
        }
        let peak = trace.steps.iter().map(|&(x, _)| x).fold(f64::MIN, f64::max);
        // The first step after which the leg stays inside its 2 % band.
        let entered = trace
            .steps
            .iter()
            .rposition(|&(x, _)| (target - x).abs() > 0.02 * target)
            .map_or(0, |n| n + 1);
        let entered = (entered < trace.steps.len()).then(|| (entered + 1) as f64 * PREDICT_STEP_S);
        assert!(
            own_ramps >= 2,
            "{own_ramps} braking commands ramped at their own rate"
        );
        // While it still drives the leg on, the board's level only falls.
        let coast = params().dead_zone.high_v;
        assert!(
            braking_levels
                .windows(2)
                .all(|w| w[1] <= w[0] + 1e-9 || w[1] < coast),
            "a braking command drove harder"
        );
        assert!(peak < target + 0.05, "overshoot {}", peak - target);
        let entered = entered.expect("settles");
        // Here it enters the 2 % band at 0.249 s; the level brake re-solved each cycle that
        // this replaces entered it at 0.264 s.
        assert!(entered < 0.255, "band entered at {entered} s");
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

    /// The short 6.7 mm move on a plant that coasts 33 % further than the model (a −25 %),
    /// every sixth read taken `taken_ms` into its cycle and told to the controller as
    /// (instant, span) ms, as the bus stamps it. Commands land 5 ms after their cycle's start.
    /// Returns the overshoot, mm.
    fn short_move_with_held_reads(taken_ms: usize, told_ms: (f64, f64)) -> f64 {
        let mut truth = params();
        truth.model.a *= 0.75;
        let target = 6.7;
        let trace = run_leg(&mut controller(params()), truth, target, 60, |cycle| {
            if cycle % 6 == 3 {
                (taken_ms, told_ms)
            } else {
                (0, (0.0, 0.0))
            }
        });
        trace.steps.iter().map(|&(x, _)| x).fold(f64::MIN, f64::max) - target
    }

    #[test]
    fn a_read_held_up_on_the_link_is_taken_where_it_can_have_happened() {
        // Differenced at the cycles' times, a read 3 ms late adds 30 % to one speed and takes
        // it from the next, and the brake is planned on speeds (and an estimate of a and k2)
        // that were never there. A transaction held up 3 ms may have been held on the way out
        // (the board took the count late) or on the way back (on time, the host heard late):
        // the bus stamps the middle of the span, and the controller plans on the fastest speed
        // the span allows and keeps the read out of its estimate.
        let on_time = short_move_with_held_reads(0, (0.0, 0.0));
        let held_out = short_move_with_held_reads(3, (1.5, 3.0));
        let held_back = short_move_with_held_reads(0, (1.5, 3.0));
        let untold = short_move_with_held_reads(3, (0.0, 0.0));
        for (case, over) in [
            ("on time", on_time),
            ("held on the way out", held_out),
            ("held on the way back", held_back),
        ] {
            assert!(over < 0.15, "{case}: overshoot {over} mm");
        }
        // Here 0.06 mm held either way, 0.58 mm untold (0.40-0.50 mm told the middle of the
        // span but not its width): past the 0.3 mm a move may overshoot.
        assert!(
            untold > 3.0 * held_out.max(held_back),
            "held reads, untold: overshoot {untold} mm"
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
