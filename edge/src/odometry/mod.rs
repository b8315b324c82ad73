//! Visual odometry, FOVIS-style (Huang et al., ISRR 2011; the paper's
//! Section 3.2): the camera's 6-DOF pose at frame rate from RGB-D frames.
//!
//! Per frame: grey conversion, Gaussian pyramid, FAST corners per level with
//! an adaptive threshold and 80 x 80 buckets ([`features`]); the initial
//! rotation from the SSD of 1/8-scale images ([`initial_rotation`]), seeded
//! by a constant-velocity prediction or the gyroscope; mutual-best SAD
//! matching of 80-byte patch descriptors inside a search window around each
//! predicted position; the maximal clique of the rigidity-consistency graph
//! ([`clique`]); Horn's absolute orientation on the clique; Gauss-Newton
//! refinement of the bidirectional reprojection error, outlier removal,
//! refinement again ([`mod@refine`]). Motion is estimated against a key frame,
//! which is replaced when fewer than `keyframe_inliers` inliers remain.
//!
//! Frames: camera x right, y down, z forward; the output is
//! `world_from_camera`, starting at the pose given to [`VisualOdometry::reset`].
//! Tracking health ([`Health`]) is part of every output: a lost frame says
//! [`TrackingState::Lost`], and its pose is the last one carried on by the
//! gyroscope (when there is one), never a silent identity motion.
//!
//! After warm-up, [`VisualOdometry::step`] does not allocate.

pub mod clique;
pub mod features;
pub mod initial_rotation;
pub mod photometric;
pub mod refine;
pub mod subpixel;

use std::time::Instant;

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use serde::Serialize;

use crate::absolute_orientation::HornAccumulator;
use crate::camera::Intrinsics;
use crate::vision::descriptor::sad;
use clique::CliqueFinder;
use features::{FEATURE_LEVELS, FeatureConfig, FeatureDetector, FrameFeatures, PYRAMID_LEVELS};
use initial_rotation::RotationTemplate;
use refine::{Correspondence, Pinhole, refine, reprojection_errors};

/// Odometry settings (FOVIS defaults unless noted).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryConfig {
    /// Feature extraction.
    pub features: FeatureConfig,
    /// Search radius around a predicted position, level-0 pixels.
    pub search_radius_px: f64,
    /// Largest SAD of an accepted match (80 bytes: 20 grey levels each).
    pub max_sad: u32,
    /// Rigidity tolerance of the consistency graph, metres (FOVIS 0.1).
    pub clique_threshold_m: f64,
    /// Largest reprojection error of an inlier, pixels (FOVIS 1.5).
    pub inlier_max_reprojection_px: f64,
    /// Fewest inliers for an estimate (FOVIS 10).
    pub min_inliers: usize,
    /// Inliers at and above which tracking is `Ok` (below: `Degraded`).
    pub ok_inliers: usize,
    /// Replace the key frame below this many inliers (FOVIS 150).
    pub keyframe_inliers: usize,
    /// Most matches passed to the clique search (strongest first).
    pub max_matches: usize,
    /// Refine matched positions to sub-pixel accuracy (FOVIS does).
    pub subpixel: bool,
    /// Refine the motion photometrically after the feature estimate (off:
    /// better on fr1/rpy, worse on simulated walks, +1.2 ms; README).
    pub photometric: bool,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        OdometryConfig {
            features: FeatureConfig::default(),
            search_radius_px: 20.0,
            max_sad: 80 * 20,
            clique_threshold_m: 0.1,
            inlier_max_reprojection_px: 1.5,
            min_inliers: 10,
            ok_inliers: 30,
            keyframe_inliers: 150,
            max_matches: 600,
            subpixel: true,
            photometric: false,
        }
    }
}

/// How sure the odometry is of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackingState {
    /// Enough well-fitting inliers.
    Ok,
    /// An estimate, but on few inliers or a poor fit.
    Degraded,
    /// No estimate: the pose was not updated.
    Lost,
}

/// Tracking health of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Health {
    /// The verdict.
    pub state: TrackingState,
    /// Features with depth in this frame.
    pub features: usize,
    /// Mutual-best matches to the key frame.
    pub matches: usize,
    /// Inliers of the final estimate.
    pub inliers: usize,
    /// Mean bidirectional reprojection error of the inliers, pixels.
    pub reprojection_px: f64,
    /// Whether this frame became the new key frame.
    pub new_keyframe: bool,
}

/// Time spent per stage on one frame, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageTimes {
    /// Grey conversion and pyramid.
    pub pyramid_ms: f64,
    /// FAST, bucketing, depth, descriptors.
    pub features_ms: f64,
    /// Initial rotation.
    pub rotation_ms: f64,
    /// Descriptor matching.
    pub matching_ms: f64,
    /// Consistency graph and clique.
    pub clique_ms: f64,
    /// Horn, refinement, outlier removal.
    pub refine_ms: f64,
    /// Everything.
    pub total_ms: f64,
}

/// One frame's result.
#[derive(Debug, Clone, Copy)]
pub struct OdometryOutput {
    /// Camera pose in the world.
    pub world_from_camera: Isometry3<f64>,
    /// Tracking health.
    pub health: Health,
    /// Stage timings.
    pub times: StageTimes,
}

/// The visual odometry; build once per camera, step every frame.
pub struct VisualOdometry {
    config: OdometryConfig,
    intrinsics: Intrinsics,
    cam: Pinhole,
    detector: FeatureDetector,
    reference: FrameFeatures,
    current: FrameFeatures,
    has_reference: bool,
    template: RotationTemplate,
    world_from_reference: Isometry3<f64>,
    world_from_camera: Isometry3<f64>,
    /// The previous frame relative to the key frame (`prev_from_ref`).
    prev_from_ref: Isometry3<f64>,
    /// Last inter-frame motion (`cur_from_prev`), the constant-velocity prior.
    velocity: Isometry3<f64>,
    // Scratch, reused every frame.
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    grid_cols: usize,
    best_for_cur: Vec<(u32, u32)>,
    matches: Vec<(u32, u32, u32)>,
    corr: Vec<Correspondence>,
    clique: Vec<usize>,
    inliers: Vec<usize>,
    clique_finder: CliqueFinder,
    photometric: photometric::PhotometricTemplate,
    /// Time of the previous frame, s.
    prev_t_s: f64,
}

/// Largest plausible head motion between two frames at 30 Hz: 0.3 m (9 m/s)
/// and 0.6 rad (over 1000 deg/s); beyond, the fit is wrong.
const MAX_STEP_M: f64 = 0.3;
const MAX_STEP_RAD: f64 = 0.6;

/// Fraction of the last velocity's translation kept per lost frame when
/// dead-reckoning on the gyroscope.
const LOST_VELOCITY_DECAY: f64 = 0.7;

/// Pyramid level of the photometric refinement.
const PHOTOMETRIC_LEVEL: usize = 2;

/// Side of the matching grid's cells, level-0 pixels.
const GRID_CELL_PX: usize = 16;

impl VisualOdometry {
    /// An odometry for a camera with these intrinsics (with distortion: all
    /// geometry is done on undistorted coordinates).
    pub fn new(config: OdometryConfig, intrinsics: Intrinsics) -> VisualOdometry {
        let (w, h) = (intrinsics.width as usize, intrinsics.height as usize);
        let s = (1usize << (PYRAMID_LEVELS - 1)) as f64;
        let top = PYRAMID_LEVELS - 1;
        let grid_cols = w.div_ceil(GRID_CELL_PX);
        let grid_rows = h.div_ceil(GRID_CELL_PX);
        VisualOdometry {
            config,
            intrinsics,
            cam: Pinhole {
                f: (intrinsics.fx, intrinsics.fy),
                c: (intrinsics.cx, intrinsics.cy),
            },
            detector: FeatureDetector::new(config.features, intrinsics),
            reference: FrameFeatures::new(w, h),
            current: FrameFeatures::new(w, h),
            has_reference: false,
            template: RotationTemplate::new(
                w >> top,
                h >> top,
                (intrinsics.fx / s, intrinsics.fy / s),
                (intrinsics.cx / s, intrinsics.cy / s),
            ),
            world_from_reference: Isometry3::identity(),
            world_from_camera: Isometry3::identity(),
            prev_from_ref: Isometry3::identity(),
            velocity: Isometry3::identity(),
            cell_start: vec![0; grid_cols * grid_rows * FEATURE_LEVELS + 1],
            cell_items: Vec::with_capacity(4096),
            grid_cols,
            best_for_cur: Vec::with_capacity(4096),
            matches: Vec::with_capacity(4096),
            corr: Vec::with_capacity(4096),
            clique: Vec::with_capacity(4096),
            inliers: Vec::with_capacity(4096),
            clique_finder: CliqueFinder::with_capacity(config.max_matches),
            photometric: photometric::PhotometricTemplate::new(
                intrinsics,
                PHOTOMETRIC_LEVEL,
                w * h,
            ),
            prev_t_s: f64::NAN,
        }
    }

    /// Forgets the key frame and starts again at `world_from_camera`.
    pub fn reset(&mut self, world_from_camera: Isometry3<f64>) {
        self.has_reference = false;
        self.world_from_camera = world_from_camera;
        self.world_from_reference = world_from_camera;
        self.prev_from_ref = Isometry3::identity();
        self.velocity = Isometry3::identity();
        self.prev_t_s = f64::NAN;
    }

    /// Turns the estimate, key frame included, by `yaw_rad` (counter-
    /// clockwise) about the vertical through the camera: a heading
    /// correction from outside the odometry (the building's axes,
    /// [`crate::building_axes`]) that moves the camera nowhere and that
    /// the next frames keep.
    pub fn turn_heading(&mut self, yaw_rad: f64) {
        let at = self.world_from_camera.translation.vector;
        self.correct(
            &(Translation3::from(at)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad)
                * Translation3::from(-at)),
        );
    }

    /// Moves the estimate, key frame included, by `correction` (building
    /// frame: the corrected pose is `correction * pose`): a correction from
    /// outside the odometry (the floor, the building's axes) that the next
    /// frames keep.
    pub fn correct(&mut self, correction: &Isometry3<f64>) {
        self.world_from_camera = correction * self.world_from_camera;
        self.world_from_reference = correction * self.world_from_reference;
    }

    /// The current pose estimate.
    pub fn pose(&self) -> Isometry3<f64> {
        self.world_from_camera
    }

    /// Processes one RGB-D frame taken at `t_s` seconds (8-bit RGB, depth
    /// in units of `1 / depth_scale` m, 0 = none). `gyro_cur_from_prev` is
    /// the rotation since the previous frame from a gyroscope, if there is
    /// one.
    pub fn step(
        &mut self,
        t_s: f64,
        rgb: &[u8],
        depth: &[u16],
        depth_scale: f64,
        gyro_cur_from_prev: Option<Rotation3<f64>>,
    ) -> OdometryOutput {
        let t0 = Instant::now();
        let mut times = StageTimes::default();
        self.detector.pyramid_into(rgb, &mut self.current);
        let t1 = Instant::now();
        times.pyramid_ms = ms(t0, t1);
        self.detector
            .features_into(depth, depth_scale, &mut self.current);
        let t2 = Instant::now();
        times.features_ms = ms(t1, t2);
        let features = self.current.features.len();

        if !self.has_reference {
            self.template
                .set_reference(&self.current.pyramid.levels[PYRAMID_LEVELS - 1]);
            // The first key frame's motion is unknown.
            self.make_current_the_reference(depth, depth_scale, &Vector3::zeros());
            times.total_ms = ms(t0, Instant::now());
            let state = if features >= self.config.min_inliers {
                TrackingState::Ok
            } else {
                TrackingState::Lost
            };
            self.has_reference = state != TrackingState::Lost;
            let health = Health {
                state,
                features,
                matches: 0,
                inliers: features,
                reprojection_px: 0.0,
                new_keyframe: true,
            };
            self.prev_t_s = t_s;
            return OdometryOutput {
                world_from_camera: self.world_from_camera,
                health,
                times,
            };
        }

        // Prediction: constant velocity, rotation from the gyroscope if any,
        // then the rotation refined on the small images.
        let mut velocity = self.velocity;
        if let Some(r) = gyro_cur_from_prev {
            velocity.rotation = UnitQuaternion::from_rotation_matrix(&r);
        }
        // The small-image rotation is estimated against the previous frame
        // (as FOVIS does): against an older key frame, translation parallax
        // would be read as rotation.
        // With a gyroscope the rotation is known to a fraction of a degree
        // per frame; the image estimate is only used without one (at fast
        // head turns it can settle in a wrong minimum, measured).
        let top = &self.current.pyramid.levels[PYRAMID_LEVELS - 1];
        if gyro_cur_from_prev.is_none()
            && let Some((r, _)) =
                self.template
                    .estimate(top, velocity.rotation.to_rotation_matrix(), 8)
        {
            velocity.rotation = UnitQuaternion::from_rotation_matrix(&r);
        }
        self.template.set_reference(top);
        let predicted = velocity * self.prev_from_ref;
        let t3 = Instant::now();
        times.rotation_ms = ms(t2, t3);

        let dt = t_s - self.prev_t_s;
        let cur_omega = body_angular_velocity(&velocity, dt);
        self.match_features(&predicted, &cur_omega);
        let t4 = Instant::now();
        times.matching_ms = ms(t3, t4);
        let matches = self.matches.len();

        // Rolling shutter: the current frame's rays are turned to its
        // middle row's instant on the prediction's angular velocity (the key
        // frame's were when it became one), before the rigidity test: a turn
        // shears distances between rows too.
        let k = self.intrinsics;
        let rolling = k.readout_s > 0.0;
        self.corr.clear();
        for &(i, j, _) in &self.matches {
            let (a, b) = (
                &self.reference.features[i as usize],
                &self.current.features[j as usize],
            );
            let (cur_point, cur_px) = if rolling {
                let p = to_middle_row(
                    &b.point,
                    b.y as f64,
                    k.height as f64,
                    k.readout_s,
                    &cur_omega,
                );
                (p, self.cam.project(&p))
            } else {
                (b.point, Vector2::new(b.rect[0], b.rect[1]))
            };
            self.corr.push(Correspondence {
                ref_point: a.point,
                cur_point,
                ref_px: Vector2::new(a.rect[0], a.rect[1]),
                cur_px,
            });
        }
        self.clique_finder.find_pairs(
            self.corr.iter().map(|c| (&c.ref_point, &c.cur_point)),
            self.config.clique_threshold_m,
            &mut self.clique,
        );
        if self.config.subpixel {
            self.refine_clique_positions(&cur_omega);
        }
        let t5 = Instant::now();
        times.clique_ms = ms(t4, t5);

        let mut estimate = self.estimate_motion();
        if self.config.photometric
            && let Some((m, _)) = estimate.as_mut()
        {
            self.photometric
                .refine(&self.current.pyramid.levels[PHOTOMETRIC_LEVEL], m, 6);
        }
        let t6 = Instant::now();
        times.refine_ms = ms(t5, t6);

        let health = match estimate {
            Some((cur_from_ref, reprojection_px)) => {
                let inliers = self.inliers.len();
                self.world_from_camera = self.world_from_reference * cur_from_ref.inverse();
                self.velocity = cur_from_ref * self.prev_from_ref.inverse();
                let state = if inliers >= self.config.ok_inliers && reprojection_px <= 1.0 {
                    TrackingState::Ok
                } else {
                    TrackingState::Degraded
                };
                let new_keyframe = inliers < self.config.keyframe_inliers;
                if new_keyframe {
                    let omega = body_angular_velocity(&self.velocity, dt);
                    self.make_current_the_reference(depth, depth_scale, &omega);
                } else {
                    self.prev_from_ref = cur_from_ref;
                }
                Health {
                    state,
                    features,
                    matches,
                    inliers,
                    reprojection_px,
                    new_keyframe,
                }
            }
            None => {
                // Lost: say so, and track on from here. With a gyroscope the
                // pose is carried on by dead reckoning (gyro rotation, the
                // last velocity's translation, fading); without one it stays.
                match gyro_cur_from_prev {
                    Some(_) => {
                        velocity.translation.vector *= LOST_VELOCITY_DECAY;
                        self.velocity = velocity;
                        self.world_from_camera *= velocity.inverse();
                        self.prev_from_ref = velocity * self.prev_from_ref;
                    }
                    None => self.velocity = Isometry3::identity(),
                }
                // A frame that sees almost nothing (covered lens, blur, a
                // blank wall) is no key frame: keep the last one, so the next
                // good frame matches against it.
                let new_keyframe = features >= 2 * self.config.min_inliers;
                if new_keyframe {
                    self.make_current_the_reference(depth, depth_scale, &cur_omega);
                }
                Health {
                    state: TrackingState::Lost,
                    features,
                    matches,
                    inliers: self.inliers.len(),
                    reprojection_px: f64::NAN,
                    new_keyframe,
                }
            }
        };
        times.total_ms = ms(t0, Instant::now());
        self.prev_t_s = t_s;
        OdometryOutput {
            world_from_camera: self.world_from_camera,
            health,
            times,
        }
    }

    /// The current frame becomes the key frame; `omega` is its angular
    /// velocity (camera frame, rad/s), by which its features' rays are
    /// turned to the middle row's instant once, here, for the key frame's
    /// whole life (their image positions `x`, `y` stay as detected).
    fn make_current_the_reference(
        &mut self,
        depth: &[u16],
        depth_scale: f64,
        omega: &Vector3<f64>,
    ) {
        std::mem::swap(&mut self.reference, &mut self.current);
        let k = self.intrinsics;
        if k.readout_s > 0.0 && *omega != Vector3::zeros() {
            let h = k.height as f64;
            for f in &mut self.reference.features {
                f.point = to_middle_row(&f.point, f.y as f64, h, k.readout_s, omega);
                f.rect = [
                    k.fx * f.point.x / f.point.z + k.cx,
                    k.fy * f.point.y / f.point.z + k.cy,
                ];
            }
        }
        if self.config.photometric {
            let w0 = self.intrinsics.width as usize;
            let s = 1usize << PHOTOMETRIC_LEVEL;
            let scale = depth_scale as f32;
            self.photometric
                .set_reference(&self.reference.pyramid.levels[PHOTOMETRIC_LEVEL], |x, y| {
                    depth[y * s * w0 + x * s] as f32 / scale
                });
        }
        self.world_from_reference = self.world_from_camera;
        self.prev_from_ref = Isometry3::identity();
    }

    /// Mutual-best SAD matches of reference features to current features of
    /// the same level near their predicted positions; fills `self.matches`
    /// with (reference index, current index, SAD), best first, capped.
    fn match_features(&mut self, cur_from_ref: &Isometry3<f64>, cur_omega: &Vector3<f64>) {
        let k = self.intrinsics;
        let hf = k.height as f64;
        let (w, h) = (k.width as usize, k.height as usize);
        let cols = self.grid_cols;
        let rows = h.div_ceil(GRID_CELL_PX);
        let cells = cols * rows;
        // Counting sort of current features into (level, cell).
        let cell_of = |level: usize, x: f32, y: f32| {
            let cx = (x.max(0.0) as usize / GRID_CELL_PX).min(cols - 1);
            let cy = (y.max(0.0) as usize / GRID_CELL_PX).min(rows - 1);
            level * cells + cy * cols + cx
        };
        self.cell_start.fill(0);
        for f in &self.current.features {
            self.cell_start[cell_of(f.level as usize, f.x, f.y) + 1] += 1;
        }
        for i in 1..self.cell_start.len() {
            self.cell_start[i] += self.cell_start[i - 1];
        }
        self.cell_items.clear();
        self.cell_items.resize(self.current.features.len(), 0);
        {
            // Fill using a running cursor per cell (reuse best_for_cur as it).
            self.best_for_cur.clear();
            self.best_for_cur.extend(
                self.cell_start[..self.cell_start.len() - 1]
                    .iter()
                    .map(|&s| (s, 0)),
            );
            for (j, f) in self.current.features.iter().enumerate() {
                let c = cell_of(f.level as usize, f.x, f.y);
                let slot = self.best_for_cur[c].0 as usize;
                self.cell_items[slot] = j as u32;
                self.best_for_cur[c].0 += 1;
            }
        }
        self.best_for_cur.clear();
        self.best_for_cur
            .resize(self.current.features.len(), (u32::MAX, u32::MAX));
        self.matches.clear();
        let r = self.config.search_radius_px;
        let rolling = k.readout_s > 0.0;
        for (i, a) in self.reference.features.iter().enumerate() {
            // Through the rolling shutter if there is one: the key frame's
            // rays are at its middle row's instant already; across the
            // motion, then to the current row the point lands on (one step
            // of the fixed point).
            let mut p = (cur_from_ref * Point3::from(a.point)).coords;
            if p.z <= 0.05 {
                continue;
            }
            if rolling {
                let (_, v_mid) = k.distort_to_pixel(p.x / p.z, p.y / p.z);
                p = to_middle_row(&p, v_mid, hf, -k.readout_s, cur_omega);
                if p.z <= 0.05 {
                    continue;
                }
            }
            let (u, v) = k.distort_to_pixel(p.x / p.z, p.y / p.z);
            if u < -r || v < -r || u > w as f64 + r || v > h as f64 + r {
                continue;
            }
            let level = a.level as usize;
            let c0 = (((u - r).max(0.0) as usize) / GRID_CELL_PX).min(cols - 1);
            let c1 = (((u + r).max(0.0) as usize) / GRID_CELL_PX).min(cols - 1);
            let r0 = (((v - r).max(0.0) as usize) / GRID_CELL_PX).min(rows - 1);
            let r1 = (((v + r).max(0.0) as usize) / GRID_CELL_PX).min(rows - 1);
            let mut best = (u32::MAX, u32::MAX);
            for cy in r0..=r1 {
                for cx in c0..=c1 {
                    let cell = level * cells + cy * cols + cx;
                    for &j in &self.cell_items
                        [self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize]
                    {
                        let b = &self.current.features[j as usize];
                        let (dx, dy) = (b.x as f64 - u, b.y as f64 - v);
                        if dx * dx + dy * dy > r * r {
                            continue;
                        }
                        let s = sad(&a.desc, &b.desc);
                        if s < best.1 {
                            best = (j, s);
                        }
                        if s < self.best_for_cur[j as usize].1 {
                            self.best_for_cur[j as usize] = (i as u32, s);
                        }
                    }
                }
            }
            if best.1 <= self.config.max_sad {
                self.matches.push((i as u32, best.0, best.1));
            }
        }
        // Mutual best only.
        let best_for_cur = &self.best_for_cur;
        self.matches
            .retain(|&(i, j, _)| best_for_cur[j as usize].0 == i);
        if self.matches.len() > self.config.max_matches {
            self.matches.sort_unstable_by_key(|m| (m.2, m.0));
            self.matches.truncate(self.config.max_matches);
        }
    }

    /// Sub-pixel positions of the clique's current features: aligns each
    /// reference patch in the current image at the feature's level and
    /// updates the undistorted pixel used by the refinement.
    /// Sub-pixel positions of the clique's current features (their rays
    /// turned through the rolling shutter by `cur_omega`, if there is one).
    fn refine_clique_positions(&mut self, cur_omega: &Vector3<f64>) {
        let k = self.intrinsics;
        for &c in &self.clique {
            let (i, j, _) = self.matches[c];
            let (a, b) = (
                &self.reference.features[i as usize],
                &self.current.features[j as usize],
            );
            let level = a.level as usize;
            let s = (1usize << level) as f32;
            let (ax, ay) = ((a.x / s).round() as usize, (a.y / s).round() as usize);
            if let Some((x, y)) = subpixel::refine_match(
                &self.reference.pyramid.levels[level],
                ax,
                ay,
                &self.current.pyramid.levels[level],
                b.x / s,
                b.y / s,
            ) {
                let (xn, yn) = k.undistort_pixel((x * s) as f64, (y * s) as f64);
                // Keep the measured depth, on the refined ray.
                let z = b.point.z;
                let p = Vector3::new(xn * z, yn * z, z);
                let corr = &mut self.corr[c];
                if k.readout_s > 0.0 {
                    corr.cur_point =
                        to_middle_row(&p, b.y as f64, k.height as f64, k.readout_s, cur_omega);
                    corr.cur_px = self.cam.project(&corr.cur_point);
                } else {
                    corr.cur_point = p;
                    corr.cur_px = Vector2::new(k.fx * xn + k.cx, k.fy * yn + k.cy);
                }
            }
        }
    }

    /// Horn on the clique, refinement, outlier removal, refinement again.
    /// Returns `cur_from_ref` and the inliers' mean reprojection error.
    fn estimate_motion(&mut self) -> Option<(Isometry3<f64>, f64)> {
        self.inliers.clear();
        if self.clique.len() < self.config.min_inliers {
            return None;
        }
        let mut acc = HornAccumulator::default();
        for &i in &self.clique {
            acc.add(&self.corr[i].ref_point, &self.corr[i].cur_point, 1.0);
        }
        let mut m = acc.solve()?;
        refine(&mut m, &self.corr, &self.clique, &self.cam, 6)?;
        let limit = self.config.inlier_max_reprojection_px;
        for &i in &self.clique {
            let (f, b) = reprojection_errors(&m, &self.corr[i], &self.cam);
            if f < limit && b < limit {
                self.inliers.push(i);
            }
        }
        if self.inliers.len() < self.config.min_inliers {
            return None;
        }
        refine(&mut m, &self.corr, &self.inliers, &self.cam, 6)?;
        let mut sum = 0.0;
        for &i in &self.inliers {
            let (f, b) = reprojection_errors(&m, &self.corr[i], &self.cam);
            sum += 0.5 * (f + b);
        }
        let mean = sum / self.inliers.len() as f64;
        // A motion no person's head makes in one frame is an outlier fit.
        let step = m * self.prev_from_ref.inverse();
        if step.translation.vector.norm() > MAX_STEP_M
            || step.rotation.angle() > MAX_STEP_RAD
            || !mean.is_finite()
        {
            return None;
        }
        Some((m, mean))
    }
}

/// When a rolling shutter with readout `readout_s` exposes image row `row`
/// (of `height`, raw pixels), s after the middle row (whose instant is the
/// frame's time): `(row - height/2) / height * readout_s`.
#[inline]
pub fn row_exposure_s(row: f64, height: f64, readout_s: f64) -> f64 {
    (row - 0.5 * height) / height * readout_s
}

/// A point seen on image row `row` (of `height`, raw pixels) of a rolling
/// shutter with readout `readout_s`, in the camera frame of the middle row's
/// instant: the row is exposed `tau` ([`row_exposure_s`]) after the middle
/// one, when the camera has turned by `exp(omega tau)`
/// (`omega` its angular velocity in its own frame, rad/s), so the point lies
/// at `exp(omega tau) p` in the middle row's camera. Translation during the
/// readout is neglected (at 1 m/s, 14 ms: 1.4 cm, against rotation's
/// 1.3 degrees at 90 deg/s).
pub fn to_middle_row(
    p: &Vector3<f64>,
    row: f64,
    height: f64,
    readout_s: f64,
    omega: &Vector3<f64>,
) -> Vector3<f64> {
    Rotation3::new(omega * row_exposure_s(row, height, readout_s)) * p
}

/// The camera's angular velocity (its own frame, rad/s) over a motion
/// `cur_from_prev` of `dt_s` seconds: the camera turned by the inverse of
/// the rotation that maps the previous frame's points into the current
/// one. Zero when no time passed.
fn body_angular_velocity(cur_from_prev: &Isometry3<f64>, dt_s: f64) -> Vector3<f64> {
    if dt_s > 0.0 && dt_s.is_finite() {
        -cur_from_prev.rotation.scaled_axis() / dt_s
    } else {
        Vector3::zeros()
    }
}

fn ms(a: Instant, b: Instant) -> f64 {
    (b - a).as_secs_f64() * 1e3
}

/// Rotation of the camera between two times from gyroscope samples (rad/s,
/// camera frame, each the rate over the interval that ends at its time):
/// `cur_from_prev`, integrating the rates over `(t0, t1]`.
///
/// The newest sample usually predates the frame (an IMU sample arrives every
/// 5 ms at 200 Hz; the frame's time falls anywhere in between), so the last
/// rate is held up to `t1`: stopping at the last sample would under-read
/// every turn by up to a sixth of the frame interval (measured in the closed
/// loop: gyro 0.75-0.8x the true rotation per frame). The hold is a guess,
/// and the next call takes it back: the orientation at `t0` is read the way
/// the call that ended at `t0` read it (its newest rate held from that
/// sample to `t0`), and the rotation runs from there on the samples that
/// have come since. So a guess is never counted for good: where the rate
/// changes within a hold (the head starts or stops a turn), holding and
/// then going on from `t0` left up to 1.3 degrees per frame uncorrected
/// (measured on the office's Open-plan office -> Elevator, seed 1: the
/// heading drifted 8 degrees a second on frames the odometry lost, 22
/// degrees in all, and the system said Arrived 3.2 m from the goal).
pub fn integrate_gyro(samples: &[(f64, Vector3<f64>)], t0: f64, t1: f64) -> Option<Rotation3<f64>> {
    let start = samples.partition_point(|s| s.0 <= t0);
    // Integrated from the newest sample at or before t0 (or from t0 if
    // there is none): its rate held to t0 is what the last call read.
    let (mut t, held_at_t0) = match start.checked_sub(1).map(|i| samples[i]) {
        Some((ta, rate)) if t0 - ta <= MAX_GYRO_HOLD_S => (ta, Rotation3::new(rate * (t0 - ta))),
        _ => (t0, Rotation3::identity()),
    };
    let mut prev_from_cur = Rotation3::identity();
    // The newest sample read: (time, rate); before the interval if none in it.
    let mut newest = start.checked_sub(1).map(|i| samples[i]);
    // Only samples up to t1: the orientation at t1 must be read the same
    // way by this call and by the next one (which takes its hold back).
    for s in samples[start..].iter().take_while(|s| s.0 <= t1) {
        if s.0 > t {
            // Body rates: orientation grows by exp(w dt).
            prev_from_cur *= Rotation3::new(s.1 * (s.0 - t));
            t = s.0;
        }
        newest = Some(*s);
    }
    let (newest_t, rate) = newest?;
    if t < t1 {
        // A gyroscope that went quiet is no rotation prior.
        if t1 - newest_t > MAX_GYRO_HOLD_S {
            return None;
        }
        prev_from_cur *= Rotation3::new(rate * (t1 - t));
    }
    Some((held_at_t0.inverse() * prev_from_cur).inverse())
}

/// How long the newest gyroscope rate may be held to the frame's time, s
/// (a few samples at 200 Hz; beyond it the gyroscope is taken as silent).
pub const MAX_GYRO_HOLD_S: f64 = 0.02;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::recording::walk_poses;
    use crate::sim::render::{RenderSettings, Renderer, RgbdFrame};
    use crate::sim::scene::LevelScene;

    /// The sample office's ground floor and camera poses along a scripted
    /// walk through it.
    fn office_walk() -> (LevelScene, Vec<Isometry3<f64>>) {
        let building = wayfinder_api::samples::load("office")
            .expect("sample")
            .expect("valid");
        let level = LevelScene::new(&building.levels[0]);
        let poses = walk_poses(&building, &level, 1800).expect("poses");
        (level, poses)
    }

    /// Frame `i` of a noisy walk (seed 2) at `pose`.
    fn render(renderer: &mut Renderer, pose: &Isometry3<f64>, i: usize, frame: &mut RgbdFrame) {
        let settings = RenderSettings {
            seed: 2,
            frame: i as u64,
            noisy: true,
        };
        renderer.render_into(pose, &settings, frame);
    }

    #[test]
    fn the_rolling_shutter_model_recovers_a_fast_head_turn() {
        // A rendered office view, then the same place turned at 150 deg/s
        // about the camera's y axis (and a little about x), seen through a
        // 28 ms rolling shutter; the gyroscope gives the rotation. With the
        // shutter modelled the motion comes out much closer to the truth.
        let (level, poses) = office_walk();
        let rolling = Intrinsics {
            readout_s: 0.028,
            ..Intrinsics::simulated_fr1()
        };
        let mut renderer = Renderer::new(&level, rolling);
        let mut shutter = crate::sim::rolling_shutter::RollingShutter::new(rolling);
        let dt = 1.0 / 30.0;
        let omega = Vector3::new(0.4, 150f64.to_radians(), 0.0);
        let a = poses[40];
        let turn = Rotation3::new(omega * dt);
        let b = Isometry3::from_parts(
            a.translation,
            a.rotation * UnitQuaternion::from_rotation_matrix(&turn),
        );
        let settings = |frame| RenderSettings {
            seed: 4,
            frame,
            noisy: true,
        };
        let mut first = RgbdFrame::new(&rolling);
        renderer.render_into(&a, &settings(0), &mut first);
        let mut second = RgbdFrame::new(&rolling);
        renderer.render_into(&b, &settings(1), &mut second);
        shutter.apply(&mut second, &omega);
        let truth = b.inverse() * a; // cur_from_ref
        // The motion's error (m, deg), or None if tracking was lost.
        let error = |k: Intrinsics| {
            let mut vo = VisualOdometry::new(OdometryConfig::default(), k);
            vo.reset(a);
            vo.step(0.0, &first.rgb, &first.depth, 5000.0, None);
            let out = vo.step(dt, &second.rgb, &second.depth, 5000.0, Some(turn.inverse()));
            (out.health.state != TrackingState::Lost).then(|| {
                let est = out.world_from_camera.inverse() * a;
                (
                    (est.translation.vector - truth.translation.vector).norm(),
                    est.rotation.angle_to(&truth.rotation).to_degrees(),
                )
            })
        };
        let (t_model, r_model) = error(rolling).expect("tracked with the shutter modelled");
        // As a global shutter the sheared rows break the rigidity test:
        // tracking is lost, or the motion is worse.
        if let Some((t_global, r_global)) = error(Intrinsics::simulated_fr1()) {
            assert!(
                t_model < 0.5 * t_global && r_model < 0.5 * r_global,
                "modelled {:.1} mm {r_model:.3} deg; global shutter {:.1} mm {r_global:.3} deg",
                1e3 * t_model,
                1e3 * t_global
            );
        }
        assert!(
            t_model < 0.005 && r_model < 0.1,
            "{t_model} m {r_model} deg"
        );
    }

    #[test]
    fn lost_tracking_is_reported_and_tracking_recovers() {
        let (level, poses) = office_walk();
        let k = Intrinsics::simulated_fr1();
        let mut renderer = Renderer::new(&level, k);
        let mut vo = VisualOdometry::new(OdometryConfig::default(), k);
        let mut frame = RgbdFrame::new(&k);
        let mut states = Vec::new();
        for (i, pose) in poses[..12].iter().enumerate() {
            if i == 6 {
                // A covered lens: black, no depth.
                let blind = RgbdFrame::new(&k);
                states.push(vo.step(i as f64 / 30.0, &blind.rgb, &blind.depth, 5000.0, None));
                continue;
            }
            render(&mut renderer, pose, i, &mut frame);
            states.push(vo.step(i as f64 / 30.0, &frame.rgb, &frame.depth, 5000.0, None));
        }
        assert!(
            states[..6]
                .iter()
                .all(|o| o.health.state == TrackingState::Ok),
            "tracking before"
        );
        let blind = &states[6];
        assert_eq!(
            blind.health.state,
            TrackingState::Lost,
            "a blind frame is lost, not Ok"
        );
        assert!(blind.health.reprojection_px.is_nan());
        // Without a gyroscope the pose is held, and the state says why.
        assert_eq!(blind.world_from_camera, states[5].world_from_camera);
        // The blind frame is no key frame: the next frame tracks against the
        // last good one at once.
        assert!(!blind.health.new_keyframe);
        assert!(
            states[7..]
                .iter()
                .all(|o| o.health.state == TrackingState::Ok),
            "tracking recovers"
        );
    }

    /// A heading turned from outside stays turned: the camera does not
    /// move, and the next frames' poses are the untouched odometry's
    /// turned by the same angle about the camera's position at the turn.
    #[test]
    fn a_turned_heading_is_kept_by_the_next_frames() {
        let (level, poses) = office_walk();
        let k = Intrinsics::simulated_fr1();
        let mut renderer = Renderer::new(&level, k);
        let (mut plain, mut turned) = (
            VisualOdometry::new(OdometryConfig::default(), k),
            VisualOdometry::new(OdometryConfig::default(), k),
        );
        plain.reset(poses[0]);
        turned.reset(poses[0]);
        let mut frame = RgbdFrame::new(&k);
        let yaw = 2f64.to_radians();
        let mut pivot = Isometry3::identity();
        for (i, pose) in poses[..12].iter().enumerate() {
            render(&mut renderer, pose, i, &mut frame);
            let t = i as f64 / 30.0;
            let a = plain.step(t, &frame.rgb, &frame.depth, 5000.0, None);
            let b = turned.step(t, &frame.rgb, &frame.depth, 5000.0, None);
            assert_eq!(a.health.state, TrackingState::Ok);
            assert_eq!(b.health.state, TrackingState::Ok);
            if i == 5 {
                let before = turned.pose();
                turned.turn_heading(yaw);
                let after = turned.pose();
                assert!((after.translation.vector - before.translation.vector).norm() < 1e-12);
                let at = before.translation.vector;
                pivot = Translation3::from(at)
                    * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
                    * Translation3::from(-at);
            }
            if i > 5 {
                let expected = pivot * a.world_from_camera;
                let moved =
                    (b.world_from_camera.translation.vector - expected.translation.vector).norm();
                let turned_off = b.world_from_camera.rotation.angle_to(&expected.rotation);
                assert!(
                    moved < 1e-3 && turned_off < 1e-4,
                    "frame {i}: {moved} m, {turned_off} rad from the turned odometry"
                );
            }
        }
    }

    #[test]
    fn rolling_shutter_rays_are_turned_to_the_middle_rows_instant() {
        // A camera turning at 90 deg/s about its y axis, readout 28 ms, 480
        // rows: a point is seen at its row's instant; moved to the middle
        // row's instant it must be where a global shutter at that instant
        // sees it.
        let k = Intrinsics::FR1;
        let omega = Vector3::new(0.0, 90f64.to_radians(), 0.2);
        let h = k.height as f64;
        let world = [
            Vector3::new(0.4, -0.3, 1.5),
            Vector3::new(-0.6, 0.5, 2.5),
            Vector3::new(0.0, 0.7, 1.0),
        ];
        for x in world {
            // Camera at time t: orientation exp(omega t) (middle row: t = 0),
            // so a world point is seen at exp(-omega t) x. Solve for the row.
            let mut seen = x;
            for _ in 0..20 {
                let row = k.fy * seen.y / seen.z + k.cy;
                let t = (row - 0.5 * h) / h * k.readout_s;
                seen = Rotation3::new(-omega * t) * x;
            }
            let row = k.fy * seen.y / seen.z + k.cy;
            assert!(
                (seen - x).norm() > 1e-3,
                "the test must see a rolling-shutter shift"
            );
            let back = to_middle_row(&seen, row, h, k.readout_s, &omega);
            assert!((back - x).norm() < 1e-9, "{back:?} vs {x:?}");
            // A global shutter (readout 0) leaves points alone.
            assert_eq!(to_middle_row(&seen, row, h, 0.0, &omega), seen);
        }
        // The angular velocity of a motion: the camera turned by the inverse
        // of the rotation that maps old points into the new frame.
        let turned = Isometry3::from_parts(
            nalgebra::Translation3::identity(),
            UnitQuaternion::from_scaled_axis(-omega / 30.0),
        );
        assert!((body_angular_velocity(&turned, 1.0 / 30.0) - omega).norm() < 1e-9);
        assert_eq!(body_angular_velocity(&turned, 0.0), Vector3::zeros());
    }

    #[test]
    fn gyro_integration_covers_the_whole_frame_interval() {
        // 90 deg/s about the camera's y axis, sampled at 200 Hz with the
        // samples 5 ms out of step with the 30 Hz frames, as in the simulator.
        let rate = Vector3::new(0.0, 90f64.to_radians(), 0.0);
        let samples: Vec<(f64, Vector3<f64>)> = (0..200)
            .map(|i| (i as f64 * 0.005 + 0.0025, rate))
            .collect();
        let mut total = 0.0;
        for f in 1..25 {
            let (t0, t1) = ((f - 1) as f64 / 30.0, f as f64 / 30.0);
            let r = integrate_gyro(&samples, t0, t1).expect("samples cover the frames");
            let expected = 90.0 / 30.0;
            assert!(
                (r.angle().to_degrees() - expected).abs() < 1e-9,
                "frame {f}: {} deg, expected {expected}",
                r.angle().to_degrees()
            );
            // cur_from_prev of a turn about +y is a rotation about -y.
            assert!(r.scaled_axis().y < 0.0);
            total += r.angle().to_degrees();
        }
        assert!((total - 24.0 * 3.0).abs() < 1e-6);
        // A turn that starts between a frame's newest sample and the frame
        // (here 2.5 ms before frame 3, at 250 deg/s about y): the hold at
        // that frame misses it, and the next frame takes the miss back, so
        // the frames' rotations add up to the turn.
        let turn_start: f64 = 3.0 / 30.0 - 0.0025;
        let fast = Vector3::new(0.0, 250f64.to_radians(), 0.0);
        let samples: Vec<(f64, Vector3<f64>)> = (0..200)
            .map(|i| i as f64 * 0.005 + 0.0025)
            .map(|t: f64| {
                // The rate over the sample interval ending at t.
                let turning = (t - turn_start.max(t - 0.005)).max(0.0) / 0.005;
                (t, fast * turning)
            })
            .collect();
        // Each frame sees only the samples that have arrived by its time, as
        // on the wearable (with the later ones too, reading the next
        // sample's rate for the tail would hide a hold that is never taken
        // back).
        let mut turned = Rotation3::identity();
        for f in 1..10 {
            let (t0, t1) = ((f - 1) as f64 / 30.0, f as f64 / 30.0);
            let arrived = samples.partition_point(|s| s.0 <= t1);
            let r = integrate_gyro(&samples[..arrived], t0, t1).expect("samples cover the frames");
            turned = r * turned;
        }
        // The true turn by the last frame's newest sample, plus the hold of
        // its rate from there to the frame.
        let last_t = samples
            .iter()
            .rev()
            .find(|s| s.0 <= 9.0 / 30.0)
            .expect("a sample")
            .0;
        let expected = 250.0 * (9.0 / 30.0 - turn_start);
        assert!(last_t > turn_start);
        let got = turned.angle().to_degrees();
        assert!(
            (got - expected).abs() < 1e-6,
            "{got} deg, expected {expected}"
        );
        // A gyroscope that stopped reporting is no prior.
        assert!(integrate_gyro(&samples, 1.5, 1.5 + 1.0 / 30.0).is_none());
        assert!(integrate_gyro(&[], 0.0, 0.1).is_none());
    }
}
