//! `bench`: the paper's experiments on the emulated platform, model identification, reports.

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};
use hil_cli::report::one_line;

/// The Stewart-platform bench.
#[derive(Debug, Parser)]
#[command(name = "bench", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// One bench job.
#[derive(Debug, Subcommand)]
enum Command {
    /// The paper's two experiments with both controllers, a table and the report folder.
    Paper(bench::paper::PaperArgs),
    /// Identify the actuator model from step records (paper method and least squares).
    Identify(bench::identify::IdentifyArgs),
    /// Refit the paper-fit gains to the paper's simulated dz response (virtual time).
    FitPaper(bench::fit::FitPaperArgs),
    /// Record one leg's voltage step (time, voltage, encoder count) as a CSV for identify.
    RecordStep(bench::record::RecordStepArgs),
    /// Record a leg's identification campaign (steps at ±12, ±6, ±3 V from mid-stroke) as
    /// CSVs for identify.
    RecordSteps(bench::record::RecordStepsArgs),
    /// Achieved control-cycle rate and jitter on a link, beside its wire-time limit.
    LoopRate(bench::host::loop_rate::LoopRateArgs),
    /// Driver transactions against the in-memory bus with seeded faults: every one a correct
    /// value or a typed error, none silently wrong.
    Soak(bench::host::soak::SoakArgs),
    /// Time the 10 s paper scenario in virtual time: how many times faster than real time.
    VirtualSpeed(bench::host::virtual_speed::VirtualSpeedArgs),
    /// The designed dz step through the real binaries, calm and with CPU hogs on every core.
    BusyHost(bench::host::busy::BusyHostArgs),
    /// The designed run through the binaries alternately without and with `--dashboard` and
    /// clients polling it: the cycle-time p99 of each run, paired by round.
    DashboardLoad(bench::host::dashboard_load::DashboardLoadArgs),
    /// Tracking error and lag of `platform-ctl follow` on 30, 60 and 100 Hz and jittery
    /// streams of a two-sine heave (virtual time).
    Follow(bench::follow::FollowArgs),
    /// Frequency response per pose axis and controller from sine sweeps (virtual time): Bode
    /// plots, -3 dB bandwidth, 1 Hz tracking error.
    Bandwidth(bench::bandwidth::BandwidthArgs),
    /// Every controller on both steps over sampled plants that differ from the model (eq. 9,
    /// eq. 14, duty ramp, link latency, encoder noise): settling over the physical limit and
    /// overshoot, percentiles and a report folder (virtual time).
    Robustness(bench::robustness::RobustnessArgs),
}

fn main() -> ExitCode {
    let cli = match hil_cli::usage::parse_or_exit::<Cli>("bench") {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench: error: {}", one_line(e.as_ref()));
            ExitCode::FAILURE
        }
    }
}

fn dispatch(command: Command) -> Result<()> {
    match command {
        Command::Paper(args) => bench::paper::run_paper(&args),
        Command::Identify(args) => bench::identify::run_identify(&args),
        Command::FitPaper(args) => bench::fit::run_fit_paper(&args),
        Command::RecordStep(args) => bench::record::run_record_step(&args).map(drop),
        Command::RecordSteps(args) => bench::record::run_record_steps(&args).map(drop),
        Command::LoopRate(args) => bench::host::loop_rate::run_loop_rate(&args).map(drop),
        Command::Soak(args) => bench::host::soak::run_soak(&args).map(drop),
        Command::VirtualSpeed(args) => {
            bench::host::virtual_speed::run_virtual_speed(&args).map(drop)
        }
        Command::BusyHost(args) => bench::host::busy::run_busy_host(&args).map(drop),
        Command::DashboardLoad(args) => bench::host::dashboard_load::run_dashboard_load(&args),
        Command::Follow(args) => bench::follow::run_follow(&args).map(drop),
        Command::Bandwidth(args) => Ok(bench::bandwidth::run_bandwidth(&args).map(drop)?),
        Command::Robustness(args) => Ok(bench::robustness::run_robustness(&args).map(drop)?),
    }
}
