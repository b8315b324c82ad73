//! Faults the wearable must survive, in the closed loop (issue 7): frames
//! dropped or late, a burst of blurred frames, the vest unplugged mid-walk
//! (a real pseudo-terminal). Whatever happens, the walker is never told
//! Straight while the system is unsure (tracking lost, no fresh cue, vest
//! down), nor Straight toward a real obstacle (ground truth, within the
//! proximity distance ahead of the body).

use std::ops::ControlFlow;
use std::sync::Arc;

use nalgebra::Vector2;
use wayfinder_api::Cue;
use wayfinder_edge::guidance::StopReason;
use wayfinder_edge::live::cues::LiveCues;
use wayfinder_edge::odometry::TrackingState;
use wayfinder_edge::sim::closed_loop::{
    self, Companions, Faults, SimulateOptions, Simulation, WalkFrame, WalkObserver,
};
use wayfinder_edge::vest::emulator::{Received, VestEmulator};
use wayfinder_edge::vest::link::{Vest, VestState};

fn walk(from: &str, to: &str, opts: &SimulateOptions, companions: Companions<'_>) -> Simulation {
    let building = wayfinder_edge::cli::load_building("office").expect("sample");
    let level = wayfinder_edge::cli::level_scene(&building, Some(0)).expect("level 0");
    let (a, b) = (
        building.find_poi(from).expect("from"),
        building.find_poi(to).expect("to"),
    );
    closed_loop::simulate(
        &building.name,
        building.north_deg,
        &level,
        (&a.name, Vector2::from(a.at)),
        (&b.name, Vector2::from(b.at)),
        opts,
        companions,
        &mut |_, _| {},
    )
    .expect("walk")
}

fn with(faults: Faults) -> SimulateOptions {
    SimulateOptions {
        faults,
        ..SimulateOptions::default()
    }
}

/// Straight never felt while tracking is lost (the trace's cue is the
/// pipeline's, which is what the walker feels without a vest).
fn never_straight_when_lost(sim: &Simulation) {
    let bad = sim
        .report
        .trace
        .iter()
        .filter(|f| f.tracking == TrackingState::Lost && f.cue != Cue::StopScan)
        .count();
    assert_eq!(
        bad, 0,
        "a cue other than Stop & Scan while tracking was lost"
    );
}

/// No Straight while the system was unsure (lost tracking, no fresh cue),
/// and none toward a real obstacle.
fn sure_or_stopped(sim: &Simulation) {
    never_straight_when_lost(sim);
    let r = &sim.report;
    assert_eq!(r.straight_while_unsure, 0, "Straight while unsure");
    let toward: Vec<f64> = r
        .trace
        .iter()
        .filter(|f| f.straight_toward_obstacle)
        .map(|f| f.t_s)
        .collect();
    assert_eq!(
        r.straight_toward_obstacle, 0,
        "Straight toward an obstacle at {toward:?} s"
    );
    eprintln!(
        "{} -> {}: {} dropped, {} late, {} blurred; {} watchdog stops; Straight toward an obstacle on {} frames (walking toward one on {}), {} collisions",
        r.from,
        r.to,
        r.dropped_frames,
        r.late_frames,
        r.blurred_frames,
        r.watchdog_stops,
        r.straight_toward_obstacle,
        r.walking_toward_obstacle,
        r.collisions
    );
}

#[test]
fn dropped_and_late_frames_still_get_there_and_never_say_straight_unsure() {
    let sim = walk(
        "Kitchen",
        "Restroom",
        &with(Faults {
            drop_fraction: 0.2,
            late_fraction: 0.1,
            late_s: 0.2,
            blur: None,
        }),
        Companions::default(),
    );
    let r = &sim.report;
    assert!(
        r.dropped_frames > 50 && r.late_frames > 20,
        "faults injected: {} dropped, {} late",
        r.dropped_frames,
        r.late_frames
    );
    assert!(
        r.arrived,
        "{}: {:.2} m from the goal",
        r.ended, r.final_distance_m
    );
    sure_or_stopped(&sim);
}

#[test]
fn frames_later_than_the_watchdog_withdraw_the_cue() {
    // A third of the frames 400 ms late: cues that old are stale, and the
    // gaps they leave are filled with Stop & Scan. A late frame holds the
    // frames behind it, so the cues are that late most of the time, and
    // nearly every Straight is withdrawn: the user is held where they
    // stand (turning on the spot), never walked on a stale Straight, and
    // touches nothing. (Until turns from rest were on the spot, the user
    // got there on the turns' arcs alone, which no cue asked for.)
    let sim = walk(
        "Kitchen",
        "Fridge",
        &with(Faults {
            drop_fraction: 0.0,
            late_fraction: 0.3,
            late_s: 0.4,
            blur: None,
        }),
        Companions::default(),
    );
    let r = &sim.report;
    assert!(
        r.watchdog_stops > 100,
        "the watchdog acted {} times on {} late frames",
        r.watchdog_stops,
        r.late_frames
    );
    sure_or_stopped(&sim);
    assert_eq!(r.collisions, 0, "collisions");
}

#[test]
fn a_burst_of_blurred_frames_loses_tracking_stops_the_user_and_recovers() {
    let sim = walk(
        "Kitchen",
        "Restroom",
        &with(Faults {
            drop_fraction: 0.0,
            late_fraction: 0.0,
            late_s: 0.0,
            blur: Some((3.0, 1.0)),
        }),
        Companions::default(),
    );
    let r = &sim.report;
    assert!(r.blurred_frames >= 25, "{} blurred", r.blurred_frames);
    assert!(
        r.lost_frames > 0,
        "tracking was not lost on {} blurred frames",
        r.blurred_frames
    );
    let lost_stop = r
        .stop_scan_by_reason_s
        .iter()
        .find(|(why, _)| *why == StopReason::TrackingLost)
        .map_or(0.0, |e| e.1);
    assert!(
        lost_stop > 0.0,
        "no Stop & Scan for tracking lost: {:?}",
        r.stop_scan_by_reason_s
    );
    never_straight_when_lost(&sim);
    // Recovery: tracking comes back and the walk ends at the goal.
    let last_lost = r
        .trace
        .iter()
        .rposition(|f| f.tracking == TrackingState::Lost)
        .expect("lost frames");
    assert!(
        r.trace[last_lost..]
            .iter()
            .any(|f| f.tracking == TrackingState::Ok),
        "tracking never recovered"
    );
    assert!(
        r.arrived,
        "{}: {:.2} m from the goal",
        r.ended, r.final_distance_m
    );
    sure_or_stopped(&sim);
}

/// Unplugs the vest (its pty and the path to it vanish) at walk time
/// `unplug_s` and plugs a new one in at `replug_s`; records what the
/// walker felt meanwhile.
struct Unplugger {
    link: std::path::PathBuf,
    vest: Arc<Vest>,
    emulator: Option<VestEmulator>,
    unplug_s: f64,
    replug_s: f64,
    unplugged: bool,
    replugged: bool,
    was_down: bool,
    /// Frames felt while the vest was not connected, and of those, the
    /// ones that were not Stop & Scan.
    felt_while_down: (usize, usize),
    /// Frames felt connected again after the replug.
    felt_after: usize,
}

impl WalkObserver for Unplugger {
    fn frame(&mut self, f: &WalkFrame<'_>) -> ControlFlow<()> {
        if !self.unplugged && f.t_s >= self.unplug_s {
            self.unplugged = true;
            std::fs::remove_file(&self.link).expect("unplug");
            self.emulator = None;
        }
        if self.unplugged && !self.replugged && f.t_s >= self.replug_s {
            self.replugged = true;
            let emu = VestEmulator::start(Box::new(|_: &Received| {})).expect("a new vest");
            std::os::unix::fs::symlink(emu.path(), &self.link).expect("replug");
            self.emulator = Some(emu);
        }
        // Down on this frame and the one before (the cue of the frame on
        // which the driver notices may have gone out just before).
        let down = self.vest.state() != VestState::Connected;
        if down && self.was_down {
            self.felt_while_down.0 += 1;
            self.felt_while_down.1 += usize::from(f.felt != Cue::StopScan);
        } else if !down && self.replugged {
            self.felt_after += 1;
        }
        self.was_down = down;
        ControlFlow::Continue(())
    }
}

#[test]
fn the_vest_unplugged_mid_walk_stops_the_user_until_it_is_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    let link = dir.path().join("vest");
    let first = VestEmulator::start(Box::new(|_: &Received| {})).expect("emulator on a pty");
    std::os::unix::fs::symlink(first.path(), &link).expect("plug");
    let vest = Arc::new(Vest::open(link.to_str().expect("utf-8")));
    let mut cues = LiveCues::new(Some(vest.clone()), 1.0);
    let mut watch = Unplugger {
        link: link.clone(),
        vest: vest.clone(),
        emulator: Some(first),
        unplug_s: 4.0,
        replug_s: 7.0,
        unplugged: false,
        replugged: false,
        was_down: false,
        felt_while_down: (0, 0),
        felt_after: 0,
    };
    let sim = walk(
        "Kitchen",
        "Restroom",
        &SimulateOptions::default(),
        Companions {
            share: None,
            vest: Some(&mut cues),
            observer: Some(&mut watch),
        },
    );
    let r = &sim.report;
    assert!(
        watch.replugged,
        "the walk ended before the replug ({})",
        r.ended
    );
    assert!(watch.felt_while_down.0 > 0, "the vest was never seen down");
    assert_eq!(
        watch.felt_while_down.1, 0,
        "cues other than Stop & Scan while the vest was down"
    );
    assert!(cues.withheld > 0);
    assert!(
        watch.felt_after > 0,
        "the vest never came back: {:?}",
        vest.status()
    );
    assert!(vest.status().openings >= 2, "{:?}", vest.status());
    assert!(
        r.arrived,
        "{}: {:.2} m from the goal",
        r.ended, r.final_distance_m
    );
    sure_or_stopped(&sim);
}
