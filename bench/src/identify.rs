//! `bench identify F.csv...`: both identification methods on a set of step records, a
//! report, a model TOML (the `identify` crate does the work).

use std::path::PathBuf;

use identify::{IdentifyJob, IdentifyOptions, ModelChoice, Progress};

/// Arguments of `bench identify`.
#[derive(Debug, Clone, clap::Args)]
pub struct IdentifyArgs {
    /// Step-response records, CSV with header `t_s,voltage_v,count` (and optionally
    /// `speed_t_s,speed_counts_s`), one step from rest each.
    #[arg(required = true)]
    pub records: Vec<PathBuf>,
    /// Platform config whose `[actuator]` mm_per_count and offset_mm give eq. 8's calibration
    /// (default: eq. 8 as published).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Write the identified model (`[plant]` and `[actuator]` dead zone) to this TOML file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Which method's model the TOML holds.
    #[arg(long, value_enum, default_value_t = ModelChoice::Best)]
    pub model: ModelChoice,
    /// Time after each step from which the response counts as steady, s.
    #[arg(long, default_value_t = IdentifyOptions::default().settle_s)]
    pub settle_s: f64,
    /// Half-span of the central difference giving speed from stroke, s (at least one sample).
    #[arg(long, default_value_t = IdentifyOptions::default().speed_half_span_s)]
    pub speed_half_span_s: f64,
    /// How long before its request the controller counts pulses for a speed reading, s: 0
    /// for the speed at the request (the emulator's), 0.003333 for a board counting over
    /// 1/300 s (RoboClaw user manual, "30 - Read Raw Speed M1").
    #[arg(long, default_value_t = IdentifyOptions::default().speed_window_s)]
    pub speed_window_s: f64,
    /// Known low dead-zone edge, V (with --dead-zone-high-v: edges are then not fitted).
    #[arg(long, requires = "dead_zone_high_v", allow_hyphen_values = true)]
    pub dead_zone_low_v: Option<f64>,
    /// Known high dead-zone edge, V (with --dead-zone-low-v).
    #[arg(long, requires = "dead_zone_low_v", allow_hyphen_values = true)]
    pub dead_zone_high_v: Option<f64>,
}

impl IdentifyArgs {
    /// The job these arguments ask for.
    pub fn job(&self) -> IdentifyJob {
        IdentifyJob {
            records: self.records.clone(),
            config: self.config.clone(),
            out: self.out.clone(),
            model: self.model,
            settle_s: self.settle_s,
            speed_half_span_s: self.speed_half_span_s,
            speed_window_s: self.speed_window_s,
            dead_zone_low_v: self.dead_zone_low_v,
            dead_zone_high_v: self.dead_zone_high_v,
        }
    }
}

/// Runs `bench identify`, its progress on a spinner.
pub fn run_identify(args: &IdentifyArgs) -> anyhow::Result<()> {
    identify::run_identify(&args.job(), &mut Spinner::new())
}

/// What `bench identify` is doing, on a spinner while stderr is a terminal (nothing
/// otherwise).
struct Spinner(indicatif::ProgressBar);

impl Spinner {
    fn new() -> Self {
        let bar = indicatif::ProgressBar::new_spinner();
        if let Ok(style) = indicatif::ProgressStyle::with_template("{spinner} {msg} {elapsed}") {
            bar.set_style(style);
        }
        bar.enable_steady_tick(std::time::Duration::from_millis(100));
        Spinner(bar)
    }
}

impl Progress for Spinner {
    fn say(&mut self, message: String) {
        self.0.set_message(message);
    }

    fn done(&mut self) {
        self.0.finish_and_clear();
    }
}

impl Drop for Spinner {
    /// Clears the spinner on an early return too, so an error line stands alone.
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}
