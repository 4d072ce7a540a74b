//! Typed requests: one variant per supported command, with its fields, and their wire layout.

use crate::command::{Access, Command, CommandSpec, NVM_KEY};
use crate::crc::crc16;
use crate::error::CodecError;
use crate::wire::Reader;

/// Velocity PID constants. P, I and D are fixed point with 16 fraction bits (1.0 = 0x10000).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct VelocityPid {
    /// Proportional gain, x65536.
    pub p: u32,
    /// Integral gain, x65536.
    pub i: u32,
    /// Derivative gain, x65536.
    pub d: u32,
    /// Encoder counts per second at full speed.
    pub qpps: u32,
}

/// What a buffered motion command does with the commands queued before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum BufferMode {
    /// Add to the queue; run after the current command.
    Queue = 0,
    /// Stop the current command, empty the queue, run this now.
    Immediate = 1,
}

impl TryFrom<u8> for BufferMode {
    type Error = CodecError;
    fn try_from(byte: u8) -> Result<Self, CodecError> {
        match byte {
            0 => Ok(BufferMode::Queue),
            1 => Ok(BufferMode::Immediate),
            other => Err(CodecError::OutOfRange {
                field: "buffer",
                value: other.into(),
            }),
        }
    }
}

/// Largest duty magnitude: +-32767 is +-100 % of the supply.
pub const MAX_DUTY: i16 = 32767;

/// One request from host to controller, with its typed fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// Cmd 0: drive M1 forward, 0..127.
    ForwardM1(u8),
    /// Cmd 1: drive M1 backwards, 0..127.
    BackwardM1(u8),
    /// Cmd 2: legacy minimum main battery, (V-6)*5.
    SetMinMainBatteryLegacy(u8),
    /// Cmd 3: legacy maximum main battery, V*5.12.
    SetMaxMainBatteryLegacy(u8),
    /// Cmd 4: drive M2 forward, 0..127.
    ForwardM2(u8),
    /// Cmd 5: drive M2 backwards, 0..127.
    BackwardM2(u8),
    /// Cmd 6: drive M1 7-bit (64 = stop).
    DriveM1SevenBit(u8),
    /// Cmd 7: drive M2 7-bit (64 = stop).
    DriveM2SevenBit(u8),
    /// Cmd 8: mixed forward.
    MixedForward(u8),
    /// Cmd 9: mixed backwards.
    MixedBackward(u8),
    /// Cmd 10: mixed turn right.
    MixedTurnRight(u8),
    /// Cmd 11: mixed turn left.
    MixedTurnLeft(u8),
    /// Cmd 12: mixed drive 7-bit.
    MixedDriveSevenBit(u8),
    /// Cmd 13: mixed turn 7-bit.
    MixedTurnSevenBit(u8),
    /// Cmd 14: serial watchdog in units of 100 ms.
    SetSerialTimeout {
        /// Watchdog, units of 100 ms.
        /// Watchdog, units of 100 ms.
        tenths: u8,
    },
    /// Cmd 15.
    ReadSerialTimeout,
    /// Cmd 16.
    ReadEncoderM1,
    /// Cmd 17.
    ReadEncoderM2,
    /// Cmd 18.
    ReadSpeedM1,
    /// Cmd 19.
    ReadSpeedM2,
    /// Cmd 20.
    ResetEncoders,
    /// Cmd 21.
    ReadVersion,
    /// Cmd 22: encoder count (i32 on the API, u32 on the wire).
    SetEncoderM1(i32),
    /// Cmd 23.
    SetEncoderM2(i32),
    /// Cmd 24.
    ReadMainBattery,
    /// Cmd 25.
    ReadLogicBattery,
    /// Cmd 26.
    SetMinLogicBatteryLegacy(u8),
    /// Cmd 27.
    SetMaxLogicBatteryLegacy(u8),
    /// Cmd 28.
    SetVelocityPidM1(VelocityPid),
    /// Cmd 29.
    SetVelocityPidM2(VelocityPid),
    /// Cmd 30.
    ReadRawSpeedM1,
    /// Cmd 31.
    ReadRawSpeedM2,
    /// Cmd 32: duty +-32767.
    DutyM1(i16),
    /// Cmd 33: duty +-32767.
    DutyM2(i16),
    /// Cmd 34: duties +-32767.
    DutyM1M2 {
        /// M1 value.
        /// M1 value.
        m1: i16,
        /// M2 value.
        /// M2 value.
        m2: i16,
    },
    /// Cmd 35: counts/s.
    SpeedM1(i32),
    /// Cmd 36: counts/s.
    SpeedM2(i32),
    /// Cmd 37: counts/s.
    SpeedM1M2 {
        /// M1 value.
        /// M1 value.
        m1: i32,
        /// M2 value.
        /// M2 value.
        m2: i32,
    },
    /// Cmd 38.
    SpeedAccelM1 {
        /// Acceleration, counts/s^2.
        /// Acceleration, counts/s^2.
        accel: u32,
        /// Speed, counts/s.
        /// Speed, counts/s.
        speed: i32,
    },
    /// Cmd 39.
    SpeedAccelM2 {
        /// Acceleration, counts/s^2.
        /// Acceleration, counts/s^2.
        accel: u32,
        /// Speed, counts/s.
        /// Speed, counts/s.
        speed: i32,
    },
    /// Cmd 40.
    SpeedAccelM1M2 {
        /// Acceleration, counts/s^2.
        /// Acceleration, counts/s^2.
        accel: u32,
        /// M1 value.
        /// M1 value.
        m1: i32,
        /// M2 value.
        /// M2 value.
        m2: i32,
    },
    /// Cmd 41.
    SpeedDistanceM1 {
        /// Speed, counts/s.
        speed: i32,
        /// Distance, counts.
        distance: u32,
        /// What happens to queued commands.
        buffer: BufferMode,
    },
    /// Cmd 42.
    SpeedDistanceM2 {
        /// Speed, counts/s.
        speed: i32,
        /// Distance, counts.
        distance: u32,
        /// What happens to queued commands.
        buffer: BufferMode,
    },
    /// Cmd 43.
    SpeedDistanceM1M2 {
        /// M1 speed, counts/s.
        m1_speed: i32,
        /// M1 distance, counts.
        m1_distance: u32,
        /// M2 speed, counts/s.
        m2_speed: i32,
        /// M2 distance, counts.
        m2_distance: u32,
        /// What happens to queued commands.
        buffer: BufferMode,
    },
    /// Cmd 44.
    SpeedAccelDistanceM1 {
        /// Acceleration, counts/s^2.
        accel: u32,
        /// Speed, counts/s.
        speed: i32,
        /// Distance, counts.
        distance: u32,
        /// What happens to queued commands.
        buffer: BufferMode,
    },
    /// Cmd 45.
    SpeedAccelDistanceM2 {
        /// Acceleration, counts/s^2.
        accel: u32,
        /// Speed, counts/s.
        speed: i32,
        /// Distance, counts.
        distance: u32,
        /// What happens to queued commands.
        buffer: BufferMode,
    },
    /// Cmd 46.
    SpeedAccelDistanceM1M2 {
        /// Acceleration, counts/s^2.
        accel: u32,
        /// M1 speed, counts/s.
        m1_speed: i32,
        /// M1 distance, counts.
        m1_distance: u32,
        /// M2 speed, counts/s.
        m2_speed: i32,
        /// M2 distance, counts.
        m2_distance: u32,
        /// What happens to queued commands.
        buffer: BufferMode,
    },
    /// Cmd 47.
    ReadBuffers,
    /// Cmd 48.
    ReadPwms,
    /// Cmd 49.
    ReadCurrents,
    /// Cmd 52: duty comes before accel on the wire.
    DutyAccelM1 {
        /// Duty, +-32767.
        /// Duty, +-32767.
        duty: i16,
        /// Acceleration, counts/s^2.
        /// Acceleration, counts/s^2.
        accel: u32,
    },
    /// Cmd 53.
    DutyAccelM2 {
        /// Duty, +-32767.
        /// Duty, +-32767.
        duty: i16,
        /// Acceleration, counts/s^2.
        /// Acceleration, counts/s^2.
        accel: u32,
    },
    /// Cmd 54.
    DutyAccelM1M2 {
        /// M1 duty, +-32767.
        m1_duty: i16,
        /// M1 acceleration, counts/s^2.
        m1_accel: u32,
        /// M2 duty, +-32767.
        m2_duty: i16,
        /// M2 acceleration, counts/s^2.
        m2_accel: u32,
    },
    /// Cmd 55.
    ReadVelocityPidM1,
    /// Cmd 56.
    ReadVelocityPidM2,
    /// Cmd 57: limits in 0.1 V; `auto_offset` only on newer firmware (5-byte form).
    SetMainBatteryLimits {
        /// Lower limit (0.1 V for voltages, 10 mA for currents).
        min: u16,
        /// Upper limit (0.1 V for voltages, 10 mA for currents).
        max: u16,
        /// Auto offset byte of the 5-byte layout.
        auto_offset: Option<u8>,
    },
    /// Cmd 58: limits in 0.1 V.
    SetLogicBatteryLimits {
        /// Lower limit (0.1 V for voltages, 10 mA for currents).
        /// Lower limit (0.1 V for voltages, 10 mA for currents).
        min: u16,
        /// Upper limit (0.1 V for voltages, 10 mA for currents).
        /// Upper limit (0.1 V for voltages, 10 mA for currents).
        max: u16,
    },
    /// Cmd 59.
    ReadMainBatteryLimits,
    /// Cmd 60.
    ReadLogicBatteryLimits,
    /// Cmd 65.
    SpeedAccelDeccelPositionM1 {
        /// Acceleration, counts/s^2.
        accel: u32,
        /// Speed, counts/s.
        speed: u32,
        /// Deceleration, counts/s^2.
        deccel: u32,
        /// Target position, counts.
        position: i32,
        /// What happens to queued commands.
        buffer: BufferMode,
    },
    /// Cmd 66.
    SpeedAccelDeccelPositionM2 {
        /// Acceleration, counts/s^2.
        accel: u32,
        /// Speed, counts/s.
        speed: u32,
        /// Deceleration, counts/s^2.
        deccel: u32,
        /// Target position, counts.
        position: i32,
        /// What happens to queued commands.
        buffer: BufferMode,
    },
    /// Cmd 78.
    ReadEncoders,
    /// Cmd 79.
    ReadInstantSpeeds,
    /// Cmd 82.
    ReadTemperature1,
    /// Cmd 83.
    ReadTemperature2,
    /// Cmd 90.
    ReadStatus,
    /// Cmd 94: always sent with [`NVM_KEY`].
    WriteSettings,
    /// Cmd 108.
    ReadAverageSpeeds,
    /// Cmd 133: currents in 10 mA.
    SetMaxCurrentM1 {
        /// Upper limit (0.1 V for voltages, 10 mA for currents).
        /// Upper limit (0.1 V for voltages, 10 mA for currents).
        max: u32,
        /// Lower limit (0.1 V for voltages, 10 mA for currents).
        /// Lower limit (0.1 V for voltages, 10 mA for currents).
        min: u32,
    },
    /// Cmd 134: currents in 10 mA.
    SetMaxCurrentM2 {
        /// Upper limit (0.1 V for voltages, 10 mA for currents).
        /// Upper limit (0.1 V for voltages, 10 mA for currents).
        max: u32,
        /// Lower limit (0.1 V for voltages, 10 mA for currents).
        /// Lower limit (0.1 V for voltages, 10 mA for currents).
        min: u32,
    },
    /// Cmd 135.
    ReadMaxCurrentM1,
    /// Cmd 136.
    ReadMaxCurrentM2,
}

/// Longest request frame of the table (46: 2 + 21 data + 2 CRC).
pub const MAX_REQUEST_LEN: usize = 25;

/// Saturates a duty to the +-32767 the controller accepts.
pub fn clamp_duty(duty: i32) -> i16 {
    // After the clamp the value fits i16, so the cast is exact.
    duty.clamp(-i32::from(MAX_DUTY), i32::from(MAX_DUTY)) as i16
}

fn check_duty(value: i16) -> Result<(), CodecError> {
    if value < -MAX_DUTY {
        return Err(CodecError::OutOfRange {
            field: "duty",
            value: value.into(),
        });
    }
    Ok(())
}

impl Request {
    /// The command this request is sent as.
    pub fn command(&self) -> Command {
        use Request as R;
        match self {
            R::ForwardM1(_) => Command::ForwardM1,
            R::BackwardM1(_) => Command::BackwardM1,
            R::SetMinMainBatteryLegacy(_) => Command::SetMinMainBatteryLegacy,
            R::SetMaxMainBatteryLegacy(_) => Command::SetMaxMainBatteryLegacy,
            R::ForwardM2(_) => Command::ForwardM2,
            R::BackwardM2(_) => Command::BackwardM2,
            R::DriveM1SevenBit(_) => Command::DriveM1SevenBit,
            R::DriveM2SevenBit(_) => Command::DriveM2SevenBit,
            R::MixedForward(_) => Command::MixedForward,
            R::MixedBackward(_) => Command::MixedBackward,
            R::MixedTurnRight(_) => Command::MixedTurnRight,
            R::MixedTurnLeft(_) => Command::MixedTurnLeft,
            R::MixedDriveSevenBit(_) => Command::MixedDriveSevenBit,
            R::MixedTurnSevenBit(_) => Command::MixedTurnSevenBit,
            R::SetSerialTimeout { .. } => Command::SetSerialTimeout,
            R::ReadSerialTimeout => Command::ReadSerialTimeout,
            R::ReadEncoderM1 => Command::ReadEncoderM1,
            R::ReadEncoderM2 => Command::ReadEncoderM2,
            R::ReadSpeedM1 => Command::ReadSpeedM1,
            R::ReadSpeedM2 => Command::ReadSpeedM2,
            R::ResetEncoders => Command::ResetEncoders,
            R::ReadVersion => Command::ReadVersion,
            R::SetEncoderM1(_) => Command::SetEncoderM1,
            R::SetEncoderM2(_) => Command::SetEncoderM2,
            R::ReadMainBattery => Command::ReadMainBattery,
            R::ReadLogicBattery => Command::ReadLogicBattery,
            R::SetMinLogicBatteryLegacy(_) => Command::SetMinLogicBatteryLegacy,
            R::SetMaxLogicBatteryLegacy(_) => Command::SetMaxLogicBatteryLegacy,
            R::SetVelocityPidM1(_) => Command::SetVelocityPidM1,
            R::SetVelocityPidM2(_) => Command::SetVelocityPidM2,
            R::ReadRawSpeedM1 => Command::ReadRawSpeedM1,
            R::ReadRawSpeedM2 => Command::ReadRawSpeedM2,
            R::DutyM1(_) => Command::DutyM1,
            R::DutyM2(_) => Command::DutyM2,
            R::DutyM1M2 { .. } => Command::DutyM1M2,
            R::SpeedM1(_) => Command::SpeedM1,
            R::SpeedM2(_) => Command::SpeedM2,
            R::SpeedM1M2 { .. } => Command::SpeedM1M2,
            R::SpeedAccelM1 { .. } => Command::SpeedAccelM1,
            R::SpeedAccelM2 { .. } => Command::SpeedAccelM2,
            R::SpeedAccelM1M2 { .. } => Command::SpeedAccelM1M2,
            R::SpeedDistanceM1 { .. } => Command::SpeedDistanceM1,
            R::SpeedDistanceM2 { .. } => Command::SpeedDistanceM2,
            R::SpeedDistanceM1M2 { .. } => Command::SpeedDistanceM1M2,
            R::SpeedAccelDistanceM1 { .. } => Command::SpeedAccelDistanceM1,
            R::SpeedAccelDistanceM2 { .. } => Command::SpeedAccelDistanceM2,
            R::SpeedAccelDistanceM1M2 { .. } => Command::SpeedAccelDistanceM1M2,
            R::ReadBuffers => Command::ReadBuffers,
            R::ReadPwms => Command::ReadPwms,
            R::ReadCurrents => Command::ReadCurrents,
            R::DutyAccelM1 { .. } => Command::DutyAccelM1,
            R::DutyAccelM2 { .. } => Command::DutyAccelM2,
            R::DutyAccelM1M2 { .. } => Command::DutyAccelM1M2,
            R::ReadVelocityPidM1 => Command::ReadVelocityPidM1,
            R::ReadVelocityPidM2 => Command::ReadVelocityPidM2,
            R::SetMainBatteryLimits { .. } => Command::SetMainBatteryLimits,
            R::SetLogicBatteryLimits { .. } => Command::SetLogicBatteryLimits,
            R::ReadMainBatteryLimits => Command::ReadMainBatteryLimits,
            R::ReadLogicBatteryLimits => Command::ReadLogicBatteryLimits,
            R::SpeedAccelDeccelPositionM1 { .. } => Command::SpeedAccelDeccelPositionM1,
            R::SpeedAccelDeccelPositionM2 { .. } => Command::SpeedAccelDeccelPositionM2,
            R::ReadEncoders => Command::ReadEncoders,
            R::ReadInstantSpeeds => Command::ReadInstantSpeeds,
            R::ReadTemperature1 => Command::ReadTemperature1,
            R::ReadTemperature2 => Command::ReadTemperature2,
            R::ReadStatus => Command::ReadStatus,
            R::WriteSettings => Command::WriteSettings,
            R::ReadAverageSpeeds => Command::ReadAverageSpeeds,
            R::SetMaxCurrentM1 { .. } => Command::SetMaxCurrentM1,
            R::SetMaxCurrentM2 { .. } => Command::SetMaxCurrentM2,
            R::ReadMaxCurrentM1 => Command::ReadMaxCurrentM1,
            R::ReadMaxCurrentM2 => Command::ReadMaxCurrentM2,
        }
    }

    /// This request's row of the command table.
    pub fn spec(&self) -> CommandSpec {
        self.command().spec()
    }

    /// Checks the fields the wire type can hold but the controller does not accept
    /// (a duty of -32768).
    pub fn validate(&self) -> Result<(), CodecError> {
        use Request as R;
        match *self {
            R::DutyM1(d) | R::DutyM2(d) => check_duty(d),
            R::DutyAccelM1 { duty, .. } | R::DutyAccelM2 { duty, .. } => check_duty(duty),
            R::DutyM1M2 { m1, m2 } => check_duty(m1).and(check_duty(m2)),
            R::DutyAccelM1M2 {
                m1_duty, m2_duty, ..
            } => check_duty(m1_duty).and(check_duty(m2_duty)),
            _ => Ok(()),
        }
    }

    /// Appends the data bytes (after addr and cmd, before any CRC).
    pub fn encode_data(&self, out: &mut Vec<u8>) {
        use Request as R;
        let mut put = |bytes: &[u8]| out.extend_from_slice(bytes);
        match *self {
            R::ForwardM1(v)
            | R::BackwardM1(v)
            | R::SetMinMainBatteryLegacy(v)
            | R::SetMaxMainBatteryLegacy(v)
            | R::ForwardM2(v)
            | R::BackwardM2(v)
            | R::DriveM1SevenBit(v)
            | R::DriveM2SevenBit(v)
            | R::MixedForward(v)
            | R::MixedBackward(v)
            | R::MixedTurnRight(v)
            | R::MixedTurnLeft(v)
            | R::MixedDriveSevenBit(v)
            | R::MixedTurnSevenBit(v)
            | R::SetMinLogicBatteryLegacy(v)
            | R::SetMaxLogicBatteryLegacy(v)
            | R::SetSerialTimeout { tenths: v } => put(&[v]),
            R::SetEncoderM1(v) | R::SetEncoderM2(v) | R::SpeedM1(v) | R::SpeedM2(v) => {
                put(&v.to_be_bytes())
            }
            R::SetVelocityPidM1(pid) | R::SetVelocityPidM2(pid) => {
                // The set command's field order is D, P, I, QPPS (the read order differs).
                for v in [pid.d, pid.p, pid.i, pid.qpps] {
                    put(&v.to_be_bytes());
                }
            }
            R::DutyM1(d) | R::DutyM2(d) => put(&d.to_be_bytes()),
            R::DutyM1M2 { m1, m2 } => {
                put(&m1.to_be_bytes());
                put(&m2.to_be_bytes());
            }
            R::SpeedM1M2 { m1, m2 } => {
                put(&m1.to_be_bytes());
                put(&m2.to_be_bytes());
            }
            R::SpeedAccelM1 { accel, speed } | R::SpeedAccelM2 { accel, speed } => {
                put(&accel.to_be_bytes());
                put(&speed.to_be_bytes());
            }
            R::SpeedAccelM1M2 { accel, m1, m2 } => {
                put(&accel.to_be_bytes());
                put(&m1.to_be_bytes());
                put(&m2.to_be_bytes());
            }
            R::SpeedDistanceM1 {
                speed,
                distance,
                buffer,
            }
            | R::SpeedDistanceM2 {
                speed,
                distance,
                buffer,
            } => {
                put(&speed.to_be_bytes());
                put(&distance.to_be_bytes());
                put(&[buffer as u8]);
            }
            R::SpeedDistanceM1M2 {
                m1_speed,
                m1_distance,
                m2_speed,
                m2_distance,
                buffer,
            } => {
                put(&m1_speed.to_be_bytes());
                put(&m1_distance.to_be_bytes());
                put(&m2_speed.to_be_bytes());
                put(&m2_distance.to_be_bytes());
                put(&[buffer as u8]);
            }
            R::SpeedAccelDistanceM1 {
                accel,
                speed,
                distance,
                buffer,
            }
            | R::SpeedAccelDistanceM2 {
                accel,
                speed,
                distance,
                buffer,
            } => {
                put(&accel.to_be_bytes());
                put(&speed.to_be_bytes());
                put(&distance.to_be_bytes());
                put(&[buffer as u8]);
            }
            R::SpeedAccelDistanceM1M2 {
                accel,
                m1_speed,
                m1_distance,
                m2_speed,
                m2_distance,
                buffer,
            } => {
                put(&accel.to_be_bytes());
                put(&m1_speed.to_be_bytes());
                put(&m1_distance.to_be_bytes());
                put(&m2_speed.to_be_bytes());
                put(&m2_distance.to_be_bytes());
                put(&[buffer as u8]);
            }
            R::DutyAccelM1 { duty, accel } | R::DutyAccelM2 { duty, accel } => {
                put(&duty.to_be_bytes());
                put(&accel.to_be_bytes());
            }
            R::DutyAccelM1M2 {
                m1_duty,
                m1_accel,
                m2_duty,
                m2_accel,
            } => {
                put(&m1_duty.to_be_bytes());
                put(&m1_accel.to_be_bytes());
                put(&m2_duty.to_be_bytes());
                put(&m2_accel.to_be_bytes());
            }
            R::SetMainBatteryLimits {
                min,
                max,
                auto_offset,
            } => {
                put(&min.to_be_bytes());
                put(&max.to_be_bytes());
                if let Some(a) = auto_offset {
                    put(&[a]);
                }
            }
            R::SetLogicBatteryLimits { min, max } => {
                put(&min.to_be_bytes());
                put(&max.to_be_bytes());
            }
            R::SpeedAccelDeccelPositionM1 {
                accel,
                speed,
                deccel,
                position,
                buffer,
            }
            | R::SpeedAccelDeccelPositionM2 {
                accel,
                speed,
                deccel,
                position,
                buffer,
            } => {
                put(&accel.to_be_bytes());
                put(&speed.to_be_bytes());
                put(&deccel.to_be_bytes());
                put(&position.to_be_bytes());
                put(&[buffer as u8]);
            }
            R::WriteSettings => put(&NVM_KEY.to_be_bytes()),
            R::SetMaxCurrentM1 { max, min } | R::SetMaxCurrentM2 { max, min } => {
                put(&max.to_be_bytes());
                put(&min.to_be_bytes());
            }
            R::ReadSerialTimeout
            | R::ReadEncoderM1
            | R::ReadEncoderM2
            | R::ReadSpeedM1
            | R::ReadSpeedM2
            | R::ResetEncoders
            | R::ReadVersion
            | R::ReadMainBattery
            | R::ReadLogicBattery
            | R::ReadRawSpeedM1
            | R::ReadRawSpeedM2
            | R::ReadBuffers
            | R::ReadPwms
            | R::ReadCurrents
            | R::ReadVelocityPidM1
            | R::ReadVelocityPidM2
            | R::ReadMainBatteryLimits
            | R::ReadLogicBatteryLimits
            | R::ReadEncoders
            | R::ReadInstantSpeeds
            | R::ReadTemperature1
            | R::ReadTemperature2
            | R::ReadStatus
            | R::ReadAverageSpeeds
            | R::ReadMaxCurrentM1
            | R::ReadMaxCurrentM2 => {}
        }
    }

    /// Appends the whole frame for `address`: `addr cmd data`, plus the CRC for a write.
    pub fn encode(&self, address: u8, out: &mut Vec<u8>) {
        let start = out.len();
        out.push(address);
        out.push(self.command().number());
        self.encode_data(out);
        if self.command().is_write() {
            let crc = crc16(&out[start..]);
            out.extend_from_slice(&crc.to_be_bytes());
        }
    }

    /// The whole frame for `address`, in a new buffer.
    pub fn to_frame(&self, address: u8) -> Vec<u8> {
        let mut out = Vec::with_capacity(MAX_REQUEST_LEN);
        self.encode(address, &mut out);
        out
    }

    /// Decodes the data bytes of `command` (the device side, after framing and CRC).
    pub fn decode(command: Command, data: &[u8]) -> Result<Request, CodecError> {
        let spec = command.spec();
        if !spec.request_data.contains(&data.len()) {
            return Err(CodecError::Length {
                command,
                expected: spec.request_data.first().copied().unwrap_or(0),
                got: data.len(),
            });
        }
        let mut r = Reader::new(data);
        use Command as C;
        use Request as R;
        let request = match command {
            C::ForwardM1 => R::ForwardM1(r.u8()),
            C::BackwardM1 => R::BackwardM1(r.u8()),
            C::SetMinMainBatteryLegacy => R::SetMinMainBatteryLegacy(r.u8()),
            C::SetMaxMainBatteryLegacy => R::SetMaxMainBatteryLegacy(r.u8()),
            C::ForwardM2 => R::ForwardM2(r.u8()),
            C::BackwardM2 => R::BackwardM2(r.u8()),
            C::DriveM1SevenBit => R::DriveM1SevenBit(r.u8()),
            C::DriveM2SevenBit => R::DriveM2SevenBit(r.u8()),
            C::MixedForward => R::MixedForward(r.u8()),
            C::MixedBackward => R::MixedBackward(r.u8()),
            C::MixedTurnRight => R::MixedTurnRight(r.u8()),
            C::MixedTurnLeft => R::MixedTurnLeft(r.u8()),
            C::MixedDriveSevenBit => R::MixedDriveSevenBit(r.u8()),
            C::MixedTurnSevenBit => R::MixedTurnSevenBit(r.u8()),
            C::SetSerialTimeout => R::SetSerialTimeout { tenths: r.u8() },
            C::ReadSerialTimeout => R::ReadSerialTimeout,
            C::ReadEncoderM1 => R::ReadEncoderM1,
            C::ReadEncoderM2 => R::ReadEncoderM2,
            C::ReadSpeedM1 => R::ReadSpeedM1,
            C::ReadSpeedM2 => R::ReadSpeedM2,
            C::ResetEncoders => R::ResetEncoders,
            C::ReadVersion => R::ReadVersion,
            C::SetEncoderM1 => R::SetEncoderM1(r.i32()),
            C::SetEncoderM2 => R::SetEncoderM2(r.i32()),
            C::ReadMainBattery => R::ReadMainBattery,
            C::ReadLogicBattery => R::ReadLogicBattery,
            C::SetMinLogicBatteryLegacy => R::SetMinLogicBatteryLegacy(r.u8()),
            C::SetMaxLogicBatteryLegacy => R::SetMaxLogicBatteryLegacy(r.u8()),
            C::SetVelocityPidM1 | C::SetVelocityPidM2 => {
                let (d, p, i, qpps) = (r.u32(), r.u32(), r.u32(), r.u32());
                let pid = VelocityPid { p, i, d, qpps };
                if command == C::SetVelocityPidM1 {
                    R::SetVelocityPidM1(pid)
                } else {
                    R::SetVelocityPidM2(pid)
                }
            }
            C::ReadRawSpeedM1 => R::ReadRawSpeedM1,
            C::ReadRawSpeedM2 => R::ReadRawSpeedM2,
            C::DutyM1 => R::DutyM1(r.i16()),
            C::DutyM2 => R::DutyM2(r.i16()),
            C::DutyM1M2 => R::DutyM1M2 {
                m1: r.i16(),
                m2: r.i16(),
            },
            C::SpeedM1 => R::SpeedM1(r.i32()),
            C::SpeedM2 => R::SpeedM2(r.i32()),
            C::SpeedM1M2 => R::SpeedM1M2 {
                m1: r.i32(),
                m2: r.i32(),
            },
            C::SpeedAccelM1 => R::SpeedAccelM1 {
                accel: r.u32(),
                speed: r.i32(),
            },
            C::SpeedAccelM2 => R::SpeedAccelM2 {
                accel: r.u32(),
                speed: r.i32(),
            },
            C::SpeedAccelM1M2 => R::SpeedAccelM1M2 {
                accel: r.u32(),
                m1: r.i32(),
                m2: r.i32(),
            },
            C::SpeedDistanceM1 => R::SpeedDistanceM1 {
                speed: r.i32(),
                distance: r.u32(),
                buffer: r.u8().try_into()?,
            },
            C::SpeedDistanceM2 => R::SpeedDistanceM2 {
                speed: r.i32(),
                distance: r.u32(),
                buffer: r.u8().try_into()?,
            },
            C::SpeedDistanceM1M2 => R::SpeedDistanceM1M2 {
                m1_speed: r.i32(),
                m1_distance: r.u32(),
                m2_speed: r.i32(),
                m2_distance: r.u32(),
                buffer: r.u8().try_into()?,
            },
            C::SpeedAccelDistanceM1 => R::SpeedAccelDistanceM1 {
                accel: r.u32(),
                speed: r.i32(),
                distance: r.u32(),
                buffer: r.u8().try_into()?,
            },
            C::SpeedAccelDistanceM2 => R::SpeedAccelDistanceM2 {
                accel: r.u32(),
                speed: r.i32(),
                distance: r.u32(),
                buffer: r.u8().try_into()?,
            },
            C::SpeedAccelDistanceM1M2 => R::SpeedAccelDistanceM1M2 {
                accel: r.u32(),
                m1_speed: r.i32(),
                m1_distance: r.u32(),
                m2_speed: r.i32(),
                m2_distance: r.u32(),
                buffer: r.u8().try_into()?,
            },
            C::ReadBuffers => R::ReadBuffers,
            C::ReadPwms => R::ReadPwms,
            C::ReadCurrents => R::ReadCurrents,
            C::DutyAccelM1 => R::DutyAccelM1 {
                duty: r.i16(),
                accel: r.u32(),
            },
            C::DutyAccelM2 => R::DutyAccelM2 {
                duty: r.i16(),
                accel: r.u32(),
            },
            C::DutyAccelM1M2 => R::DutyAccelM1M2 {
                m1_duty: r.i16(),
                m1_accel: r.u32(),
                m2_duty: r.i16(),
                m2_accel: r.u32(),
            },
            C::ReadVelocityPidM1 => R::ReadVelocityPidM1,
            C::ReadVelocityPidM2 => R::ReadVelocityPidM2,
            C::SetMainBatteryLimits => R::SetMainBatteryLimits {
                min: r.u16(),
                max: r.u16(),
                auto_offset: (data.len() == 5).then(|| r.u8()),
            },
            C::SetLogicBatteryLimits => R::SetLogicBatteryLimits {
                min: r.u16(),
                max: r.u16(),
            },
            C::ReadMainBatteryLimits => R::ReadMainBatteryLimits,
            C::ReadLogicBatteryLimits => R::ReadLogicBatteryLimits,
            C::SpeedAccelDeccelPositionM1 => R::SpeedAccelDeccelPositionM1 {
                accel: r.u32(),
                speed: r.u32(),
                deccel: r.u32(),
                position: r.i32(),
                buffer: r.u8().try_into()?,
            },
            C::SpeedAccelDeccelPositionM2 => R::SpeedAccelDeccelPositionM2 {
                accel: r.u32(),
                speed: r.u32(),
                deccel: r.u32(),
                position: r.i32(),
                buffer: r.u8().try_into()?,
            },
            C::ReadEncoders => R::ReadEncoders,
            C::ReadInstantSpeeds => R::ReadInstantSpeeds,
            C::ReadTemperature1 => R::ReadTemperature1,
            C::ReadTemperature2 => R::ReadTemperature2,
            C::ReadStatus => R::ReadStatus,
            C::WriteSettings => {
                let key = r.u32();
                if key != NVM_KEY {
                    return Err(CodecError::BadKey(key));
                }
                R::WriteSettings
            }
            C::ReadAverageSpeeds => R::ReadAverageSpeeds,
            C::SetMaxCurrentM1 => R::SetMaxCurrentM1 {
                max: r.u32(),
                min: r.u32(),
            },
            C::SetMaxCurrentM2 => R::SetMaxCurrentM2 {
                max: r.u32(),
                min: r.u32(),
            },
            C::ReadMaxCurrentM1 => R::ReadMaxCurrentM1,
            C::ReadMaxCurrentM2 => R::ReadMaxCurrentM2,
        };
        debug_assert!(
            spec.access == Access::Read || r.remaining() == 0,
            "table length and field layout of {command} disagree"
        );
        Ok(request)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duty_saturates_to_plus_minus_32767() {
        assert_eq!(clamp_duty(40_000), 32767);
        assert_eq!(clamp_duty(-40_000), -32767);
        assert_eq!(clamp_duty(i32::from(i16::MIN)), -32767);
        assert_eq!(clamp_duty(-5), -5);
    }

    #[test]
    fn minus_32768_duty_does_not_validate() {
        assert!(Request::DutyM1(i16::MIN).validate().is_err());
        assert!(Request::DutyM1M2 {
            m1: 0,
            m2: i16::MIN
        }
        .validate()
        .is_err());
        assert!(Request::DutyM1(-32767).validate().is_ok());
    }

    #[test]
    fn every_request_length_is_in_the_table() {
        let sample = [
            Request::SetMainBatteryLimits {
                min: 1,
                max: 2,
                auto_offset: None,
            },
            Request::SetMainBatteryLimits {
                min: 1,
                max: 2,
                auto_offset: Some(3),
            },
            Request::SpeedAccelDistanceM1M2 {
                accel: 1,
                m1_speed: 2,
                m1_distance: 3,
                m2_speed: 4,
                m2_distance: 5,
                buffer: BufferMode::Queue,
            },
        ];
        for r in sample {
            let mut data = Vec::new();
            r.encode_data(&mut data);
            assert!(r.spec().request_data.contains(&data.len()), "{r:?}");
            assert!(r.to_frame(0x80).len() <= MAX_REQUEST_LEN);
        }
    }
}
