//! `run` (the live wearable: a frame source, the phone API, the vest, the
//! servers) and `demo` (the whole system on one machine: a building server
//! with its SQLite database and Zenoh router, the sample office imported,
//! a simulated wearable that downloads it and guides its walker from Room
//! 101C to the printer room).

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;

use super::load_building;
use super::navigation::FaultArgs;
use crate::live::catalogue::{BuildingRef, Catalogue};
use crate::live::engine::{NavigationRequest, Wearable, WearableConfig};
use crate::live::source::{SimSource, Source, TumSource};
use crate::live::status::{Event, NavState};
use crate::sync::{BuildingChoice, connect_within, fetch};

/// `run` arguments.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Where frames come from: sim:BUILDING (a building file or sample; a simulated walker follows the cues) or tum:DIR (a recorded sequence with IMU, replayed in real time).
    #[arg(long)]
    source: String,
    /// The haptic vest's serial port (e.g. /dev/ttyACM0, or a `vest-emulator --pty`).
    #[arg(long)]
    vest: Option<String>,
    /// Building servers: a Zenoh router endpoint, e.g. tcp/10.0.0.2:7447 (repeatable). Without: the building of --source sim: (or --building) only.
    #[arg(long = "zenoh")]
    zenoh: Vec<String>,
    /// The phone API's address.
    #[arg(long, default_value = "127.0.0.1:8081")]
    http: SocketAddr,
    /// For a tum: source without servers: the building (file or sample) the recording was made in.
    #[arg(long)]
    building: Option<String>,
    /// Cache of buildings and shared maps (a folder per building): used offline.
    #[arg(long, default_value = "wayfinder-cache")]
    cache: PathBuf,
    /// This wearable's id in the shared map's keys.
    #[arg(long, default_value = "wearable")]
    device_id: String,
    /// Source seconds per wall-clock second (1: real time).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Write each trip's report and map picture here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seed of the simulator's first trip (then one more per trip).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Faults (sim: source).
    #[command(flatten)]
    faults: FaultArgs,
}

/// `demo` arguments.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "wayfinder-out/demo")]
    out: PathBuf,
    /// Simulated seconds per wall-clock second.
    #[arg(long, default_value_t = 2.0)]
    speed: f64,
    /// Where the walker starts.
    #[arg(long, default_value = "Room 101C")]
    from: String,
    /// Where it goes.
    #[arg(long, default_value = "printer")]
    to: String,
    /// The phone API's address (a free port if this one is taken).
    #[arg(long, default_value = "127.0.0.1:8081")]
    http: SocketAddr,
}

fn source_of(
    spec: &str,
    a: &RunArgs,
) -> Result<(Box<dyn Source>, Option<wayfinder_api::Building>)> {
    if let Some(file) = spec.strip_prefix("sim:") {
        let building = load_building(file)?;
        let source = SimSource::new(building.clone(), file, a.seed, a.faults.faults());
        Ok((Box::new(source), Some(building)))
    } else if let Some(dir) = spec.strip_prefix("tum:") {
        if a.faults.faults().any() {
            bail!("faults are injected into sim: sources only");
        }
        let source = TumSource::open(Path::new(dir))?;
        let building = a.building.as_deref().map(load_building).transpose()?;
        Ok((Box::new(source), building))
    } else {
        bail!("--source {spec}: use sim:BUILDING_FILE or tum:DIR");
    }
}

/// `run`.
pub fn run(a: RunArgs) -> Result<()> {
    if !(a.speed > 0.0 && a.speed.is_finite()) {
        bail!("--speed must be more than 0");
    }
    let (source, building) = source_of(&a.source, &a)?;
    let catalogue = if !a.zenoh.is_empty() {
        Catalogue::servers(a.zenoh.clone(), a.cache.clone())
    } else {
        match &building {
            Some(b) => Catalogue::local(b),
            None => bail!("a tum: source needs --zenoh (the building servers) or --building"),
        }
    };
    let runtime = tokio::runtime::Runtime::new()?;
    let _guard = runtime.enter();
    let wearable = Wearable::start(
        source,
        WearableConfig {
            catalogue,
            vest: a.vest.clone(),
            device_id: a.device_id.clone(),
            speed: a.speed,
            out: a.out.clone(),
            share_map: !a.zenoh.is_empty(),
        },
    );
    let status = wearable.status();
    let mut events = wearable.subscribe();
    runtime.block_on(async move {
        let printer = tokio::spawn(async move {
            while let Ok(e) = events.recv().await {
                if let Event::Message { text } = e {
                    println!("{text}");
                }
            }
        });
        let listener = crate::live::phone::bind(a.http).await?;
        println!(
            "Wayfinder wearable: frames from {}; phone page and API at http://{}/ (Ctrl-C to stop)",
            status.source,
            listener.local_addr()?
        );
        let served = crate::live::phone::serve(wearable, listener, async {
            let _ = tokio::signal::ctrl_c().await;
        })
        .await;
        printer.abort();
        served
    })
}

/// The server binary: beside this one, else built with cargo (the first
/// `demo` after a clone).
fn server_binary() -> Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let dir = exe.parent().context("the binary's folder")?;
    let beside = dir.join(format!("wayfinder-server{}", std::env::consts::EXE_SUFFIX));
    if beside.exists() {
        return Ok(beside);
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .context("workspace")?;
    let release = dir.file_name().is_some_and(|n| n == "release");
    println!("  building the server (first demo only; a few minutes on 2 cores) ...");
    let mut cmd = Command::new(&cargo);
    cmd.current_dir(workspace).args([
        "build",
        "--quiet",
        "--package",
        "wayfinder-server",
        "--bin",
        "wayfinder-server",
    ]);
    if release {
        cmd.arg("--release");
    }
    let ok = cmd
        .status()
        .with_context(|| format!("cannot run {cargo}"))?
        .success();
    let built = workspace
        .join("target")
        .join(if release { "release" } else { "debug" })
        .join(beside.file_name().context("name")?);
    match [beside, built].into_iter().find(|p| p.exists()) {
        Some(found) if ok => Ok(found),
        _ => bail!(
            "could not build the server; build it with `cargo build --release --workspace` and run the demo again"
        ),
    }
}

fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// The server process; killed when dropped.
struct ServerProcess(Child);

impl Drop for ServerProcess {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `demo`.
pub fn demo(a: DemoArgs) -> Result<()> {
    let started = Instant::now();
    let out = &a.out;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let building = load_building("office")?;
    println!(
        "Wayfinder demo: a building server, a wearable and a simulated walker on this machine."
    );
    let server = server_binary()?;
    let db = format!("sqlite://{}", out.join("server.db").display());
    let imported = Command::new(&server)
        .args(["--db", &db, "import", "office"])
        .stderr(Stdio::inherit())
        .output()
        .with_context(|| format!("cannot run {}", server.display()))?;
    if !imported.status.success() {
        bail!("the server could not import the sample office");
    }
    let (http_port, zenoh_port) = (free_port()?, free_port()?);
    let zenoh_ep = format!("tcp/127.0.0.1:{zenoh_port}");
    let log = std::fs::File::create(out.join("server.log"))?;
    let _server = ServerProcess(
        Command::new(&server)
            .args([
                "--db",
                &db,
                "--http",
                &format!("127.0.0.1:{http_port}"),
                "--zenoh-listen",
                &zenoh_ep,
                "serve",
            ])
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .with_context(|| format!("cannot start {}", server.display()))?,
    );
    println!(
        "  1. server: SQLite {} with the sample office ({} POIs), HTTP on 127.0.0.1:{http_port}, Zenoh on {zenoh_ep} (log: {})",
        out.join("server.db").display(),
        building.pois.len(),
        out.join("server.log").display()
    );
    let cache = out.join("cache");
    let runtime = tokio::runtime::Runtime::new()?;
    let _guard = runtime.enter();
    let endpoints = vec![zenoh_ep.clone()];
    let source = SimSource::new(building.clone(), "office", 1, Default::default());
    let wearable = Wearable::start(
        Box::new(source),
        WearableConfig {
            catalogue: Catalogue::servers(endpoints.clone(), cache.clone()),
            vest: None,
            device_id: "demo-wearable".into(),
            speed: a.speed,
            out: Some(out.clone()),
            share_map: true,
        },
    );
    let fetched = runtime.block_on(async {
        let session = connect_within(&endpoints, Duration::from_secs(20)).await?;
        // The server's queryables come up just after its router.
        let deadline = Instant::now() + Duration::from_secs(20);
        let choice = BuildingChoice::Name(building.name.clone());
        let found = loop {
            match wearable
                .catalogue()
                .building(&BuildingRef::Name(building.name.clone()))
                .await
            {
                Ok(f) if !f.offline => break f.value,
                Ok(_) | Err(_) if Instant::now() < deadline => {
                    tokio::time::sleep(Duration::from_millis(200)).await;
                }
                Ok(_) => bail!("the server did not answer"),
                Err(e) => bail!("the server did not answer: {}", e.message),
            }
        };
        let folder = crate::sync::cache::BuildingCache::under(&cache, found.id);
        fetch(&session, &endpoints, &choice, folder.dir()).await
    })?;
    println!(
        "  2. wearable arrives: downloaded \"{}\" (id {}): {} POIs, {} shared-map tiles, in {:.0} ms, to {}",
        fetched.name,
        fetched.building_id,
        fetched.pois,
        fetched.levels.iter().map(|l| l.tiles).sum::<usize>(),
        fetched.elapsed_ms,
        fetched.out.display()
    );
    let listener = runtime.block_on(async {
        match crate::live::phone::bind(a.http).await {
            Ok(l) => Ok(l),
            Err(_) => crate::live::phone::bind(([127, 0, 0, 1], 0).into()).await,
        }
    })?;
    let phone_at = listener.local_addr()?;
    runtime.spawn(crate::live::phone::serve(
        wearable.clone(),
        listener,
        std::future::pending(),
    ));
    println!("  3. phone page and API: http://{phone_at}/ (open it while the demo runs)");

    // The phone asks, as the paper's user did: to the printer room from Room 101C.
    let mut events = wearable.subscribe();
    let request = NavigationRequest {
        building: Some(BuildingRef::Name(building.name.clone())),
        from: a.from.clone(),
        to: a.to.clone(),
    };
    let status = runtime
        .block_on(wearable.navigate(&request))
        .map_err(|r| anyhow::anyhow!("{}", r.message))?;
    println!(
        "  4. navigation from {} to {} (simulated at {}x real time); what the phone hears:",
        status.from.as_deref().unwrap_or("?"),
        status.to.as_deref().unwrap_or("?"),
        a.speed
    );
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("     {spinner} {msg}").expect("valid template"),
    );
    bar.enable_steady_tick(Duration::from_millis(120));
    let end = runtime.block_on(async {
        let mut ticker = tokio::time::interval(Duration::from_millis(250));
        loop {
            tokio::select! {
                e = events.recv() => match e {
                    Ok(Event::Message { text }) => {
                        let line = format!("     [{:5.1} s] {text}", wearable.status().elapsed_s);
                        if bar.is_hidden() {
                            println!("{line}");
                        } else {
                            bar.println(line);
                        }
                    }
                    Ok(Event::State { state }) if !state.running() => break state,
                    Ok(_) => {}
                    Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                    Err(_) => break NavState::Failed,
                },
                _ = ticker.tick() => {
                    let s = wearable.status();
                    bar.set_message(format!(
                        "{:?}: cue {}, {} to go, tracking {}",
                        s.state,
                        s.cue.map_or("-".into(), |c| format!("{c:?}")),
                        s.distance_m.map_or("?".into(), |d| format!("{d:.1} m")),
                        s.tracking.as_ref().map_or("-", |t| t.state),
                    ));
                }
            }
        }
    });
    bar.finish_and_clear();
    let finished = wearable.take_finished().context("the trip's end")?;
    let outcome = finished.outcome.map_err(|e| anyhow::anyhow!(e))?;
    let r = &outcome.report;
    let num = |k: &str| r.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
    let truly = num("final_distance_m");
    println!(
        "  5. {}: {:.1} m walked in {:.1} s (shortest {:.1} m), {} collisions, {} cue changes; pipeline {:.1} ms/frame median; {} tile updates acknowledged by the server",
        match end {
            NavState::Arrived if truly <= 0.5 => format!("arrived ({truly:.2} m from the goal)"),
            NavState::Arrived => format!(
                "the wearable said Arrived {truly:.2} m from the goal (the simulator counts arrival within 0.5 m)"
            ),
            _ => format!("did not arrive ({})", outcome.ended),
        },
        num("path_m"),
        num("time_s"),
        num("shortest_m"),
        num("collisions"),
        num("cue_changes"),
        r.pointer("/frame_ms/median")
            .and_then(|v| v.as_f64())
            .unwrap_or(f64::NAN),
        num("uploaded_tiles"),
    );
    for p in &finished.written {
        println!("     wrote {}", p.display());
    }
    println!(
        "Done in {:.0} s. The server stops now; its database stays in {}.",
        started.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}
