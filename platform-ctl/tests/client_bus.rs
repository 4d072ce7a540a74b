//! The shared-client bus against the driver's scripted transport: leg mapping, which
//! controller failed, and the bytes of a cycle.

use platform_ctl::{BusErrorKind, ClientBus, Config, CyclicBus, HardwareLifecycle, LEGS};
use roboclaw_driver::mock::MockTransport;
use roboclaw_driver::{encode_response, Client, Command, Reply, Response, ACK};

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

/// The shipped config with controller 0x81's channels swapped (M1 drives leg 4).
fn config() -> Config {
    let mut config = Config::load(SHIPPED).unwrap();
    config.controllers[1].m1_leg = 4;
    config.controllers[1].m2_leg = 3;
    config
}

fn encoders(address: u8, m1: i32, m2: i32) -> Vec<u8> {
    let mut out = Vec::new();
    encode_response(
        address,
        Command::ReadEncoders,
        &Response::Data(Reply::Encoders { m1, m2 }),
        &mut out,
    )
    .unwrap();
    out
}

fn bus(mock: MockTransport) -> ClientBus<MockTransport> {
    let client = Client::builder().retries(2).build(mock);
    ClientBus::new(client, &config()).unwrap()
}

#[test]
fn read_counts_places_each_channel_on_its_configured_leg() {
    let mut mock = MockTransport::new();
    mock.reply(encoders(0x80, 10, 20))
        .reply(encoders(0x81, 30, 40))
        .reply(encoders(0x82, -50, 60));
    let mut bus = bus(mock);
    assert_eq!(bus.read_counts().unwrap(), [10, 20, 40, 30, -50, 60]);
    let writes = bus.client_mut().transport().writes().to_vec();
    let sent: Vec<(u8, u8)> = writes.iter().map(|w| (w[0], w[1])).collect();
    assert_eq!(sent, vec![(0x80, 78), (0x81, 78), (0x82, 78)]);
}

#[test]
fn a_silent_controller_is_named_with_its_legs_after_its_retries() {
    let mut mock = MockTransport::new();
    mock.reply(encoders(0x80, 1, 2))
        .silence()
        .silence()
        .silence();
    let mut bus = bus(mock);
    let err = bus.read_counts().unwrap_err();
    assert_eq!(err.address(), Some(0x81));
    assert_eq!(err.legs(), Some([4, 3]));
    assert_eq!(err.kind(), BusErrorKind::Link);
    assert!(err.to_string().contains("0x81"), "{err}");
    assert_eq!(bus.retries(), 2);
}

/// Each cmd 34 frame of `bytes` as (address, command, m1, m2).
fn duty_frames(bytes: &[u8]) -> Vec<(u8, u8, i16, i16)> {
    bytes
        .chunks(8)
        .map(|w| {
            (
                w[0],
                w[1],
                i16::from_be_bytes([w[2], w[3]]),
                i16::from_be_bytes([w[4], w[5]]),
            )
        })
        .collect()
}

const DUTIES: [i16; LEGS] = [100, -200, 300, -400, 500, -600];
const FRAMES: [(u8, u8, i16, i16); 3] = [
    (0x80, 34, 100, -200),
    (0x81, 34, -400, 300),
    (0x82, 34, 500, -600),
];

#[test]
fn write_duties_sends_one_cmd_34_per_controller_with_its_legs_duties() {
    let mut mock = MockTransport::new();
    for _ in 0..3 {
        mock.reply(vec![ACK]);
    }
    let mut config = config();
    config.link.pipelined_writes = false;
    let client = Client::builder().retries(2).build(mock);
    let mut bus = ClientBus::new(client, &config).unwrap();
    bus.write_duties(&DUTIES).unwrap();
    let writes = bus.client_mut().transport().writes().to_vec();
    assert_eq!(writes.len(), 3);
    let decoded: Vec<_> = writes.iter().flat_map(|w| duty_frames(w)).collect();
    assert_eq!(decoded, FRAMES);
}

#[test]
fn pipelined_write_duties_send_the_three_frames_in_one_write_and_take_three_acks() {
    let mut mock = MockTransport::new();
    mock.reply(vec![ACK; 3]);
    let mut bus = bus(mock);
    bus.write_duties(&DUTIES).unwrap();
    let writes = bus.client_mut().transport().writes().to_vec();
    assert_eq!(writes.len(), 1, "one burst");
    assert_eq!(duty_frames(&writes[0]), FRAMES);
    assert_eq!(bus.retries(), 0);
}

#[test]
fn a_pipelined_write_that_fails_names_the_controller_the_one_at_a_time_retry_found() {
    let mut mock = MockTransport::new();
    // The burst gets two acks; sent again one at a time, 0x81 stays silent.
    mock.reply(vec![ACK; 2]).reply(vec![ACK]);
    mock.silence().silence();
    let mut bus = bus(mock);
    let err = bus.write_duties(&DUTIES).unwrap_err();
    assert_eq!(err.address(), Some(0x81));
    assert_eq!(err.legs(), Some([4, 3]));
    assert_eq!(err.kind(), BusErrorKind::Link);
    assert!(err.to_string().contains("writing duties"), "{err}");
}

#[test]
fn stop_all_still_stops_the_others_when_one_controller_fails() {
    let mut mock = MockTransport::new();
    mock.silence()
        .silence()
        .silence()
        .reply(vec![ACK])
        .reply(vec![ACK]);
    let mut bus = bus(mock);
    let err = bus.stop_all().unwrap_err();
    assert_eq!(err.address(), Some(0x80));
    let writes = bus.client_mut().transport().writes().to_vec();
    let last_two: Vec<u8> = writes[writes.len() - 2..].iter().map(|w| w[0]).collect();
    assert_eq!(last_two, vec![0x81, 0x82]);
    assert!(writes.iter().all(|w| w[1] == 34 && w[2..6] == [0, 0, 0, 0]));
}

#[test]
fn a_config_with_a_leg_mapped_twice_is_refused() {
    let mut config = config();
    config.controllers[2].m2_leg = 1;
    let client = Client::builder().build(MockTransport::new());
    let err = ClientBus::new(client, &config).unwrap_err();
    assert_eq!(err.kind(), BusErrorKind::Config);
}

#[test]
fn a_leg_with_its_own_duty_acceleration_sends_cmd_54_to_its_controller_and_cmd_34_elsewhere() {
    let mut mock = MockTransport::new();
    mock.reply(vec![ACK; 3]);
    let mut bus = bus(mock);
    // Leg 3 (0x81's M2 in this mapping) brakes on a ramp of its own; its neighbour, leg 4,
    // keeps the default duty acceleration start-up set (the config's).
    let mut accels = [None; LEGS];
    accels[2] = Some(120_000);
    bus.write_ramped_duties(&DUTIES, &accels).unwrap();
    let writes = bus.client_mut().transport().writes().to_vec();
    assert_eq!(writes.len(), 1, "one burst");
    let burst = &writes[0];
    assert_eq!(burst.len(), 8 + 16 + 8);
    assert_eq!(duty_frames(&burst[..8]), FRAMES[..1]);
    assert_eq!(duty_frames(&burst[24..]), FRAMES[2..]);
    let cmd54 = &burst[8..24];
    assert_eq!((cmd54[0], cmd54[1]), (0x81, 54));
    let default = config().control.duty_accel;
    // Manual, cmd 54: M1 duty, M1 accel, M2 duty, M2 accel.
    assert_eq!(i16::from_be_bytes([cmd54[2], cmd54[3]]), -400);
    assert_eq!(
        u32::from_be_bytes([cmd54[4], cmd54[5], cmd54[6], cmd54[7]]),
        default
    );
    assert_eq!(i16::from_be_bytes([cmd54[8], cmd54[9]]), 300);
    assert_eq!(
        u32::from_be_bytes([cmd54[10], cmd54[11], cmd54[12], cmd54[13]]),
        120_000
    );
}
