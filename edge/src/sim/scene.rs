//! The physical scene of one building level, as the simulator sees it.
//!
//! A level is a floor (z = 0) and a ceiling over its rectangle, plus solids:
//! each wall and each clutter box becomes a convex prism, a convex
//! quadrilateral footprint extruded between two heights. A uniform 2D grid
//! index (1 m cells) lists the solids that overlap each cell, so body contact
//! and clearance queries touch only nearby solids.
//!
//! Frame: the level's building frame (x east, y north, z up, metres, floor at
//! z = 0). The pipeline never reads this module: it is the simulator's truth.

use nalgebra::{Vector2, Vector3};
use wayfinder_api::building::{Building, Level};

/// Cell size of the spatial index, metres.
const INDEX_CELL_M: f64 = 1.0;

/// Where a solid comes from in the building file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolidSource {
    /// `levels[..].walls[i]`.
    Wall(usize),
    /// `levels[..].clutter[i]`.
    Clutter(usize),
}

/// A convex prism: a counter-clockwise convex quadrilateral footprint
/// extruded from `z_min_m` to `z_max_m`.
#[derive(Debug, Clone, PartialEq)]
pub struct Solid {
    /// Footprint corners, counter-clockwise, metres.
    pub footprint: [Vector2<f64>; 4],
    /// Bottom, metres above the floor.
    pub z_min_m: f64,
    /// Top, metres above the floor.
    pub z_max_m: f64,
    /// The wall or box it was made from.
    pub source: SolidSource,
}

impl Solid {
    /// Whether the solid's vertical extent meets the band `[lo, hi]`.
    pub fn meets_band(&self, band_m: (f64, f64)) -> bool {
        self.z_min_m <= band_m.1 && self.z_max_m >= band_m.0
    }

    /// Axis-aligned bounds of the footprint: (min, max).
    pub fn bounds(&self) -> (Vector2<f64>, Vector2<f64>) {
        let mut lo = self.footprint[0];
        let mut hi = self.footprint[0];
        for p in &self.footprint[1..] {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        (lo, hi)
    }

    /// Outward unit normal and offset of side `i` (from corner i to i+1):
    /// points p inside satisfy `normal . p <= offset`.
    pub fn side_plane(&self, i: usize) -> (Vector2<f64>, f64) {
        let a = self.footprint[i];
        let b = self.footprint[(i + 1) % 4];
        let e = (b - a).normalize();
        let n = Vector2::new(e.y, -e.x);
        (n, n.dot(&a))
    }

    /// Horizontal distance from `p` to the footprint (0 inside).
    pub fn footprint_distance(&self, p: Vector2<f64>) -> f64 {
        let mut inside = true;
        let mut best = f64::INFINITY;
        for i in 0..4 {
            let a = self.footprint[i];
            let b = self.footprint[(i + 1) % 4];
            let ab = b - a;
            let ap = p - a;
            if ab.x * ap.y - ab.y * ap.x < 0.0 {
                inside = false;
            }
            let t = (ap.dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
            best = best.min((ap - ab * t).norm());
        }
        if inside { 0.0 } else { best }
    }

    /// Horizontal distance from the segment `a`-`b` to the footprint (0 if
    /// they meet).
    pub fn segment_distance(&self, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
        if self.footprint_distance(a) == 0.0 || self.footprint_distance(b) == 0.0 {
            return 0.0;
        }
        let mut best = f64::INFINITY;
        for i in 0..4 {
            let c = self.footprint[i];
            let d = self.footprint[(i + 1) % 4];
            if segments_cross(a, b, c, d) {
                return 0.0;
            }
            best = best
                .min(point_segment_distance(a, c, d))
                .min(point_segment_distance(b, c, d))
                .min(point_segment_distance(c, a, b))
                .min(point_segment_distance(d, a, b));
        }
        best
    }

    /// Whether the point lies inside the prism (boundary included).
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (self.z_min_m..=self.z_max_m).contains(&p.z)
            && (0..4).all(|i| {
                let (n, d) = self.side_plane(i);
                n.dot(&p.xy()) <= d + 1e-12
            })
    }

    /// Entry distance of the ray `origin + t dir` into the prism, if it
    /// enters within `[0, max_t]`, with the outward normal of the entry face.
    /// A ray starting inside hits at t = 0.
    pub fn ray_entry(
        &self,
        origin: &Vector3<f64>,
        dir: &Vector3<f64>,
        max_t: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        let mut t_in = 0.0_f64;
        let mut t_out = max_t;
        let mut normal = -dir.normalize();
        // Cyrus-Beck clipping against the six half-spaces n.p <= d.
        let mut clip = |n: Vector3<f64>, d: f64| -> bool {
            let denom = n.dot(dir);
            let dist = d - n.dot(origin);
            if denom.abs() < 1e-15 {
                return dist >= 0.0;
            }
            let t = dist / denom;
            if denom < 0.0 {
                if t > t_in {
                    t_in = t;
                    normal = n;
                }
            } else if t < t_out {
                t_out = t;
            }
            t_in <= t_out
        };
        for i in 0..4 {
            let (n, d) = self.side_plane(i);
            if !clip(Vector3::new(n.x, n.y, 0.0), d) {
                return None;
            }
        }
        if !clip(Vector3::z(), self.z_max_m) || !clip(-Vector3::z(), -self.z_min_m) {
            return None;
        }
        Some((t_in, normal))
    }
}

/// Distance from `p` to the segment `a`-`b`.
pub fn point_segment_distance(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - a - ab * t).norm()
}

/// Whether segments `a`-`b` and `c`-`d` properly cross.
fn segments_cross(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>, d: Vector2<f64>) -> bool {
    let orient = |p: Vector2<f64>, q: Vector2<f64>, r: Vector2<f64>| (q - p).perp(&(r - p));
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// What a ray hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Distance along the (unit) ray, metres.
    pub t_m: f64,
    /// Outward normal of the surface hit, unit length.
    pub normal: Vector3<f64>,
    /// The solid hit, or `None` for the floor or the ceiling.
    pub solid: Option<usize>,
}

/// One level's scene: floor, ceiling and solids, with a spatial index.
#[derive(Debug, Clone)]
pub struct LevelScene {
    /// Level number in the building file.
    pub level: i32,
    /// Extent in x and y, metres.
    pub size_m: [f64; 2],
    /// Ceiling height, metres.
    pub ceiling_m: f64,
    /// Walls first (in file order), then clutter boxes.
    pub solids: Vec<Solid>,
    /// Labels of the clutter boxes, by clutter index.
    pub clutter_labels: Vec<String>,
    index_cols: usize,
    index_rows: usize,
    /// Solid ids per index cell, row-major.
    index: Vec<Vec<u32>>,
}

impl LevelScene {
    /// Builds the scene of a (validated) level.
    pub fn new(level: &Level) -> LevelScene {
        let mut solids = Vec::with_capacity(level.walls.len() + level.clutter.len());
        for (i, wall) in level.walls.iter().enumerate() {
            let f = wall.footprint();
            solids.push(Solid {
                footprint: f.map(|[x, y]| Vector2::new(x, y)),
                z_min_m: 0.0,
                z_max_m: level.ceiling,
                source: SolidSource::Wall(i),
            });
        }
        for (i, b) in level.clutter.iter().enumerate() {
            let (lo, hi) = (b.min, b.max);
            solids.push(Solid {
                footprint: [
                    Vector2::new(lo[0], lo[1]),
                    Vector2::new(hi[0], lo[1]),
                    Vector2::new(hi[0], hi[1]),
                    Vector2::new(lo[0], hi[1]),
                ],
                z_min_m: lo[2],
                z_max_m: hi[2],
                source: SolidSource::Clutter(i),
            });
        }
        let index_cols = (level.size[0] / INDEX_CELL_M).ceil().max(1.0) as usize;
        let index_rows = (level.size[1] / INDEX_CELL_M).ceil().max(1.0) as usize;
        let mut scene = LevelScene {
            level: level.level,
            size_m: level.size,
            ceiling_m: level.ceiling,
            solids,
            clutter_labels: level.clutter.iter().map(|c| c.label.clone()).collect(),
            index_cols,
            index_rows,
            index: vec![Vec::new(); index_cols * index_rows],
        };
        for (id, solid) in scene.solids.iter().enumerate() {
            let (lo, hi) = solid.bounds();
            let (c0, r0, c1, r1) = scene.index_range(lo, hi, 0.0);
            for r in r0..=r1 {
                for c in c0..=c1 {
                    scene.index[r * index_cols + c].push(id as u32);
                }
            }
        }
        scene
    }

    /// Index cells covering the box `[lo - margin, hi + margin]`, clamped.
    fn index_range(
        &self,
        lo: Vector2<f64>,
        hi: Vector2<f64>,
        margin: f64,
    ) -> (usize, usize, usize, usize) {
        let cell = |v: f64, n: usize| ((v / INDEX_CELL_M).floor().max(0.0) as usize).min(n - 1);
        (
            cell(lo.x - margin, self.index_cols),
            cell(lo.y - margin, self.index_rows),
            cell(hi.x + margin, self.index_cols),
            cell(hi.y + margin, self.index_rows),
        )
    }

    /// Calls `f` with the id of every solid whose footprint may come within
    /// `radius` of `p` (each at most once per index cell; a solid spanning
    /// several cells may be seen more than once).
    fn for_each_near(
        &self,
        p: Vector2<f64>,
        radius: f64,
        mut f: impl FnMut(usize) -> bool,
    ) -> bool {
        let (c0, r0, c1, r1) = self.index_range(p, p, radius);
        for r in r0..=r1 {
            for c in c0..=c1 {
                for &id in &self.index[r * self.index_cols + c] {
                    if f(id as usize) {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// Whether a point is inside a wall or a clutter box (points outside the
    /// level, below the floor or above the ceiling are not occupied: there is
    /// nothing modelled there).
    pub fn is_occupied(&self, p: &Vector3<f64>) -> bool {
        self.for_each_near(p.xy(), 0.0, |id| self.solids[id].contains(p))
    }

    /// The first solid whose vertical extent meets `band_m` and whose
    /// footprint comes within `radius_m` of `center` (a body disc touching it).
    pub fn body_contact(
        &self,
        center: Vector2<f64>,
        radius_m: f64,
        band_m: (f64, f64),
    ) -> Option<usize> {
        let mut hit = None;
        self.for_each_near(center, radius_m, |id| {
            let s = &self.solids[id];
            if s.meets_band(band_m) && s.footprint_distance(center) < radius_m {
                hit = Some(id);
                true
            } else {
                false
            }
        });
        hit
    }

    /// Whether the rectangle from `from` along the unit direction
    /// `forward`, `length_m` long and `half_width_m` to each side of that
    /// line, meets no solid in `band_m` (exactly: separating axes against
    /// each footprint; touching counts as clear). Leaving the level does
    /// not count: the level's edge is a wall only where the file puts one.
    pub fn rectangle_is_clear(
        &self,
        from: Vector2<f64>,
        forward: Vector2<f64>,
        length_m: f64,
        half_width_m: f64,
        band_m: (f64, f64),
    ) -> bool {
        let left = Vector2::new(-forward.y, forward.x) * half_width_m;
        let ahead = forward * length_m;
        let rect = [
            from - left,
            from + ahead - left,
            from + ahead + left,
            from + left,
        ];
        let (lo, hi) = rect
            .iter()
            .fold((rect[0], rect[0]), |(lo, hi), c| (lo.inf(c), hi.sup(c)));
        !self.any_solid_near(lo, hi, 0.0, band_m, |s| {
            convex_quads_overlap(&rect, &s.footprint)
        })
    }

    /// Whether a disc of `radius_m` can slide along the segment `a`-`b`
    /// without meeting a solid in `band_m` or leaving the level.
    pub fn segment_is_clear(
        &self,
        a: Vector2<f64>,
        b: Vector2<f64>,
        radius_m: f64,
        band_m: (f64, f64),
    ) -> bool {
        let inside = |p: Vector2<f64>| {
            p.x >= radius_m
                && p.y >= radius_m
                && p.x <= self.size_m[0] - radius_m
                && p.y <= self.size_m[1] - radius_m
        };
        if !inside(a) || !inside(b) {
            return false;
        }
        !self.any_solid_near(a.inf(&b), a.sup(&b), radius_m, band_m, |s| {
            s.segment_distance(a, b) < radius_m
        })
    }

    /// Whether `meets` holds for a solid in `band_m` indexed within
    /// `margin` of the box `lo`-`hi`.
    fn any_solid_near(
        &self,
        lo: Vector2<f64>,
        hi: Vector2<f64>,
        margin: f64,
        band_m: (f64, f64),
        mut meets: impl FnMut(&Solid) -> bool,
    ) -> bool {
        let (c0, r0, c1, r1) = self.index_range(lo, hi, margin);
        (r0..=r1).any(|r| {
            (c0..=c1).any(|c| {
                self.index[r * self.index_cols + c].iter().any(|&id| {
                    let s = &self.solids[id as usize];
                    s.meets_band(band_m) && meets(s)
                })
            })
        })
    }

    /// Horizontal distance from `center` to the nearest solid meeting the
    /// band, searched up to `max_m` (returns `max_m` if none is closer).
    pub fn clearance(&self, center: Vector2<f64>, band_m: (f64, f64), max_m: f64) -> f64 {
        let mut best = max_m;
        self.for_each_near(center, max_m, |id| {
            let s = &self.solids[id];
            if s.meets_band(band_m) {
                best = best.min(s.footprint_distance(center));
            }
            false
        });
        best
    }

    /// Casts a ray (any length `dir`) and returns the nearest surface within
    /// `max_t_m` metres: a solid, the floor or the ceiling (only over the
    /// level's rectangle). Exact; visits every solid, so it is meant for
    /// single queries, not for rendering images (see `render`).
    pub fn cast_ray(
        &self,
        origin: &Vector3<f64>,
        dir: &Vector3<f64>,
        max_t_m: f64,
    ) -> Option<RayHit> {
        let dir = dir.normalize();
        let mut best: Option<RayHit> = None;
        let mut limit = max_t_m;
        for (plane_z, normal) in [(0.0, Vector3::z()), (self.ceiling_m, -Vector3::z())] {
            if dir.z.abs() > 1e-15 {
                let t = (plane_z - origin.z) / dir.z;
                let p = origin + dir * t;
                let inside =
                    (0.0..=self.size_m[0]).contains(&p.x) && (0.0..=self.size_m[1]).contains(&p.y);
                if t >= 0.0 && t <= limit && inside && normal.dot(&dir) < 0.0 {
                    limit = t;
                    best = Some(RayHit {
                        t_m: t,
                        normal,
                        solid: None,
                    });
                }
            }
        }
        for (id, s) in self.solids.iter().enumerate() {
            if let Some((t, normal)) = s.ray_entry(origin, &dir, limit)
                && t <= limit
            {
                limit = t;
                best = Some(RayHit {
                    t_m: t,
                    normal,
                    solid: Some(id),
                });
            }
        }
        best
    }

    /// A person-readable name of a solid ("wall 3", "table").
    pub fn solid_name(&self, id: usize) -> String {
        match self.solids[id].source {
            SolidSource::Wall(i) => format!("wall {i}"),
            SolidSource::Clutter(i) => self.clutter_labels[i].clone(),
        }
    }
}

/// Every level of a building, plus what the IMU needs to know of it.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Bearing of the building's +y axis, degrees clockwise from true north.
    pub north_deg: f64,
    /// The levels, in file order.
    pub levels: Vec<LevelScene>,
}

impl Scene {
    /// Builds the scene of a (validated) building.
    pub fn new(building: &Building) -> Scene {
        Scene {
            north_deg: building.north_deg,
            levels: building.levels.iter().map(LevelScene::new).collect(),
        }
    }

    /// The level with this number.
    pub fn level(&self, level: i32) -> Option<&LevelScene> {
        self.levels.iter().find(|l| l.level == level)
    }
}

/// Whether two convex quadrilaterals (corners in order, either winding)
/// overlap with positive area: no edge normal of either separates them.
fn convex_quads_overlap(a: &[Vector2<f64>; 4], b: &[Vector2<f64>; 4]) -> bool {
    let separated_by_edges_of = |p: &[Vector2<f64>; 4]| {
        (0..4).any(|i| {
            let e = p[(i + 1) % 4] - p[i];
            let n = Vector2::new(-e.y, e.x);
            let span = |q: &[Vector2<f64>; 4]| {
                q.iter()
                    .map(|c| n.dot(c))
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                        (lo.min(v), hi.max(v))
                    })
            };
            let ((a0, a1), (b0, b1)) = (span(a), span(b));
            a1 <= b0 || b1 <= a0
        })
    };
    !separated_by_edges_of(a) && !separated_by_edges_of(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> LevelScene {
        let b = Building::from_json(
            &serde_json::json!({
                "format": "wayfinder-building/1", "name": "Box", "origin": {"lat": 0.0, "lon": 0.0},
                "north_deg": 0.0,
                "levels": [{ "level": 0, "size": [10.0, 6.0], "ceiling": 2.5,
                    "walls": [ {"from": [0.0, 0.0], "to": [10.0, 0.0]}, {"from": [10.0, 0.0], "to": [10.0, 6.0]},
                               {"from": [10.0, 6.0], "to": [0.0, 6.0]}, {"from": [0.0, 6.0], "to": [0.0, 0.0]},
                               {"from": [5.0, 1.0], "to": [8.0, 4.0], "thickness": 0.2} ],
                    "clutter": [ {"label": "shelf", "min": [2.0, 5.6, 1.3], "max": [3.0, 5.9, 1.7]} ] }],
                "pois": [ {"name": "A", "kind": "room", "level": 0, "at": [1.0, 1.0]} ]
            })
            .to_string(),
        )
        .expect("valid");
        LevelScene::new(&b.levels[0])
    }

    #[test]
    fn occupancy_of_points_at_heights() {
        let s = room();
        assert!(
            s.is_occupied(&Vector3::new(5.0, 0.05, 1.0)),
            "inside the south wall"
        );
        assert!(!s.is_occupied(&Vector3::new(5.0, 0.2, 1.0)));
        assert!(s.is_occupied(&Vector3::new(2.5, 5.7, 1.5)), "in the shelf");
        assert!(
            !s.is_occupied(&Vector3::new(2.5, 5.7, 1.0)),
            "under the shelf"
        );
        // On the diagonal wall's centre line, and just off its face.
        assert!(s.is_occupied(&Vector3::new(6.5, 2.5, 0.5)));
        assert!(!s.is_occupied(&Vector3::new(6.5 - 0.12, 2.5 + 0.12, 0.5)));
    }

    #[test]
    fn a_rectangle_ahead_meets_what_it_overlaps_and_nothing_else() {
        let s = room();
        let band = (0.0, 1.8);
        // Toward the west wall's face at x = 0.075.
        let west = Vector2::new(-1.0, 0.0);
        assert!(s.rectangle_is_clear(Vector2::new(1.0, 3.0), west, 0.9, 0.2, band));
        assert!(!s.rectangle_is_clear(Vector2::new(1.0, 3.0), west, 0.93, 0.2, band));
        // Toward the shelf (y from 5.6, 1.3 m to 1.7 m up): its height band.
        let north = Vector2::new(0.0, 1.0);
        assert!(s.rectangle_is_clear(Vector2::new(2.5, 5.0), north, 0.55, 0.2, band));
        assert!(!s.rectangle_is_clear(Vector2::new(2.5, 5.0), north, 0.65, 0.2, band));
        assert!(s.rectangle_is_clear(Vector2::new(2.5, 5.0), north, 0.65, 0.2, (0.0, 1.2)));
        // Beside the shelf: its edge at y = 5.6 is met by the width only.
        let east = Vector2::new(1.0, 0.0);
        assert!(s.rectangle_is_clear(Vector2::new(1.5, 5.3), east, 2.0, 0.25, band));
        assert!(!s.rectangle_is_clear(Vector2::new(1.5, 5.3), east, 2.0, 0.35, band));
        // Behind the start is not ahead.
        assert!(s.rectangle_is_clear(Vector2::new(3.3, 5.75), east, 1.0, 0.1, band));
        // Square on to the diagonal wall (centre line (5, 1)-(8, 4), faces
        // 0.1 m from it), from 0.5 m off its centre.
        let normal = Vector2::new(-1.0, 1.0) / 2f64.sqrt();
        let from = Vector2::new(6.5, 2.5) + normal * 0.5;
        assert!(s.rectangle_is_clear(from, -normal, 0.39, 0.2, band));
        assert!(!s.rectangle_is_clear(from, -normal, 0.41, 0.2, band));
    }

    #[test]
    fn ray_hits_wall_face_at_exact_distance() {
        let s = room();
        let hit = s
            .cast_ray(
                &Vector3::new(1.0, 3.0, 1.0),
                &Vector3::new(-1.0, 0.0, 0.0),
                20.0,
            )
            .expect("hits the west wall");
        assert!((hit.t_m - (1.0 - 0.075)).abs() < 1e-12, "{}", hit.t_m);
        assert!((hit.normal - Vector3::x()).norm() < 1e-12);
        let down = s.cast_ray(
            &Vector3::new(1.0, 3.0, 1.6),
            &Vector3::new(0.0, 0.0, -2.0),
            20.0,
        );
        assert_eq!(down.map(|h| (h.t_m, h.solid)), Some((1.6, None)), "floor");
        let shelf = s
            .cast_ray(
                &Vector3::new(2.5, 4.0, 1.5),
                &Vector3::new(0.0, 1.0, 0.0),
                20.0,
            )
            .expect("hits the shelf");
        assert!((shelf.t_m - 1.6).abs() < 1e-12 && shelf.solid == Some(5));
    }

    #[test]
    fn body_contact_and_clearance_respect_height_band() {
        let s = room();
        let band = (0.0, 1.8);
        assert_eq!(
            s.body_contact(Vector2::new(2.5, 5.5), 0.25, band),
            Some(5),
            "shelf at head height"
        );
        assert_eq!(
            s.body_contact(Vector2::new(2.5, 5.5), 0.25, (0.0, 1.0)),
            None,
            "a cane misses it"
        );
        assert!((s.clearance(Vector2::new(1.5, 3.0), band, 5.0) - (1.5 - 0.075)).abs() < 1e-9);
        assert_eq!(
            s.clearance(Vector2::new(1.5, 3.0), band, 0.5),
            0.5,
            "capped at the search radius"
        );
    }
}
