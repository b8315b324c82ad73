//! The server's HTTP API, driven through the real router (`oneshot`) on
//! SQLite and PostgreSQL, one test on a real socket, and the `token`
//! command of the real binary; its Zenoh face in [`sync`].

mod sync;

use axum::Router;
use axum::body::Body;
use axum::http::{Method, Request, StatusCode};
use serde_json::{Value, json};
use tower::ServiceExt;
use wayfinder_server::store::test_stores;
use wayfinder_server::store::tokens::Role;
use wayfinder_server::{AppState, Store, app};

const ADMIN: &str = "bootstrap-admin-secret";

struct Api {
    router: Router,
    store: Store,
    db: &'static str,
}

impl Api {
    fn new(store: Store) -> Api {
        let db = test_stores::label(&store);
        let router = app(AppState::new(store.clone(), Some(ADMIN)));
        Api { router, store, db }
    }

    async fn call(
        &self,
        method: Method,
        uri: &str,
        token: Option<&str>,
        body: Option<Vec<u8>>,
    ) -> (StatusCode, Value) {
        let mut req = Request::builder().method(method).uri(uri);
        if let Some(t) = token {
            req = req.header("authorization", format!("Bearer {t}"));
        }
        let req = req
            .header("content-type", "application/json")
            .body(body.map_or_else(Body::empty, Body::from))
            .expect("request");
        let res = self.router.clone().oneshot(req).await.expect("response");
        let status = res.status();
        assert!(
            res.headers().contains_key("x-request-id"),
            "every answer carries a request id"
        );
        let bytes = axum::body::to_bytes(res.into_body(), 16 << 20)
            .await
            .expect("body");
        let value = if bytes.is_empty() {
            Value::Null
        } else {
            serde_json::from_slice(&bytes)
                .unwrap_or_else(|_| Value::String(String::from_utf8_lossy(&bytes).into()))
        };
        (status, value)
    }

    async fn get(&self, uri: &str) -> (StatusCode, Value) {
        self.call(Method::GET, uri, None, None).await
    }

    async fn send(
        &self,
        method: Method,
        uri: &str,
        token: &str,
        body: &Value,
    ) -> (StatusCode, Value) {
        self.call(
            method,
            uri,
            Some(token),
            Some(body.to_string().into_bytes()),
        )
        .await
    }

    async fn import(&self, token: &str, text: &str) -> (StatusCode, Value) {
        self.call(
            Method::POST,
            "/v1/buildings/import",
            Some(token),
            Some(text.as_bytes().to_vec()),
        )
        .await
    }

    async fn token(&self, role: Role, buildings: &[&str]) -> String {
        let names: Vec<String> = buildings.iter().map(|s| s.to_string()).collect();
        self.store
            .create_token(role, &names, None)
            .await
            .expect("token")
            .0
    }
}

async fn apis(test: &str) -> Vec<Api> {
    test_stores::all(test)
        .await
        .into_iter()
        .map(Api::new)
        .collect()
}

fn office() -> &'static str {
    wayfinder_api::samples::OFFICE
}

#[tokio::test(flavor = "multi_thread")]
async fn a_manager_imports_and_everyone_finds_the_building_by_name_and_gps() {
    for api in apis("http_import_find").await {
        let db = api.db;
        let name = serde_json::from_str::<Value>(office()).expect("json")["name"]
            .as_str()
            .expect("name")
            .to_string();
        // Made before the building exists, naming it in another case.
        let manager = api.token(Role::Manager, &[&name.to_uppercase()]).await;

        let (status, body) = api.import(&manager, office()).await;
        assert_eq!(status, StatusCode::CREATED, "{db}: {body}");
        let id = body["id"].as_i64().expect("id");
        assert_eq!(body["name"], name.as_str());
        assert!(body["poi_count"].as_i64().expect("count") > 5);
        let origin = body["origin"].clone();

        let needle = name[..4].to_lowercase();
        let (status, found) = api.get(&format!("/v1/buildings?q={needle}")).await;
        assert_eq!(status, StatusCode::OK, "{db}");
        assert_eq!(found[0]["id"], id, "{db}: {found}");

        let (lat, lon) = (
            origin["lat"].as_f64().expect("lat"),
            origin["lon"].as_f64().expect("lon"),
        );
        let (status, near) = api
            .get(&format!(
                "/v1/buildings?lat={}&lon={lon}&radius_m=200",
                lat + 0.001
            ))
            .await;
        assert_eq!(status, StatusCode::OK, "{db}: {near}");
        assert_eq!(near[0]["id"], id);
        let d = near[0]["distance_m"].as_f64().expect("distance");
        assert!((d - 111.2).abs() < 1.0, "{db}: {d}");
        let (_, none) = api
            .get(&format!(
                "/v1/buildings?lat={}&lon={lon}&radius_m=100",
                lat + 0.001
            ))
            .await;
        assert_eq!(none, json!([]), "{db}");

        let (status, one) = api.get(&format!("/v1/buildings/{id}")).await;
        assert_eq!(status, StatusCode::OK);
        assert_eq!(one["levels"][0]["level"], 0);
        assert!(
            one["levels"][0]["walls"]
                .as_array()
                .is_some_and(|w| !w.is_empty()),
            "{db}: the plan's walls"
        );
        assert!(
            near[0]["levels"][0].get("walls").is_none(),
            "{db}: search answers stay small"
        );
        assert!(one.get("clutter").is_none() && one["levels"][0].get("clutter").is_none());

        // Re-import with one POI fewer: replaced, same id.
        let mut doc: Value = serde_json::from_str(office()).expect("json");
        doc["pois"].as_array_mut().expect("pois").pop();
        let (status, again) = api.import(&manager, &doc.to_string()).await;
        assert_eq!(status, StatusCode::CREATED, "{db}: {again}");
        assert_eq!(again["id"], id);
        assert_eq!(
            again["poi_count"].as_i64(),
            body["poi_count"].as_i64().map(|n| n - 1)
        );
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn tokens_decide_who_may_write() {
    for api in apis("http_tokens").await {
        let db = api.db;
        let other = api.token(Role::Manager, &["Somewhere else"]).await;
        let device = api.token(Role::Device, &[]).await;
        let (s, e) = api
            .call(
                Method::POST,
                "/v1/buildings/import",
                None,
                Some(office().into()),
            )
            .await;
        assert_eq!(s, StatusCode::UNAUTHORIZED, "{db}: {e}");
        assert!(e["error"].as_str().expect("message").contains("token"));
        let (s, _) = api.import("wf_wrong", office()).await;
        assert_eq!(s, StatusCode::UNAUTHORIZED, "{db}");
        let (s, _) = api
            .call(Method::GET, "/v1/buildings?q=x", Some("wf_wrong"), None)
            .await;
        assert_eq!(
            s,
            StatusCode::UNAUTHORIZED,
            "{db}: a wrong token is never ignored"
        );
        let (s, e) = api.import(&other, office()).await;
        assert_eq!(s, StatusCode::FORBIDDEN, "{db}: {e}");
        let (s, _) = api.import(&device, office()).await;
        assert_eq!(s, StatusCode::FORBIDDEN, "{db}");
        let (s, b) = api.import(ADMIN, office()).await;
        assert_eq!(s, StatusCode::CREATED, "{db}: {b}");
        let id = b["id"].as_i64().expect("id");

        // POI writes: the same rules; reads need nothing.
        let poi = json!({"name": "Printer 9", "kind": "printer", "level": 0, "at": [10.0, 8.0]});
        let uri = format!("/v1/buildings/{id}/pois");
        let (s, _) = api.send(Method::POST, &uri, &device, &poi).await;
        assert_eq!(s, StatusCode::FORBIDDEN, "{db}");
        let (s, _) = api.send(Method::POST, &uri, &other, &poi).await;
        assert_eq!(s, StatusCode::FORBIDDEN, "{db}");
        let (s, _) = api
            .call(Method::POST, &uri, None, Some(b"{ not json".to_vec()))
            .await;
        assert_eq!(
            s,
            StatusCode::UNAUTHORIZED,
            "{db}: the token is checked before the body"
        );
        let (s, made) = api.send(Method::POST, &uri, ADMIN, &poi).await;
        assert_eq!(s, StatusCode::CREATED, "{db}: {made}");

        // Deleting a building is for admins; a private building is hidden.
        let manager = api
            .token(Role::Manager, &[b["name"].as_str().expect("name")])
            .await;
        let (s, _) = api
            .call(
                Method::DELETE,
                &format!("/v1/buildings/{id}"),
                Some(&manager),
                None,
            )
            .await;
        assert_eq!(s, StatusCode::FORBIDDEN, "{db}");
        let (s, p) = api
            .send(
                Method::PATCH,
                &format!("/v1/buildings/{id}"),
                &manager,
                &json!({"public": false}),
            )
            .await;
        assert_eq!(s, StatusCode::OK, "{db}: {p}");
        let (s, _) = api.get(&format!("/v1/buildings/{id}")).await;
        assert_eq!(s, StatusCode::NOT_FOUND, "{db}: private to anonymous");
        let (_, found) = api.get("/v1/buildings?q=").await;
        assert_eq!(found, json!([]), "{db}");
        let (s, _) = api
            .call(
                Method::GET,
                &format!("/v1/buildings/{id}"),
                Some(&device),
                None,
            )
            .await;
        assert_eq!(s, StatusCode::OK, "{db}: devices read private buildings");
        let (s, _) = api
            .call(
                Method::DELETE,
                &format!("/v1/buildings/{id}"),
                Some(ADMIN),
                None,
            )
            .await;
        assert_eq!(s, StatusCode::NO_CONTENT, "{db}");
        let (s, _) = api
            .call(
                Method::GET,
                &format!("/v1/buildings/{id}"),
                Some(ADMIN),
                None,
            )
            .await;
        assert_eq!(s, StatusCode::NOT_FOUND, "{db}");
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn bad_input_is_a_4xx_naming_the_field_and_changes_nothing() {
    for api in apis("http_bad_input").await {
        let db = api.db;
        let (_, b) = api.import(ADMIN, office()).await;
        let id = b["id"].as_i64().expect("id");
        let uri = format!("/v1/buildings/{id}/pois");
        let (_, before) = api.get(&uri).await;
        let (_, building_before) = api.get(&format!("/v1/buildings/{id}")).await;

        let cases: Vec<(&str, Vec<u8>, StatusCode, Option<&str>)> =
            vec![
            ("malformed JSON", b"{\"name\": ".to_vec(), StatusCode::BAD_REQUEST, None),
            (
                "wrong type",
                br#"{"name": "X", "kind": "printer", "level": 0, "at": "here"}"#.to_vec(),
                StatusCode::UNPROCESSABLE_ENTITY,
                Some("at"),
            ),
            (
                "unknown field",
                br#"{"name": "X", "kind": "printer", "level": 0, "at": [1, 1], "colour": "red"}"#
                    .to_vec(),
                StatusCode::UNPROCESSABLE_ENTITY,
                None,
            ),
            (
                "unknown kind",
                br#"{"name": "X", "kind": "castle", "level": 0, "at": [1, 1]}"#.to_vec(),
                StatusCode::UNPROCESSABLE_ENTITY,
                Some("kind"),
            ),
            (
                "outside the level",
                br#"{"name": "X", "kind": "printer", "level": 0, "at": [1000, 1]}"#.to_vec(),
                StatusCode::UNPROCESSABLE_ENTITY,
                Some("at"),
            ),
            (
                "no such level",
                br#"{"name": "X", "kind": "printer", "level": 4, "at": [1, 1]}"#.to_vec(),
                StatusCode::UNPROCESSABLE_ENTITY,
                Some("level"),
            ),
            (
                "infinite coordinate",
                br#"{"name": "X", "kind": "printer", "level": 0, "at": [1e999, 1]}"#.to_vec(),
                StatusCode::BAD_REQUEST,
                None,
            ),
            (
                "empty name",
                br#"{"name": " ", "kind": "printer", "level": 0, "at": [1, 1]}"#.to_vec(),
                StatusCode::UNPROCESSABLE_ENTITY,
                Some("name"),
            ),
            (
                "oversized body",
                vec![b' '; wayfinder_server::http::MAX_BODY_BYTES + 1],
                StatusCode::PAYLOAD_TOO_LARGE,
                None,
            ),
        ];
        for (what, body, status, field) in cases {
            let (s, e) = api.call(Method::POST, &uri, Some(ADMIN), Some(body)).await;
            assert_eq!(s, status, "{db}, {what}: {e}");
            assert!(
                e["error"].as_str().is_some_and(|m| !m.is_empty()),
                "{db}, {what}: {e}"
            );
            if let Some(f) = field {
                assert_eq!(e["field"], f, "{db}, {what}: {e}");
            }
        }
        // A building file that breaks the format names the field.
        let bad = office().replacen("\"level\": 0", "\"level\": \"zero\"", 1);
        let (s, e) = api.import(ADMIN, &bad).await;
        assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{db}: {e}");
        assert!(
            e["field"].as_str().is_some_and(|f| f.contains("level")),
            "{db}: {e}"
        );
        let unknown = office().replacen("{", "{\"colour\": 1, ", 1);
        let (s, e) = api.import(ADMIN, &unknown).await;
        assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{db}: {e}");
        assert!(
            e["error"].as_str().expect("message").contains("colour"),
            "{e}"
        );

        // Query and path parameters.
        for (uri, field) in [
            ("/v1/buildings?lat=abc&lon=1", "lat"),
            ("/v1/buildings?lat=NaN&lon=1", "lat"),
            ("/v1/buildings?lat=91&lon=1", "lat"),
            ("/v1/buildings?lat=1", "lon"),
            ("/v1/buildings?lat=1&lon=1&radius_m=-5", "radius_m"),
            ("/v1/buildings?lat=1&lon=1&radius_m=1e9", "radius_m"),
            ("/v1/buildings?colour=red", "colour"),
            ("/v1/buildings/abc", "id"),
            ("/v1/buildings/-1/pois", "id"),
        ] {
            let (s, e) = api.get(uri).await;
            assert_eq!(s, StatusCode::BAD_REQUEST, "{db}, {uri}: {e}");
            assert_eq!(e["field"], field, "{db}, {uri}: {e}");
        }
        let (s, e) = api.get(&format!("{uri}?kind=castle")).await;
        assert_eq!(
            (s, e["field"].clone()),
            (StatusCode::BAD_REQUEST, json!("kind")),
            "{db}"
        );
        let (s, _) = api.get("/v1/buildings/999999").await;
        assert_eq!(s, StatusCode::NOT_FOUND, "{db}");

        // SQL metacharacters are text.
        for q in ["%27%3B%20DROP%20TABLE%20pois%3B%20--", "%25", "_", "%5C"] {
            let (s, found) = api.get(&format!("{uri}?q={q}")).await;
            assert_eq!(s, StatusCode::OK, "{db}, q={q}");
            assert_eq!(found, json!([]), "{db}, q={q}");
        }

        let (_, after) = api.get(&uri).await;
        assert_eq!(after, before, "{db}: nothing stored changed");
        let (_, building_after) = api.get(&format!("/v1/buildings/{id}")).await;
        assert_eq!(building_after, building_before, "{db}");
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn pois_are_searched_and_edited() {
    for api in apis("http_pois").await {
        let db = api.db;
        let (_, b) = api.import(ADMIN, office()).await;
        let id = b["id"].as_i64().expect("id");
        let uri = format!("/v1/buildings/{id}/pois");
        let (s, found) = api.get(&format!("{uri}?q=101C")).await;
        assert_eq!(s, StatusCode::OK);
        assert_eq!(found[0]["name"], "Room 101C", "{db}: {found}");
        let (_, printers) = api.get(&format!("{uri}?q=printer&level=0")).await;
        assert!(!printers.as_array().expect("array").is_empty(), "{db}");

        let poi = json!({"name": "Printer 9", "kind": "printer", "level": 0, "at": [10.0, 8.0], "aliases": ["P9"]});
        let (s, made) = api.send(Method::POST, &uri, ADMIN, &poi).await;
        assert_eq!(s, StatusCode::CREATED, "{db}: {made}");
        let poi_id = made["id"].as_i64().expect("id");
        let (s, dup) = api.send(Method::POST, &uri, ADMIN, &poi).await;
        assert_eq!(s, StatusCode::CONFLICT, "{db}: {dup}");
        let (_, by_alias) = api.get(&format!("{uri}?q=p9&kind=printer")).await;
        assert_eq!(by_alias[0]["id"], poi_id, "{db}");

        let moved = json!({"name": "Printer 9", "kind": "printer", "level": 0, "at": [10.0, 7.5]});
        let (s, put) = api
            .send(Method::PUT, &format!("{uri}/{poi_id}"), ADMIN, &moved)
            .await;
        assert_eq!(s, StatusCode::OK, "{db}: {put}");
        assert_eq!(put["at"], json!([10.0, 7.5]));
        assert_eq!(put["aliases"], json!([]));
        let (s, _) = api
            .call(
                Method::DELETE,
                &format!("{uri}/{poi_id}"),
                Some(ADMIN),
                None,
            )
            .await;
        assert_eq!(s, StatusCode::NO_CONTENT, "{db}");
        let (s, _) = api.get(&format!("{uri}/{poi_id}")).await;
        assert_eq!(s, StatusCode::NOT_FOUND, "{db}");
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn the_server_answers_on_a_real_socket_and_shuts_down_gracefully() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    let dir = tempfile::tempdir().expect("tempdir");
    let db = format!("sqlite://{}/data/wayfinder.db", dir.path().display());
    let store = Store::open(&db).await.expect("store");
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let addr = listener.local_addr().expect("addr");
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(wayfinder_server::serve(
        listener,
        AppState::new(store.clone(), None),
        async {
            let _ = stopped.await;
        },
    ));
    let mut conn = tokio::net::TcpStream::connect(addr).await.expect("connect");
    conn.write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\nx-request-id: abc-1\r\nConnection: close\r\n\r\n")
        .await
        .expect("write");
    let mut answer = String::new();
    conn.read_to_string(&mut answer).await.expect("read");
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
    assert!(
        answer.contains("x-request-id: abc-1"),
        "the client's id is kept: {answer}"
    );
    assert!(answer.ends_with("ok"), "{answer}");
    assert!(
        dir.path().join("data/wayfinder.db").exists(),
        "the database file was made"
    );
    stop.send(()).expect("stop");
    server.await.expect("join").expect("served");
}

#[tokio::test(flavor = "multi_thread")]
async fn token_create_prints_the_token_last_and_it_works() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = format!("sqlite://{}/w.db", dir.path().display());
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_wayfinder-server"))
        .args([
            "token",
            "create",
            "--db",
            &db,
            "--role",
            "manager",
            "--building",
            "USC Office",
        ])
        .env_remove("WAYFINDER_DB")
        .output()
        .expect("run wayfinder-server");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).expect("utf-8");
    let token = stdout.lines().last().expect("a line").trim().to_string();
    assert!(token.starts_with("wf_"), "{stdout}");
    let store = Store::open(&db).await.expect("store");
    let p = store
        .authenticate(&token)
        .await
        .expect("db")
        .expect("valid");
    assert_eq!(p.role, Role::Manager);
    assert_eq!(p.buildings, ["usc office"]);

    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_wayfinder-server"))
        .args(["token", "create", "--db", &db, "--role", "king"])
        .output()
        .expect("run");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown role"));
}

#[tokio::test(flavor = "multi_thread")]
async fn wearables_upload_maps_and_everyone_downloads_and_exports_them() {
    use wayfinder_api::map_tiles::{MapUpdate, TileDelta, TileId, TileSet};
    for api in apis("http_maps").await {
        let db = api.db;
        let (_, b) = api.import(ADMIN, office()).await;
        let id = b["id"].as_i64().expect("id");
        let device = api.token(Role::Device, &[]).await;
        let base = format!("/v1/buildings/{id}/levels/0");
        // Cell (2, 1): an obstacle seen many times; cell (3, 1) free floor.
        let update = MapUpdate {
            sequence: 1,
            tiles: vec![TileDelta {
                tile: TileId { tx: 0, ty: 0 },
                cells: vec![(256 + 2, 400), (256 + 3, -300)],
            }],
        };
        let (s, _) = api
            .call(
                Method::POST,
                &format!("{base}/map/updates"),
                None,
                Some(update.encode()),
            )
            .await;
        assert_eq!(s, StatusCode::UNAUTHORIZED, "{db}");
        let (s, merged) = api
            .call(
                Method::POST,
                &format!("{base}/map/updates"),
                Some(&device),
                Some(update.encode()),
            )
            .await;
        assert_eq!(s, StatusCode::OK, "{db}: {merged}");
        assert_eq!(merged["version"], 1);
        assert_eq!(merged["changed"], json!([[0, 0]]));
        // The same upload again (a retry): fused once.
        let (s, again) = api
            .call(
                Method::POST,
                &format!("{base}/map/updates"),
                Some(&device),
                Some(update.encode()),
            )
            .await;
        assert_eq!(s, StatusCode::OK, "{db}: {again}");
        assert_eq!(
            (again["version"].clone(), again["duplicate"].clone()),
            (json!(1), json!(true)),
            "{db}"
        );
        let (s, e) = api
            .call(
                Method::POST,
                &format!("{base}/map/updates"),
                Some(&device),
                Some(b"WFMU junk".to_vec()),
            )
            .await;
        assert_eq!(s, StatusCode::BAD_REQUEST, "{db}: {e}");
        assert!(
            e["error"].as_str().expect("message").contains("map update"),
            "{e}"
        );
        let (s, _) = api
            .call(
                Method::POST,
                "/v1/buildings/{id}/levels/7/map/updates"
                    .replace("{id}", &id.to_string())
                    .as_str(),
                Some(&device),
                Some(update.encode()),
            )
            .await;
        assert_eq!(s, StatusCode::NOT_FOUND, "{db}: no level 7");

        // Download: raw bytes, so call the router directly.
        let get_bytes = |uri: String| {
            let router = api.router.clone();
            async move {
                let res = router
                    .oneshot(Request::get(uri).body(Body::empty()).expect("request"))
                    .await
                    .expect("response");
                let status = res.status();
                let headers = res.headers().clone();
                let bytes = axum::body::to_bytes(res.into_body(), 64 << 20)
                    .await
                    .expect("body");
                (status, headers, bytes)
            }
        };
        let (s, h, bytes) = get_bytes(format!("{base}/map/tiles")).await;
        assert_eq!(s, StatusCode::OK, "{db}");
        assert_eq!(h["x-map-version"], "1");
        let set = TileSet::decode(&bytes).expect("a tile set");
        assert_eq!(set.tiles.len(), 1);
        assert_eq!(set.tiles[0].cells[256 + 2], 350, "{db}: clamped at l_max");
        assert_eq!(set.tiles[0].cells[256 + 3], -200, "{db}: clamped at l_min");
        let (_, _, bytes) = get_bytes(format!("{base}/map/tiles?since=1")).await;
        assert!(
            TileSet::decode(&bytes).expect("set").tiles.is_empty(),
            "{db}"
        );
        let (s, _, _) = get_bytes(format!("{base}/map/tiles?since=-1")).await;
        assert_eq!(s, StatusCode::BAD_REQUEST);

        // Exports: 40 x 20 m at 5 cm.
        let (s, h, pgm) = get_bytes(format!("{base}/map.pgm")).await;
        assert_eq!(s, StatusCode::OK, "{db}");
        assert_eq!(h["content-type"], "image/x-portable-graymap");
        let text = String::from_utf8_lossy(&pgm[..60]).to_string();
        assert!(
            text.starts_with("P5\n") && text.contains("800 400\n255\n"),
            "{text}"
        );
        let pixels = &pgm[pgm.len() - 800 * 400..];
        // Row 1 from the bottom is image row 398.
        assert_eq!(pixels[398 * 800 + 2], 0, "occupied");
        assert_eq!(pixels[398 * 800 + 3], 254, "free");
        assert_eq!(pixels[0], 205, "unknown");
        let (_, _, yaml) = get_bytes(format!("{base}/map.yaml")).await;
        let yaml = String::from_utf8(yaml.to_vec()).expect("utf-8");
        assert!(
            yaml.contains("image: map.pgm") && yaml.contains("resolution: 0.05"),
            "{yaml}"
        );
        let (s, h, png) = get_bytes(format!("{base}/map.png")).await;
        assert_eq!(s, StatusCode::OK, "{db}");
        assert_eq!(h["content-type"], "image/png");
        let decoder = png::Decoder::new(std::io::Cursor::new(png.to_vec()));
        let reader = decoder.read_info().expect("a PNG");
        assert_eq!((reader.info().width, reader.info().height), (800, 400));

        // Metrics count routes by pattern and map merges.
        let (_, _, m) = get_bytes("/metrics".to_string()).await;
        let m = String::from_utf8(m.to_vec()).expect("utf-8");
        assert!(m.contains("wayfinder_map_merges_total 1"), "{m}");
        assert!(
            m.contains(r#"route="/v1/buildings/{id}/levels/{level}/map/updates""#),
            "{m}"
        );
        assert!(
            m.contains("wayfinder_http_request_duration_seconds_bucket"),
            "{m}"
        );
        assert!(m.contains("wayfinder_db_pool_connections"), "{m}");
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn osm_and_hulop_files_import_with_sources_and_a_skip_report() {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    let osm =
        std::fs::read(data.join("osm-indoor-caserne-de-bonne/caserne.osm")).expect("caserne.osm");
    let hulop = std::fs::read(data.join("hulop-mapservice-sample/MapData-sample.geojson"))
        .expect("geojson");
    for api in apis("http_importers").await {
        let db = api.db;
        let (s, e) = api
            .call(
                Method::POST,
                "/v1/buildings/import",
                Some(ADMIN),
                Some(osm.clone()),
            )
            .await;
        assert_eq!(
            (s, e["field"].clone()),
            (StatusCode::UNPROCESSABLE_ENTITY, json!("name")),
            "{db}: {e}"
        );
        let (s, b) = api
            .call(
                Method::POST,
                "/v1/buildings/import?name=Caserne%20de%20Bonne",
                Some(ADMIN),
                Some(osm.clone()),
            )
            .await;
        assert_eq!(s, StatusCode::CREATED, "{db}: {b}");
        assert_eq!(b["format"], "osm");
        assert!(b["poi_count"].as_i64().expect("count") >= 40, "{b}");
        assert!(!b["skipped"].as_array().expect("skipped").is_empty());
        let id = b["id"].as_i64().expect("id");
        let (_, found) = api
            .get(&format!("/v1/buildings/{id}/pois?q=decathlon&level=1"))
            .await;
        assert_eq!(found.as_array().expect("array").len(), 1, "{db}: {found}");
        assert!(
            found[0]["source"]
                .as_str()
                .expect("source")
                .starts_with("osm:way/")
        );
        assert!(
            found[0]["licence"]
                .as_str()
                .expect("licence")
                .contains("OpenStreetMap")
        );
        let (_, near) = api
            .get("/v1/buildings?lat=45.1838&lon=5.7236&radius_m=500")
            .await;
        assert_eq!(near[0]["id"], id, "{db}: found by GPS");

        let (s, h) = api
            .call(
                Method::POST,
                "/v1/buildings/import",
                Some(ADMIN),
                Some(hulop.clone()),
            )
            .await;
        assert_eq!(s, StatusCode::CREATED, "{db}: {h}");
        assert_eq!(
            (h["format"].clone(), h["name"].clone()),
            (json!("hulop"), json!("Sample building"))
        );
        let (s, e) = api
            .call(
                Method::POST,
                "/v1/buildings/import?format=osm",
                Some(ADMIN),
                Some(b"<osm".to_vec()),
            )
            .await;
        assert_eq!(s, StatusCode::BAD_REQUEST, "{db}: {e}");
        let (s, e) = api
            .call(
                Method::POST,
                "/v1/buildings/import?format=gpx",
                Some(ADMIN),
                Some(osm.clone()),
            )
            .await;
        assert_eq!(
            (s, e["field"].clone()),
            (StatusCode::BAD_REQUEST, json!("format")),
            "{db}"
        );
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn the_openapi_document_lists_every_route() {
    let api = Api::new(Store::open("sqlite::memory:").await.expect("store"));
    let (s, doc) = api.get("/openapi.json").await;
    assert_eq!(s, StatusCode::OK);
    assert!(doc["openapi"].as_str().expect("version").starts_with("3."));
    let paths = doc["paths"].as_object().expect("paths");
    for (path, method) in [
        ("/v1/buildings", "get"),
        ("/v1/buildings/import", "post"),
        ("/v1/buildings/{id}", "patch"),
        ("/v1/buildings/{id}/pois", "post"),
        ("/v1/buildings/{id}/pois/{poi_id}", "put"),
        ("/v1/buildings/{id}/levels/{level}/map/updates", "post"),
        ("/v1/buildings/{id}/levels/{level}/map/tiles", "get"),
        ("/v1/buildings/{id}/levels/{level}/map.pgm", "get"),
        ("/healthz", "get"),
    ] {
        assert!(
            paths.get(path).and_then(|p| p.get(method)).is_some(),
            "{method} {path} in {paths:?}"
        );
    }
    let schemas = doc["components"]["schemas"].as_object().expect("schemas");
    for name in [
        "BuildingRecord",
        "PoiRecord",
        "PoiInput",
        "ErrorBody",
        "Building",
    ] {
        assert!(schemas.contains_key(name), "{name}");
    }
    assert_eq!(
        doc["components"]["securitySchemes"]["bearer"]["scheme"],
        "bearer"
    );
    // The POI input schema says what the server enforces.
    let required = schemas["PoiInput"]["required"]
        .as_array()
        .expect("required");
    for field in ["name", "kind", "level", "at"] {
        assert!(required.contains(&json!(field)), "{field} required");
    }
}
