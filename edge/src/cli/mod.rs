//! The `wayfinder-edge` subcommands.
//!
//! - `render`: one RGB-D view of a building from a standing position.
//! - `record`: a simulated walk between two POIs, as a TUM RGB-D folder.
//! - `bench`: times the hot stages on this machine.
//! - `plan`, `simulate`, `replay`: the planner on an ASCII grid; the closed
//!   loop; the pipeline on a recording ([`navigation`]).
//! - `demo`: shows what the system can do, with no setup.
//!
//! Buildings are files in the `wayfinder-building/1` format, or the name of a
//! built-in sample (`office`, `mobility-course`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::{Vector2, Vector3};
use wayfinder_api::building::Building;
use wayfinder_api::samples;

use crate::camera::{Intrinsics, Mount, world_from_camera};
use crate::sim::ground_truth::BODY_BAND_M;
use crate::sim::imu::ImuParams;
use crate::sim::recording::{self, Progress, RecordOptions};
use crate::sim::render::{RenderSettings, Renderer, RgbdFrame};
use crate::sim::scene::LevelScene;
use crate::sim::walker::WalkerParams;
use crate::stats::{Quantiles, quantile_sorted};
use crate::tum;

pub mod fetch;
pub mod live;
pub mod navigation;
pub mod trials;
pub mod vest;

/// The Wayfinder wearable: navigation pipeline, simulator and tools.
#[derive(Debug, Parser)]
#[command(name = "wayfinder-edge", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render one RGB-D view: rgb.png, depth.png (TUM: metres x 5000) and pose.txt.
    Render(RenderArgs),
    /// Record a simulated walk between two POIs as a TUM RGB-D folder.
    Record(RecordArgs),
    /// Time the hot stages on this machine (one core).
    Bench(BenchArgs),
    /// Visual odometry over a TUM RGB-D folder (real TUM or one written by `record`).
    Odometry(OdometryArgs),
    /// Score a trajectory against ground truth: ATE and RPE as the TUM benchmark tools define them.
    Evaluate(EvaluateArgs),
    /// Plan on an ASCII grid with D* Lite; prints {"cost": ..., "path": [[x, y], ...]}.
    Plan(navigation::PlanArgs),
    /// The closed loop: rendered frames through the pipeline, cues to a simulated walker.
    Simulate(navigation::SimulateArgs),
    /// Many closed-loop runs (start/goal pairs x seeds x guides) on every core, with the Section 4 summary tables.
    Trials(trials::TrialsArgs),
    /// The navigation pipeline over a recorded sequence (no walker): map picture and report.
    Replay(navigation::ReplayArgs),
    /// Show the whole system on this machine, no setup: server, wearable, a walk from Room 101C to the printer room.
    Demo(live::DemoArgs),
    /// The live wearable: frames from a source, navigation asked for by the phone API, cues to the vest.
    Run(live::RunArgs),
    /// Download a building's POIs and shared map over Zenoh to a folder.
    Fetch(fetch::FetchArgs),
    /// A vest emulator on a pseudo-terminal: prints its path and the motor states it receives.
    VestEmulator(vest::VestEmulatorArgs),
}

/// Which building, and which level of it.
#[derive(Debug, Args)]
pub struct BuildingArgs {
    /// Building file (wayfinder-building/1 JSON), or a built-in sample: office, mobility-course.
    #[arg(long, env = "WAYFINDER_BUILDING")]
    pub building: String,
    /// Level number (default: the first level in the file).
    #[arg(long)]
    pub level: Option<i32>,
}

/// The simulated sensor head: camera intrinsics and mount, IMU disturbance.
#[derive(Debug, Args)]
pub struct SensorArgs {
    /// Camera intrinsics: fr1, fr2, fr3 (TUM focal lengths and principal point, rendered without distortion), or a camera.json file.
    #[arg(long, default_value = "fr1")]
    pub intrinsics: String,
    /// Height of the camera on the glasses above the floor, m.
    #[arg(long, default_value_t = 1.60)]
    pub camera_height: f64,
    /// Downward pitch of the camera, degrees.
    #[arg(long, default_value_t = 15.0)]
    pub pitch_deg: f64,
    /// Amplitude of the indoor magnetic disturbance per axis, microtesla.
    #[arg(long, default_value_t = 1.0)]
    pub mag_disturbance: f64,
}

impl SensorArgs {
    /// The intrinsics to render with (always undistorted: the renderer is a
    /// pinhole).
    pub fn intrinsics(&self) -> Result<Intrinsics> {
        let k = match self.intrinsics.as_str() {
            "fr1" => Intrinsics::FR1,
            "fr2" => Intrinsics::FR2,
            "fr3" => Intrinsics::FR3,
            path => {
                let text = std::fs::read_to_string(path).with_context(|| {
                    format!("--intrinsics {path}: not fr1, fr2, fr3 or a readable camera.json")
                })?;
                let info: crate::camera::CameraInfo = serde_json::from_str(&text)
                    .with_context(|| format!("--intrinsics {path}: not a valid camera.json"))?;
                info.intrinsics()
            }
        };
        if k.width < 16
            || k.height < 16
            || k.width > 4096
            || k.height > 4096
            || !(k.fx > 0.0 && k.fy > 0.0)
        {
            bail!(
                "--intrinsics {}: image size {}x{} or focal length ({}, {}) is not usable",
                self.intrinsics,
                k.width,
                k.height,
                k.fx,
                k.fy
            );
        }
        // The renderer is a pinhole with a global shutter.
        Ok(Intrinsics {
            distortion: [0.0; 5],
            readout_s: 0.0,
            ..k
        })
    }

    /// The camera mount.
    pub fn mount(&self) -> Result<Mount> {
        if !(0.3..=2.5).contains(&self.camera_height) {
            bail!(
                "--camera-height {}: must be between 0.3 and 2.5 m",
                self.camera_height
            );
        }
        if !(-60.0..=80.0).contains(&self.pitch_deg) {
            bail!(
                "--pitch-deg {}: must be between -60 and 80 degrees",
                self.pitch_deg
            );
        }
        Ok(Mount {
            height_m: self.camera_height,
            pitch_down_rad: self.pitch_deg.to_radians(),
        })
    }
}

/// `render` arguments.
#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    building: BuildingArgs,
    #[command(flatten)]
    sensor: SensorArgs,
    /// Where the person stands and looks: X,Y in metres (building frame), YAW in degrees counter-clockwise from east.
    #[arg(long, value_name = "X,Y,YAW_DEG", allow_hyphen_values = true)]
    at: String,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Exact depth and colour (no sensor noise).
    #[arg(long)]
    no_noise: bool,
}

/// `record` arguments.
#[derive(Debug, Args)]
pub struct RecordArgs {
    #[command(flatten)]
    building: BuildingArgs,
    #[command(flatten)]
    sensor: SensorArgs,
    /// Start POI (name or alias).
    #[arg(long)]
    from: String,
    /// Destination POI (name or alias).
    #[arg(long)]
    to: String,
    /// Output folder (TUM RGB-D layout).
    #[arg(long)]
    out: PathBuf,
    /// Seed of all sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Walking speed, m/s.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Glance aside while walking: 60-degree head turns over 1 s every 4 s (peak 188 deg/s).
    #[arg(long)]
    head_turns: bool,
    /// Rolling-shutter readout of the simulated camera, ms (default 0: a global shutter; a Kinect-class camera: about 28).
    #[arg(long, default_value_t = 0.0)]
    readout_ms: f64,
}

/// `bench` arguments.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Building to render (file or sample name).
    #[arg(long, default_value = "office")]
    building: String,
    /// Frames to time.
    #[arg(long, default_value_t = 300)]
    frames: usize,
}

/// `odometry` arguments.
#[derive(Debug, Args)]
pub struct OdometryArgs {
    /// TUM RGB-D folder (associations.txt if present, else rgb.txt + depth.txt).
    #[arg(long)]
    tum: PathBuf,
    /// Trajectory to write (TUM format, world_from_camera, first frame at the origin).
    #[arg(long)]
    out: PathBuf,
    /// JSON report: frames, lost frames, time per frame and per stage.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Intrinsics: fr1, fr2, fr3 (with their distortion) or a camera.json; default: the folder's camera.json, else fr1.
    #[arg(long)]
    intrinsics: Option<String>,
    /// Ignore the folder's gyroscope.txt (no gyro rotation prior).
    #[arg(long)]
    no_gyro: bool,
    /// Print each frame's tracking health to stderr.
    #[arg(long)]
    trace: bool,
    /// Refine each motion photometrically at 1/4 scale (see the README for its measured effect).
    #[arg(long)]
    photometric: bool,
    /// Rolling-shutter readout of the colour camera, ms (default: the camera's; 28 for fr1/fr2/fr3, 0 for the simulator's global shutter).
    #[arg(long)]
    readout_ms: Option<f64>,
    /// Initialise in this building's frame (Section 3.1: floor plane, gravity, magnetometer); needs --from.
    #[arg(long, requires = "from")]
    building: Option<String>,
    /// The POI the user starts at (with --building).
    #[arg(long, requires = "building")]
    from: Option<String>,
}

/// `evaluate` arguments.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// Ground-truth trajectory (TUM format).
    #[arg(long)]
    gt: PathBuf,
    /// Estimated trajectory (TUM format).
    #[arg(long)]
    est: PathBuf,
    /// RPE time delta, s.
    #[arg(long, default_value_t = 1.0)]
    delta: f64,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render(a) => render(a),
        Command::Record(a) => record(a),
        Command::Bench(a) => bench(a),
        Command::Evaluate(a) => evaluate(a),
        Command::Odometry(a) => odometry(a),
        Command::Plan(a) => navigation::plan(a),
        Command::Simulate(a) => navigation::simulate(a),
        Command::Trials(a) => trials::trials(a),
        Command::Replay(a) => navigation::replay(a),
        Command::Demo(a) => live::demo(a),
        Command::Run(a) => live::run(a),
        Command::Fetch(a) => fetch::run(a),
        Command::VestEmulator(a) => vest::run(a),
    }
}

/// Loads a building file, or a built-in sample by name.
pub fn load_building(arg: &str) -> Result<Building> {
    let path = Path::new(arg);
    // A file by that name, else a sample (a folder named like a sample,
    // say the `--out` of an earlier batch, does not hide it).
    if path.is_file() {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read building file {}", path.display()))?;
        return Building::from_json(&text)
            .with_context(|| format!("building file {} is invalid", path.display()));
    }
    match samples::load(arg) {
        Some(b) => b.with_context(|| format!("built-in sample {arg} is invalid")),
        None if path.exists() => bail!("{arg} is a folder, not a building file"),
        None => {
            let names: Vec<&str> = samples::ALL.iter().map(|(n, _)| *n).collect();
            bail!(
                "cannot read building file {arg}: no such file (built-in samples: {})",
                names.join(", ")
            )
        }
    }
}

/// The scene of the chosen level.
pub fn level_scene(building: &Building, level: Option<i32>) -> Result<LevelScene> {
    let chosen = match level {
        Some(l) => building.level(l).with_context(|| {
            let known: Vec<String> = building
                .levels
                .iter()
                .map(|l| l.level.to_string())
                .collect();
            format!(
                "building {} has no level {l} (levels: {})",
                building.name,
                known.join(", ")
            )
        })?,
        None => &building.levels[0],
    };
    Ok(LevelScene::new(chosen))
}

fn parse_at(text: &str) -> Result<(f64, f64, f64)> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("--at {text:?}: expected X,Y,YAW_DEG (three comma-separated numbers)");
    }
    let mut v = [0.0; 3];
    for (slot, (name, p)) in v.iter_mut().zip(["X", "Y", "YAW_DEG"].iter().zip(&parts)) {
        *slot = p
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .with_context(|| format!("--at {text:?}: {name} {p:?} is not a number"))?;
    }
    Ok((v[0], v[1], v[2]))
}

fn render(a: RenderArgs) -> Result<()> {
    let building = load_building(&a.building.building)?;
    let level = level_scene(&building, a.building.level)?;
    let (x, y, yaw_deg) = parse_at(&a.at)?;
    let at = Vector2::new(x, y);
    if !(0.0..=level.size_m[0]).contains(&x) || !(0.0..=level.size_m[1]).contains(&y) {
        bail!(
            "--at: point ({x}, {y}) lies outside level {} ({} x {} m)",
            level.level,
            level.size_m[0],
            level.size_m[1]
        );
    }
    if let Some(id) = level.body_contact(at, 1e-6, BODY_BAND_M) {
        bail!(
            "--at: point ({x}, {y}) lies inside {} on level {}",
            level.solid_name(id),
            level.level
        );
    }
    let mount = Mount::default();
    let pose = world_from_camera(
        Vector3::new(x, y, mount.height_m),
        yaw_deg.to_radians(),
        mount.pitch_down_rad,
        0.0,
    );
    let k = Intrinsics::simulated_fr1();
    let frame = Renderer::render_once(
        &level,
        k,
        &pose,
        &RenderSettings {
            seed: a.seed,
            frame: 0,
            noisy: !a.no_noise,
        },
    );
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    write_frame(&a.out, "", &frame)?;
    let mut pose_txt =
        String::from("# timestamp tx ty tz qx qy qz qw (world_from_camera, building frame)\n");
    tum::push_pose_line(&mut pose_txt, 0.0, &pose);
    std::fs::write(a.out.join("pose.txt"), pose_txt)?;
    println!(
        "rendered {} at ({x}, {y}) facing {yaw_deg} deg: {} (depth coverage {:.0} %)",
        building.name,
        a.out.display(),
        100.0 * frame.depth_coverage()
    );
    Ok(())
}

/// Writes `{prefix}rgb.png` and `{prefix}depth.png`.
fn write_frame(dir: &Path, prefix: &str, frame: &RgbdFrame) -> Result<()> {
    recording::write_png(
        &dir.join(format!("{prefix}rgb.png")),
        frame.width,
        frame.height,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &frame.rgb,
    )?;
    let be: Vec<u8> = frame.depth.iter().flat_map(|d| d.to_be_bytes()).collect();
    recording::write_png(
        &dir.join(format!("{prefix}depth.png")),
        frame.width,
        frame.height,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &be,
    )
}

fn progress_bar(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} frames ({eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

fn record_between(
    building: &Building,
    level: &LevelScene,
    from: &str,
    to: &str,
    out: &Path,
    opts: &RecordOptions,
) -> Result<recording::RecordSummary> {
    let (a, b) = (
        navigation::find_poi(building, from, "--from")?,
        navigation::find_poi(building, to, "--to")?,
    );
    for p in [a, b] {
        if p.level != level.level {
            bail!(
                "POI {:?} is on level {}, the walk is on level {} (walks between levels are not supported)",
                p.name,
                p.level,
                level.level
            );
        }
    }
    let path = recording::scripted_path(level, Vector2::from(a.at), Vector2::from(b.at))
        .with_context(|| format!("no walkable path from {:?} to {:?}", a.name, b.name))?;
    let bar = progress_bar(0, &format!("{} -> {}", a.name, b.name));
    let description = format!(
        "{}: {} -> {}, seed {}",
        building.name, a.name, b.name, opts.seed
    );
    let summary = recording::record_walk(
        level,
        building.north_deg,
        &path,
        out,
        &description,
        opts,
        &mut |p: Progress| {
            bar.set_length(p.expected_frames.max(p.frames) as u64);
            bar.set_position(p.frames as u64);
        },
    )?;
    bar.finish_and_clear();
    Ok(summary)
}

fn record(a: RecordArgs) -> Result<()> {
    if !(a.speed.is_finite() && a.speed > 0.05 && a.speed <= 2.5) {
        bail!(
            "--speed {}: walking speed must be between 0.05 and 2.5 m/s",
            a.speed
        );
    }
    let building = load_building(&a.building.building)?;
    let level = match a.building.level {
        Some(_) => level_scene(&building, a.building.level)?,
        None => {
            let l = building.find_poi(&a.from).map(|p| p.level);
            level_scene(&building, l)?
        }
    };
    if !(a.sensor.mag_disturbance.is_finite() && (0.0..=50.0).contains(&a.sensor.mag_disturbance)) {
        bail!(
            "--mag-disturbance {}: must be between 0 and 50 microtesla",
            a.sensor.mag_disturbance
        );
    }
    if !(0.0..=100.0).contains(&a.readout_ms) {
        bail!(
            "--readout-ms {}: must be between 0 (global shutter) and 100 ms",
            a.readout_ms
        );
    }
    let opts = RecordOptions {
        seed: a.seed,
        walker: WalkerParams {
            walk_speed_mps: a.speed,
            mount: a.sensor.mount()?,
            glances: a.head_turns.then(crate::sim::walker::Glances::fast),
            ..WalkerParams::default()
        },
        intrinsics: Intrinsics {
            readout_s: a.readout_ms / 1000.0,
            ..a.sensor.intrinsics()?
        },
        imu: ImuParams {
            mag_disturbance_ut: a.sensor.mag_disturbance,
            ..ImuParams::default()
        },
        ..RecordOptions::default()
    };
    let s = &record_between(&building, &level, &a.from, &a.to, &a.out, &opts)?;
    println!(
        "recorded {} frames ({:.1} s, {:.1} m walked, path {:.1} m, {} collisions) to {}",
        s.frames,
        s.duration_s,
        s.distance_m,
        s.path_m,
        s.collisions,
        a.out.display()
    );
    if !s.reached {
        bail!("the walker did not reach {:?} within the time limit", a.to);
    }
    Ok(())
}

/// Intrinsics for a sequence: the flag, else the folder's camera.json,
/// else TUM fr1 with its distortion.
pub(crate) fn sequence_intrinsics(flag: Option<&str>, seq: &tum::Sequence) -> Result<Intrinsics> {
    Ok(match flag {
        Some("fr1") => Intrinsics::FR1,
        Some("fr2") => Intrinsics::FR2,
        Some("fr3") => Intrinsics::FR3,
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| {
                format!("--intrinsics {path}: not fr1, fr2, fr3 or a readable camera.json")
            })?;
            serde_json::from_str::<crate::camera::CameraInfo>(&text)
                .with_context(|| format!("--intrinsics {path}: not a valid camera.json"))?
                .intrinsics()
        }
        None => seq
            .camera
            .map(|c| c.intrinsics())
            .unwrap_or(Intrinsics::FR1),
    })
}

/// The `f` quantile (nearest rank) of sorted values; 0 if there are none.
fn odometry(a: OdometryArgs) -> Result<()> {
    use crate::odometry::{OdometryConfig, VisualOdometry};
    let seq = tum::Sequence::open(&a.tum)?;
    let mut k = sequence_intrinsics(a.intrinsics.as_deref(), &seq)?;
    if let Some(ms) = a.readout_ms {
        if !(0.0..=100.0).contains(&ms) {
            bail!("--readout-ms {ms}: must be between 0 (global shutter) and 100 ms");
        }
        k.readout_s = ms / 1000.0;
    }
    let depth_scale = seq.camera.map(|c| c.depth_scale).unwrap_or(5000.0);
    let use_gyro = !a.no_gyro && !seq.gyroscope.is_empty();
    let cfg = OdometryConfig {
        photometric: a.photometric,
        ..OdometryConfig::default()
    };
    let mut vo = VisualOdometry::new(cfg, k);
    let mut init_report = serde_json::Value::Null;
    if let (Some(b), Some(from)) = (&a.building, &a.from) {
        let building = load_building(b)?;
        let poi = building
            .find_poi(from)
            .with_context(|| format!("--from {from:?}: no such POI in {}", building.name))?;
        let (init, frame) = initialise_sequence(
            &seq,
            &k,
            depth_scale,
            building.north_deg,
            Vector2::from(poi.at),
        )?;
        vo.reset(init.world_from_camera);
        init_report = serde_json::json!({
            "frame": frame, "height_m": init.height_m, "floor_inliers": init.floor_inliers,
            "floor_gravity_angle_deg": init.floor_gravity_angle_rad.to_degrees(), "start_poi": poi.name,
        });
    }
    let bar = progress_bar(seq.frames.len() as u64, "odometry");
    let run = crate::replay::odometry(
        &seq,
        &k,
        depth_scale,
        &mut vo,
        use_gyro,
        &mut |pair, out| {
            if a.trace {
                eprintln!(
                    "{:.3} {:?} f {} m {} i {} e {:.2}",
                    pair.rgb_t_s,
                    out.health.state,
                    out.health.features,
                    out.health.matches,
                    out.health.inliers,
                    out.health.reprojection_px
                );
            }
            bar.inc(1);
        },
    )?;
    bar.finish_and_clear();
    let mut traj = String::from(
        "# timestamp tx ty tz qx qy qz qw (world_from_camera; world = first camera frame, or the building with --building)\n",
    );
    for (t, pose) in &run.poses {
        tum::push_pose_line(&mut traj, *t, pose);
    }
    let crate::replay::OdometryRun {
        lost,
        degraded,
        keyframes,
        totals,
        stages,
        inliers,
        ..
    } = &run;
    let (lost, degraded, keyframes) = (*lost, *degraded, *keyframes);
    std::fs::write(&a.out, traj).with_context(|| format!("cannot write {}", a.out.display()))?;
    let Quantiles { median, p99 } = Quantiles::of(totals);
    let names = [
        "pyramid",
        "features",
        "initial_rotation",
        "matching",
        "clique",
        "refine",
    ];
    let stage_medians: serde_json::Map<String, serde_json::Value> = names
        .iter()
        .zip(stages)
        .map(|(n, v)| {
            (
                format!("{n}_ms"),
                serde_json::json!(Quantiles::of(v).median),
            )
        })
        .collect();
    let report = serde_json::json!({
        "frames": seq.frames.len(),
        "lost_frames": lost,
        "degraded_frames": degraded,
        "keyframes": keyframes,
        "inliers_median": Quantiles::of(inliers).median,
        "ms_per_frame": { "median": median, "p99": p99, "mean": totals.iter().sum::<f64>() / totals.len().max(1) as f64 },
        "stage_ms_median": stage_medians,
        "gyro_prior": use_gyro,
        "initialisation": init_report,
        "intrinsics": k,
        "timing": "odometry only, from decoded images to pose; PNG decoding is not counted",
    });
    if let Some(path) = &a.report {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    println!(
        "{} frames, {lost} lost, {degraded} degraded, {keyframes} key frames; {median:.2} ms/frame median, {p99:.2} ms p99 (odometry only); trajectory: {}",
        seq.frames.len(),
        a.out.display()
    );
    Ok(())
}

/// Initialises on the first frame whose floor, gravity and north agree
/// (up to one second of frames), with the IMU averaged over the first 0.8 s
/// (the user stands still while the system starts).
pub(crate) fn initialise_sequence(
    seq: &tum::Sequence,
    k: &Intrinsics,
    depth_scale: f64,
    north_deg: f64,
    start: Vector2<f64>,
) -> Result<(crate::initialisation::Initialisation, usize)> {
    use crate::initialisation::{InitConfig, InitInput, initialise, mean};
    let t0 = seq.frames[0].rgb_t_s;
    let window = |v: &[tum::StampedVector]| {
        mean(
            &v.iter()
                .filter(|s| s.0 - t0 < 0.8)
                .map(|s| s.1)
                .collect::<Vec<_>>(),
        )
    };
    let (accel, mag) = (window(&seq.accelerometer), window(&seq.magnetometer));
    let mut last = None;
    for (i, pair) in seq.frames.iter().take(30).enumerate() {
        let (_, depth) = crate::replay::load_rgbd(seq, pair, k)?;
        let input = InitInput {
            depth: &depth,
            depth_scale,
            accel_mps2: accel,
            mag_ut: mag,
            north_deg,
            start,
        };
        match initialise(&InitConfig::default(), k, &input) {
            Ok(init) => return Ok((init, i)),
            Err(e) => last = Some(e),
        }
    }
    Err(anyhow::anyhow!(
        "initialisation failed on the first 30 frames: {}",
        last.expect("tried")
    ))
}

fn evaluate(a: EvaluateArgs) -> Result<()> {
    if !(a.delta.is_finite() && a.delta > 0.0) {
        bail!("--delta {}: must be a positive number of seconds", a.delta);
    }
    let gt = tum::read_trajectory(&a.gt)?;
    let est = tum::read_trajectory(&a.est)?;
    let ate = crate::evaluation::absolute_trajectory_error(&gt, &est).with_context(|| {
        format!(
            "fewer than 3 poses of {} match {} in time (0.02 s)",
            a.est.display(),
            a.gt.display()
        )
    })?;
    let rpe = crate::evaluation::relative_pose_error(&gt, &est, a.delta)
        .with_context(|| format!("no pose pairs {} s apart to compare", a.delta))?;
    if a.json {
        let v = serde_json::json!({
            "ate_rmse_m": ate.rmse_m, "ate_pairs": ate.pairs,
            "rpe_delta_s": rpe.delta_s, "rpe_translation_rmse_m": rpe.translation_rmse_m,
            "rpe_rotation_rmse_deg": rpe.rotation_rmse_deg, "rpe_pairs": rpe.pairs,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "ATE RMSE: {:.4} m ({} pairs, Horn-aligned, no scale)",
            ate.rmse_m, ate.pairs
        );
        let per = if (a.delta - 1.0).abs() < 1e-12 {
            "/s"
        } else {
            ""
        };
        println!(
            "RPE at {} s: translation {:.4} m{per}, rotation {:.3} deg{per} (RMSE over {} pairs)",
            a.delta, rpe.translation_rmse_m, rpe.rotation_rmse_deg, rpe.pairs
        );
    }
    Ok(())
}

/// Per-frame render timings along a scripted walk of the sample, one core.
fn bench(a: BenchArgs) -> Result<()> {
    let building = load_building(&a.building)?;
    let level = level_scene(&building, None)?;
    let k = Intrinsics::simulated_fr1();
    let mut renderer = Renderer::new(&level, k);
    let mut frame = RgbdFrame::new(&k);
    let poses = recording::walk_poses(&building, &level, a.frames)?;
    // Warm-up.
    for p in poses.iter().take(10) {
        renderer.render_into(
            p,
            &RenderSettings {
                seed: 1,
                frame: 0,
                noisy: true,
            },
            &mut frame,
        );
    }
    let mut ms = Vec::with_capacity(poses.len());
    for (i, p) in poses.iter().enumerate() {
        let t = Instant::now();
        renderer.render_into(
            p,
            &RenderSettings {
                seed: 1,
                frame: i as u64,
                noisy: true,
            },
            &mut frame,
        );
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    ms.sort_by(f64::total_cmp);
    let q = |f: f64| quantile_sorted(&ms, f);
    println!(
        "render 640x480 RGB-D, {} ({} faces), {} frames: median {:.2} ms, p90 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        building.name,
        renderer.face_count(),
        ms.len(),
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0)
    );
    Ok(())
}
