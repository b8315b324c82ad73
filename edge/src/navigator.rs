//! The wearable's per-frame pipeline (ARCHITECTURE.md): odometry, local
//! voxel grid, local traversability, global map, chamfer distances, D* Lite,
//! waypoint, cue. Built once for a camera and a building level, stepped once
//! per RGB-D frame; knows nothing of where frames come from or where cues go.
//!
//! Health flows with the data: a lost frame is not mapped (its pose is not
//! trusted) and its cue is Stop & Scan with the reason; so are "no path",
//! "the way ahead is not yet seen" and "obstacle ahead".
//!
//! The building keeps the odometry from drifting where it can be seen: the
//! floor the voxel grid finds levels the estimate (tilt and height,
//! [`floor_levelling`]), and the walls in view keep its heading on the
//! building's axes ([`crate::building_axes`]; from further off while the
//! heading is unsure, after lost frames). Both act a fraction per frame, on
//! tracked frames of the odometry's own estimate (never on a
//! `pose_override`). The accelerometer keeps its tilt on gravity on every
//! frame, lost ones too ([`crate::gravity_levelling`]).
//!
//! A touch (Straight that goes nowhere) goes into the map ahead of the
//! body; "no path" for a while takes the nearest such touch back, once.
//!
//! Frames: poses are `world_from_camera` in the building frame; the user's
//! position is the camera's floor point; cues steer the body, whose heading
//! is estimated from the camera's forward axis projected on the floor, the
//! direction of travel and the cues given ([`crate::body_heading`]).

use std::time::Instant;

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use serde::Serialize;
use wayfinder_api::map_tiles::{MapUpdate, Tile};
use wayfinder_api::{Cue, FusionRule};

use crate::body_heading::BodyHeading;
use crate::building_axes::{HeadingFromWalls, WALL_STEP_PX, head_angular_velocity};
use crate::camera::Intrinsics;
use crate::gravity_levelling::{GravityConfig, GravityLevelling};
use crate::guidance::{
    CUE_TIMEOUT_S, CueConfig, CueGenerator, SHARP_TURN_RAD, StopReason, rotation_after, rotation_to,
};
use crate::initialisation::GridNormals;
use crate::mapping::chamfer::ChamferMap;
use crate::mapping::global_map::GlobalMap;
use crate::mapping::traversability::{TraversabilityConfig, TraversabilityMap};
use crate::mapping::voxel_map::{VoxelConfig, VoxelMap};
use crate::odometry::{Health, OdometryConfig, TrackingState, VisualOdometry};
use crate::planning::dstar_lite::DStarLite;
use crate::planning::hidden_floor::{HiddenFloor, HiddenFloorQuery};
use crate::planning::proximity::ProximityAlert;
use crate::planning::waypoint::{MapView, Selection, Waypoint, WaypointConfig, WaypointSelector};
use crate::planning::weights::{PlanningWeights, WeightConfig};

/// Every setting of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavigatorConfig {
    /// Visual odometry.
    pub odometry: OdometryConfig,
    /// Local voxel grid (its `cell_m` is the global map's cell size).
    pub voxels: VoxelConfig,
    /// Local traversability.
    pub traversability: TraversabilityConfig,
    /// Global map log-odds rule.
    pub fusion: FusionRule,
    /// Planner weights.
    pub weights: WeightConfig,
    /// Waypoints.
    pub waypoint: WaypointConfig,
    /// Cues.
    pub cue: CueConfig,
    /// The user's body radius, m (the walker's 0.25 m).
    pub body_radius_m: f64,
    /// Stop & Scan when an obstacle is this close ahead, m (measured from
    /// the body's edge).
    pub proximity_m: f64,
    /// Mark the floor under the user as free.
    pub footprint: bool,
    /// A proximity alert lasts at least this long, s: the user does stop
    /// and scan (half the walker's 2 s sweep), and the vest does not
    /// flicker between the alert and a turn.
    pub alert_hold_s: f64,
    /// At most this much D* Lite repair work per frame (open-list entries;
    /// the user follows the last path meanwhile, for at most
    /// [`MAX_REPAIR_FRAMES`] frames), or `None`: every repair runs to the
    /// end. [`PLAN_WORK_PER_FRAME`] by default, where the measurements are.
    pub plan_work_per_frame: Option<usize>,
    /// Keep the odometry's heading on the building's axes while walking
    /// ([`crate::building_axes`]), or `None`: the odometry's heading as is.
    pub heading_from_walls: Option<HeadingFromWalls>,
    /// Level the odometry's estimate on the floor the voxel grid finds:
    /// this fraction per frame of its tilt and height error, or `None`.
    /// Measured reason: on the course's Exit door -> Door 1 (seed 1) the
    /// estimate came out of 40 lost frames tilted 3 degrees, the floor
    /// then drifted to 10-15 cm off, and 12 % of the free cells were
    /// marked occupied.
    pub floor_levelling_gain: Option<f64>,
    /// Keep the odometry's tilt on the accelerometer's gravity
    /// ([`crate::gravity_levelling`]), or `None`.
    pub gravity_levelling: Option<GravityConfig>,
    /// For a new destination, Stop & Scan this long before the first step,
    /// once turned (on the spot) to face the way, s (2: one sweep of the
    /// simulated walker's head, 45 degrees each way, tilted down).
    /// Measured reasons: 11 of the course's 17 collisions (seed 1, 20
    /// pairs) came in the first 6 s, the first turn's arc meeting a door's
    /// frame or a wall beside the start that no frame had shown; and with
    /// turns from rest on the spot, a scan before the turn left unseen
    /// what stood below the view on the way: from the course's water
    /// fountain (0.95 m tall, 0.5 m beside the start), Straight toward it
    /// on 39 frames and a collision, on both trips from there. No shorter
    /// than the hidden-floor scan's sweep ([`HiddenFloorScan::scan_s`]),
    /// it counts as that scan of its place and direction, so the user is
    /// not held for a second look at the same floor.
    pub start_scan_s: f64,
    /// Stop & Scan where the floor the body is about to walk over holds a
    /// patch no frame has seen, wide enough to hide an obstacle
    /// ([`crate::planning::hidden_floor`]), or `None`: never.
    pub hidden_floor_scan: Option<HiddenFloorScan>,
    /// Check every cue that moves the user against the map with the user
    /// model (`Navigator::motion_is_clear`); `false` only to measure
    /// without it.
    pub motion_check: bool,
    /// A cue the motion check refuses holds Stop & Scan until the user
    /// model stands still ([`CueGenerator::time_to_rest`]), so that the
    /// next cue starts from rest; `false`: the next frame may cue again
    /// (the refused cue then alternates with Stop & Scan frame by frame,
    /// and the user moves in pulses). On by default since turns from rest
    /// are on the spot (2026-12-22, seed 1, 20 pairs each): course 100 %
    /// arrived (95 % without), 67.7 cue changes/min (89.5), 0.37 m/s
    /// (0.44); office 100 % (100 %), 43.1 (53.5), 0.60 m/s (0.62); one
    /// collision on each building (one on the course without). It was off
    /// while a turn from rest was an arc: the hold then deadlocked where
    /// the user stood within the body's radius of a wall (course, Water
    /// fountain -> Entrance ran out of time at 0.02 m/s, every turn from
    /// rest refused on its second frame, held, and given again; 3 of 6
    /// runs so, measured again with the check on interpolated clearance).
    pub hold_refusals: bool,
    /// A user the cues have not moved [`STUCK_MOVE_M`] in this long of
    /// turning and obstacle stops (the start scan and waits for the map
    /// do not count), s: the plan's next half metre
    /// ([`PENALTY_ALONG_M`]) is penalised for planning
    /// ([`PlanningWeights::penalise`]), so that the plan takes another way
    /// if there is one; `None`: never. Measured reason: on the course
    /// (Entrance -> Door 2, seed 1) the plan led into the 0.6 m gap
    /// between a chair and the wall, which the proximity alert does not
    /// let the body into from where it stood, and the user turned on the
    /// spot there for 70 s, the gap south of the chair 0.95 m wide.
    pub penalise_stuck_s: Option<f64>,
}

impl NavigatorConfig {
    /// The proximity alert of this body radius and proximity distance.
    pub fn alert(&self) -> ProximityAlert {
        ProximityAlert {
            body_radius_m: self.body_radius_m,
            proximity_m: self.proximity_m,
        }
    }
}

impl Default for NavigatorConfig {
    fn default() -> Self {
        NavigatorConfig {
            odometry: OdometryConfig::default(),
            voxels: VoxelConfig::default(),
            traversability: TraversabilityConfig::default(),
            fusion: FusionRule::default(),
            weights: WeightConfig::default(),
            waypoint: WaypointConfig::default(),
            cue: CueConfig::default(),
            body_radius_m: 0.25,
            proximity_m: 0.3,
            footprint: true,
            alert_hold_s: 1.0,
            plan_work_per_frame: Some(PLAN_WORK_PER_FRAME),
            heading_from_walls: Some(HeadingFromWalls::default()),
            floor_levelling_gain: Some(0.05),
            gravity_levelling: Some(GravityConfig::default()),
            start_scan_s: 2.0,
            hidden_floor_scan: Some(HiddenFloorScan::default()),
            motion_check: true,
            hold_refusals: true,
            penalise_stuck_s: Some(8.0),
        }
    }
}

/// When floor no frame has seen stops the user for a scan
/// ([`NavigatorConfig::hidden_floor_scan`]).
///
/// Every setting tried stopped the office's Open-plan office -> Restroom
/// walk (seed 1) short of the unmapped trash bin (0.6-1.1 m ahead,
/// 0.25-0.45 m squares, 1-2 s scans, one per 1-3 m); of those run on the
/// course's 60 runs (20 pairs x 3 seeds), the defaults alone kept every
/// run arriving with no collision, at 5.8 s a trip (README, "Closed-loop
/// results").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HiddenFloorScan {
    /// How far ahead of the body's centre a Straight looks, m (0.8: the
    /// user model's stopping distance from walking speed, reaction
    /// included).
    pub ahead_m: f64,
    /// The side of the hidden square that counts, m (0.35: the smallest
    /// sample obstacle, the course's water fountain, 0.35 m deep).
    pub patch_m: f64,
    /// The longest scan, s, after the user stands (one sweep of the
    /// walker's head, tilted down); it ends as soon as the patch is seen.
    pub scan_s: f64,
    /// At most one scan per this much walked, m, unless the user walks
    /// on in a new direction ...
    pub every_m: f64,
    /// ... this far from the last scan's, rad (30 degrees, the waypoint's
    /// re-selection angle: a turn toward a new waypoint points the body at
    /// floor the last scan did not look at).
    pub turn_rad: f64,
}

impl Default for HiddenFloorScan {
    fn default() -> Self {
        HiddenFloorScan {
            ahead_m: 0.8,
            patch_m: 0.35,
            scan_s: 1.0,
            every_m: 2.0,
            turn_rad: 30f64.to_radians(),
        }
    }
}

/// One frame's inputs.
#[derive(Debug, Clone, Copy)]
pub struct NavFrame<'a> {
    /// Capture time, s (the source's clock).
    pub t_s: f64,
    /// 8-bit RGB.
    pub rgb: &'a [u8],
    /// Depth in units of `1 / depth_scale` m, 0 = none.
    pub depth: &'a [u16],
    /// Depth units per metre.
    pub depth_scale: f64,
    /// Gyroscope rotation since the previous frame (camera frame).
    pub gyro_cur_from_prev: Option<Rotation3<f64>>,
    /// The accelerometer's mean reading (specific force: at rest, gravity
    /// pointing up) since the previous frame, camera frame, m/s^2.
    pub accel_mps2: Option<Vector3<f64>>,
    /// A pose that replaces the odometry's output (`--pose truth`).
    pub pose_override: Option<Isometry3<f64>>,
}

/// Time per stage, ms (the paper's Fig. 8).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct NavTimes {
    /// Visual odometry, with the walls' heading correction.
    pub odometry_ms: f64,
    /// Local voxel grid.
    pub voxel_map_ms: f64,
    /// Local traversability and filter.
    pub traversability_ms: f64,
    /// Global map fusion.
    pub global_map_ms: f64,
    /// Chamfer distances and planner weights.
    pub chamfer_ms: f64,
    /// D* Lite.
    pub planning_ms: f64,
    /// Waypoint and cue.
    pub guidance_ms: f64,
    /// Everything but the odometry.
    pub mapping_planning_cue_ms: f64,
    /// Everything.
    pub total_ms: f64,
}

/// One frame's result.
#[derive(Debug, Clone, Copy)]
pub struct NavOutput {
    /// The cue for the vest.
    pub cue: Cue,
    /// Why the cue is Stop & Scan, if it is.
    pub stop: Option<StopReason>,
    /// The pose used.
    pub pose: Isometry3<f64>,
    /// The odometry's verdict.
    pub tracking: TrackingState,
    /// The odometry's health on this frame (inliers, reprojection error).
    pub health: Health,
    /// The current waypoint.
    pub waypoint: Option<Waypoint>,
    /// Whether the waypoint changed this frame.
    pub new_waypoint: bool,
    /// Planned cost to the goal, m (None: no path or no goal): the
    /// length weighted by the costs of unknown cells and clearance.
    pub path_cost_m: Option<f64>,
    /// Length of the planned path to the goal, m.
    pub path_m: Option<f64>,
    /// D* Lite expansions this frame.
    pub expanded: usize,
    /// The D* Lite repair did not finish this frame (it carries on, within
    /// [`NavigatorConfig::plan_work_per_frame`]): the path is the last
    /// one, what of it is still walkable.
    pub repair_pending: bool,
    /// The body's heading the cue was steered by, rad counter-clockwise
    /// from +x (see [`crate::body_heading`]).
    pub body_heading_rad: f64,
    /// Stage times.
    pub times: NavTimes,
}

/// The user's heading in the building frame: the direction of the camera's
/// optical axis (+z) projected on the floor, radians from +x, counter-clockwise.
pub fn camera_heading(world_from_camera: &Isometry3<f64>) -> f64 {
    let forward = world_from_camera.rotation * Vector3::z();
    forward.y.atan2(forward.x)
}

/// The correction that levels an estimate (`world_from_camera`, the pose
/// the voxel grid was built with) on which the floor was found at
/// `z = a dx + b dy + c` (dx, dy from the camera, m): a `gain` fraction of
/// the rotation that takes the found floor's normal to +z, about the camera,
/// and of the shift that then puts the floor at z = 0.
pub fn floor_levelling(pose: &Isometry3<f64>, [a, b, c]: [f64; 3], gain: f64) -> Isometry3<f64> {
    let normal = Vector3::new(-a, -b, 1.0).normalize();
    let tilt = UnitQuaternion::rotation_between(&normal, &Vector3::z())
        .unwrap_or_else(UnitQuaternion::identity)
        .powf(gain);
    let at = pose.translation.vector;
    // Turned about the camera, the floor lies the camera's distance from
    // the plane below it.
    let floor_z = at.z - normal.z * (at.z - c);
    Translation3::new(0.0, 0.0, -gain * floor_z)
        * Translation3::from(at)
        * tilt
        * Translation3::from(-at)
}

/// The pipeline.
pub struct Navigator {
    config: NavigatorConfig,
    /// The lattice of the walls' normals (heading from the walls).
    wall_normals: GridNormals,
    odometry: VisualOdometry,
    voxels: VoxelMap,
    ltm: TraversabilityMap,
    gtm: GlobalMap,
    chamfer: ChamferMap,
    weights: PlanningWeights,
    planner: DStarLite,
    planned: bool,
    /// Frames the current D* Lite repair has run unfinished.
    repair_frames: usize,
    path: Vec<(usize, usize)>,
    /// The cost of `path` when it was planned, m.
    path_cost_m: Option<f64>,
    waypoints: WaypointSelector,
    cues: CueGenerator,
    alert: ProximityAlert,
    body: BodyHeading,
    goal: Option<Vector2<f64>>,
    /// A held Stop & Scan (a proximity alert, a refused cue, a stall, a
    /// sharp turn): until when, s, and why ([`Navigator::hold_stop`]).
    held_stop: (f64, StopReason),
    /// Since when the cue has been Straight, and where the user was then.
    straight_since: Option<(f64, Vector2<f64>)>,
    /// A stall to put in the map at the next mapping: where the body stood
    /// and faced.
    bump: Option<(Vector2<f64>, f64)>,
    /// The bumps put in the map, oldest first (at most [`MAX_BUMPS`]).
    bumps: Vec<Bump>,
    /// A bump to take back at the next mapping: where the body stood and
    /// faced.
    retract: Option<(Vector2<f64>, f64)>,
    /// Since when the plan has found no path, s.
    no_path_since: Option<f64>,
    /// Where the user stood when the stuck clock started, and how long of
    /// turns and obstacle stops it has counted since, s
    /// ([`Navigator::note_stuck`]).
    stuck: Option<(Vector2<f64>, f64)>,
    /// A path cell to penalise at the next mapping.
    penalty: Option<(usize, usize)>,
    /// The previous frame's time, s, and pose: how fast the head turns.
    last_estimate: Option<(f64, Isometry3<f64>)>,
    /// The first scan for a new destination: `Some(None)` until it starts,
    /// then until when it lasts, s.
    start_scan: Option<Option<f64>>,
    /// Where the last hidden-floor scan started, and the walking
    /// direction then (a unit vector).
    hidden_scan_at: Option<(Vector2<f64>, Vector2<f64>)>,
    /// Until when the running hidden-floor scan may last, s.
    hidden_scan_until: Option<f64>,
    /// The hidden-floor search's scratch space.
    hidden_floor: HiddenFloor,
    /// Inside the blocked band, the clearance the motion check holds the
    /// user to, m ([`Navigator::note_band_reference`]).
    band_reference_m: Option<f64>,
    /// The veer given on the last frame, if one was
    /// ([`VEER_RELEASE_M`]).
    veering: Option<Cue>,
    /// The accelerometer's up, against the estimate's.
    gravity: Option<GravityLevelling>,
    /// Whether the heading is unsure since frames were lost, until the
    /// walls show it back on the axes ([`HeadingFromWalls::unsure_limit_rad`]).
    heading_unsure: bool,
    /// The cell the user stood in at the last plan ([`Navigator::user_cell`]).
    user_cell: Option<(usize, usize)>,
}

impl Navigator {
    /// A pipeline for a camera on a level of `size_m`, starting at `start`
    /// (the initialisation's pose).
    pub fn new(
        config: NavigatorConfig,
        intrinsics: Intrinsics,
        size_m: [f64; 2],
        start: Isometry3<f64>,
    ) -> Navigator {
        let mut odometry = VisualOdometry::new(config.odometry, intrinsics);
        odometry.reset(start);
        let voxels = VoxelMap::new(config.voxels, intrinsics);
        let ltm = TraversabilityMap::new(config.traversability, &voxels);
        let gtm = GlobalMap::new(size_m[0], size_m[1], config.voxels.cell_m, config.fusion);
        let weights = PlanningWeights::new(config.weights, &gtm);
        let chamfer = ChamferMap::new(&gtm, weights.needed_chamfer_cells());
        let planner = DStarLite::new(gtm.width(), gtm.height());
        Navigator {
            config,
            wall_normals: GridNormals::new(WALL_STEP_PX, &intrinsics),
            odometry,
            voxels,
            ltm,
            gtm,
            chamfer,
            weights,
            planner,
            planned: false,
            repair_frames: 0,
            path: Vec::with_capacity(1 << 14),
            path_cost_m: None,
            waypoints: WaypointSelector::new(config.waypoint),
            cues: CueGenerator::new(config.cue),
            alert: config.alert(),
            body: BodyHeading::new(),
            goal: None,
            held_stop: (f64::NEG_INFINITY, StopReason::ObstacleAhead),
            straight_since: None,
            bump: None,
            bumps: Vec::with_capacity(MAX_BUMPS),
            retract: None,
            no_path_since: None,
            stuck: None,
            penalty: None,
            last_estimate: None,
            start_scan: None,
            hidden_scan_at: None,
            hidden_scan_until: None,
            hidden_floor: HiddenFloor::default(),
            band_reference_m: None,
            veering: None,
            gravity: config.gravity_levelling.map(GravityLevelling::new),
            heading_unsure: false,
            user_cell: None,
        }
    }

    /// Sets the destination (building frame, m).
    pub fn set_goal(&mut self, goal: Vector2<f64>) {
        self.goal = Some(goal);
        self.planned = false;
        self.waypoints.clear();
        self.start_scan = Some(None);
        self.hidden_scan_at = None;
        self.hidden_scan_until = None;
        self.stuck = None;
        self.penalty = None;
        self.weights.clear_penalties(&self.gtm, &self.chamfer);
    }

    /// The global map.
    pub fn global_map(&self) -> &GlobalMap {
        &self.gtm
    }

    /// Merges a tile of the building's shared map into the global map as a
    /// prior (cells this wearable has observed keep their own value; see
    /// [`GlobalMap::apply_shared`]) and brings the distance map, the
    /// weights and the plan up to date with it. Between frames; returns the
    /// cells that changed value.
    pub fn merge_shared(&mut self, tile: &Tile) -> usize {
        self.gtm.clear_changes();
        let written = self.gtm.apply_shared(tile);
        if self.gtm.changed().is_empty() {
            return written;
        }
        self.chamfer.update(&self.gtm);
        self.weights.update(&self.gtm, &self.chamfer);
        if self.planned {
            for &c in self.weights.changed() {
                self.planner.cell_changed(&self.weights, c);
            }
        }
        written
    }

    /// This wearable's own map evidence since the last call, as an update
    /// numbered `sequence` for the building server (None if there is none,
    /// or if the map's cells are not the shared map's 5 cm).
    pub fn take_map_update(&mut self, sequence: u64) -> Option<MapUpdate> {
        self.gtm.take_update(sequence)
    }

    /// The chamfer map.
    pub fn chamfer(&self) -> &ChamferMap {
        &self.chamfer
    }

    /// The current path (user's cell first).
    pub fn path(&self) -> &[(usize, usize)] {
        &self.path
    }

    /// Settings.
    pub fn config(&self) -> &NavigatorConfig {
        &self.config
    }

    /// Processes one frame.
    pub fn step(&mut self, frame: &NavFrame) -> NavOutput {
        let t0 = Instant::now();
        let mut times = NavTimes::default();
        let vo = self.odometry.step(
            frame.t_s,
            frame.rgb,
            frame.depth,
            frame.depth_scale,
            frame.gyro_cur_from_prev,
        );
        let (mut pose, tracking) = match frame.pose_override {
            Some(p) => (p, TrackingState::Ok),
            None => (vo.world_from_camera, vo.health.state),
        };
        self.heading_unsure |= tracking == TrackingState::Lost;
        // The accelerometer keeps the estimate's tilt, lost frames too (a
        // lost frame's rotation is the gyroscope's).
        if let (Some(gravity), Some(accel), None) =
            (self.gravity.as_mut(), frame.accel_mps2, frame.pose_override)
            && let Some(c) = gravity.step(frame.t_s, &pose, accel, tracking != TrackingState::Lost)
        {
            self.correct_odometry(&c);
            pose = self.odometry.pose();
        }
        // The walls in view keep a tracked heading on the building's axes
        // (not while the head turns fast: see HeadingFromWalls).
        let since_last_s = self.last_estimate.map(|(t, _)| frame.t_s - t);
        let head = self.last_estimate.and_then(|(t, last)| {
            head_angular_velocity(&last.rotation, &pose.rotation, frame.t_s - t)
        });
        let turn = self
            .config
            .heading_from_walls
            .filter(|_| frame.pose_override.is_none() && tracking == TrackingState::Ok)
            .and_then(|h| {
                let turn = h.turn(
                    &mut self.wall_normals,
                    frame.depth,
                    frame.depth_scale,
                    &pose.rotation.to_rotation_matrix(),
                    head.as_ref(),
                    self.heading_unsure,
                )?;
                self.heading_unsure &= !h.settles(turn);
                Some(turn)
            });
        let pose = match turn {
            Some(yaw) => {
                self.odometry.turn_heading(yaw);
                let turned = self.odometry.pose();
                if let Some(g) = self.gravity.as_mut() {
                    g.corrected(&(turned * pose.inverse()));
                }
                turned
            }
            None => pose,
        };
        self.last_estimate = Some((frame.t_s, pose));
        let t1 = Instant::now();
        times.odometry_ms = ms(t0, t1);
        let position = Vector2::new(pose.translation.x, pose.translation.y);
        // Steering is by the body's heading, not the swaying, scanning
        // head's. A lost frame's rotation is the gyroscope's, so it still
        // tells how the head turned.
        let cues = &self.cues;
        let heading = self.body.update(
            frame.t_s,
            position,
            camera_heading(&pose),
            |t| cues.acting_on(t),
            |from, to| cues.model_rotation(from, to),
        );
        let mut out = NavOutput {
            cue: Cue::StopScan,
            stop: None,
            pose,
            tracking,
            health: vo.health,
            waypoint: None,
            new_waypoint: false,
            path_cost_m: None,
            path_m: None,
            expanded: 0,
            repair_pending: false,
            body_heading_rad: heading,
            times,
        };

        // Mapping, only on trusted poses.
        let mapping = tracking == TrackingState::Ok;
        if mapping {
            self.voxels.step(frame.depth, frame.depth_scale, &pose);
            // The floor the voxel grid found levels the odometry's estimate
            // for the next frames (its tilt and height drift otherwise).
            if let (Some(gain), None, ([a, b, c], true)) = (
                self.config.floor_levelling_gain,
                frame.pose_override,
                self.voxels.floor(),
            ) {
                self.correct_odometry(&floor_levelling(&pose, [a, b, c], gain));
            }
        }
        let t2 = Instant::now();
        if mapping {
            self.ltm.step(&self.voxels, frame.depth, frame.depth_scale);
        }
        let t3 = Instant::now();
        if mapping {
            let footprint = self
                .config
                .footprint
                .then_some((position, self.config.body_radius_m));
            self.gtm.update(&self.ltm, footprint);
            if let Some((at, facing)) = self.bump.take() {
                self.gtm.bump(at, facing, self.config.body_radius_m);
                self.note_bump(at, facing);
            }
            if let Some((at, facing)) = self.retract.take() {
                self.gtm.retract_bump(at, facing, self.config.body_radius_m);
            }
        }
        let t4 = Instant::now();
        if mapping {
            self.chamfer.update(&self.gtm);
            self.weights.update(&self.gtm, &self.chamfer);
            if let Some(cell) = self.penalty.take() {
                self.weights
                    .penalise(&self.gtm, &self.chamfer, cell, PENALTY_RADIUS_M);
            }
        }
        let t5 = Instant::now();
        out.times.voxel_map_ms = ms(t1, t2);
        out.times.traversability_ms = ms(t2, t3);
        out.times.global_map_ms = ms(t3, t4);
        out.times.chamfer_ms = ms(t4, t5);

        // An untrusted pose comes first: nothing else can be said.
        let stop = if tracking == TrackingState::Lost {
            Some(StopReason::TrackingLost)
        } else {
            self.plan(position, &mut out)
        };
        let t6 = Instant::now();
        out.times.planning_ms = ms(t5, t6);
        let stop = stop.or_else(|| self.guide(frame.t_s, tracking, position, heading, &mut out));
        // A cue that moves the user must leave them a way to stop short of
        // what is mapped (the proximity alert looks a fixed distance ahead
        // of Straight; this follows the way the user will move on any
        // cue, turns' arcs included).
        let moving = matches!(out.cue, Cue::Straight | Cue::TurnLeft | Cue::TurnRight);
        let clearance = self.note_band_reference(position);
        let mut refused = stop.is_none()
            && self.config.motion_check
            && moving
            && !self.motion_is_clear(frame.t_s, position, heading, out.cue);
        // A veer given to a walking user goes on until Straight clears the
        // floor by VEER_RELEASE_M (or keeps the clearance the user has,
        // where that is less), not only by the frame's chamfer step.
        if let Some(away) = self.veering.take()
            && !refused
            && stop.is_none()
            && self.config.motion_check
            && out.cue == Cue::Straight
            && self.cues.model_speed_at(frame.t_s) > VEER_WALKING_MPS
            && let Some(here) = clearance
            && !self.motion_is_clear_above(
                frame.t_s,
                position,
                heading,
                Cue::Straight,
                (self.motion_floor() + VEER_RELEASE_M).min(here),
            )
            && self.motion_is_clear(frame.t_s, position, heading, away)
        {
            out.cue = self.veer(frame.t_s, away);
        }
        // A standing user refused a Straight along a face, against where
        // they entered the blocked band, is held to where they stand
        // instead (within a limit); in a lane's mouth the veer away and
        // the turn back toward the waypoint only alternated.
        if refused
            && out.cue == Cue::Straight
            && let Some(here) = clearance
            && self.retake_band_reference(frame.t_s, position, heading, here)
        {
            refused = false;
        }
        // A Straight walked inside the hysteresis band, off the waypoint's
        // line, can be unsafe where the line itself is not (a gap's edge
        // ahead): turn toward the waypoint then, if that is clear, rather
        // than stop.
        if refused
            && out.cue == Cue::Straight
            && let Some(w) = out.waypoint
        {
            // As in the hysteresis, a turn still to come that carries the
            // user past the waypoint leaves it straight ahead, not on the
            // other side: turned toward that side, the user in a lane
            // turned left and right until the time limit (course, Door 1 ->
            // Entrance, seed 2, true pose: 54 s in the entrance's 0.7 m
            // lane, 262 cue changes).
            let theta = rotation_after(
                rotation_to(position, heading, w.at),
                self.cues.last_pending_rotation(),
            );
            let turn = if theta > 0.0 {
                Cue::TurnRight
            } else {
                Cue::TurnLeft
            };
            let toward = theta.abs() > self.cues.config().theta1_rad;
            if toward && self.motion_is_clear(frame.t_s, position, heading, turn) {
                out.cue = self.cues.turn_instead(frame.t_s, turn);
                refused = false;
            } else if theta.abs() < self.cues.config().theta2_rad
                // Else, the waypoint within θ1 or its side not clear, a
                // veer away from the obstacle beside the user: a user
                // standing still before a refused Straight is refused
                // again, frame after frame (course, Door 1 -> Door 2, seed
                // 1: 7 s and 14 cue changes beside a chair, each refusal
                // 0-1 mm below the motion check's floor on the chamfer's
                // steps, until the estimate drifted).
                && let Some(away) = self.veer_away(position, heading)
                && !(toward && away == turn)
                && self.motion_is_clear(frame.t_s, position, heading, away)
            {
                out.cue = self.veer(frame.t_s, away);
                refused = false;
            }
        }
        if refused && self.config.hold_refusals {
            let rest = frame.t_s + self.cues.time_to_rest(frame.t_s);
            self.hold_stop(rest, StopReason::ObstacleAhead);
        }
        let stop = stop.or(refused.then_some(StopReason::ObstacleAhead));
        let stop = match stop {
            // The stall clock runs on Straight given without a break: a
            // Straight the checks stopped was not walked.
            Some(reason) => {
                self.straight_since = None;
                Some(reason)
            }
            None => self.stalled(frame.t_s, position, heading, out.cue),
        };
        self.retract_on_no_path(frame.t_s, position, stop);
        if let Some(reason) = stop {
            out.stop = Some(reason);
            out.cue = self.cues.stop(frame.t_s);
        }
        self.note_stuck(since_last_s, position, out.cue, out.stop);
        let t7 = Instant::now();
        out.times.guidance_ms = ms(t6, t7);
        out.times.mapping_planning_cue_ms = ms(t1, t7);
        out.times.total_ms = ms(t0, t7);
        out
    }

    /// Moves the odometry's estimate by `correction` (building frame) and
    /// tells the gravity filter, whose means are in the estimate's frame.
    fn correct_odometry(&mut self, correction: &Isometry3<f64>) {
        self.odometry.correct(correction);
        if let Some(g) = self.gravity.as_mut() {
            g.corrected(correction);
        }
    }

    /// D* Lite from the user's cell; `Some(reason)` when there is no plan.
    fn plan(&mut self, position: Vector2<f64>, out: &mut NavOutput) -> Option<StopReason> {
        let Some(goal_m) = self.goal else {
            return Some(StopReason::NoGoal);
        };
        let goal = self.goal_cell(goal_m)?;
        let here = self.user_cell(position)?;
        self.user_cell = Some(here);
        let start = self.start_cell(here);
        if self.planned && self.planner.goal() != Some(goal) {
            self.planned = false;
        }
        // A new plan is searched to the end (once per goal, standing at the
        // start); a repair, if so configured, gets a bounded share of each
        // frame while the last path stays usable (see `reuse_path`).
        let done = if !self.planned {
            self.planner.reset(start, goal).ok()?;
            self.planned = true;
            out.expanded = self.planner.compute(&self.weights).ok()?.expanded;
            true
        } else {
            self.planner.move_start(start).ok()?;
            for &c in self.weights.changed() {
                self.planner.cell_changed(&self.weights, c);
            }
            let budget = match self.config.plan_work_per_frame {
                Some(b) if self.repair_frames < MAX_REPAIR_FRAMES => b,
                _ => usize::MAX,
            };
            let (stats, done) = self.planner.compute_bounded(&self.weights, budget).ok()?;
            out.expanded = stats.expanded;
            done
        };
        let weights = &self.weights;
        if !done && reuse_path(&mut self.path, start, |i, j| weights.is_blocked(i, j)) {
            self.repair_frames += 1;
            out.repair_pending = true;
            out.path_cost_m = self.path_cost_m;
            out.path_m = Some(path_length_cells(&self.path) * self.gtm.cell_m());
            return None;
        }
        self.repair_frames = 0;
        if !done {
            out.expanded += self.planner.compute(&self.weights).ok()?.expanded;
        }
        match self.planner.path_into(&self.weights, &mut self.path) {
            Some(cost) => {
                self.path_cost_m = Some(cost.to_f64() * self.gtm.cell_m());
                out.path_cost_m = self.path_cost_m;
                out.path_m = Some(path_length_cells(&self.path) * self.gtm.cell_m());
                None
            }
            None => {
                self.path_cost_m = None;
                Some(StopReason::NoPath)
            }
        }
    }

    /// The planning start: the user's cell, or, when the user stands inside
    /// an obstacle's inflation (close to a wall, or in a pocket between a
    /// wall, a chair and what the body touched), the nearest unblocked cell
    /// within [`START_SNAP_M`]: the user stands there, so the way out is
    /// walkable, and a plan from a blocked cell would find no path.
    fn start_cell(&self, here: (usize, usize)) -> (usize, usize) {
        self.nearest_unblocked(here, START_SNAP_M).unwrap_or(here)
    }

    /// The cell the user stands in, with hysteresis: the last plan's cell
    /// while `position` stays within [`USER_CELL_HYSTERESIS_M`] of it. A
    /// user standing on a cell's edge (turning on the spot) has an estimate
    /// that jitters across it by a millimetre from frame to frame; without
    /// the hysteresis the path's first cell, and with it the visibility of
    /// the waypoint candidates (judged from there), flipped with it.
    /// Measured (course, Door 1 -> Door 2, seed 1): standing at x = 6.500,
    /// the waypoint swapped between one at the feet and one 0.59 m east
    /// every frame or two, and the turns flipped ten times in 1.5 s.
    fn user_cell(&self, position: Vector2<f64>) -> Option<(usize, usize)> {
        let here = self.gtm.cell_of(position)?;
        if let Some(last) = self.user_cell
            && last != here
        {
            let half = 0.5 * self.gtm.cell_m() + USER_CELL_HYSTERESIS_M;
            let d = position - self.gtm.centre(last);
            if d.x.abs() <= half && d.y.abs() <= half {
                return Some(last);
            }
        }
        Some(here)
    }

    /// The cell the plan leads to: the goal's own cell, or, when that is
    /// blocked (a door, a counter or a printer stands against a wall, and a
    /// drifted pose can put the mapped wall over the goal), the nearest
    /// unblocked cell within [`GOAL_SNAP_M`]: the one already planned to
    /// while it stays unblocked, so the plan is not restarted every frame.
    fn goal_cell(&self, goal_m: Vector2<f64>) -> Option<(usize, usize)> {
        let goal = self.gtm.cell_of(goal_m)?;
        let inflation = self.weights.inflation_units();
        let clear = |c: (usize, usize)| self.chamfer.units(c.0, c.1) >= inflation;
        if clear(goal) {
            return Some(goal);
        }
        if let Some(g) = self.planner.goal().filter(|_| self.planned)
            && clear(g)
            && (self.gtm.centre(g) - goal_m).norm() <= GOAL_SNAP_M
        {
            return Some(g);
        }
        // Where the body stands clear by the inflation's margin, else
        // where it fits at all (a narrow place).
        Some(
            self.nearest_where(goal, GOAL_SNAP_M, clear)
                .or_else(|| self.nearest_unblocked(goal, GOAL_SNAP_M))
                .unwrap_or(goal),
        )
    }

    /// Where Arrived is judged: the goal, or the cell the plan leads to when
    /// the goal itself cannot be reached.
    fn arrival_point(&self, goal_m: Vector2<f64>) -> Vector2<f64> {
        match (self.gtm.cell_of(goal_m), self.planner.goal()) {
            (Some(own), Some(planned)) if self.planned && own != planned => {
                self.gtm.centre(planned)
            }
            _ => goal_m,
        }
    }

    /// The nearest cell to `here` within `radius_m` that is not blocked
    /// (`here` itself if it is not); ties go to the first in row order.
    fn nearest_unblocked(&self, here: (usize, usize), radius_m: f64) -> Option<(usize, usize)> {
        self.nearest_where(here, radius_m, |(i, j)| !self.weights.is_blocked(i, j))
    }

    /// The nearest cell to `here` within `radius_m` for which `ok` holds
    /// (`here` itself if it does); ties go to the first in row order.
    fn nearest_where(
        &self,
        here: (usize, usize),
        radius_m: f64,
        ok: impl Fn((usize, usize)) -> bool,
    ) -> Option<(usize, usize)> {
        if ok(here) {
            return Some(here);
        }
        let r = (radius_m / self.gtm.cell_m()).ceil() as i64;
        let mut best: Option<(i64, (usize, usize))> = None;
        for dj in -r..=r {
            for di in -r..=r {
                let (i, j) = (here.0 as i64 + di, here.1 as i64 + dj);
                if i < 0
                    || j < 0
                    || i as usize >= self.gtm.width()
                    || j as usize >= self.gtm.height()
                {
                    continue;
                }
                let d = di * di + dj * dj;
                if d <= r * r && best.is_none_or(|(bd, _)| d < bd) && ok((i as usize, j as usize)) {
                    best = Some((d, (i as usize, j as usize)));
                }
            }
        }
        best.map(|b| b.1)
    }

    /// Waypoint and cue; `Some(reason)` for Stop & Scan.
    fn guide(
        &mut self,
        t_s: f64,
        tracking: TrackingState,
        position: Vector2<f64>,
        heading: f64,
        out: &mut NavOutput,
    ) -> Option<StopReason> {
        if tracking == TrackingState::Lost {
            return Some(StopReason::TrackingLost);
        }
        let goal = self.arrival_point(self.goal?);
        if (goal - position).norm() <= self.cues.config().arrive_m {
            out.cue = self.cues.arrive(t_s);
            return None;
        }
        if t_s < self.held_stop.0 {
            return Some(self.held_stop.1);
        }
        let map = MapView {
            gtm: &self.gtm,
            chamfer: &self.chamfer,
            weights: &self.weights,
            alert: &self.alert,
        };
        let (planner, cell_m) = (&self.planner, self.gtm.cell_m());
        let cost_to_goal = |c: (usize, usize)| planner.cost_to_goal(c).to_f64() * cell_m;
        let selection = self
            .waypoints
            .select(&map, &self.path, position, heading, &cost_to_goal);
        out.new_waypoint = selection == Selection::New;
        let Some(w) = self.waypoints.current() else {
            // Nothing confirmed ahead. If the plan leads off to the side,
            // turn the user to face it, so that the camera can look there
            // (the floor nearer than about 2 m is never in view); facing it
            // and still unsure: Stop & Scan.
            if let Some(toward) = self.path_direction_point(ORIENT_ALONG_M) {
                let theta = rotation_to(position, heading, toward);
                if theta.abs() >= self.cues.config().theta2_rad {
                    out.cue = self.cues.steer_predicted(theta, t_s);
                    if out.cue != Cue::Straight {
                        return None;
                    }
                }
            }
            return Some(StopReason::MapUnknownAhead);
        };
        out.waypoint = Some(w);
        let along = |a: f64| Vector2::new(a.cos(), a.sin());
        let facing_blocked = self
            .alert
            .obstacle_ahead(&self.gtm, position, along(heading));
        let theta = rotation_to(position, heading, w.at);
        // (After a veer, Straight: a turn now is a new turn, and the
        // sharp-turn and arc rules below apply.)
        let before = self.cues.current();
        // A turn that has brought the body to face an obstacle goes on
        // until it faces clear floor (`keep_turning`), but not when that
        // would carry the walking line past the clear directions into
        // another obstacle while ending now leaves it clear.
        let (gtm, alert) = (&self.gtm, &self.alert);
        out.cue = self
            .cues
            .steer_predicted_facing(theta, t_s, |turn, pending| {
                keep_turning(facing_blocked, heading, turn, pending, |a| {
                    alert.obstacle_ahead(gtm, position, along(a))
                })
            });
        // A sharp turn starting while the user walks: stop first, until
        // the user model stands, and then turn on the spot (an arc that
        // long passes what stands beside the user, below the view). So too
        // a new turn toward a waypoint inside the circle its arc would walk
        // (radius: turning speed over turn rate), which the arc never comes
        // nearer. Measured reason (course, 20 pairs x 2 seeds): all four
        // collisions ended such arcs, toward waypoints 0.02-0.2 m away
        // round a tight corner (one a 4 s loop into a wall); with the stop
        // first, none.
        let turning = matches!(out.cue, Cue::TurnLeft | Cue::TurnRight);
        let cue_config = *self.cues.config();
        let inside_arc = || {
            let arc_radius = cue_config.user_turn_speed_mps / cue_config.user_turn_rate_rps;
            (w.at - position).norm()
                < 2.0 * arc_radius * theta.abs().min(std::f64::consts::FRAC_PI_2).sin()
        };
        if turning
            && ((before == Cue::Straight && theta.abs() > SHARP_TURN_RAD)
                || (before != out.cue && inside_arc()))
        {
            let rest = self.cues.time_to_rest(t_s);
            if rest > cue_config.reaction_s + MOVING_REST_S {
                self.hold_stop(t_s + rest, StopReason::SharpTurn);
                return Some(StopReason::SharpTurn);
            }
        }
        // Walking on into something close is what the alert is for; turning
        // away from it is not stopped. Straight needs both the way the body
        // faces now and the walking line (the one the user will face once
        // the turns already cued have run out) clear.
        // Before the first step, one whole scan, facing the way (turned on
        // the spot to it): the camera sees neither the floor within about
        // 2 m nor, with the head up, what stands below it nearer than about
        // 1.5 m, and the first steps go through there.
        // The sweep is the hidden-floor scan's (below), and where it is no
        // shorter it counts as that scan too, for this place and
        // direction: another at once would see what this one saw (the
        // floor within about 1 m stays out of view, so such a scan runs to
        // its time limit). Measured (office, 20 pairs, seed 1): the
        // start's last Stop & Scan took 3.1 s on average for a 2 s scan,
        // the hidden-floor scan following it.
        let walking = heading + self.cues.last_pending_rotation();
        if out.cue == Cue::Straight
            && let Some(scan) = &mut self.start_scan
        {
            let until = match *scan {
                Some(until) => until,
                None => {
                    // (Where the user turns away from it before it ends,
                    // the next Straight brings a hidden-floor scan.)
                    let start_s = self.config.start_scan_s;
                    if self
                        .config
                        .hidden_floor_scan
                        .is_some_and(|h| start_s >= h.scan_s)
                    {
                        self.hidden_scan_at = Some((position, along(walking)));
                    }
                    *scan.insert(t_s + start_s)
                }
            };
            if t_s < until {
                return Some(StopReason::MapUnknownAhead);
            }
            self.start_scan = None;
        }
        if self.hidden_floor_scan(t_s, position, along(walking), out.cue == Cue::Straight) {
            return Some(StopReason::MapUnknownAhead);
        }
        if out.cue == Cue::Straight
            && (facing_blocked
                || self
                    .alert
                    .obstacle_ahead(&self.gtm, position, along(walking)))
        {
            self.hold_stop(t_s + self.config.alert_hold_s, StopReason::ObstacleAhead);
            return Some(StopReason::ObstacleAhead);
        }
        None
    }

    /// Whether the cue for a user at `position` walking along `forward` (a
    /// unit vector; `straight`: the cue is Straight) is held for a
    /// hidden-floor scan: one is configured, and either a scan runs (until
    /// the patch is seen or its time is up: the user comes to rest, and
    /// the head tilts down and sweeps), or the cue is Straight, a scan is
    /// due (the last started `every_m` away, or `turn_rad` from the
    /// walking direction: new floor ahead) and the floor ahead holds a
    /// hidden patch, which starts one.
    fn hidden_floor_scan(
        &mut self,
        t_s: f64,
        position: Vector2<f64>,
        forward: Vector2<f64>,
        straight: bool,
    ) -> bool {
        let Some(scan) = self.config.hidden_floor_scan else {
            return false;
        };
        if let Some(until) = self.hidden_scan_until {
            // A running scan holds whatever the cue, looking along its own
            // direction: a turn toward a new waypoint would point the head
            // away from the floor it scans, and the walk after it passes
            // that floor (office, Open-plan office -> Restroom, seed 1: a
            // scan cut after 0.1 s by a turn of 13 degrees, then Straight
            // past the unmapped bin's corner 3 mm from the body).
            let along = self.hidden_scan_at.map_or(forward, |(_, f)| f);
            if t_s < until && self.hidden_patch(scan, position, along) {
                return true;
            }
            self.hidden_scan_until = None;
            return false;
        }
        if !straight {
            return false;
        }
        let due = self.hidden_scan_at.is_none_or(|(at, along)| {
            (position - at).norm() >= scan.every_m || along.dot(&forward) < scan.turn_rad.cos()
        });
        if due && self.hidden_patch(scan, position, forward) {
            self.hidden_scan_at = Some((position, forward));
            self.hidden_scan_until = Some(t_s + self.cues.time_to_rest(t_s) + scan.scan_s);
            return true;
        }
        false
    }

    /// Whether the floor `scan.ahead_m` ahead of `position` along `forward`
    /// holds a hidden patch ([`HiddenFloor::patch_ahead`], the body's
    /// radius to each side).
    fn hidden_patch(
        &mut self,
        scan: HiddenFloorScan,
        position: Vector2<f64>,
        forward: Vector2<f64>,
    ) -> bool {
        let query = HiddenFloorQuery {
            position,
            forward,
            length_m: scan.ahead_m,
            half_width_m: self.config.body_radius_m,
            patch_cells: (scan.patch_m / self.gtm.cell_m()).round().max(1.0) as usize,
        };
        self.hidden_floor.patch_ahead(&self.gtm, &query).is_some()
    }

    /// Whether `cue`, given at `t_s` to a user at `position` whose body
    /// faces `heading`, leaves them a way to stop clear: the body's centre,
    /// moved as the user model predicts for the cue held for
    /// [`MOTION_HOLD_S`] and then Stop & Scan
    /// ([`CueGenerator::predict_motion`]), never comes nearer an obstacle
    /// than [`Navigator::motion_floor`] (the map's distance, interpolated
    /// between cells: [`ChamferMap::clearance_at`]). Outside the blocked
    /// band (where the plan never goes) that is the band's edge; a user
    /// already inside it (beside a wall after a slide, or placed there by
    /// a pose's error) may move along or away, not closer.
    ///
    /// Measured (course, 20 pairs, seed 1): holding the user to the
    /// inflation's margin instead (0.30 m then), 3 of the 20 runs stood still
    /// beside a chair or the water fountain until the time limit, every
    /// cue refused (a margin leaves the body's centre 0.1 m of the 0.7 m
    /// gaps there); relaxed to the plan's own clearance over the next 1.5
    /// m, the batch's first 2 runs did the same.
    fn motion_is_clear(&self, t_s: f64, position: Vector2<f64>, heading: f64, cue: Cue) -> bool {
        self.motion_is_clear_above(t_s, position, heading, cue, self.motion_floor())
    }

    /// [`Navigator::motion_is_clear`] with the least clearance `floor`, m.
    fn motion_is_clear_above(
        &self,
        t_s: f64,
        position: Vector2<f64>,
        heading: f64,
        cue: Cue,
        floor: f64,
    ) -> bool {
        if self.gtm.cell_of(position).is_none() {
            return true;
        }
        let (sin, cos) = heading.sin_cos();
        self.cues.predict_motion(t_s, cue, MOTION_HOLD_S, |d, _| {
            let p = position + Vector2::new(cos * d.x - sin * d.y, sin * d.x + cos * d.y);
            self.chamfer
                .clearance_at(&self.gtm, p)
                .is_some_and(|c| c >= floor)
        })
    }

    /// Gives the veer `away` at `t_s` ([`CueGenerator::veer`]) and notes it
    /// for the next frame, which may hold it ([`VEER_RELEASE_M`]).
    fn veer(&mut self, t_s: f64, away: Cue) -> Cue {
        self.veering = Some(away);
        self.cues.veer(t_s, away)
    }

    /// The turn away from the obstacle nearest a user at `position` facing
    /// `heading`: toward the side where the map's clearance, one cell to
    /// either side of the body's centre, is the larger; `None` where the
    /// two are equal (an obstacle dead ahead: no side is away) or off the
    /// map.
    fn veer_away(&self, position: Vector2<f64>, heading: f64) -> Option<Cue> {
        let left = self.gtm.cell_m() * Vector2::new(-heading.sin(), heading.cos());
        let on_left = self.chamfer.clearance_at(&self.gtm, position + left)?;
        let on_right = self.chamfer.clearance_at(&self.gtm, position - left)?;
        if on_left > on_right {
            Some(Cue::TurnLeft)
        } else if on_right > on_left {
            Some(Cue::TurnRight)
        } else {
            None
        }
    }

    /// Notes, for the user at `position`, the clearance the motion check
    /// holds their body's centre to inside the blocked band (`None`
    /// outside it): where they stood when they entered the band, or where
    /// they stand now if that is nearer by more than
    /// [`MOTION_TOLERANCE_M`] (the map moved the obstacle, or the user
    /// moved unlike the model). Fixed while the user stays in the band, so
    /// that the tolerance cannot creep them nearer frame by frame. Once per
    /// frame, before the check; the map's clearance at `position`, m
    /// (`None` off the map).
    fn note_band_reference(&mut self, position: Vector2<f64>) -> Option<f64> {
        let here = self.chamfer.clearance_at(&self.gtm, position)?;
        let edge = self.weights.blocked_within_m(self.gtm.cell_m());
        self.band_reference_m = (here < edge).then(|| {
            self.band_reference_m
                .filter(|&r| here >= r - MOTION_TOLERANCE_M)
                .unwrap_or(here)
        });
        Some(here)
    }

    /// For a user standing inside the blocked band (the map's clearance
    /// `here`, m, as [`Navigator::note_band_reference`] found it this
    /// frame) whose Straight is refused against the reference taken where
    /// they entered it: takes the reference again where they stand, if
    /// the Straight keeps within [`MOTION_TOLERANCE_M`] of that (a walk
    /// along the obstacle's face, not toward it) and the new reference is
    /// no nearer than [`BAND_RETAKE_LIMIT_M`] short of the band's edge;
    /// whether it did.
    /// (In a lane whose mapped middle lies 3-4 cm off the user's line, the
    /// reference taken at the mouth refused every Straight by a few
    /// millimetres, and the veer away and the turn back toward the
    /// waypoint alternated every 0.3 s for 22 s: course, Entrance -> Door
    /// 1, seed 2.) Only from rest: a walking user's refusals are answered
    /// by veers, and each take lets the user 1 cm nearer at most.
    fn retake_band_reference(
        &mut self,
        t_s: f64,
        position: Vector2<f64>,
        heading: f64,
        here: f64,
    ) -> bool {
        let Some(reference) = self.band_reference_m else {
            return false;
        };
        let edge = self.weights.blocked_within_m(self.gtm.cell_m());
        let retake = here < reference
            && here >= edge - BAND_RETAKE_LIMIT_M
            && self.cues.model_speed_at(t_s) <= VEER_WALKING_MPS
            && self.motion_is_clear_above(
                t_s,
                position,
                heading,
                Cue::Straight,
                here - MOTION_TOLERANCE_M,
            );
        if retake {
            self.band_reference_m = Some(here);
        }
        retake
    }

    /// The least clearance a cue's motion may bring the body's centre to,
    /// m: [`MOTION_TOLERANCE_M`] (the map's noise along a wall) short of
    /// the blocked band's edge, or of the user's reference inside it
    /// ([`Navigator::note_band_reference`]).
    fn motion_floor(&self) -> f64 {
        let edge = self.weights.blocked_within_m(self.gtm.cell_m());
        self.band_reference_m.unwrap_or(edge) - MOTION_TOLERANCE_M
    }

    /// The stall check: Straight for [`STALL_S`] (on every frame: a
    /// Straight another check turned into Stop & Scan breaks the count)
    /// without moving [`STALL_MOVE_M`] means something blocks the way that
    /// the map does not show in front (the user stands against it): the cue
    /// is Stop & Scan, held like a proximity alert, never a Straight that
    /// goes nowhere; and, unless the map already blocks where the user
    /// stands, the touch goes into the map ([`GlobalMap::bump`]), so that
    /// the plan leads away from what the body stands against.
    fn stalled(
        &mut self,
        t_s: f64,
        position: Vector2<f64>,
        heading: f64,
        cue: Cue,
    ) -> Option<StopReason> {
        if cue != Cue::Straight {
            self.straight_since = None;
            return None;
        }
        let (since, from) = *self.straight_since.get_or_insert((t_s, position));
        if (position - from).norm() > STALL_MOVE_M {
            self.straight_since = Some((t_s, position));
            return None;
        }
        if t_s - since < STALL_S {
            return None;
        }
        self.straight_since = None;
        self.hold_stop(t_s + self.config.alert_hold_s, StopReason::ObstacleAhead);
        // Standing within the blocked band of what is mapped, the stall is
        // explained by it (the body touches a mapped wall or chair); a bump
        // then would only wall the user in. (Not the inflation's wider
        // band: 0.35 m leaves the body 10 cm from the wall, and a stall
        // there is against something unmapped.)
        let explained = self
            .gtm
            .cell_of(position)
            .is_none_or(|(i, j)| self.chamfer.units(i, j) < self.weights.blocked_units());
        if !explained {
            self.bump = Some((position, heading));
        }
        Some(StopReason::ObstacleAhead)
    }

    /// Remembers a bump put in the map at `at`, facing `facing`. One where
    /// a bump was taken back before may not be taken back again: the body
    /// stood against something there twice.
    fn note_bump(&mut self, at: Vector2<f64>, facing: f64) {
        let retractable = !self
            .bumps
            .iter()
            .any(|b| b.retracted && (b.at - at).norm() <= SAME_BUMP_M);
        if self.bumps.len() == MAX_BUMPS {
            self.bumps.remove(0);
        }
        self.bumps.push(Bump {
            at,
            facing,
            retractable,
            retracted: false,
        });
    }

    /// Holds Stop & Scan until `until_s` for `reason`; a hold that ends
    /// later than the one in force replaces it (with its reason).
    fn hold_stop(&mut self, until_s: f64, reason: StopReason) {
        if until_s > self.held_stop.0 {
            self.held_stop = (until_s, reason);
        }
    }

    /// After [`NO_PATH_RETRACT_S`] of "no path", takes back (at the next
    /// mapping) the nearest bump within [`RETRACT_RADIUS_M`] of the user
    /// that may be: a touch is put in the map ahead of the body, but the
    /// body may have touched beside it, and then the bump can shut the way
    /// on. Measured reason: on the course (Exit door -> Water fountain,
    /// seed 1) the body's side met the end of the wall stub beside Door 2;
    /// the bump south of the user shut the 0.85 m passage there, and the
    /// user stood with "no path" for 75 s, until the time limit.
    fn retract_on_no_path(&mut self, t_s: f64, position: Vector2<f64>, stop: Option<StopReason>) {
        if stop != Some(StopReason::NoPath) {
            self.no_path_since = None;
            return;
        }
        let since = *self.no_path_since.get_or_insert(t_s);
        if t_s - since < NO_PATH_RETRACT_S || self.retract.is_some() {
            return;
        }
        let distance = |b: &Bump| (b.at - position).norm();
        let nearest = self
            .bumps
            .iter_mut()
            .filter(|b| b.retractable && !b.retracted && distance(b) <= RETRACT_RADIUS_M)
            .min_by(|a, b| distance(a).total_cmp(&distance(b)));
        if let Some(b) = nearest {
            b.retracted = true;
            self.retract = Some((b.at, b.facing));
            self.no_path_since = None;
        }
    }

    /// The centre of the path cell `along_m` metres along the path (its end
    /// if shorter).
    fn path_direction_point(&self, along_m: f64) -> Option<Vector2<f64>> {
        self.path_cell_along(along_m).map(|c| self.gtm.centre(c))
    }

    /// The path cell `along_m` metres along the path, counted in cells (its
    /// end if shorter; `None` if the path is the user's cell alone).
    fn path_cell_along(&self, along_m: f64) -> Option<(usize, usize)> {
        let cells = (along_m / self.gtm.cell_m()).round() as usize;
        let k = cells.min(self.path.len().checked_sub(1)?);
        (k > 0).then(|| self.path[k])
    }

    /// The stuck clock, once per frame with the cue given: turns and
    /// obstacle stops (not the start scan or other waits for the map) that
    /// leave the user within [`STUCK_MOVE_M`] of where the clock started
    /// add up; after [`NavigatorConfig::penalise_stuck_s`] of them, the
    /// path's cell [`PENALTY_ALONG_M`] on is penalised at the next mapping
    /// (the plan then goes another way if there is one; if not, the same
    /// way, and the clock starts again). No path, lost tracking or
    /// arrival stops the clock.
    /// `since_last_s`: the time since the previous frame, s (`None` on the
    /// first).
    fn note_stuck(
        &mut self,
        since_last_s: Option<f64>,
        position: Vector2<f64>,
        cue: Cue,
        stop: Option<StopReason>,
    ) {
        let Some(limit_s) = self.config.penalise_stuck_s else {
            return;
        };
        let counts = matches!(cue, Cue::TurnLeft | Cue::TurnRight)
            || stop == Some(StopReason::ObstacleAhead);
        let ends = cue == Cue::Arrived
            || matches!(stop, Some(StopReason::NoPath | StopReason::TrackingLost));
        if ends {
            self.stuck = None;
            return;
        }
        let (from, mut counted) = self.stuck.unwrap_or((position, 0.0));
        if (position - from).norm() > STUCK_MOVE_M {
            self.stuck = Some((position, 0.0));
            return;
        }
        if counts {
            counted += since_last_s.map_or(0.0, |dt| dt.clamp(0.0, MAX_STUCK_STEP_S));
        }
        self.stuck = Some((from, counted));
        if counted >= limit_s {
            self.stuck = None;
            self.penalty = self.path_cell_along(PENALTY_ALONG_M);
        }
    }
}

/// A touch put in the map ([`GlobalMap::bump`]).
#[derive(Debug, Clone, Copy)]
struct Bump {
    /// Where the body stood, building frame, m.
    at: Vector2<f64>,
    /// Where it faced, rad.
    facing: f64,
    /// Whether "no path" may take it back.
    retractable: bool,
    /// Whether it was taken back.
    retracted: bool,
}

/// How far the user must move for the stuck clock to start again, m.
pub const STUCK_MOVE_M: f64 = 0.3;

/// The most one frame adds to the stuck clock, s (dropped frames).
const MAX_STUCK_STEP_S: f64 = 0.1;

/// How far along the path a stuck user's penalty is centred, m: past the
/// body, in the gap it could not be cued into.
pub const PENALTY_ALONG_M: f64 = 0.5;

/// The radius of a stuck user's penalty, m (0.2 to 0.8 m along the path).
pub const PENALTY_RADIUS_M: f64 = 0.3;

/// Bumps remembered, at most (the oldest is forgotten).
pub const MAX_BUMPS: usize = 16;

/// "No path" this long takes a bump back, s (one and a half of the
/// walker's head sweeps: long enough for the camera to have cleared what
/// it can see).
pub const NO_PATH_RETRACT_S: f64 = 3.0;

/// Bumps this near the user may be taken back, m.
pub const RETRACT_RADIUS_M: f64 = 2.0;

/// A bump this near one taken back is the same touch again, m.
pub const SAME_BUMP_M: f64 = 0.3;

/// Whether `turn` (Turn left or right), about to end with the body facing
/// `heading` (rad) and `pending` rad still to come (counter-clockwise),
/// must go on, given
/// whether the proximity alert fires for a walking line at an angle
/// (`blocked`): while the body faces an obstacle (`facing_blocked`) the
/// turn goes on until it faces clear floor (a user quicker than the model
/// would stop turning sooner and walk into it), unless ending the turn now
/// leaves the walking line clear and going on would not: the body faces
/// clear floor first at the next clear angle in `turn`'s direction (every
/// [`CLEAR_FACING_STEP_RAD`], up to a quarter turn), and the rotation still
/// to come carries the walking line on past it. In a gap whose clear
/// directions span less than that rotation (about 23 degrees at the user
/// model's rates) such a turn always overshoots, the alert stops the user,
/// the next turn overshoots back, and so on: on the course, Entrance ->
/// Exit door, seed 3, 30 s of it in the 0.6 m gap between the chair and
/// the north wall. Ended now, the alert stops the user (the body still
/// faces the obstacle), and the stop leaves them facing the clear line.
fn keep_turning(
    facing_blocked: bool,
    heading: f64,
    turn: Cue,
    pending: f64,
    blocked: impl Fn(f64) -> bool,
) -> bool {
    if !facing_blocked {
        return false;
    }
    if blocked(heading + pending) {
        return true;
    }
    // The turn goes on its own way (just after a flip, the rotation still
    // to come may point the old way).
    let step = match turn {
        Cue::TurnLeft => CLEAR_FACING_STEP_RAD,
        Cue::TurnRight => -CLEAR_FACING_STEP_RAD,
        _ => return true,
    };
    let steps = (std::f64::consts::FRAC_PI_2 / CLEAR_FACING_STEP_RAD).round() as usize;
    match (1..=steps)
        .map(|k| heading + k as f64 * step)
        .find(|&a| !blocked(a))
    {
        Some(clear) => !blocked(clear + pending),
        None => true,
    }
}

/// The step in which the navigator, deciding whether a turn facing an
/// obstacle goes on, looks for the first clear facing in the turn's
/// direction, rad (2 degrees: a frame's turn at 60 deg/s).
pub const CLEAR_FACING_STEP_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;

/// How much nearer an obstacle a cue's predicted motion may bring the
/// body's centre than the motion check's reference (the blocked band's
/// edge, or where the user entered the band), m: the mapped face of a
/// straight wall wanders by a fraction of a cell along it.
pub const MOTION_TOLERANCE_M: f64 = 0.01;

/// Where a standing user's Straight is refused against the band reference
/// taken where they entered the blocked band, the reference is taken again
/// where they stand, but no nearer an obstacle than this short of the
/// band's edge, m: with [`MOTION_TOLERANCE_M`], the motion check's floor
/// then stays 3 cm inside the band at most.
pub const BAND_RETAKE_LIMIT_M: f64 = 0.02;

/// A veer away from a refused Straight, given to a walking user, goes on,
/// frame after frame, until Straight clears the motion check's floor by
/// this much, m (or, where the user is nearer than that, brings them no
/// nearer). (From rest a veer turns the user on the spot, and a Straight
/// that moves the body 2 cm before it can stop may never clear more.)
/// Ended as soon as Straight cleared the floor at all, the veer lasted a
/// frame: the rotation it had started made the next frame's Straight
/// clear, the one after was refused again, and the cue flickered between
/// Straight and the veer at 15 Hz (office, Elevator -> Room 101A, seed 1:
/// 20 changes in 0.9 s walking along a corridor's wall at 0.30-0.33 m).
pub const VEER_RELEASE_M: f64 = 0.02;

/// The user model walks faster than this, m/s, for [`VEER_RELEASE_M`] to
/// hold a veer (a turn slows a walking user to 0.3 m/s, not below).
pub const VEER_WALKING_MPS: f64 = 0.1;

/// A user model that needs longer than its reaction time plus this to
/// stand still is moving, s.
pub const MOVING_REST_S: f64 = 0.1;

/// How long a cue is assumed held before a later one can change it, s: the
/// watchdog's patience ([`CUE_TIMEOUT_S`]), the longest a Straight can be
/// felt after its frame when the frames behind it are dropped or late.
/// Measured (office, Kitchen -> Restroom, 20 % of the frames dropped and
/// 10 % 200 ms late): at two frames (67 ms), the Stop & Scan that the
/// check gave 0.5 m before a door's jamb reached the user 0.1 s late, and
/// the user, walking at 0.9 m/s, met the jamb.
pub const MOTION_HOLD_S: f64 = CUE_TIMEOUT_S;

/// The default of [`NavigatorConfig::plan_work_per_frame`]: open-list
/// entries a D* Lite repair may take per frame (expanded or dropped as
/// stale; about 0.3 us each on this VM); a repair that needs more carries
/// on over the next frames (at most [`MAX_REPAIR_FRAMES`]) while the user
/// follows the last path.
///
/// Measured 2026-12-22 (`trials`, 20 pairs per building, seed 1, estimated
/// pose, two runs at a time on the 2 cores), after D* Lite stopped pushing
/// superseded entries again: the largest repairs (about 1.5 % of the
/// frames) then carry on to a second frame, and the whole pipeline's p99
/// per run is 8.1-8.4 ms median, 9.0 ms at worst (unbounded, one run at a
/// time pinned to one core: 10.7-11.5 ms); the trips are no worse (course
/// 20 of 20 arrived, 1 collision, 36.7 s, as unbounded; office 20 of 20, 0
/// collisions, 39.6 s against 40.9). At 3000 entries, before that change,
/// a repair was pending on 10-20 % of the frames, the course had 3
/// collisions and office trips took 43.2 s: too small.
pub const PLAN_WORK_PER_FRAME: usize = 12_000;

/// A D* Lite repair left unfinished on this many frames in a row runs to
/// the end on the next: new map changes on every frame (a walking user's
/// camera sees new cells on each) can otherwise keep a bounded repair from
/// ever finishing, and the user would follow an ever older path.
pub const MAX_REPAIR_FRAMES: usize = 3;

/// How far along the last path the user's cell is looked for, cells.
pub const REUSE_WINDOW: usize = 40;

/// Makes the last path start at `start` so the user can follow it while a
/// repair is unfinished: the part already walked is dropped (up to the
/// user's cell, or the furthest cell next to it, within [`REUSE_WINDOW`]
/// cells; then the user's cell is put first), and the path ends before its
/// first cell that is now blocked. `false` when that leaves nothing to
/// follow (the user left the path, or it is blocked at once): the repair
/// must then be finished now.
pub fn reuse_path(
    path: &mut Vec<(usize, usize)>,
    start: (usize, usize),
    blocked: impl Fn(usize, usize) -> bool,
) -> bool {
    let near = |c: &(usize, usize)| c.0.abs_diff(start.0) <= 1 && c.1.abs_diff(start.1) <= 1;
    let window = path.len().min(REUSE_WINDOW);
    let k = path[..window]
        .iter()
        .position(|&c| c == start)
        .or_else(|| path[..window].iter().rposition(near));
    let Some(k) = k else {
        return false;
    };
    path.drain(..k);
    if path[0] != start {
        path.insert(0, start);
    }
    if let Some(b) = path.iter().skip(1).position(|&(i, j)| blocked(i, j)) {
        path.truncate(b + 1);
    }
    path.len() >= 2
}

/// Length of an 8-connected path, cells (diagonal steps sqrt 2).
fn path_length_cells(path: &[(usize, usize)]) -> f64 {
    let diagonal = path
        .windows(2)
        .filter(|w| w[0].0 != w[1].0 && w[0].1 != w[1].1)
        .count();
    let straight = path.len().saturating_sub(1) - diagonal;
    straight as f64 + diagonal as f64 * std::f64::consts::SQRT_2
}

/// How far from a blocked goal the plan may end instead, m: the body radius
/// and a wall's worth of pose drift (a POI at a door or a counter is reached
/// when the user stands in front of it).
pub const GOAL_SNAP_M: f64 = 0.75;

/// How far from the user the plan may start when the user's own cell is
/// blocked, m (twice the body radius).
pub const START_SNAP_M: f64 = 0.5;

/// How far beyond the edge of the cell the user stood in at the last plan
/// the user may stand and still count as standing in it, m: ten times the
/// estimate's jitter standing still (about 1 mm), a fifth of a 5 cm cell.
pub const USER_CELL_HYSTERESIS_M: f64 = 0.01;

/// Straight for this long without moving means blocked, s (a walking
/// person covers a metre in that time).
const STALL_S: f64 = 1.5;

/// Movement that is not a stall, m.
const STALL_MOVE_M: f64 = 0.15;

/// How far along the path the user is turned to face when nothing ahead is
/// confirmed yet, m.
const ORIENT_ALONG_M: f64 = 1.5;

fn ms(a: Instant, b: Instant) -> f64 {
    (b - a).as_secs_f64() * 1e3
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::world_from_camera;
    use crate::sim::scene::LevelScene;
    use crate::sim::walker::{Walker, WalkerParams};
    use wayfinder_api::building::Building;

    fn blank(k: &Intrinsics) -> (Vec<u8>, Vec<u16>) {
        (vec![0; 3 * k.pixel_count()], vec![0; k.pixel_count()])
    }

    /// Steps a navigator on the same frame, posed, 30 times a second.
    fn stepper<'a>(
        rgb: &'a [u8],
        depth: &'a [u16],
        pose: Isometry3<f64>,
    ) -> impl FnMut(&mut Navigator) -> NavOutput + 'a {
        let mut t = 0.0;
        move |nav| {
            t += 1.0 / 30.0;
            nav.step(&posed(t, rgb, depth, pose))
        }
    }

    /// A frame at `t_s` with its pose given (the odometry's output
    /// replaced).
    fn posed<'a>(t_s: f64, rgb: &'a [u8], depth: &'a [u16], pose: Isometry3<f64>) -> NavFrame<'a> {
        NavFrame {
            t_s,
            rgb,
            depth,
            depth_scale: 5000.0,
            gyro_cur_from_prev: None,
            accel_mps2: None,
            pose_override: Some(pose),
        }
    }

    /// An estimate tilted 3 degrees and 10 cm high sees the true floor as
    /// a tilted plane; the levelling computed from that plane puts the
    /// estimate's vertical and height back on the truth's, and a gain of
    /// one half goes half of the way.
    #[test]
    fn the_floor_found_levels_a_tilted_high_estimate() {
        let truth = world_from_camera(Vector3::new(4.0, 3.0, 1.6), 0.7, 15f64.to_radians(), 0.0);
        let at = truth.translation.vector;
        let error = Translation3::new(0.0, 0.0, 0.1)
            * Translation3::from(at)
            * UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 0.0)),
                3f64.to_radians(),
            )
            * Translation3::from(-at);
        let estimate = error * truth;
        // The true floor (z = 0) as the estimate maps it: z = a dx + b dy + c
        // about the estimated camera.
        let seen = |x: f64, y: f64| error * nalgebra::Point3::new(x, y, 0.0);
        let (p, q, r) = (seen(3.0, 2.0), seen(6.0, 2.5), seen(4.5, 5.0));
        let n = (q - p).cross(&(r - p));
        let e = estimate.translation.vector;
        let (a, b) = (-n.x / n.z, -n.y / n.z);
        let c = p.z + a * (e.x - p.x) + b * (e.y - p.y);
        let up_error = |pose: &Isometry3<f64>| {
            (pose.rotation.inverse() * Vector3::z())
                .angle(&(truth.rotation.inverse() * Vector3::z()))
                .to_degrees()
        };
        assert!((up_error(&estimate) - 3.0).abs() < 1e-6);
        let levelled = floor_levelling(&estimate, [a, b, c], 1.0) * estimate;
        assert!(up_error(&levelled) < 1e-6, "{} deg", up_error(&levelled));
        let height = levelled.translation.z - truth.translation.z;
        assert!(height.abs() < 1e-9, "{height} m");
        let half = floor_levelling(&estimate, [a, b, c], 0.5) * estimate;
        assert!(
            (up_error(&half) - 1.5).abs() < 0.01,
            "{} deg",
            up_error(&half)
        );
    }

    /// The pipeline's own estimate, started 3 degrees tilted, 8 cm high
    /// and 3 degrees off in heading before the office's walls, the camera
    /// still: the floor and the walls pull it back onto the truth, and with
    /// both corrections off it stays where it started.
    #[test]
    fn the_floor_and_the_walls_pull_a_wrong_start_back_onto_the_truth() {
        use crate::sim::render::{RenderSettings, Renderer};
        let building = wayfinder_api::samples::load("office")
            .expect("sample")
            .expect("valid");
        let level = crate::sim::scene::LevelScene::new(&building.levels[0]);
        let truth = crate::sim::recording::walk_poses(&building, &level, 600).expect("poses")[40];
        let k = Intrinsics::simulated_fr1();
        let settings = RenderSettings {
            seed: 1,
            frame: 0,
            noisy: true,
        };
        let frame = Renderer::render_once(&level, k, &truth, &settings);
        let deg3 = 3f64.to_radians();
        let wrong = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), deg3)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), deg3);
        let start = Translation3::new(0.0, 0.0, 0.08)
            * Isometry3::rotation_wrt_point(wrong, truth.translation.vector.into())
            * truth;
        // (tilt, degrees; height, m; heading, degrees) off the truth after
        // three seconds of frames.
        let errors = |config: NavigatorConfig| {
            let mut nav = Navigator::new(config, k, level.size_m, start);
            let mut pose = start;
            for i in 0..90 {
                pose = nav
                    .step(&NavFrame {
                        t_s: i as f64 / 30.0,
                        rgb: &frame.rgb,
                        depth: &frame.depth,
                        depth_scale: 5000.0,
                        gyro_cur_from_prev: None,
                        accel_mps2: None,
                        pose_override: None,
                    })
                    .pose;
            }
            let up = |p: &Isometry3<f64>| p.rotation.inverse() * Vector3::z();
            (
                up(&pose).angle(&up(&truth)).to_degrees(),
                pose.translation.z - truth.translation.z,
                crate::angle::wrap_angle(camera_heading(&pose) - camera_heading(&truth))
                    .to_degrees(),
            )
        };
        let (tilt, height, heading) = errors(NavigatorConfig::default());
        assert!(
            tilt < 0.5 && height.abs() < 0.02 && heading.abs() < 1.0,
            "corrected: tilt {tilt:.2} deg, height {height:.3} m, heading {heading:.2} deg"
        );
        let (tilt, height, heading) = errors(NavigatorConfig {
            heading_from_walls: None,
            floor_levelling_gain: None,
            ..NavigatorConfig::default()
        });
        assert!(
            tilt > 2.5 && height > 0.06 && heading.abs() > 2.5,
            "uncorrected: tilt {tilt:.2} deg, height {height:.3} m, heading {heading:.2} deg"
        );
    }

    /// A navigator at (5, 5) facing +x, without the start scan (tested on
    /// its own: the other tests are about what comes after it).
    fn navigator() -> (Navigator, Intrinsics, Isometry3<f64>) {
        navigator_with(NavigatorConfig {
            start_scan_s: 0.0,
            ..NavigatorConfig::default()
        })
    }

    fn navigator_with(config: NavigatorConfig) -> (Navigator, Intrinsics, Isometry3<f64>) {
        let k = Intrinsics::simulated_fr1();
        let pose = world_from_camera(Vector3::new(5.0, 5.0, 1.6), 0.0, 15f64.to_radians(), 0.0);
        (Navigator::new(config, k, [20.0, 10.0], pose), k, pose)
    }

    #[test]
    fn without_a_goal_or_a_pose_the_cue_is_stop_and_scan_with_the_reason() {
        let (mut nav, k, _) = navigator();
        let (rgb, depth) = blank(&k);
        let frame = NavFrame {
            t_s: 0.0,
            rgb: &rgb,
            depth: &depth,
            depth_scale: 5000.0,
            gyro_cur_from_prev: None,
            accel_mps2: None,
            pose_override: None,
        };
        // A blank image has no features: tracking is lost, and says so.
        let out = nav.step(&frame);
        assert_eq!(out.tracking, TrackingState::Lost);
        assert_eq!(
            (out.cue, out.stop),
            (Cue::StopScan, Some(StopReason::TrackingLost))
        );
        nav.set_goal(Vector2::new(15.0, 5.0));
        let out = nav.step(&NavFrame {
            t_s: 0.033,
            ..frame
        });
        assert_eq!(
            (out.cue, out.stop),
            (Cue::StopScan, Some(StopReason::TrackingLost))
        );
        assert_eq!(nav.global_map().updates(), 0, "lost frames are not mapped");
    }

    #[test]
    fn shared_floor_makes_plans_cheaper_and_a_shared_wall_blocks_nothing() {
        use wayfinder_api::map_tiles::{TILE_CELLS, Tile, TileId};
        let (mut nav, k, pose) = navigator();
        // Small enough that the shared floor's repair takes frames.
        let budget = 3000;
        nav.config.plan_work_per_frame = Some(budget);
        let (rgb, depth) = blank(&k);
        nav.set_goal(Vector2::new(15.0, 5.0));
        let mut step = stepper(&rgb, &depth, pose);
        let unknown = step(&mut nav).path_cost_m.expect("unknown is passable");
        // Others walked the whole level: free floor in the shared map.
        let rule = *nav.global_map().rule();
        let floor = |tx: u32| {
            let mut tile = Tile::unknown(TileId { tx, ty: 0 });
            tile.cells.fill(rule.min);
            tile
        };
        assert!(nav.merge_shared(&floor(0)) > 0 && nav.merge_shared(&floor(1)) > 0);
        let first = step(&mut nav);
        // The repair is more than a frame's budget: meanwhile the last path
        // (and its cost) is followed.
        assert!(first.expanded <= budget, "{}", first.expanded);
        assert_eq!(first.path_cost_m, Some(unknown));
        let mut settle = |nav: &mut Navigator| {
            let first = step(nav).path_cost_m;
            (0..60).fold(first, |_, _| step(nav).path_cost_m)
        };
        let known = settle(&mut nav).expect("a plan");
        assert!(
            known < 0.6 * unknown,
            "shared floor plans cheaper: {known:.2} vs {unknown:.2} m"
        );
        // 10 m, plus the cells under the user: seen by its own footprint,
        // not yet free, so at the unknown cost.
        assert!((10.0..11.0).contains(&known), "{known:.2}");
        // A shared wall across the way (column x = 10 m) is no obstacle
        // here until seen: the plan goes on, at the unknown cost there.
        let mut wall = floor(0);
        for j in 0..TILE_CELLS {
            wall.cells[j * TILE_CELLS + 200] = rule.max;
        }
        nav.merge_shared(&wall);
        assert!(!nav.global_map().is_obstacle(200, 100));
        let through = settle(&mut nav).expect("not blocked");
        assert!(through >= known && through < unknown, "{through:.2}");
    }

    #[test]
    fn a_bounded_repair_left_unfinished_for_long_runs_to_the_end() {
        use wayfinder_api::map_tiles::{Tile, TileId};
        let (mut nav, k, pose) = navigator();
        let budget = 20;
        nav.config.plan_work_per_frame = Some(budget);
        let (rgb, depth) = blank(&k);
        nav.set_goal(Vector2::new(15.0, 5.0));
        let mut step = stepper(&rgb, &depth, pose);
        let unknown = step(&mut nav).path_cost_m.expect("unknown is passable");
        let mut floor = Tile::unknown(TileId { tx: 0, ty: 0 });
        floor.cells.fill(nav.global_map().rule().min);
        assert!(nav.merge_shared(&floor) > 0);
        // The repair needs 9 budgets: the last path is followed on
        // MAX_REPAIR_FRAMES frames (8 without the limit), then the repair
        // runs to the end.
        let mut pending = 0;
        let finished = loop {
            let out = step(&mut nav);
            if !out.repair_pending {
                break out;
            }
            assert!(out.expanded <= budget, "{}", out.expanded);
            assert_eq!(out.path_cost_m, Some(unknown), "the last path's cost");
            pending += 1;
        };
        assert_eq!(pending, MAX_REPAIR_FRAMES);
        assert!(finished.path_cost_m.expect("a plan") < unknown);
    }

    #[test]
    fn a_camera_that_sees_nothing_never_says_straight() {
        // The pose is known but the depth is empty (a covered or broken
        // camera): the plan goes through unknown cells, and no waypoint is
        // confirmed, so the cue is Stop & Scan, not a direction.
        let (mut nav, k, pose) = navigator();
        let (rgb, depth) = blank(&k);
        nav.set_goal(Vector2::new(15.0, 5.0));
        for i in 0..30 {
            let out = nav.step(&posed(i as f64 / 30.0, &rgb, &depth, pose));
            assert!(out.path_cost_m.is_some(), "unknown cells are passable");
            // The plan's length: no shorter than the straight line, and
            // less than its cost through unknown cells.
            let (len, cost) = (out.path_m.expect("length"), out.path_cost_m.expect("cost"));
            let line = (Vector2::new(15.0, 5.0) - pose.translation.vector.xy()).norm();
            assert!(
                len >= line - 0.1 && len < cost,
                "{len:.2} m, line {line:.2}, cost {cost:.2}"
            );
            assert_eq!(
                (out.cue, out.stop),
                (Cue::StopScan, Some(StopReason::MapUnknownAhead)),
                "frame {i}"
            );
        }
    }

    /// A navigator at (5, 5) facing +x on known floor (y 2-8 m) with
    /// `obstacles` mapped, and blank images to step it with.
    fn on_known_floor(
        obstacles: &[Vector2<f64>],
    ) -> (Navigator, Vec<u8>, Vec<u16>, Isometry3<f64>) {
        on_known_floor_with(navigator(), obstacles)
    }

    /// [`on_known_floor`] with neither the start scan nor hidden-floor
    /// scans: a user already under way.
    fn on_known_floor_without_scans(
        obstacles: &[Vector2<f64>],
    ) -> (Navigator, Vec<u8>, Vec<u16>, Isometry3<f64>) {
        let config = NavigatorConfig {
            start_scan_s: 0.0,
            hidden_floor_scan: None,
            ..NavigatorConfig::default()
        };
        on_known_floor_with(navigator_with(config), obstacles)
    }

    /// The centres of a block of `cols` x `rows` mapped cells, 5 cm
    /// apart, the first at `first`.
    fn cell_block(first: Vector2<f64>, cols: usize, rows: usize) -> Vec<Vector2<f64>> {
        (0..rows)
            .flat_map(|j| (0..cols).map(move |i| first + Vector2::new(i as f64, j as f64) * 0.05))
            .collect()
    }

    /// Observes free, 10 times each, the cells of the known-floor band
    /// (x 0-20 m, y 2-8 m) that `which` picks.
    fn observe_free(nav: &mut Navigator, which: impl Fn(usize, usize) -> bool) {
        let miss = nav.gtm.rule().miss;
        for j in 40..160 {
            for i in 0..400 {
                if which(i, j) {
                    for _ in 0..10 {
                        nav.gtm.observe(i, j, miss);
                    }
                }
            }
        }
    }

    fn on_known_floor_with(
        (mut nav, k, pose): (Navigator, Intrinsics, Isometry3<f64>),
        obstacles: &[Vector2<f64>],
    ) -> (Navigator, Vec<u8>, Vec<u16>, Isometry3<f64>) {
        let (rgb, depth) = blank(&k);
        nav.gtm.begin_update();
        observe_free(&mut nav, |_, _| true);
        let hit = nav.gtm.rule().hit;
        for &p in obstacles {
            let (i, j) = nav.gtm.cell_of(p).expect("inside");
            for _ in 0..20 {
                nav.gtm.observe(i, j, hit);
            }
        }
        nav.chamfer.update(&nav.gtm);
        nav.weights.update(&nav.gtm, &nav.chamfer);
        (nav, rgb, depth, pose)
    }

    /// The cue and stop reason of `frames` frames at 30 Hz from t = 0, the
    /// user standing at `pose`.
    fn cues_standing(
        nav: &mut Navigator,
        (rgb, depth): (&[u8], &[u16]),
        pose: Isometry3<f64>,
        frames: usize,
    ) -> Vec<(Cue, Option<StopReason>)> {
        (0..frames)
            .map(|f| {
                let out = nav.step(&posed(f as f64 / 30.0, rgb, depth, pose));
                (out.cue, out.stop)
            })
            .collect()
    }

    /// A navigator on known floor (y 2-8 m) with `obstacles` mapped, the
    /// goal 10 m straight ahead, stepped for 5 s by a user who never moves
    /// (standing against something): the cues, and the frame of the stall.
    fn stand_on_straight(
        obstacles: &[Vector2<f64>],
    ) -> (Navigator, Vec<(Cue, Option<StopReason>)>, usize) {
        let (mut nav, rgb, depth, pose) = on_known_floor(obstacles);
        nav.set_goal(Vector2::new(15.0, 5.0));
        let cues = cues_standing(&mut nav, (&rgb, &depth), pose, 150);
        let stall = cues
            .iter()
            .position(|c| c.1 == Some(StopReason::ObstacleAhead))
            .expect("the stall is noticed");
        // Straight first, for the stall time.
        assert!(
            cues[..stall].iter().all(|c| c.0 == Cue::Straight),
            "{cues:?}"
        );
        assert!((stall as f64 / 30.0 - STALL_S).abs() < 0.1, "{stall}");
        (nav, cues, stall)
    }

    /// A wall of mapped cells across the floor at `x` (y 3-7 m).
    fn wall_across(x: f64) -> Vec<Vector2<f64>> {
        (0..80)
            .map(|k| Vector2::new(x, 3.0 + k as f64 * 0.05))
            .collect()
    }

    #[test]
    fn the_first_scan_comes_once_the_user_faces_the_way() {
        // The goal is to the left: the user is turned on the spot first,
        // and the scan (Stop & Scan, the way not yet seen) comes facing the
        // way, before the first step; the head turns as the user model
        // turns the body.
        let (mut nav, rgb, depth, pose) =
            on_known_floor_with(navigator_with(NavigatorConfig::default()), &[]);
        nav.set_goal(Vector2::new(5.0, 7.5));
        let cues: Vec<_> = (0..180)
            .map(|f| {
                let t = 10.0 + f as f64 / 30.0;
                let yaw = nav.cues.model_rotation(10.0, t);
                let mut turned = pose;
                turned.rotation =
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * pose.rotation;
                let out = nav.step(&posed(t, &rgb, &depth, turned));
                (out.cue, out.stop)
            })
            .collect();
        let scan = (Cue::StopScan, Some(StopReason::MapUnknownAhead));
        assert_eq!(cues[0], (Cue::TurnLeft, None), "{cues:?}");
        let first_scan = cues.iter().position(|c| *c == scan).expect("a scan");
        let first_step = cues
            .iter()
            .position(|c| c.0 == Cue::Straight)
            .expect("a step");
        assert!(first_scan < first_step, "{cues:?}");
        assert!(
            cues[first_scan..first_scan + 60].iter().all(|c| *c == scan),
            "{cues:?}"
        );
        // (Until the stall check notices the user never walks.)
        assert!(
            cues[first_step..first_step + 30]
                .iter()
                .all(|c| c.0 == Cue::Straight),
            "{cues:?}"
        );
    }

    #[test]
    fn a_new_destination_starts_with_one_whole_scan() {
        let (mut nav, rgb, depth, pose) =
            on_known_floor_with(navigator_with(NavigatorConfig::default()), &[]);
        nav.set_goal(Vector2::new(15.0, 5.0));
        let cues: Vec<_> = (0..90)
            .map(|f| {
                let out = nav.step(&posed(10.0 + f as f64 / 30.0, &rgb, &depth, pose));
                (out.cue, out.stop)
            })
            .collect();
        // The first 2 s: Stop & Scan, the way ahead not yet seen; then the
        // way (straight ahead, on known floor): Straight.
        assert!(
            cues[..60]
                .iter()
                .all(|c| *c == (Cue::StopScan, Some(StopReason::MapUnknownAhead))),
            "{cues:?}"
        );
        assert!(cues[61..].iter().all(|c| c.0 == Cue::Straight), "{cues:?}");
        // A new destination scans again.
        nav.set_goal(Vector2::new(15.0, 6.0));
        let out = nav.step(&posed(14.0, &rgb, &depth, pose));
        assert_eq!(out.stop, Some(StopReason::MapUnknownAhead));
    }

    /// Floor no frame has seen, the footprint of a bin (x 5.4-5.8 m, y
    /// 4.8-5.2 m) 0.4 m ahead of the user at (5, 5) on otherwise known
    /// floor, the goal 10 m straight ahead: the cues for `frames` frames,
    /// with the patch seen (observed free) from frame `seen_at` on.
    fn cues_before_hidden_floor(
        (start_scan_s, scan): (f64, Option<HiddenFloorScan>),
        frames: usize,
        seen_at: usize,
        replan_at: usize,
    ) -> Vec<(Cue, Option<StopReason>)> {
        let (mut nav, k, pose) = navigator_with(NavigatorConfig {
            start_scan_s,
            hidden_floor_scan: scan,
            ..NavigatorConfig::default()
        });
        let (rgb, depth) = blank(&k);
        nav.gtm.begin_update();
        let bin = |i: usize, j: usize| (108..116).contains(&i) && (96..104).contains(&j);
        observe_free(&mut nav, |i, j| !bin(i, j));
        nav.set_goal(Vector2::new(15.0, 5.0));
        (0..frames)
            .map(|f| {
                if f == replan_at {
                    // The plan turns 40 degrees left (a new goal, the
                    // scans' state kept): the cue becomes a turn.
                    let kept = (nav.start_scan, nav.hidden_scan_at, nav.hidden_scan_until);
                    nav.set_goal(Vector2::new(8.0, 7.5));
                    (nav.start_scan, nav.hidden_scan_at, nav.hidden_scan_until) = kept;
                }
                if f == seen_at {
                    observe_free(&mut nav, bin);
                }
                let out = nav.step(&posed(10.0 + f as f64 / 30.0, &rgb, &depth, pose));
                (out.cue, out.stop)
            })
            .collect()
    }

    #[test]
    fn floor_no_frame_has_seen_ahead_holds_a_scan_until_it_is_seen_or_the_scan_is_over() {
        let scan = (Cue::StopScan, Some(StopReason::MapUnknownAhead));
        let config = HiddenFloorScan::default();
        // Never seen: the whole scan (the user already stands: the
        // reaction time, then the sweep), then on: one scan per place, not
        // a user held there for good.
        let cues = cues_before_hidden_floor((0.0, Some(config)), 90, usize::MAX, usize::MAX);
        let scan_s = CueConfig::default().reaction_s + config.scan_s;
        let frames = (scan_s * 30.0).round() as usize;
        assert!(cues[..frames - 1].iter().all(|c| *c == scan), "{cues:?}");
        assert!(
            cues[frames + 1..frames + 40]
                .iter()
                .all(|c| c.0 == Cue::Straight),
            "{cues:?}"
        );
        // Seen at frame 15 (the head tilted down): the scan ends there
        // (Straight until the stall check's 1.5 s: the test's user does
        // not move).
        let cues = cues_before_hidden_floor((0.0, Some(config)), 90, 15, usize::MAX);
        assert!(cues[..15].iter().all(|c| *c == scan), "{cues:?}");
        assert!(
            cues[15..55].iter().all(|c| c.0 == Cue::Straight),
            "{cues:?}"
        );
        // A turn cued during the scan does not end it (the head would
        // leave the floor it scans); the turn comes when the scan is over.
        let cues = cues_before_hidden_floor((0.0, Some(config)), 90, usize::MAX, 20);
        assert!(cues[..frames - 1].iter().all(|c| *c == scan), "{cues:?}");
        assert_eq!(cues[frames + 1].0, Cue::TurnLeft, "{cues:?}");
        // Without the scan, Straight from the first frame (to the stall).
        let cues = cues_before_hidden_floor((0.0, None), 90, usize::MAX, usize::MAX);
        assert!(cues[..40].iter().all(|c| c.0 == Cue::Straight), "{cues:?}");
    }

    #[test]
    fn a_user_standing_on_a_cells_edge_keeps_the_paths_first_cell() {
        // x = 5.0 m is the edge between cells 99 and 100; the estimate of a
        // user standing there jitters across it by a millimetre.
        let (mut nav, rgb, depth, pose) = on_known_floor(&[]);
        nav.set_goal(Vector2::new(15.0, 7.0));
        let at = |x: f64| along_x(pose, x);
        let mut firsts = Vec::new();
        for f in 0..30 {
            let x = if f % 2 == 0 { 5.001 } else { 4.999 };
            nav.step(&posed(f as f64 / 30.0, &rgb, &depth, at(x)));
            firsts.push(nav.path()[0]);
        }
        assert!(firsts.iter().all(|&c| c == firsts[0]), "{firsts:?}");
        // A step beyond the hysteresis moves it.
        let last = firsts[0];
        let x = if last.0 == 100 { 4.985 } else { 5.015 };
        nav.step(&posed(1.0, &rgb, &depth, at(x)));
        assert_ne!(nav.path()[0], last);
    }

    #[test]
    fn the_start_scan_is_the_hidden_floor_scan_of_its_place() {
        // The start's scan, 2 s, with the patch ahead never seen (the
        // floor within 1 m is out of view even with the head down): then
        // on, not a hidden-floor scan of the same floor from the same
        // place straight after it.
        let start = (Cue::StopScan, Some(StopReason::MapUnknownAhead));
        let scan = Some(HiddenFloorScan::default());
        // (Straight until the stall check's 1.5 s: the test's user does
        // not move.)
        let cues = cues_before_hidden_floor((2.0, scan), 100, usize::MAX, usize::MAX);
        assert!(cues[..60].iter().all(|c| *c == start), "{cues:?}");
        assert!(cues[61..].iter().all(|c| c.0 == Cue::Straight), "{cues:?}");
        // (A turn during it leaves the new way due a scan of its own: the
        // hidden-floor scan's turn rule, tested below.)
    }

    #[test]
    fn a_hidden_floor_scan_is_due_again_after_a_turn_of_30_degrees_not_in_place() {
        let (mut nav, _, _) = navigator_with(NavigatorConfig::default());
        let config = HiddenFloorScan::default();
        // Known floor around the user at (5, 5) but a hidden 0.6 m square
        // (x 5.3-5.9 m, y 4.8-5.4 m) ahead, wide enough to lie ahead along
        // east and along 20 or 35 degrees left of it.
        nav.gtm.begin_update();
        observe_free(&mut nav, |i, j| {
            !((106..118).contains(&i) && (96..108).contains(&j))
        });
        let at = Vector2::new(5.0, 5.0);
        let along = |deg: f64| Vector2::new(deg.to_radians().cos(), deg.to_radians().sin());
        assert!(nav.hidden_floor_scan(0.0, at, along(0.0), true), "starts");
        assert!(nav.hidden_floor_scan(1.0, at, along(0.0), false), "holds");
        let over = 1.0 + CueConfig::default().reaction_s + config.scan_s;
        assert!(!nav.hidden_floor_scan(over, at, along(0.0), true), "over");
        assert!(
            !nav.hidden_floor_scan(over + 0.1, at, along(0.0), true),
            "not again here"
        );
        assert!(
            !nav.hidden_floor_scan(over + 0.2, at, along(20.0), true),
            "20 degrees"
        );
        assert!(
            nav.hidden_floor_scan(over + 0.3, at, along(35.0), true),
            "35 degrees"
        );
    }

    /// Cues `cue` to the navigator's user model for 2 s (from rest), so that
    /// at 2 s the model's user is acting on it.
    fn cued_for_two_seconds(nav: &mut Navigator, cue: Cue) {
        for f in 0..=60 {
            let t = f as f64 / 30.0;
            match cue {
                Cue::Straight => nav.cues.steer_predicted(0.0, t),
                Cue::TurnLeft => nav.cues.steer_predicted(-1.0, t),
                Cue::TurnRight => nav.cues.steer_predicted(1.0, t),
                _ => nav.cues.stop(t),
            };
        }
    }

    /// Whether `cue` is clear for the user at (5, 5) facing +x, after 2 s
    /// of `before`, with a wall mapped across the floor at `wall_x`.
    fn clear_before_wall(wall_x: f64, before: Cue, cue: Cue) -> bool {
        let (mut nav, ..) = on_known_floor(&wall_across(wall_x));
        cued_for_two_seconds(&mut nav, before);
        nav.motion_is_clear(2.0, Vector2::new(5.0, 5.0), 0.0, cue)
    }

    #[test]
    fn a_cue_is_stopped_while_the_user_can_still_stop_short_of_a_wall() {
        // The user at (5, 5) faces +x. Walking at 1 m/s, they walk on 0.3 m
        // before acting on a Stop, then brake over 0.25 m: a wall whose
        // near face is 0.5 m ahead of the body's front (beyond the fixed
        // alert's 0.3 m) needs the Stop now.
        assert!(!clear_before_wall(5.78, Cue::Straight, Cue::Straight));
        assert!(clear_before_wall(6.3, Cue::Straight, Cue::Straight));
        assert!(clear_before_wall(5.78, Cue::StopScan, Cue::Straight));
        let (nav, ..) = on_known_floor(&wall_across(5.78));
        let (here, east) = (Vector2::new(5.0, 5.0), Vector2::new(1.0, 0.0));
        assert!(!nav.alert.obstacle_ahead(&nav.gtm, here, east));
    }

    #[test]
    fn a_straight_felt_until_the_watchdog_withdraws_it_still_stops_clear() {
        // The nearest wall across the floor that the check lets a user
        // walking at 1 m/s (2 s of Straight) go on Straight toward, to a
        // centimetre. The worst the frames behind that Straight can do
        // (dropped or late) is leave it felt until the watchdog withdraws
        // it, CUE_TIMEOUT_S after its frame. The person (the simulated
        // walker, not the system's model of them), walking so and then
        // stopping after their reaction time, ends with the body's centre
        // no nearer the mapped wall than the check's floor. (Held two
        // frames, the check let them stop 6 cm past it.)
        let allowed = |wall_x: f64| clear_before_wall(wall_x, Cue::Straight, Cue::Straight);
        let (mut refused, mut clear) = (5.3, 7.0);
        assert!(!allowed(refused) && allowed(clear));
        while clear - refused > 0.01 {
            let mid = 0.5 * (refused + clear);
            if allowed(mid) {
                clear = mid;
            } else {
                refused = mid;
            }
        }
        let level = LevelScene::new(
            &Building::from_json(
                &serde_json::json!({
                    "format": "wayfinder-building/1", "name": "Open floor",
                    "origin": {"lat": 0.0, "lon": 0.0}, "north_deg": 0.0,
                    "levels": [{ "level": 0, "size": [20.0, 10.0], "ceiling": 2.5,
                        "walls": [], "clutter": [] }],
                    "pois": []
                })
                .to_string(),
            )
            .expect("valid")
            .levels[0],
        );
        let dt = 1.0 / 600.0;
        let mut walker = Walker::new(WalkerParams::default(), Vector2::new(3.0, 5.0), 0.0, 0.0);
        let run_until = |walker: &mut Walker, t_s: f64| {
            while walker.t_s < t_s - 1e-9 {
                walker.step_cued(&level, dt);
            }
        };
        walker.give_cue(Cue::Straight);
        run_until(&mut walker, 2.0);
        let at_cue = walker.position.x;
        run_until(&mut walker, 2.0 + CUE_TIMEOUT_S);
        walker.give_cue(Cue::StopScan);
        run_until(&mut walker, 5.0);
        assert_eq!(walker.speed_mps, 0.0);
        let (nav, ..) = on_known_floor(&wall_across(clear));
        let stopped = Vector2::new(5.0 + walker.position.x - at_cue, 5.0);
        let clearance = nav
            .chamfer
            .clearance_at(&nav.gtm, stopped)
            .expect("on the map");
        assert!(
            clearance >= nav.motion_floor(),
            "wall at x = {clear:.3}: stopped at x = {:.3}, {clearance:.3} m from it (floor {:.3})",
            stopped.x,
            nav.motion_floor()
        );
    }

    /// A straight wall's cells, x 3-7 m in a row at y = 4.725.
    fn straight_wall() -> Vec<Vector2<f64>> {
        cell_block(Vector2::new(3.025, 4.725), 80, 1)
    }

    /// The map's clearance at `at`, m.
    fn clearance(nav: &Navigator, at: Vector2<f64>) -> f64 {
        nav.chamfer.clearance_at(&nav.gtm, at).expect("on the map")
    }

    /// A wall mapped along x at y = 4.725 (cell centres), two cells nearer
    /// (y = 4.825) from x = 5 on: a mapped face that wanders, as a real
    /// one does.
    fn wandering_wall() -> Vec<Vector2<f64>> {
        (0..80)
            .map(|k| {
                let x = 3.025 + k as f64 * 0.05;
                Vector2::new(x, if x < 5.0 { 4.725 } else { 4.825 })
            })
            .collect()
    }

    #[test]
    fn inside_the_blocked_band_a_turn_away_is_clear_where_the_mapped_wall_steps_nearer() {
        // The user is inside the blocked band (0.25 m from the wall's
        // cells, interpolated), facing +x along the wall, 3 mm before the
        // cell border beyond which the wall is mapped nearer. A turn to
        // the left (away) from rest is on the spot, and clear. (When turns
        // were walked as arcs from rest too, the body moved 3 mm on: by
        // cells, a cell nearer the wall, and every cue was refused there;
        // a user stood beside the course's west wall until the time limit.
        // The distance interpolated between cells put it 5 mm nearer,
        // within the tolerance.)
        let at = Vector2::new(4.997, 5.02);
        let standing_in_the_band = |before: Cue| {
            let (mut nav, ..) = on_known_floor(&wandering_wall());
            let here = clearance(&nav, at);
            assert!(here < 0.3 && here > 0.2, "{here}");
            nav.note_band_reference(at);
            cued_for_two_seconds(&mut nav, before);
            nav
        };
        let nav = standing_in_the_band(Cue::StopScan);
        assert!(nav.motion_is_clear(2.0, at, 0.0, Cue::TurnLeft));
        // Walking on, a turn toward the wall: no.
        let nav = standing_in_the_band(Cue::Straight);
        assert!(!nav.motion_is_clear(2.0, at, 0.0, Cue::TurnRight));
    }

    #[test]
    fn a_band_reference_is_taken_again_only_by_a_standing_user_along_a_face_within_the_limit() {
        // A straight wall's cells at y = 4.725; the user's reference was
        // taken 5 mm further out, where they entered the blocked band.
        let (mut nav, ..) = on_known_floor(&straight_wall());
        let edge = nav.weights.blocked_within_m(nav.gtm.cell_m());
        let along = Vector2::new(5.0, 4.725 + edge - 0.01);
        let here = clearance(&nav, along);
        assert!(here < edge && here > edge - BAND_RETAKE_LIMIT_M, "{here}");
        let entered = Some(here + 0.005);
        // Standing, facing along the wall: taken where they stand.
        nav.band_reference_m = entered;
        assert!(nav.retake_band_reference(0.0, along, 0.0, here));
        assert_eq!(nav.band_reference_m, Some(here));
        // Facing the wall, the Straight comes nearer by more than the
        // tolerance: kept.
        nav.band_reference_m = entered;
        assert!(!nav.retake_band_reference(0.0, along, -std::f64::consts::FRAC_PI_2, here));
        assert_eq!(nav.band_reference_m, entered);
        // Deeper in the band than the limit: kept.
        let deep = Vector2::new(5.0, 4.725 + edge - BAND_RETAKE_LIMIT_M - 0.005);
        nav.band_reference_m = Some(clearance(&nav, deep) + 0.005);
        assert!(!nav.retake_band_reference(0.0, deep, 0.0, clearance(&nav, deep)));
        // Walking (a Straight given 1.5 s before): kept.
        nav.band_reference_m = entered;
        assert_eq!(nav.cues.steer_predicted(0.0, 0.0), Cue::Straight);
        assert!(nav.cues.model_speed_at(1.5) > VEER_WALKING_MPS);
        assert!(!nav.retake_band_reference(1.5, along, 0.0, here));
        assert_eq!(nav.band_reference_m, entered);
    }

    #[test]
    fn inside_the_blocked_band_the_tolerance_does_not_creep_the_user_nearer() {
        // Along a straight wall (cells at y = 4.725), a user inside the band
        // moves nearer 4 mm per frame, then away and back: the floor the
        // motion check holds them to stays where they entered the band
        // (1 cm short of it), so that no run of moves each within the
        // tolerance takes them further.
        let (mut nav, ..) = on_known_floor(&straight_wall());
        nav.note_band_reference(Vector2::new(5.0, 5.2));
        assert_eq!(nav.band_reference_m, None, "outside the band");
        nav.note_band_reference(Vector2::new(5.0, 4.99));
        let entered = nav.motion_floor();
        assert!(
            (entered - (clearance(&nav, Vector2::new(5.0, 4.99)) - MOTION_TOLERANCE_M)).abs()
                < 1e-12
        );
        for (k, dy) in [0.004, 0.008, -0.01, 0.0, 0.008].into_iter().enumerate() {
            nav.note_band_reference(Vector2::new(5.0, 4.99 - dy));
            assert_eq!(nav.motion_floor(), entered, "frame {k}");
        }
        // Pushed nearer than that (the map moved the wall, or the user moved
        // unlike the model), the user is held where they are, not frozen
        // by a floor they are already past.
        let y = 4.99 - 0.03;
        nav.note_band_reference(Vector2::new(5.0, y));
        let here = clearance(&nav, Vector2::new(5.0, y));
        assert!(here < entered);
        assert!((nav.motion_floor() - (here - MOTION_TOLERANCE_M)).abs() < 1e-12);
    }

    #[test]
    fn a_turn_walked_toward_a_wall_is_stopped_in_time() {
        // Walking at 1 m/s, the user walks on for the reaction time before
        // acting on a turn, then slows to 0.3 m/s along its arc, and on
        // the Stop that may follow, brakes: the body's centre moves about
        // 0.6 m on. With a wall 0.8 m ahead (its face 0.55 m from the
        // body) that is too far; the fixed alert, which only stops
        // Straight, would not stop the turn. From rest (on the spot), or
        // with the wall further, the turn is clear.
        assert!(!clear_before_wall(5.8, Cue::Straight, Cue::TurnLeft));
        assert!(clear_before_wall(5.35, Cue::StopScan, Cue::TurnLeft));
        assert!(clear_before_wall(6.5, Cue::Straight, Cue::TurnLeft));
    }

    /// `pose` moved to `x` along the building's x axis.
    fn along_x(pose: Isometry3<f64>, x: f64) -> Isometry3<f64> {
        let mut p = pose;
        p.translation.x = x;
        p
    }

    /// Steps the navigator for 2 s (from t = 0, at 30 Hz) while the pose
    /// walks along +x from x = 5 as the user model walks on Straight (0.3 s
    /// reaction, then 1 m/s^2 up to 1 m/s), asserting Straight on every
    /// frame; returns where the user stands at 2 s.
    fn walk_straight_for_two_seconds(
        nav: &mut Navigator,
        rgb: &[u8],
        depth: &[u16],
        pose: Isometry3<f64>,
    ) -> f64 {
        let (mut x, mut v, dt) = (5.0, 0.0, 1.0 / 30.0);
        for f in 0..60 {
            let t = f as f64 * dt;
            let out = nav.step(&posed(t, rgb, depth, along_x(pose, x)));
            assert_eq!(out.cue, Cue::Straight, "frame {f}");
            if t >= 0.3 {
                v = (v + dt).min(1.0);
            }
            x += v * dt;
        }
        x
    }

    #[test]
    fn the_navigator_stops_a_walking_user_short_of_a_post_the_alert_misses() {
        // Walking Straight toward the goal for 2 s (as the user model
        // walks: 0.3 s reaction, then 1 m/s^2 up to 1 m/s), then a post is
        // mapped 0.78 m ahead: beyond the fixed alert's reach, within the
        // 0.55 m the user needs to stop. With the check the next cue is
        // Stop & Scan; without it, a turn around the post (walked as an arc
        // after 0.3 s more at 1 m/s).
        for check in [true, false] {
            let config = NavigatorConfig {
                start_scan_s: 0.0,
                motion_check: check,
                ..NavigatorConfig::default()
            };
            let (mut nav, rgb, depth, pose) = on_known_floor_with(navigator_with(config), &[]);
            nav.set_goal(Vector2::new(15.0, 5.0));
            let x = walk_straight_for_two_seconds(&mut nav, &rgb, &depth, pose);
            let walked = |x: f64| along_x(pose, x);
            nav.gtm.begin_update();
            for k in 0..5 {
                let (i, j) = nav
                    .gtm
                    .cell_of(Vector2::new(x + 0.78, 4.9 + 0.05 * k as f64))
                    .expect("inside");
                for _ in 0..20 {
                    nav.gtm.observe(i, j, nav.gtm.rule().hit);
                }
            }
            nav.chamfer.update(&nav.gtm);
            nav.weights.update(&nav.gtm, &nav.chamfer);
            // As `step` tells the planner of changed cells.
            for &c in nav.weights.changed() {
                nav.planner.cell_changed(&nav.weights, c);
            }
            let out = nav.step(&posed(2.0, &rgb, &depth, walked(x)));
            if check {
                assert_eq!(
                    (out.cue, out.stop),
                    (Cue::StopScan, Some(StopReason::ObstacleAhead))
                );
            } else {
                // A turn around the post, walked on at speed.
                assert_ne!(out.cue, Cue::StopScan, "{:?}", out.stop);
            }
        }
    }

    #[test]
    fn a_sharp_turn_while_walking_stops_the_user_first_and_then_turns_on_the_spot() {
        // Walking Straight toward the goal for 2 s (the user model at 1
        // m/s), the destination changes to one behind the user: Stop &
        // Scan (a sharp turn) until the model stands, then the turn, from
        // rest and so on the spot. Standing, the same goal is a turn at
        // once.
        let (mut nav, rgb, depth, pose) = on_known_floor(&[]);
        nav.set_goal(Vector2::new(15.0, 5.0));
        let x = walk_straight_for_two_seconds(&mut nav, &rgb, &depth, pose);
        let walked = |x: f64| along_x(pose, x);
        let dt = 1.0 / 30.0;
        nav.set_goal(Vector2::new(1.0, 5.5));
        let rest = nav.cues.time_to_rest(2.0);
        assert!(rest > 0.6, "the model walks: {rest:.2} s to stand");
        let cues: Vec<_> = (0..60)
            .map(|f| {
                let t = 2.0 + f as f64 * dt;
                let out = nav.step(&posed(t, &rgb, &depth, walked(x)));
                (t, out.cue, out.stop)
            })
            .collect();
        let stop = (Cue::StopScan, Some(StopReason::SharpTurn));
        for &(t, cue, why) in &cues {
            if t < 2.0 + rest - 1e-9 {
                assert_eq!((cue, why), stop, "at {t:.2} s: {cues:?}");
            }
        }
        let turn = cues
            .iter()
            .find(|c| c.1 != Cue::StopScan)
            .expect("a turn once standing");
        assert_eq!((turn.1, turn.2), (Cue::TurnLeft, None), "{cues:?}");
        // Standing: the turn at once.
        let (mut nav, rgb, depth, pose) = on_known_floor(&[]);
        nav.set_goal(Vector2::new(1.0, 5.5));
        let out = nav.step(&posed(0.0, &rgb, &depth, pose));
        assert_eq!((out.cue, out.stop), (Cue::TurnLeft, None));
    }

    #[test]
    fn a_turn_toward_a_waypoint_inside_its_arc_stops_the_user_first() {
        // Walking Straight for 2 s (the user model at 1 m/s), the goal
        // changes to one 70 degrees to the left: 5 m away, a turn at once,
        // walked as an arc; 0.45 m away, inside the circle that arc would
        // walk (0.29 m radius: within 0.54 m at 70 degrees), which it never
        // comes nearer, Stop & Scan until the model stands, then the turn.
        let first = |distance_m: f64| {
            let (mut nav, rgb, depth, pose) = on_known_floor(&[]);
            nav.set_goal(Vector2::new(15.0, 5.0));
            let x = walk_straight_for_two_seconds(&mut nav, &rgb, &depth, pose);
            let left = 70f64.to_radians();
            let at = Vector2::new(x + distance_m * left.cos(), 5.0 + distance_m * left.sin());
            nav.set_goal(at);
            let rest = nav.cues.time_to_rest(2.0);
            let out = nav.step(&posed(2.0, &rgb, &depth, along_x(pose, x)));
            let w = out.waypoint.map(|w| (w.at - Vector2::new(x, 5.0)).norm());
            (out.cue, out.stop, w, rest)
        };
        let (cue, stop, w, _) = first(5.0);
        assert_eq!((cue, stop), (Cue::TurnLeft, None), "{w:?}");
        let (cue, stop, w, rest) = first(0.45);
        assert!(w.is_some_and(|d| d < 0.54), "{w:?}");
        assert!(rest > 0.6, "the model walks: {rest:.2} s to stand");
        assert_eq!((cue, stop), (Cue::StopScan, Some(StopReason::SharpTurn)));
    }

    #[test]
    fn a_straight_off_the_waypoints_line_that_would_meet_an_obstacle_turns_toward_it() {
        // The user model has walked Straight for 2 s to (5, 5) facing +x;
        // the goal lies 12 degrees to the left, inside the hysteresis band,
        // so the paper's rule keeps Straight. A post mapped 0.87 m ahead and
        // 0.17 m to the right is beyond the alert's reach but nearer than
        // the user needs to stop: walking on along +x is refused. The line
        // to the waypoint passes it 0.36 m off, and a turn toward it (an
        // arc, from walking speed) is clear: the cue is Turn left, which
        // goes on, not Stop & Scan.
        let config = NavigatorConfig {
            start_scan_s: 0.0,
            ..NavigatorConfig::default()
        };
        let post = [Vector2::new(5.86, 4.81)];
        let (mut nav, rgb, depth, pose) = on_known_floor_with(navigator_with(config), &post);
        let left = 12f64.to_radians();
        nav.set_goal(Vector2::new(5.0 + 4.0 * left.cos(), 5.0 + 4.0 * left.sin()));
        cued_for_two_seconds(&mut nav, Cue::Straight);
        let here = Vector2::new(5.0, 5.0);
        assert!(!nav.motion_is_clear(2.0, here, 0.0, Cue::Straight));
        assert!(
            !nav.alert
                .obstacle_ahead(&nav.gtm, here, Vector2::new(1.0, 0.0))
        );
        assert!(nav.motion_is_clear(2.0, here, 0.0, Cue::TurnLeft));
        let out = nav.step(&posed(2.0, &rgb, &depth, pose));
        let w = out.waypoint.expect("a waypoint");
        let theta = rotation_to(here, 0.0, w.at);
        assert!(
            theta < -nav.cues.config().theta1_rad && theta > -nav.cues.config().theta2_rad,
            "inside the band: {:.1} deg",
            theta.to_degrees()
        );
        assert_eq!((out.cue, out.stop), (Cue::TurnLeft, None));
        let next = nav.step(&posed(2.0 + 1.0 / 30.0, &rgb, &depth, pose));
        assert_eq!((next.cue, next.stop), (Cue::TurnLeft, None));
    }

    #[test]
    fn a_refused_cue_holds_stop_and_scan_until_the_user_stands_still() {
        // The user model has walked Straight for 2 s (at 1 m/s) to (5, 5)
        // facing +x, with a wall mapped 0.35 m ahead and the goal to the
        // left: a turn, walked as an arc from that speed, would reach the
        // wall, so the check stops it. The model's user stands still 0.8 s
        // later (0.3 s reaction, then braking); the body stays put here,
        // as if the user stopped at once.
        let frames = |hold_refusals: bool| {
            // Without the approach's margin, which would choose a waypoint
            // further round (more than 90 degrees: a sharp turn, stopped
            // for its own reason), not the turn this refuses.
            let config = NavigatorConfig {
                start_scan_s: 0.0,
                hold_refusals,
                waypoint: WaypointConfig {
                    approach_margin_m: 0.0,
                    ..WaypointConfig::default()
                },
                ..NavigatorConfig::default()
            };
            let (mut nav, rgb, depth, pose) =
                on_known_floor_with(navigator_with(config), &wall_across(5.35));
            nav.set_goal(Vector2::new(5.0, 7.5));
            cued_for_two_seconds(&mut nav, Cue::Straight);
            let rest = 2.0 + nav.cues.time_to_rest(2.0);
            let cues: Vec<_> = (0..30)
                .map(|f| {
                    let t = 2.0 + f as f64 / 30.0;
                    let out = nav.step(&posed(t, &rgb, &depth, pose));
                    (t, out.cue, out.stop)
                })
                .collect();
            (cues, rest)
        };
        let moving = |c: &&(f64, Cue, Option<StopReason>)| {
            matches!(c.1, Cue::Straight | Cue::TurnLeft | Cue::TurnRight)
        };
        let (held, rest) = frames(true);
        assert!((rest - 2.8).abs() < 0.03, "{rest}");
        assert_eq!(held[0].2, Some(StopReason::ObstacleAhead), "{held:?}");
        // Stop & Scan until the model stands still; then the turn, from
        // rest (on the spot), where it is clear.
        let first_move = held
            .iter()
            .find(moving)
            .unwrap_or_else(|| panic!("no move after the stop: {held:?}"));
        assert!(first_move.0 >= rest - 1e-9, "{held:?}");
        assert_eq!(first_move.1, Cue::TurnLeft, "{held:?}");
        // Without the hold, the turn is cued again while the user still
        // slows: the cues pulse.
        let (unheld, _) = frames(false);
        assert!(
            unheld.iter().filter(moving).any(|c| c.0 < rest),
            "{unheld:?}"
        );
    }

    #[test]
    fn straight_that_goes_nowhere_stops_maps_the_touch_and_turns_away() {
        // Nothing mapped near the user: the touch goes into the map.
        let (nav, cues, stall) = stand_on_straight(&[]);
        let ahead = nav.gtm.cell_of(Vector2::new(5.3, 5.0)).expect("inside");
        assert!(nav.gtm.is_obstacle(ahead.0, ahead.1), "the touch is mapped");
        // Afterwards: never Straight into it again; a turn away instead.
        assert!(
            cues[stall..].iter().all(|c| c.0 != Cue::Straight),
            "{cues:?}"
        );
        assert!(
            cues[stall..]
                .iter()
                .any(|c| matches!(c.0, Cue::TurnLeft | Cue::TurnRight)),
            "{cues:?}"
        );
    }

    #[test]
    fn a_turn_away_from_an_obstacle_ends_only_once_the_body_faces_clear_floor() {
        // A post 0.45 m ahead, a little to the left; the way lies 20 degrees
        // to the right. The user, who stands still here, is modelled as
        // turning on the cues: after a few frames the turn still to come
        // would end facing the way, but the body still faces the post, so
        // the turn goes on (a Straight now would stop a quick user facing
        // the post, and the alert would stop the turn).
        let (mut nav, rgb, depth, pose) = on_known_floor(&[Vector2::new(5.45, 5.15)]);
        let along = |a: f64| Vector2::new(a.cos(), a.sin());
        assert!(
            nav.alert
                .obstacle_ahead(&nav.gtm, Vector2::new(5.0, 5.0), along(0.0))
        );
        nav.set_goal(Vector2::new(10.0, 5.0 - 5.0 * 20f64.to_radians().tan()));
        let cues = cues_standing(&mut nav, (&rgb, &depth), pose, 60);
        assert!(
            cues.iter().all(|c| *c == (Cue::TurnRight, None)),
            "{cues:?}"
        );
        // The same with the post out of the way: the turn ends early, as
        // the model of the user says it should.
        let (mut nav, rgb, depth, pose) = on_known_floor(&[]);
        nav.set_goal(Vector2::new(10.0, 5.0 - 5.0 * 20f64.to_radians().tan()));
        let straight = cues_standing(&mut nav, (&rgb, &depth), pose, 60)
            .iter()
            .position(|c| c.0 == Cue::Straight)
            .expect("the turn ends");
        assert!((1..20).contains(&straight), "{straight}");
    }

    #[test]
    fn a_turn_facing_an_obstacle_ends_early_where_going_on_would_overshoot_the_gap() {
        let deg = |d: f64| d.to_radians();
        // The alert fires facing below 10 degrees (a chair) and above 28
        // (a wall): the gap's clear directions span 18 degrees.
        let gap = |a: f64| a < deg(10.0) || a > deg(28.0);
        // A left turn from 9.6 degrees with 10 degrees still to come: the
        // body faces clear floor first at 11.6, and 10 more is 21.6, in
        // the gap: it goes on.
        let left = Cue::TurnLeft;
        assert!(keep_turning(true, deg(9.6), left, deg(10.0), gap));
        // With 18 to come, going on ends at 29.6, past the gap, where
        // ending now ends at 27.6, inside it: it ends.
        assert!(!gap(deg(9.6 + 18.0)));
        assert!(!keep_turning(true, deg(9.6), left, deg(18.0), gap));
        // Just after a flip to the left the rotation still to come may
        // still point right (-15 degrees): the turn's own way is searched.
        // With a second opening beyond 60 degrees, a left turn from 35
        // faces clear floor first at 61, and 15 less is 46, the wall: it
        // ends (walking at 20, in the gap); a right turn would face clear
        // floor at 27, and 12 is clear: it goes on.
        let two = |a: f64| gap(a) && a < deg(60.0);
        assert!(!keep_turning(true, deg(35.0), left, deg(-15.0), two));
        assert!(keep_turning(
            true,
            deg(35.0),
            Cue::TurnRight,
            deg(-15.0),
            two
        ));
        // Where ending now would not help (38 degrees, the wall): it goes
        // on.
        assert!(keep_turning(true, deg(9.6), left, deg(28.4), gap));
        // A post ahead only (clear beyond 10 degrees either way): a right
        // turn goes on until the body faces clear floor, as before.
        let post = |a: f64| a.abs() <= deg(10.0);
        assert!(keep_turning(
            true,
            deg(0.0),
            Cue::TurnRight,
            deg(-20.0),
            post
        ));
        // Facing clear floor: nothing to go on for.
        assert!(!keep_turning(false, deg(9.6), left, deg(18.0), gap));
    }

    #[test]
    fn a_turn_toward_a_gap_narrower_than_its_rotation_ends_while_still_facing_the_obstacle() {
        // Two walls 0.64 m apart, 0.45 m ahead across the direction 16
        // degrees to the right, where the goal lies. The alert is clear
        // facing only 6-27 degrees to the right: narrower than the
        // rotation still to come at the turn's end (about 20 degrees), so
        // a turn going on until the body faces clear floor (6 degrees)
        // would carry the walking line on past the gap. The user, who
        // stands still here, is modelled as turning on the cues: the turn
        // ends on time, and the alert stops the user (the body still
        // faces the wall) instead of a turn on past the gap.
        let dir = -16f64.to_radians();
        let centre = Vector2::new(5.0 + 0.45 * dir.cos(), 5.0 + 0.45 * dir.sin());
        let across = Vector2::new(-dir.sin(), dir.cos());
        let walls: Vec<_> = (0..10)
            .flat_map(|k| {
                let off = across * (0.32 + 0.05 * k as f64);
                [centre + off, centre - off]
            })
            .collect();
        let (mut nav, rgb, depth, pose) = on_known_floor(&walls);
        let blocked = |a: f64| {
            let a = a.to_radians();
            nav.alert.obstacle_ahead(
                &nav.gtm,
                Vector2::new(5.0, 5.0),
                Vector2::new(a.cos(), a.sin()),
            )
        };
        assert!(blocked(0.0) && blocked(-5.0) && blocked(-28.0));
        assert!((-27..=-6).all(|d| !blocked(d as f64)));
        nav.set_goal(Vector2::new(10.0, 5.0 + 5.0 * dir.tan()));
        let cues = cues_standing(&mut nav, (&rgb, &depth), pose, 60);
        let turned = cues
            .iter()
            .position(|c| *c != (Cue::TurnRight, None))
            .expect("the turn ends");
        assert!(turned > 0, "{cues:?}");
        assert_eq!(
            cues[turned],
            (Cue::StopScan, Some(StopReason::ObstacleAhead))
        );
    }

    #[test]
    fn a_straight_refused_beside_a_nearer_wall_ahead_veers_away_instead_of_stopping() {
        // The user stands at (4.99, 5.105) facing +x, 0.30 m from a wall on
        // the right whose mapped cells step 0.1 m nearer from x = 5 m
        // (0.28 m beyond: inside the blocked band); the goal lies 0.9
        // degrees to the left, inside θ1, so Straight is the hysteresis'
        // cue. Once the user model walks, the 2 cm the body moves before
        // the next frame can stop it take it nearer the wall than the
        // motion check allows (the course's refusals: 1-2 cm on, at the
        // chamfer's steps), and standing still would change nothing: the
        // same Straight refused, and stopped, again and again. The cue is
        // a turn to the left (away from the wall), not Stop & Scan.
        let (mut nav, rgb, depth, mut pose) = on_known_floor_without_scans(&wandering_wall());
        let here = Vector2::new(4.99, 5.105);
        (pose.translation.x, pose.translation.y) = (here.x, here.y);
        nav.set_goal(Vector2::new(
            15.0,
            5.105 + 10.01 * 0.9f64.to_radians().tan(),
        ));
        assert!(!nav.motion_is_clear(0.0, here, 0.0, Cue::Straight));
        let cues = cues_standing(&mut nav, (&rgb, &depth), pose, 30);
        // Straight while the body moves less than the step's distance,
        // then the veer; once the rotation still to come makes a Straight
        // safe, Straight again (the band does not hold the veer). (Later
        // frames stop: the pose here never turns or moves as the model
        // says the user does.)
        let veer = cues
            .iter()
            .position(|c| c.0 != Cue::Straight)
            .expect("a refusal");
        assert!(
            veer > 0 && cues[..veer].iter().all(|c| c.1.is_none()),
            "{cues:?}"
        );
        assert_eq!(cues[veer], (Cue::TurnLeft, None), "{cues:?}");
        let after = cues[veer..]
            .iter()
            .position(|c| c.0 != Cue::TurnLeft)
            .expect("the veer ends");
        assert_eq!(cues[veer + after], (Cue::Straight, None), "{cues:?}");
    }

    /// Runs a user who moves exactly as the navigator's user model says
    /// (its speed and rotation, from the cues given), from `start` facing
    /// `heading_deg`, for `frames` frames at 30 Hz; the cues.
    fn walk_as_the_model(
        nav: &mut Navigator,
        (rgb, depth): (&[u8], &[u16]),
        start: Vector2<f64>,
        heading_deg: f64,
        frames: usize,
    ) -> Vec<Cue> {
        walk_as_the_model_late(nav, (rgb, depth), start, heading_deg, frames, 0)
    }

    /// [`walk_as_the_model`], with the user's turns coming `late_frames`
    /// frames after the model's (a person slower than the model).
    fn walk_as_the_model_late(
        nav: &mut Navigator,
        (rgb, depth): (&[u8], &[u16]),
        start: Vector2<f64>,
        heading_deg: f64,
        frames: usize,
        late_frames: usize,
    ) -> Vec<Cue> {
        let dt = 1.0 / 30.0;
        let (mut at, mut heading) = (start, heading_deg.to_radians());
        let mut turns = std::collections::VecDeque::from(vec![0.0; late_frames]);
        (0..frames)
            .map(|f| {
                let t = f as f64 * dt;
                let pose = world_from_camera(
                    Vector3::new(at.x, at.y, 1.6),
                    heading,
                    15f64.to_radians(),
                    0.0,
                );
                let cue = nav.step(&posed(t, rgb, depth, pose)).cue;
                turns.push_back(nav.cues.model_rotation(t, t + dt));
                heading += turns.pop_front().expect("queued");
                let v = nav.cues.model_speed_at(t + dt);
                at += Vector2::new(heading.cos(), heading.sin()) * (v * dt);
                cue
            })
            .collect()
    }

    #[test]
    fn a_veer_given_to_a_walking_user_lasts_until_straight_has_room() {
        // Walking along a wall on the right (cells at y = 4.725), 0.32 m
        // from it and drifting toward it at 1 degree, the waypoint within
        // θ1: once walking, the Straight's predicted stop comes below the
        // motion check's floor, and a veer to the left answers. It goes on
        // until Straight clears the floor by VEER_RELEASE_M: never a veer
        // of one frame between two Straights. (With the veer ended as soon
        // as Straight cleared the floor at all, three veers of one frame
        // came in 1.2 s, each turning the user 0.2-0.4 degrees, and the
        // user walked on along the floor's edge.)
        let wall = cell_block(Vector2::new(0.025, 4.725), 300, 1);
        let (mut nav, rgb, depth, _) = on_known_floor_without_scans(&wall);
        nav.set_goal(Vector2::new(18.0, 5.045 - 14.0 * 1.5f64.to_radians().tan()));
        let cues = walk_as_the_model(
            &mut nav,
            (&rgb, &depth),
            Vector2::new(4.0, 5.045),
            -1.0,
            120,
        );
        // The veer starts once walking, and is ended by a Straight (once
        // it has room), within a second: not run on until the hysteresis
        // turns the user back.
        let veer = cues
            .iter()
            .position(|&c| c == Cue::TurnLeft)
            .expect("a veer");
        let veer_frames = cues[veer..]
            .iter()
            .position(|&c| c != Cue::TurnLeft)
            .expect("the veer ends");
        assert!(veer > 0 && (2..=30).contains(&veer_frames), "{cues:?}");
        assert_eq!(cues[veer + veer_frames], Cue::Straight, "{cues:?}");
        assert_eq!(cues.last(), Some(&Cue::Straight), "{cues:?}");
        let flickers = cues
            .windows(3)
            .filter(|w| w[0] == Cue::Straight && w[1] != Cue::Straight && w[2] == Cue::Straight)
            .count();
        assert_eq!(flickers, 0, "{cues:?}");
        assert!(cues.iter().all(|&c| c != Cue::StopScan), "{cues:?}");
    }

    /// How often the cues go from one turn straight to the other.
    fn turn_flips(cues: &[Cue]) -> usize {
        cues.windows(2)
            .filter(|w| {
                matches!(
                    (w[0], w[1]),
                    (Cue::TurnLeft, Cue::TurnRight) | (Cue::TurnRight, Cue::TurnLeft)
                )
            })
            .count()
    }

    #[test]
    fn a_turn_that_will_pass_the_waypoint_in_a_lane_is_not_answered_by_the_opposite_turn() {
        // The course's entrance lane, 4 m north (on the test's known
        // floor): a wall's face at y = 4.60 and a chair's at 5.30 (x
        // 2.4-2.85), mapped a cell nearer, as the map can place it; the
        // goal down the lane to the west. The user stands in the lane's
        // mouth at (2.894, 4.990), facing 7 degrees north of west, and
        // turns as the navigator's model does but 0.2 s later (the model
        // is a person's average, not this person). A Straight from there,
        // with a turn still to come, is refused; a turn toward the
        // waypoint answers, and the turn still to come carries the user
        // past it. The next refused Straight must not turn them back the
        // other way: each such turn overshot again, and the cues went
        // left, right, left every 0.3 s (course, Door 1 -> Entrance, seed
        // 2, true pose: 54 s in the lane, to the time limit). Seen as
        // straight ahead, the waypoint leaves the veer away from the chair,
        // and the user walks on down the lane.
        let mut obstacles = cell_block(Vector2::new(0.625, 4.575), 88, 1);
        obstacles.extend(cell_block(Vector2::new(2.425, 5.275), 9, 9));
        let (mut nav, rgb, depth, _) = on_known_floor_without_scans(&obstacles);
        nav.set_goal(Vector2::new(1.0, 4.95));
        let cues = walk_as_the_model_late(
            &mut nav,
            (&rgb, &depth),
            Vector2::new(2.894, 4.990),
            173.0,
            300,
            6,
        );
        let flips = turn_flips(&cues);
        // Without it: a flip every 0.3 s to the end, never arrived.
        assert!(flips < 10, "{flips} flips: {cues:?}");
        assert!(cues.contains(&Cue::Arrived), "{cues:?}");
    }

    #[test]
    fn a_standing_user_whose_lane_is_off_the_band_reference_walks_on_down_it() {
        // The course's entrance lane as the map held it (Entrance -> Door
        // 1, seed 2), 4 m north: the wall's cells in rows y = 4.575 and
        // 4.625, the chair's from y = 5.275 north at x 2.375-2.875, the
        // lane's mapped middle at y = 4.95. The user stands in its west
        // mouth at (2.3532, 4.9914), 4 cm north of the middle and 2 cm
        // before the chair's corner cell, facing 0.63 degrees south of
        // east; the goal is beyond the lane. They entered the blocked band
        // at a clearance of 0.2994 m, the motion check's reference, and
        // along the chair's face a Straight keeps 0.2836 m: every Straight
        // was refused by a few millimetres, the veer away from the chair
        // and the turn back toward the waypoint alternated every 0.3 s,
        // and the user stood there 22 s. Taken again where the user
        // stands, the reference lets them walk on down the lane.
        let mut obstacles = cell_block(Vector2::new(0.025, 4.575), 400, 2);
        obstacles.extend(cell_block(Vector2::new(2.375, 5.275), 11, 90));
        // A user turning 0.1 s and 0.3 s later than the model (without the
        // change: 39 and 38 flips between left and right in 15 s, never
        // arrived).
        for late_frames in [3, 9] {
            let (mut nav, rgb, depth, _) = on_known_floor_without_scans(&obstacles);
            nav.set_goal(Vector2::new(4.48, 5.22));
            nav.band_reference_m = Some(0.2994);
            let cues = walk_as_the_model_late(
                &mut nav,
                (&rgb, &depth),
                Vector2::new(2.3532, 4.9914),
                -0.629,
                450,
                late_frames,
            );
            let flips = turn_flips(&cues);
            assert!(flips < 10, "{late_frames}: {flips} flips: {cues:?}");
            assert!(cues.contains(&Cue::Arrived), "{late_frames}: {cues:?}");
        }
    }

    #[test]
    fn an_unfinished_repair_follows_the_last_path_from_where_the_user_is() {
        let line: Vec<(usize, usize)> = (10..30).map(|i| (i, 5)).collect();
        let free = |_: usize, _: usize| false;
        // The user walked 3 cells on: the walked part goes.
        let mut path = line.clone();
        assert!(reuse_path(&mut path, (13, 5), free));
        assert_eq!(path, line[3..]);
        // A cell beside the path: put first, before the furthest path cell
        // next to it.
        let mut path = line.clone();
        assert!(reuse_path(&mut path, (15, 6), free));
        assert_eq!(path[0], (15, 6));
        assert_eq!(path[1..], line[6..]);
        // A cell now blocked ends the path before it.
        let mut path = line.clone();
        assert!(reuse_path(&mut path, (10, 5), |i, _| i == 20));
        assert_eq!(path, line[..10]);
        // Blocked right ahead, or the user off the path: nothing to follow.
        let mut path = line.clone();
        assert!(!reuse_path(&mut path, (10, 5), |i, _| i == 11));
        let mut path = line.clone();
        assert!(!reuse_path(&mut path, (15, 8), free));
        // Far along (beyond the window): not looked for.
        let long: Vec<(usize, usize)> = (0..100).map(|i| (i, 5)).collect();
        let mut path = long.clone();
        assert!(!reuse_path(&mut path, (60, 5), free));
    }

    #[test]
    fn a_user_hemmed_in_between_two_obstacles_still_gets_a_plan_out() {
        // Obstacles 0.2 m each side of the user (a pose's error puts the
        // body in them), 0.4 m long: every cell within the body radius is
        // blocked, the nearest free one under 0.5 m away.
        let sides: Vec<Vector2<f64>> = (0..8)
            .flat_map(|k| [5.21, 4.81].map(|y| Vector2::new(4.825 + 0.05 * k as f64, y)))
            .collect();
        let (mut nav, rgb, depth, pose) = on_known_floor(&sides);
        let here = nav.gtm.cell_of(Vector2::new(5.0, 5.0)).expect("inside");
        assert!(nav.nearest_unblocked(here, 0.25).is_none());
        nav.set_goal(Vector2::new(15.0, 5.0));
        let out = nav.step(&posed(0.0, &rgb, &depth, pose));
        assert_ne!(out.stop, Some(StopReason::NoPath));
        // 10 m to the goal, plus the way out through the obstacles' narrow
        // band (cells within the inflation cost 40 more each).
        let cost = out.path_cost_m.expect("a plan out");
        assert!((9.5..20.0).contains(&cost), "{cost:.2}");
    }

    #[test]
    fn the_plan_takes_a_roomy_passage_round_rather_than_a_gap_the_body_barely_fits() {
        // A wall across at x = 6 m with two ways through: a 0.6 m gap on
        // the straight line to the goal (y 4.7-5.3: a 0.5 m body, 5 cm to
        // spare either side, as beside the course's chair by its north
        // wall) and a 1 m one 1.5 m to the side (y 6-7).
        let wall: Vec<Vector2<f64>> = (0..120)
            .map(|k| 2.025 + 0.05 * k as f64)
            .filter(|&y| !(4.7..5.3).contains(&y) && !(6.0..7.0).contains(&y))
            .map(|y| Vector2::new(6.025, y))
            .collect();
        let through = |weights: WeightConfig| {
            let config = NavigatorConfig {
                weights,
                ..NavigatorConfig::default()
            };
            let (mut nav, rgb, depth, pose) = on_known_floor_with(navigator_with(config), &wall);
            nav.set_goal(Vector2::new(8.0, 5.0));
            let out = nav.step(&posed(0.0, &rgb, &depth, pose));
            assert_eq!(out.stop.filter(|&r| r == StopReason::NoPath), None);
            let at_wall = nav
                .path
                .iter()
                .map(|&c| nav.gtm.centre(c))
                .find(|p| (p.x - 6.025).abs() < 0.03)
                .expect("the path crosses the wall");
            at_wall.y
        };
        // The default: the roomy way round.
        let y = through(WeightConfig::default());
        assert!((6.0..7.0).contains(&y), "{y}");
        // Without the narrow band beyond the blocked band, the gap.
        let y = through(WeightConfig {
            inflation_m: 0.30,
            ..WeightConfig::default()
        });
        assert!((4.7..5.3).contains(&y), "{y}");
    }

    #[test]
    fn a_touch_that_shuts_the_only_way_on_is_taken_back_once() {
        // A wall across the whole level at x = 5.6 m, with a 0.8 m gap on
        // the walking line (y 4.6-5.4): the only way to the goal. The user
        // stands against something unseen (never moves): the touch goes
        // into the map 0.3 m ahead, and its inflation shuts the gap.
        let wall: Vec<Vector2<f64>> = (0..200)
            .map(|k| Vector2::new(5.6, 0.025 + 0.05 * k as f64))
            .filter(|p| (p.y - 5.0).abs() > 0.4)
            .collect();
        let (mut nav, rgb, depth, pose) = on_known_floor(&wall);
        nav.set_goal(Vector2::new(15.0, 5.0));
        let frames = cues_standing(&mut nav, (&rgb, &depth), pose, 900);
        let no_path = |f: &(Cue, Option<StopReason>)| f.1 == Some(StopReason::NoPath);
        let first = frames
            .iter()
            .position(no_path)
            .expect("the touch shuts the gap");
        assert_eq!(frames[0].0, Cue::Straight, "the gap is open at first");
        // After NO_PATH_RETRACT_S of "no path", the touch is taken back and
        // the plan leads through the gap again (Straight, into the same
        // touch: the user still stands against it).
        let back = first
            + frames[first..]
                .iter()
                .position(|f| !no_path(f))
                .expect("taken back");
        let waited = (back - first) as f64 / 30.0;
        assert!(
            (NO_PATH_RETRACT_S..NO_PATH_RETRACT_S + 0.2).contains(&waited),
            "{waited:.2} s"
        );
        assert!(frames[back..].iter().any(|f| f.0 == Cue::Straight));
        // The second touch there is the same one: never taken back, "no
        // path" until the end (over twice the wait).
        let second = back
            + frames[back..]
                .iter()
                .position(no_path)
                .expect("the second touch shuts the gap");
        assert!(
            frames[second..].iter().all(no_path),
            "{:?}",
            &frames[second..]
        );
        assert!(frames.len() - second > 2 * (NO_PATH_RETRACT_S * 30.0) as usize);
    }

    #[test]
    fn a_stall_beside_a_mapped_wall_is_not_mapped_again() {
        // A wall mapped 0.28 m to the user's left (beside the walking line,
        // outside the proximity alert's corridor) puts the user's own cell
        // within its inflation: the stall is explained by the map, and no
        // bump walls the user in.
        let wall: Vec<Vector2<f64>> = (0..20)
            .map(|k| Vector2::new(4.5 + 0.05 * k as f64, 5.28))
            .collect();
        let (nav, _, _) = stand_on_straight(&wall);
        let here = nav.gtm.cell_of(Vector2::new(5.0, 5.0)).expect("inside");
        assert!(nav.chamfer.units(here.0, here.1) < nav.weights.inflation_units());
        for p in [Vector2::new(5.3, 5.0), Vector2::new(5.28, 4.85)] {
            let (i, j) = nav.gtm.cell_of(p).expect("inside");
            assert!(!nav.gtm.is_obstacle(i, j), "bumped at {p:?}");
        }
    }

    #[test]
    fn a_user_the_cues_cannot_move_on_gets_a_plan_another_way() {
        // A wall mapped across the floor at x = 5.6 m (y 3-7 m) with a 0.7
        // m gap at y 4.65-5.35, the goal straight beyond it. The user
        // stands 0.2 m off the gap's middle, 0.5 m before it, facing it:
        // the gap's edge is within the proximity alert's reach, so no
        // Straight comes, and the user stands (as on the course before the
        // 0.6 m gap beside a chair, Entrance -> Door 2). The plan goes
        // through the gap; round the wall's ends is about 2.6 m longer.
        let wall: Vec<Vector2<f64>> = (0..80)
            .map(|k| Vector2::new(5.6, 3.0 + k as f64 * 0.05))
            .filter(|p| (p.y - 5.0).abs() > 0.35)
            .collect();
        let (mut nav, rgb, depth, _) = on_known_floor(&wall);
        let pose = world_from_camera(Vector3::new(5.1, 5.2, 1.6), 0.0, 15f64.to_radians(), 0.0);
        nav.set_goal(Vector2::new(8.0, 5.0));
        let crossing = |nav: &Navigator| {
            let c = nav
                .path
                .iter()
                .find(|c| c.0 == 112)
                .expect("crosses the wall");
            nav.gtm.centre(*c).y
        };
        let mut first = None;
        let mut cues = Vec::new();
        let limit = nav.config.penalise_stuck_s.expect("on by default");
        let frames = ((limit + 1.0) * 30.0) as usize;
        for f in 0..frames {
            let t = f as f64 / 30.0;
            let out = nav.step(&posed(t, &rgb, &depth, pose));
            cues.push((out.cue, out.stop));
            first.get_or_insert_with(|| crossing(&nav));
            if t < limit - 0.1 {
                assert!(nav.weights.penalties().is_empty(), "at {t} s");
            }
        }
        assert!((first.expect("planned") - 5.0).abs() < 0.35, "{first:?}");
        assert!(cues.iter().all(|c| c.0 != Cue::Straight), "{cues:?}");
        // The plan's next half metre was penalised, and the plan now goes
        // round an end of the wall.
        assert_eq!(nav.weights.penalties().len(), 1);
        let ((ci, cj), r) = nav.weights.penalties()[0];
        let centre = nav.gtm.centre((ci, cj));
        let user = Vector2::new(5.1, 5.2);
        assert!(
            ((centre - user).norm() - PENALTY_ALONG_M).abs() < 0.1,
            "{centre:?}"
        );
        assert!((r as f64 * nav.gtm.cell_m() - PENALTY_RADIUS_M).abs() < 1e-9);
        assert!((crossing(&nav) - 5.0).abs() > 2.0, "{:?}", nav.path);
        // A new destination lifts it.
        nav.set_goal(Vector2::new(8.0, 4.0));
        assert!(nav.weights.penalties().is_empty());
    }

    #[test]
    fn waiting_for_the_map_is_not_being_stuck() {
        // A camera that sees nothing: Stop & Scan (the way ahead unseen)
        // for longer than the stuck clock's limit, the user standing. No
        // penalty: the cues were not trying to move the user on.
        let (mut nav, k, pose) = navigator();
        let (rgb, depth) = blank(&k);
        nav.set_goal(Vector2::new(15.0, 5.0));
        let limit = nav.config.penalise_stuck_s.expect("on by default");
        for f in 0..((limit + 2.0) * 30.0) as usize {
            let out = nav.step(&posed(f as f64 / 30.0, &rgb, &depth, pose));
            assert_eq!(out.stop, Some(StopReason::MapUnknownAhead), "frame {f}");
        }
        assert!(nav.weights.penalties().is_empty());
    }

    #[test]
    fn straight_broken_by_stops_is_no_stall_and_maps_no_touch() {
        // A user who stands still on known, open floor, the goal ahead:
        // Straight for 1 s, then a stop another check holds for 0.5 s (as
        // the motion check's refusals do in a narrow gap), then Straight
        // again. Straight was given for 1.5 s, but never for 1.5 s on end:
        // the user stood because they were stopped, and nothing is mapped
        // ahead of them. (Measured: the course's Door 2 -> Door 1, seed 1,
        // where such pulses beside a chair put a touch into the only gap on
        // and the plan went the long way round, to "no path".)
        let (mut nav, rgb, depth, pose) = on_known_floor(&[]);
        nav.set_goal(Vector2::new(15.0, 5.0));
        let mut cues = Vec::new();
        for f in 0..75 {
            let t = f as f64 / 30.0;
            if f == 30 {
                nav.hold_stop(t + 0.5, StopReason::ObstacleAhead);
            }
            let out = nav.step(&posed(t, &rgb, &depth, pose));
            cues.push((out.cue, out.stop));
        }
        assert!(cues[..30].iter().all(|c| c.0 == Cue::Straight), "{cues:?}");
        assert!(
            cues[30..45]
                .iter()
                .all(|c| *c == (Cue::StopScan, Some(StopReason::ObstacleAhead))),
            "{cues:?}"
        );
        // Straight again, and no stall for 1.5 s after it resumed.
        assert!(cues[45..].iter().all(|c| c.0 == Cue::Straight), "{cues:?}");
        let ahead = nav.gtm.cell_of(Vector2::new(5.3, 5.0)).expect("inside");
        assert!(!nav.gtm.is_obstacle(ahead.0, ahead.1), "a touch was mapped");
    }

    #[test]
    fn at_the_goal_the_cue_is_arrived() {
        let (mut nav, k, pose) = navigator();
        let (rgb, depth) = blank(&k);
        nav.set_goal(Vector2::new(5.3, 5.2));
        let out = nav.step(&NavFrame {
            t_s: 0.0,
            rgb: &rgb,
            depth: &depth,
            depth_scale: 5000.0,
            gyro_cur_from_prev: None,
            accel_mps2: None,
            pose_override: Some(pose),
        });
        assert_eq!((out.cue, out.stop), (Cue::Arrived, None));
    }

    #[test]
    fn a_goal_inside_a_wall_is_reached_in_front_of_it() {
        // A wall across x = 8 m; the goal (a door in it, say) lies in the
        // wall. The plan ends at the nearest cell the body fits, and Arrived
        // is said there.
        let (mut nav, k, pose) = navigator();
        let (rgb, depth) = blank(&k);
        nav.gtm.begin_update();
        for j in 0..nav.gtm.height() {
            for _ in 0..10 {
                nav.gtm.observe(160, j, nav.gtm.rule().hit);
            }
        }
        nav.chamfer.update(&nav.gtm);
        nav.weights.update(&nav.gtm, &nav.chamfer);
        let goal = Vector2::new(8.02, 5.0);
        assert!(nav.weights.is_blocked(160, 100));
        nav.set_goal(goal);
        let frame = |t_s: f64, pose: Isometry3<f64>| NavFrame {
            t_s,
            rgb: &rgb,
            depth: &depth,
            depth_scale: 5000.0,
            gyro_cur_from_prev: None,
            accel_mps2: None,
            pose_override: Some(pose),
        };
        let out = nav.step(&frame(0.0, pose));
        assert!(out.path_cost_m.is_some(), "{:?}", out.stop);
        let end = nav.global_map().centre(*nav.path().last().expect("a path"));
        assert!(
            (end - goal).norm() <= GOAL_SNAP_M && end.x <= 8.0 - 0.25,
            "the plan ends in front of the wall: {end:?}"
        );
        // Standing there is arriving; standing at the wall's inflation edge
        // farther along it is not.
        let at = |x: f64, y: f64| world_from_camera(Vector3::new(x, y, 1.6), 0.0, 0.3, 0.0);
        let out = nav.step(&frame(0.1, at(end.x, end.y)));
        assert_eq!(out.cue, Cue::Arrived);
        let out = nav.step(&frame(0.2, at(end.x, end.y + 1.0)));
        assert_ne!(out.cue, Cue::Arrived);
    }
}
