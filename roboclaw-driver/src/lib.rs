//! RoboClaw packet-serial protocol, written once for both sides: the host [`Client`] (sync
//! over `serialport`; async over `tokio-serial` with the `async` feature) and the device side
//! ([`DeviceSide`]) that the plant emulator answers with.
//!
//! Features: `async` (the async client), `cli` (the `roboclaw` binary), both on by default;
//! `mock` (a scripted [`Transport`] for tests). Without default features the crate pulls in
//! only the protocol's own dependencies and `serialport`.
//!
//! Map: [`clock`] (the one clock every layer reads), [`command`] (the command table),
//! [`request`] / [`reply`] (typed frames, their layout tables written with `layout`'s macro),
//! [`crc`], [`status`] (cmd 90 flags), [`frame`] (host reply reading), [`device`] (device side),
//! [`transport`] / [`serial`] / [`client`] (sync host), `async_client`, [`error`].

#[cfg(feature = "async")]
pub mod async_client;
pub mod client;
pub mod clock;
pub mod command;
pub mod crc;
pub mod device;
pub mod error;
pub mod frame;
mod layout;
#[cfg(any(test, feature = "mock"))]
pub mod mock;
pub mod reply;
pub mod request;
pub mod serial;
pub mod status;
pub mod transport;
mod wire;

#[cfg(feature = "async")]
pub use async_client::{AsyncClient, AsyncClientBuilder};
pub use client::{BurstError, Client, ClientBuilder, DrainStats, Stats};
pub use clock::{Clock, VirtualTime, WallClock};
pub use command::{Access, Command, CommandSpec, ReplyLen, ACK, NVM_KEY};
pub use device::{encode_response, DeviceSide, Frame, FrameDecoder, Handler};
pub use error::{CodecError, Error, ErrorKind};
pub use frame::{parse_reply, ReplyReader};
pub use reply::{Reply, Response};
pub use request::{
    clamp_duty, BufferMode, Motor, Request, VelocityPid, MAX_DEADBAND, MAX_DEFAULT_SPEED, MAX_DUTY,
};
pub use serial::{parse_baud, wire_time, SerialTransport, BAUD_RATES, BITS_PER_BYTE};
pub use status::{
    firmware_version, EncoderStatus, Firmware, LegacyStatus, Status, StatusWidth, StatusWord,
    FIRST_32_BIT_STATUS_FIRMWARE,
};
pub use transport::{Transport, TransportError, TransportErrorKind};
