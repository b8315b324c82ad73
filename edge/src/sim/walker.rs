//! The simulated blindfolded user: a body that walks on haptic cues (or along
//! a scripted path, for recordings), a head that sways, bobs and scans, and
//! collisions with everything between the floor and 1.8 m.
//!
//! Body: a disc of radius 0.25 m, 1.75 m tall, at floor position (x, y) with
//! a heading (radians counter-clockwise from +x, building frame). Motion is
//! smooth (speed and turn rate change with bounded acceleration, as a person
//! does), so the IMU sees finite accelerations. Cue responses (issue 2):
//! Straight 1.0 m/s; Turn left/right at 60 deg/s slowing to 0.3 m/s (never
//! speeding up: a user standing still turns on the spot, as the cue's name
//! says, and one slowing down goes on slowing); Stop &
//! Scan stops and sweeps the head +-45 degrees over about 2 s; Arrived stops;
//! every cue takes effect 0.3 s after it is given.
//!
//! Collisions: a step that would bring the body disc into contact with a
//! solid whose vertical extent meets [0, 1.8 m] is not taken, and one
//! collision is counted per contact (a contact ends when the body is 2 cm
//! clear again). At a glancing angle the body slides along the surface,
//! slowed (the step turned by up to 30 degrees, scaled by the cosine);
//! more head-on it halts (speed 0).

use std::collections::VecDeque;

use nalgebra::{Isometry3, Vector2, Vector3};
use wayfinder_api::Cue;

use super::ground_truth::{BODY_BAND_M, BODY_RADIUS_M};
use super::scene::LevelScene;
use crate::camera::{Mount, world_from_camera};

/// Clearance beyond the body radius that ends a contact, m.
const CONTACT_RELEASE_M: f64 = 0.02;

/// Turns of a blocked step tried, smallest first, for sliding along a
/// touched surface, degrees: a body meeting a wall or a chair's corner at a
/// glancing angle (within 30 degrees of its surface) slides along it; more
/// head-on it stops.
const SLIDE_ANGLES_DEG: [f64; 2] = [15.0, 30.0];

/// How the walker moves and reacts (defaults from issue 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkerParams {
    /// Speed on Straight, m/s.
    pub walk_speed_mps: f64,
    /// Speed while turning, m/s, at most: a turn slows a walking user to
    /// it, and never speeds one up.
    pub turn_speed_mps: f64,
    /// Turn rate on Turn left/right, rad/s.
    pub turn_rate_rps: f64,
    /// Delay between a cue and the walker acting on it, s.
    pub reaction_delay_s: f64,
    /// Speeding up, m/s^2 (comfortable gait start).
    pub accel_mps2: f64,
    /// Slowing down, m/s^2.
    pub decel_mps2: f64,
    /// Change of turn rate, rad/s^2.
    pub yaw_accel_rps2: f64,
    /// Body disc radius, m.
    pub body_radius_m: f64,
    /// Height band of collisions, m.
    pub body_band_m: (f64, f64),
    /// Head sway amplitude while walking, rad (5 degrees).
    pub sway_rad: f64,
    /// Head sway frequency at walking speed, Hz.
    pub sway_hz: f64,
    /// Vertical step bob amplitude at walking speed, m (2 cm peak to peak).
    pub bob_m: f64,
    /// Step frequency at walking speed, Hz.
    pub bob_hz: f64,
    /// Stop & Scan head sweep amplitude, rad (45 degrees).
    pub scan_rad: f64,
    /// How far the head tilts down while scanning, rad (20 degrees): Stop &
    /// Scan means "look around you, and at the floor in front of you"
    /// (the glasses see no floor nearer than about 2 m with the head up).
    pub scan_tilt_rad: f64,
    /// Period of one left-right sweep, s.
    pub scan_period_s: f64,
    /// Fastest head rotation relative to the body, rad/s.
    pub head_rate_rps: f64,
    /// The camera on the glasses.
    pub mount: Mount,
    /// Quick glances aside while walking (robustness tests of the odometry
    /// under fast head turns); `None` for a steady gaze.
    pub glances: Option<Glances>,
}

/// A person glancing aside: every `interval_s` of walking, the head turns
/// `amplitude_rad` to one side and back over `duration_s` (a raised-cosine
/// profile, peak rate `pi amplitude / duration`), alternating sides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Glances {
    /// Time between glance starts, s.
    pub interval_s: f64,
    /// How far the head turns, rad.
    pub amplitude_rad: f64,
    /// How long a glance takes, out and back, s.
    pub duration_s: f64,
}

impl Glances {
    /// 60-degree glances over 1 s every 4 s: a peak head rate of 188 deg/s.
    pub fn fast() -> Glances {
        Glances {
            interval_s: 4.0,
            amplitude_rad: 60f64.to_radians(),
            duration_s: 1.0,
        }
    }

    /// Peak head rate of a glance, rad/s.
    pub fn peak_rate_rps(&self) -> f64 {
        std::f64::consts::PI * self.amplitude_rad / self.duration_s
    }

    /// Head yaw offset `t_s` seconds into the walk.
    pub fn offset_rad(&self, t_s: f64) -> f64 {
        if t_s < 0.0 {
            return 0.0;
        }
        let k = (t_s / self.interval_s).floor();
        let local = t_s - k * self.interval_s;
        if local >= self.duration_s {
            return 0.0;
        }
        let side = if (k as i64) % 2 == 0 { 1.0 } else { -1.0 };
        side * self.amplitude_rad
            * 0.5
            * (1.0 - (std::f64::consts::TAU * local / self.duration_s).cos())
    }
}

impl Default for WalkerParams {
    fn default() -> Self {
        WalkerParams {
            walk_speed_mps: 1.0,
            turn_speed_mps: 0.3,
            turn_rate_rps: 60f64.to_radians(),
            reaction_delay_s: 0.3,
            accel_mps2: 1.0,
            decel_mps2: 2.0,
            yaw_accel_rps2: 360f64.to_radians(),
            body_radius_m: BODY_RADIUS_M,
            body_band_m: BODY_BAND_M,
            sway_rad: 5f64.to_radians(),
            sway_hz: 0.5,
            bob_m: 0.01,
            bob_hz: 1.8,
            scan_rad: 45f64.to_radians(),
            scan_tilt_rad: 20f64.to_radians(),
            scan_period_s: 2.0,
            head_rate_rps: 250f64.to_radians(),
            mount: Mount::default(),
            glances: None,
        }
    }
}

/// What the body is trying to do this instant.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Intent {
    speed_mps: f64,
    yaw_rate_rps: f64,
    scanning: bool,
}

/// The walker's state.
#[derive(Debug, Clone)]
pub struct Walker {
    params: WalkerParams,
    /// Floor position, m.
    pub position: Vector2<f64>,
    /// Body heading, rad.
    pub heading_rad: f64,
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Body turn rate, rad/s.
    pub yaw_rate_rps: f64,
    /// Time, s.
    pub t_s: f64,
    /// Distance walked, m.
    pub distance_m: f64,
    /// Collisions so far.
    pub collisions: u32,
    /// Head yaw relative to the body (scan), rad.
    head_yaw_rad: f64,
    /// Head tilt down relative to the mount's pitch (scan), rad.
    head_tilt_rad: f64,
    sway_phase: f64,
    bob_phase: f64,
    scan_phase: f64,
    in_contact: bool,
    cues: VecDeque<(f64, Cue)>,
    acting_on: Option<Cue>,
    /// Time spent walking (speed above zero), s: the glance clock.
    walking_s: f64,
}

impl Walker {
    /// A walker standing still at `position`, facing `heading_rad`, time `t_s`.
    pub fn new(params: WalkerParams, position: Vector2<f64>, heading_rad: f64, t_s: f64) -> Walker {
        Walker {
            params,
            position,
            heading_rad,
            speed_mps: 0.0,
            yaw_rate_rps: 0.0,
            t_s,
            distance_m: 0.0,
            collisions: 0,
            head_yaw_rad: 0.0,
            head_tilt_rad: 0.0,
            sway_phase: 0.0,
            bob_phase: 0.0,
            scan_phase: 0.0,
            in_contact: false,
            cues: VecDeque::with_capacity(64),
            acting_on: None,
            walking_s: 0.0,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &WalkerParams {
        &self.params
    }

    /// Gives the walker a cue now; it acts on it after the reaction delay.
    pub fn give_cue(&mut self, cue: Cue) {
        if self.cues.back().map(|c| c.1) != Some(cue) {
            self.cues.push_back((self.t_s, cue));
        }
    }

    /// The cue the walker is acting on (none before the first takes effect).
    pub fn acting_on(&self) -> Option<Cue> {
        self.acting_on
    }

    /// Whether the last step was blocked by contact.
    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// Advances `dt_s` following the cues given so far.
    pub fn step_cued(&mut self, level: &LevelScene, dt_s: f64) {
        while let Some(&(t, cue)) = self.cues.front() {
            if t + self.params.reaction_delay_s <= self.t_s + 1e-12 {
                self.acting_on = Some(cue);
                self.cues.pop_front();
            } else {
                break;
            }
        }
        let p = &self.params;
        let intent = match self.acting_on {
            None | Some(Cue::Arrived) => Intent {
                speed_mps: 0.0,
                yaw_rate_rps: 0.0,
                scanning: false,
            },
            Some(Cue::Straight) => Intent {
                speed_mps: p.walk_speed_mps,
                yaw_rate_rps: 0.0,
                scanning: false,
            },
            Some(Cue::TurnLeft) => Intent {
                speed_mps: p.turn_speed_mps.min(self.speed_mps),
                yaw_rate_rps: p.turn_rate_rps,
                scanning: false,
            },
            Some(Cue::TurnRight) => Intent {
                speed_mps: p.turn_speed_mps.min(self.speed_mps),
                yaw_rate_rps: -p.turn_rate_rps,
                scanning: false,
            },
            Some(Cue::StopScan) => Intent {
                speed_mps: 0.0,
                yaw_rate_rps: 0.0,
                scanning: true,
            },
        };
        self.advance(level, dt_s, intent);
    }

    /// Advances `dt_s` walking the scripted path; returns true once the
    /// walker has reached its end and stopped.
    pub fn step_scripted(
        &mut self,
        level: &LevelScene,
        dt_s: f64,
        path: &mut PathFollower,
    ) -> bool {
        let intent = path.intent(self);
        self.advance(level, dt_s, intent);
        path.finished && self.speed_mps == 0.0
    }

    fn advance(&mut self, level: &LevelScene, dt_s: f64, intent: Intent) {
        let p = self.params;
        // Bounded accelerations: a person neither starts nor stops instantly.
        let dv = intent.speed_mps - self.speed_mps;
        let max_dv = if dv > 0.0 { p.accel_mps2 } else { p.decel_mps2 } * dt_s;
        self.speed_mps += dv.clamp(-max_dv, max_dv);
        let dw = intent.yaw_rate_rps - self.yaw_rate_rps;
        let max_dw = p.yaw_accel_rps2 * dt_s;
        self.yaw_rate_rps += dw.clamp(-max_dw, max_dw);
        self.heading_rad += self.yaw_rate_rps * dt_s;

        let step =
            Vector2::new(self.heading_rad.cos(), self.heading_rad.sin()) * (self.speed_mps * dt_s);
        if self.speed_mps > 0.0 {
            let mut next = self.position + step;
            let blocked = |at: Vector2<f64>| {
                level
                    .body_contact(at, p.body_radius_m, p.body_band_m)
                    .is_some()
            };
            if blocked(next) {
                if !self.in_contact {
                    self.collisions += 1;
                    self.in_contact = true;
                }
                // A glancing contact: the body slides along what it touches
                // (the part of the step along the surface), slowed; head-on
                // it stops.
                let slide = SLIDE_ANGLES_DEG.iter().find_map(|&deg| {
                    [deg, -deg].into_iter().find_map(|d: f64| {
                        let a = d.to_radians();
                        let (c, s) = (a.cos(), a.sin());
                        let along =
                            Vector2::new(c * step.x - s * step.y, s * step.x + c * step.y) * c;
                        (!blocked(self.position + along)).then_some(along)
                    })
                });
                match slide {
                    Some(along) => next = self.position + along,
                    None => {
                        self.speed_mps = 0.0;
                        next = self.position;
                    }
                }
            }
            if next != self.position {
                let moved = (next - self.position).norm();
                self.position = next;
                self.distance_m += moved;
                // A contact ends once the body is clearly away again, so
                // creeping along an obstacle is one contact, not many.
                if self.in_contact
                    && level
                        .body_contact(next, p.body_radius_m + CONTACT_RELEASE_M, p.body_band_m)
                        .is_none()
                {
                    self.in_contact = false;
                }
            }
        }

        // Head: sway and bob scale with gait; scanning sweeps the head.
        let gait = (self.speed_mps / p.walk_speed_mps).clamp(0.0, 1.0);
        self.sway_phase += std::f64::consts::TAU * p.sway_hz * gait * dt_s;
        self.bob_phase += std::f64::consts::TAU * p.bob_hz * gait * dt_s;
        let scanning = intent.scanning && self.speed_mps < 0.05;
        let target = if scanning {
            self.scan_phase += std::f64::consts::TAU / p.scan_period_s * dt_s;
            p.scan_rad * self.scan_phase.sin()
        } else {
            self.scan_phase = 0.0;
            0.0
        };
        let max_turn = p.head_rate_rps * dt_s;
        self.head_yaw_rad += (target - self.head_yaw_rad).clamp(-max_turn, max_turn);
        let tilt = if scanning { p.scan_tilt_rad } else { 0.0 };
        self.head_tilt_rad += (tilt - self.head_tilt_rad).clamp(-max_turn, max_turn);
        if self.speed_mps > 0.05 || self.walking_s > 0.0 {
            self.walking_s += dt_s;
        }
        self.t_s += dt_s;
    }

    /// The true camera pose now (building frame).
    pub fn camera_pose(&self) -> Isometry3<f64> {
        let p = &self.params;
        let gait = (self.speed_mps / p.walk_speed_mps).clamp(0.0, 1.0);
        let z = p.mount.height_m + p.bob_m * gait * self.bob_phase.sin();
        let glance = p
            .glances
            .map_or(0.0, |g| g.offset_rad(self.walking_s - 1.0));
        let yaw = self.heading_rad
            + self.head_yaw_rad
            + glance
            + p.sway_rad * gait * self.sway_phase.sin();
        world_from_camera(
            Vector3::new(self.position.x, self.position.y, z),
            yaw,
            p.mount.pitch_down_rad + self.head_tilt_rad,
            0.0,
        )
    }
}

/// Walks a polyline: steers toward a point a little ahead on the path (pure
/// pursuit), slowing down for sharp corners, and stops at the end.
#[derive(Debug, Clone)]
pub struct PathFollower {
    points: Vec<Vector2<f64>>,
    /// Index of the segment being followed.
    segment: usize,
    /// Look-ahead distance, m.
    pub lookahead_m: f64,
    /// Set once the end is within reach.
    pub finished: bool,
}

impl PathFollower {
    /// Follows `points` (at least two).
    pub fn new(points: Vec<Vector2<f64>>) -> PathFollower {
        PathFollower {
            points,
            segment: 0,
            lookahead_m: 0.2,
            finished: false,
        }
    }

    /// The path.
    pub fn points(&self) -> &[Vector2<f64>] {
        &self.points
    }

    fn intent(&mut self, w: &Walker) -> Intent {
        let p = w.params;
        let stop = Intent {
            speed_mps: 0.0,
            yaw_rate_rps: 0.0,
            scanning: false,
        };
        let Some(&end) = self.points.last() else {
            self.finished = true;
            return stop;
        };
        // Advance past segments whose end is closer than the look-ahead.
        while self.segment + 1 < self.points.len() - 1
            && (self.points[self.segment + 1] - w.position).norm() < self.lookahead_m
        {
            self.segment += 1;
        }
        let to_end = (end - w.position).norm();
        // Distance needed to stop from this speed.
        let braking = w.speed_mps * w.speed_mps / (2.0 * p.decel_mps2);
        if self.finished || to_end < 0.08 + braking.min(0.05) {
            self.finished = true;
            return stop;
        }
        let a = self.points[self.segment];
        let b = self.points[(self.segment + 1).min(self.points.len() - 1)];
        let ab = b - a;
        let t = if ab.norm_squared() > 0.0 {
            ((w.position - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let mut target = a + ab * t;
        // March the look-ahead along the path.
        let mut left = self.lookahead_m;
        let mut k = self.segment + 1;
        loop {
            let next = self.points[k.min(self.points.len() - 1)];
            let d = (next - target).norm();
            if d >= left || k >= self.points.len() - 1 {
                if d > 0.0 {
                    target += (next - target) * (left.min(d) / d);
                }
                break;
            }
            left -= d;
            target = next;
            k += 1;
        }
        let desired = (target - w.position).y.atan2((target - w.position).x);
        let err = crate::angle::wrap_angle(desired - w.heading_rad);
        let yaw_rate = (3.0 * err).clamp(-p.turn_rate_rps, p.turn_rate_rps);
        let speed = if err.abs() > 45f64.to_radians() {
            0.0
        } else if err.abs() > 20f64.to_radians() {
            p.turn_speed_mps
        } else {
            // Slow down near the end so the stop is smooth.
            p.walk_speed_mps.min((2.0 * 0.8 * to_end).sqrt().max(0.15))
        };
        Intent {
            speed_mps: speed,
            yaw_rate_rps: yaw_rate,
            scanning: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wayfinder_api::building::Building;

    fn corridor() -> LevelScene {
        let b = Building::from_json(
            &serde_json::json!({
                "format": "wayfinder-building/1", "name": "C", "origin": {"lat": 0.0, "lon": 0.0}, "north_deg": 0.0,
                "levels": [{ "level": 0, "size": [10.0, 4.0], "ceiling": 2.5,
                    "walls": [ {"from": [8.0, 0.0], "to": [8.0, 4.0], "thickness": 0.2} ],
                    "clutter": [ {"label": "shelf", "min": [4.0, 2.6, 1.4], "max": [4.4, 4.0, 1.7]} ] }],
                "pois": []
            })
            .to_string(),
        )
        .expect("valid");
        LevelScene::new(&b.levels[0])
    }

    const DT: f64 = 1.0 / 600.0;

    #[test]
    fn straight_walks_at_one_metre_per_second_after_the_reaction_delay() {
        let level = corridor();
        let mut w = Walker::new(WalkerParams::default(), Vector2::new(1.0, 1.0), 0.0, 0.0);
        w.give_cue(Cue::Straight);
        for _ in 0..(0.29 / DT) as usize {
            w.step_cued(&level, DT);
        }
        assert_eq!(w.position, Vector2::new(1.0, 1.0), "still reacting");
        for _ in 0..(3.0 / DT) as usize {
            w.step_cued(&level, DT);
        }
        assert!((w.speed_mps - 1.0).abs() < 1e-9);
        // 3 s minus half a second of ramp-up at 1 m/s^2.
        assert!((w.position.x - 1.0 - 2.5).abs() < 0.05, "{}", w.position.x);
    }

    #[test]
    fn a_glancing_contact_slides_along_the_wall_as_one_collision() {
        let level = corridor();
        // Walking north, 10 degrees toward the wall face at x = 7.9.
        let mut w = Walker::new(
            WalkerParams::default(),
            Vector2::new(7.55, 0.5),
            80f64.to_radians(),
            0.0,
        );
        w.give_cue(Cue::Straight);
        for _ in 0..(3.0 / DT) as usize {
            w.step_cued(&level, DT);
        }
        assert_eq!(w.collisions, 1);
        assert!(w.position.x <= 7.9 - 0.25 + 1e-9, "{}", w.position.x);
        assert!(w.position.y > 2.0, "slid along: {}", w.position.y);
        assert!(w.speed_mps > 0.9, "not stopped: {}", w.speed_mps);
    }

    #[test]
    fn walker_halts_on_contact_and_counts_one_collision() {
        let level = corridor();
        let mut w = Walker::new(WalkerParams::default(), Vector2::new(6.0, 1.0), 0.0, 0.0);
        w.give_cue(Cue::Straight);
        for _ in 0..(5.0 / DT) as usize {
            w.step_cued(&level, DT);
        }
        // The wall face is at x = 7.9: the body centre stops 0.25 m before it.
        assert!(
            w.position.x < 7.9 - 0.25 && w.position.x > 7.9 - 0.25 - 0.01,
            "{}",
            w.position.x
        );
        assert_eq!(w.speed_mps, 0.0);
        assert_eq!(w.collisions, 1, "pressing on is one contact");
        // Turn away, walk off, turn back and walk in again: a second contact.
        for (cue, secs) in [
            (Cue::TurnLeft, 3.0),
            (Cue::Straight, 1.0),
            (Cue::TurnLeft, 3.0),
            (Cue::Straight, 4.0),
        ] {
            w.give_cue(cue);
            for _ in 0..(secs / DT) as usize {
                w.step_cued(&level, DT);
            }
        }
        assert_eq!(w.collisions, 2);
    }

    #[test]
    fn walker_collides_with_a_head_level_shelf() {
        let level = corridor();
        let mut w = Walker::new(
            WalkerParams::default(),
            Vector2::new(4.2, 1.0),
            90f64.to_radians(),
            0.0,
        );
        w.give_cue(Cue::Straight);
        for _ in 0..(3.0 / DT) as usize {
            w.step_cued(&level, DT);
        }
        assert_eq!(w.collisions, 1);
        assert!(w.position.y < 2.6 - 0.24);
    }

    #[test]
    fn turn_cue_turns_at_sixty_degrees_per_second_and_scan_sweeps_the_head() {
        let level = corridor();
        let start = Vector2::new(2.0, 2.0);
        let mut w = Walker::new(WalkerParams::default(), start, 0.0, 0.0);
        w.give_cue(Cue::TurnLeft);
        for _ in 0..(1.3 / DT) as usize {
            w.step_cued(&level, DT);
        }
        assert!((w.yaw_rate_rps - 60f64.to_radians()).abs() < 1e-9);
        // From rest, on the spot.
        assert_eq!(w.speed_mps, 0.0);
        assert_eq!(w.position, start);
        // Walking, a turn slows the walker to 0.3 m/s, and it walks on.
        w.give_cue(Cue::Straight);
        for _ in 0..(2.0 / DT) as usize {
            w.step_cued(&level, DT);
        }
        assert!((w.speed_mps - 1.0).abs() < 1e-9, "{}", w.speed_mps);
        w.give_cue(Cue::TurnLeft);
        for _ in 0..(1.0 / DT) as usize {
            w.step_cued(&level, DT);
        }
        assert!((w.speed_mps - 0.3).abs() < 1e-9, "{}", w.speed_mps);
        w.give_cue(Cue::StopScan);
        let mut max_head = 0.0f64;
        for _ in 0..(4.0 / DT) as usize {
            w.step_cued(&level, DT);
            max_head = max_head.max(w.head_yaw_rad.abs());
        }
        assert_eq!(w.speed_mps, 0.0);
        // Scanning, the head also looks down at the floor ahead.
        assert!((w.head_tilt_rad - 20f64.to_radians()).abs() < 1e-9);
        let forward = w.camera_pose().rotation * Vector3::z();
        let down = (-forward.z).asin().to_degrees();
        assert!((down - 35.0).abs() < 1e-6, "{down}");
        assert!(
            (max_head - 45f64.to_radians()).abs() < 2f64.to_radians(),
            "{}",
            max_head.to_degrees()
        );
    }

    #[test]
    fn glances_turn_the_head_fast_and_come_back() {
        let g = Glances::fast();
        assert!(g.peak_rate_rps().to_degrees() >= 150.0);
        assert!(
            (g.offset_rad(0.5) - g.amplitude_rad).abs() < 1e-9,
            "peak mid-glance"
        );
        assert!(
            g.offset_rad(1.5).abs() < 1e-12 && (g.offset_rad(4.5) + g.amplitude_rad).abs() < 1e-9
        );
        // Numerical peak rate matches pi A / T.
        let rate = (0..1000)
            .map(|i| (g.offset_rad(i as f64 * 1e-3 + 1e-3) - g.offset_rad(i as f64 * 1e-3)) / 1e-3)
            .fold(0.0f64, |m, r| m.max(r.abs()));
        assert!((rate - g.peak_rate_rps()).abs() < 0.01, "{rate}");
    }

    #[test]
    fn scripted_walker_follows_a_path_to_its_end() {
        let level = corridor();
        let mut w = Walker::new(WalkerParams::default(), Vector2::new(1.0, 1.0), 0.0, 0.0);
        let mut path = PathFollower::new(vec![
            Vector2::new(1.0, 1.0),
            Vector2::new(6.0, 1.0),
            Vector2::new(6.0, 3.0),
        ]);
        let mut done = false;
        for _ in 0..(20.0 / DT) as usize {
            if w.step_scripted(&level, DT, &mut path) {
                done = true;
                break;
            }
        }
        assert!(done, "reached the end");
        assert!(
            (w.position - Vector2::new(6.0, 3.0)).norm() < 0.15,
            "{}",
            w.position
        );
        assert_eq!(w.collisions, 0);
    }
}
