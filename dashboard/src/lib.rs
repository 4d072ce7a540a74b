//! A read-only live web page of a platform run: the platform drawn from its pose estimate, the
//! leg errors and the pose over the last seconds, and the loop's counters.
//!
//! The control loop hands a [`Snapshot`] to the [`Publisher`] each cycle; the [`Dashboard`]
//! serves the page from its own thread with a single-threaded tokio runtime. The two meet in
//! one slot taken with `try_lock` on both sides' terms: the loop never waits (a cycle that finds
//! the slot busy skips its handoff and counts it), and the server holds the slot only to copy a
//! fixed-size value out, never while it serializes or writes to a socket, so a slow or stalled
//! browser cannot delay a cycle. The page polls `/api/state` (20 Hz); every asset is embedded in
//! the binary, so it works with no network. The server also samples the slot at the poll rate
//! into the last [`HISTORY_S`] seconds (`/api/history`), so a page opened mid-run or after it
//! plots them at once. Nothing the server answers moves the platform: it has no route that
//! takes input.
//!
//! However clients use it, the server's work is bounded and yields to the loop's: its thread
//! runs at SCHED_IDLE, below every other thread (the kernel's tty workers that carry the
//! boards' bytes included), the history's body is serialized once per recorded cycle rather
//! than per request, and [`Limits`] bound what clients can hold: a connection that has not sent a whole request's
//! headers within [`Limits::header_timeout`] of opening, or of its last response, is closed,
//! one open for [`Limits::lifetime`] is closed after its response under way, beyond
//! [`Limits::max_connections`] a connection is answered 503 and closed, and requests beyond
//! [`Limits::max_requests_per_s`] wait their turn.

mod history;
mod server;
mod snapshot;

use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError, TryLockError};
use std::thread::JoinHandle;
use std::time::Duration;

pub use history::{History, Sample, HISTORY_S};
pub use snapshot::{
    LoopCounters, Point, PoseView, Rejected, RunInfo, Snapshot, StreamCounters, LEGS,
    MAX_REJECT_REASONS,
};

/// How often the page asks for the state, ms (20 Hz: the plots update at least 10 times a second).
pub const POLL_PERIOD_MS: u32 = 50;

/// What the server lets clients hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// A connection that has not sent a whole request's headers this long after it opened, or
    /// after its last response (an idle keep-alive one), is closed.
    pub header_timeout: Duration,
    /// Connections served at once; one more is answered 503 and closed.
    pub max_connections: usize,
    /// A connection open this long is closed after its response under way, and at once if
    /// that has not ended a header timeout later: a client that stops reading its responses
    /// cannot keep its place (a browser reconnects for its next request).
    pub lifetime: Duration,
    /// Requests answered per second, all connections together; more wait their turn.
    pub max_requests_per_s: u32,
}

impl Limits {
    /// What [`Dashboard::serve`] uses: 5 s (the page asks every 50 ms), 64 connections (a
    /// browser opens up to 6 per page; 64 stay well inside a process's 256 file
    /// descriptors), 60 s, and 500 requests a second (25 open pages).
    pub const DEFAULT: Self = Self {
        header_timeout: Duration::from_secs(5),
        max_connections: 64,
        lifetime: Duration::from_secs(60),
        max_requests_per_s: 500,
    };
}

impl Default for Limits {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Errors starting the dashboard.
#[derive(Debug, thiserror::Error)]
pub enum DashboardError {
    /// The address could not be bound (in use, not local, no permission).
    #[error("dashboard: cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A limit that would serve nothing: no connection, or no time to send a request.
    #[error("dashboard: {0}")]
    Limits(&'static str),
    /// The server's thread or runtime could not be started.
    #[error("dashboard: cannot start the server: {0}")]
    Start(std::io::Error),
}

/// The state both sides share: the latest snapshot, the run's info, and how many handoffs
/// were made and skipped.
#[derive(Debug, Default)]
struct Shared {
    latest: Mutex<Option<Snapshot>>,
    info: Mutex<RunInfo>,
    published: AtomicU64,
    skipped: AtomicU64,
}

impl Shared {
    /// The latest snapshot, copied out under the lock.
    fn latest(&self) -> Option<Snapshot> {
        // A poisoned lock only means a panic elsewhere while copying: the data is plain and
        // whole, so it is still shown.
        *self.latest.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The latest snapshot (copied out under the lock), the info, and the handoff counts.
    fn state(&self) -> (Option<Snapshot>, RunInfo, u64, u64) {
        let latest = self.latest();
        let info = self
            .info
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone();
        (
            latest,
            info,
            self.published.load(Ordering::Relaxed),
            self.skipped.load(Ordering::Relaxed),
        )
    }
}

/// The control loop's end: hands snapshots to the server without ever waiting.
#[derive(Debug, Clone)]
pub struct Publisher {
    shared: Arc<Shared>,
}

impl Publisher {
    /// Offers `snapshot` to the page; returns at once. `false` when the server was copying
    /// the previous one at that instant: this one is dropped (the next cycle's replaces it).
    pub fn publish(&self, snapshot: &Snapshot) -> bool {
        match self.shared.latest.try_lock() {
            Ok(mut slot) => {
                *slot = Some(*snapshot);
                drop(slot);
                self.shared.published.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(TryLockError::Poisoned(p)) => {
                *p.into_inner() = Some(*snapshot);
                self.shared.published.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(TryLockError::WouldBlock) => {
                self.shared.skipped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Snapshots handed over so far.
    pub fn published(&self) -> u64 {
        self.shared.published.load(Ordering::Relaxed)
    }

    /// Snapshots dropped because the server was copying at that instant.
    pub fn skipped(&self) -> u64 {
        self.shared.skipped.load(Ordering::Relaxed)
    }
}

/// The running server; stops it when dropped.
#[derive(Debug)]
pub struct Dashboard {
    addr: SocketAddr,
    shared: Arc<Shared>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl Dashboard {
    /// Listens on `addr` (port 0 picks a free one) and serves the page from a thread of its
    /// own, within [`Limits::DEFAULT`]; returns once the socket is bound, so a browser may
    /// connect at once.
    pub fn serve(addr: SocketAddr, info: RunInfo) -> Result<(Self, Publisher), DashboardError> {
        Self::serve_with(addr, info, Limits::DEFAULT)
    }

    /// [`Self::serve`] within `limits`.
    pub fn serve_with(
        addr: SocketAddr,
        info: RunInfo,
        limits: Limits,
    ) -> Result<(Self, Publisher), DashboardError> {
        if limits.max_connections == 0 {
            return Err(DashboardError::Limits("max_connections must be at least 1"));
        }
        if limits.header_timeout.is_zero() {
            return Err(DashboardError::Limits("header_timeout must be above 0"));
        }
        if limits.lifetime.is_zero() {
            return Err(DashboardError::Limits("lifetime must be above 0"));
        }
        if limits.max_requests_per_s == 0 {
            return Err(DashboardError::Limits(
                "max_requests_per_s must be at least 1",
            ));
        }
        let listener = std::net::TcpListener::bind(addr)
            .map_err(|source| DashboardError::Bind { addr, source })?;
        let bound = listener
            .local_addr()
            .map_err(|source| DashboardError::Bind { addr, source })?;
        listener
            .set_nonblocking(true)
            .map_err(DashboardError::Start)?;
        let shared = Arc::new(Shared {
            info: Mutex::new(info),
            ..Shared::default()
        });
        let (shutdown, stopped) = tokio::sync::oneshot::channel();
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
            .map_err(DashboardError::Start)?;
        let served = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("dashboard".into())
            .spawn(move || {
                if let Err(e) = server::lowest_priority() {
                    tracing::warn!(error = %e, "dashboard: cannot lower the server's priority");
                }
                runtime.block_on(server::serve(listener, served, limits, stopped));
            })
            .map_err(DashboardError::Start)?;
        Ok((
            Self {
                addr: bound,
                shared: Arc::clone(&shared),
                shutdown: Some(shutdown),
                thread: Some(thread),
            },
            Publisher { shared },
        ))
    }

    /// The address it listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's address.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// Shows how the run ended (`completed` or the stop reason).
    pub fn set_stop(&self, stop: impl Into<String>) {
        self.update_info(|info| info.stop = Some(stop.into()));
    }

    /// Sets the scheduling the loop got, once it is known.
    pub fn set_scheduling(&self, scheduling: impl Into<String>) {
        self.update_info(|info| info.scheduling = scheduling.into());
    }

    fn update_info(&self, change: impl FnOnce(&mut RunInfo)) {
        change(
            &mut self
                .shared
                .info
                .lock()
                .unwrap_or_else(PoisonError::into_inner),
        );
    }
}

impl Drop for Dashboard {
    fn drop(&mut self) {
        if let Some(shutdown) = self.shutdown.take() {
            // Fails only when the server already ended; nothing left to stop then.
            let _ = shutdown.send(());
        }
        if let Some(thread) = self.thread.take() {
            if thread.join().is_err() {
                tracing::error!("the dashboard's server thread panicked");
            }
        }
    }
}

#[cfg(test)]
mod tests;
