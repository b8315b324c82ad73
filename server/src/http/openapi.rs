//! `GET /openapi.json`: the HTTP API described as OpenAPI 3.1, generated
//! from the handlers' annotations and the wire types' schemas (utoipa), so
//! it cannot drift from the code.

use axum::Json;
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};
use wayfinder_api::Building;
use wayfinder_api::building::{ClutterBox, GeoPoint, Level, Poi, PoiKind, Wall};
use wayfinder_api::catalog::{
    BuildingPatch, BuildingRecord, ErrorBody, FieldProblem, ImportAnswer, LevelRecord, PoiInput,
    PoiRecord, SkippedItem,
};

/// The API document.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "Wayfinder building server",
        description = "POI databases that facility managers publish and shared traversability maps that wearables upload and download. Reads of public buildings need no token; writes need `Authorization: Bearer TOKEN`."
    ),
    paths(
        super::healthz,
        super::metrics::render,
        super::buildings::search,
        super::buildings::validate,
        super::buildings::import,
        super::buildings::read,
        super::buildings::patch,
        super::buildings::delete,
        super::pois::list,
        super::pois::read,
        super::pois::create,
        super::pois::replace,
        super::pois::delete,
        super::maps::upload,
        super::maps::tiles,
        super::maps::png,
        super::maps::pgm,
        super::maps::yaml,
    ),
    components(schemas(
        Building, GeoPoint, Level, Wall, ClutterBox, Poi, PoiKind, BuildingRecord, LevelRecord, PoiRecord, PoiInput,
        BuildingPatch, ErrorBody, FieldProblem, SkippedItem, ImportAnswer
    )),
    modifiers(&BearerAuth)
)]
pub struct ApiDoc;

/// Declares the bearer-token scheme the write paths name.
struct BearerAuth;

impl Modify for BearerAuth {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

/// `GET /openapi.json`.
pub async fn document() -> Json<utoipa::openapi::OpenApi> {
    Json(ApiDoc::openapi())
}
