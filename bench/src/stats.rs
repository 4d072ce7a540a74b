//! Percentiles and medians for every study and host measurement of the bench: one definition
//! each, so figures of different subcommands mean the same thing.

/// How a percentile picks its value between the ranks of the samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rank {
    /// Linear interpolation between the closest ranks, rank p/100·(n−1) (numpy's default):
    /// the studies' distributions and the medians of paired runs.
    Interpolated,
    /// The smallest sample at or above a share p/100 of the samples (nearest rank): a value
    /// that was measured, as cycle times are reported.
    Nearest,
}

/// The `p`-th percentile (0-100) of ascending `sorted`, ranked as `rank` says; `None` for no
/// values.
pub fn percentile(sorted: &[f64], p: f64, rank: Rank) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    match rank {
        Rank::Interpolated => {
            let rank = (p / 100.0).clamp(0.0, 1.0) * last as f64;
            let below = rank.floor() as usize;
            let above = (below + 1).min(last);
            let (lo, hi) = (sorted[below], sorted[above]);
            let f = rank - below as f64;
            // Equal ends (two infinities among them) would make the interpolation NaN.
            Some(if f == 0.0 || lo == hi {
                lo
            } else {
                lo + f * (hi - lo)
            })
        }
        Rank::Nearest => {
            let n = sorted.len();
            let i = (((p / 100.0) * n as f64).ceil() as usize).clamp(1, n) - 1;
            Some(sorted[i])
        }
    }
}

/// The median of `values` in any order (the mean of the two middle ones for an even count);
/// NaN for none.
pub fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    percentile(&values, 50.0, Rank::Interpolated).unwrap_or(f64::NAN)
}

/// The element at the middle of `sorted` (the upper of the two middle ones for an even
/// count): the median when it must be one of the samples, such as a whole run.
pub fn middle<T>(sorted: &[T]) -> Option<&T> {
    sorted.get(sorted.len() / 2)
}

/// p5, p50, p95 and the largest of a set of values (infinite entries allowed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percentiles {
    /// 5th percentile.
    pub p5: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest value.
    pub max: f64,
}

impl Percentiles {
    /// The interpolated percentiles of `values` (NaNs are dropped); `None` if none is left.
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut sorted: Vec<f64> = values.iter().copied().filter(|v| !v.is_nan()).collect();
        sorted.sort_by(f64::total_cmp);
        let p = |p| percentile(&sorted, p, Rank::Interpolated);
        Some(Self {
            p5: p(5.0)?,
            p50: p(50.0)?,
            p95: p(95.0)?,
            max: *sorted.last()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_interpolate_between_closest_ranks() {
        let v: Vec<f64> = (1..=11).map(f64::from).collect();
        let p = |p| percentile(&v, p, Rank::Interpolated);
        assert_eq!(p(50.0), Some(6.0));
        assert_eq!(p(0.0), Some(1.0));
        assert_eq!(p(100.0), Some(11.0));
        assert!((p(5.0).unwrap() - 1.5).abs() < 1e-12);
        assert!((p(95.0).unwrap() - 10.5).abs() < 1e-12);
        assert_eq!(percentile(&[], 50.0, Rank::Interpolated), None);
        assert_eq!(percentile(&[3.0], 95.0, Rank::Interpolated), Some(3.0));
        // Runs that never settled count as infinite and push the upper percentiles there.
        let p = Percentiles::of(&[2.0, 1.0, f64::INFINITY, f64::INFINITY]).unwrap();
        assert!((p.p5 - 1.15).abs() < 1e-12, "{p:?}");
        assert_eq!(p.p95, f64::INFINITY);
        assert_eq!(p.max, f64::INFINITY);
        assert_eq!(Percentiles::of(&[f64::NAN]), None);
    }

    #[test]
    fn the_nearest_rank_is_a_measured_value() {
        let v: Vec<f64> = (1..=200).map(f64::from).collect();
        let p = |p| percentile(&v, p, Rank::Nearest);
        assert_eq!(p(0.0), Some(1.0));
        assert_eq!(p(50.0), Some(100.0));
        assert_eq!(p(99.0), Some(198.0));
        assert_eq!(p(100.0), Some(200.0));
        assert_eq!(percentile(&[], 99.0, Rank::Nearest), None);
    }

    #[test]
    fn medians_average_or_pick_the_middle() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(Vec::new()).is_nan());
        assert_eq!(middle(&[1, 2, 3, 4]), Some(&3));
        assert_eq!(middle::<u8>(&[]), None);
    }
}
