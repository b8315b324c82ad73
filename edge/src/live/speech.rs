//! The words the phone speaks: one short message per change of what the
//! user feels, and why. Plain words, the action first.

use std::borrow::Cow;

use wayfinder_api::Cue;

use crate::guidance::StopReason;

/// Why the user feels what they feel (the cue given and, for Stop & Scan,
/// the reason, including the wearable's own faults).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Said {
    /// A cue of the pipeline.
    Cue(Cue, Option<StopReason>),
    /// The vest is not connected: the user gets Stop & Scan.
    VestDown,
    /// Initialising: the floor or the IMU is not usable yet.
    LookAround,
    /// Stop & Scan for [`HELP_AFTER_S`] without a way on.
    AskForHelp,
}

/// Stop & Scan this long without a way on, s, and the phone asks the user
/// to get help (said once per stop).
pub const HELP_AFTER_S: f64 = 20.0;

/// The message for `said`; `to` names the destination. Only the arrival
/// names it; every other message is a constant (no allocation while
/// guiding).
pub fn message(said: Said, to: &str) -> Cow<'static, str> {
    match said {
        Said::Cue(Cue::Straight, _) => "Go straight".into(),
        Said::Cue(Cue::TurnLeft, _) => "Turn left".into(),
        Said::Cue(Cue::TurnRight, _) => "Turn right".into(),
        Said::Cue(Cue::Arrived, _) => format!("Arrived at {to}").into(),
        Said::Cue(Cue::StopScan, reason) => match reason {
            Some(StopReason::TrackingLost) => "Tracking lost, please stand still".into(),
            Some(StopReason::ObstacleAhead) => "Obstacle ahead, stop and scan".into(),
            Some(StopReason::NoPath) => "No way found, stop and scan".into(),
            Some(StopReason::MapUnknownAhead) => {
                "Way ahead not seen yet, stop and scan slowly".into()
            }
            Some(StopReason::NoGoal) => "No destination set, please stop".into(),
            Some(StopReason::SharpTurn) => "Sharp turn, stop and then turn".into(),
            None => "Stop and scan".into(),
        },
        Said::VestDown => "Vest disconnected, please stop".into(),
        Said::LookAround => "Starting: look slowly left and right at the floor".into(),
        Said::AskForHelp => "Still no safe way on. Please ask someone nearby for help".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stop_says_stop_and_the_destination_is_named() {
        for r in StopReason::ALL {
            let m = message(Said::Cue(Cue::StopScan, Some(r)), "Kitchen").to_lowercase();
            assert!(
                m.contains("stop") || m.contains("stand still"),
                "{r:?}: {m}"
            );
        }
        assert_eq!(
            message(Said::Cue(Cue::Arrived, None), "Printer room"),
            "Arrived at Printer room"
        );
        assert!(message(Said::VestDown, "x").contains("stop"));
    }
}
