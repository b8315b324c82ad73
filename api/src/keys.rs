//! The Zenoh key space, built here and nowhere else (call sites never
//! format keys themselves), with the parsers of the keys a server receives.
//!
//! ```text
//! wayfinder/buildings                                         queryable: search (q=TEXT, lat=..;lon=..;radius_m=.. or id=N)
//! wayfinder/buildings/{id}/pois                               queryable + publication on change (JSON)
//! wayfinder/buildings/{id}/levels/{level}/tiles/{tx}_{ty}     queryable (since=) + publication of fused tiles
//! wayfinder/buildings/{id}/levels/{level}/updates/{device}    wearables put map deltas
//! wayfinder/buildings/{id}/levels/{level}/acks/{device}       the server's answer to each delta (JSON MapAck)
//! wayfinder/buildings/{id}/presence/{device}                  liveliness token of a wearable in the building
//! ```
//!
//! Payloads: searches and POIs as JSON ([`crate::catalog`]); tiles and
//! updates in the binary formats of [`crate::map_tiles`] (a tile is sent as
//! a tile set holding one tile, so it carries the level's version too);
//! acknowledgements as JSON [`crate::map_tiles::MapAck`]. A wearable keeps
//! an update until its acknowledgement arrives and puts it again after a
//! silence (the server fuses each `(device, sequence)` once), so a delta
//! put while the router was gone is not lost.

/// The root of every key.
pub const ROOT: &str = "wayfinder";

/// The building search queryable.
pub const BUILDINGS: &str = "wayfinder/buildings";

/// Every POI list (for a server's queryable).
pub const ALL_POIS: &str = "wayfinder/buildings/*/pois";

/// Every tile of every level (for a server's queryable).
pub const ALL_TILES: &str = "wayfinder/buildings/*/levels/*/tiles/*";

/// Every wearable's updates (for a server's subscriber).
pub const ALL_UPDATES: &str = "wayfinder/buildings/*/levels/*/updates/*";

/// The building search by name (`q=`; empty: every building).
pub fn buildings_named(q: &str) -> String {
    format!("{BUILDINGS}?q={}", q.trim())
}

/// The building search by GPS position and radius (metres).
pub fn buildings_near(lat: f64, lon: f64, radius_m: f64) -> String {
    format!("{BUILDINGS}?lat={lat};lon={lon};radius_m={radius_m}")
}

/// The building search for one id.
pub fn building_with_id(building_id: i64) -> String {
    format!("{BUILDINGS}?id={building_id}")
}

/// A building's POI list.
pub fn pois(building_id: i64) -> String {
    format!("{BUILDINGS}/{building_id}/pois")
}

/// One tile.
pub fn tile(building_id: i64, level: i32, tx: u32, ty: u32) -> String {
    format!("{BUILDINGS}/{building_id}/levels/{level}/tiles/{tx}_{ty}")
}

/// Every tile of a level (to query or subscribe to).
pub fn level_tiles(building_id: i64, level: i32) -> String {
    format!("{BUILDINGS}/{building_id}/levels/{level}/tiles/*")
}

/// A wearable's updates to a level.
pub fn updates(building_id: i64, level: i32, device_id: &str) -> String {
    format!("{BUILDINGS}/{building_id}/levels/{level}/updates/{device_id}")
}

/// The server's acknowledgements of a wearable's updates to a level.
pub fn acks(building_id: i64, level: i32, device_id: &str) -> String {
    format!("{BUILDINGS}/{building_id}/levels/{level}/acks/{device_id}")
}

/// A wearable's presence token in a building.
pub fn presence(building_id: i64, device_id: &str) -> String {
    format!("{BUILDINGS}/{building_id}/presence/{device_id}")
}

/// Every presence token of a building.
pub fn building_presence(building_id: i64) -> String {
    format!("{BUILDINGS}/{building_id}/presence/*")
}

/// Whether a device id can be one chunk of a key: 1 to 64 of ASCII letters,
/// digits, `-` and `_` (no `/`, `*`, `$`, `?` or `#`).
pub fn valid_device_id(id: &str) -> bool {
    (1..=64).contains(&id.len())
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
}

/// What a key of the form of [`updates`] names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UpdateKey {
    /// The building.
    pub building_id: i64,
    /// The level.
    pub level: i32,
    /// The wearable.
    pub device_id: String,
}

/// Parses an updates key; None if it is not one.
pub fn parse_updates(key: &str) -> Option<UpdateKey> {
    let rest = key.strip_prefix(BUILDINGS)?.strip_prefix('/')?;
    let parts: Vec<&str> = rest.split('/').collect();
    match parts.as_slice() {
        [id, "levels", level, "updates", device] if valid_device_id(device) => Some(UpdateKey {
            building_id: id.parse().ok().filter(|i| *i > 0)?,
            level: level.parse().ok()?,
            device_id: (*device).to_string(),
        }),
        _ => None,
    }
}

/// The building id of a POI-list key; None if it is not one.
pub fn parse_pois(key: &str) -> Option<i64> {
    let rest = key.strip_prefix(BUILDINGS)?.strip_prefix('/')?;
    let (id, tail) = rest.split_once('/')?;
    (tail == "pois").then(|| id.parse().ok().filter(|i| *i > 0))?
}

/// What a tile key names: building, level and, unless it is a wildcard
/// over the level's tiles, the tile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TileKey {
    /// The building.
    pub building_id: i64,
    /// The level.
    pub level: i32,
    /// The tile, None for `tiles/*`.
    pub tile: Option<(u32, u32)>,
}

/// Parses a tile key or a level's tile wildcard; None if it is neither.
pub fn parse_tile(key: &str) -> Option<TileKey> {
    let rest = key.strip_prefix(BUILDINGS)?.strip_prefix('/')?;
    let parts: Vec<&str> = rest.split('/').collect();
    let [id, "levels", level, "tiles", t] = parts.as_slice() else {
        return None;
    };
    let tile = if *t == "*" || *t == "**" {
        None
    } else {
        let (x, y) = t.split_once('_')?;
        Some((x.parse().ok()?, y.parse().ok()?))
    };
    Some(TileKey {
        building_id: id.parse().ok().filter(|i| *i > 0)?,
        level: level.parse().ok()?,
        tile,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_parse_back() {
        let k = updates(12, -1, "vest-7");
        assert_eq!(k, "wayfinder/buildings/12/levels/-1/updates/vest-7");
        assert_eq!(
            parse_updates(&k),
            Some(UpdateKey {
                building_id: 12,
                level: -1,
                device_id: "vest-7".into()
            })
        );
        assert_eq!(
            parse_updates("wayfinder/buildings/12/levels/0/updates/a*b"),
            None
        );
        assert_eq!(
            parse_updates("wayfinder/buildings/x/levels/0/updates/a"),
            None
        );
        assert_eq!(parse_pois(&pois(3)), Some(3));
        assert_eq!(parse_pois("wayfinder/buildings/3/levels"), None);
        assert_eq!(
            parse_tile(&tile(3, 0, 4, 5)),
            Some(TileKey {
                building_id: 3,
                level: 0,
                tile: Some((4, 5))
            })
        );
        assert_eq!(parse_tile(&level_tiles(3, 2)).map(|t| t.tile), Some(None));
        assert_eq!(acks(12, 0, "v"), "wayfinder/buildings/12/levels/0/acks/v");
        assert_eq!(buildings_named(" Office "), "wayfinder/buildings?q=Office");
        assert_eq!(
            buildings_near(45.2, 5.7, 500.0),
            "wayfinder/buildings?lat=45.2;lon=5.7;radius_m=500"
        );
        assert_eq!(building_with_id(56), "wayfinder/buildings?id=56");
        assert!(!valid_device_id("") && !valid_device_id("a/b") && valid_device_id("Wearable_01"));
    }
}
