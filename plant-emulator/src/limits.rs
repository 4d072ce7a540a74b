//! The bounds of the emulator's line and fault parameters, with a parser for each as the
//! command lines (`plant-emulator`, `bench soak`) take it: every value a parser accepts is one
//! the line model holds and a client of this workspace can meet.
//!
//! Why these bounds: no client here waits longer than 1 s for a reply (the `roboclaw` CLI's
//! longest `--timeout-ms`; the control loop waits tens of ms), so a stall or a reply latency
//! beyond ten times that tests nothing a drop does not, and only ties up the line. A spin
//! window longer than a byte time at the slowest baud (4.2 ms at 2400) only burns CPU time.

pub use roboclaw_driver::{parse_baud, BAUD_RATES};

/// Longest pause mid-reply, ms (`--stall-ms`).
pub const MAX_STALL_MS: u64 = 10_000;
/// Longest extra delay before each reply, µs (`--latency-us`).
pub const MAX_LATENCY_US: u64 = 10_000_000;
/// Longest busy-wait window around a reply, µs (`--spin-us`).
pub const MAX_SPIN_US: u64 = 10_000;

/// Parses a whole number of `unit`s at most `max` (`unit` is "ms" or "us").
fn parse_at_most(s: &str, max: u64, unit: &str) -> Result<u64, String> {
    let value: u64 = s
        .parse()
        .map_err(|e| format!("not a whole number of {unit}: {e}"))?;
    if value <= max {
        Ok(value)
    } else {
        Err(format!("must be at most {max} {unit}"))
    }
}

/// Parses a stall length in ms, at most [`MAX_STALL_MS`] (`--stall-ms`).
pub fn parse_stall_ms(s: &str) -> Result<u64, String> {
    parse_at_most(s, MAX_STALL_MS, "ms")
}

/// Parses a reply latency in µs, at most [`MAX_LATENCY_US`] (`--latency-us`).
pub fn parse_latency_us(s: &str) -> Result<u64, String> {
    parse_at_most(s, MAX_LATENCY_US, "us")
}

/// Parses a spin window in µs, at most [`MAX_SPIN_US`] (`--spin-us`).
pub fn parse_spin_us(s: &str) -> Result<u64, String> {
    parse_at_most(s, MAX_SPIN_US, "us")
}

/// Parses a probability in [0, 1] (`--drop`, `--corrupt`, `--garbage`, `--stall`).
pub fn parse_probability(s: &str) -> Result<f64, String> {
    let p: f64 = s.parse().map_err(|e| format!("not a number: {e}"))?;
    if (0.0..=1.0).contains(&p) {
        Ok(p)
    } else {
        Err("must be a probability in [0, 1]".to_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_roboclaw_baud_is_taken_and_nothing_else() {
        for baud in BAUD_RATES {
            assert_eq!(parse_baud(&baud.to_string()), Ok(baud));
        }
        for bad in [
            "0",
            "1",
            "2399",
            "115201",
            "921600",
            "4294967295",
            "-1",
            "fast",
        ] {
            let err = parse_baud(bad).unwrap_err();
            assert!(
                err.contains("115200") || err.contains("not a baud rate"),
                "{bad}: {err}"
            );
        }
        assert!(parse_baud("0").unwrap_err().contains("2400, 9600"));
    }

    #[test]
    fn a_stall_is_taken_up_to_ten_seconds() {
        assert_eq!(parse_stall_ms("0"), Ok(0));
        assert_eq!(parse_stall_ms("10000"), Ok(10_000));
        assert_eq!(
            parse_stall_ms("10001"),
            Err("must be at most 10000 ms".to_owned())
        );
        assert!(parse_stall_ms("18446744073709551615").is_err());
        assert!(parse_stall_ms("100000000").is_err());
        assert!(parse_stall_ms("18446744073709551616")
            .unwrap_err()
            .contains("not a whole number of ms"));
    }

    #[test]
    fn a_latency_is_taken_up_to_ten_seconds_and_a_spin_up_to_ten_ms() {
        assert_eq!(parse_latency_us("10000000"), Ok(10_000_000));
        assert_eq!(
            parse_latency_us("10000001"),
            Err("must be at most 10000000 us".to_owned())
        );
        assert_eq!(parse_spin_us("10000"), Ok(10_000));
        assert_eq!(
            parse_spin_us("10001"),
            Err("must be at most 10000 us".to_owned())
        );
        assert!(parse_spin_us("-1").is_err());
    }

    #[test]
    fn a_probability_is_taken_in_zero_to_one_only() {
        for (s, p) in [("0", 0.0), ("1", 1.0), ("0.25", 0.25)] {
            assert_eq!(parse_probability(s), Ok(p));
        }
        for bad in ["-0.01", "1.0001", "NaN", "inf", "1e308", "x"] {
            assert!(parse_probability(bad).is_err(), "{bad}");
        }
    }
}
