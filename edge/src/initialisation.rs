//! Initialisation (the paper's Section 3.1): the camera's first pose in the
//! building frame, from one depth frame and the IMU at rest.
//!
//! 1. Roll and pitch prior from the accelerometer's gravity (the user stands
//!    still; at rest the accelerometer reads gravity pointing up).
//! 2. Surface normals of the depth image, from averaged 3D gradients over a
//!    window (what integral-image normals compute, Holzer et al. 2012).
//! 3. Points whose normals are parallel to gravity and lie below the camera.
//! 4. RANSAC plane fit with least-squares refinement: the ground plane
//!    `n . p + d = 0`; `R0` maps its normal to up, `|d|` is the camera height.
//! 5. Yaw from the tilt-compensated magnetometer relative to the building's
//!    north (`north_deg`), then, *added*, snapped to the building's axes
//!    when the walls in view run within [`InitConfig::axis_snap_rad`] of
//!    them (floor plans are drawn with their main walls along x and y;
//!    indoor magnetometer headings are off by degrees). Measured reason: at
//!    the office's Room 101C the magnetometer's heading was 2.0 degrees off,
//!    the odometry kept the error, and 25 m on the estimate was 0.85 m to
//!    the side: the walk mapped doubled walls and never arrived.
//! 6. Position: above the POI where the user says they are.
//!
//! It fails with a reason ([`InitError`]) rather than guessing; the caller
//! retries on the next frame (the user is asked to stand still and look at
//! the floor ahead). The global map's cells start at P = 0.5 (issue 4).
//!
//! Frames: camera x right, y down, z forward; building x east, y north, z
//! up. Output: `world_from_camera`.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};

use crate::angle::wrap_angle;
use crate::building_axes::{WALL_STEP_PX, wall_votes};
use crate::camera::Intrinsics;
use crate::ransac::Xorshift64;
use crate::sim::imu::{GRAVITY_MPS2, north_in_building};

/// Settings of the initialisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitConfig {
    /// Largest deviation of |accel| from g at rest, m/s^2.
    pub max_accel_deviation_mps2: f64,
    /// Normals within this angle of gravity are floor candidates, rad.
    pub normal_tolerance_rad: f64,
    /// Plane inlier distance, m.
    pub inlier_m: f64,
    /// Fewest inliers for a floor.
    pub min_inliers: usize,
    /// RANSAC iterations.
    pub iterations: usize,
    /// Largest angle between the floor normal and gravity, rad.
    pub max_floor_gravity_rad: f64,
    /// Plausible camera heights above the floor, m.
    pub height_range_m: (f64, f64),
    /// Pixel step of the normal grid.
    pub step_px: usize,
    /// Snap the heading to the building's axes (module docs): when the
    /// dominant direction of the walls in view, in the building frame, is
    /// within this angle of an axis, the heading is turned to put it on
    /// the axis. `None`: the magnetometer's heading as is (a building whose
    /// walls do not run along its plan's axes).
    pub axis_snap_rad: Option<f64>,
}

impl Default for InitConfig {
    fn default() -> Self {
        InitConfig {
            max_accel_deviation_mps2: 0.6,
            normal_tolerance_rad: 15f64.to_radians(),
            inlier_m: 0.02,
            min_inliers: 200,
            iterations: 200,
            max_floor_gravity_rad: 6f64.to_radians(),
            height_range_m: (0.8, 2.3),
            step_px: 4,
            axis_snap_rad: Some(5f64.to_radians()),
        }
    }
}

/// Why initialisation did not succeed (each says what to do).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InitError {
    /// No accelerometer samples.
    #[error("no accelerometer readings: the IMU is missing")]
    NoAccelerometer,
    /// No magnetometer samples.
    #[error("no magnetometer readings: cannot find north")]
    NoMagnetometer,
    /// The accelerometer does not read gravity.
    #[error("the accelerometer reads {accel_mps2:.2} m/s^2, not gravity: please stand still")]
    NotAtRest {
        /// Magnitude read, m/s^2.
        accel_mps2: f64,
    },
    /// Too few floor points.
    #[error(
        "no floor visible ({inliers} floor points, need {needed}): please look at the floor ahead"
    )]
    NoFloor {
        /// Plane inliers found.
        inliers: usize,
        /// Inliers needed.
        needed: usize,
    },
    /// The floor found and gravity disagree.
    #[error(
        "the floor found is tilted {angle_deg:.1} degrees from gravity: IMU or depth is inconsistent"
    )]
    FloorDisagreesWithGravity {
        /// Angle between them, degrees.
        angle_deg: f64,
    },
    /// The camera height over the floor is not a person's.
    #[error("the camera is {height_m:.2} m above the floor found, not at head height")]
    ImplausibleHeight {
        /// Height found, m.
        height_m: f64,
    },
}

/// What initialisation looks at.
#[derive(Debug, Clone, Copy)]
pub struct InitInput<'a> {
    /// Depth frame, TUM units.
    pub depth: &'a [u16],
    /// Depth units per metre.
    pub depth_scale: f64,
    /// Mean accelerometer reading at rest, camera frame, m/s^2.
    pub accel_mps2: Option<Vector3<f64>>,
    /// Mean magnetometer reading at rest, camera frame, uT.
    pub mag_ut: Option<Vector3<f64>>,
    /// Bearing of the building's +y axis, degrees clockwise from north.
    pub north_deg: f64,
    /// Where the user says they stand (a POI), building frame, m.
    pub start: Vector2<f64>,
}

/// A successful initialisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Initialisation {
    /// The camera's pose in the building frame.
    pub world_from_camera: Isometry3<f64>,
    /// Camera height above the floor, m.
    pub height_m: f64,
    /// Floor normal in the camera frame (pointing up, toward the camera).
    pub floor_normal_in_camera: Vector3<f64>,
    /// Floor plane inliers.
    pub floor_inliers: usize,
    /// Angle between the floor normal and the accelerometer's up, rad.
    pub floor_gravity_angle_rad: f64,
    /// The turn the axis snap gave the magnetometer's heading, rad
    /// (counter-clockwise), if it did.
    pub axis_snap_rad: Option<f64>,
}

/// Averages 3-vectors (IMU samples).
pub fn mean(samples: &[Vector3<f64>]) -> Option<Vector3<f64>> {
    (!samples.is_empty()).then(|| samples.iter().sum::<Vector3<f64>>() / samples.len() as f64)
}

/// Initialises the camera pose; see the module docs.
pub fn initialise(
    config: &InitConfig,
    k: &Intrinsics,
    input: &InitInput<'_>,
) -> Result<Initialisation, InitError> {
    let accel = input.accel_mps2.ok_or(InitError::NoAccelerometer)?;
    let mag = input.mag_ut.ok_or(InitError::NoMagnetometer)?;
    if (accel.norm() - GRAVITY_MPS2).abs() > config.max_accel_deviation_mps2 {
        return Err(InitError::NotAtRest {
            accel_mps2: accel.norm(),
        });
    }
    let up = accel.normalize();

    // Floor candidates: points below the camera whose normal is along up.
    let candidates = floor_candidates(config, k, input.depth, input.depth_scale, &up);
    let no_floor = |inliers| InitError::NoFloor {
        inliers,
        needed: config.min_inliers,
    };
    let (normal, d, inliers) = fit_plane(config, &candidates, &up).ok_or(no_floor(0))?;
    if inliers < config.min_inliers {
        return Err(no_floor(inliers));
    }
    let angle = normal.dot(&up).clamp(-1.0, 1.0).acos();
    if angle > config.max_floor_gravity_rad {
        return Err(InitError::FloorDisagreesWithGravity {
            angle_deg: angle.to_degrees(),
        });
    }
    let height = d.abs();
    if !(config.height_range_m.0..=config.height_range_m.1).contains(&height) {
        return Err(InitError::ImplausibleHeight { height_m: height });
    }

    // R0: the rotation taking the floor normal to up, with no yaw yet: the
    // level frame's x is the optical axis projected on the floor.
    let forward_h = (Vector3::z() - normal * normal.z)
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::x);
    let left = normal.cross(&forward_h);
    let level_from_camera = Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[
        forward_h.transpose(),
        left.transpose(),
        normal.transpose(),
    ]));
    // Yaw: in the level frame the field points at (north angle - heading).
    let m = level_from_camera * mag;
    let north = north_in_building(input.north_deg);
    let mut yaw = wrap_angle(north.y.atan2(north.x) - m.y.atan2(m.x));
    let snap = config.axis_snap_rad.and_then(|limit| {
        let building_from_camera =
            Rotation3::from_axis_angle(&Vector3::z_axis(), yaw) * level_from_camera;
        let mut normals = GridNormals::new(WALL_STEP_PX, k);
        // Standing still at the start: no shear.
        wall_votes(
            &mut normals,
            input.depth,
            input.depth_scale,
            &building_from_camera,
            &Vector3::zeros(),
        )
        .offset(limit)
        .map(|offset| -offset)
    });
    if let Some(turn) = snap {
        yaw = wrap_angle(yaw + turn);
    }
    let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw) * level_from_camera;
    Ok(Initialisation {
        world_from_camera: Isometry3::from_parts(
            Translation3::new(input.start.x, input.start.y, height),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ),
        height_m: height,
        floor_normal_in_camera: normal,
        floor_inliers: inliers,
        floor_gravity_angle_rad: angle,
        axis_snap_rad: snap,
    })
}

/// Normals of a depth image on a lattice of every `step`-th pixel (the
/// integral-image normal of a (2 step + 1)-pixel neighbourhood: the cross
/// product of the lattice neighbours' differences), with the lattice's rays
/// and points kept between frames, so each lattice point is unprojected
/// once per frame and nothing is allocated after [`GridNormals::new`].
#[derive(Debug, Clone)]
pub struct GridNormals {
    step: usize,
    /// Image width, pixels.
    width: usize,
    /// Image height, pixels.
    height: usize,
    /// The camera's rolling-shutter readout, s (0: a global shutter).
    readout_s: f64,
    cols: usize,
    rows: usize,
    /// Undistorted normalised coordinates of each lattice pixel, row-major.
    rays: Vec<(f64, f64)>,
    /// This frame's point (camera frame, m) of each lattice pixel, if it
    /// has depth.
    points: Vec<Option<Vector3<f64>>>,
}

impl GridNormals {
    /// The lattice of every `step_px`-th pixel of a camera's images.
    pub fn new(step_px: usize, k: &Intrinsics) -> GridNormals {
        let step = step_px.max(1);
        let (w, h) = (k.width as usize, k.height as usize);
        let (cols, rows) = (w.div_ceil(step), h.div_ceil(step));
        let mut rays = Vec::with_capacity(cols * rows);
        for y in (0..h).step_by(step) {
            for x in (0..w).step_by(step) {
                rays.push(k.undistort_pixel(x as f64, y as f64));
            }
        }
        GridNormals {
            step,
            width: w,
            height: h,
            readout_s: k.readout_s,
            cols,
            rows,
            rays,
            points: vec![None; cols * rows],
        }
    }

    /// Calls `each(point, normal)` for the lattice points (camera frame)
    /// away from the image's border whose four lattice neighbours have
    /// depth (units of `1 / depth_scale` m, 0 = none), with the normal
    /// turned toward the camera.
    pub fn for_each(
        &mut self,
        depth: &[u16],
        depth_scale: f64,
        each: impl FnMut(Vector3<f64>, Vector3<f64>),
    ) {
        self.for_each_deskewed(depth, depth_scale, &Vector3::zeros(), each);
    }

    /// [`GridNormals::for_each`] for a camera turning at `omega_in_camera`
    /// (its own frame, rad/s): each point is taken, through a rolling
    /// shutter if the camera has one, into the camera of the middle row's
    /// instant ([`crate::odometry::to_middle_row`]), which is the frame's
    /// pose, before the normals are taken.
    pub fn for_each_deskewed(
        &mut self,
        depth: &[u16],
        depth_scale: f64,
        omega_in_camera: &Vector3<f64>,
        mut each: impl FnMut(Vector3<f64>, Vector3<f64>),
    ) {
        let (s, w, cols) = (self.step, self.width, self.cols);
        let (h, readout) = (self.height as f64, self.readout_s);
        let skewed = readout > 0.0 && *omega_in_camera != Vector3::zeros();
        for (r, (points, rays)) in self
            .points
            .chunks_mut(cols)
            .zip(self.rays.chunks(cols))
            .enumerate()
        {
            // One rotation per lattice row, and none for a global shutter.
            let to_middle = skewed.then(|| {
                let tau = crate::odometry::row_exposure_s((r * s) as f64, h, readout);
                Rotation3::new(omega_in_camera * tau)
            });
            for (c, (point, &(xn, yn))) in points.iter_mut().zip(rays).enumerate() {
                let d = depth[r * s * w + c * s];
                *point = (d != 0).then(|| {
                    let z = d as f64 / depth_scale;
                    let p = Vector3::new(xn * z, yn * z, z);
                    to_middle.map_or(p, |m| m * p)
                });
            }
        }
        let at = |r: usize, c: usize| self.points[r * cols + c];
        for r in 1..self.rows.saturating_sub(1) {
            for c in 1..cols.saturating_sub(1) {
                let (Some(p), Some(l), Some(rt), Some(t), Some(b)) = (
                    at(r, c),
                    at(r, c - 1),
                    at(r, c + 1),
                    at(r - 1, c),
                    at(r + 1, c),
                ) else {
                    continue;
                };
                let Some(n) = (rt - l).cross(&(b - t)).try_normalize(1e-12) else {
                    continue;
                };
                // Orient toward the camera (the camera is at the origin).
                each(p, if n.dot(&p) > 0.0 { -n } else { n });
            }
        }
    }
}

/// Points (camera frame) whose local normal is within the tolerance of
/// `up` and which lie at least 0.5 m below the camera.
fn floor_candidates(
    config: &InitConfig,
    k: &Intrinsics,
    depth: &[u16],
    depth_scale: f64,
    up: &Vector3<f64>,
) -> Vec<Vector3<f64>> {
    let cos_tol = config.normal_tolerance_rad.cos();
    let mut out = Vec::new();
    GridNormals::new(config.step_px, k).for_each(depth, depth_scale, |p, n| {
        if n.dot(up) >= cos_tol && p.dot(up) < -0.5 {
            out.push(p);
        }
    });
    out
}

/// RANSAC plane through `points`, among the planes within
/// `max_floor_gravity_rad` of level (`up`: gravity's up, camera frame), with
/// a least-squares refinement on the inliers: (normal pointing toward the
/// camera, offset d > 0, inliers).
fn fit_plane(
    config: &InitConfig,
    points: &[Vector3<f64>],
    up: &Vector3<f64>,
) -> Option<(Vector3<f64>, f64, usize)> {
    if points.len() < 3 {
        return None;
    }
    // A fixed seed: the same frame gives the same answer.
    let mut rng = Xorshift64::new(0x2545_f491_4f6c_dd1d);
    let mut next = |n: usize| rng.below(n);
    let count = |n: &Vector3<f64>, d: f64| {
        points
            .iter()
            .filter(|p| (n.dot(p) + d).abs() < config.inlier_m)
            .count()
    };
    let cos_gravity = config.max_floor_gravity_rad.cos();
    let mut best: Option<(Vector3<f64>, f64, usize)> = None;
    for _ in 0..config.iterations {
        let (a, b, c) = (
            points[next(points.len())],
            points[next(points.len())],
            points[next(points.len())],
        );
        let Some(n) = (b - a).cross(&(c - a)).try_normalize(1e-9) else {
            continue;
        };
        // Only planes gravity allows: a chair's seat and the floor beside
        // it, or a wall's foot, can outvote a small patch of floor.
        if n.dot(up).abs() < cos_gravity {
            continue;
        }
        let d = -n.dot(&a);
        let inliers = count(&n, d);
        if best.is_none_or(|bst| inliers > bst.2) {
            best = Some((n, d, inliers));
        }
    }
    let (n, d, _) = best?;
    // Least squares: the plane through the inliers' centroid along the
    // covariance's smallest eigenvector.
    let inliers: Vec<&Vector3<f64>> = points
        .iter()
        .filter(|p| (n.dot(p) + d).abs() < config.inlier_m)
        .collect();
    let centroid = inliers.iter().copied().sum::<Vector3<f64>>() / inliers.len() as f64;
    let mut cov = Matrix3::zeros();
    for p in &inliers {
        let q = *p - centroid;
        cov += q * q.transpose();
    }
    let eig = cov.symmetric_eigen();
    let imin = (0..3).min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]))?;
    let mut normal: Vector3<f64> = eig.eigenvectors.column(imin).into_owned();
    let mut offset = -normal.dot(&centroid);
    // The camera (origin) is above the floor: n . 0 + d > 0.
    if offset < 0.0 {
        normal = -normal;
        offset = -offset;
    }
    Some((normal, offset, count(&normal, offset)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::world_from_camera;
    use crate::sim::imu::{ImuParams, ImuSimulator};
    use crate::sim::render::{RenderSettings, Renderer};
    use crate::sim::scene::LevelScene;
    use wayfinder_api::building::Building;

    fn hall() -> (LevelScene, f64) {
        let b = Building::from_json(
            &serde_json::json!({
                "format": "wayfinder-building/1", "name": "Hall", "origin": {"lat": 0.0, "lon": 0.0}, "north_deg": 30.0,
                "levels": [{ "level": 0, "size": [20.0, 12.0], "ceiling": 2.7,
                    "walls": [ {"from": [0.0, 0.0], "to": [20.0, 0.0]}, {"from": [20.0, 0.0], "to": [20.0, 12.0]},
                               {"from": [20.0, 12.0], "to": [0.0, 12.0]}, {"from": [0.0, 12.0], "to": [0.0, 0.0]} ] }],
                "pois": [ {"name": "Start", "kind": "entrance", "level": 0, "at": [5.0, 6.0]} ]
            })
            .to_string(),
        )
        .expect("valid");
        (LevelScene::new(&b.levels[0]), b.north_deg)
    }

    /// Depth and mean IMU readings of a person standing still at `pose`.
    fn observe(
        level: &LevelScene,
        north_deg: f64,
        pose: &Isometry3<f64>,
    ) -> (Vec<u16>, Vector3<f64>, Vector3<f64>) {
        let k = Intrinsics::simulated_fr1();
        let settings = RenderSettings {
            seed: 4,
            frame: 0,
            noisy: true,
        };
        let frame = Renderer::render_once(level, k, pose, &settings);
        let mut imu = ImuSimulator::new(
            ImuParams {
                mag_disturbance_ut: 0.0,
                ..ImuParams::default()
            },
            north_deg,
            9,
        );
        let (mut acc, mut mag) = (Vec::new(), Vec::new());
        for i in 0..200 {
            if let Some(s) = imu.push_pose(i as f64 * 0.005, *pose) {
                acc.push(s.accel_mps2);
                mag.push(s.mag_ut);
            }
        }
        (
            frame.depth,
            mean(&acc).expect("samples"),
            mean(&mag).expect("samples"),
        )
    }

    fn input(
        depth: &[u16],
        accel: Option<Vector3<f64>>,
        mag: Option<Vector3<f64>>,
        north_deg: f64,
    ) -> InitInput<'_> {
        InitInput {
            depth,
            depth_scale: 5000.0,
            accel_mps2: accel,
            mag_ut: mag,
            north_deg,
            start: Vector2::new(5.0, 6.0),
        }
    }

    #[test]
    fn recovers_height_tilt_heading_and_position_of_a_standing_user() {
        let (level, north) = hall();
        let truth = world_from_camera(
            Vector3::new(5.0, 6.0, 1.6),
            35f64.to_radians(),
            15f64.to_radians(),
            2f64.to_radians(),
        );
        let (depth, acc, mag) = observe(&level, north, &truth);
        let init = initialise(
            &InitConfig::default(),
            &Intrinsics::simulated_fr1(),
            &input(&depth, Some(acc), Some(mag), north),
        )
        .expect("initialises");
        assert!(
            (init.height_m - 1.6).abs() < 0.02,
            "height {}",
            init.height_m
        );
        let fwd_truth = truth.rotation * Vector3::z();
        let fwd = init.world_from_camera.rotation * Vector3::z();
        assert!(
            (fwd.z - fwd_truth.z).abs() < 0.01,
            "pitch {} vs {}",
            fwd.z,
            fwd_truth.z
        );
        let yaw_err = heading_error_deg(&init, &truth);
        assert!(yaw_err.abs() < 3.0, "heading error {yaw_err} deg");
        assert!(init.world_from_camera.rotation.angle_to(&truth.rotation) < 3f64.to_radians());
        assert_eq!(
            init.world_from_camera.translation.vector.xy(),
            Vector2::new(5.0, 6.0)
        );
    }

    #[test]
    fn fails_clearly_without_floor_imu_or_rest() {
        let (level, north) = hall();
        let k = Intrinsics::simulated_fr1();
        let cfg = InitConfig::default();
        // Looking up at a wall 1 m away: no floor in view.
        let wall = world_from_camera(Vector3::new(18.9, 6.0, 1.6), 0.0, -10f64.to_radians(), 0.0);
        let (depth, acc, mag) = observe(&level, north, &wall);
        let e = initialise(&cfg, &k, &input(&depth, Some(acc), Some(mag), north))
            .expect_err("no floor");
        assert!(matches!(e, InitError::NoFloor { .. }), "{e}");
        assert!(e.to_string().contains("look at the floor"));

        let pose = world_from_camera(Vector3::new(5.0, 6.0, 1.6), 0.0, 15f64.to_radians(), 0.0);
        let (depth, acc, mag) = observe(&level, north, &pose);
        assert_eq!(
            initialise(&cfg, &k, &input(&depth, None, Some(mag), north)),
            Err(InitError::NoAccelerometer)
        );
        assert_eq!(
            initialise(&cfg, &k, &input(&depth, Some(acc), None, north)),
            Err(InitError::NoMagnetometer)
        );
        let e = initialise(&cfg, &k, &input(&depth, Some(acc * 0.5), Some(mag), north))
            .expect_err("moving");
        assert!(matches!(e, InitError::NotAtRest { .. }), "{e}");
        // An accelerometer tilted 20 degrees from the floor's normal.
        let tilted = Rotation3::from_axis_angle(&Vector3::x_axis(), 20f64.to_radians()) * acc;
        let e = initialise(&cfg, &k, &input(&depth, Some(tilted), Some(mag), north))
            .expect_err("inconsistent");
        assert!(
            matches!(
                e,
                InitError::FloorDisagreesWithGravity { .. } | InitError::NoFloor { .. }
            ),
            "{e}"
        );
        // The retry path: the same frame with consistent readings succeeds.
        assert!(initialise(&cfg, &k, &input(&depth, Some(acc), Some(mag), north)).is_ok());
    }

    /// The heading error of an initialisation against the truth, degrees.
    fn heading_error_deg(init: &Initialisation, truth: &Isometry3<f64>) -> f64 {
        let fwd_truth = truth.rotation * Vector3::z();
        let fwd = init.world_from_camera.rotation * Vector3::z();
        wrap_angle(fwd.y.atan2(fwd.x) - fwd_truth.y.atan2(fwd_truth.x)).to_degrees()
    }

    /// A magnetometer heading 3 degrees off (an indoor disturbance) is
    /// corrected by the hall's walls 3 m ahead, which run along the
    /// building's axes;
    /// 8 degrees off is beyond the snap's 5 and stays as the magnetometer
    /// says; and without the snap, 3 degrees stay 3.
    #[test]
    fn the_walls_in_view_correct_a_magnetometer_heading_within_the_snap() {
        let (level, north) = hall();
        let k = Intrinsics::simulated_fr1();
        let truth = world_from_camera(
            Vector3::new(17.0, 9.5, 1.6),
            35f64.to_radians(),
            15f64.to_radians(),
            2f64.to_radians(),
        );
        let (depth, acc, mag) = observe(&level, north, &truth);
        let up = nalgebra::Unit::new_normalize(acc);
        let disturbed = |deg: f64| Rotation3::from_axis_angle(&up, deg.to_radians()) * mag;
        let off = |deg: f64, cfg: &InitConfig| {
            let init = initialise(
                cfg,
                &k,
                &input(&depth, Some(acc), Some(disturbed(deg)), north),
            )
            .expect("initialises");
            (heading_error_deg(&init, &truth), init.axis_snap_rad)
        };
        let cfg = InitConfig::default();
        let (without, _) = off(
            3.0,
            &InitConfig {
                axis_snap_rad: None,
                ..cfg
            },
        );
        assert!(
            (without.abs() - 3.0).abs() < 0.5,
            "unsnapped error {without:.2} deg"
        );
        let (snapped, turn) = off(3.0, &cfg);
        assert!(snapped.abs() < 0.3, "snapped error {snapped:.2} deg");
        assert!(turn.is_some_and(|t| (t.to_degrees().abs() - 3.0).abs() < 0.5));
        let (far, turn) = off(8.0, &cfg);
        assert!(
            (far.abs() - 8.0).abs() < 0.5 && turn.is_none(),
            "{far:.2} deg, {turn:?}"
        );
    }
}
