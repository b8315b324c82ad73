//! The global traversability map's cell rule (the paper's Section 3.3,
//! equations 1-3): occupancy as log-odds, fused by addition, clamped to
//! `[l_min, l_max]` (Yguel et al.), and read back as one of three states.
//!
//! Log-odds are stored as integers in units of [`LOG_ODDS_UNIT`] (1/100 of a
//! nat), so fusion is exact: adding observations in any order gives the same
//! sum before clamping. 0 is P = 0.5, the prior of every cell (Section 3.1).
//!
//! Both the wearable (which updates its map every frame) and the server
//! (which merges maps uploaded by wearables) use this one rule.

use serde::{Deserialize, Serialize};

/// Log-odds units per nat.
pub const LOG_ODDS_UNIT: f64 = 100.0;

/// A cell's log-odds of being occupied, in 1/100 nat.
pub type LogOdds = i16;

/// What a cell of the global map says about walking there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CellState {
    /// Not observed enough to say.
    Unknown,
    /// Free floor: walkable.
    Traversable,
    /// An obstacle between the floor and head height.
    NonTraversable,
}

/// The update and threshold rule of the log-odds map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FusionRule {
    /// Added when a cell is seen as a vertical patch (obstacle): +0.85 nat,
    /// P = 0.70 per observation.
    pub hit: LogOdds,
    /// Added when a cell is seen as a horizontal patch (free floor): -0.41
    /// nat, P = 0.40 per observation.
    pub miss: LogOdds,
    /// Lower clamp `l_min` (equation 3): -2.0 nat, P = 0.12.
    pub min: LogOdds,
    /// Upper clamp `l_max` (equation 3): +3.5 nat, P = 0.97.
    pub max: LogOdds,
}

impl Default for FusionRule {
    fn default() -> Self {
        FusionRule {
            hit: 85,
            miss: -41,
            min: -200,
            max: 350,
        }
    }
}

impl FusionRule {
    /// Equation (3): the clamped sum of a cell's value and an observation.
    #[inline]
    pub fn fuse(&self, cell: LogOdds, observation: LogOdds) -> LogOdds {
        (cell as i32 + observation as i32).clamp(self.min as i32, self.max as i32) as LogOdds
    }

    /// The state of a cell: traversable at `l_min`, non-traversable at
    /// `l_max`, unknown between (the paper's thresholds `P(l_min)` and
    /// `P(l_max)`: a cell has to be driven to a bound by consistent
    /// observations before it is trusted either way).
    #[inline]
    pub fn state(&self, cell: LogOdds) -> CellState {
        if cell >= self.max {
            CellState::NonTraversable
        } else if cell <= self.min {
            CellState::Traversable
        } else {
            CellState::Unknown
        }
    }

    /// Merges two maps' values of one cell (server side: a wearable's upload
    /// into the shared map): the sum of the evidence, clamped.
    #[inline]
    pub fn merge(&self, a: LogOdds, b: LogOdds) -> LogOdds {
        self.fuse(a, b)
    }

    /// Checks the rule is usable: `min < 0 < max`, `miss < 0 < hit`.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.min < 0 && self.max > 0) {
            return Err(format!(
                "log-odds clamp [{}, {}] must contain 0 (P = 0.5)",
                self.min, self.max
            ));
        }
        if !(self.miss < 0 && self.hit > 0) {
            return Err(format!(
                "log-odds hit {} must be positive and miss {} negative",
                self.hit, self.miss
            ));
        }
        Ok(())
    }
}

/// Probability of occupancy of a log-odds value (equation 1's inverse).
pub fn probability(cell: LogOdds) -> f64 {
    1.0 / (1.0 + (-(cell as f64) / LOG_ODDS_UNIT).exp())
}

/// Log-odds of a probability, rounded to the unit.
pub fn log_odds(p: f64) -> LogOdds {
    let l = (p / (1.0 - p)).ln() * LOG_ODDS_UNIT;
    l.round().clamp(i16::MIN as f64, i16::MAX as f64) as LogOdds
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn defaults_match_their_probabilities() {
        let r = FusionRule::default();
        assert_eq!(log_odds(0.7), r.hit);
        assert_eq!(log_odds(0.4), r.miss);
        assert!((probability(r.max) - 0.97).abs() < 0.005);
        assert!((probability(r.min) - 0.12).abs() < 0.005);
        assert_eq!(probability(0), 0.5);
        assert!(r.validate().is_ok());
        assert!(FusionRule { min: 10, ..r }.validate().is_err());
    }

    #[test]
    fn clamping_bounds_the_evidence_so_the_map_can_change_its_mind() {
        let r = FusionRule::default();
        let mut cell = 0;
        for _ in 0..1000 {
            cell = r.fuse(cell, r.hit);
        }
        assert_eq!(cell, r.max);
        assert_eq!(r.state(cell), CellState::NonTraversable);
        // After a thousand hits, a handful of misses already makes it unsure,
        // and a few more make it free: the obstacle has moved.
        cell = r.fuse(cell, r.miss);
        assert_eq!(r.state(cell), CellState::Unknown);
        let mut misses = 1;
        while r.state(cell) != CellState::Traversable {
            cell = r.fuse(cell, r.miss);
            misses += 1;
        }
        assert_eq!(
            misses,
            ((r.max - r.min) as f64 / -(r.miss as f64)).ceil() as i32
        );
    }

    proptest! {
        #[test]
        fn fusion_is_order_independent_before_clamping(
            obs in proptest::collection::vec(prop_oneof![Just(85i16), Just(-40i16)], 0..60),
            seed in any::<u64>(),
        ) {
            // Wide bounds: no clamping within 60 observations.
            let r = FusionRule { hit: 85, miss: -40, min: -10_000, max: 10_000 };
            let forward = obs.iter().fold(0, |c, &o| r.fuse(c, o));
            let mut shuffled = obs.clone();
            let mut s = seed;
            for i in (1..shuffled.len()).rev() {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                shuffled.swap(i, (s >> 33) as usize % (i + 1));
            }
            let backward = shuffled.iter().fold(0, |c, &o| r.fuse(c, o));
            prop_assert_eq!(forward, backward);
            prop_assert_eq!(forward as i32, obs.iter().map(|&o| o as i32).sum::<i32>());
        }

        #[test]
        fn fused_values_stay_within_the_clamp(cell in -200i16..=350, o in -400i16..400) {
            let r = FusionRule::default();
            let f = r.fuse(cell, o);
            prop_assert!(f >= r.min && f <= r.max);
        }
    }
}
