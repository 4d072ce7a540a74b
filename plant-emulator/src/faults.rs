//! Seeded fault injection on replies: drop, corrupt, garbage and stall.
//!
//! Each reply draws, in this order and each from the same seeded sequence: drop (no reply at
//! all; the other faults are then not drawn), corrupt (one bit of one byte flipped), garbage
//! (1 to 4 stray bytes before the reply, never 0xFF so a stray byte is never an ack) and stall
//! (a pause of `stall` after the first half of the reply's bytes, before the only byte of an
//! ack). A stall happens with probability `stall_p` whenever `stall` is non-zero; the CLI sets
//! `stall_p` to 1 (every reply) unless `--stall P` is given. The same seed gives the same
//! faults on the same traffic, bit for bit.

use std::time::Duration;

use roboclaw_driver::ACK;

use crate::limits::MAX_STALL_MS;

/// Most stray bytes put before one reply.
const MAX_GARBAGE: u64 = 4;

/// Fault probabilities, each in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultConfig {
    /// Seed of the fault sequence.
    pub seed: u64,
    /// Probability that a reply is not sent.
    pub drop: f64,
    /// Probability that one bit of a reply is flipped.
    pub corrupt: f64,
    /// Probability that stray bytes come before a reply.
    pub garbage: f64,
    /// Pause inserted mid-reply when a stall is drawn (zero = never stall).
    pub stall: Duration,
    /// Probability of a stall when `stall` is non-zero.
    pub stall_p: f64,
}

/// A fault setting out of its bound, named as the command lines name it.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FaultConfigError {
    /// A probability outside [0, 1] (or not a number).
    #[error("--{name} must be a probability in [0, 1] (got {value})")]
    Probability {
        /// The setting: `drop`, `corrupt`, `garbage` or `stall`.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A stall longer than [`MAX_STALL_MS`].
    #[error("--stall-ms must be at most {MAX_STALL_MS} ms (got {ms} ms)")]
    Stall {
        /// The stall asked for, ms.
        ms: u128,
    },
}

impl FaultConfig {
    /// Whether every probability is a number in [0, 1] and the stall at most
    /// [`MAX_STALL_MS`]; names the first bad setting.
    pub fn validate(&self) -> Result<(), FaultConfigError> {
        for (name, value) in [
            ("drop", self.drop),
            ("corrupt", self.corrupt),
            ("garbage", self.garbage),
            ("stall", self.stall_p),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(FaultConfigError::Probability { name, value });
            }
        }
        let ms = self.stall.as_millis();
        // Above the bound by any fraction of a ms too: the line model is sized for the bound.
        if self.stall > Duration::from_millis(MAX_STALL_MS) {
            return Err(FaultConfigError::Stall { ms });
        }
        Ok(())
    }
}

/// What was done to one reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fault {
    /// Sent as encoded.
    None,
    /// Not sent.
    Dropped,
    /// Sent with one bit of one byte flipped, possibly after stray bytes and with a stall.
    Corrupted {
        /// Index of the flipped byte within the reply (stray bytes not counted).
        index: usize,
        /// The bit flipped (one bit set).
        mask: u8,
    },
    /// Sent intact, but after stray bytes and/or with a stall.
    Delivered,
}

/// A reply as it goes onto the wire.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutFrame {
    /// Address the request was sent to.
    pub address: u8,
    /// Command number of the request.
    pub command: u8,
    /// The reply as encoded, before any fault.
    pub sent: Vec<u8>,
    /// Bytes put on the wire (empty when dropped).
    pub wire: Vec<u8>,
    /// A pause after this many bytes of `wire`, with its length.
    pub stall: Option<(usize, Duration)>,
    /// Stray bytes at the start of `wire`.
    pub garbage: usize,
    /// What was done to the reply.
    pub fault: Fault,
}

/// A SplitMix64 sequence: tiny, seeded, and the same on every platform.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rng(u64);

impl Rng {
    /// A sequence starting from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        // The top 53 bits fill an f64 mantissa exactly.
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [0, n) for n > 0.
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n.max(1)
    }

    /// True with probability `p` (0 never draws true, 1 always does).
    pub fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.unit() < p
    }
}

/// The fault injector: a config and its sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Faults {
    config: FaultConfig,
    rng: Rng,
}

impl Faults {
    /// An injector drawing from `config.seed`.
    pub fn new(config: FaultConfig) -> Self {
        Self {
            config,
            rng: Rng::new(config.seed),
        }
    }

    /// No faults at all.
    pub fn none() -> Self {
        Self::new(FaultConfig::default())
    }

    /// The config.
    pub fn config(&self) -> &FaultConfig {
        &self.config
    }

    /// Applies the drawn faults to one encoded reply.
    pub fn apply(&mut self, address: u8, command: u8, sent: Vec<u8>) -> OutFrame {
        let c = self.config;
        let mut frame = OutFrame {
            address,
            command,
            wire: Vec::new(),
            stall: None,
            garbage: 0,
            fault: Fault::None,
            sent,
        };
        if self.rng.chance(c.drop) {
            frame.fault = Fault::Dropped;
            return frame;
        }
        let mut body = frame.sent.clone();
        if self.rng.chance(c.corrupt) && !body.is_empty() {
            let index = self.rng.below(body.len() as u64) as usize;
            let mask = 1u8 << self.rng.below(8);
            body[index] ^= mask;
            frame.fault = Fault::Corrupted { index, mask };
        }
        if self.rng.chance(c.garbage) {
            let n = 1 + self.rng.below(MAX_GARBAGE) as usize;
            for _ in 0..n {
                // Stray bytes are never the ack byte (0xFF is mapped to 0x00).
                let byte = (self.rng.next_u64() & 0xFF) as u8;
                frame.wire.push(if byte == ACK { 0 } else { byte });
            }
            frame.garbage = n;
        }
        frame.wire.extend_from_slice(&body);
        if !c.stall.is_zero() && self.rng.chance(c.stall_p) {
            frame.stall = Some((frame.garbage + body.len() / 2, c.stall));
        }
        if frame.fault == Fault::None && (frame.garbage > 0 || frame.stall.is_some()) {
            frame.fault = Fault::Delivered;
        }
        frame
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_probability_is_checked_and_named() {
        assert_eq!(FaultConfig::default().validate(), Ok(()));
        let all_one = FaultConfig {
            drop: 1.0,
            corrupt: 1.0,
            garbage: 1.0,
            stall_p: 1.0,
            ..FaultConfig::default()
        };
        assert_eq!(all_one.validate(), Ok(()));
        type Set = fn(&mut FaultConfig, f64);
        let cases: [(&str, Set); 4] = [
            ("drop", |c, p| c.drop = p),
            ("corrupt", |c, p| c.corrupt = p),
            ("garbage", |c, p| c.garbage = p),
            ("stall", |c, p| c.stall_p = p),
        ];
        for (name, set) in cases {
            for bad in [-0.5, 1.5] {
                let mut config = FaultConfig::default();
                set(&mut config, bad);
                assert_eq!(
                    config.validate(),
                    Err(FaultConfigError::Probability { name, value: bad })
                );
            }
            let mut config = FaultConfig::default();
            set(&mut config, f64::NAN);
            assert!(config.validate().is_err(), "{name} NaN");
        }
    }

    #[test]
    fn a_stall_longer_than_the_bound_is_refused_naming_the_flag() {
        let stall = |stall| FaultConfig {
            stall,
            ..FaultConfig::default()
        };
        let max = Duration::from_millis(MAX_STALL_MS);
        assert_eq!(stall(max).validate(), Ok(()));
        assert_eq!(
            stall(max + Duration::from_nanos(1)).validate(),
            Err(FaultConfigError::Stall { ms: 10_000 })
        );
        let err = stall(Duration::from_millis(u64::MAX))
            .validate()
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "--stall-ms must be at most 10000 ms (got 18446744073709551615 ms)"
        );
    }
}
