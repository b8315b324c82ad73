//! Exact path costs on an 8-connected grid: numbers `a + b sqrt(2)` with
//! integer `a`, `b` (the ring Z[sqrt 2]).
//!
//! A straight step costs `w`, a diagonal step `w sqrt(2)`, for an integer
//! cell weight `w`; every path cost is then exactly `a + b sqrt(2)`, and two
//! costs compare exactly with integer arithmetic (no rounding, no epsilon),
//! which D* Lite's consistency tests (`g == rhs`) need. Units: cells.

use std::cmp::Ordering;

/// Largest magnitude of either coefficient; keeps the exact comparison's
/// squares inside `i64`. A 20 000-cell path at weight 255 stays far below.
pub const MAX_COEFFICIENT: i64 = 1 << 30;

/// A cost `a + b sqrt(2)`, or infinity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Cost {
    a: i32,
    b: i32,
}

impl Cost {
    /// Zero.
    pub const ZERO: Cost = Cost { a: 0, b: 0 };
    /// Unreachable.
    pub const INFINITY: Cost = Cost {
        a: i32::MAX,
        b: i32::MAX,
    };

    /// `a + b sqrt(2)`.
    #[inline]
    pub fn new(a: i64, b: i64) -> Cost {
        debug_assert!(a.abs() < MAX_COEFFICIENT && b.abs() < MAX_COEFFICIENT);
        Cost {
            a: a as i32,
            b: b as i32,
        }
    }

    /// Whether this is infinity.
    #[inline]
    pub fn is_infinite(self) -> bool {
        self.a == i32::MAX
    }

    /// The integer part coefficient.
    pub fn a(self) -> i64 {
        self.a as i64
    }

    /// The sqrt(2) coefficient.
    pub fn b(self) -> i64 {
        self.b as i64
    }

    /// The value as a float (infinity stays infinite).
    pub fn to_f64(self) -> f64 {
        if self.is_infinite() {
            f64::INFINITY
        } else {
            self.a as f64 + self.b as f64 * std::f64::consts::SQRT_2
        }
    }

    /// Sum; infinity absorbs.
    #[inline]
    #[allow(clippy::should_implement_trait)]
    pub fn add(self, other: Cost) -> Cost {
        if self.is_infinite() || other.is_infinite() {
            Cost::INFINITY
        } else {
            Cost::new(
                self.a as i64 + other.a as i64,
                self.b as i64 + other.b as i64,
            )
        }
    }

    /// The octile distance between cells `d` apart: `(max - min) + min sqrt 2`,
    /// the exact cost of the shortest 8-connected path at weight 1.
    #[inline]
    pub fn octile(di: i64, dj: i64) -> Cost {
        let (x, y) = (di.abs(), dj.abs());
        let (lo, hi) = if x < y { (x, y) } else { (y, x) };
        Cost::new(hi - lo, lo)
    }
}

impl Ord for Cost {
    #[inline]
    fn cmp(&self, other: &Cost) -> Ordering {
        match (self.is_infinite(), other.is_infinite()) {
            (true, true) => return Ordering::Equal,
            (true, false) => return Ordering::Greater,
            (false, true) => return Ordering::Less,
            _ => {}
        }
        let da = self.a as i64 - other.a as i64;
        let db = self.b as i64 - other.b as i64;
        // Sign of da + db sqrt(2), exactly.
        match (da.signum(), db.signum()) {
            (0, 0) => Ordering::Equal,
            (sa, sb) if sa >= 0 && sb >= 0 => Ordering::Greater,
            (sa, sb) if sa <= 0 && sb <= 0 => Ordering::Less,
            (1, _) => {
                // da > 0 > db: positive when da^2 > 2 db^2 (never equal).
                if da * da > 2 * db * db {
                    Ordering::Greater
                } else {
                    Ordering::Less
                }
            }
            _ => {
                // da < 0 < db.
                if 2 * db * db > da * da {
                    Ordering::Greater
                } else {
                    Ordering::Less
                }
            }
        }
    }
}

impl PartialOrd for Cost {
    #[inline]
    fn partial_cmp(&self, other: &Cost) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn comparisons_are_exact_where_floats_are_not() {
        // 99 + 70 sqrt 2 vs 198: 70 sqrt 2 = 98.99495, so less by 0.005.
        assert!(Cost::new(99, 70) < Cost::new(198, 0));
        assert!(Cost::new(99, 70) > Cost::new(197, 0));
        assert!(Cost::new(0, 70) < Cost::new(99, 0));
        assert!(Cost::new(0, 1) > Cost::new(1, 0));
        assert_eq!(Cost::new(3, 2), Cost::new(1, 0).add(Cost::new(2, 2)));
        assert!(Cost::INFINITY > Cost::new(1 << 29, 1 << 29));
        assert_eq!(Cost::INFINITY.add(Cost::ZERO), Cost::INFINITY);
        assert_eq!(Cost::octile(3, -5), Cost::new(2, 3));
    }

    proptest! {
        #[test]
        fn order_agrees_with_the_real_values(
            a1 in -100_000i64..100_000, b1 in -100_000i64..100_000,
            a2 in -100_000i64..100_000, b2 in -100_000i64..100_000,
        ) {
            let (x, y) = (Cost::new(a1, b1), Cost::new(a2, b2));
            let (fx, fy) = (x.to_f64(), y.to_f64());
            if (fx - fy).abs() > 1e-6 {
                prop_assert_eq!(x.cmp(&y), fx.partial_cmp(&fy).expect("finite"));
            }
            prop_assert_eq!(x.cmp(&y), y.cmp(&x).reverse());
        }
    }
}
