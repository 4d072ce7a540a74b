//! One emulated RoboClaw's state: per channel the drive mode (duty ramp, speed loop, buffered
//! moves), the velocity PID of cmds 28/29, current limits and encoder status, and per board the
//! serial timeout of cmd 14, the battery limits, the settings of cmds 68-77, 91-93 and 98, and
//! the settings cmd 94 saved.
//!
//! The controller is driven by [`crate::devices::Devices`], which owns the plant; this module
//! decides duties and never touches the plant itself.

use std::collections::VecDeque;
use std::time::Duration;

// One tick of the board's ramps is platform-model's, which the near-limit servo predicts with.
use platform_model::duty_ramp::tick as ramp;
use roboclaw_driver::{EncoderStatus, VelocityPid, MAX_DUTY};

use crate::plant::LegId;

/// Velocity loop and watchdog tick: the speed PID, ramps and buffered moves run every 1 ms.
pub const CONTROL_TICK: Duration = Duration::from_millis(1);
/// Ticks in the 1 s window of cmd 108's average speed.
pub const AVERAGE_WINDOW_TICKS: usize = 1000;
/// Default velocity PID: P = 1.0, I = 0.5, D = 0.25 (16 fraction bits) and QPPS = 44000.
///
/// These are the values the vendor's examples read back (vectors.md); with the plant's top
/// speed of about 73 000 counts/s at 12 V the feed-forward of QPPS overshoots by 1.66×; the
/// P and per-tick I terms pull the speed onto the target within about 0.3 s (20 000 counts/s:
/// ±2 % after 0.3 s, the rest a ripple from the plant's undamped mode of eq. 9).
pub const DEFAULT_PID: VelocityPid = VelocityPid {
    p: 0x1_0000,
    i: 0x8000,
    d: 0x4000,
    qpps: 44_000,
};
/// Default current limit of a 2x15A board: 15 A in 10 mA units, minimum 0.
pub const DEFAULT_MAX_CURRENT: (u32, u32) = (1500, 0);
/// Default main battery limits in 0.1 V: 6.0 V to 34.0 V, auto offset 0.
pub const DEFAULT_MAIN_LIMITS: (u16, u16, u8) = (60, 340, 0);
/// Default logic battery limits in 0.1 V: 4.5 V (below the 5 V logic of a USB-powered board,
/// so the power-up status is clear) to 34.0 V.
pub const DEFAULT_LOGIC_LIMITS: (u16, u16) = (45, 340);
/// Factory default speed of cmds 70/71, of 32767 = QPPS: assumed (the manual gives none).
pub const DEFAULT_DEFAULT_SPEED: u16 = 32767;
/// Factory RC/analog deadband in 0.1 %, reverse and forward: 2.5 % (manual, "76 - Set DeadBand
/// for RC/Analog controls": "Default value is 25").
pub const DEFAULT_DEADBAND: (u8, u8) = (25, 25);
/// Factory S3, S4, S5 modes: mode 0 of the manual's table of cmd 74 (S3 "Default", S4 and S5
/// "Disabled").
pub const DEFAULT_PIN_MODES: [u8; 3] = [0, 0, 0];
/// Factory encoder modes of cmds 91-93: quadrature, no RC/analog encoder support (bits 0 and 7
/// clear); assumed, the manual gives no default.
pub const DEFAULT_ENCODER_MODES: [u8; 2] = [0, 0];
/// Factory config word of cmds 98/99: packet serial mode (0x0003 in the manual's cmd 98 table),
/// the other option bits clear. The emulator stores the word and does not act on it.
pub const DEFAULT_CONFIG: u16 = 0x0003;
/// Cmd 47's value for an empty queue whose last command has finished.
pub const BUFFER_IDLE: u8 = 0x80;
/// Most commands a channel queues (cmd 47 reports 1 to 64 queued).
pub const MAX_QUEUE: usize = 64;
/// Fixed-point one of the PID gains (16 fraction bits).
const PID_ONE: f64 = 65536.0;
/// A position move is done once it is this close to its target, in counts.
const POSITION_TOLERANCE_COUNTS: f64 = 2.0;

/// A buffered move of cmds 41-46 and 65/66.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// Run at `speed` (counts/s, reached at `accel` counts/s², 0 = at once) for `distance` counts.
    Distance {
        /// Acceleration in counts/s² (0 = step).
        accel: u32,
        /// Speed in counts/s, signed.
        speed: i32,
        /// Counts to travel.
        distance: u32,
    },
    /// Move to `position` with a trapezoidal speed profile.
    Position {
        /// Acceleration in counts/s² (0 = step).
        accel: u32,
        /// Cruise speed in counts/s.
        speed: u32,
        /// Deceleration in counts/s² (0 = stop at the target at once).
        deccel: u32,
        /// Target count.
        position: i32,
    },
}

/// What a channel is doing.
#[derive(Debug, Clone, PartialEq)]
pub enum Drive {
    /// Open-loop duty, ramped at `accel` duty units per second (0 = at once).
    Duty {
        /// Target duty, ±32767.
        target: i16,
        /// Ramp rate in duty units per second; 0 applies the target at once.
        accel: u32,
        /// Where the ramp is, exactly; the applied duty is this rounded.
        level: f64,
    },
    /// Closed-loop speed, the target ramped at `accel` counts/s² (0 = at once).
    Speed {
        /// Target speed in counts/s.
        target: i32,
        /// Ramp rate in counts/s²; 0 steps.
        accel: u32,
    },
    /// Buffered moves: the running one (with its start count) and the queue behind it.
    Buffered {
        /// The running move and the count it started from, or `None` when all are done.
        current: Option<(Segment, i32)>,
        /// Moves waiting.
        queue: VecDeque<Segment>,
    },
}

/// One motor channel of a controller.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// The plant leg this channel drives.
    pub leg: LegId,
    /// Velocity PID and QPPS (cmds 28/29, 55/56).
    pub pid: VelocityPid,
    /// Current limits in 10 mA (cmds 133-136).
    pub max_current: (u32, u32),
    /// What the channel is doing.
    pub drive: Drive,
    /// Duty applied to the motor now (cmd 48).
    pub duty: i16,
    /// Speed the loop is steering to now (the ramped target), counts/s.
    pub commanded_speed: f64,
    /// Under/overflow latches and the direction of the last count change (cmds 16/17).
    pub encoder_status: EncoderStatus,
    /// Encoder count at the last tick.
    pub last_count: i32,
    integral: f64,
    previous_error: f64,
    /// Count at each of the last [`AVERAGE_WINDOW_TICKS`] ticks (ring).
    window: Vec<i32>,
    window_next: usize,
}

impl Channel {
    /// A channel at rest on `leg`, with the default PID and current limit.
    pub fn new(leg: LegId) -> Self {
        Self {
            leg,
            pid: DEFAULT_PID,
            max_current: DEFAULT_MAX_CURRENT,
            drive: Drive::Duty {
                target: 0,
                accel: 0,
                level: 0.0,
            },
            duty: 0,
            commanded_speed: 0.0,
            encoder_status: EncoderStatus::empty(),
            last_count: 0,
            integral: 0.0,
            previous_error: 0.0,
            window: vec![0; AVERAGE_WINDOW_TICKS],
            window_next: 0,
        }
    }

    /// Sets an open-loop duty, reached at `accel` duty counts per second from the duty applied
    /// now; with `accel` 0 it applies at once.
    ///
    /// RoboClaw user manual, "52 - Drive M1 With Signed Duty And Acceleration" to "54": the
    /// accel is the change of duty per second (655359 takes -100 % to +100 % in 100 ms). The
    /// ramp moves on the control ticks ([`Channel::tick`]), not when the command arrives, and a
    /// new duty command continues from where the running ramp is, unrounded; a change no larger
    /// than one tick of ramp applies at once.
    pub fn set_duty(&mut self, target: i16, accel: u32) {
        let level = match self.drive {
            Drive::Duty { level, .. } => level,
            _ => f64::from(self.duty),
        };
        // A change one tick of ramp covers applies when it arrives, as a step would: the duty
        // gets there at most one tick early instead of up to one tick late.
        let one_tick = f64::from(accel) * CONTROL_TICK.as_secs_f64();
        if accel == 0 || (f64::from(target) - level).abs() <= one_tick {
            self.duty = target;
            self.drive = Drive::Duty {
                target,
                accel,
                level: f64::from(target),
            };
        } else {
            self.drive = Drive::Duty {
                target,
                accel,
                level,
            };
        }
    }

    /// Switches to the speed loop; the loop state restarts unless it was already running.
    pub fn set_speed(&mut self, target: i32, accel: u32) {
        if !matches!(self.drive, Drive::Speed { .. } | Drive::Buffered { .. }) {
            self.restart_loop();
        }
        self.drive = Drive::Speed { target, accel };
    }

    /// Adds a buffered move; `immediate` drops the running and queued ones first. Returns
    /// false (the command is refused) when the queue is full.
    pub fn buffer(&mut self, segment: Segment, immediate: bool, count: i32) -> bool {
        let was_looping = matches!(self.drive, Drive::Speed { .. } | Drive::Buffered { .. });
        if !was_looping {
            self.restart_loop();
        }
        match &mut self.drive {
            Drive::Buffered { current, queue } if !immediate => {
                if current.is_none() {
                    *current = Some((segment, count));
                } else if queue.len() < MAX_QUEUE {
                    queue.push_back(segment);
                } else {
                    return false;
                }
            }
            _ => {
                self.drive = Drive::Buffered {
                    current: Some((segment, count)),
                    queue: VecDeque::new(),
                };
            }
        }
        true
    }

    /// Stops the motor at once (duty 0), dropping every move.
    pub fn stop(&mut self) {
        self.set_duty(0, 0);
    }

    /// Cmd 47's value: 0x80 idle, 0 running the last move, n moves queued behind the running one.
    pub fn buffer_status(&self) -> u8 {
        match &self.drive {
            Drive::Buffered {
                current: Some(_),
                queue,
            } => u8::try_from(queue.len()).unwrap_or(u8::MAX),
            _ => BUFFER_IDLE,
        }
    }

    /// Speed over the last second (cmd 108), counts/s.
    pub fn average_speed(&self) -> i32 {
        // The slot about to be overwritten holds the count one window ago.
        let old = self.window[self.window_next];
        let seconds = (AVERAGE_WINDOW_TICKS as f64) * CONTROL_TICK.as_secs_f64();
        (f64::from(self.last_count.wrapping_sub(old)) / seconds).round() as i32
    }

    /// Makes the next reads of the count agree with a count set by cmd 20/22/23.
    pub fn encoder_set(&mut self, count: i32) {
        self.last_count = count;
        self.window.fill(count);
    }

    /// Sees the count now: under/overflow of the u32 counter and the direction.
    pub fn observe(&mut self, count: i32) {
        let delta = count.wrapping_sub(self.last_count);
        if delta != 0 {
            let previous = i64::from(self.last_count as u32);
            let next = previous + i64::from(delta);
            if next < 0 {
                self.encoder_status |= EncoderStatus::UNDERFLOW;
            } else if next > i64::from(u32::MAX) {
                self.encoder_status |= EncoderStatus::OVERFLOW;
            }
            self.encoder_status.set(EncoderStatus::BACKWARDS, delta < 0);
        }
        self.last_count = count;
    }

    /// Records a tick's count in the window of cmd 108.
    pub fn record(&mut self, count: i32) {
        self.observe(count);
        self.window[self.window_next] = count;
        self.window_next = (self.window_next + 1) % AVERAGE_WINDOW_TICKS;
    }

    /// Cmds 16/17: the status byte, clearing the under/overflow latches as the controller does.
    pub fn take_encoder_status(&mut self) -> EncoderStatus {
        let status = self.encoder_status;
        self.encoder_status &= EncoderStatus::BACKWARDS;
        status
    }

    /// One control tick: ramps, buffered moves and the speed PID; returns the duty to apply.
    pub fn tick(&mut self, count: i32, speed_counts_s: f64) -> i16 {
        let dt = CONTROL_TICK.as_secs_f64();
        match &mut self.drive {
            Drive::Duty {
                target,
                accel,
                level,
            } => {
                // The exact level moves by accel × tick, so a ramp of any rate reaches its
                // target at accel's pace with no rounding drift; the motor gets it rounded.
                *level = ramp(*level, f64::from(*target), *accel, dt);
                self.duty = level.round() as i16;
                return self.duty;
            }
            Drive::Speed { target, accel } => {
                self.commanded_speed = ramp(self.commanded_speed, f64::from(*target), *accel, dt);
            }
            Drive::Buffered { current, queue } => {
                let wanted = loop {
                    let Some((segment, start)) = *current else {
                        break 0.0;
                    };
                    match segment_speed(segment, start, count, self.commanded_speed, dt) {
                        Some(speed) => break speed,
                        None => *current = queue.pop_front().map(|next| (next, count)),
                    }
                };
                self.commanded_speed = wanted;
            }
        }
        self.duty = self.speed_loop(speed_counts_s);
        self.duty
    }

    fn restart_loop(&mut self) {
        self.integral = 0.0;
        self.previous_error = 0.0;
        self.commanded_speed = 0.0;
    }

    /// The velocity PID: feed-forward of target / QPPS plus P, per-tick I and per-tick D on
    /// the error as a fraction of QPPS, with the integral held while the output saturates.
    fn speed_loop(&mut self, measured: f64) -> i16 {
        if self.pid.qpps == 0 {
            // Without a top speed the controller cannot scale its loop; it does not drive.
            return 0;
        }
        let qpps = f64::from(self.pid.qpps);
        let (p, i, d) = (
            f64::from(self.pid.p) / PID_ONE,
            f64::from(self.pid.i) / PID_ONE,
            f64::from(self.pid.d) / PID_ONE,
        );
        let error = (self.commanded_speed - measured) / qpps;
        let feed_forward = self.commanded_speed / qpps;
        let derivative = error - self.previous_error;
        self.previous_error = error;
        let unclamped = feed_forward + p * error + i * (self.integral + error) + d * derivative;
        if unclamped.abs() < 1.0 || unclamped.signum() != error.signum() {
            self.integral += error;
        }
        let out = (feed_forward + p * error + i * self.integral + d * derivative).clamp(-1.0, 1.0);
        (out * f64::from(MAX_DUTY)).round() as i16
    }
}

/// The speed a running move asks for now, or `None` when it is done.
fn segment_speed(segment: Segment, start: i32, count: i32, speed_now: f64, dt: f64) -> Option<f64> {
    match segment {
        Segment::Distance {
            accel,
            speed,
            distance,
        } => {
            let travelled = count.wrapping_sub(start).unsigned_abs();
            (travelled < distance).then(|| ramp(speed_now, f64::from(speed), accel, dt))
        }
        Segment::Position {
            accel,
            speed,
            deccel,
            position,
        } => {
            let remaining = f64::from(position.wrapping_sub(count));
            if remaining.abs() <= POSITION_TOLERANCE_COUNTS {
                return None;
            }
            // Fastest speed that can still stop at the target at `deccel`.
            let braking = if deccel == 0 {
                f64::INFINITY
            } else {
                (2.0 * f64::from(deccel) * remaining.abs()).sqrt()
            };
            let cruise = f64::from(speed).min(braking).copysign(remaining);
            Some(ramp(speed_now, cruise, accel, dt))
        }
    }
}

/// The settings a board keeps in non-volatile memory: written by cmd 94, reloaded by cmd 95,
/// reset to the factory values by cmd 80 (manual, "80 - Restore Defaults", "94 - Write
/// Settings to EEPROM", "95 - Read Settings from EEPROM": "all settings"). The serial timeout
/// of cmd 14 and the encoder counts are not among them.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The settings of cmds 68-77, 91-93 and 98.
    pub board: BoardSettings,
    /// Velocity PID per channel (cmds 28/29, 55/56).
    pub pid: [VelocityPid; 2],
    /// Current limits per channel in 10 mA (cmds 133-136).
    pub max_current: [(u32, u32); 2],
    /// Main battery limits in 0.1 V and the auto offset (cmds 57/59).
    pub main_limits: (u16, u16, u8),
    /// Logic battery limits in 0.1 V (cmds 58/60).
    pub logic_limits: (u16, u16),
}

impl Settings {
    /// The factory settings, with `default_duty_accel` (`[emulator] default_duty_accel`) on
    /// both channels.
    pub fn factory(default_duty_accel: u32) -> Self {
        Self {
            board: BoardSettings {
                default_duty_accel: [default_duty_accel; 2],
                default_speed: [DEFAULT_DEFAULT_SPEED; 2],
                pin_modes: DEFAULT_PIN_MODES,
                deadband: DEFAULT_DEADBAND,
                encoder_modes: DEFAULT_ENCODER_MODES,
                config: DEFAULT_CONFIG,
            },
            pid: [DEFAULT_PID; 2],
            max_current: [DEFAULT_MAX_CURRENT; 2],
            main_limits: DEFAULT_MAIN_LIMITS,
            logic_limits: DEFAULT_LOGIC_LIMITS,
        }
    }
}

/// One emulated controller: two channels and the board-wide settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    /// Packet-serial address.
    pub address: u8,
    /// Channels M1 and M2.
    pub channels: [Channel; 2],
    /// Serial timeout of cmd 14, in 100 ms (0 = off).
    pub serial_timeout_tenths: u8,
    /// When the last valid command for this address arrived.
    pub last_valid: Duration,
    /// Whether the serial timeout stopped the motors (until a motion command; no status bit).
    pub timed_out: bool,
    /// Main battery limits in 0.1 V and the auto offset (cmds 57/59).
    pub main_limits: (u16, u16, u8),
    /// Logic battery limits in 0.1 V (cmds 58/60).
    pub logic_limits: (u16, u16),
    /// The settings of cmds 68-77, 91-93 and 98 (the rest of [`Settings`] lives in the
    /// channels and the fields above).
    pub board: BoardSettings,
    /// What cmd 94 last wrote (the factory settings until then); cmd 95 reloads it.
    pub saved: Settings,
    /// The factory settings cmd 80 restores.
    pub factory: Settings,
}

/// The settings of cmds 68-77, 91-93 and 98, which no other part of the model uses except the
/// default duty acceleration (the ramp of cmds 32-34).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardSettings {
    /// Default duty acceleration per channel, duty counts/s.
    pub default_duty_accel: [u32; 2],
    /// Default speed per channel.
    pub default_speed: [u16; 2],
    /// S3, S4 and S5 modes.
    pub pin_modes: [u8; 3],
    /// Deadband, reverse and forward.
    pub deadband: (u8, u8),
    /// Encoder mode per channel.
    pub encoder_modes: [u8; 2],
    /// Config word.
    pub config: u16,
}

impl Controller {
    /// A controller at `address` driving `m1` and `m2`, at rest, with the factory settings
    /// and `default_duty_accel` (`[emulator] default_duty_accel`) on both channels.
    pub fn new(address: u8, m1: LegId, m2: LegId, default_duty_accel: u32) -> Self {
        let factory = Settings::factory(default_duty_accel);
        let mut controller = Self {
            address,
            channels: [Channel::new(m1), Channel::new(m2)],
            serial_timeout_tenths: 0,
            last_valid: Duration::ZERO,
            timed_out: false,
            main_limits: DEFAULT_MAIN_LIMITS,
            logic_limits: DEFAULT_LOGIC_LIMITS,
            board: factory.board,
            saved: factory.clone(),
            factory: factory.clone(),
        };
        // Power-up loads what the NVM holds (manual, cmd 94: "loaded after each power up").
        controller.load(&factory);
        controller
    }

    /// The settings in force now.
    pub fn settings(&self) -> Settings {
        let [m1, m2] = &self.channels;
        Settings {
            board: self.board,
            pid: [m1.pid, m2.pid],
            max_current: [m1.max_current, m2.max_current],
            main_limits: self.main_limits,
            logic_limits: self.logic_limits,
        }
    }

    /// Puts `settings` in force (motion in progress is not touched).
    pub fn load(&mut self, settings: &Settings) {
        self.board = settings.board;
        for (i, channel) in self.channels.iter_mut().enumerate() {
            channel.pid = settings.pid[i];
            channel.max_current = settings.max_current[i];
        }
        self.main_limits = settings.main_limits;
        self.logic_limits = settings.logic_limits;
    }

    /// Cmd 94: keeps the settings in force as the ones cmd 95 and a power-up load.
    pub fn write_nvm(&mut self) {
        self.saved = self.settings();
    }

    /// Cmd 95: puts the settings cmd 94 last wrote back in force.
    pub fn reload_nvm(&mut self) {
        let saved = self.saved.clone();
        self.load(&saved);
    }

    /// Cmd 80: puts the factory settings in force; what cmd 94 wrote stays saved.
    pub fn restore_defaults(&mut self) {
        let factory = self.factory.clone();
        self.load(&factory);
    }

    /// When the serial timeout stops the motors, if it is armed and has not fired yet.
    pub fn watchdog_deadline(&self) -> Option<Duration> {
        (self.serial_timeout_tenths > 0 && !self.timed_out).then(|| {
            self.last_valid + Duration::from_millis(100 * u64::from(self.serial_timeout_tenths))
        })
    }

    /// The serial timeout expired: both motors stop (the status shows nothing of it).
    pub fn serial_timeout_expired(&mut self) {
        for channel in &mut self.channels {
            channel.stop();
        }
        self.timed_out = true;
    }
}
