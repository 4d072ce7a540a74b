//! Bench for the Stewart platform: identification of the actuator model from step records.

pub mod identify;
