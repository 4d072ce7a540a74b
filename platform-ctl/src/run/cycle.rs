//! One control cycle of the loop (docs/architecture.md, "One control cycle"): read, control,
//! write and record, timed by the [`Scheduler`] and checked by the [`SafetyMonitor`].

use std::io;
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::control::{LegCommand, LegLaw, LegSetpoint};
use crate::kinematics::FkOptions;
use crate::pose::{PerLeg, Pose, LEGS};
use crate::run::bus::{BusError, CyclicBus, SampledCounts};
use crate::run::clock::Clock;
use crate::run::observer::CycleObserver;
use crate::run::report::{Outcome, RunCounters};
use crate::run::runner::{PlatformModel, SetpointSource};
use crate::run::safety::{SafetyMonitor, StopReason};
use crate::run::scheduler::Scheduler;
use crate::run::telemetry::{TelemetryRow, TelemetryWriter};

/// When a cycle started: the clock's reading and its time from the start of the loop, s.
#[derive(Debug, Clone, Copy)]
struct Tick {
    now: Duration,
    t: f64,
}

/// The loop's pieces and the state carried from cycle to cycle.
pub(super) struct Cycle<'c, B: ?Sized, C: ?Sized, W: io::Write> {
    pub(super) bus: &'c mut B,
    pub(super) clock: &'c mut C,
    pub(super) telemetry: &'c mut TelemetryWriter<W>,
    pub(super) stop: &'c AtomicBool,
    pub(super) observer: &'c mut dyn CycleObserver,
    pub(super) controller: &'c mut LegLaw,
    pub(super) plant: &'c PlatformModel,
    pub(super) source: &'c mut dyn SetpointSource,
    pub(super) duration_s: f64,
    pub(super) safety: SafetyMonitor,
    pub(super) fk_options: FkOptions,
    /// Retracted leg length, mm: telemetry logs joint-to-joint lengths.
    pub(super) retracted: f64,
    pub(super) history: Vec<TelemetryRow>,
    pub(super) counters: RunCounters,
    pub(super) retries_at_start: u64,
    pub(super) estimate: Option<Pose>,
    /// The last measured lengths; before any successful read there are none.
    pub(super) measured: Option<PerLeg>,
    /// The last command the boards acknowledged: a failed cycle holds it.
    pub(super) last: LegCommand,
    /// When the control law last ran: a late cycle hands the law the time that really passed.
    pub(super) last_update: Option<Duration>,
}

impl<B, C, W> Cycle<'_, B, C, W>
where
    B: CyclicBus + ?Sized,
    C: Clock + ?Sized,
    W: io::Write,
{
    /// Cycles until the duration ran or a rule stops the loop.
    pub(super) fn run(&mut self) -> Outcome {
        let start = self.clock.now();
        self.retries_at_start = self.bus.retries();
        let mut scheduler = Scheduler::new(self.plant.period_s, start);
        loop {
            let now = self.clock.now();
            let tick = Tick {
                now,
                t: scheduler.elapsed_s(now),
            };
            if let ControlFlow::Break(outcome) = self.cycle(tick, &mut scheduler) {
                return outcome;
            }
        }
    }

    /// One cycle: read → control → write → record, then its timing and the sleep.
    fn cycle(&mut self, tick: Tick, scheduler: &mut Scheduler) -> ControlFlow<Outcome> {
        self.may_go_on(tick)?;
        let _span = tracing::debug_span!("cycle", cycle = self.counters.cycles).entered();
        let (mut row, failure) = self.read_control_write(tick)?;
        self.record(tick, &mut row, failure)?;

        let timing = scheduler.end_cycle(tick.now, self.clock.now());
        self.counters.max_cycle_s = self.counters.max_cycle_s.max(timing.cycle_s);
        self.counters.total_cycle_s += timing.cycle_s;
        if timing.overran {
            self.counters.missed_deadlines += 1;
            tracing::warn!("cycle overran its period");
        }
        self.observer.cycle(&row, timing.cycle_s, &self.counters);
        if let Some(reason) = self.safety.cycle_time(timing.cycle_s) {
            return ControlFlow::Break(self.stop(tick.t, reason));
        }
        self.clock.sleep_until(scheduler.next_start());
        ControlFlow::Continue(())
    }

    /// Whether the loop goes on into a cycle at `tick`: not past the command gap, the
    /// duration or a raised stop flag.
    fn may_go_on(&mut self, tick: Tick) -> ControlFlow<Outcome> {
        // First: a run whose loop was held up past the limit (for whatever reason) stops
        // under the safety rules, even when its time is up meanwhile.
        if let Some(reason) = self.safety.command_gap(tick.now) {
            return ControlFlow::Break(self.stop(tick.t, reason));
        }
        if tick.t >= self.duration_s {
            self.counters.elapsed_s = tick.t;
            return ControlFlow::Break(Outcome::Completed);
        }
        if self.stop.load(Ordering::Relaxed) {
            self.counters.elapsed_s = tick.t;
            return ControlFlow::Break(Outcome::Stopped(StopReason::Interrupted));
        }
        ControlFlow::Continue(())
    }

    /// Reads the encoders, takes the setpoint, and on a good read runs the law and writes its
    /// command: the cycle's row so far and the bus failure of the cycle, if any.
    fn read_control_write(
        &mut self,
        tick: Tick,
    ) -> ControlFlow<Outcome, (TelemetryRow, Option<BusError>)> {
        let clock = &*self.clock;
        let read = self.bus.read_counts_sampled(&|| clock.now());
        // A read that stalled may have brought the serial timeout within reach too.
        if let Some(reason) = self.safety.command_gap(self.clock.now()) {
            return ControlFlow::Break(self.stop(tick.t, reason));
        }
        let setpoint = match self.source.setpoint(tick.t) {
            Ok(s) => s,
            Err(reason) => return ControlFlow::Break(self.stop(tick.t, reason)),
        };
        let mut row = TelemetryRow {
            time_s: tick.t,
            cycle: self.counters.cycles,
            setpoint_mm: setpoint.length.map(|s| s + self.retracted),
            ..TelemetryRow::default()
        };
        let failure = match read {
            Ok(sampled) => self.control_and_write(tick, &sampled, &setpoint, &mut row)?,
            Err(e) => Some(e),
        };
        ControlFlow::Continue((row, failure))
    }

    /// The law on a good read, its command written, and the pose estimate: the write's
    /// failure, if any.
    fn control_and_write(
        &mut self,
        tick: Tick,
        sampled: &SampledCounts,
        setpoint: &LegSetpoint,
        row: &mut TelemetryRow,
    ) -> ControlFlow<Outcome, Option<BusError>> {
        let Tick { now, t } = tick;
        let strokes = self.plant.strokes_from_counts(&sampled.counts);
        let lengths = strokes.map(|s| s + self.retracted);
        self.measured = Some(lengths);
        if let Err(source) = self.plant.geometry.check_strokes(&strokes) {
            row.measured_mm = lengths;
            row.duty = self.last.duty;
            if let Some(e) = self.log(row) {
                tracing::error!(error = %e, "logging the last cycle failed");
            }
            return ControlFlow::Break(
                self.stop(t, StopReason::MeasurementOutOfStroke { time_s: t, source }),
            );
        }
        let dt = self.last_update.map_or(self.plant.period_s, |at| {
            now.saturating_sub(at).as_secs_f64().max(1e-6)
        });
        self.last_update = Some(now);
        self.controller.observe_reads(
            &sampled.at.map(|at| at.saturating_sub(now)),
            &sampled.spread,
        );
        let command = match self.controller.update(setpoint, &strokes, dt) {
            Ok(command) => command,
            Err(e) => return ControlFlow::Break(self.stop(t, StopReason::Control(e))),
        };
        let failure = self.write(command, now);
        self.estimate = self.estimate_pose(&strokes);
        if self.estimate.is_none() {
            self.counters.pose_estimate_failures += 1;
        }
        row.pose = self.estimate;
        ControlFlow::Continue(failure)
    }

    /// Writes `command`; once acknowledged it is the one held and the command gap restarts.
    fn write(&mut self, command: LegCommand, began: Duration) -> Option<BusError> {
        match self
            .bus
            .write_ramped_duties(&command.duty, &command.duty_accel)
        {
            Ok(()) => {
                self.last = command;
                let acked = self.clock.now();
                self.safety.command_acknowledged(acked);
                self.controller.observe_latency(acked.saturating_sub(began));
                None
            }
            Err(e) => Some(e),
        }
    }

    /// Completes the row with what the legs were last told, writes it, and counts a failed
    /// cycle towards its streak.
    fn record(
        &mut self,
        tick: Tick,
        row: &mut TelemetryRow,
        failure: Option<BusError>,
    ) -> ControlFlow<Outcome> {
        // Before any successful read there is no measurement to show: NaN, never a guess.
        row.measured_mm = self.measured.unwrap_or([f64::NAN; LEGS]);
        // A failed cycle holds the last command: the controllers keep the last duty.
        row.effective_v = self.last.effective_v;
        row.applied_v = self.last.applied_v;
        row.duty = self.last.duty;
        row.failed = failure.is_some();
        if let Some(reason) = self.log(row) {
            return ControlFlow::Break(self.stop(tick.t, reason));
        }
        if failure.is_some() {
            self.counters.failed_cycles += 1;
        }
        match self.safety.cycle_failed(failure) {
            Some(reason) => ControlFlow::Break(self.stop(tick.t, reason)),
            None => ControlFlow::Continue(()),
        }
    }

    fn stop(&mut self, t: f64, reason: StopReason) -> Outcome {
        self.counters.elapsed_s = t.max(self.counters.elapsed_s);
        Outcome::Stopped(reason)
    }

    /// Writes the row and keeps it for the summary; a write failure becomes a stop reason.
    fn log(&mut self, row: &mut TelemetryRow) -> Option<StopReason> {
        row.retries = self.bus.retries().saturating_sub(self.retries_at_start);
        self.counters.cycles += 1;
        if self.history.len() < self.history.capacity() {
            self.history.push(*row);
        }
        self.telemetry
            .write_row(row)
            .err()
            .map(StopReason::Telemetry)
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
