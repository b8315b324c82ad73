//! `/v1/buildings`: validate and import building files, search by name or
//! GPS, read, change and delete buildings.

use std::collections::HashMap;
use wayfinder_api::catalog::ErrorBody;

use axum::extract::{Path, Query, Request, State};
use axum::http::StatusCode;
use axum::response::IntoResponse;
use axum::routing::{get, post};
use axum::{Json, Router};
use serde_json::json;
use wayfinder_api::Building;
use wayfinder_api::building::GeoPoint;
use wayfinder_api::catalog::{BuildingPatch, BuildingRecord, ImportAnswer};

use super::AppState;
use super::auth::{Caller, Signed};
use super::error::ApiError;
use super::extract::{JsonBody, body_bytes, parse_id, parse_json, parse_number};
use crate::import::ImportResult;
use crate::store::buildings::MAX_RADIUS_M;
use crate::sync::Change;

/// Search radius when a GPS search names none, m.
pub const DEFAULT_RADIUS_M: f64 = 1000.0;

/// The routes.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/v1/buildings", get(search))
        .route("/v1/buildings/validate", post(validate))
        .route("/v1/buildings/import", post(import))
        .route("/v1/buildings/{id}", get(read).patch(patch).delete(delete))
}

/// Reads a building document: 400 for malformed JSON, 422 with every
/// problem for a document that breaks the format.
fn building_of(bytes: &[u8]) -> Result<Building, ApiError> {
    let _: serde_json::Value = parse_json(bytes)?;
    let text = std::str::from_utf8(bytes)
        .map_err(|_| ApiError::bad_request("the body is not UTF-8 text"))?;
    Building::from_json(text).map_err(ApiError::invalid)
}

/// `POST /v1/buildings/validate`: 200 with a summary, or the problems.
#[utoipa::path(post, path = "/v1/buildings/validate", tag = "buildings",
    request_body(content = Building, description = "A wayfinder-building/1 document"),
    responses((status = 200, description = "Valid: name and counts"), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 422, description = "Breaks the format (every problem listed)", body = ErrorBody)))]
async fn validate(
    State(state): State<AppState>,
    req: Request,
) -> Result<impl IntoResponse, ApiError> {
    let bytes = body_bytes(req, &state).await?;
    let b = building_of(&bytes)?;
    Ok(Json(
        json!({ "name": b.name, "levels": b.levels.len(), "pois": b.pois.len() }),
    ))
}

/// The formats `POST /v1/buildings/import` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImportFormat {
    /// `wayfinder-building/1` JSON.
    Wayfinder,
    /// OpenStreetMap Simple Indoor Tagging XML.
    Osm,
    /// HULOP / NavCog MapService GeoJSON.
    Hulop,
}

impl ImportFormat {
    fn name(self) -> &'static str {
        match self {
            ImportFormat::Wayfinder => "wayfinder",
            ImportFormat::Osm => "osm",
            ImportFormat::Hulop => "hulop",
        }
    }

    /// The format a body looks like: XML is OSM, a GeoJSON feature
    /// collection is HULOP, other JSON a building file.
    fn sniff(bytes: &[u8]) -> ImportFormat {
        let start = bytes
            .iter()
            .position(|b| !b.is_ascii_whitespace())
            .unwrap_or(0);
        if bytes.get(start) == Some(&b'<') {
            ImportFormat::Osm
        } else if bytes
            .windows(19)
            .take(4096)
            .any(|w| w == b"\"FeatureCollection\"")
        {
            ImportFormat::Hulop
        } else {
            ImportFormat::Wayfinder
        }
    }
}

/// `POST /v1/buildings/import[?format=wayfinder|osm|hulop][&name=NAME]`:
/// stores the building (replacing one of the same name); 201 with the
/// stored building, the format read and what an importer skipped. The
/// format is sniffed when not given; `name` names (or renames) the
/// building of an OSM or HULOP file.
#[utoipa::path(post, path = "/v1/buildings/import", tag = "buildings", security(("bearer" = [])),
    params(("format" = Option<String>, Query, description = "wayfinder, osm or hulop (sniffed if absent)"),
           ("name" = Option<String>, Query, description = "The building's name (OSM and HULOP files)")),
    request_body(content = String, description = "A building file, an .osm file or MapService GeoJSON"),
    responses((status = 201, description = "Stored (a building of the same name replaced)", body = ImportAnswer), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 401, description = "No or an invalid token", body = ErrorBody), (status = 403, description = "The token may not do this", body = ErrorBody), (status = 422, description = "Breaks the format (every problem listed)", body = ErrorBody),
              (status = 413, description = "Body over the limit", body = ErrorBody)))]
async fn import(
    State(state): State<AppState>,
    caller: Signed,
    Query(params): Query<HashMap<String, String>>,
    req: Request,
) -> Result<impl IntoResponse, ApiError> {
    let mut format = None;
    let mut name = None;
    for (k, v) in &params {
        match k.as_str() {
            "format" => {
                format = Some(match v.as_str() {
                    "wayfinder" => ImportFormat::Wayfinder,
                    "osm" => ImportFormat::Osm,
                    "hulop" => ImportFormat::Hulop,
                    other => {
                        return Err(ApiError::bad_field(
                            "format",
                            format!("unknown format \"{other}\" (use wayfinder, osm or hulop)"),
                        ));
                    }
                })
            }
            "name" => name = Some(v.clone()),
            other => {
                return Err(ApiError::bad_field(
                    other,
                    "unknown parameter (use format and name)",
                ));
            }
        }
    }
    let bytes = body_bytes(req, &state).await?;
    let format = format.unwrap_or_else(|| ImportFormat::sniff(&bytes));
    let text = || {
        std::str::from_utf8(&bytes).map_err(|_| ApiError::bad_request("the body is not UTF-8 text"))
    };
    let imported = match format {
        ImportFormat::Wayfinder => {
            let mut b = building_of(&bytes)?;
            if let Some(n) = &name {
                b.name = n.clone();
            }
            ImportResult {
                building: b,
                provenance: Vec::new(),
                skipped: Vec::new(),
            }
        }
        ImportFormat::Osm => {
            crate::import::osm::import(text()?, name.as_deref()).map_err(import_error)?
        }
        ImportFormat::Hulop => {
            crate::import::hulop::import(text()?, name.as_deref()).map_err(import_error)?
        }
    };
    caller.must_manage(&imported.building.name)?;
    let stored = state
        .store
        .import(&imported.building, &imported.provenance)
        .await?;
    let _ = state.changes.send(Change::Pois {
        building_id: stored.building.id,
    });
    tracing::info!(
        id = stored.building.id,
        name = %stored.building.name,
        format = format.name(),
        pois = stored.building.poi_count,
        skipped = imported.skipped.len(),
        replaced = stored.replaced,
        "building imported"
    );
    Ok((
        StatusCode::CREATED,
        Json(ImportAnswer {
            building: stored.building,
            format: format.name().to_string(),
            replaced: stored.replaced,
            skipped: imported.skipped,
        }),
    ))
}

fn import_error(e: crate::import::ImportError) -> ApiError {
    let status = if e.malformed {
        StatusCode::BAD_REQUEST
    } else {
        StatusCode::UNPROCESSABLE_ENTITY
    };
    let mut err = ApiError::new(status, e.message.clone());
    if !e.field.is_empty() {
        err.body.field = Some(e.field);
    }
    err
}

/// `GET /v1/buildings?q=TEXT` or `?lat=..&lon=..[&radius_m=..]`.
#[utoipa::path(get, path = "/v1/buildings", tag = "buildings",
    params(("q" = Option<String>, Query, description = "Part of the name, any case"),
           ("lat" = Option<f64>, Query, description = "Latitude, degrees"),
           ("lon" = Option<f64>, Query, description = "Longitude, degrees"),
           ("radius_m" = Option<f64>, Query, description = "Search radius, m (default 1000, at most 50000)")),
    responses((status = 200, description = "Buildings (nearest first for GPS, with distance_m)", body = [BuildingRecord]), (status = 400, description = "Bad input (the field is named)", body = ErrorBody)))]
async fn search(
    State(state): State<AppState>,
    caller: Caller,
    Query(params): Query<HashMap<String, String>>,
) -> Result<Json<Vec<BuildingRecord>>, ApiError> {
    for key in params.keys() {
        if !matches!(key.as_str(), "q" | "lat" | "lon" | "radius_m") {
            return Err(ApiError::bad_field(
                key,
                "unknown parameter (use q, or lat, lon and radius_m)",
            ));
        }
    }
    let found = match (params.get("lat"), params.get("lon")) {
        (Some(lat), Some(lon)) => {
            if params.contains_key("q") {
                return Err(ApiError::bad_field(
                    "q",
                    "search by name or by position, not both",
                ));
            }
            let at = GeoPoint {
                lat: parse_number("lat", lat)?,
                lon: parse_number("lon", lon)?,
            };
            if !(-90.0..=90.0).contains(&at.lat) {
                return Err(ApiError::bad_field(
                    "lat",
                    format!("{} is outside -90..=90", at.lat),
                ));
            }
            if !(-180.0..=180.0).contains(&at.lon) {
                return Err(ApiError::bad_field(
                    "lon",
                    format!("{} is outside -180..=180", at.lon),
                ));
            }
            let radius = match params.get("radius_m") {
                Some(r) => parse_number("radius_m", r)?,
                None => DEFAULT_RADIUS_M,
            };
            if !(radius > 0.0 && radius <= MAX_RADIUS_M) {
                return Err(ApiError::bad_field(
                    "radius_m",
                    format!("{radius} must be above 0 and at most {MAX_RADIUS_M} m"),
                ));
            }
            state.store.search_near(at, radius).await?
        }
        (Some(_), None) => return Err(ApiError::bad_field("lon", "missing (lat needs lon)")),
        (None, Some(_)) => return Err(ApiError::bad_field("lat", "missing (lon needs lat)")),
        (None, None) => {
            if params.contains_key("radius_m") {
                return Err(ApiError::bad_field("radius_m", "needs lat and lon"));
            }
            let q = params.get("q").map_or("", String::as_str);
            if q.len() > 200 {
                return Err(ApiError::bad_field("q", "longer than 200 bytes"));
            }
            state.store.search_by_name(q).await?
        }
    };
    Ok(Json(
        found
            .into_iter()
            .filter(|b| b.public || caller.may_read_private(&b.name))
            .collect(),
    ))
}

/// A building the caller may read: its id and name.
pub(super) struct Readable {
    /// The id.
    pub id: i64,
    /// The name (what manager tokens name).
    pub name: String,
}

/// The building `id` if the caller may read it (a private building is a
/// 404 to those who may not, so its existence does not leak). One indexed
/// read: handlers that need more read it themselves.
pub(super) async fn readable(
    state: &AppState,
    caller: &Caller,
    id: &str,
) -> Result<Readable, ApiError> {
    let id = parse_id("id", id)?;
    let (name, public) = state.store.building_access(id).await?;
    if public || caller.may_read_private(&name) {
        Ok(Readable { id, name })
    } else {
        Err(ApiError::new(
            StatusCode::NOT_FOUND,
            format!("no building has id {id}"),
        ))
    }
}

/// `GET /v1/buildings/{id}`.
#[utoipa::path(get, path = "/v1/buildings/{id}", tag = "buildings", params(("id" = i64, Path, description = "Building id")),
    responses((status = 200, description = "The building", body = BuildingRecord), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody)))]
async fn read(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
) -> Result<Json<BuildingRecord>, ApiError> {
    let b = readable(&state, &caller, &id).await?;
    Ok(Json(state.store.building(b.id).await?))
}

/// `PATCH /v1/buildings/{id}`: a manager of the building (and of its new
/// name, when renamed) or an admin.
#[utoipa::path(patch, path = "/v1/buildings/{id}", tag = "buildings", security(("bearer" = [])), params(("id" = i64, Path, description = "Building id")),
    request_body = BuildingPatch,
    responses((status = 200, description = "Changed", body = BuildingRecord), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 401, description = "No or an invalid token", body = ErrorBody), (status = 403, description = "The token may not do this", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody),
              (status = 409, description = "The new name is taken", body = ErrorBody), (status = 422, description = "Breaks the format (every problem listed)", body = ErrorBody)))]
async fn patch(
    State(state): State<AppState>,
    caller: Signed,
    Path(id): Path<String>,
    JsonBody(change): JsonBody<BuildingPatch>,
) -> Result<Json<BuildingRecord>, ApiError> {
    let b = readable(&state, &caller, &id).await?;
    caller.must_manage(&b.name)?;
    if let Some(name) = &change.name {
        caller.must_manage(name)?;
    }
    Ok(Json(state.store.patch_building(b.id, &change).await?))
}

/// `DELETE /v1/buildings/{id}`: admins only; 204.
#[utoipa::path(delete, path = "/v1/buildings/{id}", tag = "buildings", security(("bearer" = [])), params(("id" = i64, Path, description = "Building id")),
    responses((status = 204, description = "Deleted with its levels, POIs and maps"), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 401, description = "No or an invalid token", body = ErrorBody), (status = 403, description = "The token may not do this", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody)))]
async fn delete(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
) -> Result<StatusCode, ApiError> {
    caller.must_be_admin()?;
    let id = parse_id("id", &id)?;
    state.store.delete_building(id).await?;
    tracing::info!(id, "building deleted");
    Ok(StatusCode::NO_CONTENT)
}
