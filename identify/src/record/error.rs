//! Why a recording failed, and what it was doing.

use thiserror::Error;

/// What a recording was doing when the link failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Arming the serial timeout (cmd 14).
    Arm,
    /// Reading or setting the default duty acceleration (cmds 81, 68, 69).
    DutyAccel,
    /// Commanding duty 0 before the rest.
    Rest,
    /// Reading the encoder.
    Read,
    /// Reading the controller's speed.
    ReadSpeed,
    /// Driving the leg to where the next step starts.
    Move,
    /// Commanding the step's duty.
    Step,
    /// Commanding duty 0 at the end.
    Stop,
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Arm => "arming the serial timeout",
            Self::DutyAccel => "setting the default duty acceleration (cmds 81, 68, 69)",
            Self::Rest => "commanding duty 0 for the rest",
            Self::Read => "reading the encoder",
            Self::ReadSpeed => "reading the speed",
            Self::Move => "driving the leg",
            Self::Step => "commanding the step",
            Self::Stop => "stopping the motor",
        })
    }
}

/// Why a recording failed.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The config drives no such leg.
    #[error("no controller channel drives leg {leg}")]
    NoSuchLeg {
        /// Leg asked for.
        leg: usize,
    },
    /// A plan value is out of range.
    #[error("record-step: {name} = {value} must be {requirement}")]
    InvalidPlan {
        /// Name of the value.
        name: &'static str,
        /// Value given.
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A transaction failed after its retries.
    // Not named `source`: the message already carries it, and a chained report (`{:#}`)
    // would print it twice.
    #[error("{phase}: {error}")]
    Link {
        /// What was being done.
        phase: Phase,
        /// The driver's error.
        error: roboclaw_driver::Error,
    },
    /// The leg did not come to rest within the wait; the motor was stopped.
    #[error(
        "the leg was not at rest after {waited_s:.2} s at 0 V: it drifted {drift_mm:.3} mm \
         between the halves of the last {still_s} s (at rest: at most {still_mm} mm)"
    )]
    NotAtRest {
        /// How long it waited, s.
        waited_s: f64,
        /// Drift of the mean count between the halves of the last still window, mm.
        drift_mm: f64,
        /// The still window, s.
        still_s: f64,
        /// The drift at most which the leg is at rest, mm.
        still_mm: f64,
    },
    /// A move to where the next step starts did not get there; the motor was stopped.
    #[error("driving the leg to {target_mm:.2} mm: {reason}")]
    Move {
        /// Where it was driven, mm of stroke.
        target_mm: f64,
        /// What went wrong.
        reason: String,
    },
    /// The clock did not move forward between two readings, so they cannot be told apart.
    #[error("time did not increase between readings ({previous_s} s, then {now_s} s)")]
    Clock {
        /// Earlier stamp, s.
        previous_s: f64,
        /// Later stamp, s.
        now_s: f64,
    },
    /// The board did not keep the default duty acceleration it was sent (cmd 81 read back
    /// another); nothing was stepped.
    #[error(
        "controller {address:#04x} reads back default duty accelerations {read_back:?} \
         (M1, M2) after being set to {wanted}: it does not keep the setting"
    )]
    DutyAccelNotKept {
        /// The controller's address.
        address: u8,
        /// What was set on both channels, duty counts/s.
        wanted: u32,
        /// What cmd 81 read back (M1, M2), duty counts/s.
        read_back: (u32, u32),
    },
    /// The recording failed, and stopping the motor afterwards failed too.
    #[error("{cause}; then stopping the motor failed too: {stop}")]
    NotStopped {
        /// The first failure.
        cause: Box<RecordError>,
        /// The failure of the duty-0 command.
        stop: roboclaw_driver::Error,
    },
}

/// The error naming a plan value `name` that is out of range, as an `Err`.
pub(super) fn invalid(
    name: &'static str,
    value: f64,
    requirement: &'static str,
) -> Result<(), RecordError> {
    Err(RecordError::InvalidPlan {
        name,
        value,
        requirement,
    })
}

/// What callers of [`RecordError`] branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum RecordErrorKind {
    /// The plan or config is unusable; nothing moved.
    Invalid,
    /// The link failed; the motor was stopped.
    Link,
    /// The clock misbehaved; the motor was stopped.
    Clock,
    /// The leg did not come to rest or reach where it was driven; the motor was stopped.
    Motion,
    /// The board did not keep a setting; nothing was stepped and the motor was stopped.
    Board,
    /// The motor may still be driven (only the serial timeout stops it).
    NotStopped,
}

impl RecordError {
    /// The category of this error.
    pub fn kind(&self) -> RecordErrorKind {
        match self {
            Self::NoSuchLeg { .. } | Self::InvalidPlan { .. } => RecordErrorKind::Invalid,
            Self::Link { .. } => RecordErrorKind::Link,
            Self::Clock { .. } => RecordErrorKind::Clock,
            Self::NotAtRest { .. } | Self::Move { .. } => RecordErrorKind::Motion,
            Self::DutyAccelNotKept { .. } => RecordErrorKind::Board,
            Self::NotStopped { .. } => RecordErrorKind::NotStopped,
        }
    }
}
