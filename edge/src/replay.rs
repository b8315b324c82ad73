//! Replays a recorded RGB-D sequence (a TUM folder, real or simulated)
//! through the odometry ([`odometry`]: poses, health and timings) or the
//! whole navigator ([`navigate`], as `replay` and the live `tum:` source
//! do): decodes each frame, integrates the gyroscope and averages the
//! accelerometer between frames when the folder has them, and steps. PNG decoding is I/O and is not timed.

use std::ops::ControlFlow;

use anyhow::{Context, Result, bail};

use crate::camera::Intrinsics;
use crate::gravity_levelling::mean_between;
use crate::navigator::{NavFrame, NavOutput, Navigator};
use crate::odometry::{OdometryOutput, TrackingState, VisualOdometry, integrate_gyro};
use crate::tum::{FramePair, Sequence, StampedPose};

/// Decodes one RGB-D pair; checks sizes against the intrinsics.
pub fn load_rgbd(
    seq: &Sequence,
    pair: &FramePair,
    k: &Intrinsics,
) -> Result<(image::RgbImage, Vec<u16>)> {
    let rgb = image::open(seq.dir.join(&pair.rgb))
        .with_context(|| format!("cannot decode {}", pair.rgb))?
        .to_rgb8();
    let depth = match image::open(seq.dir.join(&pair.depth))
        .with_context(|| format!("cannot decode {}", pair.depth))?
    {
        image::DynamicImage::ImageLuma16(d) => d.into_raw(),
        other => bail!(
            "{}: depth must be a 16-bit grey PNG, found {:?}",
            pair.depth,
            other.color()
        ),
    };
    if rgb.width() != k.width || rgb.height() != k.height || depth.len() != k.pixel_count() {
        bail!(
            "{}: image size {}x{} does not match the intrinsics ({}x{})",
            pair.rgb,
            rgb.width(),
            rgb.height(),
            k.width,
            k.height
        );
    }
    Ok((rgb, depth))
}

/// What a replay produced.
#[derive(Debug, Clone, Default)]
pub struct OdometryRun {
    /// One pose per frame (world_from_camera).
    pub poses: Vec<StampedPose>,
    /// Frames whose estimate failed.
    pub lost: usize,
    /// Frames with a weak estimate.
    pub degraded: usize,
    /// Key frames taken.
    pub keyframes: usize,
    /// Odometry time per frame, ms.
    pub totals: Vec<f64>,
    /// Per-stage times per frame, ms: pyramid, features, initial rotation,
    /// matching, clique, refine.
    pub stages: [Vec<f64>; 6],
    /// Inliers per frame.
    pub inliers: Vec<f64>,
}

/// Runs `vo` over every frame of `seq`; `each` sees every frame's output.
pub fn odometry(
    seq: &Sequence,
    k: &Intrinsics,
    depth_scale: f64,
    vo: &mut VisualOdometry,
    use_gyro: bool,
    each: &mut dyn FnMut(&FramePair, &OdometryOutput),
) -> Result<OdometryRun> {
    let mut run = OdometryRun::default();
    let mut prev_t: Option<f64> = None;
    for pair in &seq.frames {
        let (rgb, depth) = load_rgbd(seq, pair, k)?;
        let gyro = match (use_gyro, prev_t) {
            (true, Some(t0)) => integrate_gyro(&seq.gyroscope, t0, pair.rgb_t_s),
            _ => None,
        };
        let out = vo.step(pair.rgb_t_s, rgb.as_raw(), &depth, depth_scale, gyro);
        prev_t = Some(pair.rgb_t_s);
        run.poses.push((pair.rgb_t_s, out.world_from_camera));
        let t = out.times;
        run.totals.push(t.total_ms);
        for (s, v) in run.stages.iter_mut().zip([
            t.pyramid_ms,
            t.features_ms,
            t.rotation_ms,
            t.matching_ms,
            t.clique_ms,
            t.refine_ms,
        ]) {
            s.push(v);
        }
        match out.health.state {
            TrackingState::Lost => run.lost += 1,
            TrackingState::Degraded => run.degraded += 1,
            TrackingState::Ok => {}
        }
        run.keyframes += out.health.new_keyframe as usize;
        run.inliers.push(out.health.inliers as f64);
        each(pair, &out);
    }
    Ok(run)
}

/// Runs `nav` over the frames of `seq` from `first` (the frame it was
/// initialised on), as the wearable would live: each frame decoded, the
/// gyroscope integrated since the frame before, one navigator step. `each`
/// sees every frame's time (s since frame `first`), its output and the
/// navigator, and can stop the replay.
pub fn navigate(
    seq: &Sequence,
    k: &Intrinsics,
    depth_scale: f64,
    first: usize,
    nav: &mut Navigator,
    each: &mut dyn FnMut(f64, &NavOutput, &mut Navigator) -> ControlFlow<()>,
) -> Result<()> {
    let Some(t0) = seq.frames.get(first).map(|f| f.rgb_t_s) else {
        bail!(
            "{}: no frame {first} to start from ({} frames)",
            seq.dir.display(),
            seq.frames.len()
        );
    };
    let mut prev_t: Option<f64> = None;
    for pair in &seq.frames[first..] {
        let (rgb, depth) =
            load_rgbd(seq, pair, k).with_context(|| format!("frame at {:.3} s", pair.rgb_t_s))?;
        let gyro = prev_t.and_then(|t| integrate_gyro(&seq.gyroscope, t, pair.rgb_t_s));
        let accel = prev_t.and_then(|t| mean_between(&seq.accelerometer, t, pair.rgb_t_s));
        prev_t = Some(pair.rgb_t_s);
        let t = pair.rgb_t_s - t0;
        let out = nav.step(&NavFrame {
            t_s: t,
            rgb: rgb.as_raw(),
            depth: &depth,
            depth_scale,
            gyro_cur_from_prev: gyro,
            accel_mps2: accel,
            pose_override: None,
        });
        if each(t, &out, nav).is_break() {
            break;
        }
    }
    Ok(())
}
