//! The frame trace of `--trace FILE`: one line per request frame in and per reply out.
//!
//! Format: space-separated `key=value` fields, values without spaces, in this order:
//!
//! ```text
//! t_us=1234 dir=in link=0 addr=0x80 cmd=78 req=ReadEncoders bytes=804E
//! t_us=1234 dir=out link=0 addr=0x80 cmd=78 fault=none value=Encoders{m1:12,m2:-3} sent=00..CRC wire=00..CRC
//! ```
//!
//! `t_us` is the emulator's time in µs when the request's last byte arrived (the reply is put
//! on the wire from then on, after any configured delay). `fault` is `none`, `dropped`,
//! `corrupted` (a bit of `sent` flipped in `wire`), or `delivered` (`sent` intact inside
//! `wire`, after stray bytes or with a stall). `value` is the reply as decoded data (`Ack` for a
//! write) with whitespace removed; `sent` the reply as encoded; `wire` the bytes written (empty
//! when dropped). A request to an address nobody answers is logged with `dir=in` only.
//!
//! A controller's serial timeout (cmd 14) firing is a line of its own, at the emulator time its
//! motors stopped, so a test can time the stop without polling for it:
//!
//! ```text
//! t_us=301234 dir=timeout link=0 addr=0x80 cmd=14
//! ```

use std::fmt::Write as _;
use std::time::Duration;

/// Direction of a traced frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// A request received.
    In,
    /// A reply sent (or dropped).
    Out,
    /// A controller's serial timeout fired and stopped both its motors (no frame).
    SerialTimeout,
}

/// One parsed trace line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TraceRecord {
    /// Emulator time, µs.
    pub t_us: u64,
    /// In or out.
    pub dir: Direction,
    /// Link index (0 on a shared bus; the controller's index with `--links`).
    pub link: usize,
    /// Address of the request.
    pub addr: u8,
    /// Command number.
    pub cmd: u8,
    /// `in`: the request as decoded; `out`: the reply value.
    pub value: String,
    /// `out` only: `none`, `dropped`, `corrupted` or `delivered`.
    pub fault: Option<String>,
    /// `in`: the request bytes; `out`: the reply as encoded.
    pub sent: Vec<u8>,
    /// `out` only: the bytes written.
    pub wire: Vec<u8>,
}

/// A trace line that does not follow the format.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("trace line is malformed ({reason}): {line}")]
pub struct TraceParseError {
    /// What was wrong.
    pub reason: &'static str,
    /// The line.
    pub line: String,
}

/// Bytes as upper-case hex without separators.
pub fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        // Writing to a String cannot fail.
        let _ = write!(s, "{b:02X}");
    }
    s
}

/// A `Debug` rendering without whitespace, so it stays one field.
pub fn compact(value: &impl std::fmt::Debug) -> String {
    format!("{value:?}")
        .chars()
        .filter(|c| !c.is_whitespace())
        .collect()
}

/// The line of a request received.
pub fn in_line(t: Duration, link: usize, addr: u8, cmd: u8, req: &str, bytes: &[u8]) -> String {
    format!(
        "t_us={} dir=in link={link} addr=0x{addr:02X} cmd={cmd} req={req} bytes={}",
        t.as_micros(),
        hex(bytes)
    )
}

/// The line of a serial timeout (cmd 14) firing on the controller at `addr`.
pub fn timeout_line(t: Duration, link: usize, addr: u8) -> String {
    format!(
        "t_us={} dir=timeout link={link} addr=0x{addr:02X} cmd={}",
        t.as_micros(),
        roboclaw_driver::Command::SetSerialTimeout.number()
    )
}

/// A reply sent, one field a trace field: its line is its `Display`.
#[derive(Debug, Clone, Copy)]
pub struct OutLine<'a> {
    /// When it was sent.
    pub t: Duration,
    /// Link (port) index.
    pub link: usize,
    /// Address of the answering controller.
    pub addr: u8,
    /// Command number answered.
    pub cmd: u8,
    /// Fault injected into it (`none` for none).
    pub fault: &'a str,
    /// The reply's value, compact.
    pub value: &'a str,
    /// Bytes the controller sent.
    pub sent: &'a [u8],
    /// Bytes that reached the wire (after the fault).
    pub wire: &'a [u8],
}

impl std::fmt::Display for OutLine<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "t_us={} dir=out link={} addr=0x{:02X} cmd={} fault={} value={} sent={} wire={}",
            self.t.as_micros(),
            self.link,
            self.addr,
            self.cmd,
            self.fault,
            self.value,
            hex(self.sent),
            hex(self.wire)
        )
    }
}

impl TraceRecord {
    /// Parses one line of the trace.
    pub fn parse(line: &str) -> Result<Self, TraceParseError> {
        let bad = |reason| TraceParseError {
            reason,
            line: line.to_owned(),
        };
        let mut fields = std::collections::HashMap::new();
        for field in line.split_whitespace() {
            let (key, value) = field
                .split_once('=')
                .ok_or_else(|| bad("field without ="))?;
            fields.insert(key, value);
        }
        let get = |key| fields.get(key).copied().ok_or_else(|| bad("missing field"));
        let t_us = get("t_us")?.parse().map_err(|_| bad("t_us"))?;
        let dir = match get("dir")? {
            "in" => Direction::In,
            "out" => Direction::Out,
            "timeout" => Direction::SerialTimeout,
            _ => return Err(bad("dir")),
        };
        let link = get("link")?.parse().map_err(|_| bad("link"))?;
        let addr = get("addr")?
            .strip_prefix("0x")
            .and_then(|h| u8::from_str_radix(h, 16).ok())
            .ok_or_else(|| bad("addr"))?;
        let cmd = get("cmd")?.parse().map_err(|_| bad("cmd"))?;
        let record = match dir {
            Direction::In => Self {
                t_us,
                dir,
                link,
                addr,
                cmd,
                value: get("req")?.to_owned(),
                fault: None,
                sent: unhex(get("bytes")?).ok_or_else(|| bad("bytes"))?,
                wire: Vec::new(),
            },
            Direction::Out => Self {
                t_us,
                dir,
                link,
                addr,
                cmd,
                value: get("value")?.to_owned(),
                fault: Some(get("fault")?.to_owned()),
                sent: unhex(get("sent")?).ok_or_else(|| bad("sent"))?,
                wire: unhex(get("wire")?).ok_or_else(|| bad("wire"))?,
            },
            Direction::SerialTimeout => Self {
                t_us,
                dir,
                link,
                addr,
                cmd,
                value: String::new(),
                fault: None,
                sent: Vec::new(),
                wire: Vec::new(),
            },
        };
        Ok(record)
    }
}

/// Hex without separators back to bytes.
pub fn unhex(text: &str) -> Option<Vec<u8>> {
    if text.len() % 2 != 0 {
        return None;
    }
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(text.get(i..i + 2)?, 16).ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_timeout_line_parses_back_to_its_time_controller_and_command() {
        let line = timeout_line(Duration::from_micros(301_234), 1, 0x81);
        assert_eq!(line, "t_us=301234 dir=timeout link=1 addr=0x81 cmd=14");
        let record = TraceRecord::parse(&line).expect("parses");
        assert_eq!(record.dir, Direction::SerialTimeout);
        assert_eq!(
            (record.t_us, record.link, record.addr, record.cmd),
            (301_234, 1, 0x81, 14)
        );
    }
}
