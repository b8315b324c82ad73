//! Where the user's body faces, from the glasses' pose and the cues given.
//!
//! The camera is on the head; the vest's "turn left" turns the body. The
//! head sways with the gait (degrees, at a stride's period), sweeps during a
//! Stop & Scan (45 degrees each way) and glances aside, while the body,
//! which is what walks, does not. Steering by the head's heading makes the
//! angle to the waypoint swing with every sway and sweep: a scanning user
//! is told to turn, turns, scans again and is told to turn back.
//!
//! The estimate, per frame (building frame, radians counter-clockwise from
//! +x, like the camera heading):
//! - walking on a Straight cue that has been acted on for
//!   [`SETTLE_S`] (a turn has run out): the direction of travel over the
//!   last [`TRAVEL_WINDOW_S`], if the user covered at least
//!   [`MIN_TRAVEL_M`] in it; the head's offset from it is noted;
//! - acting on Stop & Scan, or on no cue yet: the body stands still once
//!   a turn before has slowed to a stop (as far as the user model still
//!   turns and the head turns with it); only the head moves;
//! - otherwise (turning, starting off): the body turns with the head, and
//!   the head's offset from the body returns to zero at a head's pace
//!   ([`HEAD_RECENTRE_RPS`]), as after a scan; on a turn cue, though, the
//!   body turns only the way the user model turns it, and at most
//!   [`MAX_TURN_RATIO`] times as far: the head coming back from a scan
//!   faster than that pace is not the body turning.
//!
//! "Acted on" and "the way the model turns it" use the cue generator's
//! model of the user (its reaction time, turn rate and ramps).
//! Allocation-free: the travel history is a fixed ring.

use nalgebra::Vector2;
use wayfinder_api::Cue;

use crate::angle::wrap_angle;

/// How long a Straight cue must have been acted on before the direction of
/// travel is taken as the body's, s (the turn before it slows to a stop in
/// a sixth of a second, and the window must not reach back into it).
pub const SETTLE_S: f64 = 0.3 + TRAVEL_WINDOW_S;

/// The span of positions whose end-to-end direction is the direction of
/// travel, s (a stride: the head's side-to-side motion averages out).
pub const TRAVEL_WINDOW_S: f64 = 0.5;

/// Least distance covered in the window for a direction of travel, m
/// (0.4 m/s).
pub const MIN_TRAVEL_M: f64 = 0.2;

/// How fast the head's offset from the body is assumed to return to zero
/// when the user is not scanning, rad/s: the user's head speed, calibrated
/// like the user model's reaction time (250 deg/s: the simulated walker's).
/// Measured: at 180 deg/s, each return from a scan was credited 2 degrees
/// a frame to the body; on the office's Kitchen -> Fridge with a third of
/// the frames 400 ms late, the estimate turned 17 degrees from the body
/// while the user walked off on Straight, and Straight was given toward
/// the fridge on 4 frames (0 at 250 deg/s).
pub const HEAD_RECENTRE_RPS: f64 = 250f64.to_radians();

/// On a turn cue, the body's turn in a frame is at most this many times
/// the user model's (a user turning up to twice the model's rate is
/// followed), so that a head that comes back faster than
/// [`HEAD_RECENTRE_RPS`] (a user's head pace is not known exactly) is not
/// taken for the body. Measured on the course (20 pairs, seed 1) with the
/// pace at 180 deg/s against the simulated walker's 250: where a refused
/// turn alternates with Stop & Scan frame by frame, each Stop & Scan
/// frame started a head scan, the next frame's head came back, and the
/// estimate drifted 2 degrees a frame, up to 19 degrees from the body,
/// while the body turned a fraction of a degree.
pub const MAX_TURN_RATIO: f64 = 2.0;

/// Positions kept (more than the window at 30 Hz, with dropped frames).
const RING: usize = 32;

/// The body heading estimator.
#[derive(Debug, Clone)]
pub struct BodyHeading {
    /// Body heading, rad.
    body: f64,
    /// Head heading minus body heading, rad.
    offset: f64,
    last_t: f64,
    started: bool,
    ring: [(f64, Vector2<f64>); RING],
    /// Index of the newest entry.
    newest: usize,
    len: usize,
}

impl Default for BodyHeading {
    fn default() -> Self {
        BodyHeading::new()
    }
}

impl BodyHeading {
    /// No estimate yet: the first frame's head heading becomes the body's.
    pub fn new() -> BodyHeading {
        BodyHeading {
            body: 0.0,
            offset: 0.0,
            last_t: 0.0,
            started: false,
            ring: [(f64::NEG_INFINITY, Vector2::zeros()); RING],
            newest: 0,
            len: 0,
        }
    }

    /// The current estimate, rad.
    pub fn heading(&self) -> f64 {
        self.body
    }

    /// The head's offset from the body, rad.
    pub fn head_offset(&self) -> f64 {
        self.offset
    }

    /// Updates with the frame at `t_s`: the camera's floor position and
    /// heading, and the user model: `acting_on`, the cue acted on at a time
    /// (`None`: none yet) with the time they started acting on it, and
    /// `model_turn`, the body's rotation between two times, rad
    /// counter-clockwise ([`crate::guidance::CueGenerator::model_rotation`]).
    /// Returns the body heading.
    ///
    /// The head's motion this frame shows was made since the frame before,
    /// so it is read under the cue acted on then, not from now on: read
    /// under the cue of this instant, a turn that flips with Stop & Scan
    /// frame by frame credited the body with each scan's first head motion
    /// (measured on the course: 15 degrees off, and Straight given toward
    /// a wall the body faced).
    pub fn update(
        &mut self,
        t_s: f64,
        position: Vector2<f64>,
        head_rad: f64,
        acting_on: impl Fn(f64) -> Option<(Cue, f64)>,
        model_turn: impl Fn(f64, f64) -> f64,
    ) -> f64 {
        self.push(t_s, position);
        if !self.started {
            self.started = true;
            self.body = head_rad;
            self.offset = 0.0;
            self.last_t = t_s;
            return self.body;
        }
        let acting = acting_on(self.last_t);
        let from = self.last_t;
        let dt = (t_s - from).max(0.0);
        self.last_t = t_s;
        match acting {
            Some((Cue::Straight, since)) if t_s - since >= SETTLE_S => {
                if let Some(travel) = self.travel_direction(t_s) {
                    self.body = travel;
                    self.offset = wrap_angle(head_rad - travel);
                } else {
                    self.follow_head(head_rad, dt);
                }
            }
            None | Some((Cue::StopScan | Cue::Arrived, _)) => {
                // A turn slowing to a stop: as far as the user model still
                // turns, and the head turned with it.
                let head_turn = wrap_angle(head_rad - self.body - self.offset);
                let body_turn = within(head_turn, model_turn(from, t_s), 1.0);
                self.body = wrap_angle(self.body + body_turn);
                self.offset = wrap_angle(head_rad - self.body);
            }
            Some((Cue::TurnLeft | Cue::TurnRight, _)) => {
                let body = self.body;
                self.follow_head(head_rad, dt);
                let followed = wrap_angle(self.body - body);
                let body_turn = within(followed, model_turn(from, t_s), MAX_TURN_RATIO);
                self.body = wrap_angle(body + body_turn);
                self.offset = wrap_angle(head_rad - self.body);
            }
            Some(_) => self.follow_head(head_rad, dt),
        }
        self.body
    }

    /// The body turns with the head while the head's offset recentres.
    fn follow_head(&mut self, head_rad: f64, dt: f64) {
        let step = HEAD_RECENTRE_RPS * dt;
        self.offset -= self.offset.clamp(-step, step);
        self.body = wrap_angle(head_rad - self.offset);
    }

    fn push(&mut self, t_s: f64, position: Vector2<f64>) {
        self.newest = (self.newest + 1) % RING;
        self.ring[self.newest] = (t_s, position);
        self.len = (self.len + 1).min(RING);
    }

    /// Direction from the position [`TRAVEL_WINDOW_S`] ago (or the oldest
    /// kept after it) to the newest, if far enough apart.
    fn travel_direction(&self, t_s: f64) -> Option<f64> {
        let newest = self.ring[self.newest].1;
        let mut from = None;
        for k in 1..self.len {
            let (t, p) = self.ring[(self.newest + RING - k) % RING];
            if t_s - t > TRAVEL_WINDOW_S + 1e-9 {
                break;
            }
            from = Some((t, p));
        }
        let (t, p) = from?;
        let d = newest - p;
        let needed = MIN_TRAVEL_M * (t_s - t) / TRAVEL_WINDOW_S;
        (t_s - t >= 0.8 * TRAVEL_WINDOW_S && d.norm() >= needed).then(|| d.y.atan2(d.x))
    }
}

/// `observed` (a body turn the head shows, rad) held between 0 and `ratio`
/// times the user model's turn `model`: never the other way, never more
/// than the cues explain.
fn within(observed: f64, model: f64, ratio: f64) -> f64 {
    let (lo, hi) = if model >= 0.0 {
        (0.0, ratio * model)
    } else {
        (ratio * model, 0.0)
    };
    observed.clamp(lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1.0 / 30.0;

    #[test]
    fn a_swaying_head_on_a_straight_walk_gives_the_direction_of_travel() {
        let mut b = BodyHeading::new();
        let body = 0.3f64;
        let dir = Vector2::new(body.cos(), body.sin());
        for k in 0..120 {
            let t = k as f64 * DT;
            let sway = 5f64.to_radians() * (std::f64::consts::PI * t).sin();
            let est = b.update(
                t,
                dir * t,
                body + sway,
                |_| Some((Cue::Straight, -1.0)),
                |_, _| 0.0,
            );
            if t > 0.6 {
                assert!((est - body).abs() < 1e-9, "t {t}: {est}");
                assert!((b.head_offset() - sway).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn a_scanning_head_does_not_turn_the_body() {
        let mut b = BodyHeading::new();
        let body = -1.0f64;
        b.update(0.0, Vector2::zeros(), body, |_| None, |_, _| 0.0);
        for k in 1..90 {
            let t = k as f64 * DT;
            let scan = 45f64.to_radians() * (std::f64::consts::PI * t).sin();
            let est = b.update(
                t,
                Vector2::zeros(),
                body + scan,
                |_| Some((Cue::StopScan, 0.0)),
                |_, _| 0.0,
            );
            assert!((est - body).abs() < 1e-12, "{est}");
        }
    }

    #[test]
    fn after_a_scan_the_head_recentres_and_the_body_turns_with_it() {
        let mut b = BodyHeading::new();
        b.update(0.0, Vector2::zeros(), 0.0, |_| None, |_, _| 0.0);
        // The scan ends 30 degrees to the left.
        let left = 30f64.to_radians();
        b.update(
            DT,
            Vector2::zeros(),
            left,
            |_| Some((Cue::StopScan, 0.0)),
            |_, _| 0.0,
        );
        assert!((b.heading()).abs() < 1e-12);
        // Now a Turn right: the head comes back to the body in 1/6 s while
        // the body turns right at 60 deg/s.
        let rate = -60f64.to_radians();
        let mut body = 0.0;
        let mut head_offset = left;
        let mut t = DT;
        for _ in 0..30 {
            t += DT;
            body += rate * DT;
            head_offset = (head_offset - HEAD_RECENTRE_RPS * DT).max(0.0);
            let est = b.update(
                t,
                Vector2::zeros(),
                body + head_offset,
                |_| Some((Cue::TurnRight, DT)),
                |from, to| rate * (to - from),
            );
            assert!((est - body).abs() < 1e-9, "{} vs {}", est, body);
        }
    }

    /// The simulated walker, standing, told Turn left and Stop & Scan on
    /// alternate frames (the pulse a refused turn makes), then on an
    /// irregular pattern as the course's refusals make it: its body turns a
    /// little, while its head starts a scan on every Stop & Scan frame.
    /// Fed the walker's true camera heading and the cue generator's user
    /// model (reaction time as the walker's), the estimate stays with the
    /// body, within 2 degrees on both (measured 0.2 and 1.1). The regular
    /// pulse was 4.7 degrees off with the cue acted on from each frame on;
    /// the irregular one 7.7 off with a recentring pace of 180 deg/s, and
    /// 4.7 at the walker's 250 but with the body's turn not held to the
    /// user model's (`MAX_TURN_RATIO`, the turn's slowing tail).
    #[test]
    fn a_turn_stop_pulse_does_not_turn_the_estimate_away_from_the_body() {
        use crate::guidance::{CueConfig, CueGenerator};
        use crate::sim::walker::{Walker, WalkerParams};
        let building = crate::cli::load_building("office").expect("sample");
        let level = crate::cli::level_scene(&building, Some(0)).expect("level 0");
        let params = WalkerParams::default();
        let start = Vector2::from(building.find_poi("Kitchen").expect("poi").at);
        let mut w = Walker::new(params, start, 0.5, 0.0);
        let mut b = BodyHeading::new();
        let mut cues = CueGenerator::new(CueConfig {
            reaction_s: params.reaction_delay_s,
            ..CueConfig::default()
        });
        let steps_per_frame = 10;
        let dt = DT / steps_per_frame as f64;
        // The course's pattern (Door 1 -> Door 2, 5.0-5.5 s): L L S L S L S
        // L S L S S S S ..., as turn (1) or stop (0).
        let irregular = [1, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 0, 0, 0, 0, 1, 1, 1, 0, 0];
        let mut worst = 0.0f64;
        let mut worst_regular = 0.0f64;
        for frame in 0..300 {
            let t = frame as f64 * DT;
            if frame == 180 {
                worst_regular = worst;
            }
            let head = crate::navigator::camera_heading(&w.camera_pose());
            let est = b.update(
                t,
                w.position,
                head,
                |at| cues.acting_on(at),
                |from, to| cues.model_rotation(from, to),
            );
            if t >= 2.0 {
                worst = worst.max(wrap_angle(est - w.heading_rad).abs());
            }
            // 2 s of Stop & Scan, then the pulse, then the irregular one.
            let turn = t >= 2.0
                && if frame < 180 {
                    frame % 2 == 1
                } else {
                    irregular[frame % irregular.len()] == 1
                };
            let cue = if turn {
                cues.steer_predicted(-1.0, t)
            } else {
                cues.stop(t)
            };
            w.give_cue(cue);
            for _ in 0..steps_per_frame {
                w.step_cued(&level, dt);
            }
        }
        assert!(
            worst_regular < 2f64.to_radians(),
            "the estimate strayed {:.1} degrees from the body on the regular pulse",
            worst_regular.to_degrees()
        );
        assert!(
            worst < 2f64.to_radians(),
            "the estimate strayed {:.1} degrees from the body on the irregular pulse",
            worst.to_degrees()
        );
    }

    #[test]
    fn standing_still_on_straight_follows_the_head() {
        // Blocked on Straight: no travel, so the head's turns are the body's.
        let mut b = BodyHeading::new();
        b.update(0.0, Vector2::zeros(), 0.0, |_| None, |_, _| 0.0);
        for k in 1..40 {
            let t = k as f64 * DT;
            b.update(
                t,
                Vector2::zeros(),
                0.01 * k as f64,
                |_| Some((Cue::Straight, -5.0)),
                |_, _| 0.0,
            );
        }
        assert!((b.heading() - 0.39).abs() < 1e-9, "{}", b.heading());
    }
}
