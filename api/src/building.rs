//! The building file format, version 1 (`wayfinder-building/1`).
//!
//! One JSON document describes one building: what a facility manager
//! publishes (name, GPS anchor, levels, points of interest) and, for
//! simulation only, the physical scene (walls, clutter boxes). The contract is
//! `shared/spec/building-format.md`; this module implements it exactly.
//!
//! Frames and units: metres; building frame x east, y north, z up, origin at
//! [`Building::origin`] on the floor of each level; `north_deg` is the bearing
//! of +y clockwise from true north; latitude/longitude in WGS84 degrees.
//!
//! [`Building::from_json`] parses *and* validates: a document that breaks any
//! rule is rejected whole, with every problem named by its field path
//! (`pois[3].at: point (31.0, 17.2) lies outside level 0 (30 x 16 m)`).

use std::collections::HashSet;
use std::fmt;

use serde::{Deserialize, Serialize};

/// The only accepted value of the `format` field.
pub const FORMAT: &str = "wayfinder-building/1";

/// Wall thickness when a wall gives none (spec: "default 0.15"), metres.
pub const DEFAULT_WALL_THICKNESS_M: f64 = 0.15;

/// Top of the height band a standing person occupies, metres. A clutter box
/// that starts below it blocks the floor under it: a POI may not stand there.
/// 1.8 m is the walker's collision band of the simulator (issue 2).
pub const BODY_BAND_TOP_M: f64 = 1.8;

/// One building: what is published plus the simulated scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Building {
    /// Always [`FORMAT`].
    pub format: String,
    /// Unique display name; looked up case-insensitively, partial match.
    pub name: String,
    /// Street address, for people.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub address: Option<String>,
    /// GPS position of the building frame's origin.
    pub origin: GeoPoint,
    /// Bearing of the building's +y axis, degrees clockwise from true north.
    pub north_deg: f64,
    /// The floors, each with its own frame (floor at z = 0).
    pub levels: Vec<Level>,
    /// Points of interest.
    pub pois: Vec<Poi>,
}

/// A WGS84 position, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct GeoPoint {
    /// Latitude, degrees north, -90..=90.
    pub lat: f64,
    /// Longitude, degrees east, -180..=180.
    pub lon: f64,
}

/// Mean Earth radius, m (the haversine's sphere).
pub const EARTH_RADIUS_M: f64 = 6_371_008.8;

impl GeoPoint {
    /// Great-circle distance to `other`, m (haversine).
    pub fn distance_m(self, other: GeoPoint) -> f64 {
        let (p1, p2) = (self.lat.to_radians(), other.lat.to_radians());
        let dp = p2 - p1;
        let dl = (other.lon - self.lon).to_radians();
        let h = (dp / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
        2.0 * EARTH_RADIUS_M * h.sqrt().min(1.0).asin()
    }
}

/// One floor of a building.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Level {
    /// Level number (0 = ground floor); unique within the building.
    pub level: i32,
    /// Display name ("Ground floor").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Extent in x and y, metres; everything on the level lies inside.
    pub size: [f64; 2],
    /// Height of walls and ceiling, metres.
    pub ceiling: f64,
    /// Floor-to-ceiling walls, as on the floor plan.
    #[serde(default)]
    pub walls: Vec<Wall>,
    /// Boxes not on the floor plan (simulation only; the server drops them).
    #[serde(default)]
    pub clutter: Vec<ClutterBox>,
}

/// A floor-to-ceiling wall: the rectangle of `thickness` centred on the
/// segment `from`-`to`, flush with both endpoints.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Wall {
    /// One end of the centre line, metres.
    pub from: [f64; 2],
    /// The other end of the centre line, metres.
    pub to: [f64; 2],
    /// Full thickness, metres ([`DEFAULT_WALL_THICKNESS_M`] if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thickness: Option<f64>,
}

impl Wall {
    /// The thickness, with the spec's default applied.
    pub fn thickness_m(&self) -> f64 {
        self.thickness.unwrap_or(DEFAULT_WALL_THICKNESS_M)
    }

    /// Length of the centre line, metres.
    pub fn length_m(&self) -> f64 {
        (self.to[0] - self.from[0]).hypot(self.to[1] - self.from[1])
    }

    /// The wall's footprint as four corners, counter-clockwise.
    pub fn footprint(&self) -> [[f64; 2]; 4] {
        let (dx, dy) = (self.to[0] - self.from[0], self.to[1] - self.from[1]);
        let len = dx.hypot(dy);
        let h = 0.5 * self.thickness_m();
        // Left normal of the direction, scaled to half the thickness.
        let (nx, ny) = (-dy / len * h, dx / len * h);
        let [fx, fy] = self.from;
        let [tx, ty] = self.to;
        [
            [fx - nx, fy - ny],
            [tx - nx, ty - ny],
            [tx + nx, ty + ny],
            [fx + nx, fy + ny],
        ]
    }
}

/// An axis-aligned box that is not on the floor plan (table, chair, fridge,
/// cubicle wall, or an overhang when `min[2] > 0`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct ClutterBox {
    /// What it is ("table", "wall shelf").
    pub label: String,
    /// Lower corner (x, y, z), metres.
    pub min: [f64; 3],
    /// Upper corner (x, y, z), metres.
    pub max: [f64; 3],
}

/// The kinds of point of interest the spec allows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "lowercase")]
#[allow(missing_docs)]
pub enum PoiKind {
    Room,
    Elevator,
    Stairs,
    Exit,
    Entrance,
    Restroom,
    Printer,
    Kitchen,
    Office,
    Desk,
    Other,
}

impl PoiKind {
    /// Every kind, in the spec's order.
    pub const ALL: [PoiKind; 11] = [
        PoiKind::Room,
        PoiKind::Elevator,
        PoiKind::Stairs,
        PoiKind::Exit,
        PoiKind::Entrance,
        PoiKind::Restroom,
        PoiKind::Printer,
        PoiKind::Kitchen,
        PoiKind::Office,
        PoiKind::Desk,
        PoiKind::Other,
    ];

    /// The spec's lowercase name.
    pub fn as_str(self) -> &'static str {
        match self {
            PoiKind::Room => "room",
            PoiKind::Elevator => "elevator",
            PoiKind::Stairs => "stairs",
            PoiKind::Exit => "exit",
            PoiKind::Entrance => "entrance",
            PoiKind::Restroom => "restroom",
            PoiKind::Printer => "printer",
            PoiKind::Kitchen => "kitchen",
            PoiKind::Office => "office",
            PoiKind::Desk => "desk",
            PoiKind::Other => "other",
        }
    }
}

/// A point of interest: a reachable point on the floor of a level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Poi {
    /// Unique name within the building ("Room 101C").
    pub name: String,
    /// What kind of place it is.
    pub kind: PoiKind,
    /// The level it is on.
    pub level: i32,
    /// Position on that level's floor (x, y), metres.
    pub at: [f64; 2],
    /// Other names people use ("101C").
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub aliases: Vec<String>,
}

impl Poi {
    /// Whether `query` names this POI: its name or an alias, ignoring case.
    pub fn is_named(&self, query: &str) -> bool {
        let q = query.trim();
        self.name.eq_ignore_ascii_case(q) || self.aliases.iter().any(|a| a.eq_ignore_ascii_case(q))
    }
}

/// One rule a document breaks, named by its field path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// Field path in the document, e.g. `pois[3].at` (empty: the document).
    pub field: String,
    /// What is wrong, for a person.
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "{}: {}", self.field, self.message)
        }
    }
}

/// Why a building document was rejected: every problem found, in document
/// order. Nothing of a rejected document is to be used or stored.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct BuildingError {
    /// The problems, at least one.
    pub problems: Vec<Problem>,
}

impl BuildingError {
    fn one(field: impl Into<String>, message: impl Into<String>) -> Self {
        BuildingError {
            problems: vec![Problem {
                field: field.into(),
                message: message.into(),
            }],
        }
    }

    /// The first problem (there is always one).
    pub fn first(&self) -> &Problem {
        &self.problems[0]
    }
}

impl fmt::Display for BuildingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.problems.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{p}")?;
        }
        Ok(())
    }
}

impl Building {
    /// Parses and validates a building document.
    pub fn from_json(text: &str) -> Result<Building, BuildingError> {
        // The format decides how the rest is read, so check it first: a
        // version-2 file should say "unsupported format", not "unknown field".
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| BuildingError::one("", format!("not valid JSON: {e}")))?;
        let Some(object) = value.as_object() else {
            return Err(BuildingError::one("", "the document must be a JSON object"));
        };
        match object.get("format") {
            None => {
                return Err(BuildingError::one(
                    "format",
                    format!("missing; expected \"{FORMAT}\""),
                ));
            }
            Some(serde_json::Value::String(s)) if s == FORMAT => {}
            Some(other) => {
                return Err(BuildingError::one(
                    "format",
                    format!("unsupported format {other}; expected \"{FORMAT}\""),
                ));
            }
        }
        let building: Building = serde_path_to_error::deserialize(value).map_err(|e| {
            let field = e.path().to_string();
            let field = if field == "." { String::new() } else { field };
            BuildingError::one(field, e.inner().to_string())
        })?;
        building.validate()?;
        Ok(building)
    }

    /// Serialises to pretty JSON (a valid document again).
    pub fn to_json_pretty(&self) -> String {
        serde_json::to_string_pretty(self).expect("a building always serialises")
    }

    /// Checks every rule of the spec; see the module docs.
    pub fn validate(&self) -> Result<(), BuildingError> {
        let mut v = Validator::default();
        v.building(self);
        if v.problems.is_empty() {
            Ok(())
        } else {
            Err(BuildingError {
                problems: v.problems,
            })
        }
    }

    /// The level with this number.
    pub fn level(&self, level: i32) -> Option<&Level> {
        self.levels.iter().find(|l| l.level == level)
    }

    /// The POI with this name or alias (case-insensitive, exact).
    pub fn find_poi(&self, query: &str) -> Option<&Poi> {
        self.pois.iter().find(|p| p.is_named(query))
    }
}

impl Level {
    /// Whether a floor point lies inside the level's extent (edges included).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        (0.0..=self.size[0]).contains(&p[0]) && (0.0..=self.size[1]).contains(&p[1])
    }
}

/// Collects problems while walking the document.
#[derive(Default)]
struct Validator {
    problems: Vec<Problem>,
}

impl Validator {
    fn fail(&mut self, field: impl Into<String>, message: impl Into<String>) {
        self.problems.push(Problem {
            field: field.into(),
            message: message.into(),
        });
    }

    /// Every number must be finite; returns whether all were.
    fn finite(&mut self, field: &str, values: &[f64]) -> bool {
        if values.iter().all(|v| v.is_finite()) {
            true
        } else {
            self.fail(field, format!("numbers must be finite, got {values:?}"));
            false
        }
    }

    fn building(&mut self, b: &Building) {
        if b.format != FORMAT {
            self.fail(
                "format",
                format!("unsupported format \"{}\"; expected \"{FORMAT}\"", b.format),
            );
        }
        if b.name.trim().is_empty() {
            self.fail("name", "must not be empty");
        }
        if self.finite("origin", &[b.origin.lat, b.origin.lon]) {
            if !(-90.0..=90.0).contains(&b.origin.lat) {
                self.fail(
                    "origin.lat",
                    format!("latitude {} is outside -90..=90", b.origin.lat),
                );
            }
            if !(-180.0..=180.0).contains(&b.origin.lon) {
                self.fail(
                    "origin.lon",
                    format!("longitude {} is outside -180..=180", b.origin.lon),
                );
            }
        }
        if self.finite("north_deg", &[b.north_deg]) && !(-360.0..=360.0).contains(&b.north_deg) {
            self.fail(
                "north_deg",
                format!("bearing {} is outside -360..=360 degrees", b.north_deg),
            );
        }
        if b.levels.is_empty() {
            self.fail("levels", "a building needs at least one level");
        }
        let mut seen_levels = HashSet::new();
        for (i, level) in b.levels.iter().enumerate() {
            if !seen_levels.insert(level.level) {
                self.fail(
                    format!("levels[{i}].level"),
                    format!("level {} appears twice", level.level),
                );
            }
            self.level(&format!("levels[{i}]"), level);
        }
        let mut seen_names: HashSet<String> = HashSet::new();
        for (i, poi) in b.pois.iter().enumerate() {
            let field = format!("pois[{i}]");
            let key = poi.name.trim().to_lowercase();
            if key.is_empty() {
                self.fail(format!("{field}.name"), "must not be empty");
            } else if !seen_names.insert(key) {
                self.fail(
                    format!("{field}.name"),
                    format!("duplicate POI name \"{}\"", poi.name),
                );
            }
            for (k, alias) in poi.aliases.iter().enumerate() {
                if alias.trim().is_empty() {
                    self.fail(format!("{field}.aliases[{k}]"), "must not be empty");
                }
            }
            self.poi(&field, poi, b);
        }
    }

    fn level(&mut self, field: &str, l: &Level) {
        let size_ok = self.finite(&format!("{field}.size"), &l.size);
        if size_ok && (l.size[0] <= 0.0 || l.size[1] <= 0.0) {
            self.fail(
                format!("{field}.size"),
                format!("sizes must be positive, got {:?}", l.size),
            );
        }
        if self.finite(&format!("{field}.ceiling"), &[l.ceiling]) && l.ceiling <= 0.0 {
            self.fail(
                format!("{field}.ceiling"),
                format!("must be positive, got {}", l.ceiling),
            );
        }
        let extent = format!("level {} ({} x {} m)", l.level, l.size[0], l.size[1]);
        for (i, w) in l.walls.iter().enumerate() {
            let wf = format!("{field}.walls[{i}]");
            for (name, p) in [("from", w.from), ("to", w.to)] {
                if self.finite(&format!("{wf}.{name}"), &p) && size_ok && !l.contains(p) {
                    self.fail(
                        format!("{wf}.{name}"),
                        format!("point ({:?}, {:?}) lies outside {extent}", p[0], p[1]),
                    );
                }
            }
            if let Some(t) = w.thickness
                && (!t.is_finite() || t <= 0.0)
            {
                self.fail(
                    format!("{wf}.thickness"),
                    format!("must be a positive number, got {t}"),
                );
            }
            if w.from == w.to {
                self.fail(wf.clone(), "a wall needs two distinct endpoints");
            }
        }
        for (i, c) in l.clutter.iter().enumerate() {
            let cf = format!("{field}.clutter[{i}]");
            if c.label.trim().is_empty() {
                self.fail(format!("{cf}.label"), "must not be empty");
            }
            let min_ok = self.finite(&format!("{cf}.min"), &c.min);
            let max_ok = self.finite(&format!("{cf}.max"), &c.max);
            if !(min_ok && max_ok) {
                continue;
            }
            if (0..3).any(|k| c.min[k] >= c.max[k]) {
                self.fail(
                    cf.clone(),
                    format!(
                        "min {:?} must be below max {:?} on every axis (negative size)",
                        c.min, c.max
                    ),
                );
            }
            if c.min[2] < 0.0 {
                self.fail(
                    format!("{cf}.min"),
                    format!("z {} lies below the floor", c.min[2]),
                );
            }
            if l.ceiling.is_finite() && c.max[2] > l.ceiling {
                self.fail(
                    format!("{cf}.max"),
                    format!("z {} lies above the ceiling ({} m)", c.max[2], l.ceiling),
                );
            }
            if size_ok {
                for (name, p) in [("min", c.min), ("max", c.max)] {
                    if !l.contains([p[0], p[1]]) {
                        self.fail(
                            format!("{cf}.{name}"),
                            format!("point ({:?}, {:?}) lies outside {extent}", p[0], p[1]),
                        );
                    }
                }
            }
        }
    }

    fn poi(&mut self, field: &str, poi: &Poi, b: &Building) {
        if !self.finite(&format!("{field}.at"), &poi.at) {
            return;
        }
        let Some(level_index) = b.levels.iter().position(|l| l.level == poi.level) else {
            let known: Vec<String> = b.levels.iter().map(|l| l.level.to_string()).collect();
            self.fail(
                format!("{field}.level"),
                format!(
                    "level {} does not exist (levels: {})",
                    poi.level,
                    known.join(", ")
                ),
            );
            return;
        };
        let level = &b.levels[level_index];
        let [x, y] = poi.at;
        if !level.contains(poi.at) {
            self.fail(
                format!("{field}.at"),
                format!(
                    "point ({x:?}, {y:?}) lies outside level {} ({} x {} m)",
                    level.level, level.size[0], level.size[1]
                ),
            );
            return;
        }
        for (i, w) in level.walls.iter().enumerate() {
            if w.from != w.to && w.thickness_m() > 0.0 && point_in_convex(poi.at, &w.footprint()) {
                self.fail(
                    format!("{field}.at"),
                    format!(
                        "point ({x:?}, {y:?}) lies inside wall levels[{level_index}].walls[{i}]"
                    ),
                );
            }
        }
        for c in &level.clutter {
            let inside = (c.min[0]..=c.max[0]).contains(&x) && (c.min[1]..=c.max[1]).contains(&y);
            if inside && c.min[2] < BODY_BAND_TOP_M {
                self.fail(
                    format!("{field}.at"),
                    format!(
                        "point ({x:?}, {y:?}) lies inside the {} box on level {} (not reachable)",
                        c.label, level.level
                    ),
                );
            }
        }
    }
}

/// Whether `p` lies in (or on) a convex polygon given counter-clockwise.
fn point_in_convex(p: [f64; 2], poly: &[[f64; 2]; 4]) -> bool {
    (0..4).all(|i| {
        let a = poly[i];
        let b = poly[(i + 1) % 4];
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc() -> serde_json::Value {
        serde_json::json!({
            "format": "wayfinder-building/1",
            "name": "Hall of Engineering",
            "address": "3737 Watt Way, Los Angeles",
            "origin": { "lat": 34.0205, "lon": -118.2856 },
            "north_deg": 0.0,
            "levels": [{
                "level": 0, "name": "Ground floor", "size": [30.0, 16.0], "ceiling": 2.7,
                "walls": [ { "from": [0.0, 8.0], "to": [20.0, 8.0], "thickness": 0.15 } ],
                "clutter": [
                    { "label": "table", "min": [5.0, 3.0, 0.0], "max": [6.2, 3.8, 0.75] },
                    { "label": "wall shelf", "min": [12.0, 7.5, 1.3], "max": [13.5, 7.9, 1.7] }
                ]
            }],
            "pois": [
                { "name": "Room 101C", "kind": "room", "level": 0, "at": [3.0, 4.5], "aliases": ["101C"] },
                { "name": "Printer room", "kind": "printer", "level": 0, "at": [25.0, 15.0] }
            ]
        })
    }

    fn parse(v: &serde_json::Value) -> Result<Building, BuildingError> {
        Building::from_json(&v.to_string())
    }

    fn first_error(v: &serde_json::Value) -> String {
        parse(v)
            .expect_err("document must be rejected")
            .first()
            .to_string()
    }

    #[test]
    fn accepts_the_spec_example_and_round_trips() {
        let b = parse(&doc()).expect("valid");
        assert_eq!(b.levels[0].walls[0].thickness_m(), 0.15);
        assert_eq!(
            b.find_poi("101c").map(|p| p.name.as_str()),
            Some("Room 101C")
        );
        let again = Building::from_json(&b.to_json_pretty()).expect("round trip");
        assert_eq!(again, b);
    }

    #[test]
    fn poi_outside_its_level_names_field_and_extent() {
        let mut d = doc();
        d["pois"][1]["at"] = serde_json::json!([31.0, 17.2]);
        assert_eq!(
            first_error(&d),
            "pois[1].at: point (31.0, 17.2) lies outside level 0 (30 x 16 m)"
        );
    }

    #[test]
    fn unknown_format_is_rejected_first() {
        let mut d = doc();
        d["format"] = serde_json::json!("wayfinder-building/2");
        d["extra"] = serde_json::json!(1);
        assert!(first_error(&d).starts_with("format: unsupported format"));
        d.as_object_mut().expect("object").remove("format");
        assert!(first_error(&d).starts_with("format: missing"));
    }

    #[test]
    fn unknown_fields_are_rejected_with_their_path() {
        let mut d = doc();
        d["levels"][0]["walls"][0]["thikness"] = serde_json::json!(0.2);
        let e = first_error(&d);
        assert!(e.starts_with("levels[0].walls[0]"), "{e}");
        assert!(e.contains("unknown field `thikness`"), "{e}");
        let mut d = doc();
        d["pois"][0]["colour"] = serde_json::json!("red");
        assert!(first_error(&d).contains("unknown field `colour`"));
    }

    #[test]
    fn unknown_poi_kind_and_wrong_types_name_the_field() {
        let mut d = doc();
        d["pois"][1]["kind"] = serde_json::json!("cafeteria");
        let e = first_error(&d);
        assert!(e.starts_with("pois[1].kind"), "{e}");
        let mut d = doc();
        d["levels"][0]["size"] = serde_json::json!([30.0, "wide"]);
        assert!(first_error(&d).starts_with("levels[0].size"));
    }

    #[test]
    fn non_finite_numbers_are_rejected() {
        // JSON has no NaN; an overflowing literal is the way in from text.
        let text = doc().to_string().replace("34.0205", "1e999");
        let e = Building::from_json(&text).expect_err("overflow rejected");
        assert!(e.to_string().contains("not valid JSON") || e.to_string().contains("origin"));
        // Built in code, NaN is caught by validation.
        let mut b = parse(&doc()).expect("valid");
        b.pois[0].at[0] = f64::NAN;
        let e = b.validate().expect_err("NaN rejected");
        assert!(e.first().field == "pois[0].at", "{e}");
    }

    #[test]
    fn negative_sizes_are_rejected() {
        let mut d = doc();
        d["levels"][0]["size"] = serde_json::json!([-30.0, 16.0]);
        assert!(first_error(&d).starts_with("levels[0].size: sizes must be positive"));
        let mut d = doc();
        d["levels"][0]["clutter"][0]["max"] = serde_json::json!([4.0, 3.8, 0.75]);
        assert!(first_error(&d).starts_with("levels[0].clutter[0]: min"));
        let mut d = doc();
        d["levels"][0]["walls"][0]["thickness"] = serde_json::json!(-0.1);
        assert!(first_error(&d).starts_with("levels[0].walls[0].thickness"));
    }

    #[test]
    fn duplicate_poi_names_are_rejected() {
        let mut d = doc();
        d["pois"][1]["name"] = serde_json::json!("room 101c");
        assert!(first_error(&d).starts_with("pois[1].name: duplicate POI name"));
    }

    #[test]
    fn poi_inside_an_obstacle_is_rejected() {
        let mut d = doc();
        d["pois"][0]["at"] = serde_json::json!([5.5, 3.4]);
        let e = first_error(&d);
        assert!(e.starts_with("pois[0].at") && e.contains("table"), "{e}");
        let mut d = doc();
        d["pois"][0]["at"] = serde_json::json!([10.0, 8.05]);
        assert!(first_error(&d).contains("inside wall"));
        // Under a shelf at 1.3 m a person cannot stand either.
        let mut d = doc();
        d["pois"][0]["at"] = serde_json::json!([12.5, 7.7]);
        assert!(first_error(&d).contains("wall shelf"));
    }

    #[test]
    fn poi_on_a_missing_level_and_walls_outside_are_rejected() {
        let mut d = doc();
        d["pois"][0]["level"] = serde_json::json!(2);
        assert_eq!(
            first_error(&d),
            "pois[0].level: level 2 does not exist (levels: 0)"
        );
        let mut d = doc();
        d["levels"][0]["walls"][0]["to"] = serde_json::json!([35.0, 8.0]);
        assert!(
            first_error(&d).starts_with("levels[0].walls[0].to: point (35.0, 8.0) lies outside")
        );
    }

    #[test]
    fn every_problem_is_reported() {
        let mut d = doc();
        d["name"] = serde_json::json!(" ");
        d["origin"]["lat"] = serde_json::json!(95.0);
        d["pois"][1]["at"] = serde_json::json!([40.0, 1.0]);
        let e = parse(&d).expect_err("rejected");
        let fields: Vec<&str> = e.problems.iter().map(|p| p.field.as_str()).collect();
        assert_eq!(fields, ["name", "origin.lat", "pois[1].at"]);
    }
}
