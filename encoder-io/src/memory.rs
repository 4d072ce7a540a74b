//! In-memory counters for tests of code that reads encoders, with injectable faults.

use crate::channel::Channel;
use crate::counter::{DualEncoderCounter, EncoderCounter, ErrorKind, ErrorType};

/// A pair of counters held in memory; a test moves them with [`MemoryDualCounter::advance`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MemoryDualCounter {
    counts: [i32; 2],
    fail_next: Option<ErrorKind>,
    transactions: u64,
}

impl MemoryDualCounter {
    /// A pair starting at the given counts, M1 first.
    pub fn new(counts: [i32; 2]) -> Self {
        Self {
            counts,
            fail_next: None,
            transactions: 0,
        }
    }

    /// Moves `channel` by `counts`, wrapping like the hardware counter.
    pub fn advance(&mut self, channel: Channel, counts: i32) {
        let c = &mut self.counts[channel.index()];
        *c = c.wrapping_add(counts);
    }

    /// The counts as they are, without a transaction.
    pub fn counts(&self) -> [i32; 2] {
        self.counts
    }

    /// Makes the next operation fail with `kind` (and leave the counts untouched).
    pub fn fail_next(&mut self, kind: ErrorKind) {
        self.fail_next = Some(kind);
    }

    /// Operations attempted so far, failed ones included.
    pub fn transactions(&self) -> u64 {
        self.transactions
    }

    fn begin(&mut self) -> Result<(), ErrorKind> {
        self.transactions += 1;
        match self.fail_next.take() {
            Some(kind) => Err(kind),
            None => Ok(()),
        }
    }
}

impl ErrorType for MemoryDualCounter {
    type Error = ErrorKind;
}

impl DualEncoderCounter for MemoryDualCounter {
    fn read_counts(&mut self) -> Result<[i32; 2], ErrorKind> {
        self.begin()?;
        Ok(self.counts)
    }

    fn set_count(&mut self, channel: Channel, count: i32) -> Result<(), ErrorKind> {
        self.begin()?;
        self.counts[channel.index()] = count;
        Ok(())
    }

    fn reset_counts(&mut self) -> Result<(), ErrorKind> {
        // One transaction, like the controller's reset-both command.
        self.begin()?;
        self.counts = [0, 0];
        Ok(())
    }
}

/// A single counter held in memory.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MemoryCounter {
    inner: MemoryDualCounter,
}

impl MemoryCounter {
    /// A counter starting at `count`.
    pub fn new(count: i32) -> Self {
        Self {
            inner: MemoryDualCounter::new([count, 0]),
        }
    }

    /// Moves the counter by `counts`, wrapping.
    pub fn advance(&mut self, counts: i32) {
        self.inner.advance(Channel::M1, counts);
    }

    /// Makes the next operation fail with `kind`.
    pub fn fail_next(&mut self, kind: ErrorKind) {
        self.inner.fail_next(kind);
    }
}

impl ErrorType for MemoryCounter {
    type Error = ErrorKind;
}

impl EncoderCounter for MemoryCounter {
    fn read_count(&mut self) -> Result<i32, ErrorKind> {
        Ok(self.inner.read_counts()?[Channel::M1.index()])
    }

    fn set_count(&mut self, count: i32) -> Result<(), ErrorKind> {
        self.inner.set_count(Channel::M1, count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::counter::{delta, Error};

    #[test]
    fn advancing_past_i32_max_wraps_and_delta_sees_the_true_move() {
        let mut counter = MemoryCounter::new(i32::MAX - 10);
        let before = counter.read_count().unwrap();
        counter.advance(25);
        let after = counter.read_count().unwrap();
        assert_eq!(after, i32::MIN + 14);
        assert_eq!(delta(before, after), 25);
    }

    #[test]
    fn reset_makes_the_counter_read_zero() {
        let mut counter = MemoryCounter::new(1234);
        counter.reset().unwrap();
        assert_eq!(counter.read_count().unwrap(), 0);
    }

    #[test]
    fn injected_fault_fails_one_operation_and_keeps_the_counts() {
        let mut pair = MemoryDualCounter::new([10, 20]);
        pair.fail_next(ErrorKind::Timeout);
        let err = pair.set_count(Channel::M2, 0).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::Timeout);
        assert_eq!(pair.counts(), [10, 20]);
        pair.set_count(Channel::M2, 0).unwrap();
        assert_eq!(pair.read_counts().unwrap(), [10, 0]);
        assert_eq!(pair.transactions(), 3);
    }

    #[test]
    fn reset_counts_zeroes_both_channels_in_one_transaction() {
        let mut pair = MemoryDualCounter::new([-5, 99]);
        pair.reset_counts().unwrap();
        assert_eq!(pair.counts(), [0, 0]);
        assert_eq!(pair.transactions(), 1);
    }

    #[test]
    fn counters_are_usable_through_a_mutable_reference() {
        fn read_twice<C: EncoderCounter>(mut c: C) -> Result<(i32, i32), C::Error> {
            Ok((c.read_count()?, c.read_count()?))
        }
        let mut counter = MemoryCounter::new(7);
        assert_eq!(read_twice(&mut counter).unwrap(), (7, 7));
    }
}
