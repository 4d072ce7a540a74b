//! The plans of runs and follows on the shipped config.

use super::*;
use crate::control::designed::DesignedController;
use crate::control::Gains;
use crate::motion::MOVE_LIMITS;
use crate::run::link::operation_worst_case;

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

fn shipped() -> Config {
    Config::load(SHIPPED).unwrap()
}

fn request(motion: Motion, controller: ControllerChoice) -> RunRequest {
    RunRequest {
        motion,
        controller,
        max_speed: None,
        max_acceleration: None,
        duration_s: 10.0,
        homed: false,
    }
}

/// Gains of a plain eq. 17 plan.
const PLAIN_GAINS: Gains = Gains {
    kp: 1.0,
    ki: 0.1,
    kd: 0.01,
};

/// The error of a plan that must be refused.
fn refused(planned: Result<RunPlan, PlanError>) -> PlanError {
    planned.err().expect("refused")
}

fn dz(mm: f64) -> Motion {
    Motion::Step([0.0, 0.0, mm, 0.0, 0.0, 0.0])
}

#[test]
fn a_designed_step_is_a_planned_move_with_both_feed_forward_terms() {
    let config = shipped();
    let home = config.geometry().unwrap().home_pose();
    let plan = plan(&config, &request(dz(50.0), ControllerChoice::Designed)).unwrap();
    let t = plan.trajectory.as_ref();
    assert_eq!(t.pose_at(0.0), home);
    assert_eq!(t.pose_at(t.duration()).z, home.z + 50.0);
    let move_s = plan.planned_move_s.unwrap();
    assert!(move_s > 0.5 && move_s < 1.5, "{move_s}");
    let motion = t.leg_motion_at(move_s / 4.0).unwrap();
    assert!(motion.acceleration.iter().all(|a| a.abs() > 1.0));
    let designed = plan.designed.unwrap();
    assert_eq!(plan.options.gains, designed.gains);
    assert_eq!(plan.limits, Some(designed.limits));
    assert_eq!(plan.options.duration_s, 10.0);
    assert!(!plan.options.homed);
    // u_ff = (a·v + acc)/k2: both the velocity and the acceleration terms are there.
    let ff = plan.options.feed_forward.unwrap();
    let m = config.actuator_model();
    assert!((ff.voltage(1.0, 0.0) - m.a / m.k2).abs() < 1e-12);
    assert!((ff.voltage(0.0, 1.0) - 1.0 / m.k2).abs() < 1e-12);
}

#[test]
fn config_gains_keep_a_raw_step_and_plain_gains_have_no_feed_forward() {
    let config = shipped();
    let raw = plan(&config, &request(dz(50.0), ControllerChoice::ConfigGains)).unwrap();
    assert!(raw.planned_move_s.is_none() && raw.designed.is_none());
    assert_eq!(raw.trajectory.pose_at(0.0).z, raw.trajectory.pose_at(5.0).z);
    assert_eq!(raw.options.gains.kp, config.control.kp);
    assert!(raw.options.feed_forward.is_some());
    let gains = PLAIN_GAINS;
    let plain = plan(&config, &request(dz(50.0), ControllerChoice::Plain(gains))).unwrap();
    assert_eq!(plain.options.gains, gains);
    assert!(plain.options.feed_forward.is_none());
}

#[test]
fn a_move_starts_at_home_arrives_at_its_target_and_keeps_the_default_limits() {
    let config = shipped();
    let home = config.geometry().unwrap().home_pose();
    let to = Pose::new(10.0, 0.0, 360.0, 0.0, 0.0, 0.05);
    let plan = plan(
        &config,
        &request(Motion::MoveTo(to), ControllerChoice::ConfigGains),
    )
    .unwrap();
    let t = plan.trajectory.as_ref();
    assert_eq!(t.pose_at(0.0), home);
    assert_eq!(t.pose_at(t.duration() + 1.0), to);
    assert!(plan.planned_move_s.unwrap() > 0.0);
    assert_eq!(plan.limits, Some(MOVE_LIMITS));
}

#[test]
fn an_unreachable_target_is_refused_as_unreachable() {
    for controller in [ControllerChoice::Designed, ControllerChoice::ConfigGains] {
        let err = refused(plan(&shipped(), &request(dz(500.0), controller)));
        assert_eq!(err.kind(), PlanErrorKind::Unreachable, "{err}");
    }
}

#[test]
fn a_duration_that_is_not_finite_positive_and_bounded_is_refused() {
    for d in [f64::INFINITY, f64::NAN, 0.0, -1.0, 1e9, MAX_RUN_S + 1.0] {
        let mut r = request(dz(50.0), ControllerChoice::Designed);
        r.duration_s = d;
        let err = refused(plan(&shipped(), &r));
        assert!(matches!(err, PlanError::Duration(_)), "{d}: {err}");
    }
    let mut r = request(dz(50.0), ControllerChoice::Designed);
    r.duration_s = MAX_RUN_S;
    assert!(plan(&shipped(), &r).is_ok());
}

#[test]
fn leg_limits_apply_only_to_a_planned_move_and_must_be_positive() {
    let mut r = request(dz(50.0), ControllerChoice::ConfigGains);
    r.max_speed = Some(20.0);
    let err = refused(plan(&shipped(), &r));
    assert!(matches!(err, PlanError::LimitsWithoutPlannedMove), "{err}");
    let mut r = request(dz(50.0), ControllerChoice::Designed);
    r.max_acceleration = Some(f64::NAN);
    let err = refused(plan(&shipped(), &r));
    assert!(matches!(err, PlanError::InvalidLimit { .. }), "{err}");
    // One limit given keeps the designed default for the other.
    let mut r = request(dz(50.0), ControllerChoice::Designed);
    r.max_speed = Some(10.0);
    let slow = plan(&shipped(), &r).unwrap();
    let default = plan(&shipped(), &request(dz(50.0), ControllerChoice::Designed)).unwrap();
    let (l, d) = (slow.limits.unwrap(), default.limits.unwrap());
    assert_eq!(l.max_speed, 10.0);
    assert_eq!(l.max_acceleration, d.max_acceleration);
    assert!(slow.planned_move_s.unwrap() > 2.0 * default.planned_move_s.unwrap());
}

#[test]
fn a_rate_above_what_the_shared_link_carries_is_refused_naming_both_numbers() {
    let text = std::fs::read_to_string(SHIPPED).unwrap().replacen(
        "rate_hz = 100.0",
        "rate_hz = 1000000.0",
        1,
    );
    let config = Config::from_toml_str(&text).unwrap();
    let err = refused(plan(
        &config,
        &request(dz(50.0), ControllerChoice::Designed),
    ));
    let PlanError::LinkTooSlow {
        limit_hz,
        byte_times,
        ..
    } = err
    else {
        panic!("{err}");
    };
    // 3 × (cmd 78: 2 + 10 bytes, cmd 34: 8 + 1) = 63 bytes, of which the first two acks
    // travel while the next duty frame goes out: 61 byte times = 5.30 ms at 115200 baud.
    assert_eq!(byte_times, 61);
    assert!((limit_hz - 188.85).abs() < 0.01, "{limit_hz}");
    let text = err.to_string();
    assert!(text.contains("1000000") && text.contains("188.9"), "{text}");
    // One write at a time, every byte costs its own time.
    let mut sequential = config.clone();
    sequential.link.pipelined_writes = false;
    let err = check_link(&sequential).expect_err("refused");
    assert!(err.to_string().contains("182.9"), "{err}");
    // Near-limit's braking cycles may carry cmd 54 (16 bytes) to every controller: 85 byte
    // times, 7.38 ms, so 150 Hz fits the designed cycle but not near-limit's.
    let mut at_150 = shipped();
    at_150.control.rate_hz = 150.0;
    assert!(check_link(&at_150).is_ok());
    let err = check_link_writing(&at_150, true).expect_err("refused");
    let PlanError::LinkTooSlow { byte_times, .. } = err else {
        panic!("{err}");
    };
    assert_eq!(byte_times, 85);
    let near_limit = plan(&at_150, &request(dz(50.0), ControllerChoice::NearLimit));
    assert!(matches!(near_limit, Err(PlanError::LinkTooSlow { .. })));
    assert!(plan(&at_150, &request(dz(50.0), ControllerChoice::Designed)).is_ok());
    // One controller per port carries three times the rate.
    let mut config = config;
    config.set_ports("/dev/a,/dev/b,/dev/c").unwrap();
    config.control.rate_hz = 500.0;
    assert!(check_link(&config).is_ok());
}

#[test]
fn a_given_trajectory_keeps_its_shape_with_each_controllers_gains_and_feed_forward() {
    let config = shipped();
    let home = config.geometry().unwrap().home_pose();
    let sine = || Box::new(crate::motion::Sine::new(home, 2, 5.0, 1.0, 2, 0.5).unwrap());
    let designed =
        plan_trajectory(&config, sine(), ControllerChoice::Designed, 3.0, false).unwrap();
    // Followed as given: no planned move even with the designed controller.
    assert!(designed.planned_move_s.is_none() && designed.limits.is_none());
    assert_eq!(designed.trajectory.pose_at(1.25).z, home.z + 5.0);
    let d = designed.designed.unwrap();
    assert_eq!(designed.options.gains, d.gains);
    assert!(designed.options.feed_forward.is_some());
    let config_gains =
        plan_trajectory(&config, sine(), ControllerChoice::ConfigGains, 3.0, false).unwrap();
    assert_eq!(config_gains.options.gains.kp, config.control.kp);
    assert!(config_gains.options.feed_forward.is_some());
    let gains = PLAIN_GAINS;
    let plain =
        plan_trajectory(&config, sine(), ControllerChoice::Plain(gains), 3.0, false).unwrap();
    assert_eq!(plain.options.gains, gains);
    assert!(plain.options.feed_forward.is_none());
    // A sine out of the legs' stroke is refused before any I/O, as a step is.
    let far = Box::new(crate::motion::Sine::new(home, 2, 500.0, 1.0, 2, 0.0).unwrap());
    let err = refused(plan_trajectory(
        &config,
        far,
        ControllerChoice::Designed,
        3.0,
        false,
    ));
    assert_eq!(err.kind(), PlanErrorKind::Unreachable, "{err}");
    let err = refused(plan_trajectory(
        &config,
        sine(),
        ControllerChoice::Designed,
        0.0,
        false,
    ));
    assert!(matches!(err, PlanError::Duration(_)), "{err}");
}

#[test]
fn the_shipped_link_keeps_a_bus_operations_worst_case_inside_the_command_gap() {
    let config = shipped();
    let worst = operation_worst_case(&config);
    assert_eq!(worst.controllers, 3);
    assert_eq!(worst.attempts, 2);
    assert_eq!(worst.attempt_ms, 22.0);
    assert_eq!(worst.worst_ms(), 132.0);
    check_operation_worst_case(&config).unwrap();
    check_link(&config).unwrap();
}

#[test]
fn an_operation_that_could_outlast_the_command_gap_is_refused_on_a_shared_port_only() {
    let mut config = shipped();
    config.link.timeout_ms = 40;
    match check_link(&config).unwrap_err() {
        PlanError::LinkWorstCase {
            worst, limit_ms, ..
        } => {
            assert_eq!((worst.controllers, worst.attempts, limit_ms), (3, 2, 150));
            assert_eq!(worst.worst_ms(), 252.0);
        }
        other => panic!("expected LinkWorstCase, got {other}"),
    }
    // One port per controller: 1 transaction x 2 attempts x 42 ms = 84 ms.
    config.set_ports("/dev/a,/dev/b,/dev/c").unwrap();
    let worst = operation_worst_case(&config);
    assert_eq!((worst.controllers, worst.worst_ms()), (1, 84.0));
    check_operation_worst_case(&config).unwrap();
    // Back on one port: 23 ms gives 3 x 2 x 25 = 150 ms, at the limit; 24 ms is over.
    config.set_ports("/dev/a").unwrap();
    config.link.timeout_ms = 23;
    check_operation_worst_case(&config).unwrap();
    config.link.timeout_ms = 24;
    assert!(check_operation_worst_case(&config).is_err());
    // The limit is half the serial timeout.
    config.safety.serial_timeout_ms = 400;
    check_operation_worst_case(&config).unwrap();
}

#[test]
fn a_missing_csv_is_a_trajectory_error() {
    let err = refused(plan(
        &shipped(),
        &request(
            Motion::Csv("/nonexistent/t.csv".into()),
            ControllerChoice::ConfigGains,
        ),
    ));
    assert!(matches!(err, PlanError::Trajectory(_)), "{err}");
}

#[test]
fn leg_limits_beyond_what_the_legs_can_do_are_refused_naming_the_limit_and_range() {
    let config = shipped();
    let highest = highest_move_limits(&config);
    let designed = DesignedController::for_config(&config).unwrap().limits;
    // The designed controller's own peaks are within the range.
    assert!(designed.max_speed < highest.max_speed);
    assert!(designed.max_acceleration < highest.max_acceleration);
    for (k, name) in ["max_speed", "max_acceleration"].into_iter().enumerate() {
        let high = [highest.max_speed, highest.max_acceleration][k];
        for value in [1e308, 1e12, 1e6, high * (1.0 + 1e-12), 0.999, 1e-300] {
            let mut r = request(dz(50.0), ControllerChoice::Designed);
            *[&mut r.max_speed, &mut r.max_acceleration][k] = Some(value);
            let err = refused(plan(&config, &r));
            let PlanError::LimitOutOfRange {
                name: named,
                min,
                max,
                ..
            } = err
            else {
                panic!("{value}: {err}");
            };
            assert_eq!((named, min, max), (name, 1.0, high), "{value}");
        }
        for value in [1.0, high] {
            let mut r = request(dz(50.0), ControllerChoice::Designed);
            *[&mut r.max_speed, &mut r.max_acceleration][k] = Some(value);
            assert!(plan(&config, &r).is_ok(), "{name} {value}");
        }
    }
    let mut r = request(dz(50.0), ControllerChoice::Designed);
    r.max_speed = Some(1e308);
    let text = refused(plan(&config, &r)).to_string();
    assert!(
        text.starts_with("leg limit `max_speed` = 1e308 is outside the 1 to 1"),
        "{text}"
    );
}

#[test]
fn a_trajectory_below_the_base_is_refused_before_any_io() {
    // The plate mirrored through the base plane has the same leg lengths as home.
    let dir = std::env::temp_dir().join(format!("plan-below-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("below.csv");
    std::fs::write(
        &path,
        "t,x,y,z,roll,pitch,yaw\n0,0,0,-350,0,0,0\n1,0,0,-350,0,0,0\n",
    )
    .unwrap();
    let err = refused(plan(
        &shipped(),
        &request(Motion::Csv(path), ControllerChoice::ConfigGains),
    ));
    assert!(matches!(err, PlanError::Trajectory(_)), "{err}");
    assert!(err.to_string().contains("line 2"), "{err}");
    assert!(err.to_string().contains("below the base"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn follow_request(controller: ControllerChoice) -> FollowRequest {
    FollowRequest {
        controller,
        duration_s: f64::INFINITY,
        homed: true,
        max_speed: None,
        max_acceleration: None,
        max_jerk: None,
    }
}

#[test]
fn a_follow_plan_takes_the_laws_gains_and_feed_forward_and_checks_its_limits() {
    let config = shipped();
    let by_config = plan_follow(&config, &follow_request(ControllerChoice::ConfigGains)).unwrap();
    assert_eq!(by_config.options.gains.kp, config.control.kp);
    assert!(by_config.options.feed_forward.is_some() && by_config.designed.is_none());
    assert!(by_config.options.homed && by_config.options.duration_s.is_infinite());
    assert_eq!(
        by_config.limits,
        crate::follow::FollowLimits::for_config(&config)
    );
    let near = plan_follow(&config, &follow_request(ControllerChoice::NearLimit)).unwrap();
    let designed = near.designed.unwrap();
    assert_eq!(near.options.gains, designed.gains);
    assert_eq!(near.options.near_limit, Some(near_limit_params(&config)));
    let mut fast = follow_request(ControllerChoice::Designed);
    fast.max_jerk = Some(1e300);
    let err = plan_follow(&config, &fast).expect_err("refused");
    assert!(
        matches!(&err, PlanError::FollowLimit(e) if e.name == "max_jerk"),
        "{err}"
    );
}
