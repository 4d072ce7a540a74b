//! What a simulated run starts from: the platform config and the emulator's view of it, the
//! controllers and plans it offers, and why a run could not be made.

use std::path::{Path, PathBuf};

use plant_emulator::EmulatorConfig;
use platform_ctl::control::designed::{full_voltage_limits, DesignedController};
use platform_ctl::motion::TrajectoryError;
use platform_ctl::run::telemetry::TelemetryError;
use platform_ctl::{
    plan, plan_trajectory, Config, ControllerChoice, LegLimits, Motion, PlanError, Pose, RunError,
    RunOptions, RunRequest, Trajectory, LEGS,
};
use platform_model::ActuatorModel;
use thiserror::Error;

use crate::scenario::{
    Controller, ControllerKind, Scenario, TrackingController, PAPER_FIT_GAINS, STEP_MM,
};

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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The repository's config, as the crate's tests run it.
    pub(crate) fn shipped() -> Setup {
        Setup::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/platform.toml"
        )))
        .unwrap()
    }
}
