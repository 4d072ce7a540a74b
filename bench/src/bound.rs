//! The physical bound of a move: the fastest any controller could make it, from the plant run
//! open loop at full supply voltage (eqs. 9, 14-16) on the leg that has the farthest to go.

use std::time::Duration;

use plant_emulator::{LegId, Plant, PlantError};
use thiserror::Error;

use crate::scenario::{Scenario, ScenarioError, Setup};

/// Longest the open-loop plant is run looking for the bound, s: far beyond any stroke.
pub const BOUND_HORIZON_S: f64 = 30.0;

/// The fastest a move can be made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// Experiment.
    pub scenario: Scenario,
    /// Leg (1-based) with the largest length change.
    pub leg: usize,
    /// Its length change, mm.
    pub change_mm: f64,
    /// Time to cover it at ± supply from rest, s.
    pub time_s: f64,
    /// The voltage applied, V.
    pub voltage_v: f64,
}

/// Why the bound could not be computed.
#[derive(Debug, Error)]
pub enum BoundError {
    /// The config or the kinematics failed.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The plant refused a step.
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    /// The plant could not be built.
    #[error("plant config: {0}")]
    Config(#[from] plant_emulator::ConfigError),
    /// The leg never covered the distance (an end stop or too weak a supply).
    #[error(
        "leg {leg} did not cover {change_mm:.3} mm within {BOUND_HORIZON_S} s at full voltage"
    )]
    Unreached {
        /// Leg (1-based).
        leg: usize,
        /// Length change asked for, mm.
        change_mm: f64,
    },
}

/// The physical bound of `scenario` on `setup`'s plant.
pub fn physical_bound(setup: &Setup, scenario: Scenario) -> Result<Bound, BoundError> {
    let geometry = setup.config.geometry().map_err(ScenarioError::from)?;
    let home = geometry.home_pose();
    let from = setup.leg_lengths(&home)?;
    let to = setup.leg_lengths(&scenario.target(&home))?;
    let (index, change_mm) = (0..from.len())
        .map(|i| (i, to[i] - from[i]))
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .ok_or(BoundError::Unreached {
            leg: 0,
            change_mm: 0.0,
        })?;
    let leg_number = index + 1;
    let leg = LegId::new(u8::try_from(leg_number).map_err(|_| BoundError::Unreached {
        leg: leg_number,
        change_mm,
    })?)?;
    let mut plant = Plant::new(&setup.emulator.plant)?;
    let voltage_v = setup.config.actuator.supply_v.copysign(change_mm);
    plant.set_voltage(leg, voltage_v)?;
    let start = plant.stroke_mm(leg);
    let step = plant.substep();
    let horizon = Duration::from_secs_f64(BOUND_HORIZON_S);
    while plant.now() < horizon {
        let before = plant.stroke_mm(leg) - start;
        let t_before = plant.now();
        plant.advance(step);
        let after = plant.stroke_mm(leg) - start;
        if after.abs() >= change_mm.abs() {
            // Interpolate inside the last sub-step so the bound does not depend on its size.
            let f = (change_mm.abs() - before.abs()) / (after.abs() - before.abs());
            let time_s = t_before.as_secs_f64() + f * step.as_secs_f64();
            return Ok(Bound {
                scenario,
                leg: leg_number,
                change_mm,
                time_s,
                voltage_v,
            });
        }
    }
    Err(BoundError::Unreached {
        leg: leg_number,
        change_mm,
    })
}
