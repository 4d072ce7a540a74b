//! Both methods on a set of step records: what each gave, the report, the model TOML.

use crate::dataset::StepRecord;
use crate::error::IdentifyError;
use crate::identified::{Identified, IdentifyOptions, Method};
use crate::least_squares::identify_least_squares_with;
use crate::model::ModelFile;
use crate::paper::identify_paper_with;

/// Which identified model goes into the model file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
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
