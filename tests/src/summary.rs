//! The counters line of a `platform-ctl run` summary:
//! `cycles N, failed cycles N, retries N, missed deadlines N, achieved rate X Hz`.

use crate::error::Error;

/// The run counters as printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Counters {
    /// Control cycles run.
    pub cycles: u64,
    /// Cycles whose bus transaction failed after its retries.
    pub failed_cycles: u64,
    /// Retried transactions (extra attempts) during the loop.
    pub retries: u64,
    /// Cycles that overran their period.
    pub missed_deadlines: u64,
}

impl Counters {
    /// Reads the counters from a run's standard output.
    pub fn parse(stdout: &str) -> Result<Self, Error> {
        let line = stdout
            .lines()
            .find(|l| l.starts_with("cycles "))
            .ok_or_else(|| Error::Summary("cycles", stdout.to_owned()))?;
        let figure = |name: &'static str| -> Result<u64, Error> {
            line.split(", ")
                .find_map(|part| part.strip_prefix(name)?.strip_prefix(' '))
                .and_then(|v| v.trim().parse().ok())
                .ok_or_else(|| Error::Summary(name, stdout.to_owned()))
        };
        Ok(Self {
            cycles: figure("cycles")?,
            failed_cycles: figure("failed cycles")?,
            retries: figure("retries")?,
            missed_deadlines: figure("missed deadlines")?,
        })
    }
}
