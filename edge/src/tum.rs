//! TUM RGB-D benchmark file formats (Sturm et al., IROS 2012).
//!
//! - Trajectories: one pose a line, `timestamp tx ty tz qx qy qz qw`, the
//!   pose of the camera in the world (world_from_camera), quaternion Hamilton
//!   order with w last; `#` lines are comments.
//! - Image lists (`rgb.txt`, `depth.txt`): `timestamp filename`.
//! - Depth PNGs: 16-bit grey, metres x 5000, 0 = no data.
//!
//! Timestamps are seconds, written with 6 decimals as TUM does.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

/// The non-empty, non-comment lines of a TUM text file, trimmed, with their
/// 1-based line numbers.
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(n, l)| (n + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

/// A file's text, with the path in the error.
fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
}

/// One timestamped pose of a trajectory.
pub type StampedPose = (f64, Isometry3<f64>);

/// Appends one trajectory line (with newline) to `out`.
pub fn push_pose_line(out: &mut String, t_s: f64, pose: &Isometry3<f64>) {
    let p = pose.translation.vector;
    let q = pose.rotation.quaternion();
    // Keep w >= 0 so equal rotations print equally.
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    let _ = writeln!(
        out,
        "{t_s:.6} {:.6} {:.6} {:.6} {:.7} {:.7} {:.7} {:.7}",
        p.x,
        p.y,
        p.z,
        s * q.i,
        s * q.j,
        s * q.k,
        s * q.w
    );
}

/// Parses a trajectory text; names the line of any malformed entry.
pub fn parse_trajectory(text: &str, origin: &str) -> Result<Vec<StampedPose>> {
    let mut poses = Vec::new();
    for (n, line) in data_lines(text) {
        let values: Vec<f64> = line
            .split_whitespace()
            .map(|v| v.parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("{origin}:{}: not a number in {line:?}", n))?;
        if values.len() != 8 {
            bail!(
                "{origin}:{}: expected 8 values (timestamp tx ty tz qx qy qz qw), found {}",
                n,
                values.len()
            );
        }
        if values.iter().any(|v| !v.is_finite()) {
            bail!("{origin}:{}: values must be finite", n);
        }
        let q = Quaternion::new(values[7], values[4], values[5], values[6]);
        if (q.norm() - 1.0).abs() > 1e-2 {
            bail!("{origin}:{}: quaternion norm {:.4} is not 1", n, q.norm());
        }
        poses.push((
            values[0],
            Isometry3::from_parts(
                Translation3::new(values[1], values[2], values[3]),
                UnitQuaternion::from_quaternion(q),
            ),
        ));
    }
    Ok(poses)
}

/// Reads a trajectory file.
pub fn read_trajectory(path: &Path) -> Result<Vec<StampedPose>> {
    let text = read_text(path)?;
    parse_trajectory(&text, &path.display().to_string())
}

/// Reads an image list (`rgb.txt`, `depth.txt`): (timestamp, file name).
pub fn read_image_list(path: &Path) -> Result<Vec<(f64, String)>> {
    let text = read_text(path)?;
    let mut out = Vec::new();
    for (n, line) in data_lines(&text) {
        let mut parts = line.split_whitespace();
        let (Some(t), Some(file)) = (parts.next(), parts.next()) else {
            bail!("{}:{}: expected `timestamp filename`", path.display(), n);
        };
        let t: f64 = t
            .parse()
            .with_context(|| format!("{}:{}: bad timestamp {t:?}", path.display(), n))?;
        out.push((t, file.to_string()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn pose_lines_round_trip() {
        let pose = Isometry3::new(Vector3::new(1.5, -2.25, 1.6), Vector3::new(0.1, -0.4, 2.0));
        let mut text = String::from("# a comment\n");
        push_pose_line(&mut text, 12.345678, &pose);
        let back = parse_trajectory(&text, "mem").expect("parses");
        assert_eq!(back.len(), 1);
        assert!((back[0].0 - 12.345678).abs() < 1e-9);
        assert!((back[0].1.translation.vector - pose.translation.vector).norm() < 1e-6);
        assert!(back[0].1.rotation.angle_to(&pose.rotation) < 1e-6);
    }

    #[test]
    fn malformed_lines_are_named() {
        let e = parse_trajectory("1 2 3\n", "gt.txt").expect_err("short line");
        assert!(e.to_string().contains("gt.txt:1"), "{e}");
        let e = parse_trajectory("1 0 0 0 0 0 0 2\n", "gt.txt").expect_err("bad quaternion");
        assert!(e.to_string().contains("norm"), "{e}");
    }
}

/// One associated RGB-D pair of a sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct FramePair {
    /// RGB timestamp, s (the frame's time).
    pub rgb_t_s: f64,
    /// RGB file, relative to the sequence folder.
    pub rgb: String,
    /// Depth timestamp, s.
    pub depth_t_s: f64,
    /// Depth file, relative to the sequence folder.
    pub depth: String,
}

/// A timestamped 3-vector from `accelerometer.txt` and friends.
pub type StampedVector = (f64, nalgebra::Vector3<f64>);

/// A TUM RGB-D folder: real TUM or one written by `record`.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// The folder.
    pub dir: std::path::PathBuf,
    /// Associated frames, in time order.
    pub frames: Vec<FramePair>,
    /// `camera.json`, if the folder has one.
    pub camera: Option<crate::camera::CameraInfo>,
    /// Accelerometer samples (m/s^2), if present.
    pub accelerometer: Vec<StampedVector>,
    /// Gyroscope samples (rad/s), if present (simulator recordings).
    pub gyroscope: Vec<StampedVector>,
    /// Magnetometer samples (uT), if present (simulator recordings).
    pub magnetometer: Vec<StampedVector>,
}

impl Sequence {
    /// Opens a folder: `associations.txt` if present, else `rgb.txt` and
    /// `depth.txt` associated by nearest timestamp (at most 0.02 s apart).
    pub fn open(dir: &Path) -> Result<Sequence> {
        if !dir.is_dir() {
            bail!("{} is not a folder", dir.display());
        }
        let assoc = dir.join("associations.txt");
        let frames = if assoc.exists() {
            read_associations(&assoc)?
        } else {
            let rgb = read_image_list(&dir.join("rgb.txt"))?;
            let depth = read_image_list(&dir.join("depth.txt"))?;
            let rs: Vec<f64> = rgb.iter().map(|r| r.0).collect();
            let ds: Vec<f64> = depth.iter().map(|d| d.0).collect();
            crate::evaluation::associate(&rs, &ds, 0.02)
                .into_iter()
                .map(|(i, j)| FramePair {
                    rgb_t_s: rgb[i].0,
                    rgb: rgb[i].1.clone(),
                    depth_t_s: depth[j].0,
                    depth: depth[j].1.clone(),
                })
                .collect()
        };
        if frames.is_empty() {
            bail!("{}: no associated RGB-D frames", dir.display());
        }
        let camera = match std::fs::read_to_string(dir.join("camera.json")) {
            Ok(text) => Some(
                serde_json::from_str(&text)
                    .with_context(|| format!("{}: invalid camera.json", dir.display()))?,
            ),
            Err(_) => None,
        };
        let vectors = |name: &str| -> Result<Vec<StampedVector>> {
            let path = dir.join(name);
            if path.exists() {
                read_vectors(&path)
            } else {
                Ok(Vec::new())
            }
        };
        Ok(Sequence {
            dir: dir.to_path_buf(),
            frames,
            camera,
            accelerometer: vectors("accelerometer.txt")?,
            gyroscope: vectors("gyroscope.txt")?,
            magnetometer: vectors("magnetometer.txt")?,
        })
    }
}

/// Reads `associations.txt`: `rgb_t rgb_file depth_t depth_file` lines.
pub fn read_associations(path: &Path) -> Result<Vec<FramePair>> {
    let text = read_text(path)?;
    let mut out = Vec::new();
    for (n, line) in data_lines(&text) {
        let parts: Vec<&str> = line.split_whitespace().collect();
        if parts.len() < 4 {
            bail!(
                "{}:{}: expected `rgb_t rgb_file depth_t depth_file`",
                path.display(),
                n
            );
        }
        let t = |s: &str| {
            s.parse::<f64>()
                .with_context(|| format!("{}:{}: bad timestamp {s:?}", path.display(), n))
        };
        out.push(FramePair {
            rgb_t_s: t(parts[0])?,
            rgb: parts[1].to_string(),
            depth_t_s: t(parts[2])?,
            depth: parts[3].to_string(),
        });
    }
    Ok(out)
}

/// Reads `timestamp x y z` lines.
pub fn read_vectors(path: &Path) -> Result<Vec<StampedVector>> {
    let text = read_text(path)?;
    let mut out = Vec::new();
    for (n, line) in data_lines(&text) {
        let v: Vec<f64> = line
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()
            .with_context(|| format!("{}:{}: not a number", path.display(), n))?;
        if v.len() != 4 {
            bail!("{}:{}: expected `timestamp x y z`", path.display(), n);
        }
        out.push((v[0], nalgebra::Vector3::new(v[1], v[2], v[3])));
    }
    Ok(out)
}
