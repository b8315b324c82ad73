//! The wearable's Zenoh link to the building servers (issue 6): a client
//! session to one or more routers (failover), and what a wearable does on
//! choosing a building.
//!
//! - [`fetch()`]: find a building by name or GPS and download its POIs and
//!   shared map to a folder, only the tiles newer than the folder's copy
//!   (the `fetch` command).
//! - [`cache`]: that folder's layout, the on-disk cache a second visit
//!   starts from (offline if no router answers).
//! - [`link`]: the live link during a walk: the shared map as the global
//!   map's prior, other wearables' changes merged as they are fused, this
//!   wearable's own evidence put at a bounded rate and kept until the
//!   server acknowledges it, presence announced.
//!
//! Keys come from `wayfinder_api::keys` only; payloads are those of
//! `wayfinder_api::map_tiles` and `wayfinder_api::catalog`.

pub mod cache;
pub mod fetch;
pub mod link;

use std::time::Duration;

use anyhow::{Result, anyhow, bail};
use wayfinder_api::catalog::ErrorBody;

pub use fetch::{BuildingChoice, Fetched, FetchedLevel, fetch};

/// How long one query may take before the router is taken as gone.
pub const QUERY_TIMEOUT: Duration = Duration::from_secs(5);

/// A client session to the first reachable of `endpoints` (each a Zenoh
/// endpoint such as `tcp/10.0.0.2:7447`), discovery off, failing at once
/// if none answers. Zenoh reconnects a client to its endpoints by itself
/// when a router goes and comes back.
pub async fn connect(endpoints: &[String]) -> Result<zenoh::Session> {
    open_client(endpoints, None).await
}

/// [`connect`], trying for up to `wait` (every 100 ms at first).
pub async fn connect_within(endpoints: &[String], wait: Duration) -> Result<zenoh::Session> {
    open_client(endpoints, Some(wait)).await
}

async fn open_client(endpoints: &[String], wait: Option<Duration>) -> Result<zenoh::Session> {
    if endpoints.is_empty() {
        bail!("no Zenoh endpoint: give --zenoh tcp/HOST:PORT");
    }
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| anyhow!("Zenoh setting {k} = {v}: {e}"))
    };
    set(&mut c, "mode", "\"client\"")?;
    set(
        &mut c,
        "connect/endpoints",
        &serde_json::to_string(endpoints)?,
    )?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    if let Some(wait) = wait {
        set(&mut c, "connect/timeout_ms", &wait.as_millis().to_string())?;
        set(
            &mut c,
            "connect/retry",
            "{ period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2 }",
        )?;
    }
    zenoh::open(c).await.map_err(|e| {
        anyhow!(
            "cannot reach a Zenoh router at {}: {e}",
            endpoints.join(", ")
        )
    })
}

/// Whether the session reaches a router now.
pub async fn has_router(session: &zenoh::Session) -> bool {
    session.info().routers_zid().await.next().is_some()
}

/// Every reply to `selector` (an error reply is an error), within
/// [`QUERY_TIMEOUT`].
pub(crate) async fn query(
    session: &zenoh::Session,
    selector: &str,
) -> Result<Vec<(String, Vec<u8>)>> {
    let replies = session
        .get(selector)
        .timeout(QUERY_TIMEOUT)
        .await
        .map_err(|e| anyhow!("query {selector}: {e}"))?;
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => out.push((
                sample.key_expr().as_str().to_string(),
                sample.payload().to_bytes().to_vec(),
            )),
            Err(e) => {
                let body = e.payload().to_bytes();
                let message = serde_json::from_slice::<ErrorBody>(&body)
                    .map(|b| b.error)
                    .unwrap_or_else(|_| String::from_utf8_lossy(&body).into_owned());
                bail!("the server says: {message}");
            }
        }
    }
    Ok(out)
}
