//! What a `follow` executes, decided once before any I/O as a run's plan is: the control law
//! of the followed stream and the limits of the motion towards its targets.

use crate::config::Config;
use crate::control::designed::DesignedController;
use crate::follow::FollowLimits;
use crate::plan::{check_link_for, near_limit_params, ControllerChoice, PlanError};
use crate::run::RunOptions;

/// Everything a follow is asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowRequest {
    /// The control law; every choice but [`ControllerChoice::Plain`] gets the motion's
    /// velocity and acceleration feed-forward.
    pub controller: ControllerChoice,
    /// Length of the follow, s; infinite: until a stop.
    pub duration_s: f64,
    /// The encoders already count absolutely (after `home`).
    pub homed: bool,
    /// Leg speed limit in place of the default share of the full-voltage speed, mm/s.
    pub max_speed: Option<f64>,
    /// Leg acceleration limit in place of the default, mm/s².
    pub max_acceleration: Option<f64>,
    /// Leg jerk limit in place of the default, mm/s³.
    pub max_jerk: Option<f64>,
}

/// The options and motion limits of a follow, and what was decided on the way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowPlan {
    /// Gains, feed-forward, duration.
    pub options: RunOptions,
    /// The follower's leg limits.
    pub limits: FollowLimits,
    /// The designed controller, when it was chosen.
    pub designed: Option<DesignedController>,
}

/// The options and limits that carry out `request` on `config`, its link checked for the
/// cycle the law runs.
pub fn plan_follow(config: &Config, request: &FollowRequest) -> Result<FollowPlan, PlanError> {
    check_link_for(config, request.controller)?;
    let limits = FollowLimits::with_overrides(
        config,
        request.max_speed,
        request.max_acceleration,
        request.max_jerk,
    )?;
    let mut options = RunOptions::with_config_gains(config, request.duration_s)?;
    options.homed = request.homed;
    let designed = match request.controller {
        ControllerChoice::Designed | ControllerChoice::NearLimit => {
            Some(DesignedController::for_config(config)?)
        }
        ControllerChoice::ConfigGains | ControllerChoice::Plain(_) => None,
    };
    if let Some(d) = &designed {
        options.gains = d.gains;
        options.feed_forward = Some(d.feed_forward()?);
    }
    if let ControllerChoice::Plain(gains) = request.controller {
        options.gains = gains;
        options.feed_forward = None;
    }
    if request.controller == ControllerChoice::NearLimit {
        options.near_limit = Some(near_limit_params(config));
    }
    Ok(FollowPlan {
        options,
        limits,
        designed,
    })
}
