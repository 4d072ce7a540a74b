//! Bench for the Stewart platform: the paper's experiments in virtual time and against the real
//! binaries, identification of the actuator model from step records, reports.

pub mod bandwidth;
pub mod fit;
pub mod follow;
pub mod host;
pub mod identify;
pub mod mismatch;
pub mod paper;
pub mod record;
pub mod report;
pub mod robustness;
pub mod stats;
pub mod study;
// `crate::hil` is where the plant-mismatch study finds the HIL runner.
pub(crate) use host::hil;
