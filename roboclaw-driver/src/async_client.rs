//! Async host over `tokio-serial`: the same requests, reply reader, retries, counters and
//! errors as the sync [`Client`](crate::Client), with tokio I/O underneath.

use core::time::Duration;
use std::io;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::time::Instant;
use tokio_serial::{ClearBuffer, SerialPort, SerialPortBuilderExt, SerialStream};

use crate::client::{serial_timeout_tenths, Stats, DEFAULT_RETRIES, DEFAULT_TIMEOUT};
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
}

impl Default for AsyncClientBuilder {
    fn default() -> Self {
        AsyncClientBuilder {
            timeout: DEFAULT_TIMEOUT,
            retries: DEFAULT_RETRIES,
        }
    }
}

impl AsyncClientBuilder {
    /// Default settings: 20 ms per reply, 2 retries.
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

    /// A client over an already opened stream.
    pub fn build(self, port: SerialStream) -> AsyncClient {
        AsyncClient {
            port,
            timeout: self.timeout,
            retries: self.retries,
            stats: Stats::default(),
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
    stats: Stats,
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

    /// Sends `request` to `address` and returns its checked reply, with the same retry rules
    /// as the sync client.
    pub async fn transact(&mut self, address: u8, request: &Request) -> Result<Response, Error> {
        request.validate().map_err(Error::InvalidArgument)?;
        self.tx.clear();
        request.encode(address, &mut self.tx);
        self.stats.transactions += 1;
        let command = request.command();
        let mut attempt = 0;
        loop {
            self.stats.attempts += 1;
            match self.attempt(address, command).await {
                Ok(response) => return Ok(response),
                Err(e) if e.is_retryable() && attempt < self.retries => {
                    tracing::debug!(address, %command, error = %e, "retrying");
                    attempt += 1;
                    self.stats.retries += 1;
                }
                Err(e) => {
                    self.stats.failures += 1;
                    tracing::warn!(address, %command, error = %e, "transaction failed");
                    return Err(e);
                }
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
