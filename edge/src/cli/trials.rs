//! `trials`: many closed-loop runs (start/goal pairs x seeds x guides, per
//! building) on every core, with the summary tables of the paper's Section 4
//! against issue 4's targets.
//!
//! Results go to `--out`: `trials.jsonl` (one row per run, appended as runs
//! finish, so an interrupted batch resumes where it stopped), `summary.md`
//! and `summary.json`; with `--maps`, a map picture per run; with
//! `--reports`, each run's whole report with its trace.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use nalgebra::Vector2;

use super::navigation::{GuideArg, PlanningArgs, PoseArg};
use super::{level_scene, load_building};
use crate::sim::closed_loop::{self, PoseSource, SimulateOptions};
use crate::sim::trials::{self, TrialRow, TrialSpec};

/// `trials` arguments.
#[derive(Debug, Args)]
pub struct TrialsArgs {
    /// Building files or built-in samples (repeatable).
    #[arg(long = "building", default_values = ["office", "mobility-course"])]
    buildings: Vec<String>,
    /// Start/goal pairs per building (fewer if the building has fewer).
    #[arg(long, default_value_t = 20)]
    pairs: usize,
    /// Seeds per pair: 1 to N.
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Guides to run (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "system,cane")]
    guide: Vec<GuideArg>,
    /// Pose source.
    #[arg(long, value_enum, default_value = "estimated")]
    pose: PoseArg,
    /// Runs at a time (default: one per core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Folder of the results.
    #[arg(long, default_value = "trials")]
    out: PathBuf,
    /// Also write a map picture per run (map-BUILDING-FROM-TO-GUIDE-SEED.png).
    #[arg(long)]
    maps: bool,
    /// Also write each run's whole report, with its frame-by-frame trace
    /// (report-BUILDING-FROM-TO-GUIDE-SEED.json), to see where and why a
    /// run collided or stopped.
    #[arg(long)]
    reports: bool,
    /// How the pipeline plans.
    #[command(flatten)]
    planning: PlanningArgs,
}

/// Runs the batch.
pub fn trials(a: TrialsArgs) -> Result<()> {
    if a.pairs == 0 || a.seeds == 0 {
        bail!("--pairs and --seeds must be at least 1");
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let jsonl = a.out.join("trials.jsonl");
    let mut rows = read_rows(&jsonl)?;
    let navigator = a.planning.navigator();
    // Resuming adds runs to the same summary: they must be the same pipeline.
    if let Some(r) = rows
        .iter()
        .find(|r| r.plan_work_per_frame != navigator.plan_work_per_frame)
    {
        bail!(
            "{} holds runs made with --plan-work-per-frame {} ({} -> {}), this batch plans with {}: use another --out",
            jsonl.display(),
            r.plan_work_per_frame.unwrap_or(0),
            r.spec.from,
            r.spec.to,
            navigator.plan_work_per_frame.unwrap_or(0)
        );
    }
    let jobs = a.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let pose: PoseSource = a.pose.into();
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&jsonl)
        .with_context(|| format!("cannot write {}", jsonl.display()))?;
    for name in &a.buildings {
        let building = load_building(name)?;
        let level = level_scene(&building, None)?;
        let level_no = building.levels[0].level;
        let pairs = trials::choose_pairs(&building, level_no, &level, a.pairs);
        let mut specs = Vec::new();
        for guide in &a.guide {
            for (from, to) in &pairs {
                for seed in 1..=a.seeds {
                    let spec = TrialSpec {
                        from: from.clone(),
                        to: to.clone(),
                        seed,
                        guide: (*guide).into(),
                        pose,
                    };
                    let done = rows
                        .iter()
                        .any(|r| r.building == building.name && r.spec == spec);
                    if !done {
                        specs.push(spec);
                    }
                }
            }
        }
        println!(
            "{}: {} pairs, {} runs to do ({} already in {}), {jobs} at a time",
            building.name,
            pairs.len(),
            specs.len(),
            pairs.len() * a.guide.len() * a.seeds as usize - specs.len(),
            jsonl.display()
        );
        let total = specs.len();
        let mut finished = 0usize;
        let base = SimulateOptions {
            keep_trace: a.maps || a.reports,
            navigator,
            ..SimulateOptions::default()
        };
        let slug = |s: &str| -> String {
            s.chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect()
        };
        trials::run_trials(
            &building,
            &level,
            &specs,
            &base,
            jobs,
            &mut |spec, result| {
                finished += 1;
                match result {
                    Ok((row, sim)) => {
                        println!(
                            "[{}/{total}] {} -> {} ({}, seed {}): {}, {} collisions, {:.1} s, x{:.2}, {:.2} m/s, {:.1} cue changes/min",
                            finished,
                            spec.from,
                            spec.to,
                            spec.guide.name(),
                            spec.seed,
                            if row.arrived {
                                "arrived"
                            } else {
                                row.ended.as_str()
                            },
                            row.collisions,
                            row.time_s,
                            row.path_ratio,
                            row.mean_speed_mps,
                            row.cue_changes_per_min,
                        );
                        let name = |kind: &str, ext: &str| {
                            a.out.join(format!(
                                "{kind}-{}-{}-{}-{}-{}.{ext}",
                                slug(&building.name),
                                slug(&spec.from),
                                slug(&spec.to),
                                spec.guide.name(),
                                spec.seed
                            ))
                        };
                        if a.reports {
                            let json = name("report", "json");
                            let written = serde_json::to_vec(&sim.report)
                                .map_err(std::io::Error::other)
                                .and_then(|bytes| std::fs::write(&json, bytes));
                            if let Err(e) = written {
                                eprintln!("cannot write {}: {e}", json.display());
                            }
                        }
                        if a.maps
                            && let (Some(nav), Some(from), Some(to)) = (
                                &sim.navigator,
                                building.find_poi(&spec.from),
                                building.find_poi(&spec.to),
                            )
                        {
                            let png = name("map", "png");
                            let picture = closed_loop::judged_map_picture(
                                nav,
                                &sim.report.trace,
                                Vector2::from(from.at),
                                Vector2::from(to.at),
                                &level,
                            );
                            if let Err(e) = picture.save(&png) {
                                eprintln!("cannot write {}: {e}", png.display());
                            }
                        }
                        let line = serde_json::to_string(&row).expect("a row serialises");
                        if let Err(e) = writeln!(file, "{line}").and_then(|_| file.flush()) {
                            eprintln!("cannot append to {}: {e}", jsonl.display());
                        }
                        rows.push(row);
                    }
                    Err(e) => eprintln!(
                        "[{}/{total}] {} -> {} ({}, seed {}) failed: {e:#}",
                        finished,
                        spec.from,
                        spec.to,
                        spec.guide.name(),
                        spec.seed
                    ),
                }
            },
        );
    }
    let summaries = trials::summarise(&rows);
    let table = trials::markdown(&summaries);
    println!("\n{table}");
    let md = a.out.join("summary.md");
    std::fs::write(&md, &table).with_context(|| format!("cannot write {}", md.display()))?;
    let json = a.out.join("summary.json");
    std::fs::write(&json, serde_json::to_string_pretty(&summaries)?)
        .with_context(|| format!("cannot write {}", json.display()))?;
    println!(
        "rows in {}, summary in {} and {}",
        jsonl.display(),
        md.display(),
        json.display()
    );
    Ok(())
}

/// The rows already in `path` (none if it does not exist).
fn read_rows(path: &std::path::Path) -> Result<Vec<TrialRow>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).with_context(|| {
                format!(
                    "{} line {}: not a trial row (delete the file to start over)",
                    path.display(),
                    i + 1
                )
            })
        })
        .collect()
}
