//! `bench record-step` and `bench record-steps`: a leg's voltage steps recorded from its
//! controller on a serial port as the CSVs `bench identify` reads (the `identify` crate's
//! [`record`](identify::record) module does the recording).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use identify::record::campaign::{
    record_path, CampaignPlan, DEFAULT_MARGIN_MM, DEFAULT_STEP_S, DEFAULT_VOLTAGES,
};
use identify::record::{
    summary, Recorder, Recording, StepPlan, DEFAULT_MAX_TRAVEL_MM, DEFAULT_MAX_WAIT_S,
    DEFAULT_REST_S, REST_DRIFT_WARN_MM,
};
use platform_ctl::{Config, WallClock};
use roboclaw_driver::{ClientBuilder, SerialTransport};

/// Default platform config path, relative to the repository root.
pub const DEFAULT_CONFIG: &str = "config/platform.toml";

/// Arguments of `bench record-step`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordStepArgs {
    /// Serial port of the leg's controller (hardware, or a `plant-emulator` pty).
    #[arg(long)]
    pub port: String,
    /// Leg to step, 1-6 (the config maps it to a controller and channel).
    #[arg(long)]
    pub leg: usize,
    /// Step voltage, V (within ± the supply; applied as the nearest duty).
    #[arg(long, allow_hyphen_values = true)]
    pub voltage: f64,
    /// Length of the step, s.
    #[arg(long)]
    pub duration: f64,
    /// CSV file to write (`t_s,voltage_v,count`, as `bench identify` reads).
    #[arg(long)]
    pub out: PathBuf,
    /// Platform config (TOML).
    #[arg(long, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// Rest at 0 V before the step, s (after the leg came to rest).
    #[arg(long, default_value_t = DEFAULT_REST_S)]
    pub rest_s: f64,
    /// Longest wait for the leg to come to rest before the rest, s (0: step without waiting).
    #[arg(long, default_value_t = DEFAULT_MAX_WAIT_S)]
    pub max_wait_s: f64,
    /// End the record early once the leg has moved this far, mm (keeps it off the end stops).
    #[arg(long, default_value_t = DEFAULT_MAX_TRAVEL_MM)]
    pub max_travel_mm: f64,
}

/// Records one step from the port and writes its CSV.
pub fn run_record_step(args: &RecordStepArgs) -> anyhow::Result<Recording> {
    let config =
        Config::load(&args.config).with_context(|| format!("loading {}", args.config.display()))?;
    let mut plan =
        StepPlan::from_config(&config, args.leg, args.voltage, args.rest_s, args.duration)?;
    plan.max_travel_mm = Some(args.max_travel_mm);
    plan.max_wait_s = args.max_wait_s;
    plan.validate()?;
    let mut recorder = open_recorder(&args.port, &config)?;
    println!("{}", recorder.set_up_duty_accel(&plan)?);
    let recording = recorder.record(&plan)?;
    let file = std::fs::File::create(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    recording
        .record
        .write_csv(std::io::BufWriter::new(file))
        .with_context(|| format!("writing {}", args.out.display()))?;
    print!("{}", summary(&recording, &plan));
    println!("written to {}", args.out.display());
    warn_if_moving(&recording, &plan);
    Ok(recording)
}

/// A recorder on the serial `port` with the config's link settings, on wall time.
fn open_recorder(
    port: &str,
    config: &Config,
) -> anyhow::Result<Recorder<SerialTransport, WallClock>> {
    let transport = SerialTransport::open(port, config.link.baud)
        .with_context(|| format!("cannot open port {port}"))?;
    let builder = ClientBuilder::new()
        .timeout(Duration::from_millis(config.link.timeout_ms))
        .retries(config.link.retries);
    Ok(Recorder::new(builder, transport, WallClock::new()))
}

/// Warns on stderr when the leg moved during the recorded rest: it was not at rest when the
/// step began.
pub fn warn_if_moving(recording: &Recording, plan: &StepPlan) {
    let spread_mm = recording.rest_spread_counts as f64 * plan.mm_per_count;
    if spread_mm > REST_DRIFT_WARN_MM {
        eprintln!(
            "bench: warning: {}: the leg moved {spread_mm:.3} mm in the second half of the \
             rest: it was not at rest when the step began",
            recording.record.name
        );
    }
}

/// Arguments of `bench record-steps`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordStepsArgs {
    /// Serial port of the leg's controller (hardware, or a `plant-emulator` pty).
    #[arg(long)]
    pub port: String,
    /// Leg to step, 1-6 (the config maps it to a controller and channel).
    #[arg(long)]
    pub leg: usize,
    /// Folder to write the records to (created; one `leg<N>_<V>V.csv` per step).
    #[arg(long)]
    pub out: PathBuf,
    /// Platform config (TOML).
    #[arg(long, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// Step voltages, V, comma-separated (within ± the supply).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true,
          default_values_t = DEFAULT_VOLTAGES)]
    pub voltages: Vec<f64>,
    /// Length of each step, s.
    #[arg(long, default_value_t = DEFAULT_STEP_S)]
    pub duration: f64,
    /// Rest at 0 V recorded before each step, s (after the leg came to rest).
    #[arg(long, default_value_t = DEFAULT_REST_S)]
    pub rest_s: f64,
    /// Longest wait for the leg to come to rest before each step, s.
    #[arg(long, default_value_t = DEFAULT_MAX_WAIT_S)]
    pub max_wait_s: f64,
    /// Stroke the leg stands at now, mm (default: the home pose's, where it powers up).
    #[arg(long)]
    pub start_stroke_mm: Option<f64>,
    /// Distance kept from both ends of the stroke, mm.
    #[arg(long, default_value_t = DEFAULT_MARGIN_MM)]
    pub margin_mm: f64,
}

/// Records the campaign from the port and writes one CSV per step; gives their paths.
pub fn run_record_steps(args: &RecordStepsArgs) -> anyhow::Result<Vec<PathBuf>> {
    let config =
        Config::load(&args.config).with_context(|| format!("loading {}", args.config.display()))?;
    let first = *args
        .voltages
        .first()
        .context("record-steps: --voltages is empty")?;
    let mut step = StepPlan::from_config(&config, args.leg, first, args.rest_s, args.duration)?;
    step.max_wait_s = args.max_wait_s;
    let start_stroke_mm = match args.start_stroke_mm {
        Some(mm) => mm,
        None => config.home_stroke_mm()?,
    };
    let campaign = CampaignPlan {
        step,
        voltages: args.voltages.clone(),
        start_stroke_mm,
        stroke_mm: config.actuator.stroke_mm,
        margin_mm: args.margin_mm,
    };
    campaign.validate()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut recorder = open_recorder(&args.port, &config)?;
    println!("{}", recorder.set_up_duty_accel(&campaign.step)?);
    let mut written = Vec::new();
    let mut write_error = None;
    let steps = recorder.record_campaign(&campaign, &mut |done| {
        let path = record_path(&args.out, &done.plan);
        println!(
            "moved to {:.2} mm in {:.2} s; {}",
            done.start_mm,
            done.move_s,
            summary(&done.recording, &done.plan).trim_end()
        );
        warn_if_moving(&done.recording, &done.plan);
        let result = std::fs::File::create(&path)
            .with_context(|| format!("creating {}", path.display()))
            .and_then(|file| {
                done.recording
                    .record
                    .write_csv(std::io::BufWriter::new(file))
                    .with_context(|| format!("writing {}", path.display()))
            });
        match result {
            Ok(()) => {
                println!("  written to {}", path.display());
                written.push(path);
            }
            Err(e) => {
                write_error.get_or_insert(e);
            }
        }
    })?;
    if let Some(e) = write_error {
        return Err(e);
    }
    let took: f64 = steps
        .iter()
        .map(|s| {
            s.move_s
                + s.recording.waited_s
                + s.recording.record.samples.last().map_or(0.0, |l| l.t_s)
        })
        .sum();
    println!(
        "{} steps recorded in about {took:.1} s; identify them with: bench identify {}/*.csv",
        steps.len(),
        args.out.display()
    );
    Ok(written)
}
