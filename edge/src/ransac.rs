//! Reproducible index sampling for the RANSAC fits (the initialisation's
//! floor plane, the voxel grid's per-frame floor): a fixed-seed xorshift64
//! (Marsaglia 2003), so that the same frame always gives the same fit and
//! a draw costs a nanosecond and no allocation.

/// A xorshift64 generator (`state` must not be 0).
#[derive(Debug, Clone, Copy)]
pub struct Xorshift64 {
    state: u64,
}

impl Xorshift64 {
    /// A generator from a non-zero seed (0 is replaced by 1).
    pub fn new(seed: u64) -> Xorshift64 {
        Xorshift64 { state: seed.max(1) }
    }

    /// An index below `n` (`n > 0`; modulo bias is negligible for the
    /// thousands of candidates sampled here).
    #[inline]
    pub fn below(&mut self, n: usize) -> usize {
        self.state ^= self.state << 13;
        self.state ^= self.state >> 7;
        self.state ^= self.state << 17;
        (self.state % n as u64) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_reproducible_in_range_and_spread() {
        let (mut a, mut b) = (Xorshift64::new(7), Xorshift64::new(7));
        let mut seen = [0usize; 10];
        for _ in 0..10_000 {
            let i = a.below(10);
            assert_eq!(i, b.below(10));
            seen[i] += 1;
        }
        assert!(seen.iter().all(|&n| (800..1200).contains(&n)), "{seen:?}");
    }
}
