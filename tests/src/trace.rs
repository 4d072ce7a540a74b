//! Reading the emulator's frame trace back: the requests the host sent (decoded with the
//! driver's own command table) and the replies the emulator sent, with their faults.

use std::collections::BTreeMap;
use std::path::Path;

use plant_emulator::{Direction, TraceRecord};
use roboclaw_driver::{parse_reply, Command, Reply, Request, Response};

use crate::error::Error;

/// Fault name of a reply sent as encoded.
pub const FAULT_NONE: &str = "none";
/// Fault name of a reply that was not sent.
pub const FAULT_DROPPED: &str = "dropped";
/// Fault name of a reply sent with a bit flipped.
pub const FAULT_CORRUPTED: &str = "corrupted";
/// Fault name of a reply sent intact after stray bytes or with a stall.
pub const FAULT_DELIVERED: &str = "delivered";

/// Bytes of a request frame around its data: address and command before, CRC after.
const FRAME_OVERHEAD: usize = 4;

/// Every record of the trace file at `path`.
pub fn read(path: &Path) -> Result<Vec<TraceRecord>, Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::io(format!("read {}", path.display()), e))?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| TraceRecord::parse(l).map_err(Error::from))
        .collect()
}

/// Every serial-timeout stop in the trace: the controller's address and the emulator time in
/// µs at which its motors stopped, in order.
pub fn serial_timeouts(records: &[TraceRecord]) -> Vec<(u8, u64)> {
    records
        .iter()
        .filter(|r| r.dir == Direction::SerialTimeout)
        .map(|r| (r.addr, r.t_us))
        .collect()
}

/// A request the emulator received.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sent {
    /// Emulator time, µs.
    pub t_us: u64,
    /// Address it was sent to.
    pub addr: u8,
    /// The frame as received.
    pub bytes: Vec<u8>,
    /// The frame decoded.
    pub request: Request,
}

/// The requests in the trace, in order, decoded.
pub fn requests(records: &[TraceRecord]) -> Result<Vec<Sent>, Error> {
    records
        .iter()
        .filter(|r| r.dir == Direction::In)
        .map(|r| {
            let bad = || Error::Frame(format!("{r:?}"));
            if r.sent.len() < 2 {
                return Err(bad());
            }
            let command = Command::try_from(r.sent[1]).map_err(|_| bad())?;
            let data = if command.is_write() {
                r.sent
                    .get(2..r.sent.len().saturating_sub(2))
                    .ok_or_else(bad)?
            } else {
                &[]
            };
            if command.is_write() && r.sent.len() < FRAME_OVERHEAD {
                return Err(bad());
            }
            let request = Request::decode(command, data).map_err(|_| bad())?;
            Ok(Sent {
                t_us: r.t_us,
                addr: r.addr,
                bytes: r.sent.clone(),
                request,
            })
        })
        .collect()
}

/// Whether `request` drives a motor with anything but zero (a duty, speed, position or legacy
/// drive command; commands that only configure or read are not motion).
pub fn drives_motor(request: &Request) -> bool {
    use Request as R;
    /// Stop value of the 7-bit drive commands.
    const SEVEN_BIT_STOP: u8 = 64;
    match *request {
        R::DutyM1(d) | R::DutyM2(d) => d != 0,
        R::DutyM1M2 { m1, m2 } => m1 != 0 || m2 != 0,
        R::ForwardM1(v) | R::BackwardM1(v) | R::ForwardM2(v) | R::BackwardM2(v) => v != 0,
        R::DriveM1SevenBit(v) | R::DriveM2SevenBit(v) => v != SEVEN_BIT_STOP,
        R::SpeedM1(s) | R::SpeedM2(s) => s != 0,
        R::SpeedM1M2 { m1, m2 } => m1 != 0 || m2 != 0,
        _ => {
            let command = request.command();
            command.is_write() && !is_configuration(command)
        }
    }
}

/// Whether a duty 0 on both channels (cmd 34) came after every request that drove a motor:
/// nothing drove one after the last stop.
pub fn stopped_after_last_motion(sent: &[Sent]) -> bool {
    let last_motion = sent.iter().rposition(|s| drives_motor(&s.request));
    let last_stop = sent
        .iter()
        .rposition(|s| s.request == Request::DutyM1M2 { m1: 0, m2: 0 });
    last_stop > last_motion
}

/// Write commands that set something up without moving a motor.
fn is_configuration(command: Command) -> bool {
    use Command as C;
    matches!(
        command,
        C::SetSerialTimeout
            | C::SetEncoderM1
            | C::SetEncoderM2
            | C::ResetEncoders
            | C::SetVelocityPidM1
            | C::SetVelocityPidM2
            | C::SetMainBatteryLimits
            | C::SetLogicBatteryLimits
            | C::SetMinMainBatteryLegacy
            | C::SetMaxMainBatteryLegacy
            | C::SetMinLogicBatteryLegacy
            | C::SetMaxLogicBatteryLegacy
            | C::WriteSettings
            | C::ReloadSettings
            | C::RestoreDefaults
            | C::SetDefaultDutyAccelM1
            | C::SetDefaultDutyAccelM2
            | C::SetDefaultSpeedM1
            | C::SetDefaultSpeedM2
            | C::SetPinModes
            | C::SetDeadband
            | C::SetEncoderModeM1
            | C::SetEncoderModeM2
            | C::SetConfig
            | C::SetMaxCurrentM1
            | C::SetMaxCurrentM2
    )
}

/// The duty pairs written with cmd 34 to each address, in order.
pub fn duty_pairs(sent: &[Sent]) -> BTreeMap<u8, Vec<(i16, i16)>> {
    let mut out: BTreeMap<u8, Vec<(i16, i16)>> = BTreeMap::new();
    for s in sent {
        if let Request::DutyM1M2 { m1, m2 } = s.request {
            out.entry(s.addr).or_default().push((m1, m2));
        }
    }
    out
}

/// Requests sent again byte for byte: the host's retries. A control cycle addresses each
/// controller once per command, so a request equal to the one before it is a retry; and a
/// duty write (cmd 34) equal to one sent since the cycle's last encoder read is one too (a
/// burst of pipelined writes sent again, whole or one write at a time).
pub fn resends(sent: &[Sent]) -> u64 {
    let mut count = 0;
    let mut writes_since_read: Vec<&Sent> = Vec::new();
    let mut previous: Option<&Sent> = None;
    for s in sent {
        let same = |o: &&Sent| o.addr == s.addr && o.bytes == s.bytes;
        let is_write = matches!(s.request, Request::DutyM1M2 { .. });
        if previous.is_some_and(|p| same(&p)) || (is_write && writes_since_read.iter().any(same)) {
            count += 1;
        }
        if is_write {
            writes_since_read.push(s);
        } else {
            writes_since_read.clear();
        }
        previous = Some(s);
    }
    count
}

/// Replies by fault name.
pub fn fault_counts(records: &[TraceRecord]) -> BTreeMap<String, u64> {
    let mut out = BTreeMap::new();
    for r in records.iter().filter(|r| r.dir == Direction::Out) {
        let name = r.fault.clone().unwrap_or_else(|| "missing".to_owned());
        *out.entry(name).or_insert(0) += 1;
    }
    out
}

/// One cmd 78 reply the emulator sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EncoderReply {
    /// Emulator time, µs.
    pub t_us: u64,
    /// M1 and M2 counts as encoded (before any fault).
    pub counts: (i32, i32),
    /// Whether it reached the wire intact (fault `none` or `delivered`).
    pub intact: bool,
    /// For a corrupted reply: the counts its wire bytes carry, when they still form a cmd 78
    /// reply whose CRC checks (they never should).
    pub wire_counts_if_valid: Option<(i32, i32)>,
}

/// The cmd 78 replies to each address, in order, from their encoded bytes.
pub fn encoder_replies(records: &[TraceRecord]) -> Result<BTreeMap<u8, Vec<EncoderReply>>, Error> {
    let mut out: BTreeMap<u8, Vec<EncoderReply>> = BTreeMap::new();
    for r in records
        .iter()
        .filter(|r| r.dir == Direction::Out && r.cmd == Command::ReadEncoders.number())
    {
        let decode = |bytes: &[u8]| match parse_reply(r.addr, Command::ReadEncoders, bytes) {
            Ok(Response::Data(Reply::Encoders { m1, m2 })) => Some((m1, m2)),
            _ => None,
        };
        let counts = decode(&r.sent).ok_or_else(|| Error::Frame(format!("{r:?}")))?;
        let fault = r.fault.as_deref().unwrap_or("missing");
        let intact = fault == FAULT_NONE || fault == FAULT_DELIVERED;
        let wire_counts_if_valid = if fault == FAULT_CORRUPTED {
            decode(&r.wire)
        } else {
            None
        };
        out.entry(r.addr).or_default().push(EncoderReply {
            t_us: r.t_us,
            counts,
            intact,
            wire_counts_if_valid,
        });
    }
    Ok(out)
}

/// The records of the complete lines written to `path` so far (the emulator may be writing
/// the next one); an absent file has none yet.
pub fn read_so_far(path: &Path) -> Result<Vec<TraceRecord>, Error> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(Error::io(format!("read {}", path.display()), e)),
    };
    let complete = text.rfind('\n').map_or("", |end| &text[..end]);
    complete
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| TraceRecord::parse(l).map_err(Error::from))
        .collect()
}

/// Waits up to `limit` until the trace at `path` shows a request that drives a motor;
/// returns the records so far.
pub fn wait_for_motion(path: &Path, limit: std::time::Duration) -> Result<Vec<TraceRecord>, Error> {
    let start = std::time::Instant::now();
    loop {
        let records = read_so_far(path)?;
        if requests(&records)?.iter().any(|s| drives_motor(&s.request)) {
            return Ok(records);
        }
        if start.elapsed() > limit {
            return Err(Error::Hung {
                what: "waiting for a motion command in the trace".to_owned(),
                limit,
            });
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}
