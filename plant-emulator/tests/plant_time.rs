//! Fixed sub-steps: the state at a time does not depend on how the plant was advanced there.

use std::time::Duration;

use plant_emulator::{Config, LegId, LegReading, Plant, PlantErrorKind};
use proptest::prelude::*;

/// Voltages per leg for each half second of a 2 s run: steps, reversals and dead-zone values.
const SCHEDULE: [[f64; 6]; 4] = [
    [12.0, -12.0, 6.0, -5.0, 1.0, 0.0],
    [-12.0, 12.0, -3.0, 2.5, -8.0, 4.0],
    [0.0, 3.0, 12.0, -12.0, 8.0, -1.0],
    [7.0, -7.0, 0.5, 9.0, -9.0, 12.0],
];

fn readings(plant: &Plant) -> Vec<LegReading> {
    LegId::ALL.iter().map(|&id| plant.reading(id)).collect()
}

fn noisy_config() -> Config {
    let mut config = Config::default();
    config.plant.noise.std_mm = 0.01;
    config.plant.noise.seed = 99;
    config.plant.ripple.mm_s_per_v = 0.2;
    config.plant.ripple.hz = 13.0;
    config
}

/// Runs the schedule, advancing to each half-second mark through the given chunk sizes.
fn run(config: &Config, chunks_us: &[u64]) -> (Vec<LegReading>, Duration) {
    let mut plant = Plant::new(config).unwrap();
    let mut chunk = chunks_us.iter().cycle();
    for (i, volts) in SCHEDULE.iter().enumerate() {
        for (id, &v) in LegId::ALL.iter().zip(volts) {
            plant.set_voltage(*id, v).unwrap();
        }
        let mark = Duration::from_millis(500 * (i as u64 + 1));
        while plant.now() < mark {
            let step = Duration::from_micros(*chunk.next().unwrap());
            plant.advance_to((plant.now() + step).min(mark)).unwrap();
        }
    }
    (readings(&plant), plant.state_time())
}

#[test]
fn many_small_advances_equal_one_big_advance_bit_for_bit() {
    for config in [Config::default(), noisy_config()] {
        let one_big = run(&config, &[500_000]);
        let substeps = run(&config, &[100]);
        let irregular = run(&config, &[7, 333, 1_250, 41, 99_999, 100, 3]);
        assert_eq!(one_big.1, Duration::from_secs(2));
        assert_eq!(one_big, substeps);
        assert_eq!(one_big, irregular);
    }
}

#[test]
fn time_accumulates_so_fractions_of_a_substep_are_not_lost() {
    let mut plant = Plant::new(&Config::default()).unwrap();
    for _ in 0..1000 {
        plant.advance(Duration::from_micros(30));
    }
    assert_eq!(plant.now(), Duration::from_micros(30_000));
    assert_eq!(plant.state_time(), Duration::from_micros(30_000));
    plant.advance(Duration::from_micros(150));
    assert_eq!(plant.state_time(), Duration::from_micros(30_100));
    assert_eq!(plant.now(), Duration::from_micros(30_150));
}

#[test]
fn advancing_to_an_earlier_time_is_refused_and_changes_nothing() {
    let mut plant = Plant::new(&Config::default()).unwrap();
    plant.advance(Duration::from_millis(10));
    let before = plant.clone();
    let err = plant.advance_to(Duration::from_millis(5)).unwrap_err();
    assert_eq!(err.kind(), PlantErrorKind::TimeWentBackwards);
    assert_eq!(plant, before);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn any_chunking_reaches_the_same_state(chunks in prop::collection::vec(1u64..20_000, 1..12)) {
        let reference = run(&noisy_config(), &[500_000]);
        prop_assert_eq!(run(&noisy_config(), &chunks), reference);
    }
}
