//! The follower: each cycle, a jerk-limited time-optimal motion (Ruckig, in leg space) from the
//! current setpoint state to the newest target, within the legs' speed, acceleration and jerk
//! limits; home when the stream is lost.

use rsruckig::prelude::{
    DataArrayOrVec, InputParameter, OutputParameter, Ruckig, RuckigResult, Synchronization,
    ThrowErrorHandler,
};

use crate::config::Config;
use crate::control::designed::full_voltage_limits;
use crate::control::LegSetpoint;
use crate::follow::stream::{Received, TargetFeed};
use crate::follow::workspace::{Target, Workspace};
use crate::geometry::Geometry;
use crate::pose::{PerLeg, Short, LEGS};
use crate::run::safety::StopReason;
use crate::run::SetpointSource;

/// Share of the full-voltage leg speed and acceleration the follower plans with: below 1, so
/// the feedback keeps some voltage to correct errors while the motion runs at its limits.
pub const FOLLOW_LIMIT_SHARE: f64 = 0.8;

/// Default stream timeout, ms: no valid target for this long and the platform goes home.
pub const DEFAULT_STREAM_TIMEOUT_MS: u64 = 500;

/// Longest interval between two targets that still gives a target velocity, s: a sender that
/// paused longer has stopped, it is not moving slowly.
const MAX_VELOCITY_GAP_S: f64 = 0.1;

/// A target's velocity counts while it is younger than this many of the stream's intervals;
/// after that the motion stops at the target instead of carrying on past it.
const STALE_INTERVALS: f64 = 2.5;

/// Share of the speed limit a target velocity may ask for: a target velocity at the limit
/// leaves the motion no room to catch up.
const TARGET_VELOCITY_SHARE: f64 = 0.9;

/// How far ahead a moving target is aimed at, s, and the shortest motion towards any target:
/// long enough for the jerk limit to correct a few tenths of a millimetre on the way.
pub const LEAD_S: f64 = 0.1;

/// Leg speed, acceleration and jerk limits of the follower's motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowLimits {
    /// mm/s.
    pub max_speed: f64,
    /// mm/s².
    pub max_acceleration: f64,
    /// mm/s³.
    pub max_jerk: f64,
}

/// The lowest limits a follower may be given: 1 mm/s, 1 mm/s², 1 mm/s³. Below them a motion
/// across the stroke takes minutes, and far below them (1e-300) the motion cannot be computed
/// at all: the follower holds where it is and never moves.
pub const MIN_FOLLOW_LIMITS: FollowLimits = FollowLimits {
    max_speed: 1.0,
    max_acceleration: 1.0,
    max_jerk: 1.0,
};

/// A follow limit outside what the legs can do.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("{name} {} {unit} is outside the {} to {} {unit} the legs can do", Short(*value), Short(*min), Short(*max))]
pub struct FollowLimitError {
    /// Which limit: `max_speed`, `max_acceleration` or `max_jerk`.
    pub name: &'static str,
    /// The value given.
    pub value: f64,
    /// The lowest allowed ([`MIN_FOLLOW_LIMITS`]).
    pub min: f64,
    /// The highest allowed ([`FollowLimits::highest`]).
    pub max: f64,
    /// Its unit.
    pub unit: &'static str,
}

impl FollowLimits {
    /// From the config's actuator model: [`FOLLOW_LIMIT_SHARE`] of the full-voltage speed
    /// and acceleration (eqs. 9 and 14), and the jerk at which the first-order part of eq. 9
    /// (pole `a`) builds that acceleration up: `a` times it.
    pub fn for_config(config: &Config) -> Self {
        let highest = Self::highest(config);
        let max_acceleration = FOLLOW_LIMIT_SHARE * highest.max_acceleration;
        Self {
            max_speed: FOLLOW_LIMIT_SHARE * highest.max_speed,
            max_acceleration,
            max_jerk: config.actuator_model().a * max_acceleration,
        }
    }

    /// The highest limits the legs of `config` can meet: the full-voltage speed and
    /// acceleration of the actuator model (eqs. 9 and 14), and `a` times that acceleration
    /// for the jerk (eq. 9's first-order part builds its acceleration up at that rate).
    pub fn highest(config: &Config) -> Self {
        let model = config.actuator_model();
        let full = full_voltage_limits(&config.actuator, &model);
        Self {
            max_speed: full.max_speed,
            max_acceleration: full.max_acceleration,
            max_jerk: model.a * full.max_acceleration,
        }
    }

    /// The limits of `config` ([`FollowLimits::for_config`]) with those given in place of
    /// its defaults, checked ([`FollowLimits::check`]); the jerk, when not given, is the
    /// model's pole `a` times the acceleration limit.
    pub fn with_overrides(
        config: &Config,
        max_speed: Option<f64>,
        max_acceleration: Option<f64>,
        max_jerk: Option<f64>,
    ) -> Result<Self, FollowLimitError> {
        let defaults = Self::for_config(config);
        let max_acceleration = max_acceleration.unwrap_or(defaults.max_acceleration);
        let limits = Self {
            max_speed: max_speed.unwrap_or(defaults.max_speed),
            max_acceleration,
            max_jerk: max_jerk.unwrap_or(config.actuator_model().a * max_acceleration),
        };
        limits.check(config)?;
        Ok(limits)
    }

    /// Checks every limit lies within [`MIN_FOLLOW_LIMITS`] and [`FollowLimits::highest`] of
    /// `config`, naming the first that does not (a NaN one too).
    pub fn check(&self, config: &Config) -> Result<(), FollowLimitError> {
        let highest = Self::highest(config);
        let lowest = MIN_FOLLOW_LIMITS;
        for (name, value, min, max, unit) in [
            (
                "max_speed",
                self.max_speed,
                lowest.max_speed,
                highest.max_speed,
                "mm/s",
            ),
            (
                "max_acceleration",
                self.max_acceleration,
                lowest.max_acceleration,
                highest.max_acceleration,
                "mm/s²",
            ),
            (
                "max_jerk",
                self.max_jerk,
                lowest.max_jerk,
                highest.max_jerk,
                "mm/s³",
            ),
        ] {
            if !(min..=max).contains(&value) {
                return Err(FollowLimitError {
                    name,
                    value,
                    min,
                    max,
                    unit,
                });
            }
        }
        Ok(())
    }
}

/// Where the follower is with its stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamState {
    /// No valid target yet: holding home.
    Waiting,
    /// Following the newest target.
    Following,
    /// No valid target for the stream timeout: going home and holding there.
    Lost,
}

/// What the follower counted over a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FollowCounters {
    /// Targets the control loop took from the stream (the newest of each cycle).
    pub targets_taken: u64,
    /// Times the stream was lost (the platform went home).
    pub losses: u64,
    /// Times a lost stream came back.
    pub resumed: u64,
    /// Cycles whose motion could not be computed and held the setpoint instead.
    pub trajectory_errors: u64,
}

/// A [`SetpointSource`] that follows the targets of a [`TargetFeed`].
pub struct Follower<F: TargetFeed> {
    feed: F,
    geometry: Geometry,
    stroke_bounds: (f64, f64),
    otg: Ruckig<LEGS, ThrowErrorHandler>,
    input: InputParameter<LEGS>,
    output: OutputParameter<LEGS>,
    home: Target,
    limits: FollowLimits,
    timeout_s: f64,
    period_s: f64,
    last_t: Option<f64>,
    target: Target,
    /// Loop time at which the newest target was taken, s.
    taken_at: Option<f64>,
    previous: Option<Received>,
    target_velocity: PerLeg,
    /// Smoothed interval between targets, s.
    interval_s: f64,
    state: StreamState,
    counters: FollowCounters,
}

impl<F: TargetFeed> Follower<F> {
    /// A follower of `feed` on `workspace`, starting at rest at home, cycling every
    /// `period_s`.
    pub fn new(
        feed: F,
        workspace: &Workspace,
        limits: FollowLimits,
        timeout_s: f64,
        period_s: f64,
    ) -> Self {
        let home = workspace.home();
        let (low, high) = workspace.stroke_bounds();
        let mut input = InputParameter::<LEGS>::new(None);
        for k in 0..LEGS {
            input.current_position[k] = home.strokes[k];
            input.target_position[k] = home.strokes[k];
            input.max_velocity[k] = limits.max_speed;
            input.max_acceleration[k] = limits.max_acceleration;
            input.max_jerk[k] = limits.max_jerk;
        }
        // Each leg follows its own profile, not stretched to the slowest leg's.
        input.synchronization = Synchronization::Time;
        input.minimum_duration = Some(LEAD_S);
        // Position limits keep the motion itself inside the stroke, not only its targets.
        input.min_position = Some(DataArrayOrVec::new(None, low));
        input.max_position = Some(DataArrayOrVec::new(None, high));
        Self {
            feed,
            geometry: *workspace.geometry(),
            stroke_bounds: (low, high),
            otg: Ruckig::new(None, period_s),
            input,
            output: OutputParameter::new(None),
            home,
            limits,
            timeout_s,
            period_s,
            last_t: None,
            target: home,
            taken_at: None,
            previous: None,
            target_velocity: [0.0; LEGS],
            interval_s: period_s,
            state: StreamState::Waiting,
            counters: FollowCounters::default(),
        }
    }

    /// The target the motion is heading for now.
    pub fn target(&self) -> &Target {
        &self.target
    }

    /// Where the follower is with its stream.
    pub fn state(&self) -> StreamState {
        self.state
    }

    /// What the follower counted so far.
    pub fn counters(&self) -> FollowCounters {
        self.counters
    }

    /// The feed, e.g. for its statistics after the run.
    pub fn feed(&self) -> &F {
        &self.feed
    }

    fn take(&mut self, received: Received, t: f64) {
        self.counters.targets_taken += 1;
        let limit = TARGET_VELOCITY_SHARE * self.limits.max_speed;
        self.target_velocity = match self.previous {
            Some(p) if received.at_s > p.at_s && received.at_s - p.at_s <= MAX_VELOCITY_GAP_S => {
                let dt = received.at_s - p.at_s;
                self.interval_s += 0.2 * (dt - self.interval_s);
                std::array::from_fn(|k| {
                    ((received.target.strokes[k] - p.target.strokes[k]) / dt).clamp(-limit, limit)
                })
            }
            _ => [0.0; LEGS],
        };
        self.previous = Some(received);
        self.target = received.target;
        self.taken_at = Some(t);
        if self.state == StreamState::Lost {
            self.counters.resumed += 1;
            tracing::info!("stream resumed");
        }
        self.state = StreamState::Following;
    }

    /// The motion's target position and velocity for this cycle at loop time `t`.
    fn aim(&mut self, t: f64) -> (PerLeg, PerLeg) {
        let Some(taken_at) = self.taken_at else {
            return (self.home.strokes, [0.0; LEGS]);
        };
        let age = t - taken_at;
        if age > self.timeout_s {
            if self.state != StreamState::Lost {
                self.counters.losses += 1;
                self.state = StreamState::Lost;
                tracing::warn!(age_s = age, "stream lost: going home");
            }
            self.target = self.home;
            self.previous = None;
            return (self.home.strokes, [0.0; LEGS]);
        }
        let stale = age > (STALE_INTERVALS * self.interval_s).max(2.0 * self.period_s);
        if stale {
            // The sender paused: stop at its last target rather than carry on past it.
            return (self.target.strokes, [0.0; LEGS]);
        }
        // A moving target is aimed at where it will be LEAD_S from now, at its velocity, over
        // at least LEAD_S: a target already in step with the motion is then met by carrying on
        // at its velocity. Aiming at where it is now would ask to match its velocity at a
        // point a few µm ahead, which the jerk limit cannot do in the time it takes to get
        // there: the only profile left overshoots and loops back, a dip of millimetres.
        let (low, high) = self.stroke_bounds;
        let position = std::array::from_fn(|k| {
            (self.target.strokes[k] + self.target_velocity[k] * (age + LEAD_S)).clamp(low, high)
        });
        (position, self.target_velocity)
    }

    fn plan(&mut self, position: &PerLeg, velocity: &PerLeg) -> bool {
        self.input.target_position.copy_from_slice(position);
        self.input.target_velocity.copy_from_slice(velocity);
        matches!(
            self.otg.update(&self.input, &mut self.output),
            Ok(RuckigResult::Working | RuckigResult::Finished)
        )
    }
}

impl<F: TargetFeed> SetpointSource for Follower<F> {
    fn setpoint(&mut self, t: f64) -> Result<LegSetpoint, StopReason> {
        // The motion advances by the time that really passed: a late cycle does not slow it.
        let dt = self.last_t.map_or(self.period_s, |last| {
            (t - last).clamp(0.25 * self.period_s, 4.0 * self.period_s)
        });
        self.last_t = Some(t);
        self.otg.delta_time = dt;
        if let Some(received) = self.feed.newest(t) {
            self.take(received, t);
        }
        let (position, velocity) = self.aim(t);
        // A target velocity the limits cannot meet from here: aim to stop at the target; if even
        // that fails, hold the current setpoint.
        if !(self.plan(&position, &velocity) || self.plan(&position, &[0.0; LEGS])) {
            self.counters.trajectory_errors += 1;
            tracing::warn!("follow motion could not be computed: holding the setpoint");
            let here: PerLeg = std::array::from_fn(|k| self.input.current_position[k]);
            self.output.new_position.copy_from_slice(&here);
            self.output.new_velocity.copy_from_slice(&[0.0; LEGS]);
            self.output.new_acceleration.copy_from_slice(&[0.0; LEGS]);
        }
        self.output.pass_to_input(&mut self.input);
        let length: PerLeg = std::array::from_fn(|k| self.output.new_position[k]);
        // The last guard before the legs: a setpoint outside the stroke stops the run.
        self.geometry
            .check_strokes(&length)
            .map_err(|source| StopReason::SetpointOutOfStroke { time_s: t, source })?;
        Ok(LegSetpoint {
            length,
            velocity: Some(std::array::from_fn(|k| self.output.new_velocity[k])),
            acceleration: Some(std::array::from_fn(|k| self.output.new_acceleration[k])),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::follow::parse::InputKind;
    use crate::follow::stream::Ingest;
    use crate::follow::workspace::{OutOfWorkspace, DEFAULT_MAX_JOINT_ANGLE_DEG};

    /// Datagrams handed to an ingest at their times, as a receiver thread would.
    struct Scheduled {
        datagrams: Vec<(f64, String)>,
        next: usize,
        ingest: Ingest,
        feed: crate::follow::stream::SharedFeed,
    }

    impl TargetFeed for Scheduled {
        fn newest(&mut self, t_s: f64) -> Option<Received> {
            while let Some((at, text)) = self.datagrams.get(self.next) {
                if *at > t_s {
                    break;
                }
                let _ = self.ingest.take(text.as_bytes(), *at);
                self.next += 1;
            }
            self.feed.newest(t_s)
        }
    }

    const PERIOD_S: f64 = 0.01;

    fn follower(datagrams: Vec<(f64, String)>) -> (Follower<Scheduled>, Workspace) {
        follower_with(datagrams, FollowLimits::for_config(&Config::shipped()))
    }

    fn follower_with(
        datagrams: Vec<(f64, String)>,
        limits: FollowLimits,
    ) -> (Follower<Scheduled>, Workspace) {
        let config = Config::shipped();
        let workspace = Workspace::new(
            config.geometry().unwrap(),
            DEFAULT_MAX_JOINT_ANGLE_DEG,
            InputKind::Pose,
            false,
            OutOfWorkspace::Clamp,
        )
        .unwrap();
        let ingest = Ingest::new(workspace.clone(), InputKind::Pose);
        let feed = Scheduled {
            datagrams,
            next: 0,
            feed: ingest.feed(),
            ingest,
        };
        (
            Follower::new(feed, &workspace, limits, 0.5, PERIOD_S),
            workspace,
        )
    }

    fn heave(offset_mm: f64) -> String {
        format!("0,0,{offset_mm},0,0,0")
    }

    #[test]
    fn the_motion_stays_within_the_limits_reaches_the_target_and_goes_home_when_the_stream_stops() {
        // A 30 mm jump held for 1.5 s by a 50 Hz stream, with garbage in between; then silence.
        let mut datagrams = Vec::new();
        for k in 0..75 {
            let t = k as f64 * 0.02;
            datagrams.push((t, heave(30.0)));
            datagrams.push((t + 0.001, "0,0,nan,0,0,0".to_owned()));
            datagrams.push((t + 0.002, "0,0,300".to_owned()));
        }
        let (mut f, workspace) = follower(datagrams);
        let limits = f.limits;
        let home = workspace.home().strokes;
        let target = workspace
            .target(&[0.0, 0.0, 30.0, 0.0, 0.0, 0.0])
            .unwrap()
            .0;
        let mut previous = home;
        let mut at_target = None;
        for k in 0..400 {
            let t = k as f64 * PERIOD_S;
            let s = f.setpoint(t).unwrap();
            let v = s.velocity.unwrap();
            let a = s.acceleration.unwrap();
            for leg in 0..LEGS {
                assert!(
                    v[leg].abs() <= limits.max_speed * (1.0 + 1e-9),
                    "speed {v:?}"
                );
                assert!(
                    a[leg].abs() <= limits.max_acceleration * (1.0 + 1e-9),
                    "accel {a:?}"
                );
                // Between two setpoints the step is within the speed limit too.
                assert!(
                    (s.length[leg] - previous[leg]).abs() <= limits.max_speed * PERIOD_S + 1e-9
                );
            }
            previous = s.length;
            if t < 1.5 && at_target.is_none() && (s.length[0] - target.strokes[0]).abs() < 0.01 {
                at_target = Some(t);
            }
            if t == 1.4 {
                assert_eq!(f.state(), StreamState::Following);
            }
        }
        assert!(
            at_target.is_some(),
            "the jump was reached while the stream ran"
        );
        // 0.5 s after the last datagram the stream is lost, and the motion ended at home.
        assert_eq!(f.state(), StreamState::Lost);
        assert_eq!(f.counters().losses, 1);
        for leg in 0..LEGS {
            assert!((previous[leg] - home[leg]).abs() < 1e-6, "{previous:?}");
        }
        let stats = f.feed().ingest.shared().stats();
        assert_eq!(stats.accepted, 75);
        assert_eq!(stats.rejected_total(), 150);
    }

    #[test]
    fn a_stream_that_resumes_after_a_loss_is_followed_again() {
        let mut datagrams: Vec<(f64, String)> =
            (0..10).map(|k| (k as f64 * 0.02, heave(10.0))).collect();
        datagrams.extend((0..100).map(|k| (2.0 + k as f64 * 0.02, heave(-10.0))));
        let (mut f, workspace) = follower(datagrams);
        let mut last = [0.0; LEGS];
        for k in 0..400 {
            last = f.setpoint(k as f64 * PERIOD_S).unwrap().length;
            if k == 190 {
                assert_eq!(f.state(), StreamState::Lost);
            }
        }
        assert_eq!(f.state(), StreamState::Following);
        assert_eq!(f.counters().resumed, 1);
        let target = workspace
            .target(&[0.0, 0.0, -10.0, 0.0, 0.0, 0.0])
            .unwrap()
            .0;
        for leg in 0..LEGS {
            assert!((last[leg] - target.strokes[leg]).abs() < 1e-3, "{last:?}");
        }
    }

    #[test]
    fn the_bounds_are_the_models_full_voltage_figures_and_hold_the_defaults() {
        let config = Config::shipped();
        let model = config.actuator_model();
        let full = full_voltage_limits(&config.actuator, &model);
        let highest = FollowLimits::highest(&config);
        assert_eq!(highest.max_speed, full.max_speed);
        assert_eq!(highest.max_acceleration, full.max_acceleration);
        assert_eq!(highest.max_jerk, model.a * full.max_acceleration);
        // The shipped plant: about 59 mm/s, 752 mm/s², 9620 mm/s³.
        assert!((55.0..65.0).contains(&highest.max_speed), "{highest:?}");
        let defaults = FollowLimits::for_config(&config);
        assert_eq!(defaults.check(&config), Ok(()));
        assert_eq!(highest.check(&config), Ok(()));
        assert_eq!(MIN_FOLLOW_LIMITS.check(&config), Ok(()));
        assert_eq!(
            FollowLimits::with_overrides(&config, None, None, None),
            Ok(defaults)
        );
        // A given acceleration carries the default jerk with it.
        let slow = FollowLimits::with_overrides(&config, Some(10.0), Some(100.0), None).unwrap();
        assert_eq!(
            slow,
            FollowLimits {
                max_speed: 10.0,
                max_acceleration: 100.0,
                max_jerk: model.a * 100.0,
            }
        );
    }

    #[test]
    fn a_limit_the_legs_cannot_meet_is_refused_naming_it_and_the_range() {
        let config = Config::shipped();
        let highest = FollowLimits::highest(&config);
        let bad = [
            1e308,
            1e12,
            1e9,
            1e6,
            1e-300,
            0.999,
            0.0,
            -1.0,
            f64::NAN,
            f64::INFINITY,
        ];
        for (k, name) in ["max_speed", "max_acceleration", "max_jerk"]
            .into_iter()
            .enumerate()
        {
            let high = [
                highest.max_speed,
                highest.max_acceleration,
                highest.max_jerk,
            ][k];
            for value in bad.into_iter().chain([high * (1.0 + 1e-12)]) {
                let mut given = [None; 3];
                given[k] = Some(value);
                let err = FollowLimits::with_overrides(&config, given[0], given[1], given[2])
                    .unwrap_err();
                assert_eq!(err.name, name, "{value}");
                assert_eq!((err.min, err.max), (1.0, high), "{name}");
                assert!(err.value == value || value.is_nan(), "{err:?}");
            }
            for value in [1.0, high] {
                let mut given = [None; 3];
                given[k] = Some(value);
                // A low acceleration brings the default jerk down with it, still in range.
                assert!(
                    FollowLimits::with_overrides(&config, given[0], given[1], given[2]).is_ok(),
                    "{name} {value}"
                );
            }
        }
        let err = FollowLimits::with_overrides(&config, Some(1e308), None, None).unwrap_err();
        let text = err.to_string();
        assert!(
            text.starts_with("max_speed 1e308 mm/s is outside the 1 to 5")
                && text.ends_with(" mm/s the legs can do"),
            "{text}"
        );
    }

    /// Cycles the follower runs towards a 10 mm heave held by a 50 Hz stream, and the largest
    /// distance any leg's setpoint went from home.
    fn run_towards_a_heave(limits: FollowLimits, cycles: usize) -> (FollowCounters, f64) {
        let datagrams = (0..(cycles / 2))
            .map(|k| (k as f64 * 0.02, heave(10.0)))
            .collect();
        let (mut f, workspace) = follower_with(datagrams, limits);
        let home = workspace.home().strokes;
        let mut moved = 0.0_f64;
        for k in 0..cycles {
            let s = f.setpoint(k as f64 * PERIOD_S).unwrap();
            for (now, at_home) in s.length.iter().zip(&home) {
                moved = moved.max((now - at_home).abs());
            }
        }
        (f.counters(), moved)
    }

    #[test]
    fn the_motion_is_computed_and_moves_at_every_corner_of_the_bounds() {
        let config = Config::shipped();
        let (low, high) = (MIN_FOLLOW_LIMITS, FollowLimits::highest(&config));
        for corner in 0..8 {
            let pick = |bit: usize, l: f64, h: f64| if corner & bit == 0 { l } else { h };
            let limits = FollowLimits {
                max_speed: pick(1, low.max_speed, high.max_speed),
                max_acceleration: pick(2, low.max_acceleration, high.max_acceleration),
                max_jerk: pick(4, low.max_jerk, high.max_jerk),
            };
            let (counters, moved) = run_towards_a_heave(limits, 200);
            assert_eq!(counters.trajectory_errors, 0, "{limits:?}");
            assert!(moved > 0.01, "{limits:?}: moved {moved} mm");
        }
    }

    #[test]
    fn far_below_the_lowest_bound_the_motion_cannot_be_computed_and_never_moves() {
        // What the lower bound keeps out: the motion holds the setpoint every cycle.
        let limits = FollowLimits {
            max_jerk: 1e-300,
            ..FollowLimits::for_config(&Config::shipped())
        };
        let (counters, moved) = run_towards_a_heave(limits, 50);
        assert!(counters.trajectory_errors > 0, "{counters:?}");
        assert!(moved < 1e-9, "{moved}");
    }
}
