//! Shared traversability maps on the wire: a level's log-odds grid cut into
//! square tiles, the wearables' uploads (sparse deltas) and the server's
//! downloads (fused tiles with versions). One compact, versioned binary
//! format for HTTP and Zenoh.
//!
//! ## Grid
//! Cells of [`CELL_M`] (5 cm) in the level's frame: cell `(i, j)` covers
//! `[i c, (i+1) c) x [j c, (j+1) c)`, cell (0, 0) at the level's origin.
//! Tile `(tx, ty)` holds cells `i = tx * 256 + u`, `j = ty * 256 + v` for
//! `u, v` in `0..256`; inside a tile, cell `(u, v)` has index `v * 256 + u`.
//! Values are log-odds in 1/100 nat ([`crate::log_odds`]), 0 = unknown.
//!
//! ## Formats (all integers little-endian)
//! A **map update** (`application/vnd.wayfinder.map-update`), what a
//! wearable observed since its last upload, as log-odds increments, with
//! the wearable's upload counter (`sequence`, 1, 2, ...; 0 = none) so that
//! a server fuses each upload once however many servers receive it:
//! ```text
//! magic "WFMU" | version u8 = 2 | reserved u8 = 0 | cell_mm u16 = 50 | sequence u64 | tiles u32
//! per tile:  tx u32 | ty u32 | cells u32 | cells x (index u16, delta i16)
//! ```
//! A **tile set** (`application/vnd.wayfinder.tiles`), fused tiles:
//! ```text
//! magic "WFMT" | version u8 = 2 | reserved u8 = 0 | cell_mm u16 = 50 | level_version i64 | tiles u32
//! per tile:  tx u32 | ty u32 | version i64 | encoding u8 | count u32 | payload
//!   encoding 0 (dense):  count = 65536, count x value i16, in index order
//!   encoding 1 (sparse): count x (index u16, value i16), indices increasing;
//!                        cells not listed are 0
//! ```
//! Decoders reject a wrong magic, an unknown version, a cell size other
//! than 5 cm, truncated or trailing bytes, out-of-range or repeated
//! indices, and repeated tiles, saying which.

use std::collections::HashSet;

use crate::log_odds::{FusionRule, LogOdds};

/// Cells per tile side.
pub const TILE_CELLS: usize = 256;

/// Cells per tile.
pub const TILE_AREA: usize = TILE_CELLS * TILE_CELLS;

/// Cell size of shared maps, m.
pub const CELL_M: f64 = 0.05;

/// Cell size of shared maps on the wire, mm.
pub const CELL_MM: u16 = 50;

/// Format version of both messages.
/// Version 2 added the upload counter (`sequence`) to map updates;
/// version 1 (without it) is rejected as unsupported, never misread.
pub const FORMAT_VERSION: u8 = 2;

/// Magic of a map update.
pub const UPDATE_MAGIC: [u8; 4] = *b"WFMU";

/// Magic of a tile set.
pub const TILES_MAGIC: [u8; 4] = *b"WFMT";

/// The largest encoded map update a server takes (HTTP body or Zenoh
/// payload), bytes: 4 MiB, a quarter of a dense 100 m x 100 m level.
pub const MAX_UPDATE_BYTES: usize = 4 << 20;

/// Media type of a map update.
pub const UPDATE_MEDIA_TYPE: &str = "application/vnd.wayfinder.map-update";

/// Media type of a tile set.
pub const TILES_MEDIA_TYPE: &str = "application/vnd.wayfinder.tiles";

/// A tile's position in the level's tile grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TileId {
    /// Column (x / 12.8 m).
    pub tx: u32,
    /// Row (y / 12.8 m).
    pub ty: u32,
}

impl TileId {
    /// The tile holding cell `(i, j)` and the cell's index in it.
    pub fn of_cell(i: usize, j: usize) -> (TileId, u16) {
        let id = TileId {
            tx: (i / TILE_CELLS) as u32,
            ty: (j / TILE_CELLS) as u32,
        };
        (id, ((j % TILE_CELLS) * TILE_CELLS + i % TILE_CELLS) as u16)
    }

    /// The level cell of index `index` in this tile.
    pub fn cell(&self, index: u16) -> (usize, usize) {
        let index = index as usize;
        (
            self.tx as usize * TILE_CELLS + index % TILE_CELLS,
            self.ty as usize * TILE_CELLS + index / TILE_CELLS,
        )
    }
}

/// What one wearable observed in one tile: log-odds increments.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TileDelta {
    /// The tile.
    pub tile: TileId,
    /// `(index, increment)`, each index at most once.
    pub cells: Vec<(u16, LogOdds)>,
}

/// A wearable's upload.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MapUpdate {
    /// The wearable's upload counter (0: not counted, never deduplicated).
    pub sequence: u64,
    /// The tiles, each at most once.
    pub tiles: Vec<TileDelta>,
}

/// The server's answer to one update put over Zenoh (JSON, on
/// [`crate::keys::acks`]): fused, a duplicate of one already fused, or
/// rejected with the reason.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapAck {
    /// The update's sequence; None when the update did not decode.
    pub sequence: Option<u64>,
    /// The level's map version after fusing (None if rejected).
    pub version: Option<i64>,
    /// Tiles whose cells changed.
    pub changed_tiles: usize,
    /// Already fused before (a repeat after a lost acknowledgement).
    pub duplicate: bool,
    /// Why it was rejected; None if fused.
    pub error: Option<String>,
}

/// A fused tile.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tile {
    /// The tile.
    pub id: TileId,
    /// The level version at which it last changed.
    pub version: i64,
    /// [`TILE_AREA`] log-odds values in index order.
    pub cells: Vec<LogOdds>,
}

impl Tile {
    /// An all-unknown tile.
    pub fn unknown(id: TileId) -> Tile {
        Tile {
            id,
            version: 0,
            cells: vec![0; TILE_AREA],
        }
    }

    /// Adds a delta's increments with the rule's clamping (equation 3).
    pub fn fuse(&mut self, delta: &TileDelta, rule: &FusionRule) {
        for &(index, increment) in &delta.cells {
            let c = &mut self.cells[index as usize];
            *c = rule.fuse(*c, increment);
        }
    }
}

/// Fused tiles, as downloaded.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TileSet {
    /// The level's map version when read (ask `since=` it next time).
    pub level_version: i64,
    /// The tiles.
    pub tiles: Vec<Tile>,
}

/// Why bytes are not a valid message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TileFormatError {
    /// Another magic.
    #[error("not a {expected} message (magic {found:?})")]
    Magic {
        /// What was expected.
        expected: &'static str,
        /// The first bytes.
        found: Vec<u8>,
    },
    /// A version this build does not read.
    #[error("format version {0} is not supported (this build reads version {FORMAT_VERSION})")]
    Version(u8),
    /// A cell size other than 5 cm.
    #[error("cell size {0} mm is not supported (shared maps use {CELL_MM} mm)")]
    CellSize(u16),
    /// The message ends early.
    #[error("truncated: {what} at byte {at} needs {need} more bytes")]
    Truncated {
        /// What was being read.
        what: &'static str,
        /// Where.
        at: usize,
        /// How many bytes were missing.
        need: usize,
    },
    /// Bytes after the last tile.
    #[error("{0} bytes after the last tile")]
    Trailing(usize),
    /// A cell index of 65536 or more, or repeated.
    #[error("tile ({tx}, {ty}): {message}")]
    Cell {
        /// Tile column.
        tx: u32,
        /// Tile row.
        ty: u32,
        /// What is wrong.
        message: String,
    },
    /// A tile listed twice.
    #[error("tile ({0}, {1}) appears twice")]
    RepeatedTile(u32, u32),
    /// An unknown tile encoding.
    #[error("tile ({tx}, {ty}): unknown encoding {encoding}")]
    Encoding {
        /// Tile column.
        tx: u32,
        /// Tile row.
        ty: u32,
        /// The byte.
        encoding: u8,
    },
}

impl MapUpdate {
    /// Encodes the update.
    pub fn encode(&self) -> Vec<u8> {
        let cells: usize = self.tiles.iter().map(|t| t.cells.len()).sum();
        let mut out = Vec::with_capacity(20 + self.tiles.len() * 12 + cells * 4);
        out.extend_from_slice(&UPDATE_MAGIC);
        out.push(FORMAT_VERSION);
        out.push(0);
        out.extend_from_slice(&CELL_MM.to_le_bytes());
        out.extend_from_slice(&self.sequence.to_le_bytes());
        out.extend_from_slice(&(self.tiles.len() as u32).to_le_bytes());
        for t in &self.tiles {
            out.extend_from_slice(&t.tile.tx.to_le_bytes());
            out.extend_from_slice(&t.tile.ty.to_le_bytes());
            out.extend_from_slice(&(t.cells.len() as u32).to_le_bytes());
            for &(index, delta) in &t.cells {
                out.extend_from_slice(&index.to_le_bytes());
                out.extend_from_slice(&delta.to_le_bytes());
            }
        }
        out
    }

    /// Decodes and checks an update.
    pub fn decode(bytes: &[u8]) -> Result<MapUpdate, TileFormatError> {
        let mut r = Reader { bytes, at: 0 };
        r.header(UPDATE_MAGIC, "map update")?;
        let sequence = r.u64("sequence")?;
        let count = r.u32("tile count")? as usize;
        // Each tile needs at least 12 bytes: do not trust a count beyond.
        if count > r.remaining() / 12 {
            return Err(r.truncated("tiles", count * 12));
        }
        let mut tiles = Vec::with_capacity(count);
        let mut seen = HashSet::with_capacity(count);
        for _ in 0..count {
            let tile = TileId {
                tx: r.u32("tx")?,
                ty: r.u32("ty")?,
            };
            if !seen.insert(tile) {
                return Err(TileFormatError::RepeatedTile(tile.tx, tile.ty));
            }
            let n = r.u32("cell count")? as usize;
            if n > TILE_AREA {
                return Err(cell_error(
                    tile,
                    format!("{n} cells (a tile has {TILE_AREA})"),
                ));
            }
            if n * 4 > r.remaining() {
                return Err(r.truncated("cells", n * 4));
            }
            let mut cells = Vec::with_capacity(n);
            let mut used = vec![false; TILE_AREA];
            for _ in 0..n {
                let index = r.u16("index")?;
                let delta = r.i16("delta")?;
                if std::mem::replace(&mut used[index as usize], true) {
                    return Err(cell_error(
                        tile,
                        format!("cell index {index} appears twice"),
                    ));
                }
                cells.push((index, delta));
            }
            tiles.push(TileDelta { tile, cells });
        }
        r.end()?;
        Ok(MapUpdate { sequence, tiles })
    }
}

impl TileSet {
    /// Encodes the set; each tile sparse when that is smaller.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(20 + self.tiles.len() * (21 + 2 * TILE_AREA));
        out.extend_from_slice(&TILES_MAGIC);
        out.push(FORMAT_VERSION);
        out.push(0);
        out.extend_from_slice(&CELL_MM.to_le_bytes());
        out.extend_from_slice(&self.level_version.to_le_bytes());
        out.extend_from_slice(&(self.tiles.len() as u32).to_le_bytes());
        for t in &self.tiles {
            assert_eq!(t.cells.len(), TILE_AREA, "a tile holds {TILE_AREA} cells");
            out.extend_from_slice(&t.id.tx.to_le_bytes());
            out.extend_from_slice(&t.id.ty.to_le_bytes());
            out.extend_from_slice(&t.version.to_le_bytes());
            let known = t.cells.iter().filter(|&&c| c != 0).count();
            if known * 4 < TILE_AREA * 2 {
                out.push(1);
                out.extend_from_slice(&(known as u32).to_le_bytes());
                for (index, &c) in t.cells.iter().enumerate().filter(|(_, c)| **c != 0) {
                    out.extend_from_slice(&(index as u16).to_le_bytes());
                    out.extend_from_slice(&c.to_le_bytes());
                }
            } else {
                out.push(0);
                out.extend_from_slice(&(TILE_AREA as u32).to_le_bytes());
                for &c in &t.cells {
                    out.extend_from_slice(&c.to_le_bytes());
                }
            }
        }
        out
    }

    /// Decodes and checks a tile set.
    pub fn decode(bytes: &[u8]) -> Result<TileSet, TileFormatError> {
        let mut r = Reader { bytes, at: 0 };
        r.header(TILES_MAGIC, "tile set")?;
        let level_version = r.i64("level version")?;
        let count = r.u32("tile count")? as usize;
        if count > r.remaining() / 21 {
            return Err(r.truncated("tiles", count * 21));
        }
        let mut tiles = Vec::with_capacity(count);
        let mut seen = HashSet::with_capacity(count);
        for _ in 0..count {
            let id = TileId {
                tx: r.u32("tx")?,
                ty: r.u32("ty")?,
            };
            if !seen.insert(id) {
                return Err(TileFormatError::RepeatedTile(id.tx, id.ty));
            }
            let version = r.i64("tile version")?;
            let encoding = r.u8("encoding")?;
            let n = r.u32("cell count")? as usize;
            let mut tile = Tile::unknown(id);
            tile.version = version;
            match encoding {
                0 => {
                    if n != TILE_AREA {
                        return Err(cell_error(
                            id,
                            format!("a dense tile has {TILE_AREA} cells, not {n}"),
                        ));
                    }
                    if n * 2 > r.remaining() {
                        return Err(r.truncated("dense cells", n * 2));
                    }
                    for c in tile.cells.iter_mut() {
                        *c = r.i16("value")?;
                    }
                }
                1 => {
                    if n > TILE_AREA {
                        return Err(cell_error(
                            id,
                            format!("{n} cells (a tile has {TILE_AREA})"),
                        ));
                    }
                    if n * 4 > r.remaining() {
                        return Err(r.truncated("sparse cells", n * 4));
                    }
                    let mut last: Option<u16> = None;
                    for _ in 0..n {
                        let index = r.u16("index")?;
                        if last.is_some_and(|l| index <= l) {
                            return Err(cell_error(
                                id,
                                format!("sparse index {index} is not increasing"),
                            ));
                        }
                        last = Some(index);
                        tile.cells[index as usize] = r.i16("value")?;
                    }
                }
                other => {
                    return Err(TileFormatError::Encoding {
                        tx: id.tx,
                        ty: id.ty,
                        encoding: other,
                    });
                }
            }
            tiles.push(tile);
        }
        r.end()?;
        Ok(TileSet {
            level_version,
            tiles,
        })
    }
}

fn cell_error(t: TileId, message: String) -> TileFormatError {
    TileFormatError::Cell {
        tx: t.tx,
        ty: t.ty,
        message,
    }
}

/// A bounds-checked little-endian reader.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn remaining(&self) -> usize {
        self.bytes.len() - self.at
    }

    fn truncated(&self, what: &'static str, need: usize) -> TileFormatError {
        TileFormatError::Truncated {
            what,
            at: self.at,
            need: need.saturating_sub(self.remaining()).max(1),
        }
    }

    fn take<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], TileFormatError> {
        let end = self.at + N;
        let Some(slice) = self.bytes.get(self.at..end) else {
            return Err(self.truncated(what, N));
        };
        self.at = end;
        Ok(slice.try_into().expect("N bytes"))
    }

    fn u8(&mut self, what: &'static str) -> Result<u8, TileFormatError> {
        Ok(self.take::<1>(what)?[0])
    }
    fn u16(&mut self, what: &'static str) -> Result<u16, TileFormatError> {
        Ok(u16::from_le_bytes(self.take(what)?))
    }
    fn i16(&mut self, what: &'static str) -> Result<i16, TileFormatError> {
        Ok(i16::from_le_bytes(self.take(what)?))
    }
    fn u32(&mut self, what: &'static str) -> Result<u32, TileFormatError> {
        Ok(u32::from_le_bytes(self.take(what)?))
    }
    fn u64(&mut self, what: &'static str) -> Result<u64, TileFormatError> {
        Ok(u64::from_le_bytes(self.take(what)?))
    }
    fn i64(&mut self, what: &'static str) -> Result<i64, TileFormatError> {
        Ok(i64::from_le_bytes(self.take(what)?))
    }

    fn header(&mut self, magic: [u8; 4], expected: &'static str) -> Result<(), TileFormatError> {
        let found: [u8; 4] = self.take("magic").map_err(|_| TileFormatError::Magic {
            expected,
            found: self.bytes.iter().take(4).copied().collect(),
        })?;
        if found != magic {
            return Err(TileFormatError::Magic {
                expected,
                found: found.to_vec(),
            });
        }
        let version = self.u8("version")?;
        if version != FORMAT_VERSION {
            return Err(TileFormatError::Version(version));
        }
        self.u8("reserved")?;
        let cell_mm = self.u16("cell size")?;
        if cell_mm != CELL_MM {
            return Err(TileFormatError::CellSize(cell_mm));
        }
        Ok(())
    }

    fn end(&self) -> Result<(), TileFormatError> {
        match self.remaining() {
            0 => Ok(()),
            n => Err(TileFormatError::Trailing(n)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn update_strategy() -> impl Strategy<Value = MapUpdate> {
        proptest::collection::btree_map(
            (0u32..20, 0u32..20),
            proptest::collection::btree_map(any::<u16>(), any::<i16>(), 0..50),
            0..6,
        )
        .prop_flat_map(|tiles| (Just(tiles), any::<u64>()))
        .prop_map(|(tiles, sequence)| MapUpdate {
            sequence,
            tiles: tiles
                .into_iter()
                .map(|((tx, ty), cells)| TileDelta {
                    tile: TileId { tx, ty },
                    cells: cells.into_iter().collect(),
                })
                .collect(),
        })
    }

    proptest! {
        #[test]
        fn updates_round_trip_and_every_truncation_is_rejected(u in update_strategy()) {
            let bytes = u.encode();
            prop_assert_eq!(MapUpdate::decode(&bytes), Ok(u));
            for cut in 0..bytes.len() {
                prop_assert!(MapUpdate::decode(&bytes[..cut]).is_err());
            }
            let mut longer = bytes.clone();
            longer.push(0);
            prop_assert_eq!(MapUpdate::decode(&longer), Err(TileFormatError::Trailing(1)));
        }

        #[test]
        fn tile_sets_round_trip_sparse_and_dense(
            sparse in proptest::collection::btree_map(any::<u16>(), any::<i16>().prop_filter("known", |v| *v != 0), 0..200),
            dense_fill in any::<i16>().prop_filter("known", |v| *v != 0),
            version in any::<i64>(),
        ) {
            let mut a = Tile::unknown(TileId { tx: 1, ty: 2 });
            for (i, v) in &sparse {
                a.cells[*i as usize] = *v;
            }
            a.version = version;
            let mut b = Tile::unknown(TileId { tx: 0, ty: 0 });
            b.cells.iter_mut().for_each(|c| *c = dense_fill);
            let set = TileSet { level_version: 7, tiles: vec![a, b] };
            let bytes = set.encode();
            // The sparse tile takes 4 bytes a known cell, the dense 2 a cell.
            prop_assert_eq!(bytes.len(), 20 + 2 * 21 + 4 * sparse.len() + 2 * TILE_AREA);
            prop_assert_eq!(TileSet::decode(&bytes), Ok(set));
        }
    }

    #[test]
    fn bad_messages_say_what_is_wrong() {
        let good = MapUpdate {
            sequence: 9,
            tiles: vec![TileDelta {
                tile: TileId { tx: 3, ty: 4 },
                cells: vec![(5, 85), (6, -41)],
            }],
        }
        .encode();
        let mut wrong_magic = good.clone();
        wrong_magic[0] = b'X';
        assert!(matches!(
            MapUpdate::decode(&wrong_magic),
            Err(TileFormatError::Magic { .. })
        ));
        let mut v2 = good.clone();
        v2[4] = 1;
        assert_eq!(
            MapUpdate::decode(&v2),
            Err(TileFormatError::Version(1)),
            "the layout without a counter"
        );
        let mut cm = good.clone();
        cm[6] = 100;
        assert_eq!(MapUpdate::decode(&cm), Err(TileFormatError::CellSize(100)));
        let mut repeated = good.clone();
        // Second cell's index := first's (header 20, tile head 12, cell 4).
        repeated[36] = 5;
        let e = MapUpdate::decode(&repeated).expect_err("repeated index");
        assert!(e.to_string().contains("appears twice"), "{e}");
        assert!(
            TileSet::decode(&good).is_err(),
            "an update is not a tile set"
        );
    }

    #[test]
    fn cells_map_to_tiles_and_back() {
        let (t, index) = TileId::of_cell(300, 513);
        assert_eq!(t, TileId { tx: 1, ty: 2 });
        assert_eq!(index as usize, 256 + 44);
        assert_eq!(t.cell(index), (300, 513));
    }

    #[test]
    fn fusion_clamps() {
        let rule = FusionRule::default();
        let mut t = Tile::unknown(TileId { tx: 0, ty: 0 });
        let d = TileDelta {
            tile: t.id,
            cells: vec![(0, 30000), (1, -30000), (2, 85)],
        };
        t.fuse(&d, &rule);
        assert_eq!(&t.cells[..3], &[rule.max, rule.min, 85]);
    }
}
