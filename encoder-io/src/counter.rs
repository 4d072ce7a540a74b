//! What an encoder counter is: read a count, set or reset it, and difference counts that wrap.

use std::convert::Infallible;
use std::fmt;

use crate::channel::Channel;

/// The category of a counter error, so callers branch on kinds rather than on strings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The device did not answer in time.
    Timeout,
    /// An answer arrived but failed its integrity check (CRC, length).
    Corrupted,
    /// The device answered but refused or did not acknowledge the request.
    Rejected,
    /// The link to the device is gone (port closed, device unplugged).
    Disconnected,
    /// Anything else; the error's own type says more.
    Other,
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ErrorKind::Timeout => "encoder counter timed out",
            ErrorKind::Corrupted => "encoder counter answer was corrupted",
            ErrorKind::Rejected => "encoder counter rejected the request",
            ErrorKind::Disconnected => "encoder counter is disconnected",
            ErrorKind::Other => "encoder counter failed",
        })
    }
}

impl std::error::Error for ErrorKind {}

/// An error of an encoder counter implementation.
pub trait Error: fmt::Debug {
    /// The category of this error.
    fn kind(&self) -> ErrorKind;
}

impl Error for ErrorKind {
    fn kind(&self) -> ErrorKind {
        *self
    }
}

impl Error for Infallible {
    fn kind(&self) -> ErrorKind {
        match *self {}
    }
}

/// Names the error type of a counter, shared by [`EncoderCounter`] and [`DualEncoderCounter`].
pub trait ErrorType {
    /// The error the counter's operations return.
    type Error: Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &mut T {
    type Error = T::Error;
}

/// A single encoder counter.
///
/// Counts are `i32` and wrap: a counter that passes `i32::MAX` continues at `i32::MIN`.
/// Use [`delta`] to difference two readings.
pub trait EncoderCounter: ErrorType {
    /// The current count.
    fn read_count(&mut self) -> Result<i32, Self::Error>;

    /// Makes the current position read as `count`.
    fn set_count(&mut self, count: i32) -> Result<(), Self::Error>;

    /// Makes the current position read as 0.
    fn reset(&mut self) -> Result<(), Self::Error> {
        self.set_count(0)
    }
}

impl<T: EncoderCounter + ?Sized> EncoderCounter for &mut T {
    fn read_count(&mut self) -> Result<i32, Self::Error> {
        T::read_count(self)
    }

    fn set_count(&mut self, count: i32) -> Result<(), Self::Error> {
        T::set_count(self, count)
    }

    fn reset(&mut self) -> Result<(), Self::Error> {
        T::reset(self)
    }
}

/// Two encoder counters read together in one transaction, so both counts belong to one instant.
pub trait DualEncoderCounter: ErrorType {
    /// Both counts, M1 first.
    fn read_counts(&mut self) -> Result<[i32; 2], Self::Error>;

    /// Makes `channel`'s current position read as `count`.
    fn set_count(&mut self, channel: Channel, count: i32) -> Result<(), Self::Error>;

    /// Makes both current positions read as 0.
    fn reset_counts(&mut self) -> Result<(), Self::Error> {
        for channel in Channel::BOTH {
            self.set_count(channel, 0)?;
        }
        Ok(())
    }
}

impl<T: DualEncoderCounter + ?Sized> DualEncoderCounter for &mut T {
    fn read_counts(&mut self) -> Result<[i32; 2], Self::Error> {
        T::read_counts(self)
    }

    fn set_count(&mut self, channel: Channel, count: i32) -> Result<(), Self::Error> {
        T::set_count(self, channel, count)
    }

    fn reset_counts(&mut self) -> Result<(), Self::Error> {
        T::reset_counts(self)
    }
}

/// Counts moved from `prev` to `now`, taking the shorter way round the i32 wrap.
///
/// Correct as long as the counter moved less than 2³¹ counts between the two readings.
pub fn delta(prev: i32, now: i32) -> i64 {
    i64::from(now.wrapping_sub(prev))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delta_of_plain_moves_is_the_difference() {
        assert_eq!(delta(100, 350), 250);
        assert_eq!(delta(350, 100), -250);
        assert_eq!(delta(-5, 5), 10);
    }

    #[test]
    fn delta_across_the_positive_wrap_is_small_and_positive() {
        assert_eq!(delta(i32::MAX - 2, i32::MIN + 3), 6);
    }

    #[test]
    fn delta_across_the_negative_wrap_is_small_and_negative() {
        assert_eq!(delta(i32::MIN + 1, i32::MAX - 1), -3);
    }

    #[test]
    fn error_kind_is_its_own_kind() {
        assert_eq!(ErrorKind::Timeout.kind(), ErrorKind::Timeout);
        assert_eq!(
            ErrorKind::Rejected.to_string(),
            "encoder counter rejected the request"
        );
    }

    proptest::proptest! {
        #[test]
        fn delta_undoes_a_wrapping_move(start: i32, step in -(1i64 << 31) + 1..(1i64 << 31)) {
            let moved = i32::try_from(step).unwrap();
            let now = start.wrapping_add(moved);
            proptest::prop_assert_eq!(delta(start, now), step);
        }
    }
}
