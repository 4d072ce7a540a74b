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

use core::marker::PhantomData;
use core::time::Duration;

use crate::command::Command;
use crate::error::{CodecError, Error};
use crate::frame::{ReplyReader, MAX_REPLY_LEN};
use crate::reply::{Reply, Response};
use crate::request::{Request, VelocityPid, MAX_REQUEST_LEN};
use crate::serial::SerialTransport;
use crate::status::{EncoderStatus, Status};
use crate::transport::Transport;

/// Default time allowed for a whole reply (a pty or USB answers well inside it).
pub const DEFAULT_TIMEOUT: Duration = Duration::from_millis(20);
/// Default number of extra attempts after the first.
pub const DEFAULT_RETRIES: u32 = 2;
/// Longest serial watchdog command 14 can carry (255 x 100 ms).
pub const MAX_SERIAL_TIMEOUT: Duration = Duration::from_millis(25_500);
/// Unit of the serial watchdog value.
const SERIAL_TIMEOUT_UNIT_MS: u128 = 100;
/// Default quiet interval that ends a drain after a failed attempt.
///
/// Why 2 ms: the bytes of a reply follow one another back to back, one byte time apart (87 µs
/// at 115200 baud, 1.04 ms at 9600), and a USB CDC link delivers in 1 ms frames; so a reply
/// still arriving never leaves a 2 ms gap on a link of 9600 baud or faster, and 2 ms of silence
/// means it is over. It stays well below the RoboClaw's own 10 ms inter-byte rule (after which
/// the controller drops a partial packet), which the reply timeout already covers: a retry is
/// never sent sooner than a whole timeout after an unanswered request. A drain costs the quiet
/// interval once per failed attempt, nothing on a clean transaction.
pub const DEFAULT_DRAIN_QUIET: Duration = Duration::from_millis(2);
/// Default longest drain before the line counts as babbling.
///
/// Why 100 ms: a transaction's attempts can leave at most three replies of at most 50 bytes
/// (the version text) on the line: 150 bytes, 13 ms at 115200 baud and 78 ms at 19200. A
/// line still busy after 100 ms is not finishing a reply.
pub const DEFAULT_MAX_DRAIN: Duration = Duration::from_millis(100);
/// Bytes read at a time while draining.
pub(crate) const DRAIN_CHUNK: usize = 64;

/// Transaction counters of one client.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Transactions started.
    pub transactions: u64,
    /// Requests put on the wire (first attempts and retries).
    pub attempts: u64,
    /// Attempts after a first one failed.
    pub retries: u64,
    /// Transactions that failed after all their attempts.
    pub failures: u64,
}

impl Stats {
    /// The counts from `earlier` (an earlier snapshot of the same client's counters) to these.
    // Every field is named here, so a counter added later cannot be left out of a difference.
    pub fn since(self, earlier: Stats) -> Stats {
        Stats {
            transactions: self.transactions.saturating_sub(earlier.transactions),
            attempts: self.attempts.saturating_sub(earlier.attempts),
            retries: self.retries.saturating_sub(earlier.retries),
            failures: self.failures.saturating_sub(earlier.failures),
        }
    }
}

/// Drain counters of one client: what the line still carried after failed attempts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DrainStats {
    /// Drains run (after failed attempts and after retries that succeeded).
    pub drains: u64,
    /// Bytes read and thrown away by them.
    pub drained_bytes: u64,
    /// Drains that found the line still busy after the longest drain.
    pub babbling: u64,
}

/// Client settings, in the style of `serialport::new(..).timeout(..).open()`, for a client of
/// kind `K`: [`ClientBuilder`] builds the sync [`Client`],
/// [`AsyncClientBuilder`](crate::AsyncClientBuilder) the [`AsyncClient`](crate::AsyncClient);
/// both take the same settings.
#[derive(Debug, Clone, Copy)]
pub struct Builder<K> {
    settings: Settings,
    kind: PhantomData<K>,
}

/// Builder kind of the sync [`Client`].
#[derive(Debug, Clone, Copy)]
pub enum SyncKind {}

/// Builder kind of the [`AsyncClient`](crate::AsyncClient).
#[derive(Debug, Clone, Copy)]
pub enum AsyncKind {}

/// Settings of a sync [`Client`].
pub type ClientBuilder = Builder<SyncKind>;

impl<K> Default for Builder<K> {
    fn default() -> Self {
        Builder {
            settings: Settings::default(),
            kind: PhantomData,
        }
    }
}

/// The settings of one client, sync or async.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Settings {
    /// Time allowed for a whole reply, per attempt.
    pub(crate) timeout: Duration,
    /// Extra attempts after the first.
    pub(crate) retries: u32,
    /// Silence that ends a drain.
    pub(crate) drain_quiet: Duration,
    /// Longest a drain may take.
    pub(crate) max_drain: Duration,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            timeout: DEFAULT_TIMEOUT,
            retries: DEFAULT_RETRIES,
            drain_quiet: DEFAULT_DRAIN_QUIET,
            max_drain: DEFAULT_MAX_DRAIN,
        }
    }
}

impl<K> Builder<K> {
    /// Default settings: 20 ms per reply, 2 retries, drains ending after 2 ms of quiet and
    /// giving up after 100 ms.
    pub fn new() -> Self {
        Self::default()
    }

    /// Time allowed for a whole reply to arrive, per attempt.
    pub fn timeout(mut self, timeout: Duration) -> Self {
        self.settings.timeout = timeout;
        self
    }

    /// Extra attempts after the first (0 = try once).
    pub fn retries(mut self, retries: u32) -> Self {
        self.settings.retries = retries;
        self
    }

    /// Silence that ends a drain after a failed attempt ([`DEFAULT_DRAIN_QUIET`] explains the
    /// default).
    pub fn drain_quiet(mut self, quiet: Duration) -> Self {
        self.settings.drain_quiet = quiet;
        self
    }

    /// Longest a drain may take before the transaction fails with [`Error::Babbling`]
    /// ([`DEFAULT_MAX_DRAIN`] explains the default).
    pub fn max_drain(mut self, max: Duration) -> Self {
        self.settings.max_drain = max;
        self
    }

    /// The retry and drain bookkeeping of a client on these settings.
    pub(crate) fn core(self) -> Core {
        Core {
            settings: self.settings,
            stats: Stats::default(),
            drain_stats: DrainStats::default(),
            tx: Vec::with_capacity(MAX_REQUEST_LEN),
        }
    }
}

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

/// What the sync and async clients share of a transaction beside their I/O: the settings,
/// the request buffer, the counters and the retry rule (see the module docs).
#[derive(Debug)]
pub(crate) struct Core {
    /// The client's settings.
    pub(crate) settings: Settings,
    /// Transaction counters.
    pub(crate) stats: Stats,
    /// Drain counters.
    pub(crate) drain_stats: DrainStats,
    /// The framed request of the current transaction.
    pub(crate) tx: Vec<u8>,
}

impl Core {
    /// Validates `request`, frames it for `address` into [`Core::tx`] and counts the
    /// transaction; gives its command.
    pub(crate) fn start(&mut self, address: u8, request: &Request) -> Result<Command, Error> {
        request.validate().map_err(Error::InvalidArgument)?;
        self.tx.clear();
        request.encode(address, &mut self.tx);
        self.stats.transactions += 1;
        Ok(request.command())
    }

    /// Counts a request put on the wire.
    pub(crate) fn count_attempt(&mut self) {
        self.stats.attempts += 1;
    }

    /// Whether the line must be drained after attempt number `attempt` (0 = the first) gave
    /// `result`: whatever of this exchange is still arriving must not meet the next attempt
    /// or the next transaction.
    pub(crate) fn must_drain(attempt: u32, result: &Result<Response, Error>) -> bool {
        match result {
            Ok(_) => attempt > 0,
            Err(e) => e.is_retryable(),
        }
    }

    /// After the attempt's drain: the response, `Ok(None)` when another attempt follows
    /// (`attempt` counts it), or the transaction's error (counted as a failure).
    pub(crate) fn settle(
        &mut self,
        address: u8,
        command: Command,
        attempt: &mut u32,
        result: Result<Response, Error>,
    ) -> Result<Option<Response>, Error> {
        match result {
            Ok(response) => Ok(Some(response)),
            Err(e) if e.is_retryable() && *attempt < self.settings.retries => {
                tracing::debug!(address, %command, error = %e, "retrying");
                *attempt += 1;
                self.stats.retries += 1;
                Ok(None)
            }
            Err(e) => Err(self.fail(address, command, e)),
        }
    }

    /// Counts a failed transaction and logs it; gives back its error.
    pub(crate) fn fail(&mut self, address: u8, command: Command, e: Error) -> Error {
        self.stats.failures += 1;
        tracing::warn!(address, %command, error = %e, "transaction failed");
        e
    }

    /// Counts a drain starting.
    pub(crate) fn count_drain(&mut self) {
        self.drain_stats.drains += 1;
    }

    /// Counts `n` more bytes thrown away by the drain that has run for `elapsed` and thrown
    /// away `drained` bytes so far; a drain past its longest is [`Error::Babbling`].
    pub(crate) fn drained(
        &mut self,
        address: u8,
        command: Command,
        drained: &mut u64,
        n: usize,
        elapsed: Duration,
    ) -> Result<(), Error> {
        *drained += n as u64;
        self.drain_stats.drained_bytes += n as u64;
        if elapsed >= self.settings.max_drain {
            self.drain_stats.babbling += 1;
            return Err(Error::Babbling {
                address,
                command,
                drained: *drained,
                limit: self.settings.max_drain,
            });
        }
        Ok(())
    }
}

/// A reply of another kind than `command` asks for.
pub(crate) fn mismatch(address: u8, command: Command, reply: &'static str) -> Error {
    Error::Protocol {
        address,
        command,
        source: CodecError::Mismatch { command, reply },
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

/// Converts a watchdog duration to command 14's units of 100 ms (rounded to nearest).
pub fn serial_timeout_tenths(timeout: Duration) -> Result<u8, CodecError> {
    let tenths = (timeout.as_millis() + SERIAL_TIMEOUT_UNIT_MS / 2) / SERIAL_TIMEOUT_UNIT_MS;
    u8::try_from(tenths).map_err(|_| CodecError::OutOfRange {
        field: "serial timeout (100 ms units)",
        value: i64::try_from(tenths).unwrap_or(i64::MAX),
    })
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
        let command = self.core.start(address, request)?;
        let mut attempt = 0;
        loop {
            self.core.count_attempt();
            let result = self.attempt(address, command);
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

    fn attempt(&mut self, address: u8, command: Command) -> Result<Response, Error> {
        // Stale bytes (a late reply to an earlier attempt) must never be read as this reply.
        self.transport.discard_input()?;
        self.transport.write_all(&self.core.tx)?;
        let deadline = self
            .transport
            .now()
            .saturating_add(self.core.settings.timeout);
        let mut reader = ReplyReader::new(address, command);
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
        match self.transact(address, request)? {
            Response::Ack => Ok(()),
            Response::Data(reply) => Err(mismatch(address, request.command(), reply.name())),
        }
    }

    /// Sends a read and returns its typed reply.
    pub fn read(&mut self, address: u8, request: &Request) -> Result<Reply, Error> {
        match self.transact(address, request)? {
            Response::Data(reply) => Ok(reply),
            Response::Ack => Err(mismatch(address, request.command(), "Ack")),
        }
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

    /// Cmd 78: both encoder counts (M1, M2).
    pub fn read_encoders(&mut self, address: u8) -> Result<(i32, i32), Error> {
        self.read_as(address, Request::ReadEncoders, |r| match r {
            Reply::Encoders { m1, m2 } => Some((m1, m2)),
            _ => None,
        })
    }

    /// Cmd 16: encoder M1 count and status.
    pub fn read_encoder_m1(&mut self, address: u8) -> Result<(i32, EncoderStatus), Error> {
        self.read_encoder(address, Request::ReadEncoderM1)
    }

    /// Cmd 17: encoder M2 count and status.
    pub fn read_encoder_m2(&mut self, address: u8) -> Result<(i32, EncoderStatus), Error> {
        self.read_encoder(address, Request::ReadEncoderM2)
    }

    fn read_encoder(&mut self, address: u8, req: Request) -> Result<(i32, EncoderStatus), Error> {
        self.read_as(address, req, |r| match r {
            Reply::Encoder { count, status } => Some((count, status)),
            _ => None,
        })
    }

    /// Cmd 18: encoder speed M1 in counts/s (signed).
    pub fn read_speed_m1(&mut self, address: u8) -> Result<i32, Error> {
        self.read_speed(address, Request::ReadSpeedM1)
    }

    /// Cmd 19: encoder speed M2 in counts/s (signed).
    pub fn read_speed_m2(&mut self, address: u8) -> Result<i32, Error> {
        self.read_speed(address, Request::ReadSpeedM2)
    }

    fn read_speed(&mut self, address: u8, req: Request) -> Result<i32, Error> {
        self.read_as(address, req, |r| match r {
            Reply::Speed { speed, .. } => Some(speed),
            _ => None,
        })
    }

    /// Cmd 79: both raw (1/300 s) speeds in counts/s.
    pub fn read_instant_speeds(&mut self, address: u8) -> Result<(i32, i32), Error> {
        self.read_speeds(address, Request::ReadInstantSpeeds)
    }

    /// Cmd 108: both average speeds in counts/s.
    pub fn read_average_speeds(&mut self, address: u8) -> Result<(i32, i32), Error> {
        self.read_speeds(address, Request::ReadAverageSpeeds)
    }

    fn read_speeds(&mut self, address: u8, req: Request) -> Result<(i32, i32), Error> {
        self.read_as(address, req, |r| match r {
            Reply::Speeds { m1, m2 } => Some((m1, m2)),
            _ => None,
        })
    }

    /// Cmd 21: firmware version text (without the LF and NUL).
    pub fn read_version(&mut self, address: u8) -> Result<String, Error> {
        self.read_as(address, Request::ReadVersion, |r| match r {
            Reply::Version(text) => Some(text),
            _ => None,
        })
    }

    /// Cmd 24: main battery voltage in volts.
    pub fn read_main_battery(&mut self, address: u8) -> Result<f64, Error> {
        self.read_voltage(address, Request::ReadMainBattery)
    }

    /// Cmd 25: logic battery voltage in volts.
    pub fn read_logic_battery(&mut self, address: u8) -> Result<f64, Error> {
        self.read_voltage(address, Request::ReadLogicBattery)
    }

    fn read_voltage(&mut self, address: u8, req: Request) -> Result<f64, Error> {
        self.read_as(address, req, |r| match r {
            Reply::Voltage(tenths) => Some(f64::from(tenths) / 10.0),
            _ => None,
        })
    }

    /// Cmd 15: the serial watchdog.
    pub fn read_serial_timeout(&mut self, address: u8) -> Result<Duration, Error> {
        self.read_as(address, Request::ReadSerialTimeout, |r| match r {
            Reply::SerialTimeout(t) => Some(Duration::from_millis(u64::from(t) * 100)),
            _ => None,
        })
    }

    /// Cmd 47: buffer lengths (M1, M2); 0x80 = empty and idle.
    pub fn read_buffers(&mut self, address: u8) -> Result<(u8, u8), Error> {
        self.read_as(address, Request::ReadBuffers, |r| match r {
            Reply::Buffers { m1, m2 } => Some((m1, m2)),
            _ => None,
        })
    }

    /// Cmd 48: duty the motors are driven with (M1, M2), +-32767.
    pub fn read_pwms(&mut self, address: u8) -> Result<(i16, i16), Error> {
        self.read_as(address, Request::ReadPwms, |r| match r {
            Reply::Pwms { m1, m2 } => Some((m1, m2)),
            _ => None,
        })
    }

    /// Cmd 49: motor currents (M1, M2) in amps.
    pub fn read_currents(&mut self, address: u8) -> Result<(f64, f64), Error> {
        self.read_as(address, Request::ReadCurrents, |r| match r {
            Reply::Currents { m1, m2 } => Some((f64::from(m1) / 100.0, f64::from(m2) / 100.0)),
            _ => None,
        })
    }

    /// Cmd 55: velocity PID M1.
    pub fn read_velocity_pid_m1(&mut self, address: u8) -> Result<VelocityPid, Error> {
        self.read_pid(address, Request::ReadVelocityPidM1)
    }

    /// Cmd 56: velocity PID M2.
    pub fn read_velocity_pid_m2(&mut self, address: u8) -> Result<VelocityPid, Error> {
        self.read_pid(address, Request::ReadVelocityPidM2)
    }

    fn read_pid(&mut self, address: u8, req: Request) -> Result<VelocityPid, Error> {
        self.read_as(address, req, |r| match r {
            Reply::VelocityPid(pid) => Some(pid),
            _ => None,
        })
    }

    /// Cmd 82: temperature 1 in degC.
    pub fn read_temperature(&mut self, address: u8) -> Result<f64, Error> {
        self.read_as(address, Request::ReadTemperature1, |r| match r {
            Reply::Temperature(t) => Some(f64::from(t) / 10.0),
            _ => None,
        })
    }

    /// Cmd 90: status and warning flags.
    pub fn read_status(&mut self, address: u8) -> Result<Status, Error> {
        self.read_as(address, Request::ReadStatus, |r| match r {
            Reply::Status(s) => Some(s),
            _ => None,
        })
    }

    /// Cmd 14: arms the serial watchdog (rounded to 100 ms; at most 25.5 s; 0 disarms on
    /// the firmware seen so far).
    pub fn set_serial_timeout(&mut self, address: u8, timeout: Duration) -> Result<(), Error> {
        let tenths = serial_timeout_tenths(timeout).map_err(Error::InvalidArgument)?;
        self.write(address, &Request::SetSerialTimeout { tenths })
    }

    /// Cmd 20: resets both encoders to zero.
    pub fn reset_encoders(&mut self, address: u8) -> Result<(), Error> {
        self.write(address, &Request::ResetEncoders)
    }

    /// Cmd 22: sets the encoder M1 count.
    pub fn set_encoder_m1(&mut self, address: u8, count: i32) -> Result<(), Error> {
        self.write(address, &Request::SetEncoderM1(count))
    }

    /// Cmd 23: sets the encoder M2 count.
    pub fn set_encoder_m2(&mut self, address: u8, count: i32) -> Result<(), Error> {
        self.write(address, &Request::SetEncoderM2(count))
    }

    /// Cmd 32: duty M1, -32767..=32767.
    pub fn duty_m1(&mut self, address: u8, duty: i16) -> Result<(), Error> {
        self.write(address, &Request::DutyM1(duty))
    }

    /// Cmd 33: duty M2, -32767..=32767.
    pub fn duty_m2(&mut self, address: u8, duty: i16) -> Result<(), Error> {
        self.write(address, &Request::DutyM2(duty))
    }

    /// Cmd 34: duty M1 and M2, -32767..=32767 each.
    pub fn duty_m1m2(&mut self, address: u8, m1: i16, m2: i16) -> Result<(), Error> {
        self.write(address, &Request::DutyM1M2 { m1, m2 })
    }

    /// Both motors to duty 0 (cmd 34).
    pub fn stop(&mut self, address: u8) -> Result<(), Error> {
        self.duty_m1m2(address, 0, 0)
    }

    /// Cmd 35: speed M1 in counts/s.
    pub fn speed_m1(&mut self, address: u8, speed: i32) -> Result<(), Error> {
        self.write(address, &Request::SpeedM1(speed))
    }

    /// Cmd 36: speed M2 in counts/s.
    pub fn speed_m2(&mut self, address: u8, speed: i32) -> Result<(), Error> {
        self.write(address, &Request::SpeedM2(speed))
    }

    /// Cmd 37: speeds M1 and M2 in counts/s.
    pub fn speed_m1m2(&mut self, address: u8, m1: i32, m2: i32) -> Result<(), Error> {
        self.write(address, &Request::SpeedM1M2 { m1, m2 })
    }

    /// Cmd 28: velocity PID M1.
    pub fn set_velocity_pid_m1(&mut self, address: u8, pid: VelocityPid) -> Result<(), Error> {
        self.write(address, &Request::SetVelocityPidM1(pid))
    }

    /// Cmd 29: velocity PID M2.
    pub fn set_velocity_pid_m2(&mut self, address: u8, pid: VelocityPid) -> Result<(), Error> {
        self.write(address, &Request::SetVelocityPidM2(pid))
    }

    /// Cmd 94: writes the settings to non-volatile memory (sent with its key).
    pub fn write_settings(&mut self, address: u8) -> Result<(), Error> {
        self.write(address, &Request::WriteSettings)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ErrorKind;
    use crate::mock::MockTransport;
    use crate::request::MAX_DUTY;

    const ENC_M1_7: [u8; 7] = [0x00, 0x00, 0x00, 0x07, 0x00, 0x28, 0xEA];
    const ENC_M1_123456: [u8; 7] = [0x00, 0x01, 0xE2, 0x40, 0x00, 0x04, 0x54];
    const ENC_M1_BAD_CRC: [u8; 7] = [0x00, 0x01, 0xE2, 0x40, 0x00, 0x04, 0x55];
    const ENC_M1_DATA_ONLY_CRC: [u8; 7] = [0x00, 0x01, 0xE2, 0x40, 0x00, 0xB5, 0x29];
    const DUTY_M1_100: [u8; 6] = [0x80, 0x20, 0x00, 0x64, 0x77, 0xDC];

    fn client(retries: u32) -> Client<MockTransport> {
        ClientBuilder::new()
            .retries(retries)
            .build(MockTransport::new())
    }

    #[test]
    fn retry_after_one_lost_reply_succeeds_and_is_counted() {
        let mut c = client(2);
        c.transport_mut().silence().reply(ENC_M1_7);
        let (count, status) = c.read_encoder_m1(0x80).unwrap();
        assert_eq!((count, status), (7, EncoderStatus::empty()));
        assert_eq!(c.transport().writes(), [vec![0x80, 0x10], vec![0x80, 0x10]]);
        let stats = c.stats();
        assert_eq!(
            stats,
            Stats {
                transactions: 1,
                attempts: 2,
                retries: 1,
                failures: 0
            }
        );
    }

    #[test]
    fn stats_since_an_earlier_snapshot_count_only_the_transactions_in_between() {
        let mut c = client(1);
        c.transport_mut().reply(ENC_M1_7);
        c.read_encoder_m1(0x80).unwrap();
        let before = c.stats();
        c.transport_mut()
            .silence()
            .reply(ENC_M1_7)
            .silence()
            .silence();
        c.read_encoder_m1(0x80).unwrap();
        c.read_encoder_m1(0x80).unwrap_err();
        assert_eq!(
            c.stats().since(before),
            Stats {
                transactions: 2,
                attempts: 4,
                retries: 2,
                failures: 1
            }
        );
    }

    #[test]
    fn crc_mismatch_surfaces_as_a_crc_error_with_both_values() {
        let mut c = client(1);
        c.transport_mut()
            .reply(ENC_M1_BAD_CRC)
            .reply(ENC_M1_BAD_CRC);
        let err = c.read_encoder_m1(0x80).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::Crc);
        assert!(matches!(
            err,
            Error::Crc {
                address: 0x80,
                command: Command::ReadEncoderM1,
                expected: 0x0454,
                received: 0x0455
            }
        ));
        assert_eq!(c.stats().attempts, 2);
        assert_eq!(c.stats().failures, 1);
    }

    #[test]
    fn reply_crc_over_data_only_is_rejected() {
        let mut c = client(1);
        c.transport_mut()
            .reply(ENC_M1_DATA_ONLY_CRC)
            .reply(ENC_M1_DATA_ONLY_CRC);
        let err = c.read_encoder_m1(0x80).unwrap_err();
        assert!(matches!(
            err,
            Error::Crc {
                expected: 0x0454,
                received: 0xB529,
                ..
            }
        ));
    }

    #[test]
    fn garbage_waiting_before_the_request_is_discarded() {
        let mut c = client(0);
        c.transport_mut()
            .inject_input(&[0x13, 0xFF, 0x00])
            .reply(ENC_M1_123456);
        assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 123_456);
        assert_eq!(c.stats().attempts, 1);
        assert!(c.transport().discards() >= 1);
    }

    #[test]
    fn garbage_arriving_ahead_of_a_reply_fails_its_crc_and_the_retry_recovers() {
        let mut noisy = vec![0x13];
        noisy.extend_from_slice(&ENC_M1_123456);
        let mut c = client(1);
        c.transport_mut().reply(noisy.clone()).reply(ENC_M1_123456);
        assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 123_456);
        assert_eq!(c.stats().retries, 1);

        let mut once = client(0);
        once.transport_mut().reply(noisy);
        assert_eq!(
            once.read_encoder_m1(0x80).unwrap_err().kind(),
            ErrorKind::Crc
        );
    }

    const MS: Duration = Duration::from_millis(1);
    const US: Duration = Duration::from_micros(1);

    #[test]
    fn garbage_before_a_reply_still_arriving_is_drained_and_the_retry_gets_the_right_value() {
        // Two stray bytes push the reply's last four bytes past the seven the client reads;
        // they are still on their way when the CRC fails.
        let mut head = vec![0x13, 0x37];
        head.extend_from_slice(&ENC_M1_123456[..3]);
        let mut c = client(1);
        c.transport_mut()
            .reply_in_pieces(vec![
                (Duration::ZERO, head),
                (300 * US, ENC_M1_123456[3..5].to_vec()),
                (600 * US, ENC_M1_123456[5..].to_vec()),
            ])
            .reply_after(MS, ENC_M1_7);
        assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 7);
        assert_eq!(c.stats().retries, 1);
        assert_eq!(c.drain_stats().drained_bytes, 2, "the reply's tail");
        assert_eq!(c.transport().pending(), 0);
    }

    #[test]
    fn a_reply_stalled_past_the_timeout_is_never_taken_as_the_retrys_answer() {
        // Attempt 1: half a reply, then its tail 25 ms later, after the 20 ms timeout and the
        // 2 ms drain, so it lands in front of attempt 2's (streaming) reply.
        let mut c = client(2);
        c.transport_mut()
            .reply_in_pieces(vec![
                (Duration::ZERO, ENC_M1_123456[..3].to_vec()),
                (25 * MS, ENC_M1_123456[3..].to_vec()),
            ])
            .reply_in_pieces(vec![
                (5 * MS, ENC_M1_7[..3].to_vec()),
                (5 * MS + 500 * US, ENC_M1_7[3..].to_vec()),
            ])
            .reply_after(MS, ENC_M1_7);
        assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 7);
        // Attempt 2 read the old tail plus the start of its own reply: a CRC failure, then
        // the rest of its reply was drained before attempt 3.
        assert_eq!(c.stats().attempts, 3);
        assert_eq!(c.drain_stats().drained_bytes, 4);
        assert_eq!(c.transport().pending(), 0);
    }

    #[test]
    fn a_stale_whole_reply_of_the_same_command_arriving_during_the_drain_is_not_taken() {
        let mut c = client(1);
        c.transport_mut()
            .reply_after(21 * MS, ENC_M1_123456)
            .reply_after(MS, ENC_M1_7);
        assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 7);
        assert_eq!(c.drain_stats().drained_bytes, 7);
    }

    #[test]
    fn a_whole_reply_later_than_timeout_and_quiet_is_beyond_what_timing_can_tell() {
        // Without a sequence number a reply 23 ms late (20 ms timeout + 2 ms quiet + 1 ms)
        // looks exactly like the retry's answer; this is the documented limit.
        let mut c = client(1);
        c.transport_mut()
            .reply_after(23 * MS, ENC_M1_123456)
            .reply_after(3 * MS, ENC_M1_7);
        assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 123_456);
        // A longer quiet interval moves the limit out.
        let mut patient = ClientBuilder::new()
            .retries(1)
            .drain_quiet(5 * MS)
            .build(MockTransport::new());
        patient
            .transport_mut()
            .reply_after(23 * MS, ENC_M1_123456)
            .reply_after(3 * MS, ENC_M1_7);
        assert_eq!(patient.read_encoder_m1(0x80).unwrap().0, 7);
    }

    #[test]
    fn after_a_retry_succeeds_its_own_late_answer_is_drained_before_the_next_transaction() {
        let mut c = client(1);
        // Attempt 1's ack comes 25 ms late, during attempt 2, and is taken as the (identical)
        // write's ack; attempt 2's own ack follows and must not be the next read's first byte.
        c.transport_mut()
            .reply_after(25 * MS, [0xFF])
            .reply_after(4 * MS, [0xFF])
            .reply_after(500 * US, ENC_M1_7);
        c.duty_m1(0x80, 100).unwrap();
        assert_eq!(c.drain_stats().drained_bytes, 1);
        let mut once = c;
        once.core.settings.retries = 0;
        assert_eq!(once.read_encoder_m1(0x80).unwrap().0, 7);
    }

    #[test]
    fn a_line_that_never_goes_quiet_ends_the_transaction_as_babbling_without_resending() {
        let mut c = ClientBuilder::new()
            .retries(2)
            .max_drain(5 * MS)
            .build(MockTransport::new());
        c.transport_mut().babble(0x55);
        let err = c.read_encoders(0x80).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::Babbling);
        assert!(!err.is_retryable());
        assert!(
            matches!(err, Error::Babbling { address: 0x80, command: Command::ReadEncoders, drained, .. } if drained > 0)
        );
        assert_eq!(c.transport().writes().len(), 1);
        assert_eq!(c.stats().failures, 1);
        assert_eq!(c.drain_stats().babbling, 1);
    }

    #[test]
    fn a_lost_reply_costs_exactly_the_timeout_and_one_quiet_interval_on_the_transports_clock() {
        let mut c = client(1);
        c.transport_mut().silence().reply(ENC_M1_7);
        c.read_encoder_m1(0x80).unwrap();
        // Attempt 1 waits the whole timeout and its drain one quiet interval; the retry's
        // answer is there at once, and the drain after a successful retry waits one more.
        assert_eq!(
            c.transport().now(),
            DEFAULT_TIMEOUT + DEFAULT_DRAIN_QUIET + DEFAULT_DRAIN_QUIET
        );
    }

    #[test]
    fn the_reply_deadline_counts_the_time_the_transport_spent_delivering_the_first_bytes() {
        // The reply's pieces come at 0, 15 ms and 22 ms of the transport's time: the whole
        // reply is 2 ms past the 20 ms deadline, however little wall time the reads took.
        let mut c = client(0);
        c.transport_mut().reply_in_pieces(vec![
            (Duration::ZERO, ENC_M1_123456[..3].to_vec()),
            (15 * MS, ENC_M1_123456[3..5].to_vec()),
            (22 * MS, ENC_M1_123456[5..].to_vec()),
        ]);
        let err = c.read_encoder_m1(0x80).unwrap_err();
        assert!(matches!(
            err,
            Error::Timeout {
                received: 5,
                expected: 7,
                ..
            }
        ));
        // The drain takes the tail at 22 ms and ends a quiet interval later.
        assert_eq!(c.drain_stats().drained_bytes, 2);
        assert_eq!(c.transport().now(), 22 * MS + DEFAULT_DRAIN_QUIET);
    }

    #[test]
    fn a_clean_transaction_does_not_drain() {
        let mut c = client(2);
        c.transport_mut().reply(ENC_M1_7);
        c.read_encoder_m1(0x80).unwrap();
        assert_eq!(c.drain_stats(), DrainStats::default());
        assert_eq!(c.transport().now(), Duration::ZERO);
    }

    #[test]
    fn late_stale_ack_is_never_taken_as_the_next_ack() {
        let mut c = client(0);
        // The first write's ack comes only after the host gave up ...
        c.transport_mut().late_reply([0xFF]).silence();
        let first = c.duty_m1(0x80, 100).unwrap_err();
        assert_eq!(first.kind(), ErrorKind::Timeout);
        // ... and must not be read as the ack of the next write, which gets none.
        let second = c.duty_m1(0x80, 100).unwrap_err();
        assert!(matches!(
            second,
            Error::Timeout {
                received: 0,
                expected: 1,
                ..
            }
        ));
    }

    #[test]
    fn late_stale_reply_byte_is_not_read_as_a_bad_ack() {
        let mut c = client(0);
        c.transport_mut().late_reply(ENC_M1_7).reply([0xFF]);
        assert!(c.read_encoder_m1(0x80).is_err());
        c.duty_m1(0x80, 100).unwrap();
    }

    #[test]
    fn unacknowledged_write_is_sent_once_per_attempt_then_times_out() {
        let mut c = client(1);
        let err = c.duty_m1(0x80, 100).unwrap_err();
        assert_eq!(
            c.transport().writes(),
            [DUTY_M1_100.to_vec(), DUTY_M1_100.to_vec()]
        );
        assert!(matches!(
            err,
            Error::Timeout {
                address: 0x80,
                command: Command::DutyM1,
                received: 0,
                expected: 1
            }
        ));
    }

    #[test]
    fn timeout_says_which_reply_byte_was_missing() {
        let mut c = client(0);
        c.transport_mut().reply([0x00, 0x01, 0xE2]);
        let err = c.read_encoder_m1(0x80).unwrap_err();
        assert!(matches!(
            err,
            Error::Timeout {
                received: 3,
                expected: 7,
                ..
            }
        ));
        assert!(err.to_string().contains("timed out"));
    }

    #[test]
    fn unanswered_version_read_is_an_error_not_an_empty_string() {
        let mut c = client(1);
        let err = c.read_version(0x80).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::Timeout);
        assert_eq!(c.transport().writes(), [vec![0x80, 0x15], vec![0x80, 0x15]]);
    }

    #[test]
    fn ack_other_than_ff_is_a_bad_ack_error() {
        let mut c = client(0);
        c.transport_mut().reply([0x00]);
        let err = c.duty_m1(0x80, 16384).unwrap_err();
        assert!(matches!(err, Error::BadAck { byte: 0x00, .. }));
    }

    #[test]
    fn duty_of_minus_32768_is_refused_before_anything_is_sent() {
        let mut c = client(0);
        let err = c.duty_m1m2(0x80, i16::MIN, 0).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::InvalidArgument);
        assert!(c.transport().writes().is_empty());
        c.transport_mut().reply([0xFF]);
        c.duty_m1m2(0x80, -MAX_DUTY, MAX_DUTY).unwrap();
    }

    #[test]
    fn disconnected_port_fails_at_once_without_retries() {
        let mut c = client(2);
        c.transport_mut().disconnect();
        let err = c.read_encoders(0x80).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::Disconnected);
        assert_eq!(c.stats().retries, 0);
        assert_eq!(c.stats().failures, 1);
    }

    #[test]
    fn several_addresses_share_one_port() {
        let mut c = client(0);
        c.transport_mut()
            .reply([0xFF])
            .reply([0x00, 0x00, 0x03, 0xE8, 0xFF, 0xFF, 0xFC, 0x18, 0x7E, 0x0E]);
        c.duty_m1(0x81, 32767).unwrap();
        assert_eq!(c.read_encoders(0x80).unwrap(), (1000, -1000));
        assert_eq!(
            c.transport().writes(),
            [vec![0x81, 0x20, 0x7F, 0xFF, 0x2B, 0xDD], vec![0x80, 0x4E]]
        );
    }

    #[test]
    fn serial_timeout_is_sent_in_tenths_and_limited_to_25_5_s() {
        let mut c = client(0);
        c.transport_mut().reply([0xFF]);
        c.set_serial_timeout(0x80, Duration::from_secs(1)).unwrap();
        assert_eq!(c.transport().writes(), [vec![0x80, 0x0E, 0x0A, 0xB9, 0x1F]]);
        let err = c
            .set_serial_timeout(0x80, Duration::from_secs(30))
            .unwrap_err();
        assert_eq!(err.kind(), ErrorKind::InvalidArgument);
        assert_eq!(serial_timeout_tenths(MAX_SERIAL_TIMEOUT), Ok(255));
    }

    #[test]
    fn status_flags_are_decoded() {
        let mut c = client(0);
        c.transport_mut()
            .reply([0x00, 0x04, 0x00, 0x01, 0x4B, 0x5D]);
        let s = c.read_status(0x80).unwrap();
        assert_eq!(s, Status::E_STOP | Status::MAIN_BATTERY_HIGH_WARNING);
    }

    #[test]
    fn version_text_is_read_to_its_nul() {
        let mut c = client(0);
        let mut reply = b"USB Roboclaw 2x7a v4.1.34\n\0".to_vec();
        reply.extend_from_slice(&[0x0B, 0xF6]);
        c.transport_mut().reply(reply);
        assert_eq!(c.read_version(0x80).unwrap(), "USB Roboclaw 2x7a v4.1.34");
    }
}
