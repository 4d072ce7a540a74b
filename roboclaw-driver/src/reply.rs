//! Typed replies to read commands, and their data layout (the CRC is added by the framing).

use crate::command::{Command, ReplyLen, MAX_VERSION_LEN};
use crate::error::CodecError;
use crate::request::VelocityPid;
use crate::status::{EncoderStatus, Status};
use crate::wire::Reader;

/// Line feed that ends the version text before its NUL.
const LF: u8 = b'\n';
/// NUL that ends the version reply.
const NUL: u8 = 0;
/// Direction bit of a speed reply's status byte.
const SPEED_BACKWARDS: u8 = 0x01;

/// The data a controller returns for a read command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reply {
    /// Cmd 15: serial watchdog, units of 100 ms.
    SerialTimeout(u8),
    /// Cmd 16/17: encoder count and status.
    Encoder {
        /// Count (u32 on the wire, two's complement).
        count: i32,
        /// Underflow, direction and overflow bits.
        status: EncoderStatus,
    },
    /// Cmd 18/19/30/31: speed in counts/s and direction.
    Speed {
        /// Counts per second, signed.
        speed: i32,
        /// Direction byte 1 (backwards) rather than 0; the reserved bits are not kept.
        backwards: bool,
    },
    /// Cmd 21: firmware version text, without the trailing LF and NUL.
    Version(String),
    /// Cmd 24/25: battery voltage in 0.1 V.
    Voltage(u16),
    /// Cmd 47: buffer lengths (0x80 = empty and idle).
    Buffers {
        /// M1 queue.
        m1: u8,
        /// M2 queue.
        m2: u8,
    },
    /// Cmd 48: duty the motors are driven with, +-32767.
    Pwms {
        /// M1 duty.
        m1: i16,
        /// M2 duty.
        m2: i16,
    },
    /// Cmd 49: motor currents in 10 mA.
    Currents {
        /// M1 current.
        m1: i16,
        /// M2 current.
        m2: i16,
    },
    /// Cmd 55/56: velocity PID (wire order P, I, D, QPPS).
    VelocityPid(VelocityPid),
    /// Cmd 59: main battery limits in 0.1 V and the auto offset.
    MainBatteryLimits {
        /// Minimum, 0.1 V.
        min: u16,
        /// Maximum, 0.1 V.
        max: u16,
        /// Auto offset byte.
        auto_offset: u8,
    },
    /// Cmd 60: logic battery limits in 0.1 V.
    LogicBatteryLimits {
        /// Minimum, 0.1 V.
        min: u16,
        /// Maximum, 0.1 V.
        max: u16,
    },
    /// Cmd 78: both encoder counts.
    Encoders {
        /// M1 count.
        m1: i32,
        /// M2 count.
        m2: i32,
    },
    /// Cmd 79/108: both speeds in counts/s.
    Speeds {
        /// M1 speed.
        m1: i32,
        /// M2 speed.
        m2: i32,
    },
    /// Cmd 82/83: temperature in 0.1 degC.
    Temperature(u16),
    /// Cmd 90: status and warning flags.
    Status(Status),
    /// Cmd 135/136: current limits in 10 mA.
    MaxCurrent {
        /// Maximum current.
        max: u32,
        /// Minimum current.
        min: u32,
    },
}

impl Reply {
    /// A short name of the variant, for error messages.
    pub fn name(&self) -> &'static str {
        match self {
            Reply::SerialTimeout(_) => "SerialTimeout",
            Reply::Encoder { .. } => "Encoder",
            Reply::Speed { .. } => "Speed",
            Reply::Version(_) => "Version",
            Reply::Voltage(_) => "Voltage",
            Reply::Buffers { .. } => "Buffers",
            Reply::Pwms { .. } => "Pwms",
            Reply::Currents { .. } => "Currents",
            Reply::VelocityPid(_) => "VelocityPid",
            Reply::MainBatteryLimits { .. } => "MainBatteryLimits",
            Reply::LogicBatteryLimits { .. } => "LogicBatteryLimits",
            Reply::Encoders { .. } => "Encoders",
            Reply::Speeds { .. } => "Speeds",
            Reply::Temperature(_) => "Temperature",
            Reply::Status(_) => "Status",
            Reply::MaxCurrent { .. } => "MaxCurrent",
        }
    }

    /// Whether this reply is the right shape to answer `command`.
    pub fn answers(&self, command: Command) -> bool {
        use Command as C;
        matches!(
            (command, self),
            (C::ReadSerialTimeout, Reply::SerialTimeout(_))
                | (C::ReadEncoderM1 | C::ReadEncoderM2, Reply::Encoder { .. })
                | (
                    C::ReadSpeedM1 | C::ReadSpeedM2 | C::ReadRawSpeedM1 | C::ReadRawSpeedM2,
                    Reply::Speed { .. }
                )
                | (C::ReadVersion, Reply::Version(_))
                | (C::ReadMainBattery | C::ReadLogicBattery, Reply::Voltage(_))
                | (C::ReadBuffers, Reply::Buffers { .. })
                | (C::ReadPwms, Reply::Pwms { .. })
                | (C::ReadCurrents, Reply::Currents { .. })
                | (
                    C::ReadVelocityPidM1 | C::ReadVelocityPidM2,
                    Reply::VelocityPid(_)
                )
                | (C::ReadMainBatteryLimits, Reply::MainBatteryLimits { .. })
                | (C::ReadLogicBatteryLimits, Reply::LogicBatteryLimits { .. })
                | (C::ReadEncoders, Reply::Encoders { .. })
                | (
                    C::ReadInstantSpeeds | C::ReadAverageSpeeds,
                    Reply::Speeds { .. }
                )
                | (
                    C::ReadTemperature1 | C::ReadTemperature2,
                    Reply::Temperature(_)
                )
                | (C::ReadStatus, Reply::Status(_))
                | (
                    C::ReadMaxCurrentM1 | C::ReadMaxCurrentM2,
                    Reply::MaxCurrent { .. }
                )
        )
    }

    /// Appends the data bytes (the CRC is added by the framing). Fails for a version text that
    /// does not fit 48 bytes with its LF and NUL, or contains an LF or NUL itself.
    pub fn encode_data(&self, out: &mut Vec<u8>) -> Result<(), CodecError> {
        let mut put = |bytes: &[u8]| out.extend_from_slice(bytes);
        match self {
            Reply::SerialTimeout(v) => put(&[*v]),
            Reply::Encoder { count, status } => {
                put(&count.to_be_bytes());
                put(&[status.bits()]);
            }
            Reply::Speed { speed, backwards } => {
                put(&speed.to_be_bytes());
                put(&[u8::from(*backwards)]);
            }
            Reply::Version(text) => {
                let bytes = text.as_bytes();
                if bytes.len() + 2 > MAX_VERSION_LEN {
                    return Err(CodecError::BadVersion("longer than 48 bytes"));
                }
                if bytes.iter().any(|&b| b == LF || b == NUL) {
                    return Err(CodecError::BadVersion("LF or NUL inside the text"));
                }
                put(bytes);
                put(&[LF, NUL]);
            }
            Reply::Voltage(v) | Reply::Temperature(v) => put(&v.to_be_bytes()),
            Reply::Buffers { m1, m2 } => put(&[*m1, *m2]),
            Reply::Pwms { m1, m2 } | Reply::Currents { m1, m2 } => {
                put(&m1.to_be_bytes());
                put(&m2.to_be_bytes());
            }
            Reply::VelocityPid(pid) => {
                for v in [pid.p, pid.i, pid.d, pid.qpps] {
                    put(&v.to_be_bytes());
                }
            }
            Reply::MainBatteryLimits {
                min,
                max,
                auto_offset,
            } => {
                put(&min.to_be_bytes());
                put(&max.to_be_bytes());
                put(&[*auto_offset]);
            }
            Reply::LogicBatteryLimits { min, max } => {
                put(&min.to_be_bytes());
                put(&max.to_be_bytes());
            }
            Reply::Encoders { m1, m2 } | Reply::Speeds { m1, m2 } => {
                put(&m1.to_be_bytes());
                put(&m2.to_be_bytes());
            }
            Reply::Status(s) => put(&s.bits().to_be_bytes()),
            Reply::MaxCurrent { max, min } => {
                put(&max.to_be_bytes());
                put(&min.to_be_bytes());
            }
        }
        Ok(())
    }

    /// Decodes the data bytes of a reply to `command` (CRC already checked and removed).
    pub fn parse(command: Command, data: &[u8]) -> Result<Reply, CodecError> {
        match command.spec().reply {
            ReplyLen::Ack => {
                return Err(CodecError::Mismatch {
                    command,
                    reply: "data",
                })
            }
            ReplyLen::VersionText => return parse_version(data),
            ReplyLen::Fixed(n) if n != data.len() => {
                return Err(CodecError::Length {
                    command,
                    expected: n,
                    got: data.len(),
                })
            }
            ReplyLen::Fixed(_) => {}
        }
        let mut r = Reader::new(data);
        use Command as C;
        let reply = match command {
            C::ReadSerialTimeout => Reply::SerialTimeout(r.u8()),
            C::ReadEncoderM1 | C::ReadEncoderM2 => Reply::Encoder {
                count: r.i32(),
                status: EncoderStatus::from_bits_retain(r.u8()),
            },
            C::ReadSpeedM1 | C::ReadSpeedM2 | C::ReadRawSpeedM1 | C::ReadRawSpeedM2 => {
                Reply::Speed {
                    speed: r.i32(),
                    backwards: r.u8() & SPEED_BACKWARDS != 0,
                }
            }
            C::ReadMainBattery | C::ReadLogicBattery => Reply::Voltage(r.u16()),
            C::ReadBuffers => Reply::Buffers {
                m1: r.u8(),
                m2: r.u8(),
            },
            C::ReadPwms => Reply::Pwms {
                m1: r.i16(),
                m2: r.i16(),
            },
            C::ReadCurrents => Reply::Currents {
                m1: r.i16(),
                m2: r.i16(),
            },
            C::ReadVelocityPidM1 | C::ReadVelocityPidM2 => Reply::VelocityPid(VelocityPid {
                p: r.u32(),
                i: r.u32(),
                d: r.u32(),
                qpps: r.u32(),
            }),
            C::ReadMainBatteryLimits => Reply::MainBatteryLimits {
                min: r.u16(),
                max: r.u16(),
                auto_offset: r.u8(),
            },
            C::ReadLogicBatteryLimits => Reply::LogicBatteryLimits {
                min: r.u16(),
                max: r.u16(),
            },
            C::ReadEncoders => Reply::Encoders {
                m1: r.i32(),
                m2: r.i32(),
            },
            C::ReadInstantSpeeds | C::ReadAverageSpeeds => Reply::Speeds {
                m1: r.i32(),
                m2: r.i32(),
            },
            C::ReadTemperature1 | C::ReadTemperature2 => Reply::Temperature(r.u16()),
            C::ReadStatus => Reply::Status(Status::from_bits_retain(r.u32())),
            C::ReadMaxCurrentM1 | C::ReadMaxCurrentM2 => Reply::MaxCurrent {
                max: r.u32(),
                min: r.u32(),
            },
            other => {
                return Err(CodecError::Mismatch {
                    command: other,
                    reply: "fixed-length data",
                })
            }
        };
        debug_assert_eq!(
            r.remaining(),
            0,
            "table length and layout of {command} disagree"
        );
        Ok(reply)
    }
}

/// Version data: text, LF, NUL; at most 48 bytes.
fn parse_version(data: &[u8]) -> Result<Reply, CodecError> {
    if data.len() > MAX_VERSION_LEN {
        return Err(CodecError::BadVersion("longer than 48 bytes"));
    }
    let Some((&NUL, before_nul)) = data.split_last() else {
        return Err(CodecError::BadVersion("not NUL terminated"));
    };
    let Some((&LF, text)) = before_nul.split_last() else {
        return Err(CodecError::BadVersion("no LF before the NUL"));
    };
    if text.iter().any(|&b| b == NUL || b == LF) {
        return Err(CodecError::BadVersion("LF or NUL inside the text"));
    }
    let text = core::str::from_utf8(text).map_err(|_| CodecError::BadVersion("not text"))?;
    Ok(Reply::Version(text.to_owned()))
}

/// What a controller answers to a request.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Response {
    /// The single 0xFF that accepts a write.
    Ack,
    /// The data of a read (sent with a CRC over the sent addr, cmd and the data).
    Data(Reply),
}
