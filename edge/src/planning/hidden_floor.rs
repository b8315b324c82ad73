//! Floor ahead that could hide an obstacle: a patch of cells no frame of
//! this wearable has seen (and the shared map does not know as free), wide
//! enough for an obstacle to stand on, where the body is about to walk.
//!
//! The glass-mounted camera sees neither the floor within about 2 m nor,
//! with the head up, what stands below the view nearer than about 1.1 m
//! (a 0.7 m bin). A patch hidden until the user is that near (behind a
//! door's frame, round a corner) stays hidden as they walk on; only a scan
//! with the head tilted down shows it. Thin strips (the floor at a wall's
//! or a chair's foot) cannot hide anything the body would meet first, so
//! only a square of `patch_cells` a side, every cell hidden, counts.
//!
//! Frame: the building frame, metres; cells of the global map.

use nalgebra::Vector2;

use wayfinder_api::CellState;

use crate::mapping::global_map::GlobalMap;

/// The search's scratch space, kept between calls (the first call makes
/// room for any heading: none allocates after it).
#[derive(Debug, Default, Clone)]
pub struct HiddenFloor {
    /// Summed-area table of the hidden cells over the search's box,
    /// `(w + 1) * (h + 1)` entries.
    sums: Vec<u32>,
}

/// Where to look: a rectangle ahead of the body's centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HiddenFloorQuery {
    /// The body's centre.
    pub position: Vector2<f64>,
    /// The walking direction (need not be a unit vector).
    pub forward: Vector2<f64>,
    /// How far ahead of the centre, m.
    pub length_m: f64,
    /// How far to each side of the walking line, m.
    pub half_width_m: f64,
    /// The side of the hidden square, cells.
    pub patch_cells: usize,
}

impl HiddenFloor {
    /// The centre of a square of `patch_cells` a side, every cell hidden,
    /// that lies in the query's rectangle and is not in an obstacle's
    /// shadow from the query's position (the first in row order), if any.
    /// A cell is hidden when this wearable has not observed it and its
    /// planning state is unknown; cells outside the level are not hidden
    /// (nothing stands there).
    pub fn patch_ahead(&mut self, gtm: &GlobalMap, q: &HiddenFloorQuery) -> Option<Vector2<f64>> {
        let norm = q.forward.norm();
        if norm <= 0.0 || q.patch_cells == 0 {
            return None;
        }
        let f = q.forward / norm;
        let l = Vector2::new(-f.y, f.x);
        let cell = gtm.cell_m();
        // The rectangle's bounding box, grown by half a square so that a
        // square centred at its edge lies inside the box.
        let corners = [
            q.position + l * q.half_width_m,
            q.position - l * q.half_width_m,
            q.position + f * q.length_m + l * q.half_width_m,
            q.position + f * q.length_m - l * q.half_width_m,
        ];
        let grow = (q.patch_cells as f64 * 0.5 + 1.0) * cell;
        let (mut lo, mut hi) = (corners[0], corners[0]);
        for c in &corners[1..] {
            lo = lo.inf(c);
            hi = hi.sup(c);
        }
        let to_cell = |v: f64| (v / cell).floor() as i64;
        let (i0, j0) = (to_cell(lo.x - grow).max(0), to_cell(lo.y - grow).max(0));
        let i1 = to_cell(hi.x + grow).min(gtm.width() as i64 - 1);
        let j1 = to_cell(hi.y + grow).min(gtm.height() as i64 - 1);
        let k = q.patch_cells as i64;
        if i1 - i0 + 1 < k || j1 - j0 + 1 < k {
            return None;
        }
        let (w, h) = ((i1 - i0 + 1) as usize, (j1 - j0 + 1) as usize);
        let stride = w + 1;
        self.sums.clear();
        // The box is largest walking diagonally: room for that at once, so
        // that a later heading does not allocate.
        let span = ((q.length_m + 2.0 * (q.half_width_m + grow)) / cell).ceil() as usize + 3;
        self.sums.reserve((span + 1) * (span + 1));
        self.sums.resize(stride * (h + 1), 0);
        for y in 0..h {
            let mut row = 0u32;
            for x in 0..w {
                let (i, j) = (i0 as usize + x, j0 as usize + y);
                let hidden =
                    !gtm.observed_here(i, j) && gtm.planning_state(i, j) == CellState::Unknown;
                row += u32::from(hidden);
                self.sums[(y + 1) * stride + x + 1] = self.sums[y * stride + x + 1] + row;
            }
        }
        let k = q.patch_cells;
        let full = (k * k) as u32;
        let half = (k as f64 - 1.0) * 0.5;
        for y in 0..=h - k {
            for x in 0..=w - k {
                let s = &self.sums;
                let sum = s[(y + k) * stride + x + k] + s[y * stride + x]
                    - s[y * stride + x + k]
                    - s[(y + k) * stride + x];
                if sum != full {
                    continue;
                }
                // The square's centre, building frame.
                let centre = Vector2::new(
                    (i0 as f64 + x as f64 + half + 0.5) * cell,
                    (j0 as f64 + y as f64 + half + 0.5) * cell,
                );
                let d = centre - q.position;
                let (along, side) = (d.dot(&f), d.dot(&l));
                if (0.0..=q.length_m).contains(&along)
                    && side.abs() <= q.half_width_m
                    && !occluded(gtm, q.position, centre)
                {
                    return Some(centre);
                }
            }
        }
        None
    }
}

/// Whether the straight line from `from` to `to` crosses a cell mapped as
/// an obstacle (sampled every half cell): floor in an obstacle's shadow,
/// which no tilt of the head shows from here.
fn occluded(gtm: &GlobalMap, from: Vector2<f64>, to: Vector2<f64>) -> bool {
    let d = to - from;
    let steps = (d.norm() / (0.5 * gtm.cell_m())).ceil() as usize;
    (0..=steps).any(|k| {
        let p = from + d * (k as f64 / steps.max(1) as f64);
        gtm.cell_of(p)
            .is_some_and(|(i, j)| gtm.planning_state(i, j) == CellState::NonTraversable)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use wayfinder_api::FusionRule;
    use wayfinder_api::map_tiles::{Tile, TileId};

    /// A rectangle of cells: its lowest and highest corner, inclusive.
    type CellBox = ((usize, usize), (usize, usize));

    /// A 4 m x 4 m map at 5 cm, every cell observed free but those in
    /// `hidden`.
    fn map_with_hidden(hidden: &[CellBox]) -> GlobalMap {
        let mut gtm = GlobalMap::new(4.0, 4.0, 0.05, FusionRule::default());
        let free = gtm.rule().miss;
        for j in 0..gtm.height() {
            for i in 0..gtm.width() {
                let inside = hidden
                    .iter()
                    .any(|&((a, b), (c, d))| (a..=c).contains(&i) && (b..=d).contains(&j));
                if !inside {
                    gtm.observe(i, j, free);
                }
            }
        }
        gtm
    }

    /// Observes every cell of `cells` occupied `times` times.
    fn observe_occupied(gtm: &mut GlobalMap, cells: CellBox, times: usize) {
        let ((i0, j0), (i1, j1)) = cells;
        let occupied = gtm.rule().hit;
        for j in j0..=j1 {
            for i in i0..=i1 {
                for _ in 0..times {
                    gtm.observe(i, j, occupied);
                }
            }
        }
    }

    fn ahead_of(gtm: &GlobalMap, at: (f64, f64), forward: (f64, f64), patch: usize) -> bool {
        HiddenFloor::default()
            .patch_ahead(
                gtm,
                &HiddenFloorQuery {
                    position: Vector2::new(at.0, at.1),
                    forward: Vector2::new(forward.0, forward.1),
                    length_m: 1.1,
                    half_width_m: 0.25,
                    patch_cells: patch,
                },
            )
            .is_some()
    }

    #[test]
    fn a_hidden_square_ahead_is_found_and_one_behind_or_beside_is_not() {
        // Cells 40-47 x 40-47: the square (2.0-2.4 m) of a bin's footprint.
        let gtm = map_with_hidden(&[((40, 40), (47, 47))]);
        assert!(ahead_of(&gtm, (1.5, 2.2), (1.0, 0.0), 5), "0.5 m ahead");
        assert!(
            ahead_of(&gtm, (2.2, 1.3), (0.0, 1.0), 5),
            "ahead, walking north"
        );
        assert!(!ahead_of(&gtm, (3.0, 2.2), (1.0, 0.0), 5), "behind");
        assert!(
            !ahead_of(&gtm, (1.5, 2.9), (1.0, 0.0), 5),
            "0.7 m to the side"
        );
        assert!(
            !ahead_of(&gtm, (0.5, 2.2), (1.0, 0.0), 5),
            "1.5 m ahead, beyond the reach"
        );
    }

    #[test]
    fn a_strip_narrower_than_the_patch_does_not_count() {
        // A hidden strip 3 cells wide across the way (the floor at a wall's foot).
        let gtm = map_with_hidden(&[((40, 0), (42, 79))]);
        assert!(!ahead_of(&gtm, (1.5, 2.0), (1.0, 0.0), 5));
        assert!(
            ahead_of(&gtm, (1.5, 2.0), (1.0, 0.0), 3),
            "a 3-cell patch fits it"
        );
    }

    #[test]
    fn a_square_in_an_obstacles_shadow_does_not_count() {
        // The bin's square, behind a chair's edge (cells 36-37 x 30-44, a
        // row across the way): no tilt of the head shows it from here.
        let mut gtm = map_with_hidden(&[((40, 40), (47, 47))]);
        observe_occupied(&mut gtm, ((36, 30), (37, 44)), 5);
        assert_eq!(gtm.planning_state(36, 40), CellState::NonTraversable);
        assert!(!ahead_of(&gtm, (1.5, 2.0), (1.0, 0.0), 5));
        // Seen past the chair's edge (the row ends at y 2.25 m), it counts.
        assert!(
            ahead_of(&gtm, (1.5, 2.4), (1.0, 0.0), 5),
            "past the row's end"
        );
    }

    #[test]
    fn the_first_search_makes_room_for_any_heading() {
        let gtm = map_with_hidden(&[]);
        let mut search = HiddenFloor::default();
        let mut query = HiddenFloorQuery {
            position: Vector2::new(2.0, 2.0),
            forward: Vector2::new(1.0, 0.0),
            length_m: 1.1,
            half_width_m: 0.25,
            patch_cells: 7,
        };
        assert_eq!(search.patch_ahead(&gtm, &query), None);
        let room = search.sums.capacity();
        for deg in (0..360).step_by(5) {
            let a = f64::from(deg).to_radians();
            query.forward = Vector2::new(a.cos(), a.sin());
            assert_eq!(search.patch_ahead(&gtm, &query), None);
            assert_eq!(search.sums.capacity(), room, "at {deg} degrees");
        }
    }

    #[test]
    fn floor_the_shared_map_knows_as_free_is_not_hidden() {
        // The bin's square, never seen here, but free in the shared map's
        // tile 0 (cells 0-63): another wearable walked there.
        let mut gtm = map_with_hidden(&[((40, 40), (47, 47))]);
        assert!(ahead_of(&gtm, (1.5, 2.2), (1.0, 0.0), 5), "unknown to all");
        let mut tile = Tile::unknown(TileId { tx: 0, ty: 0 });
        tile.cells.fill(gtm.rule().min);
        assert!(gtm.apply_shared(&tile) > 0);
        assert!(!ahead_of(&gtm, (1.5, 2.2), (1.0, 0.0), 5), "shared: free");
    }

    #[test]
    fn cells_seen_as_obstacles_are_not_hidden() {
        let mut gtm = map_with_hidden(&[((40, 40), (47, 47))]);
        observe_occupied(&mut gtm, ((40, 40), (47, 47)), 1);
        assert!(
            !ahead_of(&gtm, (1.5, 2.2), (1.0, 0.0), 5),
            "seen: an obstacle"
        );
    }
}
