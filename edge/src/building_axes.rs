//! The building's axes as a heading reference. Floor plans are drawn with
//! their main walls along the building's x and y axes, so the normals of
//! the vertical surfaces in view, taken into the building frame by an
//! estimated rotation, tell how far that rotation's heading is off the
//! truth (modulo 90 degrees: walls along x and along y count alike).
//!
//! Two users:
//! - the initialisation snaps the magnetometer's heading to the axes once
//!   ([`crate::initialisation::InitConfig::axis_snap_rad`]);
//! - while walking, [`HeadingFromWalls`] feeds back a fraction of the
//!   measured offset each frame, so the visual odometry's heading, which
//!   has no absolute reference after the initialisation, does not drift.
//!
//! Assumption: the walls in view run along the axes. A building drawn at
//! an angle, or a room whose walls do not, is turned by at most the
//! `limit` (5 degrees by default); walls further off are not taken.
//!
//! Frames: camera x right, y down, z forward; building x east, y north, z
//! up. Angles in radians, counter-clockwise about +z.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use crate::initialisation::GridNormals;

/// Normals of vertical surfaces counted by [`AxisVotes::offset`], at least.
pub const MIN_WALL_NORMALS: usize = 100;

/// Smallest mean resultant length of the wall normals' bearings taken
/// four times (1 when all walls run along two perpendicular directions, 0
/// when the normals point every way): below it, no direction dominates.
pub const MIN_WALL_RESULTANT: f64 = 0.25;

/// Pixel step of the wall normals' grid (each normal spans twice the step).
/// Measured along scripted walks of both samples with the true rotation
/// (200 frames each): one frame's offset has a standard deviation of
/// 0.28-0.39 degrees at 8 pixels, 0.36-0.51 at 12 and 0.34-0.43 at 4.
pub const WALL_STEP_PX: usize = 8;

/// Walls within this range of the camera are counted, m (further away the
/// depth is too noisy for a normal over a window of two grid steps).
pub const WALL_RANGE_M: f64 = 4.0;

/// A normal within this angle of horizontal is a wall's, rad.
pub const WALL_VERTICAL_TOLERANCE_RAD: f64 = 10f64.to_radians();

/// The bearings of wall normals (building frame, rad), taken four times
/// and summed as unit vectors.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AxisVotes {
    cos: f64,
    sin: f64,
    count: usize,
}

impl AxisVotes {
    /// Counts one wall normal's bearing.
    pub fn add(&mut self, bearing_rad: f64) {
        let (s, c) = (4.0 * bearing_rad).sin_cos();
        self.cos += c;
        self.sin += s;
        self.count += 1;
    }

    /// Bearings counted.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The dominant wall direction's offset from the nearest building axis,
    /// rad: the mean of the bearings taken four times, divided by four.
    /// None with fewer than [`MIN_WALL_NORMALS`] normals, a resultant under
    /// [`MIN_WALL_RESULTANT`], or an offset beyond `limit`.
    pub fn offset(&self, limit: f64) -> Option<f64> {
        let n = self.count as f64;
        if self.count < MIN_WALL_NORMALS || self.cos.hypot(self.sin) / n < MIN_WALL_RESULTANT {
            return None;
        }
        let offset = self.sin.atan2(self.cos) / 4.0;
        (offset.abs() <= limit).then_some(offset)
    }
}

/// The votes of the walls within [`WALL_RANGE_M`] of one depth frame
/// (units of `1 / depth_scale` m, 0 = none), with the camera turned into
/// the building frame by `building_from_camera`; `normals` is a lattice of
/// every [`WALL_STEP_PX`]-th pixel. Allocates nothing.
///
/// A rolling shutter's shear is undone: the camera turning at
/// `omega_in_camera` (its own frame, rad/s) turns each row's view by the
/// turn over the row's exposure after the middle row (the frame's pose),
/// and each point is turned back before the normals are taken
/// ([`GridNormals::for_each_deskewed`]). Nothing to undo for a global
/// shutter.
pub fn wall_votes(
    normals: &mut GridNormals,
    depth: &[u16],
    depth_scale: f64,
    building_from_camera: &Rotation3<f64>,
    omega_in_camera: &Vector3<f64>,
) -> AxisVotes {
    let sin_tol = WALL_VERTICAL_TOLERANCE_RAD.sin();
    let mut votes = AxisVotes::default();
    normals.for_each_deskewed(depth, depth_scale, omega_in_camera, |p, n| {
        let w: Vector3<f64> = building_from_camera * n;
        if w.z.abs() < sin_tol && p.norm() < WALL_RANGE_M {
            votes.add(w.y.atan2(w.x));
        }
    });
    votes
}

/// The head's angular velocity in the camera's own frame, rad/s, from
/// orientation `from` to `to` (building from camera) over `dt_s` seconds;
/// `None` unless time passed.
pub fn head_angular_velocity(
    from: &UnitQuaternion<f64>,
    to: &UnitQuaternion<f64>,
    dt_s: f64,
) -> Option<Vector3<f64>> {
    // In the camera's frame: to = from * exp(omega dt).
    (dt_s > 0.0 && dt_s.is_finite()).then(|| (from.inverse() * to).scaled_axis() / dt_s)
}

/// Settings of the heading correction while walking.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingFromWalls {
    /// Offsets beyond this are not taken (the walls in view do not run
    /// along the axes), rad.
    pub limit_rad: f64,
    /// Fraction of the measured offset turned back per frame: at 30 Hz,
    /// 0.02 halves an error in 1.1 s while averaging over some 50 frames
    /// the normals' noise, which is the view's and so lasts as long as the
    /// view (one frame's offset is off by 0.3 degrees, standard deviation).
    pub gain: f64,
    /// No correction while the head turns faster than this, rad/s (the
    /// Stop & Scan sweeps reach 150 deg/s, turns 60, walking sways the
    /// head by up to 16). A rolling shutter's shear is undone
    /// ([`wall_votes`]; 0.45 degrees of bearing at 150 deg/s, measured on
    /// an exactly sheared render); what is left is motion blur, which the
    /// simulator does not render, hence a limit at all.
    ///
    /// Measured reason (the closed loop's camera has a global shutter):
    /// at 20 deg/s, a start beside a wall (office, Open-plan office ->
    /// Restroom, seed 1) came out of its lost frames 9 degrees off and
    /// stayed so for 8 s while the user turned (60 deg/s) and scanned: the
    /// walls were taken on 2 frames of 240. Walking on, the position ended
    /// 0.36 m off and the user walked into a bin on Straight for 67
    /// frames; at 90 deg/s, 0.06 m off at worst and none.
    pub max_head_rate_rps: f64,
    /// While the heading is unsure (after frames the odometry lost: the
    /// heading was then the gyroscope's, and coming back, the odometry's
    /// from the few features of a wall at arm's length), offsets up to this
    /// are taken, rad. Measured reason: on the course (Exit door ->
    /// Entrance, seed 1) the heading came out of 5 s of lost and degraded
    /// frames 6 degrees off, beyond `limit_rad`, and stayed so: the pose
    /// was 1.8 m off at the end, and the user stood at the wall a metre
    /// from Door 1 with "no path" until the time limit.
    pub unsure_limit_rad: f64,
    /// The heading is sure again once the walls show it within this of
    /// the axes, rad.
    pub settled_rad: f64,
}

impl Default for HeadingFromWalls {
    fn default() -> Self {
        HeadingFromWalls {
            unsure_limit_rad: 15f64.to_radians(),
            settled_rad: 1f64.to_radians(),
            limit_rad: 5f64.to_radians(),
            gain: 0.02,
            max_head_rate_rps: 90f64.to_radians(),
        }
    }
}

impl HeadingFromWalls {
    /// The turn to give an estimated heading (rad, counter-clockwise) whose
    /// rotation is `building_from_camera`, from the walls in this depth
    /// frame (`normals`: a lattice of every [`WALL_STEP_PX`]-th pixel), with
    /// the head turning at `omega_in_camera` (its own frame, rad/s; `None`:
    /// unknown), the heading `unsure` or not (offsets up to
    /// `unsure_limit_rad` or `limit_rad` taken); None when they say nothing
    /// or the head turns too fast (or at a rate not known).
    pub fn turn(
        &self,
        normals: &mut GridNormals,
        depth: &[u16],
        depth_scale: f64,
        building_from_camera: &Rotation3<f64>,
        omega_in_camera: Option<&Vector3<f64>>,
        unsure: bool,
    ) -> Option<f64> {
        let omega = omega_in_camera.filter(|w| w.norm() <= self.max_head_rate_rps)?;
        let limit = if unsure {
            self.unsure_limit_rad
        } else {
            self.limit_rad
        };
        wall_votes(normals, depth, depth_scale, building_from_camera, omega)
            .offset(limit)
            .map(|offset| -self.gain * offset)
    }

    /// Whether a `turn` this frame gave shows the heading within
    /// `settled_rad` of the axes.
    pub fn settles(&self, turn: f64) -> bool {
        turn.abs() <= self.gain * self.settled_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angle::wrap_angle;
    use crate::camera::Intrinsics;
    use crate::camera::world_from_camera;
    use crate::sim::render::{RenderSettings, Renderer};
    use crate::sim::scene::LevelScene;
    use wayfinder_api::building::Building;

    /// The offset of these bearings' votes.
    fn axis_offset(bearings: impl IntoIterator<Item = f64>, limit: f64) -> Option<f64> {
        let mut votes = AxisVotes::default();
        bearings.into_iter().for_each(|b| votes.add(b));
        votes.offset(limit)
    }

    #[test]
    fn the_axis_offset_needs_a_dominant_direction_near_an_axis() {
        let deg = |d: f64| d.to_radians();
        let limit = deg(5.0);
        // 200 normals at 2 degrees off the walls' axes, on all four sides.
        let walls: Vec<f64> = (0..200)
            .map(|i| deg(2.0 + 90.0 * (i % 4) as f64 - 180.0))
            .collect();
        let got = axis_offset(walls.iter().copied(), limit).expect("dominant");
        assert!((got - deg(2.0)).abs() < 1e-9, "{}", got.to_degrees());
        // Too few normals; or as many spread evenly over every bearing.
        assert_eq!(axis_offset(walls[..50].iter().copied(), limit), None);
        let even = (0..400).map(|i| deg(i as f64 * 0.9 - 180.0));
        assert_eq!(axis_offset(even, limit), None);
        // Walls 20 degrees off the axes are not snapped.
        assert_eq!(
            axis_offset(walls.iter().map(|b| b + deg(18.0)), limit),
            None
        );
    }

    /// The correction's turn with the head still.
    fn turn_still(
        correction: &HeadingFromWalls,
        normals: &mut GridNormals,
        depth: &[u16],
        rotation: &Rotation3<f64>,
        unsure: bool,
    ) -> Option<f64> {
        correction.turn(
            normals,
            depth,
            5000.0,
            rotation,
            Some(&Vector3::zeros()),
            unsure,
        )
    }

    /// A room of walls at `wall_deg` to the building's axes.
    fn room(wall_deg: f64) -> LevelScene {
        let (s, c) = wall_deg.to_radians().sin_cos();
        let at = |x: f64, y: f64| [10.0 + c * x - s * y, 10.0 + s * x + c * y];
        let corners = [at(-6.0, -4.0), at(6.0, -4.0), at(6.0, 4.0), at(-6.0, 4.0)];
        let walls: Vec<_> = (0..4)
            .map(|i| serde_json::json!({"from": corners[i], "to": corners[(i + 1) % 4]}))
            .collect();
        let b = Building::from_json(
            &serde_json::json!({
                "format": "wayfinder-building/1", "name": "Room", "origin": {"lat": 0.0, "lon": 0.0}, "north_deg": 0.0,
                "levels": [{ "level": 0, "size": [20.0, 20.0], "ceiling": 2.7, "walls": walls }],
                "pois": [ {"name": "Middle", "kind": "room", "level": 0, "at": [10.0, 10.0]} ]
            })
            .to_string(),
        )
        .expect("valid");
        LevelScene::new(&b.levels[0])
    }

    fn depth_at(level: &LevelScene, pose: &nalgebra::Isometry3<f64>) -> Vec<u16> {
        let k = Intrinsics::simulated_fr1();
        let settings = RenderSettings {
            seed: 3,
            frame: 0,
            noisy: true,
        };
        Renderer::render_once(level, k, pose, &settings).depth
    }

    /// A walking user's camera in the test room, facing `yaw` (rad).
    fn walking_camera(yaw: f64) -> nalgebra::Isometry3<f64> {
        world_from_camera(
            Vector3::new(13.5, 11.5, 1.6),
            yaw,
            15f64.to_radians(),
            1f64.to_radians(),
        )
    }

    /// Walking with a heading 3 degrees off, the correction turns it back
    /// toward the truth, frame after frame, to within 0.2 degrees; in a
    /// room whose walls are 20 degrees off the axes nothing is turned, nor
    /// with the head turning at 115 deg/s.
    #[test]
    fn a_drifted_heading_is_turned_back_onto_the_walls() {
        let k = Intrinsics::simulated_fr1();
        let truth_yaw = 30f64.to_radians();
        let pose = walking_camera;
        let level = room(0.0);
        let depth = depth_at(&level, &pose(truth_yaw));
        let correction = HeadingFromWalls::default();
        let mut normals = GridNormals::new(WALL_STEP_PX, &k);
        let mut yaw = truth_yaw + 3f64.to_radians();
        for _ in 0..200 {
            let rotation = pose(yaw).rotation.to_rotation_matrix();
            let turn = turn_still(&correction, &mut normals, &depth, &rotation, false)
                .expect("walls in view");
            yaw += turn;
        }
        let error = wrap_angle(yaw - truth_yaw).to_degrees();
        assert!(error.abs() < 0.2, "{error:.2} deg left of 3");

        let skewed = room(20.0);
        let depth = depth_at(&skewed, &pose(truth_yaw));
        let rotation = pose(truth_yaw).rotation.to_rotation_matrix();
        let votes = wall_votes(&mut normals, &depth, 5000.0, &rotation, &Vector3::zeros());
        assert!(
            votes.count() >= MIN_WALL_NORMALS,
            "{} normals",
            votes.count()
        );
        assert_eq!(
            turn_still(&correction, &mut normals, &depth, &rotation, false),
            None
        );
        // Nor while the head turns fast, whatever the walls say.
        let depth = depth_at(&level, &pose(truth_yaw));
        let rotation = pose(truth_yaw + 3f64.to_radians())
            .rotation
            .to_rotation_matrix();
        assert!(turn_still(&correction, &mut normals, &depth, &rotation, false).is_some());
        assert_eq!(
            correction.turn(
                &mut normals,
                &depth,
                5000.0,
                &rotation,
                Some(&Vector3::new(0.0, -2.0, 0.0)),
                false
            ),
            None
        );
    }
    /// A rolling shutter shears the walls of a turning head's view: with
    /// the camera pitched down, the walls fill the upper rows, exposed
    /// before the middle one, and at 150 deg/s (the Stop & Scan sweeps'
    /// fastest) their bearings come out 0.45 degrees off what a global
    /// shutter shows. Undone, they are within 0.05 degrees of it. The sheared view is
    /// rendered exactly: each lattice row (the only pixels the normals
    /// read) from its own exposure's pose.
    #[test]
    fn a_rolling_shutters_shear_of_the_walls_is_undone() {
        let k = Intrinsics {
            readout_s: crate::camera::CONSUMER_RGBD_READOUT_S,
            ..Intrinsics::simulated_fr1()
        };
        let pose = walking_camera(30f64.to_radians());
        let level = room(0.0);
        // Without the depth noise, which differs between the renders.
        let exact_depth = |pose: &nalgebra::Isometry3<f64>| {
            let settings = RenderSettings {
                seed: 3,
                frame: 0,
                noisy: false,
            };
            Renderer::render_once(&level, k, pose, &settings).depth
        };
        let global = exact_depth(&pose);
        // The head turning at 150 deg/s about the vertical, as the
        // navigator finds it from two frames' orientations.
        let dt = 1.0 / 30.0;
        let turned = UnitQuaternion::from_scaled_axis(Vector3::z() * 150f64.to_radians() * dt);
        let omega_in_camera = head_angular_velocity(&pose.rotation, &(turned * pose.rotation), dt)
            .expect("time passed");
        assert!((omega_in_camera.norm().to_degrees() - 150.0).abs() < 1e-6);
        let (w, h) = (k.width as usize, k.height as usize);
        let mut rolling = global.clone();
        for row in (0..h).step_by(WALL_STEP_PX) {
            let tau = (row as f64 / h as f64 - 0.5) * k.readout_s;
            let mut at_row = pose;
            at_row.rotation *= UnitQuaternion::from_scaled_axis(omega_in_camera * tau);
            let depth = exact_depth(&at_row);
            rolling[row * w..(row + 1) * w].copy_from_slice(&depth[row * w..(row + 1) * w]);
        }
        let mut normals = GridNormals::new(WALL_STEP_PX, &k);
        let rotation = pose.rotation.to_rotation_matrix();
        let mut offset_deg = |depth: &[u16], omega: Vector3<f64>| {
            wall_votes(&mut normals, depth, 5000.0, &rotation, &omega)
                .offset(10f64.to_radians())
                .expect("walls in view")
                .to_degrees()
        };
        let still = offset_deg(&global, Vector3::zeros());
        let sheared = offset_deg(&rolling, Vector3::zeros());
        let undone = offset_deg(&rolling, omega_in_camera);
        assert!(
            (sheared - still).abs() > 0.3,
            "sheared {sheared:.3}, {still:.3} still"
        );
        assert!(
            (undone - still).abs() < 0.05,
            "undone {undone:.3}, {still:.3} still"
        );
    }

    #[test]
    fn an_unsure_heading_is_turned_back_from_further_off_until_it_settles() {
        let k = Intrinsics::simulated_fr1();
        let truth_yaw = 30f64.to_radians();
        let pose = walking_camera;
        let depth = depth_at(&room(0.0), &pose(truth_yaw));
        let correction = HeadingFromWalls::default();
        let mut normals = GridNormals::new(WALL_STEP_PX, &k);
        // 8 degrees off, as lost frames can leave it: sure, nothing is taken
        // (the walls might not run along the axes); unsure, it is turned
        // back, and the heading settles on the way.
        let mut yaw = truth_yaw + 8f64.to_radians();
        let rotation = |yaw: f64| pose(yaw).rotation.to_rotation_matrix();
        assert_eq!(
            turn_still(&correction, &mut normals, &depth, &rotation(yaw), false),
            None
        );
        let mut settled_at = None;
        for i in 0..200 {
            let turn = turn_still(&correction, &mut normals, &depth, &rotation(yaw), true)
                .expect("walls in view");
            if correction.settles(turn) {
                settled_at.get_or_insert((i, wrap_angle(yaw - truth_yaw).to_degrees()));
            }
            yaw += turn;
        }
        let error = wrap_angle(yaw - truth_yaw).to_degrees();
        assert!(error.abs() < 0.2, "{error:.2} deg left of 8");
        let (_, off) = settled_at.expect("settled");
        assert!(off.abs() < 1.5, "settled {off:.2} deg off");
        // A room 20 degrees off the axes is not snapped even then.
        let skewed = depth_at(&room(20.0), &pose(truth_yaw));
        assert_eq!(
            turn_still(
                &correction,
                &mut normals,
                &skewed,
                &rotation(truth_yaw),
                true
            ),
            None
        );
    }
}
