//! A scripted in-memory transport for tests: each write is answered by the next scripted
//! reply, which may be lost, corrupted, preceded by garbage, or arrive too late.

use core::time::Duration;
use std::collections::VecDeque;

use crate::transport::{Transport, TransportError};

/// What the scripted far end does after one write.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MockReply {
    /// These bytes arrive in time.
    Bytes(Vec<u8>),
    /// Nothing arrives.
    Silence,
    /// These bytes arrive, but only after the host's read timed out.
    Late(Vec<u8>),
}

/// Scripted transport. Reads never block: with nothing waiting, a read returns `Ok(0)`
/// ("nothing arrived in time") at once, so tests stay fast.
#[derive(Debug, Default)]
pub struct MockTransport {
    script: VecDeque<MockReply>,
    input: VecDeque<u8>,
    late: Vec<u8>,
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

    /// Answers the next unanswered write with `bytes` after the host's read has timed out.
    pub fn late_reply(&mut self, bytes: impl Into<Vec<u8>>) -> &mut Self {
        self.script.push_back(MockReply::Late(bytes.into()));
        self
    }

    /// Bytes already waiting in the receive buffer (line noise, a stale reply).
    pub fn inject_input(&mut self, bytes: &[u8]) -> &mut Self {
        self.input.extend(bytes);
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
        match self.script.pop_front().unwrap_or(MockReply::Silence) {
            MockReply::Bytes(b) => self.input.extend(b),
            MockReply::Silence => {}
            MockReply::Late(b) => self.late = b,
        }
        Ok(())
    }

    fn read(&mut self, buf: &mut [u8], _timeout: Duration) -> Result<usize, TransportError> {
        self.check()?;
        if self.input.is_empty() {
            // The read times out; a late reply lands right after it.
            self.input.extend(self.late.drain(..));
            return Ok(0);
        }
        let n = buf.len().min(self.input.len());
        for (slot, byte) in buf.iter_mut().zip(self.input.drain(..n)) {
            *slot = byte;
        }
        Ok(n)
    }

    fn discard_input(&mut self) -> Result<(), TransportError> {
        self.check()?;
        self.input.clear();
        self.discards += 1;
        Ok(())
    }
}
