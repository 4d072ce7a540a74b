//! `bench loop-rate`: how fast the platform-ctl control cycle can run on a link, and how
//! steady it is, beside the wire-time limit of the bytes one cycle needs.
//!
//! A cycle is what platform-ctl's runner puts on the bus (docs/architecture.md, "One control cycle"): read every encoder
//! (cmd 78 per controller), then write every duty (cmd 34 per controller), through the same
//! [`LegBus`]. Here every duty is 0, so nothing moves, and the cycles run back to back with no
//! sleep: the achieved rate is the most the link allows, and the spread of the cycle times is
//! the jitter a paced loop would have to absorb. The limit counts only bytes on the wire
//! (10 bits a byte, 8N1); turnaround in the controller, the USB or pty layer and the host's
//! scheduling are what the measurement adds on top.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
pub use platform_ctl::run::link::{
    busiest_link, transaction_bytes, WireLimit, BITS_PER_BYTE, READ_COMMAND, WRITE_COMMAND,
};
use platform_ctl::{BusError, ClientBus, Clock, Config, LegBus, PortsBus, WallClock, LEGS};
use roboclaw_driver::{Client, SerialTransport};
use thiserror::Error;

use crate::record::DEFAULT_CONFIG;
use crate::stats::{percentile, Rank};

/// Cycle counts, rate and cycle-time spread of a measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopRate {
    /// Cycles run (each one read and, when the read worked, one write).
    pub cycles: u64,
    /// Cycles in which a transaction still failed after its retries.
    pub failed_cycles: u64,
    /// From the start of the first cycle to the end of the last, s.
    pub elapsed_s: f64,
    /// Cycles per second achieved.
    pub rate_hz: f64,
    /// Shortest cycle, s.
    pub min_s: f64,
    /// Median cycle, s.
    pub median_s: f64,
    /// 99th percentile cycle (nearest rank), s.
    pub p99_s: f64,
    /// Longest cycle, s.
    pub max_s: f64,
    /// What the last failed cycle reported, if any failed.
    pub last_failure: Option<String>,
}

/// Why a measurement failed.
#[derive(Debug, Error)]
pub enum LoopRateError {
    /// The duration is not a positive time.
    #[error("loop-rate: duration {0} s must be > 0")]
    InvalidDuration(f64),
    /// Too many cycles in a row failed: the link is dead, not weather.
    #[error(
        "{count} cycles in a row failed; last: {last}{}",
        stop.as_ref().map(|e| format!("; then stopping the motors failed too: {e}")).unwrap_or_default()
    )]
    FailedCycles {
        /// The streak.
        count: u32,
        /// The last failure.
        last: BusError,
        /// The closing duty-0 command's failure, when it failed too.
        stop: Option<Box<BusError>>,
    },
    /// The closing duty-0 command failed.
    #[error("stopping the motors at the end failed: {0}")]
    Stop(BusError),
    /// `--beside-vendor` was given with a port per controller.
    #[error("--beside-vendor needs one shared port: the vendor's cycle runs on a single link")]
    VendorNeedsSharedLink,
    /// The Python interpreter could not be started.
    #[error("cannot start {0}: {1}")]
    VendorStart(String, std::io::Error),
    /// The vendor script exited with a failure.
    #[error("the vendor library's cycle failed: {0}")]
    VendorFailed(String),
    /// The vendor script printed something other than its result line.
    #[error("the vendor library's cycle printed no usable result: {0}")]
    VendorOutput(String),
    /// The process's CPU time could not be read.
    #[error("cannot read the CPU time: {0}")]
    CpuTime(nix::Error),
}

/// What callers of [`LoopRateError`] branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum LoopRateErrorKind {
    /// A setting is unusable; nothing was sent.
    Invalid,
    /// The link failed.
    Link,
    /// The vendor library's run failed or printed nothing usable.
    Vendor,
    /// The host refused a query about this process.
    Host,
}

impl LoopRateError {
    /// The category of this error.
    pub fn kind(&self) -> LoopRateErrorKind {
        match self {
            Self::InvalidDuration(_) | Self::VendorNeedsSharedLink => LoopRateErrorKind::Invalid,
            Self::FailedCycles { .. } | Self::Stop(_) => LoopRateErrorKind::Link,
            Self::VendorStart(..) | Self::VendorFailed(_) | Self::VendorOutput(_) => {
                LoopRateErrorKind::Vendor
            }
            Self::CpuTime(_) => LoopRateErrorKind::Host,
        }
    }
}

/// Runs duty-0 cycles back to back on `bus` for `duration` of `clock`'s time and measures them.
///
/// A cycle that fails is counted and timed like any other (it is what the loop lives through);
/// `max_failed_streak` failures in a row end the measurement with an error. Duty 0 is sent to
/// every channel at the end, on the error path too.
pub fn measure<B, C>(
    bus: &mut B,
    clock: &C,
    duration: Duration,
    max_failed_streak: u32,
) -> Result<LoopRate, LoopRateError>
where
    B: LegBus + ?Sized,
    C: Clock + ?Sized,
{
    if duration.is_zero() {
        return Err(LoopRateError::InvalidDuration(0.0));
    }
    let result = cycles(bus, clock, duration, max_failed_streak);
    match (result, bus.stop_all()) {
        (Ok(rate), Ok(())) => Ok(rate),
        (Ok(_), Err(e)) => Err(LoopRateError::Stop(e)),
        (Err((count, last)), stop) => Err(LoopRateError::FailedCycles {
            count,
            last,
            stop: stop.err().map(Box::new),
        }),
    }
}

fn cycles<B, C>(
    bus: &mut B,
    clock: &C,
    duration: Duration,
    max_failed_streak: u32,
) -> Result<LoopRate, (u32, BusError)>
where
    B: LegBus + ?Sized,
    C: Clock + ?Sized,
{
    /// A guess at the shortest cycle, only to reserve the cycle-time list up front.
    const RESERVE_CYCLE: Duration = Duration::from_millis(1);
    let zero = [0_i16; LEGS];
    let capacity = (duration.as_nanos() / RESERVE_CYCLE.as_nanos()) as usize + 1;
    let mut times: Vec<Duration> = Vec::with_capacity(capacity);
    let mut failed_cycles = 0_u64;
    let mut streak = 0_u32;
    let mut last_failure = None;
    let start = clock.now();
    let mut end = start;
    while end.saturating_sub(start) < duration {
        let began = clock.now();
        let outcome = bus
            .read_counts()
            .and_then(|_counts| bus.write_duties(&zero));
        end = clock.now();
        times.push(end.saturating_sub(began));
        match outcome {
            Ok(()) => streak = 0,
            Err(last) => {
                failed_cycles += 1;
                streak += 1;
                last_failure = Some(last.to_string());
                if streak >= max_failed_streak.max(1) {
                    return Err((streak, last));
                }
            }
        }
    }
    let elapsed_s = end.saturating_sub(start).as_secs_f64();
    Ok(LoopRate::from_times(
        times,
        failed_cycles,
        elapsed_s,
        last_failure,
    ))
}

impl LoopRate {
    /// The rate and spread of cycles that took `times` in all over `elapsed_s`.
    pub fn from_times(
        times: Vec<Duration>,
        failed_cycles: u64,
        elapsed_s: f64,
        last_failure: Option<String>,
    ) -> Self {
        let mut secs: Vec<f64> = times.iter().map(Duration::as_secs_f64).collect();
        secs.sort_by(f64::total_cmp);
        let rank = |p: f64| percentile(&secs, p, Rank::Nearest).unwrap_or(0.0);
        let cycles = secs.len() as u64;
        LoopRate {
            cycles,
            failed_cycles,
            elapsed_s,
            rate_hz: if elapsed_s > 0.0 {
                cycles as f64 / elapsed_s
            } else {
                0.0
            },
            min_s: rank(0.0),
            median_s: rank(50.0),
            p99_s: rank(99.0),
            max_s: rank(100.0),
            last_failure,
        }
    }
}

/// Arguments of `bench loop-rate`.
#[derive(Debug, Clone, clap::Args)]
pub struct LoopRateArgs {
    /// One port for every controller (a shared link, e.g. a `plant-emulator --link` pty), or
    /// one per controller in config order, comma separated.
    #[arg(long)]
    pub port: String,
    /// How long to run cycles, s.
    #[arg(long)]
    pub duration: f64,
    /// Platform config (TOML): controllers, baud, reply timeout, retries, failed-cycle limit.
    #[arg(long, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// Then run the same cycle with Basicmicro's Python library on the same (shared) port and
    /// print both side by side.
    #[arg(long)]
    pub beside_vendor: bool,
    /// Python interpreter that has the vendor library (tests/vendor/requirements.txt).
    #[arg(long, default_value = "python3")]
    pub python: String,
    /// The vendor library's cycle script.
    #[arg(long, default_value = VENDOR_SCRIPT)]
    pub vendor_script: PathBuf,
    /// SCHED_FIFO priority of our driver's measuring thread (1-99); 0 (the default) keeps
    /// normal scheduling. The vendor script always runs with normal scheduling.
    #[arg(long, default_value_t = 0)]
    pub rt_priority: u8,
    /// Our driver busy-waits this long around each reply's expected last byte instead of
    /// sleeping, µs (shared link only; 0, the default, always sleeps). It helps only where the
    /// kernel's tty workers outrank the measuring thread (README, "Real-time scheduling").
    #[arg(long, default_value_t = 0, value_name = "US")]
    pub spin_us: u64,
    /// Send the duty writes one at a time, each waiting for its ack, whatever `[link]
    /// pipelined_writes` says.
    #[arg(long)]
    pub sequential_writes: bool,
}

/// The vendor library's cycle script, from the repository root.
pub const VENDOR_SCRIPT: &str = "tests/vendor/basicmicro_loop_rate.py";

/// A measurement with what it is compared against.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopRateReport {
    /// The ports measured, as given.
    pub port: String,
    /// The measurement.
    pub rate: LoopRate,
    /// The wire-time limit of the busiest link.
    pub limit: WireLimit,
    /// The config's control rate, Hz.
    pub control_rate_hz: f64,
    /// With `--beside-vendor`: this measurement and the vendor library's, side by side.
    pub beside_vendor: Option<SideBySide>,
}

impl std::fmt::Display for LoopRateReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = &self.rate;
        let l = &self.limit;
        let (read_req, read_reply) = transaction_bytes(READ_COMMAND);
        let (write_req, write_ack) = transaction_bytes(WRITE_COMMAND);
        let ms = |s: f64| s * 1e3;
        writeln!(
            f,
            "loop-rate on {} at {} baud, {:.2} s of duty-0 cycles back to back:",
            self.port, l.baud, r.elapsed_s
        )?;
        writeln!(
            f,
            "  achieved       {:>9.1} Hz  ({} cycles, {} failed)",
            r.rate_hz, r.cycles, r.failed_cycles
        )?;
        if let Some(e) = &r.last_failure {
            writeln!(f, "  last failure   {e}")?;
        }
        writeln!(
            f,
            "  cycle time     median {:.3} ms, p99 {:.3} ms, max {:.3} ms (min {:.3} ms)",
            ms(r.median_s),
            ms(r.p99_s),
            ms(r.max_s),
            ms(r.min_s)
        )?;
        writeln!(
            f,
            "  wire limit     {:>9.1} Hz  ({} bytes a cycle, {} acks of them sent while a duty \
             frame goes out = {:.3} ms: {} x (cmd {}: {} + {} B, cmd {}: {} + {} B), {} bits a byte)",
            l.rate_hz,
            l.bytes,
            l.overlapped,
            ms(l.cycle_s),
            l.controllers,
            READ_COMMAND.number(),
            read_req,
            read_reply,
            WRITE_COMMAND.number(),
            write_req,
            write_ack,
            BITS_PER_BYTE
        )?;
        writeln!(
            f,
            "  replies alone  {:>9.1} Hz  ({} of those bytes = {:.3} ms: the controllers' share; \
             plant-emulator --baud delays requests and replies by their wire time)",
            1.0 / l.reply_s(),
            l.reply_bytes,
            ms(l.reply_s())
        )?;
        writeln!(
            f,
            "  achieved / limit {:.1} %; median cycle less the wire time: {:.3} ms of \
             turnaround (host, pty, emulator); the config's {} Hz loop leaves {:.3} ms at the p99",
            r.rate_hz / l.rate_hz * 100.0,
            ms(r.median_s - l.cycle_s),
            self.control_rate_hz,
            ms(1.0 / self.control_rate_hz - r.p99_s)
        )
    }
}

/// Measures the loop rate on the ports of `args` and prints the report; with
/// `--beside-vendor`, then the vendor library's on the same port, and both side by side.
pub fn run_loop_rate(args: &LoopRateArgs) -> anyhow::Result<LoopRateReport> {
    if !(args.duration.is_finite() && args.duration > 0.0) {
        return Err(LoopRateError::InvalidDuration(args.duration).into());
    }
    let mut config =
        Config::load(&args.config).with_context(|| format!("loading {}", args.config.display()))?;
    config.set_ports(&args.port)?;
    let first = config.controllers[0].port.clone();
    let shared = config.controllers.iter().all(|c| c.port == first);
    if args.beside_vendor && !shared {
        return Err(LoopRateError::VendorNeedsSharedLink.into());
    }
    if args.rt_priority > 0 {
        let got = hil_cli::realtime::request(args.rt_priority);
        if !got.is_realtime() {
            eprintln!("bench: warning: scheduling: {got}");
        }
    }
    if args.sequential_writes {
        config.link.pipelined_writes = false;
    }
    let (rate, cpu) = measure_ours(args, &config, shared)?;
    let mut report = LoopRateReport {
        port: args.port.clone(),
        rate,
        limit: busiest_link(&config),
        control_rate_hz: config.control.rate_hz,
        beside_vendor: None,
    };
    print!("{report}");
    if args.beside_vendor {
        let per_cycle =
            |cpu: Duration, rate: &LoopRate| cpu.as_secs_f64() / rate.cycles.max(1) as f64;
        let mut sides = vec![Side {
            name: if config.link.pipelined_writes {
                "roboclaw-driver, writes pipelined"
            } else {
                "roboclaw-driver"
            },
            cpu_per_cycle_s: per_cycle(cpu, &report.rate),
            rate: report.rate.clone(),
            limit: report.limit,
        }];
        let mut sequential = config.clone();
        sequential.link.pipelined_writes = false;
        let sequential_limit = busiest_link(&sequential);
        if config.link.pipelined_writes {
            // The vendor library's cycle, one write at a time, with our driver too.
            let (rate, cpu) = measure_ours(args, &sequential, shared)?;
            sides.push(Side {
                name: "roboclaw-driver, one at a time",
                cpu_per_cycle_s: per_cycle(cpu, &rate),
                rate,
                limit: sequential_limit,
            });
        }
        let addresses: Vec<u8> = config.controllers.iter().map(|c| c.address).collect();
        sides.push(run_vendor(args, &first, config.link.baud, &addresses)?);
        let table = SideBySide {
            port: args.port.clone(),
            limit: sequential_limit,
            sides,
        };
        print!("{table}");
        report.beside_vendor = Some(table);
    }
    Ok(report)
}

/// Our driver's measurement on the ports of `config` (one shared link or one port per
/// controller) and the CPU time the process spent on it.
fn measure_ours(
    args: &LoopRateArgs,
    config: &Config,
    shared: bool,
) -> anyhow::Result<(LoopRate, Duration)> {
    let duration = Duration::from_secs_f64(args.duration);
    let clock = WallClock::new();
    let max_failed = config.safety.max_failed_cycles;
    let cpu_before = process_cpu_time()?;
    // The same choice as platform-ctl's binary: one sync client on a shared link, the
    // concurrent async bus across several ports.
    let rate = if shared {
        let first = &config.controllers[0].port;
        let port = SerialTransport::open(first, config.link.baud)
            .with_context(|| format!("cannot open port {first}"))?
            .with_spin(Duration::from_micros(args.spin_us));
        let client = Client::builder()
            .timeout(Duration::from_millis(config.link.timeout_ms))
            .retries(config.link.retries)
            .build(port);
        let mut bus = ClientBus::new(client, config)?;
        measure(&mut bus, &clock, duration, max_failed)?
    } else {
        let mut bus = PortsBus::open(config)?;
        measure(&mut bus, &clock, duration, max_failed)?
    };
    Ok((rate, process_cpu_time()?.saturating_sub(cpu_before)))
}

/// CPU time (user and system) this process has used so far.
fn process_cpu_time() -> Result<Duration, LoopRateError> {
    use nix::sys::resource::{getrusage, UsageWho};
    let usage = getrusage(UsageWho::RUSAGE_SELF).map_err(LoopRateError::CpuTime)?;
    let tv = |t: nix::sys::time::TimeVal| {
        Duration::new(
            u64::try_from(t.tv_sec()).unwrap_or(0),
            u32::try_from(t.tv_usec()).unwrap_or(0) * 1_000,
        )
    };
    Ok(tv(usage.user_time()) + tv(usage.system_time()))
}

/// One client's measurement of the cycle, for the side-by-side table.
#[derive(Debug, Clone, PartialEq)]
pub struct Side {
    /// Which client ran the cycles.
    pub name: &'static str,
    /// The measurement.
    pub rate: LoopRate,
    /// CPU time of the client's process per cycle, s.
    pub cpu_per_cycle_s: f64,
    /// The wire-time limit of the cycle as this client runs it.
    pub limit: WireLimit,
}

/// Our driver and the vendor's library on the same link, each beside its cycle's wire limit.
#[derive(Debug, Clone, PartialEq)]
pub struct SideBySide {
    /// The port measured.
    pub port: String,
    /// The wire-time limit of the cycle with every transaction waiting for its reply.
    pub limit: WireLimit,
    /// The measurements, in the order they ran.
    pub sides: Vec<Side>,
}

impl std::fmt::Display for SideBySide {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let l = &self.limit;
        writeln!(
            f,
            "side by side on {} at {} baud: wire limit {:.1} Hz with each transaction waiting for \
             its reply ({} bytes, {:.3} ms a cycle); each row against its own cycle's limit",
            self.port,
            l.baud,
            l.rate_hz,
            l.bytes,
            l.cycle_s * 1e3
        )?;
        writeln!(
            f,
            "  {:<34} {:>8} {:>9} {:>9} {:>10} {:>8} {:>13} {:>7} {:>6}",
            "client",
            "rate Hz",
            "limit Hz",
            "of limit",
            "median ms",
            "p99 ms",
            "CPU ms/cycle",
            "cycles",
            "failed"
        )?;
        for side in &self.sides {
            let r = &side.rate;
            writeln!(
                f,
                "  {:<34} {:>8.1} {:>9.1} {:>8.1}% {:>10.3} {:>8.3} {:>13.3} {:>7} {:>6}",
                side.name,
                r.rate_hz,
                side.limit.rate_hz,
                r.rate_hz / side.limit.rate_hz * 100.0,
                r.median_s * 1e3,
                r.p99_s * 1e3,
                side.cpu_per_cycle_s * 1e3,
                r.cycles,
                r.failed_cycles
            )?;
        }
        Ok(())
    }
}

/// Runs the vendor library's cycle script on `port` and reads its measurement.
fn run_vendor(
    args: &LoopRateArgs,
    port: &str,
    baud: u32,
    addresses: &[u8],
) -> Result<Side, LoopRateError> {
    let out = std::process::Command::new(&args.python)
        .arg(&args.vendor_script)
        .arg(port)
        .arg(baud.to_string())
        .arg(args.duration.to_string())
        .args(addresses.iter().map(|a| format!("{a:#x}")))
        .output()
        .map_err(|e| LoopRateError::VendorStart(args.python.clone(), e))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    // The library waits for each reply before the next request.
    let limit = WireLimit::new(addresses.len(), baud, false);
    if !out.status.success() {
        return Err(LoopRateError::VendorFailed(format!(
            "{}: {}{}",
            out.status,
            stdout.trim(),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    parse_vendor_line(&stdout, limit)
}

/// Reads the script's `key=value` line (see tests/vendor/basicmicro_loop_rate.py), a cycle
/// whose wire-time limit is `limit`.
pub fn parse_vendor_line(text: &str, limit: WireLimit) -> Result<Side, LoopRateError> {
    let line = text
        .lines()
        .rev()
        .find(|l| l.starts_with("cycles="))
        .ok_or_else(|| LoopRateError::VendorOutput(format!("no result line in {text:?}")))?;
    let field = |key: &str| {
        line.split_whitespace()
            .find_map(|kv| kv.strip_prefix(key).and_then(|v| v.strip_prefix('=')))
            .ok_or_else(|| LoopRateError::VendorOutput(format!("no {key} in {line:?}")))
    };
    let number = |key: &str| -> Result<f64, LoopRateError> {
        let v = field(key)?;
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x >= 0.0)
            .ok_or_else(|| LoopRateError::VendorOutput(format!("{key}={v} is not a time or count")))
    };
    let times = field("times")?
        .split(',')
        .map(|t| {
            t.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .map(Duration::from_secs_f64)
                .ok_or_else(|| LoopRateError::VendorOutput(format!("cycle time {t:?}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let cycles = number("cycles")? as u64;
    if cycles != times.len() as u64 || cycles == 0 {
        return Err(LoopRateError::VendorOutput(format!(
            "{cycles} cycles but {} times",
            times.len()
        )));
    }
    let failed = number("failed")? as u64;
    let rate = LoopRate::from_times(
        times,
        failed,
        number("elapsed_s")?,
        (failed > 0).then(|| "a basicmicro call returned failure".to_owned()),
    );
    Ok(Side {
        name: "basicmicro 2.0.10",
        cpu_per_cycle_s: number("cpu_s")? / cycles as f64,
        rate,
        limit,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vendor_line_gives_the_rate_spread_and_cpu_per_cycle() {
        let side = parse_vendor_line(
            "cycles=4 failed=1 elapsed_s=0.02 cpu_s=0.008 stopped=1 times=0.005,0.004,0.006,0.005\n",
            WireLimit::new(3, 115_200, false),
        )
        .expect("parses");
        assert_eq!(side.rate.cycles, 4);
        assert_eq!(side.rate.failed_cycles, 1);
        assert!((side.rate.rate_hz - 200.0).abs() < 1e-9);
        assert!((side.rate.median_s - 0.005).abs() < 1e-9);
        assert!((side.rate.max_s - 0.006).abs() < 1e-9);
        assert!((side.cpu_per_cycle_s - 0.002).abs() < 1e-12);
    }

    #[test]
    fn a_vendor_line_whose_count_disagrees_with_its_times_is_refused() {
        let err = parse_vendor_line(
            "cycles=3 failed=0 elapsed_s=1 cpu_s=0 times=0.1,0.2",
            WireLimit::new(3, 115_200, false),
        )
        .expect_err("3 cycles, 2 times");
        assert_eq!(err.kind(), LoopRateErrorKind::Vendor);
        let err = parse_vendor_line("Traceback ...", WireLimit::new(3, 115_200, false))
            .expect_err("no result line");
        assert_eq!(err.kind(), LoopRateErrorKind::Vendor);
    }
}
