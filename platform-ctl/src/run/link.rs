//! The link budget of one control cycle: the bytes a cycle puts on a link (one cmd 78 and one
//! duty write per controller, cmd 34 or, for a controller braking on a ramp of its own, cmd 54;
//! sizes from the driver's command table) and the rate their wire time allows, so a config
//! asking for more is refused before the port opens.

use roboclaw_driver::command::{Access, ReplyLen, CRC_LEN};
use roboclaw_driver::Command;

use crate::config::Config;

/// Bits on the wire per byte (8N1), as the driver opens its ports.
pub use roboclaw_driver::BITS_PER_BYTE;

/// Address and command bytes that open every request.
const REQUEST_HEADER_LEN: usize = 2;

/// The command that reads both encoders of a controller in one cycle.
pub const READ_COMMAND: Command = Command::ReadEncoders;

/// The command that writes both duties of a controller in one cycle.
pub const WRITE_COMMAND: Command = Command::DutyM1M2;

/// The command that writes both duties of a controller with their own duty accelerations
/// (`--gains near-limit` brakes with it).
pub const RAMPED_WRITE_COMMAND: Command = Command::DutyAccelM1M2;

/// Bytes of one transaction of `command`, from the driver's command table: (request, reply).
pub fn transaction_bytes(command: Command) -> (usize, usize) {
    let spec = command.spec();
    let data = spec.request_data.first().copied().unwrap_or(0);
    let request = REQUEST_HEADER_LEN
        + data
        + match spec.access {
            Access::Write => CRC_LEN,
            Access::Read => 0,
        };
    let reply = match spec.reply {
        ReplyLen::Ack => 1,
        ReplyLen::Fixed(n) => n + CRC_LEN,
        // Not a cycle command; the longest text bounds it.
        ReplyLen::VersionText => roboclaw_driver::command::MAX_VERSION_LEN + CRC_LEN,
    };
    (request, reply)
}

/// The longest one bus operation of a cycle (its read, or its write) can hold the loop on the
/// busiest port: one transaction with each controller there, every one spending all its
/// attempts, each its full reply timeout and the quiet that ends the drain after it. The loop
/// checks the command gap between operations, so this is how late it can notice one.
#[derive(Debug, Clone, PartialEq)]
pub struct OperationWorstCase {
    /// The busiest port.
    pub port: String,
    /// Controllers on it: one transaction each.
    pub controllers: usize,
    /// Attempts each may take (`[link] retries` + 1).
    pub attempts: u32,
    /// What one failed attempt costs, ms.
    pub attempt_ms: f64,
}

impl OperationWorstCase {
    /// The whole worst case, ms.
    pub fn worst_ms(&self) -> f64 {
        self.controllers as f64 * f64::from(self.attempts) * self.attempt_ms
    }
}

/// The worst case of one bus operation on the port with the most controllers.
pub fn operation_worst_case(config: &Config) -> OperationWorstCase {
    let (port, controllers) = busiest_port(config);
    let quiet_ms = roboclaw_driver::client::DEFAULT_DRAIN_QUIET.as_secs_f64() * 1e3;
    OperationWorstCase {
        port: port.to_owned(),
        controllers,
        attempts: config.link.retries.saturating_add(1),
        attempt_ms: config.link.timeout_ms as f64 + quiet_ms,
    }
}

/// The port with the most controllers (the first of those tied), and how many it has.
fn busiest_port(config: &Config) -> (&str, usize) {
    let mut busiest = ("", 0);
    for c in &config.controllers {
        let n = config
            .controllers
            .iter()
            .filter(|o| o.port == c.port)
            .count();
        if n > busiest.1 {
            busiest = (c.port.as_str(), n);
        }
    }
    busiest
}

/// The wire-time limit of one control cycle on one link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WireLimit {
    /// Controllers polled on the busiest link.
    pub controllers: usize,
    /// Bytes a cycle puts on that link, both directions.
    pub bytes: usize,
    /// Of those, the acks that travel while the next duty frame goes out (pipelined writes,
    /// `[link] pipelined_writes`): they cost the cycle no time of their own.
    pub overlapped: usize,
    /// Of those, the bytes the controllers send back (replies and acks).
    pub reply_bytes: usize,
    /// Baud rate of the link.
    pub baud: u32,
    /// Wire time of those bytes, s.
    pub cycle_s: f64,
    /// The cycle rate that wire time allows, Hz.
    pub rate_hz: f64,
}

impl WireLimit {
    /// Wire time of the reply bytes alone, s: the controllers' share of a cycle's wire time.
    pub fn reply_s(&self) -> f64 {
        wire_s(self.reply_bytes, self.baud)
    }

    /// Byte times a cycle takes on the link: its bytes less the acks that travel meanwhile.
    pub fn byte_times(&self) -> usize {
        self.bytes - self.overlapped
    }
}

/// Wire times of one transaction of `command` at `baud`, s: (request, reply).
pub fn transaction_s(command: Command, baud: u32) -> (f64, f64) {
    let (request, reply) = transaction_bytes(command);
    (wire_s(request, baud), wire_s(reply, baud))
}

/// Wire time of `bytes` bytes at `baud`, s.
fn wire_s(bytes: usize, baud: u32) -> f64 {
    (bytes as f64) * f64::from(BITS_PER_BYTE) / f64::from(baud.max(1))
}

impl WireLimit {
    /// The limit for `controllers` on one link at `baud`: each costs one cmd 78 and one cmd 34,
    /// the writes one at a time or, `pipelined`, back to back with all acks but the last
    /// travelling while the next frame goes out.
    pub fn new(controllers: usize, baud: u32, pipelined: bool) -> Self {
        Self::with_write(controllers, baud, pipelined, WRITE_COMMAND)
    }

    /// As [`WireLimit::new`], with `write` as every controller's duty write.
    pub fn with_write(controllers: usize, baud: u32, pipelined: bool, write: Command) -> Self {
        let (read_req, read_reply) = transaction_bytes(READ_COMMAND);
        let (write_req, write_ack) = transaction_bytes(write);
        let bytes = controllers * (read_req + read_reply + write_req + write_ack);
        let overlapped = if pipelined {
            controllers.saturating_sub(1) * write_ack
        } else {
            0
        };
        let cycle_s = wire_s(bytes - overlapped, baud);
        Self {
            controllers,
            bytes,
            overlapped,
            reply_bytes: controllers * (read_reply + write_ack),
            baud,
            cycle_s,
            rate_hz: if cycle_s > 0.0 {
                1.0 / cycle_s
            } else {
                f64::INFINITY
            },
        }
    }
}

/// The wire-time limit of the busiest link of `config`: the port shared by the most controllers.
pub fn busiest_link(config: &Config) -> WireLimit {
    busiest_link_with(config, WRITE_COMMAND)
}

/// As [`busiest_link`], with `write` as every controller's duty write.
pub fn busiest_link_with(config: &Config, write: Command) -> WireLimit {
    let (_, most) = busiest_port(config);
    WireLimit::with_write(most, config.link.baud, config.link.pipelined_writes, write)
}
