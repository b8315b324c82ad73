//! The navigation subcommands: `plan` (D* Lite on an ASCII grid),
//! `simulate` (the closed loop: render, pipeline, cue, walker) and `replay`
//! (the same pipeline on a recorded sequence, no walker).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use nalgebra::Vector2;
use wayfinder_api::building::{Building, Poi};

use super::{initialise_sequence, level_scene, load_building, sequence_intrinsics};
use crate::planning::ascii_grid::AsciiGrid;
use crate::sim::closed_loop::{self, Guide, PoseSource, SimulateOptions};
use crate::sync::link::{LinkConfig, SharedMapLink};

/// `plan` arguments.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// ASCII grid: '#' blocked, '.' free, 'S' start, 'G' goal; first line is the top row.
    #[arg(long)]
    grid: PathBuf,
}

/// Pose source for `simulate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PoseArg {
    /// The visual odometry's estimate.
    Estimated,
    /// The true camera pose in place of the odometry's output.
    Truth,
}

/// Guide for `simulate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GuideArg {
    /// Wayfinder's cues.
    System,
    /// A long cane only (the paper's baseline).
    Cane,
}

impl From<PoseArg> for PoseSource {
    fn from(a: PoseArg) -> PoseSource {
        match a {
            PoseArg::Estimated => PoseSource::Estimated,
            PoseArg::Truth => PoseSource::Truth,
        }
    }
}

impl From<GuideArg> for Guide {
    fn from(a: GuideArg) -> Guide {
        match a {
            GuideArg::System => Guide::System,
            GuideArg::Cane => Guide::Cane,
        }
    }
}

/// `simulate` arguments.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Building file (wayfinder-building/1 JSON), or a built-in sample: office, mobility-course.
    #[arg(long, env = "WAYFINDER_BUILDING")]
    building: String,
    /// The POI the walker starts at.
    #[arg(long)]
    from: String,
    /// The destination POI.
    #[arg(long)]
    to: String,
    /// Seed of all noise and of the start heading.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// JSON report.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Picture of the final map, the walk, the waypoints and the map's errors against
    /// the ground truth (PNG, one pixel per cell).
    #[arg(long)]
    map: Option<PathBuf>,
    /// Pose source.
    #[arg(long, value_enum, default_value = "estimated")]
    pose: PoseArg,
    /// Guide.
    #[arg(long, value_enum, default_value = "system")]
    guide: GuideArg,
    /// Print the report's summary line only (no progress bar).
    #[arg(long)]
    quiet: bool,
    /// Share the map over Zenoh with the building servers: a router endpoint, e.g. tcp/10.0.0.2:7447 (repeatable: failover). Needs --building-id.
    #[arg(long = "zenoh", requires = "building_id")]
    zenoh: Vec<String>,
    /// The building's id on the servers (see `fetch`, or GET /v1/buildings?q=NAME).
    #[arg(long, requires = "zenoh")]
    building_id: Option<i64>,
    /// This wearable's id in the shared map's keys (letters, digits, '-', '_').
    #[arg(long, default_value = "sim-wearable")]
    device_id: String,
    /// Cache of shared maps (a folder per building): the walk starts from it, asks only for newer tiles, and works offline.
    #[arg(long, default_value = "wayfinder-cache")]
    cache: PathBuf,
    /// Walk time between map uploads, s.
    #[arg(long, default_value_t = 1.0)]
    upload_period_s: f64,
    /// Faults to inject.
    #[command(flatten)]
    faults: FaultArgs,
    /// How the pipeline plans.
    #[command(flatten)]
    planning: PlanningArgs,
    /// Send the cues to a haptic vest on this serial port (e.g. /dev/ttyACM0, or a `vest-emulator --pty`); the walk then runs in real time, and while the vest is not connected the walker gets Stop & Scan.
    #[arg(long)]
    vest: Option<String>,
}

/// Faults between the camera and the pipeline (`simulate`, `run`).
#[derive(Debug, Clone, Args)]
pub struct FaultArgs {
    /// Fault: drop this fraction of camera frames before the pipeline (0 to 1).
    #[arg(long, default_value_t = 0.0, value_parser = fraction)]
    drop_frames: f64,
    /// Fault: deliver this fraction of frames late (0 to 1), by --late-ms.
    #[arg(long, default_value_t = 0.0, value_parser = fraction)]
    late_frames: f64,
    /// How late a late frame is, ms.
    #[arg(long, default_value_t = 200.0)]
    late_ms: f64,
    /// Fault: motion-blur the frames from this many seconds after the first frame, for --blur-s.
    #[arg(long)]
    blur_at: Option<f64>,
    /// Length of the blurred burst, s.
    #[arg(long, default_value_t = 1.0)]
    blur_s: f64,
}

/// Planning settings of the pipeline (`simulate`, `trials`).
#[derive(Debug, Clone, Args)]
pub struct PlanningArgs {
    /// At most this much D* Lite repair work per frame (open-list entries;
    /// the user follows the last path meanwhile, for at most 3 frames); 0:
    /// every repair runs to the end. Default: the pipeline's, 12000.
    #[arg(long)]
    plan_work_per_frame: Option<usize>,
}

impl PlanningArgs {
    /// The pipeline's settings with these applied.
    pub fn navigator(&self) -> crate::navigator::NavigatorConfig {
        let mut c = crate::navigator::NavigatorConfig::default();
        if let Some(work) = self.plan_work_per_frame {
            c.plan_work_per_frame = (work > 0).then_some(work);
        }
        c
    }
}

impl FaultArgs {
    /// The faults.
    pub fn faults(&self) -> closed_loop::Faults {
        closed_loop::Faults {
            drop_fraction: self.drop_frames,
            late_fraction: self.late_frames,
            late_s: self.late_ms / 1e3,
            blur: self.blur_at.map(|at| (at, self.blur_s)),
        }
    }
}

/// `replay` arguments.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// TUM RGB-D folder (one written by `record`, or real data with an IMU).
    #[arg(long)]
    tum: PathBuf,
    /// The building the sequence was recorded in (file or sample name): its level's size and north.
    #[arg(long, env = "WAYFINDER_BUILDING")]
    building: String,
    /// The POI the sequence starts at (initialisation: floor, gravity, north, this position).
    #[arg(long)]
    from: String,
    /// A destination POI: plan and cue toward it on every frame.
    #[arg(long)]
    to: Option<String>,
    /// Intrinsics: fr1, fr2, fr3 or a camera.json; default: the folder's camera.json, else fr1.
    #[arg(long)]
    intrinsics: Option<String>,
    /// Picture of the final map and the estimated trajectory (PNG).
    #[arg(long)]
    map: Option<PathBuf>,
    /// JSON report: frames, lost frames, pipeline time per frame and per stage, cues.
    #[arg(long)]
    report: Option<PathBuf>,
}

/// `replay`: the pipeline over a recorded sequence.
pub fn replay(a: ReplayArgs) -> Result<()> {
    use crate::navigator::{Navigator, NavigatorConfig};
    use crate::odometry::TrackingState;
    use crate::sim::closed_loop::TraceFrame;
    use crate::stats::Quantiles;
    let building = load_building(&a.building)?;
    let from = find_poi(&building, &a.from, "--from")?;
    let to =
        a.to.as_deref()
            .map(|q| find_poi(&building, q, "--to"))
            .transpose()?;
    let level = level_scene(&building, Some(from.level))?;
    let seq = crate::tum::Sequence::open(&a.tum)?;
    let k = sequence_intrinsics(a.intrinsics.as_deref(), &seq)?;
    let depth_scale = seq.camera.map(|c| c.depth_scale).unwrap_or(5000.0);
    let (init, first) = initialise_sequence(
        &seq,
        &k,
        depth_scale,
        building.north_deg,
        Vector2::from(from.at),
    )?;
    let mut nav = Navigator::new(
        NavigatorConfig::default(),
        k,
        level.size_m,
        init.world_from_camera,
    );
    if let Some(to) = to {
        nav.set_goal(Vector2::from(to.at));
    }
    let mut trace = Vec::with_capacity(seq.frames.len());
    let (mut totals, mut mapping, mut lost) = (Vec::new(), Vec::new(), 0usize);
    let mut stops: Vec<(crate::guidance::StopReason, usize)> = Vec::new();
    crate::replay::navigate(&seq, &k, depth_scale, first, &mut nav, &mut |t, out, _| {
        lost += (out.tracking == TrackingState::Lost) as usize;
        totals.push(out.times.total_ms);
        mapping.push(out.times.mapping_planning_cue_ms);
        if let Some(r) = out.stop {
            match stops.iter_mut().find(|e| e.0 == r) {
                Some(e) => e.1 += 1,
                None => stops.push((r, 1)),
            }
        }
        trace.push(TraceFrame::unwalked(t, out));
        std::ops::ControlFlow::Continue(())
    })?;
    let frame_ms = Quantiles::of(&totals);
    let mapping_ms = Quantiles::of(&mapping);
    let known = (0..nav.global_map().height())
        .flat_map(|j| (0..nav.global_map().width()).map(move |i| (i, j)))
        .filter(|&(i, j)| nav.global_map().state(i, j) != wayfinder_api::CellState::Unknown)
        .count();
    println!(
        "{} frames from frame {first}, {lost} lost; pipeline {:.2} ms median / {:.2} ms p99 (mapping+planning+cue {:.2} ms); {:.1} m^2 of the level mapped",
        trace.len(),
        frame_ms.median,
        frame_ms.p99,
        mapping_ms.median,
        known as f64 * nav.global_map().cell_m().powi(2),
    );
    if let Some(path) = &a.report {
        let report = serde_json::json!({
            "frames": trace.len(),
            "first_frame": first,
            "lost_frames": lost,
            "frame_ms": frame_ms,
            "mapping_planning_cue_ms": mapping_ms,
            "mapped_m2": known as f64 * nav.global_map().cell_m().powi(2),
            "stop_scan_frames_by_reason": stops,
            "time_covers": "the pipeline from decoded images to the cue, not PNG decoding",
        });
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = &a.map {
        let goal = to.map_or(Vector2::from(from.at), |t| Vector2::from(t.at));
        closed_loop::map_picture(&nav, &trace, Vector2::from(from.at), goal)
            .save(path)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// A fraction in [0, 1].
fn fraction(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        _ => Err(format!("\"{text}\" is not a fraction between 0 and 1")),
    }
}

/// `plan --grid FILE`: prints `{"cost": ..., "path": [[x, y], ...]}`.
pub fn plan(a: PlanArgs) -> Result<()> {
    let text = std::fs::read_to_string(&a.grid)
        .with_context(|| format!("cannot read the grid {}", a.grid.display()))?;
    let grid = AsciiGrid::parse(&text).with_context(|| format!("{}", a.grid.display()))?;
    println!("{}", serde_json::to_string(&grid.plan())?);
    Ok(())
}

/// A POI by name or alias, with the known names in the error.
pub fn find_poi<'a>(building: &'a Building, query: &str, flag: &str) -> Result<&'a Poi> {
    building.find_poi(query).with_context(|| {
        let names: Vec<&str> = building.pois.iter().map(|p| p.name.as_str()).collect();
        format!(
            "{flag} {query:?}: no such POI in {} (POIs: {})",
            building.name,
            names.join(", ")
        )
    })
}

/// `simulate`: one closed-loop trial.
pub fn simulate(a: SimulateArgs) -> Result<()> {
    let building = load_building(&a.building)?;
    let from = find_poi(&building, &a.from, "--from")?;
    let to = find_poi(&building, &a.to, "--to")?;
    if from.level != to.level {
        bail!(
            "--from {:?} is on level {} and --to {:?} on level {}: trips between levels are not supported",
            from.name,
            from.level,
            to.name,
            to.level
        );
    }
    let level = level_scene(&building, Some(from.level))?;
    let opts = SimulateOptions {
        seed: a.seed,
        pose: a.pose.into(),
        guide: a.guide.into(),
        keep_trace: a.map.is_some() || a.report.is_some(),
        faults: a.faults.faults(),
        navigator: a.planning.navigator(),
        ..SimulateOptions::default()
    };
    let bar = (!a.quiet).then(|| {
        let b = indicatif::ProgressBar::new(100);
        b.set_style(
            indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}% of the shortest path")
                .expect("valid template")
                .progress_chars("=> "),
        );
        b.set_message(format!("{} -> {}", from.name, to.name));
        b
    });
    let mut link = match a.building_id {
        Some(id) => {
            let mut cfg = LinkConfig::new(a.zenoh.clone(), id, from.level, &a.device_id);
            cfg.cache_root = Some(a.cache.clone());
            cfg.upload_period_s = a.upload_period_s;
            Some(SharedMapLink::open(cfg)?)
        }
        None => None,
    };
    // Through a vest the walk runs in real time (its timing is the wall
    // clock's: ACK within 50 ms).
    let mut vest = a.vest.as_deref().map(|path| {
        crate::live::cues::LiveCues::new(
            Some(std::sync::Arc::new(crate::vest::link::Vest::open(path))),
            1.0,
        )
    });
    let mut sim = closed_loop::simulate(
        &building.name,
        building.north_deg,
        &level,
        (&from.name, Vector2::from(from.at)),
        (&to.name, Vector2::from(to.at)),
        &opts,
        closed_loop::Companions {
            share: link.as_mut().map(|l| l as &mut dyn closed_loop::MapShare),
            vest: vest.as_mut().map(|v| v as &mut dyn closed_loop::CueOutput),
            observer: None,
        },
        &mut |walked, shortest| {
            if let Some(b) = &bar {
                b.set_position((100.0 * walked / shortest).min(100.0) as u64);
            }
        },
    )?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let sync = match (link, sim.navigator.as_mut()) {
        (Some(link), Some(nav)) => {
            let report = link.finish(nav, std::time::Duration::from_secs(10));
            sim.report.uploaded_tiles = Some(report.uploaded_tiles);
            println!(
                "shared map: {} cells known before the first frame ({} tiles cached, {} downloaded{}), {} tiles received live, \
                 {} updates put with {} tiles acknowledged ({} repeats, {} rejected, {} unacknowledged), map version {}",
                report.prior_known_cells,
                report.cached_tiles,
                report.downloaded_tiles,
                if report.online_at_start {
                    ""
                } else {
                    "; offline at the start"
                },
                report.received_tiles,
                report.updates,
                report.uploaded_tiles,
                report.resends,
                report.rejected,
                report.unacknowledged_at_end,
                report.map_version,
            );
            Some(report)
        }
        _ => None,
    };
    if let Some(v) = &vest
        && let Some(link) = v.vest()
    {
        let s = link.status();
        println!(
            "vest {}: {:?}, {} cues sent, {} acknowledged, {} resends, {} heartbeats, {} openings; the walker got Stop & Scan on {} frames while it was not connected",
            s.path,
            s.state,
            s.cues_sent,
            s.cues_acked,
            s.resends,
            s.heartbeats,
            s.openings,
            v.withheld
        );
    }
    let r = &sim.report;
    let outcome = if r.arrived {
        "arrived".to_string()
    } else if r.ended == "arrived" {
        format!(
            "said Arrived {:.2} m from the goal (not within 0.5 m)",
            r.final_distance_m
        )
    } else {
        r.ended.clone()
    };
    println!(
        "{} -> {} ({}, {:?} pose, seed {}): {}; {} collisions, {:.1} s, {:.1} m walked (shortest {:.1} m, x{:.2}), {:.2} m/s, \
         min clearance {:.2} m, {} cue changes ({:.1}/min), Stop & Scan {:.1} s, Straight toward an obstacle on {} frames (walking toward one on {}); {} frames, {} lost{}, pipeline {:.2} ms median / {:.2} ms p99 \
         (mapping+planning+cue {:.2} ms); map: {:.1} % of obstacle cells found, {:.2} % of free cells marked occupied",
        r.from,
        r.to,
        r.guide.name(),
        r.pose,
        r.seed,
        outcome,
        r.collisions,
        r.time_s,
        r.path_m,
        r.shortest_m,
        r.path_ratio,
        r.mean_speed_mps,
        r.min_clearance_m,
        r.cue_changes,
        r.cue_changes_per_min,
        r.stop_scan_s,
        r.straight_toward_obstacle,
        r.walking_toward_obstacle,
        r.frames,
        r.lost_frames,
        if r.faults.any() {
            format!(
                " (faults: {} dropped, {} late, {} blurred)",
                r.dropped_frames, r.late_frames, r.blurred_frames
            )
        } else {
            String::new()
        },
        r.frame_ms.median,
        r.frame_ms.p99,
        r.mapping_planning_cue_ms.median,
        100.0 * r.map_quality.obstacle_found,
        100.0 * r.map_quality.free_marked_occupied,
    );
    if let Some(path) = &a.report {
        let mut json = serde_json::to_value(r)?;
        if let Some(sync) = &sync {
            json["sync"] = serde_json::to_value(sync)?;
        }
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let (Some(path), Some(nav)) = (&a.map, &sim.navigator) {
        let (start, goal) = (Vector2::from(from.at), Vector2::from(to.at));
        closed_loop::judged_map_picture(nav, &r.trace, start, goal, &level)
            .save(path)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
