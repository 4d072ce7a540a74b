//! The near-limit controller on emulated plants that differ from the config's model, in
//! virtual time: every judged leg of both steps settles within 1.10 times the bang-bang limit
//! of the plant actually present, and no leg overshoots by more than 0.3 mm.

use bench::mismatch::{mismatch_rows, LIMIT_RATIO_TARGET, NEAR_LIMIT_OVERSHOOT_MM};
use std::time::Duration;

use sim_rig::{
    Controller, ControllerKind, LateWakeups, PlantMismatch, Rig, Scenario, ScenarioRun, Setup,
};

fn setup() -> Setup {
    Setup::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/platform.toml"
    )))
    .expect("shipped config")
}

#[test]
fn near_limit_settles_every_leg_within_1_1_of_each_plants_limit_with_little_overshoot() {
    let setup = setup();
    let controllers = [setup.near_limit().expect("near-limit")];
    let rows = mismatch_rows(&setup, &controllers, &PlantMismatch::CASES).expect("rows");
    assert_eq!(rows.len(), PlantMismatch::CASES.len() * Scenario::ALL.len());
    for r in &rows {
        assert_eq!(r.controller, ControllerKind::NearLimit);
        assert!(
            r.worst_overshoot_mm() <= NEAR_LIMIT_OVERSHOOT_MM,
            "{} {}: overshoot {:.3} mm",
            r.mismatch.name,
            r.scenario,
            r.worst_overshoot_mm()
        );
        let ratio = r.worst_ratio().expect("every leg settles");
        assert!(
            ratio <= LIMIT_RATIO_TARGET,
            "{} {}: {ratio:.3} of the limit",
            r.mismatch.name,
            r.scenario
        );
    }
}

#[test]
fn designed_does_not_use_a_faster_plants_speed_where_near_limit_does() {
    let setup = setup();
    let controllers = [
        setup.designed().expect("designed"),
        setup.near_limit().expect("nl"),
    ];
    let fast = PlantMismatch::CASES
        .into_iter()
        .find(|m| m.name == "a-25%")
        .expect("case");
    let rows = mismatch_rows(&setup, &controllers, &[fast]).expect("rows");
    let dz = |kind| {
        rows.iter()
            .find(|r| r.scenario == Scenario::Dz && r.controller == kind)
            .and_then(|r| r.worst_ratio())
            .expect("settles")
    };
    assert!(dz(ControllerKind::Designed) > LIMIT_RATIO_TARGET);
    assert!(dz(ControllerKind::NearLimit) <= LIMIT_RATIO_TARGET);
}

#[test]
fn the_mismatched_config_file_gives_the_emulator_the_mismatched_plant() {
    let setup = setup();
    for case in PlantMismatch::CASES {
        let from_file =
            plant_emulator::EmulatorConfig::from_platform(&case.apply_to_config(&setup.config))
                .expect("valid");
        assert_eq!(
            from_file,
            setup.with_mismatch(&case).emulator,
            "{}",
            case.name
        );
    }
}

#[test]
fn late_cycles_on_a_busy_host_do_not_carry_a_leg_past_its_target() {
    // 2 % of the loop's wake-ups late by up to 15 ms, as on this project's 2-core VM: a drive
    // command that stands a late cycle longer must still leave room to brake. Without the
    // reserve (`late_reserve_ms = 0`) some of these seeds overshoot by 0.4-1.1 mm.
    let nominal = setup();
    let controller = nominal.near_limit().expect("near-limit");
    for case in PlantMismatch::CASES {
        for scenario in Scenario::ALL {
            for seed in 0..SEEDS {
                let late = LateWakeups {
                    share: 0.02,
                    max: Duration::from_millis(15),
                    seed,
                };
                let run = run_late(
                    Rig::new(&nominal).mismatch(&case),
                    scenario,
                    &controller,
                    late,
                );
                for (leg, metrics) in run.report.summary.legs.iter().enumerate() {
                    let m = metrics.as_ref().expect("every leg moves");
                    assert!(
                        m.overshoot <= NEAR_LIMIT_OVERSHOOT_MM,
                        "{} {scenario} seed {seed} leg {}: overshoot {:.3} mm",
                        case.name,
                        leg + 1,
                        m.overshoot
                    );
                }
            }
        }
    }
}

/// Seeds of the late wake-ups per plant and experiment.
const SEEDS: u64 = 50;

/// A 2 s run of `controller` on `scenario` on `rig` with its wake-ups late as `late` says.
fn run_late(
    rig: Rig<'_>,
    scenario: Scenario,
    controller: &Controller,
    late: LateWakeups,
) -> ScenarioRun {
    rig.late_wakeups(late)
        .run_scenario(scenario, controller, 2.0)
        .expect("run")
}

#[test]
fn a_held_leg_does_not_pump_the_undamped_mode_of_eq_9() {
    // Eq. 9's second-order part has no damping: a hold dithering through the dead zone at its
    // ω (12.7 Hz) grew every held leg's error from 0.02 mm to 0.07-0.08 mm over 10 s, and
    // on past the short leg's band. The hold's notch at ω keeps it at about 0.01 mm.
    let nominal = setup();
    let controller = nominal.near_limit().expect("near-limit");
    for case in PlantMismatch::CASES {
        let plant = nominal.with_mismatch(&case);
        for scenario in Scenario::ALL {
            let run = Rig::new(&plant)
                .run_scenario(scenario, &controller, 10.0)
                .expect("run");
            let target = run.rows.last().expect("rows").setpoint_mm;
            let worst = run
                .rows
                .iter()
                .filter(|r| r.time_s >= 9.0)
                .flat_map(|r| (0..6).map(move |leg| (r.measured_mm[leg] - target[leg]).abs()))
                .fold(0.0_f64, f64::max);
            assert!(
                worst < 0.03,
                "{} {scenario}: a held leg {worst:.3} mm off its target in the tenth second",
                case.name
            );
        }
    }
}
