//! Async host over `tokio-serial`: the same requests, reply reader, retries, counters and
//! errors as the sync [`Client`](crate::Client), with tokio I/O underneath.

use core::time::Duration;
use std::io;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::time::Instant;
use tokio_serial::{ClearBuffer, SerialPort, SerialPortBuilderExt, SerialStream};

use crate::client::{
    serial_timeout_tenths, Drain, DrainStats, Stats, DEFAULT_RETRIES, DEFAULT_TIMEOUT, DRAIN_CHUNK,
};
use crate::command::Command;
use crate::error::{CodecError, Error};
use crate::frame::{ReplyReader, MAX_REPLY_LEN};
use crate::reply::{Reply, Response};
use crate::request::{Request, MAX_REQUEST_LEN};
use crate::status::Status;
use crate::transport::{classify_io, TransportError};

/// Async client settings.
#[derive(Debug, Clone, Copy)]
pub struct AsyncClientBuilder {
    timeout: Duration,
    retries: u32,
    drain: Drain,
}

impl Default for AsyncClientBuilder {
    fn default() -> Self {
        AsyncClientBuilder {
            timeout: DEFAULT_TIMEOUT,
            retries: DEFAULT_RETRIES,
            drain: Drain::default(),
        }
    }
}

impl AsyncClientBuilder {
    /// Default settings: 20 ms per reply, 2 retries, drains ending after 2 ms of quiet and
    /// giving up after 100 ms (as the sync client).
    pub fn new() -> Self {
        Self::default()
    }

    /// Time allowed for a whole reply, per attempt.
    pub fn timeout(mut self, timeout: Duration) -> Self {
        self.timeout = timeout;
        self
    }

    /// Extra attempts after the first.
    pub fn retries(mut self, retries: u32) -> Self {
        self.retries = retries;
        self
    }

    /// Silence that ends a drain after a failed attempt (see
    /// [`DEFAULT_DRAIN_QUIET`](crate::client::DEFAULT_DRAIN_QUIET)).
    pub fn drain_quiet(mut self, quiet: Duration) -> Self {
        self.drain.quiet = quiet;
        self
    }

    /// Longest a drain may take before the transaction fails with [`Error::Babbling`].
    pub fn max_drain(mut self, max: Duration) -> Self {
        self.drain.max = max;
        self
    }

    /// A client over an already opened stream.
    pub fn build(self, port: SerialStream) -> AsyncClient {
        AsyncClient {
            port,
            timeout: self.timeout,
            retries: self.retries,
            drain: self.drain,
            stats: Stats::default(),
            drain_stats: DrainStats::default(),
            tx: Vec::with_capacity(MAX_REQUEST_LEN),
        }
    }

    /// Opens `path` raw 8N1 at `baud` on the current tokio runtime.
    pub fn open(self, path: &str, baud: u32) -> Result<AsyncClient, Error> {
        let port = tokio_serial::new(path, baud)
            .data_bits(tokio_serial::DataBits::Eight)
            .parity(tokio_serial::Parity::None)
            .stop_bits(tokio_serial::StopBits::One)
            .flow_control(tokio_serial::FlowControl::None)
            .open_native_async()
            .map_err(|e| Error::from(TransportError::Io(io::Error::from(e))))?;
        Ok(self.build(port))
    }
}

/// Async packet-serial host over one `tokio-serial` port, any number of addresses.
#[derive(Debug)]
pub struct AsyncClient {
    port: SerialStream,
    timeout: Duration,
    retries: u32,
    drain: Drain,
    stats: Stats,
    drain_stats: DrainStats,
    tx: Vec<u8>,
}

impl AsyncClient {
    /// Starts configuring an async client.
    pub fn builder() -> AsyncClientBuilder {
        AsyncClientBuilder::new()
    }

    /// Counters so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Drain counters so far.
    pub fn drain_stats(&self) -> DrainStats {
        self.drain_stats
    }

    /// Sends `request` to `address` and returns its checked reply, with the same retry and
    /// drain rules as the sync client (see [`crate::client`]).
    pub async fn transact(&mut self, address: u8, request: &Request) -> Result<Response, Error> {
        request.validate().map_err(Error::InvalidArgument)?;
        self.tx.clear();
        request.encode(address, &mut self.tx);
        self.stats.transactions += 1;
        let command = request.command();
        let mut attempt = 0;
        loop {
            self.stats.attempts += 1;
            let result = self.attempt(address, command).await;
            let retryable = matches!(&result, Err(e) if e.is_retryable());
            if retryable || (result.is_ok() && attempt > 0) {
                if let Err(e) = self.drain(address, command).await {
                    return Err(self.fail(address, command, e));
                }
            }
            match result {
                Ok(response) => return Ok(response),
                Err(e) if retryable && attempt < self.retries => {
                    tracing::debug!(address, %command, error = %e, "retrying");
                    attempt += 1;
                    self.stats.retries += 1;
                }
                Err(e) => return Err(self.fail(address, command, e)),
            }
        }
    }

    fn fail(&mut self, address: u8, command: Command, e: Error) -> Error {
        self.stats.failures += 1;
        tracing::warn!(address, %command, error = %e, "transaction failed");
        e
    }

    /// Reads and throws away until nothing arrives for the quiet interval; a line still busy
    /// after the longest drain is [`Error::Babbling`].
    async fn drain(&mut self, address: u8, command: Command) -> Result<(), Error> {
        self.drain_stats.drains += 1;
        let started = Instant::now();
        let mut drained = 0u64;
        let mut sink = [0u8; DRAIN_CHUNK];
        loop {
            let n = match tokio::time::timeout(self.drain.quiet, self.port.read(&mut sink)).await {
                Err(_quiet) => return Ok(()),
                Ok(Ok(0)) => return Err(Error::Disconnected),
                Ok(Ok(n)) => n,
                Ok(Err(e)) if e.kind() == io::ErrorKind::Interrupted => continue,
                Ok(Err(e)) => return Err(classify_io(e).into()),
            };
            drained += n as u64;
            self.drain_stats.drained_bytes += n as u64;
            if started.elapsed() >= self.drain.max {
                self.drain_stats.babbling += 1;
                return Err(Error::Babbling {
                    address,
                    command,
                    drained,
                    limit: self.drain.max,
                });
            }
        }
    }

    async fn attempt(&mut self, address: u8, command: Command) -> Result<Response, Error> {
        // Stale bytes (a late reply to an earlier attempt) must never be read as this reply.
        self.port
            .clear(ClearBuffer::Input)
            .map_err(|e| classify_io(io::Error::from(e)))?;
        self.port.write_all(&self.tx).await.map_err(classify_io)?;
        self.port.flush().await.map_err(classify_io)?;
        let deadline = Instant::now() + self.timeout;
        let mut reader = ReplyReader::new(address, command);
        let mut buf = [0u8; MAX_REPLY_LEN];
        loop {
            let want = reader.wanted();
            let read = tokio::time::timeout_at(deadline, self.port.read(&mut buf[..want])).await;
            let n = match read {
                Err(_elapsed) => {
                    return Err(Error::Timeout {
                        address,
                        command,
                        received: reader.received(),
                        expected: reader.expected(),
                    })
                }
                Ok(Ok(0)) => return Err(Error::Disconnected),
                Ok(Ok(n)) => n,
                Ok(Err(e)) if e.kind() == io::ErrorKind::Interrupted => continue,
                Ok(Err(e)) => return Err(classify_io(e).into()),
            };
            match reader.push(&buf[..n]) {
                Ok(Some(response)) => return Ok(response),
                Ok(None) => {}
                Err(e) => return Err(Error::from_reply(address, command, e)),
            }
        }
    }

    /// Sends a write and expects its 0xFF.
    pub async fn write(&mut self, address: u8, request: &Request) -> Result<(), Error> {
        match self.transact(address, request).await? {
            Response::Ack => Ok(()),
            Response::Data(reply) => Err(mismatch(address, request.command(), reply.name())),
        }
    }

    /// Sends a read and returns its typed reply.
    pub async fn read(&mut self, address: u8, request: &Request) -> Result<Reply, Error> {
        match self.transact(address, request).await? {
            Response::Data(reply) => Ok(reply),
            Response::Ack => Err(mismatch(address, request.command(), "Ack")),
        }
    }

    /// Cmd 78: both encoder counts (M1, M2).
    pub async fn read_encoders(&mut self, address: u8) -> Result<(i32, i32), Error> {
        match self.read(address, &Request::ReadEncoders).await? {
            Reply::Encoders { m1, m2 } => Ok((m1, m2)),
            other => Err(mismatch(address, Command::ReadEncoders, other.name())),
        }
    }

    /// Cmd 21: firmware version text.
    pub async fn read_version(&mut self, address: u8) -> Result<String, Error> {
        match self.read(address, &Request::ReadVersion).await? {
            Reply::Version(text) => Ok(text),
            other => Err(mismatch(address, Command::ReadVersion, other.name())),
        }
    }

    /// Cmd 90: status and warning flags.
    pub async fn read_status(&mut self, address: u8) -> Result<Status, Error> {
        match self.read(address, &Request::ReadStatus).await? {
            Reply::Status(s) => Ok(s),
            other => Err(mismatch(address, Command::ReadStatus, other.name())),
        }
    }

    /// Cmd 34: duty M1 and M2, -32767..=32767 each.
    pub async fn duty_m1m2(&mut self, address: u8, m1: i16, m2: i16) -> Result<(), Error> {
        self.write(address, &Request::DutyM1M2 { m1, m2 }).await
    }

    /// Both motors to duty 0 (cmd 34).
    pub async fn stop(&mut self, address: u8) -> Result<(), Error> {
        self.duty_m1m2(address, 0, 0).await
    }

    /// Cmd 22: sets the encoder M1 count.
    pub async fn set_encoder_m1(&mut self, address: u8, count: i32) -> Result<(), Error> {
        self.write(address, &Request::SetEncoderM1(count)).await
    }

    /// Cmd 23: sets the encoder M2 count.
    pub async fn set_encoder_m2(&mut self, address: u8, count: i32) -> Result<(), Error> {
        self.write(address, &Request::SetEncoderM2(count)).await
    }

    /// Cmd 14: arms the serial watchdog (rounded to 100 ms, at most 25.5 s).
    pub async fn set_serial_timeout(
        &mut self,
        address: u8,
        timeout: Duration,
    ) -> Result<(), Error> {
        let tenths = serial_timeout_tenths(timeout).map_err(Error::InvalidArgument)?;
        self.write(address, &Request::SetSerialTimeout { tenths })
            .await
    }
}

fn mismatch(address: u8, command: Command, reply: &'static str) -> Error {
    Error::Protocol {
        address,
        command,
        source: CodecError::Mismatch { command, reply },
    }
}
