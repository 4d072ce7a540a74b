//! The emulated controllers and the plant they drive, answering the driver's typed requests
//! ([`Handler`]) and advancing in time: the plant in fixed sub-steps, the controllers'
//! velocity loops and watchdogs on a 1 ms tick.
//!
//! Serial timeout (cmd 14): when no valid command addressed to a controller arrives for the
//! timeout, both of its motors stop (duty 0, moves dropped) at that instant, until a motion
//! command (duty, speed or buffered move) resumes driving. As on the board, cmd 90 shows no bit
//! for it: the manual's status table has none, and [`roboclaw_driver::Status::E_STOP`] is the S3/S4/S5 input,
//! which nothing here drives. 0 disables the timeout, the power-up state.

use std::time::Duration;

use roboclaw_driver::{
    BufferMode, Handler, LegacyStatus, Reply, Request, Response, StatusWidth, VelocityPid,
    MAX_DEADBAND,
};

use crate::config::ConfigError;
use crate::controller::{BoardSettings, Controller, Segment, CONTROL_TICK};
use crate::device_config::{EmulatorConfig, EmulatorSettings};
use crate::plant::{LegId, Plant};

mod readings;
mod units;

use units::{centred, seven_bit, tenths, unit_duty, SEVEN_BIT_MAX, SEVEN_BIT_STOP, TENTHS};

/// Version text of cmd 21 at the default firmware (the LF and NUL are added by the reply
/// encoder); `[emulator] firmware` or `--firmware` changes the version after the `v`.
pub const VERSION: &str = "USB Roboclaw 2x15a v4.1.34";
/// Cmd 21's text before the firmware version.
const VERSION_PREFIX: &str = "USB Roboclaw 2x15a v";

/// Which channel of a controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ch {
    M1 = 0,
    M2 = 1,
}

/// The controllers on the bus and the plant under them.
#[derive(Debug, Clone, PartialEq)]
pub struct Devices {
    plant: Plant,
    controllers: Vec<Controller>,
    settings: EmulatorSettings,
    /// Control ticks run so far; tick n runs at n × [`CONTROL_TICK`].
    ticks: u64,
    /// Mixed-mode drive and turn of cmds 8-13, per controller (−1..1 each).
    mixed: Vec<(f64, f64)>,
    /// Serial timeouts fired and not yet taken: address and time, for the trace.
    fired: Vec<(u8, Duration)>,
    /// Width of cmd 90's reply at the emulated firmware.
    status_width: StatusWidth,
}

impl Devices {
    /// Controllers at rest per the config's `[[controllers]]`, over a plant at power-up.
    pub fn new(config: &EmulatorConfig) -> Result<Self, ConfigError> {
        let plant = Plant::new(&config.plant)?;
        let mut controllers = Vec::with_capacity(config.controllers.len());
        for (i, c) in config.controllers.iter().enumerate() {
            // Requests are routed by address, so the emulated controllers need distinct ones
            // (a real platform may reuse one address on separate USB ports).
            if let Some(j) = config.controllers[..i]
                .iter()
                .position(|o| o.address == c.address)
            {
                return Err(ConfigError::invalid(
                    format!("controllers[{i}].address"),
                    format!(
                        "{:#04x} is also controllers[{j}]'s: the emulator needs distinct addresses",
                        c.address
                    ),
                ));
            }
            let leg = |field: &str, n: usize| {
                u8::try_from(n)
                    .ok()
                    .and_then(|n| LegId::new(n).ok())
                    .ok_or_else(|| {
                        ConfigError::invalid(
                            format!("controllers[{i}].{field}"),
                            format!("leg {n} out of 1..=6"),
                        )
                    })
            };
            controllers.push(Controller::new(
                c.address,
                leg("m1_leg", c.m1_leg)?,
                leg("m2_leg", c.m2_leg)?,
                config.settings.default_duty_accel,
            ));
        }
        let mixed = vec![(0.0, 0.0); controllers.len()];
        let firmware = config.settings.firmware_version().ok_or_else(|| {
            ConfigError::invalid(
                "emulator.firmware",
                format!(
                    "must be MAJOR.MINOR.PATCH (got {:?})",
                    config.settings.firmware
                ),
            )
        })?;
        Ok(Self {
            plant,
            controllers,
            settings: config.settings.clone(),
            ticks: 0,
            mixed,
            fired: Vec::new(),
            status_width: StatusWidth::for_firmware(firmware),
        })
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The controllers, in config order.
    pub fn controllers(&self) -> &[Controller] {
        &self.controllers
    }

    /// The controller at `address`, if there is one.
    pub fn controller(&self, address: u8) -> Option<&Controller> {
        self.controllers.iter().find(|c| c.address == address)
    }

    /// Addresses answered, in config order.
    pub fn addresses(&self) -> impl Iterator<Item = u8> + '_ {
        self.controllers.iter().map(|c| c.address)
    }

    /// The serial timeouts that fired since the last call (address, time), oldest first.
    pub fn take_serial_timeouts(&mut self) -> Vec<(u8, Duration)> {
        std::mem::take(&mut self.fired)
    }

    /// Time the devices have advanced to.
    pub fn now(&self) -> Duration {
        self.plant.now()
    }

    /// Advances to `t` (a `t` in the past is a no-op): the plant integrates in its sub-steps,
    /// every control tick and every serial-timeout expiry in between runs at its own time.
    pub fn advance_to(&mut self, t: Duration) {
        if t <= self.plant.now() {
            return;
        }
        loop {
            let next_tick = tick_time(self.ticks + 1);
            let deadline = self
                .controllers
                .iter()
                .filter_map(Controller::watchdog_deadline)
                .min();
            let event = deadline.map_or(next_tick, |d| d.min(next_tick));
            if event > t {
                break;
            }
            self.plant_to(event);
            if deadline == Some(event) {
                for i in 0..self.controllers.len() {
                    if self.controllers[i].watchdog_deadline() == Some(event) {
                        self.controllers[i].serial_timeout_expired();
                        self.apply_duties(i);
                        self.fired.push((self.controllers[i].address, event));
                    }
                }
            }
            if event == next_tick {
                self.ticks += 1;
                self.control_tick();
            }
        }
        self.plant_to(t);
    }

    fn plant_to(&mut self, t: Duration) {
        // `advance` takes a length of time, so it cannot be refused for going backwards.
        let dt = t.saturating_sub(self.plant.now());
        self.plant.advance(dt);
    }

    fn control_tick(&mut self) {
        for i in 0..self.controllers.len() {
            self.enforce_main_battery(i);
            for ch in [Ch::M1, Ch::M2] {
                let leg = self.controllers[i].channels[ch as usize].leg;
                let count = self.plant.encoder_count(leg);
                let speed = self.plant.velocity_counts_s(leg);
                let channel = &mut self.controllers[i].channels[ch as usize];
                channel.record(count);
                let duty = channel.tick(count, speed);
                self.plant.set_duty(leg, duty);
            }
        }
    }

    /// Whether the main battery (the supply) is below controller `i`'s minimum.
    fn main_battery_low(&self, i: usize) -> bool {
        tenths(self.plant.config().actuator.supply_v) < self.controllers[i].main_limits.0
    }

    /// Stops both motors of controller `i` while its main battery is below the minimum.
    ///
    /// RoboClaw user manual, "Battery Settings" / "Manual Voltage Settings": when the minimum
    /// or maximum voltage is reached the board brakes or freewheels; Basicmicro's "Reading and
    /// Troubleshooting RoboClaw Errors", warnings table: main battery low, "motors freewheel
    /// while condition exists". The motors stop (PWM 0 in cmd 48) for as long as the supply is
    /// below the limit, a motion command sent meanwhile is dropped, and cmd 90 shows it as the
    /// manual's "Main Voltage Low Warning" (its 32-bit table has no main-battery-low error).
    fn enforce_main_battery(&mut self, i: usize) {
        if self.main_battery_low(i) {
            for channel in &mut self.controllers[i].channels {
                channel.stop();
            }
            self.apply_duties(i);
        }
    }

    fn apply_duties(&mut self, i: usize) {
        for channel in &self.controllers[i].channels {
            self.plant.set_duty(channel.leg, channel.duty);
        }
    }

    fn index(&self, address: u8) -> Option<usize> {
        self.controllers.iter().position(|c| c.address == address)
    }

    /// Starts a motion command on one channel: it clears a serial-timeout stop.
    fn motion(&mut self, i: usize, ch: Ch, f: impl FnOnce(&mut crate::controller::Channel, i32)) {
        let leg = self.controllers[i].channels[ch as usize].leg;
        let count = self.plant.encoder_count(leg);
        self.controllers[i].timed_out = false;
        f(&mut self.controllers[i].channels[ch as usize], count);
        self.apply_duties(i);
    }

    fn duty(&mut self, i: usize, ch: Ch, duty: i16, accel: u32) {
        self.motion(i, ch, |c, _| c.set_duty(duty, accel));
    }

    fn speed(&mut self, i: usize, ch: Ch, speed: i32, accel: u32) {
        self.motion(i, ch, |c, _| c.set_speed(speed, accel));
    }

    fn buffered(&mut self, i: usize, ch: Ch, segment: Segment, buffer: BufferMode) -> bool {
        let mut accepted = false;
        self.motion(i, ch, |c, count| {
            accepted = c.buffer(segment, buffer == BufferMode::Immediate, count);
        });
        accepted
    }

    fn mixed(&mut self, i: usize, drive: Option<f64>, turn: Option<f64>) {
        let (d, t) = &mut self.mixed[i];
        if let Some(drive) = drive {
            *d = drive;
        }
        if let Some(turn) = turn {
            *t = turn;
        }
        let (d, t) = (*d, *t);
        self.duty(i, Ch::M1, unit_duty(d + t), 0);
        self.duty(i, Ch::M2, unit_duty(d - t), 0);
    }

    fn set_encoder(&mut self, i: usize, ch: Ch, count: i32) {
        let channel = &mut self.controllers[i].channels[ch as usize];
        self.plant.set_encoder(channel.leg, count);
        channel.encoder_set(count);
    }

    fn answer(&mut self, i: usize, request: &Request) -> Option<Response> {
        use Ch::{M1, M2};
        use Request as R;
        let data = |reply| Some(Response::Data(reply));
        let ack = Some(Response::Ack);
        match *request {
            R::ForwardM1(v) => self.duty(i, M1, seven_bit(v, 0.0), 0),
            R::BackwardM1(v) => self.duty(i, M1, seven_bit(v, 0.0).saturating_neg(), 0),
            R::ForwardM2(v) => self.duty(i, M2, seven_bit(v, 0.0), 0),
            R::BackwardM2(v) => self.duty(i, M2, seven_bit(v, 0.0).saturating_neg(), 0),
            R::DriveM1SevenBit(v) => self.duty(i, M1, seven_bit(v, SEVEN_BIT_STOP), 0),
            R::DriveM2SevenBit(v) => self.duty(i, M2, seven_bit(v, SEVEN_BIT_STOP), 0),
            R::MixedForward(v) => self.mixed(i, Some(f64::from(v) / SEVEN_BIT_MAX), None),
            R::MixedBackward(v) => self.mixed(i, Some(-f64::from(v) / SEVEN_BIT_MAX), None),
            R::MixedTurnRight(v) => self.mixed(i, None, Some(f64::from(v) / SEVEN_BIT_MAX)),
            R::MixedTurnLeft(v) => self.mixed(i, None, Some(-f64::from(v) / SEVEN_BIT_MAX)),
            R::MixedDriveSevenBit(v) => self.mixed(i, Some(centred(v)), None),
            R::MixedTurnSevenBit(v) => self.mixed(i, None, Some(centred(v))),
            R::SetMinMainBatteryLegacy(v) => {
                // Legacy scale: (V − 6) × 5.
                self.controllers[i].main_limits.0 = tenths(f64::from(v) / 5.0 + 6.0);
            }
            R::SetMaxMainBatteryLegacy(v) => {
                // Legacy scale: V × 5.12.
                self.controllers[i].main_limits.1 = tenths(f64::from(v) / 5.12);
            }
            R::SetMinLogicBatteryLegacy(v) => {
                self.controllers[i].logic_limits.0 = tenths(f64::from(v) / 5.0 + 6.0);
            }
            R::SetMaxLogicBatteryLegacy(v) => {
                self.controllers[i].logic_limits.1 = tenths(f64::from(v) / 5.12);
            }
            R::SetSerialTimeout { tenths } => self.controllers[i].serial_timeout_tenths = tenths,
            R::ReadSerialTimeout => {
                return data(Reply::SerialTimeout(
                    self.controllers[i].serial_timeout_tenths,
                ))
            }
            R::ReadEncoderM1 | R::ReadEncoderM2 => {
                let ch = if matches!(request, R::ReadEncoderM1) {
                    M1
                } else {
                    M2
                };
                let leg = self.controllers[i].channels[ch as usize].leg;
                let count = self.plant.encoder_count(leg);
                let channel = &mut self.controllers[i].channels[ch as usize];
                channel.observe(count);
                let status = channel.take_encoder_status();
                return data(Reply::Encoder { count, status });
            }
            R::ReadSpeedM1 | R::ReadRawSpeedM1 => return data(self.speed_reply(i, M1)),
            R::ReadSpeedM2 | R::ReadRawSpeedM2 => return data(self.speed_reply(i, M2)),
            R::ResetEncoders => {
                self.set_encoder(i, M1, 0);
                self.set_encoder(i, M2, 0);
            }
            R::ReadVersion => {
                // Manual, "21 - Read Firmware Version": the text names the board and version.
                return data(Reply::Version(format!(
                    "{VERSION_PREFIX}{}",
                    self.settings.firmware
                )));
            }
            R::SetEncoderM1(count) => self.set_encoder(i, M1, count),
            R::SetEncoderM2(count) => self.set_encoder(i, M2, count),
            R::ReadMainBattery => {
                return data(Reply::Voltage(tenths(
                    self.plant.config().actuator.supply_v,
                )))
            }
            R::ReadLogicBattery => {
                return data(Reply::Voltage(tenths(self.settings.logic_battery_v)))
            }
            R::SetVelocityPidM1(pid) => self.controllers[i].channels[0].pid = pid,
            R::SetVelocityPidM2(pid) => self.controllers[i].channels[1].pid = pid,
            // Manual, "68 - Set M1 Default Duty Acceleration" / "69": cmds 32-34 ramp at the
            // channel's default duty acceleration.
            R::DutyM1(d) => self.duty(i, M1, d, self.default_duty_accel(i, M1)),
            R::DutyM2(d) => self.duty(i, M2, d, self.default_duty_accel(i, M2)),
            R::DutyM1M2 { m1, m2 } => {
                self.duty(i, M1, m1, self.default_duty_accel(i, M1));
                self.duty(i, M2, m2, self.default_duty_accel(i, M2));
            }
            R::SpeedM1(s) => self.speed(i, M1, s, 0),
            R::SpeedM2(s) => self.speed(i, M2, s, 0),
            R::SpeedM1M2 { m1, m2 } => {
                self.speed(i, M1, m1, 0);
                self.speed(i, M2, m2, 0);
            }
            R::SpeedAccelM1 { accel, speed } => self.speed(i, M1, speed, accel),
            R::SpeedAccelM2 { accel, speed } => self.speed(i, M2, speed, accel),
            R::SpeedAccelM1M2 { accel, m1, m2 } => {
                self.speed(i, M1, m1, accel);
                self.speed(i, M2, m2, accel);
            }
            R::SpeedDistanceM1 {
                speed,
                distance,
                buffer,
            } => return self.queue(i, &[(M1, distance_segment(0, speed, distance))], buffer),
            R::SpeedDistanceM2 {
                speed,
                distance,
                buffer,
            } => return self.queue(i, &[(M2, distance_segment(0, speed, distance))], buffer),
            R::SpeedAccelDistanceM1 {
                accel,
                speed,
                distance,
                buffer,
            } => return self.queue(i, &[(M1, distance_segment(accel, speed, distance))], buffer),
            R::SpeedAccelDistanceM2 {
                accel,
                speed,
                distance,
                buffer,
            } => return self.queue(i, &[(M2, distance_segment(accel, speed, distance))], buffer),
            R::SpeedDistanceM1M2 {
                m1_speed,
                m1_distance,
                m2_speed,
                m2_distance,
                buffer,
            }
            | R::SpeedAccelDistanceM1M2 {
                m1_speed,
                m1_distance,
                m2_speed,
                m2_distance,
                buffer,
                ..
            } => {
                // Cmd 43 is cmd 46 at no acceleration limit.
                let accel = match *request {
                    R::SpeedAccelDistanceM1M2 { accel, .. } => accel,
                    _ => 0,
                };
                let both = [(m1_speed, m1_distance), (m2_speed, m2_distance)];
                return self.queue_distances(i, accel, both, buffer);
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
                let channel = if matches!(request, R::SpeedAccelDeccelPositionM1 { .. }) {
                    M1
                } else {
                    M2
                };
                let segment = Segment::Position {
                    accel,
                    speed,
                    deccel,
                    position,
                };
                return self.queue(i, &[(channel, segment)], buffer);
            }
            R::ReadBuffers => {
                let [m1, m2] = &self.controllers[i].channels;
                return data(Reply::Buffers {
                    m1: m1.buffer_status(),
                    m2: m2.buffer_status(),
                });
            }
            R::ReadPwms => {
                let [m1, m2] = &self.controllers[i].channels;
                return data(Reply::Pwms {
                    m1: m1.duty,
                    m2: m2.duty,
                });
            }
            R::ReadCurrents => {
                return data(Reply::Currents {
                    m1: self.current(i, M1),
                    m2: self.current(i, M2),
                })
            }
            R::DutyAccelM1 { duty, accel } => self.duty(i, M1, duty, accel),
            R::DutyAccelM2 { duty, accel } => self.duty(i, M2, duty, accel),
            R::DutyAccelM1M2 {
                m1_duty,
                m1_accel,
                m2_duty,
                m2_accel,
            } => {
                self.duty(i, M1, m1_duty, m1_accel);
                self.duty(i, M2, m2_duty, m2_accel);
            }
            R::ReadVelocityPidM1 => return data(Reply::VelocityPid(self.pid(i, M1))),
            R::ReadVelocityPidM2 => return data(Reply::VelocityPid(self.pid(i, M2))),
            R::SetMainBatteryLimits {
                min,
                max,
                auto_offset,
            } => {
                let limits = &mut self.controllers[i].main_limits;
                *limits = (min, max, auto_offset.unwrap_or(limits.2));
            }
            R::SetLogicBatteryLimits { min, max } => self.controllers[i].logic_limits = (min, max),
            R::ReadMainBatteryLimits => {
                let (min, max, auto_offset) = self.controllers[i].main_limits;
                return data(Reply::MainBatteryLimits {
                    min,
                    max,
                    auto_offset,
                });
            }
            R::ReadLogicBatteryLimits => {
                let (min, max) = self.controllers[i].logic_limits;
                return data(Reply::LogicBatteryLimits { min, max });
            }
            R::SetDefaultDutyAccelM1(accel) => {
                self.board(i).default_duty_accel[M1 as usize] = accel
            }
            R::SetDefaultDutyAccelM2(accel) => {
                self.board(i).default_duty_accel[M2 as usize] = accel
            }
            R::ReadDefaultDutyAccels => {
                // Manual, "81 - Read Default Duty Acceleration Settings": M1 then M2.
                let [m1, m2] = self.controllers[i].board.default_duty_accel;
                return data(Reply::DefaultDutyAccels { m1, m2 });
            }
            R::SetDefaultSpeedM1(speed) => self.board(i).default_speed[M1 as usize] = speed,
            R::SetDefaultSpeedM2(speed) => self.board(i).default_speed[M2 as usize] = speed,
            R::ReadDefaultSpeeds => {
                let [m1, m2] = self.controllers[i].board.default_speed;
                return data(Reply::DefaultSpeeds { m1, m2 });
            }
            R::SetPinModes { s3, s4, s5 } => self.board(i).pin_modes = [s3, s4, s5],
            R::ReadPinModes => {
                let [s3, s4, s5] = self.controllers[i].board.pin_modes;
                return data(Reply::PinModes { s3, s4, s5 });
            }
            R::SetDeadband { reverse, forward } => {
                // Manual, "76 - Set DeadBand for RC/Analog controls": at most 250 (25 %); the
                // board's answer to more is not documented, so the emulator refuses it (no
                // ack) and keeps the setting.
                if reverse > MAX_DEADBAND || forward > MAX_DEADBAND {
                    return None;
                }
                self.board(i).deadband = (reverse, forward);
            }
            R::ReadDeadband => {
                let (reverse, forward) = self.controllers[i].board.deadband;
                return data(Reply::Deadband { reverse, forward });
            }
            R::RestoreDefaults => self.controllers[i].restore_defaults(),
            R::ReadEncoderModes => {
                let [m1, m2] = self.controllers[i].board.encoder_modes;
                return data(Reply::EncoderModes { m1, m2 });
            }
            R::SetEncoderModeM1(mode) => self.board(i).encoder_modes[M1 as usize] = mode,
            R::SetEncoderModeM2(mode) => self.board(i).encoder_modes[M2 as usize] = mode,
            R::ReloadSettings => self.controllers[i].reload_nvm(),
            R::SetConfig(config) => self.board(i).config = config,
            R::ReadConfig => return data(Reply::Config(self.controllers[i].board.config)),
            R::ReadEncoders => {
                let [m1, m2] = &self.controllers[i].channels;
                return data(Reply::Encoders {
                    m1: self.plant.encoder_count(m1.leg),
                    m2: self.plant.encoder_count(m2.leg),
                });
            }
            R::ReadInstantSpeeds => {
                return data(Reply::Speeds {
                    m1: self.speed_counts(i, M1),
                    m2: self.speed_counts(i, M2),
                })
            }
            R::ReadAverageSpeeds => {
                let [m1, m2] = &self.controllers[i].channels;
                return data(Reply::Speeds {
                    m1: m1.average_speed(),
                    m2: m2.average_speed(),
                });
            }
            R::ReadTemperature1 | R::ReadTemperature2 => {
                let t = (self.settings.temperature_c * TENTHS).round();
                return data(Reply::Temperature(t.clamp(0.0, f64::from(u16::MAX)) as u16));
            }
            R::ReadStatus => {
                // Manual, "90 - Read Status": 32 bits from firmware 4.1.34 on; older firmware
                // answers the 16-bit word, in its own bit layout.
                let status = self.status(i);
                return data(match self.status_width {
                    StatusWidth::Bits32 => Reply::Status(status),
                    StatusWidth::Bits16 => Reply::LegacyStatus(LegacyStatus::from_status(status)),
                });
            }
            // The driver's decoder yields cmd 94 only when it carried NVM_KEY. The saved
            // settings last as long as the process (there is no file behind them).
            R::WriteSettings => self.controllers[i].write_nvm(),
            R::SetMaxCurrentM1 { max, min } => {
                self.controllers[i].channels[0].max_current = (max, min)
            }
            R::SetMaxCurrentM2 { max, min } => {
                self.controllers[i].channels[1].max_current = (max, min)
            }
            R::ReadMaxCurrentM1 | R::ReadMaxCurrentM2 => {
                let ch = if matches!(request, R::ReadMaxCurrentM1) {
                    M1
                } else {
                    M2
                };
                let (max, min) = self.controllers[i].channels[ch as usize].max_current;
                return data(Reply::MaxCurrent { max, min });
            }
        }
        ack
    }

    /// The settings of controller `i`, to change.
    fn board(&mut self, i: usize) -> &mut BoardSettings {
        &mut self.controllers[i].board
    }

    /// The default duty acceleration of cmds 32-34 on one channel (cmds 68/69).
    fn default_duty_accel(&self, i: usize, ch: Ch) -> u32 {
        self.controllers[i].board.default_duty_accel[ch as usize]
    }

    fn pid(&self, i: usize, ch: Ch) -> VelocityPid {
        self.controllers[i].channels[ch as usize].pid
    }

    /// Queues one distance move on each channel (cmds 43 and 46): (speed, distance) of M1, M2.
    fn queue_distances(
        &mut self,
        i: usize,
        accel: u32,
        [(m1_speed, m1_distance), (m2_speed, m2_distance)]: [(i32, u32); 2],
        buffer: BufferMode,
    ) -> Option<Response> {
        let m1 = distance_segment(accel, m1_speed, m1_distance);
        let m2 = distance_segment(accel, m2_speed, m2_distance);
        self.queue(i, &[(Ch::M1, m1), (Ch::M2, m2)], buffer)
    }

    fn queue(&mut self, i: usize, moves: &[(Ch, Segment)], buffer: BufferMode) -> Option<Response> {
        let mut accepted = true;
        for &(ch, segment) in moves {
            accepted &= self.buffered(i, ch, segment, buffer);
        }
        // A full queue refuses the command: the board sends no ack.
        accepted.then_some(Response::Ack)
    }
}

impl Handler for Devices {
    /// Advances to `now`, re-arms the addressed controller's serial timeout and answers.
    fn handle(&mut self, address: u8, request: &Request, now: Duration) -> Option<Response> {
        self.advance_to(now);
        let i = self.index(address)?;
        self.controllers[i].last_valid = now.max(self.controllers[i].last_valid);
        let response = self.answer(i, request);
        self.enforce_main_battery(i);
        response
    }
}

fn tick_time(tick: u64) -> Duration {
    Duration::from_nanos(
        u64::try_from(CONTROL_TICK.as_nanos())
            .unwrap_or(u64::MAX)
            .saturating_mul(tick),
    )
}

fn distance_segment(accel: u32, speed: i32, distance: u32) -> Segment {
    Segment::Distance {
        accel,
        speed,
        distance,
    }
}
