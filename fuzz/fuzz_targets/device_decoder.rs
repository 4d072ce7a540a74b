//! Arbitrary bytes into the device side, as a controller's receiver sees the line: the frame
//! decoder must never panic, never hold more than the longest request, and only ever accept a
//! frame the host side could have sent. Each input byte is preceded by a pause: 87 µs (one
//! byte time at 115200 baud) unless its top bit pattern asks for a gap past the 10 ms rule,
//! so the fuzzer reaches the drop-a-partial-frame path too.
//!
//! Run: `cargo +nightly fuzz run device_decoder --fuzz-dir fuzz` (see fuzz/Cargo.toml).

#![no_main]

use core::time::Duration;

use libfuzzer_sys::fuzz_target;
use roboclaw_driver::request::MAX_REQUEST_LEN;
use roboclaw_driver::{DeviceSide, FrameDecoder, Handler, Request, Response};

/// One byte time at 115200 baud, 8N1.
const BYTE_TIME: Duration = Duration::from_micros(87);
/// A pause longer than the 10 ms inter-byte gap.
const GAP: Duration = Duration::from_millis(11);
/// An input byte of this value is not fed: it stands for a gap on the line.
const GAP_MARKER: u8 = 0xA5;

/// Answers every write with an ack and no read, so the reply encoder runs too.
struct AckWrites;

impl Handler for AckWrites {
    fn handle(&mut self, _address: u8, request: &Request, _now: Duration) -> Option<Response> {
        request.command().is_write().then_some(Response::Ack)
    }
}

fuzz_target!(|data: &[u8]| {
    let mut decoder = FrameDecoder::new();
    let mut device = DeviceSide::new(AckWrites, 0x80..=0x87);
    let mut now = Duration::ZERO;
    let mut out = Vec::new();
    for &byte in data {
        if byte == GAP_MARKER {
            now += GAP;
            continue;
        }
        now += BYTE_TIME;
        if let Some(frame) = decoder.push(byte, now) {
            assert!(frame.request.validate().is_ok(), "accepted {frame:?}");
            assert!(frame.request.to_frame(frame.address).len() <= MAX_REQUEST_LEN);
        }
        assert!(decoder.pending() <= MAX_REQUEST_LEN);
        out.clear();
        device
            .feed(&[byte], now, &mut out)
            .expect("an ack always encodes");
        assert!(out.len() <= 1, "one byte completes at most one frame: {out:?}");
    }
});
