//! The live wearable: one navigation at a time on a worker thread that owns
//! the frame [`Source`], with the status and events the phone reads.
//!
//! A navigation request is checked and resolved (building, POIs) before it
//! is accepted, so every refusal is immediate and fit to be read aloud;
//! the worker then guides the trip, paced to the wall clock, and the
//! observer turns each frame into status, cue events and spoken messages.

use std::borrow::Cow;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, mpsc};
use std::time::Duration;

use tokio::sync::broadcast;
use wayfinder_api::Cue;
use wayfinder_api::catalog::{BuildingRecord, PoiRecord};

use super::Refused;
use super::catalogue::{BuildingRef, Catalogue};
use super::cues::LiveCues;
use super::source::{Source, Trip, TripOutcome};
use super::speech::{HELP_AFTER_S, Said, message};
use super::status::{CueName, Event, NavState, NavigationStatus, TrackingHealth, VestInfo};
use crate::odometry::TrackingState;
use crate::sim::closed_loop::{Companions, MapShare, WalkFrame, WalkObserver};
use crate::sync::link::{LinkConfig, SharedMapLink};
use crate::vest::link::{Vest, VestState};

/// The walking speed an estimated time to go assumes, m/s (a blind user
/// following cues; the simulator's walker goes 0.6-1.0).
pub const ETA_SPEED_MPS: f64 = 0.7;

/// How the wearable runs.
pub struct WearableConfig {
    /// Where buildings and POIs come from.
    pub catalogue: Catalogue,
    /// The haptic vest's serial port.
    pub vest: Option<String>,
    /// This wearable's id in the shared map's keys.
    pub device_id: String,
    /// Source seconds per wall-clock second (1: real time).
    pub speed: f64,
    /// Where each trip's report and map picture are written (None: not
    /// written).
    pub out: Option<PathBuf>,
    /// Share the map with the servers during trips (needs servers).
    pub share_map: bool,
}

impl WearableConfig {
    /// The wearable of one building file without servers: no vest, no
    /// map sharing, nothing written, at `speed` times real time.
    pub fn local(building: &wayfinder_api::Building, speed: f64) -> WearableConfig {
        WearableConfig {
            catalogue: Catalogue::local(building),
            vest: None,
            device_id: "wearable".into(),
            speed,
            out: None,
            share_map: false,
        }
    }
}

/// `POST /v1/navigation`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize, utoipa::ToSchema)]
pub struct NavigationRequest {
    /// The building: its id or name (default: the one chosen last, or the
    /// only one there is).
    #[serde(default)]
    pub building: Option<BuildingRef>,
    /// Where the user stands now: a POI's name or alias ("Room 101C").
    pub from: String,
    /// Where they go: a POI's name or alias, or a unique part of one
    /// ("printer").
    pub to: String,
}

/// The end of the last trip, for whoever started it.
pub struct Finished {
    /// The trip.
    pub trip: Trip,
    /// Its outcome, or why it failed.
    pub outcome: Result<TripOutcome, String>,
    /// Where its report and map were written.
    pub written: Vec<PathBuf>,
}

struct Inner {
    catalogue: Catalogue,
    status: Mutex<NavigationStatus>,
    events: broadcast::Sender<Event>,
    cancel: AtomicBool,
    chosen: Mutex<Option<BuildingRecord>>,
    vest: Option<Arc<Vest>>,
    finished: Mutex<Option<Finished>>,
    /// The building the source is bound to.
    source_building: Option<String>,
}

/// The wearable. Cheap to clone (a handle); its worker thread ends when
/// the last handle is dropped (after the trip in progress).
#[derive(Clone)]
pub struct Wearable {
    inner: Arc<Inner>,
    trips: mpsc::Sender<Trip>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Wearable {
    /// Starts the wearable on `source` (its worker thread, the vest).
    pub fn start(source: Box<dyn Source>, config: WearableConfig) -> Wearable {
        let vest = config.vest.as_deref().map(|p| Arc::new(Vest::open(p)));
        let (events, _) = broadcast::channel(256);
        let (trips, rx) = mpsc::channel();
        let status = NavigationStatus {
            state: NavState::Idle,
            building_id: None,
            building: None,
            from: None,
            to: None,
            cue: None,
            stop_reason: None,
            distance_m: None,
            eta_s: None,
            tracking: None,
            vest: vest_info(vest.as_deref()),
            last_message: None,
            elapsed_s: 0.0,
            source: source.describe(),
            offline: false,
        };
        let chosen = config.catalogue.only_building().cloned();
        let inner = Arc::new(Inner {
            catalogue: config.catalogue,
            status: Mutex::new(status),
            events,
            cancel: AtomicBool::new(false),
            chosen: Mutex::new(chosen),
            vest,
            finished: Mutex::new(None),
            source_building: source.only_building().map(str::to_string),
        });
        let worker = Worker {
            inner: inner.clone(),
            source,
            device_id: config.device_id,
            speed: config.speed,
            out: config.out,
            share_map: config.share_map,
            trips_done: 0,
        };
        std::thread::Builder::new()
            .name("navigation".into())
            .spawn(move || worker.run(rx))
            .expect("spawn the navigation thread");
        Wearable { inner, trips }
    }

    /// The catalogue.
    pub fn catalogue(&self) -> &Catalogue {
        &self.inner.catalogue
    }

    /// The status now.
    pub fn status(&self) -> NavigationStatus {
        let mut s = lock(&self.inner.status).clone();
        s.vest = vest_info(self.inner.vest.as_deref());
        s
    }

    /// Events from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<Event> {
        self.inner.events.subscribe()
    }

    /// Remembers `building` as the one the user is in.
    pub fn choose(&self, building: BuildingRecord) {
        *lock(&self.inner.chosen) = Some(building);
    }

    /// The end of the last trip, once (None while none has ended since).
    pub fn take_finished(&self) -> Option<Finished> {
        lock(&self.inner.finished).take()
    }

    /// Starts a navigation; the status it starts with.
    pub async fn navigate(&self, req: &NavigationRequest) -> Result<NavigationStatus, Refused> {
        self.refuse_if_running()?;
        let (building, offline) = match &req.building {
            Some(b) => {
                let found = self.inner.catalogue.building(b).await?;
                (found.value, found.offline)
            }
            None => match lock(&self.inner.chosen).clone() {
                Some(b) => (b, false),
                None => {
                    return Err(Refused::bad(
                        "No building chosen. Say which building you are in first.",
                    ));
                }
            },
        };
        if let Some(only) = &self.inner.source_building
            && !only.eq_ignore_ascii_case(&building.name)
        {
            return Err(Refused::conflict(format!(
                "This wearable simulates {only}; it cannot walk in {}.",
                building.name
            )));
        }
        let pois = self.inner.catalogue.pois(building.id, "").await?;
        let from = pick_poi(&pois.value, &req.from, &building.name, "start")?;
        let to = pick_poi(&pois.value, &req.to, &building.name, "destination")?;
        if from.id == to.id {
            return Err(Refused::bad(format!("You are already at {}.", to.name)));
        }
        if from.level != to.level {
            return Err(Refused::unprocessable(format!(
                "{} is on level {} and {} on level {}. Trips between levels are not supported yet.",
                from.name, from.level, to.name, to.level
            )));
        }
        let trip = Trip {
            building: building.clone(),
            from: from.clone(),
            to: to.clone(),
        };
        {
            let mut s = lock(&self.inner.status);
            running_refusal(&s)?;
            // The worker waits for this lock before it says anything.
            self.inner.cancel.store(false, Ordering::SeqCst);
            *lock(&self.inner.finished) = None;
            self.trips.send(trip).map_err(|_| {
                Refused::unavailable("The navigation thread has stopped. Restart the wearable.")
            })?;
            s.state = NavState::Initialising;
            s.building_id = Some(building.id);
            s.building = Some(building.name.clone());
            s.from = Some(from.name.clone());
            s.to = Some(to.name.clone());
            s.cue = None;
            s.stop_reason = None;
            s.distance_m = None;
            s.eta_s = None;
            s.tracking = None;
            s.elapsed_s = 0.0;
            s.offline = offline || pois.offline;
            // Said before the worker can say anything of this trip: it
            // waits for the status lock held here.
            let text: Cow<'static, str> = format!("Going from {} to {}", from.name, to.name).into();
            s.last_message = Some(text.clone());
            let _ = self.inner.events.send(Event::State {
                state: NavState::Initialising,
            });
            let _ = self.inner.events.send(Event::Message { text });
        }
        self.choose(building);
        Ok(self.status())
    }

    fn refuse_if_running(&self) -> Result<(), Refused> {
        running_refusal(&lock(&self.inner.status))
    }

    /// The observer a [`Source`] reports frames of a trip to `to` to (the
    /// worker makes one per trip; a camera driver's own loop can too).
    pub fn observer(&self, to: &str) -> LiveObserver {
        LiveObserver::new(self.inner.clone(), to)
    }

    /// Stops the running navigation; the status after.
    pub fn stop(&self) -> Result<NavigationStatus, Refused> {
        if !lock(&self.inner.status).state.running() {
            return Err(Refused::conflict("No navigation is running."));
        }
        self.inner.cancel.store(true, Ordering::SeqCst);
        Ok(self.status())
    }
}

fn running_refusal(s: &NavigationStatus) -> Result<(), Refused> {
    if s.state.running() {
        return Err(Refused::conflict(format!(
            "A navigation to {} is already running. Stop it first.",
            s.to.as_deref().unwrap_or("somewhere")
        )));
    }
    Ok(())
}

fn say(inner: &Inner, text: Cow<'static, str>) {
    lock(&inner.status).last_message = Some(text.clone());
    let _ = inner.events.send(Event::Message { text });
}

fn set_state(inner: &Inner, state: NavState) {
    lock(&inner.status).state = state;
    let _ = inner.events.send(Event::State { state });
}

/// A POI by what the user said: an exact name or alias, else the only
/// (or clearly best) match.
fn pick_poi<'a>(
    pois: &'a [PoiRecord],
    said: &str,
    building: &str,
    role: &str,
) -> Result<&'a PoiRecord, Refused> {
    let said = said.trim();
    if said.is_empty() {
        return Err(Refused::bad(format!(
            "Say the {role}: a place in {building}."
        )));
    }
    let ranked = super::catalogue::rank_poi_refs(pois, said);
    let exact = |p: &PoiRecord| {
        p.name.eq_ignore_ascii_case(said) || p.aliases.iter().any(|a| a.eq_ignore_ascii_case(said))
    };
    match ranked.as_slice() {
        [] => {
            let names: Vec<&str> = pois.iter().map(|p| p.name.as_str()).collect();
            Err(Refused::not_found(format!(
                "There is no place called {said} in {building}. Places: {}.",
                names.join(", ")
            )))
        }
        [first, ..] if exact(first) || ranked.len() == 1 => Ok(first),
        many => Err(Refused::bad(format!(
            "{said} could be {}. Say which one.",
            many.iter()
                .take(5)
                .map(|p| p.name.as_str())
                .collect::<Vec<_>>()
                .join(", or ")
        ))),
    }
}

fn vest_info(vest: Option<&Vest>) -> VestInfo {
    match vest {
        None => VestInfo {
            state: "none",
            path: None,
            battery_pct: None,
        },
        Some(v) => {
            let s = v.status();
            VestInfo {
                state: match s.state {
                    VestState::Connected => "connected",
                    VestState::Unresponsive => "unresponsive",
                    VestState::Gone => "gone",
                },
                path: Some(s.path),
                battery_pct: s.battery_pct,
            }
        }
    }
}

struct Worker {
    inner: Arc<Inner>,
    source: Box<dyn Source>,
    device_id: String,
    speed: f64,
    out: Option<PathBuf>,
    share_map: bool,
    trips_done: usize,
}

impl Worker {
    fn run(mut self, trips: mpsc::Receiver<Trip>) {
        while let Ok(trip) = trips.recv() {
            self.trip(trip);
        }
    }

    fn trip(&mut self, trip: Trip) {
        let inner = self.inner.clone();
        let mut link = match (self.share_map, inner.catalogue.endpoints()) {
            (true, endpoints) if !endpoints.is_empty() && trip.building.id > 0 => {
                let mut cfg = LinkConfig::new(
                    endpoints.to_vec(),
                    trip.building.id,
                    trip.from.level,
                    &self.device_id,
                );
                cfg.cache_root = inner.catalogue.cache_root().map(|p| p.to_path_buf());
                match SharedMapLink::open(cfg) {
                    Ok(l) => Some(l),
                    Err(e) => {
                        tracing::warn!("shared map off for this trip: {e:#}");
                        None
                    }
                }
            }
            _ => None,
        };
        let mut cues = LiveCues::new(inner.vest.clone(), self.speed);
        let mut observer = LiveObserver::new(inner.clone(), &trip.to.name);
        let outcome = self.source.guide(
            &trip,
            Companions {
                share: link.as_mut().map(|l| l as &mut dyn MapShare),
                vest: Some(&mut cues),
                observer: Some(&mut observer),
            },
        );
        let mut outcome = outcome.map_err(|e| format!("{e:#}"));
        if let (Some(link), Ok(o)) = (link, outcome.as_mut())
            && let Some(nav) = o.navigator.as_mut()
        {
            let r = link.finish(nav, Duration::from_secs(3));
            if let Some(obj) = o.report.as_object_mut() {
                obj.insert("uploaded_tiles".into(), r.uploaded_tiles.into());
                obj.insert("sync".into(), serde_json::to_value(&r).unwrap_or_default());
            }
        }
        let cancelled = inner.cancel.load(Ordering::SeqCst);
        let (state, text) = match &outcome {
            Ok(o) if o.arrived => (NavState::Arrived, None),
            Ok(_) if cancelled => (NavState::Stopped, Some("Navigation stopped".to_string())),
            Ok(o) => (
                NavState::Failed,
                Some(format!(
                    "Navigation ended: {}. Please stop and ask for help.",
                    o.ended
                )),
            ),
            Err(e) => (NavState::Failed, Some(format!("Navigation failed: {e}"))),
        };
        self.trips_done += 1;
        let written = self.write(&outcome);
        {
            let mut s = lock(&inner.status);
            if state != NavState::Arrived {
                s.cue = Some(CueName::StopScan);
            }
        }
        if let Some(text) = text {
            say(&inner, text.into());
        }
        *lock(&inner.finished) = Some(Finished {
            trip,
            outcome,
            written,
        });
        set_state(&inner, state);
    }

    fn write(&self, outcome: &Result<TripOutcome, String>) -> Vec<PathBuf> {
        let (Some(dir), Ok(o)) = (&self.out, outcome) else {
            return Vec::new();
        };
        let mut written = Vec::new();
        if let Err(e) = std::fs::create_dir_all(dir) {
            tracing::warn!("cannot create {}: {e}", dir.display());
            return written;
        }
        let report = dir.join(format!("trip-{}-report.json", self.trips_done));
        match serde_json::to_vec_pretty(&o.report).map(|b| std::fs::write(&report, b)) {
            Ok(Ok(())) => written.push(report),
            _ => tracing::warn!("cannot write {}", report.display()),
        }
        if let Some(map) = &o.map {
            let path = dir.join(format!("trip-{}-map.png", self.trips_done));
            match map.save(&path) {
                Ok(()) => written.push(path),
                Err(e) => tracing::warn!("cannot write {}: {e}", path.display()),
            }
        }
        written
    }
}

/// Turns each frame into the status, cue events and spoken messages
/// ([`Wearable::observer`]); allocates nothing per frame (a message only
/// on a change of what the user feels, and only "Arrived at ..." names
/// anything).
pub struct LiveObserver {
    inner: Arc<Inner>,
    to: String,
    last: Option<Said>,
    started: bool,
    /// Since when the user has felt Stop & Scan, s, and whether help was
    /// asked for in this stop.
    stopped_since: Option<(f64, bool)>,
}

impl LiveObserver {
    fn new(inner: Arc<Inner>, to: &str) -> LiveObserver {
        LiveObserver {
            inner,
            to: to.to_string(),
            last: None,
            started: false,
            stopped_since: None,
        }
    }

    fn said(&mut self, said: Said, cue: Cue, t_s: f64) {
        if self.last == Some(said) {
            return;
        }
        let cue_changed = self.last.map(said_cue) != Some(cue);
        self.last = Some(said);
        if cue_changed {
            let _ = self.inner.events.send(Event::Cue {
                cue: cue.into(),
                t_s,
            });
        }
        say(&self.inner, message(said, &self.to));
    }

    fn control(&self) -> ControlFlow<()> {
        if self.inner.cancel.load(Ordering::SeqCst) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

fn said_cue(s: Said) -> Cue {
    match s {
        Said::Cue(c, _) => c,
        Said::VestDown | Said::LookAround | Said::AskForHelp => Cue::StopScan,
    }
}

impl WalkObserver for LiveObserver {
    fn initialising(&mut self, t_s: f64, why: &str) -> ControlFlow<()> {
        tracing::info!("initialising: {why}");
        {
            let mut s = lock(&self.inner.status);
            s.cue = Some(CueName::StopScan);
            s.stop_reason = Some(why.to_string().into());
            s.elapsed_s = t_s;
        }
        self.said(Said::LookAround, Cue::StopScan, t_s);
        self.control()
    }

    fn frame(&mut self, f: &WalkFrame<'_>) -> ControlFlow<()> {
        if !self.started {
            self.started = true;
            set_state(&self.inner, NavState::Navigating);
        }
        let said = if f.felt == Cue::StopScan && f.out.cue != Cue::StopScan {
            Said::VestDown
        } else {
            Said::Cue(
                f.felt,
                if f.felt == Cue::StopScan {
                    f.out.stop
                } else {
                    None
                },
            )
        };
        {
            let mut s = lock(&self.inner.status);
            s.cue = Some(f.felt.into());
            s.stop_reason = match said {
                Said::VestDown => Some("the vest is not connected".into()),
                Said::Cue(Cue::StopScan, r) => r.map(|r| r.spoken().into()),
                _ => None,
            };
            s.distance_m = f.out.path_m;
            s.eta_s = f.out.path_m.map(|d| d / ETA_SPEED_MPS);
            s.tracking = Some(TrackingHealth {
                state: match f.out.tracking {
                    TrackingState::Ok => "ok",
                    TrackingState::Degraded => "degraded",
                    TrackingState::Lost => "lost",
                },
                inliers: f.out.health.inliers,
                reprojection_px: f.out.health.reprojection_px,
            });
            s.elapsed_s = f.t_s;
        }
        self.said(said, f.felt, f.t_s);
        // A long stop: the system cannot find a way on; the user is told
        // to get help, once per stop.
        if f.felt == Cue::StopScan {
            let (since, asked) = self.stopped_since.get_or_insert((f.t_s, false));
            if !*asked && f.t_s - *since >= HELP_AFTER_S {
                *asked = true;
                say(&self.inner, message(Said::AskForHelp, &self.to));
            }
        } else {
            self.stopped_since = None;
        }
        self.control()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::guidance::StopReason;
    use crate::live::source::SimSource;
    use crate::navigator::{NavOutput, NavTimes};
    use crate::odometry::Health;

    fn output(cue: Cue, stop: Option<StopReason>) -> NavOutput {
        NavOutput {
            cue,
            stop,
            pose: nalgebra::Isometry3::identity(),
            tracking: TrackingState::Ok,
            health: Health {
                state: TrackingState::Ok,
                features: 300,
                matches: 200,
                inliers: 150,
                reprojection_px: 0.5,
                new_keyframe: false,
            },
            waypoint: None,
            new_waypoint: false,
            path_cost_m: None,
            path_m: None,
            expanded: 0,
            repair_pending: false,
            body_heading_rad: 0.0,
            times: NavTimes::default(),
        }
    }

    #[test]
    fn a_long_stop_asks_for_help_once_and_cues_are_spoken_on_change() {
        let office = crate::cli::load_building("office").expect("sample");
        let w = Wearable::start(
            Box::new(SimSource::new(
                office.clone(),
                "office",
                1,
                Default::default(),
            )),
            WearableConfig::local(&office, 1.0),
        );
        let mut events = w.subscribe();
        let mut o = w.observer("Kitchen");
        let mut feed = |t_s: f64, cue: Cue, stop: Option<StopReason>| {
            let out = output(cue, stop);
            let f = WalkFrame {
                t_s,
                out: &out,
                felt: cue,
            };
            assert!(o.frame(&f).is_continue());
        };
        // A stop of 2.5 x the help delay at 30 Hz: asked once, not every
        // HELP_AFTER_S.
        let stop_s = 2.5 * HELP_AFTER_S;
        feed(0.0, Cue::Straight, None);
        for i in 0..=(stop_s * 30.0) as usize {
            feed(
                0.1 + i as f64 / 30.0,
                Cue::StopScan,
                Some(StopReason::NoPath),
            );
        }
        feed(stop_s + 1.0, Cue::TurnLeft, None);
        let mut said = Vec::new();
        while let Ok(e) = events.try_recv() {
            if let Event::Message { text } = e {
                said.push(text.to_string());
            }
        }
        assert_eq!(
            said,
            [
                "Go straight",
                "No way found, stop and scan",
                "Still no safe way on. Please ask someone nearby for help",
                "Turn left"
            ]
        );
        assert_eq!(w.status().cue, Some(CueName::TurnLeft));
        assert_eq!(w.status().state, NavState::Navigating);
    }
}
