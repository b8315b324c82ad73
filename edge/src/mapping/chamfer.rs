//! The chamfer distance map of the paper's Section 3.4: for every cell of
//! the global map, the distance to the nearest obstacle cell (for planning:
//! [`GlobalMap::is_obstacle`]), used to
//! inflate obstacles by the body radius, to keep paths and waypoints clear
//! of walls (equation 5's `CF`), and for the proximity alert.
//!
//! Distances use the 3-4 chamfer metric (straight step 3, diagonal 4; within
//! 6 % of Euclidean) in units of a third of a cell, capped at `cap` (beyond
//! it no decision changes). The map is kept up to date incrementally: when
//! obstacle cells change, only a window around them is recomputed. A change
//! at cell c can only alter distances within `cap` of c, and the true
//! nearest obstacle of any cell in that window lies within `cap` of it, so
//! recomputing the window from the obstacles in a margin of `cap` around it
//! (a two-pass chamfer sweep) gives exactly the from-scratch result there
//! (tested against a full recomputation).
//!
//! Frame: the global map's cells.

use nalgebra::Vector2;

use super::global_map::GlobalMap;
use super::tiled_grid::TiledGrid;

/// Chamfer units per cell (straight step).
pub const UNITS_PER_CELL: u16 = 3;
const DIAGONAL: u16 = 4;

/// The distance map.
#[derive(Debug, Clone)]
pub struct ChamferMap {
    cap: u16,
    dist: TiledGrid<u16>,
    scratch: Vec<u16>,
    changed: Vec<(usize, usize)>,
}

impl ChamferMap {
    /// A map for `gtm`, capped at `cap_cells` cells, with no obstacles.
    pub fn new(gtm: &GlobalMap, cap_cells: u16) -> ChamferMap {
        let cap = cap_cells * UNITS_PER_CELL;
        ChamferMap {
            cap,
            dist: TiledGrid::new(gtm.width(), gtm.height(), cap),
            scratch: Vec::new(),
            changed: Vec::with_capacity(1 << 14),
        }
    }

    /// The cap, units.
    pub fn cap(&self) -> u16 {
        self.cap
    }

    /// Distance of a cell to the nearest obstacle, chamfer units (3 per
    /// cell), at most the cap.
    #[inline]
    pub fn units(&self, i: usize, j: usize) -> u16 {
        self.dist.get(i, j)
    }

    /// Distance in metres at cell size `cell_m`.
    #[inline]
    pub fn metres(&self, i: usize, j: usize, cell_m: f64) -> f64 {
        self.units(i, j) as f64 / UNITS_PER_CELL as f64 * cell_m
    }

    /// The distance of a point `p` (building frame, m) to the nearest
    /// obstacle, m: the distances at the centres of the four cells around
    /// it, interpolated bilinearly (continuous, so that a point moving a
    /// millimetre changes it by about a millimetre, where a cell's own
    /// distance jumps by a third of a cell at its border); `None` off the
    /// map.
    pub fn clearance_at(&self, gtm: &GlobalMap, p: Vector2<f64>) -> Option<f64> {
        gtm.cell_of(p)?;
        let cell_m = gtm.cell_m();
        let (u, v) = (p.x / cell_m - 0.5, p.y / cell_m - 0.5);
        let (i0, j0) = (u.floor(), v.floor());
        let (fu, fv) = (u - i0, v - j0);
        let (w, h) = (gtm.width() as f64, gtm.height() as f64);
        // Beyond the map's edge cells, the edge cell's own distance.
        let at = |di: f64, dj: f64| {
            let i = (i0 + di).clamp(0.0, w - 1.0) as usize;
            let j = (j0 + dj).clamp(0.0, h - 1.0) as usize;
            self.metres(i, j, cell_m)
        };
        let bottom = at(0.0, 0.0) * (1.0 - fu) + at(1.0, 0.0) * fu;
        let top = at(0.0, 1.0) * (1.0 - fu) + at(1.0, 1.0) * fu;
        Some(bottom * (1.0 - fv) + top * fv)
    }

    /// Cells whose distance changed in the last update.
    pub fn changed(&self) -> &[(usize, usize)] {
        &self.changed
    }

    /// Brings the map up to date with the GTM's last state changes.
    pub fn update(&mut self, gtm: &GlobalMap) {
        self.changed.clear();
        let mut bbox: Option<(usize, usize, usize, usize)> = None;
        for &(i, j) in gtm.changed() {
            let is_obstacle = gtm.is_obstacle(i, j);
            if is_obstacle == (self.dist.get(i, j) == 0) {
                continue;
            }
            bbox = Some(match bbox {
                None => (i, j, i, j),
                Some((a, b, c, d)) => (a.min(i), b.min(j), c.max(i), d.max(j)),
            });
        }
        if let Some(b) = bbox {
            self.recompute(gtm, b);
        }
    }

    /// Recomputes the whole map (tests; loading a downloaded map).
    pub fn rebuild(&mut self, gtm: &GlobalMap) {
        self.changed.clear();
        if gtm.width() > 0 && gtm.height() > 0 {
            self.recompute(gtm, (0, 0, gtm.width() - 1, gtm.height() - 1));
        }
    }

    fn recompute(&mut self, gtm: &GlobalMap, (i0, j0, i1, j1): (usize, usize, usize, usize)) {
        let r = (self.cap / UNITS_PER_CELL) as usize + 1;
        let (w, h) = (gtm.width(), gtm.height());
        // Window to write, and the margin whose obstacles it can see.
        let (wi0, wj0) = (i0.saturating_sub(r), j0.saturating_sub(r));
        let (wi1, wj1) = ((i1 + r).min(w - 1), (j1 + r).min(h - 1));
        let (mi0, mj0) = (wi0.saturating_sub(r), wj0.saturating_sub(r));
        let (mi1, mj1) = ((wi1 + r).min(w - 1), (wj1 + r).min(h - 1));
        let (sw, sh) = (mi1 - mi0 + 1, mj1 - mj0 + 1);
        self.scratch.clear();
        self.scratch.resize(sw * sh, self.cap);
        for y in 0..sh {
            for x in 0..sw {
                if gtm.is_obstacle(mi0 + x, mj0 + y) {
                    self.scratch[y * sw + x] = 0;
                }
            }
        }
        let cap = self.cap;
        let s = &mut self.scratch;
        // Forward pass: from the left and below.
        for y in 0..sh {
            for x in 0..sw {
                let k = y * sw + x;
                let mut d = s[k];
                if d == 0 {
                    continue;
                }
                if x > 0 {
                    d = d.min(s[k - 1] + UNITS_PER_CELL);
                }
                if y > 0 {
                    d = d.min(s[k - sw] + UNITS_PER_CELL);
                    if x > 0 {
                        d = d.min(s[k - sw - 1] + DIAGONAL);
                    }
                    if x + 1 < sw {
                        d = d.min(s[k - sw + 1] + DIAGONAL);
                    }
                }
                s[k] = d.min(cap);
            }
        }
        // Backward pass: from the right and above.
        for y in (0..sh).rev() {
            for x in (0..sw).rev() {
                let k = y * sw + x;
                let mut d = s[k];
                if d == 0 {
                    continue;
                }
                if x + 1 < sw {
                    d = d.min(s[k + 1] + UNITS_PER_CELL);
                }
                if y + 1 < sh {
                    d = d.min(s[k + sw] + UNITS_PER_CELL);
                    if x + 1 < sw {
                        d = d.min(s[k + sw + 1] + DIAGONAL);
                    }
                    if x > 0 {
                        d = d.min(s[k + sw - 1] + DIAGONAL);
                    }
                }
                s[k] = d.min(cap);
            }
        }
        for j in wj0..=wj1 {
            for i in wi0..=wi1 {
                let d = self.scratch[(j - mj0) * sw + (i - mi0)];
                if self.dist.get(i, j) != d {
                    self.dist.set(i, j, d);
                    self.changed.push((i, j));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wayfinder_api::FusionRule;

    fn make_obstacle(m: &mut GlobalMap, i: usize, j: usize) {
        for _ in 0..10 {
            m.observe(i, j, m.rule().hit);
        }
    }

    fn make_free(m: &mut GlobalMap, i: usize, j: usize) {
        for _ in 0..30 {
            m.observe(i, j, m.rule().miss);
        }
    }

    /// A 5 m x 5 m map at 5 cm with one obstacle cell, (50, 50), and its
    /// distances (capped at 20 cells).
    fn one_obstacle() -> (GlobalMap, ChamferMap) {
        let mut m = GlobalMap::new(5.0, 5.0, 0.05, FusionRule::default());
        make_obstacle(&mut m, 50, 50);
        let mut c = ChamferMap::new(&m, 20);
        c.update(&m);
        (m, c)
    }

    #[test]
    fn distances_follow_the_chamfer_metric() {
        let (_, c) = one_obstacle();
        assert_eq!(c.units(50, 50), 0);
        assert_eq!(c.units(53, 50), 9);
        assert_eq!(c.units(52, 52), 8);
        // (3, 4) away: one straight step and three diagonal ones.
        assert_eq!(c.units(53, 54), 3 + 4 * 3);
        assert_eq!(c.units(90, 90), 60);
        assert!((c.metres(55, 50, 0.05) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn clearance_between_cells_is_interpolated_and_continuous() {
        let (m, c) = one_obstacle();
        let at = |x: f64, y: f64| c.clearance_at(&m, Vector2::new(x, y)).expect("on the map");
        // At a cell's centre, the cell's own distance.
        assert!((at(2.775, 2.525) - c.metres(55, 50, 0.05)).abs() < 1e-12);
        assert!(at(2.525, 2.525).abs() < 1e-12);
        // Halfway between two centres, the mean of theirs.
        let mid = 0.5 * (c.metres(55, 50, 0.05) + c.metres(56, 50, 0.05));
        assert!((at(2.80, 2.525) - mid).abs() < 1e-12);
        // Across a cell border, 2 mm move it by no more than 2 mm (the
        // cells' own distances jump 1/60 m there).
        for k in 0..40 {
            let x = 2.6 + k as f64 * 0.05;
            let (a, b) = (at(x - 0.001, 2.51), at(x + 0.001, 2.51));
            assert!((a - b).abs() <= 0.002 + 1e-12, "at x = {x}: {a} {b}");
        }
        assert_eq!(c.clearance_at(&m, Vector2::new(-0.01, 1.0)), None);
        assert_eq!(c.clearance_at(&m, Vector2::new(1.0, 5.0)), None);
    }

    #[test]
    fn incremental_updates_equal_a_full_rebuild() {
        let mut m = GlobalMap::new(6.0, 4.0, 0.05, FusionRule::default());
        let mut inc = ChamferMap::new(&m, 10);
        let mut s = 12345u64;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        for round in 0..30 {
            // A cluster of changes (one frame's worth) somewhere.
            let (ci, cj) = ((next() % 120) as usize, (next() % 80) as usize);
            m.begin_update();
            for _ in 0..15 {
                let i = (ci + (next() % 9) as usize).min(119);
                let j = (cj + (next() % 9) as usize).min(79);
                if next() % 3 == 0 && round > 5 {
                    make_free(&mut m, i, j);
                } else {
                    make_obstacle(&mut m, i, j);
                }
            }
            inc.update(&m);
            let mut full = ChamferMap::new(&m, 10);
            full.rebuild(&m);
            for j in 0..m.height() {
                for i in 0..m.width() {
                    assert_eq!(
                        inc.units(i, j),
                        full.units(i, j),
                        "round {round} cell ({i}, {j})"
                    );
                }
            }
        }
    }
}
