//! Top-down pictures of a level for people: walls, clutter (head-level
//! overhangs in their own colour), POIs, and walked or planned paths.
//!
//! Image frame: north up, 1 pixel = `px_m` metres, the level's (0, 0) at the
//! bottom-left corner.

use image::{Rgb, RgbImage};
use nalgebra::Vector2;

use super::scene::{LevelScene, SolidSource};

const FLOOR: Rgb<u8> = Rgb([245, 245, 240]);
const WALL: Rgb<u8> = Rgb([20, 20, 20]);
const CLUTTER: Rgb<u8> = Rgb([200, 60, 50]);
const OVERHANG: Rgb<u8> = Rgb([190, 60, 200]);

/// A drawing of one level.
pub struct PlanView {
    /// The picture.
    pub image: RgbImage,
    px_m: f64,
    rows: u32,
}

impl PlanView {
    /// Draws the level's floor, clutter and walls at `px_m` metres per pixel.
    pub fn new(level: &LevelScene, px_m: f64) -> PlanView {
        let cols = (level.size_m[0] / px_m).ceil() as u32;
        let rows = (level.size_m[1] / px_m).ceil() as u32;
        let mut image = RgbImage::from_pixel(cols, rows, FLOOR);
        // Clutter first, walls on top.
        let mut order: Vec<usize> = (0..level.solids.len()).collect();
        order.sort_by_key(|&i| matches!(level.solids[i].source, SolidSource::Wall(_)));
        for i in order {
            let s = &level.solids[i];
            let colour = match s.source {
                SolidSource::Wall(_) => WALL,
                SolidSource::Clutter(_) if s.z_min_m > 0.5 => OVERHANG,
                SolidSource::Clutter(_) => CLUTTER,
            };
            let (lo, hi) = s.bounds();
            for y in (lo.y / px_m).floor().max(0.0) as u32..((hi.y / px_m).ceil() as u32).min(rows)
            {
                for x in
                    (lo.x / px_m).floor().max(0.0) as u32..((hi.x / px_m).ceil() as u32).min(cols)
                {
                    let c = Vector2::new((x as f64 + 0.5) * px_m, (y as f64 + 0.5) * px_m);
                    if s.footprint_distance(c) <= 0.5 * px_m {
                        image.put_pixel(x, rows - 1 - y, colour);
                    }
                }
            }
        }
        PlanView { image, px_m, rows }
    }

    fn pixel(&self, p: Vector2<f64>) -> (i64, i64) {
        (
            (p.x / self.px_m).floor() as i64,
            self.rows as i64 - 1 - (p.y / self.px_m).floor() as i64,
        )
    }

    fn put(&mut self, x: i64, y: i64, c: Rgb<u8>) {
        if x >= 0 && y >= 0 && (x as u32) < self.image.width() && (y as u32) < self.image.height() {
            self.image.put_pixel(x as u32, y as u32, c);
        }
    }

    /// Draws a polyline.
    pub fn polyline(&mut self, points: &[Vector2<f64>], colour: [u8; 3]) {
        for w in points.windows(2) {
            let steps = ((w[1] - w[0]).norm() / (0.3 * self.px_m)).ceil().max(1.0) as usize;
            for s in 0..=steps {
                let (x, y) = self.pixel(w[0] + (w[1] - w[0]) * (s as f64 / steps as f64));
                self.put(x, y, Rgb(colour));
            }
        }
    }

    /// Draws a filled dot of `radius_m`.
    pub fn dot(&mut self, at: Vector2<f64>, radius_m: f64, colour: [u8; 3]) {
        let (cx, cy) = self.pixel(at);
        let r = (radius_m / self.px_m).ceil() as i64;
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    self.put(cx + dx, cy + dy, Rgb(colour));
                }
            }
        }
    }
}
