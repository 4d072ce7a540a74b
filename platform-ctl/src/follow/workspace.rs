//! Which targets a follower may pass on to its legs: every stroke inside the stroke range less
//! a margin and every joint within its angle limit; a target outside is clamped to the
//! boundary along the straight line from home, or dropped.

use crate::follow::parse::{InputKind, Rejection};
use crate::geometry::Geometry;
use crate::pose::{PerLeg, Pose};

/// Default largest angle between a leg and the base or plate normal, degrees: a spherical
/// joint's usual range (the shipped platform's legs lean 28° at home).
pub const DEFAULT_MAX_JOINT_ANGLE_DEG: f64 = 45.0;

/// Distance kept from each end of the stroke, mm: the targets stay this far inside, so the
/// jerk-limited motion towards one never needs the last millimetre.
pub const STROKE_MARGIN_MM: f64 = 1.0;

/// Bisection steps to the workspace boundary: 2⁻³⁰ of the way from home, well under a µm.
const CLAMP_STEPS: u32 = 30;

/// What happens to a target outside the workspace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutOfWorkspace {
    /// Moved to the boundary along the line from home (counted as clamped).
    Clamp,
    /// Dropped (counted as rejected: unreachable).
    Drop,
}

/// A target the legs can reach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// The strokes, mm.
    pub strokes: PerLeg,
    /// The pose, base frame.
    pub pose: Pose,
}

/// The reachable set of one platform and how a datagram's numbers become a [`Target`].
#[derive(Debug, Clone)]
pub struct Workspace {
    geometry: Geometry,
    home: Pose,
    home_strokes: PerLeg,
    max_joint_angle_rad: f64,
    /// Poses are offsets from home (false) or absolute in the base frame (true).
    absolute: bool,
    kind: InputKind,
    policy: OutOfWorkspace,
}

/// The home pose itself is outside the follower's workspace.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the home pose is outside the follower's workspace (stroke margin {STROKE_MARGIN_MM} mm, joint angle limit {max_joint_angle_deg}°)")]
pub struct HomeOutside {
    /// The joint angle limit, degrees.
    pub max_joint_angle_deg: f64,
}

impl Workspace {
    /// The workspace of `geometry` with joints limited to `max_joint_angle_deg`.
    pub fn new(
        geometry: Geometry,
        max_joint_angle_deg: f64,
        kind: InputKind,
        absolute: bool,
        policy: OutOfWorkspace,
    ) -> Result<Self, HomeOutside> {
        let home = geometry.home_pose();
        let outside = HomeOutside {
            max_joint_angle_deg,
        };
        if !(max_joint_angle_deg.is_finite() && max_joint_angle_deg > 0.0) {
            return Err(outside);
        }
        let home_strokes = geometry.strokes(&home).map_err(|_| outside.clone())?;
        let workspace = Self {
            geometry,
            home,
            home_strokes,
            max_joint_angle_rad: max_joint_angle_deg.to_radians(),
            absolute,
            kind,
            policy,
        };
        workspace.reach_pose(&home).ok_or(outside)?;
        Ok(workspace)
    }

    /// The home pose's target.
    pub fn home(&self) -> Target {
        Target {
            strokes: self.home_strokes,
            pose: self.home,
        }
    }

    /// The platform's geometry.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// Lowest and highest stroke a target may have, mm.
    pub fn stroke_bounds(&self) -> (f64, f64) {
        (
            STROKE_MARGIN_MM,
            self.geometry.stroke_mm() - STROKE_MARGIN_MM,
        )
    }

    fn strokes_inside(&self, strokes: &PerLeg) -> bool {
        let (low, high) = self.stroke_bounds();
        strokes.iter().all(|s| (low..=high).contains(s))
    }

    fn joints_inside(&self, pose: &Pose) -> bool {
        let (base, plate) = self.geometry.max_joint_angles(pose);
        base <= self.max_joint_angle_rad && plate <= self.max_joint_angle_rad
    }

    /// The strokes of `pose` when it is inside the workspace.
    fn reach_pose(&self, pose: &Pose) -> Option<PerLeg> {
        let strokes = self.geometry.strokes(pose).ok()?;
        (self.strokes_inside(&strokes) && self.joints_inside(pose)).then_some(strokes)
    }

    /// The pose of `strokes` (FK from home) when it is inside the workspace.
    fn reach_strokes(&self, strokes: &PerLeg) -> Option<Pose> {
        if !self.strokes_inside(strokes) {
            return None;
        }
        let pose = self.geometry.forward(strokes, &self.home).ok()?.pose;
        self.joints_inside(&pose).then_some(pose)
    }

    fn reach(&self, values: &[f64; 6]) -> Option<Target> {
        match self.kind {
            InputKind::Pose => {
                let pose = Pose::from_array(*values);
                self.reach_pose(&pose)
                    .map(|strokes| Target { strokes, pose })
            }
            InputKind::Legs => self.reach_strokes(values).map(|pose| Target {
                strokes: *values,
                pose,
            }),
        }
    }

    /// Whether `values` (a pose, or strokes) are ones the platform can have at all: a pose
    /// [`Pose::check`] passes, or every stroke within the leg's range. Values outside are
    /// refused whatever the policy: clamping them would aim at what their numbers alias to.
    fn in_range(&self, values: &[f64; 6]) -> bool {
        match self.kind {
            InputKind::Pose => Pose::from_array(*values).check().is_ok(),
            InputKind::Legs => self.geometry.check_strokes(values).is_ok(),
        }
    }

    /// The target of a datagram's six numbers (mm and degrees for a pose, mm for strokes), and
    /// whether it was clamped; a target outside the workspace is clamped or refused as
    /// [`Rejection::Unreachable`], as the policy says, and values no platform can have are
    /// refused as [`Rejection::OutOfRange`].
    pub fn target(&self, sent: &[f64; 6]) -> Result<(Target, bool), Rejection> {
        let values: [f64; 6] = match self.kind {
            InputKind::Pose => {
                let base = if self.absolute {
                    [0.0; 6]
                } else {
                    self.home.to_array()
                };
                std::array::from_fn(|k| {
                    let v = if k < 3 { sent[k] } else { sent[k].to_radians() };
                    base[k] + v
                })
            }
            InputKind::Legs => *sent,
        };
        if !self.in_range(&values) {
            return Err(Rejection::OutOfRange);
        }
        if let Some(target) = self.reach(&values) {
            return Ok((target, false));
        }
        if self.policy == OutOfWorkspace::Drop {
            return Err(Rejection::Unreachable);
        }
        // Home is inside (checked at construction): bisect for the last reachable point on the
        // line from home to the target, in the coordinates the sender used.
        let from = match self.kind {
            InputKind::Pose => self.home.to_array(),
            InputKind::Legs => self.home_strokes,
        };
        let at =
            |s: f64| -> [f64; 6] { std::array::from_fn(|k| from[k] + s * (values[k] - from[k])) };
        let mut best = self.home();
        platform_model::bisect(0.0, 1.0, CLAMP_STEPS, |s| match self.reach(&at(s)) {
            Some(target) => {
                best = target;
                true
            }
            None => false,
        });
        Ok((best, true))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn workspace(kind: InputKind, policy: OutOfWorkspace) -> Workspace {
        let geometry = Config::shipped().geometry().unwrap();
        Workspace::new(geometry, DEFAULT_MAX_JOINT_ANGLE_DEG, kind, false, policy).unwrap()
    }

    #[test]
    fn an_offset_inside_the_workspace_passes_unchanged() {
        let w = workspace(InputKind::Pose, OutOfWorkspace::Clamp);
        let (t, clamped) = w.target(&[5.0, 0.0, -10.0, 2.0, 0.0, 0.0]).unwrap();
        assert!(!clamped);
        let home = w.home().pose;
        assert!((t.pose.z - (home.z - 10.0)).abs() < 1e-12);
        assert!((t.pose.roll - 2f64.to_radians()).abs() < 1e-12);
        assert_eq!(t.strokes, w.geometry().strokes(&t.pose).unwrap());
    }

    #[test]
    fn a_pose_past_the_stroke_is_clamped_to_the_boundary_or_dropped() {
        let w = workspace(InputKind::Pose, OutOfWorkspace::Clamp);
        let (t, clamped) = w.target(&[0.0, 0.0, 500.0, 0.0, 0.0, 0.0]).unwrap();
        assert!(clamped);
        let (_, high) = w.stroke_bounds();
        let longest = t.strokes.iter().copied().fold(f64::MIN, f64::max);
        assert!(longest <= high && longest > high - 1e-3, "{longest}");
        // Straight up from home: still level and centred.
        assert!(t.pose.x.abs() < 1e-9 && t.pose.roll.abs() < 1e-12);
        let dropping = workspace(InputKind::Pose, OutOfWorkspace::Drop);
        assert_eq!(
            dropping.target(&[0.0, 0.0, 500.0, 0.0, 0.0, 0.0]),
            Err(Rejection::Unreachable)
        );
    }

    #[test]
    fn strokes_past_the_range_are_clamped_and_keep_their_pose_consistent() {
        let w = workspace(InputKind::Legs, OutOfWorkspace::Clamp);
        let home = w.home().strokes;
        let (t, clamped) = w.target(&home).unwrap();
        assert!(!clamped);
        assert!((t.pose.z - w.home().pose.z).abs() < 1e-6);
        // Every stroke a leg can have, but the longest within the margin of its end.
        let mut far = home.map(|s| s + 40.0);
        far[0] = 199.9;
        let (t, clamped) = w.target(&far).unwrap();
        assert!(clamped);
        let (low, high) = w.stroke_bounds();
        assert!(t.strokes.iter().all(|s| (low..=high).contains(s)));
        let again = w.geometry().strokes(&t.pose).unwrap();
        for (a, b) in again.iter().zip(&t.strokes) {
            assert!((a - b).abs() < 1e-6);
        }
    }

    #[test]
    fn a_tilt_past_the_joint_limit_is_clamped_below_it() {
        let geometry = Config::shipped().geometry().unwrap();
        let w = Workspace::new(
            geometry,
            35.0,
            InputKind::Pose,
            false,
            OutOfWorkspace::Clamp,
        )
        .unwrap();
        let (t, clamped) = w.target(&[150.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        assert!(clamped);
        let (base, plate) = w.geometry().max_joint_angles(&t.pose);
        assert!(base.max(plate) <= 35f64.to_radians() + 1e-12);
        assert!(base.max(plate) > 35f64.to_radians() - 1e-3);
    }

    #[test]
    fn an_angle_past_half_a_turn_is_refused_not_clamped_under_either_policy() {
        for policy in [OutOfWorkspace::Clamp, OutOfWorkspace::Drop] {
            let w = workspace(InputKind::Pose, policy);
            for k in 3..6 {
                for deg in [1e308, 180.5, -180.5, 540.0] {
                    let mut sent = [0.0; 6];
                    sent[k] = deg;
                    assert_eq!(w.target(&sent), Err(Rejection::OutOfRange), "{k} {deg}");
                }
                // Half a turn itself is in range: unreachable, so clamped or dropped.
                let mut sent = [0.0; 6];
                sent[k] = 180.0;
                let got = w.target(&sent);
                match policy {
                    OutOfWorkspace::Clamp => assert!(matches!(got, Ok((_, true))), "{got:?}"),
                    OutOfWorkspace::Drop => assert_eq!(got, Err(Rejection::Unreachable)),
                }
            }
        }
    }

    #[test]
    fn a_pose_at_or_below_the_base_is_refused_in_both_frames() {
        let home_z = workspace(InputKind::Pose, OutOfWorkspace::Clamp)
            .home()
            .pose
            .z;
        for (absolute, z) in [
            (false, -home_z),
            (false, -2.0 * home_z),
            (true, 0.0),
            (true, -home_z),
        ] {
            let geometry = Config::shipped().geometry().unwrap();
            let w = Workspace::new(
                geometry,
                DEFAULT_MAX_JOINT_ANGLE_DEG,
                InputKind::Pose,
                absolute,
                OutOfWorkspace::Clamp,
            )
            .unwrap();
            assert_eq!(
                w.target(&[0.0, 0.0, z, 0.0, 0.0, 0.0]),
                Err(Rejection::OutOfRange),
                "absolute {absolute}, z {z}"
            );
        }
    }

    #[test]
    fn strokes_outside_the_legs_range_are_refused_at_both_ends() {
        let w = workspace(InputKind::Legs, OutOfWorkspace::Clamp);
        let stroke = w.geometry().stroke_mm();
        let home = w.home().strokes;
        for (k, s) in [(0, -1e-9), (2, stroke + 1e-9), (5, 1e308), (1, -1e308)] {
            let mut sent = home;
            sent[k] = s;
            assert_eq!(w.target(&sent), Err(Rejection::OutOfRange), "{k} {s}");
        }
        // The ends themselves are strokes a leg has: within the margin, so clamped.
        for (k, s) in [(0, 0.0), (3, stroke)] {
            let mut sent = home;
            sent[k] = s;
            assert!(matches!(w.target(&sent), Ok((_, true))), "{k} {s}");
        }
    }
}
