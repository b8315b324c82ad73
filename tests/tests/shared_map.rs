//! Issue 6 end to end on loopback: a building server (a real SQLite store
//! and a real Zenoh session) and simulated wearables (the edge's live link
//! over real Zenoh client sessions).
//!
//! - a second wearable's first frame already knows what the first mapped;
//! - a tile one wearable changes reaches another (latency distribution
//!   printed; no timing is asserted, these machines are noisy);
//! - the router killed and restarted mid-walk loses no delta;
//! - a malformed, oversized or invalid delta is rejected with a reason and
//!   changes nothing;
//! - the time from a link's start to a whole 100 m x 100 m level's map
//!   merged into the global map (printed).
//!
//! The edge's link runs its own async runtime and blocks on it, so these
//! tests are plain `#[test]`s that run the server on a runtime of their own.

use std::time::{Duration, Instant};

use nalgebra::Vector2;
use wayfinder_api::map_tiles::{
    MAX_UPDATE_BYTES, MapAck, MapUpdate, TILE_AREA, Tile, TileDelta, TileId,
};
use wayfinder_api::{Building, FusionRule, keys};
use wayfinder_edge::mapping::global_map::GlobalMap;
use wayfinder_edge::sim::closed_loop::{
    Companions, MapShare, PoseSource, SimulateOptions, simulate,
};
use wayfinder_edge::sim::scene::LevelScene;
use wayfinder_edge::sync::link::{LinkConfig, LinkReport, SharedMapLink};
use wayfinder_server::sync::SyncConfig;
use wayfinder_tests::{Site, sample};

/// Polls `check` (every 2 ms) until it holds or `limit` passes.
fn eventually(limit: Duration, mut check: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < limit {
        if check() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    check()
}

/// What a walk's own map observed.
struct Observed {
    width: usize,
    cells: Vec<(usize, usize)>,
}

/// One closed-loop trial through a door of the mobility course, sharing
/// the map through `link`, then every update acknowledged: the cells known
/// before the first frame, the link's report, the cells the walk observed.
fn walk(building: &Building, link: &mut SharedMapLink) -> (usize, LinkReport, Observed) {
    let level = LevelScene::new(&building.levels[0]);
    let from = building.find_poi("Door 2").expect("poi");
    let to = building.find_poi("Exit door").expect("poi");
    let mut sim = simulate(
        &building.name,
        building.north_deg,
        &level,
        (&from.name, Vector2::from(from.at)),
        (&to.name, Vector2::from(to.at)),
        &SimulateOptions {
            pose: PoseSource::Truth,
            ..SimulateOptions::default()
        },
        Companions {
            share: Some(link as &mut dyn MapShare),
            vest: None,
            observer: None,
        },
        &mut |_, _| {},
    )
    .expect("walk");
    let prior = sim.report.prior_known_cells.expect("a shared map was used");
    let nav = sim.navigator.as_mut().expect("guided");
    // Hand over the rest and wait for every acknowledgement.
    assert!(
        eventually(Duration::from_secs(10), || {
            link.exchange(f64::MAX, nav);
            link.outstanding() == 0 && !nav.global_map().has_pending()
        }),
        "every update acknowledged: {:?}",
        link.report()
    );
    let gtm = nav.global_map();
    let observed = Observed {
        width: gtm.width(),
        cells: (0..gtm.height())
            .flat_map(|j| (0..gtm.width()).map(move |i| (i, j)))
            .filter(|&(i, j)| gtm.observed_here(i, j))
            .collect(),
    };
    (prior, link.report(), observed)
}

#[test]
fn the_second_wearable_starts_knowing_what_the_first_mapped() {
    let building = sample("mobility-course");
    let site = Site::new(&building, None);
    let cache = tempfile::tempdir().expect("tempdir");

    let mut a = site.link("wearable-a", &cache.path().join("a"), 0);
    let (prior_a, report_a, seen_a) = walk(&building, &mut a);
    assert_eq!(prior_a, 0, "nobody mapped the level before A");
    assert!(report_a.online_at_start && report_a.updates > 0);
    assert_eq!(report_a.rejected, 0);
    assert_eq!(report_a.unacknowledged_at_end, 0);
    assert!(report_a.uploaded_tiles > 0);

    // The server now holds A's evidence for (nearly) every cell A saw: a
    // cell is 0 only where A's hits and misses cancelled exactly.
    let grid = site.grid(0);
    let known = grid.iter().filter(|&&v| v != 0).count();
    let carried = seen_a
        .cells
        .iter()
        .filter(|&&(i, j)| grid[j * seen_a.width + i] != 0)
        .count();
    assert!(
        carried as f64 >= 0.97 * seen_a.cells.len() as f64,
        "{carried} of the {} cells A observed are in the shared map",
        seen_a.cells.len()
    );

    // B arrives: its first frame knows exactly the shared map.
    let mut b = site.link("wearable-b", &cache.path().join("b"), 0);
    let (prior_b, report_b, _) = walk(&building, &mut b);
    assert_eq!(prior_b, known, "B's prior is the fused map");
    assert!(report_b.downloaded_tiles > 0 && report_b.cached_tiles == 0);
    eprintln!(
        "A observed {} cells, uploaded {} tiles in {} updates; B started knowing {prior_b} cells",
        seen_a.cells.len(),
        report_a.uploaded_tiles,
        report_a.updates
    );

    // B's cache makes a third walk start from disk, asking only for
    // newer tiles.
    let finished = b.finish(
        &mut GlobalMap::new(1.0, 1.0, 0.05, FusionRule::default()),
        Duration::from_secs(5),
    );
    assert_eq!(finished.unacknowledged_at_end, 0);
    let again = site.link("wearable-b", &cache.path().join("b"), 0);
    let r = again.report();
    assert!(r.cached_tiles > 0, "{r:?}");
    assert_eq!(r.downloaded_tiles, 0, "the cache is up to date: {r:?}");
    assert_eq!(again.pois().len(), building.pois.len());
    drop(again);

    // With no router at all, the cache still gives the map and the POIs.
    let mut cfg = LinkConfig::new(
        vec!["tcp/127.0.0.1:1".into()],
        site.building_id,
        0,
        "wearable-b",
    );
    cfg.cache_root = Some(cache.path().join("b"));
    let mut offline = SharedMapLink::open(cfg).expect("opens offline");
    let mut map = GlobalMap::new(
        building.levels[0].size[0],
        building.levels[0].size[1],
        0.05,
        FusionRule::default(),
    );
    let now_known = site.grid(0).iter().filter(|&&v| v != 0).count();
    assert_eq!(offline.prior(&mut map), now_known, "the map as B left it");
    let r = offline.report();
    assert!(!r.online_at_start && r.cached_tiles > 0, "{r:?}");
    assert_eq!(offline.pois().len(), building.pois.len());
    assert!(!offline.online());
}

/// Latency from a wearable handing over a change to another wearable's
/// map holding it, over the server (fuse in SQLite, publish).
#[test]
fn a_changed_tile_reaches_the_other_wearable_and_the_latency_is_measured() {
    let building = sample("office");
    let site = Site::new(&building, None);
    let cache = tempfile::tempdir().expect("tempdir");
    let size = building.levels[0].size;
    let rule = FusionRule::default();
    let mut map_a = GlobalMap::new(size[0], size[1], 0.05, rule);
    let mut map_b = GlobalMap::new(size[0], size[1], 0.05, rule);
    let mut a = site.link("lat-a", cache.path(), 0);
    let mut b = site.link("lat-b", cache.path(), 0);
    a.prior(&mut map_a);
    b.prior(&mut map_b);
    // Subscriptions are in place once a first change round-trips.
    let mut latencies_ms = Vec::new();
    let rounds = 60;
    for round in 0..rounds + 1 {
        let (i, j) = (10 + (round * 37) % 500, 10 + (round * 11) % 300);
        assert!(
            eventually(Duration::from_secs(5), || a.outstanding() == 0),
            "A's previous update acknowledged"
        );
        map_a.begin_update();
        map_a.observe(i, j, rule.hit);
        let sent = Instant::now();
        a.exchange(round as f64, &mut map_a);
        let arrived = eventually(Duration::from_secs(5), || {
            b.exchange(round as f64, &mut map_b);
            map_b.shared(i, j) != 0
        });
        assert!(arrived, "round {round}: cell ({i}, {j}) reached B");
        let tile = TileId::of_cell(i, j).0;
        let at = b
            .receipts()
            .iter()
            .rev()
            .find(|r| r.tile == tile)
            .expect("a receipt")
            .at;
        if round > 0 {
            latencies_ms.push(at.duration_since(sent).as_secs_f64() * 1e3);
        }
    }
    latencies_ms.sort_by(f64::total_cmp);
    let q = |p: f64| latencies_ms[((latencies_ms.len() - 1) as f64 * p).round() as usize];
    eprintln!(
        "tile propagation A -> server -> B over {rounds} changes: p50 {:.2} ms, p90 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0)
    );
    assert_eq!(site.version(0), rounds as i64 + 1, "one version per change");
    let ra = a.report();
    assert_eq!((ra.acknowledged, ra.rejected), (rounds + 1, 0));
}

/// The router between wearables and server goes away mid-walk and comes
/// back on the same port: the wearable keeps mapping, its deltas wait, and
/// once the router is back the server holds every one exactly once; the
/// other wearable catches up too.
#[test]
fn killing_and_restarting_the_router_loses_no_delta() {
    let building = sample("office");
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let router_cfg = |listen: &str| SyncConfig {
        listen: vec![listen.into()],
        ..SyncConfig::default()
    };
    let open_router = |listen: &str| {
        let cfg = wayfinder_server::sync::zenoh_config(&router_cfg(listen)).expect("config");
        rt.block_on(async { zenoh::open(cfg).await })
            .expect("router")
    };
    let router = open_router("tcp/127.0.0.1:0");
    let locator: Vec<String> = rt
        .block_on(async { router.info().locators().await })
        .iter()
        .map(|l| l.to_string())
        .collect();
    // The server joins the router as a client (as behind zenohd).
    let site = Site::new(
        &building,
        Some(SyncConfig {
            mode: "client".into(),
            listen: Vec::new(),
            connect: locator.clone(),
            ..SyncConfig::default()
        }),
    );
    let cache = tempfile::tempdir().expect("tempdir");
    let size = building.levels[0].size;
    let rule = FusionRule::default();
    let mut map_a = GlobalMap::new(size[0], size[1], 0.05, rule);
    let mut map_b = GlobalMap::new(size[0], size[1], 0.05, rule);
    let mut a = site.link("walker-a", cache.path(), 0);
    let mut b = site.link("walker-b", cache.path(), 0);
    a.prior(&mut map_a);
    b.prior(&mut map_b);

    // Batch k marks column 20 k, rows 0..100, with k hits.
    let mut t = 0.0;
    let mut batch = |map: &mut GlobalMap, link: &mut SharedMapLink, k: usize| {
        map.begin_update();
        for j in 0..100 {
            for _ in 0..k {
                map.observe(20 * k, j, rule.hit);
            }
        }
        t += 1.0;
        link.exchange(t, map);
    };
    batch(&mut map_a, &mut a, 1);
    assert!(eventually(Duration::from_secs(10), || a.outstanding() == 0));

    rt.block_on(async { router.close().await })
        .expect("router closed");
    assert!(
        eventually(Duration::from_secs(10), || !a.online()),
        "A notices the router is gone"
    );
    // Mapping goes on: four batches, of which at most two become updates
    // (one in flight, one queued); the rest sums, in A's map or in the
    // queued update. Which, depends on when the uploader task takes the
    // first one off the queue (a CI run saw batches 3-5 in one update).
    for k in 2..=5 {
        batch(&mut map_a, &mut a, k);
    }
    let offline_updates = a.report().updates - 1;
    assert!(
        (1..=2).contains(&a.outstanding()) && (1..=2).contains(&offline_updates),
        "outstanding {}, updates while offline {offline_updates}, pending {}: {:?}",
        a.outstanding(),
        map_a.has_pending(),
        a.report()
    );

    let router = open_router(&locator[0]);
    assert!(
        eventually(Duration::from_secs(30), || {
            a.exchange(t, &mut map_a);
            a.outstanding() == 0 && !map_a.has_pending()
        }),
        "every delta acknowledged after the router came back: {:?}",
        a.report()
    );
    let grid = site.grid(0);
    let width = map_a.width();
    for k in 1..=5usize {
        for j in 0..100 {
            let want = (k as i32 * rule.hit as i32).min(rule.max as i32) as i16;
            assert_eq!(
                grid[j * width + 20 * k],
                want,
                "batch {k} row {j}: fused once"
            );
        }
    }
    let r = a.report();
    assert!(r.resends >= 1 && r.reconnections >= 1, "{r:?}");
    assert_eq!(r.rejected, 0);
    // B hears of batches 2-5 (live, or by asking since= on reconnecting).
    assert!(
        eventually(Duration::from_secs(15), || {
            b.exchange(t, &mut map_b);
            (1..=5).all(|k| map_b.shared(20 * k, 50) != 0)
        }),
        "B caught up"
    );
    drop(site);
    let _ = rt.block_on(async { router.close().await });
}

/// A device's malformed, oversized or invalid delta is answered with the
/// reason and changes nothing.
#[test]
fn a_bad_delta_is_rejected_with_a_reason_and_changes_nothing() {
    let building = sample("office");
    let site = Site::new(&building, None);
    let (b, level) = (site.building_id, 0);
    let session = site
        .rt
        .block_on(wayfinder_edge::sync::connect(&site.endpoints))
        .expect("session");
    let acks = site
        .rt
        .block_on(async {
            session
                .declare_subscriber(keys::acks(b, level, "rogue"))
                .await
        })
        .expect("subscribe");
    let ask = |payload: Vec<u8>| -> MapAck {
        site.rt
            .block_on(async { session.put(keys::updates(b, level, "rogue"), payload).await })
            .expect("put");
        let sample = site
            .rt
            .block_on(async {
                tokio::time::timeout(Duration::from_secs(10), acks.recv_async()).await
            })
            .expect("an acknowledgement in time")
            .expect("sample");
        serde_json::from_slice(&sample.payload().to_bytes()).expect("ack JSON")
    };

    let junk = ask(b"not a map update".to_vec());
    assert!(
        junk.error
            .as_deref()
            .is_some_and(|e| e.contains("does not decode")),
        "{junk:?}"
    );
    let mut big = b"WFMU".to_vec();
    big.resize(MAX_UPDATE_BYTES + 1, 0);
    let oversized = ask(big);
    assert!(
        oversized
            .error
            .as_deref()
            .is_some_and(|e| e.contains("limit")),
        "{oversized:?}"
    );
    let outside = MapUpdate {
        sequence: 5,
        tiles: vec![TileDelta {
            tile: TileId { tx: 40, ty: 0 },
            cells: vec![(0, 85)],
        }],
    };
    let invalid = ask(outside.encode());
    assert_eq!(invalid.sequence, Some(5));
    assert!(
        invalid
            .error
            .as_deref()
            .is_some_and(|e| e.contains("outside level 0")),
        "{invalid:?}"
    );
    assert_eq!(site.version(0), 0, "nothing fused");
    assert!(site.grid(0).iter().all(|&v| v == 0));

    // A good one after the bad ones is fused.
    let good = ask(MapUpdate {
        sequence: 6,
        tiles: vec![TileDelta {
            tile: TileId { tx: 0, ty: 0 },
            cells: vec![(0, 85)],
        }],
    }
    .encode());
    assert_eq!(
        (good.error, good.version, good.changed_tiles),
        (None, Some(1), 1)
    );
    site.rt
        .block_on(async { session.close().await })
        .expect("close");
}

/// The time from a link's start (session, subscriptions, presence, the
/// since= download) to a fully mapped 100 m x 100 m level merged into the
/// global map as the prior. Printed, not asserted.
#[test]
fn a_whole_100_m_level_is_ready_and_its_time_is_measured() {
    let mut building = sample("office");
    building.name = "Big Hall".into();
    building.levels.truncate(1);
    building.levels[0].size = [100.0, 100.0];
    building
        .pois
        .retain(|p| p.level == building.levels[0].level);
    let site = Site::new(&building, None);
    let level = building.levels[0].level;
    // Every cell known: 64 dense tiles.
    let rule = FusionRule::default();
    for ty in 0..8u32 {
        let update = MapUpdate {
            sequence: 0,
            tiles: (0..8u32)
                .map(|tx| TileDelta {
                    tile: TileId { tx, ty },
                    cells: (0..TILE_AREA)
                        .filter(|&k| {
                            let (i, j) = TileId { tx, ty }.cell(k as u16);
                            i < 2000 && j < 2000
                        })
                        .map(|k| (k as u16, if k % 100 == 0 { rule.max } else { rule.min }))
                        .collect(),
                })
                .collect(),
        };
        site.rt
            .block_on(
                site.store
                    .merge_map_update(site.building_id, level, None, &update, &rule),
            )
            .expect("seed");
    }
    let cache = tempfile::tempdir().expect("tempdir");
    let mut times_ms = Vec::new();
    for run in 0..3 {
        let start = Instant::now();
        let mut map = GlobalMap::new(100.0, 100.0, 0.05, rule);
        let mut link = site.link(
            &format!("big-{run}"),
            &cache.path().join(run.to_string()),
            level,
        );
        let known = link.prior(&mut map);
        times_ms.push(start.elapsed().as_secs_f64() * 1e3);
        assert_eq!(known, 2000 * 2000);
        assert_eq!(link.report().downloaded_tiles, 64);
        assert_eq!(map.shared(0, 0), rule.max);
        let _ = link.finish(&mut map, Duration::from_secs(1));
    }
    let tile_bytes = Tile::unknown(TileId { tx: 0, ty: 0 }).cells.len() * 2;
    eprintln!(
        "100 m x 100 m level (64 tiles, {} MB) from link start to the map ready: {:.0} / {:.0} / {:.0} ms",
        64 * tile_bytes / 1_000_000,
        times_ms[0],
        times_ms[1],
        times_ms[2]
    );
}

/// The official Python Zenoh client (`eclipse-zenoh`) reads a building's
/// POIs with the README's script, using only the documented keys and
/// payloads. `.ci/run` installs the package and sets
/// `WAYFINDER_REQUIRE_PYTHON_ZENOH=1`, so in CI a missing package fails;
/// elsewhere the test says loudly that it was skipped.
#[test]
fn the_python_zenoh_client_reads_the_pois() {
    let has_zenoh = std::process::Command::new("python3")
        .args(["-c", "import zenoh"])
        .status()
        .is_ok_and(|s| s.success());
    if !has_zenoh {
        assert!(
            std::env::var_os("WAYFINDER_REQUIRE_PYTHON_ZENOH").is_none(),
            "WAYFINDER_REQUIRE_PYTHON_ZENOH is set but python3 cannot import zenoh"
        );
        eprintln!(
            "SKIPPED: the Python package eclipse-zenoh is not installed (pip install \"eclipse-zenoh==1.10.*\")"
        );
        return;
    }
    let building = sample("office");
    let site = Site::new(&building, None);
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../ops/zenoh/read_pois.py");
    let out = std::process::Command::new("python3")
        .arg(&script)
        .arg(&site.endpoints[0])
        .arg("hall of engineering")
        .output()
        .expect("python3 runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.starts_with(&format!(
            "{} (id {}): {} POIs",
            building.name,
            site.building_id,
            building.pois.len()
        )),
        "{stdout}"
    );
    for p in &building.pois {
        assert!(
            stdout
                .lines()
                .any(|l| l.starts_with(&format!("{}\t", p.name))),
            "{} missing from {stdout}",
            p.name
        );
    }
    let none = std::process::Command::new("python3")
        .arg(&script)
        .arg(&site.endpoints[0])
        .arg("no such building")
        .output()
        .expect("python3 runs");
    assert!(!none.status.success());
    assert!(String::from_utf8_lossy(&none.stderr).contains("no building is named like"));
}

/// A wearable that starts where no router answers walks offline, and goes
/// live by itself when the building's server comes up: the map version it
/// missed arrives and its own evidence is fused.
#[test]
fn a_wearable_that_starts_offline_goes_live_when_the_server_comes_up() {
    let building = sample("office");
    // A free port, then nothing listening on it.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let size = building.levels[0].size;
    let rule = FusionRule::default();
    let mut map = GlobalMap::new(size[0], size[1], 0.05, rule);
    // The building will get id 1 in the fresh store.
    let mut cfg = LinkConfig::new(vec![endpoint.clone()], 1, 0, "late-starter");
    cfg.upload_period_s = 0.0;
    let mut link = SharedMapLink::open(cfg).expect("opens offline");
    assert!(!link.report().online_at_start && !link.online());
    map.begin_update();
    map.observe(5, 5, rule.hit);
    link.exchange(0.0, &mut map);

    // The server comes up holding someone else's change.
    let other = MapUpdate {
        sequence: 0,
        tiles: vec![TileDelta {
            tile: TileId { tx: 1, ty: 0 },
            cells: vec![(0, rule.max)],
        }],
    };
    let site = Site::seeded(
        &building,
        Some(SyncConfig {
            listen: vec![endpoint],
            ..SyncConfig::default()
        }),
        &[other],
    );
    assert_eq!(site.building_id, 1);
    assert!(
        eventually(Duration::from_secs(20), || {
            link.exchange(1.0, &mut map);
            link.online() && link.outstanding() == 0 && map.shared(256, 0) == rule.max
        }),
        "live: {:?}",
        link.report()
    );
    let r = link.report();
    assert!(r.reconnections >= 1 && r.acknowledged == 1, "{r:?}");
    assert_eq!(site.grid(0)[5 * map.width() + 5], rule.hit);
}
