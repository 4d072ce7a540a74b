//! Recording from a board: one voltage step of one leg, recorded through the driver's client
//! as the `t_s,voltage_v,count` CSV that `bench identify` reads (`bench record-step`).
//!
//! The leg is first left at 0 V until it is at rest (its count still for [`REST_STILL_S`], at
//! most [`DEFAULT_MAX_WAIT_S`]), then rests at 0 V, then steps to the asked voltage (as a duty,
//! docs/paper-notes.md, "Drive signal"), while its encoder and the controller's speed reading
//! (cmds 16/17 and 18/19, one after the other) are polled back to back, as fast as the link
//! allows; the motor is stopped (duty 0) at the end and on every error path, and the
//! controller's serial timeout (cmd 14) is armed first, so it stops by itself if the host dies
//! mid-step. `bench record-steps` (the [`campaign`] module) records a whole identification
//! campaign this way.
//!
//! Duty ramp. The board does not apply a duty command at once: cmds 32-34 move the applied
//! duty towards the commanded one at the channel's default duty acceleration (RoboClaw user
//! manual, "68 - Set M1 Default Duty Acceleration", read back with "81 - Read Default Duty
//! Acceleration"), held in the board's settings. Before the first step the recorder sets it to
//! the config's `[control] duty_accel` on both channels of the leg's controller where it
//! differs (checked by reading it back), as `platform-ctl` does at start-up, and writes the
//! acceleration in effect into every record, so `bench identify` models the step as the ramp
//! it really was.
//!
//! Time stamps. The controller latches a count, and applies a duty, when the last byte of the
//! request has arrived; its reply comes a reply's wire time later. Every row is therefore
//! stamped at the moment the request finished going out (the transport's write returned,
//! see [`Stamped`]), not when the reply was read: stamping at the reply would date each count
//! by the reply's wire time (7 bytes, 0.6 ms at 115200 baud) and the step by the 1-byte ack,
//! and that 0.52 ms mismatch biases the fit: on the emulator's noisy instantaneous steps it
//! costs the paper method 0.7 % of a and the least-squares fit 22 % of k1 (the oscillation's
//! phase moves); on a step through the board's duty ramp the fit also finds when the ramp
//! began, which takes up such a constant shift.
//! The step row carries the count of the last read at rest: the leg is still there when the
//! step starts, so it is the count at the step.
//!
//! The core is generic over the [`Transport`](roboclaw_driver::Transport) and the
//! [`Clock`](roboclaw_driver::Clock), so the same code records from hardware on wall time and
//! from the emulator's in-memory bus in virtual time.

pub mod campaign;
mod duty_accel;
mod error;
mod plan;
mod recorder;
mod recording;
mod stamped;

pub use duty_accel::DutyAccelSetup;
pub use error::{Phase, RecordError, RecordErrorKind};
pub use plan::StepPlan;
pub use recorder::Recorder;
pub use recording::{summary, Recording};
pub use stamped::Stamped;

/// Default rest at 0 V recorded before the step, s: three periods of eq. 9's ω (79.96 rad/s),
/// over which `bench identify` reads the oscillation still ringing from earlier moves (the
/// second-order part is undamped) to take it out of the step's.
pub const DEFAULT_REST_S: f64 = 0.25;

/// Window over which the leg must not drift for it to be at rest, s: over three times eq. 9's
/// first-order time constant 1/a (78 ms), and three periods of its ω.
pub const REST_STILL_S: f64 = 0.25;

/// Most the mean count may move between the two halves of [`REST_STILL_S`] for the leg to be
/// at rest, mm: a leg still coasting at 0.08 mm/s moves this much, with under 10 µm of its
/// coast to come. Means, not the spread, because eq. 9's second-order part is undamped: every
/// move leaves it ringing at ω (about ±20 µm of stroke after a campaign's moves), and that
/// ringing averages out of half-window means to a few µm but never leaves the spread.
pub const REST_STILL_MM: f64 = 0.01;

/// Default longest wait for the leg to come to rest before a step, s.
pub const DEFAULT_MAX_WAIT_S: f64 = 5.0;

/// Default travel after which a record ends early, mm: under half the assumed 200 mm stroke,
/// so a step started mid-stroke never reaches an end stop.
pub const DEFAULT_MAX_TRAVEL_MM: f64 = 90.0;

/// Spread of the counts at rest above which the leg was still moving, mm: far above the
/// encoder's resolution (eq. 8: 0.8 µm a count) and its noise, far below a step's travel.
pub const REST_DRIFT_WARN_MM: f64 = 0.05;
