//! Errors: codec errors (bytes that do not form a valid frame or field) and host-side errors
//! (what happened to one transaction after its retries).

use crate::command::Command;
use crate::transport::TransportError;

/// A frame, field or reply that does not fit the protocol.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    /// The command byte is not in the command table.
    #[error("unknown command {0}")]
    UnknownCommand(u8),
    /// The data has the wrong length for this command.
    #[error("{command}: {got} data bytes, expected {expected}")]
    Length {
        /// Command being decoded.
        command: Command,
        /// Bytes the table asks for.
        expected: usize,
        /// Bytes present.
        got: usize,
    },
    /// A field value outside its range.
    #[error("{field} = {value} is out of range")]
    OutOfRange {
        /// Field name.
        field: &'static str,
        /// Offending value.
        value: i64,
    },
    /// Command 94 without the 0xE22EAB7A key.
    #[error("write-settings key {0:#010X} is not the NVM key")]
    BadKey(u32),
    /// The version text is not NUL terminated within 48 bytes, or is not text.
    #[error("malformed version text: {0}")]
    BadVersion(&'static str),
    /// A reply variant that does not belong to the command it answers.
    #[error("{command} cannot be answered with {reply}")]
    Mismatch {
        /// Command answered.
        command: Command,
        /// Short description of the reply given.
        reply: &'static str,
    },
    /// Reply CRC does not match the CRC over sent addr, cmd and the reply data.
    #[error("reply CRC {received:#06X}, expected {expected:#06X}")]
    Crc {
        /// CRC computed over what was sent and received.
        expected: u16,
        /// CRC bytes received.
        received: u16,
    },
    /// A write was answered by a byte other than 0xFF.
    #[error("write acknowledged by {0:#04X} instead of 0xFF")]
    BadAck(u8),
    /// A complete reply was followed by more bytes.
    #[error("{0} bytes after a complete reply")]
    Trailing(usize),
    /// The bytes stop before the reply is complete.
    #[error("reply incomplete: {received} of {expected} bytes")]
    Incomplete {
        /// Bytes present.
        received: usize,
        /// Bytes needed (for the version text: the most it may take).
        expected: usize,
    },
}

/// What kind of failure a host transaction ended in; callers branch on this.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// No (complete) reply within the timeout.
    Timeout,
    /// The reply CRC did not check.
    Crc,
    /// A write was answered by something other than 0xFF.
    BadAck,
    /// A reply with a valid CRC that does not decode.
    Protocol,
    /// The caller passed a value the protocol cannot carry.
    InvalidArgument,
    /// The port failed.
    Io,
    /// The port went away.
    Disconnected,
    /// The line never went quiet while draining after a failed attempt.
    Babbling,
}

/// How a host transaction failed (after its retries).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Not all reply bytes arrived in time: `received` of `expected` came, so byte number
    /// `received` (0-based) was the one missing.
    #[error(
        "timed out waiting for address {address:#04X} {command}: got {received} of {expected} reply bytes"
    )]
    Timeout {
        /// Controller address.
        address: u8,
        /// Command sent.
        command: Command,
        /// Reply bytes that arrived.
        received: usize,
        /// Reply bytes needed (for the version text: the most it may take).
        expected: usize,
    },
    /// The reply CRC did not match.
    #[error("CRC mismatch from address {address:#04X} {command}: received {received:#06X}, expected {expected:#06X}")]
    Crc {
        /// Controller address.
        address: u8,
        /// Command sent.
        command: Command,
        /// CRC over what was sent and received.
        expected: u16,
        /// CRC bytes received.
        received: u16,
    },
    /// A write was answered by another byte than 0xFF.
    #[error("bad ack {byte:#04X} from address {address:#04X} {command}")]
    BadAck {
        /// Controller address.
        address: u8,
        /// Command sent.
        command: Command,
        /// The byte received instead of 0xFF.
        byte: u8,
    },
    /// The reply passed its CRC but does not decode.
    #[error("bad reply from address {address:#04X} {command}: {source}")]
    Protocol {
        /// Controller address.
        address: u8,
        /// Command sent.
        command: Command,
        /// What is wrong with it.
        source: CodecError,
    },
    /// A request the protocol cannot carry (a duty of -32768, a watchdog above 25.5 s, ...).
    #[error("invalid argument: {0}")]
    InvalidArgument(CodecError),
    /// The port failed (its message is part of this one, so it is not repeated as a source).
    #[error("serial port error: {0}")]
    Io(TransportError),
    /// The port went away.
    #[error("serial port disconnected")]
    Disconnected,
    /// After a failed attempt the line kept carrying bytes for the whole longest drain, so no
    /// reply on it can be told from noise.
    #[error(
        "line to address {address:#04X} never went quiet after {command}: {drained} bytes drained in {limit:?}"
    )]
    Babbling {
        /// Controller address.
        address: u8,
        /// Command sent.
        command: Command,
        /// Bytes read and thrown away.
        drained: u64,
        /// The longest drain allowed.
        limit: core::time::Duration,
    },
}

impl Error {
    /// The kind of failure.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::Timeout { .. } => ErrorKind::Timeout,
            Error::Crc { .. } => ErrorKind::Crc,
            Error::BadAck { .. } => ErrorKind::BadAck,
            Error::Protocol { .. } => ErrorKind::Protocol,
            Error::InvalidArgument(_) => ErrorKind::InvalidArgument,
            Error::Io(_) => ErrorKind::Io,
            Error::Disconnected => ErrorKind::Disconnected,
            Error::Babbling { .. } => ErrorKind::Babbling,
        }
    }

    /// Whether another attempt may succeed (a lost, late or corrupted reply).
    pub fn is_retryable(&self) -> bool {
        matches!(
            self.kind(),
            ErrorKind::Timeout | ErrorKind::Crc | ErrorKind::BadAck | ErrorKind::Protocol
        )
    }

    /// Wraps a codec error met while reading the reply to `command` from `address`.
    pub(crate) fn from_reply(address: u8, command: Command, e: CodecError) -> Self {
        match e {
            CodecError::Crc { expected, received } => Error::Crc {
                address,
                command,
                expected,
                received,
            },
            CodecError::BadAck(byte) => Error::BadAck {
                address,
                command,
                byte,
            },
            source => Error::Protocol {
                address,
                command,
                source,
            },
        }
    }
}

impl From<TransportError> for Error {
    fn from(e: TransportError) -> Self {
        match e {
            TransportError::Disconnected => Error::Disconnected,
            other => Error::Io(other),
        }
    }
}
