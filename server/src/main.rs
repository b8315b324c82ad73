//! `wayfinder-server`: parses the command line, sets up logging and serves.

use std::net::SocketAddr;

use clap::Parser;

/// The Wayfinder building server.
#[derive(Debug, Parser)]
#[command(name = "wayfinder-server", version, about)]
struct Cli {
    /// HTTP listen address.
    #[arg(long, env = "WAYFINDER_HTTP", default_value = "127.0.0.1:8080")]
    http: SocketAddr,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    let shutdown = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    wayfinder_server::run(cli.http, shutdown).await
}
