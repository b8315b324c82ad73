//! Shared traversability maps: wearables' uploads fused into per-level
//! log-odds tiles (clamped, [`FusionRule`]), downloads of the tiles changed
//! since a version, and the whole level's grid for export.
//!
//! Concurrency: an upload is one write transaction that first bumps the
//! level's version row, which PostgreSQL locks until commit (and SQLite's
//! `BEGIN IMMEDIATE` holds the database's write lock): uploads to one level
//! fuse one after the other, each reading the tiles the previous one
//! wrote, so none is lost, across any number of server processes.

use std::collections::HashMap;

use sqlx::Row;
use wayfinder_api::FusionRule;
use wayfinder_api::map_tiles::{CELL_M, MapUpdate, TILE_AREA, TILE_CELLS, Tile, TileId, TileSet};

use super::buildings::invalid;
use super::{Store, StoreError, now_ms};

/// How long the server keeps each fused upload's record, ms (7 days): a
/// repeat of an upload (another server's copy from the Zenoh mesh, or a
/// wearable's resend after an outage) comes within seconds or hours; after
/// that the record is pruned, and only the wearable's highest sequence is
/// kept ([`Store::prune_map_uploads`]).
pub const UPLOAD_MEMORY_MS: i64 = 7 * 24 * 3_600_000;

/// What an upload did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Merged {
    /// The level's map version after it.
    pub version: i64,
    /// The tiles whose cells changed (they carry `version` now).
    pub changed: Vec<TileId>,
    /// Whether this upload had been fused already (by this or another
    /// server) and was skipped.
    pub duplicate: bool,
}

/// A level's whole fused grid, row-major from cell (0, 0) (`y` up).
#[derive(Debug, Clone, PartialEq)]
pub struct LevelGrid {
    /// Cells in x.
    pub width: usize,
    /// Cells in y.
    pub height: usize,
    /// `width * height` log-odds, index `j * width + i`.
    pub cells: Vec<i16>,
    /// The map version.
    pub version: i64,
}

/// A level's extent in cells.
fn extent_cells(width_m: f64, depth_m: f64) -> (usize, usize) {
    (
        (width_m / CELL_M - 1e-9).ceil().max(1.0) as usize,
        (depth_m / CELL_M - 1e-9).ceil().max(1.0) as usize,
    )
}

fn encode_cells(cells: &[i16]) -> Vec<u8> {
    cells.iter().flat_map(|c| c.to_le_bytes()).collect()
}

fn decode_cells(bytes: &[u8]) -> Result<Vec<i16>, StoreError> {
    if bytes.len() != TILE_AREA * 2 {
        return Err(StoreError::Corrupt(format!(
            "a stored tile has {} bytes, not {}",
            bytes.len(),
            TILE_AREA * 2
        )));
    }
    Ok(bytes
        .chunks_exact(2)
        .map(|b| i16::from_le_bytes([b[0], b[1]]))
        .collect())
}

impl Store {
    /// Forgets the records of uploads fused before `before_ms` (ms since
    /// the epoch), so that `map_uploads` does not grow without end: per
    /// wearable and level, the highest sequence forgotten is kept as a
    /// horizon, and an upload at or below it is skipped as a duplicate
    /// (a wearable's sequence numbers only grow). One write transaction;
    /// the number of records deleted.
    pub async fn prune_map_uploads(&self, before_ms: i64) -> Result<u64, StoreError> {
        let mut tx = self.begin_write().await?;
        sqlx::query(self.sql(
            "INSERT INTO map_upload_horizons (building_id, level, device_id, sequence) \
             SELECT building_id, level, device_id, MAX(sequence) FROM map_uploads \
             WHERE fused_ms < $1 GROUP BY building_id, level, device_id \
             ON CONFLICT (building_id, level, device_id) DO UPDATE SET sequence = \
             CASE WHEN excluded.sequence > map_upload_horizons.sequence \
             THEN excluded.sequence ELSE map_upload_horizons.sequence END",
        ))
        .bind(before_ms)
        .execute(&mut *tx)
        .await?;
        let deleted = sqlx::query(self.sql("DELETE FROM map_uploads WHERE fused_ms < $1"))
            .bind(before_ms)
            .execute(&mut *tx)
            .await?
            .rows_affected();
        tx.commit().await?;
        Ok(deleted)
    }

    /// The level's extent in cells, or NotFound.
    async fn level_extent(
        &self,
        building_id: i64,
        level: i32,
    ) -> Result<(usize, usize), StoreError> {
        let row = sqlx::query(
            self.sql("SELECT width_m, depth_m FROM levels WHERE building_id = $1 AND level = $2"),
        )
        .bind(building_id)
        .bind(level as i64)
        .fetch_optional(&self.pool)
        .await?;
        match row {
            Some(r) => Ok(extent_cells(r.try_get("width_m")?, r.try_get("depth_m")?)),
            None => {
                // Say whether the building or the level is missing.
                self.building(building_id).await?;
                Err(StoreError::NotFound(format!(
                    "building {building_id} has no level {level}"
                )))
            }
        }
    }

    /// Fuses a wearable's upload into the level's tiles. Every cell must lie
    /// inside the level; a rejected upload changes nothing. With a
    /// `device_id` and a non-zero `update.sequence`, an upload already fused
    /// (by any server on this database) is skipped.
    pub async fn merge_map_update(
        &self,
        building_id: i64,
        level: i32,
        device_id: Option<&str>,
        update: &MapUpdate,
        rule: &FusionRule,
    ) -> Result<Merged, StoreError> {
        let (width, height) = self.level_extent(building_id, level).await?;
        for (k, delta) in update.tiles.iter().enumerate() {
            for &(index, _) in &delta.cells {
                let (i, j) = delta.tile.cell(index);
                if i >= width || j >= height {
                    return Err(invalid(
                        &format!("tiles[{k}]"),
                        format!(
                            "tile ({}, {}) cell {index} is cell ({i}, {j}), outside level {level} ({width} x {height} cells of {} m)",
                            delta.tile.tx, delta.tile.ty, CELL_M
                        ),
                    ));
                }
            }
        }
        let mut tx = self.begin_write().await?;
        if let Some(device) = device_id.filter(|_| update.sequence > 0) {
            // At or below the horizon: fused already, its record pruned
            // (see `prune_map_uploads`).
            let horizon: Option<i64> = sqlx::query(self.sql(
                "SELECT sequence FROM map_upload_horizons \
                 WHERE building_id = $1 AND level = $2 AND device_id = $3",
            ))
            .bind(building_id)
            .bind(level as i64)
            .bind(device.to_string())
            .fetch_optional(&mut *tx)
            .await?
            .map(|r| r.try_get("sequence"))
            .transpose()?;
            let forgotten = horizon.is_some_and(|h| update.sequence as i64 <= h);
            let first = !forgotten
                && sqlx::query(self.sql(
                    "INSERT INTO map_uploads (building_id, level, device_id, sequence, fused_ms) \
                 VALUES ($1, $2, $3, $4, $5) ON CONFLICT DO NOTHING",
                ))
                .bind(building_id)
                .bind(level as i64)
                .bind(device.to_string())
                .bind(update.sequence as i64)
                .bind(now_ms())
                .execute(&mut *tx)
                .await?
                .rows_affected()
                    == 1;
            if !first {
                tx.rollback().await?;
                return Ok(Merged {
                    version: self.map_version(building_id, level).await?,
                    changed: Vec::new(),
                    duplicate: true,
                });
            }
        }
        sqlx::query(self.sql(
            "INSERT INTO map_levels (building_id, level, version) VALUES ($1, $2, 0) \
             ON CONFLICT (building_id, level) DO NOTHING",
        ))
        .bind(building_id)
        .bind(level as i64)
        .execute(&mut *tx)
        .await?;
        let version: i64 = sqlx::query(self.sql(
            "UPDATE map_levels SET version = version + 1 WHERE building_id = $1 AND level = $2 \
             RETURNING version",
        ))
        .bind(building_id)
        .bind(level as i64)
        .fetch_one(&mut *tx)
        .await?
        .try_get("version")?;
        let now = now_ms();
        let mut changed = Vec::new();
        for delta in &update.tiles {
            let row = sqlx::query(self.sql(
                "SELECT cells FROM map_tiles WHERE building_id = $1 AND level = $2 AND tx = $3 AND ty = $4",
            ))
            .bind(building_id)
            .bind(level as i64)
            .bind(delta.tile.tx as i64)
            .bind(delta.tile.ty as i64)
            .fetch_optional(&mut *tx)
            .await?;
            let mut tile = Tile::unknown(delta.tile);
            if let Some(r) = row {
                tile.cells = decode_cells(&r.try_get::<Vec<u8>, _>("cells")?)?;
            }
            let before = tile.cells.clone();
            tile.fuse(delta, rule);
            if tile.cells == before {
                continue;
            }
            sqlx::query(self.sql(
                "INSERT INTO map_tiles (building_id, level, tx, ty, version, cells, updated_ms) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7) \
                 ON CONFLICT (building_id, level, tx, ty) DO UPDATE SET \
                 version = excluded.version, cells = excluded.cells, updated_ms = excluded.updated_ms",
            ))
            .bind(building_id)
            .bind(level as i64)
            .bind(delta.tile.tx as i64)
            .bind(delta.tile.ty as i64)
            .bind(version)
            .bind(encode_cells(&tile.cells))
            .bind(now)
            .execute(&mut *tx)
            .await?;
            changed.push(delta.tile);
        }
        tx.commit().await?;
        Ok(Merged {
            version,
            changed,
            duplicate: false,
        })
    }

    /// The level's map version (0: never mapped).
    pub async fn map_version(&self, building_id: i64, level: i32) -> Result<i64, StoreError> {
        let row = sqlx::query(
            self.sql("SELECT version FROM map_levels WHERE building_id = $1 AND level = $2"),
        )
        .bind(building_id)
        .bind(level as i64)
        .fetch_optional(&self.pool)
        .await?;
        Ok(match row {
            Some(r) => r.try_get("version")?,
            None => 0,
        })
    }

    /// The tiles changed after version `since` (all with `since` = 0),
    /// with the level's version: ask `since` = that next time. The version
    /// is read first, so a merge committing meanwhile is sent again next
    /// time rather than missed.
    pub async fn tiles_since(
        &self,
        building_id: i64,
        level: i32,
        since: i64,
    ) -> Result<TileSet, StoreError> {
        self.level_extent(building_id, level).await?;
        let level_version = self.map_version(building_id, level).await?;
        let rows = sqlx::query(self.sql(
            "SELECT tx, ty, version, cells FROM map_tiles \
             WHERE building_id = $1 AND level = $2 AND version > $3 ORDER BY ty, tx",
        ))
        .bind(building_id)
        .bind(level as i64)
        .bind(since)
        .fetch_all(&self.pool)
        .await?;
        let mut tiles = Vec::with_capacity(rows.len());
        for r in rows {
            tiles.push(Tile {
                id: TileId {
                    tx: r.try_get::<i64, _>("tx")? as u32,
                    ty: r.try_get::<i64, _>("ty")? as u32,
                },
                version: r.try_get("version")?,
                cells: decode_cells(&r.try_get::<Vec<u8>, _>("cells")?)?,
            });
        }
        Ok(TileSet {
            level_version,
            tiles,
        })
    }

    /// The level's whole fused grid (unknown where nothing was uploaded).
    pub async fn level_grid(&self, building_id: i64, level: i32) -> Result<LevelGrid, StoreError> {
        let (width, height) = self.level_extent(building_id, level).await?;
        let set = self.tiles_since(building_id, level, 0).await?;
        let mut cells = vec![0i16; width * height];
        let by_id: HashMap<TileId, &Tile> = set.tiles.iter().map(|t| (t.id, t)).collect();
        for (id, tile) in by_id {
            let (i0, j0) = (id.tx as usize * TILE_CELLS, id.ty as usize * TILE_CELLS);
            for v in 0..TILE_CELLS {
                let j = j0 + v;
                if j >= height {
                    break;
                }
                for u in 0..TILE_CELLS.min(width.saturating_sub(i0)) {
                    cells[j * width + i0 + u] = tile.cells[v * TILE_CELLS + u];
                }
            }
        }
        Ok(LevelGrid {
            width,
            height,
            cells,
            version: set.level_version,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::test_stores;
    use wayfinder_api::map_tiles::TileDelta;

    fn update(tile: (u32, u32), cells: &[(u16, i16)]) -> MapUpdate {
        MapUpdate {
            sequence: 0,
            tiles: vec![TileDelta {
                tile: TileId {
                    tx: tile.0,
                    ty: tile.1,
                },
                cells: cells.to_vec(),
            }],
        }
    }

    /// How many upload records the store holds (`map_uploads`' rows).
    async fn upload_records(store: &Store) -> i64 {
        sqlx::query("SELECT COUNT(*) AS n FROM map_uploads")
            .fetch_one(&store.pool)
            .await
            .expect("count")
            .try_get("n")
            .expect("n")
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn pruned_upload_records_still_skip_their_repeats() {
        for store in test_stores::all("map_prune").await {
            let who = test_stores::label(&store);
            let b = wayfinder_api::samples::load("office")
                .expect("sample")
                .expect("valid");
            let id = store.import(&b, &[]).await.expect("import").building.id;
            let rule = FusionRule::default();
            let numbered = |sequence: u64| MapUpdate {
                sequence,
                ..update((0, 0), &[(0, 10)])
            };
            for (device, sequence) in [("a", 5), ("a", 7), ("b", 3)] {
                let m = store
                    .merge_map_update(id, 0, Some(device), &numbered(sequence), &rule)
                    .await
                    .expect("merge");
                assert!(!m.duplicate, "{who}");
            }
            assert_eq!(upload_records(&store).await, 3, "{who}");
            // Nothing is older than an hour ago: nothing pruned.
            let hour_ago = super::super::now_ms() - 3_600_000;
            assert_eq!(
                store.prune_map_uploads(hour_ago).await.expect("prune"),
                0,
                "{who}"
            );
            assert_eq!(upload_records(&store).await, 3, "{who}");
            // All of it is older than a moment from now.
            let soon = super::super::now_ms() + 1;
            assert_eq!(
                store.prune_map_uploads(soon).await.expect("prune"),
                3,
                "{who}"
            );
            assert_eq!(upload_records(&store).await, 0, "{who}");
            let version = store.map_version(id, 0).await.expect("version");
            // Repeats of forgotten uploads (and anything older) are still
            // skipped, per wearable; newer ones fuse.
            for (device, sequence, duplicate) in [
                ("a", 7, true),
                ("a", 6, true),
                ("b", 3, true),
                ("a", 8, false),
                ("b", 4, false),
            ] {
                let m = store
                    .merge_map_update(id, 0, Some(device), &numbered(sequence), &rule)
                    .await
                    .expect("merge");
                assert_eq!(m.duplicate, duplicate, "{who}: {device} {sequence}");
            }
            assert_eq!(
                store.map_version(id, 0).await.expect("version"),
                version + 2,
                "{who}"
            );
            // A second prune keeps the higher horizon.
            store
                .prune_map_uploads(super::super::now_ms() + 1)
                .await
                .expect("prune");
            let m = store
                .merge_map_update(id, 0, Some("a"), &numbered(8), &rule)
                .await
                .expect("merge");
            assert!(m.duplicate, "{who}");
        }
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn uploads_fuse_with_clamping_and_tiles_come_back_since_a_version() {
        for store in test_stores::all("map_fuse").await {
            let b = wayfinder_api::samples::load("office")
                .expect("sample")
                .expect("valid");
            let id = store.import(&b, &[]).await.expect("import").building.id;
            let rule = FusionRule::default();
            assert_eq!(store.map_version(id, 0).await.expect("version"), 0);
            let m1 = store
                .merge_map_update(id, 0, None, &update((0, 0), &[(0, 85), (1, -41)]), &rule)
                .await
                .expect("merge");
            assert_eq!(m1.version, 1);
            assert_eq!(m1.changed, [TileId { tx: 0, ty: 0 }]);
            let m2 = store
                .merge_map_update(id, 0, None, &update((1, 0), &[(7, 30000)]), &rule)
                .await
                .expect("merge");
            let m3 = store
                .merge_map_update(id, 0, None, &update((0, 0), &[(0, 85)]), &rule)
                .await
                .expect("merge");
            assert_eq!(m3.version, 3);
            let all = store.tiles_since(id, 0, 0).await.expect("tiles");
            assert_eq!(all.level_version, 3);
            assert_eq!(all.tiles.len(), 2);
            assert_eq!(&all.tiles[0].cells[..2], &[170, -41]);
            assert_eq!(all.tiles[1].cells[7], rule.max, "clamped");
            let newer = store.tiles_since(id, 0, m2.version).await.expect("tiles");
            assert_eq!(
                newer.tiles.iter().map(|t| t.id).collect::<Vec<_>>(),
                [TileId { tx: 0, ty: 0 }]
            );
            // The office is 40 m wide: cells from 800 on are outside.
            let outside = update((3, 0), &[(200, 85)]);
            let err = store
                .merge_map_update(id, 0, None, &outside, &rule)
                .await
                .expect_err("outside");
            assert!(err.to_string().contains("outside level 0"), "{err}");
            assert_eq!(
                store.map_version(id, 0).await.expect("version"),
                3,
                "nothing changed"
            );
            let missing = store
                .merge_map_update(id, 9, None, &update((0, 0), &[(0, 1)]), &rule)
                .await;
            assert!(
                matches!(missing, Err(StoreError::NotFound(_))),
                "{missing:?}"
            );
            let grid = store.level_grid(id, 0).await.expect("grid");
            assert_eq!(grid.cells[0], 170);
            assert_eq!(grid.cells[256 + 7], rule.max);
        }
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn parallel_writers_to_one_tile_lose_nothing() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut stores = vec![
            Store::open(&format!("sqlite://{}/maps.db", dir.path().display()))
                .await
                .expect("sqlite file"),
        ];
        stores.extend(
            test_stores::all("map_parallel")
                .await
                .into_iter()
                .filter(|s| s.dialect() == super::super::Dialect::Postgres),
        );
        for store in stores {
            let b = wayfinder_api::samples::load("office")
                .expect("sample")
                .expect("valid");
            let id = store.import(&b, &[]).await.expect("import").building.id;
            const WRITERS: i16 = 12;
            const UPLOADS: i16 = 6;
            let mut tasks = Vec::new();
            for w in 0..WRITERS {
                let store = store.clone();
                tasks.push(tokio::spawn(async move {
                    let rule = FusionRule::default();
                    for _ in 0..UPLOADS {
                        // Everyone adds 2 to cell 0; each writer also marks
                        // a cell of its own.
                        let u = update((0, 0), &[(0, 2), (100 + w as u16, 1)]);
                        store
                            .merge_map_update(id, 0, None, &u, &rule)
                            .await
                            .expect("merge");
                    }
                }));
            }
            for t in tasks {
                t.await.expect("writer");
            }
            let set = store.tiles_since(id, 0, 0).await.expect("tiles");
            assert_eq!(set.level_version, (WRITERS * UPLOADS) as i64);
            let cells = &set.tiles[0].cells;
            assert_eq!(
                cells[0],
                2 * WRITERS * UPLOADS,
                "{:?}: every increment counted",
                store.dialect()
            );
            for w in 0..WRITERS {
                assert_eq!(cells[100 + w as usize], UPLOADS);
            }
        }
    }
}
