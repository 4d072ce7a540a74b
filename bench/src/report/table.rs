//! The results table: per scenario and controller, the step figures of the pose (the moved
//! axis, pose from FK) and of every leg, with the paper's figures and the physical bound.

use platform_ctl::run::summary::AXIS_NAMES;
use platform_ctl::{StepMetrics, Summary};

use super::text::{self, Align};
use sim_rig::bound::Bound;
use sim_rig::{ControllerKind, Scenario};

/// Where a row's figures come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Source {
    /// The paper's published figures.
    Paper,
    /// The plant driven bang-bang at full voltage with braking (the physical limit).
    Bound,
    /// In process, in virtual time.
    Virtual,
    /// The real binaries over a pty, in real time.
    Hil,
}

impl Source {
    /// Name used in the table and the CSV.
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Bound => "bound",
            Self::Virtual => "virtual",
            Self::Hil => "hil",
        }
    }
}

/// What a row describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// A pose axis, index in [`AXIS_NAMES`].
    Pose(usize),
    /// A leg, 1-based.
    Leg(usize),
}

impl Signal {
    /// `pose z`, `leg 3`.
    pub fn label(self) -> String {
        match self {
            Self::Pose(axis) => format!("pose {}", AXIS_NAMES.get(axis).unwrap_or(&"?")),
            Self::Leg(n) => format!("leg {n}"),
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Experiment.
    pub scenario: Scenario,
    /// Controller name (`paper-fit`, `designed`), or what a paper or bound row stands for.
    pub controller: String,
    /// Where the figures come from.
    pub source: Source,
    /// What the figures describe.
    pub signal: Signal,
    /// 2 % settling time, s; `None` when it did not settle (or was not published).
    pub settling_s: Option<f64>,
    /// Overshoot beyond the target, mm.
    pub overshoot_mm: Option<f64>,
    /// Steady-state error (target minus the tail mean), mm.
    pub steady_state_error_mm: Option<f64>,
    /// Largest |applied voltage|, V.
    pub peak_v: Option<f64>,
    /// Free text: the paper's figures as published, why figures are missing.
    pub note: String,
}

impl Line {
    fn from_metrics(
        scenario: Scenario,
        controller: &str,
        source: Source,
        signal: Signal,
        metrics: &Result<StepMetrics, platform_ctl::run::metrics::MetricsError>,
        peak_v: f64,
    ) -> Self {
        let (settling_s, overshoot_mm, steady_state_error_mm, note) = match metrics {
            Ok(m) => (
                m.settling_time,
                Some(m.overshoot),
                Some(m.steady_state_error),
                if m.settling_time.is_none() {
                    "not settled".to_owned()
                } else {
                    String::new()
                },
            ),
            Err(e) => (None, None, None, format!("no step figures: {e}")),
        };
        Self {
            scenario,
            controller: controller.to_owned(),
            source,
            signal,
            settling_s,
            overshoot_mm,
            steady_state_error_mm,
            peak_v: Some(peak_v),
            note,
        }
    }
}

/// The pose line, then one line per leg, of a run's summary.
pub fn summary_lines(
    scenario: Scenario,
    controller: ControllerKind,
    source: Source,
    summary: &Summary,
) -> Vec<Line> {
    let name = controller.name();
    let peak = summary.peak_v.iter().copied().fold(0.0, f64::max);
    let mut lines = Vec::with_capacity(1 + summary.legs.len());
    match &summary.pose {
        Some(axis) => lines.push(Line::from_metrics(
            scenario,
            name,
            source,
            Signal::Pose(axis.axis),
            &axis.metrics,
            peak,
        )),
        None => lines.push(Line {
            scenario,
            controller: name.to_owned(),
            source,
            signal: Signal::Pose(scenario.axis()),
            settling_s: None,
            overshoot_mm: None,
            steady_state_error_mm: None,
            peak_v: Some(peak),
            note: "no pose estimates".to_owned(),
        }),
    }
    for (i, leg) in summary.legs.iter().enumerate() {
        lines.push(Line::from_metrics(
            scenario,
            name,
            source,
            Signal::Leg(i + 1),
            leg,
            summary.peak_v[i],
        ));
    }
    lines
}

/// The physical limit as a line: the farthest leg's bang-bang time with braking.
pub fn bound_line(bound: &Bound) -> Line {
    let leg = bound.farthest();
    Line {
        scenario: bound.scenario,
        controller: "bang-bang".to_owned(),
        source: Source::Bound,
        signal: Signal::Leg(leg.leg),
        settling_s: Some(leg.time_s),
        overshoot_mm: None,
        steady_state_error_mm: None,
        peak_v: Some(leg.voltage_v.abs()),
        note: format!(
            "fastest possible: {:+.2} mm at {:+.0} V, reversed at {:.3} s, at rest on the target (duty ramp {}/s)",
            leg.change_mm, leg.voltage_v, leg.switch_s, bound.duty_accel
        ),
    }
}

/// The paper's published figures (read from its Figs. 6-11): dz experiment about 7 s and
/// 7-10 mm of overshoot, dz simulation about 6 s and 5 mm, dy experiment about 7 s.
pub fn paper_lines() -> Vec<Line> {
    let line = |scenario, controller: &str, settling_s, overshoot_mm, note: &str| Line {
        scenario,
        controller: controller.to_owned(),
        source: Source::Paper,
        signal: Signal::Pose(scenario.axis()),
        settling_s: Some(settling_s),
        overshoot_mm,
        steady_state_error_mm: None,
        peak_v: None,
        note: note.to_owned(),
    };
    vec![
        line(
            Scenario::Dz,
            "experiment",
            7.0,
            None,
            "~7 s, overshoot 7-10 mm (Figs. 6-8)",
        ),
        line(
            Scenario::Dz,
            "simulation",
            6.0,
            Some(5.0),
            "~6 s, overshoot ~5 mm (Fig. 7)",
        ),
        line(Scenario::Dy, "experiment", 7.0, None, "~7 s (Figs. 9-11)"),
    ]
}

fn cell(v: Option<f64>, decimals: usize) -> String {
    match v {
        Some(x) => format!("{x:.decimals$}"),
        None => "-".to_owned(),
    }
}

/// Column titles of the text table and the CSV.
pub const COLUMNS: [&str; 9] = [
    "scenario",
    "controller",
    "source",
    "signal",
    "settling_2pct_s",
    "overshoot_mm",
    "steady_state_error_mm",
    "peak_v",
    "note",
];

/// The lines as an aligned text table.
pub fn render_text(lines: &[Line]) -> String {
    let header = [
        "scenario",
        "controller",
        "source",
        "signal",
        "settling 2% (s)",
        "overshoot (mm)",
        "ss error (mm)",
        "peak (V)",
        "note",
    ];
    let mut rows: Vec<Vec<String>> = Vec::with_capacity(lines.len());
    let mut previous: Option<Scenario> = None;
    for l in lines {
        // A blank line between scenarios.
        if previous.is_some_and(|p| p != l.scenario) {
            rows.push(vec![String::new(); header.len()]);
        }
        previous = Some(l.scenario);
        rows.push(vec![
            l.scenario.name().to_owned(),
            l.controller.clone(),
            l.source.name().to_owned(),
            l.signal.label(),
            cell(l.settling_s, 3),
            cell(l.overshoot_mm, 3),
            cell(l.steady_state_error_mm, 4),
            cell(l.peak_v, 2),
            l.note.clone(),
        ]);
    }
    // Text columns left-aligned, numbers right-aligned.
    text::render(&header, &rows, |i| {
        if (4..8).contains(&i) {
            Align::Right
        } else {
            Align::Left
        }
    })
}

/// The lines as CSV with the [`COLUMNS`] header (empty fields where a figure is missing).
pub fn write_csv(lines: &[Line], sink: impl std::io::Write) -> Result<(), csv::Error> {
    let mut w = csv::Writer::from_writer(sink);
    w.write_record(COLUMNS)?;
    let opt = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    for l in lines {
        w.write_record([
            l.scenario.name().to_owned(),
            l.controller.clone(),
            l.source.name().to_owned(),
            l.signal.label(),
            opt(l.settling_s),
            opt(l.overshoot_mm),
            opt(l.steady_state_error_mm),
            opt(l.peak_v),
            l.note.clone(),
        ])?;
    }
    w.flush()?;
    Ok(())
}
