//! The server's Zenoh face over real sessions on loopback: a wearable-like
//! client finds the building, reads POIs and tiles, puts map updates and
//! hears the fused tiles; two servers on one database fuse every update
//! exactly once.

use std::time::{Duration, Instant};

use tokio::sync::broadcast;
use wayfinder_api::catalog::{BuildingRecord, PoiRecord};
use wayfinder_api::keys;
use wayfinder_api::map_tiles::{MapUpdate, TileDelta, TileId, TileSet};
use wayfinder_server::Store;
use wayfinder_server::store::test_stores;
use wayfinder_server::sync::{Change, Sync, SyncConfig};

/// A router on a free loopback port, discovery off.
fn router_config() -> SyncConfig {
    SyncConfig {
        listen: vec!["tcp/127.0.0.1:0".into()],
        ..SyncConfig::default()
    }
}

async fn client(connect: &[String]) -> zenoh::Session {
    let cfg = SyncConfig {
        mode: "client".into(),
        listen: Vec::new(),
        connect: connect.to_vec(),
        ..SyncConfig::default()
    };
    zenoh::open(wayfinder_server::sync::zenoh_config(&cfg).expect("config"))
        .await
        .expect("client session")
}

async fn get_all(session: &zenoh::Session, selector: &str) -> Vec<(String, Vec<u8>)> {
    let replies = session.get(selector).await.expect("get");
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => out.push((
                sample.key_expr().as_str().to_string(),
                sample.payload().to_bytes().to_vec(),
            )),
            Err(e) => panic!(
                "{selector}: error reply {}",
                String::from_utf8_lossy(&e.payload().to_bytes())
            ),
        }
    }
    out
}

fn update(sequence: u64, cells: &[(u16, i16)]) -> MapUpdate {
    MapUpdate {
        sequence,
        tiles: vec![TileDelta {
            tile: TileId { tx: 0, ty: 0 },
            cells: cells.to_vec(),
        }],
    }
}

/// Polls `check` until it holds or `limit` passes (Zenoh delivers
/// asynchronously; nothing here sleeps for a fixed time).
async fn eventually<F, Fut>(limit: Duration, mut check: F) -> bool
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = bool>,
{
    let start = Instant::now();
    while start.elapsed() < limit {
        if check().await {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    false
}

#[tokio::test(flavor = "multi_thread")]
async fn a_wearable_finds_the_building_reads_pois_and_tiles_and_its_updates_are_fused() {
    for store in test_stores::all("zenoh_face").await {
        let db = test_stores::label(&store);
        let b = wayfinder_api::samples::load("office")
            .expect("sample")
            .expect("valid");
        let id = store.import(&b, &[]).await.expect("import").building.id;
        let (changes, _) = broadcast::channel::<Change>(64);
        let server = Sync::start(store.clone(), &router_config(), changes.clone())
            .await
            .expect("server session");
        let locators = server.locators().await;
        assert!(
            locators
                .iter()
                .any(|l| l.starts_with("tcp/127.0.0.1:") && !l.ends_with(":0")),
            "{locators:?}"
        );
        let wearable = client(&locators).await;

        let found = get_all(&wearable, &format!("{}?q=hall", keys::BUILDINGS)).await;
        assert_eq!(found.len(), 1, "{db}");
        let list: Vec<BuildingRecord> = serde_json::from_slice(&found[0].1).expect("json");
        assert_eq!(list[0].id, id);
        let near = get_all(
            &wearable,
            &format!(
                "{}?lat={};lon={};radius_m=300",
                keys::BUILDINGS,
                b.origin.lat,
                b.origin.lon
            ),
        )
        .await;
        let list: Vec<BuildingRecord> = serde_json::from_slice(&near[0].1).expect("json");
        assert_eq!(list.first().map(|b| b.id), Some(id), "{db}: by GPS");
        let pois = get_all(&wearable, &keys::pois(id)).await;
        let pois: Vec<PoiRecord> = serde_json::from_slice(&pois[0].1).expect("json");
        assert_eq!(pois.len(), b.pois.len(), "{db}");

        // Subscribe to the level's tiles, then put an update.
        let tiles = wearable
            .declare_subscriber(keys::level_tiles(id, 0))
            .await
            .expect("subscribe");
        // A round trip orders the subscription before the put.
        assert!(
            get_all(&wearable, &format!("{}?since=0", keys::level_tiles(id, 0)))
                .await
                .is_empty()
        );
        let u = update(1, &[(7, 85), (8, -41)]);
        wearable
            .put(keys::updates(id, 0, "vest-1"), u.encode())
            .await
            .expect("put");
        let sample = tokio::time::timeout(Duration::from_secs(10), tiles.recv_async())
            .await
            .expect("a fused tile within 10 s")
            .expect("sample");
        assert_eq!(sample.key_expr().as_str(), keys::tile(id, 0, 0, 0));
        let set = TileSet::decode(&sample.payload().to_bytes()).expect("tile set");
        assert_eq!(&set.tiles[0].cells[7..9], &[85, -41], "{db}");
        assert_eq!(set.level_version, 1);

        // The same upload again is not fused twice; a new one is.
        wearable
            .put(keys::updates(id, 0, "vest-1"), u.encode())
            .await
            .expect("put");
        wearable
            .put(
                keys::updates(id, 0, "vest-1"),
                update(2, &[(7, 85)]).encode(),
            )
            .await
            .expect("put");
        assert!(
            eventually(Duration::from_secs(10), || async {
                store
                    .tiles_since(id, 0, 0)
                    .await
                    .expect("tiles")
                    .level_version
                    == 2
            })
            .await,
            "{db}: the second upload fused"
        );
        let replies = get_all(&wearable, &format!("{}?since=1", keys::level_tiles(id, 0))).await;
        assert_eq!(replies.len(), 1, "{db}");
        let set = TileSet::decode(&replies[0].1).expect("tile set");
        assert_eq!(
            set.tiles[0].cells[7], 170,
            "{db}: 85 twice, not three times"
        );
        assert!(
            get_all(&wearable, &format!("{}?since=2", keys::level_tiles(id, 0)))
                .await
                .is_empty()
        );

        // A POI change made elsewhere (HTTP) is published.
        let poi_sub = wearable
            .declare_subscriber(keys::pois(id))
            .await
            .expect("subscribe");
        let _ = get_all(&wearable, &keys::pois(id)).await;
        changes
            .send(Change::Pois { building_id: id })
            .expect("a listener");
        let sample = tokio::time::timeout(Duration::from_secs(10), poi_sub.recv_async())
            .await
            .expect("POIs published")
            .expect("sample");
        let list: Vec<PoiRecord> =
            serde_json::from_slice(&sample.payload().to_bytes()).expect("json");
        assert_eq!(list.len(), b.pois.len());

        // Bad questions get error replies, not silence.
        let replies = wearable
            .get(format!("{}?lat=abc;lon=1", keys::BUILDINGS))
            .await
            .expect("get");
        let reply = replies.recv_async().await.expect("a reply");
        assert!(reply.result().is_err(), "{db}: an error reply");

        wearable.close().await.expect("close");
        server.close().await.expect("close");
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn two_servers_on_one_database_fuse_every_update_exactly_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut stores = vec![
        Store::open(&format!("sqlite://{}/mesh.db", dir.path().display()))
            .await
            .expect("sqlite file"),
    ];
    stores.extend(
        test_stores::all("zenoh_two_servers")
            .await
            .into_iter()
            .filter(|s| test_stores::label(s) == "PostgreSQL"),
    );
    for store in stores {
        let db = test_stores::label(&store);
        let b = wayfinder_api::samples::load("office")
            .expect("sample")
            .expect("valid");
        let id = store.import(&b, &[]).await.expect("import").building.id;
        // Server A: a router. Server B: a router meshed with A, on the same
        // database. The wearable talks to A only.
        let a = Sync::start(store.clone(), &router_config(), broadcast::channel(64).0)
            .await
            .expect("server A");
        let a_at = a.locators().await;
        let b_cfg = SyncConfig {
            connect: a_at.clone(),
            ..router_config()
        };
        let b_server = Sync::start(store.clone(), &b_cfg, broadcast::channel(64).0)
            .await
            .expect("server B");
        // B's subscription reaches A: wait until A routes B's queryable too
        // (two replies to one search).
        let wearable = client(&a_at).await;
        assert!(
            eventually(Duration::from_secs(10), || async {
                let replies = wearable
                    .get(format!("{}?q=hall", keys::BUILDINGS))
                    .consolidation(zenoh::query::ConsolidationMode::None)
                    .target(zenoh::query::QueryTarget::All)
                    .await
                    .expect("get");
                let mut n = 0;
                while let Ok(r) = replies.recv_async().await {
                    n += usize::from(r.result().is_ok());
                }
                n == 2
            })
            .await,
            "{db}: both servers answer (so both subscribe to updates)"
        );
        const UPLOADS: u64 = 20;
        for seq in 1..=UPLOADS {
            wearable
                .put(
                    keys::updates(id, 0, "vest-9"),
                    update(seq, &[(3, 2)]).encode(),
                )
                .await
                .expect("put");
        }
        assert!(
            eventually(Duration::from_secs(20), || async {
                store
                    .tiles_since(id, 0, 0)
                    .await
                    .expect("tiles")
                    .level_version
                    >= UPLOADS as i64
            })
            .await,
            "{db}: every update fused"
        );
        // Give a double fusion every chance to show, then check exactly once.
        let _ = get_all(&wearable, &format!("{}?since=0", keys::level_tiles(id, 0))).await;
        let set = store.tiles_since(id, 0, 0).await.expect("tiles");
        assert_eq!(
            set.level_version, UPLOADS as i64,
            "{db}: no update fused twice"
        );
        assert_eq!(set.tiles[0].cells[3], 2 * UPLOADS as i16, "{db}");
        wearable.close().await.expect("close");
        b_server.close().await.expect("close");
        a.close().await.expect("close");
    }
}

#[test]
fn the_router_configs_in_ops_are_valid_zenoh_configurations() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../ops/zenoh");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("ops/zenoh") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "json5") {
            let cfg = SyncConfig {
                config_file: Some(path.clone()),
                listen: Vec::new(),
                ..SyncConfig::default()
            };
            wayfinder_server::sync::zenoh_config(&cfg)
                .unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
            zenoh::Config::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            n += 1;
        }
    }
    assert_eq!(n, 4);
}
