//! References the system is scored against: the true occupancy grid of a
//! level and the true shortest free path between two points.
//!
//! - [`OccupancyGrid::of_level`]: cell (i, j) of size c covers
//!   `[i c, (i+1) c) x [j c, (j+1) c)` (building frame, metres) and is
//!   occupied when a wall or box whose vertical extent meets the height band
//!   overlaps it with positive area. With the band `[0, 1.8]` this is what a
//!   1.75 m walker must avoid, head-level shelves included.
//! - [`shortest_free_path`]: any-angle shortest path (Lazy Theta*, Nash et
//!   al. 2010) for a body disc of a given radius, on a 5 cm configuration
//!   grid. Free cells are those whose centre is at least the radius from
//!   every obstacle; the grid path's corners are then pulled tight against
//!   the exact geometry. Corners stay polyline corners where the true path
//!   follows an arc of the body radius, which adds `2 r tan(a/2) - r a` per
//!   turn of angle `a` (2.3 cm for a 57-degree turn, 5.4 cm for 90): the
//!   length is within a few centimetres of the continuous optimum. It is the reference for path efficiency.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use nalgebra::Vector2;

use super::scene::{LevelScene, Solid};

/// Height band a standing 1.75 m person occupies, metres (issue 2: a body
/// touching anything whose extent meets [0, 1.8 m] collides).
pub const BODY_BAND_M: (f64, f64) = (0.0, 1.8);
/// The walker's body radius, metres.
pub const BODY_RADIUS_M: f64 = 0.25;
/// Configuration-grid cell of [`shortest_free_path`], metres.
pub const PATH_CELL_M: f64 = 0.05;

/// A boolean grid over a level: `true` = occupied.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    /// Cell size, metres.
    pub cell_m: f64,
    /// Cells along x.
    pub cols: usize,
    /// Cells along y.
    pub rows: usize,
    /// Row-major from y = 0 (south) upward: index `j * cols + i`.
    pub occupied: Vec<bool>,
}

impl OccupancyGrid {
    /// The ground-truth grid of a level for the height band `band_m`.
    pub fn of_level(level: &LevelScene, cell_m: f64, band_m: (f64, f64)) -> OccupancyGrid {
        let cols = (level.size_m[0] / cell_m).ceil() as usize;
        let rows = (level.size_m[1] / cell_m).ceil() as usize;
        let mut occupied = vec![false; cols * rows];
        for solid in level.solids.iter().filter(|s| s.meets_band(band_m)) {
            let (lo, hi) = solid.bounds();
            let i0 = ((lo.x / cell_m).floor().max(0.0) as usize).min(cols - 1);
            let j0 = ((lo.y / cell_m).floor().max(0.0) as usize).min(rows - 1);
            let i1 = ((hi.x / cell_m).floor().max(0.0) as usize).min(cols - 1);
            let j1 = ((hi.y / cell_m).floor().max(0.0) as usize).min(rows - 1);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let cell_lo = Vector2::new(i as f64 * cell_m, j as f64 * cell_m);
                    let cell_hi = cell_lo + Vector2::new(cell_m, cell_m);
                    if footprint_overlaps_rect(solid, cell_lo, cell_hi) {
                        occupied[j * cols + i] = true;
                    }
                }
            }
        }
        OccupancyGrid {
            cell_m,
            cols,
            rows,
            occupied,
        }
    }

    /// The cell containing a point, if inside the grid.
    pub fn cell_of(&self, p: Vector2<f64>) -> Option<(usize, usize)> {
        let (i, j) = ((p.x / self.cell_m).floor(), (p.y / self.cell_m).floor());
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.cols && (j as usize) < self.rows)
            .then_some((i as usize, j as usize))
    }

    /// Whether cell (i, j) is occupied.
    pub fn is_occupied(&self, i: usize, j: usize) -> bool {
        self.occupied[j * self.cols + i]
    }

    /// Number of occupied cells.
    pub fn occupied_count(&self) -> usize {
        self.occupied.iter().filter(|&&o| o).count()
    }

    /// A picture, north up: occupied black, free white.
    pub fn to_image(&self) -> image::GrayImage {
        image::GrayImage::from_fn(self.cols as u32, self.rows as u32, |x, y| {
            let j = self.rows - 1 - y as usize;
            image::Luma([if self.is_occupied(x as usize, j) {
                0
            } else {
                255
            }])
        })
    }
}

/// Separating-axis test: does the convex footprint overlap the rectangle
/// `[lo, hi]` with positive area?
fn footprint_overlaps_rect(solid: &Solid, lo: Vector2<f64>, hi: Vector2<f64>) -> bool {
    let rect = [lo, Vector2::new(hi.x, lo.y), hi, Vector2::new(lo.x, hi.y)];
    let separated = |axis: Vector2<f64>| {
        let (mut a0, mut a1) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &solid.footprint {
            let d = axis.dot(p);
            a0 = a0.min(d);
            a1 = a1.max(d);
        }
        let (mut b0, mut b1) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &rect {
            let d = axis.dot(p);
            b0 = b0.min(d);
            b1 = b1.max(d);
        }
        a1 <= b0 + 1e-12 || b1 <= a0 + 1e-12
    };
    if separated(Vector2::x()) || separated(Vector2::y()) {
        return false;
    }
    (0..4).all(|i| !separated(solid.side_plane(i).0))
}

/// A shortest free path for a body disc.
#[derive(Debug, Clone, PartialEq)]
pub struct FreePath {
    /// Length, metres.
    pub length_m: f64,
    /// Corners from start to goal, metres (building frame).
    pub points: Vec<Vector2<f64>>,
}

/// Why no free path could be found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FreePathError {
    /// The start or goal has no free configuration within half a metre.
    #[error("{which} ({x:.2}, {y:.2}) is not reachable by a body of radius {radius_m} m")]
    Blocked {
        /// "start" or "goal".
        which: &'static str,
        /// The point, metres.
        x: f64,
        /// The point, metres.
        y: f64,
        /// The body radius, metres.
        radius_m: f64,
    },
    /// Start and goal are in different free regions.
    #[error("no free path between the start and the goal for a body of radius {radius_m} m")]
    Disconnected {
        /// The body radius, metres.
        radius_m: f64,
    },
}

/// Configuration space of a level: cells whose centre keeps `radius_m` from
/// every obstacle in the body band.
pub struct FreeSpace {
    cell_m: f64,
    cols: usize,
    rows: usize,
    free: Vec<bool>,
}

impl FreeSpace {
    /// Builds the free space of a level for a disc of `radius_m`.
    pub fn new(level: &LevelScene, radius_m: f64, band_m: (f64, f64), cell_m: f64) -> FreeSpace {
        let cols = (level.size_m[0] / cell_m).floor() as usize;
        let rows = (level.size_m[1] / cell_m).floor() as usize;
        let mut free = vec![true; cols * rows];
        // The level's edge is a boundary too.
        for j in 0..rows {
            for i in 0..cols {
                let c = Self::centre_of(cell_m, i, j);
                if c.x < radius_m
                    || c.y < radius_m
                    || c.x > level.size_m[0] - radius_m
                    || c.y > level.size_m[1] - radius_m
                {
                    free[j * cols + i] = false;
                }
            }
        }
        for solid in level.solids.iter().filter(|s| s.meets_band(band_m)) {
            let (lo, hi) = solid.bounds();
            let span = |v: f64, n: usize| {
                ((v / cell_m).floor().max(0.0) as usize).min(n.saturating_sub(1))
            };
            for j in span(lo.y - radius_m, rows)..=span(hi.y + radius_m, rows) {
                for i in span(lo.x - radius_m, cols)..=span(hi.x + radius_m, cols) {
                    let k = j * cols + i;
                    if free[k] && solid.footprint_distance(Self::centre_of(cell_m, i, j)) < radius_m
                    {
                        free[k] = false;
                    }
                }
            }
        }
        FreeSpace {
            cell_m,
            cols,
            rows,
            free,
        }
    }

    fn centre_of(cell_m: f64, i: usize, j: usize) -> Vector2<f64> {
        Vector2::new((i as f64 + 0.5) * cell_m, (j as f64 + 0.5) * cell_m)
    }

    fn centre(&self, k: usize) -> Vector2<f64> {
        Self::centre_of(self.cell_m, k % self.cols, k / self.cols)
    }

    fn is_free(&self, i: i64, j: i64) -> bool {
        i >= 0
            && j >= 0
            && (i as usize) < self.cols
            && (j as usize) < self.rows
            && self.free[j as usize * self.cols + i as usize]
    }

    /// The free cell nearest to `p` within `max_m`.
    fn nearest_free(&self, p: Vector2<f64>, max_m: f64) -> Option<usize> {
        let ci = (p.x / self.cell_m).floor() as i64;
        let cj = (p.y / self.cell_m).floor() as i64;
        let reach = (max_m / self.cell_m).ceil() as i64;
        let mut best: Option<(f64, usize)> = None;
        for j in cj - reach..=cj + reach {
            for i in ci - reach..=ci + reach {
                if self.is_free(i, j) {
                    let k = j as usize * self.cols + i as usize;
                    let d = (self.centre(k) - p).norm();
                    if d <= max_m && best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, k));
                    }
                }
            }
        }
        best.map(|(_, k)| k)
    }

    /// Whether the straight segment between two cell centres stays in free
    /// cells (sampled every quarter cell).
    fn line_of_sight(&self, a: usize, b: usize) -> bool {
        let (pa, pb) = (self.centre(a), self.centre(b));
        let steps = ((pb - pa).norm() / (0.25 * self.cell_m)).ceil().max(1.0) as usize;
        (0..=steps).all(|s| {
            let p = pa + (pb - pa) * (s as f64 / steps as f64);
            self.is_free(
                (p.x / self.cell_m).floor() as i64,
                (p.y / self.cell_m).floor() as i64,
            )
        })
    }

    /// Lazy Theta* from `start` to `goal` (points snapped to the nearest free
    /// cell within 0.5 m).
    pub fn shortest_path(
        &self,
        start: Vector2<f64>,
        goal: Vector2<f64>,
        radius_m: f64,
    ) -> Result<FreePath, FreePathError> {
        let blocked = |which, p: Vector2<f64>| FreePathError::Blocked {
            which,
            x: p.x,
            y: p.y,
            radius_m,
        };
        let s = self
            .nearest_free(start, 0.5)
            .ok_or_else(|| blocked("start", start))?;
        let g = self
            .nearest_free(goal, 0.5)
            .ok_or_else(|| blocked("goal", goal))?;
        let n = self.free.len();
        let mut cost = vec![f64::INFINITY; n];
        let mut parent = vec![usize::MAX; n];
        let mut closed = vec![false; n];
        let mut open = BinaryHeap::new();
        let goal_c = self.centre(g);
        let h = |k: usize| (self.centre(k) - goal_c).norm();
        cost[s] = 0.0;
        parent[s] = s;
        open.push(Open { f: h(s), k: s });
        let neighbours = [
            (-1i64, -1i64),
            (0, -1),
            (1, -1),
            (-1, 0),
            (1, 0),
            (-1, 1),
            (0, 1),
            (1, 1),
        ];
        while let Some(Open { k, .. }) = open.pop() {
            if closed[k] {
                continue;
            }
            let (ki, kj) = ((k % self.cols) as i64, (k / self.cols) as i64);
            // Lazy Theta*: the parent was assumed visible; check it now.
            if !self.line_of_sight(parent[k], k) {
                let mut best = (f64::INFINITY, usize::MAX);
                for (di, dj) in neighbours {
                    let (i, j) = (ki + di, kj + dj);
                    if self.is_free(i, j) {
                        let m = j as usize * self.cols + i as usize;
                        let c = cost[m] + (self.centre(m) - self.centre(k)).norm();
                        if closed[m] && c < best.0 && self.step_allowed(ki, kj, di, dj) {
                            best = (c, m);
                        }
                    }
                }
                cost[k] = best.0;
                parent[k] = best.1;
            }
            if k == g {
                break;
            }
            closed[k] = true;
            for (di, dj) in neighbours {
                let (i, j) = (ki + di, kj + dj);
                if !self.is_free(i, j) || !self.step_allowed(ki, kj, di, dj) {
                    continue;
                }
                let m = j as usize * self.cols + i as usize;
                if closed[m] {
                    continue;
                }
                let p = parent[k];
                let c = cost[p] + (self.centre(p) - self.centre(m)).norm();
                if c < cost[m] {
                    cost[m] = c;
                    parent[m] = p;
                    open.push(Open { f: c + h(m), k: m });
                }
            }
        }
        if parent[g] == usize::MAX || !cost[g].is_finite() {
            return Err(FreePathError::Disconnected { radius_m });
        }
        let mut cells = vec![g];
        while *cells.last().expect("non-empty") != s {
            let k = *cells.last().expect("non-empty");
            cells.push(parent[k]);
        }
        cells.reverse();
        let mut points = Vec::with_capacity(cells.len() + 2);
        points.push(start);
        points.extend(cells.iter().map(|&k| self.centre(k)));
        points.push(goal);
        points.dedup_by(|a, b| (*a - *b).norm() < 1e-9);
        Ok(FreePath {
            length_m: polyline_length(&points),
            points,
        })
    }

    /// Pulls each corner of a grid path toward the straight line between its
    /// neighbours while the exact geometry stays clear, so corners end up
    /// hugging obstacles at the body radius instead of at grid cell centres.
    fn tighten(&self, level: &LevelScene, path: &mut FreePath, radius_m: f64, band_m: (f64, f64)) {
        let clear = |a, b| level.segment_is_clear(a, b, radius_m - 1e-6, band_m);
        for _sweep in 0..12 {
            let mut changed = false;
            let mut i = 1;
            while i + 1 < path.points.len() {
                let (a, v, b) = (path.points[i - 1], path.points[i], path.points[i + 1]);
                let target = a
                    + (b - a)
                        * (((v - a).dot(&(b - a))) / (b - a).norm_squared().max(1e-12))
                            .clamp(0.0, 1.0);
                if clear(a, b) {
                    path.points.remove(i);
                    changed = true;
                    continue;
                }
                // The old corner may sit a hair inside the exact clearance
                // (grid cells are tested at centres); only move if it is clear.
                if clear(a, v) && clear(v, b) {
                    let (mut lo, mut hi) = (0.0, 1.0);
                    for _ in 0..20 {
                        let mid = 0.5 * (lo + hi);
                        let p = v + (target - v) * mid;
                        if clear(a, p) && clear(p, b) {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    if lo > 0.0 {
                        let p = v + (target - v) * lo;
                        if (p - v).norm() > 1e-6 {
                            changed = true;
                        }
                        path.points[i] = p;
                    }
                }
                i += 1;
            }
            if !changed {
                break;
            }
        }
        path.length_m = polyline_length(&path.points);
    }

    /// A diagonal step may not cut the corner of a blocked cell.
    fn step_allowed(&self, i: i64, j: i64, di: i64, dj: i64) -> bool {
        di == 0 || dj == 0 || (self.is_free(i + di, j) && self.is_free(i, j + dj))
    }
}

#[derive(PartialEq)]
struct Open {
    f: f64,
    k: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on f, ties by cell index for determinism.
        other
            .f
            .total_cmp(&self.f)
            .then_with(|| other.k.cmp(&self.k))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The shortest free path between two floor points for a disc of
/// `radius_m` (body band [`BODY_BAND_M`], 5 cm configuration grid).
pub fn shortest_free_path(
    level: &LevelScene,
    from: Vector2<f64>,
    to: Vector2<f64>,
    radius_m: f64,
) -> Result<FreePath, FreePathError> {
    let space = FreeSpace::new(level, radius_m, BODY_BAND_M, PATH_CELL_M);
    let mut path = space.shortest_path(from, to, radius_m)?;
    space.tighten(level, &mut path, radius_m, BODY_BAND_M);
    Ok(path)
}

/// Length of a polyline, metres.
pub fn polyline_length(points: &[Vector2<f64>]) -> f64 {
    points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use wayfinder_api::building::Building;

    fn level(walls: serde_json::Value, clutter: serde_json::Value) -> LevelScene {
        let b = Building::from_json(
            &serde_json::json!({
                "format": "wayfinder-building/1", "name": "T", "origin": {"lat": 0.0, "lon": 0.0}, "north_deg": 0.0,
                "levels": [{ "level": 0, "size": [10.0, 6.0], "ceiling": 2.5, "walls": walls, "clutter": clutter }],
                "pois": []
            })
            .to_string(),
        )
        .expect("valid");
        LevelScene::new(&b.levels[0])
    }

    #[test]
    fn head_level_shelf_is_an_obstacle_for_a_walker_but_not_for_a_cane() {
        let l = level(
            serde_json::json!([]),
            serde_json::json!([{ "label": "wall shelf", "min": [2.0, 5.6, 1.3], "max": [3.0, 5.9, 1.7] }]),
        );
        let walker = OccupancyGrid::of_level(&l, 0.05, BODY_BAND_M);
        let cane = OccupancyGrid::of_level(&l, 0.05, (0.0, 1.0));
        let (i, j) = walker.cell_of(Vector2::new(2.5, 5.75)).expect("inside");
        assert!(walker.is_occupied(i, j));
        assert!(!cane.is_occupied(i, j));
        // 1.0 m x 0.3 m at 5 cm = 20 x 6 cells, exactly.
        assert_eq!(walker.occupied_count(), 120);
    }

    #[test]
    fn diagonal_wall_cells_follow_its_footprint() {
        let l = level(
            serde_json::json!([{ "from": [1.0, 1.0], "to": [5.0, 5.0], "thickness": 0.1 }]),
            serde_json::json!([]),
        );
        let g = OccupancyGrid::of_level(&l, 0.1, BODY_BAND_M);
        let on = g.cell_of(Vector2::new(3.0, 3.0)).expect("inside");
        let off = g.cell_of(Vector2::new(3.3, 2.7)).expect("inside");
        assert!(g.is_occupied(on.0, on.1) && !g.is_occupied(off.0, off.1));
    }

    #[test]
    fn free_path_in_open_room_is_the_straight_line() {
        let l = level(serde_json::json!([]), serde_json::json!([]));
        let p = shortest_free_path(
            &l,
            Vector2::new(1.0, 1.0),
            Vector2::new(9.0, 5.0),
            BODY_RADIUS_M,
        )
        .expect("path");
        let straight = (8.0f64 * 8.0 + 4.0 * 4.0).sqrt();
        assert!(
            (p.length_m - straight).abs() < 0.02,
            "{} vs {straight}",
            p.length_m
        );
    }

    #[test]
    fn free_path_goes_around_a_wall_through_the_gap() {
        // A wall across the room at x = 5 with a 1 m gap at the top.
        let l = level(
            serde_json::json!([{ "from": [5.0, 0.0], "to": [5.0, 5.0] }]),
            serde_json::json!([]),
        );
        let p = shortest_free_path(
            &l,
            Vector2::new(2.0, 1.0),
            Vector2::new(8.0, 1.0),
            BODY_RADIUS_M,
        )
        .expect("path");
        // The continuous optimum: tangents to the 0.25 m circles around the
        // wall's top corners (4.925, 5) and (5.075, 5), arcs, and the 0.15 m
        // across the wall's end: 2 (4.949 + 0.2475) + 0.15 = 10.543 m. A
        // polyline's corner replaces each 57-degree arc by two tangents,
        // 2.3 cm longer (2 r tan(a/2) - r a), so 10.589 m is the best polyline.
        let optimum = 10.543;
        assert!(
            p.length_m >= optimum - 0.01 && p.length_m <= optimum + 0.046 + 0.02,
            "{} vs {optimum}: {:?}",
            p.length_m,
            p.points
        );
        // A body of 0.6 m radius does not fit through the 1 m gap.
        let e = shortest_free_path(&l, Vector2::new(2.0, 1.0), Vector2::new(8.0, 1.0), 0.6)
            .expect_err("no path");
        assert!(matches!(e, FreePathError::Disconnected { .. }));
    }
}
