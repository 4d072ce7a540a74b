//! `platform-ctl run --dashboard` against `plant-emulator`, both the real binaries, with
//! hostile clients on the dashboard during the run: a connection that sends half its headers
//! is closed after the header timeout, connections beyond the cap are answered 503 and the
//! binary holds no more sockets than the cap, the page answers again once the idle ones are
//! shed, the server's thread runs at SCHED_IDLE, and the run completes.

use std::io::{Read as _, Write as _};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use dashboard::Limits;
use nix::sys::signal::Signal;
use stewart_hil_tests::stream::{http_get, wait_for_line};
use stewart_hil_tests::{as_strs, PlatformCtl, Rig};

/// Long enough for the hostile clients to be opened during the run on a loaded machine.
const DURATION_S: &str = "8";
/// How long the run may take from start to exit, the hold after it included.
const RUN_LIMIT: Duration = Duration::from_secs(180);
/// Idle connections opened at once: more than the cap.
const IDLE: usize = Limits::DEFAULT.max_connections + 36;
/// Far beyond the header timeout: a connection still open then was never closed.
const CLOSE_BOUND: Duration = Duration::from_secs(20);
/// Sockets the binary may hold beyond its served connections (the listener, and slack for
/// a refused one not yet closed).
const OTHER_SOCKETS: usize = 4;
const SCHED_IDLE: &str = "5";

/// Reads until the server closes `stream`: what it sent before, and how long that took.
fn read_until_closed(stream: &mut TcpStream) -> (String, Duration) {
    let started = Instant::now();
    stream.set_read_timeout(Some(CLOSE_BOUND)).unwrap();
    let mut got = Vec::new();
    // A reset closes it as well as an end of file; a timeout means it was left open.
    if let Err(e) = stream.read_to_end(&mut got) {
        let waited = started.elapsed().as_secs_f64();
        assert_eq!(
            e.kind(),
            std::io::ErrorKind::ConnectionReset,
            "still open after {waited:.1} s: {e}"
        );
    }
    (
        String::from_utf8_lossy(&got).into_owned(),
        started.elapsed(),
    )
}

/// The open sockets of process `pid`.
fn sockets(pid: u32) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .unwrap()
        .filter_map(|fd| std::fs::read_link(fd.ok()?.path()).ok())
        .filter(|target| target.to_string_lossy().starts_with("socket:"))
        .count()
}

/// The scheduling policies of process `pid`'s threads named `name`.
fn policies(pid: u32, name: &str) -> Vec<String> {
    let mut found = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap() {
        let dir = task.unwrap().path();
        let comm = std::fs::read_to_string(dir.join("comm")).unwrap_or_default();
        if comm.trim_end() != name {
            continue;
        }
        // Field 41 of stat, counted after the command's closing parenthesis (field 2).
        let stat = std::fs::read_to_string(dir.join("stat")).unwrap();
        let after = &stat[stat.rfind(')').unwrap() + 2..];
        found.push(after.split(' ').nth(41 - 3).unwrap().to_owned());
    }
    found
}

#[test]
fn the_dashboard_sheds_stalled_and_idle_clients_and_refuses_beyond_its_cap() {
    let rig = Rig::new(
        "dashboard-limits",
        &[
            ("timeout_ms = 20 ", "timeout_ms = 200 "),
            ("serial_timeout_ms = 300", "serial_timeout_ms = 20000"),
            ("max_failed_cycles = 3 ", "max_failed_cycles = 1000 "),
        ],
    )
    .unwrap();
    let dir = rig.scratch.dir().to_path_buf();
    let emulator = rig.emulator(&[]).unwrap();
    let mut args = rig.run_args(&emulator.port(), "dz=50", DURATION_S);
    args.extend(["--dashboard", "127.0.0.1:0", "--dashboard-hold", "120"].map(str::to_owned));
    let ctl = PlatformCtl::spawn(&dir, &as_strs(&args)).unwrap();
    let pid = ctl.pid().expect("a running platform-ctl");
    let line = wait_for_line(&dir.join("ctl.stdout"), "dashboard http://", RUN_LIMIT).unwrap();
    let addr = line
        .trim_start_matches("dashboard http://")
        .trim_end_matches('/')
        .to_owned();

    let mut stalled = TcpStream::connect(&addr).unwrap();
    stalled.write_all(b"GET /api/state HTTP/1.1\r\nHo").unwrap();
    let mut idle: Vec<TcpStream> = (0..IDLE)
        .map(|_| TcpStream::connect(&addr).unwrap())
        .collect();
    // The last is beyond the cap: once it is answered, the server has taken all the others.
    let (last, _) = read_until_closed(idle.last_mut().unwrap());
    assert!(
        last.starts_with("HTTP/1.1 503 Service Unavailable"),
        "{last}"
    );
    let held = sockets(pid);
    assert!(
        held <= Limits::DEFAULT.max_connections + OTHER_SOCKETS,
        "platform-ctl holds {held} sockets with {} clients connected",
        IDLE + 1
    );

    let (answer, after) = read_until_closed(&mut stalled);
    assert_eq!(answer, "", "half a request gets no answer");
    eprintln!(
        "the half-sent request was closed after {:.2} s",
        after.as_secs_f64()
    );
    let mut refused = 1;
    for stream in &mut idle[..IDLE - 1] {
        let (answer, _) = read_until_closed(stream);
        if answer.starts_with("HTTP/1.1 503") {
            refused += 1;
        } else {
            assert_eq!(answer, "", "an idle connection is closed without an answer");
        }
    }
    assert!(
        refused >= IDLE - Limits::DEFAULT.max_connections,
        "{refused} of {IDLE} refused"
    );
    // All shed: the page answers, while the binary still serves (the run or its hold).
    let page = http_get(&addr, "/").unwrap();
    assert!(page.contains(r#"<script src="/app.js">"#), "{page}");
    let lowered = policies(pid, "dashboard");
    assert_eq!(lowered, [SCHED_IDLE], "the dashboard thread's policy");

    wait_for_line(&dir.join("ctl.stdout"), "cycle time p99", RUN_LIMIT).unwrap();
    ctl.signal(Signal::SIGINT).unwrap();
    let finished = ctl.wait(RUN_LIMIT).unwrap();
    emulator.kill().unwrap();
    assert_eq!(finished.code(), Some(0), "{}", finished.output());
    assert!(
        !finished.stderr.contains("panicked"),
        "{}",
        finished.output()
    );
}
