//! The Wayfinder building server (skeleton: issue 5 builds the service).
//!
//! Today it serves `GET /healthz` and `POST /v1/buildings/validate`, which
//! checks a building file against `wayfinder-building/1` and answers the
//! problems found, so facility managers can check files before the store
//! exists. [`app`] builds the router; [`run`] serves it until `shutdown`.

use std::future::Future;
use std::net::SocketAddr;

use axum::Json;
use axum::Router;
use axum::http::StatusCode;
use axum::routing::{get, post};
use serde_json::{Value, json};
use wayfinder_api::Building;

/// The HTTP router.
pub fn app() -> Router {
    Router::new()
        .route("/healthz", get(|| async { "ok" }))
        .route("/v1/buildings/validate", post(validate))
}

/// Checks a building document; 200 with its summary, or 422 with every
/// problem by field.
async fn validate(body: String) -> (StatusCode, Json<Value>) {
    match Building::from_json(&body) {
        Ok(b) => (
            StatusCode::OK,
            Json(json!({ "name": b.name, "levels": b.levels.len(), "pois": b.pois.len() })),
        ),
        Err(e) => (
            StatusCode::UNPROCESSABLE_ENTITY,
            Json(json!({
                "error": e.first().to_string(),
                "problems": e.problems.iter().map(|p| json!({ "field": p.field, "message": p.message })).collect::<Vec<_>>(),
            })),
        ),
    }
}

/// Serves [`app`] on `addr` until `shutdown` completes.
pub async fn run(
    addr: SocketAddr,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    let listener = tokio::net::TcpListener::bind(addr).await?;
    tracing::info!("listening on http://{}", listener.local_addr()?);
    axum::serve(listener, app())
        .with_graceful_shutdown(shutdown)
        .await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::body::Body;
    use axum::http::Request;
    use tower::ServiceExt;

    #[tokio::test]
    async fn validate_names_the_bad_field() {
        let body = wayfinder_api::samples::OFFICE.replace("\"Room 101C\"", "\"Printer room\"");
        let res = app()
            .oneshot(
                Request::post("/v1/buildings/validate")
                    .body(Body::from(body))
                    .expect("request"),
            )
            .await
            .expect("response");
        assert_eq!(res.status(), StatusCode::UNPROCESSABLE_ENTITY);
        let bytes = axum::body::to_bytes(res.into_body(), 1 << 20)
            .await
            .expect("body");
        let v: Value = serde_json::from_slice(&bytes).expect("json");
        assert!(
            v["error"]
                .as_str()
                .expect("error")
                .contains("duplicate POI name"),
            "{v}"
        );
    }
}
