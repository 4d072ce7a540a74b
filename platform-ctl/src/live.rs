//! The binary's side of the live dashboard (`--dashboard`): a [`CycleObserver`] that keeps the
//! cycle times for the printed p99 and, when a dashboard serves, turns each cycle into a
//! [`Snapshot`] and hands it over without waiting.

use std::io::{self, Write as _};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, ToSocketAddrs as _};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{bail, Context as _, Result};
use std::sync::Arc;

use dashboard::{
    Dashboard, LoopCounters, PoseView, Publisher, Rejected, RunInfo, Snapshot, StreamCounters,
    MAX_REJECT_REASONS,
};
use platform_ctl::follow::{Rejection, Shared};
use platform_ctl::run::{CycleObserver, Outcome, RunCounters};
use platform_ctl::{Config, Geometry, TelemetryRow, LEGS};

/// Cycles the page's rate and p99 are taken over (2.56 s at the shipped 100 Hz).
const WINDOW: usize = 256;
/// The windowed p99 is recomputed every this many cycles: a partial sort of the window costs
/// a few microseconds, too much to spend on every cycle for a figure shown at 20 Hz.
const P99_EVERY: u64 = 8;

/// An address flag's value (`--dashboard`, `follow --listen`): `HOST:PORT`, or a bare `PORT`
/// on the loopback address; an error names `flag`.
pub fn parse_addr(flag: &str, text: &str) -> Result<SocketAddr> {
    if let Ok(port) = text.parse::<u16>() {
        return Ok(SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), port));
    }
    let mut addrs = text
        .to_socket_addrs()
        .with_context(|| format!("{flag} {text}: not HOST:PORT or PORT"))?;
    match addrs.next() {
        Some(addr) => Ok(addr),
        None => bail!("{flag} {text}: the host has no address"),
    }
}

/// Starts the dashboard for a run: prints `dashboard http://...` once it serves, and warns
/// when the address is reachable from other hosts. Call before the loop's thread takes
/// real-time scheduling, which the server's thread would otherwise inherit.
pub fn start(addr: SocketAddr, info: RunInfo) -> Result<(Dashboard, Publisher)> {
    if !addr.ip().is_loopback() {
        eprintln!(
            "platform-ctl: warning: the dashboard on {addr} can be read from other hosts (it is read-only)"
        );
    }
    let (dashboard, publisher) = Dashboard::serve(addr, info)?;
    println!("dashboard {}", dashboard.url());
    use std::io::Write as _;
    std::io::stdout().flush()?;
    Ok((dashboard, publisher))
}

/// What the page shows as the end of the run.
pub fn stop_text(outcome: &Outcome) -> String {
    match outcome {
        Outcome::Completed => "completed".to_owned(),
        Outcome::Stopped(reason) => format!("stopped: {}", hil_cli::report::one_line(reason)),
    }
}

/// The observer of a run from the command line.
pub struct LiveView {
    geometry: Geometry,
    publisher: Option<Publisher>,
    /// Every cycle time, s (reserved up front: no allocation in the cycle).
    times: Vec<f64>,
    /// The last [`WINDOW`] cycle times and cycle start times, as rings.
    window: [f64; WINDOW],
    starts: [f64; WINDOW],
    scratch: [f64; WINDOW],
    seen: u64,
    p99_ms: f64,
    base_joints: [[f64; 3]; LEGS],
    /// The live stream's counters, for `follow`.
    stream: Option<Arc<Shared>>,
}

impl LiveView {
    /// An observer for up to `expected_cycles` cycles (later ones are shown but not kept for
    /// the printed p99), publishing to `publisher` when given.
    pub fn new(geometry: Geometry, expected_cycles: usize, publisher: Option<Publisher>) -> Self {
        let base_joints = geometry.base_joints().map(|j| [j.x, j.y, j.z]);
        Self {
            geometry,
            publisher,
            times: Vec::with_capacity(expected_cycles),
            window: [0.0; WINDOW],
            starts: [0.0; WINDOW],
            scratch: [0.0; WINDOW],
            seen: 0,
            p99_ms: 0.0,
            base_joints,
            stream: None,
        }
    }

    /// Shows `stream`'s counters on the page (`follow`).
    pub fn with_stream(mut self, stream: Arc<Shared>) -> Self {
        self.stream = Some(stream);
        self
    }

    /// The 99th percentile (nearest rank) of the cycle times kept, s; `None` before any.
    pub fn p99_s(&self) -> Option<f64> {
        let mut sorted = self.times.clone();
        sorted.sort_unstable_by(f64::total_cmp);
        nearest_rank(&sorted, 0.99)
    }

    /// Cycles kept for [`Self::p99_s`].
    pub fn kept(&self) -> usize {
        self.times.len()
    }

    fn windowed(&mut self) -> (f64, f64) {
        let n = (self.seen as usize).min(WINDOW);
        let newest = ((self.seen - 1) as usize) % WINDOW;
        let oldest = if n < WINDOW { 0 } else { (newest + 1) % WINDOW };
        let span = self.starts[newest] - self.starts[oldest];
        let rate = if n > 1 && span > 0.0 {
            (n - 1) as f64 / span
        } else {
            0.0
        };
        if (self.seen - 1) % P99_EVERY == 0 || n < WINDOW {
            let part = &mut self.scratch[..n];
            part.copy_from_slice(&self.window[..n]);
            let rank = ((0.99 * n as f64).ceil() as usize).clamp(1, n) - 1;
            let (_, p99, _) = part.select_nth_unstable_by(rank, f64::total_cmp);
            self.p99_ms = *p99 * 1e3;
        }
        (rate, self.p99_ms)
    }
}

/// The page's view of the stream's counters, read without a lock.
fn stream_counters(shared: &Shared) -> StreamCounters {
    const _: () = assert!(Rejection::ALL.len() <= MAX_REJECT_REASONS);
    let counts = shared.counts();
    let mut rejected = [Rejected::default(); MAX_REJECT_REASONS];
    for (slot, reason) in rejected.iter_mut().zip(Rejection::ALL) {
        *slot = Rejected {
            reason: reason.name(),
            count: counts.rejected[reason.index()],
        };
    }
    StreamCounters {
        received: counts.received,
        accepted: counts.accepted,
        clamped: counts.clamped,
        rejected,
    }
}

/// The smallest value at or above share `q` of `sorted`.
fn nearest_rank(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let i = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    Some(sorted[i])
}

impl CycleObserver for LiveView {
    fn cycle(&mut self, row: &TelemetryRow, cycle_s: f64, counters: &RunCounters) {
        if self.times.len() < self.times.capacity() {
            self.times.push(cycle_s);
        }
        let slot = (self.seen as usize) % WINDOW;
        self.window[slot] = cycle_s;
        self.starts[slot] = row.time_s;
        self.seen += 1;
        if self.publisher.is_none() {
            return;
        }
        let (rate_hz, cycle_p99_ms) = self.windowed();
        let retracted = self.geometry.retracted_length_mm();
        let stroke = self.geometry.stroke_mm();
        let plate_joints = row.pose.map(|pose| {
            let legs = self.geometry.leg_vectors(&pose);
            std::array::from_fn(|i| {
                let [x, y, z] = self.base_joints[i];
                [x + legs[i].x, y + legs[i].y, z + legs[i].z]
            })
        });
        let snapshot = Snapshot {
            time_s: row.time_s,
            cycle: row.cycle,
            setpoint_mm: row.setpoint_mm,
            measured_mm: row.measured_mm,
            error_mm: std::array::from_fn(|i| row.setpoint_mm[i] - row.measured_mm[i]),
            stroke_fraction: row.measured_mm.map(|l| (l - retracted) / stroke),
            pose: row.pose.map(|p| PoseView {
                x_mm: p.x,
                y_mm: p.y,
                z_mm: p.z,
                roll_deg: p.roll.to_degrees(),
                pitch_deg: p.pitch.to_degrees(),
                yaw_deg: p.yaw.to_degrees(),
            }),
            base_joints: self.base_joints,
            plate_joints,
            failed: row.failed,
            counters: LoopCounters {
                cycles: counters.cycles,
                rate_hz,
                cycle_p99_ms,
                missed_deadlines: counters.missed_deadlines,
                retries: row.retries,
                failed_cycles: counters.failed_cycles,
            },
            stream: self.stream.as_deref().map(stream_counters),
        };
        if let Some(publisher) = &self.publisher {
            // A busy slot drops this snapshot; the next cycle's replaces it.
            publisher.publish(&snapshot);
        }
    }
}

/// `--dashboard`'s address, checked before any port is opened.
pub fn dashboard_addr(args: &crate::cli::DashboardArgs) -> Result<Option<std::net::SocketAddr>> {
    args.dashboard
        .as_deref()
        .map(|text| parse_addr("--dashboard", text))
        .transpose()
}

/// The cycle observer of a run and, with `--dashboard`, the server it feeds.
pub struct Live {
    /// The observer to hand the runner.
    pub observer: LiveView,
    dashboard: Option<dashboard::Dashboard>,
}

impl Live {
    /// Serves the dashboard when asked; before real-time scheduling (see [`live::start`]).
    pub fn start(
        addr: Option<std::net::SocketAddr>,
        command: &str,
        source: &str,
        config: &Config,
        expected_cycles: usize,
    ) -> Result<Self> {
        let geometry = config.geometry()?;
        let served = match addr {
            Some(addr) => Some(start(
                addr,
                dashboard::RunInfo {
                    command: command.to_owned(),
                    source: source.to_owned(),
                    scheduling: String::new(),
                    rate_hz: config.control.rate_hz,
                    stroke_mm: geometry.stroke_mm(),
                    stop: None,
                },
            )?),
            None => None,
        };
        let (dashboard, publisher) = served.unzip();
        Ok(Self {
            observer: LiveView::new(geometry, expected_cycles, publisher),
            dashboard,
        })
    }

    /// Shows a live stream's counters on the page (`follow`).
    pub fn with_stream(self, stream: std::sync::Arc<platform_ctl::follow::Shared>) -> Self {
        Self {
            observer: self.observer.with_stream(stream),
            dashboard: self.dashboard,
        }
    }

    /// Shows the loop's scheduling on the page.
    pub fn scheduling(&self, scheduling: &hil_cli::realtime::Scheduling) {
        if let Some(d) = &self.dashboard {
            d.set_scheduling(scheduling.to_string());
        }
    }

    /// Prints the cycle-time p99, shows the end on the page and holds it as asked.
    /// Ctrl-C ends the hold (a run it interrupted holds no time).
    pub fn finish(
        self,
        outcome: &platform_ctl::Outcome,
        args: &crate::cli::DashboardArgs,
        stop: &AtomicBool,
    ) -> Result<()> {
        if let Some(p99) = self.observer.p99_s() {
            println!(
                "cycle time p99 {:.3} ms over {} cycles",
                p99 * 1e3,
                self.observer.kept()
            );
        }
        io::stdout().flush()?;
        if let Some(d) = &self.dashboard {
            d.set_stop(stop_text(outcome));
            let until = std::time::Instant::now() + Duration::from_secs_f64(args.dashboard_hold);
            while std::time::Instant::now() < until && !stop.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(50));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bare_port_is_loopback_and_a_host_is_taken_as_given() {
        assert_eq!(
            parse_addr("--dashboard", "8080").unwrap(),
            "127.0.0.1:8080".parse().unwrap()
        );
        assert_eq!(
            parse_addr("--dashboard", "0.0.0.0:9000").unwrap(),
            "0.0.0.0:9000".parse().unwrap()
        );
        assert!(parse_addr("--dashboard", "localhost:80")
            .unwrap()
            .ip()
            .is_loopback());
        let e = parse_addr("--dashboard", "nonsense")
            .unwrap_err()
            .to_string();
        assert!(e.contains("--dashboard nonsense"), "{e}");
        let e = parse_addr("--listen", "nonsense").unwrap_err().to_string();
        assert!(e.contains("--listen nonsense"), "{e}");
    }

    #[test]
    fn nearest_rank_is_the_smallest_value_at_or_above_the_share() {
        let v: Vec<f64> = (1..=200).map(f64::from).collect();
        assert_eq!(nearest_rank(&v, 0.99), Some(198.0));
        assert_eq!(nearest_rank(&[], 0.99), None);
        assert_eq!(nearest_rank(&[3.0], 0.99), Some(3.0));
    }
}
