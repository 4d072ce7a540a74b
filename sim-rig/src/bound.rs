//! The physical limit of a move: the fastest any controller could make each leg's length
//! change on the plant actually present (eqs. 9, 14-16 with that plant's constants), driven
//! bang-bang at the full supply voltage with braking, through the board's duty ramp.

use plant_emulator::controller::CONTROL_TICK;
use plant_emulator::{LegId, Plant, PlantError, DUTY_FULL_SCALE};
use platform_ctl::run::metrics::DEFAULT_BAND_FRACTION;
use platform_ctl::LEGS;
use platform_model::duty_ramp::tick as ramp;
use thiserror::Error;

use crate::scenario::Scenario;
use crate::setup::{ScenarioError, Setup};

/// Longest the plant is run looking for the limit, s: far beyond any stroke.
pub const BOUND_HORIZON_S: f64 = 30.0;
/// Bisection steps on the switch time: 2⁻⁴⁰ of the horizon, far below a sub-step.
const SWITCH_ITERATIONS: u32 = 40;

/// The fastest one leg can make its change.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegBound {
    /// Leg (1-based).
    pub leg: usize,
    /// Its length change, mm.
    pub change_mm: f64,
    /// Time at which it enters the 2 % band of the change and stays, s (0 for no change).
    pub time_s: f64,
    /// Time the drive switches from full forward to full reverse, s.
    pub switch_s: f64,
    /// The voltage driven first, V (the reverse is its negative).
    pub voltage_v: f64,
}

/// The fastest a move can be made, leg by leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// Experiment.
    pub scenario: Scenario,
    /// Every leg's limit, leg 1 first.
    pub legs: [LegBound; LEGS],
    /// The duty acceleration the board ramps at, duty counts per second.
    pub duty_accel: u32,
}

impl Bound {
    /// The leg with the largest length change (the one that limits the move).
    pub fn farthest(&self) -> &LegBound {
        self.legs
            .iter()
            .max_by(|a, b| a.change_mm.abs().total_cmp(&b.change_mm.abs()))
            .unwrap_or(&self.legs[0])
    }
}

/// Why the limit could not be computed.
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

/// One bang-bang run: full drive toward the change until `switch_s`, then full reverse until
/// the leg stops; where it stopped (mm from the start, signed) and its path (s, mm).
fn bang_bang(
    plant: &mut Plant,
    leg: LegId,
    direction: f64,
    duty_accel: u32,
    switch_s: f64,
) -> Result<(f64, Vec<(f64, f64)>), BoundError> {
    let start = plant.stroke_mm(leg);
    let t0 = plant.now();
    let full = f64::from(DUTY_FULL_SCALE);
    let tick = CONTROL_TICK.as_secs_f64();
    let mut level = 0.0;
    let mut path = vec![(0.0, 0.0)];
    loop {
        let t = plant.now().saturating_sub(t0).as_secs_f64();
        if t > BOUND_HORIZON_S {
            return Ok((plant.stroke_mm(leg) - start, path));
        }
        let reversing = t >= switch_s;
        let goal = if reversing { -full } else { full } * direction;
        // The board's duty ramp (cmds 32-34 at the default duty acceleration, cmds 68/69):
        // the level moves on 1 ms ticks and the motor gets it rounded.
        level = ramp(level, goal, duty_accel, tick);
        plant.set_duty(leg, level.round() as i16);
        plant.advance(CONTROL_TICK);
        let moved = plant.stroke_mm(leg) - start;
        path.push((t + tick, moved));
        if reversing && plant.velocity_mm_s(leg) * direction <= 0.0 {
            return Ok((moved, path));
        }
    }
}

/// The limit of one leg's `change_mm` on `plant`'s constants, with the board ramping duty at
/// `duty_accel` counts/s: the switch time is bisected so the leg comes to rest exactly at the
/// change, and the limit is when it enters the 2 % band (the band the settling time uses).
pub fn leg_limit(
    plant: &plant_emulator::Config,
    duty_accel: u32,
    leg_number: usize,
    change_mm: f64,
) -> Result<LegBound, BoundError> {
    let supply_v = plant.actuator.supply_v;
    if change_mm == 0.0 {
        return Ok(LegBound {
            leg: leg_number,
            ..LegBound::default()
        });
    }
    let leg = LegId::new(1)?;
    let direction = change_mm.signum();
    let unreached = BoundError::Unreached {
        leg: leg_number,
        change_mm,
    };
    let run = |switch_s: f64| -> Result<(f64, Vec<(f64, f64)>), BoundError> {
        let mut fresh = Plant::new(plant)?;
        bang_bang(&mut fresh, leg, direction, duty_accel, switch_s)
    };
    let (far, _) = run(BOUND_HORIZON_S)?;
    if far.abs() < change_mm.abs() {
        return Err(unreached);
    }
    let switch = platform_model::try_bisect(0.0, BOUND_HORIZON_S, SWITCH_ITERATIONS, |s| {
        Ok::<_, BoundError>(run(s)?.0.abs() < change_mm.abs())
    })?;
    let hi = switch.hi;
    let (_, path) = run(hi)?;
    let edge = change_mm.abs() * (1.0 - DEFAULT_BAND_FRACTION);
    let entered = path
        .windows(2)
        .find(|w| w[1].1.abs() >= edge)
        .ok_or(unreached)?;
    let [(t_a, x_a), (t_b, x_b)] = [entered[0], entered[1]];
    // Interpolate inside the last tick so the limit does not depend on its size.
    let f = (edge - x_a.abs()) / (x_b.abs() - x_a.abs()).max(f64::MIN_POSITIVE);
    Ok(LegBound {
        leg: leg_number,
        change_mm,
        time_s: t_a + f * (t_b - t_a),
        switch_s: hi,
        voltage_v: supply_v * direction,
    })
}

/// The limit of `scenario` on `setup`'s emulated plant (the plant actually present, which may
/// differ from the config's model), at the duty acceleration platform-ctl sets on the boards.
pub fn physical_bound(setup: &Setup, scenario: Scenario) -> Result<Bound, BoundError> {
    let geometry = setup.config.geometry().map_err(ScenarioError::from)?;
    let home = geometry.home_pose();
    let from = setup.leg_lengths(&home)?;
    let to = setup.leg_lengths(&scenario.target(&home))?;
    let duty_accel = setup.config.control.duty_accel;
    let mut legs = [LegBound::default(); LEGS];
    for (i, slot) in legs.iter_mut().enumerate() {
        *slot = leg_limit(&setup.emulator.plant, duty_accel, i + 1, to[i] - from[i])?;
    }
    Ok(Bound {
        scenario,
        legs,
        duty_accel,
    })
}

/// Settling time over the limit of the same leg's change, or `None` if it never settled.
pub fn limit_ratio(settling_s: Option<f64>, bound: &LegBound) -> Option<f64> {
    settling_s
        .filter(|_| bound.time_s > 0.0)
        .map(|s| s / bound.time_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::setup::tests::shipped as setup;

    #[test]
    fn the_limit_comes_to_rest_at_the_change_and_beats_running_through_it_at_full_speed() {
        let s = setup();
        let b = leg_limit(&s.emulator.plant, s.config.control.duty_accel, 1, 44.78).unwrap();
        // Running through at full voltage with no braking covers 98 % of 44.78 mm later than
        // a braked move enters the band only if braking cost nothing: it must cost something.
        let mut plant = Plant::new(&s.emulator.plant).unwrap();
        let (_, path) = bang_bang(
            &mut plant,
            LegId::new(1).unwrap(),
            1.0,
            s.config.control.duty_accel,
            BOUND_HORIZON_S,
        )
        .unwrap();
        let through = path.iter().find(|p| p.1 >= 0.98 * 44.78).unwrap().0;
        assert!(b.time_s >= through - 1e-3, "{b:?} vs {through}");
        assert!(b.switch_s < b.time_s, "{b:?}");
        // About 0.8-0.9 s on the paper's plant (62 mm/s top speed less the dead zone).
        assert!((0.75..0.95).contains(&b.time_s), "{b:?}");
        let mut rested = Plant::new(&s.emulator.plant).unwrap();
        let (stop, _) = bang_bang(
            &mut rested,
            LegId::new(1).unwrap(),
            1.0,
            s.config.control.duty_accel,
            b.switch_s,
        )
        .unwrap();
        // The reversal happens on a board tick: within one tick's travel (1 ms at ~60 mm/s).
        assert!((stop - 44.78).abs() < 0.07, "{stop}");
    }

    #[test]
    fn a_slower_duty_ramp_and_a_weaker_motor_lengthen_the_limit() {
        let s = setup();
        let accel = s.config.control.duty_accel;
        let base = leg_limit(&s.emulator.plant, accel, 1, 30.0).unwrap();
        let slow_ramp = leg_limit(&s.emulator.plant, accel / 4, 1, 30.0).unwrap();
        let mut weak = s.emulator.plant.clone();
        weak.plant.k2 *= 0.85;
        let weaker = leg_limit(&weak, accel, 1, 30.0).unwrap();
        assert!(
            slow_ramp.time_s > base.time_s + 0.02,
            "{slow_ramp:?} {base:?}"
        );
        assert!(weaker.time_s > base.time_s + 0.02, "{weaker:?} {base:?}");
    }

    #[test]
    fn reverse_moves_mirror_forward_ones_up_to_the_dead_zones_asymmetry() {
        let s = setup();
        let accel = s.config.control.duty_accel;
        let up = leg_limit(&s.emulator.plant, accel, 2, 20.0).unwrap();
        let down = leg_limit(&s.emulator.plant, accel, 2, -20.0).unwrap();
        assert_eq!(down.voltage_v, -12.0);
        // The reverse edge (−1.365 V) is narrower than the forward one (1.935 V).
        assert!(down.time_s < up.time_s, "{down:?} {up:?}");
        assert!((down.time_s / up.time_s) > 0.9);
    }

    #[test]
    fn the_dz_step_limit_is_the_same_for_all_six_legs() {
        let b = physical_bound(&setup(), Scenario::Dz).unwrap();
        let first = b.legs[0];
        for l in &b.legs {
            assert!((l.change_mm - first.change_mm).abs() < 1e-6);
            assert!((l.time_s - first.time_s).abs() < 1e-6);
        }
        assert_eq!(b.farthest().change_mm, first.change_mm);
        assert!(limit_ratio(Some(2.0 * first.time_s), &first).unwrap() > 1.99);
        assert_eq!(limit_ratio(None, &first), None);
    }
}
