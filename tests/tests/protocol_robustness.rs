//! Arbitrary bytes into both ends of the protocol, in the normal suite (the cargo-fuzz targets
//! in `fuzz/` do the same without bounds, on nightly): the device-side decoder, the host reply
//! parser, the emulator behind them and the host client never panic, and their buffers never
//! grow past the longest frame they can hold.

use std::time::Duration;

use plant_emulator::{Emulator, EmulatorConfig, Faults, Wiring};
use proptest::prelude::*;
use roboclaw_driver::frame::MAX_REPLY_LEN;
use roboclaw_driver::mock::MockTransport;
use roboclaw_driver::request::MAX_REQUEST_LEN;
use roboclaw_driver::{
    parse_reply, ClientBuilder, Command, ErrorKind, FrameDecoder, ReplyReader, Request,
};

/// More than the 10 ms inter-byte gap after which a controller drops a partial frame.
const RESYNC_GAP: Duration = Duration::from_millis(11);

fn emulator() -> Emulator {
    let config =
        EmulatorConfig::from_toml_str(include_str!("../../config/platform.toml")).expect("config");
    Emulator::new(&config, Wiring::SharedBus, Faults::none()).expect("emulator")
}

/// Bytes with, for each, a pause before it in µs (mostly back to back, sometimes a gap).
fn timed_bytes() -> impl Strategy<Value = Vec<(u8, u64)>> {
    prop::collection::vec(
        (
            any::<u8>(),
            prop_oneof![8 => Just(87_u64), 1 => 0_u64..30_000],
        ),
        0..600,
    )
}

/// Valid request frames of a few kinds mixed with stray bytes, as a noisy line carries them.
fn noisy_line() -> impl Strategy<Value = Vec<(u8, u64)>> {
    let frame = (0x80_u8..=0x83, any::<i16>(), any::<i32>(), 0_usize..6).prop_map(
        |(address, duty, count, kind)| {
            let duty = duty.max(-32767);
            let request = match kind {
                0 => Request::ReadEncoders,
                1 => Request::ReadStatus,
                2 => Request::DutyM1M2 {
                    m1: duty,
                    m2: -duty,
                },
                3 => Request::SetEncoderM1(count),
                4 => Request::ReadVersion,
                _ => Request::ReadPwms,
            };
            request.to_frame(address)
        },
    );
    let piece = prop_oneof![
        3 => frame,
        1 => prop::collection::vec(any::<u8>(), 1..8),
    ];
    prop::collection::vec(
        (piece, prop_oneof![3 => Just(0_u64), 1 => 0_u64..30_000]),
        0..60,
    )
    .prop_map(|pieces| {
        let mut out = Vec::new();
        for (bytes, gap_us) in pieces {
            for (i, byte) in bytes.into_iter().enumerate() {
                out.push((byte, if i == 0 { 87 + gap_us } else { 87 }));
            }
        }
        out
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn the_device_decoder_never_holds_more_than_the_longest_request(bytes in timed_bytes()) {
        let mut decoder = FrameDecoder::new();
        let mut now = Duration::ZERO;
        for (byte, pause_us) in bytes {
            now += Duration::from_micros(pause_us);
            if let Some(frame) = decoder.push(byte, now) {
                // Whatever it accepts is a frame the host side could have sent.
                let encoded = frame.request.to_frame(frame.address);
                prop_assert!(encoded.len() <= MAX_REQUEST_LEN);
                prop_assert!(frame.request.validate().is_ok());
            }
            prop_assert!(decoder.pending() <= MAX_REQUEST_LEN, "holds {}", decoder.pending());
        }
    }

    #[test]
    fn after_any_garbage_and_a_quiet_gap_the_next_frame_is_decoded_exactly(
        garbage in prop::collection::vec(any::<u8>(), 0..200),
        m1 in -32767_i16..=32767,
        m2 in -32767_i16..=32767,
        address in 0x80_u8..=0x87,
    ) {
        let mut decoder = FrameDecoder::new();
        let mut now = Duration::ZERO;
        for byte in garbage {
            now += Duration::from_micros(87);
            decoder.push(byte, now);
        }
        now += RESYNC_GAP;
        let request = Request::DutyM1M2 { m1, m2 };
        let mut decoded = Vec::new();
        for byte in request.to_frame(address) {
            now += Duration::from_micros(87);
            decoded.extend(decoder.push(byte, now));
        }
        prop_assert_eq!(decoded.len(), 1);
        prop_assert_eq!(decoded[0].address, address);
        prop_assert_eq!(decoded[0].request, request);
    }

    #[test]
    fn the_reply_reader_never_holds_more_than_the_longest_reply(
        command in prop::sample::select(Command::ALL),
        chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..16), 0..12),
        address in any::<u8>(),
    ) {
        let mut reader = ReplyReader::new(address, command);
        for chunk in &chunks {
            let wanted = reader.wanted().min(chunk.len());
            let done = reader.push(&chunk[..wanted]);
            prop_assert!(reader.received() <= MAX_REPLY_LEN, "holds {}", reader.received());
            prop_assert!(reader.received() <= reader.expected());
            if !matches!(done, Ok(None)) {
                break;
            }
        }
        let all: Vec<u8> = chunks.concat();
        // The one-shot parser gives a typed answer too, never a panic.
        let _typed: Result<_, _> = parse_reply(address, command, &all);
    }

    #[test]
    fn the_emulator_answers_arbitrary_and_noisy_lines_without_error(
        bytes in prop_oneof![timed_bytes(), noisy_line()],
    ) {
        let mut emulator = emulator();
        let mut now = Duration::ZERO;
        for (byte, pause_us) in bytes {
            now += Duration::from_micros(pause_us);
            let replies = emulator.feed(0, &[byte], now).expect("every decoded frame is answered");
            prop_assert!(replies.len() <= 1, "one byte completes at most one frame");
            for reply in replies {
                prop_assert!(reply.wire.len() <= MAX_REPLY_LEN);
            }
        }
    }

    #[test]
    fn the_client_turns_any_reply_bytes_into_a_value_or_a_typed_error(
        replies in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..80), 1..4),
    ) {
        let mut transport = MockTransport::new();
        for reply in &replies {
            transport.reply(reply.clone());
        }
        let mut client = ClientBuilder::new().retries(2).build(transport);
        match client.read_encoders(0x80) {
            Ok((m1, m2)) => {
                // Accepted only if one of the attempts' bytes begins with a valid reply.
                let valid = replies.iter().any(|r| {
                    r.len() >= 10
                        && parse_reply(0x80, Command::ReadEncoders, &r[..10]).is_ok_and(|resp| {
                            resp == roboclaw_driver::Response::Data(
                                roboclaw_driver::Reply::Encoders { m1, m2 },
                            )
                        })
                });
                prop_assert!(valid, "accepted ({m1}, {m2}) from {replies:?}");
            }
            Err(e) => prop_assert!(matches!(
                e.kind(),
                ErrorKind::Timeout | ErrorKind::Crc | ErrorKind::Protocol
            ), "{e}"),
        }
        let stats = client.stats();
        prop_assert!(stats.attempts <= 3);
    }
}
