//! The transport wrapper that stamps each request when it has gone out.

use std::time::Duration;

use roboclaw_driver::Clock;
use roboclaw_driver::{Transport, TransportError};

/// A transport that remembers when its last write finished, on a [`Clock`].
///
/// That is when the controller has the whole request: it latches the count it will send back
/// (or applies the duty) then, so it is the time a reading or a command belongs to. A serial
/// port's write returns once the bytes are drained; the in-memory bus advances its virtual time
/// by the request's wire time in the write.
#[derive(Debug)]
pub struct Stamped<T, C> {
    inner: T,
    clock: C,
    written_at: Duration,
}

impl<T: Transport, C: Clock> Stamped<T, C> {
    /// Wraps `inner`, stamping its writes on `clock`.
    pub fn new(inner: T, clock: C) -> Self {
        let written_at = clock.now();
        Self {
            inner,
            clock,
            written_at,
        }
    }

    /// When the last write finished (before the first write: when this was made).
    pub fn written_at(&self) -> Duration {
        self.written_at
    }

    /// The wrapped transport.
    pub fn inner(&self) -> &T {
        &self.inner
    }

    /// The wrapped transport, mutably.
    pub fn inner_mut(&mut self) -> &mut T {
        &mut self.inner
    }

    /// Gives back the wrapped transport.
    pub fn into_inner(self) -> T {
        self.inner
    }
}

impl<T: Transport, C: Clock> Transport for Stamped<T, C> {
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.inner.write_all(bytes)?;
        self.written_at = self.clock.now();
        Ok(())
    }

    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        self.inner.read(buf, timeout)
    }

    fn discard_input(&mut self) -> Result<(), TransportError> {
        self.inner.discard_input()
    }

    // The client times its replies on the wrapped transport's clock, not on the stamps'.
    fn now(&self) -> Duration {
        self.inner.now()
    }
}
