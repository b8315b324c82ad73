//! Trajectory accuracy with the definitions of the TUM RGB-D benchmark tools
//! (`evaluate_ate.py`, `evaluate_rpe.py`, Sturm et al. 2012).
//!
//! - ATE: estimated and ground-truth poses associated by nearest timestamp
//!   (at most 0.02 s apart, each used once), estimated positions aligned to
//!   ground truth by Horn's method (rotation and translation, no scale), RMSE
//!   of the position differences, metres.
//! - RPE with a fixed delta in seconds: for each estimated pose i, the
//!   estimated pose j nearest to `t_i + delta` (pairs ending at the last pose
//!   are dropped, as the script does); ground truth at the nearest stamps
//!   (within 0.02 s); error `inv(inv(G_i) G_j) * inv(E_i) E_j`; RMSE of its
//!   translation (m) and rotation angle (degrees). With delta = 1 s these are
//!   m/s and deg/s.

use nalgebra::Isometry3;

use crate::absolute_orientation::HornAccumulator;
use crate::tum::StampedPose;

/// Largest timestamp difference of an association, seconds (TUM default).
pub const MAX_TIME_DIFFERENCE_S: f64 = 0.02;

/// Absolute trajectory error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ate {
    /// RMSE of aligned position differences, m.
    pub rmse_m: f64,
    /// Associated pose pairs.
    pub pairs: usize,
}

/// Relative pose error at a fixed time delta.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rpe {
    /// The delta, s.
    pub delta_s: f64,
    /// RMSE of the translational error, m (per delta).
    pub translation_rmse_m: f64,
    /// RMSE of the rotational error, degrees (per delta).
    pub rotation_rmse_deg: f64,
    /// Pose pairs compared.
    pub pairs: usize,
}

/// Index of the stamp in `stamps` (sorted) closest to `t`.
fn closest(stamps: &[f64], t: f64) -> usize {
    let i = stamps.partition_point(|&s| s < t);
    if i == 0 {
        0
    } else if i == stamps.len() {
        stamps.len() - 1
    } else if (stamps[i] - t).abs() < (t - stamps[i - 1]).abs() {
        i
    } else {
        i - 1
    }
}

/// TUM `associate.py`: candidate pairs within the offset, best first, each
/// stamp used once; returned sorted by the first stamp.
pub fn associate(a: &[f64], b: &[f64], max_difference_s: f64) -> Vec<(usize, usize)> {
    let mut candidates = Vec::new();
    for (i, &ta) in a.iter().enumerate() {
        // Only stamps of b near ta can qualify.
        let lo = b.partition_point(|&s| s < ta - max_difference_s);
        for (j, &tb) in b.iter().enumerate().skip(lo) {
            if tb > ta + max_difference_s {
                break;
            }
            candidates.push(((ta - tb).abs(), i, j));
        }
    }
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let (mut used_a, mut used_b) = (vec![false; a.len()], vec![false; b.len()]);
    let mut pairs = Vec::new();
    for (_, i, j) in candidates {
        if !used_a[i] && !used_b[j] {
            used_a[i] = true;
            used_b[j] = true;
            pairs.push((i, j));
        }
    }
    pairs.sort();
    pairs
}

fn sorted(traj: &[StampedPose]) -> Vec<StampedPose> {
    let mut t = traj.to_vec();
    t.sort_by(|a, b| a.0.total_cmp(&b.0));
    t
}

/// ATE of `estimate` against `ground_truth` (any order; sorted inside).
pub fn absolute_trajectory_error(
    ground_truth: &[StampedPose],
    estimate: &[StampedPose],
) -> Option<Ate> {
    let (gt, est) = (sorted(ground_truth), sorted(estimate));
    let gs: Vec<f64> = gt.iter().map(|p| p.0).collect();
    let es: Vec<f64> = est.iter().map(|p| p.0).collect();
    let pairs = associate(&es, &gs, MAX_TIME_DIFFERENCE_S);
    let mut acc = HornAccumulator::default();
    for &(i, j) in &pairs {
        acc.add(
            &est[i].1.translation.vector,
            &gt[j].1.translation.vector,
            1.0,
        );
    }
    let align = acc.solve()?;
    let sq: f64 = pairs
        .iter()
        .map(|&(i, j)| {
            (align * nalgebra::Point3::from(est[i].1.translation.vector)
                - nalgebra::Point3::from(gt[j].1.translation.vector))
            .norm_squared()
        })
        .sum();
    Some(Ate {
        rmse_m: (sq / pairs.len() as f64).sqrt(),
        pairs: pairs.len(),
    })
}

/// RPE at a fixed delta in seconds.
pub fn relative_pose_error(
    ground_truth: &[StampedPose],
    estimate: &[StampedPose],
    delta_s: f64,
) -> Option<Rpe> {
    let (gt, est) = (sorted(ground_truth), sorted(estimate));
    if gt.is_empty() || est.len() < 2 {
        return None;
    }
    let gs: Vec<f64> = gt.iter().map(|p| p.0).collect();
    let es: Vec<f64> = est.iter().map(|p| p.0).collect();
    let (mut sum_t, mut sum_r, mut n) = (0.0, 0.0, 0usize);
    for i in 0..es.len() {
        let j = closest(&es, es[i] + delta_s);
        if j == es.len() - 1 {
            continue;
        }
        let (g0, g1) = (closest(&gs, es[i]), closest(&gs, es[j]));
        if (gs[g0] - es[i]).abs() > MAX_TIME_DIFFERENCE_S
            || (gs[g1] - es[j]).abs() > MAX_TIME_DIFFERENCE_S
        {
            continue;
        }
        let rel_est: Isometry3<f64> = est[i].1.inverse() * est[j].1;
        let rel_gt: Isometry3<f64> = gt[g0].1.inverse() * gt[g1].1;
        let error = rel_gt.inverse() * rel_est;
        sum_t += error.translation.vector.norm_squared();
        let r = error.rotation.to_rotation_matrix();
        let cos = ((r.matrix().trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
        sum_r += cos.acos().powi(2);
        n += 1;
    }
    (n > 0).then(|| Rpe {
        delta_s,
        translation_rmse_m: (sum_t / n as f64).sqrt(),
        rotation_rmse_deg: (sum_r / n as f64).sqrt().to_degrees(),
        pairs: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn line(n: usize, dt: f64, wobble: f64) -> Vec<StampedPose> {
        (0..n)
            .map(|k| {
                let t = k as f64 * dt;
                (
                    t,
                    Isometry3::new(
                        Vector3::new(t, 0.1 * (3.0 * t).sin() + wobble * (k % 2) as f64, 0.0),
                        Vector3::new(0.0, 0.0, 0.2 * t),
                    ),
                )
            })
            .collect()
    }

    #[test]
    fn identical_trajectories_have_zero_error_even_when_moved_rigidly() {
        let gt = line(100, 0.033, 0.0);
        let moved = Isometry3::new(Vector3::new(5.0, -2.0, 1.0), Vector3::new(0.3, 0.2, 1.0));
        let est: Vec<StampedPose> = gt.iter().map(|(t, p)| (*t, moved * p)).collect();
        let ate = absolute_trajectory_error(&gt, &est).expect("ate");
        assert!(ate.rmse_m < 1e-9 && ate.pairs == 100);
        let rpe = relative_pose_error(&gt, &est, 1.0).expect("rpe");
        assert!(rpe.translation_rmse_m < 1e-9 && rpe.rotation_rmse_deg < 1e-6);
    }

    #[test]
    fn a_known_offset_shows_in_the_ate() {
        let gt = line(60, 0.033, 0.0);
        let est = line(60, 0.033, 0.02);
        let ate = absolute_trajectory_error(&gt, &est).expect("ate");
        // Alternate frames 2 cm off: after the best alignment, about 1 cm.
        assert!((ate.rmse_m - 0.01).abs() < 0.002, "{}", ate.rmse_m);
    }

    #[test]
    fn association_uses_each_stamp_once_within_the_limit() {
        let a = [0.0, 0.033, 0.066, 0.5];
        let b = [0.005, 0.030, 0.07, 0.2];
        assert_eq!(associate(&a, &b, 0.02), vec![(0, 0), (1, 1), (2, 2)]);
    }
}
