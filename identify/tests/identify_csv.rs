//! The step-record CSV format: what is accepted, errors that name the offending line, and records
//! no leg can have made, refused naming the row.

use identify::{
    identify_paper, Calibration, DutyRamp, ErrorKind, IdentifyError, Sample, SpeedReading,
    StepRecord,
};

fn parse(text: &str) -> Result<StepRecord, IdentifyError> {
    StepRecord::from_csv_reader("step.csv", text.as_bytes())
}

fn malformed_line(err: &IdentifyError) -> u64 {
    match err {
        IdentifyError::Malformed { line, .. } => *line,
        other => panic!("expected a malformed-line error, got {other}"),
    }
}

#[test]
fn a_count_that_is_not_an_integer_names_its_line() {
    let err = parse("t_s,voltage_v,count\n0.000,0,10\n0.001,5,11\n0.002,5,12x\n0.003,5,13\n")
        .expect_err("bad count");
    assert_eq!(err.kind(), ErrorKind::Malformed);
    assert_eq!(malformed_line(&err), 4);
    let message = err.to_string();
    assert!(message.contains("step.csv"), "{message}");
    assert!(message.contains("line 4"), "{message}");
    assert!(message.contains("12x"), "{message}");
}

#[test]
fn a_row_with_a_missing_field_names_its_line() {
    let err = parse("t_s,voltage_v,count\n0.000,0,10\n0.001,5\n").expect_err("short row");
    assert_eq!(malformed_line(&err), 3);
    assert!(err.to_string().contains("line 3"), "{err}");
}

#[test]
fn a_wrong_header_names_line_1() {
    let err = parse("time,volts,count\n0.0,0,1\n").expect_err("bad header");
    assert_eq!(malformed_line(&err), 1);
    assert!(err.to_string().contains("t_s,voltage_v,count"), "{err}");
}

#[test]
fn time_that_does_not_increase_names_its_line() {
    let err = parse("t_s,voltage_v,count\n0.000,0,10\n0.002,5,11\n0.002,5,12\n")
        .expect_err("repeated time");
    assert_eq!(malformed_line(&err), 4);
}

#[test]
fn a_voltage_that_is_not_a_number_names_its_line() {
    let err = parse("t_s,voltage_v,count\n0.000,0,10\n0.001,five,11\n").expect_err("bad voltage");
    assert_eq!(malformed_line(&err), 3);
}

#[test]
fn a_header_without_samples_is_an_error() {
    let err = parse("t_s,voltage_v,count\n").expect_err("no samples");
    assert_eq!(err.kind(), ErrorKind::Malformed);
}

fn record(voltages: &[f64]) -> StepRecord {
    StepRecord {
        name: "r".into(),
        samples: voltages
            .iter()
            .enumerate()
            .map(|(i, &v)| Sample {
                t_s: i as f64 * 1e-3,
                voltage_v: v,
                count: i as i32,
            })
            .collect(),
        speeds: Vec::new(),
        ramp: None,
    }
}

#[test]
fn the_step_is_the_first_sample_of_the_final_voltage() {
    let mut volts = vec![0.0; 10];
    volts.extend([-7.5; 30]);
    let step = record(&volts).step().expect("one step");
    assert_eq!(step.index, 10);
    assert_eq!(step.voltage_v, -7.5);
    assert!((step.t0_s - 0.010).abs() < 1e-12);
}

#[test]
fn a_record_with_two_steps_is_rejected() {
    let mut volts = vec![0.0; 5];
    volts.extend([3.0; 10]);
    volts.extend([6.0; 30]);
    let err = record(&volts).step().expect_err("two steps");
    assert_eq!(err.kind(), ErrorKind::BadRecord);
}

#[test]
fn a_record_ending_at_zero_volts_holds_no_step() {
    let err = record(&[0.0; 40]).step().expect_err("no step");
    assert_eq!(err.kind(), ErrorKind::BadRecord);
}

#[test]
fn a_written_record_reads_back_identically() {
    let mut volts = vec![0.0; 3];
    volts.extend([12.0 * 20000.0 / 32767.0; 25]);
    let original = record(&volts);
    let mut csv = Vec::new();
    original.write_csv(&mut csv).expect("write");
    let back = StepRecord::from_csv_reader("r", csv.as_slice()).expect("read");
    assert_eq!(back, original);
}

#[test]
fn speed_readings_go_through_the_csv_beside_the_counts() {
    let mut with_speeds = record(&[0.0, 0.0, 5.0, 5.0]);
    with_speeds.speeds = vec![
        SpeedReading {
            t_s: 0.0005,
            counts_s: 0,
        },
        SpeedReading {
            t_s: 0.0025,
            counts_s: 300,
        },
        SpeedReading {
            t_s: 0.0035,
            counts_s: -600,
        },
    ];
    let mut csv = Vec::new();
    with_speeds.write_csv(&mut csv).expect("write");
    let text = String::from_utf8(csv).expect("utf-8");
    assert!(
        text.starts_with("t_s,voltage_v,count,speed_t_s,speed_counts_s\n"),
        "{text}"
    );
    // The fourth row has no reading: both speed fields are empty.
    assert!(text.trim_end().ends_with("0.003,5,3,,"), "{text}");
    let back = parse(&text).expect("parse");
    assert_eq!(back.samples, with_speeds.samples);
    assert_eq!(back.speeds, with_speeds.speeds);
    // A record without readings keeps the three-column header.
    let mut csv = Vec::new();
    record(&[0.0, 5.0]).write_csv(&mut csv).expect("write");
    assert!(csv.starts_with(b"t_s,voltage_v,count\n"));
}

#[test]
fn a_speed_reading_with_one_field_or_out_of_order_names_its_line() {
    let header = "t_s,voltage_v,count,speed_t_s,speed_counts_s\n";
    let err = parse(&format!("{header}0.000,0,10,0.0005,\n")).expect_err("half a reading");
    assert_eq!(malformed_line(&err), 2);
    assert!(err.to_string().contains("both"), "{err}");
    let err = parse(&format!(
        "{header}0.000,0,10,0.0005,300\n0.001,5,11,0.0004,600\n"
    ))
    .expect_err("speed time going back");
    assert_eq!(malformed_line(&err), 3);
    let err = parse(&format!("{header}0.000,0,10,0.0005,3.5\n")).expect_err("not an integer");
    assert!(err.to_string().contains("speed_counts_s"), "{err}");
}

#[test]
fn the_duty_ramp_goes_through_the_csv_as_a_comment_before_the_header() {
    let mut ramped = record(&[0.0, 0.0, 5.0, 5.0]);
    ramped.ramp = Some(DutyRamp {
        accel_counts_s: 655_360,
        supply_v: 12.0,
    });
    let mut csv = Vec::new();
    ramped.write_csv(&mut csv).expect("write");
    let text = String::from_utf8(csv).expect("utf-8");
    assert!(
        text.starts_with("# duty_accel_counts_s=655360 supply_v=12\nt_s,voltage_v,count\n"),
        "{text}"
    );
    let back = parse(&text).expect("parse");
    assert_eq!(back.samples, ramped.samples);
    assert_eq!(back.ramp, ramped.ramp);
    // 655360 counts/s of 32767 at 12 V: 240 V/s.
    let rate = back.ramp.and_then(|r| r.volts_per_s()).expect("a ramp");
    assert!((rate - 240.007).abs() < 1e-3, "{rate}");
}

#[test]
fn a_record_without_the_comment_is_an_instantaneous_step() {
    let back = parse("t_s,voltage_v,count\n0.000,0,10\n0.001,5,11\n").expect("parse");
    assert_eq!(back.ramp, None);
    let zero = parse("# duty_accel_counts_s=0 supply_v=12\nt_s,voltage_v,count\n0.000,0,10\n")
        .expect("parse");
    assert_eq!(zero.ramp.and_then(|r| r.volts_per_s()), None);
}

#[test]
fn a_ramp_comment_missing_the_supply_or_with_a_bad_value_names_its_line() {
    let err = parse("# recorded on leg 1\n# duty_accel_counts_s=655360\nt_s,voltage_v,count\n")
        .expect_err("no supply");
    assert_eq!(malformed_line(&err), 2);
    assert!(err.to_string().contains("supply_v"), "{err}");
    let err = parse("# duty_accel_counts_s=fast supply_v=12\nt_s,voltage_v,count\n")
        .expect_err("bad accel");
    assert_eq!(malformed_line(&err), 1);
    // Lines after the comments keep their numbers in the file.
    let err = parse("# duty_accel_counts_s=655360 supply_v=12\nt_s,voltage_v,count\n0.0,0,1x\n")
        .expect_err("bad count");
    assert_eq!(malformed_line(&err), 3);
}

/// A record of `rows` rows at 1 kHz stepping to 5 V at row 21, with the counts `count(i)`.
fn record_with_counts(rows: usize, count: impl Fn(usize) -> i32) -> StepRecord {
    let mut text = String::from("t_s,voltage_v,count\n");
    for i in 0..rows {
        let voltage = if i < 20 { 0 } else { 5 };
        text.push_str(&format!("{:.3},{voltage},{}\n", i as f64 * 1e-3, count(i)));
    }
    parse(&text).expect("well-formed CSV")
}

fn impossible_row(err: &IdentifyError) -> usize {
    match err {
        IdentifyError::Impossible { row, .. } => *row,
        other => panic!("expected an impossible-record error, got {other}"),
    }
}

#[test]
fn counts_alternating_by_2_pow_31_are_refused_at_the_second_row() {
    let record = record_with_counts(200, |i| if i % 2 == 0 { i32::MIN } else { i32::MAX });
    let err = record
        .check_physical(&Calibration::EQ8, 200.0)
        .expect_err("no leg moves 3.5 km in a millisecond");
    assert_eq!(err.kind(), ErrorKind::BadRecord);
    assert_eq!(impossible_row(&err), 2);
    let message = err.to_string();
    assert!(message.starts_with("step.csv: row 2: "), "{message}");
    assert!(message.contains("200 mm stroke"), "{message}");
    // The identification refuses it before estimating anything.
    let err = identify_paper(&[record]).expect_err("refused");
    assert_eq!(impossible_row(&err), 2);
}

#[test]
fn counts_that_drift_beyond_the_stroke_are_refused_where_they_leave_it() {
    // 1000 counts (0.813 mm) a row: 100 mm after 123 rows, 220 mm (the stroke and its 10 %
    // tolerance) after 270.6; a record of a leg that covered 150 mm passes.
    let mm_per_row = 1000.0 * Calibration::EQ8.mm_per_count;
    let rows_for = |mm: f64| (mm / mm_per_row) as usize;
    let within = record_with_counts(rows_for(150.0), |i| 1000 * i as i32);
    assert!(within.check_physical(&Calibration::EQ8, 200.0).is_ok());
    let beyond = record_with_counts(400, |i| -1000 * i as i32);
    let err = beyond
        .check_physical(&Calibration::EQ8, 200.0)
        .expect_err("spans 325 mm");
    assert_eq!(impossible_row(&err), rows_for(220.0) + 2);
    // The same counts on a leg of twice the stroke are possible.
    assert!(beyond.check_physical(&Calibration::EQ8, 400.0).is_ok());
}

#[test]
fn a_record_built_with_a_non_finite_time_is_refused_naming_its_row() {
    let mut record = record_with_counts(50, |i| i as i32);
    record.samples[7].t_s = f64::NAN;
    let err = record
        .check_physical(&Calibration::EQ8, 200.0)
        .expect_err("NaN time");
    assert_eq!(impossible_row(&err), 8);
}
