//! The server's Zenoh face: the same store as HTTP, for wearables that hold
//! only a Zenoh link (issue 6's key space, built in `api::keys`).
//!
//! - queryable `wayfinder/buildings` (`q=TEXT`, `lat=..;lon=..;radius_m=..`
//!   or `id=N`): the HTTP search's answers, JSON (a list; `id=` one or none);
//! - queryable `wayfinder/buildings/*/pois`: the POI list, JSON; published
//!   again whenever it changes (HTTP edits, imports);
//! - queryable `wayfinder/buildings/*/levels/*/tiles/*` (`since=VERSION`):
//!   one reply per fused tile, each a one-tile `api::map_tiles` tile set;
//! - subscriber `wayfinder/buildings/*/levels/*/updates/*`: wearables' map
//!   deltas, fused exactly as an HTTP upload, then every changed tile is
//!   published on its key.
//!
//! Only public buildings are served here; access to the Zenoh network
//! itself is the routers' (Zenoh's ACL and authentication), not the
//! server's tokens. Several servers on one database may serve one mesh:
//! every one of them receives each update, and the first to fuse it
//! records (wearable, upload counter) in the same transaction, so the
//! others skip it: each update is fused exactly once.

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow};
use tokio::sync::broadcast;
use tokio::task::JoinHandle;
use wayfinder_api::FusionRule;
use wayfinder_api::building::GeoPoint;
use wayfinder_api::catalog::ErrorBody;
use wayfinder_api::keys;
use wayfinder_api::map_tiles::{MAX_UPDATE_BYTES, MapAck, MapUpdate, TileId, TileSet};
use zenoh::Session;
use zenoh::bytes::Encoding;
use zenoh::query::Query;

use crate::store::buildings::MAX_RADIUS_M;
use crate::store::{Store, StoreError};

/// How the server joins the Zenoh network.
#[derive(Debug, Clone, PartialEq)]
pub struct SyncConfig {
    /// `router` (default: a building's own router), `peer` or `client`.
    pub mode: String,
    /// Endpoints to listen on (default `tcp/127.0.0.1:7447`).
    pub listen: Vec<String>,
    /// Routers to connect to (a mesh).
    pub connect: Vec<String>,
    /// A Zenoh configuration file (JSON5); the flags above override it.
    pub config_file: Option<PathBuf>,
    /// Whether this server fuses the wearables' updates it receives.
    pub fuse_updates: bool,
}

impl Default for SyncConfig {
    fn default() -> Self {
        SyncConfig {
            mode: "router".into(),
            listen: vec!["tcp/127.0.0.1:7447".into()],
            connect: Vec::new(),
            config_file: None,
            fuse_updates: true,
        }
    }
}

/// Something stored changed that Zenoh subscribers should hear of.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Change {
    /// A building's POI list.
    Pois {
        /// The building.
        building_id: i64,
    },
    /// Fused tiles of a level.
    Tiles {
        /// The building.
        building_id: i64,
        /// The level.
        level: i32,
        /// The tiles.
        tiles: Vec<TileId>,
        /// The level's map version the merge produced (the tiles carry it).
        version: i64,
    },
}

/// The running Zenoh face.
pub struct Sync {
    session: Session,
    tasks: Vec<JoinHandle<()>>,
}

/// A Zenoh configuration from the settings.
pub fn zenoh_config(cfg: &SyncConfig) -> Result<zenoh::Config> {
    let mut z = match &cfg.config_file {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| anyhow!("Zenoh config file {}: {e}", path.display()))?,
        None => {
            let mut z = zenoh::Config::default();
            // Explicit endpoints only: no multicast or gossip discovery
            // unless a config file asks for it.
            set(&mut z, "scouting/multicast/enabled", "false")?;
            set(&mut z, "scouting/gossip/enabled", "false")?;
            z
        }
    };
    if !matches!(cfg.mode.as_str(), "router" | "peer" | "client") {
        return Err(anyhow!(
            "--zenoh-mode {}: use router, peer or client",
            cfg.mode
        ));
    }
    set(&mut z, "mode", &format!("\"{}\"", cfg.mode))?;
    if !cfg.listen.is_empty() {
        set(
            &mut z,
            "listen/endpoints",
            &serde_json::to_string(&cfg.listen)?,
        )?;
    }
    if !cfg.connect.is_empty() {
        set(
            &mut z,
            "connect/endpoints",
            &serde_json::to_string(&cfg.connect)?,
        )?;
    }
    Ok(z)
}

fn set(z: &mut zenoh::Config, key: &str, json5: &str) -> Result<()> {
    z.insert_json5(key, json5)
        .map_err(|e| anyhow!("Zenoh setting {key} = {json5}: {e}"))
}

impl Sync {
    /// Opens the session and declares the queryables and the subscriber;
    /// `changes` carries what HTTP changed, to be published.
    pub async fn start(
        store: Store,
        cfg: &SyncConfig,
        changes: broadcast::Sender<Change>,
    ) -> Result<Sync> {
        let session = zenoh::open(zenoh_config(cfg)?)
            .await
            .map_err(|e| anyhow!("cannot open the Zenoh session: {e}"))?;
        let mut tasks = Vec::new();

        // The subscriber first: once a peer sees this server's queryables,
        // it sees the subscriber too (declarations arrive in order).
        if cfg.fuse_updates {
            let sub = session
                .declare_subscriber(keys::ALL_UPDATES)
                .await
                .map_err(|e| anyhow!("declare {}: {e}", keys::ALL_UPDATES))?;
            let (s, tx, acker) = (store.clone(), changes.clone(), session.clone());
            tasks.push(tokio::spawn(async move {
                // One at a time, in arrival order: each merge is a
                // transaction anyway, and order keeps versions monotonic
                // per wearable.
                while let Ok(sample) = sub.recv_async().await {
                    let key = sample.key_expr().as_str().to_string();
                    let payload = sample.payload().to_bytes();
                    fuse_update(&s, &acker, &tx, &key, &payload).await;
                }
            }));
        }

        for kind in [Answer::Buildings, Answer::Pois, Answer::Tiles] {
            let q = session
                .declare_queryable(kind.key())
                .await
                .map_err(|e| anyhow!("declare {}: {e}", kind.key()))?;
            let s = store.clone();
            tasks.push(tokio::spawn(async move {
                while let Ok(query) = q.recv_async().await {
                    let s = s.clone();
                    tokio::spawn(async move { kind.answer(&s, &query).await });
                }
            }));
        }

        let mut rx = changes.subscribe();
        let (s, publisher) = (store.clone(), session.clone());
        tasks.push(tokio::spawn(async move {
            loop {
                match rx.recv().await {
                    Ok(change) => publish(&s, &publisher, change).await,
                    Err(broadcast::error::RecvError::Lagged(n)) => {
                        tracing::warn!(
                            missed = n,
                            "Zenoh publisher fell behind; subscribers resync with since="
                        );
                    }
                    Err(broadcast::error::RecvError::Closed) => break,
                }
            }
        }));
        Ok(Sync { session, tasks })
    }

    /// The endpoints it listens on, as Zenoh locators (`tcp/127.0.0.1:7447`).
    pub async fn locators(&self) -> Vec<String> {
        self.session
            .info()
            .locators()
            .await
            .iter()
            .map(|l| l.to_string())
            .collect()
    }

    /// Stops answering and closes the session.
    pub async fn close(self) -> Result<()> {
        for t in &self.tasks {
            t.abort();
        }
        self.session
            .close()
            .await
            .map_err(|e| anyhow!("closing the Zenoh session: {e}"))
            .context("Zenoh")
    }
}

/// The server's queryables.
#[derive(Debug, Clone, Copy)]
enum Answer {
    Buildings,
    Pois,
    Tiles,
}

impl Answer {
    fn key(self) -> &'static str {
        match self {
            Answer::Buildings => keys::BUILDINGS,
            Answer::Pois => keys::ALL_POIS,
            Answer::Tiles => keys::ALL_TILES,
        }
    }

    async fn answer(self, store: &Store, query: &Query) {
        match self {
            Answer::Buildings => answer_buildings(store, query).await,
            Answer::Pois => answer_pois(store, query).await,
            Answer::Tiles => answer_tiles(store, query).await,
        }
    }
}

fn error_json(message: impl Into<String>) -> Vec<u8> {
    serde_json::to_vec(&ErrorBody {
        error: message.into(),
        field: None,
        problems: Vec::new(),
    })
    .expect("an error body serialises")
}

async fn reply_error(query: &Query, message: impl Into<String>) {
    let message = message.into();
    if let Err(e) = query
        .reply_err(error_json(message.clone()))
        .encoding(Encoding::APPLICATION_JSON)
        .await
    {
        tracing::warn!(error = %e, %message, "Zenoh error reply failed");
    }
}

fn store_message(e: &StoreError) -> String {
    match e {
        StoreError::Database(_) | StoreError::Corrupt(_) => {
            tracing::error!(error = %e, "store failure (Zenoh)");
            "the server's database failed; try again".into()
        }
        other => other.to_string(),
    }
}

/// `wayfinder/buildings?q=..`, `?lat=..;lon=..;radius_m=..` or `?id=N`.
async fn answer_buildings(store: &Store, query: &Query) {
    let p = query.parameters();
    let found = match (p.get("lat"), p.get("lon")) {
        // One building by id (a name search lists at most MAX_RESULTS).
        (None, None) if p.get("id").is_some() => {
            let Ok(id) = p.get("id").unwrap_or("").trim().parse::<i64>() else {
                return reply_error(query, "id must be a whole number").await;
            };
            match store.building(id).await {
                Ok(b) => Ok(vec![b]),
                Err(StoreError::NotFound(_)) => Ok(Vec::new()),
                Err(e) => Err(e),
            }
        }
        (Some(lat), Some(lon)) => {
            let (Ok(lat), Ok(lon)) = (lat.trim().parse::<f64>(), lon.trim().parse::<f64>()) else {
                return reply_error(query, "lat and lon must be numbers").await;
            };
            let radius = match p.get("radius_m").map(|r| r.trim().parse::<f64>()) {
                None => crate::http::buildings::DEFAULT_RADIUS_M,
                Some(Ok(r)) if r > 0.0 && r <= MAX_RADIUS_M => r,
                Some(_) => {
                    return reply_error(
                        query,
                        format!("radius_m must be above 0 and at most {MAX_RADIUS_M} m"),
                    )
                    .await;
                }
            };
            if !(lat.is_finite()
                && lon.is_finite()
                && (-90.0..=90.0).contains(&lat)
                && (-180.0..=180.0).contains(&lon))
            {
                return reply_error(query, "lat must lie in -90..=90 and lon in -180..=180").await;
            }
            store.search_near(GeoPoint { lat, lon }, radius).await
        }
        (None, None) => store.search_by_name(p.get("q").unwrap_or("")).await,
        _ => return reply_error(query, "a position search needs both lat and lon").await,
    };
    match found {
        Ok(list) => {
            let public: Vec<_> = list.into_iter().filter(|b| b.public).collect();
            let body = serde_json::to_vec(&public).expect("buildings serialise");
            if let Err(e) = query
                .reply(keys::BUILDINGS, body)
                .encoding(Encoding::APPLICATION_JSON)
                .await
            {
                tracing::warn!(error = %e, "Zenoh reply failed");
            }
        }
        Err(e) => reply_error(query, store_message(&e)).await,
    }
}

/// The public building `id`, or why not.
async fn public_building(store: &Store, id: i64) -> Result<(), String> {
    match store.building_access(id).await {
        Ok((_, true)) => Ok(()),
        Ok(_) | Err(StoreError::NotFound(_)) => Err(format!("no building has id {id}")),
        Err(e) => Err(store_message(&e)),
    }
}

/// `wayfinder/buildings/{id}/pois`.
async fn answer_pois(store: &Store, query: &Query) {
    let Some(id) = keys::parse_pois(query.key_expr().as_str()) else {
        return reply_error(
            query,
            "ask for one building's POIs: wayfinder/buildings/{id}/pois",
        )
        .await;
    };
    if let Err(m) = public_building(store, id).await {
        return reply_error(query, m).await;
    }
    match store.pois(id, &Default::default()).await {
        Ok(pois) => {
            let body = serde_json::to_vec(&pois).expect("POIs serialise");
            if let Err(e) = query
                .reply(keys::pois(id), body)
                .encoding(Encoding::APPLICATION_JSON)
                .await
            {
                tracing::warn!(error = %e, "Zenoh reply failed");
            }
        }
        Err(e) => reply_error(query, store_message(&e)).await,
    }
}

/// `wayfinder/buildings/{id}/levels/{level}/tiles/{tx}_{ty}` or `.../tiles/*`,
/// `since=VERSION`: one reply per tile newer than `since`.
async fn answer_tiles(store: &Store, query: &Query) {
    let Some(k) = keys::parse_tile(query.key_expr().as_str()) else {
        return reply_error(
            query,
            "ask for one level's tiles: wayfinder/buildings/{id}/levels/{level}/tiles/*",
        )
        .await;
    };
    let since = match query
        .parameters()
        .get("since")
        .map(|s| s.trim().parse::<i64>())
    {
        None => 0,
        Some(Ok(v)) if v >= 0 => v,
        Some(_) => return reply_error(query, "since must be a version (an integer >= 0)").await,
    };
    if let Err(m) = public_building(store, k.building_id).await {
        return reply_error(query, m).await;
    }
    let set = match store.tiles_since(k.building_id, k.level, since).await {
        Ok(set) => set,
        Err(e) => return reply_error(query, store_message(&e)).await,
    };
    for tile in set.tiles {
        if k.tile.is_some_and(|t| t != (tile.id.tx, tile.id.ty)) {
            continue;
        }
        let key = keys::tile(k.building_id, k.level, tile.id.tx, tile.id.ty);
        let one = TileSet {
            level_version: set.level_version,
            tiles: vec![tile],
        };
        if let Err(e) = query.reply(key, one.encode()).await {
            tracing::warn!(error = %e, "Zenoh tile reply failed");
            return;
        }
    }
}

/// Fuses one wearable's update as an HTTP upload would, announces the
/// changed tiles, and acknowledges it on the device's `acks` key (fused,
/// duplicate, or rejected with the reason: a malformed, oversized or
/// invalid update is logged and changes nothing).
async fn fuse_update(
    store: &Store,
    session: &Session,
    changes: &broadcast::Sender<Change>,
    key: &str,
    payload: &[u8],
) {
    let Some(k) = keys::parse_updates(key) else {
        tracing::warn!(%key, "ignored a put on a key that is no updates key");
        return;
    };
    let ack = |sequence: Option<u64>, error: String| MapAck {
        sequence,
        version: None,
        changed_tiles: 0,
        duplicate: false,
        error: Some(error),
    };
    let answer = if payload.len() > MAX_UPDATE_BYTES {
        let reason = format!(
            "the update is {} bytes; the limit is {MAX_UPDATE_BYTES}",
            payload.len()
        );
        tracing::warn!(%key, %reason, "map update rejected (Zenoh)");
        ack(None, reason)
    } else {
        match MapUpdate::decode(payload) {
            Err(e) => {
                tracing::warn!(%key, error = %e, "map update rejected (Zenoh): it does not decode");
                ack(None, format!("the update does not decode: {e}"))
            }
            Ok(update) => match public_building(store, k.building_id).await {
                Err(m) => {
                    tracing::warn!(%key, reason = %m, "map update rejected (Zenoh)");
                    ack(Some(update.sequence), m)
                }
                Ok(()) => merge(store, changes, &k, &update).await,
            },
        }
    };
    let body = serde_json::to_vec(&answer).expect("an acknowledgement serialises");
    if let Err(e) = session
        .put(keys::acks(k.building_id, k.level, &k.device_id), body)
        .encoding(Encoding::APPLICATION_JSON)
        .await
    {
        tracing::warn!(error = %e, "Zenoh acknowledgement failed");
    }
}

/// Merges a decoded update from Zenoh; its acknowledgement.
async fn merge(
    store: &Store,
    changes: &broadcast::Sender<Change>,
    k: &keys::UpdateKey,
    update: &MapUpdate,
) -> MapAck {
    match store
        .merge_map_update(
            k.building_id,
            k.level,
            Some(&k.device_id),
            update,
            &FusionRule::default(),
        )
        .await
    {
        Ok(merged) => {
            tracing::info!(building = k.building_id, level = k.level, device = %k.device_id,
                sequence = update.sequence, version = merged.version, tiles = merged.changed.len(),
                duplicate = merged.duplicate, "map update fused (Zenoh)");
            if !merged.changed.is_empty() {
                let _ = changes.send(Change::Tiles {
                    building_id: k.building_id,
                    level: k.level,
                    tiles: merged.changed.clone(),
                    version: merged.version,
                });
            }
            MapAck {
                sequence: Some(update.sequence),
                version: Some(merged.version),
                changed_tiles: merged.changed.len(),
                duplicate: merged.duplicate,
                error: None,
            }
        }
        Err(e) => {
            let reason = store_message(&e);
            tracing::warn!(building = k.building_id, level = k.level, device = %k.device_id,
                error = %reason, "map update rejected (Zenoh)");
            MapAck {
                sequence: Some(update.sequence),
                version: None,
                changed_tiles: 0,
                duplicate: false,
                error: Some(reason),
            }
        }
    }
}

/// Publishes a change on its keys.
async fn publish(store: &Store, session: &Session, change: Change) {
    match change {
        Change::Pois { building_id } => {
            let Ok(pois) = store.pois(building_id, &Default::default()).await else {
                return;
            };
            let body = serde_json::to_vec(&pois).expect("POIs serialise");
            if let Err(e) = session
                .put(keys::pois(building_id), body)
                .encoding(Encoding::APPLICATION_JSON)
                .await
            {
                tracing::warn!(error = %e, "Zenoh POI publication failed");
            }
        }
        Change::Tiles {
            building_id,
            level,
            tiles,
            version,
        } => {
            // Read what is stored now (the tiles of this merge and any
            // later one: the newest is what subscribers want), not the
            // whole level.
            let Ok(set) = store.tiles_since(building_id, level, version - 1).await else {
                return;
            };
            for tile in set.tiles.into_iter().filter(|t| tiles.contains(&t.id)) {
                let key = keys::tile(building_id, level, tile.id.tx, tile.id.ty);
                let one = TileSet {
                    level_version: set.level_version,
                    tiles: vec![tile],
                };
                if let Err(e) = session.put(key, one.encode()).await {
                    tracing::warn!(error = %e, "Zenoh tile publication failed");
                }
            }
        }
    }
}
