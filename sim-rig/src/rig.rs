//! The simulated rig: the platform-ctl runner drives the driver's client over the emulator's
//! in-memory bus, and the runner's clock is the bus's [`VirtualTime`] as the host wakes on it.

use std::borrow::Cow;
use std::time::{Duration, Instant};

use plant_emulator::{Emulator, Faults, SimBus, VirtualTime, Wiring};
use platform_ctl::run::telemetry::read_all;
use platform_ctl::{
    ClientBus, Outcome, RunError, RunOptions, RunReport, Runner, TelemetryRow, TelemetryWriter,
    Trajectory,
};
use roboclaw_driver::ClientBuilder;

use crate::host::{HostClock, LateWakeups, LinkOptions, WakeReplay};
use crate::mismatch::PlantMismatch;
use crate::scenario::{Controller, ControllerKind, Scenario};
use crate::setup::{ScenarioError, Setup};

/// A simulated rig: a setup's emulated plant on the in-memory bus, over a link and host that
/// may differ from ideal ones; built once, it runs any number of times, each from power-up.
#[derive(Debug, Clone)]
pub struct Rig<'a> {
    setup: Cow<'a, Setup>,
    link: LinkOptions,
}

impl<'a> Rig<'a> {
    /// The rig of `setup`, on an ideal link and host.
    pub fn new(setup: &'a Setup) -> Self {
        Self {
            setup: Cow::Borrowed(setup),
            link: LinkOptions::default(),
        }
    }

    /// The same rig over a link and host changed by `link` (replacing any set before).
    pub fn link(mut self, link: LinkOptions) -> Self {
        self.link = link;
        self
    }

    /// The same rig with a fixed delay before every reply.
    pub fn latency(mut self, latency: Duration) -> Self {
        self.link.latency = latency;
        self
    }

    /// The same rig on a host whose wake-ups come late as `late` says.
    pub fn late_wakeups(mut self, late: LateWakeups) -> Self {
        self.link.late_wakeups = Some(late);
        self
    }

    /// The same rig on a host that wakes where `replay`'s run did.
    pub fn replay(mut self, replay: WakeReplay) -> Self {
        self.link.replay = Some(replay);
        self
    }

    /// The same rig with its emulated plant changed by `mismatch` (the controllers still made
    /// from the config's model).
    pub fn mismatch(mut self, mismatch: &PlantMismatch) -> Self {
        self.setup = Cow::Owned(self.setup.with_mismatch(mismatch));
        self
    }

    /// The setup the rig runs, its emulated plant as changed.
    pub fn setup(&self) -> &Setup {
        &self.setup
    }

    /// A freshly powered-up rig's bus and the loop's clock on it: the driver's client on the
    /// emulator's [`SimBus`], and the bus's [`VirtualTime`] as the host wakes on it.
    pub fn connect(&self) -> Result<(ClientBus<SimBus>, HostClock<VirtualTime>), ScenarioError> {
        let setup = self.setup();
        let emulator = Emulator::new(&setup.emulator, Wiring::SharedBus, Faults::none())?;
        let time = VirtualTime::new();
        let link = &setup.config.link;
        let reply_timeout = Duration::from_millis(link.timeout_ms);
        let transport =
            SimBus::new(emulator, time.clone(), link.baud).with_latency(self.link.latency);
        let client = ClientBuilder::new()
            .timeout(reply_timeout)
            .retries(link.retries)
            .build(transport);
        let bus = ClientBus::new(client, &setup.config).map_err(RunError::from)?;
        Ok((bus, HostClock::for_link(time, &self.link)))
    }

    /// Runs `trajectory` with `options` in virtual time; a run a safety rule stopped is a
    /// [`VirtualRun`] too (its report says so).
    pub fn run(
        &self,
        trajectory: &dyn Trajectory,
        options: &RunOptions,
    ) -> Result<VirtualRun, ScenarioError> {
        let started = Instant::now();
        let (mut bus, mut clock) = self.connect()?;
        let mut telemetry = TelemetryWriter::new(Vec::new())?;
        let report = Runner::builder(&self.setup().config)
            .bus(&mut bus)
            .clock(&mut clock)
            .telemetry(&mut telemetry)
            .build()?
            .run(trajectory, options)?;
        let telemetry_csv = telemetry.into_inner()?;
        let rows = read_all(telemetry_csv.as_slice())?;
        Ok(VirtualRun {
            telemetry_csv,
            rows,
            report,
            wall: started.elapsed(),
        })
    }

    /// Runs `controller` on `scenario` for `duration_s`, planned as `platform-ctl run` plans
    /// it ([`Setup::plan`]); a run a safety rule stopped is an error.
    pub fn run_scenario(
        &self,
        scenario: Scenario,
        controller: &Controller,
        duration_s: f64,
    ) -> Result<ScenarioRun, ScenarioError> {
        let (trajectory, options) = self.setup().plan(scenario, controller, duration_s)?;
        self.run(trajectory.as_ref(), &options)?
            .completed(scenario, controller.kind())
    }
}

/// One run in virtual time, finished or stopped by a safety rule.
#[derive(Debug)]
pub struct VirtualRun {
    /// The telemetry CSV exactly as the runner wrote it.
    pub telemetry_csv: Vec<u8>,
    /// The same telemetry, parsed.
    pub rows: Vec<TelemetryRow>,
    /// The runner's report; its outcome says whether the run completed.
    pub report: RunReport,
    /// Wall time the run took.
    pub wall: Duration,
}

impl VirtualRun {
    /// The run labelled as `scenario` under `controller`, or an error if a safety rule
    /// stopped it.
    pub fn completed(
        self,
        scenario: Scenario,
        controller: ControllerKind,
    ) -> Result<ScenarioRun, ScenarioError> {
        if let Outcome::Stopped(reason) = &self.report.end.outcome {
            return Err(ScenarioError::Stopped {
                scenario,
                controller,
                reason: reason.to_string(),
            });
        }
        Ok(ScenarioRun {
            scenario,
            controller,
            telemetry_csv: self.telemetry_csv,
            rows: self.rows,
            report: self.report,
            wall: self.wall,
        })
    }
}

/// One finished run of a scenario.
#[derive(Debug)]
pub struct ScenarioRun {
    /// Experiment.
    pub scenario: Scenario,
    /// Controller.
    pub controller: ControllerKind,
    /// The telemetry CSV exactly as the runner wrote it.
    pub telemetry_csv: Vec<u8>,
    /// The same telemetry, parsed.
    pub rows: Vec<TelemetryRow>,
    /// The runner's report (counters, summary).
    pub report: RunReport,
    /// Wall time the run took.
    pub wall: Duration,
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::setup::tests::shipped as setup;

    #[test]
    fn the_builder_steps_compose_into_one_link_and_a_mismatch_changes_only_the_plant() {
        let s = setup();
        let late = LateWakeups {
            share: 0.1,
            max: Duration::from_millis(5),
            seed: 3,
        };
        let replay = WakeReplay::from_cycle_times(&[0.0, 0.01, 0.03], 0.01);
        let case = PlantMismatch::CASES[3];
        let rig = Rig::new(&s)
            .latency(Duration::from_micros(300))
            .late_wakeups(late)
            .replay(replay.clone())
            .mismatch(&case);
        assert_eq!(
            rig.link,
            LinkOptions {
                latency: Duration::from_micros(300),
                late_wakeups: Some(late),
                replay: Some(replay),
            }
        );
        assert_eq!(rig.setup().emulator, s.with_mismatch(&case).emulator);
        assert_ne!(rig.setup().emulator, s.emulator);
        assert_eq!(
            rig.setup().config,
            s.config,
            "the controllers are still made from the config's model"
        );
        assert_eq!(Rig::new(&s).link, LinkOptions::default());
    }
}
