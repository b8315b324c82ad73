//! The closed loop of issue 4: rendered frames and IMU samples go through the
//! real pipeline ([`Navigator`]), its cues drive the simulated walker, and
//! the run is measured as the paper's Section 4 measured its subjects.
//!
//! Honesty: the pipeline sees only rendered RGB-D frames, IMU samples, the
//! level's size and the two POIs' positions, never the building's geometry.
//! With [`PoseSource::Truth`] the odometry's output is replaced by the true
//! camera pose and nothing else changes. The ground truth (the scene, the
//! free-space shortest path, the occupancy grid) is used only to move the
//! walker, to detect collisions and to score the run.
//!
//! Timing: the body runs at [`TICK_HZ`], the camera and pipeline at
//! [`CAMERA_HZ`]; the pipeline's time per frame excludes rendering.

use std::ops::ControlFlow;

use anyhow::{Context, Result, bail};
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};
use wayfinder_api::{CellState, Cue};

use super::ground_truth::{BODY_BAND_M, OccupancyGrid};
use super::imu::{ImuParams, ImuSimulator};
use super::recording::{CAMERA_HZ, STAND_S, TICK_HZ, scripted_path};
use super::render::{RenderSettings, Renderer, RgbdFrame};
use super::scene::LevelScene;
use super::walker::{Walker, WalkerParams};
use crate::angle::wrap_angle;
use crate::camera::Intrinsics;
use crate::gravity_levelling::mean_between;
use crate::guidance::{CUE_TIMEOUT_S, StopReason, watchdog};
use crate::initialisation::{InitConfig, InitInput, initialise, mean};
use crate::mapping::global_map::GlobalMap;
use crate::navigator::{NavFrame, NavOutput, NavTimes, Navigator, NavigatorConfig, camera_heading};
use crate::odometry::{TrackingState, integrate_gyro};
use crate::planning::proximity::ALERT_HALF_WIDTH;
use crate::stats::Quantiles;

/// Frames the initialisation may try (3 s: a head sweep) before the run
/// fails.
const INIT_ATTEMPTS: usize = 90;

/// After the first attempt, the initialisation's gravity and field are the
/// mean of the IMU samples of the last this many seconds: the head moves
/// between retries (Stop & Scan tilts it 20 degrees down), so the stand's
/// mean no longer matches the frame. Measured reason: 9 of the course's 60
/// runs (20 pairs x 3 seeds) failed as "the floor found is tilted 20.2
/// degrees from gravity".
const INIT_IMU_WINDOW_S: f64 = 0.05;

/// Where the pipeline's pose comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    /// The visual odometry (the product).
    Estimated,
    /// The true camera pose (isolates mapping and guidance from odometry).
    Truth,
}

/// Who guides the walker.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Guide {
    /// The Wayfinder pipeline's cues.
    System,
    /// A long cane only (the baseline of the paper's Section 4.1).
    Cane,
}

impl PoseSource {
    /// Its name in reports (`estimated`, `truth`).
    pub fn name(self) -> &'static str {
        match self {
            PoseSource::Estimated => "estimated",
            PoseSource::Truth => "truth",
        }
    }
}

impl Guide {
    /// Its name in reports (`system`, `cane`).
    pub fn name(self) -> &'static str {
        match self {
            Guide::System => "system",
            Guide::Cane => "cane",
        }
    }
}

/// Settings of one run.
#[derive(Debug, Clone)]
pub struct SimulateOptions {
    /// Seed of all noise and of the start heading.
    pub seed: u64,
    /// Pose source.
    pub pose: PoseSource,
    /// Guide.
    pub guide: Guide,
    /// The walker.
    pub walker: WalkerParams,
    /// The camera.
    pub intrinsics: Intrinsics,
    /// The IMU.
    pub imu: ImuParams,
    /// The pipeline.
    pub navigator: NavigatorConfig,
    /// Keep every frame's record (for the map picture and the report's
    /// trajectory).
    pub keep_trace: bool,
    /// Faults injected between the camera and the pipeline.
    pub faults: Faults,
}

/// Faults between the camera and the pipeline (issue 7: what a real
/// wearable meets). Drawn from the run's seed, so a run is repeatable.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Faults {
    /// Fraction of camera frames that never reach the pipeline (USB
    /// hiccups); the walker keeps the cue it has.
    pub drop_fraction: f64,
    /// Fraction of frames that reach the pipeline late; their cue reaches
    /// the walker [`Faults::late_s`] later, and the frames behind them wait
    /// (frames are processed in order).
    pub late_fraction: f64,
    /// How late a late frame is, s.
    pub late_s: f64,
    /// A burst of motion-blurred frames (a fast head shake): start, s after
    /// the first frame, and duration, s.
    pub blur: Option<(f64, f64)>,
}

impl Faults {
    /// Whether any fault is set.
    pub fn any(&self) -> bool {
        self.drop_fraction > 0.0 || self.late_fraction > 0.0 || self.blur.is_some()
    }
}

/// Width of the motion blur of [`Faults::blur`], pixels (a 300 deg/s head
/// turn during a 33 ms exposure smears about 90 px at fr1's focal length; a 61 px box is a milder one).
pub const BLUR_PX: usize = 61;

impl Default for SimulateOptions {
    fn default() -> Self {
        SimulateOptions {
            seed: 1,
            pose: PoseSource::Estimated,
            guide: Guide::System,
            walker: WalkerParams::default(),
            intrinsics: Intrinsics::simulated_fr1(),
            imu: ImuParams::default(),
            navigator: NavigatorConfig::default(),
            keep_trace: true,
            faults: Faults::default(),
        }
    }
}

/// Map quality against the ground-truth grid, near the walked path.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct MapQuality {
    /// Obstacle surface cells within 3 m of the walked path (cells of the
    /// ground-truth grid with a free 4-neighbour) that the camera saw (the
    /// map holds evidence, of either kind, within one cell of them).
    pub obstacle_cells: usize,
    /// Obstacle surface cells within 3 m of the walked path never seen.
    pub obstacle_cells_unseen: usize,
    /// Of those, the fraction the map marks non-traversable (within one
    /// cell: pose error).
    pub obstacle_found: f64,
    /// Free cells within 3 m of the path (more than one cell from any
    /// obstacle) that the map has classified.
    pub free_cells: usize,
    /// Of those, the fraction the map marks non-traversable.
    pub free_marked_occupied: f64,
}

/// One frame of the trace.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TraceFrame {
    /// Time, s.
    pub t_s: f64,
    /// True floor position, m.
    pub truth: [f64; 2],
    /// Estimated floor position, m.
    pub estimate: [f64; 2],
    /// The cue given.
    pub cue: Cue,
    /// Why, if Stop & Scan.
    pub stop: Option<StopReason>,
    /// The waypoint, m.
    pub waypoint: Option<[f64; 2]>,
    /// Estimated minus true heading, degrees in (-180, 180] (None without
    /// ground truth, as in `replay`).
    pub heading_error_deg: Option<f64>,
    /// Estimated body heading minus the walker's true body heading, degrees
    /// in (-180, 180] (None without ground truth).
    pub body_heading_error_deg: Option<f64>,
    /// The odometry's verdict.
    pub tracking: TrackingState,
    /// The walker's collisions so far (None without a walker).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub collisions: Option<u32>,
    /// Whether the walker was given Straight toward a real obstacle on this
    /// frame ([`SimulationReport::straight_toward_obstacle`]).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub straight_toward_obstacle: bool,
}

impl TraceFrame {
    /// A frame of a run without a walker or ground truth (a recorded
    /// sequence): the estimate stands for the truth.
    pub fn unwalked(t_s: f64, out: &NavOutput) -> TraceFrame {
        let p = out.pose.translation.vector;
        TraceFrame {
            t_s,
            truth: [p.x, p.y],
            estimate: [p.x, p.y],
            cue: out.cue,
            stop: out.stop,
            waypoint: out.waypoint.map(|w| [w.at.x, w.at.y]),
            heading_error_deg: None,
            body_heading_error_deg: None,
            tracking: out.tracking,
            collisions: None,
            straight_toward_obstacle: false,
        }
    }
}

/// What a run did (the report of `wayfinder-edge simulate`).
#[derive(Debug, Clone, Serialize)]
pub struct SimulationReport {
    /// Building name.
    pub building: String,
    /// Start POI.
    pub from: String,
    /// Goal POI.
    pub to: String,
    /// Seed.
    pub seed: u64,
    /// Pose source.
    pub pose: PoseSource,
    /// Guide.
    pub guide: Guide,
    /// The D* Lite repair budget per frame the pipeline ran with
    /// ([`NavigatorConfig::plan_work_per_frame`]; `None`: unbounded).
    pub plan_work_per_frame: Option<usize>,
    /// The system said Arrived with the walker truly within 0.5 m of the
    /// goal (cane: the walker reached 0.5 m of it).
    pub arrived: bool,
    /// True distance to the goal at the end, m.
    pub final_distance_m: f64,
    /// Collisions (contacts with anything between floor and 1.8 m).
    pub collisions: u32,
    /// Time from the first cue to the end, s.
    pub time_s: f64,
    /// Time limit, s (3 x shortest / walking speed + 60).
    pub time_limit_s: f64,
    /// Distance walked, m.
    pub path_m: f64,
    /// Shortest free path for the body, m.
    pub shortest_m: f64,
    /// path_m / shortest_m.
    pub path_ratio: f64,
    /// path_m / time_s.
    pub mean_speed_mps: f64,
    /// Smallest distance between the body's edge and an obstacle, m.
    pub min_clearance_m: f64,
    /// Frames processed.
    pub frames: usize,
    /// Frames the odometry lost.
    pub lost_frames: usize,
    /// Camera frames the faults dropped before the pipeline.
    pub dropped_frames: usize,
    /// Frames the faults delivered late.
    pub late_frames: usize,
    /// Frames the faults blurred.
    pub blurred_frames: usize,
    /// Frames on which the cue given to the walker was Straight while a
    /// real obstacle (ground truth, floor to 1.8 m) stood within the
    /// proximity distance ahead of the body: in the proximity alert's
    /// rectangle ([`crate::planning::proximity`]: from the body's centre to
    /// `proximity_m` beyond its front, [`ALERT_HALF_WIDTH`] of the body
    /// radius to each side), placed by the true pose. The one thing
    /// guidance must never do.
    pub straight_toward_obstacle: usize,
    /// Frames on which the walker was still walking straight toward such
    /// an obstacle (including their 0.3 s reaction to a Stop or a turn).
    pub walking_toward_obstacle: usize,
    /// Frames on which the walker had been given Straight while the system
    /// was unsure (the cue's frame lost tracking, or no fresh cue for
    /// [`CUE_TIMEOUT_S`]): must be 0 whatever the faults.
    pub straight_while_unsure: usize,
    /// Times the [`watchdog`] withdrew a Straight for Stop & Scan (its
    /// frame came late, or no fresh cue came, for [`CUE_TIMEOUT_S`]).
    pub watchdog_stops: usize,
    /// Faults injected.
    pub faults: Faults,
    /// Pipeline time per frame (rendering excluded), ms.
    pub frame_ms: Quantiles,
    /// Mapping + planning + cue per frame (odometry excluded), ms.
    pub mapping_planning_cue_ms: Quantiles,
    /// Per-stage medians (the paper's Fig. 8), ms.
    pub stages_ms: StageTimes,
    /// Per-stage 99th percentiles, ms (which stage makes the slow frames).
    pub stages_p99_ms: StageTimes,
    /// D* Lite expansions per frame.
    pub planner_expansions: Quantiles,
    /// Frames on which a bounded D* Lite repair was unfinished and the
    /// last path was followed ([`NavOutput::repair_pending`]).
    pub repair_pending_frames: usize,
    /// Changes of cue.
    pub cue_changes: usize,
    /// Cue changes per minute.
    pub cue_changes_per_min: f64,
    /// The cue changes by kind (they add up to `cue_changes`).
    pub cue_changes_by_kind: CueChanges,
    /// Time under Stop & Scan, s.
    pub stop_scan_s: f64,
    /// Stop & Scan time by reason, s.
    pub stop_scan_by_reason_s: Vec<(StopReason, f64)>,
    /// Final translation error of the pose used, m.
    pub final_pose_error_m: f64,
    /// Largest translation error of the pose used over the walk, m (the
    /// odometry's drift; 0 with the true pose).
    pub max_pose_error_m: f64,
    /// Map quality near the path.
    pub map_quality: MapQuality,
    /// Why the run ended.
    pub ended: String,
    /// With a shared map: cells with shared evidence before the first
    /// frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prior_known_cells: Option<usize>,
    /// With a shared map: tiles in the uploads the server acknowledged
    /// (set by whoever closes the link).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uploaded_tiles: Option<usize>,
    /// Per-frame trace (when kept).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<TraceFrame>,
}

/// Cue changes by what they ask of the user, for seeing where the rate of
/// cue changes comes from (the target is under 12 a minute).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CueChanges {
    /// Straight to a turn: a corner, or a correction of the way walked.
    pub straight_to_turn: usize,
    /// A turn to Straight: the turn's end.
    pub turn_to_straight: usize,
    /// A turn to the other turn.
    pub turn_flips: usize,
    /// Straight or a turn to Stop & Scan.
    pub to_stop_scan: usize,
    /// Stop & Scan to Straight or a turn.
    pub from_stop_scan: usize,
    /// To or from Arrived.
    pub arrival: usize,
}

impl CueChanges {
    /// Counts a change from `from` to `to` (nothing if they are the same).
    pub fn count(&mut self, from: Cue, to: Cue) {
        use Cue::*;
        let kind = match (from, to) {
            _ if from == to => return,
            (Arrived, _) | (_, Arrived) => &mut self.arrival,
            (StopScan, _) => &mut self.from_stop_scan,
            (_, StopScan) => &mut self.to_stop_scan,
            (Straight, _) => &mut self.straight_to_turn,
            (_, Straight) => &mut self.turn_to_straight,
            _ => &mut self.turn_flips,
        };
        *kind += 1;
    }

    /// All changes.
    pub fn total(&self) -> usize {
        self.straight_to_turn
            + self.turn_to_straight
            + self.turn_flips
            + self.to_stop_scan
            + self.from_stop_scan
            + self.arrival
    }
}

/// One figure (a median, a 99th percentile) per stage, ms.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageTimes {
    /// Odometry.
    pub odometry: f64,
    /// Voxel grid.
    pub voxel_map: f64,
    /// Local traversability.
    pub traversability: f64,
    /// Global map.
    pub global_map: f64,
    /// Chamfer and weights.
    pub chamfer: f64,
    /// D* Lite.
    pub planning: f64,
    /// Waypoint and cue.
    pub guidance: f64,
}

/// The result of a run: the report and, for pictures, the final pipeline.
pub struct Simulation {
    /// The report.
    pub report: SimulationReport,
    /// The pipeline at the end (its map), if the system guided.
    pub navigator: Option<Navigator>,
}

/// A building's shared map the walk exchanges with (issue 6; the live
/// Zenoh link `crate::sync::link::SharedMapLink` is one). The closed loop
/// calls it around the pipeline, never inside a stage.
pub trait MapShare {
    /// Merges the shared map into the pipeline before its first frame;
    /// the cells it then knows.
    fn prior(&mut self, nav: &mut Navigator) -> usize;
    /// After each frame at walk time `t_s`: merges what arrived, hands out
    /// own evidence when due. Must not block.
    fn exchange(&mut self, t_s: f64, nav: &mut Navigator);
}

/// Where the closed loop's cues go on their way to the walker (issue 7:
/// a real vest over a serial port). The walker feels what this returns.
pub trait CueOutput {
    /// The pipeline's cue at walk time `t_s`; the cue the user gets.
    fn deliver(&mut self, t_s: f64, cue: Cue) -> Cue;
}

/// One processed frame, as the wearable's user interface sees it.
#[derive(Debug, Clone, Copy)]
pub struct WalkFrame<'a> {
    /// Walk time, s.
    pub t_s: f64,
    /// The pipeline's output.
    pub out: &'a NavOutput,
    /// The cue the user felt (through the vest, if any).
    pub felt: Cue,
}

/// Watches a walk frame by frame (the live wearable's status and spoken
/// messages, `run` and `demo`) and may end it.
pub trait WalkObserver {
    /// The system could not initialise at walk time `t_s` and asked the
    /// user to look around; `why` says what it lacked.
    fn initialising(&mut self, t_s: f64, why: &str) -> ControlFlow<()> {
        let _ = (t_s, why);
        ControlFlow::Continue(())
    }
    /// After each processed frame. `Break` ends the walk ("stopped").
    fn frame(&mut self, frame: &WalkFrame<'_>) -> ControlFlow<()>;
}

/// The walk's optional companions.
#[derive(Default)]
pub struct Companions<'a> {
    /// The building's shared map.
    pub share: Option<&'a mut dyn MapShare>,
    /// The vest the cues go through.
    pub vest: Option<&'a mut dyn CueOutput>,
    /// Who watches the walk.
    pub observer: Option<&'a mut dyn WalkObserver>,
}

/// Runs one trial from POI `from` to POI `to` on `level`, exchanging the
/// map and sending the cues through the `companions` given.
#[allow(clippy::too_many_arguments)]
pub fn simulate(
    building_name: &str,
    north_deg: f64,
    level: &LevelScene,
    from: (&str, Vector2<f64>),
    to: (&str, Vector2<f64>),
    opts: &SimulateOptions,
    companions: Companions<'_>,
    progress: &mut dyn FnMut(f64, f64),
) -> Result<Simulation> {
    let Companions {
        mut share,
        mut vest,
        mut observer,
    } = companions;
    let shortest = scripted_path(level, from.1, to.1)
        .with_context(|| format!("no walkable path from {:?} to {:?}", from.0, to.0))?;
    let shortest_m = shortest.length_m;
    let time_limit_s = 3.0 * shortest_m / opts.walker.walk_speed_mps + 60.0;
    // The user faces roughly along the way out, give or take 45 degrees.
    let offset = (splitmix(opts.seed) as f64 / u64::MAX as f64 - 0.5) * 90f64.to_radians();
    let heading = super::recording::initial_heading(&shortest.points) + offset;
    let mut walker = Walker::new(opts.walker, from.1, heading, 0.0);
    let k = opts.intrinsics;
    let mut renderer = Renderer::new(level, k);
    let mut imu = ImuSimulator::new(opts.imu, north_deg, opts.seed);
    let mut frame = RgbdFrame::new(&k);
    let dt = 1.0 / TICK_HZ as f64;
    let frame_every = (TICK_HZ / CAMERA_HZ) as u64;
    let imu_every = (TICK_HZ as f64 / opts.imu.rate_hz).round() as u64;
    let stand_ticks = (STAND_S * TICK_HZ as f64) as u64;
    let max_ticks = stand_ticks + (time_limit_s * TICK_HZ as f64) as u64;

    let mut accel = Vec::new();
    let mut mag = Vec::new();
    let mut gyro: Vec<(f64, Vector3<f64>)> = Vec::with_capacity(4096);
    let mut accel_log: Vec<(f64, Vector3<f64>)> = Vec::with_capacity(4096);
    let mut nav: Option<Navigator> = None;
    let mut frames = 0usize;
    let mut camera_frames = 0usize;
    let mut lost = 0usize;
    let mut times: Vec<NavTimes> = Vec::new();
    let mut expansions = Vec::new();
    let mut repair_pending = 0usize;
    let mut trace = Vec::new();
    // Where the walker was at each processed frame (map quality is judged
    // along it, with or without the trace).
    let mut walked: Vec<Vector2<f64>> = Vec::new();
    let mut last_cue: Option<Cue> = None;
    let mut cue_changes_by_kind = CueChanges::default();
    let mut stop_s = 0.0;
    let mut stop_by: Vec<(StopReason, f64)> = StopReason::ALL.iter().map(|&r| (r, 0.0)).collect();
    let mut min_clearance = f64::INFINITY;
    let mut max_pose_error_m = 0.0f64;
    let mut started_t: Option<f64> = None;
    let mut last_out: Option<NavOutput> = None;
    let mut ended = String::from("time limit");
    let mut said_arrived = false;
    let mut cane = CaneWalker::new(to.1);
    let mut init_attempts = 0;
    let mut prior_known_cells = None;
    let faults = opts.faults;
    let mut fault_rng = splitmix(opts.seed ^ 0xFA17);
    let mut fault_draw = move || {
        fault_rng = splitmix(fault_rng);
        fault_rng as f64 / u64::MAX as f64
    };
    let (mut dropped, mut late, mut blurred, mut straight_toward) =
        (0usize, 0usize, 0usize, 0usize);
    let mut straight_unsure = 0usize;
    let mut walking_toward = 0usize;
    // Whether the frame of the cue the walker has now lost tracking.
    let mut delivered_lost = false;
    // The cue last given to the walker.
    let mut given = Cue::StopScan;
    // Cues on their way to the walker: (due, frame time, cue), in order.
    let mut in_flight: std::collections::VecDeque<(f64, f64, Cue, bool)> =
        std::collections::VecDeque::new();
    let mut last_cue_t = f64::INFINITY;
    let mut watchdog_stops = 0usize;
    let mut blur_row = Vec::new();
    let mut last_processed_t = 0.0;
    let body_r = opts.walker.body_radius_m;
    let reach_m = body_r + opts.navigator.proximity_m;

    for tick in 0..max_ticks {
        let t = tick as f64 * dt;
        let pose = walker.camera_pose();
        if tick % imu_every == 0
            && let Some(s) = imu.push_pose(t, pose)
        {
            gyro.push((s.t_s, s.gyro_rps));
            accel_log.push((s.t_s, s.accel_mps2));
            // Up and north come from the IMU at the frame's instant: over
            // the whole stand for the first attempt, then (the user
            // scanning for the floor between retries) over the last
            // INIT_IMU_WINDOW_S only, or a turned head's depth would be
            // compared with the standing head's gravity.
            if nav.is_none() {
                if init_attempts > 0 {
                    let keep = (INIT_IMU_WINDOW_S * opts.imu.rate_hz).ceil() as usize;
                    if accel.len() >= keep {
                        accel.drain(..=accel.len() - keep);
                        mag.drain(..=mag.len() - keep);
                    }
                }
                accel.push(s.accel_mps2);
                mag.push(s.mag_ut);
            }
        }
        if tick >= stand_ticks && tick % frame_every == 0 {
            if opts.guide == Guide::Cane {
                // The baseline needs no camera.
                started_t.get_or_insert(t);
                frames += 1;
            } else {
                camera_frames += 1;
                renderer.render_into(
                    &pose,
                    &RenderSettings {
                        seed: opts.seed,
                        frame: camera_frames as u64,
                        noisy: true,
                    },
                    &mut frame,
                );
                let depth_scale = super::render::DEPTH_SCALE as f64;
                if nav.is_none() {
                    // Initialise from the first frames (floor, gravity, north,
                    // the start POI), retrying on the next frame on failure.
                    let input = InitInput {
                        depth: &frame.depth,
                        depth_scale,
                        accel_mps2: mean(&accel),
                        mag_ut: mean(&mag),
                        north_deg,
                        start: from.1,
                    };
                    match initialise(&InitConfig::default(), &k, &input) {
                        Ok(init) => {
                            if let Some(turn) = init.axis_snap_rad {
                                tracing::info!(
                                    turn_deg = turn.to_degrees(),
                                    "heading snapped to the building's axes by the walls in view"
                                );
                            }
                            let mut n = Navigator::new(
                                opts.navigator,
                                k,
                                level.size_m,
                                init.world_from_camera,
                            );
                            n.set_goal(to.1);
                            last_cue_t = t;
                            if let Some(share) = share.as_deref_mut() {
                                prior_known_cells = Some(share.prior(&mut n));
                            }
                            nav = Some(n);
                        }
                        Err(e) => {
                            // The system asks the user to look around (the
                            // error says what for) and tries again.
                            walker.give_cue(Cue::StopScan);
                            if let Some(o) = observer.as_deref_mut()
                                && o.initialising(t, &e.to_string()).is_break()
                            {
                                ended = "stopped".into();
                                break;
                            }
                            init_attempts += 1;
                            if init_attempts >= INIT_ATTEMPTS {
                                bail!("initialisation failed on {INIT_ATTEMPTS} frames: {e}");
                            }
                        }
                    }
                }
                // Faults act on frames after initialisation.
                let since_first = started_t.map_or(0.0, |s0| t - s0);
                let mut skip = false;
                if nav.is_some() && faults.any() {
                    if fault_draw() < faults.drop_fraction {
                        dropped += 1;
                        skip = true;
                    } else if faults
                        .blur
                        .is_some_and(|(b0, len)| since_first >= b0 && since_first < b0 + len)
                    {
                        motion_blur(&mut frame.rgb, k.width as usize, BLUR_PX, &mut blur_row);
                        blurred += 1;
                    }
                }
                // A late frame reaches the pipeline late, and the frames
                // behind it wait (they are processed in order).
                let mut due = in_flight.back().map_or(t, |&(d, _, _, _)| d.max(t));
                if !skip
                    && nav.is_some()
                    && faults.late_fraction > 0.0
                    && fault_draw() < faults.late_fraction
                {
                    late += 1;
                    due = due.max(t + faults.late_s);
                }
                if let Some(n) = nav.as_mut().filter(|_| !skip) {
                    let gyro_rot = integrate_gyro(&gyro, last_processed_t, t);
                    let accel_mean = mean_between(&accel_log, last_processed_t, t);
                    last_processed_t = t;
                    let out = n.step(&NavFrame {
                        t_s: t,
                        rgb: &frame.rgb,
                        depth: &frame.depth,
                        depth_scale,
                        gyro_cur_from_prev: gyro_rot,
                        accel_mps2: accel_mean,
                        pose_override: (opts.pose == PoseSource::Truth).then_some(pose),
                    });
                    started_t.get_or_insert(t);
                    frames += 1;
                    if out.tracking == TrackingState::Lost {
                        lost += 1;
                    }
                    times.push(out.times);
                    expansions.push(out.expanded as f64);
                    repair_pending += usize::from(out.repair_pending);
                    if last_cue != Some(out.cue) {
                        if let Some(before) = last_cue {
                            cue_changes_by_kind.count(before, out.cue);
                        }
                        last_cue = Some(out.cue);
                    }
                    if out.cue == Cue::StopScan {
                        let dt_frame = 1.0 / CAMERA_HZ as f64;
                        stop_s += dt_frame;
                        if let Some(r) = out.stop
                            && let Some(e) = stop_by.iter_mut().find(|e| e.0 == r)
                        {
                            e.1 += dt_frame;
                        }
                    }
                    let felt = match vest.as_deref_mut() {
                        Some(v) => v.deliver(t, out.cue),
                        None => out.cue,
                    };
                    in_flight.push_back((due, t, felt, out.tracking == TrackingState::Lost));
                    if due - t <= CUE_TIMEOUT_S {
                        last_cue_t = due;
                    }
                    if let Some(o) = observer.as_deref_mut() {
                        let wf = WalkFrame {
                            t_s: t,
                            out: &out,
                            felt,
                        };
                        if o.frame(&wf).is_break() {
                            ended = "stopped".into();
                            break;
                        }
                    }
                    walked.push(walker.position);
                    if opts.keep_trace {
                        let est = out.pose.translation.vector;
                        trace.push(TraceFrame {
                            t_s: t,
                            truth: [walker.position.x, walker.position.y],
                            estimate: [est.x, est.y],
                            cue: out.cue,
                            stop: out.stop,
                            waypoint: out.waypoint.map(|w| [w.at.x, w.at.y]),
                            heading_error_deg: Some(
                                wrap_angle(camera_heading(&out.pose) - camera_heading(&pose))
                                    .to_degrees(),
                            ),
                            body_heading_error_deg: Some(
                                wrap_angle(out.body_heading_rad - walker.heading_rad).to_degrees(),
                            ),
                            tracking: out.tracking,
                            collisions: Some(walker.collisions),
                            straight_toward_obstacle: false,
                        });
                    }
                    if out.cue == Cue::Arrived {
                        said_arrived = true;
                    }
                    max_pose_error_m = max_pose_error_m
                        .max((out.pose.translation.vector - pose.translation.vector).norm());
                    last_out = Some(out);
                    if let Some(share) = share.as_deref_mut() {
                        share.exchange(t, n);
                    }
                }
                // Drop IMU samples older than the last frame.
                let keep = gyro.partition_point(|s| s.0 < t - 0.5);
                gyro.drain(..keep);
                let keep = accel_log.partition_point(|s| s.0 < t - 0.5);
                accel_log.drain(..keep);
            }
            progress(walker.distance_m, shortest_m);
        }
        while let Some(&(due, frame_t, cue, lost_frame)) = in_flight.front() {
            if due > t {
                break;
            }
            in_flight.pop_front();
            // A cue whose frame is older than the watchdog's patience when
            // it arrives is withdrawn as the vest would.
            let felt = watchdog(cue, due - frame_t);
            watchdog_stops += usize::from(felt != cue);
            walker.give_cue(felt);
            given = felt;
            delivered_lost = lost_frame;
        }
        // The watchdog: no fresh cue for a while.
        if nav.is_some() && tick >= stand_ticks {
            let held = watchdog(given, t - last_cue_t);
            if held != given {
                walker.give_cue(held);
                given = held;
                watchdog_stops += 1;
            }
        }
        // Unsure: the cue's frame lost tracking, or no fresh cue came; the
        // cue given must then not be Straight (the walker's reaction delay
        // is the person's, not the system's).
        if tick >= stand_ticks
            && tick % frame_every == 0
            && given == Cue::Straight
            && (delivered_lost || t - last_cue_t > CUE_TIMEOUT_S)
        {
            straight_unsure += 1;
        }
        if tick >= stand_ticks && tick % frame_every == 0 {
            let f = Vector2::new(walker.heading_rad.cos(), walker.heading_rad.sin());
            let p = walker.position;
            let blocked =
                || !level.rectangle_is_clear(p, f, reach_m, ALERT_HALF_WIDTH * body_r, BODY_BAND_M);
            let walking = walker.acting_on() == Some(Cue::Straight);
            if (given == Cue::Straight || walking) && blocked() {
                straight_toward += usize::from(given == Cue::Straight);
                if given == Cue::Straight
                    && let Some(row) = trace.last_mut().filter(|row| row.t_s == t)
                {
                    row.straight_toward_obstacle = true;
                }
                walking_toward += usize::from(walking);
            }
        }
        if tick >= stand_ticks {
            match opts.guide {
                Guide::System => walker.step_cued(level, dt),
                Guide::Cane => cane.step(&mut walker, level, dt),
            }
            let c =
                level.clearance(walker.position, BODY_BAND_M, 3.0) - walker.params().body_radius_m;
            min_clearance = min_clearance.min(c);
        } else {
            walker.step_cued(level, dt);
        }
        if said_arrived && walker.speed_mps == 0.0 {
            ended = "arrived".into();
            break;
        }
        if opts.guide == Guide::Cane && (walker.position - to.1).norm() <= 0.5 {
            ended = "reached the goal".into();
            break;
        }
        if walker.collisions >= 10 {
            ended = "10 collisions".into();
            break;
        }
    }
    let final_distance_m = (walker.position - to.1).norm();
    let time_s = started_t.map_or(0.0, |s| walker.t_s - s);
    let cue_changes = cue_changes_by_kind.total();
    let arrived = match opts.guide {
        Guide::System => said_arrived && final_distance_m <= 0.5,
        Guide::Cane => final_distance_m <= 0.5,
    };
    let col = |f: fn(&NavTimes) -> f64| Quantiles::of(&times.iter().map(f).collect::<Vec<_>>());
    // Each stage's times sorted once, for both figures.
    let [
        odometry,
        voxel_map,
        traversability,
        global_map,
        chamfer,
        planning,
        guidance,
    ] = [
        col(|t| t.odometry_ms),
        col(|t| t.voxel_map_ms),
        col(|t| t.traversability_ms),
        col(|t| t.global_map_ms),
        col(|t| t.chamfer_ms),
        col(|t| t.planning_ms),
        col(|t| t.guidance_ms),
    ];
    let stages = |q: fn(&Quantiles) -> f64| StageTimes {
        odometry: q(&odometry),
        voxel_map: q(&voxel_map),
        traversability: q(&traversability),
        global_map: q(&global_map),
        chamfer: q(&chamfer),
        planning: q(&planning),
        guidance: q(&guidance),
    };
    let stages_ms = stages(|q| q.median);
    let stages_p99_ms = stages(|q| q.p99);
    let final_pose_error_m = last_out.map_or(0.0, |o| {
        (o.pose.translation.vector - walker.camera_pose().translation.vector).norm()
    });
    let map_quality = nav.as_ref().map_or(MapQuality::default(), |n| {
        map_quality(level, n.global_map(), &walked)
    });
    let report = SimulationReport {
        building: building_name.to_string(),
        from: from.0.to_string(),
        to: to.0.to_string(),
        seed: opts.seed,
        pose: opts.pose,
        guide: opts.guide,
        plan_work_per_frame: opts.navigator.plan_work_per_frame,
        arrived,
        final_distance_m,
        collisions: walker.collisions,
        time_s,
        time_limit_s,
        path_m: walker.distance_m,
        shortest_m,
        path_ratio: walker.distance_m / shortest_m,
        mean_speed_mps: if time_s > 0.0 {
            walker.distance_m / time_s
        } else {
            0.0
        },
        min_clearance_m: min_clearance,
        frames,
        lost_frames: lost,
        dropped_frames: dropped,
        late_frames: late,
        blurred_frames: blurred,
        straight_toward_obstacle: straight_toward,
        walking_toward_obstacle: walking_toward,
        watchdog_stops,
        straight_while_unsure: straight_unsure,
        faults,
        frame_ms: col(|t| t.total_ms),
        mapping_planning_cue_ms: col(|t| t.mapping_planning_cue_ms),
        stages_ms,
        stages_p99_ms,
        planner_expansions: Quantiles::of(&expansions),
        repair_pending_frames: repair_pending,
        cue_changes,
        cue_changes_per_min: if time_s > 0.0 {
            cue_changes as f64 / (time_s / 60.0)
        } else {
            0.0
        },
        cue_changes_by_kind,
        stop_scan_s: stop_s,
        stop_scan_by_reason_s: stop_by.into_iter().filter(|e| e.1 > 0.0).collect(),
        final_pose_error_m,
        max_pose_error_m,
        map_quality,
        ended,
        prior_known_cells,
        uploaded_tiles: None,
        trace,
    };
    Ok(Simulation {
        report,
        navigator: nav,
    })
}

/// How the final map did on one cell of the ground truth near the walked
/// path (see [`MapQuality`] for which cells are judged).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellJudgement {
    /// An obstacle's surface cell the map marks non-traversable (within
    /// one cell).
    Found,
    /// An obstacle's surface cell the camera saw, not marked.
    Missed,
    /// An obstacle's surface cell the camera never saw.
    Unseen,
    /// A free cell the map has classified, and not as an obstacle.
    Free,
    /// A free cell the map marks non-traversable.
    FreeMarkedOccupied,
}

/// Judges the final map against the ground-truth occupancy grid, cell by
/// cell within 3 m of the walked path: `judged(i, j, judgement)` for each
/// judged cell of the map's grid.
pub fn judge_map(
    level: &LevelScene,
    gtm: &GlobalMap,
    walked: &[Vector2<f64>],
    mut judged: impl FnMut(usize, usize, CellJudgement),
) {
    let cell = gtm.cell_m();
    let truth = OccupancyGrid::of_level(level, cell, (0.1, 1.8));
    // Cells within 3 m of the walked path.
    let mut near = vec![false; gtm.width() * gtm.height()];
    let r = (3.0 / cell).ceil() as i64;
    let mut last: Option<Vector2<f64>> = None;
    for &p in walked {
        if last.is_some_and(|l| (l - p).norm() < 0.25) {
            continue;
        }
        last = Some(p);
        let (ci, cj) = ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64);
        for j in (cj - r).max(0)..=(cj + r).min(gtm.height() as i64 - 1) {
            for i in (ci - r).max(0)..=(ci + r).min(gtm.width() as i64 - 1) {
                if ((i - ci) * (i - ci) + (j - cj) * (j - cj)) as f64 * cell * cell <= 9.0 {
                    near[j as usize * gtm.width() + i as usize] = true;
                }
            }
        }
    }
    let occupied = |i: i64, j: i64| -> bool {
        i >= 0
            && j >= 0
            && truth
                .cell_of(Vector2::new(
                    (i as f64 + 0.5) * cell,
                    (j as f64 + 0.5) * cell,
                ))
                .is_some_and(|(a, b)| truth.is_occupied(a, b))
    };
    let marked = |i: i64, j: i64| -> bool {
        i >= 0
            && j >= 0
            && (i as usize) < gtm.width()
            && (j as usize) < gtm.height()
            && gtm.state(i as usize, j as usize) == CellState::NonTraversable
    };
    let seen = |i: i64, j: i64| -> bool {
        i >= 0
            && j >= 0
            && (i as usize) < gtm.width()
            && (j as usize) < gtm.height()
            && gtm.log_odds(i as usize, j as usize) != 0
    };
    for j in 0..gtm.height() as i64 {
        for i in 0..gtm.width() as i64 {
            if !near[j as usize * gtm.width() + i as usize] {
                continue;
            }
            let around = |f: &dyn Fn(i64, i64) -> bool, d: i64| {
                (-d..=d).any(|b| (-d..=d).any(|a| f(i + a, j + b)))
            };
            let judgement = if occupied(i, j) {
                let surface = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .any(|&(a, b)| !occupied(i + a, j + b));
                if !surface {
                    continue;
                }
                if !around(&seen, 1) {
                    CellJudgement::Unseen
                } else if around(&marked, 1) {
                    CellJudgement::Found
                } else {
                    CellJudgement::Missed
                }
            } else if !around(&occupied, 1)
                && gtm.state(i as usize, j as usize) != CellState::Unknown
            {
                if marked(i, j) {
                    CellJudgement::FreeMarkedOccupied
                } else {
                    CellJudgement::Free
                }
            } else {
                continue;
            };
            judged(i as usize, j as usize, judgement);
        }
    }
}

/// Scores the final map against the ground-truth occupancy grid.
pub fn map_quality(level: &LevelScene, gtm: &GlobalMap, walked: &[Vector2<f64>]) -> MapQuality {
    let mut q = MapQuality::default();
    let (mut found, mut false_occ) = (0usize, 0usize);
    judge_map(level, gtm, walked, |_, _, judgement| match judgement {
        CellJudgement::Found => {
            q.obstacle_cells += 1;
            found += 1;
        }
        CellJudgement::Missed => q.obstacle_cells += 1,
        CellJudgement::Unseen => q.obstacle_cells_unseen += 1,
        CellJudgement::Free => q.free_cells += 1,
        CellJudgement::FreeMarkedOccupied => {
            q.free_cells += 1;
            false_occ += 1;
        }
    });
    q.obstacle_found = if q.obstacle_cells > 0 {
        found as f64 / q.obstacle_cells as f64
    } else {
        1.0
    };
    q.free_marked_occupied = if q.free_cells > 0 {
        false_occ as f64 / q.free_cells as f64
    } else {
        0.0
    };
    q
}

/// A simulated walk's [`map_picture`] with the map's errors against the
/// level's ground truth painted on: obstacle surface cells seen but not
/// marked red, free cells marked as obstacles magenta (the cells
/// [`map_quality`] counts against the map).
pub fn judged_map_picture(
    nav: &Navigator,
    trace: &[TraceFrame],
    start: Vector2<f64>,
    goal: Vector2<f64>,
    level: &LevelScene,
) -> image::RgbImage {
    let mut picture = map_picture(nav, trace, start, goal);
    mark_map_errors(&mut picture, level, nav.global_map(), trace);
    picture
}

/// Paints the map's errors against the ground truth onto a
/// [`map_picture`] of the same map: obstacle surface cells seen but not
/// marked red, free cells marked as obstacles magenta (the cells
/// [`map_quality`] counts against the map).
fn mark_map_errors(
    picture: &mut image::RgbImage,
    level: &LevelScene,
    gtm: &GlobalMap,
    trace: &[TraceFrame],
) {
    let walked: Vec<Vector2<f64>> = trace.iter().map(|f| Vector2::from(f.truth)).collect();
    let h = picture.height();
    judge_map(level, gtm, &walked, |i, j, judgement| {
        let colour = match judgement {
            CellJudgement::Missed => [230, 30, 30],
            CellJudgement::FreeMarkedOccupied => [230, 0, 230],
            _ => return,
        };
        if (i as u32) < picture.width() && (j as u32) < h {
            picture.put_pixel(i as u32, h - 1 - j as u32, image::Rgb(colour));
        }
    });
}

/// The baseline of Section 4.1: a walker with a long cane, who knows the
/// direction of the goal and follows walls. The cane finds obstacles on the
/// floor within 1 m ahead by contact (anything reaching below 0.7 m), not
/// overhangs; when it touches something, the walker turns toward the goal's
/// side along it.
struct CaneWalker {
    goal: Vector2<f64>,
    following: Option<f64>,
}

impl CaneWalker {
    fn new(goal: Vector2<f64>) -> CaneWalker {
        CaneWalker {
            goal,
            following: None,
        }
    }

    fn step(&mut self, walker: &mut Walker, level: &LevelScene, dt: f64) {
        let here = walker.position;
        let heading = walker.heading_rad;
        let fwd = Vector2::new(heading.cos(), heading.sin());
        // The cane sweeps the floor band up to 1 m ahead.
        let cane_band = (0.0, 0.7);
        let blocked =
            |dir: Vector2<f64>| !level.segment_is_clear(here, here + dir * 1.0, 0.2, cane_band);
        let to_goal = self.goal - here;
        let goal_heading = to_goal.y.atan2(to_goal.x);
        let err = crate::angle::wrap_angle(goal_heading - heading);
        let cue = if blocked(fwd) {
            // Turn toward the goal's side until the cane is clear.
            let side = self
                .following
                .unwrap_or(if err >= 0.0 { 1.0 } else { -1.0 });
            self.following = Some(side);
            if side > 0.0 {
                Cue::TurnLeft
            } else {
                Cue::TurnRight
            }
        } else {
            let turn = if err.abs() > 20f64.to_radians() {
                let dir = Vector2::new(goal_heading.cos(), goal_heading.sin());
                // Turn toward the goal only when the cane finds that way clear.
                !blocked(dir)
            } else {
                false
            };
            if turn {
                self.following = None;
                if err > 0.0 {
                    Cue::TurnLeft
                } else {
                    Cue::TurnRight
                }
            } else {
                Cue::Straight
            }
        };
        walker.give_cue(cue);
        walker.step_cued(level, dt);
    }
}

/// Smears an interleaved RGB image along its rows with a `width`-pixel box
/// (a fast yaw of the head during the exposure). `row` is scratch space.
fn motion_blur(rgb: &mut [u8], image_width: usize, width: usize, row: &mut Vec<u8>) {
    let stride = 3 * image_width;
    for line in rgb.chunks_exact_mut(stride) {
        row.clear();
        row.extend_from_slice(line);
        for c in 0..3 {
            let mut sum = 0u32;
            let mut n = 0u32;
            for x in 0..image_width + width / 2 {
                if x < image_width {
                    sum += row[3 * x + c] as u32;
                    n += 1;
                }
                if x >= width {
                    sum -= row[3 * (x - width) + c] as u32;
                    n -= 1;
                }
                if x >= width / 2 {
                    line[3 * (x - width / 2) + c] = (sum / n.max(1)) as u8;
                }
            }
        }
    }
}

fn splitmix(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The walked and estimated trajectories and waypoints over the final map,
/// like the paper's Fig. 12: free cells white, obstacles black, unknown
/// grey; the true trajectory blue, the estimate orange, waypoints green,
/// start a green disc and goal a red one. One pixel per map cell, north up.
pub fn map_picture(
    nav: &Navigator,
    trace: &[TraceFrame],
    start: Vector2<f64>,
    goal: Vector2<f64>,
) -> image::RgbImage {
    let gtm = nav.global_map();
    let (w, h) = (gtm.width() as u32, gtm.height() as u32);
    let mut img = image::RgbImage::new(w, h);
    for j in 0..h {
        for i in 0..w {
            let c = match gtm.state(i as usize, j as usize) {
                CellState::Traversable => [255, 255, 255],
                CellState::NonTraversable => [0, 0, 0],
                CellState::Unknown => [160, 160, 160],
            };
            img.put_pixel(i, h - 1 - j, image::Rgb(c));
        }
    }
    let cell = gtm.cell_m();
    let mut put = |p: Vector2<f64>, r: i64, c: [u8; 3]| {
        let (ci, cj) = ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64);
        for dj in -r..=r {
            for di in -r..=r {
                let (i, j) = (ci + di, cj + dj);
                if di * di + dj * dj <= r * r
                    && i >= 0
                    && j >= 0
                    && (i as u32) < w
                    && (j as u32) < h
                {
                    img.put_pixel(i as u32, h - 1 - j as u32, image::Rgb(c));
                }
            }
        }
    };
    for f in trace {
        if let Some(wp) = f.waypoint {
            put(Vector2::from(wp), 1, [40, 170, 60]);
        }
    }
    for f in trace {
        put(Vector2::from(f.estimate), 0, [240, 140, 20]);
        put(Vector2::from(f.truth), 0, [30, 80, 230]);
    }
    put(start, 5, [40, 170, 60]);
    put(goal, 5, [220, 40, 40]);
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The map of a walk along y = 1 m past a 1 m box at (4-5, 2-3): its
    /// south face marked, its north face seen only as the floor beyond it,
    /// its west and east faces never seen; one floor cell seen free and one
    /// marked as an obstacle.
    fn judged_box() -> (LevelScene, GlobalMap, Vec<Vector2<f64>>) {
        let b = wayfinder_api::building::Building::from_json(
            &serde_json::json!({
                "format": "wayfinder-building/1", "name": "T", "origin": {"lat": 0.0, "lon": 0.0}, "north_deg": 0.0,
                "levels": [{ "level": 0, "size": [10.0, 6.0], "ceiling": 2.5, "walls": [],
                  "clutter": [{ "label": "box", "min": [4.0, 2.0, 0.0], "max": [5.0, 3.0, 1.0] }] }],
                "pois": []
            })
            .to_string(),
        )
        .expect("valid");
        let level = LevelScene::new(&b.levels[0]);
        let mut gtm = GlobalMap::new(10.0, 6.0, 0.05, wayfinder_api::FusionRule::default());
        let rule = *gtm.rule();
        for i in 80..100 {
            gtm.observe(i, 40, rule.max); // south face
            gtm.observe(i, 60, rule.min); // floor north of the box
        }
        gtm.observe(40, 20, rule.min); // floor at (2, 1)
        gtm.observe(140, 20, rule.max); // floor at (7, 1), marked
        let walked = (10..=90)
            .map(|k| Vector2::new(0.1 * k as f64, 1.0))
            .collect();
        (level, gtm, walked)
    }

    #[test]
    fn the_map_is_judged_cell_by_cell_against_the_ground_truth() {
        let (level, gtm, walked) = judged_box();
        let mut judged = std::collections::HashMap::new();
        judge_map(&level, &gtm, &walked, |i, j, k| {
            judged.insert((i, j), k);
        });
        assert_eq!(judged.get(&(90, 40)), Some(&CellJudgement::Found));
        assert_eq!(judged.get(&(90, 59)), Some(&CellJudgement::Missed));
        assert_eq!(judged.get(&(80, 50)), Some(&CellJudgement::Unseen));
        assert_eq!(judged.get(&(40, 20)), Some(&CellJudgement::Free));
        assert_eq!(
            judged.get(&(140, 20)),
            Some(&CellJudgement::FreeMarkedOccupied)
        );
        assert_eq!(judged.get(&(90, 50)), None, "inside the box: not a face");
        assert_eq!(judged.get(&(90, 60)), None, "next to a face: neither");
        // Faces: the south row (20 cells) and the west and east cells next
        // to it (within a cell of a mark) found; the north row (20) missed;
        // the rest of the west and east faces (17 cells each) unseen.
        let q = map_quality(&level, &gtm, &walked);
        assert_eq!((q.obstacle_cells, q.obstacle_cells_unseen), (42, 34));
        assert!(
            (q.obstacle_found - 22.0 / 42.0).abs() < 1e-12,
            "{}",
            q.obstacle_found
        );
        assert_eq!(q.free_cells, 2);
        assert!((q.free_marked_occupied - 0.5).abs() < 1e-12);
    }

    #[test]
    fn the_map_picture_shows_missed_faces_and_false_obstacles() {
        let (level, gtm, walked) = judged_box();
        let trace: Vec<TraceFrame> = walked
            .iter()
            .map(|p| TraceFrame {
                t_s: 0.0,
                truth: [p.x, p.y],
                estimate: [p.x, p.y],
                cue: Cue::Straight,
                stop: None,
                waypoint: None,
                heading_error_deg: None,
                body_heading_error_deg: None,
                tracking: TrackingState::Ok,
                collisions: None,
                straight_toward_obstacle: false,
            })
            .collect();
        let (w, h) = (gtm.width() as u32, gtm.height() as u32);
        let mut picture = image::RgbImage::new(w, h);
        mark_map_errors(&mut picture, &level, &gtm, &trace);
        let at = |i: u32, j: u32| picture.get_pixel(i, h - 1 - j).0;
        assert_eq!(at(90, 59), [230, 30, 30], "missed face red");
        assert_eq!(at(140, 20), [230, 0, 230], "false obstacle magenta");
        assert_eq!(at(90, 40), [0, 0, 0], "found face untouched");
        assert_eq!(at(80, 50), [0, 0, 0], "unseen face untouched");
    }

    /// Walks one of the built-in samples from one POI to another.
    fn walk_sample(
        building: &str,
        (from, to): (&str, &str),
        opts: &SimulateOptions,
        companions: Companions<'_>,
    ) -> Result<Simulation> {
        let building = crate::cli::load_building(building)?;
        let level = crate::cli::level_scene(&building, Some(0))?;
        let (a, b) = (
            building.find_poi(from).expect("from"),
            building.find_poi(to).expect("to"),
        );
        simulate(
            &building.name,
            building.north_deg,
            &level,
            (&a.name, Vector2::from(a.at)),
            (&b.name, Vector2::from(b.at)),
            opts,
            companions,
            &mut |_, _| {},
        )
    }

    /// Counts the failed initialisations and stops the walk at its first
    /// pipeline frame.
    #[derive(Default)]
    struct FirstFrame {
        failures: Vec<String>,
        initialised: bool,
    }

    impl WalkObserver for FirstFrame {
        fn initialising(&mut self, _t_s: f64, why: &str) -> ControlFlow<()> {
            self.failures.push(why.to_owned());
            ControlFlow::Continue(())
        }
        fn frame(&mut self, _f: &WalkFrame<'_>) -> ControlFlow<()> {
            self.initialised = true;
            ControlFlow::Break(())
        }
    }

    /// A broken guide: Straight whatever the pipeline says.
    struct AlwaysStraight;

    impl CueOutput for AlwaysStraight {
        fn deliver(&mut self, _t_s: f64, _cue: Cue) -> Cue {
            Cue::Straight
        }
    }

    /// Stops the walk at walk time `0`, s.
    struct Until(f64);

    impl WalkObserver for Until {
        fn frame(&mut self, f: &WalkFrame<'_>) -> ControlFlow<()> {
            if f.t_s >= self.0 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        }
    }

    /// The measure the fault tests hold at 0 does see a Straight toward a
    /// wall: a walker always told Straight, from the office's kitchen, is
    /// counted on the frames before it meets one (in its first 12 s), and
    /// they are marked in the trace.
    #[test]
    fn a_straight_into_a_wall_is_counted() {
        let sim = walk_sample(
            "office",
            ("Kitchen", "Restroom"),
            &SimulateOptions::default(),
            Companions {
                vest: Some(&mut AlwaysStraight),
                observer: Some(&mut Until(12.0)),
                ..Companions::default()
            },
        )
        .expect("walks");
        let r = &sim.report;
        assert!(r.collisions > 0, "{}: never met a wall", r.ended);
        assert!(
            r.straight_toward_obstacle > 0,
            "no Straight toward a wall seen"
        );
        let marked = r
            .trace
            .iter()
            .filter(|f| f.straight_toward_obstacle)
            .count();
        assert_eq!(
            marked, r.straight_toward_obstacle,
            "every such frame is marked"
        );
        // Counted ahead of the contact, not only at it.
        let first = r
            .trace
            .iter()
            .position(|f| f.straight_toward_obstacle)
            .expect("marked");
        assert_eq!(
            r.trace[first].collisions,
            Some(0),
            "first counted at a contact, not before it"
        );
    }

    /// At the course's water fountain with seed 3 the first frames see no
    /// floor; the user scans, and the retries compare each frame with
    /// gravity at that frame's instant, not at the stand's (with which all
    /// 90 retries failed as "tilted 20.2 degrees from gravity" and the run
    /// failed).
    #[test]
    fn retries_after_a_failed_initialisation_use_gravity_at_the_frame() {
        let mut watch = FirstFrame::default();
        walk_sample(
            "mobility-course",
            ("Water fountain", "Entrance"),
            &SimulateOptions {
                seed: 3,
                ..SimulateOptions::default()
            },
            Companions {
                observer: Some(&mut watch),
                ..Companions::default()
            },
        )
        .expect("initialises");
        assert!(watch.initialised);
        assert!(
            !watch.failures.is_empty(),
            "the first attempt succeeded: this start no longer tests the retries"
        );
        // A retry or two may still meet the head mid-tilt.
        let gravity = watch
            .failures
            .iter()
            .filter(|w| w.contains("from gravity"))
            .count();
        assert!(gravity <= 3, "{:?}", watch.failures);
    }
}
