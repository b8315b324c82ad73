//! The 9-DOF MEMS IMU on top of the RGB-D sensor: accelerometer, gyroscope
//! and magnetometer, sampled from the true camera trajectory.
//!
//! Frames and units: the IMU is aligned with the camera (`camera_from_imu` =
//! identity; x right, y down, z forward). Accelerometer: specific force,
//! m/s^2 (at rest it reads gravity pointing *up*, e.g. (0, -9.81, 0) for a
//! level camera). Gyroscope: angular velocity, rad/s. Magnetometer: magnetic
//! flux density, microtesla. Each axis has white noise and a constant bias
//! drawn per run from the seed; the magnetometer adds a smooth, position-
//! dependent indoor disturbance (steel, cables) of configurable amplitude.
//!
//! The building frame's true north is the +y axis rotated by `north_deg`
//! counter-clockwise seen from above (since `north_deg` is the bearing of +y
//! clockwise from north); declination is taken as zero (the magnetometer is
//! assumed calibrated to true north).

use crate::angle::wrap_angle;
use nalgebra::{Isometry3, Vector2, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;

/// Standard gravity, m/s^2.
pub const GRAVITY_MPS2: f64 = 9.80665;

/// Noise and field parameters of the simulated IMU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuParams {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Accelerometer white noise per sample, m/s^2 (MPU-9250 class:
    /// 300 ug/sqrt(Hz) over a 100 Hz band).
    pub accel_noise_mps2: f64,
    /// Accelerometer bias spread per axis, m/s^2.
    pub accel_bias_mps2: f64,
    /// Gyroscope white noise per sample, rad/s (0.01 deg/s/sqrt(Hz)).
    pub gyro_noise_rps: f64,
    /// Gyroscope bias spread per axis, rad/s (0.3 deg/s).
    pub gyro_bias_rps: f64,
    /// Magnetometer white noise per sample, uT.
    pub mag_noise_ut: f64,
    /// Magnetometer residual hard-iron bias spread, uT.
    pub mag_bias_ut: f64,
    /// Amplitude of the indoor field disturbance per axis, uT.
    pub mag_disturbance_ut: f64,
    /// Horizontal component of the Earth's field, uT (Los Angeles: ~24).
    pub field_horizontal_ut: f64,
    /// Downward vertical component of the Earth's field, uT (Los Angeles: ~39).
    pub field_down_ut: f64,
}

impl Default for ImuParams {
    fn default() -> Self {
        ImuParams {
            rate_hz: 200.0,
            accel_noise_mps2: 0.03,
            accel_bias_mps2: 0.05,
            gyro_noise_rps: 0.1f64.to_radians(),
            gyro_bias_rps: 0.3f64.to_radians(),
            mag_noise_ut: 0.3,
            mag_bias_ut: 0.5,
            mag_disturbance_ut: 1.0,
            field_horizontal_ut: 24.0,
            field_down_ut: 39.0,
        }
    }
}

impl ImuParams {
    /// A perfect IMU: no noise, no bias, no disturbance.
    pub fn ideal() -> ImuParams {
        ImuParams {
            accel_noise_mps2: 0.0,
            accel_bias_mps2: 0.0,
            gyro_noise_rps: 0.0,
            gyro_bias_rps: 0.0,
            mag_noise_ut: 0.0,
            mag_bias_ut: 0.0,
            mag_disturbance_ut: 0.0,
            ..ImuParams::default()
        }
    }
}

/// One IMU reading in the IMU (= camera) frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Time, seconds (the source clock, shared with the camera).
    pub t_s: f64,
    /// Specific force, m/s^2.
    pub accel_mps2: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub gyro_rps: Vector3<f64>,
    /// Magnetic field, uT.
    pub mag_ut: Vector3<f64>,
}

/// The unit vector of true north in the building frame.
pub fn north_in_building(north_deg: f64) -> Vector2<f64> {
    let a = north_deg.to_radians();
    Vector2::new(-a.sin(), a.cos())
}

/// Generates IMU samples from consecutive true poses at the IMU rate.
pub struct ImuSimulator {
    params: ImuParams,
    north: Vector2<f64>,
    rng: Pcg64Mcg,
    accel_bias: Vector3<f64>,
    gyro_bias: Vector3<f64>,
    mag_bias: Vector3<f64>,
    /// Phases of the disturbance field's sinusoids, per axis and term.
    disturbance_phase: [[f64; 2]; 3],
    /// The last three poses, oldest first.
    window: [Option<Isometry3<f64>>; 3],
}

impl ImuSimulator {
    /// An IMU in a building whose +y axis has bearing `north_deg`.
    pub fn new(params: ImuParams, north_deg: f64, seed: u64) -> ImuSimulator {
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x1a2b_3c4d);
        let mut draw = |sd: f64| {
            if sd > 0.0 {
                Normal::new(0.0, sd).expect("finite sd").sample(&mut rng)
            } else {
                0.0
            }
        };
        let mut v3 = |sd: f64| Vector3::new(draw(sd), draw(sd), draw(sd));
        let accel_bias = v3(params.accel_bias_mps2);
        let gyro_bias = v3(params.gyro_bias_rps);
        let mag_bias = v3(params.mag_bias_ut);
        let mut phase = [[0.0; 2]; 3];
        for axis in &mut phase {
            for p in axis.iter_mut() {
                *p = draw(1.0) * std::f64::consts::PI;
            }
        }
        ImuSimulator {
            params,
            north: north_in_building(north_deg),
            rng,
            accel_bias,
            gyro_bias,
            mag_bias,
            disturbance_phase: phase,
            window: [None; 3],
        }
    }

    /// The parameters.
    pub fn params(&self) -> &ImuParams {
        &self.params
    }

    /// The Earth's field plus the indoor disturbance at a point, building
    /// frame, uT.
    pub fn field_in_world(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let h = self.params.field_horizontal_ut;
        let mut b = Vector3::new(
            h * self.north.x,
            h * self.north.y,
            -self.params.field_down_ut,
        );
        let a = self.params.mag_disturbance_ut;
        if a > 0.0 {
            // Wavelengths of 3-7 m: the scale of steel studs and cable runs.
            for (axis, ph) in self.disturbance_phase.iter().enumerate() {
                b[axis] += a
                    * (0.7 * (p.x * 1.3 + ph[0]).sin() * (p.y * 0.9 + ph[1]).cos()
                        + 0.3 * (p.x * 2.1 - p.y * 1.7 + ph[1]).sin());
            }
        }
        b
    }

    /// Feeds the true camera pose at the next IMU tick (time `t_s`); returns
    /// the sample of the previous tick once three poses are known (central
    /// differences need the pose after the sample).
    pub fn push_pose(&mut self, t_s: f64, world_from_camera: Isometry3<f64>) -> Option<ImuSample> {
        self.window = [self.window[1], self.window[2], Some(world_from_camera)];
        let dt = 1.0 / self.params.rate_hz;
        let sample_t = t_s - dt;
        let [Some(a), Some(b), Some(c)] = self.window else {
            return None;
        };
        Some(self.sample(sample_t, &a, &b, &c, dt))
    }

    /// The reading at pose `b`, given the poses one tick before and after.
    fn sample(
        &mut self,
        t_s: f64,
        a: &Isometry3<f64>,
        b: &Isometry3<f64>,
        c: &Isometry3<f64>,
        dt: f64,
    ) -> ImuSample {
        let pa = a.translation.vector;
        let pb = b.translation.vector;
        let pc = c.translation.vector;
        let accel_world = (pc - 2.0 * pb + pa) / (dt * dt);
        let r_inv = b.rotation.inverse();
        let specific_force = r_inv * (accel_world + Vector3::new(0.0, 0.0, GRAVITY_MPS2));
        let delta = a.rotation.inverse() * c.rotation;
        let gyro = delta.scaled_axis() / (2.0 * dt);
        let mag = r_inv * self.field_in_world(&pb);
        let p = self.params;
        ImuSample {
            t_s,
            accel_mps2: specific_force + self.accel_bias + self.white(p.accel_noise_mps2),
            gyro_rps: gyro + self.gyro_bias + self.white(p.gyro_noise_rps),
            mag_ut: mag + self.mag_bias + self.white(p.mag_noise_ut),
        }
    }

    fn white(&mut self, sd: f64) -> Vector3<f64> {
        if sd <= 0.0 {
            return Vector3::zeros();
        }
        let n = Normal::new(0.0, sd).expect("finite sd");
        Vector3::new(
            n.sample(&mut self.rng),
            n.sample(&mut self.rng),
            n.sample(&mut self.rng),
        )
    }
}

/// The heading of a camera's forward axis (counter-clockwise from building
/// +x), from a magnetometer reading and the camera's true tilt, given the
/// building's `north_deg`. Used to check the magnetometer model, and the shape
/// of what initialisation does with a measured tilt.
pub fn heading_from_magnetometer(
    mag_ut: &Vector3<f64>,
    world_from_camera: &Isometry3<f64>,
    north_deg: f64,
) -> f64 {
    // Tilt compensation: the rotation from the camera into a level frame that
    // shares its heading depends on roll and pitch only (the yaw is removed
    // below), so the heading found comes from the magnetometer alone.
    let fwd = world_from_camera.rotation * Vector3::z();
    let yaw = fwd.y.atan2(fwd.x);
    let level_from_camera = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -yaw)
        * world_from_camera.rotation;
    let m = level_from_camera * mag_ut;
    // In the level frame the field points at (north angle - heading).
    let north = north_in_building(north_deg);
    wrap_angle(north.y.atan2(north.x) - m.y.atan2(m.x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::world_from_camera;

    #[test]
    fn accelerometer_at_rest_reads_gravity_up() {
        let mut imu = ImuSimulator::new(ImuParams::default(), 0.0, 3);
        let pose = world_from_camera(Vector3::new(1.0, 1.0, 1.6), 0.7, 15f64.to_radians(), 0.0);
        let mut sum = Vector3::zeros();
        let mut n = 0;
        for k in 0..400 {
            if let Some(s) = imu.push_pose(k as f64 * 0.005, pose) {
                sum += s.accel_mps2;
                n += 1;
            }
        }
        let mean = sum / n as f64;
        let up_in_camera = pose.rotation.inverse() * Vector3::new(0.0, 0.0, GRAVITY_MPS2);
        assert!((mean.norm() - GRAVITY_MPS2).abs() < 0.2, "{mean}");
        assert!(
            (mean - up_in_camera).norm() < 0.2,
            "{mean} vs {up_in_camera}"
        );
        // A level camera: gravity along -y (y is down).
        let level = world_from_camera(Vector3::zeros(), 0.0, 0.0, 0.0);
        let mut ideal = ImuSimulator::new(ImuParams::ideal(), 0.0, 0);
        let s = (0..3)
            .filter_map(|k| ideal.push_pose(k as f64 * 0.005, level))
            .next()
            .expect("third pose");
        assert!((s.accel_mps2 - Vector3::new(0.0, -GRAVITY_MPS2, 0.0)).norm() < 1e-9);
        assert!(s.gyro_rps.norm() < 1e-12);
    }

    #[test]
    fn gyroscope_reads_a_known_yaw_rate() {
        let mut imu = ImuSimulator::new(ImuParams::ideal(), 0.0, 0);
        let rate = 1.2; // rad/s, counter-clockwise seen from above
        let mut last = None;
        for k in 0..10 {
            let t = k as f64 * 0.005;
            last = imu
                .push_pose(t, world_from_camera(Vector3::zeros(), rate * t, 0.0, 0.0))
                .or(last);
        }
        // Yaw about world +z is rotation about the camera's -y axis (y down).
        let g = last.expect("samples").gyro_rps;
        assert!((g - Vector3::new(0.0, -rate, 0.0)).norm() < 1e-9, "{g}");
    }

    #[test]
    fn magnetometer_heading_matches_north_deg() {
        for north_deg in [0.0, 12.5, 90.0, -135.0] {
            let mut imu = ImuSimulator::new(
                ImuParams {
                    mag_disturbance_ut: 0.0,
                    ..ImuParams::default()
                },
                north_deg,
                5,
            );
            for yaw_deg in [0.0f64, 45.0, 170.0] {
                let pose = world_from_camera(
                    Vector3::new(2.0, 3.0, 1.6),
                    yaw_deg.to_radians(),
                    15f64.to_radians(),
                    0.02,
                );
                let mut sum = Vector3::zeros();
                let mut n = 0;
                for k in 0..200 {
                    if let Some(s) = imu.push_pose(k as f64 * 0.005, pose) {
                        sum += s.mag_ut;
                        n += 1;
                    }
                }
                let heading = heading_from_magnetometer(&(sum / n as f64), &pose, north_deg);
                let err = wrap_angle(heading - yaw_deg.to_radians()).to_degrees();
                // Bias 0.5 uT on a 24 uT horizontal field: about 1-2 degrees.
                assert!(
                    err.abs() < 3.0,
                    "north {north_deg} yaw {yaw_deg}: error {err} deg"
                );
            }
        }
    }

    #[test]
    fn magnetometer_points_north_in_building_frame() {
        // +y has bearing 90 (east): north is -x in the building frame.
        let n = north_in_building(90.0);
        assert!((n - Vector2::new(-1.0, 0.0)).norm() < 1e-12);
        let imu = ImuSimulator::new(ImuParams::ideal(), 90.0, 0);
        let b = imu.field_in_world(&Vector3::zeros());
        assert!(b.x < -20.0 && b.y.abs() < 1e-9 && b.z < -30.0);
    }
}
