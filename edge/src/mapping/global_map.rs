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
//!
//! Shared map (issue 6): a building's fused map, downloaded or received
//! live as [`wayfinder_api::map_tiles::Tile`]s, is a prior held in a layer
//! of its own ([`apply_shared`], [`shared`]). It never enters this
//! wearable's log-odds: obstacles, the distance map, the proximity alert,
//! waypoints and "map unknown ahead" stay this wearable's own evidence.
//! The prior only lowers the planning cost of cells this wearable has not
//! observed: where the shared map says free floor, [`planning_state`] says
//! traversable, so paths prefer floor others walked over the unknown.
//! Once this wearable observes a cell, its own state decides (own
//! observations override the prior). A wrong shared map (a walker whose
//! pose drifted) can therefore mislead a plan until the camera sees, but
//! never block one or hide an obstacle. Measured reason: with the shared
//! values fused into the log-odds, one walk whose pose drifted (103 lost
//! frames, 12.8 % of free cells marked occupied) put walls across the
//! mobility course's corridor, and the next two walkers found no path for
//! 98 s and 131 s.
//!
//! Every observation is also summed, unclamped by the map (clamped to
//! `max - min`), into a pending delta that [`take_update`] hands out as a
//! [`MapUpdate`] for the building server and resets. The pending grid holds
//! one value per cell, so it is a bounded queue: while the server cannot
//! be reached, evidence keeps summing into it and nothing is lost.
//! Shared tiles are 256 x 256 cells of 5 cm ([`wayfinder_api::map_tiles`]),
//! in the same level frame: shared cell (i, j) is GTM cell (i, j).
//!
//! [`apply_shared`]: GlobalMap::apply_shared
//! [`take_update`]: GlobalMap::take_update
//! [`shared`]: GlobalMap::shared
//! [`planning_state`]: GlobalMap::planning_state

use nalgebra::Vector2;
use wayfinder_api::map_tiles::{CELL_M, MapUpdate, TILE_AREA, TILE_CELLS, Tile, TileDelta, TileId};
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
    /// Cells this wearable has observed (shared values no longer apply).
    own: TiledGrid<bool>,
    /// The shared map (prior), as received.
    prior: TiledGrid<LogOdds>,
    /// Own evidence not yet handed out by `take_update`, per cell.
    pending: TiledGrid<i16>,
    /// Shared tiles holding pending evidence (flags by shared tile index,
    /// and the list of flagged tiles).
    pending_flag: Vec<bool>,
    pending_tiles: Vec<TileId>,
    shared_tiles_x: usize,
}

impl GlobalMap {
    /// A map of a `width_m` x `height_m` level at `cell_m`, all unknown.
    pub fn new(width_m: f64, height_m: f64, cell_m: f64, rule: FusionRule) -> GlobalMap {
        // The building server's rule (a level of 20 m is 400 cells of 5 cm
        // however 20 / 0.05 rounds), so uploads never reach past its edge.
        let cells = |m: f64| (m / cell_m - 1e-9).ceil().max(1.0) as usize;
        let (w, h) = (cells(width_m), cells(height_m));
        let (stx, sty) = (w.div_ceil(TILE_CELLS), h.div_ceil(TILE_CELLS));
        GlobalMap {
            cell_m,
            rule,
            cells: TiledGrid::new(w, h, 0),
            changed: Vec::with_capacity(1 << 14),
            updates: 0,
            own: TiledGrid::new(w, h, false),
            prior: TiledGrid::new(w, h, 0),
            pending: TiledGrid::new(w, h, 0),
            pending_flag: vec![false; stx * sty],
            pending_tiles: Vec::with_capacity(stx * sty),
            shared_tiles_x: stx,
        }
    }

    /// Whether this map can exchange tiles with the building server (its
    /// cells are the shared map's 5 cm).
    pub fn shares_cells(&self) -> bool {
        (self.cell_m - CELL_M).abs() < 1e-9
    }

    /// Cells with any evidence, own or shared (log-odds other than 0).
    pub fn known_cells(&self) -> usize {
        (0..self.height())
            .flat_map(|j| (0..self.width()).map(move |i| (i, j)))
            .filter(|&(i, j)| self.cells.get(i, j) != 0 || self.prior.get(i, j) != 0)
            .count()
    }

    /// A cell's shared (prior) value, 0 where the shared map knows nothing.
    #[inline]
    pub fn shared(&self, i: usize, j: usize) -> LogOdds {
        self.prior.get(i, j)
    }

    /// The state planning costs a cell by: this wearable's own state where
    /// it has observed the cell or holds evidence, else traversable where
    /// the shared map says free floor, else unknown (a shared wall only
    /// counts once seen: module docs).
    #[inline]
    pub fn planning_state(&self, i: usize, j: usize) -> CellState {
        let own = self.cells.get(i, j);
        if own != 0 || self.own.get(i, j) {
            return self.rule.state(own);
        }
        match self.rule.state(self.prior.get(i, j)) {
            CellState::Traversable => CellState::Traversable,
            _ => CellState::Unknown,
        }
    }

    /// Whether this wearable has observed a cell itself.
    pub fn observed_here(&self, i: usize, j: usize) -> bool {
        self.own.get(i, j)
    }

    /// Takes a shared tile as the prior (module docs), noting the cells
    /// whose [`planning_state`] changed like an update does (call
    /// [`clear_changes`] first). Cells outside the level are ignored, and
    /// so is the whole tile if the cells are not the shared map's 5 cm.
    /// Returns how many cells' shared value changed.
    ///
    /// [`planning_state`]: GlobalMap::planning_state
    /// [`clear_changes`]: GlobalMap::clear_changes
    pub fn apply_shared(&mut self, tile: &Tile) -> usize {
        if !self.shares_cells() {
            return 0;
        }
        let (i0, j0) = (
            tile.id.tx as usize * TILE_CELLS,
            tile.id.ty as usize * TILE_CELLS,
        );
        if i0 >= self.width() || j0 >= self.height() || tile.cells.len() != TILE_AREA {
            return 0;
        }
        let (w, h) = (
            TILE_CELLS.min(self.width() - i0),
            TILE_CELLS.min(self.height() - j0),
        );
        let mut written = 0;
        for y in 0..h {
            let row = &tile.cells[y * TILE_CELLS..y * TILE_CELLS + w];
            for (x, &shared) in row.iter().enumerate() {
                let (i, j) = (i0 + x, j0 + y);
                let value = shared.clamp(self.rule.min, self.rule.max);
                if self.prior.get(i, j) == value {
                    continue;
                }
                let before = self.planning_state(i, j);
                self.prior.set(i, j, value);
                written += 1;
                if self.planning_state(i, j) != before {
                    self.changed.push((i, j));
                }
            }
        }
        written
    }

    /// Whether any own evidence waits to be handed out.
    pub fn has_pending(&self) -> bool {
        !self.pending_tiles.is_empty()
    }

    /// Hands out the own evidence gathered since the last call as an
    /// update numbered `sequence` (None if there is none, or if the cells
    /// are not the shared map's 5 cm) and resets it.
    pub fn take_update(&mut self, sequence: u64) -> Option<MapUpdate> {
        if self.pending_tiles.is_empty() || !self.shares_cells() {
            return None;
        }
        self.pending_tiles.sort_unstable_by_key(|t| (t.ty, t.tx));
        let mut update = MapUpdate {
            sequence,
            tiles: Vec::with_capacity(self.pending_tiles.len()),
        };
        for id in self.pending_tiles.drain(..) {
            self.pending_flag[id.ty as usize * self.shared_tiles_x + id.tx as usize] = false;
            let (i0, j0) = (id.tx as usize * TILE_CELLS, id.ty as usize * TILE_CELLS);
            let (i1, j1) = (
                (i0 + TILE_CELLS).min(self.pending.width()),
                (j0 + TILE_CELLS).min(self.pending.height()),
            );
            let mut cells = Vec::new();
            for j in j0..j1 {
                for i in i0..i1 {
                    let d = self.pending.get(i, j);
                    if d != 0 {
                        cells.push((TileId::of_cell(i, j).1, d));
                        self.pending.set(i, j, 0);
                    }
                }
            }
            if !cells.is_empty() {
                update.tiles.push(TileDelta { tile: id, cells });
            }
        }
        (!update.tiles.is_empty()).then_some(update)
    }

    fn note_change(&mut self, i: usize, j: usize, before: LogOdds, after: LogOdds) {
        if self.rule.state(before) != self.rule.state(after)
            || (before >= PLANNING_OBSTACLE) != (after >= PLANNING_OBSTACLE)
        {
            self.changed.push((i, j));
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

    /// Forgets the last changes without starting a frame's update (before
    /// [`apply_shared`](GlobalMap::apply_shared) between frames).
    pub fn clear_changes(&mut self) {
        self.changed.clear();
    }

    /// Fuses one observation into a cell, noting a state change.
    #[inline]
    pub fn observe(&mut self, i: usize, j: usize, observation: LogOdds) {
        let before = self.cells.get(i, j);
        let after = self.rule.fuse(before, observation);
        if after != before {
            self.cells.set(i, j, after);
            self.note_change(i, j, before, after);
        }
        if !self.own.get(i, j) {
            self.own.set(i, j, true);
        }
        let span = self.rule.max as i32 - self.rule.min as i32;
        let p = self.pending.get_mut(i, j);
        *p = (*p as i32 + observation as i32).clamp(-span, span) as i16;
        let tile = (j / TILE_CELLS) * self.shared_tiles_x + i / TILE_CELLS;
        if !self.pending_flag[tile] {
            self.pending_flag[tile] = true;
            self.pending_tiles.push(TileId {
                tx: (i / TILE_CELLS) as u32,
                ty: (j / TILE_CELLS) as u32,
            });
        }
    }

    /// Fuses a frame's LTM: vertical patches add `hit`, horizontal `miss`,
    /// floor-only `miss` where the cell's log-odds is not above 0.
    /// With `footprint`, the cells under the user's body (centre, radius m)
    /// add `miss` too: the user stands there, so it is floor.
    pub fn update(&mut self, ltm: &TraversabilityMap, footprint: Option<(Vector2<f64>, f64)>) {
        self.begin_update();
        let side = ltm.side();
        let (ox, oy) = ltm.origin();
        for &c in ltm.observed() {
            let (x, y) = (c as usize % side, c as usize / side);
            let (i, j) = (ox + x as i64, oy + y as i64);
            if !self.cells.contains(i, j) {
                continue;
            }
            let (i, j) = (i as usize, j as usize);
            let obs = match ltm.patch(x, y) {
                Patch::Vertical => self.rule.hit,
                Patch::Horizontal => self.rule.miss,
                // Floor seen but not what is above it: it may clear a cell
                // only where the map does not lean toward an obstacle
                // already (an overhang seen from afar stays when the user
                // comes close enough for it to leave the top of the view).
                Patch::FloorOnly if self.cells.get(i, j) > 0 => continue,
                Patch::FloorOnly => self.rule.miss,
                Patch::Unknown => continue,
            };
            self.observe(i, j, obs);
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

    /// Evidence of touch: the user, walking on Straight, has not moved (the
    /// body stands against something the camera did not map: the floor
    /// beside the body is never in view). The cells just beyond the body's
    /// front edge (`centre`, `heading_rad`, `radius_m`), over
    /// [`BUMP_HALF_ANGLE`] each side, get [`BUMP_HITS`] hits: a planning
    /// obstacle whatever the cell held, until views of free floor there
    /// outweigh the touch.
    /// Part of the current update (after [`update`](GlobalMap::update)).
    pub fn bump(&mut self, centre: Vector2<f64>, heading_rad: f64, radius_m: f64) {
        let hit = self.rule.hit;
        self.touch(centre, heading_rad, radius_m, hit);
    }

    /// Takes a [`bump`](GlobalMap::bump) back: the same cells lose the hits
    /// it gave them. A cell the bump did not drive into the upper clamp is
    /// as it was before (seen as free floor: free again); one it did (an
    /// unknown cell) is left about unknown, not free: the camera settles
    /// it. Part of the current update.
    pub fn retract_bump(&mut self, centre: Vector2<f64>, heading_rad: f64, radius_m: f64) {
        let hit = self.rule.hit;
        self.touch(centre, heading_rad, radius_m, -hit);
    }

    /// [`BUMP_HITS`] times `observation` on each cell of a bump's arc.
    fn touch(
        &mut self,
        centre: Vector2<f64>,
        heading_rad: f64,
        radius_m: f64,
        observation: LogOdds,
    ) {
        let reach = radius_m + self.cell_m;
        let steps = (2.0 * BUMP_HALF_ANGLE * reach / (0.5 * self.cell_m)).ceil() as i64;
        // The arc's points are half a cell apart: a cell is met on a few
        // consecutive points, or again a few points later where the arc
        // grazes a corner; each cell is marked once (a retraction must take
        // back exactly what the bump gave).
        let mut recent = [None; 4];
        for k in 0..=steps {
            let a = heading_rad - BUMP_HALF_ANGLE + 2.0 * BUMP_HALF_ANGLE * k as f64 / steps as f64;
            let p = centre + Vector2::new(a.cos(), a.sin()) * reach;
            let Some(cell) = self.cell_of(p) else {
                continue;
            };
            if recent.contains(&Some(cell)) {
                continue;
            }
            recent.rotate_right(1);
            recent[0] = Some(cell);
            for _ in 0..BUMP_HITS {
                self.observe(cell.0, cell.1, observation);
            }
        }
    }
}

/// Half the arc of cells a bump marks, rad (30 degrees: the front of the
/// body, not its sides).
pub const BUMP_HALF_ANGLE: f64 = std::f64::consts::FRAC_PI_6;

/// Hits a bump adds to each cell it marks (from the lower clamp to past
/// the planning threshold).
pub const BUMP_HITS: usize = 5;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bump_marks_the_cells_in_front_of_the_body_only() {
        let mut m = GlobalMap::new(10.0, 10.0, 0.05, FusionRule::default());
        let centre = Vector2::new(5.0, 5.0);
        let ahead = m.cell_of(centre + Vector2::new(0.0, 0.3)).expect("inside");
        // Facing +y. A cell seen as free floor before is marked too.
        for _ in 0..10 {
            let miss = m.rule().miss;
            m.observe(ahead.0, ahead.1, miss);
        }
        m.begin_update();
        m.bump(centre, std::f64::consts::FRAC_PI_2, 0.25);
        let marked: Vec<(usize, usize)> = m.changed().to_vec();
        assert!(marked.len() >= 5, "{marked:?}");
        for &c in &marked {
            assert!(m.is_obstacle(c.0, c.1));
            let d = m.centre(c) - centre;
            assert!(d.y > 0.2 && d.x.abs() < 0.2, "{d:?}");
            assert!((d.norm() - 0.30).abs() < 0.05, "{}", d.norm());
        }
        // Straight ahead is marked; behind and beside are not.
        assert!(m.is_obstacle(ahead.0, ahead.1));
        assert!(!m.is_obstacle(100, 94));
        assert!(!m.is_obstacle(106, 100));
        // Free floor seen there afterwards clears it again.
        for _ in 0..5 {
            m.begin_update();
            let miss = m.rule().miss;
            m.observe(ahead.0, ahead.1, miss);
        }
        assert!(!m.is_obstacle(ahead.0, ahead.1));
    }

    #[test]
    fn a_retracted_bump_leaves_its_cells_unknown_and_reports_them() {
        let mut m = GlobalMap::new(10.0, 10.0, 0.05, FusionRule::default());
        let centre = Vector2::new(5.0, 5.0);
        let ahead = m.cell_of(centre + Vector2::new(0.3, 0.0)).expect("inside");
        // Seen as free floor to the lower clamp, then bumped facing +x.
        for _ in 0..10 {
            let miss = m.rule().miss;
            m.observe(ahead.0, ahead.1, miss);
        }
        m.begin_update();
        m.bump(centre, 0.0, 0.25);
        let bumped: Vec<(usize, usize)> = m.changed().to_vec();
        assert!(m.is_obstacle(ahead.0, ahead.1));
        m.begin_update();
        m.retract_bump(centre, 0.0, 0.25);
        // The same cells, each reported once, none an obstacle now: the
        // one seen as free floor before is free again, the others (unknown
        // before) are unknown, not taken for free floor.
        let mut retracted: Vec<(usize, usize)> = m.changed().to_vec();
        let mut expected = bumped.clone();
        retracted.sort();
        expected.sort();
        assert_eq!(retracted, expected);
        assert!(bumped.len() >= 5, "{bumped:?}");
        for &(i, j) in &bumped {
            assert!(!m.is_obstacle(i, j), "({i}, {j})");
            let before = if (i, j) == ahead {
                CellState::Traversable
            } else {
                CellState::Unknown
            };
            assert_eq!(m.state(i, j), before, "({i}, {j})");
        }
    }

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

    #[test]
    fn own_evidence_goes_out_once_and_comes_back_as_a_prior_that_own_cells_ignore() {
        let rule = FusionRule::default();
        let mut a = GlobalMap::new(20.0, 15.0, 0.05, rule);
        assert!(a.shares_cells() && !a.has_pending());
        assert_eq!(a.take_update(1), None);
        // Wearable A sees a wall at column 300 (shared tile 1) three times
        // and floor at (10, 10) (tile 0) once.
        for _ in 0..3 {
            a.begin_update();
            for j in 0..40 {
                a.observe(300, j, rule.hit);
            }
            a.observe(10, 10, rule.miss);
        }
        let update = a.take_update(7).expect("evidence");
        assert_eq!(update.sequence, 7);
        assert_eq!(
            update.tiles.iter().map(|t| t.tile).collect::<Vec<_>>(),
            [TileId { tx: 0, ty: 0 }, TileId { tx: 1, ty: 0 }]
        );
        // Unclamped by the map: three hits are 255 even though a cell
        // would hold the same; the server clamps when it fuses.
        assert_eq!(
            update.tiles[0].cells,
            [(TileId::of_cell(10, 10).1, 3 * rule.miss)]
        );
        assert_eq!(update.tiles[1].cells.len(), 40);
        assert!(
            update.tiles[1]
                .cells
                .iter()
                .all(|&(_, d)| d == 3 * rule.hit)
        );
        assert_eq!(a.take_update(8), None, "handed out once");

        // The server fuses it into its tiles (api's rule) ...
        let shared: Vec<Tile> = update
            .tiles
            .iter()
            .map(|d| {
                let mut t = Tile::unknown(d.tile);
                t.fuse(d, &rule);
                t
            })
            .collect();
        // ... and wearable B, which saw row 20 of column 300 as floor
        // itself, takes them as a prior.
        let mut b = GlobalMap::new(20.0, 15.0, 0.05, rule);
        b.begin_update();
        b.observe(300, 20, rule.miss);
        b.clear_changes();
        let written: usize = shared.iter().map(|t| b.apply_shared(t)).sum();
        assert_eq!(written, 1 + 40);
        assert_eq!(b.known_cells(), 41);
        // The prior never enters B's own log-odds: a shared wall is no
        // obstacle until B sees it; shared floor plans as traversable.
        assert_eq!((b.shared(300, 5), b.log_odds(300, 5)), (3 * rule.hit, 0));
        assert!(!b.is_obstacle(300, 5));
        assert_eq!(b.planning_state(300, 5), CellState::Unknown);
        assert_eq!(
            b.planning_state(10, 10),
            CellState::Unknown,
            "-123 is not yet free"
        );
        assert!(b.changed().is_empty(), "no planning state changed");
        let mut floor = Tile::unknown(TileId { tx: 0, ty: 0 });
        floor.cells[TileId::of_cell(10, 10).1 as usize] = rule.min;
        assert_eq!(b.apply_shared(&floor), 1);
        assert_eq!(b.planning_state(10, 10), CellState::Traversable);
        assert_eq!(b.changed(), [(10, 10)]);
        // Own observations override: B's floor at (300, 20) stays its own.
        assert_eq!(b.planning_state(300, 20), CellState::Unknown);
        b.begin_update();
        b.observe(10, 10, rule.hit);
        assert_eq!(
            b.planning_state(10, 10),
            CellState::Unknown,
            "B saw something"
        );
        // B's upload holds only B's own evidence, not the prior.
        let mine = b.take_update(1).expect("B's evidence");
        let cells: Vec<(u16, LogOdds)> = mine.tiles.iter().flat_map(|t| t.cells.clone()).collect();
        assert_eq!(
            cells,
            [
                (TileId::of_cell(10, 10).1, rule.hit),
                (TileId::of_cell(300, 20).1, rule.miss)
            ]
        );
    }

    #[test]
    fn shared_tiles_past_the_level_edge_are_cut_and_values_clamped() {
        let rule = FusionRule::default();
        // 15 m = 300 cells: shared tile 1 covers columns 256..512.
        let mut m = GlobalMap::new(15.0, 15.0, 0.05, rule);
        let mut t = Tile::unknown(TileId { tx: 1, ty: 1 });
        t.cells.fill(i16::MAX);
        assert_eq!(m.apply_shared(&t), 44 * 44);
        assert_eq!(m.shared(299, 299), rule.max);
        assert_eq!(m.log_odds(299, 299), 0);
        assert_eq!(m.apply_shared(&Tile::unknown(TileId { tx: 2, ty: 0 })), 0);
        assert_eq!(m.known_cells(), 44 * 44);
        // A map of other cells than the shared 5 cm exchanges nothing.
        let mut coarse = GlobalMap::new(15.0, 15.0, 0.1, rule);
        assert!(!coarse.shares_cells());
        coarse.begin_update();
        coarse.observe(3, 3, rule.hit);
        assert_eq!(coarse.take_update(1), None);
        assert_eq!(coarse.apply_shared(&t), 0);
    }
}
