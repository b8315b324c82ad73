//! Batches of closed-loop trials (issue 4's targets and the paper's Section
//! 4): start/goal pairs drawn from a building's POIs, several seeds each,
//! run on every core, one [`TrialRow`] per run and a [`GroupSummary`] per
//! building and guide.
//!
//! Pairs are ordered POI pairs on one level with a walkable path between
//! them, in a fixed pseudo-random order (a hash of the two names), so that
//! the same building always gives the same pairs; when a building has fewer
//! pairs than asked for, all of them are used.
//!
//! Units: metres, seconds, milliseconds (`*_ms`).

use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Result;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use wayfinder_api::building::Building;

use super::closed_loop::{self, Companions, Guide, PoseSource, SimulateOptions, SimulationReport};
use super::recording::scripted_path;
use super::scene::LevelScene;

/// One trial to run.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct TrialSpec {
    /// Start POI name.
    pub from: String,
    /// Goal POI name.
    pub to: String,
    /// Seed.
    pub seed: u64,
    /// Who guides.
    pub guide: Guide,
    /// Pose source.
    pub pose: PoseSource,
}

/// What one trial did: the scalar part of its [`SimulationReport`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRow {
    /// Building name.
    pub building: String,
    /// The trial.
    #[serde(flatten)]
    pub spec: TrialSpec,
    /// The D* Lite repair budget per frame (`None`: unbounded; rows
    /// written before it was recorded had none).
    #[serde(default)]
    pub plan_work_per_frame: Option<usize>,
    /// Said Arrived (cane: reached) within 0.5 m of the goal.
    pub arrived: bool,
    /// Why the run ended.
    pub ended: String,
    /// True distance to the goal at the end, m.
    pub final_distance_m: f64,
    /// Collisions.
    pub collisions: u32,
    /// Time from the first cue to the end, s.
    pub time_s: f64,
    /// Walked, m.
    pub path_m: f64,
    /// Shortest free path, m.
    pub shortest_m: f64,
    /// Walked / shortest.
    pub path_ratio: f64,
    /// Walked / time, m/s.
    pub mean_speed_mps: f64,
    /// Cue changes.
    #[serde(default)]
    pub cue_changes: usize,
    /// Cue changes per minute.
    pub cue_changes_per_min: f64,
    /// Time under Stop & Scan, s.
    pub stop_scan_s: f64,
    /// Frames given Straight with a real obstacle close ahead.
    pub straight_toward_obstacle: usize,
    /// Frames the odometry lost.
    pub lost_frames: usize,
    /// Ground-truth obstacle cells near the walked path that map quality
    /// was judged on.
    #[serde(default)]
    pub obstacle_cells: usize,
    /// Obstacle cells near the path found (fraction).
    pub obstacle_found: f64,
    /// Seen free cells marked occupied (fraction).
    pub free_marked_occupied: f64,
    /// Final pose error, m.
    pub final_pose_error_m: f64,
    /// Largest pose error over the walk, m.
    #[serde(default)]
    pub max_pose_error_m: f64,
    /// Whole pipeline per frame, median, ms.
    pub frame_median_ms: f64,
    /// Whole pipeline per frame, 99th percentile, ms.
    pub frame_p99_ms: f64,
    /// Mapping + planning + cue per frame, median, ms.
    pub mapping_planning_cue_median_ms: f64,
}

impl TrialRow {
    /// The row of a finished run.
    pub fn of(spec: TrialSpec, r: &SimulationReport) -> TrialRow {
        TrialRow {
            building: r.building.clone(),
            spec,
            plan_work_per_frame: r.plan_work_per_frame,
            arrived: r.arrived,
            ended: r.ended.clone(),
            final_distance_m: r.final_distance_m,
            collisions: r.collisions,
            time_s: r.time_s,
            path_m: r.path_m,
            shortest_m: r.shortest_m,
            path_ratio: r.path_ratio,
            mean_speed_mps: r.mean_speed_mps,
            cue_changes: r.cue_changes,
            cue_changes_per_min: r.cue_changes_per_min,
            stop_scan_s: r.stop_scan_s,
            straight_toward_obstacle: r.straight_toward_obstacle,
            lost_frames: r.lost_frames,
            obstacle_cells: r.map_quality.obstacle_cells,
            obstacle_found: r.map_quality.obstacle_found,
            free_marked_occupied: r.map_quality.free_marked_occupied,
            final_pose_error_m: r.final_pose_error_m,
            max_pose_error_m: r.max_pose_error_m,
            frame_median_ms: r.frame_ms.median,
            frame_p99_ms: r.frame_ms.p99,
            mapping_planning_cue_median_ms: r.mapping_planning_cue_ms.median,
        }
    }
}

/// Up to `count` ordered (from, to) POI pairs of `level` with a walkable
/// path, in a fixed order of the names' hash: the same building always gives
/// the same pairs, spread over its POIs.
pub fn choose_pairs(
    building: &Building,
    level: i32,
    scene: &LevelScene,
    count: usize,
) -> Vec<(String, String)> {
    let pois: Vec<_> = building.pois.iter().filter(|p| p.level == level).collect();
    let mut pairs: Vec<(u64, usize, usize)> = Vec::new();
    for (i, a) in pois.iter().enumerate() {
        for (j, b) in pois.iter().enumerate() {
            if i != j {
                pairs.push((name_hash(&a.name, &b.name), i, j));
            }
        }
    }
    pairs.sort_unstable();
    pairs
        .into_iter()
        .filter(|&(_, i, j)| {
            scripted_path(scene, Vector2::from(pois[i].at), Vector2::from(pois[j].at)).is_ok()
        })
        .take(count)
        .map(|(_, i, j)| (pois[i].name.clone(), pois[j].name.clone()))
        .collect()
}

/// FNV-1a of the two names (a fixed order, independent of the platform).
fn name_hash(a: &str, b: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in a.bytes().chain([0xff]).chain(b.bytes()) {
        h ^= u64::from(byte);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// What [`run_trials`] hands back per trial: its row and the whole run (the
/// map, the trace), or why it could not run.
pub type TrialResult = Result<(TrialRow, closed_loop::Simulation)>;

/// Runs `specs` on `building`'s `level` with `jobs` threads; `done` is
/// called on the calling thread as each trial finishes, with its row and
/// the whole run (the map; the trace when `keep_trace`), or its error.
pub fn run_trials(
    building: &Building,
    level: &LevelScene,
    specs: &[TrialSpec],
    base: &SimulateOptions,
    jobs: usize,
    done: &mut dyn FnMut(&TrialSpec, TrialResult),
) {
    let next = AtomicUsize::new(0);
    let (send, receive) = std::sync::mpsc::channel();
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            let send = send.clone();
            let next = &next;
            s.spawn(move || {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(spec) = specs.get(k) else { break };
                    if send
                        .send((k, run_one(building, level, spec, base)))
                        .is_err()
                    {
                        break;
                    }
                }
            });
        }
        // The workers hold the only senders now: the loop ends with them.
        drop(send);
        for (k, result) in receive {
            done(&specs[k], result);
        }
    });
}

/// One trial.
fn run_one(
    building: &Building,
    level: &LevelScene,
    spec: &TrialSpec,
    base: &SimulateOptions,
) -> TrialResult {
    let from = building
        .find_poi(&spec.from)
        .ok_or_else(|| anyhow::anyhow!("no POI {:?} in {}", spec.from, building.name))?;
    let to = building
        .find_poi(&spec.to)
        .ok_or_else(|| anyhow::anyhow!("no POI {:?} in {}", spec.to, building.name))?;
    let opts = SimulateOptions {
        seed: spec.seed,
        guide: spec.guide,
        pose: spec.pose,
        ..base.clone()
    };
    let sim = closed_loop::simulate(
        &building.name,
        building.north_deg,
        level,
        (&from.name, Vector2::from(from.at)),
        (&to.name, Vector2::from(to.at)),
        &opts,
        Companions {
            share: None,
            vest: None,
            observer: None,
        },
        &mut |_, _| {},
    )?;
    Ok((TrialRow::of(spec.clone(), &sim.report), sim))
}

/// The trials of one building with one guide and pose source, summed up.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupSummary {
    /// Building name.
    pub building: String,
    /// Who guided.
    pub guide: Guide,
    /// Pose source.
    pub pose: PoseSource,
    /// Trials.
    pub trials: usize,
    /// Distinct start/goal pairs.
    pub pairs: usize,
    /// Trials that arrived, fraction.
    pub arrival: f64,
    /// Trials with no collision, fraction.
    pub collision_free: f64,
    /// Collisions over all trials.
    pub collisions: u32,
    /// Mean completion time of the trials that arrived, s.
    pub mean_time_arrived_s: f64,
    /// Mean of the trials' mean speeds, m/s.
    pub mean_speed_mps: f64,
    /// Mean walked / shortest.
    pub mean_path_ratio: f64,
    /// Trials within 1.2x the shortest path, fraction.
    pub path_within_1_2: f64,
    /// Cue changes per minute over all trials: all changes over all time
    /// (a mean of per-trial rates would let a 3 s trip's start weigh as
    /// much as a 60 s walk).
    pub cue_changes_per_min: f64,
    /// Frames given Straight toward a real obstacle, over all trials.
    pub straight_toward_obstacle: usize,
    /// Mean fraction of obstacle cells found.
    pub mean_obstacle_found: f64,
    /// Mean fraction of free cells marked occupied.
    pub mean_free_marked_occupied: f64,
    /// Median of the trials' median frame times, ms.
    pub frame_median_ms: f64,
    /// Largest of the trials' 99th-percentile frame times, ms.
    pub frame_p99_max_ms: f64,
    /// Median of the trials' mapping + planning + cue medians, ms.
    pub mapping_planning_cue_median_ms: f64,
}

/// Groups rows by (building, guide, pose), in first-seen order.
pub fn summarise(rows: &[TrialRow]) -> Vec<GroupSummary> {
    let mut keys: Vec<(String, Guide, PoseSource)> = Vec::new();
    for r in rows {
        let k = (r.building.clone(), r.spec.guide, r.spec.pose);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(building, guide, pose)| {
            let g: Vec<&TrialRow> = rows
                .iter()
                .filter(|r| r.building == building && r.spec.guide == guide && r.spec.pose == pose)
                .collect();
            let n = g.len() as f64;
            let frac = |f: &dyn Fn(&TrialRow) -> bool| g.iter().filter(|r| f(r)).count() as f64 / n;
            let mean = |f: &dyn Fn(&TrialRow) -> f64| g.iter().map(|r| f(r)).sum::<f64>() / n;
            let arrived: Vec<f64> = g.iter().filter(|r| r.arrived).map(|r| r.time_s).collect();
            let mut pairs: Vec<(&str, &str)> = g
                .iter()
                .map(|r| (r.spec.from.as_str(), r.spec.to.as_str()))
                .collect();
            pairs.sort_unstable();
            pairs.dedup();
            let medians: Vec<f64> = g.iter().map(|r| r.frame_median_ms).collect();
            let mpc: Vec<f64> = g.iter().map(|r| r.mapping_planning_cue_median_ms).collect();
            GroupSummary {
                building,
                guide,
                pose,
                trials: g.len(),
                pairs: pairs.len(),
                arrival: frac(&|r| r.arrived),
                collision_free: frac(&|r| r.collisions == 0),
                collisions: g.iter().map(|r| r.collisions).sum(),
                mean_time_arrived_s: if arrived.is_empty() {
                    f64::NAN
                } else {
                    arrived.iter().sum::<f64>() / arrived.len() as f64
                },
                mean_speed_mps: mean(&|r| r.mean_speed_mps),
                mean_path_ratio: mean(&|r| r.path_ratio),
                path_within_1_2: frac(&|r| r.path_ratio <= 1.2),
                cue_changes_per_min: 60.0 * g.iter().map(|r| r.cue_changes).sum::<usize>() as f64
                    / g.iter().map(|r| r.time_s).sum::<f64>().max(1e-9),
                straight_toward_obstacle: g.iter().map(|r| r.straight_toward_obstacle).sum(),
                mean_obstacle_found: mean(&|r| r.obstacle_found),
                mean_free_marked_occupied: mean(&|r| r.free_marked_occupied),
                frame_median_ms: crate::stats::Quantiles::of(&medians).median,
                frame_p99_max_ms: g.iter().map(|r| r.frame_p99_ms).fold(0.0, f64::max),
                mapping_planning_cue_median_ms: crate::stats::Quantiles::of(&mpc).median,
            }
        })
        .collect()
}

/// The summaries as a Markdown table (the targets in the header).
pub fn markdown(summaries: &[GroupSummary]) -> String {
    let mut s = String::from(
        "| building | guide | pose | trials (pairs) | arrived (100 %) | collision-free (100 %) | collisions | \
         time when arrived | mean speed (>= 0.6 m/s) | path / shortest (<= 1.2) | cue changes/min (< 12) | \
         Straight toward an obstacle | obstacles found (>= 98 %) | free marked occupied (<= 2 %) | \
         frame median / worst p99 | mapping+planning+cue median (<= 2 ms) |\n",
    );
    s.push_str(&"| --- ".repeat(16));
    s.push_str("|\n");
    for g in summaries {
        let system = g.guide == Guide::System;
        let or_dash = |text: String| if system { text } else { "-".into() };
        s.push_str(&format!(
            "| {} | {} | {} | {} ({}) | {:.0} % | {:.0} % | {} | {} | {:.2} m/s | {:.2} ({:.0} % within 1.2) | {} | {} | {} | {} | {} | {} |\n",
            g.building,
            g.guide.name(),
            g.pose.name(),
            g.trials,
            g.pairs,
            100.0 * g.arrival,
            100.0 * g.collision_free,
            g.collisions,
            if g.mean_time_arrived_s.is_finite() {
                format!("{:.1} s", g.mean_time_arrived_s)
            } else {
                "-".into()
            },
            g.mean_speed_mps,
            g.mean_path_ratio,
            100.0 * g.path_within_1_2,
            or_dash(format!("{:.1}", g.cue_changes_per_min)),
            or_dash(g.straight_toward_obstacle.to_string()),
            or_dash(format!("{:.1} %", 100.0 * g.mean_obstacle_found)),
            or_dash(format!("{:.2} %", 100.0 * g.mean_free_marked_occupied)),
            or_dash(format!("{:.2} / {:.1} ms", g.frame_median_ms, g.frame_p99_max_ms)),
            or_dash(format!("{:.2} ms", g.mapping_planning_cue_median_ms)),
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(name: &str) -> Building {
        wayfinder_api::samples::load(name)
            .expect("a sample")
            .expect("valid")
    }

    fn row(guide: Guide, from: &str, seed: u64, arrived: bool, collisions: u32) -> TrialRow {
        TrialRow {
            building: "B".into(),
            spec: TrialSpec {
                from: from.into(),
                to: "G".into(),
                seed,
                guide,
                pose: PoseSource::Estimated,
            },
            plan_work_per_frame: None,
            arrived,
            ended: "arrived".into(),
            final_distance_m: 0.2,
            collisions,
            time_s: 10.0 * seed as f64,
            path_m: 12.0,
            shortest_m: 10.0,
            path_ratio: 1.0 + 0.1 * seed as f64,
            mean_speed_mps: 0.5 + 0.1 * seed as f64,
            cue_changes: 2 * seed as usize,
            cue_changes_per_min: 12.0 / 10.0,
            stop_scan_s: 0.0,
            straight_toward_obstacle: seed as usize,
            lost_frames: 0,
            obstacle_cells: 100,
            obstacle_found: 0.9,
            free_marked_occupied: 0.01,
            final_pose_error_m: 0.1,
            max_pose_error_m: 0.2,
            frame_median_ms: seed as f64,
            frame_p99_ms: 10.0 * seed as f64,
            mapping_planning_cue_median_ms: 0.5 * seed as f64,
        }
    }

    #[test]
    fn summaries_count_each_guide_apart() {
        let rows = [
            row(Guide::System, "A", 1, true, 0),
            row(Guide::System, "A", 2, true, 2),
            row(Guide::System, "C", 3, false, 0),
            row(Guide::Cane, "A", 1, false, 10),
        ];
        let s = summarise(&rows);
        assert_eq!(s.len(), 2);
        let sys = &s[0];
        assert_eq!((sys.guide, sys.trials, sys.pairs), (Guide::System, 3, 2));
        assert!((sys.arrival - 2.0 / 3.0).abs() < 1e-12);
        assert!((sys.collision_free - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(sys.collisions, 2);
        // Time is averaged over the trials that arrived only.
        assert!((sys.mean_time_arrived_s - 15.0).abs() < 1e-12);
        assert!((sys.mean_speed_mps - 0.7).abs() < 1e-12);
        // Ratios 1.1, 1.2, 1.3: two within 1.2.
        assert!((sys.path_within_1_2 - 2.0 / 3.0).abs() < 1e-9);
        assert_eq!(sys.straight_toward_obstacle, 6);
        // 12 changes in 60 s.
        assert!((sys.cue_changes_per_min - 12.0).abs() < 1e-9);
        assert_eq!(sys.frame_median_ms, 2.0);
        assert_eq!(sys.frame_p99_max_ms, 30.0);
        let cane = &s[1];
        assert_eq!((cane.trials, cane.arrival, cane.collisions), (1, 0.0, 10));
        assert!(cane.mean_time_arrived_s.is_nan());
        let table = markdown(&s);
        assert_eq!(table.lines().count(), 4, "{table}");
        assert!(
            table.contains("| B | cane | estimated | 1 (1) | 0 % | 0 % | 10 | - |"),
            "{table}"
        );
    }

    #[test]
    fn pairs_are_fixed_distinct_and_walkable() {
        let building = sample("office");
        let scene = LevelScene::new(&building.levels[0]);
        let pairs = choose_pairs(&building, 0, &scene, 20);
        assert_eq!(pairs.len(), 20);
        assert_eq!(pairs, choose_pairs(&building, 0, &scene, 20));
        let mut unique = pairs.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), 20);
        assert!(pairs.iter().all(|(a, b)| a != b));
        // More than a handful of different starts: spread over the building.
        let mut starts: Vec<&String> = pairs.iter().map(|p| &p.0).collect();
        starts.sort();
        starts.dedup();
        assert!(starts.len() >= 8, "{starts:?}");
        // A building with fewer pairs gives all of them.
        let course = sample("mobility-course");
        let scene = LevelScene::new(&course.levels[0]);
        assert_eq!(choose_pairs(&course, 0, &scene, 50).len(), 20);
    }
}
