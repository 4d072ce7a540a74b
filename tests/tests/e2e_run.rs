//! `platform-ctl run` against `plant-emulator` on a pty, both the real binaries: a 50 mm heave
//! step converges with a telemetry row per cycle, and with 2 % of the replies dropped and 2 %
//! corrupted it still completes, counts its retries, and never takes a corrupted reply for a
//! measurement (the telemetry is checked count for count against the emulator's own trace);
//! with stray bytes before replies and replies stalled past the reply timeout (whose tails
//! arrive while the host retries) it still completes, converges and takes no stale or
//! corrupted value.

use std::time::Duration;

use plant_emulator::TraceRecord;
use platform_ctl::TelemetryRow;
use roboclaw_driver::{Command, Request};
use stewart_hil_tests::trace::{self, FAULT_CORRUPTED, FAULT_DELIVERED, FAULT_DROPPED};
use stewart_hil_tests::{as_strs, Counters, LegMap, PlatformCtl, Rig};

/// Run length: the step settles in about 1.5 s, so 3 s shows it settled and stays short.
const DURATION_S: &str = "3";
/// Heave of the step, mm.
const STEP_MM: f64 = 50.0;
/// Home height of the plate centre in the shipped config, mm.
const HOME_Z_MM: f64 = 350.0;
/// Longest a 3 s run may take from start to exit.
const RUN_LIMIT: Duration = Duration::from_secs(30);

/// Asserts the run ended at the step's target: every leg within 2 % of its move, the plate
/// centre within 2 % of the heave.
fn assert_converged(rows: &[TelemetryRow]) {
    let first = rows.iter().find(|r| !r.failed).expect("a measured cycle");
    let last = rows.last().expect("rows");
    assert!(!last.failed, "the last cycle measured");
    for leg in 0..6 {
        let moved = last.setpoint_mm[leg] - first.measured_mm[leg];
        assert!(moved.abs() > 20.0, "leg {} was asked to move", leg + 1);
        let error = last.setpoint_mm[leg] - last.measured_mm[leg];
        assert!(
            error.abs() < 0.02 * moved.abs(),
            "leg {}: {error} mm left of a {moved} mm move",
            leg + 1
        );
    }
    let z = last.pose.expect("pose estimated").z;
    assert!(
        (z - (HOME_Z_MM + STEP_MM)).abs() < 0.02 * STEP_MM,
        "plate centre ended at z = {z} mm"
    );
}

/// Asserts there is one row per cycle, numbered 0, 1, 2, ... with no gap. How many cycles a
/// shared machine fits into the run is not asserted (146 of 300 were seen with the suite's
/// other tests running): that the legs converged (`assert_converged`) is what must hold.
fn assert_row_per_cycle(rows: &[TelemetryRow], counters: &Counters) {
    assert_eq!(rows.len() as u64, counters.cycles, "one row per cycle");
    assert!(!rows.is_empty(), "the loop ran");
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row.cycle, k as u64, "row {k} is cycle {}", row.cycle);
    }
}

/// Asserts every measured length in the telemetry is the length of a count the emulator sent
/// intact, in the order it sent them: the measurements are a subsequence of the intact cmd 78
/// replies, per controller. A corrupted reply accepted as a measurement would break the
/// sequence (its count is one the emulator never sent intact at that point). Returns how many
/// rows were checked.
fn assert_measurements_are_intact_replies(
    rows: &[TelemetryRow],
    records: &[TraceRecord],
    legs: &LegMap,
) -> usize {
    let replies = trace::encoder_replies(records).expect("cmd 78 replies decode");
    for (addr, list) in &replies {
        for reply in list {
            assert_eq!(
                reply.wire_counts_if_valid, None,
                "a corrupted reply to {addr:#04X} still passes its CRC"
            );
        }
    }
    let mut next = vec![0_usize; legs.controllers.len()];
    let mut checked = 0;
    for row in rows.iter().filter(|r| !r.failed) {
        for (slot, (addr, [l1, l2])) in legs.controllers.iter().enumerate() {
            let list = &replies[addr];
            let found = list[next[slot]..].iter().position(|r| {
                r.intact
                    && legs.matches(row.measured_mm[*l1], r.counts.0)
                    && legs.matches(row.measured_mm[*l2], r.counts.1)
            });
            let Some(offset) = found else {
                panic!(
                    "cycle {}: legs {} and {} measured {} and {} mm, which is no intact cmd 78 \
                     reply of {addr:#04X} after the previous cycle's",
                    row.cycle,
                    l1 + 1,
                    l2 + 1,
                    row.measured_mm[*l1],
                    row.measured_mm[*l2]
                );
            };
            next[slot] += offset + 1;
        }
        checked += 1;
    }
    checked
}

/// Retries as the emulator saw them: requests repeated byte for byte, counted from the first
/// cycle's encoder read on (the summary counts the loop and the final stop, not start-up).
fn resends_in_loop(records: &[TraceRecord]) -> u64 {
    let sent = trace::requests(records).expect("requests decode");
    let first_cycle = sent
        .iter()
        .position(|s| s.request == Request::ReadEncoders)
        .expect("the loop read the encoders");
    trace::resends(&sent[first_cycle..])
}

/// Checks that the summary's retries are the resends the emulator saw. A cycle that fails on
/// the first controller's encoder read ends with that request, and the next cycle opens with
/// the same bytes: a repeat that is no retry, at most one per failed cycle.
fn assert_resends_are_the_retries(records: &[TraceRecord], counters: &Counters) {
    let resends = resends_in_loop(records);
    assert!(
        (counters.retries..=counters.retries + counters.failed_cycles).contains(&resends),
        "the emulator saw {resends} resends; the summary counts {counters:?}"
    );
}

/// Runs the dz = 50 step on `emulator`, stops it, and checks the run completed with one
/// telemetry row per cycle; returns the summary's counters and the rows.
fn completed_step(
    rig: &Rig,
    emulator: stewart_hil_tests::EmulatorProcess,
) -> (Counters, Vec<platform_ctl::TelemetryRow>) {
    let args = rig.run_args(&emulator.port(), "dz=50", DURATION_S);
    let done = PlatformCtl::run(rig.scratch.dir(), &as_strs(&args), RUN_LIMIT).expect("run ends");
    emulator.terminate().expect("emulator stops");
    assert!(done.status.success(), "{}", done.output());
    assert!(done.stdout.contains("run completed"), "{}", done.output());
    let counters = Counters::parse(&done.stdout).expect("summary");
    let rows = rig.rows().expect("telemetry");
    assert_row_per_cycle(&rows, &counters);
    (counters, rows)
}

#[test]
fn heave_step_of_50_mm_completes_converges_and_logs_a_row_per_cycle() {
    let rig = Rig::new("step", &[]).expect("rig");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let (counters, rows) = completed_step(&rig, emulator);
    assert_eq!(counters.failed_cycles, 0);
    assert!(rows.iter().all(|r| !r.failed), "no cycle failed");
    assert_converged(&rows);
    let records = rig.trace().expect("trace");
    let checked = assert_measurements_are_intact_replies(&rows, &records, &rig.legs().unwrap());
    assert_eq!(checked, rows.len());
    assert_resends_are_the_retries(&records, &counters);
}

#[test]
fn with_2_percent_dropped_and_2_percent_corrupted_replies_the_run_completes_counts_retries_and_accepts_no_corrupted_value(
) {
    let rig = Rig::new("faults", &[]).expect("rig");
    let emulator = rig
        .emulator(&["--seed", "7", "--drop", "0.02", "--corrupt", "0.02"])
        .expect("emulator ready");
    let args = rig.run_args(&emulator.port(), "dz=50", DURATION_S);
    let done = PlatformCtl::run(rig.scratch.dir(), &as_strs(&args), RUN_LIMIT).expect("run ends");
    emulator.terminate().expect("emulator stops");
    assert!(done.status.success(), "{}", done.output());
    let counters = Counters::parse(&done.stdout).expect("summary");
    let rows = rig.rows().expect("telemetry");
    assert_row_per_cycle(&rows, &counters);
    assert_converged(&rows);

    let records = rig.trace().expect("trace");
    let faults = trace::fault_counts(&records);
    let dropped = faults.get(FAULT_DROPPED).copied().unwrap_or(0);
    let corrupted = faults.get(FAULT_CORRUPTED).copied().unwrap_or(0);
    assert!(
        dropped > 10 && corrupted > 10,
        "faults injected: {faults:?}"
    );
    let corrupted_reads = records
        .iter()
        .filter(|r| {
            r.cmd == Command::ReadEncoders.number() && r.fault.as_deref() == Some(FAULT_CORRUPTED)
        })
        .count();
    assert!(corrupted_reads > 0, "some encoder replies were corrupted");

    // Every lost or corrupted reply costs a retry (or, three in a row, a failed cycle).
    assert!(
        counters.retries + 3 * counters.failed_cycles >= dropped + corrupted - 20,
        "{counters:?} for {faults:?}"
    );
    assert_resends_are_the_retries(&records, &counters);
    let last = rows.last().expect("rows");
    assert!(last.retries > 0 && last.retries <= counters.retries);

    let checked = assert_measurements_are_intact_replies(&rows, &records, &rig.legs().unwrap());
    assert_eq!(checked as u64, counters.cycles - counters.failed_cycles);
    eprintln!(
        "faults {faults:?}; {counters:?}; {checked} measured cycles traced to intact replies"
    );
}

#[test]
fn with_stray_bytes_before_replies_and_replies_stalled_past_the_timeout_the_run_completes_converges_and_accepts_no_stale_or_corrupted_value(
) {
    let rig = Rig::new("garbage-stall", &[]).expect("rig");
    // 30 ms stalls: longer than the 20 ms reply timeout, so the rest of the reply arrives
    // after the host gave up on it, while it drains or retries.
    let emulator = rig
        .emulator(&[
            "--seed",
            "11",
            "--garbage",
            "0.02",
            "--stall-ms",
            "30",
            "--stall",
            "0.01",
        ])
        .expect("emulator ready");
    let (counters, rows) = completed_step(&rig, emulator);
    assert_converged(&rows);

    let records = rig.trace().expect("trace");
    let faults = trace::fault_counts(&records);
    let delivered = faults.get(FAULT_DELIVERED).copied().unwrap_or(0);
    assert!(delivered > 20, "faults injected: {faults:?}");
    let disturbed_reads = records
        .iter()
        .filter(|r| {
            r.cmd == Command::ReadEncoders.number() && r.fault.as_deref() == Some(FAULT_DELIVERED)
        })
        .count();
    assert!(
        disturbed_reads > 0,
        "some encoder replies came late or after stray bytes"
    );
    assert!(counters.retries > 0, "{counters:?} for {faults:?}");
    assert_resends_are_the_retries(&records, &counters);

    // Every measurement is an intact cmd 78 reply, later than the previous cycle's: neither
    // a reply spoilt by stray bytes or a late tail, nor an older reply taken for a newer one.
    let checked = assert_measurements_are_intact_replies(&rows, &records, &rig.legs().unwrap());
    assert_eq!(checked as u64, counters.cycles - counters.failed_cycles);
    eprintln!(
        "faults {faults:?}; {counters:?}; {checked} measured cycles traced to intact replies"
    );
}
