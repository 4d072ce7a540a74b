//! Control near the limit of the plant actually present: both experiments on emulated plants
//! that differ from the config's model ([`PlantMismatch::CASES`]), each leg's settling time
//! over the bang-bang limit of its own change on that plant, and its overshoot.

use std::fmt::Write as _;
use std::path::Path;

use platform_ctl::run::metrics::MetricsError;
use platform_ctl::{StepMetrics, TelemetryRow};

use crate::hil::{HilBinaries, HilError, HilExtra, HilRig, RT_PRIORITY};
use sim_rig::bound::{limit_ratio, physical_bound, Bound, BoundError};
use sim_rig::host::due_and_started;
use sim_rig::{Controller, ControllerKind, PlantMismatch, Rig, Scenario, ScenarioError, Setup};

/// Run length of each mismatch run, s: every model-based controller settles well within it.
pub const MISMATCH_RUN_S: f64 = 4.0;
/// Legs whose change is below this share of the farthest leg's are shown but not judged: the
/// 2 % band of dy's 0.43 mm leg is 9 µm, where settling measures the hold's creep through the
/// dead zone, not the move.
pub const JUDGED_SHARE: f64 = 0.1;
/// Target: every judged leg settles within this multiple of its limit.
pub const LIMIT_RATIO_TARGET: f64 = 1.10;
/// Target: no leg overshoots by more than this, mm.
pub const NEAR_LIMIT_OVERSHOOT_MM: f64 = 0.3;

/// One controller on one scenario on one plant.
#[derive(Debug, Clone, PartialEq)]
pub struct MismatchRow {
    /// The plant's difference from the model.
    pub mismatch: PlantMismatch,
    /// Experiment.
    pub scenario: Scenario,
    /// Controller.
    pub controller: ControllerKind,
    /// Per leg: settling over the limit (`None`: did not settle), overshoot mm, judged.
    pub legs: Vec<(Option<f64>, f64, bool)>,
    /// Limit of the farthest leg on this plant, s.
    pub limit_s: f64,
    /// Through the binaries: how the host kept time over the move (its first two limits'
    /// time); `None` in virtual time.
    pub host: Option<HostTiming>,
}

/// How late a real-time run's cycles started over a window of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HostTiming {
    /// The most any cycle started later than a period after the one before it, ms.
    pub late_ms: f64,
    /// The share of its cycles that started later than a wake-up's jitter
    /// ([`sim_rig::host::ON_TIME`]) after they were due, 0-1.
    pub late_share: f64,
}

impl MismatchRow {
    /// Largest settling/limit over the judged legs (`None` if one did not settle).
    pub fn worst_ratio(&self) -> Option<f64> {
        self.legs
            .iter()
            .filter(|l| l.2)
            .try_fold(0.0_f64, |m, l| l.0.map(|r| m.max(r)))
    }

    /// Largest overshoot over every leg, mm.
    pub fn worst_overshoot_mm(&self) -> f64 {
        self.legs.iter().fold(0.0, |m, l| m.max(l.1))
    }

    /// Whether the targets are met: every judged leg within [`LIMIT_RATIO_TARGET`], overshoot within
    /// [`NEAR_LIMIT_OVERSHOOT_MM`].
    pub fn meets_targets(&self) -> bool {
        self.worst_ratio().is_some_and(|r| r <= LIMIT_RATIO_TARGET)
            && self.worst_overshoot_mm() <= NEAR_LIMIT_OVERSHOOT_MM
    }
}

/// Why the mismatch table could not be made.
#[derive(Debug, thiserror::Error)]
pub enum MismatchError {
    /// A run failed or stopped.
    #[error("{case}: {source}")]
    Run {
        /// The mismatch case.
        case: &'static str,
        /// What failed.
        source: ScenarioError,
    },
    /// A run through the binaries failed.
    #[error("{case}: {source}")]
    Hil {
        /// The mismatch case.
        case: &'static str,
        /// What failed.
        source: HilError,
    },
    /// A limit could not be computed.
    #[error("{case}: limit: {source}")]
    Bound {
        /// The mismatch case.
        case: &'static str,
        /// What failed.
        source: BoundError,
    },
}

/// Runs `controllers` on both experiments on every plant of `cases`.
pub fn mismatch_rows(
    setup: &Setup,
    controllers: &[Controller],
    cases: &[PlantMismatch],
) -> Result<Vec<MismatchRow>, MismatchError> {
    let mut rows = Vec::new();
    for mismatch in cases {
        let plant = setup.with_mismatch(mismatch);
        for scenario in Scenario::ALL {
            let bound = case_bound(&plant, scenario, mismatch)?;
            for controller in controllers {
                let run = Rig::new(&plant)
                    .run_scenario(scenario, controller, MISMATCH_RUN_S)
                    .map_err(|source| MismatchError::Run {
                        case: mismatch.name,
                        source,
                    })?;
                rows.push(row_of(
                    mismatch,
                    scenario,
                    controller.kind(),
                    &bound,
                    &run.report.summary.legs,
                ));
            }
        }
    }
    Ok(rows)
}

/// The limits of `scenario` on `plant`, the emulated plant of `mismatch`.
fn case_bound(
    plant: &Setup,
    scenario: Scenario,
    mismatch: &PlantMismatch,
) -> Result<Bound, MismatchError> {
    physical_bound(plant, scenario).map_err(|source| MismatchError::Bound {
        case: mismatch.name,
        source,
    })
}

/// One row from a run's per-leg figures and the limits of the plant it ran on.
fn row_of(
    mismatch: &PlantMismatch,
    scenario: Scenario,
    controller: ControllerKind,
    bound: &Bound,
    figures: &[Result<StepMetrics, MetricsError>],
) -> MismatchRow {
    let farthest = bound.farthest().change_mm.abs();
    let legs = bound
        .legs
        .iter()
        .zip(figures)
        .map(|(limit, figures)| {
            let judged = limit.change_mm.abs() >= JUDGED_SHARE * farthest;
            match figures {
                Ok(m) => (limit_ratio(m.settling_time, limit), m.overshoot, judged),
                Err(_) => (None, f64::NAN, judged),
            }
        })
        .collect();
    MismatchRow {
        mismatch: *mismatch,
        scenario,
        controller,
        legs,
        limit_s: bound.farthest().time_s,
        host: None,
    }
}

/// How late the cycles of `rows` within the first `window_s` started against when they were
/// due ([`due_and_started`] at `period_s`): zeros for a run on time.
pub fn host_timing(rows: &[TelemetryRow], period_s: f64, window_s: f64) -> HostTiming {
    let times: Vec<f64> = rows.iter().map(|r| r.time_s).collect();
    let late: Vec<f64> = due_and_started(&times, period_s)
        .take_while(|&(_, started)| started <= window_s)
        .map(|(due, started)| started - due)
        .collect();
    let jitter = sim_rig::host::ON_TIME.as_secs_f64();
    HostTiming {
        late_ms: late.iter().copied().fold(0.0, f64::max) * 1e3,
        late_share: if late.is_empty() {
            0.0
        } else {
            late.iter().filter(|&&l| l > jitter).count() as f64 / late.len() as f64
        },
    }
}

/// [`mismatch_rows`] through the real binaries in real time: each case's emulator reads a
/// config with the mismatched plant (written into `work`), `platform-ctl run` the original.
pub fn mismatch_hil_rows(
    setup: &Setup,
    config_path: &Path,
    controllers: &[Controller],
    cases: &[PlantMismatch],
    bins: &HilBinaries,
    work: &Path,
) -> Result<Vec<MismatchRow>, MismatchError> {
    let mut rows = Vec::new();
    for mismatch in cases {
        let plant = setup.with_mismatch(mismatch);
        let path = work.join(format!(
            "plant_{}.toml",
            mismatch.name.replace(['%', '+', '.'], "_")
        ));
        let text = toml::to_string(&mismatch.apply_to_config(&setup.config)).map_err(|e| {
            MismatchError::Hil {
                case: mismatch.name,
                source: HilError::Config(e.to_string()),
            }
        })?;
        std::fs::write(&path, text).map_err(|e| MismatchError::Hil {
            case: mismatch.name,
            source: HilError::Io {
                what: format!("writing {}", path.display()),
                source: e,
            },
        })?;
        let extra = HilExtra {
            emulator_config: Some(path),
            ..HilExtra::realtime(RT_PRIORITY)
        };
        for scenario in Scenario::ALL {
            let bound = case_bound(&plant, scenario, mismatch)?;
            for controller in controllers {
                let (record, _) = HilRig::new(setup, config_path, bins, work)
                    .run(scenario, controller, &extra)
                    .map_err(|source| MismatchError::Hil {
                        case: mismatch.name,
                        source,
                    })?;
                let mut row = row_of(
                    mismatch,
                    scenario,
                    controller.kind(),
                    &bound,
                    &record.summary.legs,
                );
                row.host = Some(host_timing(
                    &record.rows,
                    setup.config.control_period_s(),
                    2.0 * row.limit_s,
                ));
                rows.push(row);
            }
        }
    }
    Ok(rows)
}

/// The rows as a text table: per plant, experiment and controller the farthest leg's limit,
/// every leg's settling/limit (judged legs plain, the others in brackets) and overshoot.
pub fn render_text(rows: &[MismatchRow]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<9} {:<3} {:<11} {:>7} {:>6} {:>8}  per leg: settling/limit, overshoot mm",
        "plant", "exp", "controller", "limit s", "worst", "over mm"
    );
    for r in rows {
        let legs: Vec<String> = r
            .legs
            .iter()
            .map(|(ratio, over, judged)| {
                let q = ratio.map_or_else(|| "n/s".to_owned(), |x| format!("{x:.3}"));
                let q = if *judged { q } else { format!("({q})") };
                format!("{q} {over:.3}")
            })
            .collect();
        let _ = writeln!(
            out,
            "{:<9} {:<3} {:<11} {:>7.3} {:>6} {:>8.3}  {}{}",
            r.mismatch.name,
            r.scenario.name(),
            r.controller.name(),
            r.limit_s,
            r.worst_ratio()
                .map_or_else(|| "n/s".to_owned(), |x| format!("{x:.3}")),
            r.worst_overshoot_mm(),
            legs.join(" | "),
            if r.meets_targets() {
                ""
            } else {
                "  (target missed)"
            }
        );
        if let Some(host) = r.host.filter(|h| h.late_ms >= 1.0) {
            let _ = writeln!(
                out,
                "{:<9} a cycle of the move started {:.1} ms late ({:.0} % of its cycles late)",
                "",
                host.late_ms,
                100.0 * host.late_share
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn host_timing_is_the_longest_gap_past_a_period_and_the_share_late_within_the_window() {
        let rows: Vec<TelemetryRow> = [0.0, 0.01, 0.02, 0.0416, 0.0516, 0.09, 0.1]
            .into_iter()
            .map(|time_s| TelemetryRow {
                time_s,
                ..TelemetryRow::default()
            })
            .collect();
        // 0.02 → 0.0416 is 11.6 ms late; 0.0516 → 0.09 (28.4 ms) lies past a 0.06 s window.
        let within = host_timing(&rows, 0.01, 0.06);
        assert!((within.late_ms - 11.6).abs() < 1e-9);
        // Of the 4 cycles due within it, one was late.
        assert!((within.late_share - 0.25).abs() < 1e-9);
        let all = host_timing(&rows, 0.01, 0.1);
        assert!((all.late_ms - 28.4).abs() < 1e-9);
        assert!((all.late_share - 2.0 / 6.0).abs() < 1e-9);
        let on_time = host_timing(&rows[..3], 0.01, 1.0);
        assert_eq!((on_time.late_ms, on_time.late_share), (0.0, 0.0));
    }
}
