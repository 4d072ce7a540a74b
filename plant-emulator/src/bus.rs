//! The in-memory bus in virtual time (docs/architecture.md, "Time"): the driver's [`Transport`] over an
//! [`Emulator`], where writing and reading advance a shared [`VirtualTime`] by each frame's
//! wire time, so a control loop whose clock is that time runs against the same plant,
//! deterministically for a given fault seed.
//!
//! Timing: the request's bytes land on the line's UART timing ([`UartLine`]: each one byte time
//! of 10 bits after it was written or after the previous one landed, however the client split
//! its writes), and the emulator's frame decoder sees each at its landing time; a write returns
//! when its last byte has landed. Each reply starts `latency` after its request's last byte
//! landed and its bytes follow one per byte time
//! (a stall adds its pause mid-reply); replies of controllers sharing the bus that overlap
//! collide on the wire ([`ReplyLine`]). A read waits in virtual time: it returns the bytes that
//! arrive back to back from the first one on (advancing the time to the last of them), or,
//! when nothing arrives within the timeout, advances the time by the whole timeout and returns
//! 0 bytes. The bus's [`Transport::now`] is the virtual time, so the driver's client measures
//! its reply deadlines and drain intervals in it and asks each read for exactly what is left:
//! the bus waits exactly that, and a run is the same, to the nanosecond, for a given seed.

use std::time::Duration;

use roboclaw_driver::{Transport, TransportError};

use crate::emulator::Emulator;
use crate::line::{ReplyLine, UartLine};

/// The bus's time: the driver's shared virtual [`roboclaw_driver::Clock`].
pub use roboclaw_driver::VirtualTime;
/// 8N1 framing and its wire time, as the driver states them for the ports it opens.
pub use roboclaw_driver::{wire_time, BITS_PER_BYTE};

/// The emulator behind the driver's [`Transport`], on link 0, in virtual time.
#[derive(Debug)]
pub struct SimBus {
    emulator: Emulator,
    time: VirtualTime,
    baud: u32,
    latency: Duration,
    /// The host's side of the line: when each request byte lands.
    line: UartLine,
    /// Reply bytes not yet read, each with the virtual time it has fully arrived.
    pending: ReplyLine,
    /// Replies that came back so far, and of those the ones dropped.
    replies: u64,
    dropped: u64,
}

impl SimBus {
    /// A bus at `baud` over `emulator`'s link 0, sharing `time`.
    pub fn new(emulator: Emulator, time: VirtualTime, baud: u32) -> Self {
        Self {
            emulator,
            time,
            baud,
            latency: Duration::ZERO,
            line: UartLine::new(baud),
            pending: ReplyLine::new(baud),
            replies: 0,
            dropped: 0,
        }
    }

    /// Adds a fixed delay before every reply (the controller's turnaround).
    pub fn with_latency(mut self, latency: Duration) -> Self {
        self.latency = latency;
        self
    }

    /// The virtual clock.
    pub fn time(&self) -> &VirtualTime {
        &self.time
    }

    /// The emulator.
    pub fn emulator(&self) -> &Emulator {
        &self.emulator
    }

    /// The emulator, mutably (e.g. to advance the plant to the clock between transactions).
    pub fn emulator_mut(&mut self) -> &mut Emulator {
        &mut self.emulator
    }

    /// Brings the plant up to the clock's time.
    pub fn sync(&mut self) {
        self.emulator.advance_to(self.time.now());
    }

    /// Replies answered so far and how many of them were dropped.
    pub fn reply_counts(&self) -> (u64, u64) {
        (self.replies, self.dropped)
    }

    /// Replies of different controllers that met on the wire so far.
    pub fn collisions(&self) -> u64 {
        self.pending.collisions()
    }

    fn byte_time(&self) -> Duration {
        wire_time(1, self.baud)
    }

    /// Puts `reply` to a request whose last byte landed at `landed` on the line.
    fn queue(&mut self, reply: crate::faults::OutFrame, landed: Duration) {
        self.replies += 1;
        if reply.wire.is_empty() {
            self.dropped += 1;
            return;
        }
        self.pending.send(&reply, landed, self.latency);
    }
}

impl Transport for SimBus {
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        // Each byte lands on the line's UART timing; the write returns once the last has.
        let sent = self.time.now();
        for &byte in bytes {
            let landed = self.line.land(sent);
            let reply = self
                .emulator
                .feed_byte(0, byte, landed)
                .map_err(|e| TransportError::Io(std::io::Error::other(e)))?;
            if let Some(reply) = reply {
                self.queue(reply, landed);
            }
        }
        self.time
            .advance_to(self.line.last_landed().unwrap_or(sent));
        Ok(())
    }

    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        let start = self.time.now();
        let deadline = start.saturating_add(timeout);
        match self.pending.front() {
            Some((first, _)) if first <= deadline && !buf.is_empty() => {
                let byte_time = self.byte_time();
                let mut n = 0;
                let mut last = first;
                while n < buf.len() {
                    match self.pending.front() {
                        // Bytes already there, or following back to back.
                        Some((t, byte)) if t <= start || t <= last + byte_time => {
                            buf[n] = byte;
                            n += 1;
                            last = last.max(t);
                            self.pending.pop_front();
                        }
                        _ => break,
                    }
                }
                self.time.advance_to(last);
                Ok(n)
            }
            _ => {
                self.time.advance_to(deadline);
                self.emulator.advance_to(deadline);
                Ok(0)
            }
        }
    }

    fn discard_input(&mut self) -> Result<(), TransportError> {
        let now = self.time.now();
        while matches!(self.pending.front(), Some((t, _)) if t <= now) {
            self.pending.pop_front();
        }
        Ok(())
    }

    fn now(&self) -> Duration {
        self.time.now()
    }
}
