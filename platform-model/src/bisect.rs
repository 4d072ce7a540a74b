//! Bisection of a monotone predicate: the one root finder of the workspace's searches (the
//! near-limit brake, the physical bound's switch time, follow's workspace clamp).

/// The bracket a bisection ends on: `below` held at `lo` and failed at `hi`, as far as the
/// predicate was evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bracket {
    /// The last point at which the predicate held (or the start of the range).
    pub lo: f64,
    /// The last point at which it failed (or the end of the range).
    pub hi: f64,
}

impl Bracket {
    /// The midpoint of the bracket.
    pub fn mid(&self) -> f64 {
        0.5 * (self.lo + self.hi)
    }
}

/// Halves `[lo, hi]` `iterations` times, keeping the half whose start `below` holds at:
/// `below(mid)` moves `lo` up to `mid`, otherwise `hi` comes down to it.
pub fn bisect(lo: f64, hi: f64, iterations: u32, mut below: impl FnMut(f64) -> bool) -> Bracket {
    let never = try_bisect(lo, hi, iterations, |mid| {
        Ok::<bool, std::convert::Infallible>(below(mid))
    });
    match never {
        Ok(bracket) => bracket,
        Err(infallible) => match infallible {},
    }
}

/// [`bisect`] with a predicate that can fail: its first error ends the search.
pub fn try_bisect<E>(
    mut lo: f64,
    mut hi: f64,
    iterations: u32,
    mut below: impl FnMut(f64) -> Result<bool, E>,
) -> Result<Bracket, E> {
    for _ in 0..iterations {
        let mid = 0.5 * (lo + hi);
        if below(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Bracket { lo, hi })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_square_root_of_two_within_the_bracket_it_reports() {
        let b = bisect(0.0, 2.0, 40, |x| x * x < 2.0);
        assert!(b.lo < b.hi);
        assert!(b.lo * b.lo < 2.0 && b.hi * b.hi >= 2.0);
        assert!((b.mid() - 2f64.sqrt()).abs() < 1e-11);
    }

    #[test]
    fn each_iteration_halves_the_bracket() {
        let b = bisect(0.0, 1.0, 3, |x| x < 0.3);
        assert_eq!((b.lo, b.hi), (0.25, 0.375));
        assert_eq!(b.mid(), 0.3125);
        let none = bisect(0.0, 1.0, 0, |_| true);
        assert_eq!((none.lo, none.hi), (0.0, 1.0));
    }

    #[test]
    fn a_predicate_that_never_holds_ends_at_the_start_of_the_range() {
        let b = bisect(1.0, 5.0, 30, |_| false);
        assert_eq!(b.lo, 1.0);
        assert!(b.hi - 1.0 < 1e-8);
    }

    #[test]
    fn the_first_error_ends_the_search() {
        let mut calls = 0;
        let r = try_bisect(0.0, 1.0, 10, |x| {
            calls += 1;
            if x < 0.2 {
                Err("too low")
            } else {
                Ok(false)
            }
        });
        assert_eq!(r, Err("too low"));
        assert_eq!(calls, 3, "0.5, 0.25, 0.125: the third failed");
    }
}
