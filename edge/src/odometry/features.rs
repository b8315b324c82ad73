//! Per-frame features of the FOVIS pipeline: grey conversion, pyramid,
//! FAST at every level with an adaptive threshold, bucketing, depth lookup
//! (features without valid depth are dropped), 3D points and descriptors.
//!
//! Coordinates: `x, y` are level-0 pixel positions in the (distorted) image;
//! `rect` is the undistorted pixel position (`fx x_n + cx`, `fy y_n + cy`)
//! where all geometry is done; `point` is the camera-frame 3D point, metres.

use nalgebra::Vector3;

use crate::camera::Intrinsics;
use crate::vision::descriptor::{self, Descriptor};
use crate::vision::fast::{self, Corner};
use crate::vision::image::{Gray, Pyramid, gray_from_rgb_into};

/// Pyramid levels carrying features (FOVIS: 3).
pub const FEATURE_LEVELS: usize = 3;
/// Levels built in all: one more, coarse, for the initial rotation.
pub const PYRAMID_LEVELS: usize = 4;

/// Feature extraction settings (FOVIS defaults where it has one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureConfig {
    /// Image pixels per wanted feature (FOVIS `target_pixels_per_feature`).
    pub pixels_per_feature: usize,
    /// Starting FAST threshold.
    pub fast_threshold: u8,
    /// Bucket side at level 0, pixels (FOVIS 80).
    pub bucket_px: usize,
    /// Features kept per bucket (FOVIS 25).
    pub per_bucket: usize,
    /// Nearest and farthest usable depth, metres.
    pub depth_range_m: (f64, f64),
}

impl Default for FeatureConfig {
    fn default() -> Self {
        FeatureConfig {
            pixels_per_feature: 250,
            fast_threshold: 20,
            bucket_px: 80,
            per_bucket: 25,
            depth_range_m: (0.4, 5.0),
        }
    }
}

/// One feature with depth.
#[derive(Debug, Clone, Copy)]
pub struct Feature {
    /// Pyramid level it was found at.
    pub level: u8,
    /// Level-0 image position, pixels.
    pub x: f32,
    /// Level-0 image position, pixels.
    pub y: f32,
    /// Undistorted level-0 position, pixels.
    pub rect: [f64; 2],
    /// Camera-frame point, metres.
    pub point: Vector3<f64>,
    /// Patch descriptor at its level.
    pub desc: Descriptor,
}

/// A frame's pyramid and features.
#[derive(Debug, Clone)]
pub struct FrameFeatures {
    /// Smoothed grey pyramid.
    pub pyramid: Pyramid,
    /// Features with valid depth, grouped by level (level 0 first).
    pub features: Vec<Feature>,
    /// `features[level_start[l]..level_start[l + 1]]` are at level `l`.
    pub level_start: [usize; FEATURE_LEVELS + 1],
}

impl FrameFeatures {
    /// Empty buffers for images of this size.
    pub fn new(width: usize, height: usize) -> FrameFeatures {
        FrameFeatures {
            pyramid: Pyramid::new(width, height, PYRAMID_LEVELS),
            features: Vec::with_capacity(4096),
            level_start: [0; FEATURE_LEVELS + 1],
        }
    }
}

/// Extracts features; holds the adaptive thresholds and scratch buffers.
#[derive(Debug, Clone)]
pub struct FeatureDetector {
    config: FeatureConfig,
    intrinsics: Intrinsics,
    thresholds: [u8; FEATURE_LEVELS],
    gray: Gray,
    scores: Vec<u16>,
    corners: Vec<Corner>,
    bucket_scratch: Vec<Corner>,
    bucket_counts: Vec<u32>,
    /// Undistorted normalised coordinates of every level-0 pixel (corners
    /// sit on integer pixels), built once: undistortion is iterative.
    undistorted: Vec<[f32; 2]>,
    /// Corners found per level last frame (before bucketing).
    pub last_counts: [usize; FEATURE_LEVELS],
}

impl FeatureDetector {
    /// A detector for images with these intrinsics.
    pub fn new(config: FeatureConfig, intrinsics: Intrinsics) -> FeatureDetector {
        let (w, h) = (intrinsics.width as usize, intrinsics.height as usize);
        FeatureDetector {
            config,
            intrinsics,
            thresholds: [config.fast_threshold; FEATURE_LEVELS],
            gray: Gray::new(w, h),
            scores: Vec::with_capacity(w * h),
            corners: Vec::with_capacity(w * h / 16),
            bucket_scratch: Vec::with_capacity(w * h / 16),
            bucket_counts: Vec::with_capacity(1024),
            undistorted: (0..w * h)
                .map(|i| {
                    let (x, y) = intrinsics.undistort_pixel((i % w) as f64, (i / w) as f64);
                    [x as f32, y as f32]
                })
                .collect(),
            last_counts: [0; FEATURE_LEVELS],
        }
    }

    /// Builds the pyramid of an RGB image (for frames whose features are not
    /// needed, e.g. the initial-rotation target).
    pub fn pyramid_into(&mut self, rgb: &[u8], out: &mut FrameFeatures) {
        gray_from_rgb_into(rgb, &mut self.gray);
        out.pyramid.build(&self.gray);
    }

    /// Extracts the features of an RGB-D frame (`depth` in TUM units,
    /// `depth_scale` per metre) into `out`; call [`Self::pyramid_into`] first.
    pub fn features_into(&mut self, depth: &[u16], depth_scale: f64, out: &mut FrameFeatures) {
        let k = self.intrinsics;
        let w0 = k.width as usize;
        out.features.clear();
        for level in 0..FEATURE_LEVELS {
            out.level_start[level] = out.features.len();
            let img = &out.pyramid.levels[level];
            self.corners.clear();
            let border = descriptor::HALF + 1;
            fast::detect_into(
                img,
                self.thresholds[level],
                border,
                &mut self.scores,
                &mut self.corners,
            );
            let target = img.width * img.height / self.config.pixels_per_feature;
            self.last_counts[level] = self.corners.len();
            self.thresholds[level] =
                fast::adapt_threshold(self.thresholds[level], self.corners.len(), target, 5, 80);
            fast::bucket(
                &mut self.corners,
                &mut self.bucket_scratch,
                &mut self.bucket_counts,
                img.width,
                img.height,
                (self.config.bucket_px >> level).max(8),
                self.config.per_bucket,
            );
            let scale = (1usize << level) as f64;
            for c in &self.corners {
                let (x0, y0) = (c.x as f64 * scale, c.y as f64 * scale);
                let (xi, yi) = (x0 as usize, y0 as usize);
                let d = depth[yi * w0 + xi];
                if d == 0 {
                    continue;
                }
                let z = d as f64 / depth_scale;
                if z < self.config.depth_range_m.0 || z > self.config.depth_range_m.1 {
                    continue;
                }
                let [xn, yn] = self.undistorted[yi * w0 + xi].map(f64::from);
                out.features.push(Feature {
                    level: level as u8,
                    x: x0 as f32,
                    y: y0 as f32,
                    rect: [k.fx * xn + k.cx, k.fy * yn + k.cy],
                    point: Vector3::new(xn * z, yn * z, z),
                    desc: descriptor::describe(img, c.x as usize, c.y as usize),
                });
            }
        }
        out.level_start[FEATURE_LEVELS] = out.features.len();
    }
}
