//! The on-disk copy of a building's download, one folder per building:
//! ```text
//! DIR/building.json        the building (api::catalog::BuildingRecord)
//! DIR/pois.json            its POIs (api::catalog::PoiRecord list)
//! DIR/level_{n}.tiles      each level's fused tiles (api::map_tiles tile set,
//!                          its level_version = the version to ask since=)
//! DIR/fetch.json           what the last fetch did
//! ```
//! `fetch --out DIR` writes it; a walk with `--cache ROOT` keeps one under
//! `ROOT/building-{id}/`. Files are replaced atomically (written beside,
//! then renamed), so a crash mid-write leaves the previous copy.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;
use wayfinder_api::catalog::{BuildingRecord, PoiRecord};
use wayfinder_api::map_tiles::{Tile, TileSet};

/// One building's cache folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BuildingCache {
    dir: PathBuf,
}

impl BuildingCache {
    /// The cache in `dir` (created on the first write).
    pub fn new(dir: impl Into<PathBuf>) -> BuildingCache {
        BuildingCache { dir: dir.into() }
    }

    /// The cache of building `id` under a cache root.
    pub fn under(root: &Path, building_id: i64) -> BuildingCache {
        BuildingCache::new(root.join(format!("building-{building_id}")))
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn level_path(&self, level: i32) -> PathBuf {
        self.dir.join(format!("level_{level}.tiles"))
    }

    /// A level's cached tiles; None if there are none. A file that does
    /// not decode is an error naming it.
    pub fn read_level(&self, level: i32) -> Result<Option<TileSet>> {
        self.read(&self.level_path(level), "cached map", |bytes| {
            TileSet::decode(bytes).map_err(anyhow::Error::from)
        })
    }

    /// Replaces a level's cached tiles.
    pub fn write_level(&self, level: i32, set: &TileSet) -> Result<()> {
        self.write(&self.level_path(level), &set.encode())
    }

    /// The cached building; None if there is none.
    pub fn read_building(&self) -> Result<Option<BuildingRecord>> {
        self.read(&self.dir.join("building.json"), "cached building", |b| {
            serde_json::from_slice(b).map_err(anyhow::Error::from)
        })
    }

    /// The cached POIs; None if there are none.
    pub fn read_pois(&self) -> Result<Option<Vec<PoiRecord>>> {
        self.read(&self.dir.join("pois.json"), "cached POIs", |b| {
            serde_json::from_slice(b).map_err(anyhow::Error::from)
        })
    }

    /// A file parsed by `parse`; None if it does not exist; an error
    /// naming the file (as `what`) if it cannot be read or parsed.
    fn read<T>(
        &self,
        path: &Path,
        what: &str,
        parse: impl FnOnce(&[u8]) -> Result<T>,
    ) -> Result<Option<T>> {
        match std::fs::read(path) {
            Ok(bytes) => parse(&bytes)
                .map(Some)
                .with_context(|| format!("{what} {} is damaged", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
        }
    }

    /// Replaces `name` (in the folder) with `value` as pretty JSON.
    pub fn write_json(&self, name: &str, value: &impl Serialize) -> Result<()> {
        self.write(&self.dir.join(name), &serde_json::to_vec_pretty(value)?)
    }

    fn write(&self, path: &Path, bytes: &[u8]) -> Result<()> {
        std::fs::create_dir_all(&self.dir)
            .with_context(|| format!("cannot create {}", self.dir.display()))?;
        let tmp = path.with_extension("partial");
        std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
    }
}

/// Merges `newer` into `into`: a tile replaces the copy of the same id if
/// its version is higher; the level version is the higher of the two.
/// Returns how many tiles were taken. Tiles stay sorted by (ty, tx).
pub fn merge_tiles(into: &mut TileSet, newer: impl IntoIterator<Item = Tile>) -> usize {
    let mut taken = 0;
    for tile in newer {
        into.level_version = into.level_version.max(tile.version);
        match into
            .tiles
            .binary_search_by_key(&(tile.id.ty, tile.id.tx), |t| (t.id.ty, t.id.tx))
        {
            Ok(k) if into.tiles[k].version >= tile.version => {}
            Ok(k) => {
                into.tiles[k] = tile;
                taken += 1;
            }
            Err(k) => {
                into.tiles.insert(k, tile);
                taken += 1;
            }
        }
    }
    taken
}

#[cfg(test)]
mod tests {
    use super::*;
    use wayfinder_api::map_tiles::TileId;

    fn tile(tx: u32, version: i64, first: i16) -> Tile {
        let mut t = Tile::unknown(TileId { tx, ty: 0 });
        t.version = version;
        t.cells[0] = first;
        t
    }

    #[test]
    fn newer_tiles_replace_older_and_the_file_round_trips() {
        let dir = tempfile::tempdir().expect("tempdir");
        let cache = BuildingCache::under(dir.path(), 7);
        assert_eq!(cache.read_level(0).expect("read"), None);
        let mut set = TileSet {
            level_version: 3,
            tiles: vec![tile(0, 3, 10), tile(2, 1, 20)],
        };
        let taken = merge_tiles(&mut set, [tile(2, 5, 21), tile(1, 4, 30), tile(0, 2, 99)]);
        assert_eq!(taken, 2, "the older copy of tile 0 is not taken");
        assert_eq!(set.level_version, 5);
        assert_eq!(
            set.tiles
                .iter()
                .map(|t| (t.id.tx, t.cells[0]))
                .collect::<Vec<_>>(),
            [(0, 10), (1, 30), (2, 21)]
        );
        cache.write_level(0, &set).expect("write");
        assert!(cache.dir().ends_with("building-7"));
        assert_eq!(cache.read_level(0).expect("read"), Some(set));

        std::fs::write(cache.dir().join("level_1.tiles"), b"WFMT junk").expect("write");
        let err = cache.read_level(1).expect_err("damaged");
        assert!(
            format!("{err:#}").contains("level_1.tiles is damaged"),
            "{err:#}"
        );
    }
}
