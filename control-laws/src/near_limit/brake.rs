//! The brake planner: from a moving leg's state, the command for the next period that brakes
//! as late as still stops the leg on its target, should the next cycle come on time or late.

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
    pub(super) iterations: usize,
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
    mut lo: f64,
    mut hi: f64,
    target: f64,
    iterations: usize,
    rest: impl Fn(f64) -> f64,
) -> f64 {
    for _ in 0..iterations {
        let mid = 0.5 * (lo + hi);
        if rest(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}
