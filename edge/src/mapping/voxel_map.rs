//! The local 3D voxel grid map (LVGM, the paper's Section 3.3 and Fig. 5):
//! the current depth frame's points, quantised into voxels around the
//! camera and aligned to the world by the estimated pose.
//!
//! Frame: world-aligned axes (building x east, y north, z up), horizontal
//! voxel edges on the global map's cell grid (so the local traversability
//! map's cells are global map cells, no resampling), z measured from the
//! floor (building z = 0). The grid spans `2 half_extent` cells in x and y
//! centred on the camera's cell, and `[z_min_m, z_max_m)` in height.
//!
//! Each voxel counts the points in it. A voxel is occupied when it holds at
//! least `min_points`; otherwise it is free when the camera saw through it
//! (its centre projects into the image in front of the measured depth) and
//! unknown when it is outside the field of view, beyond the range or hidden
//! behind a nearer surface ([`VoxelMap::state`]).
//!
//! Points come from every `pixel_step`-th pixel of each `pixel_step`-th row;
//! the rays (undistorted) are computed once. After construction nothing
//! allocates.
//!
//! Floor tracking: heights are measured from the floor seen in this frame,
//! not from the pose's z alone. The odometry's small tilt errors (a degree
//! of pitch is 7 cm of height at 4 m) would otherwise turn distant floor
//! into obstacles or drop-offs. Points within `floor_search_m` of z = 0 are
//! fitted with a plane `z = a dx + b dy + c` (dx, dy from the camera), and
//! when enough floor is seen and the fit is plausible (tilt under 5
//! degrees, offset under 15 cm) every point's height is taken relative to
//! it. Otherwise the last good correction is kept.
//!
//! The fit is RANSAC (planes through three candidates, each plausible one
//! scored by the candidates within 3 cm of it), then least squares on the
//! best one's inliers, twice. Its inliers must spread at least
//! [`FLOOR_MIN_SPREAD_M`] across their narrowest direction, or the tilt
//! across it is a guess. Measured reason: a plain least-squares fit
//! narrowed from 25 cm to 3 cm took in the feet of walls, chairs and the
//! water fountain within 25 cm of the floor, and on 455 of 3267 frames of a
//! mobility course walk *with the true pose* settled 3-5 degrees off the
//! true floor (10 cm low at the start). Floor 3-4 m away then rose above
//! the step tolerance: 1.56 % of the free cells became obstacles, which
//! closed a corridor and left no path (with the fit off: 0.00 %).

use nalgebra::{Isometry3, Point3, Vector3};

use crate::camera::Intrinsics;
use crate::ransac::Xorshift64;

/// Points used by the floor fit: one in this many.
const FLOOR_FIT_STRIDE: usize = 4;

/// RANSAC hypotheses of the floor fit.
const FLOOR_HYPOTHESES: usize = 64;

/// Candidates each floor hypothesis is scored on, at most (an even
/// subsample of them).
const FLOOR_SCORED: usize = 300;

/// A floor inlier lies this close to the plane, m.
const FLOOR_INLIER_M: f64 = 0.03;

/// Largest plausible floor tilt, rad (the odometry's tilt errors are a
/// degree or two).
const FLOOR_MAX_TILT_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// Largest plausible floor offset at the camera, m.
const FLOOR_MAX_OFFSET_M: f64 = 0.15;

/// Floor inliers spread at least this much (standard deviation, m) across
/// their narrowest direction, or the fit is not trusted: a strip of floor
/// seen past a doorway does not tell the tilt across it.
pub const FLOOR_MIN_SPREAD_M: f64 = 0.2;

/// LVGM settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VoxelConfig {
    /// Horizontal voxel edge = the global map's cell size, m (5 cm, issue 4).
    pub cell_m: f64,
    /// Half the horizontal extent, cells (100 at 5 cm: +-5 m, past the
    /// depth range).
    pub half_extent: usize,
    /// Vertical voxel edge, m.
    pub voxel_height_m: f64,
    /// Lowest height kept (below the floor: drop-offs), m.
    pub z_min_m: f64,
    /// Top of the grid, m.
    pub z_max_m: f64,
    /// Points for an occupied voxel (below: noise).
    pub min_points: u8,
    /// Pixel subsampling step.
    pub pixel_step: usize,
    /// Depth beyond which points are dropped, m (the Kinect's useful range;
    /// noise grows with the square of depth, Nguyen et al.).
    pub max_range_m: f64,
    /// Floor candidates for the floor fit lie this close to z = 0, m.
    pub floor_search_m: f64,
    /// Fewest floor points for a floor fit (of those it samples).
    pub min_floor_points: usize,
}

impl Default for VoxelConfig {
    fn default() -> Self {
        VoxelConfig {
            cell_m: 0.05,
            half_extent: 100,
            voxel_height_m: 0.1,
            z_min_m: -0.3,
            z_max_m: 2.1,
            min_points: 3,
            pixel_step: 3,
            max_range_m: 4.5,
            floor_search_m: 0.25,
            min_floor_points: 100,
        }
    }
}

/// A voxel's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VoxelState {
    /// Outside the view, beyond range, or hidden.
    Unknown,
    /// Seen through.
    Free,
    /// Holds points.
    Occupied,
}

/// How a frame saw a voxel ([`VoxelMap::sight`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sight {
    /// Outside the field of view or beyond the range.
    Outside,
    /// In view, with the pixel's surface behind it: seen through.
    Through,
    /// In view, behind (or at) the pixel's surface.
    Hidden,
    /// In view, but the pixel has no depth: nothing within the camera's
    /// range on that ray (open space beyond it, as at the far end of a
    /// corridor), or a surface that returned nothing.
    NoReturn,
}

/// The LVGM.
#[derive(Debug, Clone)]
pub struct VoxelMap {
    config: VoxelConfig,
    intrinsics: Intrinsics,
    side: usize,
    layers: usize,
    /// Counts, index `(y * side + x) * layers + layer` (a column's layers
    /// are contiguous).
    counts: Vec<u8>,
    /// This frame's points in the world (before the floor correction).
    world_points: Vec<[f32; 3]>,
    /// This frame's floor candidates `[dx, dy, z]` (dx, dy from the camera).
    floor_candidates: Vec<[f64; 3]>,
    /// Floor plane `z = a dx + b dy + c` relative to the camera's x, y.
    floor: [f64; 3],
    floor_fitted: bool,
    /// Columns holding points, as `y * side + x`, each once.
    touched: Vec<u32>,
    column_touched: Vec<bool>,
    /// Normalised undistorted rays (x/z, y/z) of the sampled pixels.
    rays: Vec<(f32, f32)>,
    sample_pixels: Vec<u32>,
    /// World cell of local column (0, 0).
    origin: (i64, i64),
    camera_from_world: Isometry3<f64>,
    /// The camera's centre in the world, m (of the last frame).
    camera_centre: Vector3<f64>,
    points: usize,
}

impl VoxelMap {
    /// An empty LVGM for a camera.
    pub fn new(config: VoxelConfig, intrinsics: Intrinsics) -> VoxelMap {
        let side = 2 * config.half_extent;
        let layers = ((config.z_max_m - config.z_min_m) / config.voxel_height_m).round() as usize;
        let step = config.pixel_step.max(1);
        let mut rays = Vec::new();
        let mut sample_pixels = Vec::new();
        for v in (0..intrinsics.height as usize).step_by(step) {
            for u in (0..intrinsics.width as usize).step_by(step) {
                let (x, y) = intrinsics.undistort_pixel(u as f64, v as f64);
                rays.push((x as f32, y as f32));
                sample_pixels.push((v * intrinsics.width as usize + u) as u32);
            }
        }
        VoxelMap {
            config,
            intrinsics,
            side,
            layers,
            counts: vec![0; side * side * layers],
            world_points: Vec::with_capacity(sample_pixels.len()),
            floor_candidates: Vec::with_capacity(sample_pixels.len() / FLOOR_FIT_STRIDE + 1),
            floor: [0.0; 3],
            floor_fitted: false,
            touched: Vec::with_capacity(side * side),
            column_touched: vec![false; side * side],
            rays,
            sample_pixels,
            origin: (0, 0),
            camera_from_world: Isometry3::identity(),
            camera_centre: Vector3::zeros(),
            points: 0,
        }
    }

    /// Settings.
    pub fn config(&self) -> &VoxelConfig {
        &self.config
    }

    /// Columns per side.
    pub fn side(&self) -> usize {
        self.side
    }

    /// Height layers.
    pub fn layers(&self) -> usize {
        self.layers
    }

    /// The world cell of local column (0, 0).
    pub fn origin(&self) -> (i64, i64) {
        self.origin
    }

    /// The floor plane of the last good fit, `[a, b, c]` of
    /// `z = a dx + b dy + c` (m per m, m), and whether the last frame fitted
    /// one.
    pub fn floor(&self) -> ([f64; 3], bool) {
        (self.floor, self.floor_fitted)
    }

    /// Points binned in the last frame.
    pub fn points(&self) -> usize {
        self.points
    }

    /// Columns that received points in the last frame (`y * side + x`).
    pub fn touched_columns(&self) -> &[u32] {
        &self.touched
    }

    /// The layer holding height `z_m`, if inside the grid.
    pub fn layer_of(&self, z_m: f64) -> Option<usize> {
        let l = ((z_m - self.config.z_min_m) / self.config.voxel_height_m).floor();
        (l >= 0.0 && (l as usize) < self.layers).then_some(l as usize)
    }

    /// The point count of a voxel.
    #[inline]
    pub fn count(&self, x: usize, y: usize, layer: usize) -> u8 {
        self.counts[(y * self.side + x) * self.layers + layer]
    }

    /// Rebuilds the grid from one depth frame seen from `world_from_camera`.
    pub fn step(&mut self, depth: &[u16], depth_scale: f64, world_from_camera: &Isometry3<f64>) {
        let layers = self.layers;
        // Clear only what the last frame touched.
        for &c in &self.touched {
            let c = c as usize;
            self.column_touched[c] = false;
            self.counts[c * layers..(c + 1) * layers].fill(0);
        }
        self.touched.clear();
        self.points = 0;
        let cell = self.config.cell_m;
        let t = world_from_camera.translation.vector;
        self.origin = (
            (t.x / cell).floor() as i64 - self.config.half_extent as i64,
            (t.y / cell).floor() as i64 - self.config.half_extent as i64,
        );
        self.camera_from_world = world_from_camera.inverse();
        self.camera_centre = world_from_camera.translation.vector;
        let r = world_from_camera.rotation.to_rotation_matrix();
        let m = r.matrix().cast::<f32>();
        let tf = t.cast::<f32>();
        let scale = (1.0 / depth_scale) as f32;
        let max_range = self.config.max_range_m as f32;

        // Pass 1: points in the world, and floor candidates.
        self.world_points.clear();
        for (k, &pixel) in self.sample_pixels.iter().enumerate() {
            let d = depth[pixel as usize];
            let z = d as f32 * scale;
            if d == 0 || z > max_range {
                continue;
            }
            let (rx, ry) = self.rays[k];
            let p = m * Vector3::new(rx * z, ry * z, z) + tf;
            self.world_points.push([p.x, p.y, p.z]);
        }
        self.fit_floor(t.x, t.y);

        // Pass 2: bin, heights from the floor.
        let inv_cell = 1.0 / cell as f32;
        let inv_vh = 1.0 / self.config.voxel_height_m as f32;
        let (ox, oy) = (
            (self.origin.0 as f64 * cell) as f32,
            (self.origin.1 as f64 * cell) as f32,
        );
        let [fa, fb, fc] = self.floor.map(|v| v as f32);
        let (cx, cy) = (t.x as f32, t.y as f32);
        let z_min = self.config.z_min_m as f32;
        let side = self.side;
        for &[x, y, z] in &self.world_points {
            let height = z - (fa * (x - cx) + fb * (y - cy) + fc);
            let xi = ((x - ox) * inv_cell).floor();
            let yi = ((y - oy) * inv_cell).floor();
            let li = ((height - z_min) * inv_vh).floor();
            if xi < 0.0 || yi < 0.0 || li < 0.0 {
                continue;
            }
            let (xi, yi, li) = (xi as usize, yi as usize, li as usize);
            if xi >= side || yi >= side || li >= layers {
                continue;
            }
            let c = yi * side + xi;
            if !self.column_touched[c] {
                self.column_touched[c] = true;
                self.touched.push(c as u32);
            }
            let v = &mut self.counts[c * layers + li];
            *v = v.saturating_add(1);
            self.points += 1;
        }
    }

    /// Fits the floor plane to this frame's points near z = 0 (module docs).
    fn fit_floor(&mut self, cx: f64, cy: f64) {
        self.floor_fitted = false;
        let band = self.config.floor_search_m;
        self.floor_candidates.clear();
        // Every 4th point: the floor is a plane with thousands of points.
        for &[x, y, z] in self.world_points.iter().step_by(FLOOR_FIT_STRIDE) {
            if (z as f64).abs() <= band {
                self.floor_candidates
                    .push([x as f64 - cx, y as f64 - cy, z as f64]);
            }
        }
        let points = &self.floor_candidates;
        if points.len() < self.config.min_floor_points.max(3) {
            return;
        }
        let residual = |[a, b, c]: [f64; 3], p: &[f64; 3]| p[2] - (a * p[0] + b * p[1] + c);
        let plausible = |[a, b, c]: [f64; 3]| {
            (a * a + b * b).sqrt().atan() < FLOOR_MAX_TILT_RAD && c.abs() < FLOOR_MAX_OFFSET_M
        };
        // A fixed seed: the same frame gives the same fit.
        let mut rng = Xorshift64::new(0x9e37_79b9_7f4a_7c15);
        let mut pick = |n: usize| rng.below(n);
        let stride = points.len().div_ceil(FLOOR_SCORED);
        let mut best: Option<([f64; 3], usize)> = None;
        for _ in 0..FLOOR_HYPOTHESES {
            let n = points.len();
            let Some(plane) = plane_through(&points[pick(n)], &points[pick(n)], &points[pick(n)])
            else {
                continue;
            };
            if !plausible(plane) {
                continue;
            }
            let score = points
                .iter()
                .step_by(stride)
                .filter(|p| residual(plane, p).abs() < FLOOR_INLIER_M)
                .count();
            if best.is_none_or(|(_, s)| score > s) {
                best = Some((plane, score));
            }
        }
        let Some((mut plane, _)) = best else {
            return;
        };
        let mut spread_ok = false;
        for pass in 0..2 {
            let mut ata = nalgebra::Matrix3::<f64>::zeros();
            let mut atb = Vector3::<f64>::zeros();
            let mut n = 0usize;
            for p in points {
                if residual(plane, p).abs() >= FLOOR_INLIER_M {
                    continue;
                }
                let row = Vector3::new(p[0], p[1], 1.0);
                ata += row * row.transpose();
                atb += row * p[2];
                n += 1;
            }
            if n < self.config.min_floor_points {
                return;
            }
            // The final inliers' spread over the floor, from the sums above.
            if pass == 1 {
                let (m, mx, my) = (n as f64, ata[(0, 2)] / n as f64, ata[(1, 2)] / n as f64);
                let (sxx, syy, sxy) = (
                    ata[(0, 0)] / m - mx * mx,
                    ata[(1, 1)] / m - my * my,
                    ata[(0, 1)] / m - mx * my,
                );
                let half_trace = 0.5 * (sxx + syy);
                let minor = half_trace
                    - (half_trace * half_trace - (sxx * syy - sxy * sxy))
                        .max(0.0)
                        .sqrt();
                spread_ok = minor >= FLOOR_MIN_SPREAD_M * FLOOR_MIN_SPREAD_M;
            }
            let Some(sol) = ata.lu().solve(&atb) else {
                return;
            };
            plane = [sol.x, sol.y, sol.z];
        }
        if spread_ok && plausible(plane) {
            self.floor = plane;
            self.floor_fitted = true;
        }
    }

    /// The state of a voxel (see the module docs), given the depth frame
    /// of the last [`step`](VoxelMap::step). Computed on demand: the
    /// per-frame pipeline needs the counts, and [`sight`](VoxelMap::sight)
    /// at head height over floor columns.
    pub fn state(
        &self,
        x: usize,
        y: usize,
        layer: usize,
        depth: &[u16],
        depth_scale: f64,
    ) -> VoxelState {
        if self.count(x, y, layer) >= self.config.min_points {
            return VoxelState::Occupied;
        }
        match self.sight(x, y, layer, depth, depth_scale) {
            Sight::Through => VoxelState::Free,
            Sight::Outside | Sight::NoReturn | Sight::Hidden => VoxelState::Unknown,
        }
    }

    /// How the last frame saw voxel (x, y, layer): outside the view (or
    /// beyond the range), through it to a surface behind, hidden behind a
    /// nearer surface (or at the surface), or in view with no depth on its
    /// pixel.
    pub fn sight(
        &self,
        x: usize,
        y: usize,
        layer: usize,
        depth: &[u16],
        depth_scale: f64,
    ) -> Sight {
        let cell = self.config.cell_m;
        let (wx, wy) = (
            (self.origin.0 as f64 + x as f64 + 0.5) * cell,
            (self.origin.1 as f64 + y as f64 + 0.5) * cell,
        );
        let c = self.camera_centre;
        let [a, b, f] = self.floor;
        let floor_z = a * (wx - c.x) + b * (wy - c.y) + f;
        let centre = Point3::new(
            wx,
            wy,
            floor_z + self.config.z_min_m + (layer as f64 + 0.5) * self.config.voxel_height_m,
        );
        let pc = self.camera_from_world * centre;
        if pc.z <= 0.0 || pc.z > self.config.max_range_m {
            return Sight::Outside;
        }
        let (u, v) = self.intrinsics.distort_to_pixel(pc.x / pc.z, pc.y / pc.z);
        let (u, v) = (u.round(), v.round());
        if u < 0.0
            || v < 0.0
            || u >= self.intrinsics.width as f64
            || v >= self.intrinsics.height as f64
        {
            return Sight::Outside;
        }
        let measured =
            depth[v as usize * self.intrinsics.width as usize + u as usize] as f64 / depth_scale;
        if measured == 0.0 {
            return Sight::NoReturn;
        }
        // Seen through when the surface lies behind the voxel (half a voxel
        // of slack for the voxel's own extent).
        if pc.z + 0.5 * cell < measured {
            Sight::Through
        } else {
            Sight::Hidden
        }
    }
}

/// The plane `z = a dx + b dy + c` through three points `[dx, dy, z]`, or
/// None when they nearly lie on one line over the floor.
fn plane_through(p: &[f64; 3], q: &[f64; 3], r: &[f64; 3]) -> Option<[f64; 3]> {
    let (ux, uy, uz) = (q[0] - p[0], q[1] - p[1], q[2] - p[2]);
    let (vx, vy, vz) = (r[0] - p[0], r[1] - p[1], r[2] - p[2]);
    // Twice the triangle's area over the floor: at least 0.05 m^2 of
    // triangle, so that millimetres of depth noise tilt it little.
    let det = ux * vy - uy * vx;
    if det.abs() < 0.1 {
        return None;
    }
    let a = (uz * vy - uy * vz) / det;
    let b = (ux * vz - uz * vx) / det;
    Some([a, b, p[2] - a * p[0] - b * p[1]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::world_from_camera;

    /// A depth image of a flat floor 1.6 m below a camera pitched down 30
    /// degrees, with a wall 3 m ahead (x = 3) from the floor to 2 m.
    fn floor_and_wall(k: &Intrinsics, pose: &Isometry3<f64>) -> Vec<u16> {
        let mut depth = vec![0u16; k.pixel_count()];
        for v in 0..k.height {
            for u in 0..k.width {
                let (x, y) = k.undistort_pixel(u as f64, v as f64);
                let dir_c = Vector3::new(x, y, 1.0);
                let dir = pose.rotation * dir_c;
                let o = pose.translation.vector;
                let mut best = f64::INFINITY;
                if dir.z < 0.0 {
                    best = best.min(-o.z / dir.z);
                }
                if dir.x > 0.0 {
                    let s = (3.0 - o.x) / dir.x;
                    let zh = o.z + s * dir.z;
                    if (0.0..2.0).contains(&zh) {
                        best = best.min(s);
                    }
                }
                if best.is_finite() {
                    depth[(v * k.width + u) as usize] = (best * 5000.0).round() as u16;
                }
            }
        }
        depth
    }

    #[test]
    fn floor_and_wall_land_in_the_right_voxels() {
        let k = Intrinsics::simulated_fr1();
        let pose = world_from_camera(Vector3::new(0.0, 0.0, 1.6), 0.0, 30f64.to_radians(), 0.0);
        let depth = floor_and_wall(&k, &pose);
        let mut map = VoxelMap::new(VoxelConfig::default(), k);
        map.step(&depth, 5000.0, &pose);
        assert!(map.points() > 10_000);
        let (ox, oy) = map.origin();
        let col = |x: f64, y: f64| {
            (
                ((x / 0.05).floor() as i64 - ox) as usize,
                ((y / 0.05).floor() as i64 - oy) as usize,
            )
        };
        let floor = map.layer_of(0.0).expect("inside");
        let knee = map.layer_of(0.5).expect("inside");
        // Floor 2 m ahead: points at floor height, nothing above.
        let (x, y) = col(2.0, 0.0);
        assert!(map.count(x, y, floor) >= 3);
        assert_eq!(map.state(x, y, floor, &depth, 5000.0), VoxelState::Occupied);
        assert_eq!(map.state(x, y, knee, &depth, 5000.0), VoxelState::Free);
        // The wall's face at x = 3.0 holds points at knee height.
        let (x, y) = col(3.01, 0.0);
        assert_eq!(map.state(x, y, knee, &depth, 5000.0), VoxelState::Occupied);
        // Behind the wall: hidden.
        let (x, y) = col(3.5, 0.0);
        assert_eq!(map.state(x, y, knee, &depth, 5000.0), VoxelState::Unknown);
        // Behind the camera: outside the view.
        let (x, y) = col(-1.0, 0.0);
        assert_eq!(map.state(x, y, floor, &depth, 5000.0), VoxelState::Unknown);
        let ([a, b, c], fitted) = map.floor();
        assert!(fitted);
        // The wall's foot (points within 3 cm of the floor) biases the fit by
        // millimetres: 1 cm at 4 m.
        assert!(
            a.abs() < 5e-3 && b.abs() < 1e-3 && c.abs() < 1e-2,
            "{a} {b} {c}"
        );
        // A second frame from elsewhere clears the first.
        let moved = world_from_camera(Vector3::new(10.0, 0.0, 1.6), 0.0, 30f64.to_radians(), 0.0);
        map.step(&vec![0u16; k.pixel_count()], 5000.0, &moved);
        assert_eq!(map.points(), 0);
        assert!(map.touched_columns().is_empty());
        assert!(map.counts.iter().all(|&c| c == 0));
    }

    #[test]
    fn heights_are_measured_from_the_floor_seen_not_the_pose() {
        // The pose says 1.6 m, but the camera is at 1.66 m, pitched 2
        // degrees more than it believes: without the floor fit, floor 4 m
        // ahead would sit 20 cm off z = 0 (an obstacle or a drop-off).
        let k = Intrinsics::simulated_fr1();
        let truth = world_from_camera(Vector3::new(0.0, 0.0, 1.66), 0.0, 32f64.to_radians(), 0.0);
        let believed = world_from_camera(Vector3::new(0.0, 0.0, 1.6), 0.0, 30f64.to_radians(), 0.0);
        let depth = floor_and_wall(&k, &truth);
        let mut map = VoxelMap::new(VoxelConfig::default(), k);
        map.step(&depth, 5000.0, &believed);
        let (_, fitted) = map.floor();
        assert!(fitted);
        let floor = (
            map.layer_of(-0.05).expect("inside"),
            map.layer_of(0.05).expect("inside"),
        );
        let (ox, oy) = map.origin();
        for &c in map.touched_columns() {
            let (x, y) = (c as usize % map.side(), c as usize / map.side());
            let wx = (ox + x as i64) as f64 * 0.05;
            if wx < 2.9 {
                // Floor only before the wall: all points in the floor layers.
                for l in 0..map.layers() {
                    if l != floor.0 && l != floor.1 {
                        assert_eq!(
                            map.count(x, y, l),
                            0,
                            "column ({wx:.2}, {}) layer {l}",
                            (oy + y as i64) as f64 * 0.05
                        );
                    }
                }
            }
        }
    }

    /// Views of the mobility course where the old least-squares floor fit
    /// settled degrees off the floor with the true pose (the walk's first
    /// frame beside the water fountain, 3.1 degrees and 10 cm low; and one
    /// 0.4 m further on), rendered with sensor noise: the first is fitted to
    /// the true floor z = 0, and after each the plane in use (fitted, or the
    /// last one kept) is the true floor.
    #[test]
    fn the_floor_fit_is_not_tilted_by_the_feet_of_walls_and_furniture() {
        use crate::sim::render::{RenderSettings, Renderer, RgbdFrame};
        use crate::sim::scene::LevelScene;
        use nalgebra::{Quaternion, Translation3, UnitQuaternion};
        let building =
            wayfinder_api::building::Building::from_json(wayfinder_api::samples::MOBILITY_COURSE)
                .expect("sample");
        let level = LevelScene::new(&building.levels[0]);
        let k = Intrinsics::simulated_fr1();
        let mut renderer = Renderer::new(&level, k);
        let mut frame = RgbdFrame::new(&k);
        let mut map = VoxelMap::new(VoxelConfig::default(), k);
        let views = [
            (
                [12.1, 7.45, 1.6],
                [0.543971, -0.708917, -0.356156, 0.273288],
            ),
            (
                [11.7528, 7.4209, 1.5973],
                [-0.238910, 0.311353, 0.729704, -0.559922],
            ),
        ];
        for (n, (t, q)) in views.into_iter().enumerate() {
            let pose = Isometry3::from_parts(
                Translation3::new(t[0], t[1], t[2]),
                UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
            );
            renderer.render_into(
                &pose,
                &RenderSettings {
                    seed: 1,
                    frame: n as u64,
                    noisy: true,
                },
                &mut frame,
            );
            map.step(&frame.depth, 5000.0, &pose);
            let ([a, b, c], fitted) = map.floor();
            assert!(fitted || n > 0, "view {n}: a floor is fitted");
            let tilt = (a * a + b * b).sqrt().atan().to_degrees();
            assert!(
                tilt < 0.3 && c.abs() < 0.01,
                "view {n}: the floor in use is off by {tilt:.2} degrees and {c:.3} m"
            );
        }
    }

    /// A strip of floor (seen past a doorway) does not tell the tilt across
    /// it: no fit, the last correction stays.
    #[test]
    fn a_narrow_strip_of_floor_is_not_trusted_for_the_tilt() {
        let k = Intrinsics::simulated_fr1();
        let pose = world_from_camera(Vector3::new(0.0, 0.0, 1.6), 0.0, 30f64.to_radians(), 0.0);
        let mut depth = floor_and_wall(&k, &pose);
        // Keep only the floor where |y| < 0.15 m (a 30 cm strip ahead; the
        // wall's foot, across the strip's end, would tell the tilt across).
        for v in 0..k.height {
            for u in 0..k.width {
                let (x, y) = k.undistort_pixel(u as f64, v as f64);
                let d = &mut depth[(v * k.width + u) as usize];
                let z = *d as f64 / 5000.0;
                let p = pose * nalgebra::Point3::new(x * z, y * z, z);
                if p.z > 0.05 || p.y.abs() > 0.15 {
                    *d = 0;
                }
            }
        }
        let mut map = VoxelMap::new(VoxelConfig::default(), k);
        map.step(&depth, 5000.0, &pose);
        assert!(!map.floor().1, "a 30 cm strip gives no floor fit");
        // The full view does.
        map.step(&floor_and_wall(&k, &pose), 5000.0, &pose);
        assert!(map.floor().1);
    }
}
