//! `fetch`: find a building by name or GPS over Zenoh and download its
//! POIs and every level's shared map into a cache folder
//! ([`super::cache`] layout). A folder that already holds the building is
//! brought up to date: only tiles newer than its copy are asked for
//! (`since=`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use serde::Serialize;
use wayfinder_api::catalog::{BuildingRecord, NamePick, PoiRecord, pick_by_name};
use wayfinder_api::keys;
use wayfinder_api::map_tiles::TileSet;

use super::cache::{BuildingCache, merge_tiles};
use super::query;

/// Which building to fetch.
#[derive(Debug, Clone, PartialEq)]
pub enum BuildingChoice {
    /// By name (partial, any case; must match one building, or one exactly).
    Name(String),
    /// The nearest within a radius of a GPS position (degrees, metres).
    Near {
        /// Latitude.
        lat: f64,
        /// Longitude.
        lon: f64,
        /// Radius, m.
        radius_m: f64,
    },
}

/// One level of a [`fetch`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct FetchedLevel {
    /// The level.
    pub level: i32,
    /// Its map version (the next `since=`).
    pub version: i64,
    /// Tiles in the folder.
    pub tiles: usize,
    /// Of those, downloaded now (the rest were up to date).
    pub downloaded: usize,
}

/// What [`fetch`] wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fetched {
    /// The building.
    pub building_id: i64,
    /// Its name.
    pub name: String,
    /// The endpoints of the session.
    pub endpoints: Vec<String>,
    /// POIs fetched.
    pub pois: usize,
    /// Per level: its map as it now is in the folder.
    pub levels: Vec<FetchedLevel>,
    /// Wall time of the whole download, ms.
    pub elapsed_ms: f64,
    /// The folder.
    pub out: PathBuf,
}

/// Finds the building, downloads its POIs and every level's tiles, and
/// writes them to `out` (created if missing).
pub async fn fetch(
    session: &zenoh::Session,
    endpoints: &[String],
    choice: &BuildingChoice,
    out: &Path,
) -> Result<Fetched> {
    let start = Instant::now();
    let selector = match choice {
        BuildingChoice::Name(n) => keys::buildings_named(n),
        BuildingChoice::Near { lat, lon, radius_m } => keys::buildings_near(*lat, *lon, *radius_m),
    };
    let replies = query(session, &selector).await?;
    let Some((_, body)) = replies.first() else {
        bail!("no building server answered at {}", endpoints.join(", "));
    };
    let found: Vec<BuildingRecord> =
        serde_json::from_slice(body).context("the building list is not valid JSON")?;
    let building = match choice {
        BuildingChoice::Name(n) => match pick_by_name(&found, n) {
            NamePick::One(one) => one.clone(),
            NamePick::NoMatch => bail!("no building is named like \"{n}\""),
            NamePick::Several => bail!(
                "\"{n}\" names several buildings: {}",
                found
                    .iter()
                    .map(|b| b.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        },
        BuildingChoice::Near { radius_m, .. } => found
            .into_iter()
            .next()
            .ok_or_else(|| anyhow!("no building within {radius_m} m"))?,
    };
    let pois = query(session, &keys::pois(building.id)).await?;
    let (_, pois) = pois.first().ok_or_else(|| {
        anyhow!(
            "no server answered for the POIs of building {}",
            building.id
        )
    })?;
    let poi_list: Vec<PoiRecord> =
        serde_json::from_slice(pois).context("the POI list is not valid JSON")?;

    let cache = BuildingCache::new(out);
    if let Some(held) = cache.read_building()?
        && held.id != building.id
    {
        bail!(
            "{} holds building \"{}\" (id {}), not \"{}\" (id {}): give another folder",
            out.display(),
            held.name,
            held.id,
            building.name,
            building.id
        );
    }
    let mut levels = Vec::new();
    for level in &building.levels {
        // A damaged copy is fetched again whole.
        let mut set = cache
            .read_level(level.level)
            .ok()
            .flatten()
            .unwrap_or_default();
        let replies = query(
            session,
            &format!(
                "{}?since={}",
                keys::level_tiles(building.id, level.level),
                set.level_version
            ),
        )
        .await?;
        let mut downloaded = Vec::new();
        for (key, bytes) in replies {
            let one = TileSet::decode(&bytes).with_context(|| format!("tile {key}"))?;
            set.level_version = set.level_version.max(one.level_version);
            downloaded.extend(one.tiles);
        }
        let downloaded = merge_tiles(&mut set, downloaded);
        cache.write_level(level.level, &set)?;
        levels.push(FetchedLevel {
            level: level.level,
            version: set.level_version,
            tiles: set.tiles.len(),
            downloaded,
        });
    }
    cache.write_json("building.json", &building)?;
    cache.write_json("pois.json", &poi_list)?;
    let fetched = Fetched {
        building_id: building.id,
        name: building.name.clone(),
        endpoints: endpoints.to_vec(),
        pois: poi_list.len(),
        levels,
        elapsed_ms: start.elapsed().as_secs_f64() * 1e3,
        out: out.to_path_buf(),
    };
    cache.write_json("fetch.json", &fetched)?;
    Ok(fetched)
}
