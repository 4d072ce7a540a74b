//! A scripted in-memory transport for tests: each write is answered by the next scripted
//! reply, which may be lost, corrupted, preceded by garbage, arrive too late, or arrive in
//! pieces at given virtual times (a reply that stalls mid-way).
//!
//! Time is virtual: the mock keeps its own [`VirtualTime`], which a read advances by the time it waits
//! (to the next byte's arrival, or by its whole timeout when nothing arrives). No read blocks
//! on the wall clock, so tests stay fast and repeatable; the mock's [`Transport::now`] is that
//! clock, so a client over it measures its deadlines in the same time.

use core::time::Duration;
use std::collections::VecDeque;

use crate::clock::VirtualTime;
use crate::transport::{Transport, TransportError};

/// Virtual time between two bytes of a babbling line (one byte time at 115200 baud).
const BABBLE_BYTE_TIME: Duration = Duration::from_micros(87);

/// What the scripted far end does after one write.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MockReply {
    /// These bytes arrive in time.
    Bytes(Vec<u8>),
    /// Nothing arrives.
    Silence,
    /// These bytes arrive, but only after the host's next read has timed out.
    Late(Vec<u8>),
    /// Pieces of a reply, each arriving this long after the write (virtual time).
    Timed(Vec<(Duration, Vec<u8>)>),
}

/// Scripted transport in virtual time. A read returns what has arrived by now; with nothing
/// there it waits (in virtual time) for the next byte up to its timeout, or returns `Ok(0)`
/// with the clock advanced by the whole timeout.
#[derive(Debug, Default)]
pub struct MockTransport {
    script: VecDeque<MockReply>,
    /// Bytes arrived or on their way, each with its arrival time, in arrival order.
    incoming: VecDeque<(Duration, u8)>,
    late: Vec<u8>,
    time: VirtualTime,
    babble: Option<u8>,
    writes: Vec<Vec<u8>>,
    discards: usize,
    disconnected: bool,
}

impl MockTransport {
    /// An empty script: every write meets silence.
    pub fn new() -> Self {
        Self::default()
    }

    /// Answers the next unanswered write with `bytes`.
    pub fn reply(&mut self, bytes: impl Into<Vec<u8>>) -> &mut Self {
        self.script.push_back(MockReply::Bytes(bytes.into()));
        self
    }

    /// Leaves the next unanswered write without an answer.
    pub fn silence(&mut self) -> &mut Self {
        self.script.push_back(MockReply::Silence);
        self
    }

    /// Answers the next unanswered write with `bytes` right after the host's next read has
    /// timed out.
    pub fn late_reply(&mut self, bytes: impl Into<Vec<u8>>) -> &mut Self {
        self.script.push_back(MockReply::Late(bytes.into()));
        self
    }

    /// Answers the next unanswered write with `bytes`, arriving `delay` after the write.
    pub fn reply_after(&mut self, delay: Duration, bytes: impl Into<Vec<u8>>) -> &mut Self {
        self.reply_in_pieces(vec![(delay, bytes.into())])
    }

    /// Answers the next unanswered write in pieces, each arriving its delay after the write
    /// (a stall is a later delay for the tail).
    pub fn reply_in_pieces(&mut self, pieces: Vec<(Duration, Vec<u8>)>) -> &mut Self {
        self.script.push_back(MockReply::Timed(pieces));
        self
    }

    /// Bytes already waiting in the receive buffer (line noise, a stale reply).
    pub fn inject_input(&mut self, bytes: &[u8]) -> &mut Self {
        let now = self.time.now();
        self.schedule(now, bytes);
        self
    }

    /// Bytes arriving `delay` from now, whatever is written meanwhile.
    pub fn inject_after(&mut self, delay: Duration, bytes: &[u8]) -> &mut Self {
        let at = self.time.now() + delay;
        self.schedule(at, bytes);
        self
    }

    /// From now on the line never goes quiet: `byte` keeps arriving, one per byte time.
    pub fn babble(&mut self, byte: u8) -> &mut Self {
        self.babble = Some(byte);
        self
    }

    /// From now on every call fails with [`TransportError::Disconnected`].
    pub fn disconnect(&mut self) {
        self.disconnected = true;
    }

    /// Every write so far, one entry per `write_all`.
    pub fn writes(&self) -> &[Vec<u8>] {
        &self.writes
    }

    /// How often the input buffer was discarded.
    pub fn discards(&self) -> usize {
        self.discards
    }

    /// Scripted replies not yet used.
    pub fn unused_replies(&self) -> usize {
        self.script.len()
    }

    /// The mock's virtual time since it was made.
    pub fn now(&self) -> Duration {
        self.time.now()
    }

    /// Bytes scheduled to arrive and not yet read or discarded.
    pub fn pending(&self) -> usize {
        self.incoming.len()
    }

    /// Inserts `bytes` arriving at `at`, keeping arrival order (ties keep script order).
    fn schedule(&mut self, at: Duration, bytes: &[u8]) {
        let index = self.incoming.partition_point(|&(t, _)| t <= at);
        for (offset, &byte) in bytes.iter().enumerate() {
            self.incoming.insert(index + offset, (at, byte));
        }
    }

    fn check(&self) -> Result<(), TransportError> {
        if self.disconnected {
            Err(TransportError::Disconnected)
        } else {
            Ok(())
        }
    }
}

impl Transport for MockTransport {
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.check()?;
        self.writes.push(bytes.to_vec());
        let now = self.time.now();
        match self.script.pop_front().unwrap_or(MockReply::Silence) {
            MockReply::Bytes(b) => self.schedule(now, &b),
            MockReply::Silence => {}
            MockReply::Late(b) => self.late = b,
            MockReply::Timed(pieces) => {
                for (delay, b) in pieces {
                    self.schedule(now + delay, &b);
                }
            }
        }
        Ok(())
    }

    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        self.check()?;
        if buf.is_empty() {
            return Ok(0);
        }
        if let Some(byte) = self.babble {
            self.time.advance(BABBLE_BYTE_TIME);
            buf[0] = byte;
            return Ok(1);
        }
        match self.incoming.front() {
            Some(&(first, _)) if first <= self.time.now() + timeout => {
                self.time.advance_to(first);
                let now = self.time.now();
                let mut n = 0;
                while n < buf.len() {
                    match self.incoming.front() {
                        Some(&(t, byte)) if t <= now => {
                            buf[n] = byte;
                            n += 1;
                            self.incoming.pop_front();
                        }
                        _ => break,
                    }
                }
                Ok(n)
            }
            _ => {
                // The read times out; a late reply lands right after it.
                self.time.advance(timeout);
                let late = std::mem::take(&mut self.late);
                let now = self.time.now();
                self.schedule(now, &late);
                Ok(0)
            }
        }
    }

    fn discard_input(&mut self) -> Result<(), TransportError> {
        self.check()?;
        let now = self.time.now();
        while matches!(self.incoming.front(), Some(&(t, _)) if t <= now) {
            self.incoming.pop_front();
        }
        self.discards += 1;
        Ok(())
    }

    fn now(&self) -> Duration {
        self.time.now()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn a_piece_due_later_arrives_only_once_a_read_waits_long_enough() {
        let mut m = MockTransport::new();
        m.reply_in_pieces(vec![(Duration::ZERO, vec![1, 2]), (30 * MS, vec![3])]);
        m.write_all(&[0x80, 0x10]).unwrap();
        let mut buf = [0u8; 8];
        assert_eq!(m.read(&mut buf, 20 * MS).unwrap(), 2);
        assert_eq!(m.read(&mut buf, 20 * MS).unwrap(), 0);
        assert_eq!(m.now(), 20 * MS);
        assert_eq!(m.read(&mut buf, 20 * MS).unwrap(), 1);
        assert_eq!((buf[0], m.now()), (3, 30 * MS));
    }

    #[test]
    fn discarding_drops_only_what_has_arrived() {
        let mut m = MockTransport::new();
        m.inject_input(&[9]).inject_after(5 * MS, &[7]);
        m.discard_input().unwrap();
        assert_eq!(m.pending(), 1);
        let mut buf = [0u8; 4];
        assert_eq!(m.read(&mut buf, 10 * MS).unwrap(), 1);
        assert_eq!(buf[0], 7);
    }
}
