//! Device side: a byte-fed frame decoder that turns request frames into typed requests, the
//! reply encoder, and [`DeviceSide`], which answers for a set of addresses through a [`Handler`].

use core::time::Duration;

use crate::command::{is_address, Access, Command, ACK, FIRST_ADDRESS, INTER_BYTE_GAP};
use crate::crc::{self, crc16};
use crate::error::CodecError;
use crate::reply::Response;
use crate::request::{Request, MAX_REQUEST_LEN};

/// One decoded request frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// Address byte it was sent to.
    pub address: u8,
    /// The typed request.
    pub request: Request,
}

/// Byte-fed request frame decoder, as a controller's receiver sees the line.
///
/// A gap of more than 10 ms drops a partial frame (the controller's own rule). A frame with a
/// bad CRC, an unknown command or undecodable fields yields nothing, like the controller,
/// which answers nothing; a byte that cannot start or continue a frame is skipped, and an
/// unknown command byte that is itself an address starts a new frame. Where firmware versions
/// differ in length (cmd 57: 4 or 5 data bytes) the first length whose CRC checks wins; a
/// 5-byte frame whose fifth byte equals the high byte of the 4-byte form's CRC therefore reads
/// as the 4-byte form (an ambiguity of the protocol itself, one offset value in 256).
#[derive(Debug, Clone, Default)]
pub struct FrameDecoder {
    buf: [u8; MAX_REQUEST_LEN],
    len: usize,
    last: Option<Duration>,
}

impl FrameDecoder {
    /// A decoder waiting for the first byte of a frame.
    pub fn new() -> Self {
        Self::default()
    }

    /// Bytes of the partial frame held.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Feeds one byte received at `now` (any monotonic time base); returns a frame when this
    /// byte completes one.
    pub fn push(&mut self, byte: u8, now: Duration) -> Option<Frame> {
        if let Some(last) = self.last {
            if self.len > 0 && now.saturating_sub(last) > INTER_BYTE_GAP {
                self.len = 0;
            }
        }
        self.last = Some(now);
        match self.len {
            0 => {
                self.start(byte);
                None
            }
            1 => match Command::try_from(byte) {
                Ok(command) if command.access() == Access::Read => {
                    let address = self.buf[0];
                    self.len = 0;
                    Request::decode(command, &[])
                        .ok()
                        .map(|request| Frame { address, request })
                }
                Ok(_) => {
                    self.buf[1] = byte;
                    self.len = 2;
                    None
                }
                Err(_) => {
                    self.len = 0;
                    self.start(byte);
                    None
                }
            },
            _ => self.push_write_byte(byte),
        }
    }

    fn start(&mut self, byte: u8) {
        if is_address(byte) {
            self.buf[0] = byte;
            self.len = 1;
        }
    }

    fn push_write_byte(&mut self, byte: u8) -> Option<Frame> {
        self.buf[self.len] = byte;
        self.len += 1;
        let Ok(command) = Command::try_from(self.buf[1]) else {
            // Unreachable by construction (byte 1 was checked); start over to stay safe.
            self.len = 0;
            return None;
        };
        let lengths = command.spec().request_data;
        let data_len = self.len.saturating_sub(4);
        if self.len >= 4 && lengths.contains(&data_len) {
            let body = &self.buf[..self.len - 2];
            let sent = u16::from_be_bytes([self.buf[self.len - 2], self.buf[self.len - 1]]);
            if crc16(body) == sent {
                let address = self.buf[0];
                let decoded = Request::decode(command, &self.buf[2..self.len - 2]);
                self.len = 0;
                return decoded.ok().map(|request| Frame { address, request });
            }
        }
        let longest = lengths.iter().copied().max().unwrap_or(0) + 4;
        if self.len >= longest {
            self.len = 0;
        }
        None
    }
}

/// Appends the bytes answering `command` sent to `address`: `0xFF` for a write; for a read the
/// data and the CRC over `address`, `command` and the data, ready to go out in one write.
pub fn encode_response(
    address: u8,
    command: Command,
    response: &Response,
    out: &mut Vec<u8>,
) -> Result<(), CodecError> {
    match (command.access(), response) {
        (Access::Write, Response::Ack) => {
            out.push(ACK);
            Ok(())
        }
        (Access::Read, Response::Data(reply)) if reply.answers(command) => {
            let start = out.len();
            reply.encode_data(out)?;
            let mut digest = crc::digest();
            digest.update(&[address, command.number()]);
            digest.update(&out[start..]);
            let crc = digest.finalize();
            out.extend_from_slice(&crc.to_be_bytes());
            Ok(())
        }
        (_, Response::Ack) => Err(CodecError::Mismatch {
            command,
            reply: "Ack",
        }),
        (_, Response::Data(reply)) => Err(CodecError::Mismatch {
            command,
            reply: reply.name(),
        }),
    }
}

/// What a device (a controller model) does with each request addressed to it.
pub trait Handler {
    /// Handles `request` sent to `address` at `now`; `None` answers nothing.
    fn handle(&mut self, address: u8, request: &Request, now: Duration) -> Option<Response>;
}

/// Device side of one serial line: decodes frames and answers those sent to its addresses.
#[derive(Debug)]
pub struct DeviceSide<H> {
    decoder: FrameDecoder,
    /// Bit `a - 0x80` set when address `a` is answered.
    addresses: u8,
    handler: H,
}

impl<H: Handler> DeviceSide<H> {
    /// A device answering `addresses` (others in 0x80..=0x87 are ignored, as on a shared bus).
    pub fn new(handler: H, addresses: impl IntoIterator<Item = u8>) -> Self {
        let mut mask = 0u8;
        for a in addresses.into_iter().filter(|&a| is_address(a)) {
            mask |= 1 << (a - FIRST_ADDRESS);
        }
        DeviceSide {
            decoder: FrameDecoder::new(),
            addresses: mask,
            handler,
        }
    }

    /// Whether this device answers `address`.
    pub fn answers(&self, address: u8) -> bool {
        is_address(address) && self.addresses & (1 << (address - FIRST_ADDRESS)) != 0
    }

    /// Feeds bytes received at `now` and appends every reply to `out`. A handler response that
    /// does not fit its command is not sent; the first such error is returned after all bytes
    /// have been processed.
    pub fn feed(
        &mut self,
        bytes: &[u8],
        now: Duration,
        out: &mut Vec<u8>,
    ) -> Result<(), CodecError> {
        let mut first_error = None;
        for &byte in bytes {
            let Some(frame) = self.decoder.push(byte, now) else {
                continue;
            };
            if !self.answers(frame.address) {
                continue;
            }
            let Some(response) = self.handler.handle(frame.address, &frame.request, now) else {
                continue;
            };
            let start = out.len();
            if let Err(e) = encode_response(frame.address, frame.request.command(), &response, out)
            {
                out.truncate(start);
                first_error.get_or_insert(e);
            }
        }
        first_error.map_or(Ok(()), Err)
    }

    /// The handler.
    pub fn handler(&self) -> &H {
        &self.handler
    }

    /// The handler, mutably.
    pub fn handler_mut(&mut self) -> &mut H {
        &mut self.handler
    }

    /// Gives back the handler.
    pub fn into_handler(self) -> H {
        self.handler
    }
}
