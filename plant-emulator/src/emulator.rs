//! The emulator: the controllers and plant ([`Devices`]) behind the driver's device side, fed
//! timestamped bytes per link and giving back one buffer per reply, with seeded faults and an
//! optional frame trace.
//!
//! Each link has its own [`FrameDecoder`] (the driver's; frames, CRC and the 10 ms gap rule are
//! never re-implemented here) and answers the addresses given to it: one link for all
//! controllers on a shared bus, or one per controller. Replies go through the driver's
//! [`encode_response`]; they come back one per [`OutFrame`], because a transport must be able to
//! delay, stall or drop each on its own.

use std::io::Write;
use std::time::Duration;

use roboclaw_driver::{encode_response, CodecError, FrameDecoder, Handler, Response};

use crate::config::ConfigError;
use crate::device_config::EmulatorConfig;
use crate::devices::Devices;
use crate::faults::{Fault, Faults, OutFrame};
use crate::trace;

/// Why the emulator could not go on.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// The config is not usable.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A reply did not fit its command (a bug in the device model).
    #[error("reply does not encode: {0}")]
    Codec(#[from] CodecError),
    /// The trace could not be written.
    #[error("cannot write the trace: {0}")]
    Trace(#[from] std::io::Error),
    /// A link index beyond the links the emulator was built with.
    #[error("no link {0}")]
    NoSuchLink(usize),
}

/// What kind of emulator error happened, for callers that branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum EmulatorErrorKind {
    /// Bad config.
    Config,
    /// The device model produced an unencodable reply.
    Codec,
    /// The trace file failed.
    Trace,
    /// Bad link index.
    NoSuchLink,
}

impl EmulatorError {
    /// The kind of this error.
    pub fn kind(&self) -> EmulatorErrorKind {
        match self {
            Self::Config(_) => EmulatorErrorKind::Config,
            Self::Codec(_) => EmulatorErrorKind::Codec,
            Self::Trace(_) => EmulatorErrorKind::Trace,
            Self::NoSuchLink(_) => EmulatorErrorKind::NoSuchLink,
        }
    }
}

/// How the controllers are wired to links.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wiring {
    /// Every controller on one link (a shared TTL bus).
    SharedBus,
    /// Each controller on its own link, in config order (three USB controllers).
    LinkPerController,
}

struct Link {
    decoder: FrameDecoder,
    addresses: Vec<u8>,
}

/// Controllers, plant, device-side decoders, faults and trace.
pub struct Emulator {
    devices: Devices,
    links: Vec<Link>,
    faults: Faults,
    trace: Option<Box<dyn Write + Send>>,
    /// Latest time seen; earlier timestamps are taken as this one.
    now: Duration,
    scratch: Vec<u8>,
}

impl std::fmt::Debug for Emulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Emulator")
            .field("now", &self.now)
            .field("links", &self.links.len())
            .field("faults", self.faults.config())
            .field("trace", &self.trace.is_some())
            .finish()
    }
}

impl Emulator {
    /// An emulator for `config`, wired as asked, with the given faults and no trace.
    pub fn new(
        config: &EmulatorConfig,
        wiring: Wiring,
        faults: Faults,
    ) -> Result<Self, EmulatorError> {
        let devices = Devices::new(config)?;
        let addresses: Vec<u8> = devices.addresses().collect();
        let links = match wiring {
            Wiring::SharedBus => vec![addresses],
            Wiring::LinkPerController => addresses.into_iter().map(|a| vec![a]).collect(),
        }
        .into_iter()
        .map(|addresses| Link {
            decoder: FrameDecoder::new(),
            addresses,
        })
        .collect();
        Ok(Self {
            devices,
            links,
            faults,
            trace: None,
            now: Duration::ZERO,
            scratch: Vec::new(),
        })
    }

    /// Writes every frame in and out to `sink`, in the format of [`crate::trace`].
    pub fn with_trace(mut self, sink: Box<dyn Write + Send>) -> Self {
        self.trace = Some(sink);
        self
    }

    /// Number of links.
    pub fn link_count(&self) -> usize {
        self.links.len()
    }

    /// Addresses answered on `link`.
    pub fn link_addresses(&self, link: usize) -> Option<&[u8]> {
        self.links.get(link).map(|l| l.addresses.as_slice())
    }

    /// The controllers and plant.
    pub fn devices(&self) -> &Devices {
        &self.devices
    }

    /// The emulator's time: the latest time it was fed or advanced to.
    pub fn now(&self) -> Duration {
        self.now
    }

    /// Integrates the plant and runs the controllers up to `t` (no-op for a past `t`).
    pub fn advance_to(&mut self, t: Duration) {
        self.now = self.now.max(t);
        self.devices.advance_to(self.now);
    }

    /// Flushes the trace (with the serial timeouts that fired since it was last written).
    pub fn flush_trace(&mut self) -> Result<(), EmulatorError> {
        self.trace_serial_timeouts()?;
        if let Some(sink) = &mut self.trace {
            sink.flush()?;
        }
        Ok(())
    }

    /// Feeds `bytes` received on `link`, all landed at `now` (a caller with no wire time);
    /// returns the replies, one per answered frame (a dropped reply is in the list with empty
    /// `wire`, so callers can count it). A transport that models the line feeds each byte at
    /// its own landing time with [`Emulator::feed_byte`] instead.
    pub fn feed(
        &mut self,
        link: usize,
        bytes: &[u8],
        now: Duration,
    ) -> Result<Vec<OutFrame>, EmulatorError> {
        if link >= self.links.len() {
            return Err(EmulatorError::NoSuchLink(link));
        }
        self.advance_to(now);
        self.trace_serial_timeouts()?;
        let mut out = Vec::new();
        for &byte in bytes {
            out.extend(self.feed_byte(link, byte, now)?);
        }
        Ok(out)
    }

    /// Feeds one byte received on `link` that landed at `at` (its last bit, see
    /// [`crate::line::UartLine`]); returns the reply when the byte ends a frame that is
    /// answered. The frame decoder's 10 ms gap rule sees these landing times, so a client's
    /// write pattern counts only through what it puts on the wire.
    pub fn feed_byte(
        &mut self,
        link: usize,
        byte: u8,
        at: Duration,
    ) -> Result<Option<OutFrame>, EmulatorError> {
        if link >= self.links.len() {
            return Err(EmulatorError::NoSuchLink(link));
        }
        self.advance_to(at);
        // Before this frame's lines: a timeout that fired on the way here came first.
        self.trace_serial_timeouts()?;
        let now = self.now;
        let Some(frame) = self.links[link].decoder.push(byte, now) else {
            return Ok(None);
        };
        let command = frame.request.command();
        if let Some(sink) = &mut self.trace {
            self.scratch.clear();
            frame.request.encode(frame.address, &mut self.scratch);
            let line = trace::in_line(
                now,
                link,
                frame.address,
                command.number(),
                &trace::compact(&frame.request),
                &self.scratch,
            );
            writeln!(sink, "{line}")?;
        }
        if !self.links[link].addresses.contains(&frame.address) {
            return Ok(None);
        }
        let Some(response) = self.devices.handle(frame.address, &frame.request, now) else {
            return Ok(None);
        };
        let mut sent = Vec::new();
        encode_response(frame.address, command, &response, &mut sent)?;
        let reply = self.faults.apply(frame.address, command.number(), sent);
        if let Some(sink) = &mut self.trace {
            let value = match &response {
                Response::Ack => "Ack".to_owned(),
                Response::Data(reply) => trace::compact(reply),
            };
            let line = trace::OutLine {
                t: now,
                link,
                addr: frame.address,
                cmd: command.number(),
                fault: fault_name(&reply.fault),
                value: &value,
                sent: &reply.sent,
                wire: &reply.wire,
            };
            writeln!(sink, "{line}")?;
        }
        Ok(Some(reply))
    }
}

impl Emulator {
    /// Writes the serial timeouts fired since the last call to the trace, if there is one
    /// (taken either way, so they do not pile up untraced).
    fn trace_serial_timeouts(&mut self) -> Result<(), EmulatorError> {
        let fired = self.devices.take_serial_timeouts();
        if let Some(sink) = &mut self.trace {
            for (address, t) in fired {
                let link = self
                    .links
                    .iter()
                    .position(|l| l.addresses.contains(&address))
                    .unwrap_or(0);
                writeln!(sink, "{}", trace::timeout_line(t, link, address))?;
            }
        }
        Ok(())
    }
}

/// The trace's name of a fault.
pub fn fault_name(fault: &Fault) -> &'static str {
    match fault {
        Fault::None => "none",
        Fault::Dropped => "dropped",
        Fault::Corrupted { .. } => "corrupted",
        Fault::Delivered => "delivered",
    }
}
