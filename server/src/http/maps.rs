//! `/v1/buildings/{id}/levels/{level}/map...`: wearables upload what they
//! mapped and download the shared map; people export it as a picture or
//! in the ROS `map_server` convention (`map.pgm` + `map.yaml`).
//!
//! Export values (as ROS `map_saver` writes them): occupied 0 (P > 0.65),
//! free 254 (P < 0.196), unknown 205; the image's top row is the level's
//! largest y, and `origin` is the level's (0, 0).

use std::collections::HashMap;
use wayfinder_api::catalog::ErrorBody;

use axum::Json;
use axum::Router;
use axum::extract::{Path, Query, Request, State};
use axum::http::header::CONTENT_TYPE;
use axum::http::{HeaderName, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde_json::json;
use wayfinder_api::FusionRule;
use wayfinder_api::log_odds::probability;
use wayfinder_api::map_tiles::{CELL_M, MapUpdate, TILES_MEDIA_TYPE};

use super::AppState;
use super::auth::{Caller, Signed};
use super::buildings::readable;
use super::error::ApiError;
use super::extract::body_bytes;
use crate::store::maps::LevelGrid;
use crate::store::tokens::Role;
use crate::sync::Change;

/// ROS map_server thresholds (`map.yaml`).
pub const OCCUPIED_THRESH: f64 = 0.65;
/// ROS map_server thresholds (`map.yaml`).
pub const FREE_THRESH: f64 = 0.196;

/// The routes.
pub fn router() -> Router<AppState> {
    let base = "/v1/buildings/{id}/levels/{level}";
    Router::new()
        .route(&format!("{base}/map/updates"), post(upload))
        .route(&format!("{base}/map/tiles"), get(tiles))
        .route(&format!("{base}/map.png"), get(png))
        .route(&format!("{base}/map.pgm"), get(pgm))
        .route(&format!("{base}/map.yaml"), get(yaml))
}

fn parse_level(text: &str) -> Result<i32, ApiError> {
    text.parse()
        .map_err(|_| ApiError::bad_field("level", format!("must be an integer, got \"{text}\"")))
}

/// `POST .../map/updates`: a device's (or the building's manager's)
/// upload in the `api::map_tiles` update format; 200 with the new version
/// and the tiles that changed.
#[utoipa::path(post, path = "/v1/buildings/{id}/levels/{level}/map/updates", tag = "maps", security(("bearer" = [])), params(("id" = i64, Path, description = "Building id"), ("level" = i32, Path, description = "Level number")),
    request_body(content = Vec<u8>, content_type = "application/vnd.wayfinder.map-update", description = "api::map_tiles map update"),
    responses((status = 200, description = "Fused: {version, changed: [[tx, ty]]}"), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 401, description = "No or an invalid token", body = ErrorBody), (status = 403, description = "The token may not do this", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody), (status = 422, description = "Breaks the format (every problem listed)", body = ErrorBody)))]
async fn upload(
    State(state): State<AppState>,
    caller: Signed,
    Path((id, level)): Path<(String, String)>,
    req: Request,
) -> Result<Json<serde_json::Value>, ApiError> {
    let b = readable(&state, &caller, &id).await?;
    let level = parse_level(&level)?;
    let p = caller.required()?;
    if !(p.role == Role::Device || p.may_manage(&b.name)) {
        return Err(ApiError::forbidden(format!(
            "a {} token may not upload maps of \"{}\"",
            p.role.as_str(),
            b.name
        )));
    }
    let body = body_bytes(req, &state).await?;
    let update = MapUpdate::decode(&body)
        .map_err(|e| ApiError::bad_request(format!("the map update is not valid: {e}")))?;
    let merged = state
        .store
        .merge_map_update(
            b.id,
            level,
            Some(&format!("token-{}", p.token_id)),
            &update,
            &FusionRule::default(),
        )
        .await?;
    if !merged.duplicate {
        state.metrics.map_merges.inc();
    }
    if !merged.changed.is_empty() {
        let _ = state.changes.send(Change::Tiles {
            building_id: b.id,
            level,
            tiles: merged.changed.clone(),
            version: merged.version,
        });
    }
    Ok(Json(json!({
        "version": merged.version,
        "duplicate": merged.duplicate,
        "changed": merged.changed.iter().map(|t| [t.tx, t.ty]).collect::<Vec<_>>(),
    })))
}

/// `GET .../map/tiles?since=VERSION`: the tiles changed after `since` (all
/// without it) in the `api::map_tiles` tile-set format; the level's
/// version also in `x-map-version`.
#[utoipa::path(get, path = "/v1/buildings/{id}/levels/{level}/map/tiles", tag = "maps",
    params(("id" = i64, Path, description = "Building id"), ("level" = i32, Path, description = "Level number"), ("since" = Option<i64>, Query, description = "Only tiles changed after this version")),
    responses((status = 200, description = "api::map_tiles tile set; x-map-version header", content_type = "application/vnd.wayfinder.tiles", body = Vec<u8>), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody)))]
async fn tiles(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, level)): Path<(String, String)>,
    Query(params): Query<HashMap<String, String>>,
) -> Result<Response, ApiError> {
    let mut since = 0i64;
    for (k, v) in &params {
        match k.as_str() {
            "since" => {
                since = v.parse().ok().filter(|s: &i64| *s >= 0).ok_or_else(|| {
                    ApiError::bad_field(
                        "since",
                        format!("must be a version (an integer >= 0), got \"{v}\""),
                    )
                })?;
            }
            other => return Err(ApiError::bad_field(other, "unknown parameter (use since)")),
        }
    }
    let b = readable(&state, &caller, &id).await?;
    let level = parse_level(&level)?;
    let set = state.store.tiles_since(b.id, level, since).await?;
    Ok((
        [
            (CONTENT_TYPE, TILES_MEDIA_TYPE.to_string()),
            (
                HeaderName::from_static("x-map-version"),
                set.level_version.to_string(),
            ),
        ],
        set.encode(),
    )
        .into_response())
}

async fn grid(
    state: &AppState,
    caller: &Caller,
    id: &str,
    level: &str,
) -> Result<LevelGrid, ApiError> {
    let b = readable(state, caller, id).await?;
    let level = parse_level(level)?;
    Ok(state.store.level_grid(b.id, level).await?)
}

/// The export image: one byte per cell, top row = largest y.
pub fn export_pixels(grid: &LevelGrid) -> Vec<u8> {
    let mut px = Vec::with_capacity(grid.width * grid.height);
    for j in (0..grid.height).rev() {
        for &c in &grid.cells[j * grid.width..(j + 1) * grid.width] {
            let p = probability(c);
            px.push(if p > OCCUPIED_THRESH {
                0
            } else if p < FREE_THRESH {
                254
            } else {
                205
            });
        }
    }
    px
}

/// `GET .../map.png`.
#[utoipa::path(get, path = "/v1/buildings/{id}/levels/{level}/map.png", tag = "maps", params(("id" = i64, Path, description = "Building id"), ("level" = i32, Path, description = "Level number")),
    responses((status = 200, description = "Occupied 0, free 254, unknown 205", content_type = "image/png", body = Vec<u8>), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody)))]
async fn png(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, level)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    let g = grid(&state, &caller, &id, &level).await?;
    let px = export_pixels(&g);
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, g.width as u32, g.height as u32);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(internal)?;
        w.write_image_data(&px).map_err(internal)?;
    }
    Ok(([(CONTENT_TYPE, "image/png")], out).into_response())
}

/// `GET .../map.pgm` (binary P5).
#[utoipa::path(get, path = "/v1/buildings/{id}/levels/{level}/map.pgm", tag = "maps", params(("id" = i64, Path, description = "Building id"), ("level" = i32, Path, description = "Level number")),
    responses((status = 200, description = "ROS map_server image", content_type = "image/x-portable-graymap", body = Vec<u8>), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody)))]
async fn pgm(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, level)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    let g = grid(&state, &caller, &id, &level).await?;
    let mut out = format!(
        "P5\n# wayfinder map version {}, {} m/cell\n{} {}\n255\n",
        g.version, CELL_M, g.width, g.height
    )
    .into_bytes();
    out.extend_from_slice(&export_pixels(&g));
    Ok(([(CONTENT_TYPE, "image/x-portable-graymap")], out).into_response())
}

/// `GET .../map.yaml`: the ROS map_server description of `map.pgm`.
#[utoipa::path(get, path = "/v1/buildings/{id}/levels/{level}/map.yaml", tag = "maps", params(("id" = i64, Path, description = "Building id"), ("level" = i32, Path, description = "Level number")),
    responses((status = 200, description = "ROS map_server description of map.pgm", content_type = "application/yaml", body = String), (status = 400, description = "Bad input (the field is named)", body = ErrorBody), (status = 404, description = "No such building (or not readable)", body = ErrorBody)))]
async fn yaml(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, level)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    let b = state
        .store
        .building(readable(&state, &caller, &id).await?.id)
        .await?;
    let level = parse_level(&level)?;
    if !b.levels.iter().any(|l| l.level == level) {
        return Err(ApiError::new(
            StatusCode::NOT_FOUND,
            format!("building {} has no level {level}", b.id),
        ));
    }
    let text = format!(
        "image: map.pgm\nmode: trinary\nresolution: {CELL_M}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: {OCCUPIED_THRESH}\nfree_thresh: {FREE_THRESH}\n"
    );
    Ok(([(CONTENT_TYPE, "application/yaml")], text).into_response())
}

fn internal(e: impl std::fmt::Display) -> ApiError {
    tracing::error!(error = %e, "map export failed");
    ApiError::new(
        StatusCode::INTERNAL_SERVER_ERROR,
        "the map could not be exported",
    )
}
