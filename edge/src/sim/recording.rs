//! Records a simulated walk as a TUM RGB-D folder, so the same readers and
//! standard tools (`evo`, TUM's scripts) load simulated and real sequences.
//!
//! Layout written: `rgb/` and `depth/` PNGs named by timestamp, `rgb.txt`,
//! `depth.txt`, `associations.txt`, `groundtruth.txt` (world_from_camera at
//! every frame: world = the building frame, z up; camera x right, y down, z
//! forward), `accelerometer.txt`, `gyroscope.txt`, `magnetometer.txt`
//! (`timestamp x y z`, IMU = camera frame, m/s^2, rad/s, uT), `camera.json`,
//! `camera.yaml`, and `walk.json` (what was walked, and with which seed).
//!
//! Timing: the body is simulated at 600 Hz (the least common multiple of the
//! 30 Hz camera and the 200 Hz IMU), so every sample falls on a tick. The
//! walker stands still for the first second (what a user does while the
//! system initialises), then walks.

use std::fmt::Write as _;
use std::fs;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use nalgebra::{Isometry3, Vector2, Vector3};
use serde::Serialize;
use wayfinder_api::building::Building;

use super::ground_truth::{BODY_RADIUS_M, FreePath, shortest_free_path};
use super::imu::{ImuParams, ImuSample, ImuSimulator};
use super::render::{RenderSettings, Renderer, RgbdFrame};
use super::scene::LevelScene;
use super::walker::{PathFollower, Walker, WalkerParams};
use crate::camera::{CameraInfo, Intrinsics, Mount, world_from_camera};
use crate::tum;

/// Body simulation rate, Hz.
pub const TICK_HZ: u32 = 600;
/// Camera rate, Hz.
pub const CAMERA_HZ: u32 = 30;
/// Standing still before walking, s.
pub const STAND_S: f64 = 1.0;

/// How to record.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    /// Seed of all noise.
    pub seed: u64,
    /// The walker (speed, head motion, mount).
    pub walker: WalkerParams,
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// IMU model.
    pub imu: ImuParams,
    /// Time of the first frame, s.
    pub start_time_s: f64,
    /// Give up after this long, s.
    pub max_duration_s: f64,
}

impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            seed: 1,
            walker: WalkerParams::default(),
            intrinsics: Intrinsics::simulated_fr1(),
            imu: ImuParams::default(),
            start_time_s: 0.0,
            max_duration_s: 600.0,
        }
    }
}

/// What a recording did.
#[derive(Debug, Clone, Serialize)]
pub struct RecordSummary {
    /// Folder written.
    pub out_dir: PathBuf,
    /// RGB-D frames written.
    pub frames: usize,
    /// IMU samples written.
    pub imu_samples: usize,
    /// Duration, s.
    pub duration_s: f64,
    /// Distance walked, m.
    pub distance_m: f64,
    /// Length of the scripted path, m.
    pub path_m: f64,
    /// Collisions of the walker (should be 0 on a scripted walk).
    pub collisions: u32,
    /// Median render time per frame, ms (one core).
    pub render_ms_median: f64,
    /// Whether the walker reached the end of the path.
    pub reached: bool,
}

/// Progress of a recording, for a progress bar.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Frames so far.
    pub frames: usize,
    /// Expected frames in all.
    pub expected_frames: usize,
}

/// The path a scripted recording walks from `from` to `to`: the shortest free
/// path with a few centimetres of slack beyond the body radius (so following
/// it does not graze corners), or exactly the body radius where slack does not
/// fit.
pub fn scripted_path(level: &LevelScene, from: Vector2<f64>, to: Vector2<f64>) -> Result<FreePath> {
    let mut last_err = None;
    for radius in [
        BODY_RADIUS_M + 0.07,
        BODY_RADIUS_M + 0.04,
        BODY_RADIUS_M + 0.01,
    ] {
        match shortest_free_path(level, from, to, radius) {
            Ok(p) => return Ok(p),
            Err(e) => last_err = Some(e),
        }
    }
    Err(last_err.expect("tried at least once").into())
}

/// The heading of a path at its start: toward the point half a metre along
/// it (the first segment alone may be a grid-snapping stub).
pub fn initial_heading(points: &[Vector2<f64>]) -> f64 {
    let d = point_along(points, 0.5).0 - points[0];
    d.y.atan2(d.x)
}

/// The point `d` metres along a polyline (its end if shorter) and the
/// heading of the segment there.
pub fn point_along(points: &[Vector2<f64>], mut d: f64) -> (Vector2<f64>, f64) {
    for w in points.windows(2) {
        let seg = w[1] - w[0];
        let len = seg.norm();
        if d <= len && len > 0.0 {
            return (w[0] + seg * (d / len), seg.y.atan2(seg.x));
        }
        d -= len;
    }
    let n = points.len();
    let seg = points[n - 1] - points[n.saturating_sub(2)];
    (points[n - 1], seg.y.atan2(seg.x))
}

/// `n` camera poses spaced evenly along the free path between the first and
/// the last POI of a level, with a gentle head sway (no walker dynamics, no
/// IMU): inputs for benchmarks and per-frame tests.
pub fn walk_poses(
    building: &Building,
    level: &LevelScene,
    n: usize,
) -> Result<Vec<Isometry3<f64>>> {
    let pois: Vec<_> = building
        .pois
        .iter()
        .filter(|p| p.level == level.level)
        .collect();
    if pois.len() < 2 {
        bail!(
            "{} needs two POIs on level {} to walk between",
            building.name,
            level.level
        );
    }
    let (a, b) = (
        Vector2::from(pois[0].at),
        Vector2::from(pois[pois.len() - 1].at),
    );
    let path = shortest_free_path(level, a, b, BODY_RADIUS_M)?;
    let mount = Mount::default();
    Ok((0..n)
        .map(|i| {
            let (p, heading) =
                point_along(&path.points, path.length_m * i as f64 / n.max(2) as f64);
            let sway = 5f64.to_radians() * (i as f64 * 0.1).sin();
            world_from_camera(
                Vector3::new(p.x, p.y, mount.height_m),
                heading + sway,
                mount.pitch_down_rad,
                0.0,
            )
        })
        .collect())
}

/// A frame on its way to the PNG writers.
struct Job {
    t_s: f64,
    frame: RgbdFrame,
}

/// Walks `path` on `level` and writes the recording to `out_dir`.
pub fn record_walk(
    level: &LevelScene,
    north_deg: f64,
    path: &FreePath,
    out_dir: &Path,
    description: &str,
    opts: &RecordOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<RecordSummary> {
    if path.points.len() < 2 {
        bail!("the path to walk needs at least two points");
    }
    for sub in ["rgb", "depth"] {
        fs::create_dir_all(out_dir.join(sub))
            .with_context(|| format!("cannot create {}", out_dir.join(sub).display()))?;
    }
    let k = opts.intrinsics;
    let mut renderer = Renderer::new(level, k);
    let mut shutter = super::rolling_shutter::RollingShutter::new(k);
    let mut prev_pose: Option<Isometry3<f64>> = None;
    let mut imu = ImuSimulator::new(opts.imu, north_deg, opts.seed);
    let first = path.points[1] - path.points[0];
    let mut walker = Walker::new(
        opts.walker,
        path.points[0],
        first.y.atan2(first.x),
        opts.start_time_s,
    );
    let mut follower = PathFollower::new(path.points.clone());
    let expected_frames = ((path.length_m / opts.walker.walk_speed_mps * 1.15 + STAND_S + 1.0)
        * CAMERA_HZ as f64) as usize;

    // PNG encoding runs on two threads beside the renderer; buffers cycle
    // back through `free_tx` so the steady state allocates no frames.
    let (job_tx, job_rx) = mpsc::sync_channel::<Job>(4);
    let job_rx = Arc::new(Mutex::new(job_rx));
    let (free_tx, free_rx) = mpsc::channel::<RgbdFrame>();
    let mut writers = Vec::new();
    for _ in 0..2 {
        let rx = Arc::clone(&job_rx);
        let free_tx = free_tx.clone();
        let dir = out_dir.to_path_buf();
        writers.push(std::thread::spawn(move || -> Result<()> {
            let mut be = Vec::new();
            loop {
                let job = match rx.lock().map(|r| r.recv()) {
                    Ok(Ok(job)) => job,
                    _ => return Ok(()),
                };
                let name = format!("{:.6}.png", job.t_s);
                write_png(
                    &dir.join("rgb").join(&name),
                    job.frame.width,
                    job.frame.height,
                    png::ColorType::Rgb,
                    png::BitDepth::Eight,
                    &job.frame.rgb,
                )?;
                be.clear();
                be.extend(job.frame.depth.iter().flat_map(|d| d.to_be_bytes()));
                write_png(
                    &dir.join("depth").join(&name),
                    job.frame.width,
                    job.frame.height,
                    png::ColorType::Grayscale,
                    png::BitDepth::Sixteen,
                    &be,
                )?;
                let _ = free_tx.send(job.frame);
            }
        }));
    }
    drop(free_tx);

    let mut rgb_txt =
        String::from("# color images\n# file: 'wayfinder simulator'\n# timestamp filename\n");
    let mut depth_txt =
        String::from("# depth maps\n# file: 'wayfinder simulator'\n# timestamp filename\n");
    let mut assoc = String::new();
    let mut gt = format!(
        "# ground truth trajectory\n# file: 'wayfinder simulator: {description}'\n# timestamp tx ty tz qx qy qz qw\n"
    );
    let mut accel =
        String::from("# accelerometer data\n# file: 'wayfinder simulator'\n# timestamp ax ay az\n");
    let mut gyro = String::from(
        "# gyroscope data (rad/s)\n# file: 'wayfinder simulator'\n# timestamp gx gy gz\n",
    );
    let mut mag = String::from(
        "# magnetometer data (uT)\n# file: 'wayfinder simulator'\n# timestamp mx my mz\n",
    );

    let dt = 1.0 / TICK_HZ as f64;
    let frame_every = (TICK_HZ / CAMERA_HZ) as u64;
    let imu_every = (TICK_HZ as f64 / opts.imu.rate_hz).round() as u64;
    let stand_ticks = (STAND_S * TICK_HZ as f64) as u64;
    // A scripted walk takes about path / speed; three times that (plus the
    // standing start) means the walker is stuck.
    let limit_s = opts
        .max_duration_s
        .min(3.0 * path.length_m / opts.walker.walk_speed_mps + STAND_S + 30.0);
    let max_ticks = (limit_s * TICK_HZ as f64) as u64;
    let mut frames = 0usize;
    let mut imu_samples = 0usize;
    let mut render_ms = Vec::with_capacity(expected_frames);
    let mut reached = false;
    let mut after_reach = 0u64;
    let mut write_imu = |s: &ImuSample| {
        let _ = writeln!(
            accel,
            "{:.6} {:.6} {:.6} {:.6}",
            s.t_s, s.accel_mps2.x, s.accel_mps2.y, s.accel_mps2.z
        );
        let _ = writeln!(
            gyro,
            "{:.6} {:.7} {:.7} {:.7}",
            s.t_s, s.gyro_rps.x, s.gyro_rps.y, s.gyro_rps.z
        );
        let _ = writeln!(
            mag,
            "{:.6} {:.4} {:.4} {:.4}",
            s.t_s, s.mag_ut.x, s.mag_ut.y, s.mag_ut.z
        );
    };
    for tick in 0..max_ticks {
        let t = opts.start_time_s + tick as f64 * dt;
        let pose: Isometry3<f64> = walker.camera_pose();
        if tick % imu_every == 0
            && let Some(s) = imu.push_pose(t, pose)
        {
            write_imu(&s);
            imu_samples += 1;
        }
        if tick % frame_every == 0 {
            let mut frame = free_rx.try_recv().unwrap_or_else(|_| RgbdFrame::new(&k));
            let started = Instant::now();
            renderer.render_into(
                &pose,
                &RenderSettings {
                    seed: opts.seed,
                    frame: frames as u64,
                    noisy: true,
                },
                &mut frame,
            );
            if k.readout_s > 0.0 {
                // The head's angular velocity over the last tick (camera frame).
                let omega = prev_pose.map_or(Vector3::zeros(), |p| {
                    (p.rotation.inverse() * pose.rotation).scaled_axis() / dt
                });
                shutter.apply(&mut frame, &omega);
            }
            render_ms.push(started.elapsed().as_secs_f64() * 1e3);
            let name = format!("{t:.6}.png");
            let _ = writeln!(rgb_txt, "{t:.6} rgb/{name}");
            let _ = writeln!(depth_txt, "{t:.6} depth/{name}");
            let _ = writeln!(assoc, "{t:.6} rgb/{name} {t:.6} depth/{name}");
            tum::push_pose_line(&mut gt, t, &pose);
            if job_tx.send(Job { t_s: t, frame }).is_err() {
                break; // A writer failed; its error is reported below.
            }
            frames += 1;
            progress(Progress {
                frames,
                expected_frames,
            });
            if reached {
                after_reach += 1;
                // Half a second standing at the goal ends the recording.
                if after_reach >= (CAMERA_HZ / 2) as u64 {
                    break;
                }
            }
        }
        prev_pose = Some(pose);
        if tick < stand_ticks {
            walker.step_cued(level, dt); // No cue yet: standing still.
        } else {
            reached |= walker.step_scripted(level, dt, &mut follower);
        }
    }
    drop(job_tx);
    for w in writers {
        w.join()
            .map_err(|_| anyhow::anyhow!("a PNG writer thread panicked"))??;
    }
    let files = [
        ("rgb.txt", &rgb_txt),
        ("depth.txt", &depth_txt),
        ("associations.txt", &assoc),
        ("groundtruth.txt", &gt),
        ("accelerometer.txt", &accel),
        ("gyroscope.txt", &gyro),
        ("magnetometer.txt", &mag),
    ];
    for (name, text) in files {
        fs::write(out_dir.join(name), text)
            .with_context(|| format!("cannot write {}", out_dir.join(name).display()))?;
    }
    let info = CameraInfo::new(&k, CAMERA_HZ as f64);
    fs::write(
        out_dir.join("camera.json"),
        serde_json::to_string_pretty(&info)?,
    )?;
    fs::write(out_dir.join("camera.yaml"), info.to_yaml())?;
    render_ms.sort_by(f64::total_cmp);
    let summary = RecordSummary {
        out_dir: out_dir.to_path_buf(),
        frames,
        imu_samples,
        duration_s: frames as f64 / CAMERA_HZ as f64,
        distance_m: walker.distance_m,
        path_m: path.length_m,
        collisions: walker.collisions,
        render_ms_median: render_ms.get(render_ms.len() / 2).copied().unwrap_or(0.0),
        reached,
    };
    let walk = serde_json::json!({
        "description": description,
        "seed": opts.seed,
        "walk_speed_mps": opts.walker.walk_speed_mps,
        "path": path.points.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
        "summary": &summary,
    });
    fs::write(
        out_dir.join("walk.json"),
        serde_json::to_string_pretty(&walk)?,
    )?;
    Ok(summary)
}

/// Writes a PNG with fast compression (recordings are large; speed matters
/// more than a few percent of size).
pub fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<()> {
    let file =
        fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), width, height);
    encoder.set_color(color);
    encoder.set_depth(depth);
    encoder.set_compression(png::Compression::Fast);
    let mut writer = encoder
        .write_header()
        .with_context(|| format!("cannot write {}", path.display()))?;
    writer
        .write_image_data(data)
        .with_context(|| format!("cannot write {}", path.display()))?;
    writer
        .finish()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
