//! The actuator model of eq. 9 with the dead zone of eq. 14: step responses, eq. 15/16's
//! transfer function, fit errors against records, and the model TOML.

use std::fmt;

use serde::{Deserialize, Serialize};

use super::dataset::{central_difference, Trace};

/// Eq. 9's velocity model: velocity/voltage = k1ω²/(s²+ω²) + k2/(s+a).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantModel {
    /// Pole of the first-order part, 1/s.
    pub a: f64,
    /// Natural frequency of the (undamped) second-order part, rad/s.
    pub omega: f64,
    /// Gain of the second-order part, mm/s per V.
    pub k1: f64,
    /// Gain of the first-order part, mm/s² per V.
    pub k2: f64,
}

impl PlantModel {
    /// Eq. 16's constants: a = 12.79, ω² = 6394, k2 = 74.75, k1 = 312/6394.
    pub fn paper() -> Self {
        PlantModel {
            a: 12.79,
            omega: 6394.0_f64.sqrt(),
            k1: 312.0 / 6394.0,
            k2: 74.75,
        }
    }

    /// Steady mean speed per effective volt, k1 + k2/a (mm/s per V).
    pub fn steady_gain(&self) -> f64 {
        self.k1 + self.k2 / self.a
    }

    /// Speed τ seconds after a step of effective voltage `u_e` from rest (eq. 9's step
    /// response): k1·u_E(1 − cos ωτ) + (k2/a)·u_E(1 − e^{−aτ}); 0 before the step.
    pub fn speed_step_response(&self, u_e: f64, tau: f64) -> f64 {
        if tau <= 0.0 {
            return 0.0;
        }
        u_e * (self.k1 * (1.0 - (self.omega * tau).cos())
            - self.k2 / self.a * (-self.a * tau).exp_m1())
    }

    /// Stroke change τ seconds after a step of effective voltage `u_e` from rest (eq. 15's
    /// step response, the integral of [`Self::speed_step_response`]); 0 before the step.
    pub fn stroke_step_response(&self, u_e: f64, tau: f64) -> f64 {
        if tau <= 0.0 {
            return 0.0;
        }
        u_e * (self.k1 * second_order_shape(self.omega, tau)
            + self.k2 * first_order_shape(self.a, tau))
    }

    /// Eq. 15's stroke-to-effective-voltage transfer function, with eq. 16's layout.
    pub fn stroke_transfer_function(&self) -> StrokeTransferFunction {
        let w2 = self.omega * self.omega;
        StrokeTransferFunction {
            numerator: [self.k2, self.k1 * w2, w2 * (self.k2 + self.k1 * self.a)],
            denominator: [1.0, self.a, w2, self.a * w2],
        }
    }
}

/// τ − sin(ωτ)/ω: the stroke shape of the second-order part per unit k1·u_E.
pub(crate) fn second_order_shape(omega: f64, tau: f64) -> f64 {
    tau - (omega * tau).sin() / omega
}

/// (aτ − 1 + e^{−aτ})/a²: the stroke shape of the first-order part per unit k2·u_E.
pub(crate) fn first_order_shape(a: f64, tau: f64) -> f64 {
    (a * tau + (-a * tau).exp_m1()) / (a * a)
}

/// Eq. 15/16: stroke/U_E = (n0 s² + n1 s + n2) / (s⁴ + d1 s³ + d2 s² + d3 s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokeTransferFunction {
    /// Numerator coefficients of s², s, 1: k2, k1ω², ω²(k2 + k1·a).
    pub numerator: [f64; 3],
    /// Denominator coefficients of s⁴, s³, s², s: 1, a, ω², aω².
    pub denominator: [f64; 4],
}

impl fmt::Display for StrokeTransferFunction {
    /// Prints like eq. 16: `(74.75 s^2 + 312 s + 4.819e5) / (s^4 + 12.79 s^3 + ...)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [n0, n1, n2] = self.numerator;
        let [_, d1, d2, d3] = self.denominator;
        write!(
            f,
            "({} s^2 + {} s + {}) / (s^4 + {} s^3 + {} s^2 + {} s)",
            sig4(n0),
            sig4(n1),
            sig4(n2),
            sig4(d1),
            sig4(d2),
            sig4(d3)
        )
    }
}

/// A number with four significant digits, in exponent form from 1e4 on (as eq. 16 prints).
fn sig4(x: f64) -> String {
    if x != 0.0 && (x.abs() >= 1e4 || x.abs() < 1e-3) {
        format!("{x:.3e}")
    } else {
        let digits = if x == 0.0 {
            0
        } else {
            (3 - x.abs().log10().floor() as i32).max(0)
        };
        format!("{x:.*}", digits as usize)
    }
}

/// The dead zone of eq. 14: voltages between the edges do not move the actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZone {
    /// Negative edge, V.
    pub low_v: f64,
    /// Positive edge, V.
    pub high_v: f64,
}

impl DeadZone {
    /// Eq. 14's edges: −1.365 V and +1.9353 V.
    pub const PAPER: DeadZone = DeadZone {
        low_v: -1.365,
        high_v: 1.9353,
    };

    /// Effective voltage u_E for an applied voltage u_D (eq. 14).
    pub fn effective_voltage(&self, u_d: f64) -> f64 {
        if u_d > self.high_v {
            u_d - self.high_v
        } else if u_d < self.low_v {
            u_d - self.low_v
        } else {
            0.0
        }
    }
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
pub(crate) fn fit_error(traces: &[Trace], plant: &PlantModel, dz: &DeadZone) -> FitError {
    let (mut stroke_ss, mut stroke_n) = (0.0, 0usize);
    let (mut speed_ss, mut speed_n) = (0.0, 0usize);
    for tr in traces {
        let u_e = dz.effective_voltage(tr.u_d);
        let model: Vec<f64> = tr
            .tau
            .iter()
            .map(|&t| plant.stroke_step_response(u_e, t))
            .collect();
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
    pub plant: PlantModel,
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
    pub fn new(plant: PlantModel, dead_zone: DeadZone) -> Self {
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

    #[test]
    fn paper_constants_print_like_eq_16() {
        let text = PlantModel::paper().stroke_transfer_function().to_string();
        assert_eq!(
            text,
            "(74.75 s^2 + 312.0 s + 4.819e5) / (s^4 + 12.79 s^3 + 6394 s^2 + 8.178e4 s)"
        );
    }

    #[test]
    fn mean_steady_speed_at_minus_12_v_matches_design_check() {
        let plant = PlantModel::paper();
        let u_e = DeadZone::PAPER.effective_voltage(-12.0);
        assert!((plant.steady_gain() * u_e - (-62.68)).abs() < 0.01);
    }

    #[test]
    fn stroke_response_is_the_integral_of_the_speed_response() {
        let plant = PlantModel::paper();
        let (tau, dt) = (0.37, 1e-6);
        let numeric = (plant.stroke_step_response(3.0, tau + dt)
            - plant.stroke_step_response(3.0, tau - dt))
            / (2.0 * dt);
        assert!((numeric - plant.speed_step_response(3.0, tau)).abs() < 1e-6);
    }

    #[test]
    fn dead_zone_subtracts_the_edge_beyond_it_and_zeroes_inside() {
        let dz = DeadZone::PAPER;
        assert!((dz.effective_voltage(12.0) - 10.0647).abs() < 1e-12);
        assert!((dz.effective_voltage(-5.0) + 3.635).abs() < 1e-12);
        assert_eq!(dz.effective_voltage(1.0), 0.0);
        assert_eq!(dz.effective_voltage(-1.3), 0.0);
    }
}
