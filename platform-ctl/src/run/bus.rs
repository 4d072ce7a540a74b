//! The hardware the control loop drives: six encoders to read and six motors to command,
//! spread over RoboClaw controllers on one shared link or on several ports.
//!
//! [`ClientBus`] talks to every controller through one sync [`Client`] (a TTL bus, a single
//! pty, or the bench's in-memory transport); [`PortsBus`] polls several ports at once with the
//! async client, so a cycle costs the slowest port's round trips, not the sum of them.

use std::time::Duration;

use encoder_io::{Channel, DualEncoderCounter, RoboClawEncoders};
use roboclaw_driver::{AsyncClient, Client, Firmware, Motor, Request, Transport};
use thiserror::Error;

use crate::config::{Config, ControllerConfig};
use crate::pose::LEGS;
use crate::run::link;

/// Most ports a [`PortsBus`] polls: six legs on two-channel controllers need three.
pub const MAX_PORTS: usize = 3;

/// The least reply timeout of the start-up's reads (version text, duty accelerations): they
/// come before the serial timeout is armed and before any motion, so the cycle's bound on a
/// transaction does not apply, and the version's 50 bytes take 4.3 ms of wire at 115200 baud
/// alone.
pub const SET_UP_TIMEOUT: Duration = Duration::from_millis(50);

/// What a cycle's bus operation was doing when it failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusOp {
    /// Reading both encoders (cmd 78).
    ReadEncoders,
    /// Writing both duties (cmd 34).
    WriteDuties,
    /// Stopping both motors (cmd 34 with zero duties).
    Stop,
    /// Setting the encoder counts (cmd 22/23).
    SetEncoders,
    /// Arming the serial timeout (cmd 14).
    ArmSerialTimeout,
    /// Reading the firmware version (cmd 21).
    ReadVersion,
    /// Reading or setting the default duty acceleration (cmds 81, 68, 69).
    DutyAccel,
    /// Opening a port.
    Open,
}

impl std::fmt::Display for BusOp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::ReadEncoders => "reading encoders (cmd 78)",
            Self::WriteDuties => "writing duties (cmd 34)",
            Self::Stop => "stopping motors",
            Self::SetEncoders => "setting encoders (cmd 22/23)",
            Self::ArmSerialTimeout => "arming the serial timeout (cmd 14)",
            Self::ReadVersion => "reading the firmware version (cmd 21)",
            Self::DutyAccel => "setting the default duty acceleration (cmds 81, 68, 69)",
            Self::Open => "opening the port",
        })
    }
}

/// What callers of the bus branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum BusErrorKind {
    /// A transaction failed after all its retries (timeout, CRC, bad ack, bad reply).
    Link,
    /// The port failed or went away.
    Port,
    /// The request cannot be carried by the protocol.
    InvalidArgument,
    /// A controller answered but does not hold what the run relies on.
    Board,
    /// The config does not describe a bus this type can drive.
    Config,
}

/// A bus operation that failed, naming the controller and the legs it drives.
#[derive(Debug, Error)]
pub enum BusError {
    /// A controller's transaction failed after its retries.
    #[error("controller {address:#04X} on {port} (legs {} and {}) failed {op}: {source}", legs[0], legs[1])]
    Controller {
        /// The controller's address.
        address: u8,
        /// The port it is on.
        port: String,
        /// Legs (1-based) on its M1 and M2.
        legs: [usize; 2],
        /// What was being done.
        op: BusOp,
        /// The driver's error.
        source: roboclaw_driver::Error,
    },
    /// A controller acknowledged a setting but reads back another value.
    #[error(
        "controller {address:#04X} on {port} (legs {} and {}) did not keep the default duty \
         acceleration: set {wanted}, read back M1 {}, M2 {}",
        legs[0], legs[1], read_back.0, read_back.1
    )]
    NotKept {
        /// The controller's address.
        address: u8,
        /// The port it is on.
        port: String,
        /// Legs (1-based) on its M1 and M2.
        legs: [usize; 2],
        /// The value set.
        wanted: u32,
        /// What cmd 81 answered afterwards (M1, M2).
        read_back: (u32, u32),
    },
    /// The config cannot be driven by this bus.
    #[error("bus config: {0}")]
    Config(String),
}

impl BusError {
    /// The category of this error.
    pub fn kind(&self) -> BusErrorKind {
        use roboclaw_driver::ErrorKind as K;
        match self {
            Self::Controller { source, .. } => match source.kind() {
                K::Io | K::Disconnected => BusErrorKind::Port,
                K::InvalidArgument => BusErrorKind::InvalidArgument,
                _ => BusErrorKind::Link,
            },
            Self::NotKept { .. } => BusErrorKind::Board,
            Self::Config(_) => BusErrorKind::Config,
        }
    }

    /// The controller address this error names, if any.
    pub fn address(&self) -> Option<u8> {
        match self {
            Self::Controller { address, .. } | Self::NotKept { address, .. } => Some(*address),
            Self::Config(_) => None,
        }
    }

    /// The legs (1-based) of the controller this error names, if any.
    pub fn legs(&self) -> Option<[usize; 2]> {
        match self {
            Self::Controller { legs, .. } | Self::NotKept { legs, .. } => Some(*legs),
            Self::Config(_) => None,
        }
    }
}

/// Six encoders and six motors, in leg order (index 0 is leg 1).
pub trait LegBus {
    /// Reads every leg's encoder count.
    fn read_counts(&mut self) -> Result<[i32; LEGS], BusError> {
        self.read_counts_sampled(&|| Duration::ZERO)
            .map(|s| s.counts)
    }
    /// Reads every leg's encoder count and when its board took it, as `now` (the runner's
    /// clock) tells time.
    fn read_counts_sampled(
        &mut self,
        now: &dyn Fn() -> Duration,
    ) -> Result<SampledCounts, BusError>;
    /// Commands every leg's duty (±32767 = ±supply) at the boards' default duty acceleration.
    fn write_duties(&mut self, duties: &[i16; LEGS]) -> Result<(), BusError> {
        self.write_ramped_duties(duties, &[None; LEGS])
    }
    /// Commands every leg's duty, ramped at its own duty acceleration where one is given
    /// (cmd 54 to a controller with one, cmd 34 to the others).
    fn write_ramped_duties(
        &mut self,
        duties: &[i16; LEGS],
        accels: &[Option<u32>; LEGS],
    ) -> Result<(), BusError>;
    /// Sends duty 0 to every channel; tries every controller even when one fails and reports
    /// the first failure.
    fn stop_all(&mut self) -> Result<(), BusError>;
    /// Sets every leg's encoder count.
    fn set_counts(&mut self, counts: &[i32; LEGS]) -> Result<(), BusError>;
    /// Arms every controller's serial watchdog (cmd 14).
    fn arm_serial_timeout(&mut self, timeout: Duration) -> Result<(), BusError>;
    /// Reads every controller's firmware version and default duty acceleration, and sets the
    /// latter to `duty_accel` where it differs (checked by reading it back).
    fn set_up_boards(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError>;
    /// Retries spent by the bus since it was opened.
    fn retries(&self) -> u64;
}

/// Every leg's encoder count, and when its board took it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SampledCounts {
    /// Encoder counts, leg 1 first.
    pub counts: [i32; LEGS],
    /// When each leg's count was taken, on the runner's clock: the middle of the span in
    /// which its board can have taken it.
    pub at: [Duration; LEGS],
    /// That span's width: a transaction held up on the link, on the way out or back, leaves
    /// the instant uncertain by half of it.
    pub spread: [Duration; LEGS],
}

/// One leg's count with its instant and span ([`ReadWire::taken`]).
type StampedCount = (i32, (Duration, Duration));

/// The wire times of one cmd 78 transaction at a link's baud.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct ReadWire {
    request: Duration,
    reply: Duration,
}

impl ReadWire {
    fn at(baud: u32) -> Self {
        let (request, reply) = link::transaction_s(link::READ_COMMAND, baud);
        Self {
            request: Duration::from_secs_f64(request),
            reply: Duration::from_secs_f64(reply),
        }
    }

    /// When a board took the counts of a transaction sent at `sent` whose reply ended at
    /// `end`, and the width of the span it can have taken them in: after its request landed
    /// and before its reply began, or the whole transaction on a link faster than its baud
    /// (a pseudo-terminal).
    fn taken(&self, sent: Duration, end: Duration) -> (Duration, Duration) {
        let took = end.saturating_sub(sent);
        // The wire times are rounded to whole nanoseconds: a transaction that took them
        // exactly must not read as one faster than its baud.
        let (lo, hi) = if took + Duration::from_micros(1) >= self.request + self.reply {
            let lo = sent + self.request;
            (lo, end.saturating_sub(self.reply).max(lo))
        } else {
            (sent, end.max(sent))
        };
        (lo + (hi - lo) / 2, hi - lo)
    }
}

/// What start-up found on one controller, and what it set.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BoardSetup {
    /// Packet serial address.
    pub address: u8,
    /// Cmd 21's text.
    pub version: String,
    /// The firmware it names, and the status width that gives.
    pub firmware: Firmware,
    /// Default duty accelerations (M1, M2) the board held, duty counts per second.
    pub found_duty_accel: (u32, u32),
    /// The default duty acceleration both channels run at now.
    pub duty_accel: u32,
}

impl BoardSetup {
    /// The board's facts from its version text and duty accelerations as found and as set.
    pub fn new(address: u8, version: String, found: (u32, u32), duty_accel: u32) -> Self {
        Self {
            address,
            firmware: Firmware::from_version_text(&version),
            version,
            found_duty_accel: found,
            duty_accel,
        }
    }

    /// Whether start-up changed the duty acceleration.
    pub fn changed_duty_accel(&self) -> bool {
        self.found_duty_accel != (self.duty_accel, self.duty_accel)
    }
}

impl std::fmt::Display for BoardSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "controller {:#04X}: {}",
            self.address,
            self.version.trim_end()
        )?;
        write!(f, " ({})", self.firmware)?;
        let (m1, m2) = self.found_duty_accel;
        if self.changed_duty_accel() {
            write!(
                f,
                "; duty accel M1 {m1}, M2 {m2} found, set to {}",
                self.duty_accel
            )
        } else {
            write!(f, "; duty accel {} as found", self.duty_accel)
        }
    }
}

impl<B: LegBus + ?Sized> LegBus for &mut B {
    fn read_counts_sampled(
        &mut self,
        now: &dyn Fn() -> Duration,
    ) -> Result<SampledCounts, BusError> {
        (**self).read_counts_sampled(now)
    }
    fn write_ramped_duties(
        &mut self,
        duties: &[i16; LEGS],
        accels: &[Option<u32>; LEGS],
    ) -> Result<(), BusError> {
        (**self).write_ramped_duties(duties, accels)
    }
    fn stop_all(&mut self) -> Result<(), BusError> {
        (**self).stop_all()
    }
    fn set_counts(&mut self, counts: &[i32; LEGS]) -> Result<(), BusError> {
        (**self).set_counts(counts)
    }
    fn arm_serial_timeout(&mut self, timeout: Duration) -> Result<(), BusError> {
        (**self).arm_serial_timeout(timeout)
    }
    fn set_up_boards(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError> {
        (**self).set_up_boards(duty_accel)
    }
    fn retries(&self) -> u64 {
        (**self).retries()
    }
}

/// One controller as the bus sees it: its address and the leg indices (0-based) of M1 and M2.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControllerSlot {
    /// Packet serial address.
    pub address: u8,
    /// Port it is on (for error messages).
    pub port: String,
    /// Leg index (0-based) of M1 and M2.
    pub legs: [usize; 2],
}

impl ControllerSlot {
    /// The slot for a controller of the config.
    pub fn from_config(c: &ControllerConfig) -> Self {
        Self {
            address: c.address,
            port: c.port.clone(),
            legs: [c.m1_leg - 1, c.m2_leg - 1],
        }
    }

    fn error(&self, op: BusOp, source: roboclaw_driver::Error) -> BusError {
        BusError::Controller {
            address: self.address,
            port: self.port.clone(),
            legs: [self.legs[0] + 1, self.legs[1] + 1],
            op,
            source,
        }
    }

    /// A read-back of cmd 81 that does not show the duty acceleration just set: the board
    /// kept another value, which the run must not rely on.
    fn check_kept(&self, read_back: (u32, u32), duty_accel: u32) -> Result<(), BusError> {
        if read_back == (duty_accel, duty_accel) {
            return Ok(());
        }
        Err(BusError::NotKept {
            address: self.address,
            port: self.port.clone(),
            legs: [self.legs[0] + 1, self.legs[1] + 1],
            wanted: duty_accel,
            read_back,
        })
    }

    fn pair<T: Copy>(&self, values: &[T; LEGS]) -> (T, T) {
        (values[self.legs[0]], values[self.legs[1]])
    }

    /// This controller's duty write: cmd 34 when both its legs ramp at the default duty
    /// acceleration, else cmd 54 with `default_accel` for a leg that gives none.
    fn duty_request(
        &self,
        duties: &[i16; LEGS],
        accels: &[Option<u32>; LEGS],
        default_accel: u32,
    ) -> Request {
        let (m1, m2) = self.pair(duties);
        match self.pair(accels) {
            (None, None) => Request::DutyM1M2 { m1, m2 },
            (a1, a2) => Request::DutyAccelM1M2 {
                m1_duty: m1,
                m1_accel: a1.unwrap_or(default_accel),
                m2_duty: m2,
                m2_accel: a2.unwrap_or(default_accel),
            },
        }
    }
}

/// The controllers of `config`, checked to cover every leg exactly once.
pub fn slots_from_config(config: &Config) -> Result<Vec<ControllerSlot>, BusError> {
    let slots: Vec<ControllerSlot> = config
        .controllers
        .iter()
        .map(ControllerSlot::from_config)
        .collect();
    let mut seen = [false; LEGS];
    for s in &slots {
        for &leg in &s.legs {
            match seen.get_mut(leg) {
                Some(flag) if !*flag => *flag = true,
                _ => {
                    return Err(BusError::Config(format!(
                        "leg {} is mapped twice or out of range",
                        leg + 1
                    )))
                }
            }
        }
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        return Err(BusError::Config(format!("leg {} has no controller", k + 1)));
    }
    Ok(slots)
}

/// Every controller behind one sync [`Client`], polled in turn.
#[derive(Debug)]
pub struct ClientBus<T> {
    client: Client<T>,
    slots: Vec<ControllerSlot>,
    /// `[link] pipelined_writes`: a cycle's duty writes go out as one burst.
    pipelined: bool,
    /// The burst's writes, kept so a cycle does not allocate.
    writes: Vec<(u8, Request)>,
    /// The default duty acceleration start-up sets (`[control] duty_accel`), sent with cmd 54
    /// for a leg that ramps at it beside one that does not.
    duty_accel: u32,
    /// Wire times of one cmd 78 transaction: a board takes its counts between its request
    /// landing and its reply starting.
    read_wire: ReadWire,
}

impl<T: Transport> ClientBus<T> {
    /// A bus over `client` for the controllers and leg mapping of `config`.
    pub fn new(client: Client<T>, config: &Config) -> Result<Self, BusError> {
        let slots = slots_from_config(config)?;
        Ok(Self {
            client,
            writes: Vec::with_capacity(slots.len()),
            slots,
            pipelined: config.link.pipelined_writes,
            duty_accel: config.control.duty_accel,
            read_wire: ReadWire::at(config.link.baud),
        })
    }

    /// The client, for commands outside the cycle (status, version).
    pub fn client_mut(&mut self) -> &mut Client<T> {
        &mut self.client
    }

    /// The controllers in poll order.
    pub fn slots(&self) -> &[ControllerSlot] {
        &self.slots
    }

    /// Gives back the client.
    pub fn into_client(self) -> Client<T> {
        self.client
    }
}

impl<T: Transport> LegBus for ClientBus<T> {
    /// Every controller's counts in turn, each stamped from `now` read around its
    /// transaction ([`ReadWire::taken`]).
    fn read_counts_sampled(
        &mut self,
        now: &dyn Fn() -> Duration,
    ) -> Result<SampledCounts, BusError> {
        let mut sampled = SampledCounts::default();
        for slot in &self.slots {
            let sent = now();
            // Both channels in one cmd 78 transaction, so they belong to one instant.
            let [m1, m2] = RoboClawEncoders::new(&mut self.client, slot.address)
                .read_counts()
                .map_err(|e| slot.error(BusOp::ReadEncoders, e))?;
            let (at, spread) = self.read_wire.taken(sent, now());
            for (leg, count) in slot.legs.into_iter().zip([m1, m2]) {
                sampled.counts[leg] = count;
                sampled.at[leg] = at;
                sampled.spread[leg] = spread;
            }
        }
        Ok(sampled)
    }

    fn write_ramped_duties(
        &mut self,
        duties: &[i16; LEGS],
        accels: &[Option<u32>; LEGS],
    ) -> Result<(), BusError> {
        let default_accel = self.duty_accel;
        if self.pipelined {
            // Duty set-points may be sent again, as a failed burst is.
            self.writes.clear();
            self.writes.extend(self.slots.iter().map(|slot| {
                (
                    slot.address,
                    slot.duty_request(duties, accels, default_accel),
                )
            }));
            return self
                .client
                .write_pipelined(&self.writes)
                .map_err(|e| self.slots[e.index].error(BusOp::WriteDuties, e.source));
        }
        for slot in &self.slots {
            let request = slot.duty_request(duties, accels, default_accel);
            self.client
                .write(slot.address, &request)
                .map_err(|e| slot.error(BusOp::WriteDuties, e))?;
        }
        Ok(())
    }

    fn stop_all(&mut self) -> Result<(), BusError> {
        let mut first = None;
        for slot in &self.slots {
            if let Err(e) = self.client.duty_m1m2(slot.address, 0, 0) {
                first.get_or_insert(slot.error(BusOp::Stop, e));
            }
        }
        first.map_or(Ok(()), Err)
    }

    fn set_counts(&mut self, counts: &[i32; LEGS]) -> Result<(), BusError> {
        for slot in &self.slots {
            let (m1, m2) = slot.pair(counts);
            let mut encoders = RoboClawEncoders::new(&mut self.client, slot.address);
            encoders
                .set_count(Channel::M1, m1)
                .and_then(|()| encoders.set_count(Channel::M2, m2))
                .map_err(|e| slot.error(BusOp::SetEncoders, e))?;
        }
        Ok(())
    }

    fn arm_serial_timeout(&mut self, timeout: Duration) -> Result<(), BusError> {
        for slot in &self.slots {
            self.client
                .set_serial_timeout(slot.address, timeout)
                .map_err(|e| slot.error(BusOp::ArmSerialTimeout, e))?;
        }
        Ok(())
    }

    fn set_up_boards(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError> {
        let cycle_timeout = self.client.timeout();
        self.client.set_timeout(cycle_timeout.max(SET_UP_TIMEOUT));
        let set_up = self.set_up_each(duty_accel);
        self.client.set_timeout(cycle_timeout);
        set_up
    }

    fn retries(&self) -> u64 {
        self.client.stats().retries
    }
}

impl<T: Transport> ClientBus<T> {
    fn set_up_each(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError> {
        let mut boards = Vec::with_capacity(self.slots.len());
        for slot in &self.slots {
            let a = slot.address;
            let version = self
                .client
                .read_version(a)
                .map_err(|e| slot.error(BusOp::ReadVersion, e))?;
            let c = &mut self.client;
            let mut accel = || -> Result<_, roboclaw_driver::Error> {
                let found = c.read_default_duty_accels(a)?;
                if found == (duty_accel, duty_accel) {
                    return Ok((found, found));
                }
                // Manual, cmds 68/69: the default acceleration of the duty commands 32-34.
                c.set_default_duty_accel(a, Motor::M1, duty_accel)?;
                c.set_default_duty_accel(a, Motor::M2, duty_accel)?;
                Ok((found, c.read_default_duty_accels(a)?))
            };
            let (found, now) = accel().map_err(|e| slot.error(BusOp::DutyAccel, e))?;
            slot.check_kept(now, duty_accel)?;
            boards.push(BoardSetup::new(a, version, found, duty_accel));
        }
        Ok(boards)
    }
}

/// The controllers on one port of a [`PortsBus`].
#[derive(Debug)]
struct PortGroup {
    client: AsyncClient,
    slots: Vec<ControllerSlot>,
    /// As [`ClientBus`]'s: the default duty acceleration start-up sets.
    duty_accel: u32,
    /// As [`ClientBus`]'s: one cmd 78 transaction's wire times.
    read_wire: ReadWire,
}

impl PortGroup {
    /// This port's legs' counts, each stamped as [`ClientBus`] stamps them.
    async fn read(
        &mut self,
        counts: &mut [Option<StampedCount>; LEGS],
        now: &dyn Fn() -> Duration,
    ) -> Result<(), BusError> {
        for slot in &self.slots {
            let sent = now();
            let (m1, m2) = self
                .client
                .read_encoders(slot.address)
                .await
                .map_err(|e| slot.error(BusOp::ReadEncoders, e))?;
            let taken = self.read_wire.taken(sent, now());
            counts[slot.legs[0]] = Some((m1, taken));
            counts[slot.legs[1]] = Some((m2, taken));
        }
        Ok(())
    }

    async fn write(
        &mut self,
        duties: &[i16; LEGS],
        accels: &[Option<u32>; LEGS],
    ) -> Result<(), BusError> {
        for slot in &self.slots {
            let request = slot.duty_request(duties, accels, self.duty_accel);
            self.client
                .write(slot.address, &request)
                .await
                .map_err(|e| slot.error(BusOp::WriteDuties, e))?;
        }
        Ok(())
    }

    async fn stop(&mut self) -> Result<(), BusError> {
        let mut first = None;
        for slot in &self.slots {
            if let Err(e) = self.client.duty_m1m2(slot.address, 0, 0).await {
                first.get_or_insert(slot.error(BusOp::Stop, e));
            }
        }
        first.map_or(Ok(()), Err)
    }

    async fn set_counts(&mut self, counts: &[i32; LEGS]) -> Result<(), BusError> {
        for slot in &self.slots {
            let (m1, m2) = slot.pair(counts);
            let result = match self.client.set_encoder_m1(slot.address, m1).await {
                Ok(()) => self.client.set_encoder_m2(slot.address, m2).await,
                Err(e) => Err(e),
            };
            result.map_err(|e| slot.error(BusOp::SetEncoders, e))?;
        }
        Ok(())
    }

    async fn set_up(
        &mut self,
        duty_accel: u32,
        boards: &mut Vec<BoardSetup>,
    ) -> Result<(), BusError> {
        let cycle_timeout = self.client.timeout();
        self.client.set_timeout(cycle_timeout.max(SET_UP_TIMEOUT));
        let set_up = self.set_up_each(duty_accel, boards).await;
        self.client.set_timeout(cycle_timeout);
        set_up
    }

    async fn set_up_each(
        &mut self,
        duty_accel: u32,
        boards: &mut Vec<BoardSetup>,
    ) -> Result<(), BusError> {
        for slot in &self.slots {
            let a = slot.address;
            let version = self
                .client
                .read_version(a)
                .await
                .map_err(|e| slot.error(BusOp::ReadVersion, e))?;
            let c = &mut self.client;
            let accel = async {
                let found = c.read_default_duty_accels(a).await?;
                if found == (duty_accel, duty_accel) {
                    return Ok((found, found));
                }
                c.set_default_duty_accel(a, Motor::M1, duty_accel).await?;
                c.set_default_duty_accel(a, Motor::M2, duty_accel).await?;
                Ok::<_, roboclaw_driver::Error>((found, c.read_default_duty_accels(a).await?))
            };
            let (found, now) = accel.await.map_err(|e| slot.error(BusOp::DutyAccel, e))?;
            slot.check_kept(now, duty_accel)?;
            boards.push(BoardSetup::new(a, version, found, duty_accel));
        }
        Ok(())
    }

    async fn arm(&mut self, timeout: Duration) -> Result<(), BusError> {
        for slot in &self.slots {
            self.client
                .set_serial_timeout(slot.address, timeout)
                .await
                .map_err(|e| slot.error(BusOp::ArmSerialTimeout, e))?;
        }
        Ok(())
    }
}

/// Runs `$op` on up to [`MAX_PORTS`] groups concurrently, each with its own element `$out` of
/// `$outs` (an array of [`MAX_PORTS`] places for what the port reads), and returns the first
/// error in port order (every port's operation runs to its end either way).
macro_rules! on_all_ports_into {
    ($bus:expr, $outs:expr, |$g:ident, $out:ident| $op:expr) => {{
        let [oa, ob, oc] = $outs;
        let mut groups = $bus.groups.iter_mut();
        let (a, b, c) = (groups.next(), groups.next(), groups.next());
        let (ra, rb, rc) = $bus.runtime.block_on(async {
            tokio::join!(
                async {
                    match a {
                        Some($g) => {
                            let $out = oa;
                            $op.await
                        }
                        None => Ok(()),
                    }
                },
                async {
                    match b {
                        Some($g) => {
                            let $out = ob;
                            $op.await
                        }
                        None => Ok(()),
                    }
                },
                async {
                    match c {
                        Some($g) => {
                            let $out = oc;
                            $op.await
                        }
                        None => Ok(()),
                    }
                },
            )
        });
        ra.and(rb).and(rc)
    }};
}

/// [`on_all_ports_into!`] for operations that read nothing back.
macro_rules! on_all_ports {
    ($bus:expr, |$g:ident| $op:expr) => {
        on_all_ports_into!($bus, [(), (), ()], |$g, _nothing| $op)
    };
}

/// Controllers on several ports, each port polled by its own [`AsyncClient`] concurrently on a
/// current-thread runtime the bus owns.
#[derive(Debug)]
pub struct PortsBus {
    runtime: tokio::runtime::Runtime,
    groups: Vec<PortGroup>,
}

impl PortsBus {
    /// Opens every distinct port of `config` at the link's baud, timeout and retries.
    pub fn open(config: &Config) -> Result<Self, BusError> {
        let slots = slots_from_config(config)?;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| BusError::Config(format!("cannot start the async runtime: {e}")))?;
        let mut ports: Vec<(String, Vec<ControllerSlot>)> = Vec::new();
        for slot in slots {
            match ports.iter_mut().find(|(p, _)| *p == slot.port) {
                Some((_, group)) => group.push(slot),
                None => ports.push((slot.port.clone(), vec![slot])),
            }
        }
        if ports.len() > MAX_PORTS {
            return Err(BusError::Config(format!(
                "{} ports given, at most {MAX_PORTS} are polled",
                ports.len()
            )));
        }
        let mut groups = Vec::with_capacity(ports.len());
        for (port, slots) in ports {
            // tokio-serial registers the port with the runtime's reactor: open inside it.
            let client = runtime.block_on(async {
                AsyncClient::builder()
                    .timeout(Duration::from_millis(config.link.timeout_ms))
                    .retries(config.link.retries)
                    .open(&port, config.link.baud)
            });
            let client = client.map_err(|e| slots[0].error(BusOp::Open, e))?;
            groups.push(PortGroup {
                client,
                slots,
                duty_accel: config.control.duty_accel,
                read_wire: ReadWire::at(config.link.baud),
            });
        }
        Ok(Self { runtime, groups })
    }

    /// Number of ports polled concurrently.
    pub fn port_count(&self) -> usize {
        self.groups.len()
    }
}

impl LegBus for PortsBus {
    fn read_counts_sampled(
        &mut self,
        now: &dyn Fn() -> Duration,
    ) -> Result<SampledCounts, BusError> {
        let mut parts: [[Option<StampedCount>; LEGS]; MAX_PORTS] = [[None; LEGS]; MAX_PORTS];
        on_all_ports_into!(self, &mut parts, |g, part| g.read(part, now))?;
        // Every leg belongs to exactly one port (checked at open), so one part has it.
        let mut sampled = SampledCounts::default();
        for leg in 0..LEGS {
            (sampled.counts[leg], (sampled.at[leg], sampled.spread[leg])) = parts
                .iter()
                .find_map(|p| p[leg])
                .ok_or_else(|| BusError::Config(format!("leg {} was read by no port", leg + 1)))?;
        }
        Ok(sampled)
    }

    fn write_ramped_duties(
        &mut self,
        duties: &[i16; LEGS],
        accels: &[Option<u32>; LEGS],
    ) -> Result<(), BusError> {
        on_all_ports!(self, |g| g.write(duties, accels))
    }

    fn stop_all(&mut self) -> Result<(), BusError> {
        on_all_ports!(self, |g| g.stop())
    }

    fn set_counts(&mut self, counts: &[i32; LEGS]) -> Result<(), BusError> {
        on_all_ports!(self, |g| g.set_counts(counts))
    }

    fn arm_serial_timeout(&mut self, timeout: Duration) -> Result<(), BusError> {
        on_all_ports!(self, |g| g.arm(timeout))
    }

    fn set_up_boards(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError> {
        let mut found: [Vec<BoardSetup>; MAX_PORTS] = Default::default();
        on_all_ports_into!(self, &mut found, |g, boards| g.set_up(duty_accel, boards))?;
        Ok(found.into_iter().flatten().collect())
    }

    fn retries(&self) -> u64 {
        self.groups.iter().map(|g| g.client.stats().retries).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn us(v: u64) -> Duration {
        Duration::from_micros(v)
    }

    #[test]
    fn a_read_is_stamped_in_the_middle_of_the_span_its_board_can_have_taken_it_in() {
        // At 115200 baud cmd 78 is 2 bytes out (173.6 µs) and 10 back (868.1 µs).
        let wire = ReadWire::at(115_200);
        let sent = us(10_000);
        // On time: the board took the counts as the request landed.
        let (at, spread) = wire.taken(sent, sent + us(1_042));
        assert!(spread < us(2), "{spread:?}");
        assert!(at.abs_diff(sent + us(174)) < us(2), "{at:?}");
        // Held 3 ms on the way out or back: either end of those 3 ms.
        let (at, spread) = wire.taken(sent, sent + us(4_042));
        assert!(spread.abs_diff(us(3_000)) < us(2), "{spread:?}");
        assert!(at.abs_diff(sent + us(1_674)) < us(2), "{at:?}");
        // Faster than the baud (a pseudo-terminal): anywhere in the transaction.
        let (at, spread) = wire.taken(sent, sent + us(150));
        assert_eq!((at, spread), (sent + us(75), us(150)));
    }
}
