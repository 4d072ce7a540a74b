//! Small soaks (20,000 transactions) in the normal suite: driver transactions through the host
//! client against the emulated controllers on the in-memory bus, with seeded reply faults.
//! Each transaction must end as a correct value or a typed error, none silently wrong; the same
//! seed gives the same counts.

use std::time::Duration;

use bench::host::soak::{soak, Outcome, SoakError, SoakReport};
use plant_emulator::{EmulatorConfig, FaultConfig};
use roboclaw_driver::ErrorKind;

const TRANSACTIONS: u64 = 20_000;

fn config() -> EmulatorConfig {
    EmulatorConfig::from_toml_str(include_str!("../../config/platform.toml")).expect("config")
}

/// Faults that leave no reply bytes on the wire once an attempt has failed: lost replies,
/// flipped bits, and stalls shorter than the 20 ms reply timeout.
fn faults_within_an_attempt(seed: u64) -> FaultConfig {
    FaultConfig {
        seed,
        drop: 0.02,
        corrupt: 0.02,
        garbage: 0.0,
        stall: Duration::from_millis(10),
        stall_p: 0.02,
    }
}

/// Every fault kind, including stray bytes before a reply and stalls past the reply timeout,
/// which leave the rest of a reply arriving after the client gave up on it.
fn every_fault(seed: u64) -> FaultConfig {
    FaultConfig {
        seed,
        drop: 0.02,
        corrupt: 0.02,
        garbage: 0.02,
        stall: Duration::from_millis(25),
        stall_p: 0.02,
    }
}

/// Asserts the report's invariants: one outcome per transaction, only the error kinds a faulty
/// line gives, and no value silently wrong.
fn assert_sound(report: &SoakReport) {
    assert_eq!(report.reads + report.writes, TRANSACTIONS);
    let counted: u64 = report.outcomes.values().sum();
    assert_eq!(counted, TRANSACTIONS, "every transaction has one outcome");
    let typed: u64 = [
        ErrorKind::Timeout,
        ErrorKind::Crc,
        ErrorKind::BadAck,
        ErrorKind::Protocol,
    ]
    .iter()
    .map(|&k| report.count(Outcome::Error(k)))
    .sum();
    assert_eq!(typed, report.errors(), "{report}");
    assert_eq!(report.silently_wrong, 0, "{report}");
}

#[test]
fn lost_corrupted_and_delayed_replies_end_correct_or_as_typed_errors_and_none_silently_wrong() {
    let report = soak(&config(), faults_within_an_attempt(11), TRANSACTIONS, 11).expect("soak");
    assert_sound(&report);
    for fault in ["dropped", "corrupted", "delivered"] {
        assert!(
            report.faults.get(fault).copied().unwrap_or(0) > 200,
            "{report}"
        );
    }
    // Each lost or corrupted reply costs a retry, unless it was a transaction's last attempt.
    let faulted = report.faults["dropped"] + report.faults["corrupted"];
    assert!(report.retries + 3 * report.errors() >= faulted, "{report}");
    assert!(report.errors() < TRANSACTIONS / 200, "{report}");
}

#[test]
fn every_fault_kind_ends_correct_or_as_typed_errors_and_none_silently_wrong() {
    // Stray bytes before a reply and stalls past the timeout leave bytes arriving after the
    // client gave up on a reply; it drains them before it resends.
    let report = soak(&config(), every_fault(11), TRANSACTIONS, 11).expect("soak");
    assert_sound(&report);
    assert!(
        report.faults.get("delivered").copied().unwrap_or(0) > 400,
        "{report}"
    );
    assert!(report.drained_bytes > 0, "{report}");
    // A stall longer than the timeout plus the drain's quiet costs two attempts (the tail
    // spoils the retry too), so errors stay above three independent faults in a row.
    assert!(report.errors() < TRANSACTIONS / 200, "{report}");
}

#[test]
fn the_same_seed_gives_the_same_soak() {
    let a = soak(&config(), every_fault(5), 3000, 5).expect("soak runs");
    let b = soak(&config(), every_fault(5), 3000, 5).expect("soak runs");
    assert_eq!(a.outcomes, b.outcomes);
    assert_eq!(a.faults, b.faults);
    assert_eq!((a.attempts, a.retries), (b.attempts, b.retries));
    assert_eq!(a.virtual_time, b.virtual_time);
}

#[test]
fn a_soak_of_zero_transactions_is_refused_not_reported_as_passed() {
    // Zero transactions check nothing; a report of "0 silently wrong" would read as a pass.
    let err = soak(&config(), every_fault(5), 0, 5).expect_err("nothing to check");
    assert!(matches!(err, SoakError::NoTransactions), "{err}");
}

#[test]
fn bench_soak_with_zero_transactions_exits_non_zero_with_a_one_line_reason() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(["soak", "--transactions", "0", "--config"])
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/platform.toml"
        ))
        .output()
        .expect("bench runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(
        stderr,
        "bench: error: --transactions must be at least 1 (0 checks nothing)\n"
    );
    assert!(out.stdout.is_empty(), "no report is printed");
}
