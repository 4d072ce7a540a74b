//! `bench paper`: the paper's two experiments with both controllers side by side, the
//! physical bound, the paper's own figures, a printed table and the report folder.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use indicatif::{ProgressBar, ProgressStyle};
use platform_ctl::control::designed::DESIGNED_PEAK_SHARE;

use crate::host::hil::{locate_binaries, run_hil};
use crate::mismatch::{
    mismatch_rows, JUDGED_SHARE, LIMIT_RATIO_TARGET, MISMATCH_RUN_S, NEAR_LIMIT_OVERSHOOT_MM,
};
use crate::report::table::{bound_line, paper_lines, summary_lines, Line, Signal, Source};
use crate::report::{write_report, PaperReport, RunRecord, INDEX_HTML};
use sim_rig::bound::physical_bound;
use sim_rig::{Controller, ControllerKind, PlantMismatch, Rig, Scenario, Setup, DURATION_S};

/// The designed controller's 2 % settling target, s.
pub const TARGET_SETTLING_S: f64 = 1.0;
/// The designed controller's overshoot target, mm.
pub const TARGET_OVERSHOOT_MM: f64 = 0.5;

/// Arguments of `bench paper`.
#[derive(Debug, Clone, clap::Args)]
pub struct PaperArgs {
    /// Platform config (TOML).
    #[arg(long, default_value = "config/platform.toml")]
    pub config: PathBuf,
    /// Report folder to write.
    #[arg(long, default_value = "report")]
    pub out: PathBuf,
    /// Also run every scenario through the real binaries (`plant-emulator` on a pty,
    /// `platform-ctl run`) in real time; build them first with `cargo build --release`.
    #[arg(long)]
    pub hil: bool,
    /// Folder holding the `plant-emulator` and `platform-ctl` binaries for --hil (default: the
    /// folder of this executable, i.e. target/<profile>/).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
}

/// Whether the designed controller met its targets on one scenario, as a sentence.
fn target_verdict(scenario: Scenario, line: &Line) -> String {
    let settled = line.settling_s.is_some_and(|t| t <= TARGET_SETTLING_S);
    let small = line.overshoot_mm.is_some_and(|o| o <= TARGET_OVERSHOOT_MM);
    let shown = |v: Option<f64>, unit: &str| {
        v.map_or_else(|| "none".to_owned(), |x| format!("{x:.3} {unit}"))
    };
    format!(
        "designed on {scenario} ({}): settling {} (target <= {TARGET_SETTLING_S} s), overshoot {} (target <= {TARGET_OVERSHOOT_MM} mm): {}",
        line.source.name(),
        shown(line.settling_s, "s"),
        shown(line.overshoot_mm, "mm"),
        if settled && small { "met" } else { "NOT met" }
    )
}

fn describe(controller: &Controller) -> String {
    let g = controller.gains();
    match controller {
        Controller::PaperFit { .. } => format!(
            "paper-fit: plain eq. 17 PID on the raw step, kp {:.4} V/mm, ki {:.4} V/(mm·s), kd {:.4} V·s/mm. The paper publishes no gains: these were FITTED (bench fit-paper) so the simulated dz step settles in about 6 s with about 5 mm of overshoot, like the paper's simulation (Fig. 7).",
            g.kp, g.ki, g.kd
        ),
        Controller::Designed(designed) => format!(
            "designed (platform-ctl run --gains designed): pole placement on the identified model (eqs. 9, 16; from {}) giving kp {:.4} V/mm, ki {:.4} V/(mm·s), kd {:.4} V·s/mm, following a planned move (quintic, peak leg speed {:.1} mm/s and acceleration {:.0} mm/s², {:.2} times the full-voltage figures) with velocity and acceleration feed-forward.",
            designed.model_source,
            g.kp,
            g.ki,
            g.kd,
            designed.limits.max_speed,
            designed.limits.max_acceleration,
            DESIGNED_PEAK_SHARE
        ),
        Controller::NearLimit(designed) => format!(
            "near-limit (platform-ctl run --gains near-limit): each leg of the raw step driven at full supply voltage and braked onto its target, the braking re-planned every cycle from the measured length and speed on the model of {} (eqs. 9, 14) with the board's duty ramp and the cycle's latency, the brake decided at {:.0} % of full reverse to keep a reserve; below {} mm/s the designed gains (kp {:.4}, ki {:.4}, kd {:.4}) hold.",
            designed.model_source,
            platform_ctl::control::near_limit::NearLimitTuning::DEFAULT.brake_share * 100.0,
            platform_ctl::control::near_limit::NearLimitTuning::DEFAULT.hold_speed_mm_s,
            g.kp,
            g.ki,
            g.kd
        ),
    }
}

/// Runs `bench paper`: prints the table and writes the report folder.
pub fn run_paper(args: &PaperArgs) -> anyhow::Result<()> {
    let setup = Setup::load(&args.config)?;
    let controllers = [setup.paper_fit(), setup.designed()?, setup.near_limit()?];
    let hil_bins = if args.hil {
        Some(locate_binaries(args.bin_dir.as_deref())?)
    } else {
        None
    };
    let per_source = Scenario::ALL.len() * controllers.len();
    let total = per_source * if args.hil { 2 } else { 1 };
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} runs {msg}")
            .context("progress bar template")?,
    );

    let mut runs: Vec<RunRecord> = Vec::new();
    let mut virtual_wall = Duration::ZERO;
    for scenario in Scenario::ALL {
        for controller in &controllers {
            bar.set_message(format!("{scenario} {} (virtual time)", controller.kind()));
            let run = Rig::new(&setup).run_scenario(scenario, controller, DURATION_S)?;
            virtual_wall += run.wall;
            runs.push(RunRecord {
                scenario,
                controller: run.controller,
                source: Source::Virtual,
                telemetry_csv: run.telemetry_csv,
                rows: run.rows,
                summary: run.report.summary,
            });
            bar.inc(1);
        }
    }
    if let Some(bins) = &hil_bins {
        let hil = run_hil(&setup, &args.config, &controllers, bins, &mut |what| {
            bar.set_message(format!("{what} (HIL, real time)"));
            bar.inc(1);
        })?;
        runs.extend(hil);
    }
    bar.finish_and_clear();

    let mut lines = Vec::new();
    let papers = paper_lines();
    for scenario in Scenario::ALL {
        lines.extend(papers.iter().filter(|l| l.scenario == scenario).cloned());
        lines.push(bound_line(&physical_bound(&setup, scenario)?));
        for kind in ControllerKind::ALL {
            for source in [Source::Virtual, Source::Hil] {
                for run in runs.iter().filter(|r| {
                    r.scenario == scenario && r.controller == kind && r.source == source
                }) {
                    lines.extend(summary_lines(scenario, kind, source, &run.summary));
                }
            }
        }
    }

    let virtual_runs = per_source as f64;
    let speed = (virtual_runs * DURATION_S) / virtual_wall.as_secs_f64().max(1e-9);
    let speed_line = format!(
        "Virtual time: {virtual_runs} runs of {DURATION_S} s took {:.2} s of wall time, {speed:.0} times faster than real time.",
        virtual_wall.as_secs_f64()
    );
    let mut intro = vec![
        format!(
            "The paper's two experiments on the emulated platform: a {} mm step in z and in y from the home pose at rest, {DURATION_S} s each, in deterministic virtual time (in process: plant-emulator's in-memory bus under the driver, the platform-ctl runner, a clock on the bus's virtual time){}.",
            sim_rig::STEP_MM,
            if args.hil { ", and again through the real binaries over a pty in real time (HIL)" } else { "" }
        ),
        speed_line.clone(),
    ];
    intro.extend(controllers.iter().map(describe));
    if args.hil {
        intro.push("HIL: each run spawns a fresh plant-emulator on a pty (--baud 115200) and runs platform-ctl run --step against it in real time. Designed runs use --gains designed, which builds the same controller as the in-process runs from the same config (planned move, gains, velocity and acceleration feed-forward); paper-fit runs use --gains config on a config copy carrying the fitted gains in [control].".to_owned());
    }
    intro.push("bound: the fastest any controller could make the move (the leg with the largest length change shown): full supply voltage toward the target, then full reverse, through the board's duty ramp at the duty acceleration platform-ctl sets, the reversal timed so the leg comes to rest exactly on the target; the time is when it enters the 2 % band (plant of eqs. 9, 14-16 as emulated).".to_owned());
    let verdicts: Vec<String> = lines
        .iter()
        .filter(|l| {
            l.controller == ControllerKind::Designed.name() && matches!(l.signal, Signal::Pose(_))
        })
        .map(|l| target_verdict(l.scenario, l))
        .collect();
    intro.extend(verdicts.iter().cloned());

    let mismatch = mismatch_rows(&setup, &controllers[1..], &PlantMismatch::CASES)?;
    let mismatch_text = crate::mismatch::render_text(&mismatch);
    let mismatch_heading = format!(
        "Near the limit of the plant actually present: settling of each leg over the bang-bang limit of its own change on that plant (target <= {LIMIT_RATIO_TARGET}, legs moving less than {:.0} % of the farthest in brackets, not judged) and overshoot (target <= {NEAR_LIMIT_OVERSHOOT_MM} mm), {MISMATCH_RUN_S} s virtual runs on emulated plants that differ from the config's model",
        JUDGED_SHARE * 100.0
    );
    let mut sections = vec![(mismatch_heading, mismatch_text)];
    if let Some(bins) = &hil_bins {
        let work = std::env::temp_dir().join(format!("bench-mismatch-{}", std::process::id()));
        std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
        let rows = crate::mismatch::mismatch_hil_rows(
            &setup,
            &args.config,
            &controllers[2..],
            &PlantMismatch::CASES,
            bins,
            &work,
        )?;
        std::fs::remove_dir_all(&work).with_context(|| format!("removing {}", work.display()))?;
        sections.push((
            "The same through the binaries in real time (HIL, 10 s runs): plant-emulator reads a config with the mismatched plant, platform-ctl run --gains near-limit the shipped one".to_owned(),
            crate::mismatch::render_text(&rows),
        ));
    }
    let table = crate::report::table::render_text(&lines);
    println!("{table}");
    for (heading, text) in &sections {
        println!("{heading}\n{text}");
    }
    for v in &verdicts {
        println!("{v}");
    }
    println!("{speed_line}");
    let report = PaperReport {
        intro,
        lines,
        runs,
        sections,
    };
    let written = write_report(&args.out, &report)?;
    println!(
        "report: {} ({} files)",
        args.out.join(INDEX_HTML).display(),
        written.len()
    );
    Ok(())
}
