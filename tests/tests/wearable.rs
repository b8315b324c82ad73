//! The live wearable against a real building server (SQLite store, Zenoh
//! router on loopback), as `demo` runs it: it finds the building by name and
//! by GPS, guides its simulated walker there while sharing its map, and on
//! the next start with the server unreachable works from its cache, or says
//! clearly that it cannot.

use std::time::{Duration, Instant};

use wayfinder_edge::live::catalogue::{BuildingQuery, BuildingRef, Catalogue};
use wayfinder_edge::live::engine::{NavigationRequest, Wearable, WearableConfig};
use wayfinder_edge::live::source::SimSource;
use wayfinder_edge::live::status::NavState;
use wayfinder_tests::{Site, sample};

fn wearable(endpoints: &[String], cache: &std::path::Path) -> Wearable {
    let office = sample("office");
    Wearable::start(
        Box::new(SimSource::new(office, "office", 1, Default::default())),
        WearableConfig {
            catalogue: Catalogue::servers(endpoints.to_vec(), cache.to_path_buf()),
            vest: None,
            device_id: "wearable-test".into(),
            speed: 1000.0,
            out: None,
            share_map: true,
        },
    )
}

fn wait_end(w: &Wearable, limit: Duration) -> NavState {
    let start = Instant::now();
    while start.elapsed() < limit {
        let s = w.status().state;
        if !s.running() {
            return s;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    w.status().state
}

#[test]
fn a_wearable_finds_the_building_on_the_server_guides_shares_and_then_works_offline() {
    let office = sample("office");
    let mut site = Site::new(&office, None);
    let cache = tempfile::tempdir().expect("cache");
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let w = wearable(&site.endpoints, cache.path());

    let by_name = rt
        .block_on(
            w.catalogue()
                .buildings(&BuildingQuery::Name("engineering".into())),
        )
        .expect("by name");
    assert!(!by_name.offline);
    assert_eq!(
        by_name.value.iter().map(|b| b.id).collect::<Vec<_>>(),
        [site.building_id]
    );
    let near = rt
        .block_on(w.catalogue().buildings(&BuildingQuery::Near {
            lat: office.origin.lat,
            lon: office.origin.lon,
            radius_m: 200.0,
        }))
        .expect("by GPS");
    assert_eq!(near.value.first().map(|b| b.id), Some(site.building_id));

    let version_before = site.version(0);
    let req = NavigationRequest {
        building: Some(BuildingRef::Id(site.building_id)),
        from: "Kitchen".into(),
        to: "fridge".into(),
    };
    let started = rt.block_on(w.navigate(&req)).expect("started");
    assert_eq!(started.building_id, Some(site.building_id));
    assert!(!started.offline);
    assert_eq!(
        wait_end(&w, Duration::from_secs(240)),
        NavState::Arrived,
        "{:?}",
        w.status()
    );
    let finished = w.take_finished().expect("the trip's end");
    let report = finished.outcome.expect("outcome").report;
    assert!(
        report["uploaded_tiles"].as_u64().expect("uploads") > 0,
        "{report:#}"
    );
    assert!(
        site.version(0) > version_before,
        "the server fused the wearable's map"
    );
    drop(w);

    // The server goes away: the next start works from the cache ...
    if let Some(server) = site.server.take() {
        site.rt.block_on(server.close()).expect("close");
    }
    let w = wearable(&site.endpoints, cache.path());
    let offline = rt
        .block_on(
            w.catalogue()
                .buildings(&BuildingQuery::Name("engineering".into())),
        )
        .expect("the cache answers");
    assert!(offline.offline);
    assert_eq!(offline.value.first().map(|b| b.id), Some(site.building_id));
    let started = rt.block_on(w.navigate(&req)).expect("started offline");
    assert!(started.offline, "the status says the data is the cache's");
    assert_eq!(
        wait_end(&w, Duration::from_secs(240)),
        NavState::Arrived,
        "{:?}",
        w.status()
    );

    // ... and a wearable with nothing cached says why it cannot.
    let empty = tempfile::tempdir().expect("empty cache");
    let w = wearable(&site.endpoints, empty.path());
    let refused = rt.block_on(w.navigate(&req)).expect_err("nothing to go on");
    assert_eq!(refused.status, 503);
    assert!(
        refused.message.contains("cannot be reached"),
        "{}",
        refused.message
    );
    assert_eq!(w.status().state, NavState::Idle);
}

/// A building is found by id online however many buildings the server
/// holds (a name search lists at most 50, by name).
#[test]
fn a_building_is_found_by_id_among_many() {
    let office = sample("office");
    let site = Site::new(&office, None);
    site.rt.block_on(async {
        for i in 0..55 {
            let mut other = office.clone();
            // Names that sort before the office's.
            other.name = format!("Aardvark annex {i:02}");
            site.store.import(&other, &[]).await.expect("import");
        }
    });
    let cache = tempfile::tempdir().expect("cache");
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let w = wearable(&site.endpoints, cache.path());
    let all = rt
        .block_on(w.catalogue().buildings(&BuildingQuery::Name(String::new())))
        .expect("list");
    assert!(
        all.value.iter().all(|b| b.id != site.building_id),
        "the office is beyond the name list's first page"
    );
    let found = rt
        .block_on(w.catalogue().building(&BuildingRef::Id(site.building_id)))
        .expect("found by id");
    assert!(!found.offline);
    assert_eq!(found.value.id, site.building_id);
    assert_eq!(found.value.name, office.name);
    let missing = rt.block_on(w.catalogue().building(&BuildingRef::Id(999_999)));
    assert!(
        missing.is_err(),
        "no such building: {:?}",
        missing.map(|f| f.value.id)
    );
}
