//! The byte transport under the host client: write, read with a deadline, discard input, and
//! the time its reads wait on (a [`crate::clock::Clock`]'s).

use core::time::Duration;
use std::io;

use crate::clock::wall_clock_now;

/// What a transport failure was; callers branch on this.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum TransportErrorKind {
    /// The port reported an I/O error.
    Io,
    /// The port went away (unplugged, hung up, closed by the other side).
    Disconnected,
}

/// A failure of the port itself (not of the protocol).
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// An I/O error, keeping its `io::ErrorKind` (its message is this error's message).
    #[error("{0}")]
    Io(io::Error),
    /// The port went away.
    #[error("port disconnected")]
    Disconnected,
}

impl From<io::Error> for TransportError {
    fn from(e: io::Error) -> Self {
        TransportError::Io(e)
    }
}

impl TransportError {
    /// The kind of failure.
    pub fn kind(&self) -> TransportErrorKind {
        match self {
            TransportError::Io(_) => TransportErrorKind::Io,
            TransportError::Disconnected => TransportErrorKind::Disconnected,
        }
    }

    /// The underlying `io::ErrorKind`, for an I/O error.
    pub fn io_kind(&self) -> Option<io::ErrorKind> {
        match self {
            TransportError::Io(e) => Some(e.kind()),
            TransportError::Disconnected => None,
        }
    }
}

/// A half-duplex byte link to one or more controllers.
pub trait Transport {
    /// Sends all of `bytes`.
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError>;
    /// Reads what has arrived into `buf`, waiting at most `timeout` for the first byte;
    /// `Ok(0)` means nothing arrived in time.
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError>;
    /// Drops every byte received and not yet read.
    fn discard_input(&mut self) -> Result<(), TransportError>;

    /// The current time on the clock this transport's reads wait on, since an arbitrary epoch.
    ///
    /// The client measures every reply deadline and drain interval on it, so a transport in
    /// virtual time (a simulated bus, a scripted mock) overrides it with that time, and a
    /// client over it is exactly deterministic: its timeouts are what it asked for, not the
    /// wall clock's jitter. The default is the monotonic wall clock (see [`wall_clock_now`]),
    /// right for a real port whose reads block in real time. A transport that wraps another
    /// must forward this, or its client would time out on the wrong clock.
    fn now(&self) -> Duration {
        wall_clock_now()
    }
}

/// A borrowed or boxed transport is the transport inside, clock included.
macro_rules! forward_transport {
    ($($outer:ty),*) => {$(
        impl<T: Transport + ?Sized> Transport for $outer {
            fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
                (**self).write_all(bytes)
            }
            fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
                (**self).read(buf, timeout)
            }
            fn discard_input(&mut self) -> Result<(), TransportError> {
                (**self).discard_input()
            }
            fn now(&self) -> Duration {
                (**self).now()
            }
        }
    )*};
}

forward_transport!(&mut T, Box<T>);

/// Maps an I/O error of a serial port: hang-ups become [`TransportError::Disconnected`].
///
/// A port whose other end has gone (a pty whose master was closed because the emulator was
/// killed, an unplugged USB adapter) fails with EIO or ENXIO, or poll reports a hang-up
/// (`BrokenPipe`). `serialport` passes some of these on without their errno, as an
/// `ErrorKind::Other` carrying only the errno's text (its `tcflush` and `poll` paths), so that
/// text is recognised as well.
pub(crate) fn classify_io(e: io::Error) -> TransportError {
    if is_hang_up(&e) {
        TransportError::Disconnected
    } else {
        TransportError::Io(e)
    }
}

/// EIO: what a tty read or flush returns once the other side of a pty is gone.
const EIO: i32 = 5;
/// ENXIO: the device no longer exists.
const ENXIO: i32 = 6;
/// The texts of EIO and ENXIO (`strerror`, as `serialport` reports them without the errno).
const HANG_UP_TEXTS: [&str; 2] = ["I/O error", "No such device or address"];

fn is_hang_up(e: &io::Error) -> bool {
    match e.kind() {
        io::ErrorKind::BrokenPipe | io::ErrorKind::NotConnected | io::ErrorKind::UnexpectedEof => {
            true
        }
        _ if matches!(e.raw_os_error(), Some(EIO | ENXIO)) => true,
        io::ErrorKind::Other if e.raw_os_error().is_none() => e
            .get_ref()
            .is_some_and(|inner| HANG_UP_TEXTS.contains(&inner.to_string().as_str())),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A transport whose clock stands still at a given time.
    struct StoppedClock(Duration);

    impl Transport for StoppedClock {
        fn write_all(&mut self, _bytes: &[u8]) -> Result<(), TransportError> {
            Ok(())
        }
        fn read(&mut self, _buf: &mut [u8], _timeout: Duration) -> Result<usize, TransportError> {
            Ok(0)
        }
        fn discard_input(&mut self) -> Result<(), TransportError> {
            Ok(())
        }
        fn now(&self) -> Duration {
            self.0
        }
    }

    #[test]
    fn a_borrowed_or_boxed_transport_keeps_the_clock_of_the_one_inside() {
        let at = Duration::from_millis(1234);
        let mut inner = StoppedClock(at);
        assert_eq!(Transport::now(&&mut inner), at);
        let boxed: Box<dyn Transport> = Box::new(StoppedClock(at));
        assert_eq!(Transport::now(&boxed), at);
    }

    #[test]
    fn the_default_clock_is_the_monotonic_wall_clock() {
        struct Wall;
        impl Transport for Wall {
            fn write_all(&mut self, _bytes: &[u8]) -> Result<(), TransportError> {
                Ok(())
            }
            fn read(
                &mut self,
                _buf: &mut [u8],
                _timeout: Duration,
            ) -> Result<usize, TransportError> {
                Ok(0)
            }
            fn discard_input(&mut self) -> Result<(), TransportError> {
                Ok(())
            }
        }
        let before = Wall.now();
        std::thread::sleep(Duration::from_millis(2));
        let after = Wall.now();
        assert!(
            after >= before + Duration::from_millis(2),
            "{before:?} then {after:?}"
        );
    }

    #[test]
    fn hang_up_errors_are_disconnections_and_others_stay_io_errors() {
        for gone in [
            io::Error::from_raw_os_error(EIO),
            io::Error::from_raw_os_error(ENXIO),
            io::Error::from(io::ErrorKind::BrokenPipe),
            io::Error::other("I/O error"),
        ] {
            assert_eq!(classify_io(gone).kind(), TransportErrorKind::Disconnected);
        }
        for other in [
            io::Error::from(io::ErrorKind::PermissionDenied),
            io::Error::other("Invalid argument"),
        ] {
            assert_eq!(classify_io(other).kind(), TransportErrorKind::Io);
        }
    }
}
