//! The simple shapes: a step (the paper's experiments), a linear ramp in pose and a sine.

use super::error::{check, check_pose, TrajectoryError};
use super::Trajectory;
use crate::pose::Pose;

/// The pose a fraction `s` of the way along the straight line from `a` to `b`.
pub fn lerp_pose(a: &Pose, b: &Pose, s: f64) -> Pose {
    let (a, b) = (a.to_array(), b.to_array());
    Pose::from_array(core::array::from_fn(|i| a[i] + (b[i] - a[i]) * s))
}

pub(super) fn pose_delta(a: &Pose, b: &Pose) -> [f64; 6] {
    let (a, b) = (a.to_array(), b.to_array());
    core::array::from_fn(|i| b[i] - a[i])
}

/// Hold `from` until `t0`, then jump to `to` (the paper's step experiments).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    from: Pose,
    to: Pose,
    t0: f64,
}

impl Step {
    /// A step from `from` to `to` at time `t0 >= 0`.
    pub fn new(from: Pose, to: Pose, t0: f64) -> Result<Self, TrajectoryError> {
        check("t0", t0, t0 >= 0.0)?;
        check_pose("from", &from)?;
        check_pose("to", &to)?;
        Ok(Self { from, to, t0 })
    }
}

impl Trajectory for Step {
    fn pose_at(&self, t: f64) -> Pose {
        if t < self.t0 {
            self.from
        } else {
            self.to
        }
    }

    fn duration(&self) -> f64 {
        self.t0
    }

    /// Zero on both sides of the step (the jump itself has no finite velocity).
    fn pose_velocity_at(&self, _t: f64) -> Option<[f64; 6]> {
        Some([0.0; 6])
    }
}

/// Hold `from` until `start`, then move linearly in pose to `to` over `ramp_s` seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ramp {
    from: Pose,
    to: Pose,
    start: f64,
    ramp_s: f64,
}

impl Ramp {
    /// A ramp starting at `start >= 0` lasting `ramp_s > 0`.
    pub fn new(from: Pose, to: Pose, start: f64, ramp_s: f64) -> Result<Self, TrajectoryError> {
        check("start", start, start >= 0.0)?;
        check("ramp_s", ramp_s, ramp_s > 0.0)?;
        check_pose("from", &from)?;
        check_pose("to", &to)?;
        Ok(Self {
            from,
            to,
            start,
            ramp_s,
        })
    }
}

impl Trajectory for Ramp {
    fn pose_at(&self, t: f64) -> Pose {
        let s = ((t - self.start) / self.ramp_s).clamp(0.0, 1.0);
        lerp_pose(&self.from, &self.to, s)
    }

    fn duration(&self) -> f64 {
        self.start + self.ramp_s
    }

    fn pose_velocity_at(&self, t: f64) -> Option<[f64; 6]> {
        let moving = t >= self.start && t < self.start + self.ramp_s;
        let d = pose_delta(&self.from, &self.to);
        Some(core::array::from_fn(|i| {
            if moving {
                d[i] / self.ramp_s
            } else {
                0.0
            }
        }))
    }
}

/// A sine of one pose component about a centre pose, faded in, for a whole number of periods,
/// then held at the centre (frequency-response sweeps).
///
/// The amplitude rises as a raised cosine over the fade, so the commanded velocity starts at
/// zero instead of jumping to A·ω at t = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sine {
    centre: Pose,
    axis: usize,
    amplitude: f64,
    frequency_hz: f64,
    periods: u32,
    fade_s: f64,
}

impl Sine {
    /// `centre` + `amplitude`·sin(2π·`frequency_hz`·t) on pose component `axis`
    /// ([`Pose::to_array`] order: mm or rad) for `periods` periods, its amplitude faded in over
    /// `fade_s` (0 for none, at most the sine's length).
    pub fn new(
        centre: Pose,
        axis: usize,
        amplitude: f64,
        frequency_hz: f64,
        periods: u32,
        fade_s: f64,
    ) -> Result<Self, TrajectoryError> {
        check_pose("centre", &centre)?;
        check("axis", axis as f64, axis < 6)?;
        check("amplitude", amplitude, true)?;
        check("frequency_hz", frequency_hz, frequency_hz > 0.0)?;
        check("periods", f64::from(periods), periods > 0)?;
        let length = f64::from(periods) / frequency_hz;
        check("fade_s", fade_s, (0.0..=length).contains(&fade_s))?;
        Ok(Self {
            centre,
            axis,
            amplitude,
            frequency_hz,
            periods,
            fade_s,
        })
    }

    /// The envelope w(t) in [0, 1] and its time derivative.
    fn envelope(&self, t: f64) -> (f64, f64) {
        if t >= self.fade_s {
            (1.0, 0.0)
        } else {
            let k = std::f64::consts::PI / self.fade_s;
            (0.5 * (1.0 - (k * t).cos()), 0.5 * k * (k * t).sin())
        }
    }

    /// Whether the sine is running at `t` (after it, the centre is held).
    fn running(&self, t: f64) -> bool {
        (0.0..self.duration()).contains(&t)
    }
}

impl Trajectory for Sine {
    fn pose_at(&self, t: f64) -> Pose {
        let mut q = self.centre.to_array();
        if self.running(t) {
            let (w, _) = self.envelope(t);
            let phase = std::f64::consts::TAU * self.frequency_hz * t;
            q[self.axis] += self.amplitude * w * phase.sin();
        }
        Pose::from_array(q)
    }

    fn duration(&self) -> f64 {
        f64::from(self.periods) / self.frequency_hz
    }

    fn pose_velocity_at(&self, t: f64) -> Option<[f64; 6]> {
        let mut v = [0.0; 6];
        if self.running(t) {
            let (w, dw) = self.envelope(t);
            let omega = std::f64::consts::TAU * self.frequency_hz;
            let phase = omega * t;
            v[self.axis] = self.amplitude * (dw * phase.sin() + w * omega * phase.cos());
        }
        Some(v)
    }
}
