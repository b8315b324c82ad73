//! A rolling shutter for the renderer's global-shutter frames: the colour
//! and depth cameras of Kinect-class sensors expose their rows one after
//! another, so a turning head shears the image.
//!
//! Row `y` of `h` is exposed `tau = (y - h/2) / h * readout` after the
//! middle row, when the camera has turned by `exp(omega tau)` (`omega` its
//! angular velocity, camera frame, rad/s). The ray of pixel `(x, y)` in
//! that row's camera is `R d` in the middle row's camera, `R = exp(omega
//! tau)`, `d = K^-1 (x, y, 1)`; the pixel takes the rendered colour and
//! depth found along `R d` (nearest pixel), its depth turned back into the
//! row's camera. Translation during the readout is left out (the rotation
//! dominates: 1.3 degrees at 90 deg/s over 14 ms, against 1.4 cm at 1 m/s),
//! as in the odometry's model of it. The frame's pose is the middle row's.
//!
//! Frames: camera x right, y down, z forward; pixels of an ideal pinhole
//! (the renderer's).

use nalgebra::{Rotation3, Vector3};

use super::render::RgbdFrame;
use crate::camera::Intrinsics;

/// Shears frames as a rolling shutter would; holds the scratch frame, so
/// [`RollingShutter::apply`] does not allocate.
#[derive(Debug, Clone)]
pub struct RollingShutter {
    k: Intrinsics,
    global: RgbdFrame,
}

impl RollingShutter {
    /// A shutter for frames of these intrinsics (`readout_s` is its readout).
    pub fn new(k: Intrinsics) -> RollingShutter {
        RollingShutter {
            k,
            global: RgbdFrame::new(&k),
        }
    }

    /// Turns `frame`, rendered at the middle row's pose, into what a
    /// rolling shutter sees while the camera turns at `omega` (camera
    /// frame, rad/s). Pixels whose ray leaves the rendered image get no
    /// colour (black) and no depth.
    pub fn apply(&mut self, frame: &mut RgbdFrame, omega: &Vector3<f64>) {
        let k = self.k;
        if k.readout_s <= 0.0 {
            return;
        }
        self.global.rgb.copy_from_slice(&frame.rgb);
        self.global.depth.copy_from_slice(&frame.depth);
        let (w, h) = (k.width as usize, k.height as usize);
        for y in 0..h {
            let tau = crate::odometry::row_exposure_s(y as f64, h as f64, k.readout_s);
            let r = Rotation3::new(omega * tau);
            let dy = (y as f64 - k.cy) / k.fy;
            for x in 0..w {
                let d = r * Vector3::new((x as f64 - k.cx) / k.fx, dy, 1.0);
                let i = y * w + x;
                let hit = (d.z > 1e-6)
                    .then(|| {
                        let u = (k.fx * d.x / d.z + k.cx).round();
                        let v = (k.fy * d.y / d.z + k.cy).round();
                        (u >= 0.0 && v >= 0.0 && u < w as f64 && v < h as f64)
                            .then_some(v as usize * w + u as usize)
                    })
                    .flatten();
                match hit {
                    Some(j) => {
                        frame.rgb[3 * i..3 * i + 3]
                            .copy_from_slice(&self.global.rgb[3 * j..3 * j + 3]);
                        // The point s d (mid camera) with depth z_mid = s d.z
                        // is at s (x, y, 1) in the row's camera: depth s.
                        let z = self.global.depth[j] as f64 / d.z;
                        frame.depth[i] = if self.global.depth[j] == 0 || z >= u16::MAX as f64 {
                            0
                        } else {
                            z.round() as u16
                        };
                    }
                    None => {
                        frame.rgb[3 * i..3 * i + 3].fill(0);
                        frame.depth[i] = 0;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::odometry::to_middle_row;

    #[test]
    fn a_turning_camera_shears_rows_and_the_odometry_model_undoes_it() {
        let k = Intrinsics {
            readout_s: 0.028,
            ..Intrinsics::simulated_fr1()
        };
        // A frame whose colour and depth code each pixel's position.
        let mut frame = RgbdFrame::new(&k);
        let (w, h) = (k.width as usize, k.height as usize);
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                frame.rgb[3 * i] = (x % 256) as u8;
                frame.rgb[3 * i + 1] = (y % 256) as u8;
                frame.rgb[3 * i + 2] = (x / 256 + 4 * (y / 256)) as u8;
                frame.depth[i] = 10_000; // 2 m
            }
        }
        let source = |px: &[u8]| -> (usize, usize) {
            (
                px[0] as usize + 256 * (px[2] as usize % 4),
                px[1] as usize + 256 * (px[2] as usize / 4),
            )
        };
        let omega = Vector3::new(0.0, 120f64.to_radians(), 0.0);
        let mut shutter = RollingShutter::new(k);
        let mut sheared = frame.clone();
        shutter.apply(&mut sheared, &omega);
        // The middle row is unchanged; the top and bottom rows moved
        // sideways in opposite directions (a pan shears the image).
        let at = |f: &RgbdFrame, x: usize, y: usize| source(&f.rgb[3 * (y * w + x)..]);
        assert_eq!(at(&sheared, 320, h / 2), (320, h / 2));
        let (top, bottom) = (
            at(&sheared, 320, 20).0 as f64,
            at(&sheared, 320, h - 20).0 as f64,
        );
        assert!(
            (top - 320.0) * (bottom - 320.0) < 0.0 && (top - bottom).abs() > 20.0,
            "top {top} bottom {bottom}"
        );
        // The odometry's model maps a sheared pixel's ray back onto the ray
        // it was rendered along, to within the nearest-pixel rounding.
        for &(x, y) in &[(100usize, 30usize), (600, 400), (320, 240), (30, 460)] {
            let (sx, sy) = at(&sheared, x, y);
            let ray = Vector3::new((x as f64 - k.cx) / k.fx, (y as f64 - k.cy) / k.fy, 1.0);
            let mid = to_middle_row(&ray, y as f64, h as f64, k.readout_s, &omega);
            let (u, v) = (k.fx * mid.x / mid.z + k.cx, k.fy * mid.y / mid.z + k.cy);
            assert!(
                (u - sx as f64).abs() <= 0.5 + 1e-9 && (v - sy as f64).abs() <= 0.5 + 1e-9,
                "pixel ({x}, {y}) came from ({sx}, {sy}); the model says ({u:.2}, {v:.2})"
            );
        }
        // A global shutter leaves frames alone.
        let mut global = RollingShutter::new(Intrinsics::simulated_fr1());
        let mut same = frame.clone();
        global.apply(&mut same, &omega);
        assert_eq!(same, frame);
    }
}
