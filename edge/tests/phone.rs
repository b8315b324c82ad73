//! The phone API over real HTTP on loopback: a simulated wearable in the
//! sample office (local catalogue, no servers), driven as the phone drives
//! it, with the events read from the real Server-Sent Events stream.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use wayfinder_edge::live::catalogue::Catalogue;
use wayfinder_edge::live::engine::{Wearable, WearableConfig};
use wayfinder_edge::live::source::SimSource;

/// As fast as the machine goes (pacing only ever waits).
const FAST: f64 = 1000.0;

fn office() -> wayfinder_api::Building {
    wayfinder_edge::cli::load_building("office").expect("sample office")
}

/// A wearable on the office simulator with its phone API on a free port.
fn start(runtime: &tokio::runtime::Runtime, speed: f64) -> (Wearable, SocketAddr) {
    let building = office();
    let wearable = Wearable::start(
        Box::new(SimSource::new(
            building.clone(),
            "office",
            1,
            Default::default(),
        )),
        WearableConfig::local(&building, speed),
    );
    let listener = runtime
        .block_on(wayfinder_edge::live::phone::bind(
            ([127, 0, 0, 1], 0).into(),
        ))
        .expect("bind");
    let addr = listener.local_addr().expect("addr");
    runtime.spawn(wayfinder_edge::live::phone::serve(
        wearable.clone(),
        listener,
        std::future::pending(),
    ));
    (wearable, addr)
}

/// One HTTP/1.1 request; (status, JSON body or the raw text as a string).
fn http(addr: SocketAddr, method: &str, path: &str, body: Option<&str>) -> (u16, Value) {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(30))).ok();
    let body = body.unwrap_or("");
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .expect("write");
    let mut text = String::new();
    s.read_to_string(&mut text).expect("read");
    let (head, rest) = text.split_once("\r\n\r\n").expect("a response");
    let status: u16 = head
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .expect("status");
    let chunked = head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked");
    let payload = if chunked {
        dechunk(rest)
    } else {
        rest.to_string()
    };
    let value = serde_json::from_str(&payload).unwrap_or(Value::String(payload));
    (status, value)
}

fn dechunk(mut s: &str) -> String {
    let mut out = String::new();
    while let Some((size, rest)) = s.split_once("\r\n") {
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 {
            break;
        }
        out.push_str(&rest[..n]);
        s = &rest[n + 2..];
    }
    out
}

/// Reads the SSE stream until `stop` says so or `limit` passes; every
/// (event, data) seen.
fn sse_until(
    addr: SocketAddr,
    limit: Duration,
    stop: impl Fn(&str, &Value) -> bool,
) -> Vec<(String, Value)> {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(5))).ok();
    write!(
        s,
        "GET /v1/events HTTP/1.1\r\nHost: {addr}\r\nAccept: text/event-stream\r\n\r\n"
    )
    .expect("write");
    let mut reader = BufReader::new(s);
    let deadline = Instant::now() + limit;
    let mut seen = Vec::new();
    let mut event = String::new();
    let mut line = String::new();
    while Instant::now() < deadline {
        line.clear();
        match reader.read_line(&mut line) {
            Ok(0) => break,
            Ok(_) => {}
            Err(_) => continue,
        }
        let l = line.trim_end();
        if let Some(e) = l
            .strip_prefix("event: ")
            .or_else(|| l.strip_prefix("event:"))
        {
            event = e.trim().to_string();
        } else if let Some(d) = l.strip_prefix("data: ").or_else(|| l.strip_prefix("data:")) {
            let v: Value = serde_json::from_str(d.trim()).expect("event data is JSON");
            let done = stop(&event, &v);
            seen.push((event.clone(), v));
            if done {
                break;
            }
        }
    }
    seen
}

fn ended(event: &str, v: &Value) -> bool {
    event == "state" && matches!(v["state"].as_str(), Some("arrived" | "failed" | "stopped"))
}

#[test]
fn the_phone_finds_places_starts_hears_the_cues_and_arrives() {
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let (_w, addr) = start(&rt, FAST);

    let (code, list) = http(addr, "GET", "/v1/buildings?q=engineering", None);
    assert_eq!(code, 200, "{list}");
    assert_eq!(list["buildings"][0]["name"], office().name.as_str());
    let id = list["buildings"][0]["id"].as_i64().expect("id");
    let (code, pois) = http(
        addr,
        "GET",
        &format!("/v1/buildings/{id}/pois?q=printer"),
        None,
    );
    assert_eq!(code, 200);
    assert_eq!(pois["pois"][0]["name"], "Printer room");
    let (_, pois) = http(
        addr,
        "GET",
        &format!("/v1/buildings/{id}/pois?q=101C"),
        None,
    );
    assert_eq!(pois["pois"][0]["name"], "Room 101C");

    let (code, status) = http(addr, "GET", "/v1/navigation", None);
    assert_eq!((code, status["state"].as_str()), (200, Some("idle")));

    // The events of the whole trip, from the real SSE stream.
    let listener = std::thread::spawn(move || sse_until(addr, Duration::from_secs(240), ended));
    std::thread::sleep(Duration::from_millis(300));
    let (code, started) = http(
        addr,
        "POST",
        "/v1/navigation",
        Some(&json!({"building": office().name, "from": "Kitchen", "to": "fridge"}).to_string()),
    );
    assert_eq!(code, 201, "{started}");
    assert_eq!(started["to"], "Fridge");
    assert_eq!(started["state"], "initialising");
    // One at a time, said so.
    let (code, again) = http(
        addr,
        "POST",
        "/v1/navigation",
        Some(r#"{"from": "Kitchen", "to": "Restroom"}"#),
    );
    assert_eq!(code, 409);
    assert!(
        again["error"]
            .as_str()
            .expect("message")
            .contains("already running"),
        "{again}"
    );

    let events = listener.join().expect("events");
    let messages: Vec<&str> = events
        .iter()
        .filter(|(e, _)| e == "message")
        .filter_map(|(_, v)| v["text"].as_str())
        .collect();
    let cues: Vec<&str> = events
        .iter()
        .filter(|(e, _)| e == "cue")
        .filter_map(|(_, v)| v["cue"].as_str())
        .collect();
    assert!(
        messages
            .first()
            .is_some_and(|m| m.contains("Going from Kitchen to Fridge")),
        "{messages:?}"
    );
    assert!(cues.contains(&"straight"), "{cues:?}");
    assert_eq!(cues.last(), Some(&"arrived"), "{cues:?} / {messages:?}");
    assert_eq!(messages.last(), Some(&"Arrived at Fridge"), "{messages:?}");
    assert_eq!(
        events.last().map(|(_, v)| v["state"].clone()),
        Some(json!("arrived"))
    );

    let (_, status) = http(addr, "GET", "/v1/navigation", None);
    assert_eq!(status["state"], "arrived");
    assert_eq!(status["cue"], "arrived");
    assert_eq!(status["last_message"], "Arrived at Fridge");
    assert_eq!(status["tracking"]["state"], "ok");
    assert!(status["tracking"]["inliers"].as_u64().expect("inliers") > 0);
    assert!(
        status["distance_m"].as_f64().expect("distance") < 1.0,
        "{status}"
    );
    assert_eq!(status["vest"]["state"], "none");
    // Nothing to stop now.
    let (code, body) = http(addr, "DELETE", "/v1/navigation", None);
    assert_eq!(
        (code, body["error"].as_str()),
        (409, Some("No navigation is running."))
    );
}

#[test]
fn bad_requests_get_a_message_to_read_aloud_and_change_nothing() {
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let (_w, addr) = start(&rt, FAST);
    let cases: [(&str, &str, Option<&str>, u16, &str); 8] = [
        (
            "POST",
            "/v1/navigation",
            Some(r#"{"from": "Kitchen", "to": "Ballroom"}"#),
            404,
            "no place called Ballroom",
        ),
        (
            "POST",
            "/v1/navigation",
            Some(r#"{"from": "Kitchen"}"#),
            400,
            "missing field `to`",
        ),
        (
            "POST",
            "/v1/navigation",
            Some(r#"{"from": "Kitchen", "to": "Room"}"#),
            400,
            "could be",
        ),
        (
            "POST",
            "/v1/navigation",
            Some(r#"{"from": "Kitchen", "to": "kitchen"}"#),
            400,
            "already at Kitchen",
        ),
        (
            "POST",
            "/v1/navigation",
            Some(r#"{"building": "Louvre", "from": "Kitchen", "to": "Fridge"}"#),
            404,
            "No building is called Louvre",
        ),
        ("GET", "/v1/buildings?lat=45", None, 400, "both lat and lon"),
        (
            "GET",
            "/v1/buildings/abc/pois",
            None,
            400,
            "must be a number",
        ),
        (
            "GET",
            "/v1/buildings/7/pois",
            None,
            404,
            "no building number 7",
        ),
    ];
    for (method, path, body, code, says) in cases {
        let (got, answer) = http(addr, method, path, body);
        let message = answer["error"].as_str().unwrap_or_default();
        assert_eq!(got, code, "{method} {path} {body:?}: {answer}");
        assert!(
            message.to_lowercase().contains(&says.to_lowercase()),
            "{method} {path}: {message}"
        );
    }
    let (_, status) = http(addr, "GET", "/v1/navigation", None);
    assert_eq!(status["state"], "idle", "a refused request started nothing");

    // The page and the API document.
    let (code, page) = http(addr, "GET", "/", None);
    assert_eq!(code, 200);
    assert!(page.as_str().expect("html").contains("aria-live"));
    let (code, doc) = http(addr, "GET", "/openapi.json", None);
    assert_eq!(code, 200);
    for path in [
        "/v1/buildings",
        "/v1/buildings/{id}/pois",
        "/v1/navigation",
        "/v1/events",
        "/v1/building",
    ] {
        assert!(
            doc["paths"].get(path).is_some(),
            "{path} in the OpenAPI document"
        );
    }
}

#[test]
fn a_stopped_navigation_says_so_and_the_next_one_starts() {
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    // Real time: the trip is still running when the phone stops it.
    let (_w, addr) = start(&rt, 1.0);
    let listener = std::thread::spawn(move || sse_until(addr, Duration::from_secs(60), ended));
    std::thread::sleep(Duration::from_millis(300));
    let (code, _) = http(
        addr,
        "POST",
        "/v1/navigation",
        Some(r#"{"from": "Kitchen", "to": "Restroom"}"#),
    );
    assert_eq!(code, 201);
    std::thread::sleep(Duration::from_secs(3));
    let (code, _) = http(addr, "DELETE", "/v1/navigation", None);
    assert_eq!(code, 200);
    let events = listener.join().expect("events");
    assert_eq!(
        events.last().map(|(_, v)| v["state"].clone()),
        Some(json!("stopped")),
        "{events:?}"
    );
    let (_, status) = http(addr, "GET", "/v1/navigation", None);
    assert_eq!(status["state"], "stopped");
    assert_eq!(status["cue"], "stop_scan", "a stopped user is told to stop");
    assert_eq!(status["last_message"], "Navigation stopped");
    let (code, next) = http(
        addr,
        "POST",
        "/v1/navigation",
        Some(r#"{"from": "Kitchen", "to": "Fridge"}"#),
    );
    assert_eq!(code, 201, "{next}");
    let (code, _) = http(addr, "DELETE", "/v1/navigation", None);
    assert_eq!(code, 200);
}

#[test]
fn a_recorded_walk_replays_through_the_live_wearable_to_arrival() {
    use wayfinder_edge::live::source::TumSource;
    use wayfinder_edge::sim::recording::{RecordOptions, record_walk, scripted_path};
    use wayfinder_edge::sim::scene::LevelScene;
    let building = office();
    let level = LevelScene::new(&building.levels[0]);
    let (a, b) = (
        building.find_poi("Kitchen").expect("poi"),
        building.find_poi("Fridge").expect("poi"),
    );
    let path = scripted_path(
        &level,
        nalgebra::Vector2::from(a.at),
        nalgebra::Vector2::from(b.at),
    )
    .expect("path");
    let dir = tempfile::tempdir().expect("tempdir");
    record_walk(
        &level,
        building.north_deg,
        &path,
        dir.path(),
        "Kitchen -> Fridge",
        &RecordOptions::default(),
        &mut |_| {},
    )
    .expect("record");
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let wearable = Wearable::start(
        Box::new(TumSource::open(dir.path()).expect("a TUM folder with IMU")),
        WearableConfig {
            catalogue: Catalogue::local(&building),
            vest: None,
            device_id: "replay".into(),
            speed: FAST,
            out: Some(dir.path().join("trips")),
            share_map: false,
        },
    );
    assert!(wearable.status().source.starts_with("tum:"));
    let mut events = wearable.subscribe();
    let started = rt
        .block_on(
            wearable.navigate(&wayfinder_edge::live::engine::NavigationRequest {
                building: None,
                from: "Kitchen".into(),
                to: "Fridge".into(),
            }),
        )
        .expect("started");
    assert_eq!(started.source, wearable.status().source);
    let mut heard = Vec::new();
    let end = rt.block_on(async {
        loop {
            match tokio::time::timeout(Duration::from_secs(120), events.recv()).await {
                Ok(Ok(wayfinder_edge::live::status::Event::Message { text })) => {
                    heard.push(text.to_string())
                }
                Ok(Ok(wayfinder_edge::live::status::Event::State { state }))
                    if !state.running() =>
                {
                    break state;
                }
                Ok(Ok(_)) => {}
                other => panic!("events ended: {other:?}"),
            }
        }
    });
    // The recorded person walked to the fridge: the wearable, which only
    // saw the frames, says they arrived.
    assert_eq!(
        end,
        wayfinder_edge::live::status::NavState::Arrived,
        "{heard:?}"
    );
    assert_eq!(heard.last().map(String::as_str), Some("Arrived at Fridge"));
    let finished = wearable.take_finished().expect("finished");
    assert_eq!(finished.written.len(), 2, "report and map written");
    let report = finished.outcome.expect("outcome").report;
    assert_eq!(report["lost_frames"], 0);
}
