//! The brake planner: from a moving leg's state, the command for the next period that brakes
//! as late as still stops the leg on its target, should the next cycle come on time or late.

use platform_model::bisect;
use platform_model::duty_ramp::Ramp;

use super::predictor::{Held, LegState, Predictor};

/// What the planner knows of one leg this cycle.
#[derive(Debug, Clone, Copy)]
pub(super) struct BrakeProblem<'a> {
    /// The plant as predicted (the leg's estimate, its damping shared out).
    pub(super) predictor: &'a Predictor,
    /// The leg at its read.
    pub(super) state: LegState,
    /// The command in force from the read until this cycle's lands.
    pub(super) lag: Held,
    /// +1 or −1: the move's direction.
    pub(super) direction: f64,
    /// Where the move ends, mm.
    pub(super) target: f64,
    /// Supply voltage, V.
    pub(super) supply_v: f64,
    /// Nominal control period, s.
    pub(super) period_s: f64,
    /// How long past its period a command may stand if the next cycle is late, s.
    pub(super) reserve_s: f64,
    /// Share of the full reverse the planned brake ramps toward.
    pub(super) brake_share: f64,
    /// Bisection steps on the braking level.
    pub(super) iterations: u32,
}

/// A driving leg's next command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum DriveCommand {
    /// Full drive on: braking can still wait a period.
    Drive(Ramp),
    /// The first braking command: braking must start now.
    Brake(Ramp),
}

/// The command for a driving leg: full drive (the board's ramp up to the supply, held) while
/// one more period of it and then the brake stops the leg short of the target, else the brake.
pub(super) fn drive(problem: &BrakeProblem<'_>) -> DriveCommand {
    let full = problem.full();
    if problem.past(problem.plan(full)) || problem.past(problem.late_plan(full)) {
        DriveCommand::Brake(problem.toward(problem.latest(full)))
    } else {
        DriveCommand::Drive(problem.toward(full))
    }
}

/// The command for a braking leg: the latest braking that stops it on the target. Braking
/// never drives the leg harder than the board does now: the level may only fall toward the
/// reverse or ease back to the dead zone.
pub(super) fn brake(problem: &BrakeProblem<'_>) -> Ramp {
    problem.toward(problem.latest(problem.release_edge()))
}

impl BrakeProblem<'_> {
    /// The full supply voltage in the move's direction, V.
    fn full(&self) -> f64 {
        self.supply_v * self.direction
    }

    /// The board's level where this cycle's command lands, V.
    fn landing(&self) -> f64 {
        self.lag
            .command
            .level_after(self.state.level, self.lag.span_s)
    }

    /// How far the board's ramp moves the level in one period, V.
    fn reach(&self) -> f64 {
        self.predictor.default_ramp(0.0).rate * self.period_s
    }

    /// The deepest braking level the board can reach by the next landing, V.
    fn deepest(&self) -> f64 {
        self.landing() - self.reach() * self.direction
    }

    /// The level reached by the next landing when the brake eases off toward the dead zone
    /// (or the landing level, once the drive is at or below 0 V), V.
    fn release_edge(&self) -> f64 {
        let (landing, reach) = (self.landing(), self.reach());
        if self.direction > 0.0 {
            landing.max(0.0).min(landing + reach)
        } else {
            landing.min(0.0).max(landing - reach)
        }
    }

    /// The command that brings the board to `end` at the next landing. A level past the
    /// landing one in the braking direction is a ramp toward the full reverse (cmd 54 at a rate
    /// of its own, cmd 34 at the board's): a next cycle that comes late finds the leg braking
    /// harder, never driven on. Any other level is ramped to and held.
    fn toward(&self, end: f64) -> Ramp {
        let full_rate = self.predictor.default_ramp(0.0).rate;
        let brake_by = (self.landing() - end) * self.direction;
        if brake_by > 0.0 {
            Ramp {
                goal: -self.full(),
                rate: (brake_by / self.period_s).min(full_rate),
            }
        } else {
            Ramp {
                goal: end,
                rate: full_rate,
            }
        }
    }

    /// Where the leg rests when `first` stands for `held_s` and then `brake` runs until its
    /// release.
    fn rest(&self, first: Ramp, held_s: f64, brake: Ramp) -> f64 {
        let held = Held {
            command: first,
            span_s: held_s,
        };
        let start = self.predictor.state_after(self.state, self.lag, held);
        self.predictor.braked_stop(start, self.direction, brake)
    }

    /// Where the leg rests after this period toward `end`, then braking at the planned share.
    fn plan(&self, end: f64) -> f64 {
        let planned_brake = self.predictor.default_ramp(-self.brake_share * self.full());
        self.rest(self.toward(end), self.period_s, planned_brake)
    }

    /// The same with the next cycle late by the reserve, then braking with all the reverse
    /// there is.
    fn late_plan(&self, end: f64) -> f64 {
        let all_brake = self.predictor.default_ramp(-self.full());
        self.rest(self.toward(end), self.period_s + self.reserve_s, all_brake)
    }

    /// Whether a leg resting `at` is past the target.
    fn past(&self, at: f64) -> bool {
        (at - self.target) * self.direction >= 0.0
    }

    /// The level for the next landing, between the deepest brake and `hi`, after which the
    /// planned brake lands on the target and a late next cycle stops short of it: the latest
    /// the brake can wait.
    fn latest(&self, hi: f64) -> f64 {
        let deepest = self.deepest();
        let (lo, hi) = if self.direction > 0.0 {
            (deepest, hi)
        } else {
            (hi, deepest)
        };
        let on_time = solve_increasing(lo, hi, self.target, self.iterations, |end| self.plan(end));
        let late = solve_increasing(lo, hi, self.target, self.iterations, |end| {
            self.late_plan(end)
        });
        if self.direction > 0.0 {
            on_time.min(late)
        } else {
            on_time.max(late)
        }
    }
}

/// The `u` in `[lo, hi]` at which `rest(u)`, growing with `u`, reaches `target` (bisection in
/// `iterations` steps; an end of the range when it is not reached inside it).
fn solve_increasing(
    lo: f64,
    hi: f64,
    target: f64,
    iterations: u32,
    rest: impl Fn(f64) -> f64,
) -> f64 {
    bisect(lo, hi, iterations, |mid| rest(mid) < target).mid()
}

#[cfg(test)]
mod tests {
    use platform_model::duty_ramp::board_rate;
    use platform_model::{ActuatorModel, DeadZone};

    use super::*;
    use crate::near_limit::NearLimitTuning;

    /// The board's default ramp at the factory duty acceleration, 12 V: 240 V/s.
    fn full_rate() -> f64 {
        board_rate(655_360, 12.0)
    }

    fn predictor() -> Predictor {
        Predictor::new(
            ActuatorModel::paper(),
            DeadZone::PAPER,
            full_rate(),
            &NearLimitTuning::DEFAULT,
        )
    }

    /// A leg at 0 mm moving at `v` with the board at `level`, `target` mm away in `direction`.
    fn problem(
        predictor: &Predictor,
        (level, v): (f64, f64),
        target: f64,
        direction: f64,
        reserve_s: f64,
    ) -> BrakeProblem<'_> {
        BrakeProblem {
            predictor,
            state: LegState { x: 0.0, v, level },
            lag: Held {
                command: predictor.default_ramp(level),
                span_s: 0.0,
            },
            direction,
            target,
            supply_v: 12.0,
            period_s: 0.01,
            reserve_s,
            brake_share: 0.8,
            iterations: 16,
        }
    }

    /// Full speed at 12 V (eq. 9's first-order part through eq. 14), mm/s.
    const FULL_SPEED: f64 = 74.75 / 12.79 * (12.0 - 1.9353);

    /// The largest of 0.1 mm steps out to 40 mm at which a full-speed leg must start braking.
    fn brake_distance(reserve_s: f64) -> f64 {
        let p = predictor();
        (1..=400)
            .rev()
            .map(|k| f64::from(k) * 0.1)
            .find(|&d| {
                let leg = problem(&p, (12.0, FULL_SPEED), d, 1.0, reserve_s);
                matches!(drive(&leg), DriveCommand::Brake(_))
            })
            .expect("brakes short of 40 mm")
    }

    #[test]
    fn far_from_its_target_a_driving_leg_drives_on_at_the_full_supply_either_way() {
        let p = predictor();
        for direction in [1.0, -1.0] {
            let leg = problem(
                &p,
                (12.0 * direction, FULL_SPEED * direction),
                40.0 * direction,
                direction,
                0.01,
            );
            assert_eq!(
                drive(&leg),
                DriveCommand::Drive(Ramp {
                    goal: 12.0 * direction,
                    rate: full_rate()
                })
            );
        }
    }

    #[test]
    fn the_first_brake_ramps_toward_the_full_reverse_no_faster_than_the_board() {
        let p = predictor();
        let d = brake_distance(0.01);
        let leg = problem(&p, (12.0, FULL_SPEED), d, 1.0, 0.01);
        let DriveCommand::Brake(ramp) = drive(&leg) else {
            panic!("brakes at {d} mm");
        };
        assert_eq!(ramp.goal, -12.0);
        assert!(ramp.rate > 0.0 && ramp.rate <= full_rate(), "{ramp:?}");
        // A full-speed leg stops within a few mm (about 3 at the board's ramp).
        assert!((1.0..10.0).contains(&d), "brakes at {d} mm");
    }

    #[test]
    fn a_longer_reserve_for_a_late_cycle_starts_braking_further_out() {
        // A next cycle 0.1 s late leaves the drive on 0.1 s longer, about 5.8 mm at full speed:
        // the brake must start at least half that further out than with no reserve.
        let (none, late) = (brake_distance(0.0), brake_distance(0.1));
        assert!(late - none > 0.5 * 0.1 * FULL_SPEED, "{none} mm, {late} mm");
    }

    #[test]
    fn a_brake_that_would_stop_short_eases_off_by_at_most_one_period_of_ramp() {
        // At full reverse, slow and 5 mm short of the target: the brake eases toward the dead
        // zone, by no more than the board ramps in a period (2.4 V), either way.
        let p = predictor();
        for direction in [1.0, -1.0] {
            let leg = problem(
                &p,
                (-12.0 * direction, 10.0 * direction),
                5.0 * direction,
                direction,
                0.01,
            );
            let ramp = brake(&leg);
            assert_eq!(ramp.rate, full_rate());
            let eased = (ramp.goal + 12.0 * direction) * direction;
            assert!(
                eased > 0.0 && eased <= full_rate() * 0.01 + 1e-9,
                "{direction}: {ramp:?}"
            );
        }
    }
}
