//! The control loop (docs/architecture.md, "One control cycle") with the safety rules and the
//! start-up of the same document.
//!
//! Generic over the [`LegBus`] and the [`Clock`], so the same loop drives real controllers on
//! wall time and the bench's in-memory bus on virtual time. The cycle allocates nothing: the
//! history used for the summary is reserved before the first cycle. One unit on the cycle: the
//! legs' strokes (mm from the retracted end), as the IK, the calibration (eq. 8) and the FK give
//! them; the telemetry adds the retracted length once, to log joint-to-joint lengths.

use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use nalgebra::Vector6;

use crate::config::Config;
use crate::control::notch::Notch;
use crate::control::{
    DeadZoneCompensation, LegCommand, LegController, LegControllerConfig, LegLaw, LegSetpoint,
    NearLimitController,
};
use crate::geometry::Geometry;
use crate::kinematics::FkOptions;
use crate::motion::Trajectory;
use crate::pose::{PerLeg, Pose, LEGS};
use crate::run::bus::{BoardSetup, BusError, CyclicBus, HardwareLifecycle, LegBus};
use crate::run::clock::Clock;
use crate::run::observer::{CycleObserver, NoObserver};
use crate::run::options::{RunError, RunOptions};
use crate::run::report::{Outcome, RunCounters, RunReport};
use crate::run::safety::{check_reachable, StopReason};
use crate::run::summary::Summary;
use crate::run::telemetry::{TelemetryRow, TelemetryWriter};

/// Newton steps allowed for the per-cycle pose estimate: warm-started from the previous
/// estimate it converges in two or three, so a start that needs more is refused quickly.
pub const ESTIMATE_MAX_ITERATIONS: u32 = 12;

/// Convergence of the per-cycle pose estimate, mm; well below encoder resolution (eq. 8).
pub const ESTIMATE_TOLERANCE_MM: f64 = 1e-9;

/// The pieces of a run derived from the config once.
#[derive(Debug, Clone)]
pub struct PlatformModel {
    /// Joint positions and stroke.
    pub geometry: Geometry,
    /// Eq. 8.
    pub calibration: platform_model::calibration::Calibration,
    /// Control period, s.
    pub period_s: f64,
}

impl PlatformModel {
    /// Geometry, calibration and period from `config`.
    pub fn from_config(config: &Config) -> Result<Self, RunError> {
        Ok(Self {
            geometry: config
                .geometry()
                .map_err(|e| RunError::Config(e.to_string()))?,
            calibration: config.calibration(),
            period_s: config.control_period_s(),
        })
    }

    /// Every leg's encoder count at the home pose (docs/architecture.md, "Start-up and homing").
    pub fn home_counts(&self) -> Result<[i32; LEGS], RunError> {
        let strokes = self
            .geometry
            .strokes(&self.geometry.home_pose())
            .map_err(|e| RunError::Config(format!("home pose: {e}")))?;
        let mut counts = [0; LEGS];
        for (count, stroke) in counts.iter_mut().zip(strokes) {
            *count = self
                .calibration
                .count_for(stroke)
                .map_err(|e| RunError::Config(format!("home count: {e}")))?;
        }
        Ok(counts)
    }

    /// Measured strokes from encoder counts (eq. 8), mm.
    pub fn strokes_from_counts(&self, counts: &[i32; LEGS]) -> PerLeg {
        counts.map(|c| self.calibration.stroke_mm(i64::from(c)))
    }
}

/// Pole radius of the near-limit hold's notch at eq. 9's ω (0.7-0.93 hold alike).
const HOLD_NOTCH_POLE_RADIUS: f64 = 0.85;

/// Builds the leg law of `config` with `options`' gains, feed-forward and servo.
pub fn leg_controller(config: &Config, options: &RunOptions) -> Result<LegLaw, RunError> {
    let dead_zone = if config.control.dead_zone_compensation {
        Some(DeadZoneCompensation::new(
            config.actuator.dead_zone_low_v,
            config.actuator.dead_zone_high_v,
            crate::control::compensation::DEFAULT_BLEND_V,
        )?)
    } else {
        None
    };
    let pid = LegController::new(LegControllerConfig {
        gains: options.gains,
        derivative_filter_s: config.control.derivative_filter_s,
        integral_limit_v: config.control.integral_limit_v,
        supply_v: config.actuator.supply_v,
        dead_zone,
        feed_forward: options.feed_forward,
    })?;
    Ok(match options.near_limit {
        Some(params) => {
            // Eq. 9's second-order part is undamped: a hold that dithers through the dead
            // zone at its ω pumps it without bound (on every mismatch case the held legs'
            // error grew from 0.02 to 0.07-0.08 mm over 10 s; with the notch it stays at
            // 0.01 mm). A model without that mode, or one the loop cannot sample, needs none.
            let notch = (params.model.k1 != 0.0)
                .then(|| Notch::new(params.model.omega, params.period_s, HOLD_NOTCH_POLE_RADIUS))
                .flatten();
            let pid = match notch {
                Some(n) => pid.with_notch(n),
                None => pid,
            };
            LegLaw::NearLimit(NearLimitController::new(params, pid)?)
        }
        None => LegLaw::Pid(pid),
    })
}

/// Where each cycle's setpoint comes from: a trajectory known before the run ([`run`]) or a
/// live stream (`follow`). Called once per cycle, on the control thread: it must not block.
pub trait SetpointSource {
    /// The setpoint strokes at `t` (s from the start of the loop), with the leg velocities and
    /// accelerations for the feed-forward where the source knows them; a setpoint outside the
    /// legs' stroke is a stop reason, never passed to the legs.
    fn setpoint(&mut self, t: f64) -> Result<LegSetpoint, StopReason>;
}

/// A [`Trajectory`] as a [`SetpointSource`]: the IK of its pose, with its leg motion (or the
/// pose velocity through the Jacobian) for the feed-forward.
pub struct TrajectorySource<'a> {
    trajectory: &'a dyn Trajectory,
    geometry: &'a Geometry,
}

impl<'a> TrajectorySource<'a> {
    /// The setpoints of `trajectory` on `geometry`.
    pub fn new(trajectory: &'a dyn Trajectory, geometry: &'a Geometry) -> Self {
        Self {
            trajectory,
            geometry,
        }
    }
}

impl SetpointSource for TrajectorySource<'_> {
    fn setpoint(&mut self, t: f64) -> Result<LegSetpoint, StopReason> {
        let pose = self.trajectory.pose_at(t);
        let stroke = self
            .geometry
            .strokes(&pose)
            .map_err(|source| StopReason::SetpointOutOfStroke { time_s: t, source })?;
        if let Some(motion) = self.trajectory.leg_motion_at(t) {
            return Ok(LegSetpoint {
                length: stroke,
                velocity: Some(motion.velocity),
                acceleration: Some(motion.acceleration),
            });
        }
        let velocity = self.trajectory.pose_velocity_at(t).map(|qdot| {
            let v = self.geometry.leg_length_jacobian(&pose) * Vector6::from(qdot);
            std::array::from_fn(|i| v[i])
        });
        Ok(LegSetpoint {
            length: stroke,
            velocity,
            acceleration: None,
        })
    }
}

/// Runs `trajectory` on `bus` under `clock`, writing one telemetry row per cycle.
///
/// [`run_observed`] with no observer.
pub fn run<B, C, W>(
    config: &Config,
    bus: &mut B,
    clock: &mut C,
    trajectory: &dyn Trajectory,
    options: &RunOptions,
    telemetry: &mut TelemetryWriter<W>,
    stop: &AtomicBool,
) -> Result<RunReport, RunError>
where
    B: LegBus + ?Sized,
    C: Clock + ?Sized,
    W: io::Write,
{
    run_observed(
        config,
        bus,
        clock,
        trajectory,
        options,
        telemetry,
        stop,
        &mut NoObserver,
    )
}

/// Runs `trajectory` on `bus` under `clock`, writing one telemetry row per cycle and handing
/// each cycle to `observer` (the live dashboard).
///
/// Before any motion: checks the whole trajectory is reachable, arms the serial timeout, and
/// (unless `options.homed`) sets the encoders to the home pose's counts. Then cycles until
/// `options.duration_s` or a safety stop; every exit after start-up sends duty 0 to every
/// channel and flushes the telemetry. `stop` is polled once per cycle (Ctrl-C).
#[allow(clippy::too_many_arguments)]
pub fn run_observed<B, C, W>(
    config: &Config,
    bus: &mut B,
    clock: &mut C,
    trajectory: &dyn Trajectory,
    options: &RunOptions,
    telemetry: &mut TelemetryWriter<W>,
    stop: &AtomicBool,
    observer: &mut dyn CycleObserver,
) -> Result<RunReport, RunError>
where
    B: LegBus + ?Sized,
    C: Clock + ?Sized,
    W: io::Write,
{
    // A trajectory run is bounded: its summary keeps every row.
    if !options.duration_s.is_finite() {
        return Err(RunError::InvalidOption {
            name: "duration_s",
            value: options.duration_s,
        });
    }
    check_duration(options)?;
    let plant = PlatformModel::from_config(config)?;
    check_reachable(
        &plant.geometry,
        trajectory,
        options.duration_s,
        plant.period_s,
    )?;
    // One row per cycle for the summary: duration × rate, plus the cycle at the boundary.
    let history_rows = (options.duration_s / plant.period_s).ceil() as usize + 2;
    let mut source = TrajectorySource::new(trajectory, &plant.geometry);
    let ran = run_source(
        config,
        bus,
        clock,
        &mut source,
        options,
        telemetry,
        stop,
        history_rows,
        observer,
        || {},
    )?;
    let summary = Summary::compute(
        &ran.history,
        trajectory,
        &plant.geometry,
        options.duration_s,
    );
    Ok(RunReport {
        end: ran.end,
        summary,
    })
}

fn check_duration(options: &RunOptions) -> Result<(), RunError> {
    // Infinite is allowed: a live stream runs until it is stopped.
    if options.duration_s.is_nan() || options.duration_s <= 0.0 {
        return Err(RunError::InvalidOption {
            name: "duration_s",
            value: options.duration_s,
        });
    }
    Ok(())
}

/// How a loop that started ended: what `run` and `follow` report alike.
#[derive(Debug)]
pub struct LoopEnd {
    /// Completed or stopped, and why.
    pub outcome: Outcome,
    /// What start-up found on each controller and set.
    pub boards: Vec<BoardSetup>,
    /// Cycle counters.
    pub counters: RunCounters,
    /// Set when the final duty-0 command itself failed (the serial timeout still stops them).
    pub stop_failure: Option<BusError>,
    /// Set when the final telemetry flush failed.
    pub flush_failure: Option<crate::run::telemetry::TelemetryError>,
}

/// What the shared loop hands back: how it ended and the rows kept.
#[derive(Debug)]
pub struct LoopResult {
    /// How it ended.
    pub end: LoopEnd,
    /// The first `history_rows` telemetry rows.
    pub history: Vec<TelemetryRow>,
}

/// The loop of [`run`] over any [`SetpointSource`]: start-up, cycles until
/// `options.duration_s` (may be infinite) or a safety stop, duty 0 and a telemetry flush on
/// every exit after start-up. Keeps the first `history_rows` rows (reserved before the first
/// cycle, so the cycle allocates nothing); `started` runs once, after start-up and before the
/// first cycle.
#[allow(clippy::too_many_arguments)]
pub fn run_source<B, C, W>(
    config: &Config,
    bus: &mut B,
    clock: &mut C,
    source: &mut dyn SetpointSource,
    options: &RunOptions,
    telemetry: &mut TelemetryWriter<W>,
    stop: &AtomicBool,
    history_rows: usize,
    observer: &mut dyn CycleObserver,
    started: impl FnOnce(),
) -> Result<LoopResult, RunError>
where
    B: LegBus + ?Sized,
    C: Clock + ?Sized,
    W: io::Write,
{
    check_duration(options)?;
    let plant = PlatformModel::from_config(config)?;
    let mut controller = leg_controller(config, options)?;
    let home_counts = plant.home_counts()?;

    let boards = match start_up(config, bus, options, &home_counts) {
        Ok(boards) => boards,
        Err(e) => {
            if let Err(stop_err) = bus.stop_all() {
                tracing::error!(error = %stop_err, "stopping after a failed start-up failed too");
            }
            return Err(e.into());
        }
    };
    // The slowest ramp any board read back is the one a leg may meet.
    if let Some(slowest) = boards.iter().map(|b| b.duty_accel).min() {
        controller.set_duty_accel(slowest);
    }
    tracing::info!(
        duration_s = options.duration_s,
        rate_hz = config.control.rate_hz,
        "control loop starting"
    );
    started();

    let mut cycle = Cycle::new(config, &plant, options, source, history_rows);
    let outcome = cycle.run(bus, clock, &mut controller, telemetry, stop, observer);
    let stop_failure = bus.stop_all().err();
    if let Some(e) = &stop_failure {
        tracing::error!(error = %e, "sending duty 0 at the end of the run failed");
    }
    let flush_failure = telemetry.flush().err();
    if let Some(e) = &flush_failure {
        tracing::error!(error = %e, "flushing telemetry failed");
    }
    cycle.counters.retries = bus.retries().saturating_sub(cycle.retries_at_start);
    match &outcome {
        Outcome::Completed => tracing::info!(cycles = cycle.counters.cycles, "run completed"),
        Outcome::Stopped(reason) => tracing::error!(%reason, "run stopped"),
    }
    Ok(LoopResult {
        end: LoopEnd {
            outcome,
            boards,
            counters: cycle.counters,
            stop_failure,
            flush_failure,
        },
        history: cycle.history,
    })
}

/// Reads what the boards are and sets the duty acceleration the loop relies on, arms the
/// serial timeout, and (unless homed) sets the encoders to the home pose's counts.
fn start_up<B: HardwareLifecycle + ?Sized>(
    config: &Config,
    bus: &mut B,
    options: &RunOptions,
    home_counts: &[i32; LEGS],
) -> Result<Vec<BoardSetup>, BusError> {
    let boards = bus.set_up_boards(config.control.duty_accel)?;
    for b in &boards {
        tracing::info!(board = %b, "controller set up");
    }
    bus.arm_serial_timeout(Duration::from_millis(config.safety.serial_timeout_ms))?;
    if !options.homed {
        bus.set_counts(home_counts)?;
    }
    Ok(boards)
}

/// State carried from cycle to cycle.
struct Cycle<'a> {
    plant: &'a PlatformModel,
    source: &'a mut dyn SetpointSource,
    duration_s: f64,
    max_failed: u32,
    max_missed: u32,
    /// Longest time allowed between two acknowledged duty commands, s.
    max_command_gap_s: f64,
    fk_options: FkOptions,
    history: Vec<TelemetryRow>,
    counters: RunCounters,
    retries_at_start: u64,
    estimate: Option<Pose>,
}

impl<'a> Cycle<'a> {
    fn new(
        config: &Config,
        plant: &'a PlatformModel,
        options: &RunOptions,
        source: &'a mut dyn SetpointSource,
        history_rows: usize,
    ) -> Self {
        Self {
            plant,
            source,
            duration_s: options.duration_s,
            max_failed: config.safety.max_failed_cycles,
            max_missed: config.safety.max_missed_deadlines,
            max_command_gap_s: config.safety.command_gap_ms() as f64 / 1e3,
            fk_options: FkOptions {
                max_iterations: ESTIMATE_MAX_ITERATIONS,
                tolerance_mm: ESTIMATE_TOLERANCE_MM,
            },
            history: Vec::with_capacity(history_rows),
            counters: RunCounters::default(),
            retries_at_start: 0,
            estimate: Some(plant.geometry.home_pose()),
        }
    }

    fn run<B, C, W>(
        &mut self,
        bus: &mut B,
        clock: &mut C,
        controller: &mut LegLaw,
        telemetry: &mut TelemetryWriter<W>,
        stop: &AtomicBool,
        observer: &mut dyn CycleObserver,
    ) -> Outcome
    where
        B: CyclicBus + ?Sized,
        C: Clock + ?Sized,
        W: io::Write,
    {
        // At least 1 ns: the config requires a positive finite rate.
        let period = Duration::from_nanos((self.plant.period_s * 1e9).round().max(1.0) as u64);
        let start = clock.now();
        self.retries_at_start = bus.retries();
        let retracted = self.plant.geometry.retracted_length_mm();
        let mut failed_streak = 0_u32;
        let mut slow_streak = 0_u32;
        let mut measured: Option<PerLeg> = None;
        let mut last = LegCommand::default();
        // When the last duty command was acknowledged, and when the control law last ran: a
        // late cycle hands the law the time that really passed, and a gap that nears the
        // armed serial timeout stops the run before the controllers stop on their own.
        let mut last_command: Option<Duration> = None;
        let mut last_update: Option<Duration> = None;
        // The period boundary the current cycle runs up to.
        let mut next = start;
        loop {
            let now = clock.now();
            let t = now.saturating_sub(start).as_secs_f64();
            // First: a run whose loop was held up past the limit (for whatever reason) stops
            // under the safety rules, even when its time is up meanwhile.
            if let Some(reason) = self.command_gap(last_command, now) {
                return self.stop(t, reason);
            }
            if t >= self.duration_s {
                self.counters.elapsed_s = t;
                return Outcome::Completed;
            }
            let cycle = self.counters.cycles;
            let _span = tracing::debug_span!("cycle", cycle).entered();
            if stop.load(Ordering::Relaxed) {
                self.counters.elapsed_s = t;
                return Outcome::Stopped(StopReason::Interrupted);
            }

            let read = bus.read_counts_sampled(&|| clock.now());
            // A read that stalled may have brought the serial timeout within reach too.
            if let Some(reason) = self.command_gap(last_command, clock.now()) {
                return self.stop(t, reason);
            }
            let setpoint = match self.source.setpoint(t) {
                Ok(s) => s,
                Err(reason) => return self.stop(t, reason),
            };
            let mut row = TelemetryRow {
                time_s: t,
                cycle,
                setpoint_mm: setpoint.length.map(|s| s + retracted),
                ..TelemetryRow::default()
            };

            let mut failure: Option<BusError> = None;
            match read {
                Ok(sampled) => {
                    let strokes = self.plant.strokes_from_counts(&sampled.counts);
                    let lengths = strokes.map(|s| s + retracted);
                    measured = Some(lengths);
                    if let Err(source) = self.plant.geometry.check_strokes(&strokes) {
                        row.measured_mm = lengths;
                        row.duty = last.duty;
                        if let Some(e) = self.log(telemetry, &mut row, bus) {
                            tracing::error!(error = %e, "logging the last cycle failed");
                        }
                        return self
                            .stop(t, StopReason::MeasurementOutOfStroke { time_s: t, source });
                    }
                    let dt = last_update.map_or(self.plant.period_s, |at| {
                        now.saturating_sub(at).as_secs_f64().max(1e-6)
                    });
                    last_update = Some(now);
                    controller.observe_reads(
                        &sampled.at.map(|at| at.saturating_sub(now)),
                        &sampled.spread,
                    );
                    match controller.update(&setpoint, &strokes, dt) {
                        Ok(command) => {
                            match bus.write_ramped_duties(&command.duty, &command.duty_accel) {
                                Ok(()) => {
                                    last = command;
                                    let acked = clock.now();
                                    last_command = Some(acked);
                                    controller.observe_latency(acked.saturating_sub(now));
                                }
                                Err(e) => failure = Some(e),
                            }
                        }
                        Err(e) => return self.stop(t, StopReason::Control(e)),
                    }
                    self.estimate = self.estimate_pose(&strokes);
                    if self.estimate.is_none() {
                        self.counters.pose_estimate_failures += 1;
                    }
                    row.pose = self.estimate;
                }
                Err(e) => failure = Some(e),
            }
            // Before any successful read there is no measurement to show: NaN, never a guess.
            row.measured_mm = measured.unwrap_or([f64::NAN; LEGS]);
            // A failed cycle holds the last command: the controllers keep the last duty.
            row.effective_v = last.effective_v;
            row.applied_v = last.applied_v;
            row.duty = last.duty;
            row.failed = failure.is_some();
            if let Some(reason) = self.log(telemetry, &mut row, bus) {
                return self.stop(t, reason);
            }
            match failure {
                Some(e) => {
                    self.counters.failed_cycles += 1;
                    failed_streak += 1;
                    tracing::warn!(error = %e, streak = failed_streak, "cycle failed");
                    if failed_streak >= self.max_failed {
                        return self.stop(
                            t,
                            StopReason::FailedCycles {
                                count: failed_streak,
                                last: e,
                            },
                        );
                    }
                }
                None => failed_streak = 0,
            }

            let worked = clock.now();
            let cycle_s = worked.saturating_sub(now).as_secs_f64();
            self.counters.max_cycle_s = self.counters.max_cycle_s.max(cycle_s);
            self.counters.total_cycle_s += cycle_s;
            next += period;
            if worked > next {
                // The next cycle starts at once and the period grid is laid afresh from it:
                // one slow cycle costs one missed deadline, not a burst of late catch-up
                // cycles, and a loop whose cycle outgrows its period runs at the rate its
                // cycle allows instead of skipping to the next boundary (half the rate for a
                // cycle just over a period).
                next = worked;
                self.counters.missed_deadlines += 1;
                tracing::warn!("cycle overran its period");
            }
            observer.cycle(&row, cycle_s, &self.counters);
            // An overrun alone is weather: the law gets the measured time and the command-gap
            // rule guards the serial timeout. What threatens control is a loop that keeps
            // running at under half its rate, so only cycles longer than two periods count
            // towards the streak that stops the run.
            if cycle_s > 2.0 * self.plant.period_s {
                slow_streak += 1;
                if slow_streak >= self.max_missed {
                    return self.stop(t, StopReason::MissedDeadlines { count: slow_streak });
                }
            } else {
                slow_streak = 0;
            }
            clock.sleep_until(next);
        }
    }

    /// The stop reason when more than the allowed gap has passed since the last command.
    fn command_gap(&self, last_command: Option<Duration>, now: Duration) -> Option<StopReason> {
        let gap_s = now.saturating_sub(last_command?).as_secs_f64();
        (gap_s > self.max_command_gap_s).then_some(StopReason::CommandGap {
            gap_ms: gap_s * 1e3,
            limit_ms: self.max_command_gap_s * 1e3,
        })
    }

    fn stop(&mut self, t: f64, reason: StopReason) -> Outcome {
        self.counters.elapsed_s = t.max(self.counters.elapsed_s);
        Outcome::Stopped(reason)
    }

    /// Writes the row and keeps it for the summary; a write failure becomes a stop reason.
    fn log<B: CyclicBus + ?Sized, W: io::Write>(
        &mut self,
        telemetry: &mut TelemetryWriter<W>,
        row: &mut TelemetryRow,
        bus: &B,
    ) -> Option<StopReason> {
        row.retries = bus.retries().saturating_sub(self.retries_at_start);
        self.counters.cycles += 1;
        if self.history.len() < self.history.capacity() {
            self.history.push(*row);
        }
        telemetry.write_row(row).err().map(StopReason::Telemetry)
    }

    /// FK warm-started from the previous estimate (or home after a refusal).
    fn estimate_pose(&self, strokes: &PerLeg) -> Option<Pose> {
        let start = self
            .estimate
            .unwrap_or_else(|| self.plant.geometry.home_pose());
        match self
            .plant
            .geometry
            .forward_with(strokes, &start, &self.fk_options)
        {
            Ok(solution) => Some(solution.pose),
            Err(e) => {
                // Counted by the caller and reported in the summary.
                tracing::debug!(error = %e, "pose estimate refused");
                None
            }
        }
    }
}
