//! `wayfinder-server`: parses the command line, sets up logging and serves
//! (or manages tokens).

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use wayfinder_server::config::Given;
use wayfinder_server::store::Store;
use wayfinder_server::store::tokens::Role;

/// The Wayfinder building server: POI databases and shared maps.
#[derive(Debug, Parser)]
#[command(name = "wayfinder-server", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    serve: Settings,
}

/// Where the store is and where to listen.
#[derive(Debug, Clone, Args)]
struct Settings {
    /// Database: sqlite://PATH (created if missing) or postgres://USER@HOST/DB
    /// [default: sqlite://wayfinder-data/wayfinder.db]
    #[arg(long, env = "WAYFINDER_DB", global = true)]
    db: Option<String>,
    /// HTTP listen address [default: 127.0.0.1:8080]
    #[arg(long, env = "WAYFINDER_HTTP", global = true)]
    http: Option<SocketAddr>,
    /// TOML file with the same settings (db, http, [zenoh]); flags and the
    /// environment win over it
    #[arg(long, env = "WAYFINDER_CONFIG", global = true)]
    config: Option<PathBuf>,
    /// Serve HTTP only, no Zenoh session
    #[arg(long, global = true)]
    no_zenoh: bool,
    /// Zenoh mode: router, peer or client [default: router]
    #[arg(long, env = "WAYFINDER_ZENOH_MODE", global = true)]
    zenoh_mode: Option<String>,
    /// Zenoh endpoint to listen on (repeatable) [default: tcp/127.0.0.1:7447]
    #[arg(long = "zenoh-listen", global = true)]
    zenoh_listen: Vec<String>,
    /// Zenoh router to connect to (repeatable)
    #[arg(long = "zenoh-connect", global = true)]
    zenoh_connect: Vec<String>,
    /// A Zenoh configuration file (JSON5); the flags above override it
    #[arg(long, global = true)]
    zenoh_config: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Serve HTTP (the default)
    Serve,
    /// API tokens
    #[command(subcommand)]
    Token(TokenCommand),
    /// Publish a building file (wayfinder-building/1 JSON, or a sample:
    /// office, mobility-course) into the database; a building of the same
    /// name is replaced, keeping its id. Prints the building's id.
    Import {
        /// The file, or a sample's name
        building: String,
        /// Keep it off the public catalogue (tokens only)
        #[arg(long)]
        private: bool,
    },
}

#[derive(Debug, Subcommand)]
enum TokenCommand {
    /// Make a token and print it once (its last line of output); only its
    /// hash is stored
    Create {
        /// admin, manager or device
        #[arg(long, value_parser = parse_role)]
        role: Role,
        /// A building a manager token may change (repeatable); the building
        /// need not exist yet
        #[arg(long = "building")]
        buildings: Vec<String>,
        /// A note on who holds it
        #[arg(long)]
        label: Option<String>,
    },
    /// Revoke a token by id
    Revoke {
        /// The id `create` printed
        id: i64,
    },
}

fn parse_role(text: &str) -> Result<Role, String> {
    Role::parse(text)
        .ok_or_else(|| format!("unknown role \"{text}\": use admin, manager or device"))
}

#[tokio::main]
async fn main() -> Result<()> {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let config = Given {
        db: cli.serve.db,
        http: cli.serve.http,
        config_file: cli.serve.config,
        admin_token: std::env::var("WAYFINDER_ADMIN_TOKEN").ok(),
        no_zenoh: cli.serve.no_zenoh,
        zenoh_mode: cli.serve.zenoh_mode,
        zenoh_listen: cli.serve.zenoh_listen,
        zenoh_connect: cli.serve.zenoh_connect,
        zenoh_config: cli.serve.zenoh_config,
    }
    .resolve()?;
    match cli.command {
        None | Some(Command::Serve) => {
            let shutdown = async {
                shutdown_signal().await;
                tracing::info!("shutting down: finishing requests in flight");
            };
            wayfinder_server::run(config, shutdown).await
        }
        Some(Command::Import { building, private }) => {
            let doc = read_building(&building)?;
            let store = open_store(&config.db).await?;
            let imported = store.import(&doc, &[]).await;
            let imported = match imported {
                Ok(i) => i,
                Err(e) => {
                    store.close().await;
                    return Err(anyhow::Error::from(e).context(format!("cannot import {building}")));
                }
            };
            if private {
                let patch = wayfinder_api::catalog::BuildingPatch {
                    public: Some(false),
                    ..Default::default()
                };
                store.patch_building(imported.building.id, &patch).await?;
            }
            eprintln!(
                "{} \"{}\" (id {}): {} POIs on {} levels{}",
                if imported.replaced {
                    "replaced"
                } else {
                    "imported"
                },
                imported.building.name,
                imported.building.id,
                imported.building.poi_count,
                imported.building.levels.len(),
                if private { ", private" } else { "" }
            );
            println!("{}", imported.building.id);
            store.close().await;
            Ok(())
        }
        Some(Command::Token(cmd)) => {
            let store = open_store(&config.db).await?;
            match cmd {
                TokenCommand::Create {
                    role,
                    buildings,
                    label,
                } => {
                    let (token, id) = store
                        .create_token(role, &buildings, label.as_deref())
                        .await?;
                    eprintln!(
                        "token {id} ({}{}): keep it safe, it is shown only this once",
                        role.as_str(),
                        if buildings.is_empty() {
                            String::new()
                        } else {
                            format!(" of {}", buildings.join(", "))
                        }
                    );
                    println!("{token}");
                }
                TokenCommand::Revoke { id } => {
                    store.revoke_token(id).await?;
                    println!("token {id} revoked");
                }
            }
            store.close().await;
            Ok(())
        }
    }
}

async fn open_store(db: &str) -> Result<Store> {
    Store::open(db)
        .await
        .with_context(|| format!("cannot open the database {}", wayfinder_server::redact(db)))
}

/// A building file, or a sample by name.
fn read_building(arg: &str) -> Result<wayfinder_api::Building> {
    let path = std::path::Path::new(arg);
    let text = if path.exists() {
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?
    } else if let Some((_, text)) = wayfinder_api::samples::ALL.iter().find(|(n, _)| *n == arg) {
        text.to_string()
    } else {
        anyhow::bail!(
            "{arg}: no such file, and not a sample ({})",
            wayfinder_api::samples::ALL.map(|(n, _)| n).join(", ")
        );
    };
    wayfinder_api::Building::from_json(&text)
        .with_context(|| format!("{arg} is not a valid building file"))
}

/// Ctrl-C or SIGTERM (systemd, containers).
async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {}
        () = term => {}
    }
}
