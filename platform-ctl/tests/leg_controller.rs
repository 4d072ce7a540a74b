//! Eq. 17 on every leg following what platform-ctl's motion module plans: a planned move with
//! feed-forward, and a raw step that saturates.

use platform_ctl::control::design::{place_poles, ClosedLoopPoles};
use platform_ctl::control::{
    DeadZoneCompensation, FeedForward, LegController, LegControllerConfig, LegSetpoint,
};
use platform_ctl::motion::{LegLimits, PlannedMove, Step, Trajectory};
use platform_ctl::pose::Pose;
use platform_model::{ActuatorModel, PerLeg, LEGS};

const DT: f64 = 0.01;

/// Eq. 17 on every leg with the shipped config's settings: gains placing a triple pole at
/// 8 rad/s on the paper's model, its dead-zone compensation, and its feed-forward if `with_ff`.
fn controller(with_ff: bool) -> LegController {
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");
    let c = platform_ctl::Config::load(shipped).expect("shipped config");
    let model = ActuatorModel::paper();
    LegController::new(LegControllerConfig {
        gains: place_poles(&model, &ClosedLoopPoles::Triple { p: 8.0 }).expect("realisable"),
        derivative_filter_s: c.control.derivative_filter_s,
        integral_limit_v: c.control.integral_limit_v,
        supply_v: c.actuator.supply_v,
        dead_zone: Some(DeadZoneCompensation::paper()),
        feed_forward: with_ff.then(|| FeedForward::of(&model).expect("valid model")),
    })
    .expect("valid")
}

/// Test double for one leg: the dominant plant k2/(s(s+a)) from effective voltage to
/// length, discretised exactly under a zero-order hold, behind the dead zone of eq. 14.
#[derive(Debug, Clone, Copy)]
struct TestLeg {
    length: f64,
    velocity: f64,
}

impl TestLeg {
    fn step(&mut self, applied_v: f64, dt: f64) {
        let ActuatorModel { a, k2, .. } = ActuatorModel::paper();
        let u = DeadZoneCompensation::paper().effective(applied_v);
        let decay = (-a * dt).exp();
        let steady = k2 * u / a;
        self.length += self.velocity * (1.0 - decay) / a + steady * (dt - (1.0 - decay) / a);
        self.velocity = decay * self.velocity + steady * (1.0 - decay);
    }
}

/// Test IK: every leg is as long as the plate is high.
fn all_legs_at_height(pose: &Pose) -> Result<PerLeg, std::fmt::Error> {
    Ok([pose.z; LEGS])
}

struct Run {
    times: Vec<f64>,
    lengths: Vec<f64>,
    integrals: Vec<f64>,
    saturated: Vec<bool>,
}

fn run(controller: &mut LegController, trajectory: &dyn Trajectory, seconds: f64) -> Run {
    let mut legs = [TestLeg {
        length: 350.0,
        velocity: 0.0,
    }; LEGS];
    let cycles = (seconds / DT).round() as usize;
    let mut out = Run {
        times: Vec::new(),
        lengths: Vec::new(),
        integrals: Vec::new(),
        saturated: Vec::new(),
    };
    for k in 0..cycles {
        let t = k as f64 * DT;
        let target = all_legs_at_height(&trajectory.pose_at(t)).expect("total");
        let motion = trajectory.leg_motion_at(t);
        let setpoint = LegSetpoint {
            length: target,
            velocity: motion.map(|m| m.velocity),
            acceleration: motion.map(|m| m.acceleration),
        };
        let measured = legs.map(|l| l.length);
        let command = controller.update(&setpoint, &measured, DT).expect("finite");
        for (leg, v) in legs.iter_mut().zip(command.applied_v) {
            leg.step(v, DT);
        }
        out.times.push(t + DT);
        out.lengths.push(legs[0].length);
        out.integrals
            .push(controller.pid(0).expect("leg 1").integral_v());
        out.saturated.push(command.saturated[0]);
    }
    out
}

/// Time after which `lengths` stays within `band` of `target`, or `None`.
fn settled_after(run: &Run, target: f64, band: f64) -> Option<f64> {
    match run.lengths.iter().rposition(|l| (l - target).abs() > band) {
        None => Some(0.0),
        Some(k) if k + 1 < run.lengths.len() => Some(run.times[k]),
        Some(_) => None,
    }
}

#[test]
fn designed_gains_with_feed_forward_track_a_planned_50_mm_move_to_within_2_percent() {
    let mut controller = controller(true);
    let limits = LegLimits {
        max_speed: 40.0,
        max_acceleration: 200.0,
    };
    let from = Pose::new(0.0, 0.0, 350.0, 0.0, 0.0, 0.0);
    let to = Pose::new(0.0, 0.0, 400.0, 0.0, 0.0, 0.0);
    let plan = PlannedMove::plan(from, to, 0.5, limits, &all_legs_at_height).expect("plan");
    let run = run(&mut controller, &plan, plan.duration() + 3.0);
    let settled = settled_after(&run, 400.0, 1.0).expect("settles within 2 % of 50 mm");
    assert!(
        settled < plan.duration() + 1.0,
        "settled {settled} s, move ends {} s",
        plan.duration()
    );
    let peak = run.lengths.iter().copied().fold(f64::MIN, f64::max);
    assert!(peak < 401.0, "overshoot beyond the band: {peak}");
    // Feed-forward carries the move: the tracking error stays small all along.
    let worst = run
        .times
        .iter()
        .zip(&run.lengths)
        .map(|(&t, &l)| (plan.leg_lengths_at(t - DT)[0] - l).abs())
        .fold(0.0, f64::max);
    assert!(worst < 2.0, "worst tracking error {worst} mm");
    assert!(
        run.saturated.iter().all(|s| !s),
        "a planned move needs no saturation"
    );
}

#[test]
fn a_raw_50_mm_step_saturates_without_winding_up_the_integral_and_still_settles() {
    let mut controller = controller(false);
    let from = Pose::new(0.0, 0.0, 350.0, 0.0, 0.0, 0.0);
    let to = Pose::new(0.0, 0.0, 400.0, 0.0, 0.0, 0.0);
    let step = Step::new(from, to, 0.0).expect("valid");
    let run = run(&mut controller, &step, 6.0);
    assert!(run.saturated[0], "50 mm × kp is far beyond the supply");
    // While saturated high, the integral never grows.
    for k in 1..run.integrals.len() {
        if run.saturated[k] {
            assert!(
                run.integrals[k] <= run.integrals[k - 1] + 1e-12,
                "integral grew while saturated at cycle {k}"
            );
        }
    }
    // Leaving saturation, the integral holds nothing from the saturated phase (without
    // conditional integration it would sit at its 3 V clamp and overshoot by several mm).
    let last_saturated = run
        .saturated
        .iter()
        .rposition(|&s| s)
        .expect("saturated once");
    assert!(
        run.integrals[last_saturated].abs() < 0.1,
        "integral wound up to {} V",
        run.integrals[last_saturated]
    );
    let peak = run.lengths.iter().copied().fold(f64::MIN, f64::max);
    assert!(peak < 401.0, "overshoot beyond the 2 % band: {peak}");
    let settled = settled_after(&run, 400.0, 1.0).expect("settles within 2 %");
    assert!(settled < 2.0, "settled after {settled} s");
}
