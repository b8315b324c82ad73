//! Points of interest of a stored building: list and search, add, replace,
//! delete. Every change is checked against all the building format's rules
//! (unique name, an existing level, inside it, not inside a wall) by
//! validating the building as it would be after the change.

use sqlx::{AssertSqlSafe, Row};
use wayfinder_api::building::{Poi, PoiKind};
use wayfinder_api::catalog::{PoiInput, PoiRecord};
use wayfinder_api::{Building, BuildingError};

use super::buildings::{Provenance, bind_poi, is_unique_violation};
use super::{Store, StoreError, contains_pattern, name_key, now_ms};

/// Filters of a POI list; all optional, combined with AND.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PoiQuery {
    /// Part of a name or an alias, any case.
    pub q: Option<String>,
    /// The kind.
    pub kind: Option<PoiKind>,
    /// The level.
    pub level: Option<i32>,
}

impl Store {
    /// A building's POIs matching `query`, by name.
    pub async fn pois(
        &self,
        building_id: i64,
        query: &PoiQuery,
    ) -> Result<Vec<PoiRecord>, StoreError> {
        let mut sql = String::from(
            "SELECT id, building_id, name, kind, level, x_m, y_m, aliases, source, licence \
             FROM pois WHERE building_id = ",
        );
        sql.push_str(&self.placeholder(1));
        let mut n = 1;
        if query.q.is_some() {
            n += 1;
            sql.push_str(&format!(
                " AND search_text LIKE {} ESCAPE '\\'",
                self.placeholder(n)
            ));
        }
        if query.kind.is_some() {
            n += 1;
            sql.push_str(&format!(" AND kind = {}", self.placeholder(n)));
        }
        if query.level.is_some() {
            n += 1;
            sql.push_str(&format!(" AND level = {}", self.placeholder(n)));
        }
        sql.push_str(" ORDER BY name_key");
        let mut q = sqlx::query(AssertSqlSafe(sql)).bind(building_id);
        if let Some(text) = &query.q {
            q = q.bind(contains_pattern(text));
        }
        if let Some(kind) = query.kind {
            q = q.bind(kind.as_str());
        }
        if let Some(level) = query.level {
            q = q.bind(level as i64);
        }
        q.fetch_all(&self.pool)
            .await?
            .iter()
            .map(poi_from_row)
            .collect()
    }

    /// One POI of a building.
    pub async fn poi(&self, building_id: i64, poi_id: i64) -> Result<PoiRecord, StoreError> {
        let row = sqlx::query(self.sql(
            "SELECT id, building_id, name, kind, level, x_m, y_m, aliases, source, licence \
             FROM pois WHERE building_id = $1 AND id = $2",
        ))
        .bind(building_id)
        .bind(poi_id)
        .fetch_optional(&self.pool)
        .await?;
        match row {
            Some(r) => poi_from_row(&r),
            None => Err(StoreError::NotFound(format!(
                "building {building_id} has no POI with id {poi_id}"
            ))),
        }
    }

    /// Adds a POI; the stored POI.
    pub async fn create_poi(
        &self,
        building_id: i64,
        input: &PoiInput,
    ) -> Result<PoiRecord, StoreError> {
        let doc = self.building_document(building_id).await?;
        let poi = poi_of(input);
        check_with(doc, None, &poi)?;
        let mut tx = self.begin_write().await?;
        let id = match self
            .insert_poi(&mut tx, building_id, &poi, &provenance_of(input))
            .await
        {
            Ok(id) => id,
            Err(StoreError::Database(e)) if is_unique_violation(&e) => {
                return Err(duplicate(&poi.name));
            }
            Err(e) => return Err(e),
        };
        self.bump_revision(&mut tx, building_id).await?;
        tx.commit().await?;
        self.poi(building_id, id).await
    }

    /// Replaces a POI (all its fields); the stored POI.
    pub async fn replace_poi(
        &self,
        building_id: i64,
        poi_id: i64,
        input: &PoiInput,
    ) -> Result<PoiRecord, StoreError> {
        let old = self.poi(building_id, poi_id).await?;
        let doc = self.building_document(building_id).await?;
        let poi = poi_of(input);
        check_with(doc, Some(&old.name), &poi)?;
        let p = provenance_of(input);
        let mut tx = self.begin_write().await?;
        let update = sqlx::query(self.sql(
            "UPDATE pois SET name = $1, name_key = $2, kind = $3, level = $4, x_m = $5, y_m = $6, \
             aliases = $7, search_text = $8, source = $9, licence = $10 \
             WHERE building_id = $11 AND id = $12",
        ));
        let done = bind_poi(update, &poi, &p)
            .bind(building_id)
            .bind(poi_id)
            .execute(&mut *tx)
            .await;
        match done {
            Ok(r) if r.rows_affected() == 1 => {}
            Ok(_) => {
                return Err(StoreError::NotFound(format!(
                    "building {building_id} has no POI with id {poi_id}"
                )));
            }
            Err(e) if is_unique_violation(&e) => return Err(duplicate(&poi.name)),
            Err(e) => return Err(e.into()),
        }
        self.bump_revision(&mut tx, building_id).await?;
        tx.commit().await?;
        self.poi(building_id, poi_id).await
    }

    /// Deletes a POI.
    pub async fn delete_poi(&self, building_id: i64, poi_id: i64) -> Result<(), StoreError> {
        let mut tx = self.begin_write().await?;
        let done = sqlx::query(self.sql("DELETE FROM pois WHERE building_id = $1 AND id = $2"))
            .bind(building_id)
            .bind(poi_id)
            .execute(&mut *tx)
            .await?;
        if done.rows_affected() == 0 {
            return Err(StoreError::NotFound(format!(
                "building {building_id} has no POI with id {poi_id}"
            )));
        }
        self.bump_revision(&mut tx, building_id).await?;
        tx.commit().await?;
        Ok(())
    }

    async fn bump_revision(
        &self,
        tx: &mut sqlx::Transaction<'static, sqlx::Any>,
        building_id: i64,
    ) -> Result<(), StoreError> {
        sqlx::query(
            self.sql("UPDATE buildings SET revision = revision + 1, updated_ms = $1 WHERE id = $2"),
        )
        .bind(now_ms())
        .bind(building_id)
        .execute(&mut **tx)
        .await?;
        Ok(())
    }
}

fn duplicate(name: &str) -> StoreError {
    StoreError::Conflict(format!(
        "the building already has a POI named \"{}\"",
        name.trim()
    ))
}

fn poi_of(input: &PoiInput) -> Poi {
    Poi {
        name: input.name.trim().to_string(),
        kind: input.kind,
        level: input.level,
        at: input.at,
        aliases: input.aliases.clone(),
    }
}

fn provenance_of(input: &PoiInput) -> Provenance {
    Provenance {
        source: input.source.clone(),
        licence: input.licence.clone(),
    }
}

/// Validates `poi` as a member of `doc` (replacing the one named
/// `replacing`, if any): problems of that POI only, with fields relative to
/// it (`at`, `level`, `name`).
fn check_with(mut doc: Building, replacing: Option<&str>, poi: &Poi) -> Result<(), StoreError> {
    if let Some(old) = replacing {
        let key = name_key(old);
        doc.pois.retain(|p| name_key(&p.name) != key);
    }
    let index = doc.pois.len();
    doc.pois.push(poi.clone());
    let Err(e) = doc.validate() else {
        return Ok(());
    };
    let prefix = format!("pois[{index}]");
    let mut problems: Vec<_> = e
        .problems
        .into_iter()
        .filter_map(|mut p| {
            let rest = p.field.strip_prefix(&prefix)?;
            p.field = rest.trim_start_matches('.').to_string();
            if p.message.starts_with("duplicate POI name") {
                return None;
            }
            Some(p)
        })
        .collect();
    let key = name_key(&poi.name);
    if doc.pois[..index].iter().any(|p| name_key(&p.name) == key) {
        return Err(duplicate(&poi.name));
    }
    if problems.is_empty() {
        // Problems elsewhere in the stored building are not this change's.
        return Ok(());
    }
    problems.sort_by(|a, b| a.field.cmp(&b.field));
    Err(StoreError::Invalid(BuildingError { problems }))
}

fn poi_from_row(r: &sqlx::any::AnyRow) -> Result<PoiRecord, StoreError> {
    let kind: String = r.try_get("kind")?;
    let kind = PoiKind::ALL
        .into_iter()
        .find(|k| k.as_str() == kind)
        .ok_or_else(|| StoreError::Corrupt(format!("unknown POI kind \"{kind}\"")))?;
    let aliases: String = r.try_get("aliases")?;
    let aliases = serde_json::from_str(&aliases)
        .map_err(|e| StoreError::Corrupt(format!("aliases of a POI: {e}")))?;
    Ok(PoiRecord {
        id: r.try_get("id")?,
        building_id: r.try_get("building_id")?,
        name: r.try_get("name")?,
        kind,
        level: r.try_get::<i64, _>("level")? as i32,
        at: [r.try_get("x_m")?, r.try_get("y_m")?],
        aliases,
        source: r.try_get("source")?,
        licence: r.try_get("licence")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::test_stores;

    fn input(name: &str, at: [f64; 2]) -> PoiInput {
        PoiInput {
            name: name.into(),
            kind: PoiKind::Printer,
            level: 0,
            at,
            aliases: vec!["P2".into()],
            source: None,
            licence: None,
        }
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn pois_are_searched_by_name_alias_kind_and_level() {
        for store in test_stores::all("poi_search").await {
            let b = wayfinder_api::samples::load("office")
                .expect("sample")
                .expect("valid");
            let id = store.import(&b, &[]).await.expect("import").building.id;
            let by_alias = store
                .pois(
                    id,
                    &PoiQuery {
                        q: Some("101c".into()),
                        ..Default::default()
                    },
                )
                .await
                .expect("search");
            assert_eq!(by_alias.len(), 1);
            assert_eq!(by_alias[0].name, "Room 101C");
            let printers = store
                .pois(
                    id,
                    &PoiQuery {
                        kind: Some(PoiKind::Printer),
                        level: Some(0),
                        ..Default::default()
                    },
                )
                .await
                .expect("search");
            assert!(printers.iter().all(|p| p.kind == PoiKind::Printer));
            assert!(!printers.is_empty());
            let none = store
                .pois(
                    id,
                    &PoiQuery {
                        level: Some(7),
                        ..Default::default()
                    },
                )
                .await
                .expect("search");
            assert!(none.is_empty());
        }
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn poi_changes_are_validated_and_bad_ones_change_nothing() {
        for store in test_stores::all("poi_changes").await {
            let b = wayfinder_api::samples::load("office")
                .expect("sample")
                .expect("valid");
            let id = store.import(&b, &[]).await.expect("import").building.id;
            let before = store.pois(id, &PoiQuery::default()).await.expect("list");

            let made = store
                .create_poi(id, &input("Printer 2", [10.0, 8.0]))
                .await
                .expect("create");
            assert_eq!(made.aliases, ["P2"]);
            let dup = store.create_poi(id, &input("printer 2", [11.0, 8.0])).await;
            assert!(matches!(dup, Err(StoreError::Conflict(_))), "{dup:?}");
            let outside = store.create_poi(id, &input("Far", [99.0, 8.0])).await;
            let Err(StoreError::Invalid(e)) = outside else {
                panic!("{outside:?}")
            };
            assert_eq!(e.first().field, "at");
            let mut wrong_level = input("Up", [1.0, 1.0]);
            wrong_level.level = 3;
            let Err(StoreError::Invalid(e)) = store.create_poi(id, &wrong_level).await else {
                panic!("level 3 does not exist")
            };
            assert_eq!(e.first().field, "level");

            // Replace: keep its own name, move it; a clash with another fails.
            let moved = store
                .replace_poi(id, made.id, &input("Printer 2", [12.0, 8.0]))
                .await
                .expect("replace");
            assert_eq!(moved.at, [12.0, 8.0]);
            let clash = store
                .replace_poi(id, made.id, &input(&before[0].name, [12.0, 8.0]))
                .await;
            assert!(matches!(clash, Err(StoreError::Conflict(_))), "{clash:?}");
            assert_eq!(store.poi(id, made.id).await.expect("same"), moved);

            store.delete_poi(id, made.id).await.expect("delete");
            assert!(matches!(
                store.delete_poi(id, made.id).await,
                Err(StoreError::NotFound(_))
            ));
            assert_eq!(
                store.pois(id, &PoiQuery::default()).await.expect("list"),
                before
            );
        }
    }
}
