//! Sample buildings written for this project, embedded so every binary and
//! test can use them from any working directory.
//!
//! - [`OFFICE`]: an office floor like Fig. 9 of Lee & Medioni (rooms along a
//!   corridor, printer room, kitchen with fridge, cubicles, tables, chairs and
//!   head-level overhangs that are not on the floor plan).
//! - [`MOBILITY_COURSE`]: a course like Section 4.2 (about 25 m, three sharp
//!   curves, narrowest corridor 0.9 m clear, doors and chairs).

use crate::building::{Building, BuildingError};

/// The office floor, as JSON text (`api/buildings/office.json`).
pub const OFFICE: &str = include_str!("../buildings/office.json");
/// The mobility course, as JSON text (`api/buildings/mobility-course.json`).
pub const MOBILITY_COURSE: &str = include_str!("../buildings/mobility-course.json");

/// Every sample, by a short name usable on the command line.
pub const ALL: [(&str, &str); 2] = [("office", OFFICE), ("mobility-course", MOBILITY_COURSE)];

/// Parses a sample by its short name (`office`, `mobility-course`).
pub fn load(name: &str) -> Option<Result<Building, BuildingError>> {
    ALL.iter()
        .find(|(n, _)| *n == name)
        .map(|(_, json)| Building::from_json(json))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_sample_parses_and_validates() {
        for (name, json) in ALL {
            let b = Building::from_json(json).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(!b.pois.is_empty(), "{name} has POIs");
        }
    }

    #[test]
    fn office_has_the_papers_pois_and_overhangs() {
        let b = Building::from_json(OFFICE).expect("office parses");
        assert!(b.find_poi("Room 101C").is_some());
        assert!(b.find_poi("printer room").is_some());
        let overhangs = b.levels[0]
            .clutter
            .iter()
            .filter(|c| c.min[2] > 1.0 && c.min[2] < 1.8)
            .count();
        assert!(
            overhangs >= 2,
            "office has {overhangs} head-level overhangs"
        );
    }
}
