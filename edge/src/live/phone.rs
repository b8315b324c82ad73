//! The smartphone's face of the wearable: a local HTTP API (axum) and the
//! accessible web page at `/` that uses it.
//!
//! - `GET /v1/buildings?q=` or `?lat=&lon=[&radius_m=]`, `PUT /v1/building`
//! - `GET /v1/buildings/{id}/pois?q=`
//! - `POST|GET|DELETE /v1/navigation`
//! - `GET /v1/events` (Server-Sent Events: `cue`, `message`, `state`)
//! - `GET /openapi.json`
//!
//! Every refusal is a 4xx (503 when no server and no cache can answer)
//! with `{"error": "..."}` in words fit to be read aloud.

use std::collections::HashMap;
use std::convert::Infallible;
use std::net::SocketAddr;

use axum::Json;
use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use serde::Serialize;
use tokio_stream::StreamExt;
use tokio_stream::wrappers::BroadcastStream;
use utoipa::{OpenApi, ToSchema};
use wayfinder_api::catalog::{BuildingRecord, ErrorBody, LevelRecord, PoiRecord};

use super::Refused;
use super::catalogue::{BuildingQuery, BuildingRef};
use super::engine::{NavigationRequest, Wearable};
use super::status::{CueName, Event, NavState, NavigationStatus, TrackingHealth, VestInfo};

/// The default radius of a GPS lookup, m.
pub const DEFAULT_RADIUS_M: f64 = 500.0;

/// The page at `/`.
pub const PAGE: &str = include_str!("phone.html");

/// `GET /v1/buildings`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct BuildingList {
    /// Matching buildings (nearest first for a GPS lookup).
    pub buildings: Vec<BuildingRecord>,
    /// True when no server answered and these come from the device's cache.
    pub offline: bool,
}

/// `GET /v1/buildings/{id}/pois`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct PoiList {
    /// Matching POIs, best match first.
    pub pois: Vec<PoiRecord>,
    /// True when they come from the device's cache.
    pub offline: bool,
}

/// `PUT /v1/building`.
#[derive(Debug, Clone, serde::Deserialize, ToSchema)]
pub struct BuildingSelection {
    /// The building's id or name.
    pub building: BuildingRef,
}

/// The API document.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "Wayfinder wearable (phone API)",
        description = "The wearable's local API for its smartphone: choose a building, find places, start and stop a navigation, hear the cues. Errors are {\"error\": \"...\"} in words fit to be read aloud."
    ),
    paths(buildings, choose, pois, start, status, stop, events),
    components(schemas(
        BuildingList,
        PoiList,
        BuildingSelection,
        BuildingRef,
        NavigationRequest,
        NavigationStatus,
        NavState,
        CueName,
        TrackingHealth,
        VestInfo,
        Event,
        ErrorBody,
        BuildingRecord,
        LevelRecord,
        PoiRecord
    ))
)]
pub struct PhoneApi;

/// A refusal as an HTTP answer.
pub struct ApiError(Refused);

impl From<Refused> for ApiError {
    fn from(r: Refused) -> ApiError {
        ApiError(r)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.0.status).unwrap_or(StatusCode::BAD_REQUEST);
        let body = ErrorBody {
            error: self.0.message,
            field: None,
            problems: Vec::new(),
        };
        (status, Json(body)).into_response()
    }
}

/// The router over `wearable`.
pub fn router(wearable: Wearable) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/v1/buildings", get(buildings))
        .route("/v1/building", axum::routing::put(choose))
        .route("/v1/buildings/{id}/pois", get(pois))
        .route("/v1/navigation", get(status).post(start).delete(stop))
        .route("/v1/events", get(events))
        .route("/openapi.json", get(openapi))
        .with_state(wearable)
}

/// Listens for the phone on `addr` (port 0 picks one).
pub async fn bind(addr: SocketAddr) -> anyhow::Result<tokio::net::TcpListener> {
    tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|e| anyhow::anyhow!("cannot listen for the phone on {addr}: {e}"))
}

/// Serves the phone API on `listener` until `shutdown`.
pub async fn serve(
    wearable: Wearable,
    listener: tokio::net::TcpListener,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    axum::serve(listener, router(wearable))
        .with_graceful_shutdown(shutdown)
        .await?;
    Ok(())
}

async fn page() -> Html<&'static str> {
    Html(PAGE)
}

async fn openapi() -> Json<utoipa::openapi::OpenApi> {
    Json(PhoneApi::openapi())
}

fn number(params: &HashMap<String, String>, key: &str) -> Result<Option<f64>, Refused> {
    params
        .get(key)
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| Refused::bad(format!("{key} must be a number, not \"{v}\".")))
        })
        .transpose()
}

/// Buildings by name (`q`, empty: all) or near a GPS position.
#[utoipa::path(get, path = "/v1/buildings", tag = "buildings",
    params(("q" = Option<String>, Query, description = "Part of the name"), ("lat" = Option<f64>, Query, description = "Latitude, degrees"),
           ("lon" = Option<f64>, Query, description = "Longitude, degrees"), ("radius_m" = Option<f64>, Query, description = "Radius, m (default 500)")),
    responses((status = 200, body = BuildingList), (status = 400, body = ErrorBody), (status = 503, description = "No server and nothing cached", body = ErrorBody)))]
async fn buildings(
    State(w): State<Wearable>,
    Query(params): Query<HashMap<String, String>>,
) -> Result<Json<BuildingList>, ApiError> {
    let query = match (number(&params, "lat")?, number(&params, "lon")?) {
        (Some(lat), Some(lon)) => {
            if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
                return Err(Refused::bad(
                    "lat must be within -90 to 90 and lon within -180 to 180.",
                )
                .into());
            }
            let radius_m = number(&params, "radius_m")?.unwrap_or(DEFAULT_RADIUS_M);
            if radius_m <= 0.0 {
                return Err(Refused::bad("radius_m must be more than 0.").into());
            }
            BuildingQuery::Near { lat, lon, radius_m }
        }
        (None, None) => BuildingQuery::Name(params.get("q").cloned().unwrap_or_default()),
        _ => return Err(Refused::bad("Give both lat and lon.").into()),
    };
    let found = w.catalogue().buildings(&query).await?;
    Ok(Json(BuildingList {
        buildings: found.value,
        offline: found.offline,
    }))
}

/// Chooses the building the user is in (navigations default to it).
#[utoipa::path(put, path = "/v1/building", tag = "buildings", request_body = BuildingSelection,
    responses((status = 200, body = BuildingRecord), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody), (status = 503, body = ErrorBody)))]
async fn choose(State(w): State<Wearable>, body: Bytes) -> Result<Json<BuildingRecord>, ApiError> {
    let choice: BuildingSelection = parse_body(&body)?;
    let found = w.catalogue().building(&choice.building).await?;
    w.choose(found.value.clone());
    Ok(Json(found.value))
}

/// A building's POIs matching `q` ("printer", "101C"), best first.
#[utoipa::path(get, path = "/v1/buildings/{id}/pois", tag = "buildings",
    params(("id" = i64, Path, description = "Building id"), ("q" = Option<String>, Query, description = "Part of a name or alias, any case")),
    responses((status = 200, body = PoiList), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody), (status = 503, body = ErrorBody)))]
async fn pois(
    State(w): State<Wearable>,
    Path(id): Path<String>,
    Query(params): Query<HashMap<String, String>>,
) -> Result<Json<PoiList>, ApiError> {
    let id: i64 = id
        .trim()
        .parse()
        .map_err(|_| Refused::bad(format!("The building id must be a number, not \"{id}\".")))?;
    let q = params.get("q").map(String::as_str).unwrap_or("");
    let found = w.catalogue().pois(id, q).await?;
    Ok(Json(PoiList {
        pois: found.value,
        offline: found.offline,
    }))
}

fn parse_body<T: serde::de::DeserializeOwned>(body: &[u8]) -> Result<T, Refused> {
    serde_json::from_slice(body)
        .map_err(|e| Refused::bad(format!("The request is not valid: {e}.")))
}

/// Starts a navigation ("to the printer room from Room 101C").
#[utoipa::path(post, path = "/v1/navigation", tag = "navigation", request_body = NavigationRequest,
    responses((status = 201, body = NavigationStatus), (status = 400, description = "No building chosen, a POI unclear, ...", body = ErrorBody),
              (status = 404, description = "No such building or POI", body = ErrorBody), (status = 409, description = "A navigation is running, or the building is not this wearable's", body = ErrorBody),
              (status = 422, body = ErrorBody), (status = 503, body = ErrorBody)))]
async fn start(
    State(w): State<Wearable>,
    body: Bytes,
) -> Result<(StatusCode, Json<NavigationStatus>), ApiError> {
    let req: NavigationRequest = parse_body(&body)?;
    let status = w.navigate(&req).await?;
    Ok((StatusCode::CREATED, Json(status)))
}

/// The navigation's state, cue, distance and time to go, tracking, vest,
/// last message.
#[utoipa::path(get, path = "/v1/navigation", tag = "navigation", responses((status = 200, body = NavigationStatus)))]
async fn status(State(w): State<Wearable>) -> Json<NavigationStatus> {
    Json(w.status())
}

/// Stops the navigation.
#[utoipa::path(delete, path = "/v1/navigation", tag = "navigation",
    responses((status = 200, body = NavigationStatus), (status = 409, description = "None running", body = ErrorBody)))]
async fn stop(State(w): State<Wearable>) -> Result<Json<NavigationStatus>, ApiError> {
    Ok(Json(w.stop()?))
}

/// Server-Sent Events: `state` (first, the state now), `cue`, `message`.
#[utoipa::path(get, path = "/v1/events", tag = "navigation",
    responses((status = 200, description = "text/event-stream of Event (event name = kind)", body = Event, content_type = "text/event-stream")))]
async fn events(
    State(w): State<Wearable>,
) -> Sse<impl tokio_stream::Stream<Item = Result<SseEvent, Infallible>>> {
    let now = Event::State {
        state: w.status().state,
    };
    let live = BroadcastStream::new(w.subscribe()).filter_map(|e| e.ok());
    let stream = tokio_stream::once(now).chain(live).map(|e| {
        Ok(SseEvent::default()
            .event(e.name())
            .data(serde_json::to_string(&e).unwrap_or_default()))
    });
    Sse::new(stream).keep_alive(KeepAlive::default())
}
