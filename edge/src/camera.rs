//! The RGB-D camera model: pinhole intrinsics and where the camera sits on
//! the person (the glasses mount).
//!
//! Camera frame: x right, y down, z forward (OpenCV / TUM), metres. Pixel
//! centres are at integer coordinates: pixel (u, v) = (column, row) sees the
//! ray through ((u - cx) / fx, (v - cy) / fy, 1).
//!
//! Head pose: the camera sits `height_m` above the floor, directly above the
//! person's floor position, looking along the head's yaw (counter-clockwise
//! from +x, east), pitched down by `pitch_down_rad`.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics of a 640x480-class depth camera, with OpenCV
/// distortion (k1 k2 p1 p2 k3) of the real lens (zero for rendered images).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length in x, pixels.
    pub fx: f64,
    /// Focal length in y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// OpenCV distortion k1 k2 p1 p2 k3.
    pub distortion: [f64; 5],
    /// Rolling-shutter readout: from the first row's exposure to the last
    /// row's, seconds (0: a global shutter).
    #[serde(default)]
    pub readout_s: f64,
}

/// Readout assumed for the TUM sequences' Kinect and Xtion colour cameras
/// (rolling-shutter CMOS sensors; no datasheet figure is published): the
/// 28 ms that Kerl, Stückler and Cremers (ICCV 2015, TUM) model for a
/// consumer RGB-D camera at 30 Hz.
pub const CONSUMER_RGBD_READOUT_S: f64 = 0.028;

impl Intrinsics {
    /// TUM freiburg1 (Kinect) RGB calibration, with its distortion.
    pub const FR1: Intrinsics = Intrinsics {
        width: 640,
        height: 480,
        fx: 517.306408,
        fy: 516.469215,
        cx: 318.643040,
        cy: 255.313989,
        distortion: [0.262383, -0.953104, -0.005358, 0.002628, 1.163314],
        readout_s: CONSUMER_RGBD_READOUT_S,
    };
    /// TUM freiburg2 RGB calibration, with its distortion.
    pub const FR2: Intrinsics = Intrinsics {
        width: 640,
        height: 480,
        fx: 520.908620,
        fy: 521.007327,
        cx: 325.141442,
        cy: 249.701764,
        distortion: [0.231222, -0.784899, -0.003257, -0.000105, 0.917205],
        readout_s: CONSUMER_RGBD_READOUT_S,
    };
    /// TUM freiburg3 (images already undistorted).
    pub const FR3: Intrinsics = Intrinsics {
        width: 640,
        height: 480,
        fx: 535.4,
        fy: 539.2,
        cx: 320.1,
        cy: 247.6,
        distortion: [0.0; 5],
        readout_s: CONSUMER_RGBD_READOUT_S,
    };

    /// The simulator's default: the fr1 focal lengths and principal point of
    /// a perfect (undistorted) lens with a global shutter, since the
    /// renderer is a pinhole that sees one instant.
    pub const fn simulated_fr1() -> Intrinsics {
        Intrinsics {
            distortion: [0.0; 5],
            readout_s: 0.0,
            ..Intrinsics::FR1
        }
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Projects a camera-frame point to pixel coordinates (no distortion);
    /// `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<(f64, f64)> {
        (p.z > 0.0).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// Applies the lens distortion to normalised image coordinates (x, y)
    /// (OpenCV model: k1 k2 p1 p2 k3).
    #[inline]
    pub fn distort_normalised(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Normalised, undistorted coordinates of a (distorted) pixel.
    pub fn undistort_pixel(&self, u: f64, v: f64) -> (f64, f64) {
        let xd = (u - self.cx) / self.fx;
        let yd = (v - self.cy) / self.fy;
        if self.distortion == [0.0; 5] {
            return (xd, yd);
        }
        // Fixed-point iteration (as OpenCV's undistortPoints); converges in a
        // few steps for Kinect-class lenses.
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let (dx, dy) = self.distort_normalised(x, y);
            let (ex, ey) = (dx - xd, dy - yd);
            x -= ex;
            y -= ey;
            if ex * ex + ey * ey < 1e-20 {
                break;
            }
        }
        (x, y)
    }

    /// The distorted pixel of normalised, undistorted coordinates.
    pub fn distort_to_pixel(&self, x: f64, y: f64) -> (f64, f64) {
        let (xd, yd) = self.distort_normalised(x, y);
        (self.fx * xd + self.cx, self.fy * yd + self.cy)
    }

    /// The camera-frame point at depth `z_m` (along the optical axis) seen by
    /// pixel (u, v) (no distortion).
    pub fn back_project(&self, u: f64, v: f64, z_m: f64) -> Vector3<f64> {
        Vector3::new(
            (u - self.cx) / self.fx * z_m,
            (v - self.cy) / self.fy * z_m,
            z_m,
        )
    }
}

/// Where the camera is on the person: on the glasses (issue 2 defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mount {
    /// Height of the optical centre above the floor, metres (glasses of a
    /// 1.75 m person).
    pub height_m: f64,
    /// Downward pitch of the optical axis, radians (15 degrees by default, so
    /// the floor two metres ahead is in view).
    pub pitch_down_rad: f64,
}

impl Default for Mount {
    fn default() -> Self {
        Mount {
            height_m: 1.60,
            pitch_down_rad: 15f64.to_radians(),
        }
    }
}

/// The camera pose in the world for a head at `position` (the optical
/// centre) looking at `yaw_rad` (counter-clockwise from +x) pitched down by
/// `pitch_down_rad` and rolled by `roll_rad` (positive: right ear down).
pub fn world_from_camera(
    position: Vector3<f64>,
    yaw_rad: f64,
    pitch_down_rad: f64,
    roll_rad: f64,
) -> Isometry3<f64> {
    let (sy, cy) = yaw_rad.sin_cos();
    let (sp, cp) = pitch_down_rad.sin_cos();
    let forward = Vector3::new(cy * cp, sy * cp, -sp);
    let right0 = Vector3::new(sy, -cy, 0.0);
    let down0 = forward.cross(&right0);
    // Roll about the optical axis.
    let (sr, cr) = roll_rad.sin_cos();
    let right = right0 * cr + down0 * sr;
    let down = down0 * cr - right0 * sr;
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[right, down, forward]));
    Isometry3::from_parts(
        Translation3::from(position),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_camera_looking_east_has_z_forward_y_down() {
        let pose = world_from_camera(Vector3::new(1.0, 2.0, 1.6), 0.0, 0.0, 0.0);
        let fwd = pose.rotation * Vector3::z();
        let down = pose.rotation * Vector3::y();
        let right = pose.rotation * Vector3::x();
        assert!((fwd - Vector3::x()).norm() < 1e-12);
        assert!((down + Vector3::z()).norm() < 1e-12);
        assert!((right + Vector3::y()).norm() < 1e-12);
    }

    #[test]
    fn pitch_down_tilts_the_axis_toward_the_floor() {
        let pose = world_from_camera(
            Vector3::zeros(),
            90f64.to_radians(),
            15f64.to_radians(),
            0.0,
        );
        let fwd = pose.rotation * Vector3::z();
        assert!((fwd.z + 15f64.to_radians().sin()).abs() < 1e-12);
        assert!(fwd.y > 0.9 && fwd.x.abs() < 1e-12);
    }

    #[test]
    fn undistortion_inverts_distortion_for_fr1() {
        let k = Intrinsics::FR1;
        for (u, v) in [(10.0, 10.0), (320.0, 240.0), (630.0, 470.0), (100.0, 400.0)] {
            let (x, y) = k.undistort_pixel(u, v);
            let (u2, v2) = k.distort_to_pixel(x, y);
            assert!(
                (u - u2).abs() < 1e-6 && (v - v2).abs() < 1e-6,
                "({u}, {v}) -> ({u2}, {v2})"
            );
        }
    }

    #[test]
    fn project_inverts_back_project() {
        let k = Intrinsics::simulated_fr1();
        let p = k.back_project(100.0, 400.0, 2.5);
        let (u, v) = k.project(&p).expect("in front");
        assert!((u - 100.0).abs() < 1e-9 && (v - 400.0).abs() < 1e-9);
    }
}

/// The `camera.json` written beside a recording (and read by the odometry):
/// intrinsics, depth scale and rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraInfo {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length in x, pixels.
    pub fx: f64,
    /// Focal length in y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// OpenCV distortion k1 k2 p1 p2 k3.
    pub distortion: [f64; 5],
    /// Depth PNG value per metre.
    pub depth_scale: f64,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Rolling-shutter readout, s (0 or absent: a global shutter).
    #[serde(default)]
    pub readout_s: f64,
}

impl CameraInfo {
    /// The info of a camera with these intrinsics (TUM depth scale 5000).
    pub fn new(k: &Intrinsics, rate_hz: f64) -> CameraInfo {
        CameraInfo {
            width: k.width,
            height: k.height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            distortion: k.distortion,
            depth_scale: 5000.0,
            rate_hz,
            readout_s: k.readout_s,
        }
    }

    /// The intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            distortion: self.distortion,
            readout_s: self.readout_s,
        }
    }

    /// The same in the ROS / OpenCV `camera_info` YAML layout.
    pub fn to_yaml(&self) -> String {
        let d = self.distortion;
        format!(
            "image_width: {}\nimage_height: {}\ncamera_name: wayfinder-sim\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{}, 0.0, {}, 0.0, {}, {}, 0.0, 0.0, 1.0]\n\
             distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [{}, {}, {}, {}, {}]\n\
             depth_scale: {}\nrate_hz: {}\n",
            self.width,
            self.height,
            self.fx,
            self.cx,
            self.fy,
            self.cy,
            d[0],
            d[1],
            d[2],
            d[3],
            d[4],
            self.depth_scale,
            self.rate_hz
        )
    }
}
