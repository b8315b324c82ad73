//! Cue generation (the paper's Section 3.5): from the relative angle to the
//! waypoint, with the paper's hysteresis, and Stop & Scan whenever the
//! system is unsure or something is close ahead.
//!
//! The angle θ is the rotation the user needs to face the waypoint,
//! positive clockwise (to the right), in (-180, 180] degrees. With
//! θ1 = 5° and θ2 = 15° (the paper's values):
//!
//! | θ                 | new cue     |
//! |-------------------|-------------|
//! | (-180, -θ2]       | Turn left   |
//! | (-θ2, -θ1)        | current cue |
//! | [-θ1, θ1]         | Straight    |
//! | (θ1, θ2)          | current cue |
//! | [θ2, 180)         | Turn right  |
//!
//! "Current cue" in the bands keeps Straight, Turn left or Turn right as
//! they are; after a Stop & Scan (or at the start) there is no such cue to
//! keep, and the band gives the turn toward the waypoint (turning is the
//! cautious choice; walking is not).
//!
//! Stop & Scan, with the reason reported: tracking lost; an obstacle within
//! the proximity distance ahead (in the body's corridor); no path to the
//! goal; the map ahead unknown (no path cell confirmed visible).

use nalgebra::Vector2;
use serde::Serialize;
use wayfinder_api::Cue;

/// Why the cue is Stop & Scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The odometry lost track: the pose is not trusted.
    TrackingLost,
    /// Something is within the proximity distance ahead.
    ObstacleAhead,
    /// The planner found no path to the goal.
    NoPath,
    /// No path cell ahead is confirmed traversable.
    MapUnknownAhead,
    /// No destination set.
    NoGoal,
    /// The way on turns more than [`SHARP_TURN_RAD`] from where a walking
    /// user faces, or a new turn leads toward a waypoint inside the circle
    /// its arc would walk (which the arc never comes nearer): they stop
    /// first, and turn on the spot.
    SharpTurn,
}

/// A turn this sharp (from the way the body faces to the waypoint) is not
/// walked as an arc: a walking user is stopped first and turns on the spot,
/// rad (90 degrees: the waypoint is behind them). Measured reason
/// (2026-12-22, seed 1, 20 pairs each): both collisions of the batch ended
/// turns of 120-150 degrees walked as arcs at 0.3 m/s, into a chair and a
/// sink counter's corner (0.9 m tall) that no frame had mapped. The one
/// into the sink counter began from Straight, and is gone; the one into
/// the chair began as a flip from a right turn, which this leaves alone
/// (stopping before flips too deadlocked 4 course runs at its gaps, where
/// the flips were what moved the user on).
pub const SHARP_TURN_RAD: f64 = std::f64::consts::FRAC_PI_2;

impl StopReason {
    /// Every reason (report order).
    pub const ALL: [StopReason; 6] = [
        StopReason::TrackingLost,
        StopReason::ObstacleAhead,
        StopReason::NoPath,
        StopReason::MapUnknownAhead,
        StopReason::NoGoal,
        StopReason::SharpTurn,
    ];

    /// Words for the log and the phone.
    pub fn spoken(self) -> &'static str {
        match self {
            StopReason::TrackingLost => "tracking lost",
            StopReason::ObstacleAhead => "obstacle ahead",
            StopReason::NoPath => "no path to the destination",
            StopReason::MapUnknownAhead => "the way ahead is not yet seen",
            StopReason::NoGoal => "no destination set",
            StopReason::SharpTurn => "a sharp turn: stop, then turn",
        }
    }
}

/// A Straight not refreshed by a fresh frame for this long is withdrawn
/// (Stop & Scan), s: frames stopped or came too late. At 1 m/s the user
/// walks 15 cm blind at most. Measured (office, Kitchen -> Restroom, a
/// third of the frames 400 ms late): at 0.25 s, Straights from frames up
/// to 0.25 s old walked the user into the proximity distance of a wall on
/// 11 frames (2 collisions); at 0.15 s, on none. See [`watchdog`].
pub const CUE_TIMEOUT_S: f64 = 0.15;

/// The cue watchdog: what the user may feel of `cue` when its frame is
/// `age_s` old (or no fresh frame has refreshed it for that long). A
/// Straight older than [`CUE_TIMEOUT_S`] is withdrawn for Stop & Scan:
/// silence upstream is never Straight. Turns and the rest stay (they do not
/// walk the user on). One rule for every place a cue can go stale: the
/// vest driver and the simulator's walker.
#[inline]
pub fn watchdog(cue: Cue, age_s: f64) -> Cue {
    if cue == Cue::Straight && age_s > CUE_TIMEOUT_S {
        Cue::StopScan
    } else {
        cue
    }
}

/// Hysteresis thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CueConfig {
    /// θ1, rad (5 degrees, the paper).
    pub theta1_rad: f64,
    /// θ2, rad (15 degrees, the paper).
    pub theta2_rad: f64,
    /// Arrived within this distance of the goal (as the pose estimate puts
    /// it), m: 0.4, so that with the estimate's error the user is within the
    /// issue's 0.5 m (0.5 itself left users 0.54-0.61 m out on office trips).
    pub arrive_m: f64,
    /// The user's response, for predicting turns: the time from a cue to
    /// acting on it, s (0.3 s: the simulated walker; a real user's is
    /// calibrated in training).
    pub reaction_s: f64,
    /// The user's turn rate on a turn cue, rad/s (60 deg/s).
    pub user_turn_rate_rps: f64,
    /// How fast the user's turn starts and stops, rad/s^2 (360 deg/s^2).
    pub user_turn_accel_rps2: f64,
    /// The user's walking speed on Straight, m/s (1.0: the simulated
    /// walker).
    pub user_walk_speed_mps: f64,
    /// The user's speed while turning, m/s, at most (0.3: a turn cue
    /// slows a walking user to an arc of about 0.3 m radius, and never
    /// speeds one up: standing, they turn on the spot).
    pub user_turn_speed_mps: f64,
    /// How fast the user speeds up, m/s^2 (1.0).
    pub user_accel_mps2: f64,
    /// How fast the user slows down, m/s^2 (2.0: from walking speed the
    /// user stops 0.25 m on, after the reaction time's 0.3 m).
    pub user_decel_mps2: f64,
}

impl Default for CueConfig {
    fn default() -> Self {
        CueConfig {
            theta1_rad: 5f64.to_radians(),
            theta2_rad: 15f64.to_radians(),
            arrive_m: 0.4,
            reaction_s: 0.3,
            user_turn_rate_rps: 60f64.to_radians(),
            user_turn_accel_rps2: 360f64.to_radians(),
            user_walk_speed_mps: 1.0,
            user_turn_speed_mps: 0.3,
            user_accel_mps2: 1.0,
            user_decel_mps2: 2.0,
        }
    }
}

/// The cue generator: remembers the current cue.
#[derive(Debug, Clone)]
pub struct CueGenerator {
    config: CueConfig,
    current: Cue,
    /// Recent cue changes (time, cue), oldest first.
    history: [(f64, Cue); HISTORY],
    history_len: usize,
    /// The pending rotation the last [`steer_predicted`] used, rad.
    ///
    /// [`steer_predicted`]: CueGenerator::steer_predicted
    last_pending_rad: f64,
    /// When [`steer_predicted`](CueGenerator::steer_predicted) was last
    /// called, s.
    last_t_s: f64,
    /// The user model's speed when the oldest cue remembered took effect,
    /// m/s (0 until the history drops its first entry).
    history_base_mps: f64,
}

/// Cue changes remembered for the user model (a cue change on every frame
/// for two seconds at 30 Hz: [`PREDICTION_HISTORY_S`]).
const HISTORY: usize = 64;

/// The user model's time step for [`CueGenerator::predict_motion`], s (1 cm
/// at walking speed).
pub const MOTION_STEP_S: f64 = 0.01;

/// How far back the user model starts (it assumes the user was not turning
/// then), s.
pub const PREDICTION_HISTORY_S: f64 = 2.0;

/// The longest gap between frames a turn's end is timed by, s (two frames
/// at 30 Hz: a dropped frame).
const MAX_FRAME_GAP_S: f64 = 1.0 / 15.0;

/// Step rate of the user model, Hz.
const PREDICTION_HZ: f64 = 300.0;

impl CueGenerator {
    /// Starts at Stop & Scan (nothing known yet).
    pub fn new(config: CueConfig) -> CueGenerator {
        CueGenerator {
            config,
            current: Cue::StopScan,
            history: [(f64::NEG_INFINITY, Cue::StopScan); HISTORY],
            history_len: 0,
            last_pending_rad: 0.0,
            last_t_s: f64::NEG_INFINITY,
            history_base_mps: 0.0,
        }
    }

    /// Settings.
    pub fn config(&self) -> &CueConfig {
        &self.config
    }

    /// The cue the hysteresis goes on from: the last given, but Straight
    /// while a veer ([`CueGenerator::veer`]) is given.
    pub fn current(&self) -> Cue {
        self.current
    }

    /// The hysteresis rule for a needed rotation `theta_rad` (positive to
    /// the right).
    pub fn steer(&mut self, theta_rad: f64) -> Cue {
        let (t1, t2) = (self.config.theta1_rad, self.config.theta2_rad);
        let band = |toward: Cue, current: Cue| match current {
            Cue::Straight | Cue::TurnLeft | Cue::TurnRight => current,
            Cue::StopScan | Cue::Arrived => toward,
        };
        let cue = if theta_rad <= -t2 {
            Cue::TurnLeft
        } else if theta_rad < -t1 {
            band(Cue::TurnLeft, self.current)
        } else if theta_rad <= t1 {
            Cue::Straight
        } else if theta_rad < t2 {
            band(Cue::TurnRight, self.current)
        } else {
            Cue::TurnRight
        };
        self.current = cue;
        cue
    }

    /// The hysteresis rule on the angle the user will face once the cues
    /// already given have taken effect, at `t_s`.
    ///
    /// A person acts on a cue a reaction time after it: cues given in the
    /// last `reaction_s` are still to come, and a turn starts and ends
    /// with a ramp. Without accounting for that, Straight at 5 degrees from
    /// the waypoint ends a 60 deg/s turn 18 or more degrees later, past the
    /// hysteresis band, and the cues oscillate left-right. The rotation
    /// still to come is predicted with a model of the user
    /// ([`pending_rotation`](CueGenerator::pending_rotation)); a prediction
    /// that passes the waypoint gives Straight.
    pub fn steer_predicted(&mut self, theta_rad: f64, t_s: f64) -> Cue {
        self.steer_predicted_facing(theta_rad, t_s, |_, _| false)
    }

    /// [`steer_predicted`](CueGenerator::steer_predicted) for a user whose
    /// present facing may be blocked. `keep_turning(turn, pending)` is
    /// asked when `turn` would end now, with the rotation still to come
    /// (rad, counter-clockwise): whether it must go on (the navigator's answer:
    /// the body faces an obstacle within the proximity alert's reach now,
    /// unless ending the turn now leaves the walking line clear where
    /// going on until the body faces clear floor would not). A turn that
    /// must go on does not end, even when the turn still to come would
    /// leave the user facing the waypoint: a user quicker than the model
    /// stops turning sooner, and Straight would send them into what they
    /// face. The turn goes on until the body faces clear floor; the
    /// overshoot is corrected by the next cues.
    pub fn steer_predicted_facing(
        &mut self,
        theta_rad: f64,
        t_s: f64,
        keep_turning: impl FnOnce(Cue, f64) -> bool,
    ) -> Cue {
        let pending = self.pending_rotation(t_s);
        self.last_pending_rad = pending;
        let theta = rotation_after(theta_rad, pending);
        let before = self.current;
        let mut cue = self.steer(theta);
        // A turn that has reached the Straight band ends on the frame that
        // leaves the user facing the waypoint most nearly, not on the
        // first frame inside the band: at 60 deg/s and 30 Hz the first
        // frame inside is 3-5 degrees short, always on the same side, and
        // 4 degrees is 0.2 m sideways after 3 m (a 0.9 m corridor leaves
        // the body 0.2 m each way).
        let frame_turn =
            self.config.user_turn_rate_rps * (t_s - self.last_t_s).clamp(0.0, MAX_FRAME_GAP_S);
        let short = match before {
            Cue::TurnRight => theta > 0.5 * frame_turn,
            Cue::TurnLeft => theta < -0.5 * frame_turn,
            _ => false,
        };
        let turning = matches!(before, Cue::TurnLeft | Cue::TurnRight);
        if cue == Cue::Straight && (short || (turning && keep_turning(before, pending))) {
            cue = before;
            self.current = before;
        }
        self.last_t_s = t_s;
        self.record(t_s, cue);
        cue
    }

    /// The rotation still to come that the last [`steer_predicted`] call
    /// predicted, rad (the same if that call gave Straight: the model
    /// already assumes Straight from then on).
    ///
    /// [`steer_predicted`]: CueGenerator::steer_predicted
    pub fn last_pending_rotation(&self) -> f64 {
        self.last_pending_rad
    }

    /// Counter-clockwise rotation still to come from cues already given, rad,
    /// if the cue from now on is Straight.
    ///
    /// The user is modelled as turning at the cued rate (±`user_turn_rate`
    /// for Turn left/right, 0 otherwise) `reaction_s` after each cue, the
    /// rate changing at most `user_turn_accel` per second. The model is run
    /// from the cue history (at most [`PREDICTION_HISTORY_S`] back) through
    /// now until the turn has stopped; the rotation after now is returned.
    pub fn pending_rotation(&self, t_s: f64) -> f64 {
        let c = &self.config;
        let end = t_s
            + c.reaction_s
            + c.user_turn_rate_rps / c.user_turn_accel_rps2
            + 1.0 / PREDICTION_HZ;
        // From now on the cue is assumed Straight.
        self.rotation_between(t_s, end, t_s, Cue::Straight, f64::INFINITY)
    }

    /// The body's rotation between `from_s` and `to_s` by the user model
    /// (the cues given, the reaction time, the turn rate and its ramps),
    /// rad counter-clockwise: what the user has turned, as far as the cues
    /// tell.
    pub fn model_rotation(&self, from_s: f64, to_s: f64) -> f64 {
        // The cues given, and no other (the cue "given at infinity").
        self.rotation_between(from_s, to_s, f64::INFINITY, Cue::StopScan, 0.0)
    }

    /// The user model's counter-clockwise rotation between `from_s` and
    /// `to_s`, rad, if `cue` is given at `t_s` and held for `hold_s`
    /// ([`CueGenerator::commanded`]): run from the cue history (at most
    /// [`PREDICTION_HISTORY_S`] before `from_s`, at rest then), the turn
    /// rate changing at most `user_turn_accel` per second.
    fn rotation_between(&self, from_s: f64, to_s: f64, t_s: f64, cue: Cue, hold_s: f64) -> f64 {
        let Some(mut tau) = self.model_start(from_s) else {
            return 0.0;
        };
        let dt = 1.0 / PREDICTION_HZ;
        let max_dw = self.config.user_turn_accel_rps2 * dt;
        let (mut w, mut rotation) = (0.0, 0.0);
        while tau < to_s {
            let (_, rate) = self.commanded(tau, t_s, cue, hold_s, 0.0);
            w += (rate - w).clamp(-max_dw, max_dw);
            if tau >= from_s {
                rotation += w * dt;
            }
            tau += dt;
        }
        rotation
    }

    /// Where the user model starts for a prediction at `t_s`: the first cue
    /// remembered, at most [`PREDICTION_HISTORY_S`] back (the user at rest
    /// then); `None` before any cue.
    fn model_start(&self, t_s: f64) -> Option<f64> {
        let &(first_t, _) = self.history[..self.history_len].first()?;
        Some(first_t.max(t_s - PREDICTION_HISTORY_S))
    }

    /// The user model's speed at `t_s`, m/s, from every cue remembered (at
    /// rest before the first cue ever, and at the speed it left the model
    /// at once it is forgotten): a turn keeps a walking user's arc speed for
    /// as long as it lasts, so a prediction that starts
    /// [`PREDICTION_HISTORY_S`] back must not start at rest. (It did: two
    /// seconds into a long left turn begun at walking pace the model
    /// turned the user on the spot, the walker walked the arc on at 0.3
    /// m/s, and the motion check passed the arc into the course's chair.)
    /// Exact for the model's ramps: within a cue's interval the speed runs
    /// at its acceleration or deceleration toward the cue's target.
    pub fn model_speed_at(&self, t_s: f64) -> f64 {
        let c = &self.config;
        let history = &self.history[..self.history_len];
        let mut v = self.history_base_mps;
        for (k, &(given, cue)) in history.iter().enumerate() {
            let from = given + c.reaction_s;
            if from >= t_s {
                break;
            }
            let to = history
                .get(k + 1)
                .map_or(t_s, |&(next, _)| (next + c.reaction_s).min(t_s));
            let dt = (to - from).max(0.0);
            let target = match cue {
                Cue::Straight => c.user_walk_speed_mps,
                Cue::TurnLeft | Cue::TurnRight => c.user_turn_speed_mps.min(v),
                Cue::StopScan | Cue::Arrived => 0.0,
            };
            v = if target > v {
                (v + c.user_accel_mps2 * dt).min(target)
            } else {
                (v - c.user_decel_mps2 * dt).max(target)
            };
        }
        v
    }

    /// The speed (m/s) and counter-clockwise turn rate (rad/s) the user
    /// model acts on at `tau` if `cue` is given at `t_s` and held for
    /// `hold_s`, then Stop & Scan: the cues remembered before the reaction
    /// time has passed since `t_s`; `v` is the model's speed then (a turn
    /// never speeds the user up).
    fn commanded(&self, tau: f64, t_s: f64, cue: Cue, hold_s: f64, v: f64) -> (f64, f64) {
        let c = &self.config;
        let acted = tau - c.reaction_s;
        let given = if acted >= t_s + hold_s {
            Cue::StopScan
        } else if acted >= t_s {
            cue
        } else {
            match self.acting_on(tau) {
                Some((given, _)) => given,
                None => Cue::StopScan,
            }
        };
        match given {
            Cue::Straight => (c.user_walk_speed_mps, 0.0),
            Cue::TurnLeft => (c.user_turn_speed_mps.min(v), c.user_turn_rate_rps),
            Cue::TurnRight => (c.user_turn_speed_mps.min(v), -c.user_turn_rate_rps),
            Cue::StopScan | Cue::Arrived => (0.0, 0.0),
        }
    }

    /// The cue the user is acting on at `t_s` by the model of the user (the
    /// last cue given at least `reaction_s` before), with the time they
    /// started acting on it; `None` before the first cue takes effect.
    pub fn acting_on(&self, t_s: f64) -> Option<(Cue, f64)> {
        let acted = t_s - self.config.reaction_s;
        let history = &self.history[..self.history_len];
        let k = history.partition_point(|&(t, _)| t <= acted);
        let (t, cue) = history.get(k.checked_sub(1)?)?;
        Some((*cue, t + self.config.reaction_s))
    }

    /// The way the user's body will move if `cue` is given at `t_s`, held
    /// for `hold_s` and followed by Stop & Scan: the model of the user
    /// ([`CueConfig`]'s reaction time, speeds, turn rate and their ramps),
    /// run from the cues already given (from [`PREDICTION_HISTORY_S`]
    /// back, at the model's speed then, not turning) until the body stands
    /// still. `visit` gets each position on the
    /// way every [`MOTION_STEP_S`], in the body's frame at `t_s` (x
    /// forward, y to the left, metres), with its heading (rad,
    /// counter-clockwise); the first `false` it returns ends the run, and
    /// is returned.
    ///
    /// Stop & Scan after one frame is the worst case the next frame can
    /// still change: a cue whose run ends clear leaves the next frame a
    /// way to stop in time.
    pub fn predict_motion(
        &self,
        t_s: f64,
        cue: Cue,
        hold_s: f64,
        mut visit: impl FnMut(Vector2<f64>, f64) -> bool,
    ) -> bool {
        let c = &self.config;
        let dt = MOTION_STEP_S;
        let mut tau = self.model_start(t_s).map_or(t_s, |t| t.min(t_s));
        let (mut v, mut w) = (self.model_speed_at(tau), 0.0);
        let (mut at, mut heading) = (Vector2::zeros(), 0.0);
        let end = t_s + c.reaction_s + hold_s;
        // At most this long after the last command (slowing from any speed
        // and turn rate takes less).
        let settle = c.user_walk_speed_mps / c.user_decel_mps2
            + c.user_turn_rate_rps / c.user_turn_accel_rps2
            + dt;
        while tau < end + settle {
            let (cv, cw) = self.commanded(tau, t_s, cue, hold_s, v);
            let dv = cv - v;
            let max_dv = if dv > 0.0 {
                c.user_accel_mps2
            } else {
                c.user_decel_mps2
            } * dt;
            v += dv.clamp(-max_dv, max_dv);
            let max_dw = c.user_turn_accel_rps2 * dt;
            w += (cw - w).clamp(-max_dw, max_dw);
            tau += dt;
            if tau > t_s {
                heading += w * dt;
                at += Vector2::new(heading.cos(), heading.sin()) * (v * dt);
                if !visit(at, heading) {
                    return false;
                }
            }
            if tau >= end && v <= 0.0 && w == 0.0 {
                break;
            }
        }
        true
    }

    /// How long after `t_s` the user model stands still if Stop & Scan is
    /// given at `t_s`, s: at least the reaction time (a cue given just
    /// before may still start a move), then braking from whatever the cues
    /// already given have the user doing.
    pub fn time_to_rest(&self, t_s: f64) -> f64 {
        let mut steps = 0usize;
        self.predict_motion(t_s, Cue::StopScan, 0.0, |_, _| {
            steps += 1;
            true
        });
        steps as f64 * MOTION_STEP_S
    }

    /// Notes a cue given at `t_s` (only changes are kept; a cue given
    /// again at the same instant replaces the one before it, which the
    /// user never felt).
    fn record(&mut self, t_s: f64, cue: Cue) {
        if self.history_len > 0 && self.history[self.history_len - 1].0 == t_s {
            self.history_len -= 1;
        }
        if self.history_len > 0 && self.history[self.history_len - 1].1 == cue {
            return;
        }
        if self.history_len == HISTORY {
            // The speed the dropped cue leaves the model at, where the next
            // one takes effect.
            self.history_base_mps = self.model_speed_at(self.history[1].0 + self.config.reaction_s);
            self.history.copy_within(1.., 0);
            self.history_len -= 1;
        }
        self.history[self.history_len] = (t_s, cue);
        self.history_len += 1;
    }

    /// `turn` (Turn left or right) at `t_s` in place of a Straight the
    /// hysteresis gave inside its band, when walking straight on is not
    /// safe (the navigator's motion check refused it) and turning toward
    /// the waypoint is: the turn then goes on, as any turn does, until the
    /// user faces the waypoint within θ1.
    pub fn turn_instead(&mut self, t_s: f64, turn: Cue) -> Cue {
        debug_assert!(matches!(turn, Cue::TurnLeft | Cue::TurnRight));
        self.give(t_s, turn)
    }

    /// `turn` (Turn left or right) at `t_s` in place of a Straight the
    /// hysteresis gave inside its band, away from the waypoint's side or
    /// with the waypoint within θ1: walking straight on would bring the
    /// body nearer the obstacle beside it than the navigator's motion check
    /// allows, and standing still would not change that (the same Straight
    /// refused frame after frame, a stop on every one). Unlike
    /// [`turn_instead`](CueGenerator::turn_instead) the turn is not held by
    /// the hysteresis: the next [`steer_predicted`] goes on from Straight,
    /// so the veer lasts only while the navigator gives it again, frame by
    /// frame, until a Straight (with the rotation still to come) is safe.
    ///
    /// [`steer_predicted`]: CueGenerator::steer_predicted
    pub fn veer(&mut self, t_s: f64, turn: Cue) -> Cue {
        debug_assert!(matches!(turn, Cue::TurnLeft | Cue::TurnRight));
        // The user model acts on the turn; the hysteresis stays at
        // Straight (a turn away held by the band would go on to θ2).
        self.current = Cue::Straight;
        self.record(t_s, turn);
        turn
    }

    /// Makes `cue`, given at `t_s`, the current cue.
    fn give(&mut self, t_s: f64, cue: Cue) -> Cue {
        self.current = cue;
        self.record(t_s, cue);
        cue
    }

    /// Stop & Scan at `t_s`.
    pub fn stop(&mut self, t_s: f64) -> Cue {
        self.give(t_s, Cue::StopScan)
    }

    /// Arrived at `t_s`.
    pub fn arrive(&mut self, t_s: f64) -> Cue {
        self.give(t_s, Cue::Arrived)
    }
}

/// The rotation still needed (rad, clockwise positive) once the turn still
/// to come, `pending_rad`, has run, for `theta_rad` needed now: 0 when that
/// turn carries the user past the target, which then lies straight ahead,
/// not on the other side (the overshoot is the next cue's to correct, from
/// where the turn really ends).
pub fn rotation_after(theta_rad: f64, pending_rad: f64) -> f64 {
    let predicted = theta_rad + pending_rad;
    if predicted.signum() != theta_rad.signum() {
        0.0
    } else {
        predicted
    }
}

/// The rotation needed to face `target` from `position` with heading
/// `heading_rad` (counter-clockwise from +x), positive to the right, in
/// (-pi, pi].
pub fn rotation_to(
    position: nalgebra::Vector2<f64>,
    heading_rad: f64,
    target: nalgebra::Vector2<f64>,
) -> f64 {
    let d = target - position;
    let bearing = d.y.atan2(d.x);
    // Counter-clockwise difference, negated: clockwise is positive.
    -crate::angle::wrap_angle(bearing - heading_rad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn deg(d: f64) -> f64 {
        d.to_radians()
    }

    #[test]
    fn the_paper_hysteresis_loop() {
        let mut g = CueGenerator::new(CueConfig::default());
        // From Stop & Scan, 10 degrees right: turn toward it.
        assert_eq!(g.steer(deg(10.0)), Cue::TurnRight);
        // Still 10 degrees: keep turning.
        assert_eq!(g.steer(deg(10.0)), Cue::TurnRight);
        assert_eq!(g.steer(deg(5.1)), Cue::TurnRight);
        // Within 5 degrees: straight.
        assert_eq!(g.steer(deg(5.0)), Cue::Straight);
        // Drifting to 14 degrees: still straight (hysteresis).
        assert_eq!(g.steer(deg(14.9)), Cue::Straight);
        assert_eq!(g.steer(deg(-14.9)), Cue::Straight);
        // 15 degrees or more: turn.
        assert_eq!(g.steer(deg(15.0)), Cue::TurnRight);
        assert_eq!(g.steer(deg(-15.0)), Cue::TurnLeft);
        assert_eq!(g.steer(deg(-10.0)), Cue::TurnLeft);
        assert_eq!(g.steer(deg(-170.0)), Cue::TurnLeft);
        assert_eq!(g.steer(deg(179.0)), Cue::TurnRight);
        assert_eq!(g.stop(0.0), Cue::StopScan);
        assert_eq!(g.steer(deg(-7.0)), Cue::TurnLeft);
    }

    #[test]
    fn a_turn_ends_early_enough_for_the_user_to_stop() {
        let mut g = CueGenerator::new(CueConfig::default());
        assert_eq!(g.steer_predicted(deg(-40.0), 0.0), Cue::TurnLeft);
        // 0.5 s later the user has turned for 0.2 s (12 degrees) and will
        // turn 18 more before acting on a Straight given now, then 5 while
        // slowing: from -27 that is -4, inside the band, but a frame more
        // of turning (2 degrees at 30 Hz) ends nearer the waypoint.
        assert_eq!(g.steer_predicted(deg(-27.0), 0.5), Cue::TurnLeft);
        assert_eq!(
            g.steer_predicted(deg(-25.0), 0.5 + 1.0 / 30.0),
            Cue::TurnLeft
        );
        // Predicted 0 now: Straight.
        assert_eq!(
            g.steer_predicted(deg(-23.0), 0.5 + 2.0 / 30.0),
            Cue::Straight
        );
        // The turn runs out: still Straight at -16 degrees, since 0.2 s of
        // turning (12 degrees) is still to come.
        assert_eq!(g.steer_predicted(deg(-16.0), 0.6), Cue::Straight);
        // Long after, the angle is taken as it is.
        assert_eq!(g.steer_predicted(deg(-12.0), 2.0), Cue::Straight);
        assert_eq!(g.steer_predicted(deg(-16.0), 2.1), Cue::TurnLeft);
        // Pending at 2.4 s of the turn given at 2.1 s: the user starts at
        // 2.4 s, ramps to 60 deg/s in 1/6 s (5 degrees), turns on to 2.7 s
        // (8 degrees), then stops (5 degrees).
        let expected = deg(5.0) + deg(60.0) * (0.3 - 1.0 / 6.0) + deg(5.0);
        assert!(
            (g.pending_rotation(2.4) - expected).abs() < deg(0.5),
            "{}",
            g.pending_rotation(2.4).to_degrees()
        );
    }

    /// Runs a user who acts on each cue `reaction_s` later, turning at the
    /// configured rate with the configured ramps, from `start_deg` to the
    /// right of the waypoint, at 30 Hz for `secs`; the final angle, degrees.
    fn turn_in_place(start_deg: f64, secs: f64) -> f64 {
        let c = CueConfig::default();
        let mut g = CueGenerator::new(c);
        let dt = 1.0 / 300.0;
        let (mut theta, mut w) = (deg(start_deg), 0.0);
        let mut given: Vec<(f64, Cue)> = Vec::new();
        let steps = (secs / dt) as usize;
        for k in 0..steps {
            let t = k as f64 * dt;
            if k % 10 == 0 {
                given.push((t, g.steer_predicted(theta, t)));
            }
            let acting = given
                .iter()
                .rev()
                .find(|(tc, _)| *tc <= t - c.reaction_s)
                .map(|g| g.1);
            let target = match acting {
                Some(Cue::TurnRight) => c.user_turn_rate_rps,
                Some(Cue::TurnLeft) => -c.user_turn_rate_rps,
                _ => 0.0,
            };
            let max_dw = c.user_turn_accel_rps2 * dt;
            w += (target - w).clamp(-max_dw, max_dw);
            theta -= w * dt;
        }
        theta.to_degrees()
    }

    #[test]
    fn a_turn_ends_facing_the_waypoint_not_at_the_edge_of_the_band() {
        for start in [20.0, 33.0, 47.0, 90.0, 151.0, -25.0, -64.0, -118.0] {
            let end = turn_in_place(start, 5.0);
            assert!(end.abs() < 1.5, "from {start} degrees: {end:.2} left");
        }
    }

    #[test]
    fn a_turn_goes_on_while_the_body_faces_an_obstacle() {
        // As in the test above: at -23 degrees the turn still to come ends
        // facing the waypoint, so the turn would end now.
        let turn_to_there = |facing_blocked: bool| {
            let mut g = CueGenerator::new(CueConfig::default());
            g.steer_predicted(deg(-40.0), 0.0);
            g.steer_predicted(deg(-27.0), 0.5);
            g.steer_predicted(deg(-25.0), 0.5 + 1.0 / 30.0);
            g.steer_predicted_facing(deg(-23.0), 0.5 + 2.0 / 30.0, |_, _| facing_blocked)
        };
        assert_eq!(turn_to_there(false), Cue::Straight);
        // But the body faces an obstacle now: a quicker user would walk
        // into it, so the turn goes on.
        assert_eq!(turn_to_there(true), Cue::TurnLeft);
        // Not turning (the waypoint is ahead): Straight is the cue, and the
        // proximity alert stops the user (that is the navigator's part).
        let mut g = CueGenerator::new(CueConfig::default());
        g.stop(0.0);
        assert_eq!(
            g.steer_predicted_facing(deg(2.0), 1.0, |_, _| true),
            Cue::Straight
        );
    }

    #[test]
    fn the_user_model_walks_on_for_the_reaction_time_then_brakes() {
        let mut g = CueGenerator::new(CueConfig::default());
        // Straight since 0 s: walking at 1 m/s by 1 s.
        for f in 0..=60 {
            assert_eq!(g.steer_predicted(0.0, f as f64 / 30.0), Cue::Straight);
        }
        let mut end = Vector2::zeros();
        assert!(g.predict_motion(2.0, Cue::StopScan, 0.0, |p, heading| {
            assert_eq!(heading, 0.0);
            end = p;
            true
        }));
        // 0.3 m on before the Stop is acted on, then 0.25 m of braking at
        // 2 m/s^2.
        assert!((end.x - 0.55).abs() < 0.02, "{end}");
        assert_eq!(end.y, 0.0);
        // Held another 0.5 s: 0.5 m further.
        g.predict_motion(2.0, Cue::Straight, 0.5, |p, _| {
            end = p;
            true
        });
        assert!((end.x - 1.05).abs() < 0.02, "{end}");
        // `visit` saying no ends the run (1 cm a step at 1 m/s).
        let mut steps = 0;
        assert!(!g.predict_motion(2.0, Cue::StopScan, 0.0, |p, _| {
            steps += 1;
            p.x < 0.1
        }));
        assert!((10..=12).contains(&steps), "{steps}");
        // Stopped from walking speed: at rest 0.3 + 0.5 s later.
        assert!(
            (g.time_to_rest(2.0) - 0.8).abs() < 0.03,
            "{}",
            g.time_to_rest(2.0)
        );
        // Already at rest: the reaction time (a cue just given may still
        // start a move).
        g.stop(2.0);
        assert!(
            (g.time_to_rest(5.0) - 0.3).abs() < 0.02,
            "{}",
            g.time_to_rest(5.0)
        );
    }

    #[test]
    fn a_turn_from_rest_is_on_the_spot_and_one_while_walking_an_arc() {
        let mut g = CueGenerator::new(CueConfig::default());
        g.stop(0.0);
        let (mut end, mut heading) = (Vector2::zeros(), 0.0);
        g.predict_motion(1.0, Cue::TurnLeft, 1.0, |p, h| {
            (end, heading) = (p, h);
            true
        });
        // A second of turning at 60 deg/s (the ramps up and down cancel):
        // 60 degrees, standing where the user stood.
        assert!((heading.to_degrees() - 60.0).abs() < 1.0, "{heading}");
        assert!(end.norm() < 1e-12, "{end}");
        // Walking, a turn slows the user to an arc to its side, and
        // turning right mirrors it.
        let mut g = CueGenerator::new(CueConfig::default());
        assert_eq!(g.steer_predicted(0.0, 0.0), Cue::Straight);
        for (cue, side) in [(Cue::TurnLeft, 1.0), (Cue::TurnRight, -1.0)] {
            g.predict_motion(3.0, cue, 1.0, |p, h| {
                (end, heading) = (p, h);
                true
            });
            assert!(
                (heading.to_degrees() - side * 60.0).abs() < 1.0,
                "{heading}"
            );
            // Walked on for the reaction time (0.3 m), then slowed
            // through the turn.
            assert!(end.x > 0.4 && side * end.y > 0.05, "{end}");
        }
    }

    #[test]
    fn a_turn_begun_walking_is_still_an_arc_long_after_the_models_window() {
        // Straight from 0 s, a left turn from 2 s; at 6 s the turn has
        // lasted longer than the model's history window, which starts in
        // it. Held for 0.5 s more, then Stop & Scan: the body walks the
        // arc on at the turn's speed (0.3 m/s, for 0.8 s and the braking),
        // not on the spot.
        let mut g = CueGenerator::new(CueConfig::default());
        assert_eq!(g.steer_predicted(0.0, 0.0), Cue::Straight);
        g.turn_instead(2.0, Cue::TurnLeft);
        assert!(6.0 - PREDICTION_HISTORY_S > 2.0 + g.config().reaction_s);
        let mut end = Vector2::zeros();
        g.predict_motion(6.0, Cue::TurnLeft, 0.5, |p, _| {
            end = p;
            true
        });
        assert!(end.norm() > 0.2, "{end}");
        // Standing (Stop & Scan for 2 s), then turning for as long: on the
        // spot.
        g.stop(7.0);
        g.turn_instead(9.0, Cue::TurnLeft);
        g.predict_motion(13.0, Cue::TurnLeft, 0.5, |p, _| {
            end = p;
            true
        });
        assert!(end.norm() < 1e-12, "{end}");
    }

    #[test]
    fn a_veer_ends_on_the_next_straight_where_a_turn_instead_goes_on() {
        // Straight, then a left turn in its place for one frame; the
        // waypoint is 8 degrees to the right, inside the band. A turn
        // instead is a turn toward the waypoint for the hysteresis, which
        // holds it inside the band: a left turn away would go on to θ2. A
        // veer is not: the band goes on from Straight.
        let after = |veer: bool| {
            let mut g = CueGenerator::new(CueConfig::default());
            assert_eq!(g.steer_predicted(deg(1.0), 0.0), Cue::Straight);
            let given = if veer {
                g.veer(1.0 / 30.0, Cue::TurnLeft)
            } else {
                g.turn_instead(1.0 / 30.0, Cue::TurnLeft)
            };
            assert_eq!(given, Cue::TurnLeft);
            g.steer_predicted(deg(8.0), 2.0 / 30.0)
        };
        assert_eq!(after(true), Cue::Straight);
        assert_eq!(after(false), Cue::TurnLeft);
        // Any cue given after a veer ends it: from Stop & Scan the band
        // turns toward the waypoint, as from any stop.
        let mut g = CueGenerator::new(CueConfig::default());
        assert_eq!(g.veer(0.0, Cue::TurnLeft), Cue::TurnLeft);
        assert_eq!(g.current(), Cue::Straight);
        assert_eq!(g.acting_on(0.5), Some((Cue::TurnLeft, 0.3)));
        g.stop(1.0 / 30.0);
        assert_eq!(g.steer_predicted(deg(8.0), 2.0), Cue::TurnRight);
    }

    #[test]
    fn a_turn_about_to_end_is_asked_about_with_its_own_way_and_the_rotation_to_come() {
        let mut g = CueGenerator::new(CueConfig::default());
        g.steer_predicted(deg(-40.0), 0.0);
        g.steer_predicted(deg(-27.0), 0.5);
        g.steer_predicted(deg(-25.0), 0.5 + 1.0 / 30.0);
        let mut asked = None;
        let cue = g.steer_predicted_facing(deg(-23.0), 0.5 + 2.0 / 30.0, |turn, pending| {
            asked = Some((turn, pending));
            false
        });
        assert_eq!(cue, Cue::Straight);
        let (turn, pending) = asked.expect("asked as the turn would end");
        assert_eq!(turn, Cue::TurnLeft);
        assert!(pending > deg(10.0), "{pending}");
        assert_eq!(pending, g.last_pending_rotation());
    }

    #[test]
    fn the_models_speed_ramps_a_reaction_time_after_each_cue() {
        let mut g = CueGenerator::new(CueConfig::default());
        g.steer_predicted(0.0, 0.0);
        assert_eq!(g.model_speed_at(0.3), 0.0);
        assert!((g.model_speed_at(0.8) - 0.5).abs() < 1e-12);
        assert!((g.model_speed_at(2.0) - 1.0).abs() < 1e-12);
        // Stop & Scan at 2 s: full speed until 2.3 s, then 2 m/s^2 down.
        g.stop(2.0);
        assert!((g.model_speed_at(2.3) - 1.0).abs() < 1e-12);
        assert!((g.model_speed_at(2.55) - 0.5).abs() < 1e-12);
        assert_eq!(g.model_speed_at(3.0), 0.0);
        // Cues beyond the history's length: the forgotten ones' speed
        // stays (a turn begun walking, then flips every frame).
        let mut g = CueGenerator::new(CueConfig::default());
        g.steer_predicted(0.0, 0.0);
        for k in 0..2 * HISTORY {
            let turn = if k % 2 == 0 {
                Cue::TurnLeft
            } else {
                Cue::TurnRight
            };
            g.turn_instead(2.0 + k as f64 / 30.0, turn);
        }
        let t = 2.0 + (2 * HISTORY) as f64 / 30.0;
        let arc = g.config().user_turn_speed_mps;
        assert!((g.model_speed_at(t) - arc).abs() < 1e-12);
    }

    #[test]
    fn a_cue_replaced_at_the_same_instant_was_never_given() {
        let mut g = CueGenerator::new(CueConfig::default());
        g.stop(0.0);
        assert_eq!(g.steer_predicted(deg(-40.0), 1.0), Cue::TurnLeft);
        g.stop(1.0);
        assert_eq!(g.acting_on(1.5), Some((Cue::StopScan, 0.3)));
        assert_eq!(g.pending_rotation(1.0), 0.0);
    }

    #[test]
    fn the_cue_acted_on_lags_by_the_reaction_time() {
        let mut g = CueGenerator::new(CueConfig::default());
        assert_eq!(g.acting_on(5.0), None);
        g.stop(1.0);
        g.steer_predicted(deg(-40.0), 2.0);
        assert_eq!(g.acting_on(1.2), None);
        assert_eq!(g.acting_on(1.3), Some((Cue::StopScan, 1.3)));
        assert_eq!(g.acting_on(2.2), Some((Cue::StopScan, 1.3)));
        assert_eq!(g.acting_on(2.31), Some((Cue::TurnLeft, 2.3)));
    }

    #[test]
    fn the_model_rotation_turns_a_reaction_time_late_ramps_and_slows_to_a_stop() {
        let mut g = CueGenerator::new(CueConfig::default());
        g.stop(0.0);
        assert_eq!(g.steer_predicted(deg(-90.0), 1.0), Cue::TurnLeft);
        // Nothing before the reaction time has passed.
        assert!(g.model_rotation(0.5, 1.3).abs() < 1e-9);
        // Then 60 deg/s once the ramp (1/6 s) is done, counter-clockwise.
        let steady = g.model_rotation(1.6, 1.7).to_degrees();
        assert!((steady - 6.0).abs() < 0.05, "{steady}");
        let ramp = g.model_rotation(1.3, 1.4).to_degrees();
        assert!(ramp > 0.5 && ramp < 6.0, "{ramp}");
        // Stop at 2 s: acted on at 2.3 s, the turn slows over 1/6 s,
        // turning 60^2 / (2 * 360) = 5 degrees more, then stands.
        g.stop(2.0);
        let tail = g.model_rotation(2.3, 3.0).to_degrees();
        assert!((tail - 5.0).abs() < 0.2, "{tail}");
        assert!(g.model_rotation(2.5, 3.0).abs() < 1e-9);
    }

    #[test]
    fn rotation_is_positive_to_the_right() {
        let p = Vector2::new(0.0, 0.0);
        // Facing +y (north), target east: turn right 90 degrees.
        let t = rotation_to(p, std::f64::consts::FRAC_PI_2, Vector2::new(1.0, 0.0));
        assert!((t - deg(90.0)).abs() < 1e-12);
        let t = rotation_to(p, 0.0, Vector2::new(1.0, 1.0));
        assert!((t + deg(45.0)).abs() < 1e-12);
    }
}
