//! Tests of the kinematics: hand-computed IK, the Jacobian against differences, FK round trips
//! and refusals.

use super::ik::max_abs;
use super::rotation::wrap_angle;
use super::*;
use crate::geometry::Geometry;
use std::f64::consts::{PI, TAU};

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

use crate::geometry::Dimensions;
use crate::pose::{PerLeg, Pose, PoseError, LEGS};

const RF: f64 = 300.0;
const RM: f64 = 150.0;
const HOME_Z: f64 = 350.0;
const RETRACTED: f64 = 300.0;

fn geometry() -> Geometry {
    Geometry::new(Dimensions {
        base_radius_mm: RF,
        platform_radius_mm: RM,
        base_half_angle_rad: 15f64.to_radians(),
        platform_half_angle_rad: 15f64.to_radians(),
        home_height_mm: HOME_Z,
        retracted_length_mm: RETRACTED,
        stroke_mm: 200.0,
    })
    .unwrap()
}

/// Leg length of a level, centred plate at height z by the law of cosines: each base joint
/// and its plate joint are 30° apart seen from the centre (45° vs 15°, 75° vs 105°, ...).
/// The test geometry and its strokes at `pose` (which must be reachable).
fn strokes_at(pose: Pose) -> (Geometry, PerLeg) {
    let g = geometry();
    let strokes = g.strokes(&pose).unwrap();
    (g, strokes)
}

fn level_leg_length(z: f64) -> f64 {
    let horizontal_sq = RF * RF + RM * RM - 2.0 * RF * RM * 30f64.to_radians().cos();
    (horizontal_sq + z * z).sqrt()
}

fn assert_close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b}");
}

#[test]
fn home_pose_gives_six_equal_legs_of_the_hand_computed_length() {
    let g = geometry();
    let lengths = g.leg_lengths(&g.home_pose());
    // 300² + 150² − 2·300·150·cos 30° = 34557.71, plus 350², square root: 396.305076 mm.
    let expected = level_leg_length(HOME_Z);
    assert_close(expected, 396.305076, 1e-6, "hand value");
    for (k, l) in lengths.iter().enumerate() {
        assert_close(*l, expected, 1e-9, &format!("leg {}", k + 1));
    }
    let strokes = g.strokes(&g.home_pose()).unwrap();
    for s in strokes {
        assert_close(s, expected - RETRACTED, 1e-9, "stroke");
    }
}

#[test]
fn pure_heave_lengthens_every_leg_by_the_same_hand_computed_amount() {
    let g = geometry();
    let lengths = g.leg_lengths(&Pose::new(0.0, 0.0, HOME_Z + 50.0, 0.0, 0.0, 0.0));
    for l in lengths {
        assert_close(l, level_leg_length(HOME_Z + 50.0), 1e-9, "heave");
    }
}

#[test]
fn pure_yaw_shortens_odd_legs_and_lengthens_even_legs_by_the_hand_computed_amount() {
    // Yaw +10° turns plate joint 1 from 15° to 25°, 20° from base joint 1 at 45°; plate joint
    // 2 goes from 105° to 115°, 40° from base joint 2 at 75°.
    let g = geometry();
    let lengths = g.leg_lengths(&Pose::new(0.0, 0.0, HOME_Z, 0.0, 0.0, 10f64.to_radians()));
    let at = |gap_deg: f64| {
        (RF * RF + RM * RM - 2.0 * RF * RM * gap_deg.to_radians().cos() + HOME_Z * HOME_Z).sqrt()
    };
    for (k, l) in lengths.iter().enumerate() {
        let expected = if k % 2 == 0 { at(20.0) } else { at(40.0) };
        assert_close(*l, expected, 1e-9, &format!("leg {}", k + 1));
    }
}

#[test]
fn pure_roll_raises_plate_joints_on_the_positive_y_side() {
    // Roll φ about x maps plate joint (mx, my, 0) to (mx, my·cos φ, my·sin φ).
    let g = geometry();
    let roll = 5f64.to_radians();
    let lengths = g.leg_lengths(&Pose::new(0.0, 0.0, HOME_Z, roll, 0.0, 0.0));
    for (k, length) in lengths.iter().enumerate() {
        let f = g.base_joints()[k];
        let m = g.platform_joints()[k];
        let mf = Vector3::new(m.x, m.y * roll.cos(), HOME_Z + m.y * roll.sin());
        assert_close(*length, (mf - f).norm(), 1e-9, &format!("leg {}", k + 1));
    }
    // Legs 1 and 2 (joints at 15° and 105°, y > 0) lengthen; legs 5 and 6 (y < 0) shorten.
    let home = level_leg_length(HOME_Z);
    assert!(lengths[0] > home && lengths[1] > home);
    assert!(lengths[4] < home && lengths[5] < home);
}

#[test]
fn rotation_is_eq_7_with_roll_and_yaw_swapped() {
    let (roll, pitch, yaw) = (0.1, -0.2, 0.3);
    let t = plate_rotation(&Pose::new(0.0, 0.0, 0.0, roll, pitch, yaw));
    // Eq. 7 is Rz(φ)·Ry(θ)·Rx(ψ) (the paper prints the product expanded), here built from
    // the three elementary rotations with its φ read as our yaw and its ψ as our roll: an
    // independent check of the expanded form the kinematics use.
    let about =
        |axis: Unit<Vector3<f64>>, angle: f64| *Rotation3::from_axis_angle(&axis, angle).matrix();
    let printed = about(Vector3::z_axis(), yaw)
        * about(Vector3::y_axis(), pitch)
        * about(Vector3::x_axis(), roll);
    assert!((t - printed).amax() < 1e-15);
    // And it is a proper rotation: orthonormal with determinant 1.
    assert!((t * t.transpose() - Matrix3::identity()).amax() < 1e-15);
    assert_close(t.determinant(), 1.0, 1e-15, "det");
}

#[test]
fn analytic_jacobian_matches_central_differences() {
    let g = geometry();
    let pose = Pose::new(12.0, -7.0, 370.0, 0.1, -0.15, 0.2);
    let j = g.leg_length_jacobian(&pose);
    let h = 1e-6;
    for c in 0..6 {
        let (mut plus, mut minus) = (pose.to_array(), pose.to_array());
        plus[c] += h;
        minus[c] -= h;
        let (lp, lm) = (
            g.leg_lengths(&Pose::from_array(plus)),
            g.leg_lengths(&Pose::from_array(minus)),
        );
        for k in 0..LEGS {
            let numeric = (lp[k] - lm[k]) / (2.0 * h);
            assert_close(
                j[(k, c)],
                numeric,
                1e-5,
                &format!("leg {} column {c}", k + 1),
            );
        }
    }
}

#[test]
fn overlong_leg_is_reported_with_its_number_and_the_max_limit() {
    let g = geometry();
    let err = g
        .strokes(&Pose::new(0.0, 0.0, HOME_Z + 250.0, 0.0, 0.0, 0.0))
        .unwrap_err();
    let IkError::Unreachable {
        leg,
        stroke_mm,
        limit,
    } = err
    else {
        panic!("expected Unreachable, got {err:?}");
    };
    assert_eq!(leg, 1);
    assert_eq!(limit, StrokeLimit::Max(200.0));
    assert!(stroke_mm > 200.0);
    assert_eq!(err.kind(), IkErrorKind::Unreachable);
}

#[test]
fn unreachable_message_names_leg_stroke_and_limit() {
    let err = IkError::Unreachable {
        leg: 4,
        stroke_mm: 213.2,
        limit: StrokeLimit::Max(200.0),
    };
    assert_eq!(
        err.to_string(),
        "leg 4 needs stroke 213.20 mm, above the 200.00 mm limit"
    );
    let err = IkError::Unreachable {
        leg: 2,
        stroke_mm: -1.5,
        limit: StrokeLimit::Min(0.0),
    };
    assert_eq!(
        err.to_string(),
        "leg 2 needs stroke -1.50 mm, below the 0.00 mm limit"
    );
}

#[test]
fn leg_shorter_than_retracted_is_reported_against_the_min_limit() {
    let g = geometry();
    // Yaw 30° brings odd legs' joints right above each other's neighbourhood: 0° gap.
    let err = g
        .strokes(&Pose::new(0.0, 0.0, 250.0, 0.0, 0.0, 30f64.to_radians()))
        .unwrap_err();
    assert!(matches!(
        err,
        IkError::Unreachable {
            leg: 1,
            limit: StrokeLimit::Min(_),
            ..
        }
    ));
}

#[test]
fn nan_stroke_fails_the_check_instead_of_passing_it() {
    let g = geometry();
    let mut strokes = [100.0; LEGS];
    strokes[3] = f64::NAN;
    let err = g.check_strokes(&strokes).unwrap_err();
    assert!(matches!(err, IkError::Unreachable { leg: 4, .. }));
}

#[test]
fn non_finite_pose_is_rejected_by_component() {
    let g = geometry();
    let err = g
        .strokes(&Pose::new(0.0, 0.0, HOME_Z, 0.0, f64::INFINITY, 0.0))
        .unwrap_err();
    assert!(matches!(
        err,
        IkError::InvalidPose(PoseError::NotFinite {
            component: "pitch",
            ..
        })
    ));
    assert_eq!(err.kind(), IkErrorKind::InvalidPose);
}

#[test]
fn the_mirror_of_a_pose_below_the_base_has_its_legs_but_is_refused() {
    // Joints lie in z = 0 on both plates: the leg lengths cannot tell z from −z.
    let g = geometry();
    let home = g.home_pose();
    let mirror = Pose::new(0.0, 0.0, -HOME_Z, 0.0, 0.0, 0.0);
    assert_eq!(g.leg_lengths(&mirror), g.leg_lengths(&home));
    let err = g.strokes(&mirror).unwrap_err();
    assert_eq!(
        err,
        IkError::InvalidPose(PoseError::BelowBase { z_mm: -HOME_Z })
    );
    assert_eq!(err.kind(), IkErrorKind::InvalidPose);
}

#[test]
fn a_yaw_past_half_a_turn_is_refused_though_it_aliases_to_a_reachable_one() {
    let g = geometry();
    // 360° + 2° is the orientation of 2°, which the legs reach.
    let reachable = Pose::new(0.0, 0.0, HOME_Z, 0.0, 0.0, 2f64.to_radians());
    assert!(g.strokes(&reachable).is_ok());
    let aliased = Pose {
        yaw: 362f64.to_radians(),
        ..reachable
    };
    let err = g.strokes(&aliased).unwrap_err();
    assert!(
        matches!(
            err,
            IkError::InvalidPose(PoseError::AngleOutOfRange {
                component: "yaw",
                ..
            })
        ),
        "{err:?}"
    );
}

#[test]
fn leg_lengths_outside_the_legs_range_are_refused_naming_the_leg() {
    let g = geometry();
    let home = g.leg_lengths(&g.home_pose());
    let fk = g.forward_lengths(&home).unwrap();
    assert!(pose_error_mm(&fk.pose, &g.home_pose()) < 1e-9);
    // Both ends of the range are lengths a leg has.
    for (k, length_mm) in [(0, RETRACTED), (1, RETRACTED + 200.0)] {
        let mut lengths = home;
        lengths[k] = length_mm;
        let err = g.forward_lengths(&lengths).err();
        assert!(
            !matches!(err, Some(FkError::LegOutOfRange { .. })),
            "{length_mm}: {err:?}"
        );
    }
    for (k, length_mm) in [
        (0, 1000.0),
        (3, RETRACTED - 1e-9),
        (5, RETRACTED + 200.0 + 1e-9),
        (2, f64::NAN),
        (1, -1.0),
    ] {
        let mut lengths = home;
        lengths[k] = length_mm;
        let err = g.forward_lengths(&lengths).unwrap_err();
        let FkError::LegOutOfRange {
            leg,
            min_mm,
            max_mm,
            ..
        } = err
        else {
            panic!("{length_mm}: {err:?}");
        };
        assert_eq!(leg, k + 1);
        assert_eq!((min_mm, max_mm), (RETRACTED, RETRACTED + 200.0));
        assert_eq!(err.kind(), FkErrorKind::InvalidInput);
    }
    let mut lengths = home;
    lengths[0] = 1000.0;
    assert_eq!(
        g.forward_lengths(&lengths).unwrap_err().to_string(),
        "leg 1 length 1000 mm is outside the leg's range 300 to 500 mm"
    );
}

/// Largest displacement, mm, between two poses: translation, or angle times plate radius
/// (how far a plate joint moves).
fn pose_error_mm(a: &Pose, b: &Pose) -> f64 {
    let (a, b) = (a.to_array(), b.to_array());
    (0..6)
        .map(|k| {
            let d = (a[k] - b[k]).abs();
            if k < 3 {
                d
            } else {
                d * RM
            }
        })
        .fold(0.0, f64::max)
}

mod fk;
