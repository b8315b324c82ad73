//! The building catalogue as the server's APIs carry it: stored buildings,
//! their levels and points of interest, with the ids the store gave them,
//! and the requests that change them.
//!
//! These are the JSON bodies of `/v1/buildings...` (and, in the sync issue,
//! of the Zenoh queryables). Units and frames as in the building format:
//! metres in the building frame, WGS84 degrees for `origin`.

use serde::{Deserialize, Serialize};

use crate::building::{GeoPoint, PoiKind, Wall};

/// What a spoken or typed name picks from a building search's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NamePick<'a> {
    /// The building whose name it is (any case), or the only one listed.
    One(&'a BuildingRecord),
    /// Nothing was listed.
    NoMatch,
    /// Several were listed and none is called exactly that.
    Several,
}

/// The building `name` means in `list` (a search's answer for it): the one
/// whose name equals it ignoring case, else the only one listed.
pub fn pick_by_name<'a>(list: &'a [BuildingRecord], name: &str) -> NamePick<'a> {
    let name = name.trim();
    let mut exact = list.iter().filter(|b| b.name.eq_ignore_ascii_case(name));
    match (exact.next(), exact.next(), list) {
        (Some(one), None, _) => NamePick::One(one),
        (None, _, [one]) => NamePick::One(one),
        (None, _, []) => NamePick::NoMatch,
        _ => NamePick::Several,
    }
}

/// A stored building (without its POIs, which are listed separately).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BuildingRecord {
    /// The store's id.
    pub id: i64,
    /// Unique display name.
    pub name: String,
    /// Street address.
    pub address: Option<String>,
    /// GPS position of the building frame's origin.
    pub origin: GeoPoint,
    /// Bearing of the building's +y axis, degrees clockwise from true north.
    pub north_deg: f64,
    /// Whether anyone may read it without a token.
    pub public: bool,
    /// The floors (clutter never; walls only when one building is read,
    /// not in search answers).
    pub levels: Vec<LevelRecord>,
    /// How many POIs it has.
    pub poi_count: i64,
    /// Counts every import and change of the building or its POIs.
    pub revision: i64,
    /// Distance from the searched position, m (GPS searches only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f64>,
}

/// A stored level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct LevelRecord {
    /// Level number.
    pub level: i32,
    /// Display name.
    pub name: Option<String>,
    /// Extent in x and y, m.
    pub size: [f64; 2],
    /// Ceiling height, m.
    pub ceiling: f64,
    /// The floor plan's walls (absent from search answers: read the
    /// building for them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub walls: Option<Vec<Wall>>,
}

/// A stored point of interest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct PoiRecord {
    /// The store's id.
    pub id: i64,
    /// The building's id.
    pub building_id: i64,
    /// Unique name within the building.
    pub name: String,
    /// What kind of place it is.
    pub kind: PoiKind,
    /// Its level.
    pub level: i32,
    /// Position on the level's floor, m.
    pub at: [f64; 2],
    /// Other names people use.
    pub aliases: Vec<String>,
    /// Where it came from, e.g. `osm:way/123456` (None: typed in).
    pub source: Option<String>,
    /// Licence and attribution of the source data, e.g. `ODbL (c)
    /// OpenStreetMap contributors`.
    pub licence: Option<String>,
}

/// A new or replacing POI (`POST` and `PUT /v1/buildings/{id}/pois...`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct PoiInput {
    /// Unique name within the building.
    pub name: String,
    /// What kind of place it is.
    pub kind: PoiKind,
    /// Its level (must exist).
    pub level: i32,
    /// Position on the level's floor, m (must lie inside the level).
    pub at: [f64; 2],
    /// Other names people use.
    #[serde(default)]
    pub aliases: Vec<String>,
    /// Where it came from.
    #[serde(default)]
    pub source: Option<String>,
    /// Licence and attribution of the source data.
    #[serde(default)]
    pub licence: Option<String>,
}

/// A change to a building's own fields (`PATCH /v1/buildings/{id}`); absent
/// fields stay as they are.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct BuildingPatch {
    /// New unique name.
    #[serde(default)]
    pub name: Option<String>,
    /// New address (`null` clears it: send `""`).
    #[serde(default)]
    pub address: Option<String>,
    /// New GPS anchor.
    #[serde(default)]
    pub origin: Option<GeoPoint>,
    /// New bearing of +y, degrees.
    #[serde(default)]
    pub north_deg: Option<f64>,
    /// Readable without a token.
    #[serde(default)]
    pub public: Option<bool>,
}

/// An error answer of the server's HTTP API.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ErrorBody {
    /// What went wrong, in a sentence fit to be shown or read aloud.
    pub error: String,
    /// The field at fault (a JSON path such as `pois[1].at`), if one is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    /// Every problem, when there are several.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub problems: Vec<FieldProblem>,
}

/// One problem of a rejected document.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct FieldProblem {
    /// JSON path of the field.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

/// Something an importer left out of a building, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SkippedItem {
    /// Its id in the source, e.g. `osm:way/398056894`.
    pub source: String,
    /// Why, for a person.
    pub reason: String,
}

/// The answer to an import: the stored building, and what the importer
/// left out (empty for a building file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ImportAnswer {
    /// The stored building.
    #[serde(flatten)]
    pub building: BuildingRecord,
    /// The source format: `wayfinder`, `osm` or `hulop`.
    pub format: String,
    /// Whether a building of that name was replaced.
    pub replaced: bool,
    /// What was left out.
    pub skipped: Vec<SkippedItem>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn building(id: i64, name: &str) -> BuildingRecord {
        BuildingRecord {
            id,
            name: name.into(),
            address: None,
            origin: GeoPoint { lat: 0.0, lon: 0.0 },
            north_deg: 0.0,
            public: true,
            levels: Vec::new(),
            poi_count: 0,
            revision: 1,
            distance_m: None,
        }
    }

    #[test]
    fn a_name_picks_its_building_or_the_only_one() {
        let list = [building(1, "Office"), building(2, "Office annex")];
        assert_eq!(pick_by_name(&list, " office "), NamePick::One(&list[0]));
        assert_eq!(pick_by_name(&list, "Offi"), NamePick::Several);
        assert_eq!(pick_by_name(&list[1..], "Offi"), NamePick::One(&list[1]));
        assert_eq!(pick_by_name(&[], "Office"), NamePick::NoMatch);
        let twins = [building(1, "Office"), building(2, "OFFICE")];
        assert_eq!(pick_by_name(&twins, "office"), NamePick::Several);
    }
}
