//! `bench record-step`'s core over the emulator's in-memory bus in virtual time: what a record
//! holds, that the motor is stopped on every path, and that both identification methods
//! recover the emulated plant (eq. 16's constants, eq. 14's dead zone) from steps recorded
//! through the driver's client with the plant's measurement noise and a speed ripple on.

mod errors;

use errors::assert_error;
use std::time::Duration;

use identify::record::campaign::{
    CampaignPlan, DEFAULT_MARGIN_MM, DEFAULT_STEP_S, DEFAULT_VOLTAGES, MOVE_TOLERANCE_MM,
};
use identify::record::{
    Phase, RecordError, RecordErrorKind, Recorder, Recording, StepPlan, DEFAULT_MAX_WAIT_S,
    DEFAULT_REST_S, REST_DRIFT_WARN_MM, REST_STILL_MM, REST_STILL_S,
};
use identify::{
    identify_least_squares_with, identify_paper_with, report, ActuatorModel, Calibration, DeadZone,
    Identified, IdentifyOptions, Method, Outcome, StepRecord,
};
use plant_emulator::controller::Drive;
use plant_emulator::{
    Emulator, EmulatorConfig, FaultConfig, Faults, LegId, NoiseConfig, RippleConfig, SimBus,
    VirtualTime, Wiring,
};
use platform_model::Config;
use roboclaw_driver::client::DEFAULT_DRAIN_QUIET;
use roboclaw_driver::{ClientBuilder, Command, Transport, TransportError};

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");
/// The link of the shipped config.
const BAUD: u32 = 115_200;
/// The client's reply timeout of the shipped config.
const REPLY_TIMEOUT: Duration = Duration::from_millis(20);
/// The client's extra attempts after the first (the shipped config's).
const RETRIES: u32 = 2;
/// The silence that ends the client's drain after a failed attempt (the driver's default).
const DRAIN_QUIET: Duration = DEFAULT_DRAIN_QUIET;
/// What one failed attempt costs on the bus's clock: the whole reply timeout, then the drain
/// that waits one quiet interval on a line that stays silent.
const FAILED_ATTEMPT: Duration = REPLY_TIMEOUT.saturating_add(DRAIN_QUIET);
/// Mid-stroke of the assumed 200 mm stroke: the legs start here, far from both end stops.
const MID_STROKE_MM: f64 = 100.0;
/// Measurement noise on the stroke, mm (about 2.5 encoder counts of eq. 8).
const NOISE_STD_MM: f64 = 0.002;
/// A steady speed ripple off eq. 9's frequency (25 Hz against ω/2π = 12.7 Hz), a fifth of the
/// oscillation eq. 9 itself predicts (k1 = 0.049 mm/s per V): the disturbance the paper saw
/// as "increased noise" on the steady oscillation.
const RIPPLE: RippleConfig = RippleConfig {
    mm_s_per_v: 0.01,
    hz: 25.0,
};
/// Rest before each step, s.
const REST_S: f64 = 0.05;
/// One cmd 16 transaction (2-byte request, 7-byte reply) at 115200 baud, 10 bits a byte.
fn read_encoder_wire() -> Duration {
    plant_emulator::wire_time(9, BAUD)
}

fn platform_config() -> Config {
    Config::load(SHIPPED).expect("shipped config")
}

fn emulator_config(noise_std_mm: f64, seed: u64) -> EmulatorConfig {
    let mut config = EmulatorConfig::load(SHIPPED).expect("shipped config");
    config.plant.power_up_stroke_mm = MID_STROKE_MM;
    config.plant.plant.noise = NoiseConfig {
        std_mm: noise_std_mm,
        seed,
    };
    config
}

/// The same with the speed ripple on as well.
fn disturbed_config(seed: u64) -> EmulatorConfig {
    let mut config = emulator_config(NOISE_STD_MM, seed);
    config.plant.plant.ripple = RIPPLE;
    config
}

fn bus(config: &EmulatorConfig, faults: Faults) -> SimBus {
    let emulator = Emulator::new(config, Wiring::SharedBus, faults).expect("emulator");
    SimBus::new(emulator, VirtualTime::new(), BAUD)
}

fn recorder<T: Transport>(transport: T, time: VirtualTime) -> Recorder<T, VirtualTime> {
    let builder = ClientBuilder::new()
        .timeout(REPLY_TIMEOUT)
        .retries(RETRIES)
        .drain_quiet(DRAIN_QUIET);
    Recorder::new(builder, transport, time)
}

/// Records one step of leg 1 on a fresh emulator; returns the recording and the bus after it.
fn record(plan: &StepPlan, noise_std_mm: f64, seed: u64) -> (Recording, SimBus) {
    record_on(plan, &emulator_config(noise_std_mm, seed))
}

fn record_on(plan: &StepPlan, config: &EmulatorConfig) -> (Recording, SimBus) {
    let bus = bus(config, Faults::none());
    let time = bus.time().clone();
    let mut recorder = recorder(bus, time);
    let recording = recorder.record(plan).expect("recording");
    (recording, recorder.into_transport())
}

fn plan(voltage_v: f64, duration_s: f64) -> StepPlan {
    StepPlan::from_config(&platform_config(), 1, voltage_v, REST_S, duration_s).expect("plan")
}

/// The voltage leg 1's controller channel is commanded to: where its duty ramp heads (the
/// applied voltage gets there at the board's default duty acceleration, on its control ticks).
fn leg_1_commanded_v(bus: &SimBus) -> f64 {
    let at = platform_config().leg_channel(1).expect("leg 1");
    let controller = bus
        .emulator()
        .devices()
        .controller(at.address)
        .expect("leg 1's controller");
    let channel = &controller.channels[match at.channel {
        platform_model::Channel::M1 => 0,
        platform_model::Channel::M2 => 1,
    }];
    assert_eq!(channel.leg, LegId::new(1).expect("leg 1"));
    match channel.drive {
        Drive::Duty { target, .. } => f64::from(target) / 32767.0 * 12.0,
        ref other => panic!("leg 1 is not on a duty: {other:?}"),
    }
}

#[test]
fn a_record_rests_at_zero_then_steps_to_the_duty_voltage_and_stops_the_motor() {
    let plan = plan(6.0, 0.3);
    let (recording, bus) = record(&plan, 0.0, 0);
    let samples = &recording.record.samples;
    let step = samples
        .iter()
        .position(|s| s.voltage_v != 0.0)
        .expect("a step row");
    assert!(step >= 1, "at least one reading at rest");
    assert!(samples[step - 1].t_s >= REST_S, "rests for rest_s");
    // At rest without noise the count does not move; the step row repeats the last rest count.
    assert!(samples[..=step].iter().all(|s| s.count == samples[0].count));
    let applied = f64::from(plan.duty()) / 32767.0 * 12.0;
    assert!(samples[step..].iter().all(|s| s.voltage_v == applied));
    assert!((applied - 6.0).abs() < 12.0 / 32767.0);
    // Outward at +6 V: the count climbs.
    let last = samples.last().expect("rows");
    assert!(
        last.count > samples[step].count + 1000,
        "moved {}",
        last.count
    );
    assert!(last.t_s - samples[step].t_s >= 0.3);
    assert!(samples.windows(2).all(|w| w[1].t_s > w[0].t_s));
    assert!(!recording.travel_limited);
    assert_eq!(recording.rest_spread_counts, 0);
    assert_eq!(recording.stats.failures, 0);
    assert_eq!(leg_1_commanded_v(&bus), 0.0, "duty 0 at the end");
    // The record is what identify reads.
    let parsed = recording.record.step().expect("one step");
    assert_eq!(parsed.index, step);
}

#[test]
fn a_step_after_another_waits_until_the_leg_has_stopped_coasting() {
    let bus = bus(&emulator_config(0.0, 0), Faults::none());
    let time = bus.time().clone();
    let mut recorder = recorder(bus, time);
    let first = recorder.record(&plan(12.0, 0.5)).expect("first step");
    // A fresh leg is at rest: the wait is the still window's length and hardly more.
    assert!(
        (REST_STILL_S..REST_STILL_S + 0.01).contains(&first.waited_s),
        "waited {} s",
        first.waited_s
    );
    // Without the wait, the first-order part of eq. 9 (1/a = 78 ms) still coasts 50 ms later.
    let mut hasty = plan(-5.0, 0.2);
    hasty.max_wait_s = 0.0;
    let second = recorder.record(&hasty).expect("second step");
    let spread_mm = second.rest_spread_counts as f64 * 0.000813;
    assert!(spread_mm > REST_DRIFT_WARN_MM, "spread {spread_mm} mm");
    assert_eq!(second.waited_s, 0.0);
    // With it, the record waits until the count has been still, and says how long that took.
    recorder.record(&plan(12.0, 0.5)).expect("third step");
    let fourth = recorder.record(&plan(-5.0, 0.2)).expect("fourth step");
    let spread_mm = fourth.rest_spread_counts as f64 * 0.000813;
    assert!(spread_mm < REST_DRIFT_WARN_MM, "spread {spread_mm} mm");
    assert!(
        fourth.waited_s > REST_STILL_S + 0.1 && fourth.waited_s < DEFAULT_MAX_WAIT_S,
        "waited {} s",
        fourth.waited_s
    );
}

#[test]
fn a_leg_that_never_comes_to_rest_is_an_error_after_the_wait_and_the_motor_is_stopped() {
    let bus = bus(&emulator_config(0.0, 0), Faults::none());
    let time = bus.time().clone();
    let mut recorder = recorder(bus, time);
    recorder.record(&plan(12.0, 0.5)).expect("first step");
    // A wait shorter than the coast.
    let mut impatient = plan(-5.0, 0.2);
    impatient.max_wait_s = 0.1;
    let err = recorder.record(&impatient).unwrap_err();
    assert_eq!(err.kind(), RecordErrorKind::Motion, "{err}");
    let RecordError::NotAtRest {
        waited_s, drift_mm, ..
    } = err
    else {
        panic!("{err}");
    };
    assert!((0.1..0.11).contains(&waited_s), "waited {waited_s} s");
    assert!(drift_mm > REST_STILL_MM, "drift {drift_mm} mm");
    assert_eq!(leg_1_commanded_v(recorder.transport()), 0.0);
}

#[test]
fn counts_and_speeds_come_back_to_back_at_the_wire_time_of_their_reads() {
    let (recording, _) = record(&plan(-8.0, 0.2), 0.0, 0);
    let samples = &recording.record.samples;
    let speeds = &recording.record.speeds;
    let step = recording.record.step().expect("one step").index;
    // After the step row, every count is one cmd 16 and one cmd 18 transaction (the same
    // 9 bytes each) after the previous one, and each speed one cmd 16 after its count.
    for w in samples[step + 1..].windows(2) {
        let dt = Duration::from_secs_f64(w[1].t_s - w[0].t_s);
        let off = dt.abs_diff(read_encoder_wire() * 2);
        assert!(off < Duration::from_nanos(10), "interval {dt:?}");
    }
    // One speed per count, the step row excepted.
    assert_eq!(speeds.len(), samples.len() - 1);
    let after_step = &speeds[step..];
    for (count, speed) in samples[step + 1..].iter().zip(after_step) {
        let dt = Duration::from_secs_f64(speed.t_s - count.t_s);
        assert!(
            dt.abs_diff(read_encoder_wire()) < Duration::from_nanos(10),
            "{dt:?}"
        );
    }
    // Inward at −8 V the controller reads a negative speed, in whole 300 counts/s.
    let last = speeds.last().expect("speeds");
    assert!(last.counts_s < -30_000, "{}", last.counts_s);
    assert!(speeds.iter().all(|s| s.counts_s % 300 == 0));
}

#[test]
fn the_step_is_stamped_when_its_duty_request_had_arrived() {
    // Duty cmd 32 is 6 bytes: the step row is 6 byte times after the last rest speed read
    // went out plus that read's 7-byte reply, not at the ack that follows one byte later; the
    // last rest count went out a cmd 16 reply and a whole cmd 18 before that.
    let (recording, _) = record(&plan(6.0, 0.1), 0.0, 0);
    let samples = &recording.record.samples;
    let step = recording.record.step().expect("one step").index;
    let bytes = |n| plant_emulator::wire_time(n, BAUD).as_secs_f64();
    let gap = samples[step].t_s - samples[step - 1].t_s;
    assert!((gap - bytes(22)).abs() < 1e-8, "gap {gap} s");
    let speed_gap = samples[step].t_s - recording.record.speeds[step - 1].t_s;
    assert!((speed_gap - bytes(13)).abs() < 1e-8, "gap {speed_gap} s");
}

#[test]
fn the_recorder_sets_the_config_s_duty_accel_before_the_step_and_the_record_carries_it() {
    // A board whose settings hold a ramp twenty times slower than the config's.
    let mut config = emulator_config(0.0, 0);
    config.settings.default_duty_accel = 32_768;
    let bus = bus(&config, Faults::none());
    let time = bus.time().clone();
    let mut first = recorder(bus, time);
    let plan = plan(6.0, 0.1);
    let wanted = platform_config().control.duty_accel;
    assert_eq!(plan.duty_accel, Some(wanted));
    let setup = first.set_up_duty_accel(&plan).expect("set up");
    assert_eq!(setup.found, (32_768, 32_768));
    assert_eq!(setup.in_effect, (wanted, wanted));
    assert!(setup.to_string().contains("set to"), "{setup}");
    let recording = first.record(&plan).expect("recording");
    let ramp = recording.record.ramp.expect("the record carries the ramp");
    assert_eq!(ramp.accel_counts_s, wanted);
    assert_eq!(ramp.supply_v, plan.supply_v);
    // The board holds it now: a fresh recorder finds it as set.
    let bus = first.into_transport();
    let time = bus.time().clone();
    let mut again = recorder(bus, time);
    let setup = again.set_up_duty_accel(&plan).expect("set up");
    assert_eq!(setup.found, (wanted, wanted));
    assert!(setup.to_string().contains("as found"), "{setup}");
}

#[test]
fn a_plan_without_a_duty_accel_leaves_the_board_s_and_records_it() {
    let mut config = emulator_config(0.0, 0);
    config.settings.default_duty_accel = 32_768;
    let mut plan = plan(6.0, 0.1);
    plan.duty_accel = None;
    let (recording, _) = record_on(&plan, &config);
    let ramp = recording.record.ramp.expect("the record carries the ramp");
    assert_eq!(ramp.accel_counts_s, 32_768);
}

#[test]
fn the_record_ends_early_at_the_travel_limit() {
    let mut plan = plan(12.0, 2.0);
    plan.max_travel_mm = Some(5.0);
    let (recording, bus) = record(&plan, 0.0, 0);
    assert!(recording.travel_limited);
    let samples = &recording.record.samples;
    let step = recording.record.step().expect("one step").index;
    let last = samples.last().expect("rows");
    let travel = f64::from(last.count - samples[step].count) * plan.mm_per_count;
    assert!((5.0..5.2).contains(&travel), "travel {travel} mm");
    assert!(last.t_s - samples[step].t_s < 0.5);
    assert_eq!(leg_1_commanded_v(&bus), 0.0);
}

#[test]
fn a_voltage_beyond_the_supply_is_refused_before_anything_is_sent() {
    let config = platform_config();
    let err = StepPlan::from_config(&config, 1, 12.5, REST_S, 1.0).unwrap_err();
    assert_eq!(err.kind(), RecordErrorKind::Invalid);
    assert!(err.to_string().contains("voltage_v"), "{err}");
    let err = StepPlan::from_config(&config, 7, 5.0, REST_S, 1.0).unwrap_err();
    assert!(matches!(err, RecordError::NoSuchLeg { leg: 7 }), "{err}");

    let bus = bus(&emulator_config(0.0, 0), Faults::none());
    let time = bus.time().clone();
    let mut recorder = recorder(bus, time);
    let mut plan = plan(5.0, 1.0);
    plan.voltage_v = 20.0;
    let err = recorder.record(&plan).unwrap_err();
    assert_eq!(err.kind(), RecordErrorKind::Invalid);
    assert_eq!(recorder.transport().reply_counts(), (0, 0));
}

/// The in-memory bus with encoder reads swallowed from `cut_from` to `cut_until` of virtual
/// time: the controller never hears them, so they time out, while duty commands still go
/// through.
struct ReadsCut {
    bus: SimBus,
    cut_from: Duration,
    cut_until: Duration,
}

impl ReadsCut {
    fn new(cut_from: Duration, cut_until: Duration) -> Self {
        Self {
            bus: bus(&emulator_config(0.0, 0), Faults::none()),
            cut_from,
            cut_until,
        }
    }
}

impl Transport for ReadsCut {
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        let is_read = bytes.get(1) == Some(&(Command::ReadEncoderM1 as u8));
        let now = self.bus.time().now();
        if is_read && now > self.cut_from && now < self.cut_until {
            return Ok(());
        }
        self.bus.write_all(bytes)
    }
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        self.bus.read(buf, timeout)
    }
    fn discard_input(&mut self) -> Result<(), TransportError> {
        self.bus.discard_input()
    }
    fn now(&self) -> Duration {
        self.bus.now()
    }
}

#[test]
fn one_lost_reading_leaves_a_gap_in_the_rows_and_the_record_goes_on() {
    // The cut swallows every attempt of the first count read sent after 600 ms, mid-step
    // (each attempt starts one failed attempt after the one before) and ends half an attempt
    // after the last one started, before the next read goes out.
    let cut_from = Duration::from_millis(600);
    let cut_until = cut_from + FAILED_ATTEMPT * RETRIES + FAILED_ATTEMPT / 2;
    let cut = ReadsCut::new(cut_from, cut_until);
    let time = cut.bus.time().clone();
    let mut recorder = recorder(cut, time);
    let recording = recorder.record(&plan(10.0, 0.5)).expect("recording");
    assert_eq!(recording.failed_reads, 1);
    assert_eq!(recording.stats.failures, 1);
    let samples = &recording.record.samples;
    let widest = samples
        .windows(2)
        .map(|w| w[1].t_s - w[0].t_s)
        .fold(0.0, f64::max);
    // The row before the cut is a count and a speed read's wire time before the lost read
    // went out; the row after it, that read's attempts later.
    let expected = FAILED_ATTEMPT * (RETRIES + 1) + read_encoder_wire() * 2;
    let off = Duration::from_secs_f64(widest).abs_diff(expected);
    assert!(
        off < Duration::from_nanos(10),
        "widest gap {widest} s, expected {expected:?}"
    );
    assert!(recording.record.step().is_ok());
    assert_eq!(leg_1_commanded_v(&recorder.transport().bus), 0.0);
}

#[test]
fn a_link_failure_mid_step_stops_the_motor_and_names_the_read() {
    // From 600 ms: after the wait for rest (250 ms) and the rest, mid-step.
    let cut = ReadsCut::new(Duration::from_millis(600), Duration::MAX);
    let time = cut.bus.time().clone();
    let mut recorder = recorder(cut, time);
    let err = recorder.record(&plan(10.0, 1.0)).unwrap_err();
    assert_error!(
        err,
        RecordErrorKind::Link,
        RecordError::Link {
            phase: Phase::Read,
            ..
        }
    );
    assert_eq!(leg_1_commanded_v(&recorder.transport().bus), 0.0);
}

#[test]
fn a_dead_link_reports_that_the_motor_may_not_be_stopped() {
    let faults = Faults::new(FaultConfig {
        drop: 1.0,
        ..FaultConfig::default()
    });
    let bus = bus(&emulator_config(0.0, 0), faults);
    let time = bus.time().clone();
    let mut recorder = recorder(bus, time);
    let err = recorder.record(&plan(10.0, 1.0)).unwrap_err();
    assert_eq!(err.kind(), RecordErrorKind::NotStopped);
    assert!(
        err.to_string().contains("arming the serial timeout"),
        "{err}"
    );
}

/// The paper's step voltages with record lengths that keep a mid-stroke start off both end
/// stops (the fastest, −12 V, travels about 86 mm in 1.45 s).
const STEPS: [(f64, f64); 6] = [
    (-12.0, 1.45),
    (-10.0, 1.8),
    (-5.0, 3.0),
    (5.0, 3.0),
    (10.0, 1.8),
    (12.0, 1.45),
];

/// The paper's six steps recorded with noise and ripple on, each on a fresh emulator, with
/// or without the controller's speed readings.
fn disturbed_records(read_speeds: bool) -> Vec<StepRecord> {
    STEPS
        .iter()
        .enumerate()
        .map(|(i, &(voltage_v, duration_s))| {
            let config = disturbed_config(100 + i as u64);
            let mut plan = plan(voltage_v, duration_s);
            plan.read_speeds = read_speeds;
            let (recording, bus) = record_on(&plan, &config);
            assert!(
                !recording.travel_limited,
                "{voltage_v} V hit the travel limit"
            );
            assert_eq!(leg_1_commanded_v(&bus), 0.0);
            // Through the CSV, as `bench identify` would read the file.
            let mut csv = Vec::new();
            recording.record.write_csv(&mut csv).expect("write CSV");
            StepRecord::from_csv_reader(recording.record.name.clone(), csv.as_slice())
                .expect("read CSV")
        })
        .collect()
}

fn options() -> IdentifyOptions {
    let config = platform_config();
    IdentifyOptions {
        calibration: Calibration {
            mm_per_count: config.actuator.mm_per_count,
            offset_mm: config.actuator.offset_mm,
        },
        ..IdentifyOptions::default()
    }
}

/// Tolerance on the paper method's k1 from steps through the board's duty ramp: the ramp
/// excites eq. 9's oscillation by only g = sinc(ωT/2) of a step's (0.59 at 12 V), so the same
/// noise and ripple move the steady oscillation's k1 by 1/g more; its 95 % interval says so.
const PAPER_RAMPED_K1_TOLERANCE: f64 = 0.05;

fn assert_recovers_the_emulated_plant(id: &Identified) {
    let truth = ActuatorModel::paper();
    let k1_tolerance = match id.method {
        Method::Paper => PAPER_RAMPED_K1_TOLERANCE,
        Method::LeastSquares => 0.03,
    };
    if id.method == Method::Paper {
        assert_k1_in_its_interval(id);
    }
    for (name, got, want, tolerance) in [
        ("a", id.plant.a, truth.a, 0.03),
        ("omega", id.plant.omega, truth.omega, 0.03),
        ("k1", id.plant.k1, truth.k1, k1_tolerance),
        ("k2", id.plant.k2, truth.k2, 0.03),
    ] {
        let err = (got - want).abs() / want;
        assert!(
            err <= tolerance,
            "{}: {name} = {got}, emulated {want} ({:.2} %)",
            id.method,
            err * 100.0
        );
    }
    let dz = DeadZone::PAPER;
    for (edge, got, want) in [
        ("low", id.dead_zone.low_v, dz.low_v),
        ("high", id.dead_zone.high_v, dz.high_v),
    ] {
        assert!(
            (got - want).abs() <= 0.05,
            "{}: {edge} edge {got} V, emulated {want} V",
            id.method
        );
    }
}

/// The emulated k1 lies within the 95 % interval the method reports, and k1 is identified.
fn assert_k1_in_its_interval(id: &Identified) {
    let truth = ActuatorModel::paper().k1;
    let k1 = id.confidence.k1;
    assert!(
        id.confidence.k1_identified,
        "{}: k1 not identified",
        id.method
    );
    assert!(
        k1.low <= truth && truth <= k1.high,
        "{}: emulated k1 {truth} outside the interval [{}, {}]",
        id.method,
        k1.low,
        k1.high
    );
}

/// Relative error of each parameter against the emulated plant, for the printed comparison.
fn errors(id: &Identified) -> String {
    let truth = ActuatorModel::paper();
    let pct = |got: f64, want: f64| (got - want) / want * 100.0;
    let dz = DeadZone::PAPER;
    format!(
        "{}: a {:+.3} %, omega {:+.3} %, k1 {:+.3} %, k2 {:+.3} %, dead zone {:+.4} V / {:+.4} V",
        id.method,
        pct(id.plant.a, truth.a),
        pct(id.plant.omega, truth.omega),
        pct(id.plant.k1, truth.k1),
        pct(id.plant.k2, truth.k2),
        id.dead_zone.low_v - dz.low_v,
        id.dead_zone.high_v - dz.high_v
    )
}

#[test]
fn both_methods_recover_the_emulated_plant_from_steps_recorded_with_noise_and_ripple() {
    for read_speeds in [true, false] {
        let records = disturbed_records(read_speeds);
        assert_eq!(records.iter().all(|r| !r.speeds.is_empty()), read_speeds);
        let outcome = Outcome::identify(&records, &options());
        println!("{}", report(&outcome));
        let paper = outcome.paper.expect("paper method");
        let fitted = outcome.least_squares.expect("least squares");
        println!("against the emulated plant (eq. 16, eq. 14), speeds read: {read_speeds}:");
        println!("  {}", errors(&paper));
        println!("  {}", errors(&fitted));
        assert_recovers_the_emulated_plant(&paper);
        assert_recovers_the_emulated_plant(&fitted);
    }
}

#[test]
fn readings_stamped_late_against_the_step_are_taken_up_by_the_fitted_ramp_start() {
    // Dating each count by its reply's arrival (7 bytes after the request) and the step by its
    // ack (1 byte after) shifts every reading 6 byte times late against the step. On an
    // instantaneous step that costs the least-squares fit over 10 % of k1 (the oscillation's
    // phase moves); through the board's duty ramp the fit also finds when each ramp began
    // (the board's tick phase, which the host cannot see), and that takes up the shift.
    let shift_s = 6.0 * 10.0 / f64::from(BAUD);
    // Counts only: the least-squares fit then works on the stroke.
    let records: Vec<StepRecord> = disturbed_records(false)
        .into_iter()
        .map(|mut record| {
            let step = record.step().expect("one step").index;
            for sample in &mut record.samples[step + 1..] {
                sample.t_s += shift_s;
            }
            record
        })
        .collect();
    let options = options();
    let paper = identify_paper_with(&records, &options).expect("paper method");
    let fitted = identify_least_squares_with(&records, &paper, &options).expect("least squares");
    assert!(records.iter().all(|r| r.ramp.is_some()));
    let k1_error = (fitted.plant.k1 - ActuatorModel::paper().k1).abs() / ActuatorModel::paper().k1;
    assert!(k1_error <= 0.03, "k1 error {:.2} %", k1_error * 100.0);
}

#[test]
fn a_campaign_steps_from_mid_stroke_stays_inside_the_stroke_and_identifies_the_plant() {
    let config = platform_config();
    // The default rest: long enough to read the ringing the moves leave.
    let step = StepPlan {
        rest_s: DEFAULT_REST_S,
        ..plan(12.0, DEFAULT_STEP_S)
    };
    let campaign = CampaignPlan {
        step,
        voltages: DEFAULT_VOLTAGES.to_vec(),
        start_stroke_mm: MID_STROKE_MM,
        stroke_mm: config.actuator.stroke_mm,
        margin_mm: DEFAULT_MARGIN_MM,
    };
    let bus = bus(&disturbed_config(7), Faults::none());
    let time = bus.time().clone();
    let mut recorder = recorder(bus, time);
    let mut seen = 0;
    let steps = recorder
        .record_campaign(&campaign, &mut |_| seen += 1)
        .expect("campaign");
    assert_eq!(seen, 6);
    assert_eq!(
        leg_1_commanded_v(recorder.transport()),
        0.0,
        "duty 0 at the end"
    );
    let voltages: Vec<f64> = steps.iter().map(|s| s.plan.voltage_v).collect();
    assert_eq!(voltages, DEFAULT_VOLTAGES);
    let inside = DEFAULT_MARGIN_MM..=config.actuator.stroke_mm - DEFAULT_MARGIN_MM;
    for s in &steps {
        // Every step starts from mid-stroke and at rest.
        assert!(
            (s.start_mm - campaign.centre_mm()).abs() <= MOVE_TOLERANCE_MM,
            "{} V from {} mm",
            s.plan.voltage_v,
            s.start_mm
        );
        let spread_mm = s.recording.rest_spread_counts as f64 * config.actuator.mm_per_count;
        assert!(spread_mm < REST_DRIFT_WARN_MM, "spread {spread_mm} mm");
        // The encoders read 0 where the leg powered up, at the campaign's start stroke.
        for sample in &s.recording.record.samples {
            let at = MID_STROKE_MM + f64::from(sample.count) * config.actuator.mm_per_count;
            assert!(
                inside.contains(&at),
                "{} V reached {at} mm",
                s.plan.voltage_v
            );
        }
        assert!(!s.recording.record.speeds.is_empty());
    }
    let records: Vec<StepRecord> = steps.into_iter().map(|s| s.recording.record).collect();
    let outcome = Outcome::identify(&records, &options());
    println!("{}", report(&outcome));
    // The campaign's steps are shorter than the paper's (1.5 s, half a second of it steady)
    // and start from the ringing the moves leave, and the duty ramp excites the oscillation
    // less (see PAPER_RAMPED_K1_TOLERANCE), so k1 gets a wide tolerance; the emulated k1 must
    // lie within the paper method's interval (the least-squares one is narrower than the
    // truth when the residuals are not independent, as the ringing's are).
    let truth = ActuatorModel::paper();
    for id in [&outcome.paper, &outcome.least_squares] {
        let id = id.as_ref().expect("a model");
        println!("  {}", errors(id));
        if id.method == Method::Paper {
            assert_k1_in_its_interval(id);
        }
        let k1_tolerance = 0.2;
        for (name, got, want, tolerance) in [
            ("a", id.plant.a, truth.a, 0.03),
            ("k2", id.plant.k2, truth.k2, 0.03),
            ("omega", id.plant.omega, truth.omega, 0.01),
            ("k1", id.plant.k1, truth.k1, k1_tolerance),
        ] {
            let err = (got - want).abs() / want;
            assert!(
                err <= tolerance,
                "{}: {name} = {got} ({:.2} %)",
                id.method,
                err * 100.0
            );
        }
        assert!(id.confidence.k1_identified);
        let dz = DeadZone::PAPER;
        assert!(
            (id.dead_zone.low_v - dz.low_v).abs() <= 0.05,
            "{:?}",
            id.dead_zone
        );
        assert!(
            (id.dead_zone.high_v - dz.high_v).abs() <= 0.05,
            "{:?}",
            id.dead_zone
        );
    }
}

#[test]
fn a_campaign_that_would_start_outside_the_stroke_is_refused_before_anything_is_sent() {
    let config = platform_config();
    let campaign = CampaignPlan {
        step: plan(12.0, DEFAULT_STEP_S),
        voltages: DEFAULT_VOLTAGES.to_vec(),
        start_stroke_mm: 2.0,
        stroke_mm: config.actuator.stroke_mm,
        margin_mm: DEFAULT_MARGIN_MM,
    };
    let bus = bus(&emulator_config(0.0, 0), Faults::none());
    let time = bus.time().clone();
    let mut recorder = recorder(bus, time);
    let err = recorder
        .record_campaign(&campaign, &mut |_| {})
        .unwrap_err();
    assert_eq!(err.kind(), RecordErrorKind::Invalid);
    assert!(err.to_string().contains("start_stroke_mm"), "{err}");
    assert_eq!(recorder.transport().reply_counts(), (0, 0));
}
