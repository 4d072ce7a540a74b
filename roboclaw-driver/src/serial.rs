//! Sync transport over a serial port (`serialport`): raw 8N1 at the given baud.

use core::time::Duration;
use std::io::{self, Read, Write};

use serialport::{ClearBuffer, DataBits, FlowControl, Parity, SerialPort, StopBits};

use crate::transport::{classify_io, Transport, TransportError};

/// A serial port (USB CDC-ACM, UART or pty) as a [`Transport`].
pub struct SerialTransport {
    port: Box<dyn SerialPort>,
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
        Ok(SerialTransport { port })
    }

    /// Wraps a port opened elsewhere.
    pub fn from_port(port: Box<dyn SerialPort>) -> Self {
        SerialTransport { port }
    }
}

impl Transport for SerialTransport {
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.port.write_all(bytes).map_err(classify_io)?;
        self.port.flush().map_err(classify_io)
    }

    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        if buf.is_empty() {
            return Ok(0);
        }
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

    fn discard_input(&mut self) -> Result<(), TransportError> {
        self.port
            .clear(ClearBuffer::Input)
            .map_err(|e| classify_io(io::Error::from(e)))
    }
}
