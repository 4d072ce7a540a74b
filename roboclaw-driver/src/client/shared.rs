//! What the sync [`Client`](super::Client) and the async client share beside their I/O: the
//! settings and their builder, the counters, and the retry and drain rule of a transaction
//! (the rule itself is explained in [`crate::client`]).

use core::marker::PhantomData;
use core::time::Duration;

use crate::command::Command;
use crate::error::{CodecError, Error};
use crate::reply::{Reply, Response};
use crate::request::{Request, MAX_REQUEST_LEN};
use crate::status::{StatusWidth, StatusWord};

/// Default time allowed for a whole reply (a pty or USB answers well inside it).
pub const DEFAULT_TIMEOUT: Duration = Duration::from_millis(20);
/// Default number of extra attempts after the first.
pub const DEFAULT_RETRIES: u32 = 2;
/// Longest serial watchdog command 14 can carry (255 x 100 ms).
pub const MAX_SERIAL_TIMEOUT: Duration = Duration::from_millis(25_500);
/// Unit of the serial watchdog value (command 14), ms.
pub const SERIAL_TIMEOUT_UNIT_MS: u64 = 100;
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
/// kind `K`: [`ClientBuilder`] builds the sync [`Client`](crate::Client), `AsyncClientBuilder`
/// (feature `async`) the `AsyncClient`; both take the same settings.
#[derive(Debug, Clone, Copy)]
pub struct Builder<K> {
    settings: Settings,
    kind: PhantomData<K>,
}

/// Builder kind of the sync [`Client`](crate::Client).
#[derive(Debug, Clone, Copy)]
pub enum SyncKind {}

/// Builder kind of the `AsyncClient` (feature `async`).
#[derive(Debug, Clone, Copy)]
pub enum AsyncKind {}

/// Settings of a sync [`Client`](crate::Client).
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

/// One builder method per setting, named after its field of [`Settings`].
macro_rules! settings {
    ($($(#[$doc:meta])* $name:ident: $ty:ty;)*) => {$(
        $(#[$doc])*
        pub fn $name(mut self, $name: $ty) -> Self {
            self.settings.$name = $name;
            self
        }
    )*};
}

impl<K> Builder<K> {
    /// Default settings: 20 ms per reply, 2 retries, drains ending after 2 ms of quiet and
    /// giving up after 100 ms.
    pub fn new() -> Self {
        Self::default()
    }

    settings! {
        /// Time allowed for a whole reply to arrive, per attempt.
        timeout: Duration;
        /// Extra attempts after the first (0 = try once).
        retries: u32;
        /// Silence that ends a drain after a failed attempt ([`DEFAULT_DRAIN_QUIET`] explains
        /// the default).
        drain_quiet: Duration;
        /// Longest a drain may take before the transaction fails with [`Error::Babbling`]
        /// ([`DEFAULT_MAX_DRAIN`] explains the default).
        max_drain: Duration;
    }

    /// The retry and drain bookkeeping of a client on these settings.
    pub(crate) fn core(self) -> Core {
        Core {
            settings: self.settings,
            stats: Stats::default(),
            drain_stats: DrainStats::default(),
            tx: Vec::with_capacity(MAX_REQUEST_LEN),
            // Room for a cycle's writes to three controllers before the first cycle.
            burst: Vec::with_capacity(3 * MAX_REQUEST_LEN),
        }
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
    /// The framed requests of the current burst of writes (sync client only).
    pub(crate) burst: Vec<u8>,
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

/// Cmd 90's reply read at `width` as the status word, or the mismatch it is.
pub(crate) fn status_word(
    address: u8,
    width: StatusWidth,
    response: Response,
) -> Result<StatusWord, Error> {
    let command = Command::ReadStatus;
    match (width, response) {
        (StatusWidth::Bits16, Response::Data(Reply::LegacyStatus(s))) => Ok(StatusWord::Bits16(s)),
        (StatusWidth::Bits32, Response::Data(Reply::Status(s))) => Ok(StatusWord::Bits32(s)),
        (_, Response::Data(reply)) => Err(mismatch(address, command, reply.name())),
        (_, Response::Ack) => Err(mismatch(address, command, "Ack")),
    }
}

/// Converts a watchdog duration to command 14's units of 100 ms (rounded to nearest).
pub fn serial_timeout_tenths(timeout: Duration) -> Result<u8, CodecError> {
    let unit = u128::from(SERIAL_TIMEOUT_UNIT_MS);
    let tenths = (timeout.as_millis() + unit / 2) / unit;
    u8::try_from(tenths).map_err(|_| CodecError::OutOfRange {
        field: "serial timeout (100 ms units)",
        value: i64::try_from(tenths).unwrap_or(i64::MAX),
    })
}
