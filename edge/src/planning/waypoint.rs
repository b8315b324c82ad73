//! Waypoint selection, the paper's equations (4)-(5) and Fig. 7: instead of
//! following the D* Lite path cell by cell (which flickers as the map
//! changes), the user is steered to a waypoint W that is confirmed
//! traversable and kept away from obstacles.
//!
//! - D1: the furthest cell of the path directly visible (a straight line
//!   over traversable, unblocked cells) from the user;
//! - D2: the furthest path cell after D1 directly visible from D1;
//! - W = argmin over cells C within `search_radius_m` of D1 (traversable,
//!   unblocked, visible from the user) of
//!   `f(C) = w1 (d(C, D1) + d(C, D2)) + w2 CF(C)` (equation 5), with CF the
//!   chamfer distance in metres (capped) and `w2 < 0`, so that the clearance
//!   term pushes the waypoint away from obstacles. W is always a known
//!   traversable cell; when there is none, the map ahead is unknown. Of
//!   the candidates, the cheapest the user can walk toward without the
//!   proximity alert stopping them wins ([`ProximityAlert`]): in a narrow
//!   gap, a waypoint approached at an angle ends with the wall or chair
//!   beside the gap within the alert's reach, and no Straight comes. Of
//!   those, one whose straight approach keeps the body's centre
//!   `approach_margin_m` beyond the blocked band is preferred where there
//!   is one: a Straight is walked up to θ2 off its line, and the motion
//!   check refuses an approach along the band's edge a few degrees off.
//!
//! The waypoint is kept until one of the paper's triggers fires: the user
//! moved or turned more than a threshold since it was chosen, it is no
//! longer visible, or the user reached its vicinity; or until its approach
//! is no longer clear of the alert (the map grew an obstacle there).
//!
//! Visibility near the user: the glass-mounted camera, pitched down, does not
//! see the floor nearer than about 2 m ahead, so cells next to the user are
//! often unknown though walked over seconds ago. Unknown (never blocked)
//! cells within `blind_radius_m` of the user count as visible; known
//! obstacles, inflated, always block.
//!
//! Frame: the global map (cells, and metres in the building frame).

use nalgebra::Vector2;
use wayfinder_api::CellState;

use super::dstar_lite::CellWeights;
use super::proximity::ProximityAlert;
use super::weights::PlanningWeights;
use crate::angle::wrap_angle;
use crate::mapping::chamfer::ChamferMap;
use crate::mapping::global_map::GlobalMap;

/// A route that turns the user around must be this much shorter (its
/// length times this is less than the current route's).
pub const ROUTE_SWITCH_GAIN: f64 = 1.15;

/// Waypoint settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaypointConfig {
    /// Equation (5)'s w1 (per metre of detour).
    pub w1: f64,
    /// Equation (5)'s w2 (per metre of clearance; negative: more clearance
    /// is better).
    pub w2: f64,
    /// Search radius around D1, m.
    pub search_radius_m: f64,
    /// Path cells further than this along the path are not considered for
    /// D1/D2 (the map ends at the sensor's range anyway), m.
    pub lookahead_m: f64,
    /// Unknown cells this close to the user count as visible, m.
    pub blind_radius_m: f64,
    /// Re-select after moving this far, m (1.0: at 0.5 the re-aiming added
    /// short turn corrections, 52.5 vs 44.7 cue changes/min on the office
    /// Room 101C -> Kitchen trip).
    pub update_motion_m: f64,
    /// Re-select after turning this much, rad.
    pub update_rotation_rad: f64,
    /// Re-select within this distance of the waypoint, m.
    pub reached_m: f64,
    /// Of the candidates, prefer one whose straight approach keeps the
    /// body's centre this much beyond the blocked band's edge (or no nearer
    /// than the user stands now, if that is nearer), m: 0.07, what a
    /// Straight walked θ1 (5 degrees) off the line drifts to the side over
    /// the 0.8 m the motion check's user model takes to stop from walking
    /// speed. Without it the approach ran along the band's edge, and the
    /// motion check refused the Straight as soon as the user faced a few
    /// degrees toward the wall (course, Door 1 -> Door 2, seed 1: seven
    /// refusals in 1.2 m beside the corridor's wall, 14 cue changes).
    pub approach_margin_m: f64,
}

impl Default for WaypointConfig {
    fn default() -> Self {
        WaypointConfig {
            w1: 1.0,
            w2: -1.5,
            search_radius_m: 0.5,
            lookahead_m: 8.0,
            blind_radius_m: 2.0,
            update_motion_m: 1.0,
            update_rotation_rad: 30f64.to_radians(),
            reached_m: 0.4,
            approach_margin_m: 0.07,
        }
    }
}

/// A chosen waypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Its cell.
    pub cell: (usize, usize),
    /// Its centre, m.
    pub at: Vector2<f64>,
    /// D1 and D2, cells.
    pub d1: (usize, usize),
    /// D2.
    pub d2: (usize, usize),
}

/// Why the waypoint changed (or did not).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    /// The current waypoint stands.
    Kept,
    /// A new waypoint was chosen.
    New,
    /// No path cell is visible: the map ahead is unknown.
    NoneVisible,
}

/// The map layers the selector reads.
#[derive(Debug, Clone, Copy)]
pub struct MapView<'a> {
    /// The global map.
    pub gtm: &'a GlobalMap,
    /// Its chamfer distances.
    pub chamfer: &'a ChamferMap,
    /// The planner's weights (blocked cells).
    pub weights: &'a PlanningWeights,
    /// The proximity alert the user will walk under.
    pub alert: &'a ProximityAlert,
}

impl MapView<'_> {
    /// Whether a straight line from `a` to `b` crosses only cells the user
    /// may walk: unblocked and traversable, or unknown within the blind
    /// radius of `user`. Cells are visited as a supercover (every cell the
    /// segment touches), so no diagonal squeezes between two obstacles.
    pub fn visible(
        &self,
        a: (usize, usize),
        b: (usize, usize),
        user: Vector2<f64>,
        blind_radius_m: f64,
    ) -> bool {
        let cell_m = self.gtm.cell_m();
        let ok = |i: i64, j: i64| -> bool {
            if i < 0 || j < 0 {
                return false;
            }
            let (i, j) = (i as usize, j as usize);
            if i >= self.weights.width()
                || j >= self.weights.height()
                || self.weights.is_blocked(i, j)
            {
                return false;
            }
            match self.gtm.state(i, j) {
                CellState::Traversable => true,
                CellState::NonTraversable => false,
                CellState::Unknown => {
                    let c = Vector2::new((i as f64 + 0.5) * cell_m, (j as f64 + 0.5) * cell_m);
                    (c - user).norm() <= blind_radius_m
                }
            }
        };
        let (mut i, mut j) = (a.0 as i64, a.1 as i64);
        let (bi, bj) = (b.0 as i64, b.1 as i64);
        let (di, dj) = ((bi - i).abs(), -(bj - j).abs());
        let (si, sj) = (if bi > i { 1 } else { -1 }, if bj > j { 1 } else { -1 });
        let mut err = di + dj;
        loop {
            if !ok(i, j) {
                return false;
            }
            if i == bi && j == bj {
                return true;
            }
            let e2 = 2 * err;
            let step_i = e2 >= dj;
            let step_j = e2 <= di;
            if step_i && step_j {
                // A corner crossing: both side cells must be walkable too.
                if !ok(i + si, j) || !ok(i, j + sj) {
                    return false;
                }
            }
            if step_i {
                err += dj;
                i += si;
            }
            if step_j {
                err += di;
                j += sj;
            }
        }
    }

    /// Whether the body's centre, walking the straight line from `from` to
    /// `to` (both included), stays at least `need_m` from every obstacle
    /// (the interpolated distance of [`ChamferMap::clearance_at`], sampled
    /// every half cell; off the map counts as not clear).
    pub fn line_keeps_clearance(&self, from: Vector2<f64>, to: Vector2<f64>, need_m: f64) -> bool {
        let d = to - from;
        let steps = (d.norm() / (0.5 * self.gtm.cell_m())).ceil().max(1.0) as usize;
        (0..=steps).all(|k| {
            let p = from + d * (k as f64 / steps as f64);
            self.chamfer
                .clearance_at(self.gtm, p)
                .is_some_and(|c| c >= need_m)
        })
    }
}

/// The waypoint selector.
#[derive(Debug, Clone)]
pub struct WaypointSelector {
    config: WaypointConfig,
    current: Option<Waypoint>,
    chosen_at: (Vector2<f64>, f64),
    /// Candidate cells around D1 with their equation (5) cost and scan
    /// order (kept between calls: no allocation after warm-up).
    candidates: Vec<(f64, u32, (usize, usize))>,
}

impl WaypointSelector {
    /// A selector with no waypoint.
    pub fn new(config: WaypointConfig) -> WaypointSelector {
        WaypointSelector {
            config,
            current: None,
            chosen_at: (Vector2::zeros(), 0.0),
            candidates: Vec::new(),
        }
    }

    /// Settings.
    pub fn config(&self) -> &WaypointConfig {
        &self.config
    }

    /// The current waypoint.
    pub fn current(&self) -> Option<Waypoint> {
        self.current
    }

    /// Forgets the waypoint (new goal, relocalisation).
    pub fn clear(&mut self) {
        self.current = None;
    }

    /// Keeps or replaces the waypoint for a user at `position` facing
    /// `heading_rad`, given the current D* Lite path (user's cell first) and
    /// the planner's cost-to-goal of any cell (m; infinite if unknown).
    ///
    /// Route hysteresis: when only the motion or rotation trigger fired and
    /// the new waypoint would turn the user around (more than 90 degrees
    /// from the current one, which is still visible), the current one is
    /// kept unless the new route is [`ROUTE_SWITCH_GAIN`] shorter: small
    /// changes in the map (an unknown room that might connect) must not
    /// send the user back and forth.
    pub fn select(
        &mut self,
        map: &MapView,
        path: &[(usize, usize)],
        position: Vector2<f64>,
        heading_rad: f64,
        cost_to_goal_m: &dyn Fn((usize, usize)) -> f64,
    ) -> Selection {
        let Some(&here) = path.first() else {
            self.current = None;
            return Selection::NoneVisible;
        };
        let c = self.config;
        let mut keepable = None;
        if let Some(w) = self.current {
            let moved = (position - self.chosen_at.0).norm();
            let turned = wrap_angle(heading_rad - self.chosen_at.1).abs();
            let near = (position - w.at).norm() <= c.reached_m;
            let goal_reached = path.len() == 1;
            let visible = map.visible(here, w.cell, position, c.blind_radius_m);
            let approachable =
                map.alert
                    .approach_is_clear(map.gtm, map.chamfer, position, w.at, c.reached_m);
            if moved < c.update_motion_m
                && turned < c.update_rotation_rad
                && !near
                && !goal_reached
                && visible
                && approachable
            {
                return Selection::Kept;
            }
            if visible && approachable && !near && !goal_reached {
                keepable = Some(w);
            }
        }
        match self.choose(map, path, position) {
            Some(new)
                if keepable.is_some_and(|old| {
                    let (a, b) = (old.at - position, new.at - position);
                    let reverses = a.dot(&b) < 0.0;
                    let via = |w: Waypoint| (w.at - position).norm() + cost_to_goal_m(w.cell);
                    reverses && via(new) * ROUTE_SWITCH_GAIN > via(old)
                }) =>
            {
                // Keep the old waypoint (and its trigger origin) for now.
                Selection::Kept
            }
            Some(w) => {
                self.current = Some(w);
                self.chosen_at = (position, heading_rad);
                Selection::New
            }
            None => {
                self.current = None;
                Selection::NoneVisible
            }
        }
    }

    /// Equation (5)'s waypoint: of the cells around D1 (known floor,
    /// unblocked, visible from the user), the cheapest whose approach is
    /// clear of the proximity alert ([`ProximityAlert::approach_is_clear`],
    /// up to `reached_m` before it, where the next waypoint takes over)
    /// and keeps `approach_margin_m` beyond the blocked band
    /// ([`MapView::line_keeps_clearance`]) without lying within `reached_m`
    /// of the user (a line of no length keeps any margin the user's place
    /// has, and such a waypoint counts as reached at once: standing in a
    /// gap's mouth the user turned on the spot between it and the gap);
    /// if none keeps the margin, the
    /// cheapest whose approach is clear; if no approach is clear, the
    /// cheapest visible one (the alert then
    /// stops the user, as it must). A waypoint whose approach ends with the
    /// alert firing leads into a narrow gap at an angle the body cannot
    /// turn out of: facing the gap from its entrance would put the wall or
    /// the chair beside it within the alert's reach, and no Straight would
    /// ever come.
    fn choose(
        &mut self,
        map: &MapView,
        path: &[(usize, usize)],
        user: Vector2<f64>,
    ) -> Option<Waypoint> {
        let c = self.config;
        let cell_m = map.gtm.cell_m();
        let blind = c.blind_radius_m;
        let max_cells = (c.lookahead_m / cell_m) as usize;
        let here = path[0];
        let horizon = path.len().min(max_cells + 1);
        // D1: the furthest visible path cell (visibility need not be
        // monotone along the path, so every cell up to the horizon is tried).
        let k1 = (1..horizon)
            .rev()
            .find(|&k| map.visible(here, path[k], user, blind))?;
        let d1 = path[k1];
        let k2 = (k1..horizon)
            .rev()
            .find(|&k| map.visible(d1, path[k], user, blind))
            .unwrap_or(k1);
        let d2 = path[k2];
        let r = (c.search_radius_m / cell_m).round() as i64;
        let centre = |cell: (usize, usize)| map.gtm.centre(cell);
        let (p1, p2) = (centre(d1), centre(d2));
        self.candidates.clear();
        // The whole disc at once: the first choice allocates, no later one.
        let side = 2 * r as usize + 1;
        self.candidates.reserve(side * side);
        for dj in -r..=r {
            for di in -r..=r {
                if di * di + dj * dj > r * r {
                    continue;
                }
                let (i, j) = (d1.0 as i64 + di, d1.1 as i64 + dj);
                if i < 0 || j < 0 || i as usize >= map.gtm.width() || j as usize >= map.gtm.height()
                {
                    continue;
                }
                let cell = (i as usize, j as usize);
                // The waypoint itself is always known floor: a camera that
                // sees nothing must not lead the user into the blind zone.
                if map.weights.is_blocked(cell.0, cell.1)
                    || map.gtm.state(cell.0, cell.1) != CellState::Traversable
                {
                    continue;
                }
                let p = centre(cell);
                let cf = map.chamfer.metres(cell.0, cell.1, cell_m);
                let f = c.w1 * ((p - p1).norm() + (p - p2).norm()) + c.w2 * cf;
                let order = self.candidates.len() as u32;
                self.candidates.push((f, order, cell));
            }
        }
        // Cheapest first; ties: the first in scan order (deterministic).
        self.candidates
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut fallback = None;
        let mut clear = None;
        let mut chosen = None;
        let roomy = map.weights.blocked_within_m(cell_m) + c.approach_margin_m;
        let need = map
            .chamfer
            .clearance_at(map.gtm, user)
            .map_or(roomy, |here| here.min(roomy));
        for &(_, _, cell) in &self.candidates {
            if !map.visible(here, cell, user, blind) {
                continue;
            }
            fallback.get_or_insert(cell);
            if !map
                .alert
                .approach_is_clear(map.gtm, map.chamfer, user, centre(cell), c.reached_m)
            {
                continue;
            }
            clear.get_or_insert(cell);
            if (centre(cell) - user).norm() >= c.reached_m
                && map.line_keeps_clearance(user, centre(cell), need)
            {
                chosen = Some(cell);
                break;
            }
        }
        let cell = chosen.or(clear).or(fallback)?;
        Some(Waypoint {
            cell,
            at: centre(cell),
            d1,
            d2,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::global_map::GlobalMap;
    use crate::planning::weights::WeightConfig;
    use wayfinder_api::FusionRule;

    const ALERT: ProximityAlert = ProximityAlert {
        body_radius_m: 0.25,
        proximity_m: 0.3,
    };

    /// A known map from a picture ('#' obstacle, '.' floor, ' ' unknown),
    /// first line the top row; each character is 4 x 4 cells (20 cm).
    fn map_from(picture: &[&str]) -> (GlobalMap, ChamferMap, PlanningWeights) {
        let h = picture.len();
        let w = picture[0].len();
        let mut gtm = GlobalMap::new(w as f64 * 0.2, h as f64 * 0.2, 0.05, FusionRule::default());
        gtm.begin_update();
        for (row, line) in picture.iter().enumerate() {
            let y = h - 1 - row;
            for (x, ch) in line.chars().enumerate() {
                let (obs, n) = match ch {
                    '#' => (gtm.rule().hit, 10),
                    '.' => (gtm.rule().miss, 30),
                    _ => continue,
                };
                for j in 4 * y..4 * y + 4 {
                    for i in 4 * x..4 * x + 4 {
                        for _ in 0..n {
                            gtm.observe(i, j, obs);
                        }
                    }
                }
            }
        }
        with_layers(gtm)
    }

    /// A 5 m x 3 m map of 5 cm cells, all known: obstacles where
    /// `is_obstacle(cell)`, floor elsewhere; with its layers.
    fn known_map(
        is_obstacle: impl Fn((usize, usize)) -> bool,
    ) -> (GlobalMap, ChamferMap, PlanningWeights) {
        let mut gtm = GlobalMap::new(5.0, 3.0, 0.05, FusionRule::default());
        gtm.begin_update();
        for j in 0..gtm.height() {
            for i in 0..gtm.width() {
                let obs = if is_obstacle((i, j)) {
                    gtm.rule().hit
                } else {
                    gtm.rule().miss
                };
                for _ in 0..30 {
                    gtm.observe(i, j, obs);
                }
            }
        }
        with_layers(gtm)
    }

    /// `gtm` with its chamfer distances and the planner's weights.
    fn with_layers(gtm: GlobalMap) -> (GlobalMap, ChamferMap, PlanningWeights) {
        let weights = PlanningWeights::new(WeightConfig::default(), &gtm);
        let mut chamfer = ChamferMap::new(&gtm, weights.needed_chamfer_cells());
        chamfer.update(&gtm);
        let mut weights = weights;
        weights.update(&gtm, &chamfer);
        (gtm, chamfer, weights)
    }

    #[test]
    fn walls_block_sight_and_unknown_is_visible_only_near_the_user() {
        let (gtm, chamfer, weights) = map_from(&[
            "....................", //
            "....................", //
            "..........#.........", //
            "..........#.........", //
            "..........#.........", //
            "....................", //
            "....................", //
            "                    ", //
        ]);
        let map = MapView {
            gtm: &gtm,
            chamfer: &chamfer,
            weights: &weights,
            alert: &ALERT,
        };
        let user = Vector2::new(0.5, 0.7);
        let here = gtm.cell_of(user).expect("inside");
        // Straight across the wall: blocked.
        let beyond = gtm.cell_of(Vector2::new(3.5, 0.7)).expect("inside");
        assert!(!map.visible(here, beyond, user, 2.0));
        // Along the free row below the wall: visible.
        let below = gtm.cell_of(Vector2::new(3.5, 0.3)).expect("inside");
        assert!(map.visible(
            gtm.cell_of(Vector2::new(0.5, 0.3)).expect("inside"),
            below,
            user,
            2.0
        ));
        // Unknown bottom row: visible near the user only.
        let near = gtm.cell_of(Vector2::new(0.9, 0.1)).expect("inside");
        let far = gtm.cell_of(Vector2::new(3.9, 0.1)).expect("inside");
        let start = gtm.cell_of(Vector2::new(0.5, 0.1)).expect("inside");
        assert!(map.visible(start, near, user, 2.0));
        assert!(!map.visible(start, far, user, 2.0));
    }

    #[test]
    fn the_waypoint_is_the_furthest_visible_cell_pulled_away_from_walls() {
        // A corridor turning up: the path runs along the bottom then up the
        // right side.
        let (gtm, chamfer, weights) = map_from(&[
            "##########.....#####", //
            "##########.....#####", //
            "##########.....#####", //
            "##########.....#####", //
            "...............#####", //
            "...............#####", //
            "...............#####", //
            "...............#####", //
            "...............#####", //
            "####################", //
        ]);
        let map = MapView {
            gtm: &gtm,
            chamfer: &chamfer,
            weights: &weights,
            alert: &ALERT,
        };
        // The corridor's middle is y = 0.7 m; the side corridor's x = 2.5 m.
        let user = Vector2::new(0.3, 0.7);
        let here = gtm.cell_of(user).expect("inside");
        let mut path = Vec::new();
        for i in here.0..=50 {
            path.push((i, here.1));
        }
        for j in here.1 + 1..=38 {
            path.push((50, j));
        }
        let mut sel = WaypointSelector::new(WaypointConfig::default());
        assert_eq!(sel.select(&map, &path, user, 0.0, &|_| 0.0), Selection::New);
        let w = sel.current().expect("chosen");
        // D1 is the corner region (furthest visible along the path), not a
        // cell up the side corridor, which the wall hides.
        assert!(w.d1.0 == 50 && w.d1.1 < 30, "D1 {:?}", w.d1);
        assert!(
            w.d2.1 > w.d1.1,
            "D2 {:?} further up than D1 {:?}",
            w.d2,
            w.d1
        );
        // W keeps clear of walls: at least 0.3 m (inflation) from any.
        assert!(chamfer.metres(w.cell.0, w.cell.1, 0.05) >= 0.3);
        assert!(map.visible(here, w.cell, user, 2.0));
        // Standing still: kept. Moving 1.1 m: re-chosen.
        assert_eq!(
            sel.select(&map, &path, user, 0.0, &|_| 0.0),
            Selection::Kept
        );
        let moved = user + Vector2::new(1.1, 0.0);
        let here2 = gtm.cell_of(moved).expect("inside");
        let i0 = path.iter().position(|&c| c == here2).expect("on path");
        assert_eq!(
            sel.select(&map, &path[i0..], moved, 0.0, &|_| 0.0),
            Selection::New
        );
        // Turning 40 degrees on the spot: re-chosen.
        assert_eq!(
            sel.select(&map, &path[i0..], moved, 0.7, &|_| 0.0),
            Selection::New
        );
    }

    #[test]
    fn a_route_that_turns_the_user_around_must_be_clearly_shorter() {
        let (gtm, chamfer, weights) = map_from(&["........................................"; 10]);
        let map = MapView {
            gtm: &gtm,
            chamfer: &chamfer,
            weights: &weights,
            alert: &ALERT,
        };
        let user = Vector2::new(2.0, 1.0);
        let here = gtm.cell_of(user).expect("inside");
        let east: Vec<_> = (here.0..here.0 + 80).map(|i| (i, here.1)).collect();
        let west: Vec<_> = (here.0 - 30..=here.0).rev().map(|i| (i, here.1)).collect();
        let mut sel = WaypointSelector::new(WaypointConfig::default());
        assert_eq!(sel.select(&map, &east, user, 0.0, &|_| 0.0), Selection::New);
        let old = sel.current().expect("chosen");
        // 1.1 m on, the plan now says west; the old waypoint east stays
        // unless going west is more than 15 % shorter.
        let moved = user + Vector2::new(1.1, 0.0);
        let west_cost = |c: (usize, usize)| if c.0 < here.0 { 9.0 } else { 9.5 };
        assert_eq!(
            sel.select(&map, &west, moved, 0.0, &west_cost),
            Selection::Kept
        );
        assert_eq!(sel.current(), Some(old));
        let much_shorter = |c: (usize, usize)| if c.0 < here.0 { 2.0 } else { 20.0 };
        assert_eq!(
            sel.select(&map, &west, moved, 0.0, &much_shorter),
            Selection::New
        );
        assert!(sel.current().expect("chosen").at.x < moved.x);
    }

    #[test]
    fn the_waypoint_is_one_the_user_can_walk_to_without_the_alert_stopping_them() {
        // Open floor with a post (x 2.0-2.2 m, y 1.2-1.4 m). The user stands
        // 0.27 m from its corner, inside its inflation (where a turn toward
        // a narrow gap leaves a user), and the plan starts just below.
        let mut picture = ["........................."; 10];
        picture[3] = "..........#..............";
        let (gtm, chamfer, weights) = map_from(&picture);
        let user = Vector2::new(1.78, 1.05);
        let start = gtm.cell_of(Vector2::new(1.78, 0.875)).expect("inside");
        assert!(!weights.is_blocked(start.0, start.1));
        let path: Vec<_> = (start.0..=80).map(|i| (i, start.1)).collect();
        let choose = |alert: &ProximityAlert| {
            let map = MapView {
                gtm: &gtm,
                chamfer: &chamfer,
                weights: &weights,
                alert,
            };
            let mut sel = WaypointSelector::new(WaypointConfig::default());
            assert_eq!(sel.select(&map, &path, user, 0.0, &|_| 0.0), Selection::New);
            let w = sel.current().expect("chosen");
            assert!(map.visible(start, w.cell, user, 2.0));
            w
        };
        let reached = WaypointConfig::default().reached_m;
        // Equation (5) alone (an alert of no size) leads past the post's
        // corner: walking there, the alert fires.
        let unchecked = choose(&ProximityAlert {
            body_radius_m: 0.0,
            proximity_m: 0.0,
        });
        assert!(!ALERT.approach_is_clear(&gtm, &chamfer, user, unchecked.at, reached));
        // With the alert: another cell around the same D1, whose approach
        // is clear.
        let w = choose(&ALERT);
        assert_eq!(w.d1, unchecked.d1);
        assert_ne!(w.cell, unchecked.cell);
        assert!(ALERT.approach_is_clear(&gtm, &chamfer, user, w.at, reached));
        assert!((w.at - gtm.centre(w.d1)).norm() <= WaypointConfig::default().search_radius_m);
        // A kept waypoint whose approach stops being clear (here: the alert
        // grows from nothing to its size; on the way, a new obstacle
        // mapped) is chosen again, though no paper trigger fired.
        let mut sel = WaypointSelector::new(WaypointConfig::default());
        let view = |alert| MapView {
            gtm: &gtm,
            chamfer: &chamfer,
            weights: &weights,
            alert,
        };
        let none = ProximityAlert {
            body_radius_m: 0.0,
            proximity_m: 0.0,
        };
        sel.select(&view(&none), &path, user, 0.0, &|_| 0.0);
        assert_eq!(sel.current(), Some(unchecked));
        assert_eq!(
            sel.select(&view(&none), &path, user, 0.0, &|_| 0.0),
            Selection::Kept
        );
        assert_eq!(
            sel.select(&view(&ALERT), &path, user, 0.0, &|_| 0.0),
            Selection::New
        );
        assert_eq!(sel.current(), Some(w));
    }

    #[test]
    fn the_approach_keeps_a_margin_beyond_the_band_where_there_is_room() {
        // Open floor; the plan runs straight east along y = 1.525 m, and
        // posts 0.35 m beside it (cell centres) at x = 2.5 m: outside the
        // blocked band's 0.30 m, inside the margin's 0.37 m. D1 is the
        // path's end.
        let choose = |posts: &[Vector2<f64>], approach_margin_m: f64| {
            let post_cells: Vec<_> = posts
                .iter()
                .map(|&p| ((p.x / 0.05) as usize, (p.y / 0.05) as usize))
                .collect();
            let (gtm, chamfer, weights) = known_map(|cell| post_cells.contains(&cell));
            let map = MapView {
                gtm: &gtm,
                chamfer: &chamfer,
                weights: &weights,
                alert: &ALERT,
            };
            let user = Vector2::new(1.025, 1.525);
            let start = gtm.cell_of(user).expect("inside");
            let path: Vec<_> = (start.0..=90).map(|i| (i, start.1)).collect();
            let mut sel = WaypointSelector::new(WaypointConfig {
                approach_margin_m,
                ..WaypointConfig::default()
            });
            assert_eq!(sel.select(&map, &path, user, 0.0, &|_| 0.0), Selection::New);
            let w = sel.current().expect("chosen");
            let roomy =
                weights.blocked_within_m(0.05) + WaypointConfig::default().approach_margin_m;
            let clear = ALERT.approach_is_clear(&gtm, &chamfer, user, w.at, 0.4);
            let d1_m = (w.at - gtm.centre(w.d1)).norm();
            (w, clear, map.line_keeps_clearance(user, w.at, roomy), d1_m)
        };
        let margin = WaypointConfig::default().approach_margin_m;
        let north = [Vector2::new(2.5, 1.855)];
        // Without the margin: equation (5)'s cheapest, D1 itself, on a clear
        // approach that passes the post inside the margin.
        let (plain, clear, roomy, _) = choose(&north, 0.0);
        assert_eq!(plain.cell, plain.d1);
        assert!(clear && !roomy);
        // With it: another cell around the same D1, on a roomier line.
        let (w, clear, roomy, d1_m) = choose(&north, margin);
        assert_eq!(w.d1, plain.d1);
        assert_ne!(w.cell, plain.cell);
        assert!(clear && roomy && d1_m <= 0.5 + 1e-9, "{w:?}");
        // With a post on the other side too no line has that room: the
        // cheapest clear approach, as without the margin.
        let both = [north[0], Vector2::new(2.5, 1.195)];
        let (plain, ..) = choose(&both, 0.0);
        let (w, clear, roomy, _) = choose(&both, margin);
        assert_eq!(w, plain);
        assert!(clear && !roomy);
    }

    #[test]
    fn a_waypoint_at_the_feet_does_not_win_for_its_margin_over_a_clear_one_ahead() {
        // A wall across the floor at y 1.20-1.40 m with a 0.7 m gap
        // (x 2.00-2.70 m); the user stands 0.45 m before the gap, facing
        // it, and the plan ends in it. No line into the gap keeps the
        // margin (its middle is 0.35 m from each side), but a line to a
        // cell at the user's feet, in the open, does.
        let (gtm, chamfer, weights) =
            known_map(|(i, j)| (24..28).contains(&j) && !(40..54).contains(&i));
        let map = MapView {
            gtm: &gtm,
            chamfer: &chamfer,
            weights: &weights,
            alert: &ALERT,
        };
        let user = gtm.centre((46, 17));
        let path: Vec<_> = (17..=26).map(|j| (46, j)).collect();
        let config = WaypointConfig::default();
        let roomy = weights.blocked_within_m(0.05) + config.approach_margin_m;
        // The scene: a visible cell at the feet keeps the margin.
        let feet = gtm.centre((46, 19));
        assert!(map.visible(path[0], (46, 19), user, config.blind_radius_m));
        assert!(map.line_keeps_clearance(user, feet, roomy));
        let mut sel = WaypointSelector::new(config);
        assert_eq!(sel.select(&map, &path, user, 0.0, &|_| 0.0), Selection::New);
        let w = sel.current().expect("chosen");
        // The waypoint is ahead, in the gap, on a clear approach: one at
        // the feet counts as reached at once, and the user turned on the
        // spot between it and the gap (course, Water fountain -> Entrance).
        assert!((w.at - user).norm() >= config.reached_m, "{w:?}");
        assert!(w.at.y >= 1.2, "{w:?}");
        assert!(ALERT.approach_is_clear(&gtm, &chamfer, user, w.at, config.reached_m));
    }

    #[test]
    fn nothing_visible_says_so() {
        let (gtm, chamfer, weights) = map_from(&["                    "; 20]);
        let map = MapView {
            gtm: &gtm,
            chamfer: &chamfer,
            weights: &weights,
            alert: &ALERT,
        };
        let user = Vector2::new(0.5, 0.5);
        let here = gtm.cell_of(user).expect("inside");
        // A path heading 3 m away through unknown cells: beyond the blind
        // radius nothing is confirmed, but the part within it is.
        let path: Vec<_> = (here.0..here.0 + 60).map(|i| (i, here.1)).collect();
        let mut sel = WaypointSelector::new(WaypointConfig {
            blind_radius_m: 0.0,
            ..WaypointConfig::default()
        });
        assert_eq!(
            sel.select(&map, &path, user, 0.0, &|_| 0.0),
            Selection::NoneVisible
        );
        assert_eq!(sel.current(), None);
    }
}
