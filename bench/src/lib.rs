//! Bench for the Stewart platform: the paper's experiments in virtual time and against the real
//! binaries, identification of the actuator model from step records, reports.

pub mod bandwidth;
pub mod busy;
pub mod dashboard_load;
pub mod fit;
pub mod follow;
pub mod hil;
pub mod identify;
pub mod loop_rate;
pub mod mismatch;
pub mod paper;
pub mod record;
pub mod report;
pub mod robustness;
pub mod soak;
pub mod tty_workers;
pub mod virtual_speed;
