//! Sync transport over a serial port (`serialport`): raw 8N1 at the given baud.

use core::time::Duration;
use std::io::{self, Read, Write};
use std::time::Instant;

use serialport::{ClearBuffer, DataBits, FlowControl, Parity, SerialPort, StopBits};

use crate::transport::{classify_io, Transport, TransportError};

/// Bits on the wire per byte of the 8N1 framing the ports are opened with: start, eight data
/// bits, stop.
pub const BITS_PER_BYTE: u32 = 10;

/// The baud rates a RoboClaw's packet serial modes offer (USB ports ignore the baud).
pub const BAUD_RATES: [u32; 8] = [
    2_400, 9_600, 19_200, 38_400, 57_600, 115_200, 230_400, 460_800,
];

/// Parses a baud rate a RoboClaw offers ([`BAUD_RATES`]), for a command line.
pub fn parse_baud(s: &str) -> Result<u32, String> {
    let baud: u32 = s.parse().map_err(|e| format!("not a baud rate: {e}"))?;
    if BAUD_RATES.contains(&baud) {
        Ok(baud)
    } else {
        let rates: Vec<String> = BAUD_RATES.iter().map(u32::to_string).collect();
        Err(format!(
            "a RoboClaw runs at one of {} baud",
            rates.join(", ")
        ))
    }
}

/// Wire time of `bytes` bytes at `baud`, in whole nanoseconds per byte (so that a frame takes
/// exactly as long as its bytes one by one).
pub fn wire_time(bytes: usize, baud: u32) -> Duration {
    let byte = u64::from(BITS_PER_BYTE) * 1_000_000_000 / u64::from(baud.max(1));
    Duration::from_nanos(byte.saturating_mul(bytes as u64))
}

/// A serial port (USB CDC-ACM, UART or pty) as a [`Transport`].
pub struct SerialTransport {
    port: Box<dyn SerialPort>,
    /// Wire time of one 8N1 byte at the port's baud rate.
    byte_time: Duration,
    /// When the last byte written will have left, as far as the baud rate says.
    line_free_at: Instant,
    /// Busy-wait window around a reply's expected last byte (0: always sleep).
    spin: Duration,
}

impl core::fmt::Debug for SerialTransport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SerialTransport")
            .field("port", &self.port.name())
            .finish()
    }
}

impl SerialTransport {
    /// Opens `path` raw, 8N1, no flow control, at `baud`.
    pub fn open(path: &str, baud: u32) -> Result<Self, TransportError> {
        let port = serialport::new(path, baud)
            .data_bits(DataBits::Eight)
            .parity(Parity::None)
            .stop_bits(StopBits::One)
            .flow_control(FlowControl::None)
            .open()
            .map_err(|e| TransportError::Io(io::Error::from(e)))?;
        Ok(Self::from_port(port))
    }

    /// Wraps a port opened elsewhere.
    pub fn from_port(port: Box<dyn SerialPort>) -> Self {
        // A port that cannot say its rate is taken as instant.
        let byte_time = port
            .baud_rate()
            .ok()
            .filter(|&b| b > 0)
            .map_or(Duration::ZERO, |b| wire_time(1, b));
        SerialTransport {
            port,
            byte_time,
            line_free_at: Instant::now(),
            spin: Duration::ZERO,
        }
    }

    /// The same port, busy-waiting for the last `spin` before a reply's last byte is due
    /// (and as long after) instead of sleeping: a sleeping reader wakes tens of µs after the
    /// byte on a busy or virtualised host, every transaction. The rest of a wait still sleeps,
    /// so it costs about twice `spin` of CPU time per transaction.
    pub fn with_spin(mut self, spin: Duration) -> Self {
        self.spin = spin;
        self
    }

    /// One read that waits at most `timeout`; `Ok(0)` when nothing came.
    fn read_within(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        self.port
            .set_timeout(timeout)
            .map_err(|e| classify_io(io::Error::from(e)))?;
        loop {
            return match self.port.read(buf) {
                // A tty read that returns nothing after poll said "readable" is a hang-up.
                Ok(0) => Err(TransportError::Disconnected),
                Ok(n) => Ok(n),
                Err(e) if e.kind() == io::ErrorKind::TimedOut => Ok(0),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => Err(classify_io(e)),
            };
        }
    }
}

impl Transport for SerialTransport {
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.port.write_all(bytes).map_err(classify_io)?;
        self.port.flush().map_err(classify_io)?;
        let now = Instant::now();
        self.line_free_at = self.line_free_at.max(now) + self.byte_time * bytes.len() as u32;
        Ok(())
    }

    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        if buf.is_empty() {
            return Ok(0);
        }
        if self.spin.is_zero() {
            return self.read_within(buf, timeout);
        }
        let start = Instant::now();
        let deadline = start + timeout;
        // The earliest the last wanted byte can land: after what was written has left and
        // the wanted bytes have come back, one byte time each.
        let due = self.line_free_at.max(start) + self.byte_time * buf.len() as u32;
        let spin_from = due.checked_sub(self.spin).unwrap_or(start).min(deadline);
        if spin_from > start {
            let n = self.read_within(buf, spin_from - start)?;
            if n > 0 {
                return Ok(n);
            }
        }
        let spin_until = (due + self.spin).min(deadline);
        loop {
            let n = self.read_within(buf, Duration::ZERO)?;
            let now = Instant::now();
            if n > 0 || now >= deadline {
                return Ok(n);
            }
            if now >= spin_until {
                return self.read_within(buf, deadline - now);
            }
        }
    }

    fn discard_input(&mut self) -> Result<(), TransportError> {
        self.port
            .clear(ClearBuffer::Input)
            .map_err(|e| classify_io(io::Error::from(e)))
    }
}
