//! Forward-kinematics tests: round trips from random reachable poses, warm starts and refusals.

use super::*;

/// A small deterministic generator (SplitMix64) so the round trip is the same on every run.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [-half, half].
    fn symmetric(&mut self, half: f64) -> f64 {
        let unit = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        (2.0 * unit - 1.0) * half
    }
}

#[test]
fn forward_kinematics_recovers_10000_random_reachable_poses_from_home() {
    let g = geometry();
    let mut rng = SplitMix64(0x5EED_0001);
    let (mut solved, mut max_err, mut max_iter, mut total_iter, mut max_res) =
        (0, 0.0f64, 0, 0u64, 0.0f64);
    let mut histogram = [0u32; 26];
    let mut max_joint = 0.0f64;
    while solved < 10_000 {
        let pose = Pose::new(
            rng.symmetric(80.0),
            rng.symmetric(80.0),
            HOME_Z + rng.symmetric(80.0),
            rng.symmetric(20f64.to_radians()),
            rng.symmetric(20f64.to_radians()),
            rng.symmetric(25f64.to_radians()),
        );
        let Ok(strokes) = g.strokes(&pose) else {
            continue;
        };
        let fk = g
            .forward(&strokes, &g.home_pose())
            .unwrap_or_else(|e| panic!("{pose:?}: {e}"));
        let (base, plate) = g.max_joint_angles(&pose);
        max_joint = max_joint.max(base.max(plate));
        let err = pose_error_mm(&fk.pose, &pose);
        max_err = max_err.max(err);
        max_res = max_res.max(fk.residual_mm);
        max_iter = max_iter.max(fk.iterations);
        total_iter += u64::from(fk.iterations);
        histogram[fk.iterations as usize] += 1;
        solved += 1;
    }
    println!(
        "FK round trip over {solved} poses from home: max pose error {max_err:.3e} mm, max residual \
         {max_res:.3e} mm, iterations mean {:.2} max {max_iter}, histogram {histogram:?}, \
         largest joint angle {:.1}°",
        total_iter as f64 / f64::from(solved),
        max_joint.to_degrees()
    );
    assert!(max_err < 1e-9, "max pose error {max_err:e} mm");
}

#[test]
fn wild_starts_never_return_a_pose_that_fails_the_checks() {
    // Newton's method is local: from a start far from the plate it may land on another
    // assembly mode that is above the base and on home's side of every singularity. What it
    // must never do is return a pose that misses the legs or fails those checks.
    let g = geometry();
    let home_det = g.leg_length_jacobian(&g.home_pose()).determinant();
    let mut rng = SplitMix64(0x5EED_0002);
    let truths = [
        Pose::new(20.0, -15.0, 360.0, 0.08, -0.05, 0.12),
        Pose::new(-60.0, 40.0, 300.0, -0.2, 0.1, -0.3),
        Pose::new(0.0, 0.0, 420.0, 0.0, 0.25, 0.0),
        Pose::new(70.0, 70.0, 330.0, 0.15, 0.15, 0.4),
    ];
    let (mut true_pose, mut other_mode, mut refused) = (0, 0, 0);
    for k in 0..4000 {
        let truth = truths[k % truths.len()];
        let strokes = g.strokes(&truth).unwrap();
        let start = Pose::new(
            rng.symmetric(400.0),
            rng.symmetric(400.0),
            rng.symmetric(800.0),
            rng.symmetric(PI),
            rng.symmetric(PI),
            rng.symmetric(PI),
        );
        let Ok(fk) = g.forward(&strokes, &start) else {
            refused += 1;
            continue;
        };
        let lengths = g.leg_lengths(&fk.pose);
        for (k, l) in lengths.iter().enumerate() {
            assert_close(*l, strokes[k] + RETRACTED, 1e-11, "leg reproduced");
        }
        assert!(fk.pose.z > 0.0);
        assert!(g.leg_length_jacobian(&fk.pose).determinant() * home_det > 0.0);
        if pose_error_mm(&fk.pose, &truth) < 1e-9 {
            true_pose += 1;
        } else {
            other_mode += 1;
        }
    }
    println!(
        "wild starts: {true_pose} true pose, {other_mode} another assembly mode, {refused} refused"
    );
    assert!(refused > 0 && true_pose > 0);
}

#[test]
fn start_that_lands_on_an_assembly_mode_across_a_singularity_is_refused() {
    // From this start Newton converges, legs matched, onto a mode with the plate rolled
    // −88° (found by the wild-start sweep): the Jacobian's determinant there has the
    // opposite sign to home's.
    let (g, strokes) = strokes_at(Pose::new(20.0, -15.0, 360.0, 0.08, -0.05, 0.12));
    let start = Pose::new(253.61, 186.04, 100.16, -0.3392, -0.1116, 0.0378);
    let err = g.forward(&strokes, &start).unwrap_err();
    let FkError::WrongBranch { reason, .. } = err else {
        panic!("expected WrongBranch, got {err:?}");
    };
    assert!(reason.contains("assembly mode"), "{reason}");
}

#[test]
fn joint_angles_at_home_match_the_hand_computed_leg_inclination() {
    let g = geometry();
    let (base, plate) = g.max_joint_angles(&g.home_pose());
    // Level plate: every leg rises 350 mm over a 396.305 mm length at both ends.
    let expected = (HOME_Z / level_leg_length(HOME_Z)).acos();
    assert_close(base, expected, 1e-12, "base");
    assert_close(plate, expected, 1e-12, "plate");
}

#[test]
fn forward_kinematics_warm_started_nearby_takes_few_steps() {
    let pose = Pose::new(10.0, -20.0, 360.0, 0.05, -0.03, 0.1);
    let (g, strokes) = strokes_at(pose);
    let near = Pose::new(10.2, -20.1, 360.3, 0.051, -0.031, 0.099);
    let fk = g.forward(&strokes, &near).unwrap();
    assert!(pose_error_mm(&fk.pose, &pose) < 1e-9);
    assert!(fk.iterations <= 4, "{} iterations", fk.iterations);
    assert!(fk.residual_mm <= FkOptions::default().tolerance_mm);
}

#[test]
fn warm_start_one_period_away_takes_fewer_steps_than_home() {
    let pose = Pose::new(40.0, -30.0, 380.0, 0.10, -0.08, 0.15);
    let (g, strokes) = strokes_at(pose);
    let near = g
        .forward(
            &strokes,
            &Pose::new(40.5, -30.5, 380.5, 0.105, -0.085, 0.155),
        )
        .unwrap();
    let home = g.forward(&strokes, &g.home_pose()).unwrap();
    println!(
        "iterations: nearby {}, home {}",
        near.iterations, home.iterations
    );
    assert!(near.iterations < home.iterations);
    assert!(pose_error_mm(&near.pose, &home.pose) < 1e-9);
}

#[test]
fn start_at_the_exact_pose_takes_no_step() {
    let g = geometry();
    let strokes = g.strokes(&g.home_pose()).unwrap();
    let fk = g.forward(&strokes, &g.home_pose()).unwrap();
    assert_eq!(fk.iterations, 0);
    assert_eq!(fk.pose, g.home_pose());
}

#[test]
fn mirror_start_below_the_base_is_refused_as_wrong_branch() {
    // Joints lie in z = 0 on both plates, so the plate mirrored through the base plane has the
    // same leg lengths: Newton started down there converges to the mirror.
    let (g, strokes) = strokes_at(Pose::new(5.0, 3.0, 340.0, 0.02, 0.01, 0.03));
    let err = g
        .forward(&strokes, &Pose::new(5.0, 3.0, -330.0, 0.0, 0.0, 0.0))
        .unwrap_err();
    assert_eq!(err.kind(), FkErrorKind::WrongBranch, "{err}");
}

#[test]
fn too_few_iterations_are_refused_as_not_converged() {
    let (g, strokes) = strokes_at(Pose::new(60.0, -50.0, 400.0, 0.2, -0.1, 0.3));
    let options = FkOptions {
        max_iterations: 2,
        ..FkOptions::default()
    };
    let err = g
        .forward_with(&strokes, &g.home_pose(), &options)
        .unwrap_err();
    let FkError::NotConverged {
        iterations,
        residual_mm,
    } = err
    else {
        panic!("expected NotConverged, got {err:?}");
    };
    assert_eq!(iterations, 2);
    assert!(residual_mm > options.tolerance_mm);
}

#[test]
fn start_in_the_base_plane_is_refused_as_singular() {
    // With the plate in the base plane every leg is horizontal: no leg length changes to
    // first order with z, so the Jacobian's z column is zero.
    let g = geometry();
    let strokes = g.strokes(&g.home_pose()).unwrap();
    let err = g
        .forward(&strokes, &Pose::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        .unwrap_err();
    assert_eq!(err.kind(), FkErrorKind::Singular, "{err}");
}

#[test]
fn diverging_start_is_refused_as_not_converged() {
    let g = geometry();
    let strokes = g.strokes(&g.home_pose()).unwrap();
    let err = g
        .forward(&strokes, &Pose::new(1e308, 0.0, HOME_Z, 0.0, 0.0, 0.0))
        .unwrap_err();
    assert_eq!(err.kind(), FkErrorKind::NotConverged, "{err}");
}

#[test]
fn max_abs_propagates_nan_instead_of_skipping_it() {
    assert_eq!(max_abs([1.0, -3.0, 2.0].into_iter()), 3.0);
    assert!(max_abs([1.0, f64::NAN, 2.0].into_iter()).is_nan());
}

#[test]
fn non_finite_stroke_is_refused_naming_the_leg() {
    let g = geometry();
    let mut strokes = g.strokes(&g.home_pose()).unwrap();
    strokes[2] = f64::NAN;
    let err = g.forward(&strokes, &g.home_pose()).unwrap_err();
    assert!(matches!(err, FkError::NonFiniteStroke { leg: 3, .. }));
    assert_eq!(err.kind(), FkErrorKind::InvalidInput);
}

#[test]
fn angles_of_the_solution_are_wrapped() {
    assert_close(wrap_angle(3.0 * PI / 2.0), -PI / 2.0, 1e-15, "3π/2");
    assert_close(wrap_angle(-PI), PI, 1e-15, "-π");
    assert_close(wrap_angle(0.25), 0.25, 0.0, "small");
    let pose = Pose::new(0.0, 0.0, HOME_Z, 0.0, 0.0, 0.2);
    let (g, strokes) = strokes_at(pose);
    let fk = g
        .forward(&strokes, &Pose::new(0.0, 0.0, HOME_Z, 0.0, 0.0, 0.2 + TAU))
        .unwrap();
    assert!(pose_error_mm(&fk.pose, &pose) < 1e-9, "{:?}", fk.pose);
}

#[test]
fn strokes_at_either_end_of_the_range_pass_the_check() {
    let g = geometry();
    assert_eq!(
        g.check_strokes(&[0.0, 200.0, 0.0, 200.0, 100.0, 0.0]),
        Ok(())
    );
}

#[test]
fn a_start_pose_that_is_not_finite_is_refused_as_such() {
    let g = geometry();
    let strokes = g.strokes(&g.home_pose()).unwrap();
    for start in [
        Pose::new(0.0, 0.0, HOME_Z, f64::NAN, 0.0, 0.0),
        Pose::new(0.0, f64::INFINITY, HOME_Z, 0.0, 0.0, 0.0),
    ] {
        let err = g.forward(&strokes, &start).unwrap_err();
        assert!(matches!(err, FkError::NonFiniteStart(_)), "{err:?}");
        assert_eq!(err.kind(), FkErrorKind::InvalidInput);
    }
}

#[test]
fn a_start_with_a_leg_of_no_length_is_refused_as_singular_before_a_step() {
    // A tilted plate with its joint 1 placed 0.5 nm above base joint 1: that leg has no
    // direction, while the other five keep the Jacobian well conditioned (smallest pivot 0.9),
    // so only the leg length tells.
    let g = geometry();
    let strokes = g.strokes(&g.home_pose()).unwrap();
    let (f1, m1) = (g.base_joints()[0], g.platform_joints()[0]);
    let c = f1 - plate_rotation(&Pose::new(0.0, 0.0, 0.0, 0.4, -0.3, 0.0)) * m1;
    let start = Pose::new(c.x, c.y, c.z + 5e-10, 0.4, -0.3, 0.0);
    let length = g.leg_lengths(&start)[0];
    assert!(length > 0.0 && length < 1e-9, "{length}");
    let err = g.forward(&strokes, &start).unwrap_err();
    assert!(
        matches!(err, FkError::SingularJacobian { iterations: 0, .. }),
        "{err:?}"
    );
}

#[test]
fn a_start_next_to_a_singularity_is_refused_before_a_step_not_only_an_exact_one() {
    // The plate 1e-8 mm above the base plane: the z column is tiny but not zero, so the LU
    // still solves; only the pivot ratio tells the step is meaningless. Its smallest pivot is
    // 1.04e-10 against a largest of 1.61: a ratio of 6.4e-11, under the 1e-10 bound.
    let g = geometry();
    let strokes = g.strokes(&g.home_pose()).unwrap();
    let start = Pose::new(0.0, 0.0, 1e-8, 0.0, 0.0, 0.0);
    let err = g.forward(&strokes, &start).unwrap_err();
    assert!(
        matches!(err, FkError::SingularJacobian { iterations: 0, .. }),
        "{err:?}"
    );
}

#[test]
fn accepting_wraps_roll_and_pitch_too_and_refuses_a_tilt_of_either() {
    let g = geometry();
    let options = FkOptions::default();
    let pose = Pose::new(3.0, -2.0, HOME_Z, 0.05, -0.04, 0.1);
    let target = g.leg_lengths(&pose);
    let wound = Pose {
        roll: pose.roll - TAU,
        pitch: pose.pitch + TAU,
        yaw: pose.yaw + TAU,
        ..pose
    };
    let got = g.accept(wound, 3, &target, &options).unwrap();
    assert!(pose_error_mm(&got.pose, &pose) < 1e-9, "{:?}", got.pose);
    assert!(got.pose.pitch.abs() < 0.1 && got.pose.roll.abs() < 0.1);
    for tilted in [
        Pose { roll: 1.6, ..pose },
        Pose {
            pitch: -1.6,
            ..pose
        },
    ] {
        let target = g.leg_lengths(&tilted);
        let err = g.accept(tilted, 3, &target, &options).unwrap_err();
        assert!(
            matches!(
                err,
                FkError::WrongBranch {
                    reason: "plate tilted 90° or more",
                    ..
                }
            ),
            "{err:?}"
        );
    }
}

#[test]
fn accepting_a_pose_whose_legs_miss_the_target_past_the_tolerance_is_a_mismatch() {
    let g = geometry();
    let home = g.home_pose();
    let mut target = g.leg_lengths(&home);
    target[2] += 0.5;
    let residual = max_abs(g.leg_lengths(&home).iter().zip(&target).map(|(l, t)| l - t));
    // Exactly at the tolerance passes; any tighter tolerance refuses.
    let at = FkOptions {
        tolerance_mm: residual,
        ..FkOptions::default()
    };
    let fk = g.accept(home, 1, &target, &at).unwrap();
    assert_eq!(fk.residual_mm, residual);
    let tighter = FkOptions {
        tolerance_mm: 0.4,
        ..FkOptions::default()
    };
    let err = g.accept(home, 1, &target, &tighter).unwrap_err();
    assert!(
        matches!(err, FkError::Mismatch { residual_mm, .. } if residual_mm == residual),
        "{err:?}"
    );
    assert_eq!(err.kind(), FkErrorKind::Mismatch);
}
