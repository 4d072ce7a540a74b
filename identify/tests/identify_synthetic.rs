//! Both identification methods on synthetic step records made from the analytic step response
//! of eq. 9 with eq. 16's constants and eq. 14's dead zone, quantised to whole encoder counts
//! with seeded Gaussian measurement noise, sampled at 1 kHz.

mod errors;

use errors::assert_error;
use identify::{
    identify_least_squares, identify_least_squares_with, identify_paper, identify_paper_with,
    model_toml, report, run_identify, ActuatorModel, Calibration, Confidence, DeadZone, DutyRamp,
    ErrorKind, Identified, IdentifyError, IdentifyJob, IdentifyOptions, Interval, ModelChoice,
    Outcome, Sample, Side, StepRecord,
};
use plant_emulator::faults::Rng;

/// Gaussian measurement noise on the encoder count before rounding, counts (1 count = 0.813 µm).
const NOISE_COUNTS: f64 = 2.0;
/// Sampling interval, s (1 kHz).
const DT: f64 = 1e-3;
/// Rest before the step, s.
const REST_S: f64 = 0.05;
/// Record length, s.
const DURATION_S: f64 = 3.0;
/// Stroke at rest before each step, mm.
const START_STROKE_MM: f64 = 100.0;
/// The step voltages of the paper's experiment.
const PAPER_STEPS_V: [f64; 6] = [-12.0, -10.0, -5.0, 5.0, 10.0, 12.0];

/// Box-Muller on the emulator's seeded splitmix64 uniforms: a Gaussian source whose values
/// do not depend on a crate's algorithm.
struct Gaussian(Rng);

impl Gaussian {
    fn new(seed: u64) -> Self {
        Self(Rng::new(seed))
    }

    fn sample(&mut self) -> f64 {
        let u1 = self.0.unit().max(f64::MIN_POSITIVE);
        let u2 = self.0.unit();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A step record from rest to `u_d` volts made from the analytic stroke response at 1 kHz.
fn synthetic_step(u_d: f64, noise_counts: f64, seed: u64) -> StepRecord {
    synthetic_step_sampled(u_d, noise_counts, seed, DT)
}

/// A step record sampled every `dt` seconds, at rest for [`REST_S`] before the step.
fn synthetic_step_sampled(u_d: f64, noise_counts: f64, seed: u64, dt: f64) -> StepRecord {
    let n = (DURATION_S / dt).round() as usize + 1;
    synthetic_step_rows(u_d, noise_counts, seed, dt, n)
}

/// A step record of `n` rows sampled every `dt` seconds, at rest for [`REST_S`] first.
fn synthetic_step_rows(u_d: f64, noise_counts: f64, seed: u64, dt: f64, n: usize) -> StepRecord {
    let plant = ActuatorModel::paper();
    let u_e = DeadZone::PAPER.effective(u_d);
    let cal = Calibration::EQ8;
    let mut noise = Gaussian::new(seed);
    let rest = (REST_S / dt).round() as usize;
    let samples = (0..n)
        .map(|i| {
            let tau = (i as f64 - rest as f64) * dt;
            let stroke = START_STROKE_MM + plant.stroke_step_response(u_e, tau);
            let counts =
                (stroke - cal.offset_mm) / cal.mm_per_count + noise_counts * noise.sample();
            Sample {
                t_s: i as f64 * dt,
                voltage_v: if i >= rest { u_d } else { 0.0 },
                count: counts.round() as i32,
            }
        })
        .collect();
    StepRecord {
        name: format!("synthetic {u_d:+} V"),
        samples,
        speeds: Vec::new(),
        ramp: None,
    }
}

/// The paper's six steps, each through a CSV round trip as a recorder would store it.
fn paper_steps(noise_counts: f64, seed: u64) -> Vec<StepRecord> {
    six_steps_through_csv(seed, |u, seed| synthetic_step(u, noise_counts, seed))
}

/// `step` at each of the paper's six voltages (seeds `seed`, `seed + 1`, ...), each written to
/// a CSV and read back.
fn six_steps_through_csv(seed: u64, step: impl Fn(f64, u64) -> StepRecord) -> Vec<StepRecord> {
    PAPER_STEPS_V
        .iter()
        .enumerate()
        .map(|(i, &u)| {
            let record = step(u, seed + i as u64);
            let mut csv = Vec::new();
            record.write_csv(&mut csv).expect("write CSV");
            StepRecord::from_csv_reader(record.name.clone(), csv.as_slice()).expect("read CSV")
        })
        .collect()
}

fn assert_within(what: &str, got: f64, want: f64, relative: f64) {
    let err = (got - want).abs() / want.abs();
    assert!(
        err <= relative,
        "{what}: got {got}, want {want} (error {:.2} % > {:.2} %)",
        err * 100.0,
        relative * 100.0
    );
}

fn assert_recovers_paper_model(id: &Identified) {
    let truth = ActuatorModel::paper();
    assert_within("a", id.plant.a, truth.a, 0.03);
    assert_within("omega", id.plant.omega, truth.omega, 0.03);
    assert_within("k1", id.plant.k1, truth.k1, 0.03);
    assert_within("k2", id.plant.k2, truth.k2, 0.03);
    let dz = DeadZone::PAPER;
    assert!(
        (id.dead_zone.low_v - dz.low_v).abs() <= 0.05,
        "low edge {} V, want {} V",
        id.dead_zone.low_v,
        dz.low_v
    );
    assert!(
        (id.dead_zone.high_v - dz.high_v).abs() <= 0.05,
        "high edge {} V, want {} V",
        id.dead_zone.high_v,
        dz.high_v
    );
}

/// Stroke RMS the measurement itself carries: Gaussian noise plus rounding, in mm.
fn measurement_rms_mm(noise_counts: f64) -> f64 {
    (noise_counts * noise_counts + 1.0 / 12.0).sqrt() * Calibration::EQ8.mm_per_count
}

/// The factory default duty acceleration of a RoboClaw, duty counts/s (0 to full in 50 ms).
const FACTORY_DUTY_ACCEL: u32 = 655_360;

/// Supply voltage of the synthetic board, V: full duty applies this.
const SUPPLY_V: f64 = 12.0;

/// Integration step of the ramped simulation, s.
const SIM_DT: f64 = 1e-5;

/// A step record from rest to `u_d` volts through a board that ramps its duty at `accel` duty
/// counts/s: eq. 9 integrated by RK4 (first-order part v1' = −a·v1 + k2·u_E, second-order
/// part v2'' = ω²·(k1·u_E − v2)) with u_E eq. 14's effective voltage of the ramped applied
/// voltage, sampled at 1 kHz; independent of the closed forms the estimators use.
fn ramped_step(u_d: f64, accel: u32, noise_counts: f64, seed: u64) -> StepRecord {
    let plant = ActuatorModel::paper();
    let cal = Calibration::EQ8;
    let rate = f64::from(accel) / 32767.0 * SUPPLY_V;
    let u_e = |tau: f64| {
        let applied = u_d.signum() * (rate * tau.max(0.0)).min(u_d.abs());
        DeadZone::PAPER.effective(applied)
    };
    let derivative = |tau: f64, x: [f64; 4]| {
        let u = u_e(tau);
        [
            x[1] + x[2],
            -plant.a * x[1] + plant.k2 * u,
            x[3],
            plant.omega * plant.omega * (plant.k1 * u - x[2]),
        ]
    };
    let mut noise = Gaussian::new(seed);
    let n = (DURATION_S / DT).round() as usize + 1;
    let rest = (REST_S / DT).round() as usize;
    let per_sample = (DT / SIM_DT).round() as usize;
    let mut x = [START_STROKE_MM, 0.0, 0.0, 0.0];
    let mut samples = Vec::with_capacity(n);
    for i in 0..n {
        let tau = (i as f64 - rest as f64) * DT;
        let counts = (x[0] - cal.offset_mm) / cal.mm_per_count + noise_counts * noise.sample();
        samples.push(Sample {
            t_s: i as f64 * DT,
            voltage_v: if i >= rest { u_d } else { 0.0 },
            count: counts.round() as i32,
        });
        for k in 0..per_sample {
            let t = tau + k as f64 * SIM_DT;
            let add = |x: [f64; 4], d: [f64; 4], h: f64| std::array::from_fn(|j| x[j] + h * d[j]);
            let k1 = derivative(t, x);
            let k2 = derivative(t + SIM_DT / 2.0, add(x, k1, SIM_DT / 2.0));
            let k3 = derivative(t + SIM_DT / 2.0, add(x, k2, SIM_DT / 2.0));
            let k4 = derivative(t + SIM_DT, add(x, k3, SIM_DT));
            x = std::array::from_fn(|j| {
                x[j] + SIM_DT / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            });
        }
    }
    StepRecord {
        name: format!("ramped {u_d:+} V"),
        samples,
        speeds: Vec::new(),
        ramp: Some(DutyRamp {
            accel_counts_s: accel,
            supply_v: SUPPLY_V,
        }),
    }
}

/// The paper's six steps through the factory duty ramp, each through a CSV round trip.
fn ramped_paper_steps(noise_counts: f64, seed: u64) -> Vec<StepRecord> {
    six_steps_through_csv(seed, |u, seed| {
        ramped_step(u, FACTORY_DUTY_ACCEL, noise_counts, seed)
    })
}

#[test]
fn both_methods_recover_eq_16_constants_from_steps_through_the_board_s_duty_ramp() {
    let records = ramped_paper_steps(NOISE_COUNTS, 11);
    assert!(
        records.iter().all(|r| r.ramp.is_some()),
        "the CSV keeps the ramp"
    );
    let paper = identify_paper(&records).expect("paper method");
    assert_recovers_paper_model(&paper);
    let fitted = identify_least_squares(&records, &paper).expect("least squares");
    assert_recovers_paper_model(&fitted);
}

#[test]
fn taking_a_ramped_step_as_instantaneous_reads_the_pole_low() {
    // The same records with the ramp forgotten (as an old record reads): the transient
    // eq. 12 reads a from is partly the ramp's, and a comes out well below the truth.
    let records: Vec<StepRecord> = ramped_paper_steps(NOISE_COUNTS, 11)
        .into_iter()
        .map(|r| StepRecord { ramp: None, ..r })
        .collect();
    let paper = identify_paper(&records).expect("paper method");
    let truth = ActuatorModel::paper();
    assert!(
        paper.plant.a < 0.9 * truth.a,
        "a = {} against {}: the ramp should bias it low",
        paper.plant.a,
        truth.a
    );
}

#[test]
fn paper_method_recovers_eq_16_constants_and_dead_zone_from_noisy_steps() {
    let records = paper_steps(NOISE_COUNTS, 1);
    let id = identify_paper(&records).expect("paper method");
    assert_recovers_paper_model(&id);
    assert!(id.steps.iter().all(|s| !s.stalled));
}

#[test]
fn least_squares_from_the_paper_estimate_recovers_eq_16_constants_and_dead_zone() {
    let records = paper_steps(NOISE_COUNTS, 1);
    let paper = identify_paper(&records).expect("paper method");
    let fitted = identify_least_squares(&records, &paper).expect("least squares");
    assert_recovers_paper_model(&fitted);
}

#[test]
fn least_squares_fits_the_stroke_down_to_the_measurement_noise() {
    let records = paper_steps(NOISE_COUNTS, 1);
    let paper = identify_paper(&records).expect("paper method");
    let fitted = identify_least_squares(&records, &paper).expect("least squares");
    let floor = measurement_rms_mm(NOISE_COUNTS);
    assert!(
        fitted.fit.stroke_rms_mm <= 1.05 * floor,
        "stroke RMS {} mm, measurement noise {floor} mm",
        fitted.fit.stroke_rms_mm
    );
    assert!(fitted.fit.stroke_rms_mm <= paper.fit.stroke_rms_mm);
    assert!(fitted.fit.speed_rms_mm_s <= paper.fit.speed_rms_mm_s * 1.001);
}

#[test]
fn least_squares_converges_from_a_start_several_percent_off() {
    let records = paper_steps(NOISE_COUNTS, 5);
    let truth = ActuatorModel::paper();
    let start = Identified {
        plant: ActuatorModel {
            a: truth.a * 1.15,
            omega: truth.omega * 1.002,
            k1: truth.k1 * 0.8,
            k2: truth.k2 * 0.9,
        },
        dead_zone: DeadZone {
            low_v: DeadZone::PAPER.low_v - 0.2,
            high_v: DeadZone::PAPER.high_v + 0.2,
        },
        ..identify_paper(&records).expect("paper method")
    };
    let fitted = identify_least_squares(&records, &start).expect("least squares");
    assert_recovers_paper_model(&fitted);
}

#[test]
fn both_methods_work_on_records_sampled_at_the_100_hz_control_rate() {
    let records: Vec<StepRecord> = PAPER_STEPS_V
        .iter()
        .enumerate()
        .map(|(i, &u)| synthetic_step_sampled(u, NOISE_COUNTS, 50 + i as u64, 0.01))
        .collect();
    let paper = identify_paper(&records).expect("paper method");
    assert_recovers_paper_model(&paper);
    let fitted = identify_least_squares(&records, &paper).expect("least squares");
    assert_recovers_paper_model(&fitted);
}

#[test]
fn a_step_inside_the_dead_zone_is_reported_stalled_and_left_out() {
    let mut records = paper_steps(NOISE_COUNTS, 11);
    records.push(synthetic_step(1.0, NOISE_COUNTS, 99));
    let id = identify_paper(&records).expect("paper method");
    let stalled: Vec<f64> = id
        .steps
        .iter()
        .filter(|s| s.stalled)
        .map(|s| s.voltage_v)
        .collect();
    assert_eq!(stalled, vec![1.0]);
    assert_recovers_paper_model(&id);
}

#[test]
fn known_dead_zone_lets_two_steps_identify_the_dynamics() {
    let records = vec![
        synthetic_step(-12.0, NOISE_COUNTS, 21),
        synthetic_step(10.0, NOISE_COUNTS, 22),
    ];
    assert_both_recover_with_the_dead_zone_given(&records);
}

/// Both methods on `records` with eq. 14's dead zone given: each keeps it and recovers eq. 16's
/// constants; gives the paper method's model and the least-squares one.
fn assert_both_recover_with_the_dead_zone_given(records: &[StepRecord]) -> [Identified; 2] {
    let options = IdentifyOptions {
        dead_zone: Some(DeadZone::PAPER),
        ..IdentifyOptions::default()
    };
    let paper = identify_paper_with(records, &options).expect("paper method");
    let fitted = identify_least_squares_with(records, &paper, &options).expect("least squares");
    for id in [&paper, &fitted] {
        assert_eq!(id.dead_zone, DeadZone::PAPER);
        assert_recovers_paper_model(id);
    }
    [paper, fitted]
}

#[test]
fn records_of_20000_rows_identify_the_plant_as_short_ones_do() {
    // 20 s at 1 kHz each, at voltages low enough to stay inside the 200 mm stroke: windows
    // long enough that ω is searched coarse to fine.
    let records: Vec<StepRecord> = [(3.5, 31), (-2.9, 32)]
        .into_iter()
        .map(|(u, seed)| synthetic_step_rows(u, NOISE_COUNTS, seed, DT, 20_000))
        .collect();
    for id in assert_both_recover_with_the_dead_zone_given(&records) {
        // Twenty seconds of oscillation pin ω far tighter than a 3 s record does.
        assert_within("omega", id.plant.omega, ActuatorModel::paper().omega, 0.001);
    }
}

#[test]
fn one_voltage_per_side_cannot_locate_the_dead_zone() {
    let records = vec![
        synthetic_step(-12.0, NOISE_COUNTS, 31),
        synthetic_step(5.0, NOISE_COUNTS, 32),
        synthetic_step(12.0, NOISE_COUNTS, 33),
    ];
    let err = identify_paper(&records).expect_err("one negative step");
    assert_error!(
        err,
        ErrorKind::Insufficient,
        IdentifyError::TooFewSteps {
            side: Side::Negative,
            found: 1
        }
    );
}

#[test]
fn model_toml_uses_the_platform_config_key_names() {
    let records = paper_steps(NOISE_COUNTS, 1);
    let paper = identify_paper(&records).expect("paper method");
    let text = model_toml(&paper, records.len()).expect("serialise");
    let value: toml::Table = toml::from_str(&text).expect("parse model TOML");
    let plant = value["plant"].as_table().expect("[plant]");
    let actuator = value["actuator"].as_table().expect("[actuator]");
    assert_eq!(plant["a"].as_float(), Some(paper.plant.a));
    assert_eq!(plant["omega"].as_float(), Some(paper.plant.omega));
    assert_eq!(plant["k1"].as_float(), Some(paper.plant.k1));
    assert_eq!(plant["k2"].as_float(), Some(paper.plant.k2));
    assert_eq!(
        actuator["dead_zone_low_v"].as_float(),
        Some(paper.dead_zone.low_v)
    );
    assert_eq!(
        actuator["dead_zone_high_v"].as_float(),
        Some(paper.dead_zone.high_v)
    );
}

#[test]
fn run_identify_reads_csv_files_and_writes_the_model_file() {
    let dir = std::env::temp_dir().join(format!("bench-identify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut paths = Vec::new();
    for (i, record) in paper_steps(NOISE_COUNTS, 41).iter().enumerate() {
        let path = dir.join(format!("step{i}.csv"));
        let file = std::fs::File::create(&path).expect("create CSV");
        record.write_csv(file).expect("write CSV");
        paths.push(path);
    }
    let out = dir.join("model.toml");
    let job = IdentifyJob {
        records: paths,
        config: Some(concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml").into()),
        out: Some(out.clone()),
        model: ModelChoice::LeastSquares,
        settle_s: 1.0,
        speed_half_span_s: 0.005,
        speed_window_s: 0.0,
        dead_zone_low_v: None,
        dead_zone_high_v: None,
    };
    run_identify(&job, &mut ()).expect("run_identify");
    let text = std::fs::read_to_string(&out).expect("model file");
    let model: identify::ModelFile = toml::from_str(&text).expect("model TOML");
    std::fs::remove_dir_all(&dir).expect("clean temp dir");
    assert_within("a", model.plant.a, ActuatorModel::paper().a, 0.03);
    assert!((model.dead_zone().high_v - DeadZone::PAPER.high_v).abs() <= 0.05);
}

#[test]
fn a_method_that_fails_leaves_the_others_model_and_best_picks_one_that_succeeded() {
    let records = paper_steps(NOISE_COUNTS, 3);
    let paper = identify_paper(&records).expect("paper method");
    let outcome = Outcome {
        paper: Ok(paper.clone()),
        least_squares: Err(IdentifyError::NotConverged {
            iterations: 200,
            cost: 1.0,
        }),
    };
    assert_eq!(outcome.chosen(ModelChoice::Best).expect("best"), &paper);
    assert!(outcome.chosen(ModelChoice::LeastSquares).is_err());
    let text = report(&outcome);
    assert!(text.contains("a = "), "{text}");
    assert!(
        text.contains(
            "least squares (prediction error): no model: least-squares fit did not converge"
        ),
        "{text}"
    );
    // Records that end before any steady window fail the paper method, and so the fit, which
    // starts from it, says so; nothing is chosen.
    let flat: Vec<StepRecord> = records
        .iter()
        .map(|r| {
            let mut r = r.clone();
            r.samples.truncate(r.step().expect("step").index + 30);
            r
        })
        .collect();
    let outcome = Outcome::identify(&flat, &IdentifyOptions::default());
    assert!(outcome.paper.is_err());
    let err = outcome.least_squares.as_ref().expect_err("no start");
    assert_eq!(err.kind(), ErrorKind::Insufficient);
    assert!(err.to_string().contains("paper method failed"), "{err}");
    assert!(outcome.chosen(ModelChoice::Best).is_err());
}

#[test]
fn a_k1_not_identified_is_written_as_zero_and_marked_with_its_interval() {
    let records = paper_steps(NOISE_COUNTS, 1);
    let mut model = identify_paper(&records).expect("paper method");
    model.plant.k1 = 0.0;
    model.confidence = Confidence {
        k1_estimate: 0.02,
        k1: Interval {
            low: -0.07,
            high: 0.11,
        },
        k1_identified: false,
        ..model.confidence
    };
    let text = model_toml(&model, records.len()).expect("serialise");
    assert!(text.contains("k1 not identified"), "{text}");
    assert!(text.contains("[-0.070000, 0.110000]"), "{text}");
    let value: toml::Table = toml::from_str(&text).expect("parse model TOML");
    assert_eq!(value["plant"]["k1"].as_float(), Some(0.0));
    let outcome = Outcome {
        paper: Ok(model),
        least_squares: Err(IdentifyError::NoStart {
            reason: "test".into(),
        }),
    };
    assert!(report(&outcome).contains("k1 not identified"));
}

#[test]
fn k1_comes_with_an_interval_that_holds_the_truth() {
    let records = paper_steps(NOISE_COUNTS, 7);
    let paper = identify_paper(&records).expect("paper method");
    let c = paper.confidence;
    let truth = ActuatorModel::paper();
    assert!(c.k1_identified);
    assert!(c.k1.low <= truth.k1 && truth.k1 <= c.k1.high, "{:?}", c.k1);
    assert!(
        c.omega.low <= truth.omega && truth.omega <= c.omega.high,
        "{:?}",
        c.omega
    );
    assert_eq!(paper.plant.k1, c.k1_estimate);
}
