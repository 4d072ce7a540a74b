//! The simulated rig: the platform-ctl runner over the driver's client on plant-emulator's
//! in-memory bus, in virtual time, so a run is the same to the nanosecond for the same inputs.
//!
//! Build a [`Rig`] from a [`Setup`] (the platform config and the emulator's view of it), change
//! its link, host ([`LateWakeups`], [`WakeReplay`]) or plant ([`PlantMismatch`]), then
//! [`Rig::run`] a trajectory or [`Rig::run_scenario`] one of the paper's experiments.
//! [`bound`] is the physical limit of a move on the plant present.
//!
//! Map: [`setup`] (config, plans, errors), [`scenario`] (the experiments and controllers),
//! [`rig`] (the builder and its runs), [`host`] (link options and [`HostClock`]), [`mismatch`],
//! [`bound`].

pub mod bound;
pub mod host;
pub mod mismatch;
pub mod rig;
pub mod scenario;
pub mod setup;

pub use host::{HostClock, LateWakeups, LinkOptions, WakeReplay};
pub use mismatch::PlantMismatch;
pub use rig::{Rig, ScenarioRun, VirtualRun};
pub use scenario::{
    Controller, ControllerKind, Scenario, TrackingController, DURATION_S, PAPER_FIT_GAINS, STEP_MM,
};
pub use setup::{ScenarioError, ScenarioErrorKind, Setup};
