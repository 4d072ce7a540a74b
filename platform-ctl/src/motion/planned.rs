//! A straight task-space move as fast as the legs' speed and acceleration limits allow.

use super::error::{check, check_pose, TrajectoryError};
use super::shapes::{lerp_pose, pose_delta};
use super::{LegMotion, Trajectory};
use crate::pose::{PerLeg, Pose, LEGS};
// The leg limits are the control laws' (the designed controller derives them from the model).
pub use control_laws::LegLimits;

/// Leg speed limit of a planned move without the designed controller, mm/s (assumed: two
/// thirds of the legs' 12 V speed, about 60 mm/s by eq. 16).
pub const MOVE_MAX_SPEED_MM_S: f64 = 40.0;

/// Leg acceleration limit of a planned move without the designed controller, mm/s² (assumed).
pub const MOVE_MAX_ACCELERATION_MM_S2: f64 = 400.0;

/// The default leg limits of a planned move.
pub const MOVE_LIMITS: LegLimits = LegLimits {
    max_speed: MOVE_MAX_SPEED_MM_S,
    max_acceleration: MOVE_MAX_ACCELERATION_MM_S2,
};

/// Number of samples of the path parameter used to tabulate leg lengths for a planned move.
pub const PLAN_PATH_SAMPLES: usize = 512;
/// Number of samples of normalised time used to find the fastest admissible move.
pub const PLAN_TIME_SAMPLES: usize = 4000;

/// Quintic time scaling σ(τ) = 10τ³ − 15τ⁴ + 6τ⁵: zero velocity and acceleration at both ends,
/// so the legs start and stop without a jump in the commanded acceleration.
fn quintic(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let t2 = t * t;
    let s = t2 * t * (10.0 - 15.0 * t + 6.0 * t2);
    let ds = 30.0 * t2 * (1.0 - t) * (1.0 - t);
    let dds = 60.0 * t - 180.0 * t2 + 120.0 * t2 * t;
    (s, ds, dds)
}

/// A straight task-space move from `from` to `to` with a common quintic time scaling, as short as
/// the leg speed and acceleration limits allow.
///
/// Every pose component moves as `from + (to − from)·σ(t/T)`, so the plate follows the straight
/// line and all legs start and arrive together. Leg lengths along the path, L(s), are tabulated
/// through the IK; since dL/dt = L'(s)·σ'/T and d²L/dt² = (L''(s)·σ'² + L'(s)·σ'')/T², the
/// shortest T meeting both limits is found exactly over the sampled path.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedMove {
    from: Pose,
    to: Pose,
    start: f64,
    move_s: f64,
    lengths: Vec<PerLeg>,
    first: Vec<PerLeg>,
    second: Vec<PerLeg>,
}

impl PlannedMove {
    /// Plan the move starting at `start >= 0`; `ik` maps a pose to six leg lengths.
    pub fn plan<E>(
        from: Pose,
        to: Pose,
        start: f64,
        limits: LegLimits,
        ik: &dyn Fn(&Pose) -> Result<PerLeg, E>,
    ) -> Result<Self, TrajectoryError>
    where
        E: std::error::Error + Send + Sync + 'static,
    {
        check("start", start, start >= 0.0)?;
        check("max_speed", limits.max_speed, limits.max_speed > 0.0)?;
        check(
            "max_acceleration",
            limits.max_acceleration,
            limits.max_acceleration > 0.0,
        )?;
        check_pose("from", &from)?;
        check_pose("to", &to)?;

        let n = PLAN_PATH_SAMPLES;
        let h = 1.0 / n as f64;
        let mut lengths = Vec::with_capacity(n + 1);
        for k in 0..=n {
            let s = k as f64 * h;
            let legs = ik(&lerp_pose(&from, &to, s)).map_err(|e| TrajectoryError::Kinematics {
                fraction: s,
                source: Box::new(e),
            })?;
            lengths.push(legs);
        }
        // Second-order finite differences: central inside, one-sided at the ends.
        let first: Vec<PerLeg> = (0..=n)
            .map(|k| {
                core::array::from_fn(|i| {
                    let l = |j: usize| lengths[j][i];
                    if k == 0 {
                        (-3.0 * l(0) + 4.0 * l(1) - l(2)) / (2.0 * h)
                    } else if k == n {
                        (3.0 * l(n) - 4.0 * l(n - 1) + l(n - 2)) / (2.0 * h)
                    } else {
                        (l(k + 1) - l(k - 1)) / (2.0 * h)
                    }
                })
            })
            .collect();
        let second: Vec<PerLeg> = (0..=n)
            .map(|k| {
                let c = k.clamp(1, n - 1);
                core::array::from_fn(|i| {
                    (lengths[c + 1][i] - 2.0 * lengths[c][i] + lengths[c - 1][i]) / (h * h)
                })
            })
            .collect();

        let mut plan = Self {
            from,
            to,
            start,
            move_s: 0.0,
            lengths,
            first,
            second,
        };
        // Normalised (T = 1) peak leg speed and acceleration over the move.
        let (mut peak_speed, mut peak_accel) = (0.0_f64, 0.0_f64);
        for k in 0..=PLAN_TIME_SAMPLES {
            let (s, ds, dds) = quintic(k as f64 / PLAN_TIME_SAMPLES as f64);
            let (d1, d2) = (
                plan.interpolate(&plan.first, s),
                plan.interpolate(&plan.second, s),
            );
            for i in 0..LEGS {
                peak_speed = peak_speed.max((d1[i] * ds).abs());
                peak_accel = peak_accel.max((d2[i] * ds * ds + d1[i] * dds).abs());
            }
        }
        // The same pose: nothing moves, whatever rounding the finite differences show.
        plan.move_s = if from == to {
            0.0
        } else {
            (peak_speed / limits.max_speed).max((peak_accel / limits.max_acceleration).sqrt())
        };
        Ok(plan)
    }

    /// Length of the motion itself (excluding the initial hold), s.
    pub fn move_duration(&self) -> f64 {
        self.move_s
    }

    /// Start and end poses.
    pub fn endpoints(&self) -> (Pose, Pose) {
        (self.from, self.to)
    }

    /// Path parameter and its first two time derivatives at `t`.
    fn scaling(&self, t: f64) -> (f64, f64, f64) {
        if self.move_s <= 0.0 {
            return (if t >= self.start { 1.0 } else { 0.0 }, 0.0, 0.0);
        }
        let tau = (t - self.start) / self.move_s;
        if tau <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        if tau >= 1.0 {
            return (1.0, 0.0, 0.0);
        }
        let (s, ds, dds) = quintic(tau);
        (s, ds / self.move_s, dds / (self.move_s * self.move_s))
    }

    fn interpolate(&self, table: &[PerLeg], s: f64) -> PerLeg {
        let n = table.len() - 1;
        let x = s.clamp(0.0, 1.0) * n as f64;
        let k = (x.floor() as usize).min(n - 1);
        let f = x - k as f64;
        core::array::from_fn(|i| table[k][i] + (table[k + 1][i] - table[k][i]) * f)
    }

    /// Tabulated leg lengths at time `t` (the IK of [`Trajectory::pose_at`], interpolated), mm.
    pub fn leg_lengths_at(&self, t: f64) -> PerLeg {
        self.interpolate(&self.lengths, self.scaling(t).0)
    }
}

impl Trajectory for PlannedMove {
    fn pose_at(&self, t: f64) -> Pose {
        let (s, _, _) = self.scaling(t);
        if s >= 1.0 {
            // Exactly the target, not 1.0·(to − from) + from with its rounding.
            self.to
        } else {
            lerp_pose(&self.from, &self.to, s)
        }
    }

    fn duration(&self) -> f64 {
        self.start + self.move_s
    }

    fn pose_velocity_at(&self, t: f64) -> Option<[f64; 6]> {
        let (_, ds, _) = self.scaling(t);
        let d = pose_delta(&self.from, &self.to);
        Some(core::array::from_fn(|i| d[i] * ds))
    }

    fn leg_motion_at(&self, t: f64) -> Option<LegMotion> {
        let (s, ds, dds) = self.scaling(t);
        let d1 = self.interpolate(&self.first, s);
        let d2 = self.interpolate(&self.second, s);
        Some(LegMotion {
            velocity: core::array::from_fn(|i| d1[i] * ds),
            acceleration: core::array::from_fn(|i| d2[i] * ds * ds + d1[i] * dds),
        })
    }
}
