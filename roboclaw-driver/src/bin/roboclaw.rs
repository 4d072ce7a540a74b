//! `roboclaw`: diagnostic CLI for RoboClaw controllers over packet serial.

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{bail, Context};
use clap::{Parser, Subcommand, ValueEnum};
use hil_cli::report::one_line;
use roboclaw_driver::client::{MAX_SERIAL_TIMEOUT, SERIAL_TIMEOUT_UNIT_MS};
use roboclaw_driver::{parse_baud, Client, ErrorKind, SerialTransport, Status};
use serde_json::json;

/// First and last address `scan` probes.
const SCAN_ADDRESSES: core::ops::RangeInclusive<u8> = 0x80..=0x87;
/// Longest reply timeout per attempt, ms: with [`MAX_RETRIES`] a command gives up within
/// about 11 s on a silent port.
const MAX_TIMEOUT_MS: u64 = 1_000;
/// Most extra attempts after the first.
const MAX_RETRIES: u32 = 10;
/// Serial timeout `duty` arms by default, ms: the control loop's own.
const DEFAULT_SERIAL_TIMEOUT_MS: u64 = 300;

#[derive(Debug, Parser)]
#[command(
    name = "roboclaw",
    version,
    about = "RoboClaw packet-serial diagnostics"
)]
struct Cli {
    /// Serial port (e.g. /dev/ttyACM0, or a pty).
    #[arg(long)]
    port: String,
    /// Baud rate (ignored by USB controllers, used by TTL and ptys): one of a RoboClaw's
    /// rates, 2400 to 460800.
    #[arg(long, default_value_t = 115_200, value_parser = parse_baud)]
    baud: u32,
    /// Controller address, 0x80..0x87.
    #[arg(long, default_value = "0x80", value_parser = parse_address)]
    address: u8,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Reply timeout per attempt, in milliseconds (1 to 1000).
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=MAX_TIMEOUT_MS))]
    timeout_ms: u64,
    /// Extra attempts after the first (0 to 10).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(0..=i64::from(MAX_RETRIES)))]
    retries: u32,
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Firmware version (cmd 21).
    Version,
    /// Status and warning flags (cmd 90).
    Status,
    /// Both encoder counts (cmd 78).
    Encoders,
    /// Both average speeds in counts/s (cmd 108).
    Speeds,
    /// Main and logic battery voltages (cmds 24, 25).
    Battery,
    /// Motor currents in amps (cmd 49).
    Currents,
    /// Drive one motor at a duty of -32767..=32767 (cmds 32, 33), after arming the board's
    /// serial timeout (cmd 14) so the motor stops by itself that long after the last command.
    Duty {
        /// Which motor.
        motor: Motor,
        /// Duty, +-32767 = +-100 % of the supply.
        #[arg(allow_negative_numbers = true, value_parser = clap::value_parser!(i16).range(-32767..=32767))]
        value: i16,
        /// Serial timeout armed before driving, ms, in steps of 100 up to 25500: the board
        /// stops both motors when no command reached it for this long. 0 turns it off, and
        /// the motor drives until told otherwise (`roboclaw stop`).
        #[arg(long, default_value_t = DEFAULT_SERIAL_TIMEOUT_MS, value_parser = parse_serial_timeout_ms)]
        serial_timeout_ms: u64,
    },
    /// Set one motor's default duty acceleration of cmds 32-34, duty counts/s (cmds 68, 69).
    DutyAccel {
        /// Which motor.
        motor: Motor,
        /// Duty counts per second (655360 = 0 to full duty in 50 ms).
        accel: u32,
    },
    /// The stored settings: duty accelerations, default speeds, pin modes, deadband, encoder
    /// modes and config word (cmds 81, 72, 75, 77, 91, 99).
    Settings,
    /// Both motors to duty 0 (cmd 34).
    Stop,
    /// Reset both encoders to zero (cmd 20).
    ResetEncoders,
    /// Probe 0x80..0x87 and list who answers (cmd 21).
    Scan,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Motor {
    M1,
    M2,
}

fn parse_address(s: &str) -> Result<u8, String> {
    let value = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u8::from_str_radix(hex, 16),
        None => s.parse::<u8>(),
    }
    .map_err(|e| format!("not an address: {e}"))?;
    if SCAN_ADDRESSES.contains(&value) {
        Ok(value)
    } else {
        Err(format!("address {value:#04X} is outside 0x80..0x87"))
    }
}

/// A serial timeout cmd 14 carries exactly: 0 (off) or whole 100 ms units up to 25.5 s.
fn parse_serial_timeout_ms(s: &str) -> Result<u64, String> {
    let ms: u64 = s
        .parse()
        .map_err(|e| format!("not a whole number of ms: {e}"))?;
    let max = MAX_SERIAL_TIMEOUT.as_millis();
    if ms % SERIAL_TIMEOUT_UNIT_MS == 0 && u128::from(ms) <= max {
        Ok(ms)
    } else {
        Err(format!(
            "must be 0 (off) or a multiple of {SERIAL_TIMEOUT_UNIT_MS} ms up to {max} ms"
        ))
    }
}

fn flag_list(s: Status) -> Vec<&'static str> {
    s.flag_names().collect()
}

/// The text (an `m1` and an `m2` line, each value shown by `show`) and the JSON (keys `m1` and
/// `m2` followed by `suffix`) of a reading per motor.
fn per_motor<T: Copy + Into<serde_json::Value>>(
    addr: &str,
    (m1, m2): (T, T),
    show: impl Fn(T) -> String,
    suffix: &str,
) -> (String, serde_json::Value) {
    let text = format!("m1 {}\nm2 {}", show(m1), show(m2));
    let mut value = json!({ "address": addr });
    value[format!("m1{suffix}")] = m1.into();
    value[format!("m2{suffix}")] = m2.into();
    (text, value)
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let mut client = Client::builder()
        .timeout(Duration::from_millis(cli.timeout_ms))
        .retries(cli.retries)
        .open(&cli.port, cli.baud)
        .with_context(|| format!("cannot open {}", cli.port))?;
    let a = cli.address;
    let addr = format!("{a:#04X}");
    let (text, value) = match cli.command {
        Cmd::Version => {
            let v = client.read_version(a)?;
            (v.clone(), json!({ "address": addr, "version": v }))
        }
        Cmd::Status => {
            let s = client.read_status(a)?;
            let (errors, warnings) = (flag_list(s.errors()), flag_list(s.warnings()));
            let text = format!(
                "status {:#010X}\nerrors: {}\nwarnings: {}",
                s.bits(),
                if errors.is_empty() {
                    "none".into()
                } else {
                    errors.join(", ")
                },
                if warnings.is_empty() {
                    "none".into()
                } else {
                    warnings.join(", ")
                },
            );
            let value = json!({
                "address": addr, "status": s.bits(), "errors": errors, "warnings": warnings,
            });
            (text, value)
        }
        Cmd::Encoders => per_motor(&addr, client.read_encoders(a)?, |c| c.to_string(), ""),
        Cmd::Speeds => per_motor(
            &addr,
            client.read_average_speeds(a)?,
            |s| format!("{s} counts/s"),
            "_counts_per_s",
        ),
        Cmd::Battery => {
            let main = client.read_main_battery(a)?;
            let logic = client.read_logic_battery(a)?;
            (
                format!("main {main:.1} V\nlogic {logic:.1} V"),
                json!({ "address": addr, "main_v": main, "logic_v": logic }),
            )
        }
        Cmd::Currents => per_motor(
            &addr,
            client.read_currents(a)?,
            |i| format!("{i:.2} A"),
            "_a",
        ),
        Cmd::Duty {
            motor,
            value,
            serial_timeout_ms,
        } => {
            // Armed first: a CLI that exits after one command must not leave a motor driving.
            client.set_serial_timeout(a, Duration::from_millis(serial_timeout_ms))?;
            match motor {
                Motor::M1 => client.duty_m1(a, value)?,
                Motor::M2 => client.duty_m2(a, value)?,
            }
            let m = match motor {
                Motor::M1 => "m1",
                Motor::M2 => "m2",
            };
            (
                format!("{m} duty {value} (serial timeout {serial_timeout_ms} ms)"),
                json!({
                    "address": addr, "motor": m, "duty": value,
                    "serial_timeout_ms": serial_timeout_ms,
                }),
            )
        }
        Cmd::DutyAccel { motor, accel } => {
            let (m, which) = match motor {
                Motor::M1 => ("m1", roboclaw_driver::Motor::M1),
                Motor::M2 => ("m2", roboclaw_driver::Motor::M2),
            };
            client.set_default_duty_accel(a, which, accel)?;
            (
                format!("{m} default duty accel {accel}"),
                json!({ "address": addr, "motor": m, "default_duty_accel": accel }),
            )
        }
        Cmd::Settings => {
            let accels = client.read_default_duty_accels(a)?;
            let speeds = client.read_default_speeds(a)?;
            let (s3, s4, s5) = client.read_pin_modes(a)?;
            let (reverse, forward) = client.read_deadband(a)?;
            let encoders = client.read_encoder_modes(a)?;
            let config = client.read_config(a)?;
            let text = format!(
                "default duty accel m1 {} m2 {}
default speed m1 {} m2 {}
                 pin modes s3 {s3} s4 {s4} s5 {s5}
deadband reverse {reverse} forward {forward}
                 encoder modes m1 {:#04X} m2 {:#04X}
config {config:#06X}",
                accels.0, accels.1, speeds.0, speeds.1, encoders.0, encoders.1,
            );
            let value = json!({
                "address": addr,
                "default_duty_accel": [accels.0, accels.1],
                "default_speed": [speeds.0, speeds.1],
                "pin_modes": [s3, s4, s5],
                "deadband": { "reverse": reverse, "forward": forward },
                "encoder_modes": [encoders.0, encoders.1],
                "config": config,
            });
            (text, value)
        }
        Cmd::Stop => {
            client.stop(a)?;
            (
                "stopped".into(),
                json!({ "address": addr, "stopped": true }),
            )
        }
        Cmd::ResetEncoders => {
            client.reset_encoders(a)?;
            (
                "encoders reset".into(),
                json!({ "address": addr, "reset": true }),
            )
        }
        Cmd::Scan => scan(&mut client, &cli.port)?,
    };
    if cli.json {
        println!("{value}");
    } else {
        println!("{text}");
    }
    Ok(())
}

fn scan(
    client: &mut Client<SerialTransport>,
    port: &str,
) -> anyhow::Result<(String, serde_json::Value)> {
    let mut found = Vec::new();
    for a in SCAN_ADDRESSES {
        match client.read_version(a) {
            Ok(v) => found.push((a, v)),
            Err(e) if e.kind() == ErrorKind::Timeout => {}
            Err(e) => return Err(e).with_context(|| format!("probing {a:#04X}")),
        }
    }
    if found.is_empty() {
        bail!("no controller answered on {port} (0x80..0x87)");
    }
    let text = found
        .iter()
        .map(|(a, v)| format!("{a:#04X} {v}"))
        .collect::<Vec<_>>()
        .join("\n");
    let list: Vec<_> = found
        .iter()
        .map(|(a, v)| json!({ "address": format!("{a:#04X}"), "version": v }))
        .collect();
    Ok((text, json!({ "controllers": list })))
}

fn main() -> ExitCode {
    let cli = match hil_cli::usage::parse_or_exit::<Cli>("roboclaw") {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    // Library warnings would add lines to the one-line error; show them only when asked.
    hil_cli::logging::init("off");
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("roboclaw: {}", one_line(e.as_ref()));
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use roboclaw_driver::BAUD_RATES;

    #[test]
    fn retries_timeouts_and_bauds_beyond_their_bounds_are_refused_naming_them() {
        let parse = |args: &[&str]| {
            Cli::try_parse_from([&["roboclaw", "--port", "P"], args, &["encoders"]].concat())
        };
        let ok = parse(&["--retries", "10", "--timeout-ms", "1000"]).unwrap();
        assert_eq!((ok.retries, ok.timeout_ms), (MAX_RETRIES, MAX_TIMEOUT_MS));
        assert_eq!(
            parse(&["--retries", "0", "--timeout-ms", "1"])
                .unwrap()
                .retries,
            0
        );
        for (args, named) in [
            (&["--retries", "11"][..], "--retries"),
            (&["--retries", "4294967295"], "--retries"),
            (&["--timeout-ms", "1001"], "--timeout-ms"),
            (&["--timeout-ms", "0"], "--timeout-ms"),
            (&["--baud", "0"], "--baud"),
            (&["--baud", "115201"], "--baud"),
        ] {
            let err = parse(args).unwrap_err();
            assert_eq!(err.kind(), clap::error::ErrorKind::ValueValidation, "{err}");
            let line = err
                .to_string()
                .lines()
                .next()
                .unwrap_or_default()
                .to_owned();
            assert!(line.starts_with("error: invalid value"), "{line}");
            assert!(line.contains(named), "{line}");
        }
        for baud in BAUD_RATES {
            assert_eq!(parse(&["--baud", &baud.to_string()]).unwrap().baud, baud);
        }
    }

    #[test]
    fn duty_arms_a_300_ms_serial_timeout_unless_told_otherwise() {
        let duty = |args: &[&str]| -> Result<u64, clap::Error> {
            let cli = Cli::try_parse_from(
                [&["roboclaw", "--port", "P", "duty", "m1", "5000"], args].concat(),
            )?;
            match cli.command {
                Cmd::Duty {
                    serial_timeout_ms, ..
                } => Ok(serial_timeout_ms),
                other => panic!("{other:?}"),
            }
        };
        assert_eq!(duty(&[]).unwrap(), 300);
        for ms in [0u64, 100, 1_000, 25_500] {
            assert_eq!(duty(&["--serial-timeout-ms", &ms.to_string()]).unwrap(), ms);
        }
        for bad in ["50", "150", "25600", "-1", "x"] {
            let arg = format!("--serial-timeout-ms={bad}");
            let err = duty(&[&arg]).unwrap_err();
            assert_eq!(err.kind(), clap::error::ErrorKind::ValueValidation, "{err}");
            assert!(
                err.to_string().contains("--serial-timeout-ms"),
                "{bad}: {err}"
            );
        }
    }
}
