//! `bench virtual-speed`: how long the paper's 10 s scenario takes in process, in virtual
//! time, and so how many times faster than real time the bench runs.
//!
//! The scenario is the bench's own ([`sim_rig::Rig::run_scenario`]): the platform-ctl
//! runner at the config's loop rate, six legs over the emulator's in-memory bus, the plant
//! integrated in its fixed sub-steps, for each controller. The wall time covers the whole run
//! (planning, every cycle, the telemetry written and read back); the fastest of a few repeats
//! is reported, since the machine only ever adds time.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;

use crate::record::DEFAULT_CONFIG;
use sim_rig::{Controller, ControllerKind, Rig, Scenario, Setup, DURATION_S};

/// Default number of runs of each scenario; the fastest is reported.
pub const DEFAULT_REPEATS: u32 = 3;

/// Arguments of `bench virtual-speed`.
#[derive(Debug, Clone, clap::Args)]
pub struct VirtualSpeedArgs {
    /// Platform config (TOML).
    #[arg(long, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// Length of each scenario in virtual time, s (the paper's runs last 10 s).
    #[arg(long, default_value_t = DURATION_S)]
    pub duration: f64,
    /// Runs of each scenario; the fastest counts.
    #[arg(long, default_value_t = DEFAULT_REPEATS)]
    pub repeats: u32,
    /// Time the dy step as well as the dz step.
    #[arg(long)]
    pub both_axes: bool,
}

/// The timing of one scenario and controller.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedRow {
    /// Experiment.
    pub scenario: Scenario,
    /// Controller.
    pub controller: ControllerKind,
    /// Virtual time the run covered, s.
    pub virtual_s: f64,
    /// Control cycles it ran.
    pub cycles: u64,
    /// Fastest wall time over the repeats.
    pub wall: Duration,
    /// Every repeat's wall time, in run order.
    pub walls: Vec<Duration>,
}

impl SpeedRow {
    /// Virtual seconds per wall second.
    pub fn times_real_time(&self) -> f64 {
        self.virtual_s / self.wall.as_secs_f64()
    }

    /// Wall time per control cycle, s.
    pub fn wall_per_cycle_s(&self) -> f64 {
        self.wall.as_secs_f64() / self.cycles.max(1) as f64
    }
}

/// Runs each scenario `repeats` times with each controller and times it.
pub fn measure(
    setup: &Setup,
    scenarios: &[Scenario],
    duration_s: f64,
    repeats: u32,
) -> anyhow::Result<Vec<SpeedRow>> {
    if !(duration_s.is_finite() && duration_s > 0.0) {
        anyhow::bail!("virtual-speed: duration {duration_s} s must be > 0");
    }
    if repeats == 0 {
        anyhow::bail!("virtual-speed: repeats must be at least 1");
    }
    let controllers: [Controller; 2] = [setup.paper_fit(), setup.designed()?];
    let mut rows = Vec::new();
    for &scenario in scenarios {
        for controller in &controllers {
            let mut walls = Vec::with_capacity(repeats as usize);
            let mut wall = Duration::MAX;
            let mut cycles = 0;
            let mut virtual_s = 0.0;
            for _ in 0..repeats {
                let run = Rig::new(setup)
                    .run_scenario(scenario, controller, duration_s)
                    .with_context(|| format!("{scenario}/{}", controller.kind()))?;
                cycles = run.report.end.counters.cycles;
                virtual_s = run.report.end.counters.elapsed_s;
                wall = wall.min(run.wall);
                walls.push(run.wall);
            }
            rows.push(SpeedRow {
                scenario,
                controller: controller.kind(),
                virtual_s,
                cycles,
                wall,
                walls,
            });
        }
    }
    Ok(rows)
}

/// The table of [`measure`]'s rows.
pub fn table(rows: &[SpeedRow], rate_hz: f64) -> String {
    let mut lines = vec![
        format!("virtual-time speed of the paper scenarios ({rate_hz} Hz loop, six legs, in-memory bus):"),
        format!(
            "  {:<8} {:<10} {:>10} {:>8} {:>11} {:>13} {:>14}",
            "scenario", "controller", "virtual s", "cycles", "wall ms", "x real time", "wall us/cycle"
        ),
    ];
    for r in rows {
        lines.push(format!(
            "  {:<8} {:<10} {:>10.3} {:>8} {:>11.1} {:>13.1} {:>14.1}",
            r.scenario.name(),
            r.controller.name(),
            r.virtual_s,
            r.cycles,
            r.wall.as_secs_f64() * 1e3,
            r.times_real_time(),
            r.wall_per_cycle_s() * 1e6
        ));
    }
    lines.push(String::new());
    lines.join("\n")
}

/// Times the scenarios of `args` and prints the table.
pub fn run_virtual_speed(args: &VirtualSpeedArgs) -> anyhow::Result<Vec<SpeedRow>> {
    let setup =
        Setup::load(&args.config).with_context(|| format!("loading {}", args.config.display()))?;
    let scenarios: &[Scenario] = if args.both_axes {
        &Scenario::ALL
    } else {
        &[Scenario::Dz]
    };
    let rows = measure(&setup, scenarios, args.duration, args.repeats)?;
    print!("{}", table(&rows, setup.config.control.rate_hz));
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

    #[test]
    fn a_short_dz_run_covers_its_virtual_time_with_one_cycle_per_period_for_each_controller() {
        let setup = Setup::load(SHIPPED.as_ref()).unwrap();
        let rows = measure(&setup, &[Scenario::Dz], 0.5, 2).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].controller, ControllerKind::PaperFit);
        assert_eq!(rows[1].controller, ControllerKind::Designed);
        for r in &rows {
            // 100 Hz for 0.5 s: cycles at 0, 10, ..., 490 ms.
            assert_eq!(r.cycles, 50, "{r:?}");
            assert!((0.5..0.51).contains(&r.virtual_s), "{r:?}");
            assert_eq!(r.walls.len(), 2);
            assert_eq!(r.wall, *r.walls.iter().min().unwrap());
            assert!(r.times_real_time().is_finite() && r.times_real_time() > 0.0);
        }
        let text = table(&rows, 100.0);
        assert!(
            text.contains("paper-fit") && text.contains("designed"),
            "{text}"
        );
    }

    #[test]
    fn zero_repeats_or_a_non_positive_duration_are_refused() {
        let setup = Setup::load(SHIPPED.as_ref()).unwrap();
        assert!(measure(&setup, &[Scenario::Dz], 0.5, 0).is_err());
        assert!(measure(&setup, &[Scenario::Dz], 0.0, 1).is_err());
    }
}
