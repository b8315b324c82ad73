//! Horn's closed-form absolute orientation (JOSA A 4(4), 1987): the rigid
//! transform that best maps one point set onto another in the least-squares
//! sense, via the unit quaternion that is the top eigenvector of Horn's 4x4
//! matrix. Used by the odometry (inlier motion) and by trajectory evaluation
//! (ATE alignment).
//!
//! No allocation: fixed-size nalgebra types only; points come in through an
//! iterator of pairs `(a, b)` and the result maps `a` onto `b`.

use nalgebra::{Isometry3, Matrix3, Matrix4, Quaternion, Translation3, UnitQuaternion, Vector3};

/// Accumulates point pairs; [`HornAccumulator::solve`] gives `b_from_a`.
#[derive(Debug, Clone, Copy)]
pub struct HornAccumulator {
    n: f64,
    sum_a: Vector3<f64>,
    sum_b: Vector3<f64>,
    /// Sum of `a b^T` (uncentred).
    sum_ab: Matrix3<f64>,
}

impl Default for HornAccumulator {
    fn default() -> Self {
        HornAccumulator {
            n: 0.0,
            sum_a: Vector3::zeros(),
            sum_b: Vector3::zeros(),
            sum_ab: Matrix3::zeros(),
        }
    }
}

impl HornAccumulator {
    /// Adds a pair with weight `w` (1 for plain least squares).
    #[inline]
    pub fn add(&mut self, a: &Vector3<f64>, b: &Vector3<f64>, w: f64) {
        self.n += w;
        self.sum_a += a * w;
        self.sum_b += b * w;
        self.sum_ab += (a * w) * b.transpose();
    }

    /// Total weight added.
    pub fn weight(&self) -> f64 {
        self.n
    }

    /// The rigid transform minimising `sum w |b - (R a + t)|^2`, or `None`
    /// with fewer than three pairs' worth of weight.
    pub fn solve(&self) -> Option<Isometry3<f64>> {
        if self.n < 3.0 - 1e-9 {
            return None;
        }
        let ca = self.sum_a / self.n;
        let cb = self.sum_b / self.n;
        // Centred cross-covariance S = sum (a - ca)(b - cb)^T.
        let s = self.sum_ab - ca * cb.transpose() * self.n;
        let (sxx, sxy, sxz) = (s[(0, 0)], s[(0, 1)], s[(0, 2)]);
        let (syx, syy, syz) = (s[(1, 0)], s[(1, 1)], s[(1, 2)]);
        let (szx, szy, szz) = (s[(2, 0)], s[(2, 1)], s[(2, 2)]);
        #[rustfmt::skip]
        let n = Matrix4::new(
            sxx + syy + szz, syz - szy,        szx - sxz,        sxy - syx,
            syz - szy,       sxx - syy - szz,  sxy + syx,        szx + sxz,
            szx - sxz,       sxy + syx,        -sxx + syy - szz, syz + szy,
            sxy - syx,       szx + sxz,        syz + szy,        -sxx - syy + szz,
        );
        let eig = n.symmetric_eigen();
        let mut best = 0;
        for i in 1..4 {
            if eig.eigenvalues[i] > eig.eigenvalues[best] {
                best = i;
            }
        }
        let q = eig.eigenvectors.column(best);
        let rotation = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
        if !rotation.quaternion().coords.iter().all(|v| v.is_finite()) {
            return None;
        }
        let t = cb - rotation * ca;
        Some(Isometry3::from_parts(Translation3::from(t), rotation))
    }
}

/// Horn's transform mapping `a[i]` onto `b[i]` (equal weights).
pub fn horn<'a>(
    pairs: impl IntoIterator<Item = (&'a Vector3<f64>, &'a Vector3<f64>)>,
) -> Option<Isometry3<f64>> {
    let mut acc = HornAccumulator::default();
    for (a, b) in pairs {
        acc.add(a, b, 1.0);
    }
    acc.solve()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_transform_from_exact_correspondences() {
        let truth = Isometry3::new(Vector3::new(0.3, -1.2, 2.0), Vector3::new(0.4, -0.7, 1.9));
        let a: Vec<Vector3<f64>> = (0..12)
            .map(|i| {
                let f = i as f64;
                Vector3::new((f * 1.3).sin() * 2.0, (f * 0.7).cos(), 1.0 + f * 0.25)
            })
            .collect();
        let b: Vec<Vector3<f64>> = a
            .iter()
            .map(|p| truth * nalgebra::Point3::from(*p))
            .map(|p| p.coords)
            .collect();
        let est = horn(a.iter().zip(&b)).expect("solvable");
        assert!((est.translation.vector - truth.translation.vector).norm() < 1e-9);
        assert!(est.rotation.angle_to(&truth.rotation) < 1e-9);
    }

    #[test]
    fn needs_three_points() {
        let a = [Vector3::x(), Vector3::y()];
        assert!(horn(a.iter().zip(&a)).is_none());
    }
}
