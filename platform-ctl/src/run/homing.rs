//! Homing (docs/architecture.md, "Start-up and homing"): drive every leg slowly to its retracted end stop, detect the stall from
//! the encoders, set the counts from the calibration for stroke 0, then move to the home pose.

use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use thiserror::Error;

use crate::config::Config;
use crate::kinematics::FkError;
use crate::motion::{LegLimits, PlannedMove, TrajectoryError};
use crate::pose::{Pose, LEGS};
use crate::run::bus::{count_delta, BoardSetup, BusError, CyclicBus, LegBus};
use crate::run::clock::Clock;
use crate::run::observer::CycleObserver;
use crate::run::telemetry::TelemetryWriter;
use crate::run::{PlatformModel, RunError, RunOptions, RunReport, Runner};
use platform_model::volts_to_duty;

/// How homing seeks the end stops and returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HomingOptions {
    /// Voltage driving the legs in, V: negative, beyond the dead zone's negative edge (eq. 14)
    /// so the legs do move, small so they meet the stop slowly.
    pub seek_v: f64,
    /// Consecutive cycles without count change that mean a leg has stalled.
    pub stall_cycles: u32,
    /// Largest count change per cycle still taken as standing (encoder jitter).
    pub stall_counts: i64,
    /// Give up seeking after this long, s.
    pub seek_timeout_s: f64,
    /// Leg limits of the move back to the home pose.
    pub limits: LegLimits,
    /// Time held at the home pose after the move, s.
    pub settle_s: f64,
}

impl HomingOptions {
    /// Defaults for `config`: 1 V past the negative dead-zone edge, 20 still cycles, and a move
    /// home at 20 mm/s and 100 mm/s² (assumed: a third of the legs' speed at 12 V).
    pub fn for_config(config: &Config) -> Self {
        Self {
            seek_v: config.actuator.dead_zone_low_v - 1.0,
            stall_cycles: 20,
            stall_counts: 2,
            seek_timeout_s: 30.0,
            limits: LegLimits {
                max_speed: 20.0,
                max_acceleration: 100.0,
            },
            settle_s: 1.0,
        }
    }
}

/// Why homing failed; the motors were sent duty 0.
#[derive(Debug, Error)]
pub enum HomingError {
    /// The seek voltage does not drive the legs in past the dead zone.
    #[error("seek voltage {seek_v} V is not below the dead zone edge {edge_v} V")]
    SeekVoltage {
        /// Voltage asked.
        seek_v: f64,
        /// The dead zone's negative edge.
        edge_v: f64,
    },
    /// Some leg did not stall in time.
    #[error("leg {leg} did not reach its end stop within {timeout_s} s")]
    Timeout {
        /// First leg (1-based) still moving.
        leg: usize,
        /// The limit, s.
        timeout_s: f64,
    },
    /// The operator stopped homing.
    #[error("interrupted")]
    Interrupted,
    /// A bus operation failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The calibration cannot express stroke 0.
    #[error("calibration: {0}")]
    Calibration(String),
    /// The retracted pose could not be found.
    #[error("retracted pose: {0}")]
    Kinematics(#[from] FkError),
    /// The move home could not be planned.
    #[error("planning the move home: {0}")]
    Plan(#[from] TrajectoryError),
    /// The move home could not start.
    #[error("move home: {0}")]
    Run(#[from] RunError),
    /// `cause` ended homing after the legs had moved; the motors were sent duty 0, and
    /// `stop_failure` says if that was not acknowledged.
    #[error("{cause}")]
    AfterMotion {
        /// What ended it.
        cause: Box<HomingError>,
        /// Set when the duty 0 sent after it failed too.
        stop_failure: Option<BusError>,
    },
}

/// What callers of homing branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum HomingErrorKind {
    /// A setting or the config is unusable.
    Invalid,
    /// The end stops were not found in time.
    Timeout,
    /// The operator stopped.
    Interrupted,
    /// The bus failed.
    Bus,
    /// The move home failed.
    Move,
}

impl HomingError {
    /// The category of this error.
    pub fn kind(&self) -> HomingErrorKind {
        match self {
            Self::SeekVoltage { .. } | Self::Calibration(_) => HomingErrorKind::Invalid,
            Self::Timeout { .. } => HomingErrorKind::Timeout,
            Self::Interrupted => HomingErrorKind::Interrupted,
            Self::Bus(_) => HomingErrorKind::Bus,
            Self::Kinematics(_) | Self::Plan(_) | Self::Run(_) => HomingErrorKind::Move,
            Self::AfterMotion { cause, .. } => cause.kind(),
        }
    }

    /// Whether the legs had moved when homing ended (exit status 3 or 4, not 1).
    pub fn after_motion(&self) -> bool {
        matches!(self, Self::AfterMotion { .. })
    }
}

/// Result of a homing that found the end stops.
#[derive(Debug)]
pub struct HomingReport {
    /// What start-up found on each controller before the seek, and set.
    pub boards: Vec<BoardSetup>,
    /// Cycles spent seeking the end stops.
    pub seek_cycles: u64,
    /// Counts written to the encoders at the stops.
    pub stop_counts: [i32; LEGS],
    /// The pose at the stops, by FK.
    pub retracted_pose: Pose,
    /// The move from there to home (check its outcome).
    pub move_home: RunReport,
}

/// Where a homing's move home is recorded, and what stops it.
pub struct Recording<'a, W: io::Write> {
    /// The move's telemetry.
    pub telemetry: &'a mut TelemetryWriter<W>,
    /// Set by a stop signal: the homing stops at its next cycle.
    pub stop: &'a AtomicBool,
    /// Handed each cycle of the move home (the seek is not shown).
    pub observer: &'a mut dyn CycleObserver,
}

/// Seeks the retracted end stops, sets the encoders, then runs a planned move to home,
/// recorded as `recording` says.
pub fn home_observed<B, C, W>(
    config: &Config,
    bus: &mut B,
    clock: &mut C,
    options: &HomingOptions,
    recording: Recording<'_, W>,
) -> Result<HomingReport, HomingError>
where
    B: LegBus + ?Sized,
    C: Clock + ?Sized,
    W: io::Write,
{
    let edge_v = config.actuator.dead_zone_low_v;
    if !(options.seek_v.is_finite() && options.seek_v < edge_v) {
        return Err(HomingError::SeekVoltage {
            seek_v: options.seek_v,
            edge_v,
        });
    }
    let Recording {
        telemetry,
        stop,
        observer,
    } = recording;
    let plant = PlatformModel::from_config(config)?;
    let stop_counts = stop_counts(&plant)?;
    // The seek drives with cmd 34 too: its ramp must not be whatever the NVM holds.
    let boards = bus.set_up_boards(config.control.duty_accel)?;
    bus.arm_serial_timeout(Duration::from_millis(config.safety.serial_timeout_ms))?;
    // From the seek's first duty on, every way out stops the motors and says the legs moved.
    let after_motion = |bus: &mut B, cause: HomingError| {
        let stop_failure = bus.stop_all().err();
        if let Some(stop_err) = &stop_failure {
            tracing::error!(error = %stop_err, "stopping after a failed homing failed too");
        }
        HomingError::AfterMotion {
            cause: Box::new(cause),
            stop_failure,
        }
    };
    let seek_cycles =
        seek(config, bus, clock, options, &plant, stop).map_err(|e| after_motion(bus, e))?;
    let (retracted_pose, plan) =
        set_stops_and_plan(bus, &plant, options, &stop_counts).map_err(|e| after_motion(bus, e))?;
    let mut run_options =
        RunOptions::with_config_gains(config, plan.move_duration() + options.settle_s)
            .map_err(|e| after_motion(bus, e.into()))?;
    run_options.homed = true;
    let move_home = Runner::builder(config)
        .bus(&mut *bus)
        .clock(clock)
        .telemetry(telemetry)
        .stop_flag(stop)
        .observer(observer)
        .build()
        .and_then(|runner| runner.run(&plan, &run_options))
        .map_err(|e| after_motion(bus, e.into()))?;
    Ok(HomingReport {
        boards,
        seek_cycles,
        stop_counts,
        retracted_pose,
        move_home,
    })
}

/// At the stops: duty 0, the encoders set to the stops' counts, and the move home planned
/// from the pose they then read.
fn set_stops_and_plan<B: LegBus + ?Sized>(
    bus: &mut B,
    plant: &PlatformModel,
    options: &HomingOptions,
    stop_counts: &[i32; LEGS],
) -> Result<(Pose, PlannedMove), HomingError> {
    bus.stop_all()?;
    bus.set_counts(stop_counts)?;
    let counts = bus.read_counts()?;
    let strokes = plant.strokes_from_counts(&counts);
    let retracted_pose = plant
        .geometry
        .forward(&strokes, &plant.geometry.home_pose())?
        .pose;
    tracing::info!(?retracted_pose, "end stops found, moving home");
    let geometry = &plant.geometry;
    let plan = PlannedMove::plan(
        retracted_pose,
        geometry.home_pose(),
        0.0,
        options.limits,
        &|p: &Pose| geometry.strokes(p),
    )?;
    Ok((retracted_pose, plan))
}

/// The count for stroke 0 on every leg; a count whose stroke rounds below 0 would read as out
/// of stroke, so it is moved one count into the stroke.
fn stop_counts(plant: &PlatformModel) -> Result<[i32; LEGS], HomingError> {
    let cal = plant.calibration;
    let mut count = cal
        .count_for(0.0)
        .map_err(|e| HomingError::Calibration(e.to_string()))?;
    if cal.stroke_mm(i64::from(count)) < 0.0 {
        count = if cal.mm_per_count > 0.0 {
            count.saturating_add(1)
        } else {
            count.saturating_sub(1)
        };
    }
    Ok([count; LEGS])
}

/// Drives the moving legs in until every one has stood still for `stall_cycles`.
fn seek<B, C>(
    config: &Config,
    bus: &mut B,
    clock: &mut C,
    options: &HomingOptions,
    plant: &PlatformModel,
    stop: &AtomicBool,
) -> Result<u64, HomingError>
where
    B: CyclicBus + ?Sized,
    C: Clock + ?Sized,
{
    let seek_duty = volts_to_duty(options.seek_v, config.actuator.supply_v);
    let period = Duration::from_secs_f64(plant.period_s);
    let start = clock.now();
    let mut previous: Option<[i32; LEGS]> = None;
    let mut still = [0_u32; LEGS];
    let mut failed_streak = 0_u32;
    let mut k: u32 = 0;
    loop {
        if stop.load(Ordering::Relaxed) {
            return Err(HomingError::Interrupted);
        }
        let t = clock.now().saturating_sub(start).as_secs_f64();
        let stalled = still.map(|s| s >= options.stall_cycles);
        if stalled.iter().all(|&s| s) {
            return Ok(u64::from(k));
        }
        if t > options.seek_timeout_s {
            let leg = stalled.iter().position(|s| !s).map_or(1, |i| i + 1);
            return Err(HomingError::Timeout {
                leg,
                timeout_s: options.seek_timeout_s,
            });
        }
        let cycle = bus.read_counts().and_then(|counts| {
            if let Some(prev) = previous {
                for i in 0..LEGS {
                    let moved = count_delta(prev[i], counts[i]).abs();
                    still[i] = if moved <= options.stall_counts {
                        still[i] + 1
                    } else {
                        0
                    };
                }
            }
            previous = Some(counts);
            let duties: [i16; LEGS] =
                std::array::from_fn(|i| if stalled[i] { 0 } else { seek_duty });
            bus.write_duties(&duties)
        });
        match cycle {
            Ok(()) => failed_streak = 0,
            Err(e) => {
                failed_streak += 1;
                tracing::warn!(error = %e, streak = failed_streak, "homing cycle failed");
                if failed_streak >= config.safety.max_failed_cycles {
                    return Err(e.into());
                }
            }
        }
        k += 1;
        clock.sleep_until(start + period * k);
    }
}
