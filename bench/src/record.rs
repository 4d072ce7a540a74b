//! `bench record-step`: one voltage step of one leg, recorded through the driver's client as
//! the `t_s,voltage_v,count` CSV that `bench identify` reads.
//!
//! The leg is first left at 0 V until it is at rest (its count still for [`REST_STILL_S`], at
//! most [`DEFAULT_MAX_WAIT_S`]), then rests at 0 V, then steps to the asked voltage (as a duty,
//! docs/paper-notes.md, "Drive signal"), while its encoder and the controller's speed reading
//! (cmds 16/17 and 18/19, one after the other) are polled back to back, as fast as the link
//! allows; the motor is stopped (duty 0) at the end and on every error path, and the
//! controller's serial timeout (cmd 14) is armed first, so it stops by itself if the host dies
//! mid-step. `bench record-steps` (the [`campaign`] module) records a whole identification
//! campaign this way.
//!
//! Duty ramp. The board does not apply a duty command at once: cmds 32-34 move the applied
//! duty towards the commanded one at the channel's default duty acceleration (RoboClaw user
//! manual, "68 - Set M1 Default Duty Acceleration", read back with "81 - Read Default Duty
//! Acceleration"), held in the board's settings. Before the first step the recorder sets it to
//! the config's `[control] duty_accel` on both channels of the leg's controller where it
//! differs (checked by reading it back), as `platform-ctl` does at start-up, and writes the
//! acceleration in effect into every record, so `bench identify` models the step as the ramp
//! it really was.
//!
//! Time stamps. The controller latches a count, and applies a duty, when the last byte of the
//! request has arrived; its reply comes a reply's wire time later. Every row is therefore
//! stamped at the moment the request finished going out (the transport's write returned,
//! see [`Stamped`]), not when the reply was read: stamping at the reply would date each count
//! by the reply's wire time (7 bytes, 0.6 ms at 115200 baud) and the step by the 1-byte ack,
//! and that 0.52 ms mismatch biases the fit: on the emulator's noisy instantaneous steps it
//! costs the paper method 0.7 % of a and the least-squares fit 22 % of k1 (the oscillation's
//! phase moves); on a step through the board's duty ramp the fit also finds when the ramp
//! began, which takes up such a constant shift.
//! The step row carries the count of the last read at rest: the leg is still there when the
//! step starts, so it is the count at the step.
//!
//! The core is generic over the [`Transport`] and the [`Clock`], so the same code records from
//! hardware on wall time and from the emulator's in-memory bus in virtual time.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use platform_ctl::{Clock, Config, WallClock};
use platform_model::channel::Channel;
use roboclaw_driver::{Client, Motor, SerialTransport};
use roboclaw_driver::{ClientBuilder, Stats, Transport, TransportError, MAX_DUTY};
use thiserror::Error;

use crate::identify::{DutyRamp, Sample, SpeedReading, StepRecord};

pub mod campaign;

/// Default rest at 0 V recorded before the step, s: three periods of eq. 9's ω (79.96 rad/s),
/// over which `bench identify` reads the oscillation still ringing from earlier moves (the
/// second-order part is undamped) to take it out of the step's.
pub const DEFAULT_REST_S: f64 = 0.25;

/// Window over which the leg must not drift for it to be at rest, s: over three times eq. 9's
/// first-order time constant 1/a (78 ms), and three periods of its ω.
pub const REST_STILL_S: f64 = 0.25;

/// Most the mean count may move between the two halves of [`REST_STILL_S`] for the leg to be
/// at rest, mm: a leg still coasting at 0.08 mm/s moves this much, with under 10 µm of its
/// coast to come. Means, not the spread, because eq. 9's second-order part is undamped: every
/// move leaves it ringing at ω (about ±20 µm of stroke after a campaign's moves), and that
/// ringing averages out of half-window means to a few µm but never leaves the spread.
pub const REST_STILL_MM: f64 = 0.01;

/// Default longest wait for the leg to come to rest before a step, s.
pub const DEFAULT_MAX_WAIT_S: f64 = 5.0;

/// Default travel after which a record ends early, mm: under half the assumed 200 mm stroke,
/// so a step started mid-stroke never reaches an end stop.
pub const DEFAULT_MAX_TRAVEL_MM: f64 = 90.0;

/// Spread of the counts at rest above which the leg was still moving, mm: far above the
/// encoder's resolution (eq. 8: 0.8 µm a count) and its noise, far below a step's travel.
pub const REST_DRIFT_WARN_MM: f64 = 0.05;

/// Default platform config path, relative to the repository root.
pub const DEFAULT_CONFIG: &str = "config/platform.toml";

/// A transport that remembers when its last write finished, on a [`Clock`].
///
/// That is when the controller has the whole request: it latches the count it will send back
/// (or applies the duty) then, so it is the time a reading or a command belongs to. A serial
/// port's write returns once the bytes are drained; the in-memory bus advances its virtual time
/// by the request's wire time in the write.
#[derive(Debug)]
pub struct Stamped<T, C> {
    inner: T,
    clock: C,
    written_at: Duration,
}

impl<T: Transport, C: Clock> Stamped<T, C> {
    /// Wraps `inner`, stamping its writes on `clock`.
    pub fn new(inner: T, clock: C) -> Self {
        let written_at = clock.now();
        Self {
            inner,
            clock,
            written_at,
        }
    }

    /// When the last write finished (before the first write: when this was made).
    pub fn written_at(&self) -> Duration {
        self.written_at
    }

    /// The wrapped transport.
    pub fn inner(&self) -> &T {
        &self.inner
    }

    /// The wrapped transport, mutably.
    pub fn inner_mut(&mut self) -> &mut T {
        &mut self.inner
    }

    /// Gives back the wrapped transport.
    pub fn into_inner(self) -> T {
        self.inner
    }
}

impl<T: Transport, C: Clock> Transport for Stamped<T, C> {
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.inner.write_all(bytes)?;
        self.written_at = self.clock.now();
        Ok(())
    }

    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        self.inner.read(buf, timeout)
    }

    fn discard_input(&mut self) -> Result<(), TransportError> {
        self.inner.discard_input()
    }

    // The client times its replies on the wrapped transport's clock, not on the stamps'.
    fn now(&self) -> Duration {
        self.inner.now()
    }
}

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
        let invalid = |name: &'static str, value: f64, requirement: &'static str| {
            Err(RecordError::InvalidPlan {
                name,
                value,
                requirement,
            })
        };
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

    fn name(&self) -> String {
        format!("leg {} step {:+.3} V", self.leg, self.applied_voltage_v())
    }
}

/// A finished recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The record: rows at rest (0 V), the step row, rows during the step.
    pub record: StepRecord,
    /// The record ended before its duration because the leg reached the travel limit.
    pub travel_limited: bool,
    /// Spread (largest less smallest) of the counts read over the second half of the rest:
    /// well above the noise means the leg was still coasting from an earlier move when the
    /// step began, and the rest was too short.
    pub rest_spread_counts: i64,
    /// How long the leg took to come to rest before the rest began, s.
    pub waited_s: f64,
    /// Encoder and speed reads that failed after the client's retries (each left a gap).
    pub failed_reads: u64,
    /// The client's transaction counters over the recording.
    pub stats: Stats,
}

/// What a recording was doing when the link failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Arming the serial timeout (cmd 14).
    Arm,
    /// Reading or setting the default duty acceleration (cmds 81, 68, 69).
    DutyAccel,
    /// Commanding duty 0 before the rest.
    Rest,
    /// Reading the encoder.
    Read,
    /// Reading the controller's speed.
    ReadSpeed,
    /// Driving the leg to where the next step starts.
    Move,
    /// Commanding the step's duty.
    Step,
    /// Commanding duty 0 at the end.
    Stop,
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Arm => "arming the serial timeout",
            Self::DutyAccel => "setting the default duty acceleration (cmds 81, 68, 69)",
            Self::Rest => "commanding duty 0 for the rest",
            Self::Read => "reading the encoder",
            Self::ReadSpeed => "reading the speed",
            Self::Move => "driving the leg",
            Self::Step => "commanding the step",
            Self::Stop => "stopping the motor",
        })
    }
}

/// Why a recording failed.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The config drives no such leg.
    #[error("no controller channel drives leg {leg}")]
    NoSuchLeg {
        /// Leg asked for.
        leg: usize,
    },
    /// A plan value is out of range.
    #[error("record-step: {name} = {value} must be {requirement}")]
    InvalidPlan {
        /// Name of the value.
        name: &'static str,
        /// Value given.
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A transaction failed after its retries.
    // Not named `source`: the message already carries it, and a chained report (`{:#}`)
    // would print it twice.
    #[error("{phase}: {error}")]
    Link {
        /// What was being done.
        phase: Phase,
        /// The driver's error.
        error: roboclaw_driver::Error,
    },
    /// The leg did not come to rest within the wait; the motor was stopped.
    #[error(
        "the leg was not at rest after {waited_s:.2} s at 0 V: it drifted {drift_mm:.3} mm \
         between the halves of the last {still_s} s (at rest: at most {still_mm} mm)"
    )]
    NotAtRest {
        /// How long it waited, s.
        waited_s: f64,
        /// Drift of the mean count between the halves of the last still window, mm.
        drift_mm: f64,
        /// The still window, s.
        still_s: f64,
        /// The drift at most which the leg is at rest, mm.
        still_mm: f64,
    },
    /// A move to where the next step starts did not get there; the motor was stopped.
    #[error("driving the leg to {target_mm:.2} mm: {reason}")]
    Move {
        /// Where it was driven, mm of stroke.
        target_mm: f64,
        /// What went wrong.
        reason: String,
    },
    /// The clock did not move forward between two readings, so they cannot be told apart.
    #[error("time did not increase between readings ({previous_s} s, then {now_s} s)")]
    Clock {
        /// Earlier stamp, s.
        previous_s: f64,
        /// Later stamp, s.
        now_s: f64,
    },
    /// The board did not keep the default duty acceleration it was sent (cmd 81 read back
    /// another); nothing was stepped.
    #[error(
        "controller {address:#04x} reads back default duty accelerations {read_back:?} \
         (M1, M2) after being set to {wanted}: it does not keep the setting"
    )]
    DutyAccelNotKept {
        /// The controller's address.
        address: u8,
        /// What was set on both channels, duty counts/s.
        wanted: u32,
        /// What cmd 81 read back (M1, M2), duty counts/s.
        read_back: (u32, u32),
    },
    /// The recording failed, and stopping the motor afterwards failed too.
    #[error("{cause}; then stopping the motor failed too: {stop}")]
    NotStopped {
        /// The first failure.
        cause: Box<RecordError>,
        /// The failure of the duty-0 command.
        stop: roboclaw_driver::Error,
    },
}

/// What callers of [`RecordError`] branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum RecordErrorKind {
    /// The plan or config is unusable; nothing moved.
    Invalid,
    /// The link failed; the motor was stopped.
    Link,
    /// The clock misbehaved; the motor was stopped.
    Clock,
    /// The leg did not come to rest or reach where it was driven; the motor was stopped.
    Motion,
    /// The board did not keep a setting; nothing was stepped and the motor was stopped.
    Board,
    /// The motor may still be driven (only the serial timeout stops it).
    NotStopped,
}

impl RecordError {
    /// The category of this error.
    pub fn kind(&self) -> RecordErrorKind {
        match self {
            Self::NoSuchLeg { .. } | Self::InvalidPlan { .. } => RecordErrorKind::Invalid,
            Self::Link { .. } => RecordErrorKind::Link,
            Self::Clock { .. } => RecordErrorKind::Clock,
            Self::NotAtRest { .. } | Self::Move { .. } => RecordErrorKind::Motion,
            Self::DutyAccelNotKept { .. } => RecordErrorKind::Board,
            Self::NotStopped { .. } => RecordErrorKind::NotStopped,
        }
    }
}

/// What the recorder found and left of a controller's default duty acceleration (cmds 81,
/// 68, 69).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DutyAccelSetup {
    /// The controller's address.
    pub address: u8,
    /// What the board held (M1, M2), duty counts/s.
    pub found: (u32, u32),
    /// What it holds now (M1, M2), read back, duty counts/s.
    pub in_effect: (u32, u32),
}

impl DutyAccelSetup {
    /// The acceleration in effect on `channel`, duty counts/s.
    pub fn on(&self, channel: Channel) -> u32 {
        match channel {
            Channel::M1 => self.in_effect.0,
            Channel::M2 => self.in_effect.1,
        }
    }
}

impl std::fmt::Display for DutyAccelSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ((m1, m2), (n1, n2)) = (self.found, self.in_effect);
        write!(
            f,
            "controller {:#04x}: default duty accel M1 {m1}, M2 {m2} duty counts/s",
            self.address
        )?;
        if self.found != self.in_effect {
            write!(f, " found, set to M1 {n1}, M2 {n2}")?;
        } else {
            write!(f, ", as found")?;
        }
        if n1 > 0 {
            let full_ms = f64::from(MAX_DUTY) / f64::from(n1) * 1e3;
            write!(f, " (M1: 0 to full duty in {full_ms:.1} ms)")?;
        }
        Ok(())
    }
}

/// Records steps through a driver client whose writes are stamped on a clock.
#[derive(Debug)]
pub struct Recorder<T, C> {
    client: Client<Stamped<T, C>>,
    failed_reads: u64,
    duty_accel: Option<DutyAccelSetup>,
}

impl<T: Transport, C: Clock> Recorder<T, C> {
    /// A recorder over `transport` with `builder`'s timeout and retries, stamping on `clock`.
    pub fn new(builder: ClientBuilder, transport: T, clock: C) -> Self {
        Self {
            client: builder.build(Stamped::new(transport, clock)),
            failed_reads: 0,
            duty_accel: None,
        }
    }

    /// Reads the plan's controller's default duty accelerations (cmd 81) and, when the plan
    /// asks for one, sets it on both channels (cmds 68/69) where it differs, checked by reading
    /// it back; done once per controller, later calls give what the first found. Moves nothing.
    pub fn set_up_duty_accel(&mut self, plan: &StepPlan) -> Result<DutyAccelSetup, RecordError> {
        if let Some(done) = self.duty_accel.filter(|d| d.address == plan.address) {
            return Ok(done);
        }
        let link = |error| RecordError::Link {
            phase: Phase::DutyAccel,
            error,
        };
        let address = plan.address;
        let found = self
            .client
            .read_default_duty_accels(address)
            .map_err(link)?;
        let in_effect = match plan.duty_accel {
            Some(wanted) if found != (wanted, wanted) => {
                for motor in [Motor::M1, Motor::M2] {
                    self.client
                        .set_default_duty_accel(address, motor, wanted)
                        .map_err(link)?;
                }
                let read_back = self
                    .client
                    .read_default_duty_accels(address)
                    .map_err(link)?;
                if read_back != (wanted, wanted) {
                    return Err(RecordError::DutyAccelNotKept {
                        address,
                        wanted,
                        read_back,
                    });
                }
                read_back
            }
            _ => found,
        };
        let setup = DutyAccelSetup {
            address,
            found,
            in_effect,
        };
        self.duty_accel = Some(setup);
        Ok(setup)
    }

    /// The transport under the client.
    pub fn transport(&self) -> &T {
        self.client.transport().inner()
    }

    /// The transport under the client, mutably.
    pub fn transport_mut(&mut self) -> &mut T {
        self.client.transport_mut().inner_mut()
    }

    /// Gives back the transport.
    pub fn into_transport(self) -> T {
        self.client.into_transport().into_inner()
    }

    /// Records `plan`'s step; the motor is at duty 0 afterwards, whatever happened.
    pub fn record(&mut self, plan: &StepPlan) -> Result<Recording, RecordError> {
        plan.validate()?;
        let before = self.client.stats();
        self.failed_reads = 0;
        let outcome = self.run(plan);
        let stop = self.duty(plan, 0).map_err(|source| (Phase::Stop, source));
        let (record, travel_limited, waited_s) = match (outcome, stop) {
            (Ok(done), Ok(_)) => done,
            (Ok(_), Err((phase, source))) => {
                return Err(RecordError::Link {
                    phase,
                    error: source,
                })
            }
            (Err(cause), Ok(_)) => return Err(cause),
            (Err(cause), Err((_, stop))) => {
                return Err(RecordError::NotStopped {
                    cause: Box::new(cause),
                    stop,
                })
            }
        };
        let after = self.client.stats();
        let rest = record
            .samples
            .iter()
            .take_while(|s| s.voltage_v == 0.0)
            .filter(|s| s.t_s >= plan.rest_s / 2.0);
        let (low, high) = rest.fold((i64::MAX, i64::MIN), |(lo, hi), s| {
            (lo.min(i64::from(s.count)), hi.max(i64::from(s.count)))
        });
        Ok(Recording {
            rest_spread_counts: high.saturating_sub(low).max(0),
            waited_s,
            failed_reads: self.failed_reads,
            record,
            travel_limited,
            stats: after.since(before),
        })
    }

    /// Arm, wait for rest, rest, step, poll; the caller stops the motor. Gives the record,
    /// whether it hit the travel limit, and how long the wait for rest took.
    fn run(&mut self, plan: &StepPlan) -> Result<(StepRecord, bool, f64), RecordError> {
        self.arm(plan)?;
        let ramp = DutyRamp {
            accel_counts_s: self.set_up_duty_accel(plan)?.on(plan.channel),
            supply_v: plan.supply_v,
        };
        let stopped = self.duty(plan, 0).map_err(|source| RecordError::Link {
            phase: Phase::Rest,
            error: source,
        })?;
        self.wait_for_rest(plan, stopped)?;
        let origin = self.stamp();
        let waited_s = seconds_since(stopped, origin);
        let mut samples: Vec<Sample> = Vec::new();
        let mut speeds: Vec<SpeedReading> = Vec::new();

        // Rest: at least one reading, so the step row has a count.
        let mut rest_count;
        loop {
            let (t, count) = self.read_sample(plan, origin, 0.0, &mut samples)?;
            self.read_speed(plan, origin, &mut speeds)?;
            rest_count = count;
            if t >= plan.rest_s {
                break;
            }
        }

        let step_at = self
            .duty(plan, plan.duty())
            .map_err(|source| RecordError::Link {
                phase: Phase::Step,
                error: source,
            })?;
        let t_step = seconds_since(origin, step_at);
        let voltage_v = plan.applied_voltage_v();
        push(
            &mut samples,
            Sample {
                t_s: t_step,
                voltage_v,
                count: rest_count,
            },
        )?;
        let max_travel_counts = plan.max_travel_mm.map(|mm| mm / plan.mm_per_count);
        loop {
            let (t, count) = self.read_sample(plan, origin, voltage_v, &mut samples)?;
            self.read_speed(plan, origin, &mut speeds)?;
            let travel = f64::from(count.wrapping_sub(rest_count)).abs();
            let limited = max_travel_counts.is_some_and(|limit| travel >= limit);
            if limited || t - t_step >= plan.duration_s {
                let record = StepRecord {
                    name: plan.name(),
                    samples,
                    speeds,
                    ramp: Some(ramp),
                };
                return Ok((record, limited, waited_s));
            }
        }
    }

    /// Arms the controller's serial timeout (cmd 14) when the plan asks for it.
    fn arm(&mut self, plan: &StepPlan) -> Result<(), RecordError> {
        if let Some(timeout) = plan.serial_timeout {
            self.client
                .set_serial_timeout(plan.address, timeout)
                .map_err(|source| RecordError::Link {
                    phase: Phase::Arm,
                    error: source,
                })?;
        }
        Ok(())
    }

    /// Reads the encoder at duty 0 until the mean count of the last [`REST_STILL_S`]'s two
    /// halves differ by at most [`REST_STILL_MM`], or fails once the plan's wait (from
    /// `stopped`) is over.
    fn wait_for_rest(&mut self, plan: &StepPlan, stopped: Duration) -> Result<(), RecordError> {
        if plan.max_wait_s == 0.0 {
            return Ok(());
        }
        let mut window: std::collections::VecDeque<(f64, i32)> = Default::default();
        loop {
            let (t, count) = self.read(plan, stopped)?;
            window.push_back((t, count));
            // Keep the readings of the last still window, and one at or before its start.
            while window.len() > 2 && window[1].0 <= t - REST_STILL_S {
                window.pop_front();
            }
            let covered = t - window[0].0 >= REST_STILL_S;
            let middle = t - REST_STILL_S / 2.0;
            let mean = |half: &mut dyn Iterator<Item = &(f64, i32)>| {
                let (sum, n) = half.fold((0.0, 0usize), |(sum, n), &(_, c)| {
                    (sum + f64::from(c), n + 1)
                });
                sum / n.max(1) as f64
            };
            let early = mean(&mut window.iter().filter(|r| r.0 < middle));
            let late = mean(&mut window.iter().filter(|r| r.0 >= middle));
            let drift_mm = (late - early).abs() * plan.mm_per_count;
            if covered && drift_mm <= REST_STILL_MM {
                return Ok(());
            }
            if t >= plan.max_wait_s {
                return Err(RecordError::NotAtRest {
                    waited_s: t,
                    drift_mm,
                    still_s: REST_STILL_S,
                    still_mm: REST_STILL_MM,
                });
            }
        }
    }

    /// Reads the controller's speed when the plan asks for it and appends it to `speeds`; a
    /// failed read is counted and skipped (the next count comes first), up to the plan's
    /// streak.
    fn read_speed(
        &mut self,
        plan: &StepPlan,
        origin: Duration,
        speeds: &mut Vec<SpeedReading>,
    ) -> Result<(), RecordError> {
        if !plan.read_speeds {
            return Ok(());
        }
        let mut streak = 0;
        loop {
            let reading = match plan.channel {
                Channel::M1 => self.client.read_speed_m1(plan.address),
                Channel::M2 => self.client.read_speed_m2(plan.address),
            };
            match reading {
                Ok(counts_s) => {
                    let t_s = seconds_since(origin, self.stamp());
                    if speeds.last().is_some_and(|last| t_s <= last.t_s) {
                        return Err(RecordError::Clock {
                            previous_s: speeds.last().map_or(0.0, |l| l.t_s),
                            now_s: t_s,
                        });
                    }
                    speeds.push(SpeedReading { t_s, counts_s });
                    return Ok(());
                }
                Err(source) => {
                    self.failed_reads += 1;
                    streak += 1;
                    if streak >= plan.max_failed_reads {
                        return Err(RecordError::Link {
                            phase: Phase::ReadSpeed,
                            error: source,
                        });
                    }
                }
            }
        }
    }

    /// Commands `duty` on the plan's channel; returns when the request went out.
    fn duty(&mut self, plan: &StepPlan, duty: i16) -> Result<Duration, roboclaw_driver::Error> {
        match plan.channel {
            Channel::M1 => self.client.duty_m1(plan.address, duty)?,
            Channel::M2 => self.client.duty_m2(plan.address, duty)?,
        }
        Ok(self.stamp())
    }

    /// Reads the plan's encoder and appends the reading, at `voltage_v`, to `samples`; gives
    /// its seconds since `origin` and count.
    fn read_sample(
        &mut self,
        plan: &StepPlan,
        origin: Duration,
        voltage_v: f64,
        samples: &mut Vec<Sample>,
    ) -> Result<(f64, i32), RecordError> {
        let (t, count) = self.read(plan, origin)?;
        push(
            samples,
            Sample {
                t_s: t,
                voltage_v,
                count,
            },
        )?;
        Ok((t, count))
    }

    /// Reads the plan's encoder: seconds since `origin` and the count.
    /// A failed read is counted and tried again, up to the plan's streak.
    fn read(&mut self, plan: &StepPlan, origin: Duration) -> Result<(f64, i32), RecordError> {
        let mut streak = 0;
        loop {
            let reading = match plan.channel {
                Channel::M1 => self.client.read_encoder_m1(plan.address),
                Channel::M2 => self.client.read_encoder_m2(plan.address),
            };
            match reading {
                Ok((count, _status)) => return Ok((seconds_since(origin, self.stamp()), count)),
                Err(source) => {
                    self.failed_reads += 1;
                    streak += 1;
                    if streak >= plan.max_failed_reads {
                        return Err(RecordError::Link {
                            phase: Phase::Read,
                            error: source,
                        });
                    }
                }
            }
        }
    }

    /// When the last request went out: after a transaction that succeeded, its own.
    fn stamp(&self) -> Duration {
        self.client.transport().written_at()
    }
}

/// Appends `sample`, refusing a time that does not increase (the record needs strict order).
fn push(samples: &mut Vec<Sample>, sample: Sample) -> Result<(), RecordError> {
    if let Some(previous) = samples.last() {
        if sample.t_s <= previous.t_s {
            return Err(RecordError::Clock {
                previous_s: previous.t_s,
                now_s: sample.t_s,
            });
        }
    }
    samples.push(sample);
    Ok(())
}

fn seconds_since(origin: Duration, t: Duration) -> f64 {
    t.saturating_sub(origin).as_secs_f64()
}

/// Arguments of `bench record-step`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordStepArgs {
    /// Serial port of the leg's controller (hardware, or a `plant-emulator` pty).
    #[arg(long)]
    pub port: String,
    /// Leg to step, 1-6 (the config maps it to a controller and channel).
    #[arg(long)]
    pub leg: usize,
    /// Step voltage, V (within ± the supply; applied as the nearest duty).
    #[arg(long, allow_hyphen_values = true)]
    pub voltage: f64,
    /// Length of the step, s.
    #[arg(long)]
    pub duration: f64,
    /// CSV file to write (`t_s,voltage_v,count`, as `bench identify` reads).
    #[arg(long)]
    pub out: PathBuf,
    /// Platform config (TOML).
    #[arg(long, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// Rest at 0 V before the step, s (after the leg came to rest).
    #[arg(long, default_value_t = DEFAULT_REST_S)]
    pub rest_s: f64,
    /// Longest wait for the leg to come to rest before the rest, s (0: step without waiting).
    #[arg(long, default_value_t = DEFAULT_MAX_WAIT_S)]
    pub max_wait_s: f64,
    /// End the record early once the leg has moved this far, mm (keeps it off the end stops).
    #[arg(long, default_value_t = DEFAULT_MAX_TRAVEL_MM)]
    pub max_travel_mm: f64,
}

/// Records one step from the port and writes its CSV.
pub fn run_record_step(args: &RecordStepArgs) -> anyhow::Result<Recording> {
    let config =
        Config::load(&args.config).with_context(|| format!("loading {}", args.config.display()))?;
    let mut plan =
        StepPlan::from_config(&config, args.leg, args.voltage, args.rest_s, args.duration)?;
    plan.max_travel_mm = Some(args.max_travel_mm);
    plan.max_wait_s = args.max_wait_s;
    plan.validate()?;
    let transport = SerialTransport::open(&args.port, config.link.baud)
        .with_context(|| format!("cannot open port {}", args.port))?;
    let builder = ClientBuilder::new()
        .timeout(Duration::from_millis(config.link.timeout_ms))
        .retries(config.link.retries);
    let mut recorder = Recorder::new(builder, transport, WallClock::new());
    println!("{}", recorder.set_up_duty_accel(&plan)?);
    let recording = recorder.record(&plan)?;
    let file = std::fs::File::create(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    recording
        .record
        .write_csv(std::io::BufWriter::new(file))
        .with_context(|| format!("writing {}", args.out.display()))?;
    print!("{}", summary(&recording, &plan));
    println!("written to {}", args.out.display());
    warn_if_moving(&recording, &plan);
    Ok(recording)
}

/// Warns on stderr when the leg moved during the recorded rest: it was not at rest when the
/// step began.
pub fn warn_if_moving(recording: &Recording, plan: &StepPlan) {
    let spread_mm = recording.rest_spread_counts as f64 * plan.mm_per_count;
    if spread_mm > REST_DRIFT_WARN_MM {
        eprintln!(
            "bench: warning: {}: the leg moved {spread_mm:.3} mm in the second half of the \
             rest: it was not at rest when the step began",
            recording.record.name
        );
    }
}

/// A few lines about a recording: rows, sampling, travel, link counters.
pub fn summary(recording: &Recording, plan: &StepPlan) -> String {
    let samples = &recording.record.samples;
    let step = samples.iter().position(|s| s.voltage_v != 0.0);
    let mut lines = vec![format!(
        "{}: at rest after {:.3} s; {} rows ({} at rest, spread {} counts over its second \
         half), {} speed readings",
        recording.record.name,
        recording.waited_s,
        samples.len(),
        step.unwrap_or(samples.len()),
        recording.rest_spread_counts,
        recording.record.speeds.len()
    )];
    if let (Some(i), Some(last)) = (step, samples.last()) {
        let first = samples[i];
        let rows = samples.len() - i - 1;
        let span = last.t_s - first.t_s;
        let travel_mm = f64::from(last.count.wrapping_sub(first.count)) * plan.mm_per_count;
        lines.push(format!(
            "  step {:+.4} V (duty {}) for {span:.4} s: {rows} readings, every {:.3} ms on \
             average; travel {travel_mm:+.3} mm{}",
            first.voltage_v,
            plan.duty(),
            if rows > 0 {
                span / rows as f64 * 1e3
            } else {
                f64::NAN
            },
            if recording.travel_limited {
                " (ended at the travel limit)"
            } else {
                ""
            }
        ));
    }
    let s = recording.stats;
    lines.push(format!(
        "  link: {} transactions, {} retries, {} failed ({} of them encoder reads, skipped)",
        s.transactions, s.retries, s.failures, recording.failed_reads
    ));
    lines.push(String::new());
    lines.join("\n")
}
