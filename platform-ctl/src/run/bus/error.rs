//! What a bus operation that failed was doing, and on which controller.

use thiserror::Error;

/// What a cycle's bus operation was doing when it failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusOp {
    /// Reading both encoders (cmd 78).
    ReadEncoders,
    /// Writing both duties (cmd 34).
    WriteDuties,
    /// Stopping both motors (cmd 34 with zero duties).
    Stop,
    /// Setting the encoder counts (cmd 22/23).
    SetEncoders,
    /// Arming the serial timeout (cmd 14).
    ArmSerialTimeout,
    /// Reading the firmware version (cmd 21).
    ReadVersion,
    /// Reading or setting the default duty acceleration (cmds 81, 68, 69).
    DutyAccel,
    /// Opening a port.
    Open,
}

impl std::fmt::Display for BusOp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::ReadEncoders => "reading encoders (cmd 78)",
            Self::WriteDuties => "writing duties (cmd 34)",
            Self::Stop => "stopping motors",
            Self::SetEncoders => "setting encoders (cmd 22/23)",
            Self::ArmSerialTimeout => "arming the serial timeout (cmd 14)",
            Self::ReadVersion => "reading the firmware version (cmd 21)",
            Self::DutyAccel => "setting the default duty acceleration (cmds 81, 68, 69)",
            Self::Open => "opening the port",
        })
    }
}

/// What callers of the bus branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum BusErrorKind {
    /// A transaction failed after all its retries (timeout, CRC, bad ack, bad reply).
    Link,
    /// The port failed or went away.
    Port,
    /// The request cannot be carried by the protocol.
    InvalidArgument,
    /// A controller answered but does not hold what the run relies on.
    Board,
    /// The config does not describe a bus this type can drive.
    Config,
}

/// A bus operation that failed, naming the controller and the legs it drives.
#[derive(Debug, Error)]
pub enum BusError {
    /// A controller's transaction failed after its retries.
    #[error("controller {address:#04X} on {port} (legs {} and {}) failed {op}: {source}", legs[0], legs[1])]
    Controller {
        /// The controller's address.
        address: u8,
        /// The port it is on.
        port: String,
        /// Legs (1-based) on its M1 and M2.
        legs: [usize; 2],
        /// What was being done.
        op: BusOp,
        /// The driver's error.
        source: roboclaw_driver::Error,
    },
    /// A controller acknowledged a setting but reads back another value.
    #[error(
        "controller {address:#04X} on {port} (legs {} and {}) did not keep the default duty \
         acceleration: set {wanted}, read back M1 {}, M2 {}",
        legs[0], legs[1], read_back.0, read_back.1
    )]
    NotKept {
        /// The controller's address.
        address: u8,
        /// The port it is on.
        port: String,
        /// Legs (1-based) on its M1 and M2.
        legs: [usize; 2],
        /// The value set.
        wanted: u32,
        /// What cmd 81 answered afterwards (M1, M2).
        read_back: (u32, u32),
    },
    /// The config cannot be driven by this bus.
    #[error("bus config: {0}")]
    Config(String),
}

impl BusError {
    /// The category of this error.
    pub fn kind(&self) -> BusErrorKind {
        use roboclaw_driver::ErrorKind as K;
        match self {
            Self::Controller { source, .. } => match source.kind() {
                K::Io | K::Disconnected => BusErrorKind::Port,
                K::InvalidArgument => BusErrorKind::InvalidArgument,
                _ => BusErrorKind::Link,
            },
            Self::NotKept { .. } => BusErrorKind::Board,
            Self::Config(_) => BusErrorKind::Config,
        }
    }

    /// The controller address this error names, if any.
    pub fn address(&self) -> Option<u8> {
        match self {
            Self::Controller { address, .. } | Self::NotKept { address, .. } => Some(*address),
            Self::Config(_) => None,
        }
    }

    /// The legs (1-based) of the controller this error names, if any.
    pub fn legs(&self) -> Option<[usize; 2]> {
        match self {
            Self::Controller { legs, .. } | Self::NotKept { legs, .. } => Some(*legs),
            Self::Config(_) => None,
        }
    }
}
