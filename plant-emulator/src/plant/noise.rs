//! Portable, counter-based Gaussian noise: a pure function of (seed, leg, sub-step index).
//!
//! Noise is drawn from a hash of where and when it is sampled rather than from a stream, so the
//! value at a given sub-step does not depend on how often the plant was read or advanced. The
//! hash is SplitMix64 (Steele, Lea & Flood 2014; the generator behind
//! `java.util.SplittableRandom`): integer-only, with no crate whose algorithm could change under
//! us, so the uniforms are identical on every platform. The Gaussian is Box-Muller on two
//! uniforms built from 53-bit mantissas; it uses std's `ln`, `sqrt` and `cos`, so it is bit for
//! bit repeatable on a given target, and matches across targets as far as their libm agrees.

/// SplitMix64's golden-ratio increment.
const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;
/// Scale from a 53-bit integer to a float in [0, 1).
const UNIT_53: f64 = 1.0 / (1u64 << 53) as f64;

/// SplitMix64's output mix: a bijective avalanche of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform in (0, 1] from a 64-bit hash (never 0, so its log is finite).
fn unit_open_low(hash: u64) -> f64 {
    ((hash >> 11) + 1) as f64 * UNIT_53
}

/// A uniform in [0, 1) from a 64-bit hash.
fn unit(hash: u64) -> f64 {
    (hash >> 11) as f64 * UNIT_53
}

/// A standard normal deviate for `(seed, channel, index)`, the same for the same arguments.
pub(crate) fn standard_normal(seed: u64, channel: u64, index: u64) -> f64 {
    let base = mix(seed ^ mix(channel.wrapping_add(GOLDEN_GAMMA)))
        .wrapping_add(index.wrapping_mul(GOLDEN_GAMMA));
    let h1 = mix(base);
    let h2 = mix(base ^ GOLDEN_GAMMA.rotate_left(32));
    let radius = (-2.0 * unit_open_low(h1).ln()).sqrt();
    radius * (std::f64::consts::TAU * unit(h2)).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_arguments_same_value_and_neighbours_differ() {
        assert_eq!(standard_normal(7, 1, 42), standard_normal(7, 1, 42));
        assert_ne!(standard_normal(7, 1, 42), standard_normal(7, 1, 43));
        assert_ne!(standard_normal(7, 1, 42), standard_normal(7, 2, 42));
        assert_ne!(standard_normal(7, 1, 42), standard_normal(8, 1, 42));
    }

    #[test]
    fn deviates_have_zero_mean_and_unit_variance() {
        let n = 200_000u64;
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for i in 0..n {
            let x = standard_normal(1, 0, i);
            sum += x;
            sum_sq += x * x;
        }
        let mean = sum / n as f64;
        let var = sum_sq / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
    }

    #[test]
    fn splitmix_mix_matches_the_published_first_output() {
        // SplitMix64 seeded with 0 yields 0xE220A8397B1DCDAF first: mix(0 + gamma).
        assert_eq!(mix(GOLDEN_GAMMA), 0xE220_A839_7B1D_CDAF);
    }
}
