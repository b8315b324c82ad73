//! Summaries of timing samples: quantiles as the reports print them
//! (nearest rank on the sorted sample, `round((n - 1) f)`).

use serde::Serialize;

/// The `f` quantile of an ascending sample (0 when empty).
pub fn quantile_sorted(sorted: &[f64], f: f64) -> f64 {
    if sorted.is_empty() {
        0.0
    } else {
        sorted[((sorted.len() - 1) as f64 * f).round() as usize]
    }
}

/// Median and 99th percentile of a sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Quantiles {
    /// Median.
    pub median: f64,
    /// 99th percentile.
    pub p99: f64,
}

impl Quantiles {
    /// Of a sample, ignoring non-finite values (empty: zeros).
    pub fn of(values: &[f64]) -> Quantiles {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        Quantiles {
            median: quantile_sorted(&v, 0.5),
            p99: quantile_sorted(&v, 0.99),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_quantiles() {
        let v: Vec<f64> = (1..=101).map(f64::from).collect();
        assert_eq!(
            Quantiles::of(&v),
            Quantiles {
                median: 51.0,
                p99: 100.0
            }
        );
        assert_eq!(Quantiles::of(&[f64::NAN, 2.0]).median, 2.0);
        assert_eq!(Quantiles::of(&[]), Quantiles::default());
    }
}
