//! `bench dashboard-load`: whether open dashboards cost the control loop anything. The
//! designed dz = 50 mm run goes through the real binaries in real time, alternately without a
//! dashboard and with `--dashboard` and N clients polling its state as the page does (20 Hz,
//! keep-alive), round after round; each run prints its cycle-time p99 and missed deadlines,
//! and the rounds pair them so the host's drift between runs cancels. `--flood` makes the
//! clients ask for the history back to back instead, as a hostile or broken client would.

use std::io::{BufRead as _, BufReader, Read as _, Write as _};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use hil_cli::realtime::DEFAULT_PRIORITY;

use crate::host::hil::{locate_binaries, scratch_folder, HilExtra, HilRig};
use crate::host::tty_workers::RaisedTtyWorkers;
use crate::record::DEFAULT_CONFIG;
use crate::stats::{median, percentile, Rank};
use sim_rig::{Scenario, Setup, DURATION_S};

/// How often each client asks for the state, as the page does.
pub const POLL_HZ: f64 = 20.0;

/// Arguments of `bench dashboard-load`.
#[derive(Debug, Clone, clap::Args)]
pub struct DashboardLoadArgs {
    /// Platform config.
    #[arg(long, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// Folder of the `plant-emulator` and `platform-ctl` binaries (default: beside this one).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Pairs of runs (without, with).
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Dashboard clients in the runs with a dashboard.
    #[arg(long, default_value_t = 3)]
    pub clients: usize,
    /// SCHED_FIFO priority both binaries ask for.
    #[arg(long, default_value_t = DEFAULT_PRIORITY)]
    pub rt_priority: u8,
    /// SCHED_FIFO priority the kernel's unbound workers (which hand serial bytes to the
    /// reader) run at during the runs, put back afterwards (0: leave them time-shared, where
    /// the dashboard's time-shared threads compete with them for a core).
    #[arg(long, default_value_t = DEFAULT_PRIORITY - 1)]
    pub tty_workers_priority: u8,
    /// The clients ask for `/api/history` back to back (no pause between requests) instead
    /// of the state at the page's 20 Hz.
    #[arg(long)]
    pub flood: bool,
}

/// What each client asks for, and how often.
#[derive(Debug, Clone, Copy)]
enum Load {
    /// `/api/state` at [`POLL_HZ`], as the page does.
    Page,
    /// `/api/history` back to back.
    Flood,
}

impl Load {
    fn request(self) -> &'static [u8] {
        match self {
            Self::Page => b"GET /api/state HTTP/1.1\r\nHost: bench\r\n\r\n",
            Self::Flood => b"GET /api/history HTTP/1.1\r\nHost: bench\r\n\r\n",
        }
    }

    fn period(self) -> Duration {
        match self {
            Self::Page => Duration::from_secs_f64(1.0 / POLL_HZ),
            Self::Flood => Duration::ZERO,
        }
    }
}

/// Clients polling a dashboard until dropped; each counts the responses it read.
struct Clients {
    stop: Arc<AtomicBool>,
    reads: Arc<AtomicU64>,
    threads: Vec<JoinHandle<()>>,
}

impl Clients {
    fn start(n: usize, addr: SocketAddr, load: Load) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let reads = Arc::new(AtomicU64::new(0));
        let threads = (0..n)
            .map(|_| {
                let (stop, reads) = (Arc::clone(&stop), Arc::clone(&reads));
                std::thread::spawn(move || poll(addr, load, &stop, &reads))
            })
            .collect();
        Self {
            stop,
            reads,
            threads,
        }
    }

    /// Stops the clients; the responses they read in all.
    fn finish(mut self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            // A client that panicked has stopped polling all the same.
            let _ = t.join();
        }
        self.reads.load(Ordering::Relaxed)
    }
}

/// One client: connects (again) until `stop`, then asks as `load` says on one keep-alive
/// connection, reading each whole response.
fn poll(addr: SocketAddr, load: Load, stop: &AtomicBool, reads: &AtomicU64) {
    let period = load.period();
    let pause = Duration::from_millis(50);
    while !stop.load(Ordering::Relaxed) {
        let Ok(stream) = TcpStream::connect_timeout(&addr, Duration::from_millis(200)) else {
            std::thread::sleep(pause);
            continue;
        };
        let _ = stream.set_read_timeout(Some(Duration::from_secs(1)));
        let Ok(mut writer) = stream.try_clone() else {
            continue;
        };
        let mut reader = BufReader::new(stream);
        let mut next = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            if writer.write_all(load.request()).is_err() {
                break;
            }
            match read_response(&mut reader) {
                Ok(200) => {}
                // Refused (too many connections) or closed: back off before connecting again,
                // as a browser does.
                _ => {
                    std::thread::sleep(pause);
                    break;
                }
            }
            reads.fetch_add(1, Ordering::Relaxed);
            next += period;
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
        }
    }
}

/// Reads one HTTP response with a Content-Length body; its status code.
fn read_response(reader: &mut BufReader<TcpStream>) -> std::io::Result<u16> {
    let mut length = None;
    let mut line = String::new();
    if reader.read_line(&mut line)? == 0 {
        return Err(std::io::ErrorKind::UnexpectedEof.into());
    }
    let status = line
        .split_whitespace()
        .nth(1)
        .and_then(|code| code.parse().ok())
        .ok_or(std::io::ErrorKind::InvalidData)?;
    loop {
        line.clear();
        if reader.read_line(&mut line)? == 0 {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        let header = line.trim_end();
        if header.is_empty() {
            break;
        }
        if let Some((name, value)) = header.split_once(':') {
            if name.eq_ignore_ascii_case("content-length") {
                length = value.trim().parse::<usize>().ok();
            }
        }
    }
    let length = length.ok_or(std::io::ErrorKind::InvalidData)?;
    let mut body = vec![0; length];
    reader.read_exact(&mut body)?;
    Ok(status)
}

/// A free loopback port now (the run binds it a moment later).
fn free_port() -> anyhow::Result<SocketAddr> {
    let l = TcpListener::bind("127.0.0.1:0").context("finding a free port")?;
    l.local_addr().context("reading the free port")
}

/// Runs the rounds and prints each run's p99 and missed deadlines, the medians and the median
/// paired difference.
pub fn run_dashboard_load(args: &DashboardLoadArgs) -> anyhow::Result<()> {
    let setup = Setup::load(&args.config)?;
    let bins = locate_binaries(args.bin_dir.as_deref())?;
    let designed = setup.designed()?;
    let work = scratch_folder("dashboard")?;
    let rig = HilRig::new(&setup, &args.config, &bins, &work);
    let workers = RaisedTtyWorkers::raise_unless_zero(args.tty_workers_priority)
        .context("raising the kernel's tty workers")?;
    let load = if args.flood { Load::Flood } else { Load::Page };
    let (mut without, mut with, mut diffs) = (Vec::new(), Vec::new(), Vec::new());
    let mut missed: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    println!(
        "designed dz=50 through the binaries at 115200 baud, 10 s each; with: --dashboard and {} clients {}; tty workers {}",
        args.clients,
        match load {
            Load::Page => format!("polling /api/state at {POLL_HZ} Hz"),
            Load::Flood => "asking for /api/history back to back".to_owned(),
        },
        match args.tty_workers_priority {
            0 => "time-shared".to_owned(),
            p => format!("at SCHED_FIFO {p}"),
        }
    );
    for round in 1..=args.rounds {
        let mut pair = [0.0; 2];
        for (k, dashboard) in [false, true].into_iter().enumerate() {
            let mut extra = HilExtra::realtime(args.rt_priority);
            let clients = if dashboard {
                let addr = free_port()?;
                extra
                    .controller
                    .extend(["--dashboard".into(), addr.to_string()]);
                Some(Clients::start(args.clients, addr, load))
            } else {
                None
            };
            let result = rig.run(Scenario::Dz, &designed, &extra);
            let reads = clients.map(Clients::finish);
            let (_, summary) = result?;
            let p99 = summary
                .cycle_time_ms
                .p99
                .context("the run's summary has no cycle-time p99")?;
            let late = summary.missed_deadlines;
            pair[k] = p99;
            missed[k].push(late as f64);
            match reads {
                Some(n) => println!(
                    "  round {round} with:    p99 {p99:.3} ms, missed deadlines {late}, {n} responses read ({:.0}/s)",
                    n as f64 / DURATION_S
                ),
                None => println!("  round {round} without: p99 {p99:.3} ms, missed deadlines {late}"),
            }
        }
        without.push(pair[0]);
        with.push(pair[1]);
        diffs.push(pair[1] - pair[0]);
    }
    drop(workers);
    std::fs::remove_dir_all(&work).with_context(|| format!("removing {}", work.display()))?;
    diffs.sort_by(f64::total_cmp);
    let [p10, p50, p90] =
        [10.0, 50.0, 90.0].map(|p| percentile(&diffs, p, Rank::Interpolated).unwrap_or(f64::NAN));
    println!(
        "cycle-time p99, median of {} runs: without {:.3} ms, with {:.3} ms; median paired difference (with - without) {:+.3} ms (p10 {:+.3}, p90 {:+.3})",
        args.rounds,
        median(without),
        median(with),
        p50,
        p10,
        p90
    );
    let [missed_without, missed_with] = missed;
    println!(
        "missed deadlines per run, median: without {}, with {}",
        median(missed_without),
        median(missed_with)
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_summary_reads_the_figures_it_needs_and_ignores_the_rest() {
        let json = r#"{"outcome":"completed","stop":null,"cycles":1000,"missed_deadlines":2,
            "failed_cycles":0,"retries":3,"achieved_rate_hz":100.0,
            "cycle_time_ms":{"mean":5.5,"p99":6.123,"max":9.0},"legs":[],"pose":{},
            "stop_failure":null,"flush_failure":null,"scheduling":"SCHED_FIFO priority 50"}"#;
        let s: crate::host::hil::RunSummary = serde_json::from_str(json).unwrap();
        assert_eq!((s.cycles, s.missed_deadlines, s.retries), (1000, 2, 3));
        assert_eq!(s.cycle_time_ms.p99, Some(6.123));
        assert_eq!(s.scheduling.as_deref(), Some("SCHED_FIFO priority 50"));
        let no_p99 = json.replace("\"p99\":6.123", "\"p99\":null");
        let s: crate::host::hil::RunSummary = serde_json::from_str(&no_p99).unwrap();
        assert_eq!(s.cycle_time_ms.p99, None);
    }

    #[test]
    fn a_response_is_read_whole_and_its_status_returned() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let server = std::thread::spawn(move || {
            let (mut s, _) = listener.accept().unwrap();
            s.write_all(b"HTTP/1.1 200 OK\r\nContent-Length: 3\r\n\r\nabc")
                .unwrap();
            s.write_all(b"HTTP/1.1 503 Service Unavailable\r\ncontent-length: 0\r\n\r\n")
                .unwrap();
            s.write_all(b"HTTP/1.1 200 OK\r\n\r\n").unwrap();
        });
        let mut reader = BufReader::new(TcpStream::connect(addr).unwrap());
        assert_eq!(read_response(&mut reader).unwrap(), 200);
        assert_eq!(read_response(&mut reader).unwrap(), 503);
        // No length: not a response this client can read.
        assert!(read_response(&mut reader).is_err());
        server.join().unwrap();
    }
}
