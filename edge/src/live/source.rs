//! Where the live wearable's frames come from. A [`Source`] guides one
//! trip: it feeds its frames through the pipeline toward the destination,
//! hands each cue to the [`Companions`]' cue output (which paces it to the
//! wall clock and drives the vest), reports every frame to the observer,
//! and stops when the observer says so.
//!
//! - [`SimSource`]: the simulator. The walker stands at the start POI when
//!   a navigation starts and then moves on the cues it feels.
//! - [`TumSource`]: a recorded TUM RGB-D sequence with its IMU (one
//!   written by `record`), replayed at its own timestamps; nobody walks,
//!   so the cues describe what the recorded person should have done.
//!
//! A camera driver plugs in as another `Source`: read frames and IMU
//! samples from the device, initialise as [`TumSource`] does, and step the
//! [`Navigator`] on each frame.

use std::ops::ControlFlow;
use std::path::PathBuf;

use anyhow::{Result, bail};
use nalgebra::Vector2;
use wayfinder_api::building::Building;
use wayfinder_api::catalog::{BuildingRecord, PoiRecord};

use crate::navigator::{Navigator, NavigatorConfig};
use crate::sim::closed_loop::{self, Companions, Faults, SimulateOptions, TraceFrame, WalkFrame};

/// One navigation: a building, where the user is, where they go.
#[derive(Debug, Clone)]
pub struct Trip {
    /// The building.
    pub building: BuildingRecord,
    /// The start POI.
    pub from: PoiRecord,
    /// The destination POI.
    pub to: PoiRecord,
}

/// How a trip ended.
pub struct TripOutcome {
    /// The system said Arrived and the user stopped (the simulator's report
    /// also says whether that was truly within 0.5 m of the goal).
    pub arrived: bool,
    /// Why it ended, in words.
    pub ended: String,
    /// The trip's report (JSON; the simulator's is `simulate`'s).
    pub report: serde_json::Value,
    /// The final map with the walk, like the paper's Fig. 12.
    pub map: Option<image::RgbImage>,
    /// The pipeline at the end (its map), for the shared-map link.
    pub navigator: Option<Navigator>,
}

/// A source of frames that can guide trips.
pub trait Source: Send {
    /// What it is, e.g. `sim:office` (status and logs).
    fn describe(&self) -> String;
    /// The only building it can guide in (the simulator's), if it is
    /// bound to one.
    fn only_building(&self) -> Option<&str>;
    /// Guides `trip`.
    fn guide(&mut self, trip: &Trip, companions: Companions<'_>) -> Result<TripOutcome>;
}

/// The simulator as a source: the building's scene rendered around a
/// walker who follows the cues.
pub struct SimSource {
    building: Building,
    label: String,
    seed: u64,
    faults: Faults,
}

impl SimSource {
    /// The simulator in `building`; each trip takes the next seed from
    /// `seed`. `label` names the file it came from.
    pub fn new(building: Building, label: &str, seed: u64, faults: Faults) -> SimSource {
        SimSource {
            building,
            label: label.to_string(),
            seed,
            faults,
        }
    }
}

impl Source for SimSource {
    fn describe(&self) -> String {
        format!("sim:{}", self.label)
    }

    fn only_building(&self) -> Option<&str> {
        Some(&self.building.name)
    }

    fn guide(&mut self, trip: &Trip, companions: Companions<'_>) -> Result<TripOutcome> {
        let level = crate::cli::level_scene(&self.building, Some(trip.from.level))?;
        let opts = SimulateOptions {
            seed: self.seed,
            faults: self.faults,
            ..SimulateOptions::default()
        };
        self.seed += 1;
        let sim = closed_loop::simulate(
            &self.building.name,
            self.building.north_deg,
            &level,
            (&trip.from.name, Vector2::from(trip.from.at)),
            (&trip.to.name, Vector2::from(trip.to.at)),
            &opts,
            companions,
            &mut |_, _| {},
        )?;
        let map = sim.navigator.as_ref().map(|nav| {
            closed_loop::map_picture(
                nav,
                &sim.report.trace,
                Vector2::from(trip.from.at),
                Vector2::from(trip.to.at),
            )
        });
        let mut report = serde_json::to_value(&sim.report)?;
        if let Some(obj) = report.as_object_mut() {
            obj.remove("trace");
        }
        Ok(TripOutcome {
            // The wearable's own verdict; the report says how far from the
            // goal the walker truly stopped.
            arrived: sim.report.ended == "arrived",
            ended: sim.report.ended.clone(),
            report,
            map,
            navigator: sim.navigator,
        })
    }
}

/// A recorded TUM RGB-D sequence (with IMU) as a source.
pub struct TumSource {
    dir: PathBuf,
    seq: crate::tum::Sequence,
    k: crate::camera::Intrinsics,
    depth_scale: f64,
}

impl TumSource {
    /// Opens the sequence in `dir` (intrinsics from its camera.json, else fr1).
    pub fn open(dir: &std::path::Path) -> Result<TumSource> {
        let seq = crate::tum::Sequence::open(dir)?;
        if seq.frames.is_empty() {
            bail!("{} holds no frames", dir.display());
        }
        if seq.accelerometer.is_empty() || seq.magnetometer.is_empty() {
            bail!(
                "{} has no accelerometer or magnetometer samples: the wearable cannot find up and north (record one with `record`)",
                dir.display()
            );
        }
        let k = crate::cli::sequence_intrinsics(None, &seq)?;
        let depth_scale = seq.camera.map(|c| c.depth_scale).unwrap_or(5000.0);
        Ok(TumSource {
            dir: dir.to_path_buf(),
            seq,
            k,
            depth_scale,
        })
    }
}

impl Source for TumSource {
    fn describe(&self) -> String {
        format!("tum:{}", self.dir.display())
    }

    fn only_building(&self) -> Option<&str> {
        None
    }

    fn guide(&mut self, trip: &Trip, companions: Companions<'_>) -> Result<TripOutcome> {
        let Companions {
            mut share,
            vest,
            mut observer,
        } = companions;
        let Some(level) = trip
            .building
            .levels
            .iter()
            .find(|l| l.level == trip.from.level)
        else {
            bail!(
                "building {} has no level {}",
                trip.building.name,
                trip.from.level
            );
        };
        let (init, first) = crate::cli::initialise_sequence(
            &self.seq,
            &self.k,
            self.depth_scale,
            trip.building.north_deg,
            Vector2::from(trip.from.at),
        )?;
        let mut nav = Navigator::new(
            NavigatorConfig::default(),
            self.k,
            level.size,
            init.world_from_camera,
        );
        nav.set_goal(Vector2::from(trip.to.at));
        if let Some(s) = share.as_deref_mut() {
            s.prior(&mut nav);
        }
        let mut vest = vest;
        let mut trace = Vec::with_capacity(self.seq.frames.len());
        let mut ended = String::from("end of the recording");
        let mut arrived = false;
        let mut walked = 0.0;
        let mut last_xy: Option<Vector2<f64>> = None;
        crate::replay::navigate(
            &self.seq,
            &self.k,
            self.depth_scale,
            first,
            &mut nav,
            &mut |t, out, nav| {
                let felt = match vest.as_deref_mut() {
                    Some(v) => v.deliver(t, out.cue),
                    None => out.cue,
                };
                let xy = out.pose.translation.vector.xy();
                walked += last_xy.map_or(0.0, |l| (xy - l).norm());
                last_xy = Some(xy);
                trace.push(TraceFrame::unwalked(t, out));
                if let Some(o) = observer.as_deref_mut()
                    && o.frame(&WalkFrame { t_s: t, out, felt }).is_break()
                {
                    ended = "stopped".into();
                    return ControlFlow::Break(());
                }
                if let Some(s) = share.as_deref_mut() {
                    s.exchange(t, nav);
                }
                if out.cue == wayfinder_api::Cue::Arrived {
                    arrived = true;
                    ended = "arrived".into();
                    return ControlFlow::Break(());
                }
                ControlFlow::Continue(())
            },
        )?;
        let map = closed_loop::map_picture(
            &nav,
            &trace,
            Vector2::from(trip.from.at),
            Vector2::from(trip.to.at),
        );
        let lost = trace
            .iter()
            .filter(|f| f.tracking == crate::odometry::TrackingState::Lost)
            .count();
        let report = serde_json::json!({
            "source": self.describe(),
            "from": trip.from.name,
            "to": trip.to.name,
            "frames": trace.len(),
            "lost_frames": lost,
            "ended": ended,
            "arrived": arrived,
            "estimated_path_m": walked,
        });
        Ok(TripOutcome {
            arrived,
            ended,
            report,
            map: Some(map),
            navigator: Some(nav),
        })
    }
}
