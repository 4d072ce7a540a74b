//! The control law a run uses: eq. 17 per leg, or the near-limit servo with eq. 17 holding.

use crate::legs::{LegController, LegSetpoint};
use crate::near_limit::NearLimitController;
use crate::CycleResult;
use platform_model::PerLeg;

/// One of the two leg laws, chosen before the run.
// Built once before the loop and never moved in it: the size of the larger variant costs
// nothing per cycle, and a box would put the law behind a pointer for no gain.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum LegLaw {
    /// Eq. 17 with dead-zone compensation and feed-forward on every leg.
    Pid(LegController),
    /// The near-limit step servo, eq. 17 holding.
    NearLimit(NearLimitController),
}

impl LegLaw {
    /// Tells a law that models the loop's latency how long this cycle took from its encoder
    /// read to its duties' acknowledgement.
    pub fn observe_latency(&mut self, latency: std::time::Duration) {
        if let Self::NearLimit(c) = self {
            c.observe_latency(latency.as_secs_f64());
        }
    }

    /// Tells a law that models when each leg was read how long after the cycle's start its
    /// board took its count, and how wide the span it can have taken it in is (a reply late
    /// on a busy link moves that leg's read, not the others').
    pub fn observe_reads(
        &mut self,
        after_start: &[std::time::Duration; platform_model::LEGS],
        spread: &[std::time::Duration; platform_model::LEGS],
    ) {
        if let Self::NearLimit(c) = self {
            c.observe_reads(
                &after_start.map(|d| d.as_secs_f64()),
                &spread.map(|d| d.as_secs_f64()),
            );
        }
    }

    /// Tells a law that models the board's duty ramp the ramp the boards run at.
    pub fn set_duty_accel(&mut self, duty_accel: u32) {
        if let Self::NearLimit(c) = self {
            c.set_duty_accel(duty_accel);
        }
    }

    /// One control period of `dt` seconds: setpoints and measured lengths to voltages and duties.
    pub fn update(&mut self, setpoint: &LegSetpoint, measured: &PerLeg, dt: f64) -> CycleResult {
        match self {
            Self::Pid(c) => c.update(setpoint, measured, dt),
            Self::NearLimit(c) => c.update(setpoint, measured, dt),
        }
    }
}
