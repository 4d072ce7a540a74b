//! Bench for the Stewart platform: the paper's experiments in virtual time and against the real
//! binaries, identification of the actuator model from step records, reports.

pub mod bound;
pub mod fit;
pub mod identify;
pub mod loop_rate;
pub mod record;
pub mod scenario;
