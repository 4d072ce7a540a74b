//! The sampled plants of `bench robustness`: the intervals each mismatch is drawn from and one
//! sample's draws, a pure function of the seed and the sample's index.

use std::time::Duration;

use rand::{RngExt as _, SeedableRng as _};
use rand_xorshift::XorShiftRng;

use sim_rig::{LateWakeups, LinkOptions, PlantMismatch, Setup};

/// A closed interval a quantity is drawn from, uniformly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Range {
    const fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }

    /// Whether `x` lies in the interval.
    pub fn contains(&self, x: f64) -> bool {
        (self.lo..=self.hi).contains(&x)
    }

    fn draw(&self, rng: &mut XorShiftRng) -> f64 {
        if self.hi > self.lo {
            rng.random_range(self.lo..=self.hi)
        } else {
            self.lo
        }
    }
}

/// The intervals of every drawn quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranges {
    /// Factor on eq. 9's pole a.
    pub a: Range,
    /// Factor on eq. 9's gain k2.
    pub k2: Range,
    /// Factor on eq. 9's ω.
    pub omega: Range,
    /// Factor on eq. 9's k1.
    pub k1: Range,
    /// Outward move of each eq. 14 dead-zone edge, V (each edge drawn on its own).
    pub dead_zone_out_v: Range,
    /// Factor on `[control] duty_accel`, the duty ramp platform-ctl sets on the boards (the
    /// config's value is already the largest the board takes, so only slower ramps are drawn).
    pub duty_accel: Range,
    /// Delay before every reply on the link, ms.
    pub latency_ms: Range,
    /// Standard deviation of the encoder noise on the measured stroke, mm.
    pub noise_std_mm: Range,
    /// Share of the loop's wake-ups that come late (a host that is not real-time).
    pub late_share: Range,
    /// The longest a late wake-up overruns, ms (each drawn uniformly up to it).
    pub late_max_ms: Range,
}

impl Ranges {
    /// The default study.
    pub const DEFAULT: Self = Self {
        a: Range::new(0.75, 1.25),
        k2: Range::new(0.85, 1.15),
        omega: Range::new(0.9, 1.1),
        k1: Range::new(0.5, 1.5),
        dead_zone_out_v: Range::new(0.0, 0.4),
        duty_accel: Range::new(0.5, 1.0),
        latency_ms: Range::new(0.0, 2.0),
        noise_std_mm: Range::new(0.0, 0.005),
        late_share: Range::new(0.0, 0.03),
        late_max_ms: Range::new(0.0, 20.0),
    };

    /// One line per quantity, for the report.
    pub fn describe(&self) -> Vec<String> {
        let f = |name: &str, r: &Range, unit: &str| {
            format!("{name}: uniform in [{}, {}]{unit}", r.lo, r.hi)
        };
        vec![
            f("a (eq. 9 pole)", &self.a, " × model"),
            f("k2 (eq. 9 gain)", &self.k2, " × model"),
            f("ω (eq. 9)", &self.omega, " × model"),
            f("k1 (eq. 9)", &self.k1, " × model"),
            f(
                "dead-zone edges (eq. 14), each moved outward on its own by",
                &self.dead_zone_out_v,
                " V",
            ),
            f(
                "duty acceleration",
                &self.duty_accel,
                " × [control] duty_accel",
            ),
            f("reply latency", &self.latency_ms, " ms"),
            f("encoder noise std", &self.noise_std_mm, " mm"),
            f("share of late wake-ups", &self.late_share, ""),
            f("longest late wake-up", &self.late_max_ms, " ms"),
        ]
    }
}

/// One sampled plant, link and duty ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Index of the sample (its draws depend only on the seed and this).
    pub index: usize,
    /// Factor on a.
    pub a: f64,
    /// Factor on k2.
    pub k2: f64,
    /// Factor on ω.
    pub omega: f64,
    /// Factor on k1.
    pub k1: f64,
    /// Outward move of the negative dead-zone edge, V.
    pub dead_zone_low_out_v: f64,
    /// Outward move of the positive dead-zone edge, V.
    pub dead_zone_high_out_v: f64,
    /// Factor on the config's duty acceleration.
    pub duty_accel_factor: f64,
    /// Reply latency, ms.
    pub latency_ms: f64,
    /// Encoder noise standard deviation, mm.
    pub noise_std_mm: f64,
    /// Seed of the encoder noise.
    pub noise_seed: u64,
    /// Share of late wake-ups.
    pub late_share: f64,
    /// Longest late wake-up, ms.
    pub late_max_ms: f64,
    /// Seed of the late wake-ups.
    pub late_seed: u64,
}

/// Sample `index` of the study seeded with `seed`: a pure function of the two, so a sample
/// does not depend on how many are drawn or on which thread draws it.
pub fn draw(ranges: &Ranges, seed: u64, index: usize) -> Sample {
    // A golden-ratio stride keeps the per-sample seeds apart; seed_from_u64 mixes them further.
    let stream = seed ^ (index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let mut rng = XorShiftRng::seed_from_u64(stream);
    Sample {
        index,
        a: ranges.a.draw(&mut rng),
        k2: ranges.k2.draw(&mut rng),
        omega: ranges.omega.draw(&mut rng),
        k1: ranges.k1.draw(&mut rng),
        dead_zone_low_out_v: ranges.dead_zone_out_v.draw(&mut rng),
        dead_zone_high_out_v: ranges.dead_zone_out_v.draw(&mut rng),
        duty_accel_factor: ranges.duty_accel.draw(&mut rng),
        latency_ms: ranges.latency_ms.draw(&mut rng),
        noise_std_mm: ranges.noise_std_mm.draw(&mut rng),
        noise_seed: rng.random(),
        // Drawn last, so the other quantities of a seed are what they were before these.
        late_share: ranges.late_share.draw(&mut rng),
        late_max_ms: ranges.late_max_ms.draw(&mut rng),
        late_seed: rng.random(),
    }
}

impl Sample {
    /// Whether every drawn quantity lies in its interval.
    pub fn within(&self, ranges: &Ranges) -> bool {
        ranges.a.contains(self.a)
            && ranges.k2.contains(self.k2)
            && ranges.omega.contains(self.omega)
            && ranges.k1.contains(self.k1)
            && ranges.dead_zone_out_v.contains(self.dead_zone_low_out_v)
            && ranges.dead_zone_out_v.contains(self.dead_zone_high_out_v)
            && ranges.duty_accel.contains(self.duty_accel_factor)
            && ranges.latency_ms.contains(self.latency_ms)
            && ranges.noise_std_mm.contains(self.noise_std_mm)
            && ranges.late_share.contains(self.late_share)
            && ranges.late_max_ms.contains(self.late_max_ms)
    }

    /// The duty acceleration set on the boards, counts/s.
    pub fn duty_accel(&self, nominal: &Setup) -> u32 {
        (f64::from(nominal.config.control.duty_accel) * self.duty_accel_factor).round() as u32
    }

    /// The setup as this sample runs it (the emulated plant and the duty ramp changed) and its
    /// link.
    pub fn apply(&self, nominal: &Setup) -> (Setup, LinkOptions) {
        let mismatch = PlantMismatch {
            name: "sample",
            a: self.a,
            k2: self.k2,
            omega: self.omega,
            k1: self.k1,
            dead_zone_wider_v: 0.0,
        };
        let mut setup = nominal
            .with_mismatch(&mismatch)
            .with_dead_zone_moved_out(self.dead_zone_low_out_v, self.dead_zone_high_out_v);
        setup.config.control.duty_accel = self.duty_accel(nominal);
        let noise = &mut setup.emulator.plant.plant.noise;
        noise.std_mm = self.noise_std_mm;
        noise.seed = self.noise_seed;
        let link = LinkOptions {
            latency: Duration::from_secs_f64(self.latency_ms * 1e-3),
            late_wakeups: Some(LateWakeups {
                share: self.late_share,
                max: Duration::from_secs_f64(self.late_max_ms * 1e-3),
                seed: self.late_seed,
            }),
            replay: None,
        };
        (setup, link)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::shipped_setup as setup;

    #[test]
    fn the_sampler_is_a_function_of_seed_and_index_and_stays_in_its_ranges() {
        let r = Ranges::DEFAULT;
        let first: Vec<Sample> = (0..500).map(|i| draw(&r, 7, i)).collect();
        let again: Vec<Sample> = (0..500).map(|i| draw(&r, 7, i)).collect();
        assert_eq!(first, again);
        assert!(first.iter().all(|s| s.within(&r)));
        assert_ne!(draw(&r, 8, 0), first[0]);
        assert_ne!(first[1], first[0]);
        // The draws cover their ranges rather than sitting at one point.
        let a: Vec<f64> = first.iter().map(|s| s.a).collect();
        let lo = a.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(lo < 0.8 && hi > 1.2, "{lo} {hi}");
        // The two dead-zone edges are drawn on their own.
        assert!(first
            .iter()
            .any(|s| (s.dead_zone_low_out_v - s.dead_zone_high_out_v).abs() > 0.1));
    }

    #[test]
    fn a_sample_changes_the_emulated_plant_the_duty_ramp_and_the_link_but_not_the_model() {
        let nominal = setup();
        let s = draw(&Ranges::DEFAULT, 1, 3);
        let (changed, link) = s.apply(&nominal);
        let (p0, p1) = (&nominal.emulator.plant, &changed.emulator.plant);
        assert!((p1.plant.a - p0.plant.a * s.a).abs() < 1e-9);
        assert!((p1.plant.k1 - p0.plant.k1 * s.k1).abs() < 1e-12);
        assert!(
            (p1.actuator.dead_zone_low_v - (p0.actuator.dead_zone_low_v - s.dead_zone_low_out_v))
                .abs()
                < 1e-12
        );
        assert!(
            (p1.actuator.dead_zone_high_v
                - (p0.actuator.dead_zone_high_v + s.dead_zone_high_out_v))
                .abs()
                < 1e-12
        );
        assert_eq!(p1.plant.noise.std_mm, s.noise_std_mm);
        assert_eq!(changed.config.control.duty_accel, s.duty_accel(&nominal));
        assert!(changed.config.control.duty_accel <= nominal.config.control.duty_accel);
        assert!((link.latency.as_secs_f64() * 1e3 - s.latency_ms).abs() < 1e-6);
        // The controllers' model is the config's.
        assert_eq!(changed.model(), nominal.model());
    }
}
