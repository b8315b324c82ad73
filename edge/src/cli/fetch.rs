//! `wayfinder-edge fetch`: download a building's POIs and shared map over
//! Zenoh to a folder, for inspection and offline use.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;

use crate::sync::{BuildingChoice, connect, fetch};

/// `fetch` arguments.
#[derive(Debug, Args)]
pub struct FetchArgs {
    /// A Zenoh router of the building servers, e.g. tcp/10.0.0.2:7447 (repeatable: the first that answers)
    #[arg(long = "zenoh", required = true)]
    pub zenoh: Vec<String>,
    /// The building's name (partial, any case)
    #[arg(long, conflicts_with = "near", required_unless_present = "near")]
    pub building: Option<String>,
    /// The nearest building to a GPS position: LAT,LON in degrees
    #[arg(long, value_name = "LAT,LON")]
    pub near: Option<String>,
    /// Search radius for --near, m
    #[arg(long, default_value_t = 1000.0)]
    pub radius_m: f64,
    /// Folder to write (building.json, pois.json, level_N.tiles, fetch.json); a folder holding the building already gets only newer tiles
    #[arg(long)]
    pub out: PathBuf,
}

fn parse_near(text: &str) -> Result<(f64, f64)> {
    let (lat, lon) = text
        .split_once(',')
        .with_context(|| format!("--near {text}: expected LAT,LON, e.g. 34.0205,-118.2856"))?;
    let (lat, lon): (f64, f64) = (
        lat.trim()
            .parse()
            .with_context(|| format!("--near: latitude \"{lat}\" is not a number"))?,
        lon.trim()
            .parse()
            .with_context(|| format!("--near: longitude \"{lon}\" is not a number"))?,
    );
    let inside = lat.is_finite()
        && (-90.0..=90.0).contains(&lat)
        && lon.is_finite()
        && (-180.0..=180.0).contains(&lon);
    if !inside {
        bail!("--near {text}: latitude must lie in -90..=90 and longitude in -180..=180");
    }
    Ok((lat, lon))
}

/// Runs `fetch`.
pub fn run(a: FetchArgs) -> Result<()> {
    let choice = match (&a.building, &a.near) {
        (Some(name), None) => BuildingChoice::Name(name.clone()),
        (None, Some(near)) => {
            let (lat, lon) = parse_near(near)?;
            BuildingChoice::Near {
                lat,
                lon,
                radius_m: a.radius_m,
            }
        }
        _ => bail!("give --building NAME or --near LAT,LON"),
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    let fetched = runtime.block_on(async {
        let session = connect(&a.zenoh).await?;
        let fetched = fetch(&session, &a.zenoh, &choice, &a.out).await;
        let _ = session.close().await;
        fetched
    })?;
    let tiles: usize = fetched.levels.iter().map(|l| l.tiles).sum();
    let downloaded: usize = fetched.levels.iter().map(|l| l.downloaded).sum();
    println!(
        "{} (id {}): {} POIs, {} levels, {tiles} map tiles ({downloaded} downloaded, the rest up to date) in {:.0} ms -> {}",
        fetched.name,
        fetched.building_id,
        fetched.pois,
        fetched.levels.len(),
        fetched.elapsed_ms,
        fetched.out.display()
    );
    Ok(())
}
