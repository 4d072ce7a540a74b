//! Async host over `tokio-serial`: the same requests, reply reader, retries, counters and
//! errors as the sync [`Client`](crate::Client), with tokio I/O underneath.

use std::io;
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::time::Instant;
use tokio_serial::{ClearBuffer, SerialPort, SerialPortBuilderExt, SerialStream};

use crate::client::{
    mismatch, status_word, typed_commands, AsyncKind, Builder, Core, DrainStats, Stats, DRAIN_CHUNK,
};
use crate::command::Command;
use crate::error::Error;
use crate::frame::{ReplyReader, MAX_REPLY_LEN};
use crate::reply::{Reply, Response};
use crate::request::Request;
use crate::status::{StatusWidth, StatusWord};
use crate::transport::{classify_io, TransportError};

/// Settings of an [`AsyncClient`] (the same as the sync client's).
pub type AsyncClientBuilder = Builder<AsyncKind>;

impl AsyncClientBuilder {
    /// A client over an already opened stream.
    pub fn build(self, port: SerialStream) -> AsyncClient {
        AsyncClient {
            port,
            core: self.core(),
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
    core: Core,
}

impl AsyncClient {
    /// Starts configuring an async client.
    pub fn builder() -> AsyncClientBuilder {
        AsyncClientBuilder::new()
    }

    /// Counters so far.
    pub fn stats(&self) -> Stats {
        self.core.stats
    }

    /// Drain counters so far.
    pub fn drain_stats(&self) -> DrainStats {
        self.core.drain_stats
    }

    /// Reply timeout per attempt.
    pub fn timeout(&self) -> Duration {
        self.core.settings.timeout
    }

    /// Sets the reply timeout per attempt from now on, as [`crate::Client::set_timeout`].
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.core.settings.timeout = timeout;
    }

    /// Sends `request` to `address` and returns its checked reply, with the same retry and
    /// drain rules as the sync client (see [`crate::client`]).
    pub async fn transact(&mut self, address: u8, request: &Request) -> Result<Response, Error> {
        self.transact_sized(address, request, None).await
    }

    /// [`AsyncClient::transact`], expecting `data_len` data bytes when given instead of the
    /// command table's length.
    async fn transact_sized(
        &mut self,
        address: u8,
        request: &Request,
        data_len: Option<usize>,
    ) -> Result<Response, Error> {
        let command = self.core.start(address, request)?;
        let mut attempt = 0;
        loop {
            self.core.count_attempt();
            let result = self.attempt(address, command, data_len).await;
            if Core::must_drain(attempt, &result) {
                if let Err(e) = self.drain(address, command).await {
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
    async fn drain(&mut self, address: u8, command: Command) -> Result<(), Error> {
        self.core.count_drain();
        let started = Instant::now();
        let mut drained = 0u64;
        let mut sink = [0u8; DRAIN_CHUNK];
        let quiet = self.core.settings.drain_quiet;
        loop {
            let n = match tokio::time::timeout(quiet, self.port.read(&mut sink)).await {
                Err(_quiet) => return Ok(()),
                Ok(Ok(0)) => return Err(Error::Disconnected),
                Ok(Ok(n)) => n,
                Ok(Err(e)) if e.kind() == io::ErrorKind::Interrupted => continue,
                Ok(Err(e)) => return Err(classify_io(e).into()),
            };
            self.core
                .drained(address, command, &mut drained, n, started.elapsed())?;
        }
    }

    async fn attempt(
        &mut self,
        address: u8,
        command: Command,
        data_len: Option<usize>,
    ) -> Result<Response, Error> {
        // Stale bytes (a late reply to an earlier attempt) must never be read as this reply.
        self.port
            .clear(ClearBuffer::Input)
            .map_err(|e| classify_io(io::Error::from(e)))?;
        self.port
            .write_all(&self.core.tx)
            .await
            .map_err(classify_io)?;
        self.port.flush().await.map_err(classify_io)?;
        let deadline = Instant::now() + self.core.settings.timeout;
        let mut reader = match data_len {
            Some(n) => ReplyReader::with_data_len(address, command, n),
            None => ReplyReader::new(address, command),
        };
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

    /// Cmd 90 read at the width the controller's firmware answers with: 16 bits before
    /// 4.1.34 (where [`AsyncClient::read_status`], sized for 32, times out), 32 bits from it on.
    pub async fn read_status_with_width(
        &mut self,
        address: u8,
        width: StatusWidth,
    ) -> Result<StatusWord, Error> {
        let response = self
            .transact_sized(address, &Request::ReadStatus, Some(width.data_len()))
            .await?;
        status_word(address, width, response)
    }

    async fn read_as<R>(
        &mut self,
        address: u8,
        request: Request,
        pick: impl FnOnce(Reply) -> Option<R>,
    ) -> Result<R, Error> {
        let reply = self.read(address, &request).await?;
        let name = reply.name();
        pick(reply).ok_or_else(|| mismatch(address, request.command(), name))
    }

    typed_commands!(async_method);
}

/// One async method per row of the typed command table (the same rows as the sync client's).
macro_rules! async_method {
    (read $(#[$doc:meta])* $name:ident -> $out:ty = $request:ident, $pat:pat => $value:expr) => {
        $(#[$doc])*
        pub async fn $name(&mut self, address: u8) -> Result<$out, Error> {
            self.read_as(address, Request::$request, |reply| match reply {
                $pat => Some($value),
                _ => None,
            })
            .await
        }
    };
    (write $(#[$doc:meta])* $name:ident($($arg:ident: $ty:ty),*) = $request:expr) => {
        $(#[$doc])*
        pub async fn $name(&mut self, address: u8, $($arg: $ty),*) -> Result<(), Error> {
            self.write(address, &$request).await
        }
    };
}
use async_method;
