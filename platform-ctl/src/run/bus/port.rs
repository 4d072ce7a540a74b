//! The bus operations on one port, written once for both clients: [`ClientBus`] runs them on
//! its sync client (each completes when first polled), [`PortsBus`] on each port's async
//! client, the ports concurrently.
//!
//! [`ClientBus`]: super::ClientBus
//! [`PortsBus`]: super::PortsBus

use std::time::Duration;

use roboclaw_driver::{AsyncClient, Client, Error, Request, Transport};

use crate::pose::LEGS;
use crate::run::bus::slot::ControllerSlot;
use crate::run::bus::{BoardSetup, BusError, BusOp, SampledCounts, SET_UP_TIMEOUT};
use encoder_io::SampleWindow;

/// The driver's transactions the bus's operations are made of, as either client has them.
///
/// The sync client's futures block and finish when first polled: they are only run by
/// [`ClientBus`](super::ClientBus), never on a runtime.
pub(super) trait PortClient {
    /// Cmd 78: both encoder counts.
    async fn read_encoders(&mut self, address: u8) -> Result<(i32, i32), Error>;
    /// Cmd 21: the firmware version text.
    async fn read_version(&mut self, address: u8) -> Result<String, Error>;
    /// Cmd 81: the default duty accelerations (M1, M2).
    async fn read_default_duty_accels(&mut self, address: u8) -> Result<(u32, u32), Error>;
    /// Cmd 14: arms the serial watchdog.
    async fn set_serial_timeout(&mut self, address: u8, timeout: Duration) -> Result<(), Error>;
    /// Any write, expecting its ack.
    async fn write(&mut self, address: u8, request: &Request) -> Result<(), Error>;
    /// Reply timeout per attempt.
    fn timeout(&self) -> Duration;
    /// Sets the reply timeout per attempt.
    fn set_timeout(&mut self, timeout: Duration);
    /// Retries spent so far.
    fn retries(&self) -> u64;
}

impl<T: Transport> PortClient for Client<T> {
    async fn read_encoders(&mut self, address: u8) -> Result<(i32, i32), Error> {
        Client::read_encoders(self, address)
    }
    async fn read_version(&mut self, address: u8) -> Result<String, Error> {
        Client::read_version(self, address)
    }
    async fn read_default_duty_accels(&mut self, address: u8) -> Result<(u32, u32), Error> {
        Client::read_default_duty_accels(self, address)
    }
    async fn set_serial_timeout(&mut self, address: u8, timeout: Duration) -> Result<(), Error> {
        Client::set_serial_timeout(self, address, timeout)
    }
    async fn write(&mut self, address: u8, request: &Request) -> Result<(), Error> {
        Client::write(self, address, request)
    }
    fn timeout(&self) -> Duration {
        Client::timeout(self)
    }
    fn set_timeout(&mut self, timeout: Duration) {
        Client::set_timeout(self, timeout);
    }
    fn retries(&self) -> u64 {
        self.stats().retries
    }
}

impl PortClient for AsyncClient {
    async fn read_encoders(&mut self, address: u8) -> Result<(i32, i32), Error> {
        AsyncClient::read_encoders(self, address).await
    }
    async fn read_version(&mut self, address: u8) -> Result<String, Error> {
        AsyncClient::read_version(self, address).await
    }
    async fn read_default_duty_accels(&mut self, address: u8) -> Result<(u32, u32), Error> {
        AsyncClient::read_default_duty_accels(self, address).await
    }
    async fn set_serial_timeout(&mut self, address: u8, timeout: Duration) -> Result<(), Error> {
        AsyncClient::set_serial_timeout(self, address, timeout).await
    }
    async fn write(&mut self, address: u8, request: &Request) -> Result<(), Error> {
        AsyncClient::write(self, address, request).await
    }
    fn timeout(&self) -> Duration {
        AsyncClient::timeout(self)
    }
    fn set_timeout(&mut self, timeout: Duration) {
        AsyncClient::set_timeout(self, timeout);
    }
    fn retries(&self) -> u64 {
        self.stats().retries
    }
}

/// The controllers on one port and the client that reaches them.
#[derive(Debug)]
pub(super) struct Port<C> {
    pub(super) client: C,
    pub(super) slots: Vec<ControllerSlot>,
    /// The default duty acceleration start-up sets (`[control] duty_accel`), sent with cmd 54
    /// for a leg that ramps at it beside one that does not.
    pub(super) duty_accel: u32,
    /// Wire times of one cmd 78 transaction: a board takes its counts between its request
    /// landing and its reply starting.
    pub(super) read_wire: SampleWindow,
}

impl<C: PortClient> Port<C> {
    /// This port's legs' counts (the other legs' left at 0), each controller's stamped from
    /// `now` read around its transaction ([`SampleWindow::taken`]).
    pub(super) async fn read(
        &mut self,
        now: &dyn Fn() -> Duration,
    ) -> Result<SampledCounts, BusError> {
        let mut sampled = SampledCounts::default();
        for slot in &self.slots {
            let sent = now();
            // Both channels in one cmd 78 transaction, so they belong to one instant.
            let (m1, m2) = self
                .client
                .read_encoders(slot.address)
                .await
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

    /// This port's duty writes, one controller after the other.
    pub(super) async fn write(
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

    /// Duty 0 to every controller of this port, the first failure reported after all tried.
    pub(super) async fn stop(&mut self) -> Result<(), BusError> {
        let mut first = None;
        for slot in &self.slots {
            let stop = Request::DutyM1M2 { m1: 0, m2: 0 };
            if let Err(e) = self.client.write(slot.address, &stop).await {
                first.get_or_insert(slot.error(BusOp::Stop, e));
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// Sets this port's legs' counts, M1 (cmd 22) then M2 (cmd 23) on each controller.
    pub(super) async fn set_counts(&mut self, counts: &[i32; LEGS]) -> Result<(), BusError> {
        for slot in &self.slots {
            let (m1, m2) = slot.pair(counts);
            for request in [Request::SetEncoderM1(m1), Request::SetEncoderM2(m2)] {
                self.client
                    .write(slot.address, &request)
                    .await
                    .map_err(|e| slot.error(BusOp::SetEncoders, e))?;
            }
        }
        Ok(())
    }

    /// Arms the serial watchdog of every controller of this port.
    pub(super) async fn arm(&mut self, timeout: Duration) -> Result<(), BusError> {
        for slot in &self.slots {
            self.client
                .set_serial_timeout(slot.address, timeout)
                .await
                .map_err(|e| slot.error(BusOp::ArmSerialTimeout, e))?;
        }
        Ok(())
    }

    /// Start-up of this port's controllers, at least [`SET_UP_TIMEOUT`] per reply; the
    /// cycle's timeout is back in force afterwards, failed or not.
    pub(super) async fn set_up(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError> {
        let cycle_timeout = self.client.timeout();
        self.client.set_timeout(cycle_timeout.max(SET_UP_TIMEOUT));
        let set_up = self.set_up_each(duty_accel).await;
        self.client.set_timeout(cycle_timeout);
        set_up
    }

    async fn set_up_each(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError> {
        let mut boards = Vec::with_capacity(self.slots.len());
        for slot in &self.slots {
            let a = slot.address;
            let version = self
                .client
                .read_version(a)
                .await
                .map_err(|e| slot.error(BusOp::ReadVersion, e))?;
            let (found, now) = set_default_duty_accel(&mut self.client, a, duty_accel)
                .await
                .map_err(|e| slot.error(BusOp::DutyAccel, e))?;
            slot.check_kept(now, duty_accel)?;
            boards.push(BoardSetup::new(a, version, found, duty_accel));
        }
        Ok(boards)
    }

    /// Retries spent on this port so far.
    pub(super) fn retries(&self) -> u64 {
        self.client.retries()
    }
}

/// Sets both channels' default duty acceleration to `duty_accel` where cmd 81 shows another,
/// and reads it back: (as found, as read back).
async fn set_default_duty_accel<C: PortClient>(
    client: &mut C,
    address: u8,
    duty_accel: u32,
) -> Result<((u32, u32), (u32, u32)), Error> {
    let found = client.read_default_duty_accels(address).await?;
    if found == (duty_accel, duty_accel) {
        return Ok((found, found));
    }
    // Manual, cmds 68/69: the default acceleration of the duty commands 32-34.
    for request in [
        Request::SetDefaultDutyAccelM1(duty_accel),
        Request::SetDefaultDutyAccelM2(duty_accel),
    ] {
        client.write(address, &request).await?;
    }
    Ok((found, client.read_default_duty_accels(address).await?))
}
