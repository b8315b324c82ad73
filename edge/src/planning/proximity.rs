//! The proximity alert's geometry (the paper's Section 3.5: Stop & Scan
//! when an obstacle is close ahead), shared by the cue (is walking on safe
//! now?) and the waypoint choice (can the user walk to this waypoint
//! without the alert stopping them on the way?).
//!
//! "Ahead" is a rectangle in front of the body's centre: `reach` =
//! `body_radius_m + proximity_m` long and `ALERT_HALF_WIDTH` of the body
//! radius to each side (what the body would meet head-on, not walls it walks
//! beside). It is sampled every half cell against the global map's known
//! obstacles (not the inflation: the alert is about what is there).
//!
//! Frame: the building frame, metres; directions need not be unit vectors.

use nalgebra::Vector2;

use crate::mapping::chamfer::ChamferMap;
use crate::mapping::global_map::GlobalMap;

/// Half-width of the alert's rectangle, as a fraction of the body radius: an
/// obstacle this far to the side of the walking line is met by the body's
/// front, not grazed by its side.
pub const ALERT_HALF_WIDTH: f64 = 0.8;

/// The alert's size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProximityAlert {
    /// The user's body radius, m.
    pub body_radius_m: f64,
    /// How far beyond the body's front an obstacle stops the user, m.
    pub proximity_m: f64,
}

impl ProximityAlert {
    /// From the body's centre to the far end of the rectangle, m.
    pub fn reach_m(&self) -> f64 {
        self.body_radius_m + self.proximity_m
    }

    /// Whether a known obstacle lies in the alert's rectangle for a user at
    /// `position` walking along `forward`.
    pub fn obstacle_ahead(
        &self,
        gtm: &GlobalMap,
        position: Vector2<f64>,
        forward: Vector2<f64>,
    ) -> bool {
        self.obstacle_within(gtm, None, position, forward, self.reach_m())
    }

    /// Whether a user at `from` can walk straight toward `to` until
    /// `stop_short_m` before it without the alert firing on the way: no
    /// known obstacle in the union of the rectangles along that walk, which
    /// is one rectangle from `from`, the walk's length plus the reach long.
    ///
    /// `chamfer` (the map's distances to obstacles) only makes this faster:
    /// where the walking line is far enough from every obstacle, the cross
    /// section is not sampled, and the answer is the same (tested).
    pub fn approach_is_clear(
        &self,
        gtm: &GlobalMap,
        chamfer: &ChamferMap,
        from: Vector2<f64>,
        to: Vector2<f64>,
        stop_short_m: f64,
    ) -> bool {
        let d = to - from;
        let walk = (d.norm() - stop_short_m).max(0.0);
        !self.obstacle_within(gtm, Some(chamfer), from, d, walk + self.reach_m())
    }

    /// Whether a known obstacle lies in the rectangle `length_m` long ahead
    /// of `position`. With `chamfer`, a cross-section whose centre's cell is
    /// at least the half-width plus two cells from every obstacle is
    /// skipped: a sample up to the half-width from the centre lies in a
    /// cell whose centre is at most the half-width plus a cell's diagonal
    /// from the centre's cell's, and the 3-4 chamfer is within 6 % of that
    /// Euclidean distance.
    fn obstacle_within(
        &self,
        gtm: &GlobalMap,
        chamfer: Option<&ChamferMap>,
        position: Vector2<f64>,
        forward: Vector2<f64>,
        length_m: f64,
    ) -> bool {
        let n = forward.norm();
        if n < 1e-6 {
            return false;
        }
        let f = forward / n;
        let left = Vector2::new(-f.y, f.x);
        let step = 0.5 * gtm.cell_m();
        let steps_f = (length_m / step).ceil() as i64;
        let half_width = ALERT_HALF_WIDTH * self.body_radius_m;
        let steps_l = (half_width / step).floor() as i64;
        let clear_beyond = half_width + 2.0 * gtm.cell_m();
        for a in 1..=steps_f {
            let centre = position + f * (a as f64 * step);
            if let (Some(ch), Some((i, j))) = (chamfer, gtm.cell_of(centre))
                && ch.metres(i, j, gtm.cell_m()) >= clear_beyond
            {
                continue;
            }
            for b in -steps_l..=steps_l {
                let p = position + f * (a as f64 * step) + left * (b as f64 * step);
                if let Some((i, j)) = gtm.cell_of(p)
                    && gtm.is_obstacle(i, j)
                {
                    return true;
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wayfinder_api::FusionRule;

    /// A 4 m x 2 m map with known obstacle cells, the ones holding `at`,
    /// and its distance map.
    fn map_with_obstacles(at: &[Vector2<f64>]) -> (GlobalMap, ChamferMap) {
        let mut gtm = GlobalMap::new(4.0, 2.0, 0.05, FusionRule::default());
        gtm.begin_update();
        for &p in at {
            let (i, j) = gtm.cell_of(p).expect("inside");
            for _ in 0..10 {
                gtm.observe(i, j, gtm.rule().hit);
            }
        }
        let mut chamfer = ChamferMap::new(&gtm, 20);
        chamfer.update(&gtm);
        (gtm, chamfer)
    }

    const ALERT: ProximityAlert = ProximityAlert {
        body_radius_m: 0.25,
        proximity_m: 0.3,
    };

    #[test]
    fn the_alert_sees_what_the_body_would_meet_within_its_reach() {
        let (gtm, _) = map_with_obstacles(&[Vector2::new(1.52, 1.02)]);
        let east = Vector2::new(1.0, 0.0);
        // 0.5 m ahead: within the 0.55 m reach.
        assert!(ALERT.obstacle_ahead(&gtm, Vector2::new(1.0, 1.0), east));
        // 0.65 m ahead: beyond it.
        assert!(!ALERT.obstacle_ahead(&gtm, Vector2::new(0.85, 1.0), east));
        // 0.15 m to the side of the walking line: met head-on.
        assert!(ALERT.obstacle_ahead(&gtm, Vector2::new(1.0, 0.85), east));
        // 0.25 m to the side: grazed by the body's side, not ahead.
        assert!(!ALERT.obstacle_ahead(&gtm, Vector2::new(1.0, 0.75), east));
        // Behind the user, or walking away: nothing ahead.
        assert!(!ALERT.obstacle_ahead(&gtm, Vector2::new(1.0, 1.0), -east));
    }

    #[test]
    fn an_approach_is_clear_when_no_alert_would_stop_the_walk() {
        let (gtm, chamfer) = map_with_obstacles(&[Vector2::new(3.02, 1.02)]);
        let from = Vector2::new(0.5, 1.0);
        // Walking to 2.0 m and reselecting 0.4 m before it: the walk ends
        // at 1.6 m, 1.4 m short of the obstacle.
        assert!(ALERT.approach_is_clear(&gtm, &chamfer, from, Vector2::new(2.0, 1.0), 0.4));
        // To 2.8 m: the walk ends at 2.4 m, and the obstacle 0.6 m on is
        // just beyond reach; to 2.9 m it is within reach on the way.
        assert!(ALERT.approach_is_clear(&gtm, &chamfer, from, Vector2::new(2.8, 1.0), 0.4));
        assert!(!ALERT.approach_is_clear(&gtm, &chamfer, from, Vector2::new(2.9, 1.0), 0.4));
        // Passing 0.4 m beside it: clear.
        assert!(ALERT.approach_is_clear(&gtm, &chamfer, from, Vector2::new(3.5, 1.4), 0.4));
        // A waypoint within the stop-short distance: only the alert where
        // the user stands counts.
        let near = Vector2::new(2.6, 1.0);
        assert!(!ALERT.approach_is_clear(&gtm, &chamfer, near, Vector2::new(2.9, 1.0), 0.4));
        assert!(ALERT.approach_is_clear(&gtm, &chamfer, near, Vector2::new(2.3, 1.0), 0.4));
    }

    #[test]
    fn the_distance_map_only_skips_cross_sections_that_are_clear() {
        // Random posts and random walks: the approach with the distance
        // map's shortcut agrees with sampling every cross-section.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |scale: f64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * scale
        };
        let posts: Vec<_> = (0..12)
            .map(|_| Vector2::new(next(4.0), next(2.0)))
            .collect();
        let (gtm, chamfer) = map_with_obstacles(&posts);
        let (mut clear, mut blocked) = (0, 0);
        for _ in 0..3000 {
            let from = Vector2::new(next(4.0), next(2.0));
            let to = Vector2::new(next(4.0), next(2.0));
            let d = to - from;
            let length = (d.norm() - 0.4).max(0.0) + ALERT.reach_m();
            let fast = !ALERT.obstacle_within(&gtm, Some(&chamfer), from, d, length);
            let exact = !ALERT.obstacle_within(&gtm, None, from, d, length);
            assert_eq!(fast, exact, "{from:?} -> {to:?}");
            assert_eq!(fast, ALERT.approach_is_clear(&gtm, &chamfer, from, to, 0.4));
            if exact {
                clear += 1;
            } else {
                blocked += 1;
            }
        }
        assert!(
            clear > 300 && blocked > 300,
            "{clear} clear, {blocked} blocked"
        );
    }
}
