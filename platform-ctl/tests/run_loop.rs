//! The control loop against a fake six-leg bus on virtual time: safety stops, start-up,
//! telemetry, and a closed-loop step.

use std::io::Cursor;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use platform_ctl::motion::Step;
use platform_ctl::run::bus::{BoardSetup, BusOp, SampledCounts};
use platform_ctl::run::telemetry::read_all;
use platform_ctl::run::NoObserver;
use platform_ctl::{
    BusError, Config, Outcome, Pose, RunError, RunOptions, Runner, StopKind, StopReason,
    TelemetryWriter, LEGS,
};

use roboclaw_driver::VirtualTime;

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

fn config() -> Config {
    Config::load(SHIPPED).expect("shipped config loads")
}

/// A six-leg bus with a simple plant: each leg's speed follows eq. 9's first-order part
/// (a = 12.79, k2 = 74.75) driven by the applied voltage less the eq. 14 dead zone.
struct FakeBus {
    /// The loop's and the bus's one time; every transaction costs `read_cost`.
    clock: VirtualTime,
    stroke_mm: [f64; LEGS],
    speed: [f64; LEGS],
    duty: [i16; LEGS],
    mm_per_count: f64,
    offset_mm: f64,
    last_step: Duration,
    reads: u32,
    /// Reads with these indices fail.
    fail_reads: Vec<std::ops::Range<u32>>,
    /// Raise this flag at this read.
    interrupt_at: Option<(u32, Rc<AtomicBool>)>,
    /// Each read costs this much time.
    read_cost: Duration,
    /// This read (by index) costs this much more.
    slow_read: Option<(u32, Duration)>,
    /// Encoder offset added to the counts (what the encoder was set to minus the true count).
    count_offset: [i64; LEGS],
    writes: Vec<[i16; LEGS]>,
    set_counts_calls: Vec<([i32; LEGS], u32)>,
    armed: Vec<Duration>,
    duty_accel_set: Vec<u32>,
}

impl FakeBus {
    fn new(config: &Config, stroke_mm: f64) -> Self {
        Self {
            clock: VirtualTime::new(),
            stroke_mm: [stroke_mm; LEGS],
            speed: [0.0; LEGS],
            duty: [0; LEGS],
            mm_per_count: config.actuator.mm_per_count,
            offset_mm: config.actuator.offset_mm,
            last_step: Duration::ZERO,
            reads: 0,
            fail_reads: Vec::new(),
            interrupt_at: None,
            read_cost: Duration::from_micros(500),
            slow_read: None,
            // Power-up: counters read 0 wherever the legs are.
            count_offset: [0; LEGS],
            writes: Vec::new(),
            set_counts_calls: Vec::new(),
            armed: Vec::new(),
            duty_accel_set: Vec::new(),
        }
    }

    /// Legs resting at the home pose's stroke.
    fn at_home(config: &Config) -> Self {
        Self::new(config, home_stroke(config))
    }

    fn true_count(&self, i: usize) -> i64 {
        ((self.stroke_mm[i] - self.offset_mm) / self.mm_per_count).round() as i64
    }

    fn integrate(&mut self) {
        let now = self.clock.now();
        let dt = (now - self.last_step).as_secs_f64();
        self.last_step = now;
        let steps = (dt / 1e-4).ceil().max(1.0) as usize;
        let h = dt / steps as f64;
        for _ in 0..steps {
            for i in 0..LEGS {
                let v = f64::from(self.duty[i]) / 32767.0 * 12.0;
                let u = if v > 1.9353 {
                    v - 1.9353
                } else if v < -1.365 {
                    v + 1.365
                } else {
                    0.0
                };
                self.speed[i] += h * (-12.79 * self.speed[i] + 74.75 * u);
                self.stroke_mm[i] = (self.stroke_mm[i] + h * self.speed[i]).clamp(0.0, 200.0);
            }
        }
    }
}

fn link_error(address: u8, op: BusOp) -> BusError {
    BusError::Controller {
        address,
        port: "fake".into(),
        legs: [1, 2],
        op,
        source: roboclaw_driver::Error::Disconnected,
    }
}

impl platform_ctl::CyclicBus for FakeBus {
    fn read_counts_sampled(
        &mut self,
        now: &dyn Fn() -> Duration,
    ) -> Result<SampledCounts, BusError> {
        let index = self.reads;
        self.clock.advance(self.read_cost);
        if let Some((at, extra)) = self.slow_read {
            if at == index {
                self.clock.advance(extra);
            }
        }
        self.integrate();
        self.reads += 1;
        if let Some((at, flag)) = &self.interrupt_at {
            if index == *at {
                flag.store(true, Ordering::Relaxed);
            }
        }
        if self.fail_reads.iter().any(|r| r.contains(&index)) {
            return Err(link_error(0x80, BusOp::ReadEncoders));
        }
        // The plant is integrated to the clock, so the counts are those of now.
        Ok(SampledCounts {
            counts: std::array::from_fn(|i| (self.true_count(i) + self.count_offset[i]) as i32),
            at: [now(); LEGS],
            spread: [Duration::ZERO; LEGS],
        })
    }
    // This plant steps to each duty at once, whatever ramp the command asks for.
    fn write_ramped_duties(
        &mut self,
        duties: &[i16; LEGS],
        _accels: &[Option<u32>; LEGS],
    ) -> Result<(), BusError> {
        self.integrate();
        self.duty = *duties;
        self.writes.push(*duties);
        Ok(())
    }
    fn retries(&self) -> u64 {
        0
    }
}

impl platform_ctl::HardwareLifecycle for FakeBus {
    fn stop_all(&mut self) -> Result<(), BusError> {
        platform_ctl::CyclicBus::write_duties(self, &[0; LEGS])
    }
    fn set_counts(&mut self, counts: &[i32; LEGS]) -> Result<(), BusError> {
        self.count_offset = std::array::from_fn(|i| i64::from(counts[i]) - self.true_count(i));
        self.set_counts_calls.push((*counts, self.reads));
        Ok(())
    }
    fn arm_serial_timeout(&mut self, timeout: Duration) -> Result<(), BusError> {
        self.armed.push(timeout);
        Ok(())
    }
    fn set_up_boards(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError> {
        self.duty_accel_set.push(duty_accel);
        Ok(vec![BoardSetup::new(
            0x80,
            "fake v4.1.34".to_owned(),
            (duty_accel, duty_accel),
            duty_accel,
        )])
    }
}

fn home_stroke(config: &Config) -> f64 {
    let g = config.geometry().unwrap();
    g.strokes(&g.home_pose()).unwrap()[0]
}

fn step_dz(config: &Config, dz: f64) -> Step {
    let home = config.geometry().unwrap().home_pose();
    let to = Pose {
        z: home.z + dz,
        ..home
    };
    Step::new(home, to, 0.0).unwrap()
}

fn options(config: &Config, duration_s: f64) -> RunOptions {
    RunOptions::with_config_gains(config, duration_s).unwrap()
}

struct Ran {
    result: Result<platform_ctl::RunReport, RunError>,
    rows: Vec<platform_ctl::TelemetryRow>,
}

fn run_on(
    bus: &mut FakeBus,
    config: &Config,
    traj: &Step,
    opts: &RunOptions,
    stop: &AtomicBool,
) -> Ran {
    // The loop's clock and the bus's clock must be one: drive both through the bus's.
    let mut clock = bus.clock.clone();
    let mut telemetry = TelemetryWriter::new(Vec::new()).unwrap();
    let result = Runner::builder(config)
        .bus(bus)
        .clock(&mut clock)
        .telemetry(&mut telemetry)
        .stop_flag(stop)
        .build()
        .and_then(|runner| runner.run(traj, opts));
    let bytes = telemetry.into_inner().unwrap();
    let rows = read_all(Cursor::new(bytes)).unwrap();
    Ran { result, rows }
}

/// A `dz` step under `opts`, never interrupted.
fn run_step(bus: &mut FakeBus, config: &Config, dz: f64, opts: &RunOptions) -> Ran {
    let traj = step_dz(config, dz);
    run_on(bus, config, &traj, opts, &AtomicBool::new(false))
}

/// `opts` for encoders that already read absolute counts.
fn homed(opts: RunOptions) -> RunOptions {
    RunOptions {
        homed: true,
        ..opts
    }
}

/// The run's report, which must have started.
fn started(ran: &Ran) -> &platform_ctl::RunReport {
    ran.result.as_ref().expect("run starts")
}

/// The run's report, which must have completed its duration.
fn completed(ran: &Ran) -> &platform_ctl::RunReport {
    let report = started(ran);
    assert!(
        report.end.outcome.is_completed(),
        "{:?}",
        report.end.outcome
    );
    report
}

/// Why the run stopped, which it must have.
fn stop_reason(ran: &Ran) -> &StopReason {
    match &started(ran).end.outcome {
        Outcome::Stopped(reason) => reason,
        other => panic!("expected a stop, got {other:?}"),
    }
}

#[test]
fn step_of_50_mm_in_z_settles_within_2_percent_with_a_row_per_cycle() {
    let config = config();
    let mut bus = FakeBus::at_home(&config);
    let ran = run_step(&mut bus, &config, 50.0, &options(&config, 4.0));
    let report = completed(&ran);
    assert_eq!(report.end.counters.cycles, 400);
    assert_eq!(ran.rows.len(), 400);
    for (k, row) in ran.rows.iter().enumerate() {
        assert_eq!(row.cycle, k as u64);
    }
    let axis = report.summary.pose.as_ref().expect("pose estimated");
    assert_eq!(axis.axis, 2, "z moved");
    let m = axis.metrics.as_ref().expect("z step figures");
    assert!(m.settling_time.is_some(), "z settles: {m:?}");
    assert!(
        m.steady_state_error.abs() < 1.0,
        "within 2 % of 50 mm: {m:?}"
    );
    let last = ran.rows.last().unwrap();
    for i in 0..LEGS {
        assert!((last.measured_mm[i] - last.setpoint_mm[i]).abs() < 0.02 * 50.0);
    }
    assert_eq!(
        bus.writes.last(),
        Some(&[0; LEGS]),
        "motors stopped at the end"
    );
}

#[test]
fn a_streak_of_failed_cycles_stops_the_run_and_writes_zeros() {
    let config = config();
    let mut bus = FakeBus::at_home(&config);
    bus.fail_reads.push(10..u32::MAX);
    let ran = run_step(&mut bus, &config, 50.0, &options(&config, 2.0));
    let StopReason::FailedCycles { count, last } = stop_reason(&ran) else {
        panic!(
            "expected a failed-cycle stop, got {:?}",
            started(&ran).end.outcome
        );
    };
    assert_eq!(*count, config.safety.max_failed_cycles);
    assert_eq!(last.address(), Some(0x80));
    let report = started(&ran);
    assert_eq!(report.end.counters.failed_cycles, 3);
    assert_eq!(
        ran.rows.len(),
        13,
        "10 good cycles and 3 failed ones are logged"
    );
    assert!(ran.rows[10..].iter().all(|r| r.failed));
    // The failed cycles held the last command: no writes between the last good cycle and stop.
    assert_eq!(bus.writes.len(), 11);
    assert_eq!(bus.writes.last(), Some(&[0; LEGS]));
}

#[test]
fn an_isolated_failed_cycle_is_weather_not_a_stop() {
    let config = config();
    let mut bus = FakeBus::at_home(&config);
    bus.fail_reads = vec![5..6, 20..22];
    let ran = run_step(&mut bus, &config, 10.0, &options(&config, 0.5));
    let report = completed(&ran);
    assert_eq!(report.end.counters.failed_cycles, 3);
    assert_eq!(ran.rows.iter().filter(|r| r.failed).count(), 3);
    assert_eq!(ran.rows.len(), 50);
}

#[test]
fn unreachable_trajectory_is_refused_before_any_bus_traffic() {
    let config = config();
    let mut bus = FakeBus::at_home(&config);
    let ran = run_step(&mut bus, &config, 250.0, &options(&config, 1.0));
    let err = ran.result.expect_err("refused");
    let text = err.to_string();
    assert!(
        text.contains("leg 1") && text.contains("200.00 mm limit"),
        "{text}"
    );
    assert!(
        bus.writes.is_empty()
            && bus.armed.is_empty()
            && bus.duty_accel_set.is_empty()
            && bus.set_counts_calls.is_empty()
    );
    assert_eq!(bus.reads, 0);
    assert!(ran.rows.is_empty());
}

#[test]
fn ctrl_c_flag_stops_the_run_with_zero_duties() {
    let config = config();
    let stop = Rc::new(AtomicBool::new(false));
    let mut bus = FakeBus::at_home(&config);
    bus.interrupt_at = Some((20, Rc::clone(&stop)));
    let traj = step_dz(&config, 50.0);
    let ran = run_on(&mut bus, &config, &traj, &options(&config, 2.0), &stop);
    assert_eq!(stop_reason(&ran).kind(), StopKind::Interrupted);
    assert_eq!(ran.rows.len(), 21);
    assert_ne!(bus.writes[10], [0; LEGS], "the step was being driven");
    assert_eq!(bus.writes.last(), Some(&[0; LEGS]));
}

#[test]
fn start_up_sets_the_duty_accel_arms_the_serial_timeout_and_sets_home_counts_before_the_first_read()
{
    let config = config();
    let mut bus = FakeBus::at_home(&config);
    let ran = run_step(&mut bus, &config, 0.0, &options(&config, 0.1));
    completed(&ran);
    assert_eq!(
        bus.armed,
        vec![Duration::from_millis(config.safety.serial_timeout_ms)]
    );
    assert_eq!(bus.duty_accel_set, vec![config.control.duty_accel]);
    let (counts, reads_before) = bus.set_counts_calls[0];
    assert_eq!(reads_before, 0);
    let cal = config.calibration();
    for c in counts {
        assert!((cal.stroke_mm(i64::from(c)) - home_stroke(&config)).abs() < 1e-3);
    }
    // The legs were measured at home from the first row on.
    let home_length = home_stroke(&config) + config.actuator.retracted_length_mm;
    assert!((ran.rows[0].measured_mm[0] - home_length).abs() < 1e-2);
}

#[test]
fn homed_run_leaves_the_encoders_alone() {
    let config = config();
    let mut bus = FakeBus::at_home(&config);
    // Homed: the counters already read absolute counts.
    bus.count_offset = [0; LEGS];
    let ran = run_step(&mut bus, &config, 0.0, &homed(options(&config, 0.1)));
    completed(&ran);
    assert!(bus.set_counts_calls.is_empty());
}

#[test]
fn a_leg_measured_outside_its_stroke_stops_the_run() {
    let config = config();
    // Homed at a true stroke of 0 but the encoders claim 5 mm below it.
    let mut bus = FakeBus::new(&config, 0.0);
    bus.count_offset = [(-5.0 / config.actuator.mm_per_count) as i64; LEGS];
    let ran = run_step(&mut bus, &config, 0.0, &homed(options(&config, 1.0)));
    let StopReason::MeasurementOutOfStroke { source, .. } = stop_reason(&ran) else {
        panic!(
            "expected a stroke stop, got {:?}",
            started(&ran).end.outcome
        );
    };
    assert!(source.to_string().contains("leg 1"), "{source}");
    assert_eq!(ran.rows.len(), 1);
    assert_eq!(bus.writes, vec![[0; LEGS]], "only the stop was written");
}

/// A 2 s run of `dz = 10` whose every read takes `read_ms`, and its bus.
fn run_with_reads_of(read_ms: u64) -> (Ran, FakeBus) {
    let config = config();
    let mut bus = FakeBus::at_home(&config);
    bus.read_cost = Duration::from_millis(read_ms);
    let ran = run_step(&mut bus, &config, 10.0, &options(&config, 2.0));
    (ran, bus)
}

#[test]
fn a_loop_that_overruns_every_period_but_keeps_over_half_its_rate_completes() {
    // 15 ms cycles for a 10 ms period: every cycle is late, none threatens control or the
    // serial timeout (commands 20 ms apart), and the law is handed the time that passed.
    let (ran, _) = run_with_reads_of(15);
    let report = completed(&ran);
    assert_eq!(
        report.end.counters.missed_deadlines,
        report.end.counters.cycles
    );
    assert!(
        report.end.counters.cycles >= 99,
        "{}",
        report.end.counters.cycles
    );
}

#[test]
fn a_streak_of_cycles_longer_than_two_periods_stops_the_run() {
    let config = config();
    let (ran, bus) = run_with_reads_of(25);
    let StopReason::MissedDeadlines { count } = stop_reason(&ran) else {
        panic!(
            "expected a deadline stop, got {:?}",
            started(&ran).end.outcome
        );
    };
    assert_eq!(*count, config.safety.max_missed_deadlines);
    let report = started(&ran);
    assert_eq!(report.end.counters.missed_deadlines, 10);
    assert_eq!(bus.writes.last(), Some(&[0; LEGS]));
}

/// A run of `dz = 10` for 2 s whose 50th read stalls the loop for `stall`.
fn run_with_a_stall(stall: Duration) -> Ran {
    let config = config();
    let mut bus = FakeBus::at_home(&config);
    bus.slow_read = Some((50, stall));
    let ran = run_step(&mut bus, &config, 10.0, &options(&config, 2.0));
    assert_eq!(bus.writes.last(), Some(&[0; LEGS]));
    ran
}

#[test]
fn a_late_cycle_far_inside_the_serial_timeout_is_counted_not_a_stop() {
    // 60 ms late: six periods, but far from the 300 ms the controllers wait for a command.
    let ran = run_with_a_stall(Duration::from_millis(60));
    assert_eq!(completed(&ran).end.counters.missed_deadlines, 1);
}

#[test]
fn a_gap_between_commands_past_half_the_serial_timeout_stops_the_run() {
    let ran = run_with_a_stall(Duration::from_millis(200));
    match stop_reason(&ran) {
        StopReason::CommandGap { gap_ms, limit_ms } => {
            assert_eq!(
                *limit_ms, 150.0,
                "half of the shipped 300 ms serial timeout"
            );
            assert!(*gap_ms > 150.0 && *gap_ms < 215.0, "{gap_ms}");
        }
        other => panic!("expected a command-gap stop, got {other:?}"),
    }
}

#[test]
fn homing_finds_the_retracted_stops_sets_the_counts_and_moves_home() {
    use platform_ctl::run::homing::{home_observed, HomingOptions, Recording};
    let config = config();
    // Legs somewhere mid-stroke; the counters read 0 there.
    let mut bus = FakeBus::new(&config, 40.0);
    let mut clock = bus.clock.clone();
    let mut telemetry = TelemetryWriter::new(Vec::new()).unwrap();
    let options = HomingOptions::for_config(&config);
    let report = home_observed(
        &config,
        &mut bus,
        &mut clock,
        &options,
        Recording {
            telemetry: &mut telemetry,
            stop: &AtomicBool::new(false),
            observer: &mut NoObserver,
        },
    )
    .expect("homing succeeds");
    assert!(bus
        .stroke_mm
        .iter()
        .all(|s| (s - home_stroke(&config)).abs() < 1.0));
    assert!(report.move_home.end.outcome.is_completed());
    let (counts, _) = bus.set_counts_calls[0];
    let cal = config.calibration();
    for c in counts {
        let s = cal.stroke_mm(i64::from(c));
        assert!((0.0..0.001).contains(&s), "stroke 0 count: {s}");
    }
    assert!(report.retracted_pose.z < config.geometry.home_height_mm);
    let rows = read_all(Cursor::new(telemetry.into_inner().unwrap())).unwrap();
    assert_eq!(rows.len() as u64, report.move_home.end.counters.cycles);
}

#[test]
fn homing_refuses_a_seek_voltage_inside_the_dead_zone() {
    use platform_ctl::run::homing::{home_observed, HomingErrorKind, HomingOptions, Recording};
    let config = config();
    let mut bus = FakeBus::new(&config, 40.0);
    let mut options = HomingOptions::for_config(&config);
    options.seek_v = -1.0;
    let mut telemetry = TelemetryWriter::new(Vec::new()).unwrap();
    let err = home_observed(
        &config,
        &mut bus,
        &mut VirtualTime::new(),
        &options,
        Recording {
            telemetry: &mut telemetry,
            stop: &AtomicBool::new(false),
            observer: &mut NoObserver,
        },
    )
    .unwrap_err();
    assert_eq!(err.kind(), HomingErrorKind::Invalid);
    assert!(
        !err.after_motion(),
        "refused before the legs moved: {err:?}"
    );
    assert!(bus.writes.is_empty());
}

#[test]
fn one_slow_cycle_costs_one_missed_deadline_not_a_stop() {
    let config = config();
    let mut bus = FakeBus::at_home(&config);
    // Three timed-out attempts of 20 ms plus the rest of the cycle.
    bus.slow_read = Some((30, Duration::from_millis(65)));
    let ran = run_step(&mut bus, &config, 10.0, &options(&config, 1.0));
    let report = completed(&ran);
    assert_eq!(report.end.counters.missed_deadlines, 1);
    // The next cycle starts as the slow one ends (65.5 ms after it began), not on the
    // boundary after it (70 ms), and the grid is laid from there: the slots the slow cycle
    // overran are not run late.
    assert_eq!(report.end.counters.cycles, 31 + 64);
    let gap = ran.rows[31].time_s - ran.rows[30].time_s;
    assert!(gap > 0.065 && gap < 0.0699, "next cycle at once: {gap}");
    let next = ran.rows[32].time_s - ran.rows[31].time_s;
    assert!((next - 0.01).abs() < 1e-9, "then a period on: {next}");
}

/// A telemetry sink whose `n`th write holds the loop for `stall` of virtual time, as a pipe
/// whose reader pauses does.
struct StallingSink {
    /// The loop's and the bus's one time; every transaction costs `read_cost`.
    clock: VirtualTime,
    writes: u32,
    at: u32,
    stall: Duration,
}

impl std::io::Write for StallingSink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writes += 1;
        if self.writes == self.at {
            self.clock.advance(self.stall);
        }
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// A 10 mm `dz` step for `duration_s`, never interrupted, its telemetry written into `sink`
/// (the rows are not read back).
fn run_into_sink<W: std::io::Write>(
    bus: &mut FakeBus,
    config: &Config,
    duration_s: f64,
    sink: W,
) -> Ran {
    let mut clock = bus.clock.clone();
    let mut telemetry = TelemetryWriter::new(sink).unwrap();
    let traj = step_dz(config, 10.0);
    let result = Runner::builder(config)
        .bus(bus)
        .clock(&mut clock)
        .telemetry(&mut telemetry)
        .build()
        .and_then(|runner| runner.run(&traj, &options(config, duration_s)));
    Ran {
        result,
        rows: Vec::new(),
    }
}

#[test]
fn a_loop_held_up_past_the_command_gap_stops_even_when_its_time_ran_out_meanwhile() {
    let config = config();
    let mut bus = FakeBus::at_home(&config);
    // The csv layer hands the sink about 8 KB at a time: the second hand-over comes well
    // inside the 0.5 s run, and the 2 s it is held carries the loop past the run's end.
    let sink = StallingSink {
        clock: bus.clock.clone(),
        writes: 0,
        at: 2,
        stall: Duration::from_secs(2),
    };
    let ran = run_into_sink(&mut bus, &config, 0.5, sink);
    match stop_reason(&ran) {
        StopReason::CommandGap { gap_ms, .. } => assert!(*gap_ms >= 2000.0, "{gap_ms}"),
        other => panic!("expected a command-gap stop, got {other:?}"),
    }
    assert_eq!(bus.writes.last(), Some(&[0; LEGS]));
}

#[test]
fn homing_interrupted_after_the_legs_moved_says_so_and_leaves_duty_0() {
    use platform_ctl::run::homing::{
        home_observed, HomingError, HomingErrorKind, HomingOptions, Recording,
    };
    let config = config();
    let stop = Rc::new(AtomicBool::new(false));
    let mut bus = FakeBus::new(&config, 40.0);
    bus.interrupt_at = Some((10, Rc::clone(&stop)));
    let mut clock = bus.clock.clone();
    let mut telemetry = TelemetryWriter::new(Vec::new()).unwrap();
    let err = home_observed(
        &config,
        &mut bus,
        &mut clock,
        &HomingOptions::for_config(&config),
        Recording {
            telemetry: &mut telemetry,
            stop: &stop,
            observer: &mut NoObserver,
        },
    )
    .unwrap_err();
    assert!(err.after_motion(), "{err:?}");
    assert_eq!(err.kind(), HomingErrorKind::Interrupted);
    match &err {
        HomingError::AfterMotion { stop_failure, .. } => assert!(stop_failure.is_none()),
        other => panic!("expected AfterMotion, got {other:?}"),
    }
    assert!(
        bus.writes.iter().any(|w| *w != [0; LEGS]),
        "the seek drove the legs"
    );
    assert_eq!(bus.writes.last(), Some(&[0; LEGS]));
}

/// A sink that never takes a byte: a pipe whose reader went away without closing it.
struct StuckSink(std::sync::mpsc::Receiver<()>);

impl std::io::Write for StuckSink {
    fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
        let _ = self.0.recv();
        Err(std::io::Error::other("released"))
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_recorder_blocked_until_its_buffer_fills_stops_the_run_naming_it() {
    use platform_ctl::run::OffLoopWriter;
    let config = config();
    let mut bus = FakeBus::at_home(&config);
    let (release, gate) = std::sync::mpsc::channel();
    let sink = OffLoopWriter::spawn("telemetry stuck.csv", StuckSink(gate), 40_000)
        .unwrap()
        .with_flush_wait(Duration::from_millis(50));
    let ran = run_into_sink(&mut bus, &config, 2.0, sink);
    drop(release);
    let reason = stop_reason(&ran);
    assert_eq!(reason.kind(), StopKind::Telemetry, "{reason}");
    assert!(
        reason
            .to_string()
            .contains("telemetry stuck.csv is blocked"),
        "{reason}"
    );
    let report = started(&ran);
    assert!(
        report.end.counters.cycles < 150,
        "stopped when the buffer filled"
    );
    let flush = report
        .end
        .flush_failure
        .as_ref()
        .expect("the flush says so");
    assert!(
        flush.to_string().contains("telemetry stuck.csv is"),
        "{flush}"
    );
    assert_eq!(bus.writes.last(), Some(&[0; LEGS]));
}
