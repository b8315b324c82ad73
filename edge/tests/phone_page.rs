//! The phone page in a real browser: headless Chromium (Debian's package)
//! driven by playwright-core loads the page from a running wearable,
//! starts a navigation through the page's labelled controls, hears the
//! cues in the ARIA live region until "Arrived at Fridge", and the
//! axe-core engine finds no WCAG 2.1 A or AA violation, before and during
//! the navigation (`tests/phone-page/check.mjs`).
//!
//! Needs node, `npm ci` in tests/phone-page and /usr/bin/chromium (or
//! CHROMIUM=PATH); `.ci/run` installs them and sets
//! WAYFINDER_REQUIRE_BROWSER=1, which turns a missing piece into a failure
//! instead of a loud skip.

use std::path::PathBuf;
use std::process::Command;

use wayfinder_edge::live::engine::{Wearable, WearableConfig};
use wayfinder_edge::live::source::SimSource;

fn missing(what: &str) {
    if std::env::var_os("WAYFINDER_REQUIRE_BROWSER").is_some() {
        panic!("WAYFINDER_REQUIRE_BROWSER is set but {what}");
    }
    eprintln!(
        "SKIPPED: the phone page browser test: {what} (set WAYFINDER_REQUIRE_BROWSER=1 to make this a failure)"
    );
}

#[test]
fn the_page_starts_a_navigation_announces_the_cues_and_passes_axe() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/phone-page");
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    if !std::path::Path::new(&chromium).exists() {
        return missing(&format!(
            "{chromium} is not installed (apt-get install chromium)"
        ));
    }
    if !dir.join("node_modules/playwright-core").exists()
        || !dir.join("node_modules/axe-core").exists()
    {
        return missing("tests/phone-page has no node_modules (npm ci --prefix tests/phone-page)");
    }
    let building = wayfinder_edge::cli::load_building("office").expect("sample");
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let wearable = Wearable::start(
        Box::new(SimSource::new(
            building.clone(),
            "office",
            1,
            Default::default(),
        )),
        WearableConfig::local(&building, 1.0),
    );
    let listener = rt
        .block_on(wayfinder_edge::live::phone::bind(
            ([127, 0, 0, 1], 0).into(),
        ))
        .expect("bind");
    let url = format!("http://{}/", listener.local_addr().expect("addr"));
    rt.spawn(wayfinder_edge::live::phone::serve(
        wearable.clone(),
        listener,
        std::future::pending(),
    ));
    let out = Command::new("node")
        .current_dir(&dir)
        .env("CHROMIUM", &chromium)
        .args(["check.mjs", &url, "Kitchen", "Fridge"])
        .output();
    let out = match out {
        Ok(o) => o,
        Err(e) => return missing(&format!("node cannot run: {e}")),
    };
    let text = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let result: serde_json::Value = serde_json::from_str(text.trim())
        .unwrap_or_else(|e| panic!("check.mjs printed no JSON ({e}): {text} {stderr}"));
    assert_eq!(
        result["violations"],
        serde_json::json!([]),
        "axe-core: {result:#}"
    );
    assert_eq!(result["errors"], serde_json::json!([]), "{result:#}");
    let heard: Vec<&str> = result["announcements"]
        .as_array()
        .expect("announcements")
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    assert!(
        heard
            .iter()
            .any(|t| t.starts_with("Going from Kitchen to Fridge")),
        "{heard:?}"
    );
    assert!(
        heard
            .iter()
            .any(|t| *t == "Go straight" || t.starts_with("Turn")),
        "no cue announced: {heard:?}"
    );
    assert_eq!(heard.last(), Some(&"Arrived at Fridge"), "{heard:?}");
    assert!(out.status.success(), "{result:#}");
    // The trip ends once the walker has stopped on the Arrived cue.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while wearable.status().state.running() && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert_eq!(
        wearable.status().state,
        wayfinder_edge::live::status::NavState::Arrived
    );
}
