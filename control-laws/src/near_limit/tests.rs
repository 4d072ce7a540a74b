//! The servo on the emulator's board and leg: its duty channel (the ramps of cmds 32-34 and
//! 52-54 on 1 ms ticks) driving eq. 9 with both its modes, eq. 14 and the end stops.

use plant_emulator::controller::{Channel, CONTROL_TICK};
use plant_emulator::{LegId, Plant};

use super::*;
use crate::designed::DESIGNED_POLES;
use crate::{place_poles, DeadZoneCompensation, LegControllerConfig};

const DT: f64 = 0.01;
/// Ticks of the board in one control period.
const TICKS: usize = 10;
/// The board's default duty acceleration, counts/s (the config's).
const DUTY_ACCEL: u32 = 655_360;

fn params() -> NearLimitParams {
    NearLimitParams {
        model: ActuatorModel::paper(),
        dead_zone: DeadZone {
            low_v: -1.365,
            high_v: 1.9353,
        },
        supply_v: 12.0,
        duty_accel: DUTY_ACCEL,
        latency_s: 0.005,
        period_s: DT,
        late_reserve_s: 0.005,
    }
}

fn controller(params: NearLimitParams) -> NearLimitController {
    let hold = LegController::new(LegControllerConfig {
        gains: place_poles(&params.model, &DESIGNED_POLES).unwrap(),
        derivative_filter_s: 0.01,
        integral_limit_v: 3.0,
        supply_v: 12.0,
        dead_zone: Some(DeadZoneCompensation::paper()),
        feed_forward: None,
    })
    .unwrap();
    NearLimitController::new(params, hold).unwrap()
}

/// The emulator's plant (the repository's config) with a and k2 scaled by `a` and `k2`.
fn plant(a: f64, k2: f64) -> plant_emulator::Config {
    let mut config = plant_emulator::Config::default();
    config.plant.a *= a;
    config.plant.k2 *= k2;
    config
}

/// One emulated board channel on leg 1 of a plant, stepped as the emulator's devices step it.
struct Rig {
    plant: Plant,
    channel: Channel,
    leg: LegId,
}

impl Rig {
    fn new(config: &plant_emulator::Config) -> Self {
        let leg = LegId::new(1).unwrap();
        Self {
            plant: Plant::new(config).unwrap(),
            channel: Channel::new(leg),
            leg,
        }
    }

    /// Leg 1's stroke, mm.
    fn stroke(&self) -> f64 {
        self.plant.stroke_mm(self.leg)
    }

    /// The board takes leg 1's duty command.
    fn land(&mut self, cmd: &LegCommand) {
        let accel = cmd.duty_accel[0].unwrap_or(DUTY_ACCEL);
        self.channel.set_duty(cmd.duty[0], accel);
        self.plant.set_duty(self.leg, self.channel.duty);
    }

    /// One board tick: the plant runs to it, the channel ramps its duty.
    fn tick(&mut self) {
        self.plant.advance(CONTROL_TICK);
        let count = self.plant.encoder_count(self.leg);
        let speed = self.plant.velocity_counts_s(self.leg);
        self.channel.record(count);
        let duty = self.channel.tick(count, speed);
        self.plant.set_duty(self.leg, duty);
    }
}

/// What a [`run_leg`] run saw: per cycle the move so far at its read, the command and leg 1's
/// phase after it; per 1 ms tick the move so far and the voltage the board applies after it.
struct Trace {
    reads: Vec<(f64, LegCommand, Phase)>,
    steps: Vec<(f64, f64)>,
}

/// `cycles` periods of every leg `target` mm on from where it powers up, under `c`, on the
/// emulator's leg 1 of `truth`: each cycle reads the leg `read(cycle).0` ms into it and tells
/// `c` the read as the bus stamps it, `read(cycle).1` = (instant, span) ms; each command
/// lands 5 ms into its cycle. The controller sees strokes; the trace has them less the
/// power-up stroke.
fn run_leg(
    c: &mut NearLimitController,
    truth: &plant_emulator::Config,
    target: f64,
    cycles: usize,
    read: impl Fn(usize) -> (usize, (f64, f64)),
) -> Trace {
    let mut rig = Rig::new(truth);
    let start = rig.stroke();
    let mut trace = Trace {
        reads: Vec::new(),
        steps: Vec::new(),
    };
    for cycle in 0..cycles {
        let (read_ms, (at, span)) = read(cycle);
        for k in 0..TICKS {
            if k == read_ms {
                let x = rig.stroke();
                c.observe_reads(&[at * 1e-3; LEGS], &[span * 1e-3; LEGS]);
                let sp = LegSetpoint::lengths([start + target; LEGS]);
                let cmd = c.update(&sp, &[x; LEGS], DT).unwrap();
                trace.reads.push((x - start, cmd, c.phases()[0]));
            }
            if k == 5 {
                let (_, cmd, _) = trace.reads.last().expect("read before landing");
                rig.land(cmd);
            }
            rig.tick();
            trace
                .steps
                .push((rig.stroke() - start, rig.plant.applied_voltage(rig.leg)));
        }
    }
    trace
}

/// Every leg `target` mm on a plant of `truth`, read on time as the cycle starts; returns
/// each cycle's leg-1 move so far and the phases seen.
fn simulate(truth: &plant_emulator::Config, target: f64, cycles: usize) -> (Vec<f64>, Vec<Phase>) {
    let trace = run_leg(&mut controller(params()), truth, target, cycles, |_| {
        (0, (0.0, 0.0))
    });
    trace.reads.iter().map(|&(x, _, phase)| (x, phase)).unzip()
}

fn peak(path: impl Iterator<Item = f64>) -> f64 {
    path.fold(f64::MIN, f64::max)
}

#[test]
fn a_step_drives_brakes_and_holds_without_overshoot_on_the_model() {
    let (path, phases) = simulate(&plant(1.0, 1.0), 40.0, 150);
    assert_eq!(phases[0], Phase::Drive);
    assert!(phases.contains(&Phase::Brake));
    assert_eq!(*phases.last().unwrap(), Phase::Hold);
    let peak = peak(path.iter().copied());
    assert!(peak < 40.0 + 0.1, "overshoot: {peak}");
    assert!(
        (path.last().unwrap() - 40.0).abs() < 0.05,
        "{:?}",
        path.last()
    );
}

#[test]
fn a_short_move_brakes_on_a_ramp_of_its_own_and_never_drives_harder_once_braking() {
    // A 6.7 mm move (dy's short leg): the brake is a ramp toward the full reverse at the
    // rate the plan needs (cmds 52-54), released so the leg stops as the drive leaves the
    // dead zone.
    let target = 6.7;
    let trace = run_leg(
        &mut controller(params()),
        &plant(1.0, 1.0),
        target,
        60,
        |_| (0, (0.0, 0.0)),
    );
    let mut own_ramps = 0;
    let mut braking_levels = Vec::new();
    for ((_, cmd, phase), steps) in trace.reads.iter().zip(trace.steps.chunks(TICKS)) {
        if *phase == Phase::Brake {
            if cmd.duty_accel[0].is_some() {
                assert_eq!(cmd.applied_v[0], -12.0, "an own ramp heads for the reverse");
                own_ramps += 1;
            }
            braking_levels.extend(steps.iter().map(|&(_, level)| level));
        }
    }
    let peak = peak(trace.steps.iter().map(|&(x, _)| x));
    // The first tick after which the leg stays inside its 2 % band.
    let entered = trace
        .steps
        .iter()
        .rposition(|&(x, _)| (target - x).abs() > 0.02 * target)
        .map_or(0, |n| n + 1);
    let entered = (entered < trace.steps.len()).then(|| (entered + 1) as f64 * 1e-3);
    assert!(
        own_ramps >= 2,
        "{own_ramps} braking commands ramped at their own rate"
    );
    // While it still drives the leg on, the board's level only falls.
    let coast = params().dead_zone.high_v;
    assert!(
        braking_levels
            .windows(2)
            .all(|w| w[1] <= w[0] + 1e-9 || w[1] < coast),
        "a braking command drove harder"
    );
    assert!(peak < target + 0.05, "overshoot {}", peak - target);
    let entered = entered.expect("settles");
    // On the emulator it enters the 2 % band at 0.246 s; the level brake re-solved each
    // cycle that this replaces entered it at 0.264 s.
    assert!(entered < 0.255, "band entered at {entered} s");
}

#[test]
fn a_plant_that_brakes_weaker_than_the_model_is_still_stopped_near_the_target() {
    let (path, _) = simulate(&plant(0.75, 0.85), 40.0, 200);
    let peak = peak(path.iter().copied());
    assert!(peak < 40.0 + 0.3, "overshoot: {peak}");
    assert!(
        (path.last().unwrap() - 40.0).abs() < 0.05,
        "{:?}",
        path.last()
    );
}

/// The short 6.7 mm move on a plant that coasts 33 % further than the model (a −25 %),
/// every sixth read taken `taken_ms` into its cycle and told to the controller as
/// (instant, span) ms, as the bus stamps it. Commands land 5 ms after their cycle's start.
/// Returns the overshoot, mm.
fn short_move_with_held_reads(taken_ms: usize, told_ms: (f64, f64)) -> f64 {
    let target = 6.7;
    let trace = run_leg(
        &mut controller(params()),
        &plant(0.75, 1.0),
        target,
        60,
        |cycle| {
            if cycle % 6 == 3 {
                (taken_ms, told_ms)
            } else {
                (0, (0.0, 0.0))
            }
        },
    );
    peak(trace.steps.iter().map(|&(x, _)| x)) - target
}

#[test]
fn a_read_held_up_on_the_link_is_taken_where_it_can_have_happened() {
    // Differenced at the cycles' times, a read 3 ms late adds 30 % to one speed and takes
    // it from the next, and the brake is planned on speeds (and an estimate of a and k2)
    // that were never there. A transaction held up 3 ms may have been held on the way out
    // (the board took the count late) or on the way back (on time, the host heard late):
    // the bus stamps the middle of the span, and the controller plans on the fastest speed
    // the span allows and keeps the read out of its estimate.
    let on_time = short_move_with_held_reads(0, (0.0, 0.0));
    let held_out = short_move_with_held_reads(3, (1.5, 3.0));
    let held_back = short_move_with_held_reads(0, (1.5, 3.0));
    let untold = short_move_with_held_reads(3, (0.0, 0.0));
    for (case, over) in [
        ("on time", on_time),
        ("held on the way out", held_out),
        ("held on the way back", held_back),
    ] {
        assert!(over < 0.15, "{case}: overshoot {over} mm");
    }
    // On the emulator 0.08-0.09 mm held either way, 0.60 mm untold: past the 0.3 mm a move
    // may overshoot.
    assert!(
        untold > 3.0 * held_out.max(held_back),
        "held reads, untold: overshoot {untold} mm, told {held_out} / {held_back} mm"
    );
}

#[test]
fn a_setpoint_moving_by_less_than_the_threshold_stays_with_eq_17() {
    let mut c = controller(params());
    for k in 0..50 {
        let s = 0.05 * f64::from(k);
        c.update(&LegSetpoint::lengths([s; LEGS]), &[s; LEGS], DT)
            .unwrap();
        assert_eq!(c.phases(), [Phase::Hold; LEGS]);
    }
}

#[test]
fn invalid_parameters_are_refused() {
    let mut p = params();
    p.model.a = 0.0;
    let hold = controller(params()).hold;
    assert!(matches!(
        NearLimitController::new(p, hold),
        Err(ControlError::InvalidParameter { name: "a", .. })
    ));
}
