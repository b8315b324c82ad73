//! D* Lite (Koenig & Likhachev 2005, the optimised version of their Fig. 4)
//! on an 8-connected grid: the shortest path from the user's cell to the
//! goal, repaired incrementally as map cells change and as the user moves.
//!
//! Graph: cell (i, j) (column, row; ARCHITECTURE.md) links to its 8
//! neighbours. A cell has an integer weight ([`CellWeights`]): 0 is blocked,
//! otherwise the step cost multiplier (1 for known free floor, more for
//! unknown cells or cells close to obstacles). A step between neighbours u
//! and v costs `max(w(u), w(v))` (straight) or `max(w(u), w(v)) sqrt 2`
//! (diagonal), so the graph is undirected and costs are exact ([`Cost`]); a
//! diagonal step needs both cells it passes between unblocked (no corner
//! cutting). The heuristic is the octile distance at weight 1: admissible
//! and consistent for weights >= 1.
//!
//! Search runs from the goal, so `g(s)` is the cost from s to the goal and
//! moving the start needs no new search (the `k_m` key modifier). The open
//! list is a binary heap with lazy deletion: a cell is pushed when it
//! becomes inconsistent or its `min(g, rhs)` changes while it is (not when
//! a change leaves that value as it was), and an entry that reaches the top
//! is skipped when its cell has become consistent or a newer entry
//! superseded it (its `k2` is no longer the cell's `min(g, rhs)`). An
//! inconsistent cell always has a live entry (`k2` its `min(g, rhs)`; there
//! may be two) whose `k1` is no larger than its true key, which is all the
//! algorithm needs; the cells expanded, and their order, are those of the
//! paper's indexed open list (tested against it on random repairs, with no
//! more pushes than it has insertions and key updates there). Ties break on
//! `(k1, k2, cell index)`, so results are deterministic. An entry keeps `k1`
//! as an integer that orders exactly as the cost does ([`SortKey`]), so
//! that the heap compares keys in one instruction.
//!
//! Node state lives in a lazily tiled grid ([`TiledGrid`]), so a 200 m x
//! 200 m level at 5 cm (16 million cells) costs memory only where the search
//! went. After warm-up (tiles allocated, heap grown), replanning allocates
//! nothing.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::cost::{Cost, SortKey};
use crate::mapping::tiled_grid::TiledGrid;

/// Cell weights the planner reads: 0 blocked, otherwise a step multiplier.
pub trait CellWeights {
    /// Columns.
    fn width(&self) -> usize;
    /// Rows.
    fn height(&self) -> usize;
    /// The weight of an in-grid cell.
    fn weight(&self, i: usize, j: usize) -> u8;
}

/// The 8 neighbour offsets in a fixed order (E, NE, N, NW, W, SW, S, SE).
pub const NEIGHBOURS: [(i64, i64); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

/// The cost of one step from `(i, j)` by `(di, dj)` (a neighbour offset), or
/// infinity when blocked or outside the grid.
#[inline]
pub fn step_cost<W: CellWeights>(w: &W, i: usize, j: usize, di: i64, dj: i64) -> Cost {
    let (width, height) = (w.width() as i64, w.height() as i64);
    step_cost_by(
        |x, y| {
            let (a, b) = (i as i64 + x, j as i64 + y);
            if a < 0 || b < 0 || a >= width || b >= height {
                0
            } else {
                w.weight(a as usize, b as usize)
            }
        },
        di,
        dj,
    )
}

/// The step-cost rule, once: a step by `(di, dj)` from the cell whose
/// neighbourhood `weight` reads (by offset from it; 0 outside the grid)
/// costs the larger weight of its two cells, `sqrt 2` times that on a
/// diagonal, which also needs both cells it passes between unblocked.
#[inline(always)]
fn step_cost_by(weight: impl Fn(i64, i64) -> u8, di: i64, dj: i64) -> Cost {
    let (wu, wv) = (weight(0, 0), weight(di, dj));
    if wu == 0 || wv == 0 {
        return Cost::INFINITY;
    }
    let m = wu.max(wv) as i64;
    if di != 0 && dj != 0 {
        if weight(di, 0) == 0 || weight(0, dj) == 0 {
            return Cost::INFINITY;
        }
        Cost::new(0, m)
    } else {
        Cost::new(m, 0)
    }
}

/// The weights of the `S` x `S` cells centred on one cell (0 outside the
/// grid, like a blocked cell), read once for the step costs of an
/// expansion: a step cost reads two to four weights, and an expansion
/// costs 8 steps (a cell's successors) or 72 (the best successors of a
/// cell and its neighbours). `S` is odd; offsets are from the centre.
struct WeightWindow<const S: usize> {
    w: [[u8; S]; S],
}

impl<const S: usize> WeightWindow<S> {
    const R: i64 = (S as i64 - 1) / 2;

    #[inline]
    fn around<W: CellWeights>(w: &W, centre: (usize, usize)) -> Self {
        let mut out = [[0u8; S]; S];
        let (width, height) = (w.width() as i64, w.height() as i64);
        for (y, row) in out.iter_mut().enumerate() {
            let j = centre.1 as i64 + y as i64 - Self::R;
            if j < 0 || j >= height {
                continue;
            }
            for (x, cell) in row.iter_mut().enumerate() {
                let i = centre.0 as i64 + x as i64 - Self::R;
                if i >= 0 && i < width {
                    *cell = w.weight(i as usize, j as usize);
                }
            }
        }
        WeightWindow { w: out }
    }

    #[inline]
    fn at(&self, oi: i64, oj: i64) -> u8 {
        self.w[(oj + Self::R) as usize][(oi + Self::R) as usize]
    }

    /// [`step_cost`] from the cell at offset `(oi, oj)` by `(di, dj)`.
    #[inline]
    fn step(&self, oi: i64, oj: i64, di: i64, dj: i64) -> Cost {
        step_cost_by(|x, y| self.at(oi + x, oj + y), di, dj)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    g: Cost,
    rhs: Cost,
}

const UNSEEN: Node = Node {
    g: Cost::INFINITY,
    rhs: Cost::INFINITY,
};

/// An open-list entry, ordered by `(k1, k2, cell)`. `k1` is kept as its
/// [`SortKey`] (one integer comparison; the same order as the cost's),
/// `k2` as the cost, which tells a live entry from a superseded one
/// ([`is_live`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Entry {
    k1: SortKey,
    k2: Cost,
    cell: u32,
}

/// Why no path came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    /// A cell outside the grid.
    #[error("cell ({0}, {1}) is outside the {2} x {3} grid")]
    OutsideGrid(usize, usize, usize, usize),
    /// No goal set.
    #[error("no goal set")]
    NoGoal,
}

/// Counters of one `compute` call.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SearchStats {
    /// Cells taken off the open list and expanded.
    pub expanded: usize,
    /// Entries pushed on the open list.
    pub pushed: usize,
}

/// The incremental planner.
#[derive(Debug, Clone)]
pub struct DStarLite {
    width: usize,
    height: usize,
    nodes: TiledGrid<Node>,
    open: BinaryHeap<Reverse<Entry>>,
    km: Cost,
    start: (usize, usize),
    last: (usize, usize),
    goal: Option<(usize, usize)>,
    stats: SearchStats,
    /// Open-list length that triggers compaction.
    compact_at: usize,
    /// Tests only: entries pushed, and cells expanded in order, since the
    /// planner was made.
    #[cfg(test)]
    pushes_total: usize,
    #[cfg(test)]
    expansions: Vec<u32>,
}

/// Smallest open list worth compacting.
const COMPACT_MIN: usize = 1 << 14;

impl DStarLite {
    /// A planner for a `width` x `height` grid.
    pub fn new(width: usize, height: usize) -> DStarLite {
        assert!(
            (width as u64) * (height as u64) < u32::MAX as u64,
            "grid too large"
        );
        DStarLite {
            width,
            height,
            nodes: TiledGrid::new(width, height, UNSEEN),
            open: BinaryHeap::with_capacity(1 << 12),
            km: Cost::ZERO,
            start: (0, 0),
            last: (0, 0),
            goal: None,
            stats: SearchStats::default(),
            compact_at: COMPACT_MIN,
            #[cfg(test)]
            pushes_total: 0,
            #[cfg(test)]
            expansions: Vec::new(),
        }
    }

    fn check(&self, c: (usize, usize)) -> Result<(), PlanError> {
        if c.0 < self.width && c.1 < self.height {
            Ok(())
        } else {
            Err(PlanError::OutsideGrid(c.0, c.1, self.width, self.height))
        }
    }

    /// Starts over with a new goal (and start): forgets all search state.
    pub fn reset(&mut self, start: (usize, usize), goal: (usize, usize)) -> Result<(), PlanError> {
        self.check(start)?;
        self.check(goal)?;
        self.nodes.fill_default();
        self.open.clear();
        self.compact_at = COMPACT_MIN;
        self.km = Cost::ZERO;
        self.start = start;
        self.last = start;
        self.goal = Some(goal);
        self.nodes.get_mut(goal.0, goal.1).rhs = Cost::ZERO;
        let k = self.key(goal);
        self.push(k, goal);
        Ok(())
    }

    /// The goal cell.
    pub fn goal(&self) -> Option<(usize, usize)> {
        self.goal
    }

    /// The start cell.
    pub fn start(&self) -> (usize, usize) {
        self.start
    }

    /// Moves the start (the user walked); no search runs until [`compute`].
    ///
    /// [`compute`]: DStarLite::compute
    pub fn move_start(&mut self, start: (usize, usize)) -> Result<(), PlanError> {
        self.check(start)?;
        if start != self.start {
            self.km = self.km.add(heuristic(self.last, start));
            self.last = start;
            self.start = start;
        }
        Ok(())
    }

    /// Tells the planner that the weight of `cell` changed (call after the
    /// weights changed, before [`compute`]).
    ///
    /// [`compute`]: DStarLite::compute
    pub fn cell_changed<W: CellWeights>(&mut self, w: &W, cell: (usize, usize)) {
        let Some(goal) = self.goal else { return };
        // Edges touching the cell, and diagonals passing beside it, start at
        // the cell or one of its neighbours.
        let window = WeightWindow::<5>::around(w, cell);
        for (di, dj) in std::iter::once((0, 0)).chain(NEIGHBOURS) {
            let (ui, uj) = (cell.0 as i64 + di, cell.1 as i64 + dj);
            if ui < 0 || uj < 0 || ui as usize >= self.width || uj as usize >= self.height {
                continue;
            }
            let u = (ui as usize, uj as usize);
            if u == goal {
                continue;
            }
            let rhs = self.best_successor_in(&window, (di, dj), u);
            self.set_rhs(u, rhs);
        }
    }

    /// Repairs the search until the start's cost is known (the
    /// ComputeShortestPath of the paper).
    pub fn compute<W: CellWeights>(&mut self, w: &W) -> Result<SearchStats, PlanError> {
        self.compute_bounded(w, usize::MAX).map(|(stats, _)| stats)
    }

    /// [`compute`](DStarLite::compute), stopping once `max_work` entries
    /// have been taken off the open list (expanded, or dropped as stale or
    /// superseded; the stale entries on top of the next cell to expand go
    /// with it, so the work can run over by those); `true` when the repair
    /// is complete. The search may stop between any two
    /// entries: every inconsistent cell stays on the open list, so a later
    /// call (after more cell changes and start moves, or none) carries on
    /// where this one stopped, and when complete the result is the
    /// unbounded one's (tested). Until then the start's cost and the path
    /// are not to be trusted.
    pub fn compute_bounded<W: CellWeights>(
        &mut self,
        w: &W,
        max_work: usize,
    ) -> Result<(SearchStats, bool), PlanError> {
        let goal = self.goal.ok_or(PlanError::NoGoal)?;
        self.stats = SearchStats::default();
        let mut work = 0usize;
        let done = loop {
            if work >= max_work {
                break false;
            }
            // Drop entries of cells that became consistent, and entries
            // a later push superseded (pushing those again, as the
            // paper's `U.Update` would, only duplicates the live entry's
            // work).
            let top = loop {
                match self.open.peek() {
                    None => break None,
                    Some(Reverse(e)) => {
                        if !is_live(self.node(e.cell), e) {
                            self.open.pop();
                            work += 1;
                        } else {
                            break Some(*e);
                        }
                    }
                }
            };
            let Some(top) = top else { break true };
            let s = self.nodes.get(self.start.0, self.start.1);
            let start_key = self.key(self.start);
            if (top.k1, top.k2) >= (start_key.0.sort_key(), start_key.1) && s.rhs <= s.g {
                break true;
            }
            self.open.pop();
            work += 1;
            let u = self.cell(top.cell);
            let k_new = self.key(u);
            if (top.k1, top.k2) < (k_new.0.sort_key(), k_new.1) {
                self.push(k_new, u);
                continue;
            }
            self.stats.expanded += 1;
            #[cfg(test)]
            self.expansions.push(top.cell);
            let n = self.nodes.get(u.0, u.1);
            if n.g > n.rhs {
                self.nodes.get_mut(u.0, u.1).g = n.rhs;
                let window = WeightWindow::<3>::around(w, u);
                for (di, dj) in NEIGHBOURS {
                    let c = window.step(0, 0, di, dj);
                    if c.is_infinite() {
                        continue;
                    }
                    let s = ((u.0 as i64 + di) as usize, (u.1 as i64 + dj) as usize);
                    if s != goal {
                        let via = c.add(n.rhs);
                        if via < self.nodes.get(s.0, s.1).rhs {
                            self.set_rhs(s, via);
                        }
                    }
                }
            } else {
                let g_old = n.g;
                self.nodes.get_mut(u.0, u.1).g = Cost::INFINITY;
                let window = WeightWindow::<5>::around(w, u);
                for (di, dj) in std::iter::once((0, 0)).chain(NEIGHBOURS) {
                    let (si, sj) = (u.0 as i64 + di, u.1 as i64 + dj);
                    if si < 0 || sj < 0 || si as usize >= self.width || sj as usize >= self.height {
                        continue;
                    }
                    let s = (si as usize, sj as usize);
                    if s == u {
                        // Its entry was just taken off: it needs a new one
                        // (the goal's rhs stays 0).
                        if u != goal {
                            let rhs = self.best_successor_in(&window, (0, 0), u);
                            self.nodes.get_mut(u.0, u.1).rhs = rhs;
                        }
                        self.update_vertex(u);
                    } else if s != goal {
                        // Symmetric graph: c(s, u) is the step back.
                        let c = window.step(0, 0, di, dj);
                        if !c.is_infinite() && self.nodes.get(s.0, s.1).rhs == c.add(g_old) {
                            let rhs = self.best_successor_in(&window, (di, dj), s);
                            self.set_rhs(s, rhs);
                        }
                    }
                }
            }
        };
        self.compact();
        Ok((self.stats, done))
    }

    /// Drops stale open-list entries ([`is_live`]) once they outnumber
    /// the live ones: lazy deletion leaves an entry behind each time a
    /// cell's key changes, and entries above the start's key never reach
    /// the top. In place: no allocation.
    fn compact(&mut self) {
        if self.open.len() <= self.compact_at {
            return;
        }
        let (nodes, width) = (&self.nodes, self.width);
        self.open.retain(|Reverse(e)| {
            is_live(
                nodes.get(e.cell as usize % width, e.cell as usize / width),
                e,
            )
        });
        self.compact_at = (2 * self.open.len()).max(COMPACT_MIN);
    }

    /// The cost from the start to the goal (infinite when there is no path),
    /// valid after [`compute`](DStarLite::compute).
    pub fn start_cost(&self) -> Cost {
        self.nodes.get(self.start.0, self.start.1).rhs
    }

    /// The cost-to-goal of any cell as the search left it (infinite when
    /// unknown to the search).
    pub fn cost_to_goal(&self, cell: (usize, usize)) -> Cost {
        let n = self.nodes.get(cell.0, cell.1);
        n.g.min(n.rhs)
    }

    /// Writes the path from the start to the goal into `path` (cleared
    /// first), following the cheapest step each time; returns its cost, or
    /// `None` (empty path) when there is none.
    pub fn path_into<W: CellWeights>(&self, w: &W, path: &mut Vec<(usize, usize)>) -> Option<Cost> {
        path.clear();
        let goal = self.goal?;
        let total = self.start_cost();
        if total.is_infinite() {
            return None;
        }
        let mut s = self.start;
        path.push(s);
        let mut cost = Cost::ZERO;
        // A path never needs more steps than there are cells.
        for _ in 0..self.width * self.height {
            if s == goal {
                return Some(cost);
            }
            let mut best = (Cost::INFINITY, Cost::INFINITY, s);
            for (di, dj) in NEIGHBOURS {
                let c = step_cost(w, s.0, s.1, di, dj);
                if c.is_infinite() {
                    continue;
                }
                let n = ((s.0 as i64 + di) as usize, (s.1 as i64 + dj) as usize);
                let through = c.add(self.nodes.get(n.0, n.1).g);
                if through < best.0 {
                    best = (through, c, n);
                }
            }
            if best.0.is_infinite() {
                path.clear();
                return None;
            }
            cost = cost.add(best.1);
            s = best.2;
            path.push(s);
        }
        path.clear();
        None
    }

    /// Entries on the open list (live and stale).
    pub fn open_len(&self) -> usize {
        self.open.len()
    }

    /// Bytes held by the node tiles.
    pub fn allocated_bytes(&self) -> usize {
        self.nodes.allocated_bytes() + self.open.capacity() * std::mem::size_of::<Entry>()
    }

    /// The least `c(u, s') + g(s')` over the successors `s'` of `u`, the
    /// cell at offset `at` from the centre of `window`.
    fn best_successor_in<const S: usize>(
        &self,
        window: &WeightWindow<S>,
        at: (i64, i64),
        u: (usize, usize),
    ) -> Cost {
        let mut best = Cost::INFINITY;
        for (di, dj) in NEIGHBOURS {
            let c = window.step(at.0, at.1, di, dj);
            if c.is_infinite() {
                continue;
            }
            let n = ((u.0 as i64 + di) as usize, (u.1 as i64 + dj) as usize);
            let through = c.add(self.nodes.get(n.0, n.1).g);
            if through < best {
                best = through;
            }
        }
        best
    }

    #[inline]
    fn node(&self, cell: u32) -> Node {
        let (i, j) = self.cell(cell);
        self.nodes.get(i, j)
    }

    #[inline]
    fn cell(&self, cell: u32) -> (usize, usize) {
        (cell as usize % self.width, cell as usize / self.width)
    }

    #[inline]
    fn key(&self, s: (usize, usize)) -> (Cost, Cost) {
        let n = self.nodes.get(s.0, s.1);
        let m = n.g.min(n.rhs);
        (m.add(heuristic(self.start, s)).add(self.km), m)
    }

    /// Sets the rhs of `s`, and pushes an entry when the cell became
    /// inconsistent, or its `min(g, rhs)` moved and it stays so. An
    /// inconsistent cell whose `min(g, rhs)` stays keeps the entry it has
    /// (one with that `k2`; its `k1` may be older, which the search's
    /// re-keying on the way out handles), so no duplicate goes on.
    #[inline]
    fn set_rhs(&mut self, s: (usize, usize), rhs: Cost) {
        let n = self.nodes.get_mut(s.0, s.1);
        if n.rhs == rhs {
            return;
        }
        let before = (n.g != n.rhs).then(|| n.g.min(n.rhs));
        n.rhs = rhs;
        if n.g != rhs && before != Some(n.g.min(rhs)) {
            let k = self.key(s);
            self.push(k, s);
        }
    }

    #[inline]
    fn update_vertex(&mut self, u: (usize, usize)) {
        let n = self.nodes.get(u.0, u.1);
        if n.g != n.rhs {
            let k = self.key(u);
            self.push(k, u);
        }
    }

    #[inline]
    fn push(&mut self, k: (Cost, Cost), u: (usize, usize)) {
        self.stats.pushed += 1;
        let e = Entry {
            k1: k.0.sort_key(),
            k2: k.1,
            cell: (u.1 * self.width + u.0) as u32,
        };
        #[cfg(test)]
        {
            self.pushes_total += 1;
        }
        self.open.push(Reverse(e));
    }
}

/// Whether `e` is its cell's live entry, given the cell's node `n`: the
/// cell is inconsistent and `e`'s `k2` is its `min(g, rhs)`. Every change
/// that makes a cell inconsistent, or moves its `min(g, rhs)` while it is,
/// pushes an entry with that value as `k2`, so an entry with another `k2`
/// has a newer one behind it, and an entry of a consistent cell has no
/// work left.
#[inline]
fn is_live(n: Node, e: &Entry) -> bool {
    n.g != n.rhs && e.k2 == n.g.min(n.rhs)
}

/// Octile distance at weight 1 between two cells.
#[inline]
pub fn heuristic(a: (usize, usize), b: (usize, usize)) -> Cost {
    Cost::octile(a.0 as i64 - b.0 as i64, a.1 as i64 - b.1 as i64)
}

/// A dense weight grid (tests, the ASCII planner, benchmarks).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DenseWeights {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major weights, row 0 at the bottom (smallest y).
    pub cells: Vec<u8>,
}

impl DenseWeights {
    /// All cells at `weight`.
    pub fn filled(width: usize, height: usize, weight: u8) -> DenseWeights {
        DenseWeights {
            width,
            height,
            cells: vec![weight; width * height],
        }
    }

    /// Sets one cell.
    pub fn set(&mut self, i: usize, j: usize, weight: u8) {
        self.cells[j * self.width + i] = weight;
    }
}

impl CellWeights for DenseWeights {
    fn width(&self) -> usize {
        self.width
    }
    fn height(&self) -> usize {
        self.height
    }
    #[inline]
    fn weight(&self, i: usize, j: usize) -> u8 {
        self.cells[j * self.width + i]
    }
}

/// Dijkstra's algorithm from scratch: the reference D* Lite must agree with.
pub fn dijkstra_cost<W: CellWeights>(w: &W, start: (usize, usize), goal: (usize, usize)) -> Cost {
    let (width, height) = (w.width(), w.height());
    let mut dist = vec![Cost::INFINITY; width * height];
    let mut heap = BinaryHeap::new();
    dist[goal.1 * width + goal.0] = Cost::ZERO;
    heap.push(Reverse((Cost::ZERO, goal.1 * width + goal.0)));
    while let Some(Reverse((d, k))) = heap.pop() {
        if d > dist[k] {
            continue;
        }
        let (i, j) = (k % width, k / width);
        if (i, j) == start {
            return d;
        }
        for (di, dj) in NEIGHBOURS {
            let c = step_cost(w, i, j, di, dj);
            if c.is_infinite() {
                continue;
            }
            let n = ((j as i64 + dj) as usize) * width + (i as i64 + di) as usize;
            let nd = d.add(c);
            if nd < dist[n] {
                dist[n] = nd;
                heap.push(Reverse((nd, n)));
            }
        }
    }
    Cost::INFINITY
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn plan(
        w: &DenseWeights,
        start: (usize, usize),
        goal: (usize, usize),
    ) -> (Cost, Vec<(usize, usize)>) {
        let mut d = DStarLite::new(w.width, w.height);
        d.reset(start, goal).expect("inside");
        d.compute(w).expect("goal set");
        let mut path = Vec::new();
        let c = d.path_into(w, &mut path).unwrap_or(Cost::INFINITY);
        (c, path)
    }

    #[test]
    fn open_grid_path_is_the_octile_distance() {
        let w = DenseWeights::filled(20, 10, 1);
        let (c, path) = plan(&w, (1, 1), (15, 6));
        assert_eq!(c, Cost::new(9, 5));
        assert_eq!(path.len(), 15);
        assert_eq!(path[0], (1, 1));
        assert_eq!(*path.last().expect("nonempty"), (15, 6));
    }

    #[test]
    fn walls_are_walked_around_and_corners_not_cut() {
        let mut w = DenseWeights::filled(5, 5, 1);
        // A wall at x = 2 from y = 0 to 3.
        for j in 0..4 {
            w.set(2, j, 0);
        }
        let (c, path) = plan(&w, (0, 0), (4, 0));
        // Up to (2, 4) (4 + sqrt 2: the diagonal (1, 3) -> (2, 4) would cut
        // the wall's corner), across to (3, 4) (1; again no corner cutting),
        // down to (4, 0) (3 + sqrt 2).
        assert_eq!(c, dijkstra_cost(&w, (0, 0), (4, 0)));
        assert!(path.iter().all(|&(i, j)| w.weight(i, j) > 0));
        for s in path.windows(2) {
            let (di, dj) = (s[1].0 as i64 - s[0].0 as i64, s[1].1 as i64 - s[0].1 as i64);
            assert!(!step_cost(&w, s[0].0, s[0].1, di, dj).is_infinite());
        }
        assert_eq!(c, Cost::new(8, 2));
    }

    #[test]
    fn no_path_is_infinite_and_empty() {
        let mut w = DenseWeights::filled(5, 5, 1);
        for j in 0..5 {
            w.set(2, j, 0);
        }
        let (c, path) = plan(&w, (0, 0), (4, 4));
        assert!(c.is_infinite());
        assert!(path.is_empty());
    }

    #[test]
    fn a_wall_appearing_ahead_is_repaired_incrementally() {
        let mut w = DenseWeights::filled(40, 40, 1);
        let mut d = DStarLite::new(40, 40);
        d.reset((2, 20), (37, 20)).expect("inside");
        let first = d.compute(&w).expect("goal");
        assert_eq!(d.start_cost(), Cost::new(35, 0));
        for j in 10..30 {
            w.set(20, j, 0);
        }
        d.move_start((3, 20)).expect("inside");
        for j in 10..30 {
            d.cell_changed(&w, (20, j));
        }
        let repair = d.compute(&w).expect("goal");
        assert_eq!(d.start_cost(), dijkstra_cost(&w, (3, 20), (37, 20)));
        assert!(repair.expanded > 0);
        assert!(first.expanded > 0);
    }

    /// The paper's optimized D* Lite (Koenig & Likhachev 2005, Fig. 4)
    /// with an indexed open list (`U.Insert`, `U.Update`, `U.Remove`), for
    /// the planner to be checked against: the same keys and tie-break, so
    /// the same cells expanded in the same order. As the planner does, it
    /// adds to `k_m` on every start move and, for a changed cell, takes
    /// the rhs of it and its 8 neighbours again (not the paper's per-edge
    /// test on the old cost); edges of infinite cost are left out of
    /// Pred/Succ.
    struct TextbookDStarLite {
        width: usize,
        height: usize,
        g: Vec<Cost>,
        rhs: Vec<Cost>,
        open: std::collections::BTreeSet<(SortKey, Cost, u32)>,
        key_of: std::collections::HashMap<u32, (SortKey, Cost)>,
        km: Cost,
        start: (usize, usize),
        last: (usize, usize),
        goal: (usize, usize),
        /// Insertions, and updates that changed a key.
        queue_writes: usize,
        expansions: Vec<u32>,
    }

    impl TextbookDStarLite {
        fn new(width: usize, height: usize, start: (usize, usize), goal: (usize, usize)) -> Self {
            let mut t = TextbookDStarLite {
                width,
                height,
                g: vec![Cost::INFINITY; width * height],
                rhs: vec![Cost::INFINITY; width * height],
                open: Default::default(),
                key_of: Default::default(),
                km: Cost::ZERO,
                start,
                last: start,
                goal,
                queue_writes: 0,
                expansions: Vec::new(),
            };
            let gi = t.index(goal);
            t.rhs[gi] = Cost::ZERO;
            t.update_vertex(goal);
            t
        }

        fn index(&self, c: (usize, usize)) -> usize {
            c.1 * self.width + c.0
        }

        fn key(&self, c: (usize, usize)) -> (SortKey, Cost) {
            let k = self.index(c);
            let m = self.g[k].min(self.rhs[k]);
            (m.add(heuristic(self.start, c)).add(self.km).sort_key(), m)
        }

        fn set_key(&mut self, c: (usize, usize), key: Option<(SortKey, Cost)>) {
            let k = self.index(c) as u32;
            let old = self.key_of.get(&k).copied();
            if old == key {
                return;
            }
            if let Some((k1, k2)) = old {
                self.open.remove(&(k1, k2, k));
                self.key_of.remove(&k);
            }
            if let Some((k1, k2)) = key {
                self.open.insert((k1, k2, k));
                self.key_of.insert(k, (k1, k2));
                self.queue_writes += 1;
            }
        }

        fn update_vertex(&mut self, c: (usize, usize)) {
            let k = self.index(c);
            let key = (self.g[k] != self.rhs[k]).then(|| self.key(c));
            self.set_key(c, key);
        }

        fn neighbours<W: CellWeights>(
            &self,
            w: &W,
            c: (usize, usize),
        ) -> Vec<((usize, usize), Cost)> {
            NEIGHBOURS
                .iter()
                .filter_map(|&(di, dj)| {
                    let (i, j) = (c.0 as i64 + di, c.1 as i64 + dj);
                    let inside =
                        i >= 0 && j >= 0 && (i as usize) < self.width && (j as usize) < self.height;
                    let cost = step_cost(w, c.0, c.1, di, dj);
                    (inside && !cost.is_infinite()).then_some(((i as usize, j as usize), cost))
                })
                .collect()
        }

        fn best_successor<W: CellWeights>(&self, w: &W, c: (usize, usize)) -> Cost {
            self.neighbours(w, c)
                .into_iter()
                .map(|(n, cost)| cost.add(self.g[self.index(n)]))
                .min()
                .unwrap_or(Cost::INFINITY)
        }

        fn move_start(&mut self, start: (usize, usize)) {
            self.km = self.km.add(heuristic(self.last, start));
            self.last = start;
            self.start = start;
        }

        /// The edges around `cell` changed cost: every cell whose edges
        /// they are gets its rhs again.
        fn cell_changed<W: CellWeights>(&mut self, w: &W, cell: (usize, usize)) {
            for (di, dj) in std::iter::once((0, 0)).chain(NEIGHBOURS) {
                let (i, j) = (cell.0 as i64 + di, cell.1 as i64 + dj);
                if i < 0 || j < 0 || i as usize >= self.width || j as usize >= self.height {
                    continue;
                }
                let u = (i as usize, j as usize);
                if u != self.goal {
                    let k = self.index(u);
                    self.rhs[k] = self.best_successor(w, u);
                }
                self.update_vertex(u);
            }
        }

        fn compute<W: CellWeights>(&mut self, w: &W) {
            loop {
                let Some(&(k1, k2, top)) = self.open.first() else {
                    return;
                };
                let si = self.index(self.start);
                if (k1, k2) >= self.key(self.start) && self.rhs[si] <= self.g[si] {
                    return;
                }
                let u = (top as usize % self.width, top as usize / self.width);
                let k_new = self.key(u);
                if (k1, k2) < k_new {
                    self.set_key(u, Some(k_new));
                    continue;
                }
                self.expansions.push(top);
                let ui = top as usize;
                if self.g[ui] > self.rhs[ui] {
                    self.g[ui] = self.rhs[ui];
                    self.set_key(u, None);
                    for (s, c) in self.neighbours(w, u) {
                        if s != self.goal {
                            let k = self.index(s);
                            self.rhs[k] = self.rhs[k].min(c.add(self.g[ui]));
                        }
                        self.update_vertex(s);
                    }
                } else {
                    let g_old = self.g[ui];
                    self.g[ui] = Cost::INFINITY;
                    let mut around = self.neighbours(w, u);
                    around.push((u, Cost::ZERO));
                    for (s, c) in around {
                        let k = self.index(s);
                        if (s == u || self.rhs[k] == c.add(g_old)) && s != self.goal {
                            self.rhs[k] = self.best_successor(w, s);
                        }
                        self.update_vertex(s);
                    }
                }
            }
        }
    }

    #[test]
    fn the_open_list_does_no_more_than_the_papers_indexed_one() {
        // Walls appear and go, the start moves, a repair is stopped and
        // carried on: the lazy open list expands the cells the paper's
        // algorithm expands, in its order, and pushes at most once per
        // insertion or key update there. An entry taken off the top though
        // a newer one superseded it, pushed again, or a cell told of a
        // change that left its key as it was, pushed again, would be work
        // the paper's open list does not do.
        for seed in 1..40u64 {
            let (width, height) = (40usize, 30usize);
            let (mut next, mut w, mut start, goal, _) = random_problem(seed, width, height);
            let mut d = DStarLite::new(width, height);
            d.reset(start, goal).expect("inside");
            d.compute(&w).expect("goal");
            let mut t = TextbookDStarLite::new(width, height, start, goal);
            t.compute(&w);
            for round in 0..6 {
                if round % 2 == 1 {
                    let mut path = Vec::new();
                    if d.path_into(&w, &mut path).is_some() && path.len() > 2 {
                        start = path[2];
                        d.move_start(start).expect("inside");
                        t.move_start(start);
                    }
                }
                for _ in 0..30 {
                    let c = (
                        (next() % width as u64) as usize,
                        (next() % height as u64) as usize,
                    );
                    if c == start || c == goal {
                        continue;
                    }
                    w.set(c.0, c.1, [0, 1, 4][(next() % 3) as usize]);
                    d.cell_changed(&w, c);
                    t.cell_changed(&w, c);
                }
                if round % 3 == 2 {
                    // Stopped every few entries and carried on: the same
                    // search.
                    while !d.compute_bounded(&w, 5).expect("goal").1 {}
                } else {
                    d.compute(&w).expect("goal");
                }
                t.compute(&w);
                let at = format!("seed {seed}, round {round}");
                assert_eq!(d.expansions, t.expansions, "{at}");
                assert!(
                    d.pushes_total <= t.queue_writes,
                    "{at}: {} pushes, {} insertions and key updates",
                    d.pushes_total,
                    t.queue_writes
                );
                assert_eq!(d.start_cost(), dijkstra_cost(&w, start, goal), "{at}");
            }
        }
    }

    #[test]
    fn the_open_list_stays_bounded_over_many_replans() {
        let (n, goal) = (200usize, (190usize, 100usize));
        let mut w = DenseWeights::filled(n, n, 1);
        let mut d = DStarLite::new(n, n);
        let mut start = (10usize, 100usize);
        d.reset(start, goal).expect("inside");
        d.compute(&w).expect("goal");
        let mut most = 0;
        for k in 0..2000 {
            start.0 = 10 + k % 50;
            d.move_start(start).expect("inside");
            let on = k % 2 == 0;
            for y in 90..110 {
                w.set(start.0 + 30, y, if on { 0 } else { 1 });
                d.cell_changed(&w, (start.0 + 30, y));
            }
            d.compute(&w).expect("goal");
            most = most.max(d.open_len());
            if k % 250 == 0 {
                assert_eq!(d.start_cost(), dijkstra_cost(&w, start, goal));
            }
        }
        assert!(most < 4 * COMPACT_MIN, "open list grew to {most}");
        assert_eq!(d.start_cost(), dijkstra_cost(&w, start, goal));
    }

    /// A random 25 % blocked grid with cells of weight 1 and 3, a start and
    /// a goal, planned from scratch; and the random source, to go on with.
    #[allow(clippy::type_complexity)]
    fn random_problem(
        seed: u64,
        width: usize,
        height: usize,
    ) -> (
        impl FnMut() -> u64,
        DenseWeights,
        (usize, usize),
        (usize, usize),
        DStarLite,
    ) {
        let mut s = seed | 1;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut w = DenseWeights::filled(width, height, 1);
        for k in 0..w.cells.len() {
            let r = next() % 100;
            w.cells[k] = if r < 25 {
                0
            } else if r < 40 {
                3
            } else {
                1
            };
        }
        let start = (
            (next() % width as u64) as usize,
            (next() % height as u64) as usize,
        );
        let goal = (
            (next() % width as u64) as usize,
            (next() % height as u64) as usize,
        );
        w.set(start.0, start.1, 1);
        w.set(goal.0, goal.1, 1);
        let mut d = DStarLite::new(width, height);
        d.reset(start, goal).expect("inside");
        d.compute(&w).expect("goal");
        (next, w, start, goal, d)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn after_random_changes_d_star_lite_agrees_with_dijkstra(
            seed in any::<u64>(),
            rounds in 1usize..6,
        ) {
            let (width, height) = (24usize, 18usize);
            let (mut next, mut w, mut start, goal, mut d) = random_problem(seed, width, height);
            prop_assert_eq!(d.start_cost(), dijkstra_cost(&w, start, goal));
            for _ in 0..rounds {
                // Walk one step along the path, if there is one.
                let mut path = Vec::new();
                if d.path_into(&w, &mut path).is_some() && path.len() > 1 {
                    start = path[1];
                    d.move_start(start).expect("inside");
                }
                for _ in 0..(next() % 12 + 1) {
                    let c = ((next() % width as u64) as usize, (next() % height as u64) as usize);
                    if c == start || c == goal {
                        continue;
                    }
                    let r = next() % 3;
                    w.set(c.0, c.1, [0, 1, 4][r as usize]);
                    d.cell_changed(&w, c);
                }
                d.compute(&w).expect("goal");
                let reference = dijkstra_cost(&w, start, goal);
                prop_assert_eq!(d.start_cost(), reference);
                let mut path = Vec::new();
                let c = d.path_into(&w, &mut path).unwrap_or(Cost::INFINITY);
                prop_assert_eq!(c, reference);
            }
        }

        #[test]
        fn a_repair_stopped_and_carried_on_agrees_with_dijkstra(
            seed in any::<u64>(),
            budget in 1usize..40,
        ) {
            // The navigator's way: each frame the start moves and cells
            // change, and the repair gets at most `budget` work; once it
            // completes, the cost is the true one.
            let (width, height) = (24usize, 18usize);
            let (mut next, mut w, mut start, goal, mut d) = random_problem(seed, width, height);
            for _ in 0..8 {
                // A step to a random free neighbour.
                let (di, dj) = NEIGHBOURS[(next() % 8) as usize];
                let (i, j) = (start.0 as i64 + di, start.1 as i64 + dj);
                if i >= 0 && j >= 0 && (i as usize) < width && (j as usize) < height
                    && w.weight(i as usize, j as usize) > 0 && (i as usize, j as usize) != goal
                {
                    start = (i as usize, j as usize);
                    d.move_start(start).expect("inside");
                }
                for _ in 0..(next() % 12 + 1) {
                    let c = ((next() % width as u64) as usize, (next() % height as u64) as usize);
                    if c == start || c == goal {
                        continue;
                    }
                    w.set(c.0, c.1, [0, 1, 4][(next() % 3) as usize]);
                    d.cell_changed(&w, c);
                }
                d.compute_bounded(&w, budget).expect("goal");
            }
            let mut rounds = 0;
            while !d.compute_bounded(&w, budget).expect("goal").1 {
                rounds += 1;
                prop_assert!(rounds < 100_000, "the repair ends");
            }
            let reference = dijkstra_cost(&w, start, goal);
            prop_assert_eq!(d.start_cost(), reference);
            let mut path = Vec::new();
            prop_assert_eq!(d.path_into(&w, &mut path).unwrap_or(Cost::INFINITY), reference);
        }
    }
}
