//! The control loop (docs/architecture.md, "One control cycle") with the safety rules and the
//! start-up of the same document: a [`Runner`] built once over a bus, a clock and a telemetry
//! writer runs a trajectory or any [`SetpointSource`]; each cycle reads, controls, writes and
//! records (`cycle.rs`), the [`Scheduler`](crate::run::Scheduler) times it and the
//! [`SafetyMonitor`] stops it.
//!
//! Generic over the [`LegBus`] and the [`Clock`], so the same loop drives real controllers on
//! wall time and the bench's in-memory bus on virtual time. The cycle allocates nothing: the
//! history used for the summary is reserved before the first cycle. One unit on the cycle: the
//! legs' strokes (mm from the retracted end), as the IK, the calibration (eq. 8) and the FK give
//! them; the telemetry adds the retracted length once, to log joint-to-joint lengths.

use std::io;
use std::sync::atomic::AtomicBool;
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
use crate::pose::{PerLeg, LEGS};
use crate::run::bus::{BoardSetup, BusError, HardwareLifecycle, LegBus};
use crate::run::clock::Clock;
use crate::run::cycle::Cycle;
use crate::run::observer::{CycleObserver, NoObserver};
use crate::run::options::{RunError, RunOptions};
use crate::run::report::{Outcome, RunCounters, RunReport};
use crate::run::safety::{check_reachable, SafetyMonitor, StopReason};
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

/// Where each cycle's setpoint comes from: a trajectory known before the run ([`Runner::run`]) or a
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

/// A piece of a [`RunnerBuilder`] not given yet.
#[derive(Debug, Clone, Copy, Default)]
pub struct Unset;

/// The stop flag of a runner built without one: never raised.
static NEVER_STOP: AtomicBool = AtomicBool::new(false);

/// The control loop over one bus, clock and telemetry writer, ready to run once.
///
/// Built with [`Runner::builder`]; [`Runner::run`] runs a trajectory, [`Runner::run_source`]
/// any [`SetpointSource`] (`follow` runs its stream through it).
pub struct Runner<'a, B: ?Sized, C: ?Sized, W: io::Write> {
    config: &'a Config,
    plant: PlatformModel,
    bus: &'a mut B,
    clock: &'a mut C,
    telemetry: &'a mut TelemetryWriter<W>,
    stop: &'a AtomicBool,
    observer: Option<&'a mut dyn CycleObserver>,
    on_start: Option<Box<dyn FnOnce() + 'a>>,
}

/// The pieces of a [`Runner`]: the bus, the clock and the telemetry writer are required
/// (`build` exists once all three are given), the stop flag, the observer and the start hook
/// are optional.
pub struct RunnerBuilder<'a, B, C, T> {
    config: &'a Config,
    bus: B,
    clock: C,
    telemetry: T,
    stop: &'a AtomicBool,
    observer: Option<&'a mut dyn CycleObserver>,
    on_start: Option<Box<dyn FnOnce() + 'a>>,
}

// The writer type is a placeholder: the builder's own types come from what it is given.
impl<'a> Runner<'a, Unset, Unset, io::Sink> {
    /// A builder for a runner of `config`'s platform.
    pub fn builder(config: &'a Config) -> RunnerBuilder<'a, Unset, Unset, Unset> {
        RunnerBuilder {
            config,
            bus: Unset,
            clock: Unset,
            telemetry: Unset,
            stop: &NEVER_STOP,
            observer: None,
            on_start: None,
        }
    }
}

impl<'a, B, C, T> RunnerBuilder<'a, B, C, T> {
    /// The legs' bus.
    pub fn bus<B2: LegBus + ?Sized>(self, bus: &'a mut B2) -> RunnerBuilder<'a, &'a mut B2, C, T> {
        RunnerBuilder {
            config: self.config,
            bus,
            clock: self.clock,
            telemetry: self.telemetry,
            stop: self.stop,
            observer: self.observer,
            on_start: self.on_start,
        }
    }

    /// The clock the loop reads and sleeps on (the bus's own, on virtual time).
    pub fn clock<C2: Clock + ?Sized>(
        self,
        clock: &'a mut C2,
    ) -> RunnerBuilder<'a, B, &'a mut C2, T> {
        RunnerBuilder {
            config: self.config,
            bus: self.bus,
            clock,
            telemetry: self.telemetry,
            stop: self.stop,
            observer: self.observer,
            on_start: self.on_start,
        }
    }

    /// Where one telemetry row per cycle goes.
    pub fn telemetry<W: io::Write>(
        self,
        telemetry: &'a mut TelemetryWriter<W>,
    ) -> RunnerBuilder<'a, B, C, &'a mut TelemetryWriter<W>> {
        RunnerBuilder {
            config: self.config,
            bus: self.bus,
            clock: self.clock,
            telemetry,
            stop: self.stop,
            observer: self.observer,
            on_start: self.on_start,
        }
    }

    /// A flag polled once per cycle: raised (Ctrl-C), it stops the run.
    pub fn stop_flag(mut self, stop: &'a AtomicBool) -> Self {
        self.stop = stop;
        self
    }

    /// Hands every cycle to `observer` (the live dashboard).
    pub fn observer(mut self, observer: &'a mut dyn CycleObserver) -> Self {
        self.observer = Some(observer);
        self
    }

    /// Runs `hook` once, after start-up and before the first cycle.
    pub fn on_start(mut self, hook: impl FnOnce() + 'a) -> Self {
        self.on_start = Some(Box::new(hook));
        self
    }
}

impl<'a, B, C, W> RunnerBuilder<'a, &'a mut B, &'a mut C, &'a mut TelemetryWriter<W>>
where
    B: LegBus + ?Sized,
    C: Clock + ?Sized,
    W: io::Write,
{
    /// The runner, with the platform model derived from the config once.
    pub fn build(self) -> Result<Runner<'a, B, C, W>, RunError> {
        Ok(Runner {
            plant: PlatformModel::from_config(self.config)?,
            config: self.config,
            bus: self.bus,
            clock: self.clock,
            telemetry: self.telemetry,
            stop: self.stop,
            observer: self.observer,
            on_start: self.on_start,
        })
    }
}

impl<B, C, W> Runner<'_, B, C, W>
where
    B: LegBus + ?Sized,
    C: Clock + ?Sized,
    W: io::Write,
{
    /// The config the runner was built for.
    pub fn config(&self) -> &Config {
        self.config
    }

    /// Runs `trajectory`, writing one telemetry row per cycle, and sums it up.
    ///
    /// Before any motion: checks the whole trajectory is reachable, arms the serial timeout,
    /// and (unless `options.homed`) sets the encoders to the home pose's counts. Then cycles
    /// until `options.duration_s` or a safety stop; every exit after start-up sends duty 0 to
    /// every channel and flushes the telemetry.
    pub fn run(
        self,
        trajectory: &dyn Trajectory,
        options: &RunOptions,
    ) -> Result<RunReport, RunError> {
        // A trajectory run is bounded: its summary keeps every row.
        if !options.duration_s.is_finite() {
            return Err(RunError::InvalidOption {
                name: "duration_s",
                value: options.duration_s,
            });
        }
        check_duration(options)?;
        let plant = self.plant.clone();
        check_reachable(
            &plant.geometry,
            trajectory,
            options.duration_s,
            plant.period_s,
        )?;
        // One row per cycle for the summary: duration × rate, plus the cycle at the boundary.
        let history_rows = (options.duration_s / plant.period_s).ceil() as usize + 2;
        let mut source = TrajectorySource::new(trajectory, &plant.geometry);
        let ran = self.run_source(&mut source, options, history_rows)?;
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

    /// The loop of [`Runner::run`] over any [`SetpointSource`]: start-up, cycles until
    /// `options.duration_s` (may be infinite) or a safety stop, duty 0 and a telemetry flush
    /// on every exit after start-up. Keeps the first `history_rows` rows (reserved before the
    /// first cycle, so the cycle allocates nothing).
    pub fn run_source(
        self,
        source: &mut dyn SetpointSource,
        options: &RunOptions,
        history_rows: usize,
    ) -> Result<LoopResult, RunError> {
        check_duration(options)?;
        let Self {
            config,
            plant,
            bus,
            clock,
            telemetry,
            stop,
            observer,
            on_start,
        } = self;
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
        if let Some(hook) = on_start {
            hook();
        }

        let mut unobserved = NoObserver;
        let observer: &mut dyn CycleObserver = match observer {
            Some(o) => o,
            None => &mut unobserved,
        };
        let mut cycle = Cycle {
            retracted: plant.geometry.retracted_length_mm(),
            estimate: Some(plant.geometry.home_pose()),
            plant: &plant,
            source,
            duration_s: options.duration_s,
            safety: SafetyMonitor::new(config),
            fk_options: FkOptions {
                max_iterations: ESTIMATE_MAX_ITERATIONS,
                tolerance_mm: ESTIMATE_TOLERANCE_MM,
            },
            history: Vec::with_capacity(history_rows),
            counters: RunCounters::default(),
            retries_at_start: 0,
            measured: None,
            last: LegCommand::default(),
            last_update: None,
            bus: &mut *bus,
            clock,
            telemetry: &mut *telemetry,
            stop,
            observer,
            controller: &mut controller,
        };
        let outcome = cycle.run();
        let (mut counters, history, retries_at_start) =
            (cycle.counters, cycle.history, cycle.retries_at_start);
        let stop_failure = bus.stop_all().err();
        if let Some(e) = &stop_failure {
            tracing::error!(error = %e, "sending duty 0 at the end of the run failed");
        }
        let flush_failure = telemetry.flush().err();
        if let Some(e) = &flush_failure {
            tracing::error!(error = %e, "flushing telemetry failed");
        }
        counters.retries = bus.retries().saturating_sub(retries_at_start);
        match &outcome {
            Outcome::Completed => tracing::info!(cycles = counters.cycles, "run completed"),
            Outcome::Stopped(reason) => tracing::error!(%reason, "run stopped"),
        }
        Ok(LoopResult {
            end: LoopEnd {
                outcome,
                boards,
                counters,
                stop_failure,
                flush_failure,
            },
            history,
        })
    }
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
