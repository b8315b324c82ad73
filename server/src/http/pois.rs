//! `/v1/buildings/{id}/pois`: search a building's POIs, add, replace and
//! delete them.

use std::collections::HashMap;
use wayfinder_api::catalog::ErrorBody;

use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::routing::get;
use axum::{Json, Router};
use wayfinder_api::building::PoiKind;
use wayfinder_api::catalog::{PoiInput, PoiRecord};

use super::AppState;
use super::auth::{Caller, Signed};
use super::buildings::readable;
use super::error::ApiError;
use super::extract::{JsonBody, parse_id};
use crate::store::pois::PoiQuery;
use crate::sync::Change;

/// The routes.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/v1/buildings/{id}/pois", get(list).post(create))
        .route(
            "/v1/buildings/{id}/pois/{poi_id}",
            get(read).put(replace).delete(delete),
        )
}

/// `GET /v1/buildings/{id}/pois?q=&kind=&level=`.
#[utoipa::path(get, path = "/v1/buildings/{id}/pois", tag = "pois",
    params(("id" = i64, Path, description = "Building id"), ("q" = Option<String>, Query, description = "Part of a name or alias, any case"),
           ("kind" = Option<PoiKind>, Query, description = "Kind"), ("level" = Option<i32>, Query, description = "Level")),
    responses((status = 200, description = "Matching POIs by name", body = [PoiRecord]), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody)))]
async fn list(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
    Query(params): Query<HashMap<String, String>>,
) -> Result<Json<Vec<PoiRecord>>, ApiError> {
    let mut query = PoiQuery::default();
    for (key, value) in &params {
        match key.as_str() {
            "q" => {
                if value.len() > 200 {
                    return Err(ApiError::bad_field("q", "longer than 200 bytes"));
                }
                query.q = Some(value.clone());
            }
            "kind" => {
                query.kind = Some(
                    PoiKind::ALL
                        .into_iter()
                        .find(|k| k.as_str() == value.trim().to_lowercase())
                        .ok_or_else(|| {
                            let kinds: Vec<&str> =
                                PoiKind::ALL.iter().map(|k| k.as_str()).collect();
                            ApiError::bad_field(
                                "kind",
                                format!("unknown kind \"{value}\" (kinds: {})", kinds.join(", ")),
                            )
                        })?,
                )
            }
            "level" => {
                query.level = Some(value.trim().parse::<i32>().map_err(|_| {
                    ApiError::bad_field("level", format!("must be an integer, got \"{value}\""))
                })?)
            }
            other => {
                return Err(ApiError::bad_field(
                    other,
                    "unknown parameter (use q, kind and level)",
                ));
            }
        }
    }
    let b = readable(&state, &caller, &id).await?;
    Ok(Json(state.store.pois(b.id, &query).await?))
}

/// `GET /v1/buildings/{id}/pois/{poi_id}`.
#[utoipa::path(get, path = "/v1/buildings/{id}/pois/{poi_id}", tag = "pois", params(("id" = i64, Path, description = "Building id"), ("poi_id" = i64, Path, description = "POI id")),
    responses((status = 200, description = "The POI", body = PoiRecord), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody)))]
async fn read(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, poi_id)): Path<(String, String)>,
) -> Result<Json<PoiRecord>, ApiError> {
    let b = readable(&state, &caller, &id).await?;
    let poi_id = parse_id("poi_id", &poi_id)?;
    Ok(Json(state.store.poi(b.id, poi_id).await?))
}

/// `POST /v1/buildings/{id}/pois`: 201 with the stored POI.
#[utoipa::path(post, path = "/v1/buildings/{id}/pois", tag = "pois", security(("bearer" = [])), params(("id" = i64, Path, description = "Building id")),
    request_body = PoiInput,
    responses((status = 201, description = "Stored", body = PoiRecord), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 401, description = "No or an invalid token", body = ErrorBody), (status = 403, description = "The token may not do this", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody),
              (status = 409, description = "The name is taken", body = ErrorBody), (status = 422, description = "Breaks the format (every problem listed)", body = ErrorBody)))]
async fn create(
    State(state): State<AppState>,
    caller: Signed,
    Path(id): Path<String>,
    JsonBody(input): JsonBody<PoiInput>,
) -> Result<(StatusCode, Json<PoiRecord>), ApiError> {
    let b = readable(&state, &caller, &id).await?;
    caller.must_manage(&b.name)?;
    let poi = state.store.create_poi(b.id, &input).await?;
    let _ = state.changes.send(Change::Pois { building_id: b.id });
    Ok((StatusCode::CREATED, Json(poi)))
}

/// `PUT /v1/buildings/{id}/pois/{poi_id}`: replaces every field.
#[utoipa::path(put, path = "/v1/buildings/{id}/pois/{poi_id}", tag = "pois", security(("bearer" = [])), params(("id" = i64, Path, description = "Building id"), ("poi_id" = i64, Path, description = "POI id")),
    request_body = PoiInput,
    responses((status = 200, description = "Replaced", body = PoiRecord), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 401, description = "No or an invalid token", body = ErrorBody), (status = 403, description = "The token may not do this", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody),
              (status = 409, description = "The name is taken", body = ErrorBody), (status = 422, description = "Breaks the format (every problem listed)", body = ErrorBody)))]
async fn replace(
    State(state): State<AppState>,
    caller: Signed,
    Path((id, poi_id)): Path<(String, String)>,
    JsonBody(input): JsonBody<PoiInput>,
) -> Result<Json<PoiRecord>, ApiError> {
    let b = readable(&state, &caller, &id).await?;
    caller.must_manage(&b.name)?;
    let poi_id = parse_id("poi_id", &poi_id)?;
    let poi = state.store.replace_poi(b.id, poi_id, &input).await?;
    let _ = state.changes.send(Change::Pois { building_id: b.id });
    Ok(Json(poi))
}

/// `DELETE /v1/buildings/{id}/pois/{poi_id}`: 204.
#[utoipa::path(delete, path = "/v1/buildings/{id}/pois/{poi_id}", tag = "pois", security(("bearer" = [])), params(("id" = i64, Path, description = "Building id"), ("poi_id" = i64, Path, description = "POI id")),
    responses((status = 204, description = "Deleted"), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 401, description = "No or an invalid token", body = ErrorBody), (status = 403, description = "The token may not do this", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody)))]
async fn delete(
    State(state): State<AppState>,
    caller: Signed,
    Path((id, poi_id)): Path<(String, String)>,
) -> Result<StatusCode, ApiError> {
    let b = readable(&state, &caller, &id).await?;
    caller.must_manage(&b.name)?;
    let poi_id = parse_id("poi_id", &poi_id)?;
    state.store.delete_poi(b.id, poi_id).await?;
    let _ = state.changes.send(Change::Pois { building_id: b.id });
    Ok(StatusCode::NO_CONTENT)
}
