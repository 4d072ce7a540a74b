//! The near-limit servo's tuning: what it leaves to the plant, how it weighs what it measures,
//! and how finely it predicts. docs/model.md, "Near-limit servo tuning", gives the evidence for
//! each value.

/// The near-limit servo's tuning constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearLimitTuning {
    /// Share of the full reverse voltage the planned brake ramps toward; the rest is a reserve
    /// for a plant braking weaker than the model (the planned brake is a ramp at the board's
    /// rate, so only moves long enough to ramp that deep meet it).
    pub brake_share: f64,
    /// Speed toward the target under which a braking leg near its target is handed to eq. 17,
    /// mm/s.
    pub hold_speed_mm_s: f64,
    /// Distance from the target within which a slow leg is handed to eq. 17, mm.
    pub hold_distance_mm: f64,
    /// Cycles a leg may creep slower than `hold_speed_mm_s` short of its target before eq. 17
    /// (whose integral overcomes a dead zone wider than the model's) takes it over.
    pub max_slow_cycles: u32,
    /// A setpoint this far from the leg and from the last target starts a move, mm; smaller
    /// changes (a trajectory moving on) are eq. 17's.
    pub move_threshold_mm: f64,
    /// Weight of each cycle's measured latency in the latency the predictions use.
    pub latency_weight: f64,
    /// Per-cycle decay of the largest lateness seen (it fades over about a second).
    pub late_decay: f64,
    /// Integration step of the predictions, s: the board's ramp tick.
    pub predict_step_s: f64,
    /// Longest prediction, s: a full-speed leg stops far sooner.
    pub predict_horizon_s: f64,
    /// Bisection steps on the braking level (24 V / 2¹⁶ ≈ 0.4 mV).
    pub brake_iterations: u32,
    /// Weight of the model in the estimate of a and k2, in samples of a full-voltage leg: the
    /// leg's own motion outweighs it within a cycle or two, and a leg that barely moves keeps it.
    pub prior_samples: f64,
    /// Share of the estimated damping a (eq. 9) the predictions use: a short drive identifies
    /// a worst, and a leg that coasts further than estimated is still stopped.
    pub damping_share: f64,
    /// Speed under which a cycle teaches the estimate of a and k2 nothing, mm/s.
    pub estimate_min_speed_mm_s: f64,
    /// A read whose instant is uncertain by more than this feeds no sample to the estimate, s.
    pub uncertain_read_s: f64,
    /// How fast a leg's usual read span follows a wider span, per read.
    pub usual_span_rise: f64,
    /// How fast a leg's usual read span follows a narrower span, per read.
    pub usual_span_fall: f64,
    /// The least relative correction of a and k2 the estimate makes.
    pub estimate_min_correction: f64,
    /// The largest relative correction of a and k2 the estimate makes.
    pub estimate_max_correction: f64,
}

impl NearLimitTuning {
    /// The tuning the servo runs with unless told otherwise.
    pub const DEFAULT: Self = Self {
        brake_share: 0.8,
        hold_speed_mm_s: 4.0,
        hold_distance_mm: 0.05,
        max_slow_cycles: 5,
        move_threshold_mm: 1.0,
        latency_weight: 0.3,
        late_decay: 0.99,
        predict_step_s: 1e-3,
        predict_horizon_s: 2.0,
        brake_iterations: 16,
        prior_samples: 0.25,
        damping_share: 0.85,
        estimate_min_speed_mm_s: 5.0,
        uncertain_read_s: 0.5e-3,
        usual_span_rise: 0.02,
        usual_span_fall: 0.5,
        estimate_min_correction: -0.5,
        estimate_max_correction: 1.0,
    };
}

impl Default for NearLimitTuning {
    fn default() -> Self {
        Self::DEFAULT
    }
}
