//! Percentiles of measured durations.

use serde::Serialize;

/// A distribution of durations [µs].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    pub samples: usize,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl Percentiles {
    /// Of durations in ns (sorted in place); all zero for none.
    pub fn of_ns(xs: &mut [i64]) -> Self {
        xs.sort_unstable();
        let at = |q: f64| {
            if xs.is_empty() {
                return 0.0;
            }
            // Nearest rank: the smallest value with at least q of the samples at or below it.
            let rank = ((xs.len() as f64 * q).ceil() as usize).clamp(1, xs.len());
            xs[rank - 1] as f64 * 1e-3
        };
        Self {
            samples: xs.len(),
            p50_us: at(0.5),
            p99_us: at(0.99),
            p999_us: at(0.999),
            max_us: xs.last().map_or(0.0, |x| *x as f64 * 1e-3),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let mut xs: Vec<i64> = (1..=1000).map(|x| x * 1000).collect();
        xs.reverse();
        let p = Percentiles::of_ns(&mut xs);
        assert_eq!(p.samples, 1000);
        assert_eq!(
            (p.p50_us, p.p99_us, p.p999_us, p.max_us),
            (500.0, 990.0, 999.0, 1000.0)
        );
        assert_eq!(Percentiles::of_ns(&mut []).p50_us, 0.0);
    }
}
