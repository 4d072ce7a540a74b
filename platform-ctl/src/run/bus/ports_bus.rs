//! Controllers on several ports, each port polled by its own async client, all at once.

use std::future::Future;
use std::time::Duration;

use futures_util::future::join_all;
use roboclaw_driver::AsyncClient;

use crate::config::Config;
use crate::pose::LEGS;
use crate::run::bus::port::Port;
use crate::run::bus::slot::{read_window, slots_from_config, ControllerSlot};
use crate::run::bus::{BoardSetup, BusError, BusOp, CyclicBus, HardwareLifecycle, SampledCounts};

/// Most ports a [`PortsBus`] polls: six legs on two-channel controllers need three.
pub const MAX_PORTS: usize = 3;

/// Controllers on several ports, each port polled by its own [`AsyncClient`] concurrently on a
/// current-thread runtime the bus owns.
#[derive(Debug)]
pub struct PortsBus {
    runtime: tokio::runtime::Runtime,
    ports: Vec<Port<AsyncClient>>,
}

impl PortsBus {
    /// Opens every distinct port of `config` at the link's baud, timeout and retries.
    pub fn open(config: &Config) -> Result<Self, BusError> {
        let slots = slots_from_config(config)?;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| BusError::Config(format!("cannot start the async runtime: {e}")))?;
        let mut by_port: Vec<(String, Vec<ControllerSlot>)> = Vec::new();
        for slot in slots {
            match by_port.iter_mut().find(|(p, _)| *p == slot.port) {
                Some((_, group)) => group.push(slot),
                None => by_port.push((slot.port.clone(), vec![slot])),
            }
        }
        if by_port.len() > MAX_PORTS {
            return Err(BusError::Config(format!(
                "{} ports given, at most {MAX_PORTS} are polled",
                by_port.len()
            )));
        }
        let mut ports = Vec::with_capacity(by_port.len());
        for (path, slots) in by_port {
            // tokio-serial registers the port with the runtime's reactor: open inside it.
            let client = runtime.block_on(async {
                AsyncClient::builder()
                    .timeout(Duration::from_millis(config.link.timeout_ms))
                    .retries(config.link.retries)
                    .open(&path, config.link.baud)
            });
            let client = client.map_err(|e| slots[0].error(BusOp::Open, e))?;
            ports.push(Port {
                client,
                slots,
                duty_accel: config.control.duty_accel,
                read_wire: read_window(config.link.baud),
            });
        }
        Ok(Self { runtime, ports })
    }

    /// Number of ports polled concurrently.
    pub fn port_count(&self) -> usize {
        self.ports.len()
    }

    /// Runs `op` on every port concurrently and gives what each gave, in port order; the
    /// first error in port order when any failed (every port's operation runs to its end
    /// either way).
    fn on_every_port<'a, R, F>(
        &'a mut self,
        op: impl FnMut(&'a mut Port<AsyncClient>) -> F,
    ) -> Result<Vec<R>, BusError>
    where
        F: Future<Output = Result<R, BusError>> + 'a,
    {
        let runs = join_all(self.ports.iter_mut().map(op));
        self.runtime.block_on(runs).into_iter().collect()
    }
}

impl HardwareLifecycle for PortsBus {
    fn set_up_boards(&mut self, duty_accel: u32) -> Result<Vec<BoardSetup>, BusError> {
        let found = self.on_every_port(|p| p.set_up(duty_accel))?;
        Ok(found.into_iter().flatten().collect())
    }

    fn arm_serial_timeout(&mut self, timeout: Duration) -> Result<(), BusError> {
        self.on_every_port(|p| p.arm(timeout)).map(drop)
    }

    fn set_counts(&mut self, counts: &[i32; LEGS]) -> Result<(), BusError> {
        self.on_every_port(|p| p.set_counts(counts)).map(drop)
    }

    fn stop_all(&mut self) -> Result<(), BusError> {
        self.on_every_port(|p| p.stop()).map(drop)
    }
}

impl CyclicBus for PortsBus {
    fn read_counts_sampled(
        &mut self,
        now: &dyn Fn() -> Duration,
    ) -> Result<SampledCounts, BusError> {
        let parts = self.on_every_port(|p| p.read(now))?;
        // Every leg belongs to exactly one port (checked at open): each takes its legs' part.
        let mut sampled = SampledCounts::default();
        for (port, part) in self.ports.iter().zip(&parts) {
            for leg in port.slots.iter().flat_map(|s| s.legs) {
                sampled.counts[leg] = part.counts[leg];
                sampled.at[leg] = part.at[leg];
                sampled.spread[leg] = part.spread[leg];
            }
        }
        Ok(sampled)
    }

    fn write_ramped_duties(
        &mut self,
        duties: &[i16; LEGS],
        accels: &[Option<u32>; LEGS],
    ) -> Result<(), BusError> {
        self.on_every_port(|p| p.write(duties, accels)).map(drop)
    }

    fn retries(&self) -> u64 {
        self.ports.iter().map(Port::retries).sum()
    }
}
