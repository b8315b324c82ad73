//! The wearable's Zenoh link to the building servers (issue 6): a client
//! session to one or more routers (failover), and what a wearable does on
//! choosing a building: find it, fetch its POIs and its shared map.
//!
//! [`fetch`] writes a building's download to a folder, the layout the
//! on-disk cache uses:
//! ```text
//! DIR/building.json        the building (api::catalog::BuildingRecord)
//! DIR/pois.json            its POIs (api::catalog::PoiRecord list)
//! DIR/level_{n}.tiles      each level's fused tiles (api::map_tiles tile set)
//! DIR/fetch.json           what was fetched: endpoints, versions, counts
//! ```
//! Keys come from `api::keys` only.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use serde::Serialize;
use wayfinder_api::catalog::{BuildingRecord, ErrorBody, PoiRecord};
use wayfinder_api::keys;
use wayfinder_api::map_tiles::TileSet;

/// How long one query may take before the router is taken as gone.
pub const QUERY_TIMEOUT: Duration = Duration::from_secs(5);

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
    /// Per level: (level, map version, tiles).
    pub levels: Vec<(i32, i64, usize)>,
    /// Wall time of the whole download, ms.
    pub elapsed_ms: f64,
    /// The folder.
    pub out: PathBuf,
}

/// A client session to the first reachable of `endpoints` (each a Zenoh
/// endpoint such as `tcp/10.0.0.2:7447`), discovery off.
pub async fn connect(endpoints: &[String]) -> Result<zenoh::Session> {
    if endpoints.is_empty() {
        bail!("no Zenoh endpoint: give --zenoh tcp/HOST:PORT");
    }
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| anyhow!("Zenoh setting {k} = {v}: {e}"))
    };
    set(&mut c, "mode", "\"client\"")?;
    set(
        &mut c,
        "connect/endpoints",
        &serde_json::to_string(endpoints)?,
    )?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    zenoh::open(c).await.map_err(|e| {
        anyhow!(
            "cannot reach a Zenoh router at {}: {e}",
            endpoints.join(", ")
        )
    })
}

/// Every reply to `selector` (an error reply is an error), within
/// [`QUERY_TIMEOUT`].
async fn query(session: &zenoh::Session, selector: &str) -> Result<Vec<(String, Vec<u8>)>> {
    let replies = session
        .get(selector)
        .timeout(QUERY_TIMEOUT)
        .await
        .map_err(|e| anyhow!("query {selector}: {e}"))?;
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => out.push((
                sample.key_expr().as_str().to_string(),
                sample.payload().to_bytes().to_vec(),
            )),
            Err(e) => {
                let body = e.payload().to_bytes();
                let message = serde_json::from_slice::<ErrorBody>(&body)
                    .map(|b| b.error)
                    .unwrap_or_else(|_| String::from_utf8_lossy(&body).into_owned());
                bail!("the server says: {message}");
            }
        }
    }
    Ok(out)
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
        BuildingChoice::Name(n) => format!("{}?q={}", keys::BUILDINGS, n.trim()),
        BuildingChoice::Near { lat, lon, radius_m } => {
            format!(
                "{}?lat={lat};lon={lon};radius_m={radius_m}",
                keys::BUILDINGS
            )
        }
    };
    let replies = query(session, &selector).await?;
    let Some((_, body)) = replies.first() else {
        bail!("no building server answered at {}", endpoints.join(", "));
    };
    let found: Vec<BuildingRecord> =
        serde_json::from_slice(body).context("the building list is not valid JSON")?;
    let building = match choice {
        BuildingChoice::Name(n) => {
            let exact: Vec<&BuildingRecord> = found
                .iter()
                .filter(|b| b.name.eq_ignore_ascii_case(n.trim()))
                .collect();
            match (exact.as_slice(), found.as_slice()) {
                ([one], _) => (*one).clone(),
                ([], [one]) => one.clone(),
                ([], []) => bail!("no building is named like \"{n}\""),
                _ => bail!(
                    "\"{n}\" names several buildings: {}",
                    found
                        .iter()
                        .map(|b| b.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }
        }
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

    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut levels = Vec::new();
    for level in &building.levels {
        let replies = query(
            session,
            &format!("{}?since=0", keys::level_tiles(building.id, level.level)),
        )
        .await?;
        let mut set = TileSet::default();
        for (key, bytes) in replies {
            let one = TileSet::decode(&bytes).with_context(|| format!("tile {key}"))?;
            set.level_version = set.level_version.max(one.level_version);
            set.tiles.extend(one.tiles);
        }
        set.tiles.sort_by_key(|t| (t.id.ty, t.id.tx));
        std::fs::write(
            out.join(format!("level_{}.tiles", level.level)),
            set.encode(),
        )?;
        levels.push((level.level, set.level_version, set.tiles.len()));
    }
    std::fs::write(
        out.join("building.json"),
        serde_json::to_vec_pretty(&building)?,
    )?;
    std::fs::write(out.join("pois.json"), serde_json::to_vec_pretty(&poi_list)?)?;
    let fetched = Fetched {
        building_id: building.id,
        name: building.name.clone(),
        endpoints: endpoints.to_vec(),
        pois: poi_list.len(),
        levels,
        elapsed_ms: start.elapsed().as_secs_f64() * 1e3,
        out: out.to_path_buf(),
    };
    std::fs::write(out.join("fetch.json"), serde_json::to_vec_pretty(&fetched)?)?;
    Ok(fetched)
}
