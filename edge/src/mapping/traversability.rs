//! The local traversability map (LTM, the paper's Section 3.3): the LVGM
//! projected onto the floor, one cell per voxel column, and its noise filter
//! (Fig. 6).
//!
//! A column is a *vertical patch* (an obstacle) when any voxel between the
//! floor plus a step tolerance and head height is occupied, or when points
//! lie below the floor minus the step tolerance (a drop-off: stairs down, a
//! hole). Head-level obstacles (a shelf at 1.4 m, a sign) are vertical
//! patches too: that is what the glass-mounted camera adds to a cane. A
//! column is a *horizontal patch* (free floor) when its floor voxels hold
//! points, nothing above does, and the frame saw through the column at head
//! height. Where its floor holds points and nothing above does but head
//! height was out of view (the top of the view passes 1.8 m about 1.8 m
//! from a 1.6 m camera, and never while the head tilts down to scan) or
//! hidden, the column is *floor only*: the global map takes it as floor
//! only where it does not already lean toward an obstacle, so that an
//! overhang seen from afar is not wiped out by the floor under it once the
//! user is close (office, Stairs -> Restroom, seed 1, with the true pose:
//! 93.8 % of the obstacle cells near the walk found before, 97.2 % after).
//! Otherwise it is unknown.
//!
//! Filter (Fig. 6): a vertical patch with no vertical 8-neighbour, seen by
//! few points, is noise and becomes unknown; a cell whose 8 neighbours are
//! (nearly) all vertical patches is a hole in an obstacle and becomes
//! vertical. Written by hand: the rule counts neighbours of two classes, and
//! it runs in place on the LVGM's touched columns without allocating.
//!
//! Frame: the LVGM's (world-aligned, cells of the global map).

use super::voxel_map::{Sight, VoxelMap};

/// LTM settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraversabilityConfig {
    /// Height a foot steps over without noticing (a threshold, a cable), m.
    pub step_tolerance_m: f64,
    /// Top of the user's body: obstacles below this are in the way, m (1.8
    /// by default; configurable per user, issue 4).
    pub head_height_m: f64,
    /// A lone vertical patch with fewer points than this is dropped.
    pub lone_min_points: u32,
    /// A cell with at least this many vertical 8-neighbours is filled.
    pub fill_neighbours: u32,
}

impl Default for TraversabilityConfig {
    fn default() -> Self {
        TraversabilityConfig {
            step_tolerance_m: 0.1,
            head_height_m: 1.8,
            lone_min_points: 12,
            fill_neighbours: 7,
        }
    }
}

/// An LTM cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Patch {
    /// Not seen.
    Unknown,
    /// Free floor: points on the floor, none above, and the column seen
    /// through up to head height.
    Horizontal,
    /// Floor with points on it and none above, but the top of the column
    /// not seen through (above the top of the view, as it is within about
    /// 1.8 m of a 1.6 m camera and everywhere while the head tilts down to
    /// scan, or hidden): free floor as far as this frame can tell, with
    /// perhaps an overhang above it that the frame does not show.
    FloorOnly,
    /// An obstacle between the floor and head height, or a drop-off.
    Vertical,
}

/// The LTM.
#[derive(Debug, Clone)]
pub struct TraversabilityMap {
    config: TraversabilityConfig,
    side: usize,
    origin: (i64, i64),
    patches: Vec<Patch>,
    /// Occupied-voxel points per column (for the lone-patch rule).
    support: Vec<u32>,
    /// Columns with a patch, `y * side + x`.
    observed: Vec<u32>,
    changes: Vec<(u32, Patch)>,
}

impl TraversabilityMap {
    /// An empty LTM sized for an LVGM.
    pub fn new(config: TraversabilityConfig, voxels: &VoxelMap) -> TraversabilityMap {
        let side = voxels.side();
        TraversabilityMap {
            config,
            side,
            origin: (0, 0),
            patches: vec![Patch::Unknown; side * side],
            support: vec![0; side * side],
            observed: Vec::with_capacity(side * side),
            changes: Vec::with_capacity(side * side),
        }
    }

    /// Settings.
    pub fn config(&self) -> &TraversabilityConfig {
        &self.config
    }

    /// The world cell of local cell (0, 0).
    pub fn origin(&self) -> (i64, i64) {
        self.origin
    }

    /// Cells per side.
    pub fn side(&self) -> usize {
        self.side
    }

    /// The patch of local cell (x, y).
    #[inline]
    pub fn patch(&self, x: usize, y: usize) -> Patch {
        self.patches[y * self.side + x]
    }

    /// Cells with a patch (`y * side + x`), horizontal or vertical.
    pub fn observed(&self) -> &[u32] {
        &self.observed
    }

    /// Projects the LVGM and filters the result; `depth` (in units of `1 /
    /// depth_scale` m) is the frame the LVGM was built from, which tells a
    /// column seen through up to head height from one only partly in view.
    pub fn step(&mut self, voxels: &VoxelMap, depth: &[u16], depth_scale: f64) {
        for &c in &self.observed {
            self.patches[c as usize] = Patch::Unknown;
            self.support[c as usize] = 0;
        }
        self.observed.clear();
        self.origin = voxels.origin();
        let vc = voxels.config();
        let lowest_floor = voxels
            .layer_of(-self.config.step_tolerance_m + 1e-9)
            .unwrap_or(0);
        let band_start = voxels
            .layer_of(self.config.step_tolerance_m + 1e-9)
            .unwrap_or(voxels.layers());
        let band_end = voxels
            .layer_of(self.config.head_height_m - 1e-9)
            .map_or(voxels.layers(), |l| l + 1);
        let side = self.side;
        for &c in voxels.touched_columns() {
            let (x, y) = (c as usize % side, c as usize / side);
            let mut obstacle = 0u32;
            let mut below = 0u32;
            for l in 0..lowest_floor {
                below += voxels.count(x, y, l) as u32;
            }
            for l in band_start..band_end {
                let n = voxels.count(x, y, l);
                if n >= vc.min_points {
                    obstacle += n as u32;
                }
            }
            let mut floor = 0u32;
            for l in lowest_floor..band_start {
                floor += voxels.count(x, y, l) as u32;
            }
            let patch = if obstacle > 0 || below >= vc.min_points as u32 {
                self.support[c as usize] = obstacle + below;
                Patch::Vertical
            } else if floor >= vc.min_points as u32 {
                // Head height in view with nothing in front of it: the
                // whole column is seen (an overhang in the band would have
                // returned points on this ray or below it). A pixel with
                // no depth counts: the ray met nothing within range.
                let head = band_end.saturating_sub(1);
                match voxels.sight(x, y, head, depth, depth_scale) {
                    Sight::Through | Sight::NoReturn => Patch::Horizontal,
                    Sight::Outside | Sight::Hidden => Patch::FloorOnly,
                }
            } else {
                continue;
            };
            self.patches[c as usize] = patch;
            self.observed.push(c);
        }
        self.filter();
    }

    /// Fig. 6: drop lone vertical patches, fill holes in obstacles.
    fn filter(&mut self) {
        self.changes.clear();
        let side = self.side;
        let vertical_neighbours = |patches: &[Patch], x: usize, y: usize| -> u32 {
            let mut n = 0;
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx >= 0
                        && ny >= 0
                        && (nx as usize) < side
                        && (ny as usize) < side
                        && patches[ny as usize * side + nx as usize] == Patch::Vertical
                    {
                        n += 1;
                    }
                }
            }
            n
        };
        for &c in &self.observed {
            let c = c as usize;
            let (x, y) = (c % side, c / side);
            let n = vertical_neighbours(&self.patches, x, y);
            match self.patches[c] {
                Patch::Vertical if n == 0 && self.support[c] < self.config.lone_min_points => {
                    self.changes.push((c as u32, Patch::Unknown));
                }
                Patch::Horizontal | Patch::FloorOnly if n >= self.config.fill_neighbours => {
                    self.changes.push((c as u32, Patch::Vertical));
                }
                _ => {}
            }
        }
        // Unknown holes inside obstacles are filled too; they are not in
        // `observed`, so look around each vertical patch's neighbours.
        for k in 0..self.observed.len() {
            let c = self.observed[k] as usize;
            if self.patches[c] != Patch::Vertical {
                continue;
            }
            let (x, y) = (c % side, c / side);
            for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx < 1 || ny < 1 || nx as usize >= side - 1 || ny as usize >= side - 1 {
                    continue;
                }
                let nc = ny as usize * side + nx as usize;
                if self.patches[nc] == Patch::Unknown
                    && vertical_neighbours(&self.patches, nx as usize, ny as usize)
                        >= self.config.fill_neighbours
                {
                    // A cell next to several patches may be listed more than
                    // once; applying it twice is harmless.
                    self.changes.push((nc as u32, Patch::Vertical));
                }
            }
        }
        for k in 0..self.changes.len() {
            let (c, p) = self.changes[k];
            let was = self.patches[c as usize];
            self.patches[c as usize] = p;
            if was == Patch::Unknown && p != Patch::Unknown {
                self.observed.push(c);
            }
        }
        // Dropped patches leave `observed` holding unknown cells; harmless
        // (they are skipped by the global update) and cleared next frame.
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Intrinsics;
    use crate::mapping::voxel_map::VoxelConfig;

    fn ltm_from(grid: &[&str]) -> TraversabilityMap {
        // Build an LTM directly from a picture: '#' vertical, '.' horizontal,
        // ',' floor only, ' ' unknown; support 1 point for vertical cells.
        let k = Intrinsics::simulated_fr1();
        let voxels = VoxelMap::new(VoxelConfig::default(), k);
        let mut ltm = TraversabilityMap::new(TraversabilityConfig::default(), &voxels);
        for (y, row) in grid.iter().enumerate() {
            for (x, ch) in row.chars().enumerate() {
                let c = (y + 10) * ltm.side + x + 10;
                let p = match ch {
                    '#' => Patch::Vertical,
                    '.' => Patch::Horizontal,
                    ',' => Patch::FloorOnly,
                    _ => continue,
                };
                ltm.patches[c] = p;
                ltm.support[c] = 1;
                ltm.observed.push(c as u32);
            }
        }
        ltm
    }

    #[test]
    fn lone_vertical_patches_go_and_holes_in_obstacles_are_filled() {
        let mut ltm = ltm_from(&[
            ".......", //
            ".#.....", // a lone speck: noise
            ".......", //
            "...###.", //
            "...#.#.", // a horizontal hole in an obstacle
            "...###.", //
            "..... .", //
        ]);
        ltm.filter();
        assert_eq!(ltm.patch(11, 11), Patch::Unknown);
        assert_eq!(ltm.patch(14, 14), Patch::Vertical);
        // The obstacle's border stays.
        assert_eq!(ltm.patch(13, 13), Patch::Vertical);
        assert_eq!(ltm.patch(10, 10), Patch::Horizontal);
    }

    #[test]
    fn a_head_level_shelf_is_an_obstacle_over_free_floor() {
        // The office corridor's wall shelf spans x 7.0-8.5, y 10.65-11.0 at
        // 1.3-1.7 m: nothing a cane would touch. Seen from 2 m down the
        // corridor, its cells are vertical patches; the open corridor floor
        // beyond is horizontal. (Only the shelf's front face, y = 10.65, is
        // in view: its top and bottom face away from a 1.6 m camera.)
        use crate::camera::world_from_camera;
        use crate::sim::render::{DEPTH_SCALE, RenderSettings, Renderer};
        use crate::sim::scene::LevelScene;
        use nalgebra::Vector3;
        let building = wayfinder_api::samples::load("office")
            .expect("sample")
            .expect("valid");
        let level = LevelScene::new(&building.levels[0]);
        let k = Intrinsics::simulated_fr1();
        let pose = world_from_camera(Vector3::new(5.5, 10.0, 1.6), 0.0, 15f64.to_radians(), 0.0);
        let settings = RenderSettings {
            seed: 1,
            frame: 0,
            noisy: false,
        };
        let frame = Renderer::render_once(&level, k, &pose, &settings);
        let mut voxels = VoxelMap::new(VoxelConfig::default(), k);
        voxels.step(&frame.depth, DEPTH_SCALE as f64, &pose);
        let mut ltm = TraversabilityMap::new(TraversabilityConfig::default(), &voxels);
        ltm.step(&voxels, &frame.depth, DEPTH_SCALE as f64);
        let patch_at = |x: f64, y: f64| {
            let (ox, oy) = ltm.origin();
            let (i, j) = (
                (x / 0.05).floor() as i64 - ox,
                (y / 0.05).floor() as i64 - oy,
            );
            ltm.patch(i as usize, j as usize)
        };
        // The face lies on a cell boundary: its points fall on either side.
        let face = |x: f64| [patch_at(x, 10.62), patch_at(x, 10.67)];
        for x in [7.2, 7.6, 8.0, 8.4] {
            assert!(face(x).contains(&Patch::Vertical), "x {x}: {:?}", face(x));
        }
        assert_eq!(patch_at(8.0, 9.6), Patch::Horizontal);
        // A user of 1.25 m would walk under it.
        let mut short = TraversabilityMap::new(
            TraversabilityConfig {
                head_height_m: 1.25,
                ..TraversabilityConfig::default()
            },
            &voxels,
        );
        short.step(&voxels, &frame.depth, DEPTH_SCALE as f64);
        let (ox, oy) = short.origin();
        for y in [10.62f64, 10.67] {
            let (i, j) = (
                (7.8f64 / 0.05).floor() as i64 - ox,
                (y / 0.05).floor() as i64 - oy,
            );
            assert_ne!(short.patch(i as usize, j as usize), Patch::Vertical);
        }
    }

    #[test]
    fn a_strongly_supported_lone_patch_is_kept() {
        // A thin pole seen by many points is an obstacle, not noise.
        let mut ltm = ltm_from(&["...", ".#.", "..."]);
        ltm.support[11 * ltm.side + 11] = 40;
        ltm.filter();
        assert_eq!(ltm.patch(11, 11), Patch::Vertical);
    }

    /// The patch at building point (x, y) of an LTM.
    fn patch_at(ltm: &TraversabilityMap, x: f64, y: f64) -> Patch {
        let (ox, oy) = ltm.origin();
        let (i, j) = (
            (x / 0.05).floor() as i64 - ox,
            (y / 0.05).floor() as i64 - oy,
        );
        ltm.patch(i as usize, j as usize)
    }

    #[test]
    fn floor_seen_with_the_head_tilted_down_is_floor_only_and_from_afar_free() {
        // Open corridor floor 1.5 m ahead of a 1.6 m camera: with the head
        // tilted down to scan (35 degrees) the floor is in view but not
        // the 1.8 m above it, where an overhang would be; with the head up
        // (15 degrees) the floor 2.5 m ahead and the air above it are both
        // in view.
        use crate::camera::world_from_camera;
        use crate::sim::render::{DEPTH_SCALE, RenderSettings, Renderer};
        use crate::sim::scene::LevelScene;
        use nalgebra::Vector3;
        let building = wayfinder_api::samples::load("office")
            .expect("sample")
            .expect("valid");
        let level = LevelScene::new(&building.levels[0]);
        let k = Intrinsics::simulated_fr1();
        let settings = RenderSettings {
            seed: 1,
            frame: 0,
            noisy: false,
        };
        let ltm_for = |pitch_deg: f64| {
            let pose = world_from_camera(
                Vector3::new(12.0, 10.0, 1.6),
                0.0,
                pitch_deg.to_radians(),
                0.0,
            );
            let frame = Renderer::render_once(&level, k, &pose, &settings);
            let mut voxels = VoxelMap::new(VoxelConfig::default(), k);
            voxels.step(&frame.depth, DEPTH_SCALE as f64, &pose);
            let mut ltm = TraversabilityMap::new(TraversabilityConfig::default(), &voxels);
            ltm.step(&voxels, &frame.depth, DEPTH_SCALE as f64);
            ltm
        };
        let scanning = ltm_for(35.0);
        let head_up = ltm_for(15.0);
        for y in [9.9, 10.0, 10.1] {
            assert_eq!(patch_at(&scanning, 13.5, y), Patch::FloorOnly, "y {y}");
            assert_eq!(patch_at(&head_up, 14.5, y), Patch::Horizontal, "y {y}");
        }
    }

    #[test]
    fn floor_only_keeps_an_overhang_seen_before_and_clears_unknown_floor() {
        // Cell (11, 10) was seen as an obstacle (an overhang, from afar);
        // close by, only the floor under it is in view. Floor-only patches
        // leave it an obstacle, where horizontal ones (the column seen
        // through up to head height) clear it; on cells not seen before,
        // floor-only patches make floor.
        use crate::mapping::global_map::GlobalMap;
        use wayfinder_api::{CellState, FusionRule};
        let fuse = |gtm: &mut GlobalMap, picture: &[&str], times: usize| {
            let ltm = ltm_from(picture);
            for _ in 0..times {
                gtm.update(&ltm, None);
            }
        };
        let seen_from_afar = |gtm: &mut GlobalMap| fuse(gtm, &[" # "], 5);
        let mut close = GlobalMap::new(2.0, 2.0, 0.05, FusionRule::default());
        seen_from_afar(&mut close);
        assert_eq!(close.state(11, 10), CellState::NonTraversable);
        fuse(&mut close, &[",,,"], 30);
        assert_eq!(close.state(11, 10), CellState::NonTraversable);
        assert_eq!(close.state(10, 10), CellState::Traversable);
        assert_eq!(close.state(12, 10), CellState::Traversable);
        let mut through = GlobalMap::new(2.0, 2.0, 0.05, FusionRule::default());
        seen_from_afar(&mut through);
        fuse(&mut through, &["..."], 30);
        assert_eq!(through.state(11, 10), CellState::Traversable);
    }
}
