//! Keeps the odometry's tilt on gravity: the accelerometer, which the
//! initialisation reads once at the start, goes on telling which way is up
//! on every frame, walls in view or not.
//!
//! Why: the floor the voxel grid finds levels the estimate too
//! ([`crate::navigator::floor_levelling`]), but only while the floor is in
//! view and found. Facing a wall closer than the depth camera's least range,
//! the odometry tracks a few features badly and can come out tilted; seen on
//! the course (Exit door -> Entrance, seed 1): 11 degrees after 5 s of
//! frames lost and degraded beside the corridor's wall, never levelled
//! again (the tilted floor was no longer taken for a floor). The heading
//! error then swung with every head scan (0 to 7 degrees), the map filled
//! with false walls and there was "no path" until the time limit.
//!
//! How: a complementary filter. The accelerometer reads the specific force
//! `f = a - g` (at rest, 9.81 m/s^2 up). In the estimated building frame its
//! exponential mean over [`GravityConfig::time_constant_s`] is gravity plus
//! the mean acceleration, and the mean of an acceleration is
//! `(v - mean(v)) / tau` (the exponential mean commutes with the
//! derivative), with `v` the odometry's velocity. So
//! `up = mean(R f) - (v - mean(v)) / tau` is the building's up as the
//! estimate sees it; the correction turns the estimate, about the camera,
//! a [`GravityConfig::gain`] fraction of the way from `up` to +z. A start or
//! a stop (1-2 m/s^2, 6-12 degrees of apparent tilt if uncompensated) is
//! thereby taken out; what is left is the odometry's velocity noise, which
//! the two means smooth.
//!
//! Frames and units: `world_from_camera` in the building frame (z up),
//! accelerometer readings in the camera frame (x right, y down, z forward),
//! m/s^2, times in seconds.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// Standard gravity, m/s^2.
const GRAVITY_MPS2: f64 = 9.80665;

/// Settings of [`GravityLevelling`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityConfig {
    /// Time constant of the means of the specific force and the velocity,
    /// s.
    pub time_constant_s: f64,
    /// Fraction of the tilt between the estimate and gravity corrected per
    /// frame.
    pub gain: f64,
    /// How far the mean up's length may be from gravity for it to be
    /// trusted, m/s^2 (a jolt, or a velocity the odometry got wrong).
    pub tolerance_mps2: f64,
}

impl Default for GravityConfig {
    fn default() -> Self {
        GravityConfig {
            time_constant_s: 1.0,
            gain: 0.02,
            tolerance_mps2: 0.5,
        }
    }
}

/// The filter's state: the means, in the estimated building frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GravityLevelling {
    config: GravityConfig,
    /// Mean specific force, m/s^2.
    force: Vector3<f64>,
    /// Mean velocity, m/s.
    velocity: Vector3<f64>,
    /// The last frame's time and the camera's position then.
    last: Option<(f64, Vector3<f64>)>,
    /// Time the means have run since the last reset, s.
    warm_s: f64,
}

/// A gap between frames longer than this restarts the means, s.
const MAX_GAP_S: f64 = 0.5;

impl GravityLevelling {
    /// A filter with nothing seen yet.
    pub fn new(config: GravityConfig) -> GravityLevelling {
        GravityLevelling {
            config,
            force: Vector3::zeros(),
            velocity: Vector3::zeros(),
            last: None,
            warm_s: 0.0,
        }
    }

    /// Takes the frame at `t_s` with the odometry's estimate `pose` and the
    /// accelerometer's mean reading since the frame before (camera frame);
    /// `moving_known`: whether the estimate's position can be trusted for a
    /// velocity (tracking was not lost). Returns the correction that levels
    /// the estimate a gain's fraction (building frame: the corrected pose is
    /// `correction * pose`), once the means have run a time constant and
    /// the up they give is about gravity's length; the caller applies it
    /// and reports it with [`GravityLevelling::corrected`].
    pub fn step(
        &mut self,
        t_s: f64,
        pose: &Isometry3<f64>,
        accel_mps2: Vector3<f64>,
        moving_known: bool,
    ) -> Option<Isometry3<f64>> {
        let at = pose.translation.vector;
        let force = pose.rotation * accel_mps2;
        let (dt, last_at) = match self.last {
            Some((t, last_at)) if t_s > t && t_s - t <= MAX_GAP_S => (t_s - t, last_at),
            _ => {
                // First frame, or after a gap: start the means afresh.
                self.force = force;
                self.velocity = Vector3::zeros();
                self.last = Some((t_s, at));
                self.warm_s = 0.0;
                return None;
            }
        };
        let tau = self.config.time_constant_s;
        let alpha = 1.0 - (-dt / tau).exp();
        // A lost frame's position says nothing of how the user moves: the
        // velocity is taken as its mean (no acceleration).
        let velocity = if moving_known {
            (at - last_at) / dt
        } else {
            self.velocity
        };
        self.force += alpha * (force - self.force);
        self.velocity += alpha * (velocity - self.velocity);
        self.last = Some((t_s, at));
        self.warm_s += dt;
        if self.warm_s < tau {
            return None;
        }
        let up = self.force - (velocity - self.velocity) / tau;
        if (up.norm() - GRAVITY_MPS2).abs() > self.config.tolerance_mps2 {
            return None;
        }
        let tilt = UnitQuaternion::rotation_between(&up, &Vector3::z())?.powf(self.config.gain);
        Some(Translation3::from(at) * tilt * Translation3::from(-at))
    }

    /// Notes a correction applied to the estimate (this filter's or
    /// another's: the floor's, the walls'), so that the means stay in the
    /// corrected frame: without it, the mean force would go on showing the
    /// tilt already taken out, and the correction would overshoot.
    pub fn corrected(&mut self, correction: &Isometry3<f64>) {
        self.force = correction.rotation * self.force;
        self.velocity = correction.rotation * self.velocity;
        self.last = self
            .last
            .map(|(t, at)| (t, (correction * Point3::from(at)).coords));
    }
}

/// The mean of the readings timed in `(t0, t1]` (each `(time, reading)`,
/// in time order), or `None` if there is none.
pub fn mean_between(samples: &[(f64, Vector3<f64>)], t0: f64, t1: f64) -> Option<Vector3<f64>> {
    let start = samples.partition_point(|s| s.0 <= t0);
    let end = samples.partition_point(|s| s.0 <= t1);
    let n = end.checked_sub(start).filter(|&n| n > 0)?;
    Some(
        samples[start..end]
            .iter()
            .map(|s| s.1)
            .sum::<Vector3<f64>>()
            / n as f64,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::world_from_camera;
    use crate::navigator::camera_heading;

    const DT: f64 = 1.0 / 30.0;

    /// Angle between the estimate's up and the truth's, seen from the
    /// camera, degrees.
    fn tilt_deg(estimate: &Isometry3<f64>, truth: &Isometry3<f64>) -> f64 {
        let up = |p: &Isometry3<f64>| p.rotation.inverse() * Vector3::z();
        up(estimate).angle(&up(truth)).to_degrees()
    }

    /// One frame through the filter, its correction applied to `estimate`
    /// and reported back, as the navigator does.
    fn step_levelled(
        filter: &mut GravityLevelling,
        t_s: f64,
        estimate: &mut Isometry3<f64>,
        accel: Vector3<f64>,
        moving_known: bool,
    ) {
        if let Some(c) = filter.step(t_s, estimate, accel, moving_known) {
            *estimate = c * *estimate;
            filter.corrected(&c);
        }
    }

    /// Frame `i` of a camera standing at `truth`, through the filter.
    fn at_rest(
        filter: &mut GravityLevelling,
        i: usize,
        estimate: &mut Isometry3<f64>,
        truth: &Isometry3<f64>,
    ) {
        let accel = reading(truth, Vector3::zeros());
        step_levelled(filter, i as f64 * DT, estimate, accel, true);
    }

    /// How far the estimate's heading is off the truth's, degrees.
    fn camera_heading_off(estimate: &Isometry3<f64>, truth: &Isometry3<f64>) -> f64 {
        crate::angle::wrap_angle(camera_heading(estimate) - camera_heading(truth))
            .to_degrees()
            .abs()
    }

    /// The accelerometer's reading for a camera at `truth` accelerating at
    /// `accel` (building frame).
    fn reading(truth: &Isometry3<f64>, accel: Vector3<f64>) -> Vector3<f64> {
        truth.rotation.inverse() * (accel + Vector3::new(0.0, 0.0, GRAVITY_MPS2))
    }

    /// A camera 1.6 m up at (2, 3), facing `yaw_deg`, pitched 20 degrees
    /// down.
    fn camera(yaw_deg: f64, at: Vector3<f64>) -> Isometry3<f64> {
        world_from_camera(at, yaw_deg.to_radians(), 20f64.to_radians(), 0.0)
    }

    #[test]
    fn a_tilted_estimate_at_rest_is_levelled_and_keeps_its_heading() {
        let at = Vector3::new(2.0, 3.0, 1.6);
        let truth = camera(30.0, at);
        // 11 degrees off about a horizontal axis: what the course's lost
        // frames left.
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 11f64.to_radians());
        let mut estimate = Isometry3::from_parts(truth.translation, tilt * truth.rotation);
        assert!(camera_heading_off(&estimate, &truth) > 1.0);
        let mut filter = GravityLevelling::new(GravityConfig::default());
        let before = tilt_deg(&estimate, &truth);
        for i in 0..300 {
            at_rest(&mut filter, i, &mut estimate, &truth);
        }
        let after = tilt_deg(&estimate, &truth);
        assert!(
            before > 10.9 && after < 0.1,
            "tilt {before} -> {after} degrees"
        );
        // Levelled about the camera (it stays where it is), by the least
        // rotation, which here takes the tilt out: the heading is the
        // truth's again, but for the tilt left (tilted 11 degrees, it was
        // 2.9 degrees off).
        assert!((estimate.translation.vector - at).norm() < 1e-9);
        let off = camera_heading_off(&estimate, &truth);
        assert!(off < 0.05, "heading off by {off} degrees");
    }

    /// Walks a level, true estimate through a start (1 m/s^2 for 1 s), 1 s
    /// at 1 m/s and a stop (2 m/s^2), camera facing along; the odometry's
    /// positions are the truth's when `velocity_known`. The largest tilt
    /// the filter gives the estimate, degrees.
    fn worst_tilt_through_a_start_and_a_stop(velocity_known: bool) -> f64 {
        let mut filter = GravityLevelling::new(GravityConfig::default());
        let (mut x, mut v) = (0.0, 0.0);
        let mut estimate = camera(0.0, Vector3::new(x, 0.0, 1.6));
        let mut worst: f64 = 0.0;
        for i in 0..150 {
            let t = i as f64 * DT;
            // One second standing first, for the means to settle.
            let a = match t {
                t if t < 1.0 => 0.0,
                t if t < 2.0 => 1.0,
                t if t < 3.0 => 0.0,
                t if t < 3.5 => -2.0,
                _ => 0.0,
            };
            v += a * DT;
            x += v * DT;
            let truth = camera(0.0, Vector3::new(x, 0.0, 1.6));
            estimate = Isometry3::from_parts(truth.translation, estimate.rotation);
            let accel = reading(&truth, Vector3::new(a, 0.0, 0.0));
            step_levelled(&mut filter, t, &mut estimate, accel, velocity_known);
            worst = worst.max(tilt_deg(&estimate, &truth));
        }
        worst
    }

    #[test]
    fn a_start_and_a_stop_are_not_taken_for_a_tilt() {
        // Compensated by the odometry's velocity, the accelerations tilt the
        // estimate by little; taken for gravity (the velocity unknown, as on
        // lost frames), by several times as much.
        let compensated = worst_tilt_through_a_start_and_a_stop(true);
        let raw = worst_tilt_through_a_start_and_a_stop(false);
        assert!(compensated < 0.1, "compensated: {compensated} degrees");
        assert!(
            raw > 5.0 * compensated,
            "raw {raw}, compensated {compensated}"
        );
    }

    #[test]
    fn a_correction_from_elsewhere_is_not_made_twice() {
        // The floor levels the estimate at once; told so, the filter then
        // leaves it level (without being told, its means would still show
        // the old tilt and turn the estimate the other way).
        let truth = camera(-60.0, Vector3::new(1.0, 1.0, 1.6));
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 6f64.to_radians());
        let run = |tell: bool| {
            let mut estimate = Isometry3::from_parts(truth.translation, tilt * truth.rotation);
            let mut filter = GravityLevelling::new(GravityConfig::default());
            let mut worst_after: f64 = 0.0;
            for i in 0..120 {
                if i == 45 {
                    let level = truth * estimate.inverse();
                    estimate = level * estimate;
                    if tell {
                        filter.corrected(&level);
                    }
                }
                at_rest(&mut filter, i, &mut estimate, &truth);
                if i >= 45 {
                    worst_after = worst_after.max(tilt_deg(&estimate, &truth));
                }
            }
            worst_after
        };
        let (told, untold) = (run(true), run(false));
        assert!(told < 1e-6, "told: {told} degrees");
        assert!(untold > 0.5, "untold: {untold} degrees");
    }

    #[test]
    fn a_jolt_or_a_gap_gives_no_correction() {
        let truth = camera(0.0, Vector3::new(0.0, 0.0, 1.6));
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 3f64.to_radians());
        let estimate = Isometry3::from_parts(truth.translation, tilt * truth.rotation);
        let mut filter = GravityLevelling::new(GravityConfig::default());
        let rest = reading(&truth, Vector3::zeros());
        // Not before the means have run a time constant.
        for i in 0..30 {
            assert_eq!(
                filter.step(i as f64 * DT, &estimate, rest, true),
                None,
                "frame {i}"
            );
        }
        assert!(filter.step(30.0 * DT, &estimate, rest, true).is_some());
        // A fall's free fall reads no gravity at all: the mean's length is
        // then off by more than the tolerance.
        let mut jolted = filter.clone();
        let none: Vec<_> = (31..45)
            .map(|i| jolted.step(i as f64 * DT, &estimate, Vector3::zeros(), true))
            .collect();
        assert!(none.iter().skip(4).all(Option::is_none));
        // A gap restarts the means.
        assert_eq!(filter.step(10.0, &estimate, rest, true), None);
        assert_eq!(filter.step(10.0 + DT, &estimate, rest, true), None);
    }

    #[test]
    fn the_mean_takes_the_readings_after_the_start_up_to_the_end() {
        let s: Vec<(f64, Vector3<f64>)> = (0..10)
            .map(|i| (i as f64 * 0.1, Vector3::new(i as f64, 0.0, 0.0)))
            .collect();
        // (0.25, 0.5]: the readings at 0.3, 0.4 and 0.5.
        let m = mean_between(&s, 0.25, 0.5).expect("three readings");
        assert!((m.x - 4.0).abs() < 1e-12);
        assert_eq!(mean_between(&s, 0.51, 0.55), None);
        assert_eq!(mean_between(&[], 0.0, 1.0), None);
    }
}
