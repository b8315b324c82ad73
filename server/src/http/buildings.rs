//! `/v1/buildings`: validate and import building files, search by name or
//! GPS, read, change and delete buildings.

use std::collections::HashMap;

use axum::extract::{Path, Query, Request, State};
use axum::http::StatusCode;
use axum::response::IntoResponse;
use axum::routing::{get, post};
use axum::{Json, Router};
use serde_json::json;
use wayfinder_api::Building;
use wayfinder_api::building::GeoPoint;
use wayfinder_api::catalog::{BuildingPatch, BuildingRecord};

use super::AppState;
use super::auth::{Caller, Signed};
use super::error::ApiError;
use super::extract::{JsonBody, body_bytes, parse_id, parse_json, parse_number};
use crate::store::buildings::MAX_RADIUS_M;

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

/// `POST /v1/buildings/import`: stores the building (replacing one of the
/// same name); 201 with the stored building.
async fn import(
    State(state): State<AppState>,
    caller: Signed,
    req: Request,
) -> Result<impl IntoResponse, ApiError> {
    let bytes = body_bytes(req, &state).await?;
    let b = building_of(&bytes)?;
    caller.must_manage(&b.name)?;
    let imported = state.store.import(&b, &[]).await?;
    tracing::info!(
        id = imported.building.id,
        name = %imported.building.name,
        pois = imported.building.poi_count,
        replaced = imported.replaced,
        "building imported"
    );
    Ok((StatusCode::CREATED, Json(imported.building)))
}

/// `GET /v1/buildings?q=TEXT` or `?lat=..&lon=..[&radius_m=..]`.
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

/// The building `id` if the caller may read it (a private building is a
/// 404 to those who may not, so its existence does not leak).
pub(super) async fn readable(
    state: &AppState,
    caller: &Caller,
    id: &str,
) -> Result<BuildingRecord, ApiError> {
    let id = parse_id("id", id)?;
    let b = state.store.building(id).await?;
    if b.public || caller.may_read_private(&b.name) {
        Ok(b)
    } else {
        Err(ApiError::new(
            StatusCode::NOT_FOUND,
            format!("no building has id {id}"),
        ))
    }
}

/// `GET /v1/buildings/{id}`.
async fn read(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
) -> Result<Json<BuildingRecord>, ApiError> {
    Ok(Json(readable(&state, &caller, &id).await?))
}

/// `PATCH /v1/buildings/{id}`: a manager of the building (and of its new
/// name, when renamed) or an admin.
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
