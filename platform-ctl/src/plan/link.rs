//! The link checks a plan makes: a bus operation's worst case within the command gap, and a
//! cycle's bytes within a period on the busiest link.

use crate::config::Config;
use crate::plan::{ControllerChoice, PlanError};
use crate::run::link::{
    busiest_link_with, operation_worst_case, RAMPED_WRITE_COMMAND, WRITE_COMMAND,
};

/// Refuses a control rate whose cycle bytes take longer than a period on the busiest link.
pub fn check_link(config: &Config) -> Result<(), PlanError> {
    check_link_writing(config, false)
}

/// [`check_link_writing`] for the cycle `controller` runs: near-limit's may write cmd 54.
pub(super) fn check_link_for(
    config: &Config,
    controller: ControllerChoice,
) -> Result<(), PlanError> {
    check_link_writing(config, controller == ControllerChoice::NearLimit)
}

/// As [`check_link`], for a cycle whose duty writes may all carry their own duty
/// accelerations (`ramped`: cmd 54, as `--gains near-limit` brakes).
pub fn check_link_writing(config: &Config, ramped: bool) -> Result<(), PlanError> {
    check_operation_worst_case(config)?;
    let write = if ramped {
        RAMPED_WRITE_COMMAND
    } else {
        WRITE_COMMAND
    };
    let limit = busiest_link_with(config, write);
    if config.control.rate_hz > limit.rate_hz {
        return Err(PlanError::LinkTooSlow {
            rate_hz: config.control.rate_hz,
            limit_hz: limit.rate_hz,
            baud: limit.baud,
            byte_times: limit.byte_times(),
            controllers: limit.controllers,
        });
    }
    Ok(())
}

/// Refuses link settings with which one bus operation could outlast the command-gap limit
/// ([`operation_worst_case`]): the loop checks for a stop, a signal or a gap between
/// operations, so it then notices a gap at most that much late, still before the controllers'
/// own serial timeout.
pub fn check_operation_worst_case(config: &Config) -> Result<(), PlanError> {
    let worst = operation_worst_case(config);
    let limit_ms = config.safety.command_gap_ms();
    if worst.worst_ms() > limit_ms as f64 {
        return Err(PlanError::LinkWorstCase {
            timeout_ms: config.link.timeout_ms,
            retries: config.link.retries,
            worst,
            limit_ms,
        });
    }
    Ok(())
}
