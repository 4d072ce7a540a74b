//! The binary's life cycle and real-time behaviour over its ptys: the `ready` line, stale and
//! removed links, one pty per controller, the serial timeout in wall time, and the trace file.

mod common;

use std::thread::sleep;
use std::time::{Duration, Instant};

use common::{open, request, scratch_dir, write_config};
use plant_emulator::{Direction, TraceRecord};
use roboclaw_driver::{ClientBuilder, Request, SerialTransport, Status, Transport};

/// The emulator on `config` with one pty at `link` and `extra` arguments.
fn spawn_on(
    config: &std::path::Path,
    link: &std::path::Path,
    extra: &[&str],
) -> plant_emulator::process::EmulatorProcess {
    let mut args = vec![
        "--config",
        config.to_str().expect("utf-8"),
        "--link",
        link.to_str().expect("utf-8"),
    ];
    args.extend_from_slice(extra);
    common::spawn(&args)
}

#[test]
fn ready_line_then_link_removed_on_sigterm_and_stale_link_replaced() {
    let dir = scratch_dir("lifecycle");
    let config = write_config(&dir, &[]);
    let link = dir.join("ttyRC");
    // A stale link from a run that died.
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink("/nonexistent/pty", &link).expect("stale link");
    let link_s = link.to_str().expect("utf-8");
    let emu = common::spawn(&[
        "--config",
        config.to_str().expect("utf-8"),
        "--link",
        link_s,
    ]);
    assert_eq!(emu.ready_line(), format!("ready {link_s}\n"));
    let target = std::fs::read_link(&link).expect("a link");
    assert!(target.starts_with("/dev/pts"), "link points at {target:?}");
    // Clients may open and close the pty; the emulator keeps answering.
    for _ in 0..2 {
        let mut port = open(&link);
        assert_eq!(request(&mut port, 0x80, Request::DutyM1(0)), [0xFF]);
    }
    assert!(common::terminate(emu), "clean exit on SIGTERM");
    assert!(std::fs::symlink_metadata(&link).is_err(), "link removed");
}

#[test]
fn links_give_each_controller_its_own_pty() {
    let dir = scratch_dir("links");
    let config = write_config(&dir, &[]);
    let paths: Vec<String> = ["a", "b", "c"]
        .iter()
        .map(|n| dir.join(n).to_str().expect("utf-8").to_owned())
        .collect();
    let joined = paths.join(",");
    let emu = common::spawn(&[
        "--config",
        config.to_str().expect("utf-8"),
        "--links",
        &joined,
    ]);
    assert_eq!(emu.ready_line().trim(), format!("ready {joined}"));
    for (i, path) in paths.iter().enumerate() {
        let mut port = open(std::path::Path::new(path));
        let mine = 0x80 + i as u8;
        assert_eq!(
            request(&mut port, mine, Request::ReadEncoders).len(),
            10,
            "{path}"
        );
        let other = 0x80 + ((i as u8 + 1) % 3);
        assert!(
            request(&mut port, other, Request::ReadEncoders).is_empty(),
            "{path} answers {other:#x}"
        );
    }
    assert!(common::terminate(emu));
    for path in &paths {
        assert!(std::fs::symlink_metadata(path).is_err(), "{path} removed");
    }
}

#[test]
fn serial_timeout_stops_the_motors_over_the_pty() {
    let dir = scratch_dir("timeout");
    let config = write_config(&dir, &[]);
    let link = dir.join("tty");
    let trace = dir.join("trace.txt");
    let emu = spawn_on(
        &config,
        &link,
        &[
            "--baud",
            "115200",
            "--trace",
            trace.to_str().expect("utf-8"),
        ],
    );
    let port = SerialTransport::open(link.to_str().expect("utf-8"), 115_200).expect("open");
    let mut c = ClientBuilder::new()
        .timeout(Duration::from_millis(50))
        .retries(1)
        .build(port);
    c.set_serial_timeout(0x80, Duration::from_millis(200))
        .expect("acked");
    c.duty_m1m2(0x80, 16000, -16000).expect("acked");
    let sent = Instant::now();
    // Wait out one timeout + 10 ms (less the time the ack took), then look.
    sleep(Duration::from_millis(210).saturating_sub(sent.elapsed()));
    assert_eq!(c.read_pwms(0x80).expect("pwms"), (0, 0));
    // The stop raises no status bit (cmd 90 has none for it; E-Stop is an input pin).
    let status = c.read_status(0x80).expect("status");
    assert!(!status.contains(Status::E_STOP), "{status:?}");
    c.duty_m1(0x80, 5000).expect("resumes");
    // The duty ramps at the factory 655360 counts/s: 7.6 ms to 5000.
    sleep(Duration::from_millis(20));
    assert_eq!(c.read_pwms(0x80).expect("pwms"), (5000, 0));
    drop(c);
    assert!(common::terminate(emu));
    // The trace has every frame, in and out, in order of time.
    let text = std::fs::read_to_string(&trace).expect("trace written");
    let records: Vec<TraceRecord> = text
        .lines()
        .map(|l| TraceRecord::parse(l).expect("parses"))
        .collect();
    let ins = records.iter().filter(|r| r.dir == Direction::In).count();
    let outs = records.iter().filter(|r| r.dir == Direction::Out).count();
    assert_eq!((ins, outs), (6, 6), "cmds 14, 34, 48, 90, 32, 48");
    assert!(records.windows(2).all(|w| w[0].t_us <= w[1].t_us));
    // The stop is in the trace, the armed 200 ms after the duty command's last byte.
    let duty = records
        .iter()
        .find(|r| r.dir == Direction::In && r.cmd == 34)
        .expect("cmd 34");
    let stops: Vec<&TraceRecord> = records
        .iter()
        .filter(|r| r.dir == Direction::SerialTimeout)
        .collect();
    assert_eq!(stops.len(), 1, "{stops:?}");
    assert_eq!((stops[0].addr, stops[0].cmd), (0x80, 14));
    assert_eq!(stops[0].t_us - duty.t_us, 200_000);
    let pwms: Vec<&TraceRecord> = records
        .iter()
        .filter(|r| r.cmd == 48 && r.dir == Direction::Out)
        .collect();
    assert_eq!(pwms[0].value, "Pwms{m1:0,m2:0}");
}

#[test]
fn baud_delays_each_reply_by_its_wire_time() {
    let dir = scratch_dir("baud");
    let config = write_config(&dir, &[]);
    let link = dir.join("tty");
    let emu = spawn_on(&config, &link, &["--baud", "2400", "--latency-us", "2000"]);
    let mut port = open(&link);
    let start = Instant::now();
    // 2 request bytes and 30 bytes of version reply at 2400 baud: 133.3 ms of wire time,
    // plus 2 ms of latency.
    let reply = common::exchange(&mut port, &[0x80, 0x15]);
    let took = start.elapsed();
    assert_eq!(reply.len(), 30);
    assert!(
        took >= Duration::from_micros(135_300),
        "reply came after {took:?}"
    );
    assert!(common::terminate(emu));
}

#[test]
fn a_frame_written_in_pieces_is_answered_only_after_its_whole_wire_time() {
    // A UART carries one byte at a time: four 2-byte writes 60 µs apart are on the wire as
    // long as one 8-byte write, and the ack can only start once the last byte has landed.
    const BAUD: u32 = 9600;
    let dir = scratch_dir("pieces");
    let config = write_config(&dir, &[]);
    let link = dir.join("tty");
    let emu = spawn_on(&config, &link, &["--baud", &BAUD.to_string()]);
    let mut port = open(&link);
    let mut frame = Vec::new();
    Request::DutyM1M2 { m1: 0, m2: 0 }.encode(0x80, &mut frame);
    assert_eq!(frame.len(), 8);
    port.discard_input().expect("discard");
    let start = Instant::now();
    for piece in frame.chunks(2) {
        port.write_all(piece).expect("write a piece");
        sleep(Duration::from_micros(60));
    }
    let ack = common::read_reply(
        &mut port,
        Duration::from_millis(30),
        Duration::from_millis(500),
    );
    let took = start.elapsed();
    assert_eq!(ack, [0xFF]);
    let wire = plant_emulator::wire_time(frame.len() + ack.len(), BAUD);
    assert!(took >= wire, "ack after {took:?}, the wire needs {wire:?}");
    assert!(common::terminate(emu));
}

#[test]
fn firmware_flag_sets_the_version_text_and_the_16_bit_status() {
    // Manual, "21 - Read Firmware Version" and "90 - Read Status" (16 bits before 4.1.34).
    let dir = scratch_dir("firmware-flag");
    let config = write_config(&dir, &[]);
    let link = dir.join("ttyRC");
    let emu = spawn_on(&config, &link, &["--firmware", "4.1.33"]);
    let mut port = open(&link);
    let reply = common::exchange(&mut port, &[0x80, 90]);
    assert_eq!(reply.len(), 4, "2 status bytes and the CRC: {reply:02X?}");
    let mut reader = roboclaw_driver::ReplyReader::with_data_len(
        0x80,
        roboclaw_driver::Command::ReadStatus,
        roboclaw_driver::StatusWidth::Bits16.data_len(),
    );
    assert_eq!(
        reader.push(&reply).expect("CRC and layout"),
        Some(roboclaw_driver::Response::Data(
            roboclaw_driver::Reply::LegacyStatus(roboclaw_driver::LegacyStatus::empty())
        ))
    );
    let mut c = ClientBuilder::new()
        .timeout(Duration::from_millis(50))
        .retries(0)
        .build(port);
    assert_eq!(
        c.read_version(0x80).expect("version"),
        "USB Roboclaw 2x15a v4.1.33"
    );
    drop(c);
    assert!(common::terminate(emu));
}

#[test]
fn spinning_on_both_sides_keeps_every_reply_behind_its_wire_time() {
    // `--spin-us` and `SerialTransport::with_spin` only busy-wait instead of sleeping: every
    // transaction still answers, and none is answered sooner than its bytes take at the baud.
    const BAUD: u32 = 115_200;
    let dir = scratch_dir("spin");
    let config = write_config(&dir, &[]);
    let link = dir.join("tty");
    let emu = spawn_on(
        &config,
        &link,
        &["--baud", &BAUD.to_string(), "--spin-us", "300"],
    );
    let port = open(&link).with_spin(Duration::from_micros(200));
    let mut client = ClientBuilder::new()
        .timeout(Duration::from_millis(20))
        .retries(0)
        .build(port);
    for _ in 0..50 {
        let start = Instant::now();
        client.read_encoders(0x80).expect("cmd 78 answers");
        // 2 bytes out, 8 data and 2 CRC back.
        let read_wire = plant_emulator::wire_time(12, BAUD);
        assert!(
            start.elapsed() >= read_wire,
            "encoders after {:?}",
            start.elapsed()
        );
        let start = Instant::now();
        client.duty_m1m2(0x80, 0, 0).expect("cmd 34 acks");
        let write_wire = plant_emulator::wire_time(9, BAUD);
        assert!(
            start.elapsed() >= write_wire,
            "ack after {:?}",
            start.elapsed()
        );
    }
    assert_eq!(client.stats().retries, 0);
    assert!(common::terminate(emu));
}

#[test]
fn at_a_baud_two_controllers_answering_at_once_garble_each_other_and_a_write_burst_does_not() {
    use roboclaw_driver::{parse_reply, Command};
    let dir = scratch_dir("collide");
    let config = write_config(&dir, &[]);
    let link = dir.join("tty");
    let emu = spawn_on(&config, &link, &["--baud", "115200"]);
    let mut port = open(&link);
    // Counts with ones in every byte: zeros would come through the wired AND unchanged.
    for (address, count) in [(0x80, 0x3C5A_A53C), (0x81, 0x7E81_18E7)] {
        assert_eq!(
            request(&mut port, address, Request::SetEncoderM1(count)),
            [0xFF]
        );
        assert_eq!(
            request(&mut port, address, Request::SetEncoderM2(!count)),
            [0xFF]
        );
    }
    // The second request lands two bytes into the first controller's 10-byte reply.
    let got = common::exchange(&mut port, &[0x80, 78, 0x81, 78]);
    assert!(got.len() >= 10, "{got:02X?}");
    let first = parse_reply(0x80, Command::ReadEncoders, &got[..10]);
    let second = parse_reply(0x81, Command::ReadEncoders, &got[got.len() - 10..]);
    assert!(
        first.is_err() && second.is_err(),
        "neither reply checks: {first:?} {second:?} from {got:02X?}"
    );
    // Duty writes back to back: each ack goes out a whole frame before the next is due.
    let mut burst = Vec::new();
    for address in [0x80, 0x81, 0x82] {
        Request::DutyM1M2 { m1: 0, m2: 0 }.encode(address, &mut burst);
    }
    assert_eq!(common::exchange(&mut port, &burst), [0xFF; 3]);
    assert!(common::terminate(emu));
}
