//! The live link of a walk to the building servers over Zenoh (issue 6).
//!
//! On [`SharedMapLink::open`] the wearable
//! 1. declares its presence (a liveliness token on
//!    `wayfinder/buildings/{id}/presence/{device}`), subscribes to the
//!    level's fused tiles (`.../tiles/*`) and to its own acknowledgements
//!    (`.../acks/{device}`), before asking anything, so no change is missed
//!    between the download and the subscription;
//! 2. reads the level's tiles and the building's POIs from its on-disk
//!    cache ([`super::cache`]) and asks the servers for the tiles newer
//!    than the cached copy (`since=`) and for the POIs; with no router
//!    reachable it starts from the cache alone (offline) and keeps trying
//!    in the background. POI publications (a facility manager's edits)
//!    replace the list and its cached copy as they come.
//!
//! During the walk, between frames, [`SharedMapLink::exchange`]:
//! - merges every shared tile that arrived (other wearables' fused
//!   changes, or tiles missed while the router was gone, asked again when
//!   it returns) into the global map as a prior
//!   ([`crate::mapping::global_map`]: own observations override it);
//! - every `upload_period_s` of walk time, hands the wearable's own evidence
//!   since the last upload ([`GlobalMap::take_update`]) to the uploader.
//!
//! The uploader puts each update on `.../updates/{device}` and keeps it
//! until the server's acknowledgement of its sequence arrives, putting it
//! again after `resend_after` of silence (the server fuses each
//! `(device, sequence)` once, so a repeat is harmless). At most one update
//! is in flight and one waits; the rest of the evidence keeps summing in
//! the global map's pending grid (one value per cell). So the queue is
//! bounded, nothing is lost while the router is gone, and guidance never
//! waits for the network: nothing here blocks a frame.
//!
//! Sequences start at the wall clock in microseconds, so a wearable that
//! restarts never reuses one the server has seen.

use std::collections::{HashMap, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use serde::Serialize;
use tokio::sync::mpsc;
use wayfinder_api::catalog::PoiRecord;
use wayfinder_api::keys;
use wayfinder_api::map_tiles::{MapAck, MapUpdate, Tile, TileId, TileSet};

use super::cache::{BuildingCache, merge_tiles};
use super::{connect_within, has_router, query};
use crate::mapping::global_map::GlobalMap;
use crate::navigator::Navigator;

/// How many tile receipts [`SharedMapLink::receipts`] keeps.
pub const RECEIPT_LOG: usize = 4096;

/// What the link needs to know.
#[derive(Debug, Clone)]
pub struct LinkConfig {
    /// Zenoh routers (the first that answers; the others on failover).
    pub endpoints: Vec<String>,
    /// The building (its id on the servers).
    pub building_id: i64,
    /// The level walked.
    pub level: i32,
    /// This wearable (letters, digits, `-`, `_`; 1 to 64).
    pub device_id: String,
    /// Cache root (the building's folder is `building-{id}` under it);
    /// None: no cache.
    pub cache_root: Option<PathBuf>,
    /// Walk time between uploads, s.
    pub upload_period_s: f64,
    /// Silence after which an unacknowledged update is put again.
    pub resend_after: Duration,
}

impl LinkConfig {
    /// Defaults: uploads every second, repeats after 2 s of silence.
    pub fn new(endpoints: Vec<String>, building_id: i64, level: i32, device_id: &str) -> Self {
        LinkConfig {
            endpoints,
            building_id,
            level,
            device_id: device_id.to_string(),
            cache_root: None,
            upload_period_s: 1.0,
            resend_after: Duration::from_secs(2),
        }
    }
}

/// What the link did, for the walk's report.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LinkReport {
    /// The building.
    pub building_id: i64,
    /// The level.
    pub level: i32,
    /// This wearable.
    pub device_id: String,
    /// Whether a router answered when the walk started.
    pub online_at_start: bool,
    /// Tiles read from the cache at the start.
    pub cached_tiles: usize,
    /// Tiles downloaded at the start (newer than the cache).
    pub downloaded_tiles: usize,
    /// POIs known at the end (downloaded, published or cached).
    pub pois: usize,
    /// Cells with shared evidence before the first frame.
    pub prior_known_cells: usize,
    /// Shared tiles merged during the walk (live changes, resyncs).
    pub received_tiles: usize,
    /// Updates handed to the uploader.
    pub updates: usize,
    /// Tiles in the updates the server acknowledged.
    pub uploaded_tiles: usize,
    /// Updates acknowledged (fused, or already fused).
    pub acknowledged: usize,
    /// Of those, repeats of an update already fused.
    pub duplicates: usize,
    /// Updates the server rejected (with its reason, logged).
    pub rejected: usize,
    /// Puts repeated after a silence.
    pub resends: usize,
    /// Times a router came back after being lost.
    pub reconnections: usize,
    /// Updates not acknowledged when the walk ended.
    pub unacknowledged_at_end: usize,
    /// The level's map version known at the end.
    pub map_version: i64,
}

/// One shared tile's arrival.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Receipt {
    /// The tile.
    pub tile: TileId,
    /// Its version.
    pub version: i64,
    /// When it arrived.
    pub at: Instant,
}

/// What a link merges tiles into and takes updates from: the navigator's
/// global map (or a bare [`GlobalMap`]).
pub trait SharedMapTarget {
    /// Merges one shared tile as a prior; cells changed.
    fn merge_shared(&mut self, tile: &Tile) -> usize;
    /// Own evidence since the last call, as update `sequence`.
    fn take_map_update(&mut self, sequence: u64) -> Option<MapUpdate>;
    /// Cells with any evidence.
    fn known_cells(&self) -> usize;
}

impl SharedMapTarget for Navigator {
    fn merge_shared(&mut self, tile: &Tile) -> usize {
        Navigator::merge_shared(self, tile)
    }
    fn take_map_update(&mut self, sequence: u64) -> Option<MapUpdate> {
        Navigator::take_map_update(self, sequence)
    }
    fn known_cells(&self) -> usize {
        self.global_map().known_cells()
    }
}

impl SharedMapTarget for GlobalMap {
    fn merge_shared(&mut self, tile: &Tile) -> usize {
        self.clear_changes();
        self.apply_shared(tile)
    }
    fn take_map_update(&mut self, sequence: u64) -> Option<MapUpdate> {
        self.take_update(sequence)
    }
    fn known_cells(&self) -> usize {
        GlobalMap::known_cells(self)
    }
}

/// State shared with the Zenoh tasks and callbacks.
#[derive(Default)]
struct Shared {
    /// Tiles arrived and not yet merged (the newest per tile).
    incoming: Mutex<HashMap<TileId, Tile>>,
    receipts: Mutex<VecDeque<Receipt>>,
    /// The building's POIs as last heard (or cached).
    pois: Mutex<Option<Vec<PoiRecord>>>,
    /// The level's map version known to the walk (for resyncs).
    level_version: AtomicI64,
    /// Updates handed over and not yet acknowledged.
    outstanding: AtomicUsize,
    /// The highest map version an acknowledgement named.
    acked_version: AtomicI64,
    uploaded_tiles: AtomicUsize,
    acknowledged: AtomicUsize,
    duplicates: AtomicUsize,
    rejected: AtomicUsize,
    resends: AtomicUsize,
    reconnections: AtomicUsize,
    online: AtomicBool,
}

impl Shared {
    fn new_pois(&self, list: Vec<PoiRecord>, cache: Option<&BuildingCache>) {
        if let Some(c) = cache
            && let Err(e) = c.write_json("pois.json", &list)
        {
            tracing::warn!(error = %format!("{e:#}"), "the POI cache was not written");
        }
        *self.pois.lock().expect("pois lock") = Some(list);
    }

    fn arrived(&self, tiles: Vec<Tile>) {
        let now = Instant::now();
        let mut incoming = self.incoming.lock().expect("incoming lock");
        let mut log = self.receipts.lock().expect("receipts lock");
        for tile in tiles {
            if log.len() == RECEIPT_LOG {
                log.pop_front();
            }
            log.push_back(Receipt {
                tile: tile.id,
                version: tile.version,
                at: now,
            });
            match incoming.get(&tile.id) {
                Some(held) if held.version >= tile.version => {}
                _ => {
                    incoming.insert(tile.id, tile);
                }
            }
        }
    }
}

/// Everything declared on a live session (dropping it undeclares).
struct Online {
    session: zenoh::Session,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _presence: zenoh::liveliness::LivelinessToken,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

/// What going online needs.
#[derive(Clone)]
struct Wiring {
    building_id: i64,
    level: i32,
    device_id: String,
    cache: Option<BuildingCache>,
    resend_after: Duration,
    shared: Arc<Shared>,
}

/// Declares the subscriptions and the presence on `session`, starts the
/// uploader (taking `updates`) and the router watch, then catches up
/// ([`catch_up`], waiting up to `patience` for a server, then on in the
/// background). Returns the declarations and the tiles downloaded.
async fn go_online(
    session: zenoh::Session,
    w: &Wiring,
    updates: &mut Option<mpsc::Receiver<MapUpdate>>,
    patience: Duration,
) -> Result<(Online, usize)> {
    let (b, level, device) = (w.building_id, w.level, w.device_id.as_str());
    let s = w.shared.clone();
    let tiles = session
        .declare_subscriber(keys::level_tiles(b, level))
        .callback(
            move |sample| match TileSet::decode(&sample.payload().to_bytes()) {
                Ok(set) => s.arrived(set.tiles),
                Err(e) => tracing::warn!(key = %sample.key_expr(), error = %e,
                    "ignored a shared tile that does not decode"),
            },
        )
        .await
        .map_err(|e| anyhow!("subscribe to the level's tiles: {e}"))?;
    let (ack_tx, ack_rx) = mpsc::unbounded_channel::<MapAck>();
    let acks = session
        .declare_subscriber(keys::acks(b, level, device))
        .callback(move |sample| {
            match serde_json::from_slice::<MapAck>(&sample.payload().to_bytes()) {
                Ok(ack) => {
                    let _ = ack_tx.send(ack);
                }
                Err(e) => tracing::warn!(error = %e, "ignored an acknowledgement"),
            }
        })
        .await
        .map_err(|e| anyhow!("subscribe to acknowledgements: {e}"))?;
    let (s, c) = (w.shared.clone(), w.cache.clone());
    let pois = session
        .declare_subscriber(keys::pois(b))
        .callback(move |sample| {
            match serde_json::from_slice::<Vec<PoiRecord>>(&sample.payload().to_bytes()) {
                Ok(list) => s.new_pois(list, c.as_ref()),
                Err(e) => tracing::warn!(error = %e, "ignored a POI list that does not parse"),
            }
        })
        .await
        .map_err(|e| anyhow!("subscribe to the POIs: {e}"))?;
    let presence = session
        .liveliness()
        .declare_token(keys::presence(b, device))
        .await
        .map_err(|e| anyhow!("declare presence: {e}"))?;
    let mut tasks = Vec::new();
    if let Some(updates) = updates.take() {
        tasks.push(tokio::spawn(upload_loop(
            session.clone(),
            keys::updates(b, level, device),
            updates,
            ack_rx,
            w.shared.clone(),
            w.resend_after,
        )));
    }
    w.shared.online.store(true, Ordering::Relaxed);
    tasks.push(tokio::spawn(watch_router(session.clone(), w.clone())));

    // The POIs and the tiles newer than the walk's copy, once a server
    // answers (it may join the router a moment after this wearable).
    let downloaded = match catch_up(&session, w, patience).await {
        Some(n) => n,
        None => {
            tasks.push(tokio::spawn({
                let (session, w) = (session.clone(), w.clone());
                async move {
                    catch_up(&session, &w, Duration::from_secs(120)).await;
                }
            }));
            0
        }
    };
    Ok((
        Online {
            session,
            _subscribers: vec![tiles, acks, pois],
            _presence: presence,
            tasks,
        },
        downloaded,
    ))
}

/// How long opening waits for a router before walking offline.
pub const OPEN_WAIT: Duration = Duration::from_secs(1);

/// How long opening waits, once a router answers, for a building server
/// behind it before walking on the cached map (catching up later).
pub const START_PATIENCE: Duration = Duration::from_secs(2);

/// The live link (module docs).
pub struct SharedMapLink {
    runtime: tokio::runtime::Runtime,
    config: LinkConfig,
    shared: Arc<Shared>,
    uploads: Option<mpsc::Sender<MapUpdate>>,
    /// The declarations once a router was reached.
    online: Arc<Mutex<Option<Online>>>,
    /// Trying to reach a router when none answered at the start.
    connecting: Option<tokio::task::JoinHandle<()>>,
    /// The shared map as known (cache + downloads + live), for the cache.
    known: TileSet,
    scratch: HashMap<TileId, Tile>,
    next_sequence: u64,
    last_upload_t: Option<f64>,
    report: LinkReport,
}

impl SharedMapLink {
    /// Opens the link (module docs, steps 1 and 2), waiting at most
    /// [`OPEN_WAIT`] for a router; without one it starts offline from the
    /// cache and keeps trying in the background. Fails only on bad settings.
    pub fn open(config: LinkConfig) -> Result<SharedMapLink> {
        if !keys::valid_device_id(&config.device_id) {
            bail!(
                "device id \"{}\": use 1 to 64 letters, digits, '-' or '_'",
                config.device_id
            );
        }
        if config.building_id <= 0 {
            bail!(
                "building id {}: ids are positive integers",
                config.building_id
            );
        }
        if !(config.upload_period_s.is_finite() && config.upload_period_s >= 0.0) {
            bail!(
                "upload period {} s: give a number of seconds >= 0",
                config.upload_period_s
            );
        }
        if config.endpoints.is_empty() {
            bail!("no Zenoh endpoint: give --zenoh tcp/HOST:PORT");
        }
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .context("cannot start the async runtime")?;
        let shared = Arc::new(Shared::default());
        let (b, level) = (config.building_id, config.level);
        let cache = config
            .cache_root
            .as_ref()
            .map(|root| BuildingCache::under(root, b));
        let mut report = LinkReport {
            building_id: b,
            level,
            device_id: config.device_id.clone(),
            ..LinkReport::default()
        };
        let known = match &cache {
            Some(cache) => match cache.read_level(level) {
                Ok(set) => set.unwrap_or_default(),
                Err(e) => {
                    tracing::warn!(error = %format!("{e:#}"), "starting without the damaged map cache");
                    TileSet::default()
                }
            },
            None => TileSet::default(),
        };
        report.cached_tiles = known.tiles.len();
        shared
            .level_version
            .store(known.level_version, Ordering::Relaxed);
        match cache.as_ref().map(|c| c.read_pois()) {
            Some(Ok(pois)) => *shared.pois.lock().expect("pois lock") = pois,
            Some(Err(e)) => {
                tracing::warn!(error = %format!("{e:#}"), "ignoring the damaged POI cache")
            }
            None => {}
        }

        let wiring = Wiring {
            building_id: b,
            level,
            device_id: config.device_id.clone(),
            cache,
            resend_after: config.resend_after,
            shared: shared.clone(),
        };
        let (up_tx, up_rx) = mpsc::channel::<MapUpdate>(1);
        let mut updates = Some(up_rx);
        let online = Arc::new(Mutex::new(None));
        let mut connecting = None;
        match runtime.block_on(connect_within(&config.endpoints, OPEN_WAIT)) {
            Ok(session) => {
                let (declared, downloaded) =
                    runtime.block_on(go_online(session, &wiring, &mut updates, START_PATIENCE))?;
                report.online_at_start = true;
                report.downloaded_tiles = downloaded;
                *online.lock().expect("online lock") = Some(declared);
            }
            Err(e) => {
                tracing::warn!(error = %format!("{e:#}"),
                    "no Zenoh router answers; walking on the cached map and retrying in the background");
                let (endpoints, slot) = (config.endpoints.clone(), online.clone());
                connecting = Some(runtime.spawn(async move {
                    loop {
                        tokio::time::sleep(Duration::from_millis(500)).await;
                        let Ok(session) = connect_within(&endpoints, OPEN_WAIT).await else {
                            continue;
                        };
                        match go_online(session, &wiring, &mut updates, START_PATIENCE).await {
                            Ok((declared, _)) => {
                                wiring.shared.reconnections.fetch_add(1, Ordering::SeqCst);
                                tracing::info!("a Zenoh router answers; the shared map is live");
                                *slot.lock().expect("online lock") = Some(declared);
                                return;
                            }
                            Err(e) => {
                                tracing::warn!(error = %format!("{e:#}"), "going online failed")
                            }
                        }
                    }
                }));
            }
        }
        let next_sequence = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_micros() as u64)
            .unwrap_or(1)
            .max(1);
        Ok(SharedMapLink {
            runtime,
            config,
            shared,
            uploads: Some(up_tx),
            online,
            connecting,
            known,
            scratch: HashMap::new(),
            next_sequence,
            last_upload_t: None,
            report,
        })
    }

    /// Merges the shared map known so far (cache and download) into a new
    /// pipeline before its first frame; the cells it then knows.
    pub fn prior(&mut self, target: &mut dyn SharedMapTarget) -> usize {
        for tile in &self.known.tiles {
            target.merge_shared(tile);
        }
        self.merge_arrived(target, false);
        let known = target.known_cells();
        self.report.prior_known_cells = known;
        known
    }

    /// Between frames at walk time `t_s` (module docs). Never blocks.
    pub fn exchange(&mut self, t_s: f64, target: &mut dyn SharedMapTarget) {
        self.merge_arrived(target, true);
        let due = self
            .last_upload_t
            .is_none_or(|last| t_s - last >= self.config.upload_period_s);
        if due {
            self.last_upload_t = Some(t_s);
            self.hand_over(target);
        }
    }

    /// Merges the tiles that arrived and are newer than the walk's copy;
    /// `live` counts them as received during the walk.
    fn merge_arrived(&mut self, target: &mut dyn SharedMapTarget, live: bool) {
        {
            let mut incoming = self.shared.incoming.lock().expect("incoming lock");
            if !incoming.is_empty() {
                std::mem::swap(&mut *incoming, &mut self.scratch);
            }
        }
        let mut arrived = std::mem::take(&mut self.scratch);
        for (_, tile) in arrived.drain() {
            let newer = match self
                .known
                .tiles
                .binary_search_by_key(&(tile.id.ty, tile.id.tx), |t| (t.id.ty, t.id.tx))
            {
                Ok(k) => self.known.tiles[k].version < tile.version,
                Err(_) => true,
            };
            if newer {
                target.merge_shared(&tile);
                if live {
                    self.report.received_tiles += 1;
                }
                merge_tiles(&mut self.known, [tile]);
            }
        }
        self.scratch = arrived;
        self.shared
            .level_version
            .fetch_max(self.known.level_version, Ordering::Relaxed);
    }

    /// Gives the uploader the evidence gathered, if it has room.
    fn hand_over(&mut self, target: &mut dyn SharedMapTarget) -> HandOver {
        let Some(tx) = &self.uploads else {
            return HandOver::NoRoom;
        };
        let Ok(permit) = tx.try_reserve() else {
            // In flight and one waiting: the evidence keeps summing.
            return HandOver::NoRoom;
        };
        let Some(update) = target.take_map_update(self.next_sequence) else {
            return HandOver::NothingNew;
        };
        self.next_sequence += 1;
        self.report.updates += 1;
        self.shared.outstanding.fetch_add(1, Ordering::SeqCst);
        permit.send(update);
        HandOver::Sent
    }

    /// Every tile arrival so far (the newest [`RECEIPT_LOG`]).
    pub fn receipts(&self) -> Vec<Receipt> {
        self.shared
            .receipts
            .lock()
            .expect("receipts lock")
            .iter()
            .copied()
            .collect()
    }

    /// The building's POIs as last heard from the servers, or cached
    /// (empty if neither).
    pub fn pois(&self) -> Vec<PoiRecord> {
        self.shared
            .pois
            .lock()
            .expect("pois lock")
            .clone()
            .unwrap_or_default()
    }

    /// Updates handed over and not yet acknowledged.
    pub fn outstanding(&self) -> usize {
        self.shared.outstanding.load(Ordering::SeqCst)
    }

    /// Whether a router is reachable now (as last checked, every 250 ms).
    pub fn online(&self) -> bool {
        self.shared.online.load(Ordering::Relaxed)
    }

    /// The report so far.
    pub fn report(&self) -> LinkReport {
        let s = &self.shared;
        LinkReport {
            uploaded_tiles: s.uploaded_tiles.load(Ordering::SeqCst),
            acknowledged: s.acknowledged.load(Ordering::SeqCst),
            duplicates: s.duplicates.load(Ordering::SeqCst),
            rejected: s.rejected.load(Ordering::SeqCst),
            resends: s.resends.load(Ordering::SeqCst),
            reconnections: s.reconnections.load(Ordering::SeqCst),
            unacknowledged_at_end: s.outstanding.load(Ordering::SeqCst),
            map_version: self.known.level_version,
            pois: self
                .shared
                .pois
                .lock()
                .expect("pois lock")
                .as_ref()
                .map_or(0, Vec::len),
            ..self.report.clone()
        }
    }

    /// Ends the walk: hands over the last evidence, waits up to `drain`
    /// for every update to be acknowledged, merges what arrived meanwhile,
    /// writes the cache and closes the session. The report says what was
    /// not acknowledged (it was put; a server that got it fused it).
    pub fn finish(mut self, target: &mut dyn SharedMapTarget, drain: Duration) -> LinkReport {
        let deadline = Instant::now() + drain;
        // The last evidence, once the uploader has room for it.
        while Instant::now() < deadline {
            match self.hand_over(target) {
                HandOver::Sent => {}
                HandOver::NothingNew => break,
                HandOver::NoRoom => std::thread::sleep(Duration::from_millis(5)),
            }
        }
        while self.outstanding() > 0 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        // Let the fused tiles of the last uploads arrive too (the server
        // publishes them beside the acknowledgement).
        let t = self.last_upload_t.unwrap_or(0.0);
        self.last_upload_t = Some(f64::INFINITY);
        loop {
            self.exchange(t, target);
            let acked = self.shared.acked_version.load(Ordering::SeqCst);
            if self.known.level_version >= acked || Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        if let Some(root) = &self.config.cache_root {
            let cache = BuildingCache::under(root, self.config.building_id);
            if let Err(e) = cache.write_level(self.config.level, &self.known) {
                tracing::warn!(error = %format!("{e:#}"), "the map cache was not written");
            }
        }
        let report = self.report();
        self.close();
        report
    }

    fn close(&mut self) {
        self.uploads = None;
        if let Some(c) = self.connecting.take() {
            c.abort();
            // Wait for it to go before the runtime shuts down: a task
            // polled during the shutdown finds its timers gone and panics.
            let _ = self.runtime.block_on(c);
        }
        let online = self.online.lock().expect("online lock").take();
        if let Some(online) = online {
            for t in &online.tasks {
                t.abort();
            }
            let session = online.session.clone();
            drop(online);
            let _ = self.runtime.block_on(async { session.close().await });
        }
    }
}

impl Drop for SharedMapLink {
    fn drop(&mut self) {
        self.close();
    }
}

/// What [`SharedMapLink::hand_over`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum HandOver {
    Sent,
    NothingNew,
    NoRoom,
}

/// Puts each update until its acknowledgement arrives (module docs).
async fn upload_loop(
    session: zenoh::Session,
    key: String,
    mut updates: mpsc::Receiver<MapUpdate>,
    mut acks: mpsc::UnboundedReceiver<MapAck>,
    shared: Arc<Shared>,
    resend_after: Duration,
) {
    while let Some(update) = updates.recv().await {
        let bytes = update.encode();
        let mut first = true;
        let ack = loop {
            if !first {
                shared.resends.fetch_add(1, Ordering::SeqCst);
            }
            first = false;
            if let Err(e) = session.put(&key, bytes.clone()).await {
                tracing::warn!(error = %e, "map update put failed; will repeat");
            }
            let wait = tokio::time::timeout(resend_after, async {
                while let Some(ack) = acks.recv().await {
                    if ack.sequence == Some(update.sequence) {
                        return Some(ack);
                    }
                }
                None
            })
            .await;
            match wait {
                Ok(Some(ack)) => break ack,
                Ok(None) => return,
                Err(_) => {
                    tracing::info!(
                        sequence = update.sequence,
                        "no acknowledgement yet; putting the update again"
                    )
                }
            }
        };
        if let Some(v) = ack.version {
            shared.acked_version.fetch_max(v, Ordering::SeqCst);
        }
        match &ack.error {
            None => {
                shared.acknowledged.fetch_add(1, Ordering::SeqCst);
                shared
                    .uploaded_tiles
                    .fetch_add(update.tiles.len(), Ordering::SeqCst);
                if ack.duplicate {
                    shared.duplicates.fetch_add(1, Ordering::SeqCst);
                }
            }
            Some(reason) => {
                shared.rejected.fetch_add(1, Ordering::SeqCst);
                tracing::warn!(sequence = update.sequence, %reason, "the server rejected a map update");
            }
        }
        shared.outstanding.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Checks every 250 ms whether a router is reachable; when one comes back
/// after being lost, catches up on what changed meanwhile.
async fn watch_router(session: zenoh::Session, w: Wiring) {
    let mut tick = tokio::time::interval(Duration::from_millis(250));
    loop {
        tick.tick().await;
        let now = has_router(&session).await;
        let before = w.shared.online.swap(now, Ordering::Relaxed);
        if now && !before {
            w.shared.reconnections.fetch_add(1, Ordering::SeqCst);
            tracing::info!("a Zenoh router is back; asking for what changed meanwhile");
            let (session, w) = (session.clone(), w.clone());
            tokio::spawn(async move { catch_up(&session, &w, Duration::from_secs(120)).await });
        }
    }
}

/// Once a server answers (the POI query is the probe; asked every 200 ms
/// for up to `patience`): takes the POIs and asks for the tiles newer than
/// the walk's map version, into `incoming`. The tiles downloaded, or None
/// if no server answered in time.
async fn catch_up(session: &zenoh::Session, w: &Wiring, patience: Duration) -> Option<usize> {
    let start = Instant::now();
    loop {
        match query(session, &keys::pois(w.building_id)).await {
            Ok(replies) if !replies.is_empty() => {
                match serde_json::from_slice(&replies[0].1) {
                    Ok(list) => w.shared.new_pois(list, w.cache.as_ref()),
                    Err(e) => tracing::warn!(error = %e, "the POI list does not parse"),
                }
                break;
            }
            // A server answered with an error (the building is not public,
            // or unknown): say so, and still ask for the tiles.
            Err(e) => {
                tracing::warn!(error = %format!("{e:#}"), "the POIs could not be downloaded");
                break;
            }
            Ok(_) if start.elapsed() >= patience => {
                tracing::warn!("no building server answers yet; walking on the cached map");
                return None;
            }
            Ok(_) => tokio::time::sleep(Duration::from_millis(200)).await,
        }
    }
    let since = w.shared.level_version.load(Ordering::Relaxed);
    let selector = format!(
        "{}?since={since}",
        keys::level_tiles(w.building_id, w.level)
    );
    match query(session, &selector).await {
        Ok(replies) => {
            let mut got = Vec::new();
            for (key, bytes) in replies {
                match TileSet::decode(&bytes) {
                    Ok(set) => got.extend(set.tiles),
                    Err(e) => tracing::warn!(%key, error = %e, "ignored a tile"),
                }
            }
            let n = got.len();
            w.shared.arrived(got);
            Some(n)
        }
        Err(e) => {
            tracing::warn!(error = %format!("{e:#}"),
                "the shared map could not be downloaded; walking on the cached copy");
            Some(0)
        }
    }
}

impl crate::sim::closed_loop::MapShare for SharedMapLink {
    fn prior(&mut self, nav: &mut Navigator) -> usize {
        SharedMapLink::prior(self, nav)
    }
    fn exchange(&mut self, t_s: f64, nav: &mut Navigator) {
        SharedMapLink::exchange(self, t_s, nav)
    }
}
