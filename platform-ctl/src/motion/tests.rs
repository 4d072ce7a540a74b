//! Tests of the trajectories: shapes, CSV reading and the planned move's limits.

use super::*;
use nalgebra::{Rotation3, Vector3};

use crate::pose::LEGS;

/// Test double: IK of a 6-6 platform on joint circles of 300 mm and 150 mm (eqs. 1-7 shape,
/// independent of the crate's kinematics module).
fn toy_ik(pose: &Pose) -> Result<PerLeg, std::fmt::Error> {
    let rot = Rotation3::from_euler_angles(pose.roll, pose.pitch, pose.yaw);
    let centre = Vector3::new(pose.x, pose.y, pose.z);
    Ok(core::array::from_fn(|i| {
        let fa = (60.0 * i as f64 + 15.0).to_radians();
        let ma = (60.0 * i as f64 + 45.0).to_radians();
        let f = Vector3::new(300.0 * fa.cos(), 300.0 * fa.sin(), 0.0);
        let m = Vector3::new(150.0 * ma.cos(), 150.0 * ma.sin(), 0.0);
        (centre + rot * m - f).norm()
    }))
}

fn home() -> Pose {
    Pose::new(0.0, 0.0, 350.0, 0.0, 0.0, 0.0)
}

fn target() -> Pose {
    Pose::new(20.0, -10.0, 400.0, 0.05, -0.03, 0.1)
}

/// Leg limits of `max_speed` mm/s and `max_acceleration` mm/s².
fn limits(max_speed: f64, max_acceleration: f64) -> LegLimits {
    LegLimits {
        max_speed,
        max_acceleration,
    }
}

/// Limits that neither the speed nor the acceleration of the test move saturates for long.
const MODERATE: LegLimits = LegLimits {
    max_speed: 40.0,
    max_acceleration: 200.0,
};

/// The planned move from [`home`] to [`target`] starting at `t0` under `limits`.
fn plan(t0: f64, limits: LegLimits) -> PlannedMove {
    PlannedMove::plan(home(), target(), t0, limits, &toy_ik).expect("plan")
}

/// Peak leg speed and acceleration by differentiating the IK of `pose_at` numerically.
fn measured_peaks(traj: &PlannedMove) -> (f64, f64) {
    let dt = 1e-3;
    let steps = (traj.duration() / dt).ceil() as usize + 2;
    let legs: Vec<PerLeg> = (0..=steps)
        .map(|k| toy_ik(&traj.pose_at(k as f64 * dt)).expect("reachable"))
        .collect();
    let (mut v, mut a) = (0.0_f64, 0.0_f64);
    for w in legs.windows(3) {
        for ((before, at), after) in w[0].iter().zip(&w[1]).zip(&w[2]) {
            v = v.max(((after - before) / (2.0 * dt)).abs());
            a = a.max(((after - 2.0 * at + before) / (dt * dt)).abs());
        }
    }
    (v, a)
}

#[test]
fn step_holds_the_start_pose_until_t0_then_the_target() {
    let step = Step::new(home(), target(), 1.0).expect("valid");
    assert_eq!(step.pose_at(0.999), home());
    assert_eq!(step.pose_at(1.0), target());
    assert_eq!(step.pose_at(10.0), target());
    assert_eq!(step.duration(), 1.0);
    assert!(Step::new(home(), target(), -1.0).is_err());
}

#[test]
fn ramp_is_linear_in_pose_and_holds_its_end() {
    let ramp = Ramp::new(home(), target(), 0.5, 2.0).expect("valid");
    assert_eq!(ramp.pose_at(0.2), home());
    let mid = ramp.pose_at(1.5).to_array();
    let expected = lerp_pose(&home(), &target(), 0.5).to_array();
    for i in 0..6 {
        assert!((mid[i] - expected[i]).abs() < 1e-12);
    }
    assert_eq!(ramp.pose_at(3.0), target());
    assert_eq!(ramp.duration(), 2.5);
    let v = ramp.pose_velocity_at(1.0).expect("known");
    assert!((v[2] - 25.0).abs() < 1e-12, "50 mm in 2 s");
    assert_eq!(ramp.pose_velocity_at(2.6).expect("known")[2], 0.0);
}

#[test]
fn sine_fades_in_oscillates_one_axis_and_holds_the_centre_after_its_periods() {
    let (a, f) = (2.0, 0.5);
    let sine = Sine::new(home(), 2, a, f, 3, 1.0).expect("valid");
    assert_eq!(sine.duration(), 6.0);
    assert_eq!(sine.pose_at(0.0), home());
    assert_eq!(sine.pose_velocity_at(0.0).expect("known"), [0.0; 6]);
    // After the fade: the plain sine on z, nothing on the other axes.
    for t in [1.5, 2.3, 4.9] {
        let p = sine.pose_at(t);
        let want = 350.0 + a * (std::f64::consts::TAU * f * t).sin();
        assert!((p.z - want).abs() < 1e-12, "{t}: {}", p.z);
        assert_eq!(
            (p.x, p.y, p.roll, p.pitch, p.yaw),
            (0.0, 0.0, 0.0, 0.0, 0.0)
        );
    }
    // Half-way through the fade the envelope is 1/2.
    let mid = sine.pose_at(0.5).z - 350.0;
    assert!((mid - 0.5 * a * (std::f64::consts::PI * 0.5).sin()).abs() < 1e-12);
    // The velocity is the derivative of the pose, in the fade and after it.
    for t in [0.3, 0.8, 2.7] {
        let h = 1e-6;
        let numeric = (sine.pose_at(t + h).z - sine.pose_at(t - h).z) / (2.0 * h);
        let v = sine.pose_velocity_at(t).expect("known");
        assert!((v[2] - numeric).abs() < 1e-6, "{t}: {} vs {numeric}", v[2]);
        assert_eq!(v[0], 0.0);
    }
    assert_eq!(sine.pose_at(6.0), home());
    assert_eq!(sine.pose_velocity_at(7.0).expect("known"), [0.0; 6]);
    assert!(Sine::new(home(), 6, a, f, 3, 0.0).is_err());
    assert!(Sine::new(home(), 2, a, 0.0, 3, 0.0).is_err());
    assert!(Sine::new(home(), 2, a, f, 0, 0.0).is_err());
    assert!(Sine::new(home(), 2, f64::NAN, f, 3, 0.0).is_err());
    assert!(Sine::new(home(), 2, a, f, 3, 7.0).is_err());
}

const GOOD_CSV: &str = "t,x,y,z,roll,pitch,yaw\n\
    0,0,0,350,0,0,0\n\
    1,10,0,360,0,0,90\n\
    3,10,20,360,2,0,90\n";

#[test]
fn csv_trajectory_interpolates_linearly_and_reads_degrees() {
    let traj = CsvTrajectory::from_reader(GOOD_CSV.as_bytes()).expect("valid file");
    assert_eq!(traj.duration(), 3.0);
    let p = traj.pose_at(0.5);
    assert!((p.x - 5.0).abs() < 1e-12);
    assert!((p.z - 355.0).abs() < 1e-12);
    assert!((p.yaw - 45_f64.to_radians()).abs() < 1e-12);
    let q = traj.pose_at(2.0);
    assert!((q.y - 10.0).abs() < 1e-12);
    assert!((q.roll - 1_f64.to_radians()).abs() < 1e-12);
    assert_eq!(traj.pose_at(-1.0), traj.poses()[0]);
    assert_eq!(traj.pose_at(9.0), traj.poses()[2]);
    let v = traj.pose_velocity_at(2.0).expect("known");
    assert!((v[1] - 10.0).abs() < 1e-12);
}

#[test]
fn csv_errors_name_the_line() {
    let bad_number = "t,x,y,z,roll,pitch,yaw\n0,0,0,350,0,0,0\n1,0,zz,350,0,0,0\n";
    let err = CsvTrajectory::from_reader(bad_number.as_bytes()).expect_err("bad field");
    assert!(
        matches!(
            err,
            TrajectoryError::Field {
                line: 3,
                column: "y",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().starts_with("line 3"));

    let unordered = "t,x,y,z,roll,pitch,yaw\n0,0,0,350,0,0,0\n2,0,0,350,0,0,0\n1,0,0,350,0,0,0\n";
    let err = CsvTrajectory::from_reader(unordered.as_bytes()).expect_err("unordered");
    assert!(
        matches!(err, TrajectoryError::NotTimeOrdered { line: 4, .. }),
        "{err}"
    );

    let short_row = "t,x,y,z,roll,pitch,yaw\n0,0,0,350,0,0\n";
    let err = CsvTrajectory::from_reader(short_row.as_bytes()).expect_err("short row");
    assert!(matches!(err, TrajectoryError::Row { line: 2, .. }), "{err}");
    assert_eq!(err.kind(), ErrorKind::Format);
}

#[test]
fn csv_rows_no_plate_can_have_are_refused_naming_the_line_and_value() {
    use crate::pose::PoseError;
    let header = "t,x,y,z,roll,pitch,yaw\n0,0,0,350,0,0,0\n";
    for (row, want) in [
        (
            "1,0,0,-350,0,0,0",
            "line 3: pose z -350 mm is at or below the base",
        ),
        (
            "1,0,0,0,0,0,0",
            "line 3: pose z 0 mm is at or below the base",
        ),
        (
            "1,0,0,350,0,0,1e308",
            "line 3: pose yaw 1e308° is beyond ±180°",
        ),
        (
            "1,0,0,350,-180.5,0,0",
            "line 3: pose roll -180.5° is beyond ±180°",
        ),
        (
            "1,0,0,350,0,200,0",
            "line 3: pose pitch 200° is beyond ±180°",
        ),
    ] {
        let text = format!("{header}{row}\n");
        let err = CsvTrajectory::from_reader(text.as_bytes()).expect_err(row);
        assert!(
            matches!(
                err,
                TrajectoryError::Pose {
                    line: 3,
                    source: PoseError::BelowBase { .. } | PoseError::AngleOutOfRange { .. }
                }
            ),
            "{row}: {err:?}"
        );
        assert!(err.to_string().starts_with(want), "{row}: {err}");
        assert_eq!(err.kind(), ErrorKind::Format);
    }
    // Half a turn either way is a pose's angle.
    let edge = format!("{header}1,0,0,350,180,-180,180\n");
    assert!(CsvTrajectory::from_reader(edge.as_bytes()).is_ok());
}

#[test]
fn csv_with_a_wrong_header_or_no_rows_is_refused() {
    let err = CsvTrajectory::from_reader("t,x,y,z,yaw,pitch,roll\n0,0,0,0,0,0,0\n".as_bytes())
        .expect_err("wrong header");
    assert!(matches!(err, TrajectoryError::Header { .. }));
    let err =
        CsvTrajectory::from_reader("t,x,y,z,roll,pitch,yaw\n".as_bytes()).expect_err("no rows");
    assert!(matches!(err, TrajectoryError::Empty));
}

#[test]
fn planned_move_keeps_every_leg_within_the_speed_and_acceleration_limits_and_uses_them() {
    // Each move is bound by one limit, the other set out of reach.
    let (v, _) = measured_peaks(&plan(0.5, limits(30.0, 1e4)));
    let (_, a) = measured_peaks(&plan(0.0, limits(1e4, 50.0)));
    // (what, peak, limit, share of the limit allowed above it, share that must be reached)
    for (what, peak, limit, allowed, reached) in [
        ("speed, mm/s", v, 30.0, 1.005, 0.99),
        ("acceleration, mm/s²", a, 50.0, 1.01, 0.98),
    ] {
        assert!(peak <= limit * allowed, "peak leg {what}: {peak}");
        assert!(
            peak >= limit * reached,
            "the move is not the shortest: peak leg {what}: {peak}"
        );
    }
}

#[test]
fn planned_move_ends_exactly_at_the_target_and_starts_at_the_start() {
    let plan = plan(1.0, MODERATE);
    assert_eq!(plan.pose_at(0.0), home());
    assert_eq!(plan.pose_at(1.0), home());
    assert_eq!(plan.pose_at(plan.duration()), target());
    assert_eq!(plan.pose_at(plan.duration() + 5.0), target());
    let end = plan.leg_motion_at(plan.duration()).expect("known");
    assert!(
        end.velocity.iter().all(|v| v.abs() < 1e-9),
        "all legs arrive together"
    );
}

#[test]
fn planned_move_follows_the_straight_line_between_its_endpoints() {
    let plan = plan(0.0, MODERATE);
    let (a, b) = (home().to_array(), target().to_array());
    for k in 1..20 {
        let p = plan
            .pose_at(plan.duration() * f64::from(k) / 20.0)
            .to_array();
        // One common fraction for every component: the pose lies on the segment.
        let s = (p[0] - a[0]) / (b[0] - a[0]);
        assert!((0.0..=1.0).contains(&s));
        for i in 0..6 {
            assert!(
                (p[i] - (a[i] + s * (b[i] - a[i]))).abs() < 1e-9,
                "component {i}"
            );
        }
    }
}

#[test]
fn planned_leg_motion_matches_the_derivative_of_the_ik() {
    let plan = plan(0.0, MODERATE);
    let h = 1e-4;
    for k in 1..10 {
        let t = plan.duration() * f64::from(k) / 10.0;
        let motion = plan.leg_motion_at(t).expect("known");
        let before = toy_ik(&plan.pose_at(t - h)).expect("reachable");
        let at = toy_ik(&plan.pose_at(t)).expect("reachable");
        let after = toy_ik(&plan.pose_at(t + h)).expect("reachable");
        for i in 0..LEGS {
            let v = (after[i] - before[i]) / (2.0 * h);
            let acc = (after[i] - 2.0 * at[i] + before[i]) / (h * h);
            assert!(
                (motion.velocity[i] - v).abs() < 1e-2,
                "leg {i} velocity at {t}"
            );
            assert!(
                (motion.acceleration[i] - acc).abs() < 0.5,
                "leg {i} accel at {t}"
            );
        }
    }
}

#[test]
fn planning_reports_where_the_ik_fails() {
    let fails_past_half = |p: &Pose| -> Result<PerLeg, std::fmt::Error> {
        if p.z > 375.0 {
            Err(std::fmt::Error)
        } else {
            toy_ik(p)
        }
    };
    let limits = MODERATE;
    let err =
        PlannedMove::plan(home(), target(), 0.0, limits, &fails_past_half).expect_err("IK fails");
    match err {
        TrajectoryError::Kinematics { fraction, .. } => {
            assert!((0.5..0.52).contains(&fraction), "{fraction}")
        }
        other => panic!("unexpected {other}"),
    }
}

#[test]
fn a_move_to_the_same_pose_takes_no_time() {
    let limits = MODERATE;
    let plan = PlannedMove::plan(home(), home(), 2.0, limits, &toy_ik).expect("plan");
    assert_eq!(plan.move_duration(), 0.0);
    assert_eq!(plan.pose_at(3.0), home());
    assert!(PlannedMove::plan(
        home(),
        home(),
        0.0,
        LegLimits {
            max_speed: 0.0,
            ..limits
        },
        &toy_ik
    )
    .is_err());
}
