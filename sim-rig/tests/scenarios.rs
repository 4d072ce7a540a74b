//! The paper's experiments in virtual time: deterministic, the designed controller on target,
//! the fitted controller in the paper's range, the physical bound below both.
//!
//! Each 10 s scenario takes well under a second of wall time in the dev profile, so the runs
//! keep their full length: the settling figures need the whole tail.

use std::path::PathBuf;

use platform_ctl::StepMetrics;
use sim_rig::bound::physical_bound;
use sim_rig::{LateWakeups, Rig, Scenario, ScenarioRun, Setup, WakeReplay, DURATION_S, STEP_MM};
use std::time::Duration;

fn setup() -> Setup {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/platform.toml");
    Setup::load(&path).expect("the repository's config loads")
}

/// Every scenario, each with `runs` full-length virtual runs of the designed controller.
fn designed_runs(runs: usize) -> Vec<(Scenario, Vec<ScenarioRun>)> {
    let setup = setup();
    let controller = setup.designed().expect("design");
    Scenario::ALL
        .into_iter()
        .map(|scenario| {
            let runs = (0..runs)
                .map(|_| {
                    Rig::new(&setup)
                        .run_scenario(scenario, &controller, DURATION_S)
                        .expect("run")
                })
                .collect();
            (scenario, runs)
        })
        .collect()
}

fn pose_metrics(run: &ScenarioRun) -> StepMetrics {
    let pose = run.report.summary.pose.as_ref().expect("pose estimates");
    assert_eq!(
        pose.axis,
        run.scenario.axis(),
        "the moved axis is the stepped one"
    );
    pose.metrics.clone().expect("pose step figures")
}

#[test]
fn two_virtual_runs_of_each_scenario_give_identical_telemetry() {
    for (scenario, runs) in designed_runs(2) {
        let (a, b) = (&runs[0], &runs[1]);
        assert_eq!(a.rows.len(), 1000, "{scenario}: 10 s at 100 Hz");
        assert!(
            a.telemetry_csv == b.telemetry_csv,
            "{scenario}: telemetry differs between two runs"
        );
    }
}

#[test]
fn a_run_replaying_another_runs_late_cycles_lives_them_again_cycle_for_cycle() {
    // What the HIL comparison relies on: the virtual twin of a real-time run, given that run's
    // cycle start times, wakes where it woke, so a stall mid-move shows in both.
    let setup = setup();
    let controller = setup.designed().expect("design");
    let run = |rig: Rig<'_>| {
        rig.run_scenario(Scenario::Dz, &controller, DURATION_S)
            .expect("run")
    };
    let original = run(Rig::new(&setup).late_wakeups(LateWakeups {
        share: 0.05,
        max: Duration::from_millis(30),
        seed: 7,
    }));
    let times: Vec<f64> = original.rows.iter().map(|r| r.time_s).collect();
    let replay = WakeReplay::from_cycle_times(&times, 1.0 / setup.config.control.rate_hz);
    assert!(
        replay.late_cycles().len() > 20,
        "{:?}",
        replay.late_cycles()
    );
    let again = run(Rig::new(&setup).replay(replay));
    let on_time = run(Rig::new(&setup));
    let starts = |r: &ScenarioRun| r.rows.iter().map(|r| r.time_s).collect::<Vec<_>>();
    assert_eq!(starts(&again), times);
    assert_ne!(starts(&on_time), times);
    assert_eq!(pose_metrics(&again), pose_metrics(&original));
}

#[test]
fn designed_controller_settles_within_a_second_with_under_half_a_millimetre_overshoot() {
    for (scenario, runs) in designed_runs(1) {
        let m = pose_metrics(&runs[0]);
        let ts = m.settling_time.expect("settles");
        assert!(ts <= 1.0, "{scenario}: settling {ts:.3} s > 1.0 s");
        assert!(
            m.overshoot <= 0.5,
            "{scenario}: overshoot {:.3} mm > 0.5 mm",
            m.overshoot
        );
        assert!(
            m.steady_state_error.abs() < 0.02 * STEP_MM,
            "{scenario}: steady-state error {:.3} mm",
            m.steady_state_error
        );
    }
}

#[test]
fn paper_fit_controller_lands_in_the_papers_simulated_range_on_dz() {
    let setup = setup();
    let run = Rig::new(&setup)
        .run_scenario(Scenario::Dz, &setup.paper_fit(), DURATION_S)
        .expect("run");
    let m = pose_metrics(&run);
    let ts = m.settling_time.expect("settles");
    assert!((5.0..=7.0).contains(&ts), "settling {ts:.3} s");
    assert!(
        (3.0..=8.0).contains(&m.overshoot),
        "overshoot {:.3} mm",
        m.overshoot
    );
}

#[test]
fn physical_bound_is_faster_than_both_controllers_and_uses_the_farthest_leg() {
    let setup = setup();
    let home = setup.config.geometry().expect("geometry").home_pose();
    for scenario in Scenario::ALL {
        let bound = physical_bound(&setup, scenario).expect("bound");
        let from = setup.leg_lengths(&home).expect("home");
        let to = setup.leg_lengths(&scenario.target(&home)).expect("target");
        let farthest = (0..6).map(|i| (to[i] - from[i]).abs()).fold(0.0, f64::max);
        let leg = bound.farthest();
        assert!((leg.change_mm.abs() - farthest).abs() < 1e-9);
        // At least 98 % of the distance over the full-voltage speed: the leg starts from rest.
        let floor = 0.98 * farthest / setup.full_voltage_limits().max_speed;
        assert!(
            leg.time_s > floor && leg.time_s < floor + 0.3,
            "{scenario}: bound {:.3} s against a floor of {floor:.3} s",
            leg.time_s
        );
        let designed = Rig::new(&setup)
            .run_scenario(scenario, &setup.designed().expect("design"), 3.0)
            .expect("run");
        let ts = pose_metrics(&designed).settling_time.expect("settles");
        assert!(leg.time_s < ts, "{scenario}: bound {:.3} s", leg.time_s);
    }
}
