//! What the end-to-end tests of `platform-ctl follow` share: the bad datagrams of every kind,
//! waiting for a line the process prints, and reading its dashboard's state.

use std::io::{Read as _, Write as _};
use std::path::Path;
use std::time::{Duration, Instant};

use platform_ctl::follow::Rejection;

use crate::error::Error;

/// Bad datagrams, one of each kind, with the reason each must be counted under (the last one
/// is out of the workspace: dropped under `--out-of-workspace drop`).
pub fn bad_datagrams() -> Vec<(Vec<u8>, Rejection)> {
    vec![
        (b"\xff\xfe0,0,1,0,0,0".to_vec(), Rejection::NotUtf8),
        (b"0,0,1,0,0".to_vec(), Rejection::FieldCount),
        (b"0,0,1,0,0,0,0".to_vec(), Rejection::FieldCount),
        (b"0,0,NaN,0,0,0".to_vec(), Rejection::NotFinite),
        (b"0,0,inf,0,0,0".to_vec(), Rejection::NotFinite),
        (b"0,0,up,0,0,0".to_vec(), Rejection::NotANumber),
        (br#"{"z": "up"}"#.to_vec(), Rejection::NotANumber),
        (br#"{"z": 3"#.to_vec(), Rejection::NotANumber),
        (vec![b'1'; 4000], Rejection::TooLong),
        // A yaw no orientation is written as: refused, not clamped to what it aliases to.
        (b"0,0,0,0,0,1e308".to_vec(), Rejection::OutOfRange),
        // 200 mm up: past every leg's stroke.
        (b"0,0,200,0,0,0".to_vec(), Rejection::Unreachable),
    ]
}

/// Waits until the file `path` holds a line starting with `prefix`; returns that line.
pub fn wait_for_line(path: &Path, prefix: &str, limit: Duration) -> Result<String, Error> {
    let start = Instant::now();
    loop {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        if let Some(line) = text.lines().find(|l| l.starts_with(prefix)) {
            return Ok(line.to_owned());
        }
        if start.elapsed() >= limit {
            return Err(Error::NoLine {
                prefix: prefix.to_owned(),
                file: path.display().to_string(),
                limit,
            });
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The address in `platform-ctl follow`'s `listening on udp ADDR` line, once printed.
pub fn listening_addr(stdout: &Path, limit: Duration) -> Result<String, Error> {
    let line = wait_for_line(stdout, "listening", limit)?;
    Ok(line
        .strip_prefix("listening on udp ")
        .unwrap_or(&line)
        .to_owned())
}

/// The body of `GET path` on `addr` (`HOST:PORT`); an error unless the status is 200.
pub fn http_get(addr: &str, path: &str) -> Result<String, Error> {
    let io = |what: &str, e| Error::io(format!("{what} http://{addr}{path}"), e);
    let mut stream = std::net::TcpStream::connect(addr).map_err(|e| io("connect to", e))?;
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .map_err(|e| io("set a timeout on", e))?;
    write!(
        stream,
        "GET {path} HTTP/1.1\r\nHost: dashboard\r\nConnection: close\r\n\r\n"
    )
    .map_err(|e| io("send GET", e))?;
    let mut response = String::new();
    stream
        .read_to_string(&mut response)
        .map_err(|e| io("read", e))?;
    let bad = |what: String| io(&what, std::io::Error::from(std::io::ErrorKind::InvalidData));
    let (head, body) = response
        .split_once("\r\n\r\n")
        .ok_or_else(|| bad("no header end from".to_owned()))?;
    if !head.starts_with("HTTP/1.1 200") {
        return Err(bad(format!("{} from", head.lines().next().unwrap_or(""))));
    }
    Ok(body.to_owned())
}
