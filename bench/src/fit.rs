//! `bench fit-paper`: the `paper-fit` gains, found by a small deterministic search in virtual
//! time so the simulated dz step settles in about 6 s with about 5 mm of overshoot, like the
//! paper's simulated response (Fig. 7). The paper gives no gains; these are fitted.

use std::path::PathBuf;

use platform_ctl::control::Gains;

use sim_rig::{Controller, Rig, Scenario, ScenarioError, Setup, DURATION_S};

/// Settling time (2 %) of the paper's simulated dz response, s (Fig. 7).
pub const PAPER_SIM_SETTLING_S: f64 = 6.0;
/// Overshoot of the paper's simulated dz response, mm (Fig. 7).
pub const PAPER_SIM_OVERSHOOT_MM: f64 = 5.0;

/// Coarse grid of the search: kp from, step, count (V/mm).
const KP_GRID: (f64, f64, usize) = (0.15, 0.05, 7);
/// Coarse grid of the search: ki from, step, count (V/(mm·s)).
const KI_GRID: (f64, f64, usize) = (0.04, 0.02, 7);
/// First pattern-search steps in kp, ki, kd after the grid (half the grid steps; kd from 0).
const FIRST_STEPS: [f64; 3] = [0.025, 0.01, 0.005];
/// The pattern search stops when every step is below this share of its first value.
const STEP_SHRINK_LIMIT: f64 = 0.1;
/// Settling time given to a run that never settles, s: worse than any that does.
const UNSETTLED_S: f64 = 2.0 * DURATION_S;

/// Arguments of `bench fit-paper`.
#[derive(Debug, Clone, clap::Args)]
pub struct FitPaperArgs {
    /// Platform config (TOML).
    #[arg(long, default_value = "config/platform.toml")]
    pub config: PathBuf,
}

/// The fitted gains and how close they come.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOutcome {
    /// The best gains found.
    pub gains: Gains,
    /// Their dz pose settling time (2 %), s, if the response settled.
    pub settling_s: Option<f64>,
    /// Their dz pose overshoot, mm.
    pub overshoot_mm: f64,
    /// Runs the search made.
    pub evaluations: usize,
}

/// One evaluated candidate.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    gains: Gains,
    cost: f64,
    settling_s: Option<f64>,
    overshoot_mm: f64,
}

/// Distance of a response from the paper's (6 s, 5 mm), in units of 0.5 s and 0.5 mm.
fn cost(settling_s: Option<f64>, overshoot_mm: f64) -> f64 {
    let ts = settling_s.unwrap_or(UNSETTLED_S);
    let dt = (ts - PAPER_SIM_SETTLING_S) / 0.5;
    let dm = (overshoot_mm - PAPER_SIM_OVERSHOOT_MM) / 0.5;
    dt * dt + dm * dm
}

impl Candidate {
    /// `gains` with the response they gave.
    fn new(gains: Gains, settling_s: Option<f64>, overshoot_mm: f64) -> Self {
        Self {
            gains,
            cost: cost(settling_s, overshoot_mm),
            settling_s,
            overshoot_mm,
        }
    }
}

fn evaluate(setup: &Setup, gains: Gains) -> Result<Candidate, ScenarioError> {
    let run =
        Rig::new(setup).run_scenario(Scenario::Dz, &Controller::PaperFit { gains }, DURATION_S)?;
    let (settling_s, overshoot_mm) = match run.report.summary.pose.as_ref().map(|p| &p.metrics) {
        Some(Ok(m)) => (m.settling_time, m.overshoot),
        // No pose figures: as bad as a response can be.
        _ => (None, f64::INFINITY),
    };
    Ok(Candidate::new(gains, settling_s, overshoot_mm))
}

/// Searches kp × ki on a coarse grid (kd = 0), then refines kp, ki, kd by a pattern search
/// (try ± a step in each gain, keep any improvement, halve the steps when none helps).
/// `on_run` is called after every run, for a progress display.
pub fn fit_paper_gains(
    setup: &Setup,
    on_run: &mut dyn FnMut(usize),
) -> Result<FitOutcome, ScenarioError> {
    search(&mut |gains| evaluate(setup, gains), on_run)
}

/// The search of [`fit_paper_gains`] over any response `eval` gives, so it can be checked on
/// a response whose best gains are known.
fn search<E>(
    eval: &mut dyn FnMut(Gains) -> Result<Candidate, E>,
    on_run: &mut dyn FnMut(usize),
) -> Result<FitOutcome, E> {
    let mut evaluations = 0;
    let mut eval = |gains: Gains| -> Result<Candidate, E> {
        let c = eval(gains)?;
        evaluations += 1;
        on_run(evaluations);
        Ok(c)
    };
    let grid = |i: usize, j: usize| Gains {
        kp: KP_GRID.0 + KP_GRID.1 * i as f64,
        ki: KI_GRID.0 + KI_GRID.1 * j as f64,
        kd: 0.0,
    };
    let mut best = eval(grid(0, 0))?;
    for i in 0..KP_GRID.2 {
        for j in 0..KI_GRID.2 {
            if (i, j) == (0, 0) {
                continue;
            }
            let c = eval(grid(i, j))?;
            if c.cost < best.cost {
                best = c;
            }
        }
    }
    let mut steps = FIRST_STEPS;
    while steps
        .iter()
        .zip(FIRST_STEPS)
        .any(|(s, first)| *s >= STEP_SHRINK_LIMIT * first)
    {
        let mut improved = false;
        for k in 0..3 {
            for sign in [1.0, -1.0] {
                let mut g = [best.gains.kp, best.gains.ki, best.gains.kd];
                g[k] += sign * steps[k];
                if g[k] < 0.0 {
                    continue;
                }
                let c = eval(Gains {
                    kp: g[0],
                    ki: g[1],
                    kd: g[2],
                })?;
                if c.cost < best.cost {
                    best = c;
                    improved = true;
                }
            }
        }
        if !improved {
            for s in &mut steps {
                *s /= 2.0;
            }
        }
    }
    Ok(FitOutcome {
        gains: best.gains,
        settling_s: best.settling_s,
        overshoot_mm: best.overshoot_mm,
        evaluations,
    })
}

/// Runs the search and prints the gains to paste into [`sim_rig::PAPER_FIT_GAINS`].
pub fn run_fit_paper(args: &FitPaperArgs) -> anyhow::Result<()> {
    let setup = Setup::load(&args.config)?;
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_message("fitting paper-fit gains (dz step, virtual time)");
    let outcome = fit_paper_gains(&setup, &mut |n| bar.set_message(format!("{n} runs")))?;
    bar.finish_and_clear();
    let g = outcome.gains;
    println!(
        "paper-fit gains after {} runs: kp {:.6}, ki {:.6}, kd {:.6}",
        outcome.evaluations, g.kp, g.ki, g.kd
    );
    match outcome.settling_s {
        Some(ts) => println!(
            "dz pose: settling {ts:.3} s, overshoot {:.3} mm (paper's simulation: about {PAPER_SIM_SETTLING_S} s, {PAPER_SIM_OVERSHOOT_MM} mm)",
            outcome.overshoot_mm
        ),
        None => println!(
            "dz pose: not settled, overshoot {:.3} mm",
            outcome.overshoot_mm
        ),
    }
    println!(
        "sim-rig/src/scenario.rs: PAPER_FIT_GAINS = Gains {{ kp: {:.6}, ki: {:.6}, kd: {:.6} }}",
        g.kp, g.ki, g.kd
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gains off the search grid and away from its first steps, so only a working
    /// refinement reaches them.
    const TARGET: Gains = Gains {
        kp: 0.3137,
        ki: 0.0871,
        kd: 0.0123,
    };

    /// A response that is the paper's exactly at [`TARGET`] and worse the further any gain is
    /// from it: settling grows with kp's and kd's distance, overshoot with ki's.
    fn known_response(gains: Gains) -> Result<Candidate, std::convert::Infallible> {
        let settling = PAPER_SIM_SETTLING_S
            + 20.0 * (gains.kp - TARGET.kp).abs()
            + 40.0 * (gains.kd - TARGET.kd).abs();
        let overshoot = PAPER_SIM_OVERSHOOT_MM + 30.0 * (gains.ki - TARGET.ki).abs();
        Ok(Candidate::new(gains, Some(settling), overshoot))
    }

    #[test]
    fn the_search_lands_on_the_known_best_gains_within_its_last_steps() {
        let mut runs = Vec::new();
        let Ok(outcome) = search(&mut known_response, &mut |n| runs.push(n));
        let g = outcome.gains;
        // The pattern search stops once each step is below a tenth of its first one.
        let last_steps = FIRST_STEPS.map(|s| s * STEP_SHRINK_LIMIT);
        assert!((g.kp - TARGET.kp).abs() < last_steps[0], "{g:?}");
        assert!((g.ki - TARGET.ki).abs() < last_steps[1], "{g:?}");
        assert!((g.kd - TARGET.kd).abs() < last_steps[2], "{g:?}");
        let (ts, os) = (outcome.settling_s.expect("settles"), outcome.overshoot_mm);
        assert!((ts - PAPER_SIM_SETTLING_S).abs() < 0.1, "{ts}");
        assert!((os - PAPER_SIM_OVERSHOOT_MM).abs() < 0.1, "{os}");
        // Every run is reported, the whole grid first.
        assert_eq!(runs, (1..=outcome.evaluations).collect::<Vec<_>>());
        assert!(outcome.evaluations > KP_GRID.2 * KI_GRID.2);
    }

    #[test]
    fn a_response_that_never_settles_costs_more_than_any_that_does() {
        let worst_settled = cost(Some(DURATION_S), PAPER_SIM_OVERSHOOT_MM);
        assert!(cost(None, PAPER_SIM_OVERSHOOT_MM) > worst_settled);
        assert_eq!(
            cost(Some(PAPER_SIM_SETTLING_S), PAPER_SIM_OVERSHOOT_MM),
            0.0
        );
        // Half a second off counts as much as half a millimetre off.
        assert_eq!(
            cost(Some(PAPER_SIM_SETTLING_S + 0.5), PAPER_SIM_OVERSHOOT_MM),
            cost(Some(PAPER_SIM_SETTLING_S), PAPER_SIM_OVERSHOOT_MM + 0.5)
        );
    }
}
