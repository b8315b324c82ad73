//! Motion refinement by minimising the bidirectional reprojection error
//! (FOVIS): each inlier's reference point is projected into the current
//! image and its current point into the reference image; Gauss-Newton on the
//! six motion parameters, in undistorted pixel coordinates.
//!
//! The motion is `current_from_reference`: `p_cur = M p_ref`. Updates are
//! applied on the left, `M <- exp(delta) M`, `delta = (v, omega)`.

use nalgebra::{
    Isometry3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3, Vector6,
};

/// One matched feature pair.
#[derive(Debug, Clone, Copy)]
pub struct Correspondence {
    /// Reference-frame point, metres.
    pub ref_point: Vector3<f64>,
    /// Current-frame point, metres.
    pub cur_point: Vector3<f64>,
    /// Undistorted pixel in the reference image.
    pub ref_px: Vector2<f64>,
    /// Undistorted pixel in the current image.
    pub cur_px: Vector2<f64>,
}

/// Focal lengths and principal point of the undistorted image.
#[derive(Debug, Clone, Copy)]
pub struct Pinhole {
    /// fx, fy, pixels.
    pub f: (f64, f64),
    /// cx, cy, pixels.
    pub c: (f64, f64),
}

impl Pinhole {
    /// The pixel of a camera-frame point.
    #[inline]
    pub fn project(&self, p: &Vector3<f64>) -> Vector2<f64> {
        Vector2::new(
            self.f.0 * p.x / p.z + self.c.0,
            self.f.1 * p.y / p.z + self.c.1,
        )
    }

    /// The two rows of d(pixel)/d(point) of the projection at `p`.
    #[inline]
    fn jacobian_rows(&self, p: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let iz = 1.0 / p.z;
        (
            Vector3::new(self.f.0 * iz, 0.0, -self.f.0 * p.x * iz * iz),
            Vector3::new(0.0, self.f.1 * iz, -self.f.1 * p.y * iz * iz),
        )
    }
}

/// The two reprojection errors of a correspondence, pixels (forward,
/// backward); infinite when a point lands behind a camera.
pub fn reprojection_errors(m: &Isometry3<f64>, c: &Correspondence, cam: &Pinhole) -> (f64, f64) {
    let x = m * nalgebra::Point3::from(c.ref_point);
    let y = m.inverse_transform_point(&nalgebra::Point3::from(c.cur_point));
    let fwd = if x.z > 1e-3 {
        (cam.project(&x.coords) - c.cur_px).norm()
    } else {
        f64::INFINITY
    };
    let bwd = if y.z > 1e-3 {
        (cam.project(&y.coords) - c.ref_px).norm()
    } else {
        f64::INFINITY
    };
    (fwd, bwd)
}

/// The rigid motion of a small update `delta = (v, omega)`: translation v,
/// rotation exp(omega) (the first-order SE(3) exponential the Gauss-Newton
/// steps use).
pub fn motion_step(delta: &Vector6<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(delta[0], delta[1], delta[2]),
        UnitQuaternion::from_rotation_matrix(&Rotation3::new(Vector3::new(
            delta[3], delta[4], delta[5],
        ))),
    )
}

/// Huber weight of a residual of `r` pixels (1 px knee): inliers with a bad
/// match pull less.
#[inline]
fn huber(r: f64) -> f64 {
    const KNEE_PX: f64 = 1.0;
    if r <= KNEE_PX { 1.0 } else { KNEE_PX / r }
}

/// Gauss-Newton (iteratively reweighted, Huber) refinement of `m` over the
/// correspondences `inliers`. Returns `None` if the system was degenerate.
pub fn refine(
    m: &mut Isometry3<f64>,
    corr: &[Correspondence],
    inliers: &[usize],
    cam: &Pinhole,
    iterations: usize,
) -> Option<()> {
    for _ in 0..iterations {
        // Normal equations from explicit Jacobian rows (21 upper-triangle
        // entries of H): for a perturbation exp(delta) M, a forward point
        // x = M p moves by v + omega x x, so a projection row a = d(pixel)/dx
        // gives [a, x x a]; the backward point y = M^-1 c moves by
        // -R^T (v + omega x c), so with e = R a the row is [-e, e x c].
        let mut upper = [0.0f64; 21];
        let mut g = [0.0f64; 6];
        let r = m.rotation.to_rotation_matrix();
        let r = r.matrix();
        let mut add = |j: [f64; 6], e: f64, w: f64| {
            let mut k = 0;
            for a in 0..6 {
                let wa = w * j[a];
                g[a] += wa * e;
                for &jb in &j[a..] {
                    upper[k] += wa * jb;
                    k += 1;
                }
            }
        };
        for &i in inliers {
            let c = &corr[i];
            let x = (*m * nalgebra::Point3::from(c.ref_point)).coords;
            if x.z > 1e-3 {
                let e = cam.project(&x) - c.cur_px;
                let w = huber(e.norm());
                let (du, dv) = cam.jacobian_rows(&x);
                let (ru, rv) = (x.cross(&du), x.cross(&dv));
                add([du.x, du.y, du.z, ru.x, ru.y, ru.z], e.x, w);
                add([dv.x, dv.y, dv.z, rv.x, rv.y, rv.z], e.y, w);
            }
            let y = m
                .inverse_transform_point(&nalgebra::Point3::from(c.cur_point))
                .coords;
            if y.z > 1e-3 {
                let e = cam.project(&y) - c.ref_px;
                let w = huber(e.norm());
                let (du, dv) = cam.jacobian_rows(&y);
                let (eu, ev) = (r * du, r * dv);
                let (ru, rv) = (eu.cross(&c.cur_point), ev.cross(&c.cur_point));
                add([-eu.x, -eu.y, -eu.z, ru.x, ru.y, ru.z], e.x, w);
                add([-ev.x, -ev.y, -ev.z, rv.x, rv.y, rv.z], e.y, w);
            }
        }
        let mut h = Matrix6::<f64>::zeros();
        let mut k = 0;
        for a in 0..6 {
            for b in a..6 {
                h[(a, b)] = upper[k];
                h[(b, a)] = upper[k];
                k += 1;
            }
        }
        let g = Vector6::from(g);
        let chol = h.cholesky()?;
        let delta = -chol.solve(&g);
        if !delta.iter().all(|v| v.is_finite()) {
            return None;
        }
        *m = motion_step(&delta) * *m;
        if delta.norm() < 1e-7 {
            break;
        }
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    #[test]
    fn refinement_reduces_the_reprojection_error_to_the_noise() {
        let cam = Pinhole {
            f: (517.3, 516.5),
            c: (318.6, 255.3),
        };
        let truth = Isometry3::new(
            Vector3::new(0.03, -0.01, 0.02),
            Vector3::new(0.01, -0.03, 0.02),
        );
        let mut corr = Vec::new();
        for i in 0..80 {
            let f = i as f64;
            let p = Vector3::new(
                (f * 0.37).sin() * 1.5,
                (f * 0.91).cos() * 1.0,
                1.5 + (f * 0.13) % 2.5,
            );
            let q = (truth * Point3::from(p)).coords;
            // Half a pixel of deterministic "noise" on the observations.
            let n = Vector2::new((f * 2.3).sin() * 0.5, (f * 1.1).cos() * 0.5);
            corr.push(Correspondence {
                ref_point: p,
                cur_point: q,
                ref_px: cam.project(&p) - n,
                cur_px: cam.project(&q) + n,
            });
        }
        let inliers: Vec<usize> = (0..corr.len()).collect();
        let mean_error = |m: &Isometry3<f64>| {
            inliers
                .iter()
                .map(|&i| reprojection_errors(m, &corr[i], &cam).0)
                .sum::<f64>()
                / inliers.len() as f64
        };
        let mut m = Isometry3::new(Vector3::new(0.05, 0.0, 0.0), Vector3::new(0.0, -0.01, 0.0));
        let before = mean_error(&m);
        assert!(refine(&mut m, &corr, &inliers, &cam, 10).is_some());
        let after = mean_error(&m);
        assert!(after < before / 10.0 && after < 0.8, "{before} -> {after}");
        assert!((m.translation.vector - truth.translation.vector).norm() < 5e-3);
        assert!(m.rotation.angle_to(&truth.rotation) < 2e-3);
    }
}
