//! One leg's PID (eq. 17) in discrete time: U_E = kp·e + ki∫e + kd·de/dt, e in mm, U_E in V.

use platform_model::ActuatorModel;

use crate::ControlError;

/// The three gains of eq. 17: U_E/E(s) = kd(s² + kp/kd·s + ki/kd)/s = kp + ki/s + kd·s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Proportional gain, V/mm.
    pub kp: f64,
    /// Integral gain, V/(mm·s).
    pub ki: f64,
    /// Derivative gain, V·s/mm.
    pub kd: f64,
}

/// Velocity/acceleration feed-forward `u_ff = kv·v_ref + ka·acc_ref` (V).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeedForward {
    /// Volts per mm/s of setpoint velocity.
    pub kv: f64,
    /// Volts per mm/s² of setpoint acceleration.
    pub ka: f64,
}

impl FeedForward {
    /// The feed-forward that inverts `model`'s first-order velocity part.
    pub fn of(model: &ActuatorModel) -> Result<Self, ControlError> {
        Self::from_model(model.a, model.k2)
    }

    /// The inverse of the first-order velocity model k2/(s+a) (eq. 9's dominant part):
    /// `u_ff = (a·v_ref + acc_ref)/k2`.
    pub fn from_model(a: f64, k2: f64) -> Result<Self, ControlError> {
        check_model(a, k2)?;
        Ok(Self {
            kv: a / k2,
            ka: 1.0 / k2,
        })
    }

    /// The feed-forward voltage for a setpoint velocity (mm/s) and acceleration (mm/s²).
    pub fn voltage(&self, velocity: f64, acceleration: f64) -> f64 {
        self.kv * velocity + self.ka * acceleration
    }
}

/// Check an identified model's `a >= 0` and `k2 > 0`; errors name the parameter.
pub(crate) fn check_model(a: f64, k2: f64) -> Result<(), ControlError> {
    if !(a.is_finite() && a >= 0.0) {
        return Err(ControlError::InvalidParameter {
            name: "a",
            value: a,
        });
    }
    if !(k2.is_finite() && k2 > 0.0) {
        return Err(ControlError::InvalidParameter {
            name: "k2",
            value: k2,
        });
    }
    Ok(())
}

/// Everything a [`Pid`] needs besides its state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidParams {
    /// Eq. 17 gains.
    pub gains: Gains,
    /// Time constant of the first-order filter on the derivative term, s (0 = unfiltered).
    pub derivative_filter_s: f64,
    /// Bound on the integral term's contribution, ±V.
    pub integral_limit_v: f64,
    /// Lowest output (effective voltage), V; negative.
    pub output_min_v: f64,
    /// Highest output (effective voltage), V; positive.
    pub output_max_v: f64,
}

impl PidParams {
    /// Check that every parameter is finite and in range; errors name the parameter.
    pub fn validate(&self) -> Result<(), ControlError> {
        let g = self.gains;
        let checks: [(&'static str, f64, bool); 7] = [
            ("kp", g.kp, g.kp >= 0.0),
            ("ki", g.ki, g.ki >= 0.0),
            ("kd", g.kd, g.kd >= 0.0),
            (
                "derivative_filter_s",
                self.derivative_filter_s,
                self.derivative_filter_s >= 0.0,
            ),
            (
                "integral_limit_v",
                self.integral_limit_v,
                self.integral_limit_v >= 0.0,
            ),
            ("output_min_v", self.output_min_v, self.output_min_v < 0.0),
            ("output_max_v", self.output_max_v, self.output_max_v > 0.0),
        ];
        for (name, value, in_range) in checks {
            if !value.is_finite() || !in_range {
                return Err(ControlError::InvalidParameter { name, value });
            }
        }
        Ok(())
    }
}

/// One cycle's input to a [`Pid`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PidInput {
    /// Desired leg length, mm.
    pub setpoint: f64,
    /// Measured leg length, mm.
    pub measurement: f64,
    /// Setpoint velocity, mm/s, when the trajectory knows it (0 otherwise).
    pub setpoint_velocity: f64,
    /// Feed-forward voltage added to the PID terms before saturation, V.
    pub feed_forward_v: f64,
}

/// The terms that made up one output, for telemetry and tests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PidTerms {
    /// Proportional contribution, V.
    pub proportional: f64,
    /// Integral contribution (after the anti-windup clamp), V.
    pub integral: f64,
    /// Filtered derivative contribution, V.
    pub derivative: f64,
    /// Feed-forward contribution, V.
    pub feed_forward: f64,
    /// The saturated output, V.
    pub output: f64,
    /// Whether the output hit a limit this cycle.
    pub saturated: bool,
}

/// Discrete eq. 17 for one leg, with filtered derivative on the measurement and anti-windup.
///
/// The integral uses the rectangle rule (ki·e·dt per cycle) and the derivative a backward
/// difference through a backward-Euler first-order filter; both are exact enough at the 100 Hz
/// loop rate against a plant whose dominant pole is 12.79 rad/s, and neither can go unstable for
/// any positive period. No heap: the state is three numbers and an option.
#[derive(Debug, Clone, PartialEq)]
pub struct Pid {
    params: PidParams,
    integral_v: f64,
    derivative_v: f64,
    previous_measurement: Option<f64>,
}

impl Pid {
    /// A controller at rest (zero integral, no previous measurement).
    pub fn new(params: PidParams) -> Result<Self, ControlError> {
        params.validate()?;
        Ok(Self {
            params,
            integral_v: 0.0,
            derivative_v: 0.0,
            previous_measurement: None,
        })
    }

    /// The parameters this controller runs with.
    pub fn params(&self) -> &PidParams {
        &self.params
    }

    /// The integral term's current contribution, V.
    pub fn integral_v(&self) -> f64 {
        self.integral_v
    }

    /// Forget all state, as at construction.
    pub fn reset(&mut self) {
        self.integral_v = 0.0;
        self.derivative_v = 0.0;
        self.previous_measurement = None;
    }

    /// One control period of `dt` seconds: the saturated effective voltage U_E and its terms.
    pub fn update(&mut self, input: PidInput, dt: f64) -> Result<PidTerms, ControlError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ControlError::InvalidPeriod { dt });
        }
        for (name, value) in [
            ("setpoint", input.setpoint),
            ("measurement", input.measurement),
            ("setpoint_velocity", input.setpoint_velocity),
            ("feed_forward_v", input.feed_forward_v),
        ] {
            if !value.is_finite() {
                return Err(ControlError::NonFiniteInput { name, value });
            }
        }
        let p = &self.params;
        let error = input.setpoint - input.measurement;

        // Derivative on the measurement, not on the error: a setpoint step would otherwise put
        // an impulse of kd·Δr/dt (tens of volts) on the output for one cycle. The smooth setpoint
        // velocity a trajectory knows is added back, so tracking a ramp keeps kd·(v_ref − v).
        let measured_velocity = match self.previous_measurement {
            Some(prev) => (input.measurement - prev) / dt,
            None => 0.0,
        };
        self.previous_measurement = Some(input.measurement);
        let raw_derivative = p.gains.kd * (input.setpoint_velocity - measured_velocity);
        // First-order low-pass 1/(Tf·s + 1), backward Euler: stable for every dt and Tf.
        let alpha = p.derivative_filter_s / (p.derivative_filter_s + dt);
        self.derivative_v = alpha * self.derivative_v + (1.0 - alpha) * raw_derivative;

        let proportional = p.gains.kp * error;
        let others = proportional + self.derivative_v + input.feed_forward_v;

        // Anti-windup, part 1: a candidate integral clamped to ±integral_limit_v.
        let candidate = (self.integral_v + p.gains.ki * error * dt)
            .clamp(-p.integral_limit_v, p.integral_limit_v);
        let unsaturated = others + candidate;
        // Part 2 (conditional integration): while the output is saturated, only accept an
        // integral step that moves the output back out of saturation.
        let pushes_high = unsaturated > p.output_max_v && candidate > self.integral_v;
        let pushes_low = unsaturated < p.output_min_v && candidate < self.integral_v;
        if !(pushes_high || pushes_low) {
            self.integral_v = candidate;
        }
        let total = others + self.integral_v;
        let output = total.clamp(p.output_min_v, p.output_max_v);
        Ok(PidTerms {
            proportional,
            integral: self.integral_v,
            derivative: self.derivative_v,
            feed_forward: input.feed_forward_v,
            output,
            saturated: output != total,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(kp: f64, ki: f64, kd: f64) -> PidParams {
        PidParams {
            gains: Gains { kp, ki, kd },
            derivative_filter_s: 0.0,
            integral_limit_v: 3.0,
            output_min_v: -10.0,
            output_max_v: 10.0,
        }
    }

    /// A PI controller of `kp` and `ki` whose integral may reach `integral_limit_v` and whose
    /// output `output_max_v`, so the test can show which bound acts.
    fn pi(kp: f64, ki: f64, integral_limit_v: f64, output_max_v: f64) -> Pid {
        Pid::new(PidParams {
            integral_limit_v,
            output_max_v,
            ..params(kp, ki, 0.0)
        })
        .expect("valid")
    }

    fn input(setpoint: f64, measurement: f64) -> PidInput {
        PidInput {
            setpoint,
            measurement,
            ..PidInput::default()
        }
    }

    #[test]
    fn proportional_term_is_kp_times_the_error() {
        let mut pid = Pid::new(params(2.0, 0.0, 0.0)).expect("valid");
        let out = pid.update(input(10.0, 9.0), 0.01).expect("finite");
        assert_eq!(out.output, 2.0);
        assert_eq!(out.proportional, 2.0);
    }

    #[test]
    fn integral_accumulates_ki_times_error_times_dt() {
        let mut pid = Pid::new(params(0.0, 0.5, 0.0)).expect("valid");
        for _ in 0..100 {
            pid.update(input(1.0, 0.0), 0.01).expect("finite");
        }
        assert!((pid.integral_v() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn integral_contribution_is_clamped_to_its_limit() {
        let mut pid = pi(0.0, 10.0, 3.0, 100.0);
        for _ in 0..1000 {
            pid.update(input(1.0, 0.0), 0.01).expect("finite");
        }
        assert_eq!(pid.integral_v(), 3.0);
    }

    #[test]
    fn integration_stops_while_the_output_saturates_in_the_same_direction() {
        let mut pid = pi(1.0, 1.0, 100.0, 10.0);
        // kp·e = 50 V alone saturates at 10 V: the integral must not grow.
        for _ in 0..500 {
            let out = pid.update(input(50.0, 0.0), 0.01).expect("finite");
            assert!(out.saturated);
            assert_eq!(out.output, 10.0);
        }
        assert_eq!(pid.integral_v(), 0.0);
    }

    #[test]
    fn integration_resumes_when_it_pulls_the_output_out_of_saturation() {
        let mut pid = pi(1.0, 1.0, 100.0, 10.0);
        // A large feed-forward saturates the output high while the error is negative: the
        // integral step lowers the output, so it is accepted.
        let pulling_back = PidInput {
            feed_forward_v: 50.0,
            ..input(0.0, 1.0)
        };
        for _ in 0..100 {
            let out = pid.update(pulling_back, 0.01).expect("finite");
            assert!(out.saturated);
        }
        assert!((pid.integral_v() + 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_setpoint_step_gives_no_derivative_kick() {
        let mut pid = Pid::new(params(0.0, 0.0, 1.0)).expect("valid");
        pid.update(input(0.0, 0.0), 0.01).expect("finite");
        let out = pid.update(input(50.0, 0.0), 0.01).expect("finite");
        assert_eq!(out.derivative, 0.0);
    }

    #[test]
    fn derivative_opposes_measured_motion_with_kd_times_velocity() {
        let mut pid = Pid::new(params(0.0, 0.0, 0.5)).expect("valid");
        pid.update(input(0.0, 0.0), 0.01).expect("finite");
        let out = pid.update(input(0.0, 0.1), 0.01).expect("finite");
        // v = 10 mm/s moving away from a fixed setpoint: −kd·v.
        assert!((out.derivative + 5.0).abs() < 1e-12);
    }

    #[test]
    fn derivative_filter_is_a_first_order_lag_with_the_configured_time_constant() {
        let mut p = params(0.0, 0.0, 1.0);
        p.derivative_filter_s = 0.1;
        p.output_max_v = 1e6;
        p.output_min_v = -1e6;
        let mut pid = Pid::new(p).expect("valid");
        let dt = 1e-4;
        pid.update(input(0.0, 0.0), dt).expect("finite");
        // Constant measured velocity −1 mm/s: the derivative term rises towards +1 V as 1 − e^(−t/Tf).
        let mut out = PidTerms::default();
        for k in 1..=1000 {
            out = pid
                .update(input(0.0, -f64::from(k) * dt), dt)
                .expect("finite");
        }
        let expected = 1.0 - (-0.1_f64 / 0.1).exp();
        assert!(
            (out.derivative - expected).abs() < 2e-3,
            "{}",
            out.derivative
        );
    }

    #[test]
    fn setpoint_velocity_enters_the_derivative_term() {
        let mut pid = Pid::new(params(0.0, 0.0, 0.2)).expect("valid");
        let out = pid
            .update(
                PidInput {
                    setpoint_velocity: 10.0,
                    ..input(0.0, 0.0)
                },
                0.01,
            )
            .expect("finite");
        assert!((out.derivative - 2.0).abs() < 1e-12);
    }

    #[test]
    fn feed_forward_from_model_inverts_the_first_order_velocity_model() {
        let ff = FeedForward::from_model(12.79, 74.75).expect("valid model");
        // Steady velocity of k2/(s+a) under u is u·k2/a: feeding v back gives u again.
        let u = 4.0;
        let v = u * 74.75 / 12.79;
        assert!((ff.voltage(v, 0.0) - u).abs() < 1e-12);
        assert!((ff.voltage(0.0, 74.75) - 1.0).abs() < 1e-12);
        assert!(matches!(
            FeedForward::from_model(12.79, 0.0),
            Err(ControlError::InvalidParameter { name: "k2", .. })
        ));
    }

    #[test]
    fn output_is_saturated_to_the_asymmetric_limits() {
        let mut p = params(1.0, 0.0, 0.0);
        p.output_min_v = -4.0;
        p.output_max_v = 6.0;
        let mut pid = Pid::new(p).expect("valid");
        assert_eq!(pid.update(input(100.0, 0.0), 0.01).expect("ok").output, 6.0);
        assert_eq!(
            pid.update(input(-100.0, 0.0), 0.01).expect("ok").output,
            -4.0
        );
    }

    #[test]
    fn reset_forgets_integral_and_derivative_history() {
        let mut pid = Pid::new(params(0.0, 1.0, 1.0)).expect("valid");
        pid.update(input(1.0, 0.0), 0.01).expect("finite");
        pid.update(input(1.0, 0.5), 0.01).expect("finite");
        pid.reset();
        assert_eq!(pid.integral_v(), 0.0);
        let out = pid.update(input(0.0, 3.0), 0.01).expect("finite");
        assert_eq!(out.derivative, 0.0, "no previous measurement after reset");
    }

    #[test]
    fn bad_period_and_non_finite_inputs_are_errors() {
        let mut pid = Pid::new(params(1.0, 0.0, 0.0)).expect("valid");
        assert!(matches!(
            pid.update(input(0.0, 0.0), 0.0),
            Err(ControlError::InvalidPeriod { .. })
        ));
        assert!(matches!(
            pid.update(input(0.0, f64::NAN), 0.01),
            Err(ControlError::NonFiniteInput {
                name: "measurement",
                ..
            })
        ));
    }

    #[test]
    fn invalid_parameters_are_rejected_by_name() {
        let mut p = params(1.0, 0.0, 0.0);
        p.gains.kd = -1.0;
        assert!(matches!(
            Pid::new(p),
            Err(ControlError::InvalidParameter { name: "kd", .. })
        ));
    }
}
