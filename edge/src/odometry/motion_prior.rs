//! A constant-velocity prior on the camera centre (beyond FOVIS): a Kalman
//! filter on the centre's position and velocity in the world frame, driven
//! by white acceleration noise (a head or a hand cannot change its velocity
//! arbitrarily between two frames 33 ms apart).
//!
//! The images pin down where features land, but a small rotation and a
//! sideways translation move near-and-far features almost alike, so the
//! reprojection fit is weak along a rotation-translation direction (on
//! fr1/rpy the frame-to-frame error is mostly sideways). The prior is
//! fused inside the motion estimate, so the rotation follows the
//! translation along that weak direction; the rotation itself is not
//! filtered.
//!
//! Frames: world metres, seconds. The filter's covariance is 6 x 6 over
//! (centre, velocity).

use nalgebra::{Matrix3, Matrix6, Vector3};

/// Velocity standard deviation of a track that has just started, m/s.
const UNKNOWN_SPEED_MPS: f64 = 3.0;

/// Gate of the innovation (squared Mahalanobis distance, 3 degrees of
/// freedom): beyond the 99.9 % quantile the motion changed more than the
/// model allows (a bump, a stop), and the track restarts.
pub const GATE_CHI2: f64 = 16.27;

/// Weight of one frame in the running measurement-noise scale (about one
/// second of frames at 30 Hz).
const SCALE_RATE: f64 = 1.0 / 30.0;
/// Bounds of the measurement-noise scale: never more confident than the
/// formal covariance, at most 100 times its standard deviation.
const SCALE_RANGE: (f64, f64) = (1.0, 1.0e4);
/// The scale before any innovation was seen: the middle of the range (in
/// standard deviation, 10 times the formal one).
const INITIAL_SCALE: f64 = 100.0;

/// The filter's state after a fused frame.
#[derive(Debug, Clone, Copy)]
struct State {
    /// Whether the velocity has been measured (a fused frame since start).
    moving: bool,
    t_s: f64,
    centre: Vector3<f64>,
    velocity: Vector3<f64>,
    cov: Matrix6<f64>,
}

/// The prior for one frame: the predicted centre, its covariance, and the
/// velocity part kept for the update.
#[derive(Debug, Clone, Copy)]
pub struct Prediction {
    /// Whether the prior knows a velocity (else it is weak by design, and
    /// its innovation says nothing about the measurement noise).
    pub informed: bool,
    /// Predicted centre, world metres.
    pub centre: Vector3<f64>,
    /// Its covariance, m².
    pub centre_cov: Matrix3<f64>,
    t_s: f64,
    velocity: Vector3<f64>,
    cov: Matrix6<f64>,
}

/// Constant-velocity Kalman filter on the camera centre.
#[derive(Debug, Clone)]
pub struct CentreFilter {
    accel_sigma_mps2: f64,
    state: Option<State>,
    /// Factor on the measurement's formal covariance, adapted so that the
    /// innovations have their expected size.
    measurement_scale: f64,
}

impl CentreFilter {
    /// A filter whose acceleration noise has this standard deviation, m/s².
    pub fn new(accel_sigma_mps2: f64) -> CentreFilter {
        CentreFilter {
            accel_sigma_mps2,
            state: None,
            measurement_scale: INITIAL_SCALE,
        }
    }

    /// Forgets the track (tracking lost, odometry reset); the measurement
    /// noise scale, a property of the camera and the scene, is kept.
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// The factor to apply to a measurement's formal covariance.
    pub fn measurement_scale(&self) -> f64 {
        self.measurement_scale
    }

    /// Adapts the measurement scale to one innovation's squared Mahalanobis
    /// distance `d2` (computed with the scaled covariance): a consistent
    /// filter sees 3 on average (3 degrees of freedom); more means the
    /// measurements are noisier than their formal covariance says
    /// (innovation-based adaptive estimation, Mehra 1972). Distances are
    /// capped at the gate, so one outlier moves the scale little.
    pub fn adapt_measurement_scale(&mut self, d2: f64) {
        if !d2.is_finite() {
            return;
        }
        let ratio = d2.min(GATE_CHI2) / 3.0;
        self.measurement_scale = (self.measurement_scale * (1.0 + SCALE_RATE * (ratio - 1.0)))
            .clamp(SCALE_RANGE.0, SCALE_RANGE.1);
    }

    /// The prior at time `t_s`, or `None` before the first fused frame or
    /// when time does not move forward.
    pub fn predict(&self, t_s: f64) -> Option<Prediction> {
        let s = self.state?;
        let dt = t_s - s.t_s;
        if !(dt > 0.0 && dt.is_finite()) {
            return None;
        }
        // x' = F x, P' = F P F^T + Q (piecewise-constant white acceleration).
        let mut f = Matrix6::<f64>::identity();
        for i in 0..3 {
            f[(i, i + 3)] = dt;
        }
        let q2 = self.accel_sigma_mps2 * self.accel_sigma_mps2;
        let (a, b, c) = (q2 * dt.powi(4) / 4.0, q2 * dt.powi(3) / 2.0, q2 * dt * dt);
        let mut q = Matrix6::<f64>::zeros();
        for i in 0..3 {
            q[(i, i)] = a;
            q[(i, i + 3)] = b;
            q[(i + 3, i)] = b;
            q[(i + 3, i + 3)] = c;
        }
        let cov = f * s.cov * f.transpose() + q;
        Some(Prediction {
            informed: s.moving,
            centre: s.centre + s.velocity * dt,
            centre_cov: cov.fixed_view::<3, 3>(0, 0).into_owned(),
            t_s,
            velocity: s.velocity,
            cov,
        })
    }

    /// Starts a track at a measured centre with covariance `centre_cov`
    /// and an unknown velocity.
    pub fn start(&mut self, t_s: f64, centre: Vector3<f64>, centre_cov: Matrix3<f64>) {
        let mut cov = Matrix6::<f64>::zeros();
        cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&centre_cov);
        for i in 3..6 {
            cov[(i, i)] = UNKNOWN_SPEED_MPS * UNKNOWN_SPEED_MPS;
        }
        self.state = Some(State {
            moving: false,
            t_s,
            centre,
            velocity: Vector3::zeros(),
            cov,
        });
    }

    /// Takes the fused centre and its covariance (the estimate made with
    /// `prior` and a measurement of the centre alone) and updates the
    /// velocity by the prior's correlation between centre and velocity.
    pub fn update(&mut self, prior: &Prediction, centre: Vector3<f64>, centre_cov: Matrix3<f64>) {
        let p = &prior.cov;
        let p_cc = p.fixed_view::<3, 3>(0, 0).into_owned();
        let p_vc = p.fixed_view::<3, 3>(3, 0).into_owned();
        let p_vv = p.fixed_view::<3, 3>(3, 3).into_owned();
        let Some(p_cc_inv) = p_cc.try_inverse() else {
            self.start(prior.t_s, centre, centre_cov);
            return;
        };
        let k = p_vc * p_cc_inv;
        let velocity = prior.velocity + k * (centre - prior.centre);
        let vv = p_vv - k * (p_cc - centre_cov) * k.transpose();
        let vc = k * centre_cov;
        let mut cov = Matrix6::<f64>::zeros();
        cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&centre_cov);
        cov.fixed_view_mut::<3, 3>(3, 0).copy_from(&vc);
        cov.fixed_view_mut::<3, 3>(0, 3).copy_from(&vc.transpose());
        cov.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(0.5 * (vv + vv.transpose())));
        self.state = Some(State {
            moving: true,
            t_s: prior.t_s,
            centre,
            velocity,
            cov,
        });
    }
}

/// Squared Mahalanobis distance of the innovation `r` under covariance
/// `s` (infinite when `s` is singular).
pub fn mahalanobis2(r: &Vector3<f64>, s: &Matrix3<f64>) -> f64 {
    match s.try_inverse() {
        Some(i) => (r.transpose() * i * r)[0],
        None => f64::INFINITY,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic noise in [-1, 1].
    fn noise(i: usize, k: usize) -> f64 {
        ((i * 7919 + k * 104_729) as f64 * 0.618_033_988_75).fract() * 2.0 - 1.0
    }

    #[test]
    fn the_filter_follows_a_steady_walk_with_less_noise_than_its_measurements() {
        let mut f = CentreFilter::new(0.5);
        let sigma = 0.01;
        let cov = Matrix3::identity() * sigma * sigma;
        let v = Vector3::new(1.0, 0.0, 0.2);
        let (mut err_meas, mut err_fused) = (0.0, 0.0);
        for i in 0..300 {
            let t = i as f64 / 30.0;
            let truth = v * t;
            let meas =
                truth + Vector3::new(noise(i, 0), noise(i, 1), noise(i, 2)) * sigma * 3f64.sqrt();
            match f.predict(t) {
                None => f.start(t, meas, cov),
                Some(p) => {
                    // The information-weighted mean of prior and measurement.
                    let prior_info = p.centre_cov.try_inverse().expect("prior covariance");
                    let meas_info = cov.try_inverse().expect("measurement covariance");
                    let w = (prior_info + meas_info).try_inverse().expect("fused");
                    let fused = w * (prior_info * p.centre + meas_info * meas);
                    f.update(&p, fused, w);
                    if i >= 100 {
                        err_meas += (meas - truth).norm_squared();
                        err_fused += (fused - truth).norm_squared();
                    }
                }
            }
        }
        assert!(err_fused < 0.5 * err_meas, "{err_fused} vs {err_meas}");
        let s = f.state.expect("a track");
        assert!((s.velocity - v).norm() < 0.05, "velocity {:?}", s.velocity);
    }

    #[test]
    fn no_prior_before_a_track_or_when_time_stands_still() {
        let mut f = CentreFilter::new(2.0);
        assert!(f.predict(1.0).is_none());
        f.start(1.0, Vector3::zeros(), Matrix3::identity() * 1e-4);
        assert!(f.predict(1.0).is_none());
        let p = f.predict(1.1).expect("a prior");
        // Unknown velocity: the prior is weak (0.3 m after 0.1 s).
        assert!(p.centre_cov[(0, 0)].sqrt() > 0.25);
        f.reset();
        assert!(f.predict(1.2).is_none());
    }

    #[test]
    fn mahalanobis_distance_scales_with_the_covariance() {
        let r = Vector3::new(0.02, 0.0, 0.0);
        assert!((mahalanobis2(&r, &(Matrix3::identity() * 1e-4)) - 4.0).abs() < 1e-9);
        assert!(mahalanobis2(&r, &Matrix3::zeros()).is_infinite());
    }
}
