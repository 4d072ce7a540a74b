//! The two sides of a UART line: when each byte a client wrote has fully landed
//! ([`UartLine`]), and when each reply byte has fully gone out ([`ReplyLine`]).
//!
//! A UART shifts one byte out at a time, start bit, eight data bits, stop bit (8N1), so a byte
//! can land no earlier than one byte time after the previous one landed, nor earlier than one
//! byte time after it was handed to the line. How the client split its writes does not
//! matter: four 2-byte writes take as long on the wire as one 8-byte write. A pty (or the
//! in-memory bus) hands bytes over at once; this model gives each the time it would land.

use std::collections::VecDeque;
use std::time::Duration;

use crate::bus::{wire_time, BITS_PER_BYTE};
use crate::faults::OutFrame;

/// One direction of a link at a baud, or with no wire time at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UartLine {
    /// Time of one byte on the wire; zero models a line with no wire time.
    byte_time: Duration,
    /// When the latest byte landed.
    last: Option<Duration>,
}

impl UartLine {
    /// A line at `baud`, 10 bits a byte.
    pub fn new(baud: u32) -> Self {
        Self {
            byte_time: wire_time(1, baud),
            last: None,
        }
    }

    /// A line whose bytes land as soon as they are handed over (no baud modelled).
    pub fn instant() -> Self {
        Self {
            byte_time: Duration::ZERO,
            last: None,
        }
    }

    /// Time of one byte on this line.
    pub fn byte_time(&self) -> Duration {
        self.byte_time
    }

    /// When a byte handed to the line at `sent` lands: one byte time after `sent` or after the
    /// previous byte landed, whichever is later.
    pub fn land(&mut self, sent: Duration) -> Duration {
        let start = self.last.map_or(sent, |last| last.max(sent));
        let landed = start + self.byte_time;
        self.last = Some(landed);
        landed
    }

    /// When the latest byte landed, if any has.
    pub fn last_landed(&self) -> Option<Duration> {
        self.last
    }
}

/// The controllers' side of a link: the reply bytes on their way, each with the time its
/// last bit has gone out.
///
/// A controller answers one request after another through its own UART, so its replies queue
/// behind each other. Controllers sharing a bus drive one wire: in the manual's multi-unit
/// packet serial wiring their S2 outputs are joined, each pulling the line low for a 0 bit.
/// A reply that starts while another controller's is still going out therefore meets it on
/// the wire: the line carries the AND of both bit streams, and the host's UART reads whatever
/// bytes that makes (a host that does not wait for each reply before the next request gets
/// garbage, as from the board, instead of the emulator queueing for it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplyLine {
    byte_time: Duration,
    /// Bytes on their way: when each has fully gone out, the byte, the controller sending it.
    queue: VecDeque<(Duration, u8, u8)>,
    collisions: u64,
}

impl ReplyLine {
    /// The reply side of a line at `baud`, 10 bits a byte.
    pub fn new(baud: u32) -> Self {
        Self::with_byte_time(wire_time(1, baud))
    }

    /// A reply side whose replies go out whole at once (no baud modelled; nothing collides).
    pub fn instant() -> Self {
        Self::with_byte_time(Duration::ZERO)
    }

    fn with_byte_time(byte_time: Duration) -> Self {
        Self {
            byte_time,
            queue: VecDeque::new(),
            collisions: 0,
        }
    }

    /// Puts `reply` on the line: it starts `latency` after its request landed at `landed`
    /// (behind its own controller's earlier replies), its bytes one byte time each, a stall
    /// adding its pause; over another controller's reply it collides.
    pub fn send(&mut self, reply: &OutFrame, landed: Duration, latency: Duration) {
        if reply.wire.is_empty() {
            return;
        }
        let start = landed + latency;
        let (t0, collides) = match self.queue.back() {
            Some(&(end, _, from)) if from == reply.address => (end.max(start), false),
            Some(&(end, _, _)) => (start, end > start && !self.byte_time.is_zero()),
            None => (start, false),
        };
        let queued = self.queue.len();
        let mut t = t0;
        for (i, &byte) in reply.wire.iter().enumerate() {
            if let Some((at, pause)) = reply.stall {
                if i == at {
                    t = t.saturating_add(pause);
                }
            }
            t = t.saturating_add(self.byte_time);
            self.queue.push_back((t, byte, reply.address));
        }
        if collides {
            let bytes = self.queue.drain(queued..).collect();
            self.collide(bytes);
        }
    }

    /// Merges `bytes` with the queued ones they overlap, bit by bit on the wire
    /// ([`uart_read`]).
    fn collide(&mut self, bytes: Vec<(Duration, u8, u8)>) {
        self.collisions += 1;
        let first_start = bytes[0].0 - self.byte_time;
        let split = self
            .queue
            .partition_point(|&(end, _, _)| end <= first_start);
        let mut sending: Vec<(Duration, u8)> = self
            .queue
            .drain(split..)
            .map(|(end, byte, _)| (end, byte))
            .collect();
        sending.extend(bytes.iter().map(|&(end, byte, _)| (end, byte)));
        let address = bytes[0].2;
        let bit = (self.byte_time.as_nanos() / u128::from(BITS_PER_BYTE)).max(1);
        let origin = sending
            .iter()
            .map(|&(end, _)| end - self.byte_time)
            .min()
            .unwrap_or(first_start);
        // Each byte's frame: the bit its start bit falls on (from `origin`) and the byte.
        let frames: Vec<(u128, u8)> = sending
            .iter()
            .map(|&(end, byte)| {
                let start = (end - self.byte_time - origin).as_nanos();
                ((start + bit / 2) / bit, byte)
            })
            .collect();
        for (end_bit, byte) in uart_read(frames) {
            let end = origin.saturating_add(nanos(end_bit.saturating_mul(bit)));
            self.queue.push_back((end, byte, address));
        }
    }

    /// The next byte on its way and when it has gone out.
    pub fn front(&self) -> Option<(Duration, u8)> {
        self.queue.front().map(|&(t, byte, _)| (t, byte))
    }

    /// Takes the next byte off the line.
    pub fn pop_front(&mut self) -> Option<(Duration, u8)> {
        self.queue.pop_front().map(|(t, byte, _)| (t, byte))
    }

    /// Whether no reply byte is on its way.
    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }

    /// Time of one byte on this line.
    pub fn byte_time(&self) -> Duration {
        self.byte_time
    }

    /// How many replies met another controller's on the wire.
    pub fn collisions(&self) -> u64 {
        self.collisions
    }
}

/// `ns` nanoseconds as a duration, the longest one beyond it.
fn nanos(ns: u128) -> Duration {
    const PER_S: u128 = 1_000_000_000;
    match u64::try_from(ns / PER_S) {
        Ok(secs) => Duration::new(secs, (ns % PER_S) as u32),
        Err(_) => Duration::MAX,
    }
}

/// What the host's UART reads from a wire carrying `frames` (each a start-bit position and a
/// byte, 8N1, overlapping ones ANDed): each byte read with the bit its stop bit ends at.
///
/// A falling edge starts a byte; a low stop bit is a framing error, which a raw tty without
/// INPCK delivers as the byte read. Only the bits under some frame are looked at: between
/// frames the line idles high and the UART waits for the next start bit, so the work is in
/// proportion to the frames, whatever pause a stall put between them.
fn uart_read(mut frames: Vec<(u128, u8)>) -> Vec<(u128, u8)> {
    let bits = u128::from(BITS_PER_BYTE);
    frames.sort_by_key(|&(start, _)| start);
    let len = frames
        .iter()
        .map(|&(start, _)| start + bits)
        .max()
        .unwrap_or(0);
    let mut read = Vec::with_capacity(frames.len());
    let mut at = frames.first().map_or(len, |&(first, _)| first);
    while at < len {
        match wire_level(&frames, at) {
            Some(false) => {
                let byte = (0..8u8).fold(0u8, |acc, b| {
                    let high = wire_level(&frames, at + 1 + u128::from(b)) != Some(false);
                    acc | (u8::from(high) << b)
                });
                read.push((at + bits, byte));
                at += bits;
            }
            Some(true) => at += 1,
            // Idle: on to the next frame's start bit.
            None => {
                let next = frames.partition_point(|&(start, _)| start <= at);
                at = frames.get(next).map_or(len, |&(start, _)| start);
            }
        }
    }
    read
}

/// The level of the wire at bit `at` under `frames` (sorted by start bit, each a start-bit
/// position and a byte, 8N1): the AND of every frame over it, `None` where none is (the line
/// idles high).
fn wire_level(frames: &[(u128, u8)], at: u128) -> Option<bool> {
    let bits = u128::from(BITS_PER_BYTE);
    // The frames over `at` started in the last `bits` bits up to it.
    let first = frames.partition_point(|&(start, _)| start + bits <= at);
    let end = frames.partition_point(|&(start, _)| start <= at);
    frames[first..end.max(first)]
        .iter()
        .map(|&(start, byte)| match at - start {
            0 => false,
            k if k <= 8 => byte >> (k - 1) & 1 == 1,
            _ => true,
        })
        .reduce(|a, b| a && b)
}

#[cfg(test)]
mod tests {
    use super::*;

    const BAUD: u32 = 115_200;

    fn us(n: u64) -> Duration {
        Duration::from_micros(n)
    }

    #[test]
    fn bytes_written_at_once_land_one_byte_time_apart() {
        let mut line = UartLine::new(BAUD);
        let bt = line.byte_time();
        let landed: Vec<Duration> = (0..4).map(|_| line.land(us(100))).collect();
        assert_eq!(
            landed,
            vec![
                us(100) + bt,
                us(100) + bt * 2,
                us(100) + bt * 3,
                us(100) + bt * 4
            ]
        );
    }

    #[test]
    fn splitting_a_frame_into_pieces_does_not_shorten_its_wire_time() {
        let mut whole = UartLine::new(BAUD);
        let mut pieces = UartLine::new(BAUD);
        let whole_last = (0..8).map(|_| whole.land(us(0))).last();
        // Four 2-byte writes 60 µs apart, faster than the line can carry them.
        let pieces_last = (0..8).map(|i| pieces.land(us(60 * (i / 2)))).last();
        assert_eq!(whole_last, Some(whole.byte_time() * 8));
        assert_eq!(pieces_last, whole_last);
    }

    #[test]
    fn a_byte_after_an_idle_line_lands_one_byte_time_after_it_was_sent() {
        let mut line = UartLine::new(BAUD);
        line.land(us(0));
        assert_eq!(line.land(us(5_000)), us(5_000) + line.byte_time());
        assert_eq!(line.last_landed(), Some(us(5_000) + line.byte_time()));
    }

    #[test]
    fn an_instant_line_lands_bytes_when_sent() {
        let mut line = UartLine::instant();
        assert_eq!(line.land(us(7)), us(7));
        assert_eq!(line.land(us(7)), us(7));
    }
}

#[cfg(test)]
mod reply_tests {
    use super::*;
    use crate::faults::Fault;

    const BAUD: u32 = 115_200;

    fn reply(address: u8, wire: &[u8]) -> OutFrame {
        OutFrame {
            address,
            command: 78,
            sent: wire.to_vec(),
            wire: wire.to_vec(),
            stall: None,
            garbage: 0,
            fault: Fault::None,
        }
    }

    fn drain(line: &mut ReplyLine) -> Vec<(Duration, u8)> {
        std::iter::from_fn(|| line.pop_front()).collect()
    }

    #[test]
    fn one_controllers_replies_queue_behind_each_other_byte_by_byte() {
        let mut line = ReplyLine::new(BAUD);
        let bt = line.byte_time();
        line.send(&reply(0x80, &[1, 2]), Duration::ZERO, Duration::ZERO);
        line.send(&reply(0x80, &[3]), bt, Duration::ZERO);
        assert_eq!(drain(&mut line), vec![(bt, 1), (bt * 2, 2), (bt * 3, 3)]);
        assert_eq!(line.collisions(), 0);
    }

    #[test]
    fn another_controller_answering_after_the_line_is_free_is_clean() {
        let mut line = ReplyLine::new(BAUD);
        let bt = line.byte_time();
        line.send(&reply(0x80, &[0xFF]), Duration::ZERO, Duration::ZERO);
        // An ack each, one 8-byte frame apart: a burst of duty writes.
        line.send(&reply(0x81, &[0xFF]), bt * 8, Duration::ZERO);
        assert_eq!(drain(&mut line), vec![(bt, 0xFF), (bt * 9, 0xFF)]);
        assert_eq!(line.collisions(), 0);
    }

    #[test]
    fn two_controllers_answering_at_once_garble_each_other_on_a_shared_wire() {
        let mut line = ReplyLine::new(BAUD);
        let bt = line.byte_time();
        let first = [0x00, 0x00, 0x3C, 0xC3, 0x12, 0x34];
        let second = [0xA5, 0x5A, 0xC3, 0x3C, 0xAB, 0xCD];
        line.send(&reply(0x80, &first), Duration::ZERO, Duration::ZERO);
        // The second request landed two bytes into the first reply.
        line.send(&reply(0x81, &second), bt * 2, Duration::ZERO);
        let got: Vec<u8> = drain(&mut line).into_iter().map(|(_, b)| b).collect();
        assert_eq!(line.collisions(), 1);
        assert_ne!(
            got,
            [first, second].concat(),
            "no queueing on a shared wire"
        );
        assert!(
            !got.windows(second.len()).any(|w| w == second),
            "the second reply does not come through whole: {got:02X?}"
        );
        assert!(
            !got.windows(first.len()).any(|w| w == first),
            "nor the first: {got:02X?}"
        );
    }

    #[test]
    fn an_ack_over_another_reply_flips_its_bits_where_its_start_bit_falls() {
        let mut line = ReplyLine::new(BAUD);
        let bt = line.byte_time();
        line.send(&reply(0x80, &[0xFF, 0xFF]), Duration::ZERO, Duration::ZERO);
        // Half a byte into the second 0xFF: the ack's start bit pulls a data bit low.
        line.send(&reply(0x81, &[0xFF]), bt + bt / 2, Duration::ZERO);
        let got: Vec<u8> = drain(&mut line).into_iter().map(|(_, b)| b).collect();
        assert_eq!(got[0], 0xFF, "the byte before the overlap is untouched");
        assert_ne!(got[1], 0xFF, "{got:02X?}");
    }

    /// The UART read over a dense bit vector of the whole span: the model `uart_read` must
    /// agree with, bit for bit.
    fn dense_read(frames: &[(u128, u8)]) -> Vec<(u128, u8)> {
        let bits = BITS_PER_BYTE as usize;
        let len = frames
            .iter()
            .map(|&(at, _)| at as usize + bits)
            .max()
            .unwrap_or(0);
        let mut line = vec![true; len];
        for &(at, byte) in frames {
            let at = at as usize;
            line[at] = false;
            for b in 0..8 {
                line[at + 1 + b] &= byte >> b & 1 == 1;
            }
        }
        let mut read = Vec::new();
        let mut at = 0;
        while at < len {
            if line[at] {
                at += 1;
                continue;
            }
            let byte = (0..8).fold(0u8, |acc, b| {
                acc | (u8::from(*line.get(at + 1 + b).unwrap_or(&true)) << b)
            });
            read.push(((at + bits) as u128, byte));
            at += bits;
        }
        read
    }

    proptest::proptest! {
        #[test]
        fn the_uart_read_matches_a_bit_by_bit_wire(
            frames in proptest::collection::vec((0u128..200, proptest::prelude::any::<u8>()), 1..12)
        ) {
            proptest::prop_assert_eq!(uart_read(frames.clone()), dense_read(&frames));
        }
    }

    #[test]
    fn nanoseconds_beyond_a_u64_still_make_their_duration() {
        assert_eq!(nanos(0), Duration::ZERO);
        assert_eq!(nanos(1_500_000_001), Duration::new(1, 500_000_001));
        let beyond = u128::from(u64::MAX) * 3 + 7;
        assert_eq!(nanos(beyond).as_nanos(), beyond);
        assert_eq!(nanos(u128::MAX), Duration::MAX);
    }

    #[test]
    fn a_frame_read_is_where_the_bytes_are_however_far_apart() {
        // Two bytes a very long way apart, the second over a third: three reads, no more.
        let far = u128::from(u64::MAX) * 1_000;
        let got = uart_read(vec![(0, 0x55), (far, 0xFF), (far + 3, 0x0F)]);
        assert_eq!(got.len(), 3, "{got:?}");
        assert_eq!(got[0], (10, 0x55));
        assert_eq!(got[1].0, far + 10);
        assert_eq!(uart_read(Vec::new()), Vec::new());
        assert_eq!(uart_read(vec![(0, 0xA5)]), vec![(10, 0xA5)]);
    }

    #[test]
    fn a_collision_after_a_stall_of_any_length_queues_only_its_bytes() {
        for stall in [
            Duration::from_secs(10),
            Duration::from_millis(100_000_000),
            Duration::from_millis(u64::MAX),
        ] {
            let mut line = ReplyLine::new(BAUD);
            let bt = line.byte_time();
            let mut stalled = reply(0x80, &[1, 2, 3, 4, 5, 6]);
            stalled.stall = Some((3, stall));
            line.send(&stalled, Duration::ZERO, Duration::ZERO);
            // Another controller answers while the first is stalled and once it resumed.
            line.send(&reply(0x81, &[7, 8]), bt * 4, Duration::ZERO);
            line.send(&reply(0x82, &[9]), bt * 3 + stall + bt, Duration::ZERO);
            let got = drain(&mut line);
            assert_eq!(line.collisions(), 2, "{stall:?}");
            assert!(got.len() >= 6 && got.len() <= 9, "{stall:?}: {got:?}");
            assert!(
                got.windows(2).all(|w| w[0].0 <= w[1].0),
                "in order: {got:?}"
            );
        }
    }

    #[test]
    fn a_stall_pauses_the_reply_after_its_first_bytes_only() {
        let mut line = ReplyLine::new(BAUD);
        let bt = line.byte_time();
        let pause = Duration::from_millis(30);
        let mut stalled = reply(0x80, &[1, 2, 3]);
        stalled.stall = Some((1, pause));
        line.send(&stalled, Duration::ZERO, Duration::ZERO);
        assert_eq!(
            drain(&mut line),
            vec![(bt, 1), (bt * 2 + pause, 2), (bt * 3 + pause, 3)]
        );
    }

    #[test]
    fn a_collision_is_read_on_the_bit_grid_of_the_earliest_byte_wherever_it_starts() {
        let t0 = Duration::from_secs(1);
        let mut line = ReplyLine::new(BAUD);
        let bt = line.byte_time();
        let bit = Duration::from_nanos((bt.as_nanos() / 10) as u64);
        line.send(&reply(0x80, &[0xFF]), t0, Duration::ZERO);
        // 0.6 bit later: its start bit rounds onto the first byte's bit 1, so its data bit 0
        // (low) falls on bit 2 and the host reads bits 0 and 1 low.
        line.send(&reply(0x81, &[0xFE]), t0 + bit * 6 / 10, Duration::ZERO);
        assert_eq!(line.collisions(), 1);
        assert_eq!(drain(&mut line), vec![(t0 + bit * 10, 0xFC)]);
    }

    #[test]
    fn an_instant_line_sends_replies_whole_and_never_collides() {
        let mut line = ReplyLine::instant();
        line.send(&reply(0x80, &[1, 2]), Duration::ZERO, Duration::ZERO);
        line.send(&reply(0x81, &[3]), Duration::ZERO, Duration::ZERO);
        assert_eq!(
            drain(&mut line),
            vec![
                (Duration::ZERO, 1),
                (Duration::ZERO, 2),
                (Duration::ZERO, 3)
            ]
        );
        assert_eq!(line.collisions(), 0);
    }
}
