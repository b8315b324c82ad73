//! The haptic cues of the paper's Section 3.5, with their wire values and
//! motor masks from `shared/spec/vest-protocol.md`.

use serde::{Deserialize, Serialize};

/// What the vest tells the user to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cue {
    /// Walk straight ahead (all motors off).
    Straight,
    /// Proximity alert, or the system is unsure: stop and scan (all on).
    StopScan,
    /// Turn left on the spot (top-left motor).
    TurnLeft,
    /// Turn right on the spot (top-right motor).
    TurnRight,
    /// At the destination (bottom motors, pulsed by the vest).
    Arrived,
}

impl Cue {
    /// Every cue, in wire-value order.
    pub const ALL: [Cue; 5] = [
        Cue::Straight,
        Cue::StopScan,
        Cue::TurnLeft,
        Cue::TurnRight,
        Cue::Arrived,
    ];

    /// The `cue` byte of a CUE frame.
    pub fn wire_value(self) -> u8 {
        match self {
            Cue::Straight => 0,
            Cue::StopScan => 1,
            Cue::TurnLeft => 2,
            Cue::TurnRight => 3,
            Cue::Arrived => 4,
        }
    }

    /// The cue of a `cue` byte, if it is one.
    pub fn from_wire(value: u8) -> Option<Cue> {
        Cue::ALL.get(value as usize).copied()
    }

    /// The `motors` bit mask (bit 0 top-left, 1 top-right, 2 bottom-left,
    /// 3 bottom-right).
    pub fn motors(self) -> u8 {
        match self {
            Cue::Straight => 0x00,
            Cue::StopScan => 0x0F,
            Cue::TurnLeft => 0x01,
            Cue::TurnRight => 0x02,
            Cue::Arrived => 0x0C,
        }
    }

    /// Words a phone can speak.
    pub fn spoken(self) -> &'static str {
        match self {
            Cue::Straight => "Straight",
            Cue::StopScan => "Stop and scan",
            Cue::TurnLeft => "Turn left",
            Cue::TurnRight => "Turn right",
            Cue::Arrived => "Arrived",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wire_values_and_motors_follow_the_vest_spec() {
        let table: Vec<(u8, u8)> = Cue::ALL
            .iter()
            .map(|c| (c.wire_value(), c.motors()))
            .collect();
        assert_eq!(
            table,
            [(0, 0x00), (1, 0x0F), (2, 0x01), (3, 0x02), (4, 0x0C)]
        );
        for c in Cue::ALL {
            assert_eq!(Cue::from_wire(c.wire_value()), Some(c));
        }
        assert_eq!(Cue::from_wire(5), None);
    }
}
