//! Arbitrary bytes into the host reply parser: byte 0 picks the command, byte 1 the address,
//! the rest arrive in chunks sized by the next input byte. The reader must never panic and
//! never hold more than the longest reply; the one-shot parser must give a typed answer.
//!
//! Run: `cargo +nightly fuzz run reply_parser --fuzz-dir fuzz` (see fuzz/Cargo.toml).

#![no_main]

use libfuzzer_sys::fuzz_target;
use roboclaw_driver::frame::MAX_REPLY_LEN;
use roboclaw_driver::{parse_reply, Command, ReplyReader};

fuzz_target!(|data: &[u8]| {
    let [pick, address, rest @ ..] = data else {
        return;
    };
    let command = Command::ALL[usize::from(*pick) % Command::ALL.len()];
    let _typed = parse_reply(*address, command, rest);
    let mut reader = ReplyReader::new(*address, command);
    let mut rest = rest;
    while let [size, tail @ ..] = rest {
        let take = (usize::from(*size) % 8 + 1).min(tail.len());
        let (chunk, after) = tail.split_at(take);
        rest = after;
        let done = reader.push(chunk);
        assert!(reader.received() <= MAX_REPLY_LEN);
        if !matches!(done, Ok(None)) || chunk.is_empty() {
            break;
        }
    }
});
