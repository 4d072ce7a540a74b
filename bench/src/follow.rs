//! `bench follow`: how closely `platform-ctl follow` tracks a live stream, in virtual time.
//!
//! The follower, the control loop and the controller (`[control]`'s gains by default, as
//! `platform-ctl follow`) are platform-ctl's own ([`platform_ctl::Runner::follow`]) over the emulator's in-memory bus; the stream is the
//! two-sine heave of the end-to-end test (±15 mm, 0.5 and 0.23 Hz), its datagrams delivered
//! to the follower's ingest at their virtual arrival times: regular at 30, 60 and 100 Hz, and
//! a jittery stream whose intervals are drawn uniformly from 5 to 50 ms. Each row gives the
//! lag that fits the estimated plate height best, the RMS and largest error after that lag,
//! the span ratio, and how far from home the plate ends after the stream stops.

use std::path::PathBuf;

use anyhow::{bail, Context as _};
use platform_ctl::control::designed::DesignedController;
use platform_ctl::follow::{
    fit_lag, two_sine_heave, FollowLimits, FollowReport, Follower, Ingest, InputKind, LagFit,
    OutOfWorkspace, Received, SharedFeed, TargetFeed, Workspace, DEFAULT_MAX_JOINT_ANGLE_DEG,
    DEFAULT_STREAM_TIMEOUT_MS,
};
use platform_ctl::run::telemetry::read_all;
use platform_ctl::{RunOptions, Runner, TelemetryWriter};

use crate::record::DEFAULT_CONFIG;
use sim_rig::{Rig, Setup};

/// Heave amplitude of the stream, mm.
pub const AMPLITUDE_MM: f64 = 15.0;

/// Stream length, s; the run goes on [`SETTLE_S`] after it to see the platform home.
pub const STREAM_S: f64 = 20.0;

/// Time after the stream stops that the run goes on, s: the stream timeout and the way home.
pub const SETTLE_S: f64 = 3.0;

/// Start of the window the fit covers, s: after the start-up transient of the first targets.
pub const WINDOW_START_S: f64 = 2.0;

/// Lags searched, s: from a follower 0.2 s ahead of the stream to one 0.5 s behind.
pub const LAGS_S: std::ops::RangeInclusive<f64> = -0.2..=0.5;

/// Arguments of `bench follow`.
#[derive(Debug, Clone, clap::Args)]
pub struct FollowArgs {
    /// Platform config (TOML).
    #[arg(long, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// Seed of the jittery stream's intervals.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Use the designed controller's gains instead of [control]'s (both with the model's
    /// feed-forward of the motion).
    #[arg(long)]
    pub designed: bool,
    /// Folder to write each stream's telemetry and target log into (`follow-<stream>.csv`,
    /// `follow-<stream>-targets.csv`).
    #[arg(long)]
    pub telemetry: Option<PathBuf>,
}

/// The timing of one stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StreamTiming {
    /// A datagram every 1/rate s.
    Regular(f64),
    /// Intervals uniform in `min..max` s.
    Jittery {
        /// Shortest interval, s.
        min_s: f64,
        /// Longest interval, s.
        max_s: f64,
    },
}

impl StreamTiming {
    /// The streams of the figure.
    pub const FIGURE: [StreamTiming; 4] = [
        StreamTiming::Regular(30.0),
        StreamTiming::Regular(60.0),
        StreamTiming::Regular(100.0),
        StreamTiming::Jittery {
            min_s: 0.005,
            max_s: 0.050,
        },
    ];

    /// Name in the table.
    pub fn name(&self) -> String {
        match self {
            Self::Regular(hz) => format!("{hz:.0} Hz"),
            Self::Jittery { min_s, max_s } => {
                format!("jittery {:.0}-{:.0} ms", min_s * 1e3, max_s * 1e3)
            }
        }
    }

    /// Send times over `0..until_s`, with `seed` for the jittery intervals.
    pub fn times(&self, until_s: f64, seed: u64) -> Vec<f64> {
        let mut rng = XorShift(seed.max(1));
        let mut out = Vec::new();
        let mut t = 0.0;
        while t < until_s {
            out.push(t);
            t += match *self {
                Self::Regular(hz) => 1.0 / hz,
                Self::Jittery { min_s, max_s } => min_s + (max_s - min_s) * rng.unit(),
            };
        }
        out
    }
}

/// A small xorshift generator: the jittery stream is the same for the same seed everywhere.
struct XorShift(u64);

impl XorShift {
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1_u64 << 53) as f64
    }
}

/// A stream delivered to the follower's ingest at the datagrams' virtual arrival times.
struct ScheduledFeed {
    datagrams: Vec<(f64, Vec<u8>)>,
    next: usize,
    ingest: Ingest,
    feed: SharedFeed,
}

impl TargetFeed for ScheduledFeed {
    fn newest(&mut self, t_s: f64) -> Option<Received> {
        while let Some((at, bytes)) = self.datagrams.get(self.next) {
            if *at > t_s {
                break;
            }
            // A refused datagram is counted by the ingest; the figure reads the counters.
            let _ = self.ingest.take(bytes, *at);
            self.next += 1;
        }
        self.feed.newest(t_s)
    }
}

/// One row of the figure.
#[derive(Debug)]
pub struct FollowRow {
    /// The stream.
    pub timing: StreamTiming,
    /// The fit of the estimated plate height to the stream.
    pub fit: LagFit,
    /// Plate height's distance from home at the end of the run, mm.
    pub home_error_mm: f64,
    /// The follow report.
    pub report: FollowReport,
    /// The telemetry CSV as written.
    pub telemetry_csv: Vec<u8>,
    /// The target log as written.
    pub targets_csv: Vec<u8>,
}

/// Follows one stream of `timing` on `setup` in virtual time.
pub fn follow_stream(
    setup: &Setup,
    timing: StreamTiming,
    seed: u64,
    designed: bool,
) -> anyhow::Result<FollowRow> {
    let config = &setup.config;
    let geometry = config.geometry()?;
    let workspace = Workspace::new(
        geometry,
        DEFAULT_MAX_JOINT_ANGLE_DEG,
        InputKind::Pose,
        false,
        OutOfWorkspace::Clamp,
    )?;
    let home_z = workspace.home().pose.z;
    let ingest = Ingest::new(workspace.clone(), InputKind::Pose);
    let shared = ingest.shared();
    let datagrams = timing
        .times(STREAM_S, seed)
        .into_iter()
        .map(|t| {
            let z = two_sine_heave(AMPLITUDE_MM, t);
            (t, format!("0,0,{z},0,0,0").into_bytes())
        })
        .collect();
    let feed = ScheduledFeed {
        datagrams,
        next: 0,
        feed: ingest.feed(),
        ingest,
    };
    let mut follower = Follower::new(
        feed,
        &workspace,
        FollowLimits::for_config(config),
        DEFAULT_STREAM_TIMEOUT_MS as f64 / 1e3,
        config.control_period_s(),
    );
    let mut options = RunOptions::with_config_gains(config, STREAM_S + SETTLE_S)?;
    if designed {
        let designed = DesignedController::for_config(config)?;
        options.gains = designed.gains;
        options.feed_forward = Some(designed.feed_forward()?);
    }

    let (mut bus, mut clock) = Rig::new(setup).connect()?;
    let mut telemetry = TelemetryWriter::new(Vec::new())?;
    let mut targets_csv = Vec::new();
    let report = Runner::builder(config)
        .bus(&mut bus)
        .clock(&mut clock)
        .telemetry(&mut telemetry)
        .build()?
        .follow(&mut follower, &shared, Some(&mut targets_csv), &options)?;
    if let platform_ctl::Outcome::Stopped(reason) = &report.end.outcome {
        bail!("follow of the {} stream stopped: {reason}", timing.name());
    }
    let telemetry_csv = telemetry.into_inner()?;
    let rows = read_all(telemetry_csv.as_slice())?;
    let heave: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| r.pose.map(|p| (r.time_s, p.z - home_z)))
        .collect();
    let fit = fit_lag(
        &heave,
        |t| two_sine_heave(AMPLITUDE_MM, t),
        WINDOW_START_S..STREAM_S,
        LAGS_S,
    )
    .context("no pose estimate in the fit window")?;
    let last = rows
        .iter()
        .rev()
        .find_map(|r| r.pose)
        .context("no pose estimate at the end")?;
    Ok(FollowRow {
        timing,
        fit,
        home_error_mm: (last.z - home_z).abs(),
        report,
        telemetry_csv,
        targets_csv,
    })
}

/// `bench follow`: the figure's streams, one table row each.
pub fn run_follow(args: &FollowArgs) -> anyhow::Result<Vec<FollowRow>> {
    let setup = Setup::load(&args.config)?;
    println!(
        "two-sine heave ±{AMPLITUDE_MM} mm (0.5 and 0.23 Hz) for {STREAM_S} s at {} Hz control, \
         {} gains, virtual time; fit over {WINDOW_START_S}-{STREAM_S} s",
        setup.config.control.rate_hz,
        if args.designed {
            "designed"
        } else {
            "[control]"
        }
    );
    println!(
        "{:<18} {:>9} {:>9} {:>9} {:>10} {:>9} {:>10} {:>11}",
        "stream", "rate Hz", "jitter ms", "lag ms", "rms mm", "max mm", "span %", "home mm"
    );
    let mut rows = Vec::new();
    for timing in StreamTiming::FIGURE {
        let row = follow_stream(&setup, timing, args.seed, args.designed)?;
        println!(
            "{:<18} {:>9.1} {:>9.2} {:>9.0} {:>10.3} {:>9.3} {:>10.1} {:>11.4}",
            timing.name(),
            row.report.stream.rate_hz,
            row.report.stream.jitter_ms,
            row.fit.lag_s * 1e3,
            row.fit.rms,
            row.fit.max,
            row.fit.span_ratio * 100.0,
            row.home_error_mm
        );
        if let Some(dir) = &args.telemetry {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let stem = timing.name().replace(' ', "-");
            for (suffix, bytes) in [("", &row.telemetry_csv), ("-targets", &row.targets_csv)] {
                let path = dir.join(format!("follow-{stem}{suffix}.csv"));
                std::fs::write(&path, bytes)
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
        }
        rows.push(row);
    }
    Ok(rows)
}
