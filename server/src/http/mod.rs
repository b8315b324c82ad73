//! The HTTP API, versioned under `/v1`: one router per resource
//! ([`buildings`], [`pois`]), the error type ([`error`]), request readers
//! ([`extract`]), the caller's identity ([`auth`]), shared maps ([`maps`])
//! and `/metrics` ([`metrics`]).
//!
//! Every request gets an `x-request-id` (kept if the client sent one) that
//! the logs carry; bodies are limited to [`MAX_BODY_BYTES`].

pub mod auth;
pub mod buildings;
pub mod error;
pub mod extract;
pub mod maps;
pub mod metrics;
pub mod openapi;
pub mod pois;

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use wayfinder_api::catalog::ErrorBody;

use axum::Router;
use axum::extract::{DefaultBodyLimit, State};
use axum::http::{HeaderName, HeaderValue, Request, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use tower_http::LatencyUnit;
use tower_http::request_id::{
    MakeRequestId, PropagateRequestIdLayer, RequestId, SetRequestIdLayer,
};
use tower_http::trace::{DefaultOnResponse, TraceLayer};

use tokio::sync::broadcast;

use crate::store::Store;
use crate::sync::Change;
use error::ApiError;

/// The largest request body, bytes: a large building file with every wall
/// and POI fits in a few hundred kilobytes.
pub const MAX_BODY_BYTES: usize = 4 << 20;

/// What every handler can reach.
#[derive(Debug, Clone)]
pub struct AppState {
    /// The store.
    pub store: Store,
    /// The bootstrap admin token (`WAYFINDER_ADMIN_TOKEN`), if set.
    pub admin_token: Option<Arc<str>>,
    /// Counters and histograms for `/metrics`.
    pub metrics: Arc<metrics::Metrics>,
    /// What changed, for the Zenoh face to publish (nobody listens when
    /// Zenoh is off).
    pub changes: broadcast::Sender<Change>,
}

impl AppState {
    /// State over a store, with fresh metrics and change channel.
    pub fn new(store: Store, admin_token: Option<&str>) -> AppState {
        AppState {
            store,
            admin_token: admin_token.map(Arc::from),
            metrics: metrics::Metrics::new(),
            changes: broadcast::channel(CHANGE_QUEUE).0,
        }
    }
}

/// Changes queued for Zenoh publication before the oldest are dropped
/// (subscribers then catch up with `since=`).
pub const CHANGE_QUEUE: usize = 1024;

/// The router, with its layers.
pub fn app(state: AppState) -> Router {
    let request_id = HeaderName::from_static("x-request-id");
    Router::new()
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics::render))
        .route("/openapi.json", get(openapi::document))
        .merge(buildings::router())
        .merge(pois::router())
        .merge(maps::router())
        .fallback(|| async { ApiError::new(StatusCode::NOT_FOUND, "no such route") })
        .route_layer(axum::middleware::from_fn_with_state(state.clone(), metrics::track))
        .with_state(state)
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
        .layer(
            TraceLayer::new_for_http()
                .on_response(DefaultOnResponse::new().level(tracing::Level::INFO).latency_unit(LatencyUnit::Micros))
                .make_span_with(|req: &Request<_>| {
                let id = req
                    .headers()
                    .get("x-request-id")
                    .and_then(|v| v.to_str().ok())
                    .unwrap_or("-");
                tracing::info_span!("request", id = %id, method = %req.method(), path = %req.uri().path())
            }),
        )
        .layer(PropagateRequestIdLayer::new(request_id.clone()))
        .layer(SetRequestIdLayer::new(request_id, CountingRequestId::default()))
}

/// `GET /healthz`: 200 when the database answers, 503 when not.
#[utoipa::path(get, path = "/healthz", tag = "operations",
    responses((status = 200, description = "The database answers", body = String), (status = 503, description = "The database does not answer", body = ErrorBody)))]
async fn healthz(State(state): State<AppState>) -> Response {
    match state.store.ping().await {
        Ok(()) => "ok".into_response(),
        Err(e) => {
            tracing::error!(error = %e, "health check: database unreachable");
            ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "the database does not answer",
            )
            .into_response()
        }
    }
}

/// Request ids: the process start time and a counter (unique per process
/// and across restarts; no randomness needed).
#[derive(Debug, Clone)]
struct CountingRequestId {
    prefix: u64,
    next: Arc<AtomicU64>,
}

impl Default for CountingRequestId {
    fn default() -> Self {
        let prefix = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        CountingRequestId {
            prefix,
            next: Arc::new(AtomicU64::new(1)),
        }
    }
}

impl MakeRequestId for CountingRequestId {
    fn make_request_id<B>(&mut self, _: &Request<B>) -> Option<RequestId> {
        let n = self.next.fetch_add(1, Ordering::Relaxed);
        HeaderValue::from_str(&format!("{:x}-{n}", self.prefix))
            .ok()
            .map(RequestId::new)
    }
}
