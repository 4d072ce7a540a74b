//! The sync client against the scripted mock: retries, drains, timing and typed replies.

use super::*;
use crate::error::ErrorKind;
use crate::mock::MockTransport;
use crate::request::{Motor, MAX_DEADBAND, MAX_DEFAULT_SPEED, MAX_DUTY};
use crate::status::{EncoderStatus, Status};

const ENC_M1_7: [u8; 7] = [0x00, 0x00, 0x00, 0x07, 0x00, 0x28, 0xEA];
const ENC_M1_123456: [u8; 7] = [0x00, 0x01, 0xE2, 0x40, 0x00, 0x04, 0x54];
const ENC_M1_BAD_CRC: [u8; 7] = [0x00, 0x01, 0xE2, 0x40, 0x00, 0x04, 0x55];
const ENC_M1_DATA_ONLY_CRC: [u8; 7] = [0x00, 0x01, 0xE2, 0x40, 0x00, 0xB5, 0x29];
const DUTY_M1_100: [u8; 6] = [0x80, 0x20, 0x00, 0x64, 0x77, 0xDC];

/// The reply bytes a timeout got and needed; any other error fails the test.
fn timeout_bytes(err: &Error) -> (usize, usize) {
    match err {
        Error::Timeout {
            received, expected, ..
        } => (*received, *expected),
        other => panic!("expected a timeout, got {other:?}"),
    }
}

fn client(retries: u32) -> Client<MockTransport> {
    ClientBuilder::new()
        .retries(retries)
        .build(MockTransport::new())
}

#[test]
fn retry_after_one_lost_reply_succeeds_and_is_counted() {
    let mut c = client(2);
    c.transport_mut().silence().reply(ENC_M1_7);
    let (count, status) = c.read_encoder_m1(0x80).unwrap();
    assert_eq!((count, status), (7, EncoderStatus::empty()));
    assert_eq!(c.transport().writes(), [vec![0x80, 0x10], vec![0x80, 0x10]]);
    let stats = c.stats();
    assert_eq!(
        stats,
        Stats {
            transactions: 1,
            attempts: 2,
            retries: 1,
            failures: 0
        }
    );
}

#[test]
fn stats_since_an_earlier_snapshot_count_only_the_transactions_in_between() {
    let mut c = client(1);
    c.transport_mut().reply(ENC_M1_7);
    c.read_encoder_m1(0x80).unwrap();
    let before = c.stats();
    c.transport_mut()
        .silence()
        .reply(ENC_M1_7)
        .silence()
        .silence();
    c.read_encoder_m1(0x80).unwrap();
    c.read_encoder_m1(0x80).unwrap_err();
    assert_eq!(
        c.stats().since(before),
        Stats {
            transactions: 2,
            attempts: 4,
            retries: 2,
            failures: 1
        }
    );
}

/// An encoder read with one retry, both attempts answered by `reply`: the client and the error.
fn read_encoder_answered_twice_by(reply: [u8; 7]) -> (Client<MockTransport>, Error) {
    let mut c = client(1);
    c.transport_mut().reply(reply).reply(reply);
    let err = c.read_encoder_m1(0x80).unwrap_err();
    (c, err)
}

#[test]
fn crc_mismatch_surfaces_as_a_crc_error_with_both_values() {
    let (c, err) = read_encoder_answered_twice_by(ENC_M1_BAD_CRC);
    assert_eq!(err.kind(), ErrorKind::Crc);
    assert!(matches!(
        err,
        Error::Crc {
            address: 0x80,
            command: Command::ReadEncoderM1,
            expected: 0x0454,
            received: 0x0455
        }
    ));
    let stats = c.stats();
    assert_eq!((stats.attempts, stats.failures), (2, 1), "{stats:?}");
}

#[test]
fn reply_crc_over_data_only_is_rejected() {
    let (_, err) = read_encoder_answered_twice_by(ENC_M1_DATA_ONLY_CRC);
    let Error::Crc {
        expected, received, ..
    } = err
    else {
        panic!("expected a CRC error, got {err:?}");
    };
    assert_eq!((expected, received), (0x0454, 0xB529));
}

#[test]
fn garbage_waiting_before_the_request_is_discarded() {
    let mut c = client(0);
    c.transport_mut()
        .inject_input(&[0x13, 0xFF, 0x00])
        .reply(ENC_M1_123456);
    assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 123_456);
    assert_eq!(c.stats().attempts, 1);
    assert!(c.transport().discards() >= 1);
}

#[test]
fn garbage_arriving_ahead_of_a_reply_fails_its_crc_and_the_retry_recovers() {
    let mut noisy = vec![0x13];
    noisy.extend_from_slice(&ENC_M1_123456);
    let mut c = client(1);
    c.transport_mut().reply(noisy.clone()).reply(ENC_M1_123456);
    assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 123_456);
    assert_eq!(c.stats().retries, 1);

    let mut once = client(0);
    once.transport_mut().reply(noisy);
    assert_eq!(
        once.read_encoder_m1(0x80).unwrap_err().kind(),
        ErrorKind::Crc
    );
}

const MS: Duration = Duration::from_millis(1);
const US: Duration = Duration::from_micros(1);

#[test]
fn garbage_before_a_reply_still_arriving_is_drained_and_the_retry_gets_the_right_value() {
    // Two stray bytes push the reply's last four bytes past the seven the client reads;
    // they are still on their way when the CRC fails.
    let mut head = vec![0x13, 0x37];
    head.extend_from_slice(&ENC_M1_123456[..3]);
    let mut c = client(1);
    c.transport_mut()
        .reply_in_pieces(vec![
            (Duration::ZERO, head),
            (300 * US, ENC_M1_123456[3..5].to_vec()),
            (600 * US, ENC_M1_123456[5..].to_vec()),
        ])
        .reply_after(MS, ENC_M1_7);
    assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 7);
    assert_eq!(c.stats().retries, 1);
    assert_eq!(c.drain_stats().drained_bytes, 2, "the reply's tail");
    assert_eq!(c.transport().pending(), 0);
}

#[test]
fn a_reply_stalled_past_the_timeout_is_never_taken_as_the_retrys_answer() {
    // Attempt 1: half a reply, then its tail 25 ms later, after the 20 ms timeout and the
    // 2 ms drain, so it lands in front of attempt 2's (streaming) reply.
    let mut c = client(2);
    c.transport_mut()
        .reply_in_pieces(vec![
            (Duration::ZERO, ENC_M1_123456[..3].to_vec()),
            (25 * MS, ENC_M1_123456[3..].to_vec()),
        ])
        .reply_in_pieces(vec![
            (5 * MS, ENC_M1_7[..3].to_vec()),
            (5 * MS + 500 * US, ENC_M1_7[3..].to_vec()),
        ])
        .reply_after(MS, ENC_M1_7);
    assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 7);
    // Attempt 2 read the old tail plus the start of its own reply: a CRC failure, then
    // the rest of its reply was drained before attempt 3.
    assert_eq!(c.stats().attempts, 3);
    assert_eq!(c.drain_stats().drained_bytes, 4);
    assert_eq!(c.transport().pending(), 0);
}

#[test]
fn a_stale_whole_reply_of_the_same_command_arriving_during_the_drain_is_not_taken() {
    let mut c = client(1);
    c.transport_mut()
        .reply_after(21 * MS, ENC_M1_123456)
        .reply_after(MS, ENC_M1_7);
    assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 7);
    assert_eq!(c.drain_stats().drained_bytes, 7);
}

#[test]
fn a_whole_reply_later_than_timeout_and_quiet_is_beyond_what_timing_can_tell() {
    // Without a sequence number a reply 23 ms late (20 ms timeout + 2 ms quiet + 1 ms)
    // looks exactly like the retry's answer; this is the documented limit.
    let mut c = client(1);
    c.transport_mut()
        .reply_after(23 * MS, ENC_M1_123456)
        .reply_after(3 * MS, ENC_M1_7);
    assert_eq!(c.read_encoder_m1(0x80).unwrap().0, 123_456);
    // A longer quiet interval moves the limit out.
    let mut patient = ClientBuilder::new()
        .retries(1)
        .drain_quiet(5 * MS)
        .build(MockTransport::new());
    patient
        .transport_mut()
        .reply_after(23 * MS, ENC_M1_123456)
        .reply_after(3 * MS, ENC_M1_7);
    assert_eq!(patient.read_encoder_m1(0x80).unwrap().0, 7);
}

#[test]
fn after_a_retry_succeeds_its_own_late_answer_is_drained_before_the_next_transaction() {
    let mut c = client(1);
    // Attempt 1's ack comes 25 ms late, during attempt 2, and is taken as the (identical)
    // write's ack; attempt 2's own ack follows and must not be the next read's first byte.
    c.transport_mut()
        .reply_after(25 * MS, [0xFF])
        .reply_after(4 * MS, [0xFF])
        .reply_after(500 * US, ENC_M1_7);
    c.duty_m1(0x80, 100).unwrap();
    assert_eq!(c.drain_stats().drained_bytes, 1);
    let mut once = c;
    once.core.settings.retries = 0;
    assert_eq!(once.read_encoder_m1(0x80).unwrap().0, 7);
}

#[test]
fn a_line_that_never_goes_quiet_ends_the_transaction_as_babbling_without_resending() {
    let mut c = ClientBuilder::new()
        .retries(2)
        .max_drain(5 * MS)
        .build(MockTransport::new());
    c.transport_mut().babble(0x55);
    let err = c.read_encoders(0x80).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Babbling);
    assert!(!err.is_retryable());
    assert!(
        matches!(err, Error::Babbling { address: 0x80, command: Command::ReadEncoders, drained, .. } if drained > 0)
    );
    assert_eq!(c.transport().writes().len(), 1);
    assert_eq!(c.stats().failures, 1);
    assert_eq!(c.drain_stats().babbling, 1);
}

#[test]
fn a_lost_reply_costs_exactly_the_timeout_and_one_quiet_interval_on_the_transports_clock() {
    let mut c = client(1);
    c.transport_mut().silence().reply(ENC_M1_7);
    c.read_encoder_m1(0x80).unwrap();
    // Attempt 1 waits the whole timeout and its drain one quiet interval; the retry's
    // answer is there at once, and the drain after a successful retry waits one more.
    assert_eq!(
        c.transport().now(),
        DEFAULT_TIMEOUT + DEFAULT_DRAIN_QUIET + DEFAULT_DRAIN_QUIET
    );
}

#[test]
fn the_reply_deadline_counts_the_time_the_transport_spent_delivering_the_first_bytes() {
    // The reply's pieces come at 0, 15 ms and 22 ms of the transport's time: the whole
    // reply is 2 ms past the 20 ms deadline, however little wall time the reads took.
    let mut c = client(0);
    c.transport_mut().reply_in_pieces(vec![
        (Duration::ZERO, ENC_M1_123456[..3].to_vec()),
        (15 * MS, ENC_M1_123456[3..5].to_vec()),
        (22 * MS, ENC_M1_123456[5..].to_vec()),
    ]);
    let err = c.read_encoder_m1(0x80).unwrap_err();
    assert_eq!(timeout_bytes(&err), (5, 7));
    // The drain takes the tail at 22 ms and ends a quiet interval later.
    assert_eq!(c.drain_stats().drained_bytes, 2);
    assert_eq!(c.transport().now(), 22 * MS + DEFAULT_DRAIN_QUIET);
}

#[test]
fn a_clean_transaction_does_not_drain() {
    let mut c = client(2);
    c.transport_mut().reply(ENC_M1_7);
    c.read_encoder_m1(0x80).unwrap();
    assert_eq!(c.drain_stats(), DrainStats::default());
    assert_eq!(c.transport().now(), Duration::ZERO);
}

#[test]
fn late_stale_ack_is_never_taken_as_the_next_ack() {
    let mut c = client(0);
    // The first write's ack comes only after the host gave up ...
    c.transport_mut().late_reply([0xFF]).silence();
    let first = c.duty_m1(0x80, 100).unwrap_err();
    assert_eq!(first.kind(), ErrorKind::Timeout);
    // ... and must not be read as the ack of the next write, which gets none.
    let second = c.duty_m1(0x80, 100).unwrap_err();
    assert_eq!(timeout_bytes(&second), (0, 1));
}

#[test]
fn late_stale_reply_byte_is_not_read_as_a_bad_ack() {
    let mut c = client(0);
    c.transport_mut().late_reply(ENC_M1_7).reply([0xFF]);
    assert!(c.read_encoder_m1(0x80).is_err());
    c.duty_m1(0x80, 100).unwrap();
}

#[test]
fn unacknowledged_write_is_sent_once_per_attempt_then_times_out() {
    let mut c = client(1);
    let err = c.duty_m1(0x80, 100).unwrap_err();
    assert_eq!(
        c.transport().writes(),
        [DUTY_M1_100.to_vec(), DUTY_M1_100.to_vec()]
    );
    assert!(matches!(
        err,
        Error::Timeout {
            address: 0x80,
            command: Command::DutyM1,
            received: 0,
            expected: 1
        }
    ));
}

#[test]
fn timeout_says_which_reply_byte_was_missing() {
    let mut c = client(0);
    c.transport_mut().reply([0x00, 0x01, 0xE2]);
    let err = c.read_encoder_m1(0x80).unwrap_err();
    assert_eq!(timeout_bytes(&err), (3, 7));
    assert!(err.to_string().contains("timed out"));
}

#[test]
fn unanswered_version_read_is_an_error_not_an_empty_string() {
    let mut c = client(1);
    let err = c.read_version(0x80).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Timeout);
    assert_eq!(c.transport().writes(), [vec![0x80, 0x15], vec![0x80, 0x15]]);
}

#[test]
fn ack_other_than_ff_is_a_bad_ack_error() {
    let mut c = client(0);
    c.transport_mut().reply([0x00]);
    let err = c.duty_m1(0x80, 16384).unwrap_err();
    assert!(matches!(err, Error::BadAck { byte: 0x00, .. }));
}

#[test]
fn duty_of_minus_32768_is_refused_before_anything_is_sent() {
    let mut c = client(0);
    let err = c.duty_m1m2(0x80, i16::MIN, 0).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::InvalidArgument);
    assert!(c.transport().writes().is_empty());
    c.transport_mut().reply([0xFF]);
    c.duty_m1m2(0x80, -MAX_DUTY, MAX_DUTY).unwrap();
}

#[test]
fn disconnected_port_fails_at_once_without_retries() {
    let mut c = client(2);
    c.transport_mut().disconnect();
    let err = c.read_encoders(0x80).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Disconnected);
    assert_eq!(c.stats().retries, 0);
    assert_eq!(c.stats().failures, 1);
}

#[test]
fn several_addresses_share_one_port() {
    let mut c = client(0);
    c.transport_mut()
        .reply([0xFF])
        .reply([0x00, 0x00, 0x03, 0xE8, 0xFF, 0xFF, 0xFC, 0x18, 0x7E, 0x0E]);
    c.duty_m1(0x81, 32767).unwrap();
    assert_eq!(c.read_encoders(0x80).unwrap(), (1000, -1000));
    assert_eq!(
        c.transport().writes(),
        [vec![0x81, 0x20, 0x7F, 0xFF, 0x2B, 0xDD], vec![0x80, 0x4E]]
    );
}

#[test]
fn serial_timeout_is_sent_in_tenths_and_limited_to_25_5_s() {
    let mut c = client(0);
    c.transport_mut().reply([0xFF]);
    c.set_serial_timeout(0x80, Duration::from_secs(1)).unwrap();
    assert_eq!(c.transport().writes(), [vec![0x80, 0x0E, 0x0A, 0xB9, 0x1F]]);
    let err = c
        .set_serial_timeout(0x80, Duration::from_secs(30))
        .unwrap_err();
    assert_eq!(err.kind(), ErrorKind::InvalidArgument);
    assert_eq!(serial_timeout_tenths(MAX_SERIAL_TIMEOUT), Ok(255));
}

#[test]
fn status_flags_are_decoded() {
    let mut c = client(0);
    c.transport_mut()
        .reply([0x00, 0x04, 0x00, 0x01, 0x4B, 0x5D]);
    let s = c.read_status(0x80).unwrap();
    assert_eq!(s, Status::E_STOP | Status::MAIN_BATTERY_HIGH_WARNING);
}

#[test]
fn version_text_is_read_to_its_nul() {
    let mut c = client(0);
    let mut reply = b"USB Roboclaw 2x7a v4.1.34\n\0".to_vec();
    reply.extend_from_slice(&[0x0B, 0xF6]);
    c.transport_mut().reply(reply);
    assert_eq!(c.read_version(0x80).unwrap(), "USB Roboclaw 2x7a v4.1.34");
}

#[test]
fn deadband_above_25_percent_and_default_speed_above_32767_are_refused_before_sending() {
    let mut c = client(0);
    let err = c.set_deadband(0x80, 25, MAX_DEADBAND + 1).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::InvalidArgument);
    let err = c
        .set_default_speed(0x80, Motor::M2, MAX_DEFAULT_SPEED + 1)
        .unwrap_err();
    assert_eq!(err.kind(), ErrorKind::InvalidArgument);
    assert!(c.transport().writes().is_empty());
    c.transport_mut().reply([0xFF]);
    c.set_deadband(0x80, MAX_DEADBAND, 0).unwrap();
    c.transport_mut().reply([0xFF]);
    c.set_default_speed(0x80, Motor::M2, MAX_DEFAULT_SPEED)
        .unwrap();
    // Cmd 71 for M2, the speed big-endian.
    assert_eq!(&c.transport().writes()[1][..4], &[0x80, 71, 0x7F, 0xFF]);
}

#[test]
fn default_duty_accel_goes_to_the_motor_s_command_and_reads_back_per_motor() {
    let mut c = client(0);
    c.transport_mut().reply([0xFF]);
    c.set_default_duty_accel(0x80, Motor::M1, 655_360).unwrap();
    c.transport_mut().reply([0xFF]);
    c.set_default_duty_accel(0x80, Motor::M2, 1).unwrap();
    let writes = c.transport().writes();
    assert_eq!(&writes[0][..6], &[0x80, 68, 0x00, 0x0A, 0x00, 0x00]);
    assert_eq!(&writes[1][..6], &[0x80, 69, 0x00, 0x00, 0x00, 0x01]);
    // Cmd 81's reply: M1 then M2, CRC over 80 51 and the data.
    c.transport_mut()
        .reply([0x00, 0x0A, 0x00, 0x00, 0x00, 0x00, 0x80, 0x00, 0xEB, 0xE6]);
    assert_eq!(c.read_default_duty_accels(0x80).unwrap(), (655_360, 32_768));
}

/// Duty writes to three controllers, as a control cycle sends them.
fn three_duty_writes() -> Vec<(u8, Request)> {
    (0..3u8)
        .map(|k| {
            let duty = 100 * i16::from(k);
            (
                0x80 + k,
                Request::DutyM1M2 {
                    m1: duty,
                    m2: -duty,
                },
            )
        })
        .collect()
}

fn framed(writes: &[(u8, Request)]) -> Vec<Vec<u8>> {
    writes
        .iter()
        .map(|(address, request)| {
            let mut frame = Vec::new();
            request.encode(*address, &mut frame);
            frame
        })
        .collect()
}

#[test]
fn a_burst_of_writes_goes_out_in_one_write_and_is_done_by_one_ack_each() {
    let mut c = client(2);
    c.transport_mut().reply([0xFF, 0xFF, 0xFF]);
    let writes = three_duty_writes();
    c.write_pipelined(&writes).unwrap();
    assert_eq!(c.transport().writes(), [framed(&writes).concat()]);
    assert_eq!(
        c.stats(),
        Stats {
            transactions: 3,
            attempts: 3,
            retries: 0,
            failures: 0
        }
    );
    assert_eq!(c.transport().pending(), 0);
}

#[test]
fn a_burst_short_of_an_ack_is_sent_again_one_write_at_a_time() {
    let mut c = client(2);
    // The third ack never comes: it is not known which controller missed its frame.
    c.transport_mut()
        .reply([0xFF, 0xFF])
        .reply([0xFF])
        .reply([0xFF])
        .reply([0xFF]);
    let writes = three_duty_writes();
    c.write_pipelined(&writes).unwrap();
    let frames = framed(&writes);
    let mut expected = vec![frames.concat()];
    expected.extend(frames);
    assert_eq!(c.transport().writes(), expected);
    assert_eq!(
        c.stats(),
        Stats {
            transactions: 3,
            attempts: 6,
            retries: 3,
            failures: 0
        }
    );
    assert!(c.drain_stats().drains >= 1, "the failed burst is drained");
}

#[test]
fn a_bad_ack_in_a_burst_fails_it_and_the_one_at_a_time_retry_names_the_dead_controller() {
    let mut c = client(1);
    c.transport_mut()
        .reply([0xFF, 0x00, 0xFF])
        .reply([0xFF])
        .silence();
    let err = c.write_pipelined(&three_duty_writes()).unwrap_err();
    assert_eq!(err.index, 1);
    assert_eq!(timeout_bytes(&err.source), (0, 1));
    assert!(
        matches!(err.source, Error::Timeout { address: 0x81, .. }),
        "{err}"
    );
    // Write 1 used up its one retry; write 2 was never sent again and fails with it.
    assert_eq!(c.transport().writes().len(), 3);
    let stats = c.stats();
    assert_eq!((stats.transactions, stats.failures), (3, 2));
}

#[test]
fn a_burst_without_retries_fails_at_the_first_missing_ack() {
    let mut c = client(0);
    c.transport_mut().reply([0xFF]);
    let err = c.write_pipelined(&three_duty_writes()).unwrap_err();
    assert_eq!(err.index, 1);
    assert_eq!(err.source.kind(), ErrorKind::Timeout);
    assert_eq!(c.transport().writes().len(), 1);
    let stats = c.stats();
    assert_eq!((stats.transactions, stats.failures), (3, 3));
}

#[test]
fn a_burst_holding_a_read_or_a_bad_value_is_refused_before_anything_is_sent() {
    let mut c = client(2);
    let mut writes = three_duty_writes();
    writes.insert(1, (0x80, Request::ReadEncoders));
    let err = c.write_pipelined(&writes).unwrap_err();
    assert_eq!(
        (err.index, err.source.kind()),
        (1, ErrorKind::InvalidArgument)
    );
    let mut writes = three_duty_writes();
    writes[2].1 = Request::DutyM1M2 {
        m1: i16::MIN,
        m2: 0,
    };
    let err = c.write_pipelined(&writes).unwrap_err();
    assert_eq!(
        (err.index, err.source.kind()),
        (2, ErrorKind::InvalidArgument)
    );
    assert!(c.transport().writes().is_empty());
    assert_eq!(c.stats(), Stats::default());
}

#[test]
fn a_longer_timeout_set_later_takes_a_reply_the_first_one_gave_up_on() {
    let pieces = || {
        vec![
            (Duration::ZERO, ENC_M1_123456[..3].to_vec()),
            (30 * MS, ENC_M1_123456[3..].to_vec()),
        ]
    };
    let mut c = client(0);
    c.transport_mut().reply_in_pieces(pieces());
    assert_eq!(c.timeout(), DEFAULT_TIMEOUT);
    assert!(
        c.read_encoder_m1(0x80).is_err(),
        "30 ms is past the default 20"
    );
    let mut c = client(0);
    c.set_timeout(40 * MS);
    assert_eq!(c.timeout(), 40 * MS);
    c.transport_mut().reply_in_pieces(pieces());
    c.read_encoder_m1(0x80).expect("inside 40 ms");
}
