//! PID gains from the identified actuator model by pole placement.
//!
//! The dominant plant from effective voltage to leg length is eq. 9's first-order part,
//! integrated (eq. 15 without the tiny undamped k1 term): G(s) = k2 / (s (s + a)).
//! Under eq. 17, C(s) = (kd s² + kp s + ki)/s, the closed-loop characteristic polynomial is
//!
//! s³ + (a + k2·kd) s² + k2·kp s + k2·ki.
//!
//! Matching it to (s − r1)(s − r2)(s − r3) = s³ + c2 s² + c1 s + c0 gives
//! kd = (c2 − a)/k2, kp = c1/k2, ki = c0/k2. The default choice is a triple real pole at −p:
//! the fastest response without oscillatory closed-loop modes for a given bandwidth, and the
//! single knob p is easy to reason about against the saturation limits (with a triple pole
//! kd >= 0 requires p >= a/3 ≈ 4.26 rad/s, i.e. the loop must be at least as fast as a/3).

use nalgebra::Complex;

use platform_model::ActuatorModel;

use crate::pid::{check_model, Gains};
use crate::ControlError;

/// The desired closed-loop poles: three roots of the characteristic polynomial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClosedLoopPoles {
    /// A triple real pole at −p (p > 0, rad/s).
    Triple {
        /// Pole magnitude, rad/s.
        p: f64,
    },
    /// A real pole at −p and a complex pair with natural frequency `wn` and damping `zeta`.
    RealAndPair {
        /// Real pole magnitude, rad/s.
        p: f64,
        /// Natural frequency of the pair, rad/s.
        wn: f64,
        /// Damping ratio of the pair (0 < zeta).
        zeta: f64,
    },
}

impl ClosedLoopPoles {
    /// The three roots as complex numbers.
    pub fn roots(&self) -> [Complex<f64>; 3] {
        match *self {
            Self::Triple { p } => [Complex::new(-p, 0.0); 3],
            Self::RealAndPair { p, wn, zeta } => {
                let re = -zeta * wn;
                // zeta >= 1 gives two real roots; the discriminant covers both cases.
                let disc = (zeta * zeta - 1.0) * wn * wn;
                if disc >= 0.0 {
                    let d = disc.sqrt();
                    [
                        Complex::new(-p, 0.0),
                        Complex::new(re + d, 0.0),
                        Complex::new(re - d, 0.0),
                    ]
                } else {
                    let im = (-disc).sqrt();
                    [
                        Complex::new(-p, 0.0),
                        Complex::new(re, im),
                        Complex::new(re, -im),
                    ]
                }
            }
        }
    }

    /// Monic polynomial coefficients `[c0, c1, c2]` of (s − r1)(s − r2)(s − r3).
    pub fn polynomial(&self) -> [f64; 3] {
        match *self {
            Self::Triple { p } => [p * p * p, 3.0 * p * p, 3.0 * p],
            Self::RealAndPair { p, wn, zeta } => {
                // (s + p)(s² + 2ζωn s + ωn²)
                let b = 2.0 * zeta * wn;
                let c = wn * wn;
                [p * c, c + p * b, b + p]
            }
        }
    }

    fn validate(&self) -> Result<(), ControlError> {
        let (name, value, ok) = match *self {
            Self::Triple { p } => ("p", p, p > 0.0),
            Self::RealAndPair { p, wn, zeta } => {
                if !(p.is_finite() && p > 0.0) {
                    ("p", p, false)
                } else if !(wn.is_finite() && wn > 0.0) {
                    ("wn", wn, false)
                } else {
                    ("zeta", zeta, zeta > 0.0)
                }
            }
        };
        if value.is_finite() && ok {
            Ok(())
        } else {
            Err(ControlError::InvalidParameter { name, value })
        }
    }
}

/// Gains placing the closed-loop poles of `k2/(s(s+a))` under eq. 17 at `poles`.
///
/// Fails when the poles are not in the left half-plane or would need a negative kd
/// (the requested s² coefficient is below the plant's own `a`).
pub fn place_poles(model: &ActuatorModel, poles: &ClosedLoopPoles) -> Result<Gains, ControlError> {
    check_model(model.a, model.k2)?;
    poles.validate()?;
    let [c0, c1, c2] = poles.polynomial();
    if c2 < model.a {
        return Err(ControlError::Unrealisable {
            reason:
                "poles need a negative kd: the s² coefficient must be at least the plant pole a",
        });
    }
    Ok(Gains {
        kp: c1 / model.k2,
        ki: c0 / model.k2,
        kd: (c2 - model.a) / model.k2,
    })
}

/// Monic closed-loop characteristic polynomial `[c0, c1, c2]` (s³ + c2 s² + c1 s + c0) of
/// `k2/(s(s+a))` under eq. 17 with `gains`.
pub fn closed_loop_polynomial(model: &ActuatorModel, gains: &Gains) -> [f64; 3] {
    [
        model.k2 * gains.ki,
        model.k2 * gains.kp,
        model.a + model.k2 * gains.kd,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(coefficients: [f64; 3], s: Complex<f64>) -> Complex<f64> {
        let [c0, c1, c2] = coefficients;
        ((s + c2) * s + c1) * s + c0
    }

    #[test]
    fn triple_pole_design_puts_all_three_roots_at_minus_p() {
        let model = ActuatorModel::paper();
        let p = 8.0;
        let gains = place_poles(&model, &ClosedLoopPoles::Triple { p }).expect("realisable");
        let poly = closed_loop_polynomial(&model, &gains);
        // Triple root: the polynomial and its first two derivatives vanish at −p.
        let s = -p;
        let [c0, c1, c2] = poly;
        let f = ((s + c2) * s + c1) * s + c0;
        let df = 3.0 * s * s + 2.0 * c2 * s + c1;
        let ddf = 6.0 * s + 2.0 * c2;
        assert!(f.abs() < 1e-9, "f(−p) = {f}");
        assert!(df.abs() < 1e-9, "f'(−p) = {df}");
        assert!(ddf.abs() < 1e-9, "f''(−p) = {ddf}");
        assert!((gains.kd - (3.0 * p - model.a) / model.k2).abs() < 1e-12);
        assert!((gains.kp - 3.0 * p * p / model.k2).abs() < 1e-12);
        assert!((gains.ki - p * p * p / model.k2).abs() < 1e-12);
    }

    #[test]
    fn real_and_pair_design_has_the_requested_complex_roots() {
        let model = ActuatorModel::paper();
        let poles = ClosedLoopPoles::RealAndPair {
            p: 6.0,
            wn: 9.0,
            zeta: 0.7,
        };
        let gains = place_poles(&model, &poles).expect("realisable");
        let poly = closed_loop_polynomial(&model, &gains);
        let roots = poles.roots();
        assert!(roots[1].im > 0.0, "the pair is complex for zeta < 1");
        for r in roots {
            assert!(eval(poly, r).norm() < 1e-9, "residual at {r}");
        }
        // And nowhere else: the polynomial is not zero at a point off the requested roots.
        assert!(eval(poly, Complex::new(-1.0, 0.0)).norm() > 1.0);
    }

    #[test]
    fn overdamped_pair_gives_two_real_roots() {
        let poles = ClosedLoopPoles::RealAndPair {
            p: 6.0,
            wn: 5.0,
            zeta: 2.0,
        };
        let roots = poles.roots();
        assert!(roots.iter().all(|r| r.im == 0.0));
        for r in roots {
            assert!(eval(poles.polynomial(), r).norm() < 1e-9);
        }
    }

    #[test]
    fn poles_slower_than_a_third_of_the_plant_pole_need_negative_kd_and_are_refused() {
        let model = ActuatorModel::paper();
        assert!(matches!(
            place_poles(&model, &ClosedLoopPoles::Triple { p: 4.0 }),
            Err(ControlError::Unrealisable { .. })
        ));
        assert!(place_poles(&model, &ClosedLoopPoles::Triple { p: 4.3 }).is_ok());
    }

    #[test]
    fn a_model_without_gain_is_refused_by_name() {
        let model = ActuatorModel {
            k2: 0.0,
            ..ActuatorModel::paper()
        };
        assert!(matches!(
            place_poles(&model, &ClosedLoopPoles::Triple { p: 8.0 }),
            Err(ControlError::InvalidParameter { name: "k2", .. })
        ));
    }

    #[test]
    fn right_half_plane_poles_are_refused() {
        let model = ActuatorModel::paper();
        assert!(matches!(
            place_poles(&model, &ClosedLoopPoles::Triple { p: -5.0 }),
            Err(ControlError::InvalidParameter { name: "p", .. })
        ));
        let bad = ClosedLoopPoles::RealAndPair {
            p: 6.0,
            wn: 9.0,
            zeta: -0.1,
        };
        assert!(matches!(
            place_poles(&model, &bad),
            Err(ControlError::InvalidParameter { name: "zeta", .. })
        ));
    }
}
