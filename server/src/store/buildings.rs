//! Buildings and their levels: import from a building file, search by name
//! or by GPS position, read, change, delete.
//!
//! Positions: WGS84 degrees; distances in metres on a sphere of the mean
//! Earth radius (haversine), which is within 0.5 % of the ellipsoid.

use sqlx::{AssertSqlSafe, Row};
use wayfinder_api::building::{GeoPoint, Level, Poi, Wall};
use wayfinder_api::catalog::{BuildingPatch, BuildingRecord, LevelRecord};
use wayfinder_api::{Building, BuildingError};

use super::{Store, StoreError, contains_pattern, name_key, now_ms};

pub use wayfinder_api::building::EARTH_RADIUS_M;

/// Metres per degree of latitude on that sphere.
const M_PER_DEG_LAT: f64 = EARTH_RADIUS_M * std::f64::consts::PI / 180.0;

/// The largest search radius, m: a wearable asks for buildings around it,
/// not for a country.
pub const MAX_RADIUS_M: f64 = 50_000.0;

/// At most this many buildings per search answer.
pub const MAX_RESULTS: i64 = 50;

/// Where a POI came from, kept with it (importers set it; a building file
/// carries none).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Provenance {
    /// Source id, e.g. `osm:way/123456`.
    pub source: Option<String>,
    /// Licence and attribution.
    pub licence: Option<String>,
}

/// The outcome of an import.
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    /// The stored building.
    pub building: BuildingRecord,
    /// Whether a building of that name existed and was replaced.
    pub replaced: bool,
}

const BUILDING_COLUMNS: &str = "b.id, b.name, b.address, b.lat, b.lon, b.north_deg, b.public, \
     b.revision, (SELECT COUNT(*) FROM pois p WHERE p.building_id = b.id) AS poi_count";

impl Store {
    /// Stores a validated building, its levels and POIs (never its
    /// clutter) in one transaction. A building of the same name
    /// (case-insensitive) is replaced: its fields, levels and POIs, keeping
    /// its id (so shared maps and tokens stay attached). `provenance` is
    /// empty or gives each POI's source, in order.
    pub async fn import(
        &self,
        building: &Building,
        provenance: &[Provenance],
    ) -> Result<Imported, StoreError> {
        building.validate().map_err(StoreError::Invalid)?;
        if !provenance.is_empty() && provenance.len() != building.pois.len() {
            return Err(StoreError::Corrupt(format!(
                "{} provenance entries for {} POIs",
                provenance.len(),
                building.pois.len()
            )));
        }
        let now = now_ms();
        let mut tx = self.begin_write().await?;
        // Insert, or on a name clash update in place; the first statement
        // writes, so SQLite holds the write lock from here on.
        let row = sqlx::query(self.sql(
            "INSERT INTO buildings (name, name_key, address, lat, lon, north_deg, public, revision, created_ms, updated_ms) \
             VALUES ($1, $2, $3, $4, $5, $6, 1, 1, $7, $7) \
             ON CONFLICT (name_key) DO UPDATE SET name = excluded.name, address = excluded.address, \
             lat = excluded.lat, lon = excluded.lon, north_deg = excluded.north_deg, \
             revision = buildings.revision + 1, updated_ms = excluded.updated_ms \
             RETURNING id, revision",
        ))
        .bind(building.name.trim().to_string())
        .bind(name_key(&building.name))
        .bind(building.address.clone())
        .bind(building.origin.lat)
        .bind(building.origin.lon)
        .bind(building.north_deg)
        .bind(now)
        .fetch_one(&mut *tx)
        .await?;
        let id: i64 = row.try_get("id")?;
        let revision: i64 = row.try_get("revision")?;
        let replaced = revision > 1;
        if replaced {
            sqlx::query(self.sql("DELETE FROM pois WHERE building_id = $1"))
                .bind(id)
                .execute(&mut *tx)
                .await?;
            sqlx::query(self.sql("DELETE FROM levels WHERE building_id = $1"))
                .bind(id)
                .execute(&mut *tx)
                .await?;
        }
        for level in &building.levels {
            self.insert_level(&mut tx, id, level).await?;
        }
        for (i, poi) in building.pois.iter().enumerate() {
            let p = provenance.get(i).cloned().unwrap_or_default();
            self.insert_poi(&mut tx, id, poi, &p).await?;
        }
        tx.commit().await?;
        let building = self.building(id).await?;
        Ok(Imported { building, replaced })
    }

    async fn insert_level(
        &self,
        tx: &mut sqlx::Transaction<'static, sqlx::Any>,
        building_id: i64,
        level: &Level,
    ) -> Result<(), StoreError> {
        let walls = serde_json::to_string(&level.walls).expect("walls serialise");
        sqlx::query(self.sql(
            "INSERT INTO levels (building_id, level, name, width_m, depth_m, ceiling_m, walls) \
             VALUES ($1, $2, $3, $4, $5, $6, $7)",
        ))
        .bind(building_id)
        .bind(level.level as i64)
        .bind(level.name.clone())
        .bind(level.size[0])
        .bind(level.size[1])
        .bind(level.ceiling)
        .bind(walls)
        .execute(&mut **tx)
        .await?;
        Ok(())
    }

    /// Inserts one POI row (validated by the caller); its id.
    pub(crate) async fn insert_poi(
        &self,
        tx: &mut sqlx::Transaction<'static, sqlx::Any>,
        building_id: i64,
        poi: &Poi,
        provenance: &Provenance,
    ) -> Result<i64, StoreError> {
        let insert = sqlx::query(self.sql(
            "INSERT INTO pois (name, name_key, kind, level, x_m, y_m, aliases, search_text, source, licence, building_id) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11) RETURNING id",
        ));
        let row = bind_poi(insert, poi, provenance)
            .bind(building_id)
            .fetch_one(&mut **tx)
            .await?;
        Ok(row.try_get("id")?)
    }

    /// One building.
    pub async fn building(&self, id: i64) -> Result<BuildingRecord, StoreError> {
        let rows = sqlx::query(with_levels(
            &format!("WHERE b.id = {}", self.placeholder(1)),
            true,
        ))
        .bind(id)
        .fetch_all(&self.pool)
        .await?;
        let mut found = records(&rows, None, true)?;
        found
            .pop()
            .ok_or_else(|| StoreError::NotFound(format!("no building has id {id}")))
    }

    /// Buildings whose name contains `q` (case-insensitive), by name.
    pub async fn search_by_name(&self, q: &str) -> Result<Vec<BuildingRecord>, StoreError> {
        let rows = sqlx::query(with_levels(
            &format!(
                "WHERE b.name_key LIKE {} ESCAPE '\\' ORDER BY b.name_key LIMIT {MAX_RESULTS}",
                self.placeholder(1)
            ),
            false,
        ))
        .bind(contains_pattern(q))
        .fetch_all(&self.pool)
        .await?;
        let mut found = records(&rows, None, false)?;
        found.sort_by_cached_key(|b| (name_key(&b.name), b.id));
        Ok(found)
    }

    /// Buildings whose origin lies within `radius_m` of `at`, nearest first,
    /// each with its `distance_m`. The latitude band comes from the
    /// position index; longitude and the exact distance are checked after.
    pub async fn search_near(
        &self,
        at: GeoPoint,
        radius_m: f64,
    ) -> Result<Vec<BuildingRecord>, StoreError> {
        let dlat = radius_m / M_PER_DEG_LAT;
        let cos_lat = at.lat.to_radians().cos();
        // Near the poles or across the antimeridian every longitude may be
        // in range: filter by latitude only.
        let dlon = if cos_lat > 1e-6 {
            radius_m / (M_PER_DEG_LAT * cos_lat)
        } else {
            360.0
        };
        let (lon_min, lon_max) = (at.lon - dlon, at.lon + dlon);
        let wraps = lon_min < -180.0 || lon_max > 180.0;
        let (lon_min, lon_max) = if wraps {
            (-180.0, 180.0)
        } else {
            (lon_min, lon_max)
        };
        let rows = sqlx::query(self.near_query())
            .bind(at.lat - dlat)
            .bind(at.lat + dlat)
            .bind(lon_min)
            .bind(lon_max)
            .fetch_all(&self.pool)
            .await?;
        let mut found: Vec<BuildingRecord> = records(&rows, Some(at), false)?
            .into_iter()
            .filter(|b| b.distance_m.is_some_and(|d| d <= radius_m))
            .collect();
        found.sort_by(|a, b| {
            let d = |r: &BuildingRecord| r.distance_m.unwrap_or(f64::INFINITY);
            d(a).total_cmp(&d(b)).then(a.id.cmp(&b.id))
        });
        found.truncate(MAX_RESULTS as usize);
        Ok(found)
    }

    /// Changes a building's own fields; the stored building after.
    pub async fn patch_building(
        &self,
        id: i64,
        patch: &BuildingPatch,
    ) -> Result<BuildingRecord, StoreError> {
        let current = self.building(id).await?;
        let mut b = self.building_document(id).await?;
        if let Some(name) = &patch.name {
            b.name = name.clone();
        }
        if let Some(address) = &patch.address {
            b.address = (!address.trim().is_empty()).then(|| address.clone());
        }
        if let Some(origin) = patch.origin {
            b.origin = origin;
        }
        if let Some(north) = patch.north_deg {
            b.north_deg = north;
        }
        b.validate().map_err(StoreError::Invalid)?;
        let public = patch.public.unwrap_or(current.public);
        let mut tx = self.begin_write().await?;
        let done = sqlx::query(self.sql(
            "UPDATE buildings SET name = $1, name_key = $2, address = $3, lat = $4, lon = $5, \
             north_deg = $6, public = $7, revision = revision + 1, updated_ms = $8 WHERE id = $9",
        ))
        .bind(b.name.trim().to_string())
        .bind(name_key(&b.name))
        .bind(b.address.clone())
        .bind(b.origin.lat)
        .bind(b.origin.lon)
        .bind(b.north_deg)
        .bind(public as i64)
        .bind(now_ms())
        .bind(id)
        .execute(&mut *tx)
        .await;
        match done {
            Ok(r) if r.rows_affected() == 1 => {}
            Ok(_) => return Err(StoreError::NotFound(format!("no building has id {id}"))),
            Err(e) if is_unique_violation(&e) => {
                return Err(StoreError::Conflict(format!(
                    "another building is already named \"{}\"",
                    b.name.trim()
                )));
            }
            Err(e) => return Err(e.into()),
        }
        tx.commit().await?;
        self.building(id).await
    }

    /// Deletes a building with its levels and POIs.
    pub async fn delete_building(&self, id: i64) -> Result<(), StoreError> {
        let mut tx = self.begin_write().await?;
        sqlx::query(self.sql("DELETE FROM pois WHERE building_id = $1"))
            .bind(id)
            .execute(&mut *tx)
            .await?;
        sqlx::query(self.sql("DELETE FROM levels WHERE building_id = $1"))
            .bind(id)
            .execute(&mut *tx)
            .await?;
        let done = sqlx::query(self.sql("DELETE FROM buildings WHERE id = $1"))
            .bind(id)
            .execute(&mut *tx)
            .await?;
        if done.rows_affected() == 0 {
            return Err(StoreError::NotFound(format!("no building has id {id}")));
        }
        tx.commit().await?;
        Ok(())
    }

    /// The stored building as a building document (levels with walls, every
    /// POI; no clutter, which is never stored), for validating changes
    /// against every rule of the format.
    pub async fn building_document(&self, id: i64) -> Result<Building, StoreError> {
        let record = self.building(id).await?;
        let pois = self.pois(id, &Default::default()).await?;
        Ok(Building {
            format: wayfinder_api::building::FORMAT.to_string(),
            name: record.name,
            address: record.address,
            origin: record.origin,
            north_deg: record.north_deg,
            levels: record
                .levels
                .into_iter()
                .map(|l| Level {
                    level: l.level,
                    name: l.name,
                    size: l.size,
                    ceiling: l.ceiling,
                    walls: l.walls.unwrap_or_default(),
                    clutter: Vec::new(),
                })
                .collect(),
            pois: pois
                .into_iter()
                .map(|p| Poi {
                    name: p.name,
                    kind: p.kind,
                    level: p.level,
                    at: p.at,
                    aliases: p.aliases,
                })
                .collect(),
        })
    }

    /// A building's name and whether it is public: what an access check
    /// needs, in one indexed read (not the levels and walls).
    pub async fn building_access(&self, id: i64) -> Result<(String, bool), StoreError> {
        let row = sqlx::query(self.sql("SELECT name, public FROM buildings WHERE id = $1"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .ok_or_else(|| StoreError::NotFound(format!("no building has id {id}")))?;
        Ok((row.try_get("name")?, row.try_get::<i64, _>("public")? != 0))
    }

    /// The GPS search: buildings in a latitude and longitude band (`$1` to
    /// `$4`: lat min, lat max, lon min, lon max).
    fn near_query(&self) -> AssertSqlSafe<String> {
        let filter = "WHERE b.lat BETWEEN $1 AND $2 AND b.lon BETWEEN $3 AND $4";
        let filter = match self.dialect {
            super::Dialect::Postgres => filter.to_string(),
            super::Dialect::Sqlite => filter.replace('$', "?"),
        };
        with_levels(&filter, false)
    }

    /// `$n` in this dialect, for statements assembled with `format!`.
    pub(crate) fn placeholder(&self, n: usize) -> String {
        match self.dialect {
            super::Dialect::Postgres => format!("${n}"),
            super::Dialect::Sqlite => format!("?{n}"),
        }
    }
}

/// The statement reading the buildings that `filter` (a `WHERE` clause,
/// perhaps with `ORDER BY` and `LIMIT`, over `buildings b`) selects, each
/// with its levels in the same answer: one row per level, grouped by
/// building (one round trip to the database; a lookup is mostly that
/// latency). `walls` adds the levels' walls (search answers leave them out,
/// they are most of a building's bytes).
fn with_levels(filter: &str, walls: bool) -> AssertSqlSafe<String> {
    AssertSqlSafe(format!(
        "SELECT b.*, l.level AS level_no, l.name AS level_name, l.width_m, l.depth_m, \
         l.ceiling_m{} FROM (SELECT {BUILDING_COLUMNS} FROM buildings b {filter}) b \
         LEFT JOIN levels l ON l.building_id = b.id ORDER BY b.id, l.level",
        if walls { ", l.walls" } else { "" },
    ))
}

/// Rows of [`with_levels`] to records, with `distance_m` from `from`.
fn records(
    rows: &[sqlx::any::AnyRow],
    from: Option<GeoPoint>,
    walls: bool,
) -> Result<Vec<BuildingRecord>, StoreError> {
    let mut out: Vec<BuildingRecord> = Vec::new();
    for r in rows {
        let id: i64 = r.try_get("id")?;
        if out.last().is_none_or(|b| b.id != id) {
            let origin = GeoPoint {
                lat: r.try_get("lat")?,
                lon: r.try_get("lon")?,
            };
            out.push(BuildingRecord {
                id,
                name: r.try_get("name")?,
                address: r.try_get("address")?,
                origin,
                north_deg: r.try_get("north_deg")?,
                public: r.try_get::<i64, _>("public")? != 0,
                levels: Vec::new(),
                poi_count: r.try_get("poi_count")?,
                revision: r.try_get("revision")?,
                distance_m: from.map(|f| f.distance_m(origin)),
            });
        }
        // A building without levels has one row of NULL level columns.
        let Some(level) = r.try_get::<Option<i64>, _>("level_no")? else {
            continue;
        };
        let walls: Option<Vec<Wall>> = if walls {
            let text: String = r.try_get("walls")?;
            Some(
                serde_json::from_str(&text)
                    .map_err(|e| StoreError::Corrupt(format!("walls of a level: {e}")))?,
            )
        } else {
            None
        };
        let building = out.last_mut().expect("pushed above");
        building.levels.push(LevelRecord {
            level: level as i32,
            name: r.try_get("level_name")?,
            size: [r.try_get("width_m")?, r.try_get("depth_m")?],
            ceiling: r.try_get("ceiling_m")?,
            walls,
        });
    }
    Ok(out)
}

/// A statement over the POI columns.
pub(crate) type AnyQuery<'q> = sqlx::query::Query<'q, sqlx::Any, sqlx::any::AnyArguments>;

/// Binds a POI's columns as `$1`..`$10`: name, name_key, kind, level, x_m,
/// y_m, aliases, search_text, source, licence.
pub(crate) fn bind_poi<'q>(q: AnyQuery<'q>, poi: &Poi, provenance: &Provenance) -> AnyQuery<'q> {
    q.bind(poi.name.trim().to_string())
        .bind(name_key(&poi.name))
        .bind(poi.kind.as_str())
        .bind(poi.level as i64)
        .bind(poi.at[0])
        .bind(poi.at[1])
        .bind(serde_json::to_string(&poi.aliases).expect("aliases serialise"))
        .bind(search_text(poi))
        .bind(provenance.source.clone())
        .bind(provenance.licence.clone())
}

/// What a POI search matches: the lower-cased name and aliases, one per
/// line.
pub(crate) fn search_text(poi: &Poi) -> String {
    std::iter::once(&poi.name)
        .chain(&poi.aliases)
        .map(|s| name_key(s))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Whether a database error is a unique-constraint violation.
pub(crate) fn is_unique_violation(e: &sqlx::Error) -> bool {
    matches!(e, sqlx::Error::Database(d) if d.is_unique_violation())
}

/// A one-problem validation error.
pub(crate) fn invalid(field: &str, message: impl Into<String>) -> StoreError {
    StoreError::Invalid(BuildingError {
        problems: vec![wayfinder_api::building::Problem {
            field: field.to_string(),
            message: message.into(),
        }],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::test_stores;

    fn office() -> Building {
        wayfinder_api::samples::load("office")
            .expect("sample")
            .expect("valid")
    }

    #[test]
    fn distances_match_known_figures() {
        // One degree of latitude: 111.2 km on the mean sphere.
        let a = GeoPoint { lat: 0.0, lon: 0.0 };
        let b = GeoPoint { lat: 1.0, lon: 0.0 };
        assert!((a.distance_m(b) - 111_195.0).abs() < 1.0);
        // Paris - London, about 343.5 km.
        let paris = GeoPoint {
            lat: 48.8566,
            lon: 2.3522,
        };
        let london = GeoPoint {
            lat: 51.5074,
            lon: -0.1278,
        };
        assert!((paris.distance_m(london) / 1000.0 - 343.5).abs() < 1.0);
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn import_stores_levels_and_pois_and_reimport_replaces_them() {
        for store in test_stores::all("import_replaces").await {
            let b = office();
            let first = store.import(&b, &[]).await.expect("import");
            assert!(!first.replaced);
            assert_eq!(first.building.name, b.name);
            assert_eq!(first.building.poi_count, b.pois.len() as i64);
            assert_eq!(first.building.levels.len(), b.levels.len());
            assert_eq!(
                first.building.levels[0].walls.as_ref(),
                Some(&b.levels[0].walls)
            );
            // The same name in other case replaces, keeping the id.
            let mut again = b.clone();
            again.name = b.name.to_uppercase();
            again.pois.truncate(2);
            let second = store.import(&again, &[]).await.expect("re-import");
            assert!(second.replaced);
            assert_eq!(second.building.id, first.building.id);
            assert_eq!(second.building.poi_count, 2);
            assert_eq!(second.building.revision, 2);
            let names: Vec<String> = store
                .pois(first.building.id, &Default::default())
                .await
                .expect("pois")
                .into_iter()
                .map(|p| p.name)
                .collect();
            assert_eq!(names.len(), 2);
            assert!(names.contains(&b.pois[0].name), "{names:?}");
        }
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn an_invalid_building_stores_nothing() {
        for store in test_stores::all("invalid_stores_nothing").await {
            let b = office();
            let stored = store.import(&b, &[]).await.expect("import");
            let mut bad = b.clone();
            bad.pois[1].at = [500.0, 1.0];
            bad.pois.truncate(3);
            let err = store
                .import(&bad, &[])
                .await
                .expect_err("outside the level");
            let StoreError::Invalid(e) = err else {
                panic!("{err:?}")
            };
            assert_eq!(e.first().field, "pois[1].at");
            let after = store
                .building(stored.building.id)
                .await
                .expect("still there");
            assert_eq!(after, stored.building, "nothing changed");
        }
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn buildings_are_found_by_partial_name_and_by_distance() {
        for store in test_stores::all("search_buildings").await {
            let mut b = office();
            let near = store.import(&b, &[]).await.expect("import").building;
            b.name = "Hall 50%_off".to_string();
            // 2 km north.
            b.origin.lat += 2000.0 / M_PER_DEG_LAT;
            let far = store.import(&b, &[]).await.expect("import").building;

            let by_name = store.search_by_name("50%").await.expect("search");
            assert_eq!(by_name.iter().map(|b| b.id).collect::<Vec<_>>(), [far.id]);
            let by_name = store.search_by_name("_").await.expect("search");
            assert_eq!(by_name.len(), 1, "an underscore is literal");
            let all = store.search_by_name("").await.expect("search");
            assert_eq!(all.len(), 2);
            let quote = store.search_by_name("'; DROP TABLE buildings; --").await;
            assert!(quote.expect("harmless").is_empty());

            let at = near.origin;
            let found = store.search_near(at, 500.0).await.expect("near");
            assert_eq!(found.iter().map(|b| b.id).collect::<Vec<_>>(), [near.id]);
            assert!(found[0].distance_m.expect("distance") < 1e-6);
            let found = store.search_near(at, 2500.0).await.expect("near");
            assert_eq!(
                found.iter().map(|b| b.id).collect::<Vec<_>>(),
                [near.id, far.id],
                "nearest first"
            );
            let d = found[1].distance_m.expect("distance");
            assert!((d - 2000.0).abs() < 1.0, "{d}");
        }
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn gps_search_reads_the_position_index_not_the_whole_table() {
        let store = Store::open("sqlite::memory:").await.expect("store");
        let plan: Vec<String> = sqlx::query(AssertSqlSafe(format!(
            "EXPLAIN QUERY PLAN {}",
            store.near_query().0
        )))
        .bind(34.0)
        .bind(34.1)
        .bind(-118.3)
        .bind(-118.2)
        .fetch_all(store.pool())
        .await
        .expect("plan")
        .iter()
        .map(|r| r.try_get::<String, _>("detail").expect("detail"))
        .collect();
        assert!(
            plan.iter()
                .any(|d| d.contains("USING") && d.contains("buildings_by_position")),
            "{plan:?}"
        );
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn patch_and_delete() {
        for store in test_stores::all("patch_delete").await {
            let b = office();
            let id = store.import(&b, &[]).await.expect("import").building.id;
            let mut other = b.clone();
            other.name = "Other".into();
            let other_id = store.import(&other, &[]).await.expect("import").building.id;
            let patched = store
                .patch_building(
                    id,
                    &BuildingPatch {
                        address: Some("1 New Street".into()),
                        public: Some(false),
                        ..Default::default()
                    },
                )
                .await
                .expect("patch");
            assert_eq!(patched.address.as_deref(), Some("1 New Street"));
            assert!(!patched.public);
            assert_eq!(patched.poi_count, b.pois.len() as i64);
            let clash = store
                .patch_building(
                    id,
                    &BuildingPatch {
                        name: Some("other".into()),
                        ..Default::default()
                    },
                )
                .await;
            assert!(matches!(clash, Err(StoreError::Conflict(_))), "{clash:?}");
            let bad = store
                .patch_building(
                    id,
                    &BuildingPatch {
                        origin: Some(GeoPoint {
                            lat: f64::NAN,
                            lon: 0.0,
                        }),
                        ..Default::default()
                    },
                )
                .await;
            assert!(matches!(bad, Err(StoreError::Invalid(_))), "{bad:?}");
            assert_eq!(store.building(id).await.expect("same"), patched);
            store.delete_building(id).await.expect("delete");
            assert!(matches!(
                store.building(id).await,
                Err(StoreError::NotFound(_))
            ));
            assert!(matches!(
                store.delete_building(id).await,
                Err(StoreError::NotFound(_))
            ));
            assert!(store.building(other_id).await.is_ok());
        }
    }
}
