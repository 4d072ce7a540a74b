//! The near-limit controller on emulated plants that differ from the config's model, in
//! virtual time: every leg of the dz step settles within 1.10 times the bang-bang limit of the
//! plant actually present, and no leg of either step overshoots by more than 0.3 mm.

use bench::mismatch::{mismatch_rows, LIMIT_RATIO_TARGET, NEAR_LIMIT_OVERSHOOT_MM};
use bench::scenario::{ControllerKind, PlantMismatch, Scenario, Setup};

fn setup() -> Setup {
    Setup::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/platform.toml"
    )))
    .expect("shipped config")
}

#[test]
fn near_limit_settles_dz_within_1_1_of_each_plants_limit_with_little_overshoot() {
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
        if r.scenario == Scenario::Dz {
            let ratio = r.worst_ratio().expect("every leg settles");
            assert!(
                ratio <= LIMIT_RATIO_TARGET,
                "{} dz: {ratio:.3} of the limit",
                r.mismatch.name
            );
        }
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
