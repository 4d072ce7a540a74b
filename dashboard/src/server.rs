//! The HTTP side: the embedded page, its JSON state and history, on axum over hyper's HTTP/1
//! connections, with the connection limits of [`Limits`].

use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use axum::body::Bytes;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use serde::Serialize;
use tokio::sync::Semaphore;

use crate::{History, Limits, RunInfo, Sample, Shared, Snapshot, HISTORY_S, POLL_PERIOD_MS};

const INDEX_HTML: &str = include_str!("page/index.html");
const APP_JS: &str = include_str!("page/app.js");
const STYLE_CSS: &str = include_str!("page/style.css");

/// The whole answer to a connection beyond [`Limits::max_connections`].
const REFUSED: &[u8] = b"HTTP/1.1 503 Service Unavailable\r\n\
Content-Type: text/plain; charset=utf-8\r\n\
Content-Length: 32\r\n\
Retry-After: 5\r\n\
Connection: close\r\n\
\r\n\
dashboard: too many connections\n";

/// How long the server waits after a failed accept (out of file descriptors, say) before it
/// accepts again, rather than spinning.
const ACCEPT_BACKOFF: Duration = Duration::from_millis(50);

/// The body of `/api/state`.
#[derive(Serialize)]
struct State {
    info: RunInfo,
    snapshot: Option<Snapshot>,
    published: u64,
    skipped: u64,
    poll_period_ms: u32,
}

/// The body of `/api/history`.
#[derive(Serialize)]
struct HistoryBody<'a> {
    window_s: f64,
    samples: Vec<&'a Sample>,
}

/// The recorded history and its `/api/history` body, serialized once per recorded cycle so
/// that a request costs a copy of it, however often it comes.
#[derive(Debug, Default)]
pub(crate) struct Recorded {
    history: History,
    body: Bytes,
}

impl Recorded {
    fn new() -> Self {
        let mut recorded = Self::default();
        recorded.serialize();
        recorded
    }

    fn record(&mut self, snapshot: &Snapshot) {
        if self.history.record(snapshot) {
            self.serialize();
        }
    }

    fn serialize(&mut self) {
        let body = HistoryBody {
            window_s: HISTORY_S,
            samples: self.history.samples().collect(),
        };
        match serde_json::to_vec(&body) {
            Ok(json) => self.body = json.into(),
            Err(e) => tracing::error!(error = %e, "dashboard: cannot serialize the history"),
        }
    }
}

fn json_headers() -> [(header::HeaderName, HeaderValue); 2] {
    [
        (
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        ),
        (header::CACHE_CONTROL, HeaderValue::from_static("no-store")),
    ]
}

fn json(body: &impl Serialize) -> Response {
    match serde_json::to_string(body) {
        Ok(json) => (json_headers(), json).into_response(),
        Err(e) => (StatusCode::INTERNAL_SERVER_ERROR, e.to_string()).into_response(),
    }
}

fn asset(content_type: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(content_type)),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-store")),
        ],
        body,
    )
        .into_response()
}

async fn state(shared: Arc<Shared>) -> Response {
    // The copy happens under the lock; serializing, after it.
    let (snapshot, info, published, skipped) = shared.state();
    json(&State {
        info,
        snapshot,
        published,
        skipped,
        poll_period_ms: POLL_PERIOD_MS,
    })
}

async fn history(recorded: Arc<Mutex<Recorded>>) -> Response {
    // Only the server's own tasks take this lock; the control loop never does.
    let body = recorded
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .body
        .clone();
    (json_headers(), body).into_response()
}

/// Copies the latest snapshot into `recorded` at the page's poll rate while the server runs:
/// the same short take of the slot a page's poll makes.
async fn record(shared: Arc<Shared>, recorded: Arc<Mutex<Recorded>>) {
    let mut tick = tokio::time::interval(Duration::from_millis(POLL_PERIOD_MS.into()));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tick.tick().await;
        if let Some(snapshot) = shared.latest() {
            recorded
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .record(&snapshot);
        }
    }
}

/// When the server may answer its next request: requests are answered at most
/// [`Limits::max_requests_per_s`], in the order they came.
#[derive(Debug)]
struct Pace {
    period: Duration,
    next: Mutex<tokio::time::Instant>,
}

impl Pace {
    fn new(max_per_s: u32) -> Self {
        Self {
            period: Duration::from_secs(1) / max_per_s,
            next: Mutex::new(tokio::time::Instant::now()),
        }
    }

    /// The instant this request may be answered at, the next one's reserved.
    fn slot(&self) -> tokio::time::Instant {
        let mut next = self.next.lock().unwrap_or_else(PoisonError::into_inner);
        let slot = (*next).max(tokio::time::Instant::now());
        *next = slot + self.period;
        slot
    }
}

/// Holds each request until its [`Pace`] slot: a client asking back to back waits between
/// answers, which costs nothing, instead of being served as fast as the host allows.
async fn paced(
    axum::extract::State(pace): axum::extract::State<Arc<Pace>>,
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    tokio::time::sleep_until(pace.slot()).await;
    next.run(request).await
}

/// The routes: all `GET`, none takes input; answered at most `max_requests_per_s`.
pub(crate) fn router(
    shared: Arc<Shared>,
    recorded: Arc<Mutex<Recorded>>,
    max_requests_per_s: u32,
) -> Router {
    let pace = Arc::new(Pace::new(max_requests_per_s));
    Router::new()
        .route(
            "/",
            get(|| async { asset("text/html; charset=utf-8", INDEX_HTML) }),
        )
        .route(
            "/app.js",
            get(|| async { asset("text/javascript; charset=utf-8", APP_JS) }),
        )
        .route(
            "/style.css",
            get(|| async { asset("text/css; charset=utf-8", STYLE_CSS) }),
        )
        .route("/api/state", get(move || state(Arc::clone(&shared))))
        .route("/api/history", get(move || history(Arc::clone(&recorded))))
        .layer(axum::middleware::from_fn_with_state(pace, paced))
}

/// Accepts connections for ever, serving each on a task of its own while fewer than
/// `limits.max_connections` are open and refusing the others at once.
async fn accept(listener: tokio::net::TcpListener, app: Router, limits: Limits) {
    let open = Arc::new(Semaphore::new(limits.max_connections));
    let mut http = hyper::server::conn::http1::Builder::new();
    // The timer runs from a connection's start and from the end of each response: it closes a
    // connection that is slow to send its headers and one left idle between requests alike.
    http.timer(TokioTimer::new())
        .header_read_timeout(limits.header_timeout);
    loop {
        let stream = match listener.accept().await {
            Ok((stream, _)) => stream,
            Err(e) => {
                tracing::debug!(error = %e, "dashboard: accept failed");
                tokio::time::sleep(ACCEPT_BACKOFF).await;
                continue;
            }
        };
        let Ok(permit) = Arc::clone(&open).try_acquire_owned() else {
            refuse(&stream);
            continue;
        };
        let _ = stream.set_nodelay(true);
        let connection =
            http.serve_connection(TokioIo::new(stream), TowerToHyperService::new(app.clone()));
        tokio::spawn(async move {
            if let Err(e) = serve_for(connection, limits).await {
                tracing::debug!(error = %e, "dashboard: connection ended");
            }
            drop(permit);
        });
    }
}

/// One HTTP/1 connection of the server's.
type Connection = hyper::server::conn::http1::Connection<
    TokioIo<tokio::net::TcpStream>,
    TowerToHyperService<Router>,
>;

/// Serves `connection` until the client closes it, for at most `limits.lifetime`: then it
/// ends after the response under way, or at once if that has not ended a header timeout later
/// (a client that stopped reading).
async fn serve_for(connection: Connection, limits: Limits) -> hyper::Result<()> {
    let mut connection = std::pin::pin!(connection);
    tokio::select! {
        ended = connection.as_mut() => return ended,
        () = tokio::time::sleep(limits.lifetime) => {}
    }
    connection.as_mut().graceful_shutdown();
    tokio::time::timeout(limits.header_timeout, connection)
        .await
        .unwrap_or(Ok(()))
}

/// Answers 503 on a connection beyond the cap, without waiting for anything: the socket is
/// closed as soon as this returns.
fn refuse(stream: &tokio::net::TcpStream) {
    // The request already received is read first: closing a socket with unread bytes resets
    // the connection, and the client would see a reset instead of the answer.
    let mut request = [0; 4096];
    let _ = stream.try_read(&mut request);
    // A client that does not read gets no more than the socket takes at once.
    let _ = stream.try_write(REFUSED);
}

/// Serves until `stopped` fires (or its sender is dropped).
pub(crate) async fn serve(
    listener: std::net::TcpListener,
    shared: Arc<Shared>,
    limits: Limits,
    stopped: tokio::sync::oneshot::Receiver<()>,
) {
    let listener = match tokio::net::TcpListener::from_std(listener) {
        Ok(l) => l,
        Err(e) => {
            tracing::error!(error = %e, "dashboard: cannot register the listener");
            return;
        }
    };
    // No graceful shutdown: a stalled client must not hold the binary's exit. When
    // `stopped` fires the serve future is dropped, and the runtime with its connections when
    // the thread returns.
    let recorded = Arc::new(Mutex::new(Recorded::new()));
    let recorder = record(Arc::clone(&shared), Arc::clone(&recorded));
    tokio::select! {
        // Never ends: it accepts until the server stops.
        () = accept(listener, router(shared, recorded, limits.max_requests_per_s), limits) => {}
        // Never ends: it records until the server stops.
        () = recorder => {}
        // An error means the Dashboard was dropped without a send: stop all the same.
        _ = stopped => {}
    }
}

/// Puts the calling thread at the lowest scheduling priority there is (SCHED_IDLE): any other
/// thread that wants the core, the kernel's tty workers included, runs before it, so however
/// much it is asked to serve it takes only time nothing else wants.
pub(crate) fn lowest_priority() -> Result<(), thread_priority::Error> {
    use thread_priority::unix::{
        set_thread_priority_and_policy, thread_native_id, NormalThreadSchedulePolicy,
        ThreadSchedulePolicy,
    };
    set_thread_priority_and_policy(
        thread_native_id(),
        thread_priority::ThreadPriority::Min,
        ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle),
    )
}
