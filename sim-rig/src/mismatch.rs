//! Plant mismatch: the emulated plant made to differ from the config's model (which the
//! controllers are made from), as a real actuator and payload do.

use platform_ctl::Config;
use platform_model::{ActuatorConfig, PlantConfig};

use crate::setup::Setup;

/// How the emulated plant differs from the config's model (which the controllers are made
/// from): scales on eq. 9's constants and a widening of eq. 14's dead zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantMismatch {
    /// Short name for tables and file names.
    pub name: &'static str,
    /// Factor on the pole a.
    pub a: f64,
    /// Factor on the gain k2.
    pub k2: f64,
    /// Factor on ω.
    pub omega: f64,
    /// Factor on k1.
    pub k1: f64,
    /// Volts added outside each dead-zone edge (both edges move away from 0).
    pub dead_zone_wider_v: f64,
}

impl PlantMismatch {
    /// The plant exactly as modelled.
    pub const NONE: Self = Self {
        name: "nominal",
        a: 1.0,
        k2: 1.0,
        omega: 1.0,
        k1: 1.0,
        dead_zone_wider_v: 0.0,
    };

    /// The cases a real actuator and payload differ by: k2 ±15 %, a ±25 %, the dead zone 0.4 V
    /// wider, and the nominal plant first.
    pub const CASES: [Self; 6] = [
        Self::NONE,
        Self {
            name: "k2-15%",
            k2: 0.85,
            ..Self::NONE
        },
        Self {
            name: "k2+15%",
            k2: 1.15,
            ..Self::NONE
        },
        Self {
            name: "a-25%",
            a: 0.75,
            ..Self::NONE
        },
        Self {
            name: "a+25%",
            a: 1.25,
            ..Self::NONE
        },
        Self {
            name: "dz+0.4V",
            dead_zone_wider_v: 0.4,
            ..Self::NONE
        },
    ];
}

impl PlantMismatch {
    /// `config` with its `[plant]` and `[actuator]` dead zone changed by this mismatch: the
    /// file an emulator of the mismatched plant reads.
    pub fn apply_to_config(&self, config: &Config) -> Config {
        let mut out = config.clone();
        let mut plant = out.plant_section();
        self.apply(&mut plant, &mut out.actuator);
        out.plant = Some(plant);
        out
    }

    /// Scales eq. 9's constants and widens eq. 14's dead zone of a plant.
    fn apply(&self, plant: &mut PlantConfig, actuator: &mut ActuatorConfig) {
        plant.a *= self.a;
        plant.k2 *= self.k2;
        plant.omega *= self.omega;
        plant.k1 *= self.k1;
        actuator.dead_zone_low_v -= self.dead_zone_wider_v;
        actuator.dead_zone_high_v += self.dead_zone_wider_v;
    }
}

impl Setup {
    /// The same config for the controllers with the emulated plant changed by `mismatch`.
    pub fn with_mismatch(&self, mismatch: &PlantMismatch) -> Self {
        let mut out = self.clone();
        let emulated = &mut out.emulator.plant;
        mismatch.apply(&mut emulated.plant, &mut emulated.actuator);
        out
    }
}

impl Setup {
    /// The same config with the emulated plant's eq. 14 dead-zone edges moved outward (away
    /// from 0) by `low_v` (the negative edge) and `high_v` (the positive edge), volts.
    pub fn with_dead_zone_moved_out(&self, low_v: f64, high_v: f64) -> Self {
        let mut out = self.clone();
        let actuator = &mut out.emulator.plant.actuator;
        actuator.dead_zone_low_v -= low_v;
        actuator.dead_zone_high_v += high_v;
        out
    }
}
