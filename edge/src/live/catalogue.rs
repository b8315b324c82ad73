//! Where the wearable learns of buildings and their POIs: the building
//! servers over Zenoh, their on-disk cache when no server answers, or a
//! local building file (a simulator run without servers).
//!
//! Names are matched as a person says them: a POI query matches its name
//! or an alias, exactly first, then by prefix, then anywhere in them,
//! ignoring case ("printer" finds "Printer room", "101C" finds
//! "Room 101C").

use std::path::PathBuf;

use tokio::sync::Mutex;
use wayfinder_api::building::{Building, GeoPoint};
use wayfinder_api::catalog::{BuildingRecord, LevelRecord, NamePick, PoiRecord, pick_by_name};
use wayfinder_api::keys;

use super::Refused;
use crate::sync::cache::BuildingCache;

/// How a request names a building: its id on the servers, or its name.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum BuildingRef {
    /// The id (`GET /v1/buildings`).
    Id(i64),
    /// The name, or a unique part of it.
    Name(String),
}

/// A building search.
#[derive(Debug, Clone, PartialEq)]
pub enum BuildingQuery {
    /// Names containing this (empty: all).
    Name(String),
    /// The building with this id (none if there is none).
    Id(i64),
    /// Within `radius_m` of a GPS position, nearest first.
    Near {
        /// Latitude, degrees.
        lat: f64,
        /// Longitude, degrees.
        lon: f64,
        /// Radius, m.
        radius_m: f64,
    },
}

/// What a lookup found, and whether it came from the offline cache.
#[derive(Debug, Clone, PartialEq)]
pub struct Found<T> {
    /// The answer.
    pub value: T,
    /// True when no server answered and the cache did.
    pub offline: bool,
}

/// The catalogue.
pub enum Catalogue {
    /// One building from a file (id 0), no servers.
    Local {
        /// The building.
        record: BuildingRecord,
        /// Its POIs.
        pois: Vec<PoiRecord>,
    },
    /// The building servers, reached through Zenoh routers, with the
    /// cache of earlier visits.
    Servers {
        /// Router endpoints.
        endpoints: Vec<String>,
        /// The cache root (a folder per building).
        cache_root: PathBuf,
        /// The session, opened on first need and kept.
        session: Mutex<Option<zenoh::Session>>,
    },
}

impl Catalogue {
    /// A catalogue of the one building in `building`.
    pub fn local(building: &Building) -> Catalogue {
        let record = BuildingRecord {
            id: 0,
            name: building.name.clone(),
            address: building.address.clone(),
            origin: building.origin,
            north_deg: building.north_deg,
            public: true,
            levels: building
                .levels
                .iter()
                .map(|l| LevelRecord {
                    level: l.level,
                    name: l.name.clone(),
                    size: l.size,
                    ceiling: l.ceiling,
                    walls: None,
                })
                .collect(),
            poi_count: building.pois.len() as i64,
            revision: 1,
            distance_m: None,
        };
        let pois = building
            .pois
            .iter()
            .enumerate()
            .map(|(i, p)| PoiRecord {
                id: i as i64 + 1,
                building_id: 0,
                name: p.name.clone(),
                kind: p.kind,
                level: p.level,
                at: p.at,
                aliases: p.aliases.clone(),
                source: None,
                licence: None,
            })
            .collect();
        Catalogue::Local { record, pois }
    }

    /// The building servers behind `endpoints`, with the cache under
    /// `cache_root`.
    pub fn servers(endpoints: Vec<String>, cache_root: PathBuf) -> Catalogue {
        Catalogue::Servers {
            endpoints,
            cache_root,
            session: Mutex::new(None),
        }
    }

    /// The endpoints (none for a local catalogue).
    pub fn endpoints(&self) -> &[String] {
        match self {
            Catalogue::Local { .. } => &[],
            Catalogue::Servers { endpoints, .. } => endpoints,
        }
    }

    /// The cache root (None for a local catalogue).
    pub fn cache_root(&self) -> Option<&std::path::Path> {
        match self {
            Catalogue::Local { .. } => None,
            Catalogue::Servers { cache_root, .. } => Some(cache_root),
        }
    }

    /// The only building, when there is just one to choose.
    pub fn only_building(&self) -> Option<&BuildingRecord> {
        match self {
            Catalogue::Local { record, .. } => Some(record),
            Catalogue::Servers { .. } => None,
        }
    }

    /// Buildings matching `query`.
    pub async fn buildings(
        &self,
        query: &BuildingQuery,
    ) -> Result<Found<Vec<BuildingRecord>>, Refused> {
        match self {
            Catalogue::Local { record, .. } => {
                let keep = match query {
                    BuildingQuery::Name(q) => contains_ci(&record.name, q),
                    BuildingQuery::Id(id) => record.id == *id,
                    BuildingQuery::Near { lat, lon, radius_m } => {
                        record.origin.distance_m(GeoPoint {
                            lat: *lat,
                            lon: *lon,
                        }) <= *radius_m
                    }
                };
                Ok(Found {
                    value: keep.then(|| record.clone()).into_iter().collect(),
                    offline: false,
                })
            }
            Catalogue::Servers { cache_root, .. } => {
                let selector = match query {
                    BuildingQuery::Name(q) => keys::buildings_named(q),
                    BuildingQuery::Id(id) => keys::building_with_id(*id),
                    BuildingQuery::Near { lat, lon, radius_m } => {
                        keys::buildings_near(*lat, *lon, *radius_m)
                    }
                };
                match self.ask(&selector).await {
                    Ok(body) => {
                        let list: Vec<BuildingRecord> =
                            serde_json::from_slice(&body).map_err(|e| {
                                Refused::unavailable(format!(
                                    "The building server sent a list I cannot read: {e}"
                                ))
                            })?;
                        Ok(Found {
                            value: list,
                            offline: false,
                        })
                    }
                    Err(why) => {
                        let cached = cached_buildings(cache_root);
                        if cached.is_empty() {
                            return Err(Refused::unavailable(format!(
                                "The building server cannot be reached and no building is saved on this device. {why}"
                            )));
                        }
                        let mut list: Vec<BuildingRecord> = cached
                            .into_iter()
                            .filter_map(|mut b| match query {
                                BuildingQuery::Name(q) => contains_ci(&b.name, q).then_some(b),
                                BuildingQuery::Id(id) => (b.id == *id).then_some(b),
                                BuildingQuery::Near { lat, lon, radius_m } => {
                                    let d = b.origin.distance_m(GeoPoint {
                                        lat: *lat,
                                        lon: *lon,
                                    });
                                    b.distance_m = Some(d);
                                    (d <= *radius_m).then_some(b)
                                }
                            })
                            .collect();
                        list.sort_by(|a, b| {
                            a.distance_m
                                .unwrap_or(0.0)
                                .total_cmp(&b.distance_m.unwrap_or(0.0))
                                .then_with(|| a.name.cmp(&b.name))
                        });
                        Ok(Found {
                            value: list,
                            offline: true,
                        })
                    }
                }
            }
        }
    }

    /// The building named by `which`.
    pub async fn building(&self, which: &BuildingRef) -> Result<Found<BuildingRecord>, Refused> {
        if let (Catalogue::Servers { cache_root, .. }, BuildingRef::Id(id)) = (self, which) {
            // By id: the server answers for it online, the cache offline.
            let found = self.buildings(&BuildingQuery::Id(*id)).await;
            if let Ok(f) = &found
                && let Some(b) = f.value.iter().find(|b| b.id == *id)
            {
                if !f.offline {
                    self.remember("building.json", b.id, b);
                }
                return Ok(Found {
                    value: b.clone(),
                    offline: f.offline,
                });
            }
            if let Ok(Some(b)) = BuildingCache::under(cache_root, *id).read_building() {
                return Ok(Found {
                    value: b,
                    offline: true,
                });
            }
            found?;
            return Err(Refused::not_found(format!(
                "There is no building number {id}."
            )));
        }
        let (query, name) = match which {
            BuildingRef::Id(id) => (BuildingQuery::Name(String::new()), id.to_string()),
            BuildingRef::Name(n) => (
                BuildingQuery::Name(n.trim().to_string()),
                n.trim().to_string(),
            ),
        };
        let found = self.buildings(&query).await?;
        let offline = found.offline;
        let list = found.value;
        if let BuildingRef::Id(id) = which {
            return list
                .into_iter()
                .find(|b| b.id == *id)
                .map(|value| Found { value, offline })
                .ok_or_else(|| Refused::not_found(format!("There is no building number {id}.")));
        }
        let one = match pick_by_name(&list, &name) {
            NamePick::One(one) => one.clone(),
            NamePick::NoMatch => {
                return Err(Refused::not_found(format!("No building is called {name}.")));
            }
            NamePick::Several => {
                return Err(Refused::bad(format!(
                    "Several buildings match {name}: {}. Say which one.",
                    list.iter()
                        .map(|b| b.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        };
        if !offline {
            self.remember("building.json", one.id, &one);
        }
        Ok(Found {
            value: one,
            offline,
        })
    }

    /// Keeps what a server said in the building's cache folder, for the
    /// next time no server answers.
    fn remember(&self, file: &str, id: i64, value: &impl serde::Serialize) {
        if let Catalogue::Servers { cache_root, .. } = self
            && let Err(e) = BuildingCache::under(cache_root, id).write_json(file, value)
        {
            tracing::warn!("the cache was not written: {e:#}");
        }
    }

    /// The POIs of building `id`, those matching `q` (all if empty), best
    /// match first.
    pub async fn pois(&self, id: i64, q: &str) -> Result<Found<Vec<PoiRecord>>, Refused> {
        let found = match self {
            Catalogue::Local { record, pois } => {
                if id != record.id {
                    return Err(Refused::not_found(format!(
                        "There is no building number {id}."
                    )));
                }
                Found {
                    value: pois.clone(),
                    offline: false,
                }
            }
            Catalogue::Servers { cache_root, .. } => match self.ask(&keys::pois(id)).await {
                Ok(body) => {
                    let list: Vec<PoiRecord> = serde_json::from_slice(&body).map_err(|e| {
                        Refused::unavailable(format!(
                            "The building server sent POIs I cannot read: {e}"
                        ))
                    })?;
                    self.remember("pois.json", id, &list);
                    Found {
                        value: list,
                        offline: false,
                    }
                }
                Err(why) => match BuildingCache::under(cache_root, id).read_pois() {
                    Ok(Some(list)) => Found {
                        value: list,
                        offline: true,
                    },
                    _ => {
                        return Err(Refused::unavailable(format!(
                            "The building server cannot be reached and the places of building {id} are not saved on this device. {why}"
                        )));
                    }
                },
            },
        };
        Ok(Found {
            value: rank_pois(found.value, q),
            offline: found.offline,
        })
    }

    /// The one reply's payload to `selector`, or why there is none.
    async fn ask(&self, selector: &str) -> Result<Vec<u8>, String> {
        let Catalogue::Servers {
            endpoints, session, ..
        } = self
        else {
            return Err("no servers".into());
        };
        let mut guard = session.lock().await;
        if guard.is_none() {
            match crate::sync::connect(endpoints).await {
                Ok(s) => *guard = Some(s),
                Err(e) => return Err(format!("{e:#}")),
            }
        }
        let s = guard.as_ref().ok_or("no session")?;
        if !crate::sync::has_router(s).await {
            return Err(format!(
                "No Zenoh router answers at {}.",
                endpoints.join(", ")
            ));
        }
        match crate::sync::query(s, selector).await {
            Ok(replies) => replies
                .into_iter()
                .next()
                .map(|(_, body)| body)
                .ok_or_else(|| "No building server answered.".to_string()),
            Err(e) => Err(format!("{e:#}")),
        }
    }
}

/// The POIs matching `q` (all if empty): exact name or alias first, then
/// by prefix, then anywhere; ties by name.
pub fn rank_pois(pois: Vec<PoiRecord>, q: &str) -> Vec<PoiRecord> {
    rank_poi_refs(&pois, q).into_iter().cloned().collect()
}

/// [`rank_pois`] over borrowed POIs.
pub fn rank_poi_refs<'a>(pois: &'a [PoiRecord], q: &str) -> Vec<&'a PoiRecord> {
    let q = q.trim().to_lowercase();
    let score = |p: &PoiRecord| -> Option<u8> {
        if q.is_empty() {
            return Some(3);
        }
        std::iter::once(&p.name)
            .chain(p.aliases.iter())
            .filter_map(|n| {
                let n = n.to_lowercase();
                if n == q {
                    Some(0)
                } else if n.starts_with(&q) {
                    Some(1)
                } else if n.contains(&q) {
                    Some(2)
                } else {
                    None
                }
            })
            .min()
    };
    let mut scored: Vec<(u8, &PoiRecord)> = pois
        .iter()
        .filter_map(|p| score(p).map(|s| (s, p)))
        .collect();
    scored.sort_by(|a, b| a.0.cmp(&b.0).then_with(|| a.1.name.cmp(&b.1.name)));
    scored.into_iter().map(|(_, p)| p).collect()
}

fn contains_ci(name: &str, q: &str) -> bool {
    name.to_lowercase().contains(&q.trim().to_lowercase())
}

/// Buildings in the cache's folders.
fn cached_buildings(root: &std::path::Path) -> Vec<BuildingRecord> {
    let Ok(dir) = std::fs::read_dir(root) else {
        return Vec::new();
    };
    dir.filter_map(|e| e.ok())
        .filter_map(|e| BuildingCache::new(e.path()).read_building().ok().flatten())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poi_search_ranks_exact_then_prefix_then_anywhere() {
        let b = crate::cli::load_building("office").expect("sample");
        let Catalogue::Local { pois, .. } = Catalogue::local(&b) else {
            unreachable!()
        };
        let found = rank_pois(pois.clone(), "printer");
        assert_eq!(found.first().map(|p| p.name.as_str()), Some("Printer room"));
        let found = rank_pois(pois.clone(), "101c");
        assert_eq!(found.first().map(|p| p.name.as_str()), Some("Room 101C"));
        assert!(rank_pois(pois.clone(), "no such place").is_empty());
        assert_eq!(rank_pois(pois.clone(), "").len(), pois.len());
    }
}
