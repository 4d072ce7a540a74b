//! One leg's dynamics: eq. 9 integrated to length (eq. 15), discretised exactly, with end stops.
//!
//! State x = [y, p, q, v_f]:
//! - y: stroke in mm (the integrator of eq. 15),
//! - p: output of the undamped second-order part k1·ω²/(s² + ω²), in mm/s,
//! - q: p'/ω, its quadrature partner, in mm/s,
//! - v_f: output of the first-order part k2/(s + a), in mm/s.
//!
//! ẋ = A·x + B·u_E with
//! y' = p + v_f, p' = ω·q, q' = −ω·p + k1·ω·u_E, v_f' = −a·v_f + k2·u_E,
//! so p/u_E = k1ω²/(s² + ω²) and v_f/u_E = k2/(s + a): the two terms of eq. 9. The velocity
//! y' = p + v_f, and y/u_E is eq. 15.
//!
//! The poles ±jω are undamped, so the model is discretised exactly by a zero-order hold (the
//! matrix exponential of the augmented system), never by an explicit method that would pump
//! energy into the oscillator.

use nalgebra::{Matrix4, Matrix5, Vector4};

/// Index of the stroke y in the state.
const Y: usize = 0;
/// Index of the second-order output p in the state.
const P: usize = 1;
/// Index of the quadrature state q in the state.
const Q: usize = 2;
/// Index of the first-order output v_f in the state.
const VF: usize = 3;

/// Exact zero-order-hold discretisation of the leg model over one sub-step h.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Zoh {
    /// State transition e^{A·h}.
    pub(crate) phi: Matrix4<f64>,
    /// Input gain ∫₀ʰ e^{A·τ} dτ · B, per volt of u_E.
    pub(crate) gamma: Vector4<f64>,
}

impl Zoh {
    /// Discretises eq. 9 / eq. 15 with constants a, ω, k1, k2 over a sub-step of `h_s` seconds.
    ///
    /// Uses exp([[A·h, B·h], [0, 0]]) = [[Φ, Γ], [0, 1]] (Van Loan), so Φ and Γ come from one
    /// matrix exponential and hold exactly for a voltage constant over the sub-step.
    pub(crate) fn new(a: f64, omega: f64, k1: f64, k2: f64, h_s: f64) -> Self {
        let mut m = Matrix5::<f64>::zeros();
        m[(Y, P)] = 1.0;
        m[(Y, VF)] = 1.0;
        m[(P, Q)] = omega;
        m[(Q, P)] = -omega;
        m[(VF, VF)] = -a;
        m[(Q, 4)] = k1 * omega;
        m[(VF, 4)] = k2;
        let e = (m * h_s).exp();
        Self {
            phi: e.fixed_view::<4, 4>(0, 0).into_owned(),
            gamma: e.fixed_view::<4, 1>(0, 4).into_owned(),
        }
    }
}

/// One leg's continuous state.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LegDynamics {
    x: Vector4<f64>,
}

impl LegDynamics {
    /// A leg at rest at `stroke_mm`.
    pub(crate) fn at_rest(stroke_mm: f64) -> Self {
        let mut x = Vector4::zeros();
        x[Y] = stroke_mm;
        Self { x }
    }

    /// Stroke in mm.
    pub(crate) fn stroke_mm(&self) -> f64 {
        self.x[Y]
    }

    /// Velocity of eq. 9 (both parts), in mm/s.
    pub(crate) fn velocity_mm_s(&self) -> f64 {
        self.x[P] + self.x[VF]
    }

    /// Advances one sub-step at effective voltage `u_e`, then applies the end stops.
    ///
    /// `extra_mm` is stroke added during the sub-step by a disturbance outside eq. 9 (the
    /// optional ripple). At a stop the stroke is clamped, and if the leg is still moving into the
    /// stop every velocity state is zeroed: the motor is stalled there, and its dynamics restart
    /// from rest when the voltage turns it away. Motion away from a stop is left alone.
    pub(crate) fn step(&mut self, zoh: &Zoh, u_e: f64, extra_mm: f64, stroke_max_mm: f64) {
        self.x = zoh.phi * self.x + zoh.gamma * u_e;
        self.x[Y] += extra_mm;
        let v = self.velocity_mm_s();
        if self.x[Y] <= 0.0 {
            self.x[Y] = 0.0;
            if v < 0.0 {
                self.stall();
            }
        } else if self.x[Y] >= stroke_max_mm {
            self.x[Y] = stroke_max_mm;
            if v > 0.0 {
                self.stall();
            }
        }
    }

    fn stall(&mut self) {
        self.x[P] = 0.0;
        self.x[Q] = 0.0;
        self.x[VF] = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: f64 = 12.79;
    const K2: f64 = 74.75;
    const K1: f64 = 312.0 / 6394.0;

    /// Φ and Γ in closed form, block by block: a rotation for the oscillator, an exponential for
    /// the first-order part, and their integrals for the stroke. An independent check of `exp`.
    fn closed_form(h: f64) -> (Matrix4<f64>, Vector4<f64>) {
        let w = 6394.0_f64.sqrt();
        let (s, c) = (w * h).sin_cos();
        let e = (-A * h).exp();
        #[rustfmt::skip]
        let phi = Matrix4::new(
            1.0, s / w,  (1.0 - c) / w, (1.0 - e) / A,
            0.0, c,      s,             0.0,
            0.0, -s,     c,             0.0,
            0.0, 0.0,    0.0,           e,
        );
        let gamma = Vector4::new(
            K1 * (h - s / w) + K2 / A * (h - (1.0 - e) / A),
            K1 * (1.0 - c),
            K1 * s,
            K2 / A * (1.0 - e),
        );
        (phi, gamma)
    }

    #[test]
    fn matrix_exponential_matches_the_closed_form_of_the_decoupled_blocks() {
        for h in [1e-5, 1e-4, 1e-3, 0.05] {
            let zoh = Zoh::new(A, 6394.0_f64.sqrt(), K1, K2, h);
            let (phi, gamma) = closed_form(h);
            assert!((zoh.phi - phi).amax() < 1e-13, "phi at h = {h}");
            assert!((zoh.gamma - gamma).amax() < 1e-13, "gamma at h = {h}");
        }
    }

    #[test]
    fn oscillator_block_preserves_energy_to_rounding() {
        let zoh = Zoh::new(A, 6394.0_f64.sqrt(), K1, K2, 1e-4);
        let rot = zoh.phi.fixed_view::<2, 2>(P, P).into_owned();
        assert!((rot.determinant() - 1.0).abs() < 1e-14);
    }

    #[test]
    fn moving_into_a_stop_stalls_but_moving_away_does_not() {
        let zoh = Zoh::new(A, 6394.0_f64.sqrt(), K1, K2, 1e-4);
        let mut leg = LegDynamics::at_rest(0.0);
        leg.step(&zoh, -5.0, 0.0, 100.0);
        assert_eq!(leg.stroke_mm(), 0.0);
        assert_eq!(leg.velocity_mm_s(), 0.0);
        leg.step(&zoh, 5.0, 0.0, 100.0);
        assert!(leg.stroke_mm() > 0.0);
        assert!(leg.velocity_mm_s() > 0.0);
    }
}
