//! The server's settings, from (highest first) command-line flags, the
//! environment (`WAYFINDER_DB`, `WAYFINDER_HTTP`), a TOML file (`--config
//! FILE`) and the defaults, which serve a newcomer: SQLite in
//! `./wayfinder-data/wayfinder.db`, HTTP on `127.0.0.1:8080`.
//!
//! The TOML file holds the same names as the flags:
//! ```toml
//! db = "postgres://wayfinder@db.example/wayfinder"
//! http = "0.0.0.0:8080"
//!
//! [zenoh]                  # the Zenoh face (default: a router on tcp/127.0.0.1:7447)
//! mode = "router"
//! listen = ["tcp/0.0.0.0:7447"]
//! connect = ["tcp/site-router.example:7447"]
//! # enabled = false        # like --no-zenoh
//! # config = "zenoh.json5" # a Zenoh configuration file
//! ```

use std::net::SocketAddr;
use std::path::Path;

use anyhow::{Context, Result};
use serde::Deserialize;

/// The default database.
pub const DEFAULT_DB: &str = "sqlite://wayfinder-data/wayfinder.db";

/// The default HTTP address.
pub const DEFAULT_HTTP: &str = "127.0.0.1:8080";

/// Resolved settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Database URL: `sqlite://PATH` or `postgres://...`.
    pub db: String,
    /// HTTP listen address.
    pub http: SocketAddr,
    /// The bootstrap admin token (`WAYFINDER_ADMIN_TOKEN`), if set.
    pub admin_token: Option<String>,
    /// The Zenoh face, None when off (`--no-zenoh`).
    pub zenoh: Option<crate::sync::SyncConfig>,
}

/// Settings as given (flags and environment), before the file and the
/// defaults fill the gaps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Given {
    /// `--db` / `WAYFINDER_DB`.
    pub db: Option<String>,
    /// `--http` / `WAYFINDER_HTTP`.
    pub http: Option<SocketAddr>,
    /// `--config FILE`.
    pub config_file: Option<std::path::PathBuf>,
    /// `WAYFINDER_ADMIN_TOKEN`.
    pub admin_token: Option<String>,
    /// `--no-zenoh`.
    pub no_zenoh: bool,
    /// `--zenoh-mode`.
    pub zenoh_mode: Option<String>,
    /// `--zenoh-listen` (repeatable).
    pub zenoh_listen: Vec<String>,
    /// `--zenoh-connect` (repeatable).
    pub zenoh_connect: Vec<String>,
    /// `--zenoh-config FILE` (JSON5).
    pub zenoh_config: Option<std::path::PathBuf>,
}

/// The TOML file.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileConfig {
    db: Option<String>,
    http: Option<String>,
    zenoh: Option<FileZenoh>,
}

/// The TOML file's `[zenoh]` table.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileZenoh {
    enabled: Option<bool>,
    mode: Option<String>,
    listen: Option<Vec<String>>,
    connect: Option<Vec<String>>,
    config: Option<std::path::PathBuf>,
}

impl Given {
    /// Fills what was not given from the file, then the defaults.
    pub fn resolve(self) -> Result<Config> {
        let file = match &self.config_file {
            Some(path) => read_file(path)?,
            None => FileConfig::default(),
        };
        let http = match (self.http, file.http) {
            (Some(a), _) => a,
            (None, Some(text)) => text.parse().with_context(|| {
                format!("config file: http = \"{text}\" is not an address like 127.0.0.1:8080")
            })?,
            (None, None) => DEFAULT_HTTP.parse().expect("the default address parses"),
        };
        let fz = file.zenoh.unwrap_or_default();
        let zenoh = (!self.no_zenoh && fz.enabled != Some(false)).then(|| {
            let defaults = crate::sync::SyncConfig::default();
            crate::sync::SyncConfig {
                mode: self.zenoh_mode.or(fz.mode).unwrap_or(defaults.mode),
                listen: if self.zenoh_listen.is_empty() {
                    fz.listen.unwrap_or(defaults.listen)
                } else {
                    self.zenoh_listen
                },
                connect: if self.zenoh_connect.is_empty() {
                    fz.connect.unwrap_or_default()
                } else {
                    self.zenoh_connect
                },
                config_file: self.zenoh_config.or(fz.config),
                fuse_updates: true,
            }
        });
        Ok(Config {
            db: self
                .db
                .or(file.db)
                .unwrap_or_else(|| DEFAULT_DB.to_string()),
            http,
            admin_token: self.admin_token.filter(|t| !t.trim().is_empty()),
            zenoh,
        })
    }
}

fn read_file(path: &Path) -> Result<FileConfig> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the config file {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("config file {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_beat_the_file_which_beats_the_defaults() {
        let dir = tempfile::tempdir().expect("tempdir");
        let file = dir.path().join("server.toml");
        std::fs::write(
            &file,
            "db = \"postgres://x@h/db\"\nhttp = \"0.0.0.0:9000\"\n",
        )
        .expect("write");
        let from_file = Given {
            config_file: Some(file.clone()),
            ..Default::default()
        }
        .resolve()
        .expect("resolve");
        assert_eq!(from_file.db, "postgres://x@h/db");
        assert_eq!(from_file.http, "0.0.0.0:9000".parse().expect("addr"));
        let flags = Given {
            db: Some("sqlite://a.db".into()),
            config_file: Some(file.clone()),
            ..Default::default()
        }
        .resolve()
        .expect("resolve");
        assert_eq!(flags.db, "sqlite://a.db");
        assert_eq!(flags.http.port(), 9000);
        let defaults = Given::default().resolve().expect("resolve");
        assert_eq!(defaults.db, DEFAULT_DB);
        let z = defaults.zenoh.expect("Zenoh on by default");
        assert_eq!(
            (z.mode.as_str(), z.listen.as_slice()),
            ("router", &["tcp/127.0.0.1:7447".to_string()][..])
        );
        let off = Given {
            no_zenoh: true,
            ..Default::default()
        }
        .resolve()
        .expect("resolve");
        assert!(off.zenoh.is_none());
        assert_eq!(defaults.http, DEFAULT_HTTP.parse().expect("addr"));

        std::fs::write(&file, "database = \"x\"\n").expect("write");
        let err = Given {
            config_file: Some(file),
            ..Default::default()
        }
        .resolve()
        .expect_err("unknown key");
        assert!(format!("{err:#}").contains("database"), "{err:#}");
    }
}
