//! What the phone sees of the wearable: the navigation's state, the cue the
//! user feels, distance and time to go, tracking health, the vest, and the
//! events (cue changes, spoken messages) of `GET /v1/events`.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Where a navigation is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum NavState {
    /// No navigation.
    Idle,
    /// Started; finding the floor and the start pose (the user looks
    /// around).
    Initialising,
    /// Guiding.
    Navigating,
    /// The user is at the destination.
    Arrived,
    /// Stopped by the user (`DELETE /v1/navigation`).
    Stopped,
    /// Ended without arriving (the message says why).
    Failed,
}

impl NavState {
    /// Whether a navigation in this state is still running.
    pub fn running(self) -> bool {
        matches!(self, NavState::Initialising | NavState::Navigating)
    }
}

/// The cue the user feels, in the vest protocol's names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum CueName {
    /// Walk straight ahead.
    Straight,
    /// Stop and scan.
    StopScan,
    /// Turn left on the spot.
    TurnLeft,
    /// Turn right on the spot.
    TurnRight,
    /// At the destination.
    Arrived,
}

impl From<wayfinder_api::Cue> for CueName {
    fn from(c: wayfinder_api::Cue) -> CueName {
        use wayfinder_api::Cue;
        match c {
            Cue::Straight => CueName::Straight,
            Cue::StopScan => CueName::StopScan,
            Cue::TurnLeft => CueName::TurnLeft,
            Cue::TurnRight => CueName::TurnRight,
            Cue::Arrived => CueName::Arrived,
        }
    }
}

/// The visual odometry's health on the last frame.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct TrackingHealth {
    /// ok, degraded or lost.
    #[schema(value_type = String)]
    pub state: &'static str,
    /// Inliers of the last motion estimate.
    pub inliers: usize,
    /// Their mean reprojection error, pixels.
    pub reprojection_px: f64,
}

/// The vest as the wearable knows it.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct VestInfo {
    /// none (no vest configured), connected, unresponsive or gone.
    #[schema(value_type = String)]
    pub state: &'static str,
    /// Its serial port.
    pub path: Option<String>,
    /// Battery, percent (the vest's last STATUS).
    pub battery_pct: Option<u8>,
}

/// `GET /v1/navigation`. Updated on every frame without allocating.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct NavigationStatus {
    /// Where the navigation is.
    pub state: NavState,
    /// The building chosen (id on the servers; 0 for a local building file).
    pub building_id: Option<i64>,
    /// Its name.
    pub building: Option<String>,
    /// Start POI.
    pub from: Option<String>,
    /// Destination POI.
    pub to: Option<String>,
    /// The cue the user feels now.
    pub cue: Option<CueName>,
    /// Why the cue is Stop & Scan, in words.
    #[schema(value_type = Option<String>)]
    pub stop_reason: Option<Cow<'static, str>>,
    /// Distance to go along the plan, m (None: no plan yet).
    pub distance_m: Option<f64>,
    /// Time to go at the user's walking speed, s.
    pub eta_s: Option<f64>,
    /// Tracking health.
    pub tracking: Option<TrackingHealth>,
    /// The vest.
    pub vest: VestInfo,
    /// The last spoken message.
    #[schema(value_type = Option<String>)]
    pub last_message: Option<Cow<'static, str>>,
    /// Time since the navigation started, s.
    pub elapsed_s: f64,
    /// Where the frames come from (sim:FILE, tum:DIR).
    pub source: String,
    /// Whether building data came from the offline cache (server unreachable).
    pub offline: bool,
}

/// One Server-Sent Event of `GET /v1/events` (the SSE event name is
/// `kind`; the data is this JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// The cue the user feels changed.
    Cue {
        /// The new cue.
        cue: CueName,
        /// Time since the navigation started, s.
        t_s: f64,
    },
    /// A short message for the phone to speak.
    Message {
        /// The words.
        #[schema(value_type = String)]
        text: Cow<'static, str>,
    },
    /// The navigation's state changed.
    State {
        /// The new state.
        state: NavState,
    },
}

impl Event {
    /// The SSE event name.
    pub fn name(&self) -> &'static str {
        match self {
            Event::Cue { .. } => "cue",
            Event::Message { .. } => "message",
            Event::State { .. } => "state",
        }
    }
}
