//! Against a real controller: `ROBOCLAW_PORT=/dev/ttyACM0 cargo test -p roboclaw-driver
//! --test hardware -- --ignored` (address from `ROBOCLAW_ADDRESS`, default 0x80). Reads only;
//! nothing moves.

use std::time::Duration;

use roboclaw_driver::Client;

#[test]
#[ignore = "needs a RoboClaw on $ROBOCLAW_PORT"]
fn real_controller_answers_version_status_and_encoders() {
    let port = std::env::var("ROBOCLAW_PORT").expect("set ROBOCLAW_PORT to the controller's port");
    let address = match std::env::var("ROBOCLAW_ADDRESS") {
        Ok(a) => u8::from_str_radix(a.trim_start_matches("0x"), 16).expect("hex address"),
        Err(_) => 0x80,
    };
    let mut client = Client::builder()
        .timeout(Duration::from_millis(50))
        .retries(2)
        .open(&port, 115_200)
        .expect("open the controller's port");
    let version = client.read_version(address).unwrap();
    assert!(
        version.contains("Roboclaw") || version.contains("RoboClaw"),
        "{version}"
    );
    client.read_status(address).unwrap();
    client.read_encoders(address).unwrap();
    assert!(client.read_main_battery(address).unwrap() > 0.0);
}
