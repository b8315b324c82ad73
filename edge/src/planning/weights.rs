//! The planner's view of the global map: one integer weight per cell, from
//! the cell's state and its chamfer distance to obstacles, kept up to date
//! incrementally and reporting which cells changed (for D* Lite).
//!
//! - blocked (0): within `narrow_m` of a non-traversable cell (the body's
//!   radius and 5 cm for the cell size and the pose's error: the body
//!   cannot be there);
//! - `narrow_extra` more, within `inflation_m` (the blocked band plus the
//!   margin the cues need to lead a body through): a path keeps the body
//!   clear of obstacles by the margin where it can, and squeezes through a
//!   passage the margin would close (the mobility course's 0.6 m gap
//!   between a chair and the north wall leaves the body's centre no room
//!   beyond the blocked band's 0.30 m) only where there is no other way;
//! - 1: known free floor;
//! - `unknown_weight`: not yet seen (passable at a higher cost, so the plan
//!   can go where the camera has not looked yet, preferring known floor);
//! - plus up to `near_extra` closer than `clearance_m` to an obstacle,
//!   growing linearly from 0 at `clearance_m` to `near_extra` at the
//!   inflation radius, so paths keep to the middle of corridors instead of
//!   grazing walls at the inflation distance;
//! - plus `penalty_extra` inside a penalised disc ([`PlanningWeights::penalise`]):
//!   a place on the plan where the cues could not move the user on (a gap
//!   the proximity alert will not let the body into), so that the plan
//!   takes another way if there is one. Planning only: the map itself is
//!   not changed (it is shared with other wearables).
//!
//! Frame: the global map's cells.

use wayfinder_api::CellState;

use super::dstar_lite::CellWeights;
use crate::mapping::chamfer::{ChamferMap, UNITS_PER_CELL};
use crate::mapping::global_map::GlobalMap;
use crate::mapping::tiled_grid::TiledGrid;

/// Weighting settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightConfig {
    /// Obstacle inflation, m: within it a cell costs `narrow_extra` more
    /// (nearer than `narrow_m`, it is blocked). 0.35 by default: the
    /// blocked band (0.30) and 5 cm, the least room the cues need to lead
    /// a body through (a Straight walks up to θ2 off its line; the
    /// waypoint's approach keeps 7 cm beyond the band where it can). A 0.9
    /// m corridor or door keeps a 0.2 m band for the body's centre free of
    /// the extra; the course's 0.6 m gap beside the chair by its north
    /// wall (a 0.5 m body and 5 cm either side) keeps none, and the plan
    /// takes the 0.95 m passage on the chair's other side. At 0.30 (no
    /// narrow band) the plan led through that gap, where a user arriving
    /// a little off its line was held by turns and alerts that could not
    /// fit the body in (course, Entrance -> Exit door, seed 3, with the
    /// cues of 2026-12-24: to the time limit at 0.30, arrived in 54.8 s
    /// at 0.35; the batches are in the README's "Refusals, gaps and long
    /// turns").
    pub inflation_m: f64,
    /// Cells nearer than this to an obstacle are blocked, m; between this
    /// and `inflation_m` they cost `narrow_extra` more. 0.30 by default
    /// (the body's radius and 5 cm for the cell size and the pose's
    /// error; the proximity alert watches 80 % of the body's width, so a
    /// path at this distance leaves it 10 cm of slack). At the body's
    /// radius (0.25) the course's "no path" stands beside the chairs ended
    /// (20 pairs, seed 1), but the pipeline then allocated once per 40
    /// frames on the office walk of the allocation test (D* Lite's open
    /// list grew past its initial 4096 entries: none at 65536), and,
    /// measured again on 2026-12-21 with the interpolated motion check,
    /// the course's collisions rose 11 -> 26 (arrivals 85 -> 90 %), so it
    /// is not the default.
    pub narrow_m: f64,
    /// Extra weight of a cell within the inflation but not blocked (40: a
    /// metre of such cells costs as much as 40 m of open floor).
    pub narrow_extra: u8,
    /// Cells nearer than this to an obstacle cost more, m (a blind user
    /// walking on cues wanders by tens of centimetres: 0.8 m keeps a 2 m
    /// corridor's path in its middle).
    pub clearance_m: f64,
    /// Extra weight at the inflation radius.
    pub near_extra: u8,
    /// Weight of unknown cells.
    pub unknown_weight: u8,
    /// Extra weight inside a penalised disc (40, as `narrow_extra`: a way
    /// across a 0.3 m disc costs about 24 m of open floor more).
    pub penalty_extra: u8,
}

impl Default for WeightConfig {
    fn default() -> Self {
        WeightConfig {
            inflation_m: 0.35,
            narrow_m: 0.30,
            narrow_extra: 40,
            clearance_m: 0.8,
            near_extra: 4,
            unknown_weight: 3,
            penalty_extra: 40,
        }
    }
}

/// The weight grid.
#[derive(Debug, Clone)]
pub struct PlanningWeights {
    config: WeightConfig,
    inflation_units: u16,
    narrow_units: u16,
    clearance_units: u16,
    weights: TiledGrid<u8>,
    changed: Vec<(usize, usize)>,
    /// Penalised discs, oldest first, at most [`MAX_PENALTIES`].
    penalties: Vec<Disc>,
}

/// A disc of cells: its centre cell and radius, cells.
pub type Disc = ((usize, usize), usize);

/// Whether cell `(i, j)` lies in `disc`.
#[inline]
fn in_disc(i: usize, j: usize, ((ci, cj), r): Disc) -> bool {
    let (di, dj) = (i.abs_diff(ci), j.abs_diff(cj));
    di * di + dj * dj <= r * r
}

/// Penalised discs kept; a new one beyond this replaces the oldest.
pub const MAX_PENALTIES: usize = 8;

impl PlanningWeights {
    /// Weights for a map with no observations yet (every cell unknown).
    pub fn new(config: WeightConfig, gtm: &GlobalMap) -> PlanningWeights {
        let units = |m: f64| (m / gtm.cell_m() * UNITS_PER_CELL as f64).ceil() as u16;
        PlanningWeights {
            config,
            inflation_units: units(config.inflation_m),
            narrow_units: units(config.narrow_m.min(config.inflation_m)),
            clearance_units: units(config.clearance_m),
            weights: TiledGrid::new(gtm.width(), gtm.height(), config.unknown_weight),
            changed: Vec::with_capacity(1 << 14),
            penalties: Vec::with_capacity(MAX_PENALTIES),
        }
    }

    /// Settings.
    pub fn config(&self) -> &WeightConfig {
        &self.config
    }

    /// The chamfer distance the map needs to hold, cells.
    pub fn needed_chamfer_cells(&self) -> u16 {
        self.clearance_units.div_ceil(UNITS_PER_CELL) + 1
    }

    /// The weight a cell should have.
    #[inline]
    pub fn weight_of(&self, gtm: &GlobalMap, chamfer: &ChamferMap, i: usize, j: usize) -> u8 {
        let d = chamfer.units(i, j);
        if d < self.narrow_units {
            return 0;
        }
        let base = match gtm.planning_state(i, j) {
            CellState::Traversable => 1,
            CellState::Unknown => self.config.unknown_weight,
            CellState::NonTraversable => return 0,
        };
        let w = if d < self.inflation_units {
            base + self.config.near_extra + self.config.narrow_extra
        } else if d < self.clearance_units {
            let span = (self.clearance_units - self.inflation_units).max(1) as u32;
            let extra =
                (self.config.near_extra as u32 * (self.clearance_units - d) as u32).div_ceil(span);
            base + extra as u8
        } else {
            base
        };
        if self.is_penalised(i, j) {
            w.saturating_add(self.config.penalty_extra)
        } else {
            w
        }
    }

    /// Whether a cell lies in a penalised disc.
    #[inline]
    fn is_penalised(&self, i: usize, j: usize) -> bool {
        self.penalties.iter().any(|&disc| in_disc(i, j, disc))
    }

    /// Gives a cell the weight it should have, noting it in
    /// [`changed`](PlanningWeights::changed) if that is a change.
    #[inline]
    fn reweigh(&mut self, gtm: &GlobalMap, chamfer: &ChamferMap, i: usize, j: usize) {
        let w = self.weight_of(gtm, chamfer, i, j);
        if self.weights.get(i, j) != w {
            self.weights.set(i, j, w);
            self.changed.push((i, j));
        }
    }

    /// Penalises the disc of `radius_m` around `centre` (a cell): its cells
    /// cost `penalty_extra` more from now on, and are added to
    /// [`changed`](PlanningWeights::changed) (after this frame's
    /// [`update`](PlanningWeights::update)). Beyond [`MAX_PENALTIES`] discs
    /// the oldest is lifted.
    pub fn penalise(
        &mut self,
        gtm: &GlobalMap,
        chamfer: &ChamferMap,
        centre: (usize, usize),
        radius_m: f64,
    ) {
        let r = (radius_m / gtm.cell_m()).round() as usize;
        if self.penalties.len() == MAX_PENALTIES {
            let lifted = self.penalties.remove(0);
            self.reweigh_disc(gtm, chamfer, lifted);
        }
        self.penalties.push((centre, r));
        self.reweigh_disc(gtm, chamfer, (centre, r));
    }

    /// Lifts every penalty (a new destination).
    pub fn clear_penalties(&mut self, gtm: &GlobalMap, chamfer: &ChamferMap) {
        while let Some(disc) = self.penalties.pop() {
            self.reweigh_disc(gtm, chamfer, disc);
        }
    }

    /// The penalised discs (centre cell, radius in cells).
    pub fn penalties(&self) -> &[Disc] {
        &self.penalties
    }

    /// Re-weighs the cells of a disc, noting those that changed.
    fn reweigh_disc(&mut self, gtm: &GlobalMap, chamfer: &ChamferMap, disc: Disc) {
        let ((ci, cj), r) = disc;
        for j in cj.saturating_sub(r)..=(cj + r).min(gtm.height() - 1) {
            for i in ci.saturating_sub(r)..=(ci + r).min(gtm.width() - 1) {
                if in_disc(i, j, disc) {
                    self.reweigh(gtm, chamfer, i, j);
                }
            }
        }
    }

    /// Whether a cell is blocked (an obstacle or within the body's radius
    /// of one).
    #[inline]
    pub fn is_blocked(&self, i: usize, j: usize) -> bool {
        self.weights.get(i, j) == 0
    }

    /// How near an obstacle a cell is blocked, m (cells whose chamfer
    /// distance is less are).
    pub fn blocked_within_m(&self, cell_m: f64) -> f64 {
        self.narrow_units as f64 / UNITS_PER_CELL as f64 * cell_m
    }

    /// How near an obstacle a cell is blocked, in chamfer units.
    pub fn blocked_units(&self) -> u16 {
        self.narrow_units
    }

    /// The inflation, in chamfer units.
    pub fn inflation_units(&self) -> u16 {
        self.inflation_units
    }

    /// Re-weighs the cells the last map update touched; [`changed`] lists
    /// those whose weight changed.
    ///
    /// [`changed`]: PlanningWeights::changed
    pub fn update(&mut self, gtm: &GlobalMap, chamfer: &ChamferMap) {
        self.changed.clear();
        for &(i, j) in gtm.changed().iter().chain(chamfer.changed()) {
            self.reweigh(gtm, chamfer, i, j);
        }
    }

    /// Cells whose weight changed in the last update, and by penalties
    /// put or lifted since.
    pub fn changed(&self) -> &[(usize, usize)] {
        &self.changed
    }
}

impl CellWeights for PlanningWeights {
    fn width(&self) -> usize {
        self.weights.width()
    }
    fn height(&self) -> usize {
        self.weights.height()
    }
    #[inline]
    fn weight(&self, i: usize, j: usize) -> u8 {
        self.weights.get(i, j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wayfinder_api::FusionRule;

    #[test]
    fn obstacles_are_inflated_and_free_floor_is_cheapest() {
        let mut gtm = GlobalMap::new(4.0, 4.0, 0.05, FusionRule::default());
        let w0 = PlanningWeights::new(
            WeightConfig {
                inflation_m: 0.30,
                narrow_m: 0.25,
                ..WeightConfig::default()
            },
            &gtm,
        );
        let mut chamfer = ChamferMap::new(&gtm, w0.needed_chamfer_cells());
        let mut w = w0;
        gtm.begin_update();
        for _ in 0..10 {
            gtm.observe(40, 40, gtm.rule().hit);
        }
        for i in 0..80 {
            for _ in 0..20 {
                gtm.observe(i, 20, gtm.rule().miss);
            }
        }
        chamfer.update(&gtm);
        w.update(&gtm, &chamfer);
        assert_eq!(w.weight(40, 40), 0);
        // 0.20 m away: within the body's 0.25 m radius, blocked.
        assert_eq!(w.weight(44, 40), 0);
        // 0.25 m away: inside the 0.30 m inflation, passable at a price.
        assert_eq!(w.weight(45, 40), 3 + 4 + 40);
        assert!(!w.is_blocked(45, 40));
        // 0.40 m away, unknown and near: 3 + ceil(4 (48 - 24) / (48 - 18)).
        assert_eq!(w.weight(48, 40), 3 + 4);
        // 0.70 m away: 3 + ceil(4 * 6 / 30) = 3 + 1; 0.8 m: no extra.
        assert_eq!(w.weight(54, 40), 3 + 1);
        assert_eq!(w.weight(56, 40), 3);
        // Known floor far from obstacles: 1; unknown: 3.
        assert_eq!(w.weight(5, 20), 1);
        assert_eq!(w.weight(5, 60), 3);
        assert!(w.changed().contains(&(44, 40)));
        assert!(w.changed().contains(&(45, 40)));
    }

    #[test]
    fn a_penalised_disc_costs_more_until_lifted_and_blocks_nothing_new() {
        let mut gtm = GlobalMap::new(4.0, 4.0, 0.05, FusionRule::default());
        let mut w = PlanningWeights::new(WeightConfig::default(), &gtm);
        let mut chamfer = ChamferMap::new(&gtm, w.needed_chamfer_cells());
        gtm.begin_update();
        for _ in 0..10 {
            gtm.observe(40, 40, gtm.rule().hit);
        }
        chamfer.update(&gtm);
        w.update(&gtm, &chamfer);
        let before: Vec<u8> = (30..60).map(|i| w.weight(i, 40)).collect();
        w.update(&gtm, &chamfer);
        assert!(w.changed().is_empty());
        // 0.3 m (6 cells) around (50, 40): 44..=56 on that row.
        w.penalise(&gtm, &chamfer, (50, 40), 0.3);
        for (k, i) in (30..60).enumerate() {
            let expected = if before[k] == 0 {
                0
            } else if (44..=56).contains(&i) {
                before[k] + 40
            } else {
                before[k]
            };
            assert_eq!(w.weight(i, 40), expected, "cell {i}");
        }
        assert!(w.is_blocked(40, 40), "an obstacle stays blocked");
        assert!(w.changed().contains(&(50, 40)) && w.changed().contains(&(50, 46)));
        assert!(!w.changed().contains(&(50, 47)), "outside the disc");
        assert_eq!(w.penalties(), &[((50, 40), 6)]);
        // Beyond MAX_PENALTIES the oldest is lifted.
        for k in 0..MAX_PENALTIES {
            w.penalise(&gtm, &chamfer, (10, 10 + 2 * k), 0.05);
        }
        assert_eq!(w.penalties().len(), MAX_PENALTIES);
        assert_eq!(w.weight(50, 40), before[20]);
        w.clear_penalties(&gtm, &chamfer);
        assert!(w.penalties().is_empty());
        assert_eq!(w.weight(10, 10), 3, "unknown again, unpenalised");
    }
}
