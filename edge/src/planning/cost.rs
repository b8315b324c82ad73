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

/// `sqrt 2` in units of `2^-64`, rounded to the nearest: 0.5 units out at
/// most.
const SQRT_2_FIXED: i128 = 26_087_635_650_665_564_425;

/// A cost's value as one integer, `a 2^64 + b round(sqrt 2 2^64)`, which
/// orders as the costs do and compares in one integer comparison (the open
/// list of D* Lite compares keys on every push and pop).
///
/// Exact, not rounded, for every finite cost within [`MAX_COEFFICIENT`]:
/// two costs' coefficients differ by `da`, `db` under `2^31`, so a nonzero
/// `d = da + db sqrt 2` is at least `1 / |da - db sqrt 2| > 2^-33.3` away
/// from zero (`|da^2 - 2 db^2| >= 1`), while the key's `sqrt 2` is at most
/// `2^-65` out, `|db| 2^-65 < 2^-34` on the difference: the sign of the
/// keys' difference is the sign of `d`, and equal keys are equal costs.
/// Infinity is the largest key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SortKey(i128);

impl Cost {
    /// This cost's [`SortKey`].
    #[inline]
    pub fn sort_key(self) -> SortKey {
        if self.is_infinite() {
            SortKey(i128::MAX)
        } else {
            SortKey(((self.a as i128) << 64) + self.b as i128 * SQRT_2_FIXED)
        }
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

    #[test]
    fn sort_keys_order_the_nearest_ties_within_the_coefficients_exactly() {
        // Pell pairs h^2 - 2 p^2 = +-1: h and p sqrt 2 are the nearest
        // integer and sqrt 2 multiple there are at that size (1 / (2 h)
        // apart); the largest below MAX_COEFFICIENT is 768398401, 3e-10
        // apart.
        let (mut h, mut p) = (1i64, 1i64);
        let mut pairs = 0;
        while h < MAX_COEFFICIENT {
            let (x, y) = (Cost::new(h, 0), Cost::new(0, p));
            assert_eq!(
                x.sort_key().cmp(&y.sort_key()),
                x.cmp(&y),
                "{h} vs {p} sqrt 2"
            );
            // The same tie a step apart: h + 1 against 1 + p sqrt 2.
            let (x1, y1) = (Cost::new(h, 1), Cost::new(1, p));
            assert_eq!(x1.sort_key().cmp(&y1.sort_key()), x1.cmp(&y1));
            (h, p) = (h + 2 * p, h + p);
            pairs += 1;
        }
        assert_eq!(pairs, 24, "Pell pairs up to 2^30");
        assert!(
            Cost::INFINITY.sort_key()
                > Cost::new(MAX_COEFFICIENT - 1, MAX_COEFFICIENT - 1).sort_key()
        );
        assert!(Cost::new(-5, 0).sort_key() < Cost::ZERO.sort_key());
    }

    proptest! {
        #[test]
        fn sort_keys_order_as_the_costs_do(
            a1 in -(MAX_COEFFICIENT - 1)..MAX_COEFFICIENT, b1 in -(MAX_COEFFICIENT - 1)..MAX_COEFFICIENT,
            da in -1000i64..1000, db in -1000i64..1000,
        ) {
            // Near neighbours as well as far ones: keys of nearby costs are
            // where a rounded key would go wrong.
            let x = Cost::new(a1, b1);
            let y = Cost::new(
                (a1 + da).clamp(-(MAX_COEFFICIENT - 1), MAX_COEFFICIENT - 1),
                (b1 + db).clamp(-(MAX_COEFFICIENT - 1), MAX_COEFFICIENT - 1),
            );
            prop_assert_eq!(x.sort_key().cmp(&y.sort_key()), x.cmp(&y));
            prop_assert_eq!(x.sort_key() == y.sort_key(), x == y);
        }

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
