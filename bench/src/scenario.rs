//! The paper's two experiments (a 50 mm step in z and in y from the home pose, at rest, 10 s)
//! run in process and in virtual time: the `platform-ctl` runner drives the driver's client
//! over the emulator's in-memory bus, and the runner's clock is the bus's [`VirtualTime`].

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use plant_emulator::{Emulator, EmulatorConfig, Faults, SimBus, VirtualTime, Wiring};
use platform_ctl::control::designed::{full_voltage_limits, DesignedController};
use platform_ctl::control::Gains;
use platform_ctl::motion::TrajectoryError;
use platform_ctl::run::telemetry::{read_all, TelemetryError};
use platform_ctl::{
    plan, plan_trajectory, ClientBus, Config, ControllerChoice, LegLimits, Motion, PlanError, Pose,
    RunError, RunOptions, RunReport, RunRequest, Runner, TelemetryRow, TelemetryWriter, Trajectory,
    LEGS,
};
use platform_model::{ActuatorConfig, ActuatorModel, PlantConfig};
use roboclaw_driver::ClientBuilder;
use thiserror::Error;

pub use crate::virtual_clock::{LateWakeups, LinkOptions, VirtualClock, WakeReplay};

/// Size of the paper's steps, mm.
pub const STEP_MM: f64 = 50.0;

/// Length of each of the paper's experiments, s.
pub const DURATION_S: f64 = 10.0;

/// Index of `y` in [`Pose::to_array`] order.
const AXIS_Y: usize = 1;
/// Index of `z` in [`Pose::to_array`] order.
const AXIS_Z: usize = 2;

/// Gains of the `paper-fit` controller: plain eq. 17 on the raw step, fitted by
/// `bench fit-paper` so the simulated dz response settles in about 6 s with about 5 mm of
/// overshoot, like the paper's simulation (Fig. 7). The paper publishes no gains.
/// Found by `bench fit-paper` (103 runs): dz pose settling 5.990 s, overshoot 5.003 mm.
pub const PAPER_FIT_GAINS: Gains = Gains {
    kp: 0.284375,
    ki: 0.115,
    kd: 0.001875,
};

/// One of the paper's two experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Scenario {
    /// A 50 mm step up in z (the paper's Figs. 6-8).
    Dz,
    /// A 50 mm step sideways in y (the paper's Figs. 9-11).
    Dy,
}

impl Scenario {
    /// Both experiments, in the paper's order.
    pub const ALL: [Scenario; 2] = [Scenario::Dz, Scenario::Dy];

    /// Short name used in tables and file names.
    pub fn name(self) -> &'static str {
        match self {
            Self::Dz => "dz",
            Self::Dy => "dy",
        }
    }

    /// The pose axis the step moves, in [`Pose::to_array`] order.
    pub fn axis(self) -> usize {
        match self {
            Self::Dz => AXIS_Z,
            Self::Dy => AXIS_Y,
        }
    }

    /// The `--step` argument of `platform-ctl run` for this experiment.
    pub fn step_arg(self) -> String {
        format!("{}={STEP_MM}", self.name())
    }

    /// The target pose: `home` moved by [`STEP_MM`] along the axis.
    pub fn target(self, home: &Pose) -> Pose {
        let mut a = home.to_array();
        a[self.axis()] += STEP_MM;
        Pose::from_array(a)
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Which controller a run uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Controller {
    /// Plain eq. 17 PID on the raw step, no feed-forward (the paper's set-up).
    PaperFit {
        /// Eq. 17 gains.
        gains: Gains,
    },
    /// platform-ctl's designed controller (`run --gains designed`): pole-placement gains on
    /// the identified model, following a planned move with feed-forward.
    Designed(DesignedController),
    /// platform-ctl's near-limit step servo (`run --gains near-limit`): each leg at full
    /// voltage, braked onto the target re-planned every cycle, the designed gains holding.
    NearLimit(DesignedController),
}

/// The two controllers' names, as in tables and file names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ControllerKind {
    /// [`Controller::PaperFit`].
    PaperFit,
    /// [`Controller::Designed`].
    Designed,
    /// [`Controller::NearLimit`].
    NearLimit,
}

impl ControllerKind {
    /// Both controllers, in table order.
    pub const ALL: [ControllerKind; 3] = [
        ControllerKind::PaperFit,
        ControllerKind::Designed,
        ControllerKind::NearLimit,
    ];

    /// Name used in tables and file names.
    pub fn name(self) -> &'static str {
        match self {
            Self::PaperFit => "paper-fit",
            Self::Designed => "designed",
            Self::NearLimit => "near-limit",
        }
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A controller `platform-ctl run` offers for a trajectory it follows as given (`--trajectory`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingController {
    /// Name in tables and file names (the value of `run --gains`).
    pub name: &'static str,
    /// The control law the run plans with.
    pub choice: ControllerChoice,
}

impl Controller {
    /// Which of the two controllers this is.
    pub fn kind(&self) -> ControllerKind {
        match self {
            Self::PaperFit { .. } => ControllerKind::PaperFit,
            Self::Designed(_) => ControllerKind::Designed,
            Self::NearLimit(_) => ControllerKind::NearLimit,
        }
    }

    /// Eq. 17 gains.
    pub fn gains(&self) -> Gains {
        match self {
            Self::PaperFit { gains } => *gains,
            Self::Designed(designed) | Self::NearLimit(designed) => designed.gains,
        }
    }
}

/// Why a scenario could not be run.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The platform config could not be read.
    #[error("cannot read config {path}: {source}")]
    ReadConfig {
        /// File asked for.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The platform config is invalid.
    #[error("config: {0}")]
    Config(#[from] platform_ctl::ConfigError),
    /// The run could not be planned.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The emulator could not be built.
    #[error("emulator: {0}")]
    Emulator(#[from] plant_emulator::EmulatorError),
    /// The gain design failed.
    #[error("gain design: {0}")]
    Design(#[from] platform_ctl::control::ControlError),
    /// A pose is out of reach.
    #[error("kinematics: {0}")]
    Kinematics(#[from] platform_ctl::IkError),
    /// The trajectory could not be built.
    #[error("trajectory: {0}")]
    Trajectory(#[from] TrajectoryError),
    /// The runner refused to start.
    #[error("run: {0}")]
    Run(#[from] RunError),
    /// The run's telemetry could not be written or read back.
    #[error("telemetry: {0}")]
    Telemetry(#[from] TelemetryError),
    /// The run did not complete its duration.
    #[error("{scenario}/{controller}: the run stopped: {reason}")]
    Stopped {
        /// Experiment.
        scenario: Scenario,
        /// Controller.
        controller: ControllerKind,
        /// The safety rule that stopped it.
        reason: String,
    },
}

/// What callers of [`ScenarioError`] branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ScenarioErrorKind {
    /// The config is missing or invalid.
    Config,
    /// The controller or trajectory settings are unusable.
    Invalid,
    /// The run failed or stopped.
    Run,
}

impl ScenarioError {
    /// The category of this error.
    pub fn kind(&self) -> ScenarioErrorKind {
        match self {
            Self::ReadConfig { .. } | Self::Config(_) => ScenarioErrorKind::Config,
            Self::Design(_) | Self::Trajectory(_) | Self::Kinematics(_) | Self::Plan(_) => {
                ScenarioErrorKind::Invalid
            }
            Self::Emulator(_) | Self::Run(_) | Self::Telemetry(_) | Self::Stopped { .. } => {
                ScenarioErrorKind::Run
            }
        }
    }
}

/// The platform config and the emulator's view of it (the same file, one schema).
#[derive(Debug, Clone)]
pub struct Setup {
    /// The platform config.
    pub config: Config,
    /// The emulated controllers and plant, from the same config.
    pub emulator: EmulatorConfig,
}

impl Setup {
    /// Reads the config file at `path` and the emulator's view of it.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::ReadConfig {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text)
    }

    /// Parses a config text and the emulator's view of it.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        Self::from_config(Config::from_toml_str(text)?)
    }

    /// The setup of a validated config.
    pub fn from_config(config: Config) -> Result<Self, ScenarioError> {
        Ok(Self {
            emulator: EmulatorConfig::from_platform(&config)?,
            config,
        })
    }

    /// The identified actuator model of `[plant]` (eqs. 9, 16), as platform-ctl reads it.
    pub fn model(&self) -> ActuatorModel {
        self.config.actuator_model()
    }

    /// What a leg can do at full supply voltage (platform-ctl's [`full_voltage_limits`]).
    pub fn full_voltage_limits(&self) -> LegLimits {
        full_voltage_limits(&self.config.actuator, &self.model())
    }

    /// Leg length of every leg at `pose`, joint to joint, mm.
    pub fn leg_lengths(&self, pose: &Pose) -> Result<[f64; LEGS], ScenarioError> {
        let geometry = self.config.geometry()?;
        let strokes = geometry.strokes(pose)?;
        Ok(strokes.map(|s| s + geometry.retracted_length_mm()))
    }

    /// The `paper-fit` controller with the fitted gains.
    pub fn paper_fit(&self) -> Controller {
        Controller::PaperFit {
            gains: PAPER_FIT_GAINS,
        }
    }

    /// platform-ctl's `designed` controller for this config ([`DesignedController::for_config`]).
    pub fn designed(&self) -> Result<Controller, ScenarioError> {
        Ok(Controller::Designed(DesignedController::for_config(
            &self.config,
        )?))
    }

    /// platform-ctl's `near-limit` controller for this config.
    pub fn near_limit(&self) -> Result<Controller, ScenarioError> {
        Ok(Controller::NearLimit(DesignedController::for_config(
            &self.config,
        )?))
    }

    /// The controllers of `platform-ctl run --gains config|designed` for a trajectory, in
    /// table order; sweeps go over this list, so a controller added here is swept everywhere.
    pub fn tracking_controllers(&self) -> Vec<TrackingController> {
        vec![
            TrackingController {
                name: "config",
                choice: ControllerChoice::ConfigGains,
            },
            TrackingController {
                name: "designed",
                choice: ControllerChoice::Designed,
            },
        ]
    }

    /// The run options of `trajectory` followed as given under `controller` for `duration_s`,
    /// as platform-ctl's [`plan_trajectory`] makes them.
    pub fn plan_trajectory(
        &self,
        trajectory: Box<dyn Trajectory>,
        controller: ControllerChoice,
        duration_s: f64,
    ) -> Result<(Box<dyn Trajectory>, RunOptions), ScenarioError> {
        let plan = plan_trajectory(&self.config, trajectory, controller, duration_s, false)?;
        Ok((plan.trajectory, plan.options))
    }

    /// Every controller the bench compares, in table order.
    pub fn controllers(&self) -> Result<Vec<Controller>, ScenarioError> {
        Ok(vec![self.paper_fit(), self.designed()?, self.near_limit()?])
    }

    /// The trajectory and run options of `controller` on `scenario`, lasting `duration_s`,
    /// as platform-ctl's [`plan`] makes them for `platform-ctl run`.
    pub fn plan(
        &self,
        scenario: Scenario,
        controller: &Controller,
        duration_s: f64,
    ) -> Result<(Box<dyn Trajectory>, RunOptions), ScenarioError> {
        let mut delta = [0.0; 6];
        delta[scenario.axis()] = STEP_MM;
        let request = RunRequest {
            motion: Motion::Step(delta),
            controller: match controller {
                Controller::PaperFit { gains } => ControllerChoice::Plain(*gains),
                Controller::Designed(_) => ControllerChoice::Designed,
                Controller::NearLimit(_) => ControllerChoice::NearLimit,
            },
            max_speed: None,
            max_acceleration: None,
            duration_s,
            homed: false,
        };
        let plan = plan(&self.config, &request)?;
        Ok((plan.trajectory, plan.options))
    }
}

/// How the emulated plant differs from the config's model (which the controllers are made
/// from): scales on eq. 9's constants and a widening of eq. 14's dead zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantMismatch {
    /// Short name for tables and file names.
    pub name: &'static str,
    /// Factor on the pole a.
    pub a: f64,
    /// Factor on the gain k2.
    pub k2: f64,
    /// Factor on ω.
    pub omega: f64,
    /// Factor on k1.
    pub k1: f64,
    /// Volts added outside each dead-zone edge (both edges move away from 0).
    pub dead_zone_wider_v: f64,
}

impl PlantMismatch {
    /// The plant exactly as modelled.
    pub const NONE: Self = Self {
        name: "nominal",
        a: 1.0,
        k2: 1.0,
        omega: 1.0,
        k1: 1.0,
        dead_zone_wider_v: 0.0,
    };

    /// The cases a real actuator and payload differ by: k2 ±15 %, a ±25 %, the dead zone 0.4 V
    /// wider, and the nominal plant first.
    pub const CASES: [Self; 6] = [
        Self::NONE,
        Self {
            name: "k2-15%",
            k2: 0.85,
            ..Self::NONE
        },
        Self {
            name: "k2+15%",
            k2: 1.15,
            ..Self::NONE
        },
        Self {
            name: "a-25%",
            a: 0.75,
            ..Self::NONE
        },
        Self {
            name: "a+25%",
            a: 1.25,
            ..Self::NONE
        },
        Self {
            name: "dz+0.4V",
            dead_zone_wider_v: 0.4,
            ..Self::NONE
        },
    ];
}

impl PlantMismatch {
    /// `config` with its `[plant]` and `[actuator]` dead zone changed by this mismatch: the
    /// file an emulator of the mismatched plant reads.
    pub fn apply_to_config(&self, config: &Config) -> Config {
        let mut out = config.clone();
        let mut plant = out.plant_section();
        self.apply(&mut plant, &mut out.actuator);
        out.plant = Some(plant);
        out
    }

    /// Scales eq. 9's constants and widens eq. 14's dead zone of a plant.
    fn apply(&self, plant: &mut PlantConfig, actuator: &mut ActuatorConfig) {
        plant.a *= self.a;
        plant.k2 *= self.k2;
        plant.omega *= self.omega;
        plant.k1 *= self.k1;
        actuator.dead_zone_low_v -= self.dead_zone_wider_v;
        actuator.dead_zone_high_v += self.dead_zone_wider_v;
    }
}

impl Setup {
    /// The same config for the controllers with the emulated plant changed by `mismatch`.
    pub fn with_mismatch(&self, mismatch: &PlantMismatch) -> Self {
        let mut out = self.clone();
        let emulated = &mut out.emulator.plant;
        mismatch.apply(&mut emulated.plant, &mut emulated.actuator);
        out
    }
}

impl Setup {
    /// The same config with the emulated plant's eq. 14 dead-zone edges moved outward (away
    /// from 0) by `low_v` (the negative edge) and `high_v` (the positive edge), volts.
    pub fn with_dead_zone_moved_out(&self, low_v: f64, high_v: f64) -> Self {
        let mut out = self.clone();
        let actuator = &mut out.emulator.plant.actuator;
        actuator.dead_zone_low_v -= low_v;
        actuator.dead_zone_high_v += high_v;
        out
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

/// Runs `controller` on `scenario` for `duration_s` of virtual time on the in-memory bus.
pub fn run_virtual(
    setup: &Setup,
    scenario: Scenario,
    controller: &Controller,
    duration_s: f64,
) -> Result<ScenarioRun, ScenarioError> {
    run_virtual_linked(
        setup,
        scenario,
        controller,
        duration_s,
        &LinkOptions::default(),
    )
}

/// [`run_virtual`] over a link and host changed by `link_options`.
pub fn run_virtual_linked(
    setup: &Setup,
    scenario: Scenario,
    controller: &Controller,
    duration_s: f64,
    link_options: &LinkOptions,
) -> Result<ScenarioRun, ScenarioError> {
    let (trajectory, options) = setup.plan(scenario, controller, duration_s)?;
    run_virtual_on_link(
        setup,
        scenario,
        controller.kind(),
        trajectory.as_ref(),
        &options,
        link_options,
    )
}

/// Runs `trajectory` with `options` on the in-memory bus in virtual time, labelled as
/// `scenario` and `controller`, over a link changed by `link_options`; a run a
/// safety rule stopped is an error.
pub fn run_virtual_on_link(
    setup: &Setup,
    scenario: Scenario,
    controller: ControllerKind,
    trajectory: &dyn Trajectory,
    options: &RunOptions,
    link_options: &LinkOptions,
) -> Result<ScenarioRun, ScenarioError> {
    let run = run_in_virtual_time_on(setup, trajectory, options, link_options)?;
    if let platform_ctl::Outcome::Stopped(reason) = &run.report.end.outcome {
        return Err(ScenarioError::Stopped {
            scenario,
            controller,
            reason: reason.to_string(),
        });
    }
    Ok(ScenarioRun {
        scenario,
        controller,
        telemetry_csv: run.telemetry_csv,
        rows: run.rows,
        report: run.report,
        wall: run.wall,
    })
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

/// Runs `trajectory` with `options` on the in-memory bus in virtual time: the platform-ctl
/// runner over the driver's client on plant-emulator's [`SimBus`].
pub fn run_in_virtual_time(
    setup: &Setup,
    trajectory: &dyn Trajectory,
    options: &RunOptions,
) -> Result<VirtualRun, ScenarioError> {
    run_in_virtual_time_on(setup, trajectory, options, &LinkOptions::default())
}

/// [`run_in_virtual_time`] over a link changed by `link_options`.
pub fn run_in_virtual_time_on(
    setup: &Setup,
    trajectory: &dyn Trajectory,
    options: &RunOptions,
    link_options: &LinkOptions,
) -> Result<VirtualRun, ScenarioError> {
    let started = Instant::now();
    let emulator = Emulator::new(&setup.emulator, Wiring::SharedBus, Faults::none())?;
    let time = VirtualTime::new();
    let link = &setup.config.link;
    let reply_timeout = Duration::from_millis(link.timeout_ms);
    let transport =
        SimBus::new(emulator, time.clone(), link.baud).with_latency(link_options.latency);
    let client = ClientBuilder::new()
        .timeout(reply_timeout)
        .retries(link.retries)
        .build(transport);
    let mut bus = ClientBus::new(client, &setup.config).map_err(RunError::from)?;
    let mut clock = VirtualClock::new(time);
    if let Some(late) = link_options.late_wakeups {
        clock = clock.with_late_wakeups(late);
    }
    if let Some(replay) = &link_options.replay {
        clock = clock.with_replay(replay.clone());
    }
    let mut telemetry = TelemetryWriter::new(Vec::new())?;
    let report = Runner::builder(&setup.config)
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
