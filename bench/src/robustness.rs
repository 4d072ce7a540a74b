//! `bench robustness`: a Monte Carlo over model mismatch in deterministic virtual time.
//!
//! The controllers are made from the config's model (eqs. 9, 14, 16); each sample draws an
//! emulated plant that differs from it (eq. 9's a, k2, ω, k1 scaled, each eq. 14 dead-zone edge
//! moved outward on its own), a slower duty ramp set on the boards, a reply latency on the link
//! and encoder noise. Every controller runs both of the paper's steps on every sample, and each
//! leg's settling time is divided by the physical limit of that leg's move on the sampled plant
//! ([`crate::bound`]), so a ratio of 1 is as fast as any controller could be on that plant.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use platform_ctl::LEGS;
use rand::{RngExt as _, SeedableRng as _};
use rand_xorshift::XorShiftRng;
use thiserror::Error;

use crate::record::DEFAULT_CONFIG;
use crate::report::html::{escape, Figure};
use crate::report::plots::{self, Chart, PlotError, Series};
use crate::report::INDEX_HTML;
use sim_rig::bound::{limit_ratio, physical_bound, Bound, BoundError};
use sim_rig::{
    Controller, ControllerKind, LateWakeups, LinkOptions, PlantMismatch, Rig, Scenario,
    ScenarioError, ScenarioErrorKind, Setup, DURATION_S,
};

/// Default number of sampled plants.
pub const DEFAULT_SAMPLES: usize = 200;
/// Default seed of the draws.
pub const DEFAULT_SEED: u64 = 20_250_901;
/// Legs whose length changes by more than this are "moving" legs, mm. The dy step moves two
/// legs by only a few mm, whose 2 % band is under 0.1 mm, so noise and the dead zone decide
/// their settling; they are reported apart.
pub const MOVING_LEG_MM: f64 = 10.0;
/// Default report folder.
pub const DEFAULT_OUT: &str = "report/robustness";
/// The CSV of every run.
pub const RUNS_CSV: &str = "runs.csv";
/// The text table, as printed.
pub const TABLE_TXT: &str = "table.txt";
/// Sub-folder of the plots.
pub const PLOTS_DIR: &str = "plots";

/// Arguments of `bench robustness`.
#[derive(Debug, Clone, clap::Args)]
pub struct RobustnessArgs {
    /// Platform config (TOML).
    #[arg(long, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// Number of sampled plants.
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    pub samples: usize,
    /// Seed of the draws: the same seed gives the same plants and the same table.
    #[arg(long, default_value_t = DEFAULT_SEED)]
    pub seed: u64,
    /// Length of every run in virtual time, s (paper-fit settles in about 6 s).
    #[arg(long, default_value_t = DURATION_S)]
    pub duration: f64,
    /// Worker threads (default: every core); the results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Report folder to write.
    #[arg(long, default_value = DEFAULT_OUT)]
    pub out: PathBuf,
}

/// Why the study could not be made.
#[derive(Debug, Error)]
pub enum RobustnessError {
    /// The config, a controller or a plan failed before any run.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A sample's physical limit could not be computed.
    #[error("sample {sample}, {scenario}: physical limit: {source}")]
    Bound {
        /// Sample index.
        sample: usize,
        /// Experiment.
        scenario: Scenario,
        /// Underlying error.
        source: BoundError,
    },
    /// A run failed for a reason that is not the run's own (the config or plan).
    #[error("sample {sample}, {scenario}/{controller}: {source}")]
    Run {
        /// Sample index.
        sample: usize,
        /// Experiment.
        scenario: Scenario,
        /// Controller.
        controller: ControllerKind,
        /// Underlying error.
        source: ScenarioError,
    },
    /// The arguments cannot be used.
    #[error("{0}")]
    Arguments(String),
    /// A worker thread panicked.
    #[error("a worker thread panicked")]
    Worker,
    /// A report file or folder could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// File or folder.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The runs CSV failed.
    #[error("runs CSV: {0}")]
    Csv(#[from] csv::Error),
    /// A plot failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// A closed interval a quantity is drawn from, uniformly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Range {
    const fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }

    /// Whether `x` lies in the interval.
    pub fn contains(&self, x: f64) -> bool {
        (self.lo..=self.hi).contains(&x)
    }

    fn draw(&self, rng: &mut XorShiftRng) -> f64 {
        if self.hi > self.lo {
            rng.random_range(self.lo..=self.hi)
        } else {
            self.lo
        }
    }
}

/// The intervals of every drawn quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranges {
    /// Factor on eq. 9's pole a.
    pub a: Range,
    /// Factor on eq. 9's gain k2.
    pub k2: Range,
    /// Factor on eq. 9's ω.
    pub omega: Range,
    /// Factor on eq. 9's k1.
    pub k1: Range,
    /// Outward move of each eq. 14 dead-zone edge, V (each edge drawn on its own).
    pub dead_zone_out_v: Range,
    /// Factor on `[control] duty_accel`, the duty ramp platform-ctl sets on the boards (the
    /// config's value is already the largest the board takes, so only slower ramps are drawn).
    pub duty_accel: Range,
    /// Delay before every reply on the link, ms.
    pub latency_ms: Range,
    /// Standard deviation of the encoder noise on the measured stroke, mm.
    pub noise_std_mm: Range,
    /// Share of the loop's wake-ups that come late (a host that is not real-time).
    pub late_share: Range,
    /// The longest a late wake-up overruns, ms (each drawn uniformly up to it).
    pub late_max_ms: Range,
}

impl Ranges {
    /// The default study.
    pub const DEFAULT: Self = Self {
        a: Range::new(0.75, 1.25),
        k2: Range::new(0.85, 1.15),
        omega: Range::new(0.9, 1.1),
        k1: Range::new(0.5, 1.5),
        dead_zone_out_v: Range::new(0.0, 0.4),
        duty_accel: Range::new(0.5, 1.0),
        latency_ms: Range::new(0.0, 2.0),
        noise_std_mm: Range::new(0.0, 0.005),
        late_share: Range::new(0.0, 0.03),
        late_max_ms: Range::new(0.0, 20.0),
    };

    /// One line per quantity, for the report.
    pub fn describe(&self) -> Vec<String> {
        let f = |name: &str, r: &Range, unit: &str| {
            format!("{name}: uniform in [{}, {}]{unit}", r.lo, r.hi)
        };
        vec![
            f("a (eq. 9 pole)", &self.a, " × model"),
            f("k2 (eq. 9 gain)", &self.k2, " × model"),
            f("ω (eq. 9)", &self.omega, " × model"),
            f("k1 (eq. 9)", &self.k1, " × model"),
            f(
                "dead-zone edges (eq. 14), each moved outward on its own by",
                &self.dead_zone_out_v,
                " V",
            ),
            f(
                "duty acceleration",
                &self.duty_accel,
                " × [control] duty_accel",
            ),
            f("reply latency", &self.latency_ms, " ms"),
            f("encoder noise std", &self.noise_std_mm, " mm"),
            f("share of late wake-ups", &self.late_share, ""),
            f("longest late wake-up", &self.late_max_ms, " ms"),
        ]
    }
}

/// One sampled plant, link and duty ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Index of the sample (its draws depend only on the seed and this).
    pub index: usize,
    /// Factor on a.
    pub a: f64,
    /// Factor on k2.
    pub k2: f64,
    /// Factor on ω.
    pub omega: f64,
    /// Factor on k1.
    pub k1: f64,
    /// Outward move of the negative dead-zone edge, V.
    pub dead_zone_low_out_v: f64,
    /// Outward move of the positive dead-zone edge, V.
    pub dead_zone_high_out_v: f64,
    /// Factor on the config's duty acceleration.
    pub duty_accel_factor: f64,
    /// Reply latency, ms.
    pub latency_ms: f64,
    /// Encoder noise standard deviation, mm.
    pub noise_std_mm: f64,
    /// Seed of the encoder noise.
    pub noise_seed: u64,
    /// Share of late wake-ups.
    pub late_share: f64,
    /// Longest late wake-up, ms.
    pub late_max_ms: f64,
    /// Seed of the late wake-ups.
    pub late_seed: u64,
}

/// Sample `index` of the study seeded with `seed`: a pure function of the two, so a sample
/// does not depend on how many are drawn or on which thread draws it.
pub fn draw(ranges: &Ranges, seed: u64, index: usize) -> Sample {
    // A golden-ratio stride keeps the per-sample seeds apart; seed_from_u64 mixes them further.
    let stream = seed ^ (index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let mut rng = XorShiftRng::seed_from_u64(stream);
    Sample {
        index,
        a: ranges.a.draw(&mut rng),
        k2: ranges.k2.draw(&mut rng),
        omega: ranges.omega.draw(&mut rng),
        k1: ranges.k1.draw(&mut rng),
        dead_zone_low_out_v: ranges.dead_zone_out_v.draw(&mut rng),
        dead_zone_high_out_v: ranges.dead_zone_out_v.draw(&mut rng),
        duty_accel_factor: ranges.duty_accel.draw(&mut rng),
        latency_ms: ranges.latency_ms.draw(&mut rng),
        noise_std_mm: ranges.noise_std_mm.draw(&mut rng),
        noise_seed: rng.random(),
        // Drawn last, so the other quantities of a seed are what they were before these.
        late_share: ranges.late_share.draw(&mut rng),
        late_max_ms: ranges.late_max_ms.draw(&mut rng),
        late_seed: rng.random(),
    }
}

impl Sample {
    /// Whether every drawn quantity lies in its interval.
    pub fn within(&self, ranges: &Ranges) -> bool {
        ranges.a.contains(self.a)
            && ranges.k2.contains(self.k2)
            && ranges.omega.contains(self.omega)
            && ranges.k1.contains(self.k1)
            && ranges.dead_zone_out_v.contains(self.dead_zone_low_out_v)
            && ranges.dead_zone_out_v.contains(self.dead_zone_high_out_v)
            && ranges.duty_accel.contains(self.duty_accel_factor)
            && ranges.latency_ms.contains(self.latency_ms)
            && ranges.noise_std_mm.contains(self.noise_std_mm)
            && ranges.late_share.contains(self.late_share)
            && ranges.late_max_ms.contains(self.late_max_ms)
    }

    /// The duty acceleration set on the boards, counts/s.
    pub fn duty_accel(&self, nominal: &Setup) -> u32 {
        (f64::from(nominal.config.control.duty_accel) * self.duty_accel_factor).round() as u32
    }

    /// The setup as this sample runs it (the emulated plant and the duty ramp changed) and its
    /// link.
    pub fn apply(&self, nominal: &Setup) -> (Setup, LinkOptions) {
        let mismatch = PlantMismatch {
            name: "sample",
            a: self.a,
            k2: self.k2,
            omega: self.omega,
            k1: self.k1,
            dead_zone_wider_v: 0.0,
        };
        let mut setup = nominal
            .with_mismatch(&mismatch)
            .with_dead_zone_moved_out(self.dead_zone_low_out_v, self.dead_zone_high_out_v);
        setup.config.control.duty_accel = self.duty_accel(nominal);
        let noise = &mut setup.emulator.plant.plant.noise;
        noise.std_mm = self.noise_std_mm;
        noise.seed = self.noise_seed;
        let link = LinkOptions {
            latency: Duration::from_secs_f64(self.latency_ms * 1e-3),
            late_wakeups: Some(LateWakeups {
                share: self.late_share,
                max: Duration::from_secs_f64(self.late_max_ms * 1e-3),
                seed: self.late_seed,
            }),
            replay: None,
        };
        (setup, link)
    }
}

/// One leg's figures in one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegFigures {
    /// Length change of the move, mm.
    pub change_mm: f64,
    /// Its physical limit on the sampled plant, s.
    pub limit_s: f64,
    /// 2 % settling time, s; `None` if it did not settle within the run.
    pub settling_s: Option<f64>,
    /// Settling time over the limit; `None` if it did not settle.
    pub ratio: Option<f64>,
    /// Overshoot beyond the target, mm; `None` if the leg had no step figures.
    pub overshoot_mm: Option<f64>,
}

impl LegFigures {
    /// Whether the leg moves by more than [`MOVING_LEG_MM`].
    pub fn moving(&self) -> bool {
        self.change_mm.abs() > MOVING_LEG_MM
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutcome {
    /// It ran its whole duration.
    Completed,
    /// A safety rule stopped it (the reason as the runner gave it).
    Stopped(String),
    /// It failed on the bus or in its telemetry.
    Failed(String),
}

impl RunOutcome {
    /// `completed`, `stopped`, `failed`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::Stopped(_) => "stopped",
            Self::Failed(_) => "failed",
        }
    }

    /// The reason, empty for a completed run.
    pub fn reason(&self) -> &str {
        match self {
            Self::Completed => "",
            Self::Stopped(r) | Self::Failed(r) => r,
        }
    }
}

/// One controller on one scenario on one sample.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// The sampled plant.
    pub sample: Sample,
    /// Its duty acceleration, counts/s.
    pub duty_accel: u32,
    /// Experiment.
    pub scenario: Scenario,
    /// Controller.
    pub controller: ControllerKind,
    /// How it ended.
    pub outcome: RunOutcome,
    /// Per leg figures, leg 1 first (settling and overshoot `None` unless completed).
    pub legs: [LegFigures; LEGS],
    /// Settling time of the moved pose axis (FK), s.
    pub pose_settling_s: Option<f64>,
    /// Overshoot of the moved pose axis, mm.
    pub pose_overshoot_mm: Option<f64>,
    /// Step figures that could not be computed, and why.
    pub note: String,
}

impl RunRow {
    /// The largest settling/limit ratio over the moving legs, infinite if one did not settle;
    /// `None` unless the run completed.
    pub fn worst_moving_ratio(&self) -> Option<f64> {
        self.completed().then(|| {
            self.legs
                .iter()
                .filter(|l| l.moving())
                .map(|l| l.ratio.unwrap_or(f64::INFINITY))
                .fold(f64::NEG_INFINITY, f64::max)
        })
    }

    /// The largest overshoot over all legs, mm; `None` unless the run completed.
    pub fn max_overshoot_mm(&self) -> Option<f64> {
        self.completed().then(|| {
            self.legs
                .iter()
                .filter_map(|l| l.overshoot_mm)
                .fold(0.0, f64::max)
        })
    }

    fn completed(&self) -> bool {
        self.outcome == RunOutcome::Completed
    }
}

/// p5, p50, p95 and the largest of a set of values (infinite entries allowed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percentiles {
    /// 5th percentile.
    pub p5: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest value.
    pub max: f64,
}

impl Percentiles {
    /// The percentiles of `values` (NaNs are dropped); `None` if none is left.
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut sorted: Vec<f64> = values.iter().copied().filter(|v| !v.is_nan()).collect();
        sorted.sort_by(f64::total_cmp);
        Some(Self {
            p5: percentile(&sorted, 5.0)?,
            p50: percentile(&sorted, 50.0)?,
            p95: percentile(&sorted, 95.0)?,
            max: *sorted.last()?,
        })
    }
}

/// The `p`-th percentile (0-100) of ascending `sorted`, interpolated linearly between the
/// closest ranks (rank p/100·(n−1), numpy's default); `None` for no values.
pub fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let rank = (p / 100.0).clamp(0.0, 1.0) * last as f64;
    let below = rank.floor() as usize;
    let above = (below + 1).min(last);
    let (lo, hi) = (sorted[below], sorted[above]);
    let f = rank - below as f64;
    // Equal ends (two infinities among them) would make the interpolation NaN.
    Some(if f == 0.0 || lo == hi {
        lo
    } else {
        lo + f * (hi - lo)
    })
}

/// What the study found for one controller on one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// Experiment.
    pub scenario: Scenario,
    /// Controller.
    pub controller: ControllerKind,
    /// Runs made.
    pub runs: usize,
    /// Runs that completed their duration.
    pub completed: usize,
    /// Completed runs in which a moving leg did not settle.
    pub unsettled: usize,
    /// Runs that did not complete, by reason (numbers in the reason replaced by `#`).
    pub not_completed: BTreeMap<String, usize>,
    /// Per completed run, the worst moving leg's settling/limit (unsettled: infinite).
    pub ratio: Option<Percentiles>,
    /// Per completed run, the largest leg overshoot, mm.
    pub overshoot_mm: Option<Percentiles>,
    /// Over every leg of every completed run: settling/limit (unsettled: infinite).
    pub ratio_all_legs: Option<Percentiles>,
    /// Over every leg of every completed run: overshoot, mm.
    pub overshoot_all_legs_mm: Option<Percentiles>,
    /// Legs of completed runs that did not settle, and all legs of completed runs.
    pub unsettled_legs: (usize, usize),
}

/// A stop reason with its numbers replaced by `#`, so runs stopped by the same rule count
/// together.
pub fn reason_class(reason: &str) -> String {
    let mut out = String::with_capacity(reason.len());
    let mut in_number = false;
    for c in reason.chars() {
        let numeric = c.is_ascii_digit() || (in_number && c == '.');
        if numeric {
            if !in_number {
                out.push('#');
            }
        } else {
            out.push(c);
        }
        in_number = numeric;
    }
    out
}

impl Group {
    /// The figures of `rows` (all of one scenario and controller).
    pub fn of(scenario: Scenario, controller: ControllerKind, rows: &[&RunRow]) -> Self {
        let done: Vec<&&RunRow> = rows.iter().filter(|r| r.completed()).collect();
        let mut not_completed = BTreeMap::new();
        for r in rows.iter().filter(|r| !r.completed()) {
            let key = format!("{}: {}", r.outcome.name(), reason_class(r.outcome.reason()));
            *not_completed.entry(key).or_insert(0) += 1;
        }
        let ratios: Vec<f64> = done.iter().filter_map(|r| r.worst_moving_ratio()).collect();
        let overshoots: Vec<f64> = done.iter().filter_map(|r| r.max_overshoot_mm()).collect();
        let legs: Vec<&LegFigures> = done.iter().flat_map(|r| r.legs.iter()).collect();
        let leg_ratios: Vec<f64> = legs
            .iter()
            .map(|l| l.ratio.unwrap_or(f64::INFINITY))
            .collect();
        let leg_overshoots: Vec<f64> = legs.iter().filter_map(|l| l.overshoot_mm).collect();
        Self {
            scenario,
            controller,
            runs: rows.len(),
            completed: done.len(),
            unsettled: ratios.iter().filter(|r| r.is_infinite()).count(),
            not_completed,
            ratio: Percentiles::of(&ratios),
            overshoot_mm: Percentiles::of(&overshoots),
            ratio_all_legs: Percentiles::of(&leg_ratios),
            overshoot_all_legs_mm: Percentiles::of(&leg_overshoots),
            unsettled_legs: (
                legs.iter().filter(|l| l.settling_s.is_none()).count(),
                legs.len(),
            ),
        }
    }
}

/// Everything the study produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    /// The intervals drawn from.
    pub ranges: Ranges,
    /// Seed of the draws.
    pub seed: u64,
    /// Length of every run, s.
    pub duration_s: f64,
    /// Every run, by sample, then scenario, then controller.
    pub rows: Vec<RunRow>,
    /// Per scenario and controller, in that order.
    pub groups: Vec<Group>,
    /// Wall time of all the runs.
    pub wall: Duration,
    /// Worker threads used.
    pub threads: usize,
}

/// What a study runs.
#[derive(Debug, Clone)]
pub struct StudyPlan<'a> {
    /// The config's setup (the controllers are made from its model).
    pub nominal: &'a Setup,
    /// The intervals to draw from.
    pub ranges: Ranges,
    /// Seed of the draws.
    pub seed: u64,
    /// Number of samples.
    pub samples: usize,
    /// Experiments to run on every sample.
    pub scenarios: Vec<Scenario>,
    /// Length of every run, s.
    pub duration_s: f64,
    /// Worker threads.
    pub threads: usize,
}

/// A leg's figures with no run behind them (the run did not complete).
fn no_run(bound: &Bound) -> [LegFigures; LEGS] {
    bound.legs.map(|b| LegFigures {
        change_mm: b.change_mm,
        limit_s: b.time_s,
        settling_s: None,
        ratio: None,
        overshoot_mm: None,
    })
}

/// Every controller on every scenario of one sample.
fn run_sample(
    plan: &StudyPlan<'_>,
    controllers: &[Controller],
    sample: &Sample,
) -> Result<Vec<RunRow>, RobustnessError> {
    let (setup, link) = sample.apply(plan.nominal);
    let mut rows = Vec::new();
    for &scenario in &plan.scenarios {
        // The limit depends only on the sampled plant and duty ramp: once per sample and
        // scenario, shared by every controller.
        let bound = physical_bound(&setup, scenario).map_err(|source| RobustnessError::Bound {
            sample: sample.index,
            scenario,
            source,
        })?;
        for controller in controllers {
            let kind = controller.kind();
            let wrap = |source| RobustnessError::Run {
                sample: sample.index,
                scenario,
                controller: kind,
                source,
            };
            // The controllers are planned on the config's model, as platform-ctl would.
            let (trajectory, options) = plan
                .nominal
                .plan(scenario, controller, plan.duration_s)
                .map_err(wrap)?;
            let mut row = RunRow {
                sample: *sample,
                duty_accel: setup.config.control.duty_accel,
                scenario,
                controller: kind,
                outcome: RunOutcome::Completed,
                legs: no_run(&bound),
                pose_settling_s: None,
                pose_overshoot_mm: None,
                note: String::new(),
            };
            match Rig::new(&setup)
                .link(link.clone())
                .run(trajectory.as_ref(), &options)
                .and_then(|run| run.completed(scenario, kind))
            {
                Ok(run) => {
                    let summary = &run.report.summary;
                    let mut notes = Vec::new();
                    for (i, (leg, metrics)) in row.legs.iter_mut().zip(&summary.legs).enumerate() {
                        match metrics {
                            Ok(m) => {
                                leg.settling_s = m.settling_time;
                                leg.ratio = limit_ratio(m.settling_time, &bound.legs[i]);
                                leg.overshoot_mm = Some(m.overshoot);
                            }
                            Err(e) => notes.push(format!("leg {}: {e}", i + 1)),
                        }
                    }
                    match summary.pose.as_ref().map(|p| &p.metrics) {
                        Some(Ok(m)) => {
                            row.pose_settling_s = m.settling_time;
                            row.pose_overshoot_mm = Some(m.overshoot);
                        }
                        Some(Err(e)) => notes.push(format!("pose: {e}")),
                        None => notes.push("pose: no estimates".to_owned()),
                    }
                    row.note = notes.join("; ");
                }
                Err(ScenarioError::Stopped { reason, .. }) => {
                    row.outcome = RunOutcome::Stopped(reason);
                }
                Err(e) if e.kind() == ScenarioErrorKind::Run => {
                    row.outcome = RunOutcome::Failed(e.to_string());
                }
                Err(e) => return Err(wrap(e)),
            }
            rows.push(row);
        }
    }
    Ok(rows)
}

/// One sample's rows, with its index.
type SampleResult = (usize, Result<Vec<RunRow>, RobustnessError>);

/// Runs the study: every sample on `plan.threads` threads, the rows in sample order whatever
/// the thread count. `on_sample` is called as each sample finishes.
pub fn run_study(
    plan: &StudyPlan<'_>,
    on_sample: &(dyn Fn() + Sync),
) -> Result<Study, RobustnessError> {
    if !(plan.duration_s.is_finite() && plan.duration_s > 0.0) {
        return Err(RobustnessError::Arguments(format!(
            "the duration must be a positive number of seconds, not {}",
            plan.duration_s
        )));
    }
    let controllers = plan.nominal.controllers()?;
    let started = Instant::now();
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let results: Mutex<Vec<SampleResult>> = Mutex::new(Vec::with_capacity(plan.samples));
    let threads = plan.threads.clamp(1, plan.samples.max(1));
    let joined: Vec<std::thread::Result<()>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| loop {
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    if index >= plan.samples || failed.load(Ordering::Relaxed) {
                        break;
                    }
                    let sample = draw(&plan.ranges, plan.seed, index);
                    let result = run_sample(plan, &controllers, &sample);
                    if result.is_err() {
                        failed.store(true, Ordering::Relaxed);
                    }
                    // A poisoned lock means another worker panicked; that is reported below.
                    if let Ok(mut all) = results.lock() {
                        all.push((index, result));
                    }
                    on_sample();
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join()).collect()
    });
    if joined.iter().any(Result::is_err) {
        return Err(RobustnessError::Worker);
    }
    let mut results = results.into_inner().map_err(|_| RobustnessError::Worker)?;
    results.sort_by_key(|(index, _)| *index);
    let mut rows = Vec::new();
    for (_, result) in results {
        rows.extend(result?);
    }
    let wall = started.elapsed();
    let mut groups = Vec::new();
    for &scenario in &plan.scenarios {
        for controller in &controllers {
            let kind = controller.kind();
            let of: Vec<&RunRow> = rows
                .iter()
                .filter(|r| r.scenario == scenario && r.controller == kind)
                .collect();
            groups.push(Group::of(scenario, kind, &of));
        }
    }
    Ok(Study {
        ranges: plan.ranges,
        seed: plan.seed,
        duration_s: plan.duration_s,
        rows,
        groups,
        wall,
        threads,
    })
}

/// A figure for tables: 3 decimals, `inf` for a share that did not settle, `–` for none.
fn shown(v: Option<f64>) -> String {
    match v {
        None => "–".to_owned(),
        Some(x) if x.is_infinite() => "inf".to_owned(),
        Some(x) => format!("{x:.3}"),
    }
}

fn share(part: usize, whole: usize) -> String {
    if whole == 0 {
        "–".to_owned()
    } else {
        format!("{:.1} %", 100.0 * part as f64 / whole as f64)
    }
}

/// Column headings of the summary table.
pub const SUMMARY_COLUMNS: [&str; 14] = [
    "scenario",
    "controller",
    "runs",
    "stopped/failed",
    "unsettled",
    "ratio p5",
    "ratio p50",
    "ratio p95",
    "ratio max",
    "overshoot p5",
    "overshoot p50",
    "overshoot p95",
    "overshoot max",
    "unsettled legs (all)",
];

/// Cells of one group's row, in [`SUMMARY_COLUMNS`] order. The ratios are of the worst moving
/// leg, the overshoots (mm) the largest of all legs, per completed run.
pub fn summary_cells(g: &Group) -> Vec<String> {
    let mut cells = vec![
        g.scenario.name().to_owned(),
        g.controller.name().to_owned(),
        g.runs.to_string(),
        share(g.runs - g.completed, g.runs),
        share(g.unsettled, g.completed),
    ];
    cells.extend(percentile_cells(&g.ratio));
    cells.extend(percentile_cells(&g.overshoot_mm));
    cells.push(share(g.unsettled_legs.0, g.unsettled_legs.1));
    cells
}

/// p5, p50, p95 and max as table cells ("–" for each when there is nothing to rank).
fn percentile_cells(x: &Option<Percentiles>) -> [String; 4] {
    let p = |f: fn(&Percentiles) -> f64| shown(x.as_ref().map(f));
    [p(|p| p.p5), p(|p| p.p50), p(|p| p.p95), p(|p| p.max)]
}

/// Column headings of the all-legs table.
pub const ALL_LEGS_COLUMNS: [&str; 10] = [
    "scenario",
    "controller",
    "legs",
    "ratio p5",
    "ratio p50",
    "ratio p95",
    "ratio max",
    "overshoot p5",
    "overshoot p50",
    "overshoot p95",
];

/// Cells of one group's all-legs row, in [`ALL_LEGS_COLUMNS`] order.
pub fn all_legs_cells(g: &Group) -> Vec<String> {
    let mut cells = vec![
        g.scenario.name().to_owned(),
        g.controller.name().to_owned(),
        g.unsettled_legs.1.to_string(),
    ];
    cells.extend(percentile_cells(&g.ratio_all_legs));
    // The all-legs table has no overshoot max column.
    cells.extend(
        percentile_cells(&g.overshoot_all_legs_mm)
            .into_iter()
            .take(3),
    );
    cells
}

fn text_table(headings: &[&str], rows: &[Vec<String>]) -> String {
    let mut widths: Vec<usize> = headings.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (w, c) in widths.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let mut out = String::new();
    let mut line = |cells: &mut dyn Iterator<Item = &str>| {
        let parts: Vec<String> = cells
            .zip(&widths)
            .map(|(c, w)| format!("{c:>w$}", w = *w))
            .collect();
        out.push_str(parts.join("  ").trim_end());
        out.push('\n');
    };
    line(&mut headings.iter().copied());
    for r in rows {
        line(&mut r.iter().map(String::as_str));
    }
    out
}

/// The text report: the ranges, both tables and the reasons runs did not complete.
pub fn render_text(study: &Study) -> String {
    let mut out = String::new();
    for p in intro(study) {
        out.push_str(&p);
        out.push('\n');
    }
    out.push('\n');
    out.push_str("Per run: worst moving leg's settling/limit, largest leg overshoot (mm)\n");
    let rows: Vec<Vec<String>> = study.groups.iter().map(summary_cells).collect();
    out.push_str(&text_table(&SUMMARY_COLUMNS, &rows));
    out.push('\n');
    out.push_str("Every leg of every completed run (the small dy legs included)\n");
    let rows: Vec<Vec<String>> = study.groups.iter().map(all_legs_cells).collect();
    out.push_str(&text_table(&ALL_LEGS_COLUMNS, &rows));
    let reasons = reason_lines(study);
    if !reasons.is_empty() {
        out.push('\n');
        out.push_str("Runs that did not complete\n");
        for r in reasons {
            out.push_str(&r);
            out.push('\n');
        }
    }
    out
}

fn reason_lines(study: &Study) -> Vec<String> {
    let mut out = Vec::new();
    for g in &study.groups {
        for (reason, n) in &g.not_completed {
            out.push(format!(
                "{}/{}: {n} × {reason}",
                g.scenario.name(),
                g.controller.name()
            ));
        }
    }
    out
}

/// The paragraphs above the tables: how the runs were made and what the figures mean.
pub fn intro(study: &Study) -> Vec<String> {
    let samples = study
        .rows
        .iter()
        .map(|r| r.sample.index + 1)
        .max()
        .unwrap_or(0);
    let mut out = vec![
        format!(
            "Model mismatch Monte Carlo: {samples} sampled plants (seed {}), every controller on the paper's 50 mm steps, {} s of deterministic virtual time per run (the same for every controller: paper-fit settles in about 6 s, and a common record length keeps the settling figures comparable), {} runs in {:.1} s of wall time on {} threads.",
            study.seed,
            study.duration_s,
            study.rows.len(),
            study.wall.as_secs_f64(),
            study.threads,
        ),
        "The controllers are made from the config's model; each sample's emulated plant, duty ramp, link and encoders differ from it, drawn independently:".to_owned(),
    ];
    out.extend(
        study
            .ranges
            .describe()
            .into_iter()
            .map(|d| format!("  {d}")),
    );
    out.push(format!(
        "ratio: a leg's 2 % settling time over the physical limit of that leg's move on the sampled plant (bang-bang at full voltage with braking, through the sampled duty ramp); per run the worst of the legs moving more than {MOVING_LEG_MM} mm, infinite (inf) if one of them did not settle within the run. overshoot: the largest of the six legs', mm. Percentiles over completed runs; runs a safety rule stopped, or that failed on the bus, are counted apart by reason."
    ));
    out
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RobustnessError + '_ {
    move |source| RobustnessError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(String::new, |x| format!("{x}"))
}

/// Writes every run as one CSV row: the sample's draws, then the figures.
pub fn write_runs_csv<W: std::io::Write>(rows: &[RunRow], out: W) -> Result<(), csv::Error> {
    let mut w = csv::Writer::from_writer(out);
    let mut head: Vec<String> = [
        "sample",
        "scenario",
        "controller",
        "outcome",
        "reason",
        "a_factor",
        "k2_factor",
        "omega_factor",
        "k1_factor",
        "dead_zone_low_out_v",
        "dead_zone_high_out_v",
        "duty_accel_factor",
        "duty_accel",
        "latency_ms",
        "noise_std_mm",
        "noise_seed",
        "worst_moving_ratio",
        "max_overshoot_mm",
        "pose_settling_s",
        "pose_overshoot_mm",
    ]
    .map(str::to_owned)
    .to_vec();
    for leg in 1..=LEGS {
        for what in [
            "change_mm",
            "limit_s",
            "settling_s",
            "ratio",
            "overshoot_mm",
        ] {
            head.push(format!("leg{leg}_{what}"));
        }
    }
    head.push("note".to_owned());
    w.write_record(&head)?;
    for r in rows {
        let s = &r.sample;
        let mut rec = vec![
            s.index.to_string(),
            r.scenario.name().to_owned(),
            r.controller.name().to_owned(),
            r.outcome.name().to_owned(),
            r.outcome.reason().to_owned(),
            s.a.to_string(),
            s.k2.to_string(),
            s.omega.to_string(),
            s.k1.to_string(),
            s.dead_zone_low_out_v.to_string(),
            s.dead_zone_high_out_v.to_string(),
            s.duty_accel_factor.to_string(),
            r.duty_accel.to_string(),
            s.latency_ms.to_string(),
            s.noise_std_mm.to_string(),
            s.noise_seed.to_string(),
            opt(r.worst_moving_ratio()),
            opt(r.max_overshoot_mm()),
            opt(r.pose_settling_s),
            opt(r.pose_overshoot_mm),
        ];
        for l in &r.legs {
            rec.extend([
                l.change_mm.to_string(),
                l.limit_s.to_string(),
                opt(l.settling_s),
                opt(l.ratio),
                opt(l.overshoot_mm),
            ]);
        }
        rec.push(r.note.clone());
        w.write_record(&rec)?;
    }
    w.flush()?;
    Ok(())
}

/// Empirical CDF of `values`' finite entries as a step line; the entries that are not finite
/// (runs that did not settle) keep the curve below 1.
fn cdf_points(values: &[f64]) -> Vec<(f64, f64)> {
    let n = values.len();
    let mut finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    finite.sort_by(f64::total_cmp);
    let mut points = Vec::with_capacity(2 * finite.len());
    for (i, &x) in finite.iter().enumerate() {
        points.push((x, i as f64 / n as f64));
        points.push((x, (i + 1) as f64 / n as f64));
    }
    points
}

/// One CDF chart of a per-run figure, a line per scenario and controller (dy dashed).
fn cdf_chart(study: &Study, title: &str, x_label: &str, f: fn(&RunRow) -> Option<f64>) -> Chart {
    let series = study
        .groups
        .iter()
        .map(|g| {
            let values: Vec<f64> = study
                .rows
                .iter()
                .filter(|r| r.scenario == g.scenario && r.controller == g.controller)
                .filter_map(f)
                .collect();
            Series {
                name: format!("{} {}", g.scenario.name(), g.controller.name()),
                points: cdf_points(&values),
                dashed: g.scenario == Scenario::Dy,
            }
        })
        .collect();
    Chart {
        title: title.to_owned(),
        x_label: x_label.to_owned(),
        y_label: "share of completed runs".to_owned(),
        series,
    }
}

/// The charts of the report: a CDF of the ratio per controller (their scales differ by far),
/// and one of the overshoot.
pub fn charts(study: &Study) -> Vec<(String, Chart)> {
    let mut out = Vec::new();
    let mut kinds: Vec<ControllerKind> = Vec::new();
    for g in &study.groups {
        if !kinds.contains(&g.controller) {
            kinds.push(g.controller);
        }
    }
    for kind in kinds {
        let only = Study {
            groups: study
                .groups
                .iter()
                .filter(|g| g.controller == kind)
                .cloned()
                .collect(),
            ..study.clone()
        };
        out.push((
            format!("ratio_cdf_{}", kind.name()),
            cdf_chart(
                &only,
                &format!(
                    "{}: settling / physical limit, worst leg moving > {MOVING_LEG_MM} mm",
                    kind.name()
                ),
                "settling time / limit on the sampled plant",
                RunRow::worst_moving_ratio,
            ),
        ));
    }
    out.push((
        "overshoot_cdf".to_owned(),
        cdf_chart(
            study,
            "largest leg overshoot",
            "overshoot (mm)",
            RunRow::max_overshoot_mm,
        ),
    ));
    out
}

fn html_table(h: &mut String, headings: &[&str], rows: &[Vec<String>]) {
    h.push_str("<table>\n<tr>");
    for c in headings {
        let _ = write!(h, "<th>{}</th>", escape(c));
    }
    h.push_str("</tr>\n");
    for r in rows {
        h.push_str("<tr>");
        for (i, c) in r.iter().enumerate() {
            let class = if i < 2 { "" } else { " class=\"n\"" };
            let _ = write!(h, "<td{class}>{}</td>", escape(c));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
}

/// The page: the intro, both tables, the reasons, the files and the plots.
pub fn render_html(study: &Study, files: &[String], figures: &[Figure]) -> String {
    let title = "Stewart platform: controllers under model mismatch (virtual time)";
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    let _ = writeln!(h, "<title>{}</title>", escape(title));
    h.push_str(
        "<style>\nbody{font-family:sans-serif;margin:2em;max-width:1100px}\n\
         table{border-collapse:collapse;font-size:0.9em}\n\
         td,th{border:1px solid #bbb;padding:2px 6px}\ntd.n{text-align:right}\n\
         img{max-width:100%;border:1px solid #ddd}\n</style>\n</head>\n<body>\n",
    );
    let _ = writeln!(h, "<h1>{}</h1>", escape(title));
    for p in intro(study) {
        let _ = writeln!(h, "<p>{}</p>", escape(&p));
    }
    h.push_str("<h2>Per run: worst moving leg's settling/limit, largest leg overshoot (mm)</h2>\n");
    let rows: Vec<Vec<String>> = study.groups.iter().map(summary_cells).collect();
    html_table(&mut h, &SUMMARY_COLUMNS, &rows);
    h.push_str("<h2>Every leg of every completed run (the small dy legs included)</h2>\n");
    let rows: Vec<Vec<String>> = study.groups.iter().map(all_legs_cells).collect();
    html_table(&mut h, &ALL_LEGS_COLUMNS, &rows);
    let reasons = reason_lines(study);
    if !reasons.is_empty() {
        h.push_str("<h2>Runs that did not complete</h2>\n<ul>\n");
        for r in reasons {
            let _ = writeln!(h, "<li>{}</li>", escape(&r));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("<h2>Files</h2>\n<ul>\n");
    for f in files {
        let f = escape(f);
        let _ = writeln!(h, "<li><a href=\"{f}\">{f}</a></li>");
    }
    h.push_str("</ul>\n<h2>Plots</h2>\n");
    for fig in figures {
        let (png, svg, caption) = (escape(&fig.png), escape(&fig.svg), escape(&fig.caption));
        let _ = writeln!(
            h,
            "<h3>{caption}</h3>\n<p><a href=\"{svg}\"><img src=\"{png}\" alt=\"{caption}\"></a></p>"
        );
    }
    h.push_str("</body>\n</html>\n");
    h
}

/// Writes the report folder (created if needed): the runs CSV, the text table, the plots and
/// the page; returns every file written, the page last.
pub fn write_study(dir: &Path, study: &Study) -> Result<Vec<PathBuf>, RobustnessError> {
    let plots_dir = dir.join(PLOTS_DIR);
    for d in [dir, plots_dir.as_path()] {
        std::fs::create_dir_all(d).map_err(io_err(d))?;
    }
    let mut written = Vec::new();
    let csv_path = dir.join(RUNS_CSV);
    let file = std::fs::File::create(&csv_path).map_err(io_err(&csv_path))?;
    write_runs_csv(&study.rows, std::io::BufWriter::new(file))?;
    written.push(csv_path);
    let text_path = dir.join(TABLE_TXT);
    std::fs::write(&text_path, render_text(study)).map_err(io_err(&text_path))?;
    written.push(text_path);
    let mut figures = Vec::new();
    for (stem, chart) in charts(study) {
        // A chart with no finite point (every run stopped or unsettled) has nothing to draw.
        if chart.series.iter().all(|s| s.points.is_empty()) {
            continue;
        }
        let [png, svg] = plots::render(&chart, &plots_dir.join(&stem))?;
        figures.push(Figure {
            caption: chart.title.clone(),
            png: format!("{PLOTS_DIR}/{stem}.png"),
            svg: format!("{PLOTS_DIR}/{stem}.svg"),
        });
        written.push(png);
        written.push(svg);
    }
    let page = dir.join(INDEX_HTML);
    let files = [RUNS_CSV.to_owned(), TABLE_TXT.to_owned()];
    std::fs::write(&page, render_html(study, &files, &figures)).map_err(io_err(&page))?;
    written.push(page);
    Ok(written)
}

/// Runs `bench robustness`: prints the tables and writes the report folder.
pub fn run_robustness(args: &RobustnessArgs) -> Result<Study, RobustnessError> {
    if args.samples == 0 {
        return Err(RobustnessError::Arguments(
            "--samples must be at least 1".to_owned(),
        ));
    }
    let nominal = Setup::load(&args.config)?;
    let threads = args.threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let plan = StudyPlan {
        nominal: &nominal,
        ranges: Ranges::DEFAULT,
        seed: args.seed,
        samples: args.samples,
        scenarios: Scenario::ALL.to_vec(),
        duration_s: args.duration,
        threads,
    };
    let bar = indicatif::ProgressBar::new(args.samples as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} samples {eta}")
    {
        bar.set_style(style);
    }
    let study = run_study(&plan, &|| bar.inc(1))?;
    bar.finish_and_clear();
    print!("{}", render_text(&study));
    let written = write_study(&args.out, &study)?;
    println!(
        "report: {} ({} files)",
        args.out.join(INDEX_HTML).display(),
        written.len()
    );
    Ok(study)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> Setup {
        Setup::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/platform.toml"
        )))
        .unwrap()
    }

    #[test]
    fn the_sampler_is_a_function_of_seed_and_index_and_stays_in_its_ranges() {
        let r = Ranges::DEFAULT;
        let first: Vec<Sample> = (0..500).map(|i| draw(&r, 7, i)).collect();
        let again: Vec<Sample> = (0..500).map(|i| draw(&r, 7, i)).collect();
        assert_eq!(first, again);
        assert!(first.iter().all(|s| s.within(&r)));
        assert_ne!(draw(&r, 8, 0), first[0]);
        assert_ne!(first[1], first[0]);
        // The draws cover their ranges rather than sitting at one point.
        let a: Vec<f64> = first.iter().map(|s| s.a).collect();
        let lo = a.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(lo < 0.8 && hi > 1.2, "{lo} {hi}");
        // The two dead-zone edges are drawn on their own.
        assert!(first
            .iter()
            .any(|s| (s.dead_zone_low_out_v - s.dead_zone_high_out_v).abs() > 0.1));
    }

    #[test]
    fn a_sample_changes_the_emulated_plant_the_duty_ramp_and_the_link_but_not_the_model() {
        let nominal = setup();
        let s = draw(&Ranges::DEFAULT, 1, 3);
        let (changed, link) = s.apply(&nominal);
        let (p0, p1) = (&nominal.emulator.plant, &changed.emulator.plant);
        assert!((p1.plant.a - p0.plant.a * s.a).abs() < 1e-9);
        assert!((p1.plant.k1 - p0.plant.k1 * s.k1).abs() < 1e-12);
        assert!(
            (p1.actuator.dead_zone_low_v - (p0.actuator.dead_zone_low_v - s.dead_zone_low_out_v))
                .abs()
                < 1e-12
        );
        assert!(
            (p1.actuator.dead_zone_high_v
                - (p0.actuator.dead_zone_high_v + s.dead_zone_high_out_v))
                .abs()
                < 1e-12
        );
        assert_eq!(p1.plant.noise.std_mm, s.noise_std_mm);
        assert_eq!(changed.config.control.duty_accel, s.duty_accel(&nominal));
        assert!(changed.config.control.duty_accel <= nominal.config.control.duty_accel);
        assert!((link.latency.as_secs_f64() * 1e3 - s.latency_ms).abs() < 1e-6);
        // The controllers' model is the config's.
        assert_eq!(changed.model(), nominal.model());
    }

    #[test]
    fn percentiles_interpolate_between_closest_ranks() {
        let v: Vec<f64> = (1..=11).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), Some(6.0));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&v, 100.0), Some(11.0));
        assert!((percentile(&v, 5.0).unwrap() - 1.5).abs() < 1e-12);
        assert!((percentile(&v, 95.0).unwrap() - 10.5).abs() < 1e-12);
        assert_eq!(percentile(&[], 50.0), None);
        assert_eq!(percentile(&[3.0], 95.0), Some(3.0));
        // Runs that never settled count as infinite and push the upper percentiles there.
        let p = Percentiles::of(&[2.0, 1.0, f64::INFINITY, f64::INFINITY]).unwrap();
        assert!((p.p5 - 1.15).abs() < 1e-12, "{p:?}");
        assert_eq!(p.p95, f64::INFINITY);
        assert_eq!(p.max, f64::INFINITY);
        assert_eq!(Percentiles::of(&[f64::NAN]), None);
    }

    #[test]
    fn stop_reasons_count_together_whatever_their_numbers() {
        assert_eq!(
            reason_class("3 failed cycles in a row, last: timeout after 20 ms"),
            "# failed cycles in a row, last: timeout after # ms"
        );
        assert_eq!(
            reason_class("measurement out of stroke at t = 1.250 s"),
            reason_class("measurement out of stroke at t = 7.5 s")
        );
    }

    #[test]
    fn a_tiny_study_has_one_row_per_sample_controller_and_scenario_whatever_the_threads() {
        let nominal = setup();
        let plan = |threads| StudyPlan {
            nominal: &nominal,
            ranges: Ranges::DEFAULT,
            seed: DEFAULT_SEED,
            samples: 2,
            scenarios: vec![Scenario::Dz],
            duration_s: 1.5,
            threads,
        };
        let one = run_study(&plan(1), &|| {}).unwrap();
        let controllers = nominal.controllers().unwrap();
        assert_eq!(one.rows.len(), 2 * controllers.len());
        for (i, c) in controllers.iter().enumerate() {
            for s in 0..2 {
                let row = &one.rows[s * controllers.len() + i];
                assert_eq!(
                    (row.sample.index, row.controller, row.scenario),
                    (s, c.kind(), Scenario::Dz)
                );
            }
        }
        for row in one
            .rows
            .iter()
            .filter(|r| r.controller == ControllerKind::Designed)
        {
            assert_eq!(row.outcome, RunOutcome::Completed, "{row:?}");
            for leg in &row.legs {
                let ratio = leg.ratio.unwrap();
                assert!(ratio.is_finite() && ratio > 0.5, "{row:?}");
                assert!(leg.limit_s > 0.5, "{row:?}");
            }
        }
        assert_eq!(one.groups.len(), controllers.len());
        let two = run_study(&plan(2), &|| {}).unwrap();
        assert_eq!(one.rows, two.rows);
        let mut csv = Vec::new();
        write_runs_csv(&one.rows, &mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        assert_eq!(text.lines().count(), 1 + one.rows.len());
        assert!(render_text(&one).contains("designed"));
    }
}
