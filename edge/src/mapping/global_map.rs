//! The global traversability map (GTM, the paper's Section 3.3): one
//! log-odds value per cell over a whole building level, updated from each
//! frame's local traversability map with the clamped rule of
//! [`wayfinder_api::log_odds`] (equations 2-3), read as unknown /
//! traversable / non-traversable.
//!
//! Frame: the building level, cell (i, j) covers `[i c, (i+1) c) x [j c,
//! (j+1) c)` at cell size c (5 cm by default). Storage is lazily tiled, so a
//! 200 m x 200 m level costs memory only where the user has looked. Every
//! cell starts at log-odds 0 (P = 0.5, Section 3.1).
//!
//! Planning obstacles: the paper's non-traversable state needs a cell driven
//! to `l_max`; a wall cell that the pose's centimetre jitter shows as wall in
//! most frames and as floor in some stays between the clamps, "unknown",
//! which the planner would cross at the unknown cost. For planning (the
//! chamfer map, inflation, the proximity alert) a cell is an obstacle from
//! [`PLANNING_OBSTACLE`] up (two hits' worth more than misses, P = 0.85).

use nalgebra::Vector2;
use wayfinder_api::{CellState, FusionRule, LogOdds};

use super::tiled_grid::TiledGrid;
use super::traversability::{Patch, TraversabilityMap};

/// Log-odds from which a cell is an obstacle for planning (P = 0.85).
pub const PLANNING_OBSTACLE: LogOdds = 170;

/// The GTM.
#[derive(Debug, Clone)]
pub struct GlobalMap {
    cell_m: f64,
    rule: FusionRule,
    cells: TiledGrid<LogOdds>,
    /// Cells whose state changed in the last update, each once.
    changed: Vec<(usize, usize)>,
    updates: u64,
}

impl GlobalMap {
    /// A map of a `width_m` x `height_m` level at `cell_m`, all unknown.
    pub fn new(width_m: f64, height_m: f64, cell_m: f64, rule: FusionRule) -> GlobalMap {
        let w = (width_m / cell_m).ceil() as usize;
        let h = (height_m / cell_m).ceil() as usize;
        GlobalMap {
            cell_m,
            rule,
            cells: TiledGrid::new(w, h, 0),
            changed: Vec::with_capacity(1 << 14),
            updates: 0,
        }
    }

    /// Cell size, m.
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.cells.width()
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.cells.height()
    }

    /// The fusion rule.
    pub fn rule(&self) -> &FusionRule {
        &self.rule
    }

    /// The cell holding a level point.
    pub fn cell_of(&self, p: Vector2<f64>) -> Option<(usize, usize)> {
        let (i, j) = (
            (p.x / self.cell_m).floor() as i64,
            (p.y / self.cell_m).floor() as i64,
        );
        self.cells
            .contains(i, j)
            .then_some((i as usize, j as usize))
    }

    /// The centre of a cell, m.
    pub fn centre(&self, cell: (usize, usize)) -> Vector2<f64> {
        Vector2::new(
            (cell.0 as f64 + 0.5) * self.cell_m,
            (cell.1 as f64 + 0.5) * self.cell_m,
        )
    }

    /// A cell's log-odds.
    #[inline]
    pub fn log_odds(&self, i: usize, j: usize) -> LogOdds {
        self.cells.get(i, j)
    }

    /// A cell's state.
    #[inline]
    pub fn state(&self, i: usize, j: usize) -> CellState {
        self.rule.state(self.cells.get(i, j))
    }

    /// Whether a cell is an obstacle for planning (module docs).
    #[inline]
    pub fn is_obstacle(&self, i: usize, j: usize) -> bool {
        self.cells.get(i, j) >= PLANNING_OBSTACLE
    }

    /// Cells whose state (or planning-obstacle status) changed in the last
    /// update.
    pub fn changed(&self) -> &[(usize, usize)] {
        &self.changed
    }

    /// Frames fused so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Bytes held by allocated tiles.
    pub fn allocated_bytes(&self) -> usize {
        self.cells.allocated_bytes()
    }

    /// Starts a new update: forgets the last update's changes. [`update`]
    /// calls it; callers of [`observe`] call it first.
    ///
    /// [`update`]: GlobalMap::update
    /// [`observe`]: GlobalMap::observe
    pub fn begin_update(&mut self) {
        self.changed.clear();
        self.updates += 1;
    }

    /// Fuses one observation into a cell, noting a state change.
    #[inline]
    pub fn observe(&mut self, i: usize, j: usize, observation: LogOdds) {
        let before = self.cells.get(i, j);
        let after = self.rule.fuse(before, observation);
        if after != before {
            self.cells.set(i, j, after);
            if self.rule.state(before) != self.rule.state(after)
                || (before >= PLANNING_OBSTACLE) != (after >= PLANNING_OBSTACLE)
            {
                self.changed.push((i, j));
            }
        }
    }

    /// Fuses a frame's LTM: vertical patches add `hit`, horizontal `miss`.
    /// With `footprint`, the cells under the user's body (centre, radius m)
    /// add `miss` too: the user stands there, so it is floor.
    pub fn update(&mut self, ltm: &TraversabilityMap, footprint: Option<(Vector2<f64>, f64)>) {
        self.begin_update();
        let side = ltm.side();
        let (ox, oy) = ltm.origin();
        for &c in ltm.observed() {
            let (x, y) = (c as usize % side, c as usize / side);
            let obs = match ltm.patch(x, y) {
                Patch::Vertical => self.rule.hit,
                Patch::Horizontal => self.rule.miss,
                Patch::Unknown => continue,
            };
            let (i, j) = (ox + x as i64, oy + y as i64);
            if self.cells.contains(i, j) {
                self.observe(i as usize, j as usize, obs);
            }
        }
        if let Some((centre, radius)) = footprint {
            let r = (radius / self.cell_m).ceil() as i64;
            let (ci, cj) = (
                (centre.x / self.cell_m).floor() as i64,
                (centre.y / self.cell_m).floor() as i64,
            );
            for j in cj - r..=cj + r {
                for i in ci - r..=ci + r {
                    if !self.cells.contains(i, j) {
                        continue;
                    }
                    let c = self.centre((i as usize, j as usize));
                    if (c - centre).norm() <= radius {
                        let miss = self.rule.miss;
                        self.observe(i as usize, j as usize, miss);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_hits_make_an_obstacle_and_state_changes_are_reported_once() {
        let mut m = GlobalMap::new(200.0, 200.0, 0.05, FusionRule::default());
        assert_eq!((m.width(), m.height()), (4000, 4000));
        assert_eq!(m.state(10, 10), CellState::Unknown);
        let mut changes = Vec::new();
        for k in 0..10 {
            m.begin_update();
            m.observe(10, 10, m.rule.hit);
            if !m.changed().is_empty() {
                changes.push(k);
            }
        }
        assert_eq!(m.state(10, 10), CellState::NonTraversable);
        assert_eq!(m.log_odds(10, 10), m.rule().max);
        // Reported twice: a planning obstacle after 2 hits (170), the
        // paper's non-traversable state after 5 (350).
        assert_eq!(changes, [1, 4]);
        assert!(m.is_obstacle(10, 10));
        // One tile of 64 x 64 i16 for a 200 m level.
        assert_eq!(m.allocated_bytes(), 64 * 64 * 2);
        assert_eq!(m.cell_of(Vector2::new(0.51, 0.49)), Some((10, 9)));
        assert_eq!(m.cell_of(Vector2::new(-0.01, 0.0)), None);
    }
}
