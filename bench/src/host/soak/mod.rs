//! `bench soak`: a long run of driver transactions through the host
//! [`Client`](roboclaw_driver::Client) against the
//! emulated controllers on the in-memory bus ([`SimBus`], virtual time), with seeded reply
//! faults (drop, corrupt, garbage, stall). Every transaction must end as a correct value or a
//! typed error; the soak counts each outcome and the values accepted that are not what the
//! controller sent (silently wrong), which must be none.
//!
//! Ground truth is the emulator's own record of each reply, taken from its frame trace: a read
//! is correct when the client's value equals the value the emulator encoded for the last
//! attempt of the transaction (each attempt is answered once, and a retry follows only a failed
//! attempt, so the accepted reply must be the last attempt's); a write is correct when its
//! exact frame reached the emulator. A wrong value is told apart as *stale* when it is a reply
//! the controller did send, to an earlier request with the same address and command (bytes
//! still on the wire when a retry or the next transaction began), or *never sent* otherwise.
//! Both are silently wrong. The transaction mix and the faults come from the seed, and the
//! client measures its reply deadlines and drains on the bus's virtual clock
//! ([`Transport::now`](roboclaw_driver::Transport::now)), so a soak is repeatable, timing and
//! all.
//!
//! The client resynchronises by itself: after a failed attempt it drains the line until quiet
//! before it resends (see [`roboclaw_driver::client`]), so stray bytes before a reply and stalls
//! past the reply timeout end as retries or typed errors, never as a stale value.

mod judge;

use std::collections::BTreeMap;
use std::fmt;
use std::io::Write;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _};
use plant_emulator::faults::Rng;
use plant_emulator::limits::{parse_probability, parse_stall_ms};
use plant_emulator::{
    Emulator, EmulatorConfig, FaultConfig, FaultConfigError, Faults, SimBus, VirtualTime, Wiring,
};
use roboclaw_driver::client::DEFAULT_DRAIN_QUIET;
use roboclaw_driver::{ClientBuilder, ErrorKind, Request, MAX_DUTY};

use judge::{judge_read, judge_write, History};

/// Reply timeout per attempt (the shipped `[link] timeout_ms`).
pub const TIMEOUT: Duration = Duration::from_millis(20);
/// Extra attempts after the first (the shipped `[link] retries`).
pub const RETRIES: u32 = 2;
/// Line speed of the emulated bus (the shipped `[link] baud`).
pub const BAUD: u32 = 115_200;
/// Largest duty the soak writes: half scale, so legs move without living at their end stops.
const SOAK_DUTY: i16 = MAX_DUTY / 2;
/// Seed offset of the transaction mix, so it is not the fault sequence itself.
const MIX_SEED: u64 = 0x50A4_0000_0000_0001;
/// Silently wrong values described in full in the report (all are counted).
const EXAMPLES_KEPT: usize = 5;

/// `bench soak` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct SoakArgs {
    /// Driver transactions to run (reads and writes mixed; at least 1).
    #[arg(long, default_value_t = 1_000_000)]
    pub transactions: u64,
    /// Seed of the fault sequence and of the transaction mix.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Probability that a reply is dropped.
    #[arg(long, default_value_t = 0.01, value_parser = parse_probability)]
    pub drop: f64,
    /// Probability that one bit of a reply is flipped.
    #[arg(long, default_value_t = 0.01, value_parser = parse_probability)]
    pub corrupt: f64,
    /// Probability of 1-4 stray bytes before a reply.
    #[arg(long, default_value_t = 0.01, value_parser = parse_probability)]
    pub garbage: f64,
    /// Probability that a reply stalls mid-way.
    #[arg(long, default_value_t = 0.01, value_parser = parse_probability)]
    pub stall: f64,
    /// Length of a stall, ms (longer than the 20 ms timeout: the reply's tail comes late), at
    /// most 10 000.
    #[arg(long, default_value_t = 25, value_parser = parse_stall_ms)]
    pub stall_ms: u64,
    /// Platform config (reads [plant], [actuator], [[controllers]]).
    #[arg(long, default_value = "config/platform.toml")]
    pub config: PathBuf,
}

impl SoakArgs {
    /// The fault settings these arguments ask for.
    pub fn faults(&self) -> FaultConfig {
        FaultConfig {
            seed: self.seed,
            drop: self.drop,
            corrupt: self.corrupt,
            garbage: self.garbage,
            stall: Duration::from_millis(self.stall_ms),
            stall_p: self.stall,
        }
    }
}

/// How one transaction ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The value read is the one the controller sent, or the write reached it and was acked.
    Correct,
    /// A typed error after the retries.
    Error(ErrorKind),
    /// Accepted a reply the controller sent to an earlier request with the same address and
    /// command, not to this one.
    Stale,
    /// Accepted a value the controller never sent (or a write acked that never arrived).
    NeverSent,
}

impl Outcome {
    /// The outcome's name in the report.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Correct => "correct",
            Outcome::Stale => "silently wrong: stale reply",
            Outcome::NeverSent => "silently wrong: never sent",
            Outcome::Error(kind) => match kind {
                ErrorKind::Timeout => "error: timeout",
                ErrorKind::Crc => "error: crc",
                ErrorKind::BadAck => "error: bad ack",
                ErrorKind::Protocol => "error: protocol",
                ErrorKind::InvalidArgument => "error: invalid argument",
                ErrorKind::Io => "error: io",
                ErrorKind::Disconnected => "error: disconnected",
                ErrorKind::Babbling => "error: babbling line",
                _ => "error: other",
            },
        }
    }
}

/// What a soak found.
#[derive(Debug, Clone, PartialEq)]
pub struct SoakReport {
    /// Transactions run.
    pub transactions: u64,
    /// Of them, reads.
    pub reads: u64,
    /// Of them, writes.
    pub writes: u64,
    /// Count per outcome (names from [`Outcome::name`]).
    pub outcomes: BTreeMap<&'static str, u64>,
    /// Accepted values that were not the controller's answer to the request (stale or never
    /// sent).
    pub silently_wrong: u64,
    /// Of them, stale replies to an earlier request.
    pub stale: u64,
    /// The first few of them, described.
    pub wrong_examples: Vec<String>,
    /// Requests put on the wire, first attempts and retries.
    pub attempts: u64,
    /// Retries.
    pub retries: u64,
    /// Drains of the line after failed attempts (and after retries that succeeded).
    pub drains: u64,
    /// Bytes those drains threw away (tails of abandoned replies, stray bytes).
    pub drained_bytes: u64,
    /// Replies by what the fault injector did to them (`none`, `dropped`, ...).
    pub faults: BTreeMap<String, u64>,
    /// Emulated time the soak covered.
    pub virtual_time: Duration,
    /// Wall time it took.
    pub wall_time: Duration,
}

impl SoakReport {
    /// Transactions that ended with outcome `outcome`.
    pub fn count(&self, outcome: Outcome) -> u64 {
        self.outcomes.get(outcome.name()).copied().unwrap_or(0)
    }

    /// Transactions that ended in a typed error.
    pub fn errors(&self) -> u64 {
        self.transactions - self.count(Outcome::Correct) - self.silently_wrong
    }
}

impl fmt::Display for SoakReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "soak: {} transactions ({} reads, {} writes)",
            self.transactions, self.reads, self.writes
        )?;
        for (name, count) in &self.outcomes {
            writeln!(f, "  {name}: {count}")?;
        }
        writeln!(
            f,
            "  silently wrong values: {} ({} stale replies, {} never sent)",
            self.silently_wrong,
            self.stale,
            self.silently_wrong - self.stale
        )?;
        for example in &self.wrong_examples {
            writeln!(f, "    {example}")?;
        }
        writeln!(
            f,
            "attempts {}, retries {}, drains {} ({} bytes drained); replies by fault: {}",
            self.attempts,
            self.retries,
            self.drains,
            self.drained_bytes,
            self.faults
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        )?;
        writeln!(
            f,
            "virtual time {:.1} s, wall time {:.2} s",
            self.virtual_time.as_secs_f64(),
            self.wall_time.as_secs_f64()
        )
    }
}

/// Why a soak could not run (not an outcome of a transaction: those are counted).
#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    /// The emulator could not be built from the config.
    #[error("emulator: {0}")]
    Emulator(#[from] plant_emulator::EmulatorError),
    /// A fault setting is out of its bound (a probability outside [0, 1], a stall too long).
    #[error(transparent)]
    Faults(#[from] FaultConfigError),
    /// The emulator's trace did not parse or does not show the transaction.
    #[error("ground truth unavailable: {0}")]
    Trace(String),
    /// No transactions were asked for: a report of none silently wrong would check nothing.
    #[error("--transactions must be at least 1 (0 checks nothing)")]
    NoTransactions,
}

/// The emulator's trace, kept in memory and taken after each transaction.
#[derive(Debug, Clone, Default)]
struct TraceBuffer(Arc<Mutex<Vec<u8>>>);

impl TraceBuffer {
    fn take(&self) -> Vec<u8> {
        std::mem::take(&mut *self.0.lock().unwrap_or_else(PoisonError::into_inner))
    }
}

impl Write for TraceBuffer {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// One transaction of the mix.
#[derive(Debug, Clone, Copy)]
struct Pick {
    address: u8,
    request: Request,
}

/// Draws the next transaction: about 60 % reads of what a control loop and a status check
/// read, 40 % writes of duties, encoder counts and the serial timeout.
fn pick(rng: &mut Rng, addresses: &[u8]) -> Pick {
    let address = addresses[rng.below(addresses.len() as u64) as usize];
    let duty = |rng: &mut Rng| {
        let span = 2 * u64::from(SOAK_DUTY.unsigned_abs()) + 1;
        (rng.below(span) as i64 - i64::from(SOAK_DUTY)) as i16
    };
    let request = match rng.below(100) {
        0..=29 => Request::ReadEncoders,
        30..=34 => Request::ReadEncoderM1,
        35..=39 => Request::ReadEncoderM2,
        40..=47 => Request::ReadStatus,
        48..=51 => Request::ReadPwms,
        52..=54 => Request::ReadMainBattery,
        55..=56 => Request::ReadVersion,
        57..=59 => Request::ReadInstantSpeeds,
        60..=89 => Request::DutyM1M2 {
            m1: duty(rng),
            m2: duty(rng),
        },
        90..=94 => Request::SetEncoderM1(rng.next_u64() as i32),
        95..=97 => Request::SetEncoderM2(rng.next_u64() as i32),
        // 1.0 s to 2.5 s: long enough that the soak's own traffic keeps it from firing.
        _ => Request::SetSerialTimeout {
            tenths: 10 + rng.below(16) as u8,
        },
    };
    Pick { address, request }
}

/// Runs `transactions` transactions against an emulator of `config` with `faults`, mixing
/// them from `seed`.
pub fn soak(
    config: &EmulatorConfig,
    faults: FaultConfig,
    transactions: u64,
    seed: u64,
) -> Result<SoakReport, SoakError> {
    if transactions == 0 {
        return Err(SoakError::NoTransactions);
    }
    faults.validate()?;
    let trace = TraceBuffer::default();
    let emulator = Emulator::new(config, Wiring::SharedBus, Faults::new(faults))?
        .with_trace(Box::new(trace.clone()));
    let addresses: Vec<u8> = emulator.devices().addresses().collect();
    let time = VirtualTime::new();
    let bus = SimBus::new(emulator, time.clone(), BAUD);
    let mut client = ClientBuilder::new()
        .timeout(TIMEOUT)
        .retries(RETRIES)
        .drain_quiet(DEFAULT_DRAIN_QUIET)
        .build(bus);
    let mut rng = Rng::new(seed ^ MIX_SEED);
    let mut history = History::default();
    let started = Instant::now();
    let mut report = SoakReport {
        transactions,
        reads: 0,
        writes: 0,
        outcomes: BTreeMap::new(),
        silently_wrong: 0,
        stale: 0,
        wrong_examples: Vec::new(),
        attempts: 0,
        retries: 0,
        drains: 0,
        drained_bytes: 0,
        faults: BTreeMap::new(),
        virtual_time: Duration::ZERO,
        wall_time: Duration::ZERO,
    };
    for n in 0..transactions {
        let pick = pick(&mut rng, &addresses);
        let outcome = if pick.request.command().is_write() {
            report.writes += 1;
            let result = client.write(pick.address, &pick.request);
            judge_write(&pick, result, &trace.take(), &mut report.faults)?
        } else {
            report.reads += 1;
            let result = client.read(pick.address, &pick.request);
            judge_read(
                &pick,
                result,
                &trace.take(),
                &mut report.faults,
                &mut history,
            )?
        };
        if matches!(outcome.0, Outcome::Stale | Outcome::NeverSent) {
            report.silently_wrong += 1;
            report.stale += u64::from(outcome.0 == Outcome::Stale);
            if report.wrong_examples.len() < EXAMPLES_KEPT {
                report
                    .wrong_examples
                    .push(format!("transaction {n}: {}", outcome.1));
            }
        }
        *report.outcomes.entry(outcome.0.name()).or_insert(0) += 1;
    }
    let stats = client.stats();
    report.attempts = stats.attempts;
    report.retries = stats.retries;
    let drains = client.drain_stats();
    report.drains = drains.drains;
    report.drained_bytes = drains.drained_bytes;
    report.virtual_time = time.now();
    report.wall_time = started.elapsed();
    Ok(report)
}

/// `bench soak`: runs the soak, prints its report, and fails when any value was silently wrong.
pub fn run_soak(args: &SoakArgs) -> anyhow::Result<SoakReport> {
    let config = EmulatorConfig::load(&args.config)
        .with_context(|| format!("config {}", args.config.display()))?;
    let report = soak(&config, args.faults(), args.transactions, args.seed)?;
    print!("{report}");
    std::io::stdout().flush().context("stdout")?;
    if report.silently_wrong > 0 {
        bail!(
            "{} of {} transactions accepted a value the controller did not send",
            report.silently_wrong,
            report.transactions
        );
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_outcome_has_its_own_name() {
        let kinds = [
            ErrorKind::Timeout,
            ErrorKind::Crc,
            ErrorKind::BadAck,
            ErrorKind::Protocol,
            ErrorKind::InvalidArgument,
            ErrorKind::Io,
            ErrorKind::Disconnected,
            ErrorKind::Babbling,
        ];
        let mut names: Vec<&str> = kinds.iter().map(|&k| Outcome::Error(k).name()).collect();
        names.push(Outcome::Correct.name());
        names.push(Outcome::Stale.name());
        names.push(Outcome::NeverSent.name());
        let count = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), count);
    }

    #[test]
    fn the_mix_draws_reads_and_writes_of_every_listed_kind() {
        let mut rng = Rng::new(3);
        let mut commands = std::collections::BTreeSet::new();
        let mut writes = 0;
        for _ in 0..2000 {
            let p = pick(&mut rng, &[0x80, 0x81, 0x82]);
            assert!(p.request.validate().is_ok(), "{p:?}");
            writes += usize::from(p.request.command().is_write());
            commands.insert(p.request.command().number());
        }
        assert_eq!(commands.len(), 12, "{commands:?}");
        assert!((600..1000).contains(&writes), "{writes} writes in 2000");
    }

    #[test]
    fn the_soak_arguments_bound_the_stall_and_the_probabilities() {
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            soak: SoakArgs,
        }
        let parse = |args: &[&str]| {
            <Cli as clap::Parser>::try_parse_from([&["soak"], args].concat()).map(|c| c.soak)
        };
        assert_eq!(parse(&["--stall-ms", "10000"]).unwrap().stall_ms, 10_000);
        for args in [
            &["--stall-ms", "18446744073709551615"][..],
            &["--stall-ms", "10001"],
            &["--stall", "1.5"],
            &["--drop", "NaN"],
        ] {
            let err = parse(args).expect_err("refused");
            assert_eq!(err.kind(), clap::error::ErrorKind::ValueValidation, "{err}");
            assert!(err.to_string().contains(args[0]), "{err}");
        }
    }

    #[test]
    fn a_stall_beyond_the_bound_is_refused_and_one_at_it_soaks_without_a_wrong_value() {
        let config = EmulatorConfig::three_controllers(plant_emulator::Config::default());
        let stall = |stall| FaultConfig {
            seed: 5,
            stall,
            stall_p: 1.0,
            ..FaultConfig::default()
        };
        let too_long = soak(&config, stall(Duration::from_millis(u64::MAX)), 10, 5);
        assert!(
            matches!(
                too_long,
                Err(SoakError::Faults(FaultConfigError::Stall { .. }))
            ),
            "{too_long:?}"
        );
        let longest = Duration::from_millis(plant_emulator::limits::MAX_STALL_MS);
        let report = soak(&config, stall(longest), 40, 5).expect("soaks");
        assert_eq!(report.silently_wrong, 0, "{report}");
        assert_eq!(report.transactions, 40);
    }
}
