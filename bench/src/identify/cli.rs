//! `bench identify F.csv...`: both methods on a set of step records, a report, a model TOML.

use std::path::PathBuf;

use anyhow::Context as _;

use super::dataset::{Calibration, StepRecord};
use super::error::IdentifyError;
use super::identified::{Identified, IdentifyOptions, Method};
use super::least_squares::identify_least_squares_with;
use platform_model::DeadZone;

use super::model::ModelFile;
use super::paper::identify_paper_with;

/// Which identified model goes into the model file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelChoice {
    /// Of the methods that succeeded, the one whose model reproduces the records best (the
    /// lowest speed RMS, the figure both methods' models are compared on).
    Best,
    /// The paper method's model.
    Paper,
    /// The least-squares fit's model.
    LeastSquares,
}

/// What each method gave: its model, or why it has none.
#[derive(Debug)]
pub struct Outcome {
    /// The paper method's result.
    pub paper: Result<Identified, IdentifyError>,
    /// The least-squares fit's result (it starts from the paper method's model, so it fails
    /// when that one did).
    pub least_squares: Result<Identified, IdentifyError>,
}

impl Outcome {
    /// Runs both methods on `records`; a failure of one is kept beside the other's result.
    pub fn identify(records: &[StepRecord], options: &IdentifyOptions) -> Self {
        Self::identify_with_progress(records, options, &mut |_| {})
    }

    /// [`Outcome::identify`], telling `starting` which method it starts on.
    pub fn identify_with_progress(
        records: &[StepRecord],
        options: &IdentifyOptions,
        starting: &mut dyn FnMut(Method),
    ) -> Self {
        starting(Method::Paper);
        let paper = identify_paper_with(records, options);
        let least_squares = match &paper {
            Ok(start) => {
                starting(Method::LeastSquares);
                identify_least_squares_with(records, start, options)
            }
            Err(e) => Err(IdentifyError::NoStart {
                reason: e.to_string(),
            }),
        };
        Outcome {
            paper,
            least_squares,
        }
    }

    /// The model `choice` asks for, or why there is none.
    pub fn chosen(&self, choice: ModelChoice) -> Result<&Identified, &IdentifyError> {
        match choice {
            ModelChoice::Paper => self.paper.as_ref(),
            ModelChoice::LeastSquares => self.least_squares.as_ref(),
            ModelChoice::Best => match (&self.paper, &self.least_squares) {
                (Ok(p), Ok(l)) => Ok(if l.fit.speed_rms_mm_s <= p.fit.speed_rms_mm_s {
                    l
                } else {
                    p
                }),
                (Ok(p), Err(_)) => Ok(p),
                (Err(_), Ok(l)) => Ok(l),
                (Err(e), Err(_)) => Err(e),
            },
        }
    }
}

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

/// Reads the records, identifies with both methods, prints the report, writes the model of
/// the chosen method; fails only when that method has no model.
pub fn run_identify(args: &IdentifyArgs) -> anyhow::Result<()> {
    let (calibration, stroke_mm) = match &args.config {
        Some(path) => {
            let config = platform_model::Config::load(path)?;
            (config.calibration(), config.actuator.stroke_mm)
        }
        None => (Calibration::EQ8, IdentifyOptions::default().stroke_mm),
    };
    let dead_zone = match (args.dead_zone_low_v, args.dead_zone_high_v) {
        (Some(low_v), Some(high_v)) => Some(DeadZone { low_v, high_v }),
        (None, None) => None,
        _ => anyhow::bail!("give both dead-zone edges or neither"),
    };
    let options = IdentifyOptions {
        calibration,
        settle_s: args.settle_s,
        speed_half_span_s: args.speed_half_span_s,
        speed_window_s: args.speed_window_s,
        dead_zone,
        stroke_mm,
        ..IdentifyOptions::default()
    };
    let progress = Progress::new();
    let mut records = Vec::with_capacity(args.records.len());
    for (i, path) in args.records.iter().enumerate() {
        progress.say(format!(
            "reading record {}/{}: {}",
            i + 1,
            args.records.len(),
            path.display()
        ));
        let record = StepRecord::from_csv_path(path)?;
        record.check_physical(&options.calibration, options.stroke_mm)?;
        records.push(record);
    }
    let outcome = Outcome::identify_with_progress(&records, &options, &mut |method| {
        progress.say(format!("{method} on {} records", records.len()));
    });
    progress.done();
    print!("{}", report(&outcome));

    let chosen = match outcome.chosen(args.model) {
        Ok(chosen) => chosen,
        Err(e) => {
            let which = match args.model {
                ModelChoice::Best => "no method",
                ModelChoice::Paper => "the paper method",
                ModelChoice::LeastSquares => "the least-squares fit",
            };
            anyhow::bail!("{which} gave a model: {e}");
        }
    };
    if let Some(out) = &args.out {
        let text = model_toml(chosen, records.len())?;
        std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
        println!("model ({}) written to {}", chosen.method, out.display());
    }
    Ok(())
}

/// What `bench identify` is doing, on a spinner while stderr is a terminal (nothing
/// otherwise).
struct Progress(indicatif::ProgressBar);

impl Progress {
    fn new() -> Self {
        let bar = indicatif::ProgressBar::new_spinner();
        if let Ok(style) = indicatif::ProgressStyle::with_template("{spinner} {msg} {elapsed}") {
            bar.set_style(style);
        }
        bar.enable_steady_tick(std::time::Duration::from_millis(100));
        Progress(bar)
    }

    fn say(&self, message: String) {
        self.0.set_message(message);
    }

    fn done(&self) {
        self.0.finish_and_clear();
    }
}

impl Drop for Progress {
    /// Clears the spinner on an early return too, so an error line stands alone.
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}

/// The model file's text: comments naming its origin and how well ω and k1 are determined,
/// then `[plant]` and `[actuator]`.
pub fn model_toml(identified: &Identified, records: usize) -> Result<String, toml::ser::Error> {
    let body = toml::to_string(&ModelFile::new(identified.plant, identified.dead_zone))?;
    let c = &identified.confidence;
    let oscillation = if c.k1_identified {
        format!(
            "# k1 95 % interval {} mm/s/V; omega 95 % interval {} rad/s.\n",
            c.k1, c.omega
        )
    } else {
        format!(
            "# k1 not identified: estimate {:.6}, 95 % interval {} mm/s/V holds 0, so k1 = 0 \
             (omega then has no effect; its estimate's interval {} rad/s).\n",
            c.k1_estimate, c.k1, c.omega
        )
    };
    Ok(format!(
        "# Actuator model identified by `bench identify` ({}) from {records} step records.\n\
         # Eq. 9: velocity/voltage = k1·ω²/(s²+ω²) + k2/(s+a); eq. 14: dead-zone edges.\n\
         {oscillation}\n{body}",
        identified.method
    ))
}

/// Human-readable report of both identifications: each method's model, or why it has none.
pub fn report(outcome: &Outcome) -> String {
    let mut lines = Vec::new();
    let steps = outcome
        .paper
        .as_ref()
        .or(outcome.least_squares.as_ref())
        .map(|m| m.steps.as_slice())
        .unwrap_or(&[]);
    if !steps.is_empty() {
        lines.push(format!("steps ({}):", steps.len()));
    }
    for s in steps {
        lines.push(format!(
            "  {:>8.3} V  mean speed {:>9.3} mm/s  oscillation {:>7.4} mm/s  ringing at rest \
             {:>7.4} mm/s{}  {}",
            s.voltage_v,
            s.mean_speed_mm_s,
            s.amplitude_mm_s,
            s.ringing_mm_s,
            if s.stalled { "  (stalled)" } else { "" },
            s.record
        ));
    }
    for (name, result) in [
        (Method::Paper, &outcome.paper),
        (Method::LeastSquares, &outcome.least_squares),
    ] {
        let m = match result {
            Ok(m) => m,
            Err(e) => {
                lines.push(format!("{name}: no model: {e}"));
                continue;
            }
        };
        let p = &m.plant;
        let c = &m.confidence;
        lines.push(format!("{}:", m.method));
        lines.push(format!(
            "  a = {:.4} 1/s  omega = {:.4} rad/s (omega^2 = {:.1})  k1 = {:.6} mm/s/V  \
             k2 = {:.4} mm/s^2/V",
            p.a,
            p.omega,
            p.omega * p.omega,
            p.k1,
            p.k2
        ));
        if c.k1_identified {
            lines.push(format!(
                "  95 % intervals: omega {} rad/s, k1 {} mm/s/V",
                c.omega, c.k1
            ));
        } else {
            lines.push(format!(
                "  k1 not identified: estimate {:.6}, 95 % interval {} mm/s/V holds 0; the \
                 model keeps k1 = 0 (omega's interval {} rad/s)",
                c.k1_estimate, c.k1, c.omega
            ));
        }
        lines.push(format!(
            "  dead zone {:.4} V .. {:.4} V",
            m.dead_zone.low_v, m.dead_zone.high_v
        ));
        lines.push(format!(
            "  fit: stroke RMS {:.6} mm, speed RMS {:.4} mm/s",
            m.fit.stroke_rms_mm, m.fit.speed_rms_mm_s
        ));
        lines.push(format!(
            "  eq. 16: Yc/UE = {}",
            p.stroke_transfer_function()
        ));
    }
    lines.push(String::new());
    lines.join("\n")
}
