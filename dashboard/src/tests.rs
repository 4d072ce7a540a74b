use std::io::{Read as _, Write as _};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use super::*;

fn local() -> SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

fn info() -> RunInfo {
    RunInfo {
        command: "run".into(),
        source: "trajectory (step dz=50)".into(),
        scheduling: "normal".into(),
        rate_hz: 100.0,
        stroke_mm: 100.0,
        stop: None,
    }
}

/// One `GET path` over a fresh connection: status line and body.
fn get(addr: SocketAddr, path: &str) -> (String, String) {
    let mut stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    write!(
        stream,
        "GET {path} HTTP/1.1\r\nHost: dashboard\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut text = String::new();
    stream.read_to_string(&mut text).unwrap();
    let (head, body) = text.split_once("\r\n\r\n").unwrap();
    (head.lines().next().unwrap().to_owned(), body.to_owned())
}

/// The status line of `GET path`, `None` when the connection failed or was reset (as one
/// refused while the server had not yet seen a client leave may be).
fn try_get_status(addr: SocketAddr, path: &str) -> Option<String> {
    let mut stream = TcpStream::connect(addr).ok()?;
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .ok()?;
    write!(
        stream,
        "GET {path} HTTP/1.1\r\nHost: dashboard\r\nConnection: close\r\n\r\n"
    )
    .ok()?;
    let mut text = String::new();
    stream.read_to_string(&mut text).ok()?;
    text.lines().next().map(str::to_owned)
}

/// Publishes `snapshot`, again if the server's recorder held the slot at that instant.
fn publish(publisher: &Publisher, snapshot: &Snapshot) {
    for _ in 0..1_000_000 {
        if publisher.publish(snapshot) {
            return;
        }
    }
    panic!("the slot stayed busy for a million tries");
}

fn history(addr: SocketAddr) -> serde_json::Value {
    let (status, body) = get(addr, "/api/history");
    assert_eq!(status, "HTTP/1.1 200 OK", "{body}");
    serde_json::from_str(&body).unwrap()
}

fn state(addr: SocketAddr) -> serde_json::Value {
    let (status, body) = get(addr, "/api/state");
    assert_eq!(status, "HTTP/1.1 200 OK", "{body}");
    serde_json::from_str(&body).unwrap()
}

#[test]
fn the_page_and_its_assets_are_served_from_the_binary() {
    let (dashboard, _publisher) = Dashboard::serve(local(), info()).unwrap();
    let addr = dashboard.local_addr();
    let (status, html) = get(addr, "/");
    assert_eq!(status, "HTTP/1.1 200 OK");
    assert!(html.contains(r#"<script src="/app.js">"#), "{html}");
    // No asset from elsewhere: the page must work with no network.
    assert!(!html.contains("http://") && !html.contains("https://"));
    for path in ["/app.js", "/style.css"] {
        let (status, body) = get(addr, path);
        assert_eq!(status, "HTTP/1.1 200 OK", "{path}");
        assert!(!body.contains("https://"), "{path} loads from the network");
    }
    assert_eq!(get(addr, "/nothing").0, "HTTP/1.1 404 Not Found");
    // Read-only: the state does not take a POST.
    let mut stream = TcpStream::connect(addr).unwrap();
    write!(
        stream,
        "POST /api/state HTTP/1.1\r\nHost: d\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut text = String::new();
    stream.read_to_string(&mut text).unwrap();
    assert!(
        text.starts_with("HTTP/1.1 405"),
        "{}",
        text.lines().next().unwrap_or("")
    );
}

#[test]
fn the_state_shows_the_latest_snapshot_and_the_stop_reason() {
    let (dashboard, publisher) = Dashboard::serve(local(), info()).unwrap();
    let addr = dashboard.local_addr();
    let before = state(addr);
    assert!(before["snapshot"].is_null());
    assert!(before["info"]["stop"].is_null());
    for cycle in 0..3 {
        let mut s = Snapshot {
            cycle,
            time_s: cycle as f64 * 0.01,
            ..Snapshot::default()
        };
        s.error_mm[2] = 0.25;
        s.measured_mm[0] = f64::NAN;
        publish(&publisher, &s);
    }
    dashboard.set_stop("completed");
    let after = state(addr);
    assert_eq!(after["snapshot"]["cycle"], 2);
    assert_eq!(after["snapshot"]["error_mm"][2], 0.25);
    // No measurement yet is null on the page, never a number.
    assert!(after["snapshot"]["measured_mm"][0].is_null());
    assert_eq!(after["published"], 3);
    assert_eq!(after["info"]["stop"], "completed");
    assert_eq!(after["info"]["source"], "trajectory (step dz=50)");
}

#[test]
fn stream_counters_show_only_the_reasons_in_use() {
    let (dashboard, publisher) = Dashboard::serve(local(), info()).unwrap();
    let mut stream = StreamCounters {
        received: 10,
        accepted: 7,
        clamped: 2,
        ..StreamCounters::default()
    };
    stream.rejected[0] = Rejected {
        reason: "stale",
        count: 3,
    };
    publish(
        &publisher,
        &Snapshot {
            stream: Some(stream),
            ..Snapshot::default()
        },
    );
    let s = state(dashboard.local_addr());
    assert_eq!(
        s["snapshot"]["stream"]["rejected"],
        serde_json::json!([{ "reason": "stale", "count": 3 }])
    );
}

#[test]
fn a_publish_that_finds_the_slot_busy_returns_at_once_and_is_counted() {
    let (dashboard, publisher) = Dashboard::serve(local(), info()).unwrap();
    let held = dashboard.shared.latest.lock().unwrap();
    assert!(!publisher.publish(&Snapshot::default()));
    assert_eq!(publisher.skipped(), 1);
    drop(held);
    // The server's recorder may take the slot for an instant too: that skips, never waits.
    publish(&publisher, &Snapshot::default());
    assert_eq!(publisher.published(), 1);
    assert!(publisher.skipped() >= 1);
}

#[test]
fn a_stalled_client_neither_blocks_publishing_nor_the_other_clients() {
    let (dashboard, publisher) = Dashboard::serve(local(), info()).unwrap();
    let addr = dashboard.local_addr();
    // A client that sends half a request and never reads.
    let mut stalled = TcpStream::connect(addr).unwrap();
    stalled.write_all(b"GET /api/state HTTP/1.1\r\nHo").unwrap();
    for cycle in 0..1000 {
        publish(
            &publisher,
            &Snapshot {
                cycle,
                ..Snapshot::default()
            },
        );
    }
    assert_eq!(state(addr)["snapshot"]["cycle"], 999);
    drop(stalled);
}

#[test]
fn an_address_in_use_is_a_bind_error_and_dropping_frees_it() {
    let (dashboard, _p) = Dashboard::serve(local(), info()).unwrap();
    let addr = dashboard.local_addr();
    let err = Dashboard::serve(addr, info()).unwrap_err();
    assert!(matches!(err, DashboardError::Bind { .. }), "{err}");
    assert!(err.to_string().contains(&addr.to_string()), "{err}");
    drop(dashboard);
    let (again, _p) = Dashboard::serve(addr, info()).unwrap();
    assert_eq!(again.local_addr(), addr);
}

#[test]
fn the_history_keeps_each_new_cycle_of_the_last_seconds_once() {
    let mut h = History::default();
    let at = |cycle: u64, time_s: f64| Snapshot {
        cycle,
        time_s,
        ..Snapshot::default()
    };
    assert!(h.record(&at(0, 0.0)));
    // The same cycle again (a run that ended, polled on): not a new sample.
    assert!(!h.record(&at(0, 0.0)));
    for cycle in 1..=120 {
        assert!(h.record(&at(cycle, cycle as f64 * 0.1)));
    }
    let cycles: Vec<u64> = h.samples().map(|s| s.cycle).collect();
    // 12 s recorded: the first 2 s are forgotten, the last HISTORY_S kept, oldest first.
    assert_eq!(cycles, (20..=120).collect::<Vec<_>>());
}

#[test]
fn a_page_opened_late_gets_the_cycles_published_before_it() {
    let (dashboard, publisher) = Dashboard::serve(local(), info()).unwrap();
    let addr = dashboard.local_addr();
    assert_eq!(history(addr)["samples"], serde_json::json!([]));
    for cycle in 0..3_u64 {
        let mut s = Snapshot {
            cycle,
            time_s: cycle as f64 * 0.01,
            ..Snapshot::default()
        };
        s.error_mm[1] = 0.5 + cycle as f64;
        publish(&publisher, &s);
        // The recorder samples at the poll rate: wait until it has this cycle.
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        while history(addr)["samples"]
            .as_array()
            .unwrap()
            .last()
            .map(|s| s["cycle"].as_u64())
            != Some(Some(cycle))
        {
            assert!(
                std::time::Instant::now() < deadline,
                "cycle {cycle} never recorded"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    let h = history(addr);
    assert_eq!(h["window_s"], HISTORY_S);
    let samples = h["samples"].as_array().unwrap();
    let cycles: Vec<u64> = samples
        .iter()
        .map(|s| s["cycle"].as_u64().unwrap())
        .collect();
    assert_eq!(cycles, [0, 1, 2]);
    assert_eq!(samples[2]["error_mm"][1], 2.5);
    assert_eq!(samples[2]["time_s"], 0.02);
    assert!(samples[2]["pose"].is_null());
}

/// Limits that shed an idle connection after `header_timeout_s` and serve `max` at once,
/// for the default lifetime.
fn limits(header_timeout_s: u64, max: usize) -> Limits {
    Limits {
        header_timeout: Duration::from_secs(header_timeout_s),
        max_connections: max,
        ..Limits::DEFAULT
    }
}

/// Far beyond any timeout the tests set: a connection still open then was never closed.
const CLOSE_BOUND: Duration = Duration::from_secs(20);

/// Reads until the server closes `stream` (end of file or a reset); what it sent before, and
/// how long that took. Fails if it is still open after [`CLOSE_BOUND`].
fn read_until_closed(stream: &mut TcpStream) -> (String, Duration) {
    let started = std::time::Instant::now();
    stream.set_read_timeout(Some(CLOSE_BOUND)).unwrap();
    let mut got = Vec::new();
    let mut buf = [0; 4096];
    loop {
        match stream.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => got.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => break,
            Err(e) => panic!(
                "still open after {:.1} s: {e}",
                started.elapsed().as_secs_f64()
            ),
        }
    }
    (
        String::from_utf8_lossy(&got).into_owned(),
        started.elapsed(),
    )
}

#[test]
fn a_connection_that_sends_half_its_headers_is_closed_after_the_header_timeout() {
    let (dashboard, _publisher) = Dashboard::serve_with(local(), info(), limits(1, 8)).unwrap();
    let mut stalled = TcpStream::connect(dashboard.local_addr()).unwrap();
    stalled.write_all(b"GET /api/state HTTP/1.1\r\nHo").unwrap();
    let (answer, after) = read_until_closed(&mut stalled);
    // No response to half a request: the connection is just closed.
    assert!(!answer.contains("200 OK"), "{answer}");
    eprintln!("closed after {:.2} s", after.as_secs_f64());
    // The page still answers.
    assert_eq!(get(dashboard.local_addr(), "/").0, "HTTP/1.1 200 OK");
}

#[test]
fn an_idle_keep_alive_connection_is_closed_after_the_header_timeout() {
    let (dashboard, _publisher) = Dashboard::serve_with(local(), info(), limits(1, 8)).unwrap();
    let mut idle = TcpStream::connect(dashboard.local_addr()).unwrap();
    idle.write_all(b"GET /api/state HTTP/1.1\r\nHost: d\r\n\r\n")
        .unwrap();
    // The response, then nothing more asked: the server closes it.
    let (answer, _) = read_until_closed(&mut idle);
    assert!(answer.starts_with("HTTP/1.1 200 OK"), "{answer}");
    assert_eq!(answer.matches("HTTP/1.1").count(), 1, "{answer}");
}

#[test]
fn connections_beyond_the_cap_are_refused_until_one_closes() {
    // A timeout far beyond the test: only the cap sheds connections here.
    let (dashboard, _publisher) = Dashboard::serve_with(local(), info(), limits(600, 4)).unwrap();
    let addr = dashboard.local_addr();
    let mut held: Vec<TcpStream> = (0..4).map(|_| TcpStream::connect(addr).unwrap()).collect();
    for _ in 0..3 {
        let mut extra = TcpStream::connect(addr).unwrap();
        let (answer, _) = read_until_closed(&mut extra);
        assert!(
            answer.starts_with("HTTP/1.1 503 Service Unavailable"),
            "{answer}"
        );
        assert!(answer.ends_with("too many connections\n"), "{answer}");
    }
    // One client goes away: its place is free for the page.
    drop(held.pop());
    let deadline = std::time::Instant::now() + CLOSE_BOUND;
    while try_get_status(addr, "/").as_deref() != Some("HTTP/1.1 200 OK") {
        assert!(
            std::time::Instant::now() < deadline,
            "the page never answered"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn idle_connections_filling_the_cap_are_shed_and_the_page_answers_again() {
    let (dashboard, _publisher) = Dashboard::serve_with(local(), info(), limits(1, 4)).unwrap();
    let addr = dashboard.local_addr();
    // Connected, sending nothing, as a browser's spare connections or a hostile client do.
    let mut idle: Vec<TcpStream> = (0..4).map(|_| TcpStream::connect(addr).unwrap()).collect();
    for stream in &mut idle {
        let (answer, _) = read_until_closed(stream);
        assert_eq!(answer, "", "an idle connection is closed without an answer");
    }
    assert_eq!(get(addr, "/").0, "HTTP/1.1 200 OK");
    assert_eq!(history(addr)["samples"], serde_json::json!([]));
}

#[test]
fn a_client_that_stops_reading_loses_its_place_after_the_lifetime() {
    let (dashboard, _publisher) = Dashboard::serve_with(
        local(),
        info(),
        Limits {
            lifetime: Duration::from_secs(1),
            ..limits(1, 1)
        },
    )
    .unwrap();
    let addr = dashboard.local_addr();
    // Asks for the script again and again and reads none of it: the server's writes stall
    // once the sockets' buffers are full, and no header timeout runs while one is pending.
    let hog = TcpStream::connect(addr).unwrap();
    let mut asking = hog.try_clone().unwrap();
    let writer = std::thread::spawn(move || {
        for _ in 0..4000 {
            if asking
                .write_all(b"GET /app.js HTTP/1.1\r\nHost: d\r\n\r\n")
                .is_err()
            {
                break;
            }
        }
    });
    // The only place is the hog's until the server closes it.
    let deadline = std::time::Instant::now() + CLOSE_BOUND;
    while try_get_status(addr, "/").as_deref() != Some("HTTP/1.1 200 OK") {
        assert!(
            std::time::Instant::now() < deadline,
            "the stalled client kept its place"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // Its writes fail once it is closed.
    writer.join().unwrap();
    drop(hog);
}

#[test]
fn requests_beyond_the_rate_wait_their_turn() {
    let (dashboard, _publisher) = Dashboard::serve_with(
        local(),
        info(),
        Limits {
            max_requests_per_s: 4,
            ..Limits::DEFAULT
        },
    )
    .unwrap();
    let addr = dashboard.local_addr();
    let started = std::time::Instant::now();
    for _ in 0..9 {
        assert_eq!(get(addr, "/api/state").0, "HTTP/1.1 200 OK");
    }
    // Nine answers at 4 a second: the ninth no sooner than 2 s after the first. A lower
    // bound only: a slow host makes it later, never sooner.
    let took = started.elapsed();
    assert!(took >= Duration::from_millis(1990), "{took:?}");
}

#[test]
fn limits_that_would_serve_nothing_are_refused() {
    let no_lifetime = Limits {
        lifetime: Duration::ZERO,
        ..limits(5, 8)
    };
    let no_rate = Limits {
        max_requests_per_s: 0,
        ..limits(5, 8)
    };
    for bad in [limits(5, 0), limits(0, 8), no_lifetime, no_rate] {
        let err = Dashboard::serve_with(local(), info(), bad).unwrap_err();
        assert!(matches!(err, DashboardError::Limits(_)), "{err}");
        assert_eq!(err.to_string().lines().count(), 1, "{err}");
    }
}

/// The scheduling policy of each of this process's threads named `name` (`/proc`'s number).
fn policies_of_threads(name: &str) -> Vec<u32> {
    let mut policies = Vec::new();
    for task in std::fs::read_dir("/proc/self/task").unwrap() {
        let dir = task.unwrap().path();
        let Ok(comm) = std::fs::read_to_string(dir.join("comm")) else {
            continue;
        };
        if comm.trim_end() != name {
            continue;
        }
        let Ok(sched) = std::fs::read_to_string(dir.join("sched")) else {
            continue;
        };
        let policy = sched
            .lines()
            .find_map(|l| l.strip_prefix("policy"))
            .and_then(|rest| rest.trim_start_matches([' ', ':']).trim().parse().ok())
            .expect("a policy line in /proc/.../sched");
        policies.push(policy);
    }
    policies
}

#[test]
fn the_server_runs_below_every_other_thread() {
    const SCHED_IDLE: u32 = 5;
    let (dashboard, _publisher) = Dashboard::serve(local(), info()).unwrap();
    // The thread lowers itself as it starts: once it answers, it has.
    assert_eq!(get(dashboard.local_addr(), "/").0, "HTTP/1.1 200 OK");
    let policies = policies_of_threads("dashboard");
    assert!(!policies.is_empty(), "no thread named dashboard");
    // Other tests' servers run in this process too: every one of them is lowered.
    assert!(policies.iter().all(|&p| p == SCHED_IDLE), "{policies:?}");
}
