//! The HTTP side: the embedded page, its JSON state and history, on axum.

use std::future::IntoFuture as _;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use serde::Serialize;

use crate::{History, RunInfo, Sample, Shared, Snapshot, HISTORY_S, POLL_PERIOD_MS};

const INDEX_HTML: &str = include_str!("page/index.html");
const APP_JS: &str = include_str!("page/app.js");
const STYLE_CSS: &str = include_str!("page/style.css");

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

fn json(body: &impl Serialize) -> Response {
    match serde_json::to_string(body) {
        Ok(json) => (
            [
                (
                    header::CONTENT_TYPE,
                    HeaderValue::from_static("application/json"),
                ),
                (header::CACHE_CONTROL, HeaderValue::from_static("no-store")),
            ],
            json,
        )
            .into_response(),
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

async fn history(history: Arc<Mutex<History>>) -> Response {
    // Only the server's own tasks take this lock; the control loop never does.
    let history = history.lock().unwrap_or_else(PoisonError::into_inner);
    json(&HistoryBody {
        window_s: HISTORY_S,
        samples: history.samples().collect(),
    })
}

/// Copies the latest snapshot into `history` at the page's poll rate while the server runs:
/// the same short take of the slot a page's poll makes.
async fn record(shared: Arc<Shared>, history: Arc<Mutex<History>>) {
    let mut tick = tokio::time::interval(Duration::from_millis(POLL_PERIOD_MS.into()));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tick.tick().await;
        if let Some(snapshot) = shared.latest() {
            history
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .record(&snapshot);
        }
    }
}

/// The routes: all `GET`, none takes input.
pub(crate) fn router(shared: Arc<Shared>, recorded: Arc<Mutex<History>>) -> Router {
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
}

/// Serves until `stopped` fires (or its sender is dropped).
pub(crate) async fn serve(
    listener: std::net::TcpListener,
    shared: Arc<Shared>,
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
    let recorded = Arc::new(Mutex::new(History::default()));
    let recorder = record(Arc::clone(&shared), Arc::clone(&recorded));
    tokio::select! {
        served = axum::serve(listener, router(shared, recorded)).into_future() => {
            if let Err(e) = served {
                tracing::error!(error = %e, "dashboard: server failed");
            }
        }
        // Never ends: it records until the server stops.
        () = recorder => {}
        // An error means the Dashboard was dropped without a send: stop all the same.
        _ = stopped => {}
    }
}
