//! One identification of record files, as `bench identify` runs it: read and check the
//! records, both methods, the report on stdout, the chosen model to a TOML file.

use std::path::PathBuf;

use anyhow::Context as _;
use platform_model::DeadZone;

use crate::dataset::{Calibration, StepRecord};
use crate::identified::IdentifyOptions;
use crate::outcome::{model_toml, report, ModelChoice, Outcome};

/// What one run reads, how it identifies, and where the model goes.
#[derive(Debug, Clone)]
pub struct IdentifyJob {
    /// Step-response record files (CSV), one step from rest each.
    pub records: Vec<PathBuf>,
    /// Platform config giving eq. 8's calibration and the stroke (`None`: eq. 8 as published).
    pub config: Option<PathBuf>,
    /// File the chosen model is written to, if any.
    pub out: Option<PathBuf>,
    /// Which method's model is written.
    pub model: ModelChoice,
    /// Time after each step from which the response counts as steady, s.
    pub settle_s: f64,
    /// Half-span of the central difference giving speed from stroke, s.
    pub speed_half_span_s: f64,
    /// How long before its request the controller counts pulses for a speed reading, s.
    pub speed_window_s: f64,
    /// Known low dead-zone edge, V (with the high one: the edges are then not fitted).
    pub dead_zone_low_v: Option<f64>,
    /// Known high dead-zone edge, V (with the low one).
    pub dead_zone_high_v: Option<f64>,
}

/// Where a run tells what it is doing.
pub trait Progress {
    /// The run starts on what `message` says.
    fn say(&mut self, message: String);
    /// The run has identified and is about to print its report.
    fn done(&mut self);
}

/// No progress shown.
impl Progress for () {
    fn say(&mut self, _message: String) {}
    fn done(&mut self) {}
}

/// Reads the records, identifies with both methods, prints the report, writes the model of
/// the chosen method; fails only when that method has no model.
pub fn run_identify(job: &IdentifyJob, progress: &mut dyn Progress) -> anyhow::Result<()> {
    let (calibration, stroke_mm) = match &job.config {
        Some(path) => {
            let config = platform_model::Config::load(path)?;
            (config.calibration(), config.actuator.stroke_mm)
        }
        None => (Calibration::EQ8, IdentifyOptions::default().stroke_mm),
    };
    let dead_zone = match (job.dead_zone_low_v, job.dead_zone_high_v) {
        (Some(low_v), Some(high_v)) => Some(DeadZone { low_v, high_v }),
        (None, None) => None,
        _ => anyhow::bail!("give both dead-zone edges or neither"),
    };
    let options = IdentifyOptions {
        calibration,
        settle_s: job.settle_s,
        speed_half_span_s: job.speed_half_span_s,
        speed_window_s: job.speed_window_s,
        dead_zone,
        stroke_mm,
        ..IdentifyOptions::default()
    };
    let mut records = Vec::with_capacity(job.records.len());
    for (i, path) in job.records.iter().enumerate() {
        progress.say(format!(
            "reading record {}/{}: {}",
            i + 1,
            job.records.len(),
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

    let chosen = match outcome.chosen(job.model) {
        Ok(chosen) => chosen,
        Err(e) => {
            let which = match job.model {
                ModelChoice::Best => "no method",
                ModelChoice::Paper => "the paper method",
                ModelChoice::LeastSquares => "the least-squares fit",
            };
            anyhow::bail!("{which} gave a model: {e}");
        }
    };
    if let Some(out) = &job.out {
        let text = model_toml(chosen, records.len())?;
        std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
        println!("model ({}) written to {}", chosen.method, out.display());
    }
    Ok(())
}
