//! The Wayfinder building server: the POI databases that facility managers
//! publish, served to wearables over HTTP (and, in the sync issue, Zenoh).
//!
//! - [`store`]: the database (SQLite or PostgreSQL), the single source of
//!   truth.
//! - [`http`]: the HTTP API (`/v1`), one router per resource.
//! - [`import`]: OpenStreetMap indoor and HULOP MapService importers.
//! - [`sync`]: the Zenoh face (queryables, the updates subscriber).
//! - [`config`]: flags, environment and TOML file.
//!
//! [`run`] opens the store and serves until `shutdown` completes;
//! [`serve`] does the same on a listener the caller bound (tests bind
//! `127.0.0.1:0`).

pub mod config;
pub mod http;
pub mod import;
pub mod store;
pub mod sync;

use std::future::Future;

use anyhow::{Context, Result};
use tokio::net::TcpListener;

pub use config::Config;
pub use http::{AppState, app};
pub use store::Store;

/// Opens the store named by `config`, serves HTTP on its address until
/// `shutdown` completes, then closes the store.
pub async fn run(
    config: Config,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<()> {
    let store = Store::open(&config.db)
        .await
        .with_context(|| format!("cannot open the database {}", redact(&config.db)))?;
    tracing::info!(db = %redact(&config.db), "store open, migrations applied");
    let listener = TcpListener::bind(config.http)
        .await
        .with_context(|| format!("cannot listen on {}", config.http))?;
    let state = AppState::new(store.clone(), config.admin_token.as_deref());
    let zenoh = match &config.zenoh {
        Some(z) => {
            let sync = sync::Sync::start(store.clone(), z, state.changes.clone()).await?;
            tracing::info!(locators = ?sync.locators().await, mode = %z.mode, "Zenoh session open");
            Some(sync)
        }
        None => None,
    };
    let pruner = tokio::spawn(prune_uploads(store.clone()));
    let served = serve(listener, state, shutdown).await;
    pruner.abort();
    if let Some(z) = zenoh {
        z.close().await?;
    }
    store.close().await;
    served
}

/// How often the server forgets old upload records.
const PRUNE_EVERY: std::time::Duration = std::time::Duration::from_secs(3600);

/// Every [`PRUNE_EVERY`] (the first at start), forgets the records of
/// uploads older than [`store::maps::UPLOAD_MEMORY_MS`].
async fn prune_uploads(store: Store) {
    let mut every = tokio::time::interval(PRUNE_EVERY);
    loop {
        every.tick().await;
        let before = store::now_ms() - store::maps::UPLOAD_MEMORY_MS;
        match store.prune_map_uploads(before).await {
            Ok(0) => {}
            Ok(n) => tracing::info!(records = n, "forgot old map upload records"),
            Err(e) => tracing::warn!(error = %e, "could not prune map upload records"),
        }
    }
}

/// Serves [`app`] on `listener` until `shutdown` completes; requests in
/// flight finish first.
pub async fn serve(
    listener: TcpListener,
    state: AppState,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<()> {
    tracing::info!("listening on http://{}", listener.local_addr()?);
    axum::serve(listener, app(state))
        .with_graceful_shutdown(shutdown)
        .await
        .context("serving HTTP")?;
    tracing::info!("shut down");
    Ok(())
}

/// A database URL without its password, for logs.
pub fn redact(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(s), Some(at)) if at > s => {
            let creds = &url[s + 3..at];
            match creds.split_once(':') {
                Some((user, _)) => format!("{}{user}:***{}", &url[..s + 3], &url[at..]),
                None => url.to_string(),
            }
        }
        _ => url.to_string(),
    }
}
