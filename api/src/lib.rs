//! Wire types shared by the Wayfinder wearable (`wayfinder-edge`) and the
//! building server (`wayfinder-server`).
//!
//! - [`building`]: the building file format `wayfinder-building/1`
//!   (`shared/spec/building-format.md`), parsed and validated in full.
//! - [`catalog`]: stored buildings and POIs as the server's APIs carry them.
//! - [`cue`]: the haptic cues and their vest wire values.
//! - [`keys`]: the Zenoh key space, built in one place.
//! - [`log_odds`]: the global traversability map's cell rule (log-odds,
//!   clamped fusion, states), shared by wearable and server.
//! - [`map_tiles`]: shared maps on the wire: tiles, uploads, downloads.
//! - [`samples`]: the sample buildings shipped with the project.
//!
//! Frames and units follow the spec: metres, degrees at the file boundary,
//! building frame x east, y north, z up, origin at the GPS anchor.

pub mod building;
pub mod catalog;
pub mod cue;
pub mod keys;
pub mod log_odds;
pub mod map_tiles;
pub mod samples;

pub use building::{Building, BuildingError, Level, Poi, PoiKind};
pub use cue::Cue;
pub use log_odds::{CellState, FusionRule, LogOdds};
