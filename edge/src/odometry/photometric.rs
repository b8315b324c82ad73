//! Photometric refinement of a motion estimate (beyond FOVIS; off by
//! default, see the README for its measured effect): the key frame's pixels
//! with depth and texture at one pyramid level are warped into the current
//! image by `current_from_reference` through the lens model, and
//! Gauss-Newton on the six motion parameters minimises the intensity
//! differences (inverse compositional: the Jacobian and Hessian belong to the
//! key frame and are computed once per key frame; Huber-weighted residuals).
//!
//! Frames: camera x right, y down, z forward; pixels of the chosen level.

use nalgebra::{Isometry3, Matrix6, Vector3, Vector6};

use crate::vision::image::Gray;

/// Smallest |gx| + |gy| of a used pixel, grey levels per pixel.
const MIN_GRADIENT: f32 = 8.0;
/// Huber knee of intensity residuals, grey levels.
const HUBER: f32 = 10.0;

/// One reference pixel: its 3D point and Jacobian row.
#[derive(Debug, Clone, Copy)]
struct Sample {
    point: Vector3<f32>,
    value: f32,
    jacobian: [f32; 6],
}

/// The key frame's pixels for photometric alignment.
#[derive(Debug, Clone)]
pub struct PhotometricTemplate {
    f: (f32, f32),
    /// Level-0 camera (with its distortion) and the level's scale.
    k: crate::camera::Intrinsics,
    scale: f64,
    samples: Vec<Sample>,
    hessian_inv: Matrix6<f64>,
    valid: bool,
}

impl PhotometricTemplate {
    /// An empty template for a level with focal lengths `f` and principal
    /// point `c` (pixels of that level).
    pub fn new(k: crate::camera::Intrinsics, level: usize, capacity: usize) -> PhotometricTemplate {
        let s = (1usize << level) as f64;
        PhotometricTemplate {
            f: ((k.fx / s) as f32, (k.fy / s) as f32),
            k,
            scale: s,
            samples: Vec::with_capacity(capacity),
            hessian_inv: Matrix6::zeros(),
            valid: false,
        }
    }

    /// Builds the template from the key frame's image at this level and a
    /// depth lookup (metres, 0 = none) per level pixel.
    pub fn set_reference(&mut self, img: &Gray, depth_at: impl Fn(usize, usize) -> f32) {
        self.samples.clear();
        let mut h = Matrix6::<f64>::zeros();
        for y in 2..img.height - 2 {
            for x in 2..img.width - 2 {
                let gx = 0.5 * (img.at(x + 1, y) as f32 - img.at(x - 1, y) as f32);
                let gy = 0.5 * (img.at(x, y + 1) as f32 - img.at(x, y - 1) as f32);
                if gx.abs() + gy.abs() < MIN_GRADIENT {
                    continue;
                }
                let z = depth_at(x, y);
                if z <= 0.0 {
                    continue;
                }
                let (xn, yn) = self
                    .k
                    .undistort_pixel(x as f64 * self.scale, y as f64 * self.scale);
                let p = Vector3::new(xn as f32 * z, yn as f32 * z, z);
                // d(pixel)/d(point) at p, times d(point)/d(delta) = [I | -[p]x].
                let iz = 1.0 / z;
                let (du_dx, du_dz) = (self.f.0 * iz, -self.f.0 * p.x * iz * iz);
                let (dv_dy, dv_dz) = (self.f.1 * iz, -self.f.1 * p.y * iz * iz);
                // Row of (gx, gy) * dpi/dX: a 1x3 vector.
                let r = Vector3::new(gx * du_dx, gy * dv_dy, gx * du_dz + gy * dv_dz);
                // Times [I | -[p]x]: translation part r, rotation part p x r.
                let rot = p.cross(&r);
                let j = [r.x, r.y, r.z, rot.x, rot.y, rot.z];
                let jv = Vector6::from_iterator(j.iter().map(|&v| v as f64));
                h += jv * jv.transpose();
                self.samples.push(Sample {
                    point: p,
                    value: img.at(x, y) as f32,
                    jacobian: j,
                });
            }
        }
        self.valid = self.samples.len() > 100;
        match h.try_inverse() {
            Some(inv) if self.valid => self.hessian_inv = inv,
            _ => self.valid = false,
        }
    }

    /// Refines `current_from_reference` against the current image at this
    /// level; returns false (leaving `m` unchanged) if it cannot.
    pub fn refine(&self, current: &Gray, m: &mut Isometry3<f64>, iterations: usize) -> bool {
        if !self.valid {
            return false;
        }
        let mut est = *m;
        for _ in 0..iterations {
            let r = est.rotation.to_rotation_matrix();
            let rm = r.matrix().cast::<f32>();
            let t = est.translation.vector.cast::<f32>();
            let mut b = Vector6::<f64>::zeros();
            let mut n = 0usize;
            for s in &self.samples {
                let q = rm * s.point + t;
                if q.z < 0.1 {
                    continue;
                }
                let (u0, v0) = self
                    .k
                    .distort_to_pixel((q.x / q.z) as f64, (q.y / q.z) as f64);
                let (u, v) = ((u0 / self.scale) as f32, (v0 / self.scale) as f32);
                if u < 1.0
                    || v < 1.0
                    || u > (current.width - 2) as f32
                    || v > (current.height - 2) as f32
                {
                    continue;
                }
                let e = current.sample(u, v) - s.value;
                let w = if e.abs() <= HUBER {
                    1.0
                } else {
                    HUBER / e.abs()
                };
                for k in 0..6 {
                    b[k] += (s.jacobian[k] * e * w) as f64;
                }
                n += 1;
            }
            if n < 100 {
                return false;
            }
            let delta = self.hessian_inv * b;
            if !delta.iter().all(|v| v.is_finite()) {
                return false;
            }
            // Inverse compositional: M <- M exp(delta)^-1.
            let step = super::refine::motion_step(&delta);
            est *= step.inverse();
            if delta.norm() < 1e-6 {
                break;
            }
        }
        *m = est;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Intrinsics, world_from_camera};
    use crate::sim::render::{RenderSettings, Renderer, RgbdFrame};
    use crate::sim::scene::LevelScene;
    use crate::vision::image::{Pyramid, gray_from_rgb_into};

    #[test]
    fn recovers_a_small_known_motion_between_rendered_frames() {
        let building = wayfinder_api::samples::load("office")
            .expect("sample")
            .expect("valid");
        let level = LevelScene::new(&building.levels[0]);
        let k = Intrinsics::simulated_fr1();
        let mut renderer = Renderer::new(&level, k);
        let reference_pose =
            world_from_camera(Vector3::new(3.0, 10.0, 1.6), 0.1, 15f64.to_radians(), 0.0);
        let motion = Isometry3::new(
            Vector3::new(0.01, -0.005, 0.02),
            Vector3::new(0.004, -0.008, 0.003),
        );
        let current_pose = reference_pose * motion.inverse();
        let (mut a, mut b) = (RgbdFrame::new(&k), RgbdFrame::new(&k));
        renderer.render_into(
            &reference_pose,
            &RenderSettings {
                seed: 1,
                frame: 0,
                noisy: false,
            },
            &mut a,
        );
        renderer.render_into(
            &current_pose,
            &RenderSettings {
                seed: 1,
                frame: 1,
                noisy: false,
            },
            &mut b,
        );
        let pyramid = |f: &RgbdFrame| {
            let mut g = Gray::new(640, 480);
            gray_from_rgb_into(&f.rgb, &mut g);
            let mut p = Pyramid::new(640, 480, 3);
            p.build(&g);
            p
        };
        let (pa, pb) = (pyramid(&a), pyramid(&b));
        let mut t = PhotometricTemplate::new(k, 2, 640 * 480);
        t.set_reference(&pa.levels[2], |x, y| {
            a.depth[4 * y * 640 + 4 * x] as f32 / 5000.0
        });
        let mut m = Isometry3::identity();
        assert!(t.refine(&pb.levels[2], &mut m, 30));
        let dt = (m.translation.vector - motion.translation.vector).norm();
        let dr = m.rotation.angle_to(&motion.rotation).to_degrees();
        assert!(
            dt < 0.005 && dr < 0.1,
            "translation error {dt} m, rotation error {dr} deg"
        );
    }
}
