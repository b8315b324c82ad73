//! Shared helpers of Wayfinder's integration tests (`tests/*.rs`): a
//! building server on loopback.

use std::time::Duration;

use tokio::runtime::Runtime;
use wayfinder_api::map_tiles::MapUpdate;
use wayfinder_api::{Building, FusionRule, samples};
use wayfinder_edge::sync::link::{LinkConfig, SharedMapLink};
use wayfinder_server::Store;
use wayfinder_server::sync::{Sync, SyncConfig};

/// A building server on loopback.
pub struct Site {
    /// The runtime the server runs on.
    pub rt: Runtime,
    /// Its store (SQLite in memory).
    pub store: Store,
    /// Its Zenoh face (None once closed).
    pub server: Option<Sync>,
    /// The building's id.
    pub building_id: i64,
    /// The router's endpoints.
    pub endpoints: Vec<String>,
}

impl Site {
    /// A server (Zenoh router on a free port, or `cfg`) holding `building`.
    pub fn new(building: &Building, cfg: Option<SyncConfig>) -> Site {
        Site::seeded(building, cfg, &[])
    }

    /// [`Site::new`] with `seed` fused into level 0 before it serves.
    pub fn seeded(building: &Building, cfg: Option<SyncConfig>, seed: &[MapUpdate]) -> Site {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("runtime");
        let (store, building_id) = rt.block_on(async {
            let store = Store::open("sqlite::memory:").await.expect("store");
            let id = store
                .import(building, &[])
                .await
                .expect("import")
                .building
                .id;
            for update in seed {
                store
                    .merge_map_update(id, 0, None, update, &FusionRule::default())
                    .await
                    .expect("seed");
            }
            (store, id)
        });
        let cfg = cfg.unwrap_or(SyncConfig {
            listen: vec!["tcp/127.0.0.1:0".into()],
            ..SyncConfig::default()
        });
        let server = rt
            .block_on(Sync::start(
                store.clone(),
                &cfg,
                tokio::sync::broadcast::channel(256).0,
            ))
            .expect("server");
        let endpoints = if cfg.connect.is_empty() {
            rt.block_on(server.locators())
        } else {
            cfg.connect.clone()
        };
        Site {
            rt,
            store,
            server: Some(server),
            building_id,
            endpoints,
        }
    }

    /// A shared-map link of `device` to the building's `level`, uploading at once.
    pub fn link(&self, device: &str, cache: &std::path::Path, level: i32) -> SharedMapLink {
        let mut cfg = LinkConfig::new(self.endpoints.clone(), self.building_id, level, device);
        cfg.cache_root = Some(cache.to_path_buf());
        cfg.upload_period_s = 0.0;
        cfg.resend_after = Duration::from_millis(500);
        SharedMapLink::open(cfg).expect("link")
    }

    /// The server's fused level, row-major.
    pub fn grid(&self, level: i32) -> Vec<i16> {
        self.rt
            .block_on(self.store.level_grid(self.building_id, level))
            .expect("grid")
            .cells
    }

    /// The level's map version.
    pub fn version(&self, level: i32) -> i64 {
        self.rt
            .block_on(self.store.map_version(self.building_id, level))
            .expect("version")
    }
}

impl Drop for Site {
    fn drop(&mut self) {
        if let Some(s) = self.server.take() {
            let _ = self.rt.block_on(s.close());
        }
    }
}

/// A sample building.
pub fn sample(name: &str) -> Building {
    samples::load(name).expect("sample").expect("valid")
}
