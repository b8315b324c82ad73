//! Initial rotation between two frames from the SSD of small images (Mei et
//! al. 2009, as FOVIS uses it to bound the feature search): Gauss-Newton on
//! the three rotation parameters of the homography `K R K^-1` between the
//! 1/8-scale images, inverse compositional so the Jacobian is computed once
//! per reference image.
//!
//! Result: `R` such that a direction `d_ref` in the reference camera is seen
//! along `R d_ref` in the current camera (translation ignored: at 1/8 scale
//! the motion of a walking person between frames is dominated by rotation).

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::vision::image::Gray;

/// Smallest |gx| + |gy| of a pixel used, grey levels per pixel: weaker ones
/// add cost and little information (about half the pixels of a 1/8 image).
const MIN_GRADIENT: f32 = 6.0;

/// A reference pixel used by the alignment.
#[derive(Debug, Clone, Copy)]
struct TemplatePixel {
    /// Normalised image coordinates of its ray (x / z, y / z).
    ray: [f32; 2],
    /// Reference grey value.
    value: f32,
    /// Jacobian row of the intensity with respect to the rotation (1 x 3).
    j: [f32; 3],
}

/// Precomputed reference data for one reference image.
#[derive(Debug, Clone)]
pub struct RotationTemplate {
    width: usize,
    height: usize,
    /// Focal length and principal point at this scale.
    f: (f64, f64),
    c: (f64, f64),
    /// Pixels used.
    pixels: Vec<TemplatePixel>,
    /// Inverse of the Gauss-Newton Hessian.
    h_inv: Matrix3<f64>,
    valid: bool,
}

impl RotationTemplate {
    /// Empty template for images of `width` x `height` with these intrinsics
    /// at this scale.
    pub fn new(width: usize, height: usize, f: (f64, f64), c: (f64, f64)) -> RotationTemplate {
        RotationTemplate {
            width,
            height,
            f,
            c,
            pixels: Vec::with_capacity(width * height),
            h_inv: Matrix3::zeros(),
            valid: false,
        }
    }

    /// Prepares the template from the reference image.
    pub fn set_reference(&mut self, img: &Gray) {
        debug_assert_eq!((img.width, img.height), (self.width, self.height));
        self.pixels.clear();
        let mut h = Matrix3::zeros();
        let (w, hgt) = (self.width, self.height);
        for y in 2..hgt - 2 {
            for x in 2..w - 2 {
                let gx = (img.at(x + 1, y) as f32 - img.at(x - 1, y) as f32) * 0.5;
                let gy = (img.at(x, y + 1) as f32 - img.at(x, y - 1) as f32) * 0.5;
                if gx.abs() + gy.abs() < MIN_GRADIENT {
                    continue; // Flat pixels carry (almost) no information.
                }
                let xn = (x as f64 - self.c.0) / self.f.0;
                let yn = (y as f64 - self.c.1) / self.f.1;
                // d(pixel)/d(omega) of the rotation warp at identity.
                let dx = [-xn * yn, 1.0 + xn * xn, -yn].map(|v| v * self.f.0);
                let dy = [-(1.0 + yn * yn), xn * yn, xn].map(|v| v * self.f.1);
                let j = [
                    (gx as f64 * dx[0] + gy as f64 * dy[0]) as f32,
                    (gx as f64 * dx[1] + gy as f64 * dy[1]) as f32,
                    (gx as f64 * dx[2] + gy as f64 * dy[2]) as f32,
                ];
                let jv = Vector3::new(j[0] as f64, j[1] as f64, j[2] as f64);
                h += jv * jv.transpose();
                self.pixels.push(TemplatePixel {
                    ray: [xn as f32, yn as f32],
                    value: img.at(x, y) as f32,
                    j,
                });
            }
        }
        self.valid = self.pixels.len() > 50;
        match h.try_inverse() {
            Some(inv) if self.valid => self.h_inv = inv,
            _ => self.valid = false,
        }
    }

    /// Refines `initial` (current_from_reference rotation) to align the
    /// current image with the reference; returns the rotation and the final
    /// RMS intensity error, or `None` without a usable reference.
    pub fn estimate(
        &self,
        current: &Gray,
        initial: Rotation3<f64>,
        iterations: usize,
    ) -> Option<(Rotation3<f64>, f64)> {
        if !self.valid {
            return None;
        }
        let mut r = initial;
        let mut rms = f64::INFINITY;
        let (w, h) = (self.width, self.height);
        let (fx, fy) = (self.f.0 as f32, self.f.1 as f32);
        let (cx, cy) = (self.c.0 as f32, self.c.1 as f32);
        let (u_max, v_max) = ((w - 2) as f32, (h - 2) as f32);
        for _ in 0..iterations {
            // Single precision per pixel (the rays and warps of an 80 x 60
            // image), double for the sums.
            let m = r.matrix().cast::<f32>();
            let mut b = Vector3::<f64>::zeros();
            let (mut sse, mut n) = (0.0f64, 0usize);
            for p in &self.pixels {
                let q = m * Vector3::new(p.ray[0], p.ray[1], 1.0);
                if q.z <= 0.1 {
                    continue;
                }
                let iz = 1.0 / q.z;
                let u = fx * q.x * iz + cx;
                let v = fy * q.y * iz + cy;
                if u < 1.0 || v < 1.0 || u > u_max || v > v_max {
                    continue;
                }
                let e = current.sample(u, v) - p.value;
                // Huber weight: a few moving or occluded pixels must not
                // drag the estimate.
                let wgt = if e.abs() < 20.0 { 1.0 } else { 20.0 / e.abs() };
                let ew = (e * wgt) as f64;
                b += Vector3::new(p.j[0] as f64, p.j[1] as f64, p.j[2] as f64) * ew;
                sse += (e * e) as f64;
                n += 1;
            }
            if n < 50 {
                return None;
            }
            rms = (sse / n as f64).sqrt();
            let delta = self.h_inv * b;
            // Inverse compositional update: R <- R exp(delta)^-1.
            r *= Rotation3::new(delta).inverse();
            if delta.norm() < 1e-5 {
                break;
            }
        }
        Some((r, rms))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth textured image and the same scene seen after a rotation.
    fn scene(rotation: Rotation3<f64>, w: usize, h: usize, f: f64) -> Gray {
        let mut g = Gray::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let d = Vector3::new(
                    (x as f64 - w as f64 / 2.0) / f,
                    (y as f64 - h as f64 / 2.0) / f,
                    1.0,
                );
                // The world seen along direction r^-1 d.
                let q = rotation.inverse() * d;
                let (a, b) = (q.x / q.z, q.y / q.z);
                let v = 128.0
                    + 50.0 * (7.0 * a).sin() * (5.0 * b).cos()
                    + 30.0 * (13.0 * b + 3.0 * a).sin();
                g.data[y * w + x] = v.clamp(0.0, 255.0) as u8;
            }
        }
        g
    }

    #[test]
    fn recovers_a_known_small_rotation() {
        let (w, h, f) = (80, 60, 65.0);
        let truth = Rotation3::new(Vector3::new(0.02, -0.04, 0.03));
        let reference = scene(Rotation3::identity(), w, h, f);
        let current = scene(truth, w, h, f);
        let mut t = RotationTemplate::new(w, h, (f, f), (w as f64 / 2.0, h as f64 / 2.0));
        t.set_reference(&reference);
        let (r, _) = t
            .estimate(&current, Rotation3::identity(), 30)
            .expect("estimate");
        let err = (r * truth.inverse()).angle().to_degrees();
        assert!(err < 0.3, "error {err} deg");
    }
}
