//! `bench robustness`: a Monte Carlo over model mismatch in deterministic virtual time.
//!
//! The controllers are made from the config's model (eqs. 9, 14, 16); each sample draws an
//! emulated plant that differs from it (eq. 9's a, k2, ω, k1 scaled, each eq. 14 dead-zone edge
//! moved outward on its own), a slower duty ramp set on the boards, a reply latency on the link
//! and encoder noise. Every controller runs both of the paper's steps on every sample, and each
//! leg's settling time is divided by the physical limit of that leg's move on the sampled plant
//! ([`sim_rig::bound`]), so a ratio of 1 is as fast as any controller could be on that plant.

mod report;
mod sample;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use platform_ctl::{Outcome, StopKind, LEGS};
use thiserror::Error;

use crate::record::DEFAULT_CONFIG;
use crate::report::plots::PlotError;
use crate::report::INDEX_HTML;
use crate::stats::Percentiles;
use crate::study::{default_threads, run_jobs, virtual_run, StudyError};
use sim_rig::bound::{limit_ratio, physical_bound, Bound, BoundError};
use sim_rig::{
    Controller, ControllerKind, Scenario, ScenarioError, ScenarioErrorKind, Setup, DURATION_S,
};

pub use report::{
    all_legs_cells, all_legs_columns, charts, intro, render_html, render_text, summary_cells,
    summary_columns, write_runs_csv, write_study,
};
pub use sample::{draw, Range, Ranges, Sample};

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
    /// A safety rule stopped it.
    Stopped {
        /// Which rule.
        kind: StopKind,
        /// The reason as the runner gave it.
        reason: String,
    },
    /// It failed on the bus or in its telemetry.
    Failed {
        /// Where: `emulator`, `run` or `telemetry`.
        kind: &'static str,
        /// The error as the run gave it.
        reason: String,
    },
}

impl RunOutcome {
    /// `completed`, `stopped`, `failed`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::Stopped { .. } => "stopped",
            Self::Failed { .. } => "failed",
        }
    }

    /// The reason, empty for a completed run.
    pub fn reason(&self) -> &str {
        match self {
            Self::Completed => "",
            Self::Stopped { reason, .. } | Self::Failed { reason, .. } => reason,
        }
    }

    /// The kind of stop or failure runs are counted by, empty for a completed run.
    pub fn class(&self) -> &'static str {
        match self {
            Self::Completed => "",
            Self::Stopped { kind, .. } => stop_kind_name(*kind),
            Self::Failed { kind, .. } => kind,
        }
    }

    /// The outcome of a run that did not complete because of `error` (the run's own failure);
    /// `None` for an error of the config or plan.
    fn failed(error: &ScenarioError) -> Option<Self> {
        if error.kind() != ScenarioErrorKind::Run {
            return None;
        }
        let kind = match error {
            ScenarioError::Emulator(_) => "emulator",
            ScenarioError::Telemetry(_) => "telemetry",
            _ => "run",
        };
        Some(Self::Failed {
            kind,
            reason: error.to_string(),
        })
    }
}

/// The name a stop kind is counted under.
fn stop_kind_name(kind: StopKind) -> &'static str {
    match kind {
        StopKind::Interrupted => "interrupted",
        StopKind::Link => "failed cycles (link)",
        StopKind::Deadline => "missed deadlines",
        StopKind::Stroke => "out of stroke",
        StopKind::Control => "control",
        StopKind::Telemetry => "telemetry",
        _ => "other safety rule",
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

    /// Takes a completed run's step figures from its summary, each leg's ratio to its limit in
    /// `bound`, and notes the figures that could not be computed.
    fn record(&mut self, summary: &platform_ctl::Summary, bound: &Bound) {
        let mut notes = Vec::new();
        for (i, (leg, metrics)) in self.legs.iter_mut().zip(&summary.legs).enumerate() {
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
                self.pose_settling_s = m.settling_time;
                self.pose_overshoot_mm = Some(m.overshoot);
            }
            Some(Err(e)) => notes.push(format!("pose: {e}")),
            None => notes.push("pose: no estimates".to_owned()),
        }
        self.note = notes.join("; ");
    }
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
    /// Runs that did not complete, by outcome and kind of stop or failure.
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

impl Group {
    /// The figures of `rows` (all of one scenario and controller).
    pub fn of(scenario: Scenario, controller: ControllerKind, rows: &[&RunRow]) -> Self {
        let done: Vec<&&RunRow> = rows.iter().filter(|r| r.completed()).collect();
        let mut not_completed = BTreeMap::new();
        for r in rows.iter().filter(|r| !r.completed()) {
            let key = format!("{}: {}", r.outcome.name(), r.outcome.class());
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
            match virtual_run(&setup, trajectory.as_ref(), &options, &link) {
                Ok(run) => match run.report.end.outcome {
                    Outcome::Stopped(reason) => {
                        row.outcome = RunOutcome::Stopped {
                            kind: reason.kind(),
                            reason: reason.to_string(),
                        };
                    }
                    Outcome::Completed => row.record(&run.report.summary, &bound),
                },
                Err(e) => row.outcome = RunOutcome::failed(&e).ok_or_else(|| wrap(e))?,
            }
            rows.push(row);
        }
    }
    Ok(rows)
}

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
    let threads = plan.threads.clamp(1, plan.samples.max(1));
    let indices: Vec<usize> = (0..plan.samples).collect();
    let per_sample = run_jobs(
        &indices,
        threads,
        |&index| run_sample(plan, &controllers, &draw(&plan.ranges, plan.seed, index)),
        on_sample,
    )
    .map_err(|e| match e {
        StudyError::Job(e) => e,
        StudyError::Panicked => RobustnessError::Worker,
        StudyError::Pool(e) => RobustnessError::Arguments(e.to_string()),
    })?;
    let rows: Vec<RunRow> = per_sample.into_iter().flatten().collect();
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

/// Runs `bench robustness`: prints the tables and writes the report folder.
pub fn run_robustness(args: &RobustnessArgs) -> Result<Study, RobustnessError> {
    if args.samples == 0 {
        return Err(RobustnessError::Arguments(
            "--samples must be at least 1".to_owned(),
        ));
    }
    let nominal = Setup::load(&args.config)?;
    let threads = args.threads.unwrap_or_else(default_threads);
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
    use crate::study::shipped_setup as setup;

    #[test]
    fn runs_stopped_by_the_same_rule_count_together_whatever_their_message() {
        let nominal = setup();
        let sample = draw(&Ranges::DEFAULT, 1, 0);
        let bound = physical_bound(&nominal, Scenario::Dz).unwrap();
        let row = |outcome| RunRow {
            sample,
            duty_accel: 0,
            scenario: Scenario::Dz,
            controller: ControllerKind::Designed,
            outcome,
            legs: no_run(&bound),
            pose_settling_s: None,
            pose_overshoot_mm: None,
            note: String::new(),
        };
        let stopped = |count| RunOutcome::Stopped {
            kind: StopKind::Deadline,
            reason: format!("{count} cycles in a row took more than two control periods"),
        };
        let rows = [
            row(stopped(3)),
            row(stopped(12)),
            row(RunOutcome::Completed),
        ];
        let refs: Vec<&RunRow> = rows.iter().collect();
        let g = Group::of(Scenario::Dz, ControllerKind::Designed, &refs);
        assert_eq!(g.runs, 3);
        assert_eq!(g.completed, 1);
        assert_eq!(
            g.not_completed.into_iter().collect::<Vec<_>>(),
            vec![("stopped: missed deadlines".to_owned(), 2)]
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
