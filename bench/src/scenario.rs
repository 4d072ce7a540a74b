//! The paper's two experiments (a 50 mm step in z and in y from the home pose, at rest, 10 s)
//! run in process and in virtual time: the `platform-ctl` runner drives the driver's client
//! over the emulator's in-memory bus, and the runner's clock is the bus's [`VirtualTime`].

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use plant_emulator::{Emulator, EmulatorConfig, Faults, SimBus, VirtualTime, Wiring};
use platform_ctl::control::{place_poles, ActuatorModel, ClosedLoopPoles, Gains};
use platform_ctl::telemetry::{read_all, TelemetryError};
use platform_ctl::trajectory::TrajectoryError;
use platform_ctl::{
    run, ClientBus, Clock, Config, LegLimits, PlannedMove, Pose, RunError, RunOptions, RunReport,
    Step, TelemetryRow, TelemetryWriter, Trajectory, LEGS,
};
use roboclaw_driver::ClientBuilder;
use thiserror::Error;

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

/// Closed-loop poles of the `designed` controller (pole placement on the identified model,
/// eqs. 9 and 16, with eq. 17): a well-damped pair at 15 rad/s holds the tracking error of the
/// planned move, and a slow real pole at 1 rad/s keeps the integral gain small, so the integral
/// winds up little while the legs saturate near the plan's peak speed. Chosen in virtual time
/// over 10 s runs of both steps: triple poles fast enough to settle in 1 s (10-16 rad/s) need
/// so much kp and kd that the hold at the target breaks into a growing limit cycle through
/// the dead-zone compensation and eq. 9's undamped mode; slower ones overshoot by 0.8 mm.
pub const DESIGNED_POLES: ClosedLoopPoles = ClosedLoopPoles::RealAndPair {
    p: 1.0,
    wn: 15.0,
    zeta: 0.8,
};

/// Peak leg speed and acceleration of the planned move, as a share of the full-voltage figures
/// of the plant. Above 1 on purpose: the quintic time scaling spends most of the move below
/// its peak (its mean speed is 1/1.875 of the peak), so a plan peaking at 1.35 times the
/// full-voltage speed asks for no more than 72 % of it on average, and the feedback saturates
/// only briefly around the peak; a plan within the limits (share 0.9) needs 1.36 s on dz.
pub const DESIGNED_PEAK_SHARE: f64 = 1.35;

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
    /// Pole-placement gains from the identified model, following a [`PlannedMove`] with
    /// feed-forward.
    Designed {
        /// Eq. 17 gains.
        gains: Gains,
        /// Leg limits the planned move respects.
        limits: LegLimits,
    },
}

/// The two controllers' names, as in tables and file names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ControllerKind {
    /// [`Controller::PaperFit`].
    PaperFit,
    /// [`Controller::Designed`].
    Designed,
}

impl ControllerKind {
    /// Both controllers, in table order.
    pub const ALL: [ControllerKind; 2] = [ControllerKind::PaperFit, ControllerKind::Designed];

    /// Name used in tables and file names.
    pub fn name(self) -> &'static str {
        match self {
            Self::PaperFit => "paper-fit",
            Self::Designed => "designed",
        }
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Controller {
    /// Which of the two controllers this is.
    pub fn kind(&self) -> ControllerKind {
        match self {
            Self::PaperFit { .. } => ControllerKind::PaperFit,
            Self::Designed { .. } => ControllerKind::Designed,
        }
    }

    /// Eq. 17 gains.
    pub fn gains(&self) -> Gains {
        match self {
            Self::PaperFit { gains } | Self::Designed { gains, .. } => *gains,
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
    /// The platform config is invalid for `platform-ctl`.
    #[error("config (platform-ctl sections): {0}")]
    Config(#[from] platform_ctl::ConfigError),
    /// The platform config is invalid for the emulator.
    #[error("config (emulator sections): {0}")]
    EmulatorConfig(#[from] plant_emulator::ConfigError),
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
            Self::ReadConfig { .. } | Self::Config(_) | Self::EmulatorConfig(_) => {
                ScenarioErrorKind::Config
            }
            Self::Design(_) | Self::Trajectory(_) | Self::Kinematics(_) => {
                ScenarioErrorKind::Invalid
            }
            Self::Emulator(_) | Self::Run(_) | Self::Telemetry(_) | Self::Stopped { .. } => {
                ScenarioErrorKind::Run
            }
        }
    }
}

/// The platform config as both sides read it: `platform-ctl` and the emulator.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The host side's sections.
    pub config: Config,
    /// The emulated controllers and plant.
    pub emulator: EmulatorConfig,
}

impl Setup {
    /// Reads both views of the config file at `path`.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::ReadConfig {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text)
    }

    /// Parses both views of a config text.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        Ok(Self {
            config: Config::from_toml_str(text)?,
            emulator: EmulatorConfig::from_toml_str(text)?,
        })
    }

    /// The identified actuator model of `[plant]` (eqs. 9, 16).
    pub fn model(&self) -> ActuatorModel {
        let p = &self.emulator.plant.plant;
        ActuatorModel {
            a: p.a,
            k2: p.k2,
            k1: p.k1,
            omega: p.omega,
        }
    }

    /// Effective voltage (eq. 14) at full supply, V: the supply less the wider dead-zone edge.
    pub fn full_effective_v(&self) -> f64 {
        let act = &self.config.actuator;
        act.supply_v - act.dead_zone_high_v.max(-act.dead_zone_low_v)
    }

    /// What a leg can do at full supply voltage: the mean steady speed (k1 + k2/a)·U_E and
    /// the acceleration from rest k2·U_E (eq. 9 with eq. 14's effective voltage U_E).
    pub fn full_voltage_limits(&self) -> LegLimits {
        let m = self.model();
        let u = self.full_effective_v();
        LegLimits {
            max_speed: (m.k1 + m.k2 / m.a) * u,
            max_acceleration: m.k2 * u,
        }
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

    /// The `designed` controller: pole placement on [`Setup::model`] at
    /// [`DESIGNED_POLES`], a planned move peaking at [`DESIGNED_PEAK_SHARE`] of the
    /// full-voltage leg speed and acceleration.
    pub fn designed(&self) -> Result<Controller, ScenarioError> {
        let model = self.model();
        let gains = place_poles(&model, &DESIGNED_POLES)?;
        let limits = self.full_voltage_limits();
        let limits = LegLimits {
            max_speed: DESIGNED_PEAK_SHARE * limits.max_speed,
            max_acceleration: DESIGNED_PEAK_SHARE * limits.max_acceleration,
        };
        Ok(Controller::Designed { gains, limits })
    }

    /// The trajectory and run options of `controller` on `scenario`, lasting `duration_s`.
    pub fn plan(
        &self,
        scenario: Scenario,
        controller: &Controller,
        duration_s: f64,
    ) -> Result<(Box<dyn Trajectory>, RunOptions), ScenarioError> {
        let geometry = self.config.geometry()?;
        let home = geometry.home_pose();
        let to = scenario.target(&home);
        match controller {
            Controller::PaperFit { gains } => Ok((
                Box::new(Step::new(home, to, 0.0)?),
                RunOptions {
                    duration_s,
                    homed: false,
                    gains: *gains,
                    feed_forward: None,
                },
            )),
            Controller::Designed { gains, limits } => {
                let ik = |p: &Pose| {
                    geometry
                        .strokes(p)
                        .map(|s| s.map(|v| v + geometry.retracted_length_mm()))
                };
                let planned = PlannedMove::plan(home, to, 0.0, *limits, &ik)?;
                Ok((
                    Box::new(planned),
                    RunOptions {
                        duration_s,
                        homed: false,
                        gains: *gains,
                        feed_forward: Some(self.model().feed_forward()?),
                    },
                ))
            }
        }
    }
}

/// The runner's clock in virtual time: reads the bus's [`VirtualTime`], and sleeping moves it.
#[derive(Debug, Clone)]
pub struct VirtualClock {
    time: VirtualTime,
}

impl VirtualClock {
    /// A clock reading (and advancing) `time`.
    pub fn new(time: VirtualTime) -> Self {
        Self { time }
    }
}

impl Clock for VirtualClock {
    fn now(&self) -> Duration {
        self.time.now()
    }

    fn sleep_until(&mut self, deadline: Duration) {
        self.time.advance_to(deadline);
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
    let (trajectory, options) = setup.plan(scenario, controller, duration_s)?;
    run_virtual_with(
        setup,
        scenario,
        controller.kind(),
        trajectory.as_ref(),
        &options,
    )
}

/// Runs `trajectory` with `options` on the in-memory bus in virtual time, labelled as
/// `scenario` and `controller` (e.g. a planned move replayed from the CSV the CLI gets).
pub fn run_virtual_with(
    setup: &Setup,
    scenario: Scenario,
    controller: ControllerKind,
    trajectory: &dyn Trajectory,
    options: &RunOptions,
) -> Result<ScenarioRun, ScenarioError> {
    let started = Instant::now();
    let emulator = Emulator::new(&setup.emulator, Wiring::SharedBus, Faults::none())?;
    let time = VirtualTime::new();
    let link = &setup.config.link;
    let reply_timeout = Duration::from_millis(link.timeout_ms);
    let transport = SimBus::new(emulator, time.clone(), link.baud).with_read_timeout(reply_timeout);
    let client = ClientBuilder::new()
        .timeout(reply_timeout)
        .retries(link.retries)
        .build(transport);
    let mut bus = ClientBus::new(client, &setup.config).map_err(RunError::from)?;
    let mut clock = VirtualClock::new(time);
    let mut telemetry = TelemetryWriter::new(Vec::new())?;
    let never = AtomicBool::new(false);
    let report = run(
        &setup.config,
        &mut bus,
        &mut clock,
        trajectory,
        options,
        &mut telemetry,
        &never,
    )?;
    if let platform_ctl::Outcome::Stopped(reason) = &report.outcome {
        return Err(ScenarioError::Stopped {
            scenario,
            controller,
            reason: reason.to_string(),
        });
    }
    let telemetry_csv = telemetry.into_inner()?;
    let rows = read_all(telemetry_csv.as_slice())?;
    Ok(ScenarioRun {
        scenario,
        controller,
        telemetry_csv,
        rows,
        report,
        wall: started.elapsed(),
    })
}
