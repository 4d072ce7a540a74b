//! The paper's two experiments (a 50 mm step in z and in y from the home pose, at rest, 10 s)
//! and the controllers the bench compares on them.

use std::fmt;

use platform_ctl::control::designed::DesignedController;
use platform_ctl::control::Gains;
use platform_ctl::{ControllerChoice, Pose};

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
