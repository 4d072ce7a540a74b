//! Frame encode and reply decode costs, per frame: the two hot paths of a control cycle
//! (cmd 34 duty write out, cmd 78 encoder reply in) on the host and on the device side.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use roboclaw_driver::{
    encode_response, parse_reply, Command, FrameDecoder, Reply, Request, Response,
};

/// Cmd 78 reply for counts 1000 and -1000 from 0x80 (a vectors.md vector).
const ENCODERS_REPLY: [u8; 10] = [0x00, 0x00, 0x03, 0xE8, 0xFF, 0xFF, 0xFC, 0x18, 0x7E, 0x0E];

fn host(c: &mut Criterion) {
    let mut out = Vec::with_capacity(32);
    let duty = Request::DutyM1M2 {
        m1: 16384,
        m2: -8192,
    };
    c.bench_function("host encode DutyM1M2 frame", |b| {
        b.iter(|| {
            out.clear();
            black_box(duty).encode(black_box(0x80), &mut out);
            black_box(&out);
        })
    });
    c.bench_function("host decode ReadEncoders reply", |b| {
        b.iter(|| {
            parse_reply(
                black_box(0x80),
                Command::ReadEncoders,
                black_box(&ENCODERS_REPLY),
            )
        })
    });
}

fn device(c: &mut Criterion) {
    let frame = Request::DutyM1M2 {
        m1: 16384,
        m2: -8192,
    }
    .to_frame(0x80);
    let mut decoder = FrameDecoder::new();
    c.bench_function("device decode DutyM1M2 frame", |b| {
        b.iter(|| {
            let mut got = None;
            for &byte in black_box(&frame) {
                got = decoder.push(byte, Duration::ZERO).or(got);
            }
            got
        })
    });
    let reply = Response::Data(Reply::Encoders {
        m1: 1000,
        m2: -1000,
    });
    let mut out = Vec::with_capacity(32);
    c.bench_function("device encode ReadEncoders reply", |b| {
        b.iter(|| {
            out.clear();
            encode_response(
                black_box(0x80),
                Command::ReadEncoders,
                black_box(&reply),
                &mut out,
            )
        })
    });
}

criterion_group!(benches, host, device);
criterion_main!(benches);
