//! Every controller behind one sync client: a TTL bus, a single pty, or the bench's in-memory
//! transport.

use std::future::Future;
use std::time::Duration;

use futures_util::FutureExt;
use roboclaw_driver::{Client, Request, Transport};

use crate::config::Config;
use crate::pose::LEGS;
use crate::run::bus::port::Port;
use crate::run::bus::slot::{read_window, slots_from_config, ControllerSlot};
use crate::run::bus::{BoardSetup, BusError, BusOp, CyclicBus, HardwareLifecycle, SampledCounts};

/// Every controller behind one sync [`Client`], polled in turn.
#[derive(Debug)]
pub struct ClientBus<T> {
    port: Port<Client<T>>,
    /// `[link] pipelined_writes`: a cycle's duty writes go out as one burst.
    pipelined: bool,
    /// The burst's writes, kept so a cycle does not allocate.
    writes: Vec<(u8, Request)>,
}

/// The outcome of a port operation on the sync client, which does all its work, blocking,
/// when first polled.
fn run_sync<T>(operation: impl Future<Output = T>) -> T {
    operation
        .now_or_never()
        .expect("an operation on the sync client finishes when first polled")
}

impl<T: Transport> ClientBus<T> {
    /// A bus over `client` for the controllers and leg mapping of `config`.
    pub fn new(client: Client<T>, config: &Config) -> Result<Self, BusError> {
        let slots = slots_from_config(config)?;
        Ok(Self {
            writes: Vec::with_capacity(slots.len()),
            port: Port {
                client,
                slots,
                duty_accel: config.control.duty_accel,
                read_wire: read_window(config.link.baud),
            },
            pipelined: config.link.pipelined_writes,
        })
    }

    /// The client, for commands outside the cycle (status, version).
    pub fn client_mut(&mut self) -> &mut Client<T> {
        &mut self.port.client
    }

    /// The controllers in poll order.
    pub fn slots(&self) -> &[ControllerSlot] {
        &self.port.slots
    }

    /// Gives back the client.
    pub fn into_client(self) -> Client<T> {
        self.port.client
    }
}

impl<T: Transport> HardwareLifecycle for ClientBus<T> {
    fn set_up_boards(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError> {
        run_sync(self.port.set_up(duty_accel))
    }

    fn arm_serial_timeout(&mut self, timeout: Duration) -> Result<(), BusError> {
        run_sync(self.port.arm(timeout))
    }

    fn set_counts(&mut self, counts: &[i32; LEGS]) -> Result<(), BusError> {
        run_sync(self.port.set_counts(counts))
    }

    fn stop_all(&mut self) -> Result<(), BusError> {
        run_sync(self.port.stop())
    }
}

impl<T: Transport> CyclicBus for ClientBus<T> {
    /// Every controller's counts in turn, each stamped from `now` read around its
    /// transaction.
    fn read_counts_sampled(
        &mut self,
        now: &dyn Fn() -> Duration,
    ) -> Result<SampledCounts, BusError> {
        run_sync(self.port.read(now))
    }

    fn write_ramped_duties(
        &mut self,
        duties: &[i16; LEGS],
        accels: &[Option<u32>; LEGS],
    ) -> Result<(), BusError> {
        if !self.pipelined {
            return run_sync(self.port.write(duties, accels));
        }
        // Duty set-points may be sent again, as a failed burst is.
        let port = &mut self.port;
        self.writes.clear();
        self.writes.extend(port.slots.iter().map(|slot| {
            (
                slot.address,
                slot.duty_request(duties, accels, port.duty_accel),
            )
        }));
        port.client
            .write_pipelined(&self.writes)
            .map_err(|e| port.slots[e.index].error(BusOp::WriteDuties, e.source))
    }

    fn retries(&self) -> u64 {
        self.port.retries()
    }
}
