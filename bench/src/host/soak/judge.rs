//! How the soak judges one transaction: the client's result against the emulator's own record
//! of each reply, taken from its frame trace (the module docs of [`super`] give the rules).

use std::collections::BTreeMap;

use plant_emulator::{Direction, TraceRecord};
use roboclaw_driver::{parse_reply, Reply, Response};

use super::{Outcome, Pick, SoakError};

/// Earlier replies kept per address and command, to recognise a stale one.
const HISTORY: usize = 16;

/// The requests in and replies out that one transaction's trace lines show.
pub(super) fn records(lines: &[u8]) -> Result<Vec<TraceRecord>, SoakError> {
    let text = std::str::from_utf8(lines).map_err(|e| SoakError::Trace(e.to_string()))?;
    text.lines()
        .filter(|l| !l.is_empty())
        .map(|l| TraceRecord::parse(l).map_err(|e| SoakError::Trace(e.to_string())))
        .collect()
}

pub(super) fn tally(records: &[TraceRecord], faults: &mut BTreeMap<String, u64>) {
    for r in records.iter().filter(|r| r.dir == Direction::Out) {
        let name = r.fault.as_deref().unwrap_or("missing");
        match faults.get_mut(name) {
            Some(count) => *count += 1,
            None => {
                faults.insert(name.to_owned(), 1);
            }
        }
    }
}

/// An outcome and, for a silently wrong one, what was wrong.
pub(super) type Judged = (Outcome, String);

/// The last replies the controllers sent, per address and command number.
#[derive(Debug, Default)]
pub(super) struct History(std::collections::HashMap<(u8, u8), std::collections::VecDeque<Reply>>);

impl History {
    fn push(&mut self, address: u8, command: u8, reply: Reply) {
        let list = self.0.entry((address, command)).or_default();
        if list.len() == HISTORY {
            list.pop_front();
        }
        list.push_back(reply);
    }

    fn contains(&self, address: u8, command: u8, reply: &Reply) -> bool {
        self.0
            .get(&(address, command))
            .is_some_and(|list| list.contains(reply))
    }
}

/// The data reply the emulator encoded in an out record (`None` for an ack).
fn truth_of(r: &TraceRecord) -> Result<Option<Reply>, SoakError> {
    let command = roboclaw_driver::Command::try_from(r.cmd)
        .map_err(|_| SoakError::Trace(format!("unknown command in {r:?}")))?;
    match parse_reply(r.addr, command, &r.sent) {
        Ok(Response::Data(reply)) => Ok(Some(reply)),
        Ok(Response::Ack) => Ok(None),
        Err(e) => Err(SoakError::Trace(format!(
            "the emulator's own reply to {command} does not decode: {e}"
        ))),
    }
}

pub(super) fn judge_read(
    pick: &Pick,
    result: Result<Reply, roboclaw_driver::Error>,
    lines: &[u8],
    faults: &mut BTreeMap<String, u64>,
    history: &mut History,
) -> Result<Judged, SoakError> {
    let records = records(lines)?;
    tally(&records, faults);
    let command = pick.request.command();
    let mut answers = Vec::new();
    for r in records.iter().filter(|r| r.dir == Direction::Out) {
        if let Some(reply) = truth_of(r)? {
            answers.push((r.addr, r.cmd, reply));
        }
    }
    // Earlier attempts' replies are history by the time the last attempt is judged.
    let last = answers
        .iter()
        .rposition(|(a, c, _)| *a == pick.address && *c == command.number());
    let current = last.map(|i| answers.remove(i));
    for (a, c, reply) in answers {
        history.push(a, c, reply);
    }
    let judged = match (result, &current) {
        (Err(e), _) => (Outcome::Error(e.kind()), String::new()),
        (Ok(value), Some((_, _, truth))) if value == *truth => (Outcome::Correct, String::new()),
        (Ok(value), truth) => {
            let outcome = if history.contains(pick.address, command.number(), &value) {
                Outcome::Stale
            } else {
                Outcome::NeverSent
            };
            let truth = truth.as_ref().map(|(_, _, t)| t);
            (
                outcome,
                format!(
                    "{command} to {:#04X} accepted {value:?}, the controller answered {truth:?}",
                    pick.address
                ),
            )
        }
    };
    if let Some((a, c, reply)) = current {
        history.push(a, c, reply);
    }
    Ok(judged)
}
pub(super) fn judge_write(
    pick: &Pick,
    result: Result<(), roboclaw_driver::Error>,
    lines: &[u8],
    faults: &mut BTreeMap<String, u64>,
) -> Result<Judged, SoakError> {
    let records = records(lines)?;
    tally(&records, faults);
    if let Err(e) = result {
        return Ok((Outcome::Error(e.kind()), String::new()));
    }
    let frame = pick.request.to_frame(pick.address);
    let arrived = records
        .iter()
        .any(|r| r.dir == Direction::In && r.addr == pick.address && r.sent == frame);
    if arrived {
        Ok((Outcome::Correct, String::new()))
    } else {
        Ok((
            Outcome::NeverSent,
            format!(
                "{} to {:#04X} acked but never reached the controller",
                pick.request.command(),
                pick.address
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use roboclaw_driver::Request;

    use super::*;
    fn encoders_reply_line(address: u8, m1: i32, m2: i32) -> Vec<u8> {
        let reply = Reply::Encoders { m1, m2 };
        let mut sent = Vec::new();
        roboclaw_driver::encode_response(
            address,
            roboclaw_driver::Command::ReadEncoders,
            &Response::Data(reply.clone()),
            &mut sent,
        )
        .expect("encodes");
        let line = plant_emulator::trace::OutLine {
            t: Duration::ZERO,
            link: 0,
            addr: address,
            cmd: roboclaw_driver::Command::ReadEncoders.number(),
            fault: "none",
            value: &plant_emulator::trace::compact(&reply),
            sent: &sent,
            wire: &sent,
        };
        format!("{line}\n").into_bytes()
    }

    #[test]
    fn a_read_is_correct_only_when_it_equals_what_the_controller_sent() {
        let pick = Pick {
            address: 0x80,
            request: Request::ReadEncoders,
        };
        let lines = encoders_reply_line(0x80, 12, -3);
        let mut faults = BTreeMap::new();
        let mut history = History::default();
        let same = Ok(Reply::Encoders { m1: 12, m2: -3 });
        let judged = judge_read(&pick, same, &lines, &mut faults, &mut history).expect("judged");
        assert_eq!(judged.0, Outcome::Correct);
        let other = Ok(Reply::Encoders { m1: 12, m2: -2 });
        let judged = judge_read(&pick, other, &lines, &mut faults, &mut history).expect("judged");
        assert_eq!(judged.0, Outcome::NeverSent);
        assert!(judged.1.contains("m2: -2"), "{}", judged.1);
        assert_eq!(faults.get("none"), Some(&2));
    }

    #[test]
    fn a_read_that_takes_an_earlier_reply_for_this_one_is_stale() {
        let pick = Pick {
            address: 0x80,
            request: Request::ReadEncoders,
        };
        let mut faults = BTreeMap::new();
        let mut history = History::default();
        let first = encoders_reply_line(0x80, 100, 200);
        let accepted = Ok(Reply::Encoders { m1: 100, m2: 200 });
        let judged = judge_read(&pick, accepted, &first, &mut faults, &mut history);
        assert_eq!(judged.expect("judged").0, Outcome::Correct);
        // The next request is answered with newer counts, but the client took the old reply.
        let second = encoders_reply_line(0x80, 101, 201);
        let accepted = Ok(Reply::Encoders { m1: 100, m2: 200 });
        let judged = judge_read(&pick, accepted, &second, &mut faults, &mut history);
        assert_eq!(judged.expect("judged").0, Outcome::Stale);
    }

    #[test]
    fn a_write_acked_without_reaching_the_controller_is_silently_wrong() {
        let pick = Pick {
            address: 0x81,
            request: Request::DutyM1M2 { m1: 5, m2: 6 },
        };
        let mut faults = BTreeMap::new();
        let judged = judge_write(&pick, Ok(()), b"", &mut faults).expect("judged");
        assert_eq!(judged.0, Outcome::NeverSent);
        let frame = pick.request.to_frame(0x81);
        let line = plant_emulator::trace::in_line(
            Duration::ZERO,
            0,
            0x81,
            34,
            "DutyM1M2{m1:5,m2:6}",
            &frame,
        );
        let lines = format!("{line}\n").into_bytes();
        let judged = judge_write(&pick, Ok(()), &lines, &mut faults).expect("judged");
        assert_eq!(judged.0, Outcome::Correct);
    }
}
