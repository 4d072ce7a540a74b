//! Host side: [`Client`], one method per command over any [`Transport`], with stale-input
//! discarding, draining after a failed attempt, retries and counters.
//!
//! # Resynchronising after a failed attempt
//!
//! Replies carry no sequence number and no length byte: the host knows a reply only by its
//! length (from the command table) and a CRC over the address and command it sent plus the
//! data. So a reply to an *earlier* request with the same address and command — a late reply,
//! or the tail of one — passes every check the protocol has. The defence is timing alone:
//!
//! * before every attempt the client discards what has already arrived;
//! * after a failed attempt (a timeout, a CRC mismatch, a bad ack or an undecodable reply)
//!   it **drains** the line: it reads and throws away until nothing has arrived for the
//!   quiet interval ([`ClientBuilder::drain_quiet`]), then discards and resends. After a retry
//!   that succeeded it drains once more, so that a late answer to an abandoned attempt is not
//!   left on the wire for the next transaction;
//! * a line that never goes quiet within [`ClientBuilder::max_drain`] ends the transaction
//!   with [`Error::Babbling`] instead of hanging the client.
//!
//! What this guarantees: no byte of a reply that arrives while the client drains — i.e. whose
//! bytes follow one another with gaps shorter than the quiet interval — is read as a later
//! reply. What it cannot guarantee: a controller that stays silent for longer than the reply
//! timeout plus the quiet interval and then sends the rest of an old reply. Those bytes land in
//! the next attempt; mixed with the start of a new reply they fail the CRC (and are drained
//! again), but a *whole* old reply arriving that late is indistinguishable from the new one.
//! A RoboClaw answers within a few byte times, and the reply timeout is chosen well above
//! that, so this needs a link that holds a reply back for longer than the timeout and the
//! quiet interval together.
//!
//! # Time
//!
//! Every reply deadline, quiet interval and longest drain is measured on the transport's
//! clock ([`Transport::now`]): the wall clock for a serial port, the virtual time of a
//! simulated bus or of the mock. Over a transport in virtual time a client therefore waits
//! exactly what it was configured to (a failed attempt costs its timeout plus the quiet
//! interval, to the nanosecond), and a run is the same every time.

mod commands;
mod shared;
#[cfg(test)]
mod tests;

use core::time::Duration;

use crate::command::{Command, ReplyLen, ACK};
use crate::error::{CodecError, Error};
use crate::frame::{ReplyReader, MAX_REPLY_LEN};
use crate::reply::{Reply, Response};
use crate::request::Request;
use crate::serial::SerialTransport;
use crate::status::{StatusWidth, StatusWord};
use crate::transport::Transport;

pub(crate) use commands::typed_commands;
pub(crate) use shared::{mismatch, status_word, Core, DRAIN_CHUNK};
pub use shared::{
    serial_timeout_tenths, AsyncKind, Builder, ClientBuilder, DrainStats, Stats, SyncKind,
    DEFAULT_DRAIN_QUIET, DEFAULT_MAX_DRAIN, DEFAULT_RETRIES, DEFAULT_TIMEOUT, MAX_SERIAL_TIMEOUT,
    SERIAL_TIMEOUT_UNIT_MS,
};

impl ClientBuilder {
    /// A client over any transport.
    pub fn build<T: Transport>(self, transport: T) -> Client<T> {
        Client {
            transport,
            core: self.core(),
        }
    }

    /// Opens a serial port (raw 8N1 at `baud`) and builds a client over it.
    pub fn open(self, path: &str, baud: u32) -> Result<Client<SerialTransport>, Error> {
        Ok(self.build(SerialTransport::open(path, baud)?))
    }
}

/// A write of [`Client::write_pipelined`] that failed after its retries: which one, and why.
#[derive(Debug, thiserror::Error)]
#[error("write {index} of a burst: {source}")]
pub struct BurstError {
    /// Its index in the burst.
    pub index: usize,
    /// Why it failed.
    #[source]
    pub source: Error,
}

impl BurstError {
    fn new(index: usize, source: Error) -> Self {
        Self { index, source }
    }
}

/// Packet-serial host: talks to any number of controller addresses over one transport.
#[derive(Debug)]
pub struct Client<T> {
    transport: T,
    core: Core,
}

impl Client<SerialTransport> {
    /// Starts configuring a client (`.timeout(..).retries(..)`, then `.open(..)` or `.build(..)`).
    pub fn builder() -> ClientBuilder {
        ClientBuilder::new()
    }
}

impl<T: Transport> Client<T> {
    /// Counters so far.
    pub fn stats(&self) -> Stats {
        self.core.stats
    }

    /// Drain counters so far.
    pub fn drain_stats(&self) -> DrainStats {
        self.core.drain_stats
    }

    /// Silence that ends a drain.
    pub fn drain_quiet(&self) -> Duration {
        self.core.settings.drain_quiet
    }

    /// Longest a drain may take.
    pub fn max_drain(&self) -> Duration {
        self.core.settings.max_drain
    }

    /// Reply timeout per attempt.
    pub fn timeout(&self) -> Duration {
        self.core.settings.timeout
    }

    /// Extra attempts after the first.
    pub fn retries(&self) -> u32 {
        self.core.settings.retries
    }

    /// Sets the reply timeout per attempt from now on: a caller reading a long reply once
    /// (the version text, at start-up) may allow it more than its cyclic reads.
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.core.settings.timeout = timeout;
    }

    /// The transport.
    pub fn transport(&self) -> &T {
        &self.transport
    }

    /// The transport, mutably.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    /// Gives back the transport.
    pub fn into_transport(self) -> T {
        self.transport
    }

    /// Sends `request` to `address` and returns its checked reply, retrying lost, late or
    /// corrupted replies; the error of the last attempt is returned when all fail. After each
    /// failed attempt the line is drained until quiet (see the module docs), and once more
    /// after a retry that succeeded.
    pub fn transact(&mut self, address: u8, request: &Request) -> Result<Response, Error> {
        self.transact_sized(address, request, None, 0)
    }

    /// [`Client::transact`], expecting `data_len` data bytes when given instead of the
    /// command table's length.
    fn transact_sized(
        &mut self,
        address: u8,
        request: &Request,
        data_len: Option<usize>,
        first_attempt: u32,
    ) -> Result<Response, Error> {
        let command = self.core.start(address, request)?;
        let mut attempt = first_attempt;
        loop {
            self.core.count_attempt();
            let result = self.attempt(address, command, data_len);
            if Core::must_drain(attempt, &result) {
                if let Err(e) = self.drain(address, command) {
                    return Err(self.core.fail(address, command, e));
                }
            }
            if let Some(response) = self.core.settle(address, command, &mut attempt, result)? {
                return Ok(response);
            }
        }
    }

    /// Reads and throws away until nothing arrives for the quiet interval; a line still busy
    /// after the longest drain is [`Error::Babbling`].
    fn drain(&mut self, address: u8, command: Command) -> Result<(), Error> {
        self.core.count_drain();
        let started = self.transport.now();
        let mut drained = 0u64;
        let mut sink = [0u8; DRAIN_CHUNK];
        loop {
            let n = self
                .transport
                .read(&mut sink, self.core.settings.drain_quiet)?;
            if n == 0 {
                return Ok(());
            }
            let elapsed = self.transport.now().saturating_sub(started);
            self.core
                .drained(address, command, &mut drained, n, elapsed)?;
        }
    }

    fn attempt(
        &mut self,
        address: u8,
        command: Command,
        data_len: Option<usize>,
    ) -> Result<Response, Error> {
        // Stale bytes (a late reply to an earlier attempt) must never be read as this reply.
        self.transport.discard_input()?;
        self.transport.write_all(&self.core.tx)?;
        let deadline = self
            .transport
            .now()
            .saturating_add(self.core.settings.timeout);
        let mut reader = match data_len {
            Some(n) => ReplyReader::with_data_len(address, command, n),
            None => ReplyReader::new(address, command),
        };
        let mut buf = [0u8; MAX_REPLY_LEN];
        loop {
            let remaining = deadline.saturating_sub(self.transport.now());
            let n = if remaining.is_zero() {
                0
            } else {
                let want = reader.wanted();
                self.transport.read(&mut buf[..want], remaining)?
            };
            if n == 0 {
                return Err(Error::Timeout {
                    address,
                    command,
                    received: reader.received(),
                    expected: reader.expected(),
                });
            }
            match reader.push(&buf[..n]) {
                Ok(Some(response)) => return Ok(response),
                Ok(None) => {}
                Err(e) => return Err(Error::from_reply(address, command, e)),
            }
        }
    }

    /// Sends a write and expects its 0xFF.
    pub fn write(&mut self, address: u8, request: &Request) -> Result<(), Error> {
        self.write_from(address, request, 0)
    }

    /// [`Client::write`], its first attempt counted as attempt `first_attempt` (a write sent
    /// again after a failed burst has had one already).
    fn write_from(
        &mut self,
        address: u8,
        request: &Request,
        first_attempt: u32,
    ) -> Result<(), Error> {
        match self.transact_sized(address, request, None, first_attempt)? {
            Response::Ack => Ok(()),
            Response::Data(reply) => Err(mismatch(address, request.command(), reply.name())),
        }
    }

    /// Sends every write of `writes` (address, request) back to back, then reads their acks:
    /// on a shared bus each ack travels while the next frame goes out, so the writes cost one
    /// round trip together instead of one each (docs/architecture.md, "One control cycle").
    ///
    /// A controller answers only once its own frame has landed, so the acks come one frame
    /// apart and cannot meet on a shared line unless a controller's turnaround exceeds the
    /// next one's by more than a frame less one byte. The acks are all 0xFF and name no
    /// controller, so a burst that is not acknowledged whole is drained and every write is
    /// sent again one at a time, as a retry of that attempt, which names the one that fails:
    /// only for writes that may be repeated (set-points, not buffered motion).
    pub fn write_pipelined(&mut self, writes: &[(u8, Request)]) -> Result<(), BurstError> {
        if writes.is_empty() {
            return Ok(());
        }
        // Kept between bursts, so a control cycle does not allocate.
        let mut burst = std::mem::take(&mut self.core.burst);
        burst.clear();
        let result = self.write_burst(writes, &mut burst);
        self.core.burst = burst;
        result
    }

    /// [`Client::write_pipelined`] with `burst` as the buffer its frames are encoded into.
    fn write_burst(
        &mut self,
        writes: &[(u8, Request)],
        burst: &mut Vec<u8>,
    ) -> Result<(), BurstError> {
        for (index, (address, request)) in writes.iter().enumerate() {
            if request.command().spec().reply != ReplyLen::Ack {
                let not_a_write = CodecError::Mismatch {
                    command: request.command(),
                    reply: "the acks of a burst of writes",
                };
                return Err(BurstError::new(index, Error::InvalidArgument(not_a_write)));
            }
            request
                .validate()
                .map_err(|e| BurstError::new(index, Error::InvalidArgument(e)))?;
            request.encode(*address, burst);
        }
        let n = writes.len() as u64;
        self.core.stats.attempts += n;
        let acked = match self.burst_attempt(burst, writes) {
            Ok(()) => {
                self.core.stats.transactions += n;
                return Ok(());
            }
            Err((acked, e)) if !e.is_retryable() || self.core.settings.retries == 0 => {
                return Err(self.burst_failed(writes, acked, e));
            }
            Err((acked, e)) => {
                tracing::debug!(error = %e, acked, "burst of writes not acknowledged whole; one at a time");
                acked
            }
        };
        let (address, request) = &writes[acked];
        if let Err(e) = self.drain(*address, request.command()) {
            return Err(self.burst_failed(writes, acked, e));
        }
        for (index, (address, request)) in writes.iter().enumerate() {
            // The burst was each write's first attempt; this is its first retry.
            self.core.stats.retries += 1;
            if let Err(e) = self.write_from(*address, request, 1) {
                // The writes after it are not sent again: they fail with it.
                let abandoned = (writes.len() - index - 1) as u64;
                self.core.stats.transactions += abandoned;
                self.core.stats.failures += abandoned;
                return Err(BurstError::new(index, e));
            }
        }
        Ok(())
    }

    /// A burst that ends without a retry: every write of it is a failed transaction, and the
    /// error is the one met at write `index`.
    fn burst_failed(&mut self, writes: &[(u8, Request)], index: usize, e: Error) -> BurstError {
        let n = writes.len() as u64;
        self.core.stats.transactions += n;
        self.core.stats.failures += n - 1;
        let (address, request) = &writes[index];
        BurstError::new(index, self.core.fail(*address, request.command(), e))
    }

    /// One attempt at a burst: its frames written at once, then one 0xFF per write, each
    /// within the timeout of the one before. On failure, how many were acknowledged and why.
    fn burst_attempt(
        &mut self,
        burst: &[u8],
        writes: &[(u8, Request)],
    ) -> Result<(), (usize, Error)> {
        self.transport.discard_input().map_err(|e| (0, e.into()))?;
        self.transport.write_all(burst).map_err(|e| (0, e.into()))?;
        let mut acked = 0;
        let mut buf = [0u8; MAX_REPLY_LEN];
        while acked < writes.len() {
            let (address, request) = &writes[acked];
            let command = request.command();
            let want = (writes.len() - acked).min(buf.len());
            let n = self
                .transport
                .read(&mut buf[..want], self.core.settings.timeout)
                .map_err(|e| (acked, e.into()))?;
            if n == 0 {
                return Err((
                    acked,
                    Error::Timeout {
                        address: *address,
                        command,
                        received: 0,
                        expected: 1,
                    },
                ));
            }
            for &byte in &buf[..n] {
                if byte != ACK {
                    let (address, request) = &writes[acked];
                    return Err((
                        acked,
                        Error::from_reply(*address, request.command(), CodecError::BadAck(byte)),
                    ));
                }
                acked += 1;
            }
        }
        Ok(())
    }

    /// Sends a read and returns its typed reply.
    pub fn read(&mut self, address: u8, request: &Request) -> Result<Reply, Error> {
        match self.transact(address, request)? {
            Response::Data(reply) => Ok(reply),
            Response::Ack => Err(mismatch(address, request.command(), "Ack")),
        }
    }

    /// Cmd 90 read at the width the controller's firmware answers with: 16 bits before
    /// 4.1.34 (where [`Client::read_status`], sized for 32, times out), 32 bits from it on.
    pub fn read_status_with_width(
        &mut self,
        address: u8,
        width: StatusWidth,
    ) -> Result<StatusWord, Error> {
        let response =
            self.transact_sized(address, &Request::ReadStatus, Some(width.data_len()), 0)?;
        status_word(address, width, response)
    }

    fn read_as<R>(
        &mut self,
        address: u8,
        request: Request,
        pick: impl FnOnce(Reply) -> Option<R>,
    ) -> Result<R, Error> {
        let reply = self.read(address, &request)?;
        let name = reply.name();
        pick(reply).ok_or_else(|| mismatch(address, request.command(), name))
    }
}

/// One sync method per row of the typed command table.
macro_rules! sync_method {
    (read $(#[$doc:meta])* $name:ident -> $out:ty = $request:ident, $pat:pat => $value:expr) => {
        $(#[$doc])*
        pub fn $name(&mut self, address: u8) -> Result<$out, Error> {
            self.read_as(address, Request::$request, |reply| match reply {
                $pat => Some($value),
                _ => None,
            })
        }
    };
    (write $(#[$doc:meta])* $name:ident($($arg:ident: $ty:ty),*) = $request:expr) => {
        $(#[$doc])*
        pub fn $name(&mut self, address: u8, $($arg: $ty),*) -> Result<(), Error> {
            self.write(address, &$request)
        }
    };
}

impl<T: Transport> Client<T> {
    typed_commands!(sync_method);
}
