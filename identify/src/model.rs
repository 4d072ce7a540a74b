//! How well the actuator model (platform-model's eq. 9 and eq. 14) reproduces records, and the
//! model TOML the identification writes.

use platform_model::{ActuatorModel, DeadZone};
use serde::{Deserialize, Serialize};

use super::dataset::{central_difference, Trace};

/// Eq. 14's effective voltage of a step through the board's duty ramp: 0 until `start_s` after
/// the step (where the rising applied voltage crosses the dead-zone edge), then rising linearly
/// to `u_e` over `rise_s`; both are 0 for an instantaneous step.
///
/// Eq. 9 is linear in u_E, so the stroke's response to this input is the difference of two
/// responses to a unit ramp (the integral of the step response) `rise_s` apart, over `rise_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EffectiveInput {
    /// Final effective voltage u_E, V.
    pub u_e: f64,
    /// Time from the step to where u_E starts to rise, s.
    pub start_s: f64,
    /// Time u_E takes to rise to its final value, s.
    pub rise_s: f64,
}

impl EffectiveInput {
    /// The input of a step to `u_d` whose applied voltage rises at `ramp_v_per_s` (`None`: at
    /// once), through `dz`.
    pub fn new(u_d: f64, ramp_v_per_s: Option<f64>, dz: &DeadZone) -> Self {
        let u_e = dz.effective(u_d);
        match ramp_v_per_s {
            Some(rate) if rate > 0.0 && u_e != 0.0 => {
                // The edge the step acts beyond, as a distance from 0 in the step's direction;
                // an edge on the other side of 0 (never for a leg at rest at 0 V) is taken as 0.
                let edge = if u_d > 0.0 { dz.high_v } else { -dz.low_v };
                Self {
                    u_e,
                    start_s: edge.max(0.0) / rate,
                    rise_s: u_e.abs() / rate,
                }
            }
            _ => Self {
                u_e,
                start_s: 0.0,
                rise_s: 0.0,
            },
        }
    }

    /// Stroke change τ s after the step from rest under `plant`, mm (0 before u_E rises).
    pub fn stroke(&self, plant: &ActuatorModel, tau: f64) -> f64 {
        let t = tau - self.start_s;
        if self.rise_s <= 0.0 {
            return plant.stroke_step_response(self.u_e, t);
        }
        self.u_e / self.rise_s
            * (unit_ramp_stroke(plant, t) - unit_ramp_stroke(plant, t - self.rise_s))
    }

    /// Time after the step from which u_E is at its final value, s.
    pub fn settled_s(&self) -> f64 {
        self.start_s + self.rise_s
    }

    /// Delay d of the first-order part once u_E is settled: its speed is then the step
    /// response's delayed by d, (k2/a)·u_E·(1 − e^{−a(τ−d)}), with e^{a·d'} = (e^{aT} − 1)/(aT)
    /// for the ramp of T = `rise_s` and d = `start_s` + d'.
    pub fn first_order_delay(&self, a: f64) -> f64 {
        let x = a * self.rise_s;
        if x <= 0.0 {
            // The limit a → 0: the ramp's middle.
            return self.start_s + self.rise_s / 2.0;
        }
        // ln((e^x − 1)/x) / a, with e^x − 1 taken without cancellation for small x.
        self.start_s + (x.exp_m1() / x).ln() / a
    }

    /// Gain g and centre c of the second-order part's oscillation once u_E is settled: its
    /// speed then carries −k1·u_E·g·cos ω(τ − c), with g = sinc(ωT/2) and c the ramp's middle
    /// (g = 1, c = 0 for an instantaneous step).
    pub fn oscillation(&self, omega: f64) -> (f64, f64) {
        let half = omega * self.rise_s / 2.0;
        let gain = if half == 0.0 { 1.0 } else { half.sin() / half };
        (gain, self.start_s + self.rise_s / 2.0)
    }
}

/// Stroke change τ s after a unit ramp (1 V/s of u_E) from rest: the integral of eq. 9's step
/// stroke, k1·(τ²/2 − (1 − cos ωτ)/ω²) + k2·(τ²/(2a) − τ/a² + (1 − e^{−aτ})/a³); 0 before.
fn unit_ramp_stroke(plant: &ActuatorModel, tau: f64) -> f64 {
    if tau <= 0.0 {
        return 0.0;
    }
    let (a, w) = (plant.a, plant.omega);
    let second = tau * tau / 2.0 - (1.0 - (w * tau).cos()) / (w * w);
    let first = tau * tau / (2.0 * a) - tau / (a * a) - (-a * tau).exp_m1() / (a * a * a);
    plant.k1 * second + plant.k2 * first
}

/// How well a model reproduces a set of records.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitError {
    /// RMS of measured minus modelled stroke over all samples, mm (each record's initial stroke
    /// taken as the least-squares offset for that model).
    pub stroke_rms_mm: f64,
    /// RMS of measured minus modelled speed, both through the same central difference, mm/s.
    pub speed_rms_mm_s: f64,
}

/// Fit errors of a model over prepared traces.
pub(crate) fn fit_error(traces: &[Trace], plant: &ActuatorModel, dz: &DeadZone) -> FitError {
    let (mut stroke_ss, mut stroke_n) = (0.0, 0usize);
    let (mut speed_ss, mut speed_n) = (0.0, 0usize);
    for tr in traces {
        let input = EffectiveInput::new(tr.u_d, tr.ramp_v_per_s, dz);
        let model: Vec<f64> = tr.tau.iter().map(|&t| input.stroke(plant, t)).collect();
        let n = tr.stroke.len() as f64;
        let offset = tr
            .stroke
            .iter()
            .zip(&model)
            .map(|(y, m)| y - m)
            .sum::<f64>()
            / n;
        stroke_ss += tr
            .stroke
            .iter()
            .zip(&model)
            .map(|(y, m)| (y - m - offset).powi(2))
            .sum::<f64>();
        stroke_n += tr.stroke.len();
        let model_speed = central_difference(&tr.tau, &model, tr.h);
        speed_ss += tr
            .speed
            .iter()
            .zip(&model_speed)
            .map(|(v, m)| (v.speed - m.speed).powi(2))
            .sum::<f64>();
        speed_n += tr.speed.len();
    }
    FitError {
        stroke_rms_mm: (stroke_ss / stroke_n.max(1) as f64).sqrt(),
        speed_rms_mm_s: (speed_ss / speed_n.max(1) as f64).sqrt(),
    }
}

/// The model file: `[plant]` and `[actuator]` sections with `config/platform.toml`'s key names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelFile {
    /// Eq. 9's parameters.
    pub plant: ActuatorModel,
    /// Eq. 14's edges.
    pub actuator: DeadZoneKeys,
}

/// The dead-zone keys of the `[actuator]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeadZoneKeys {
    /// Negative edge, V.
    pub dead_zone_low_v: f64,
    /// Positive edge, V.
    pub dead_zone_high_v: f64,
}

impl ModelFile {
    /// The file for a plant and its dead zone.
    pub fn new(plant: ActuatorModel, dead_zone: DeadZone) -> Self {
        ModelFile {
            plant,
            actuator: DeadZoneKeys {
                dead_zone_low_v: dead_zone.low_v,
                dead_zone_high_v: dead_zone.high_v,
            },
        }
    }

    /// The dead zone the file describes.
    pub fn dead_zone(&self) -> DeadZone {
        DeadZone {
            low_v: self.actuator.dead_zone_low_v,
            high_v: self.actuator.dead_zone_high_v,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stroke of the ramped input by summing step responses of its small increments.
    fn by_superposition(plant: &ActuatorModel, input: &EffectiveInput, tau: f64) -> f64 {
        let n = 20_000;
        let du = input.u_e / n as f64;
        (0..n)
            .map(|i| {
                let at = input.start_s + (i as f64 + 0.5) / n as f64 * input.rise_s;
                plant.stroke_step_response(du, tau - at)
            })
            .sum()
    }

    #[test]
    fn a_ramped_input_s_stroke_is_the_sum_of_its_increments_step_responses() {
        let plant = ActuatorModel::paper();
        let input = EffectiveInput::new(12.0, Some(240.0), &DeadZone::PAPER);
        assert!((input.start_s - DeadZone::PAPER.high_v / 240.0).abs() < 1e-12);
        assert!((input.rise_s - (12.0 - DeadZone::PAPER.high_v) / 240.0).abs() < 1e-12);
        for tau in [0.005, 0.02, 0.04, 0.1, 0.5] {
            let exact = input.stroke(&plant, tau);
            let summed = by_superposition(&plant, &input, tau);
            assert!(
                (exact - summed).abs() < 1e-7,
                "τ {tau}: {exact} vs {summed}"
            );
        }
        assert_eq!(input.stroke(&plant, input.start_s), 0.0);
    }

    #[test]
    fn after_the_ramp_the_first_order_speed_is_the_step_s_delayed() {
        let plant = ActuatorModel {
            k1: 0.0,
            ..ActuatorModel::paper()
        };
        let input = EffectiveInput::new(-10.0, Some(240.0), &DeadZone::PAPER);
        let d = input.first_order_delay(plant.a);
        for tau in [0.06, 0.1, 0.3] {
            let h = 1e-6;
            let speed = (input.stroke(&plant, tau + h) - input.stroke(&plant, tau - h)) / (2.0 * h);
            let delayed = plant.speed_step_response(input.u_e, tau - d);
            assert!(
                (speed - delayed).abs() < 1e-6,
                "τ {tau}: {speed} vs {delayed}"
            );
        }
    }

    #[test]
    fn without_a_ramp_the_input_is_eq_9_s_step() {
        let plant = ActuatorModel::paper();
        let input = EffectiveInput::new(6.0, None, &DeadZone::PAPER);
        assert_eq!(input.oscillation(plant.omega), (1.0, 0.0));
        assert_eq!(input.first_order_delay(plant.a), 0.0);
        let want = plant.stroke_step_response(6.0 - DeadZone::PAPER.high_v, 0.2);
        assert_eq!(input.stroke(&plant, 0.2), want);
    }
}
