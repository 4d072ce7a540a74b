//! Property tests: every command round-trips host encode -> device decode -> device reply ->
//! host parse, and arbitrary bytes never panic the device decoder or the reply parser.

use std::time::Duration;

use proptest::prelude::*;
use roboclaw_driver::command::{ReplyLen, NVM_KEY};
use roboclaw_driver::{
    encode_response, parse_reply, Access, CodecError, Command, DeviceSide, Frame, FrameDecoder,
    Handler, Reply, ReplyReader, Request, Response,
};

/// A request for `command` built from random bytes; `None` if the bytes are not a valid one
/// (a duty of -32768).
fn request_from(command: Command, bytes: &[u8], alt: usize) -> Option<Request> {
    let lengths = command.spec().request_data;
    let n = lengths[alt % lengths.len()];
    let mut data = bytes[..n].to_vec();
    if command == Command::WriteSettings {
        data = NVM_KEY.to_be_bytes().to_vec();
    }
    let request = match Request::decode(command, &data) {
        Err(CodecError::OutOfRange {
            field: "buffer", ..
        }) => {
            // Buffer mode is the last byte and only 0 or 1.
            let last = data.len() - 1;
            data[last] &= 1;
            Request::decode(command, &data).ok()?
        }
        other => other.ok()?,
    };
    request.validate().ok()?;
    Some(request)
}

/// A reply for read `command` built from random bytes and a random text.
fn reply_from(command: Command, bytes: &[u8], text: &str) -> Reply {
    match command.spec().reply {
        ReplyLen::Fixed(n) => Reply::parse(command, &bytes[..n]).expect("any fixed data decodes"),
        ReplyLen::VersionText => Reply::Version(text.to_owned()),
        ReplyLen::Ack => unreachable!("reads have data replies"),
    }
}

/// What the device decodes `frame` as. Cmd 57 has a 4- and a 5-byte layout; the decoder takes
/// the first length whose CRC checks, and a 5-byte frame whose last data byte equals the high
/// byte of the 4-byte form's CRC always checks as the 4-byte form too (CRC-16/XMODEM residue),
/// so that one in 256 reads as the 4-byte form without its auto offset.
fn as_decoded(request: Request, frame: &[u8]) -> Request {
    match request {
        Request::SetMainBatteryLimits {
            min,
            max,
            auto_offset: Some(_),
        } if roboclaw_driver::crc::crc16(&frame[..6])
            == u16::from_be_bytes([frame[6], frame[7]]) =>
        {
            Request::SetMainBatteryLimits {
                min,
                max,
                auto_offset: None,
            }
        }
        other => other,
    }
}

proptest! {
    #[test]
    fn every_command_round_trips_through_both_sides(
        address in 0x80u8..=0x87,
        bytes in prop::collection::vec(any::<u8>(), 32),
        alt in 0usize..2,
        text in "[ -~]{0,46}",
    ) {
        for &command in Command::ALL {
            let Some(request) = request_from(command, &bytes, alt) else { continue };
            let frame = request.to_frame(address);
            let mut decoder = FrameDecoder::new();
            let decoded: Vec<Frame> =
                frame.iter().filter_map(|&b| decoder.push(b, Duration::ZERO)).collect();
            prop_assert_eq!(decoded, vec![Frame { address, request: as_decoded(request, &frame) }]);

            let response = match command.access() {
                Access::Write => Response::Ack,
                Access::Read => Response::Data(reply_from(command, &bytes, &text)),
            };
            let mut wire = Vec::new();
            encode_response(address, command, &response, &mut wire).unwrap();
            prop_assert_eq!(parse_reply(address, command, &wire), Ok(response.clone()));

            // Byte by byte through the host reader, asking only for what it wants.
            let mut reader = ReplyReader::new(address, command);
            let mut rest = &wire[..];
            let mut got = None;
            while got.is_none() {
                let take = reader.wanted().min(rest.len());
                prop_assert!(take > 0, "reader wants more than the reply has");
                got = reader.push(&rest[..take]).unwrap();
                rest = &rest[take..];
            }
            prop_assert!(rest.is_empty());
            prop_assert_eq!(got, Some(response));
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic_the_device_side(
        chunks in prop::collection::vec(
            (prop::collection::vec(any::<u8>(), 0..40), 0u64..30), 0..20),
    ) {
        struct AnswerAll;
        impl Handler for AnswerAll {
            fn handle(&mut self, _: u8, request: &Request, _: Duration) -> Option<Response> {
                Some(match request.command().access() {
                    Access::Write => Response::Ack,
                    Access::Read => Response::Data(reply_from(request.command(), &[0x5A; 32], "v1")),
                })
            }
        }
        let mut device = DeviceSide::new(AnswerAll, 0x80..=0x87);
        let mut decoder = FrameDecoder::new();
        let mut now = Duration::ZERO;
        let mut out = Vec::new();
        for (chunk, gap_ms) in chunks {
            now += Duration::from_millis(gap_ms);
            device.feed(&chunk, now, &mut out).unwrap();
            for &b in &chunk {
                if let Some(frame) = decoder.push(b, now) {
                    // Anything decoded re-encodes to a frame the decoder accepts again.
                    let again = frame.request.to_frame(frame.address);
                    let mut d2 = FrameDecoder::new();
                    let n = again.iter().filter_map(|&x| d2.push(x, Duration::ZERO)).count();
                    prop_assert_eq!(n, 1);
                }
            }
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic_the_reply_parser(
        index in 0usize..200,
        address in any::<u8>(),
        bytes in prop::collection::vec(any::<u8>(), 0..80),
    ) {
        let command = Command::ALL[index % Command::ALL.len()];
        let _ = parse_reply(address, command, &bytes);
        let _ = Reply::parse(command, &bytes);
        let _ = Request::decode(command, &bytes);
        let mut reader = ReplyReader::new(address, command);
        for chunk in bytes.chunks(3) {
            match reader.push(chunk) {
                Ok(None) => {}
                Ok(Some(_)) | Err(_) => break,
            }
        }
    }
}

#[test]
fn the_generator_builds_a_request_for_every_command() {
    for &command in Command::ALL {
        for alt in 0..2 {
            let request = request_from(command, &[0x11; 32], alt);
            assert_eq!(request.map(|r| r.command()), Some(command));
        }
    }
}
