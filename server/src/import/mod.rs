//! Importers for the data facility managers already have: OpenStreetMap
//! Simple Indoor Tagging ([`osm`]) and HULOP / NavCog MapService GeoJSON
//! ([`hulop`]). Each turns a file into a valid building document (levels
//! sized to hold everything, POIs with unique names), keeps every POI's
//! source id and licence, and lists what it skipped and why.
//!
//! Frames: the building's origin is the south-west corner of the data's
//! extent less a margin, so every position is positive; positions are
//! projected to metres east and north of it (equirectangular about the
//! origin: under a millimetre of error per 100 m at building scale).

pub mod hulop;
pub mod osm;

use std::collections::HashMap;

use wayfinder_api::Building;
use wayfinder_api::building::{FORMAT, GeoPoint, Level, Poi, PoiKind};
use wayfinder_api::catalog::SkippedItem;

use crate::store::buildings::{EARTH_RADIUS_M, Provenance};
use crate::store::name_key;

/// Space left around the data's extent, m.
pub const MARGIN_M: f64 = 2.0;

/// Default ceiling height of imported levels, m (neither format has one).
pub const DEFAULT_CEILING_M: f64 = 3.0;

/// An importer's result.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportResult {
    /// A valid building document.
    pub building: Building,
    /// Each POI's source and licence, in the order of `building.pois`.
    pub provenance: Vec<Provenance>,
    /// What was left out, and why.
    pub skipped: Vec<SkippedItem>,
}

/// Why a file cannot be imported at all.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct ImportError {
    /// The field or element at fault (`name`, `node/123`...), if any.
    pub field: String,
    /// What is wrong.
    pub message: String,
    /// Whether the file cannot even be parsed (XML or JSON syntax), as
    /// opposed to well-formed but unusable.
    pub malformed: bool,
}

impl ImportError {
    pub(crate) fn new(field: impl Into<String>, message: impl Into<String>) -> ImportError {
        ImportError {
            field: field.into(),
            message: message.into(),
            malformed: false,
        }
    }

    pub(crate) fn malformed(message: impl Into<String>) -> ImportError {
        ImportError {
            field: String::new(),
            message: message.into(),
            malformed: true,
        }
    }
}

/// A POI found in a file, before placement.
#[derive(Debug, Clone)]
pub(crate) struct Candidate {
    pub name: String,
    pub kind: PoiKind,
    pub level: i32,
    pub at: GeoPoint,
    pub aliases: Vec<String>,
    pub source: String,
}

/// Builds the document: origin, levels sized to the candidates' extent,
/// POIs projected to metres and named uniquely (a name two POIs share gets
/// its level, then a number, appended; the plain name stays an alias).
pub(crate) fn assemble(
    name: &str,
    address: Option<String>,
    licence: &str,
    level_names: &HashMap<i32, String>,
    extent: &[GeoPoint],
    candidates: Vec<Candidate>,
    mut skipped: Vec<SkippedItem>,
) -> Result<ImportResult, ImportError> {
    if name.trim().is_empty() {
        return Err(ImportError::new(
            "name",
            "the file names no building: give its name (name=...)",
        ));
    }
    let points: Vec<GeoPoint> = extent
        .iter()
        .chain(candidates.iter().map(|c| &c.at))
        .copied()
        .filter(|p| p.lat.is_finite() && p.lon.is_finite())
        .collect();
    if points.is_empty() {
        return Err(ImportError::new("", "the file holds no positions"));
    }
    let lat_min = points.iter().map(|p| p.lat).fold(f64::INFINITY, f64::min);
    let lat_max = points
        .iter()
        .map(|p| p.lat)
        .fold(f64::NEG_INFINITY, f64::max);
    let lon_min = points.iter().map(|p| p.lon).fold(f64::INFINITY, f64::min);
    let lon_max = points
        .iter()
        .map(|p| p.lon)
        .fold(f64::NEG_INFINITY, f64::max);
    let m_per_deg = EARTH_RADIUS_M * std::f64::consts::PI / 180.0;
    let cos_lat = ((lat_min + lat_max) / 2.0).to_radians().cos();
    let origin = GeoPoint {
        lat: lat_min - MARGIN_M / m_per_deg,
        lon: lon_min - MARGIN_M / (m_per_deg * cos_lat),
    };
    let project = |p: GeoPoint| {
        [
            (p.lon - origin.lon) * m_per_deg * cos_lat,
            (p.lat - origin.lat) * m_per_deg,
        ]
    };
    let size = {
        let [x, y] = project(GeoPoint {
            lat: lat_max,
            lon: lon_max,
        });
        [x + MARGIN_M, y + MARGIN_M]
    };

    // Unique names: first by level, then by number.
    let mut count: HashMap<String, usize> = HashMap::new();
    for c in &candidates {
        *count.entry(name_key(&c.name)).or_default() += 1;
    }
    let mut taken: HashMap<String, usize> = HashMap::new();
    let mut pois = Vec::with_capacity(candidates.len());
    let mut provenance = Vec::with_capacity(candidates.len());
    for mut c in candidates {
        let plain = c.name.trim().to_string();
        let mut unique = if count[&name_key(&plain)] > 1 {
            format!("{plain} (level {})", c.level)
        } else {
            plain.clone()
        };
        let seen = taken.entry(name_key(&unique)).or_default();
        *seen += 1;
        if *seen > 1 {
            unique = format!("{unique} #{seen}");
        }
        if unique != plain && !c.aliases.iter().any(|a| name_key(a) == name_key(&plain)) {
            c.aliases.insert(0, plain);
        }
        c.aliases
            .retain(|a| !a.trim().is_empty() && name_key(a) != name_key(&unique));
        pois.push(Poi {
            name: unique,
            kind: c.kind,
            level: c.level,
            at: project(c.at),
            aliases: c.aliases,
        });
        provenance.push(Provenance {
            source: Some(c.source),
            licence: Some(licence.to_string()),
        });
    }
    let mut levels: Vec<i32> = pois.iter().map(|p| p.level).collect();
    levels.extend(level_names.keys());
    levels.sort_unstable();
    levels.dedup();
    if levels.is_empty() {
        levels.push(0);
    }
    let building = Building {
        format: FORMAT.to_string(),
        name: name.trim().to_string(),
        address,
        origin,
        north_deg: 0.0,
        levels: levels
            .into_iter()
            .map(|l| Level {
                level: l,
                name: level_names.get(&l).cloned(),
                size,
                ceiling: DEFAULT_CEILING_M,
                walls: Vec::new(),
                clutter: Vec::new(),
            })
            .collect(),
        pois,
    };
    if let Err(e) = building.validate() {
        // Drop what breaks the format (reported), keep the rest.
        let bad: Vec<usize> = e
            .problems
            .iter()
            .filter_map(|p| {
                p.field
                    .strip_prefix("pois[")?
                    .split(']')
                    .next()?
                    .parse()
                    .ok()
            })
            .collect();
        if bad.is_empty() {
            return Err(ImportError::new(e.first().field.clone(), e.to_string()));
        }
        let mut b = building;
        let mut kept_pois = Vec::new();
        let mut kept_prov = Vec::new();
        for (i, (p, prov)) in b.pois.drain(..).zip(provenance).enumerate() {
            if bad.contains(&i) {
                let why = e
                    .problems
                    .iter()
                    .find(|q| q.field.starts_with(&format!("pois[{i}]")))
                    .map_or_else(String::new, |q| q.message.clone());
                skipped.push(SkippedItem {
                    source: prov.source.unwrap_or_default(),
                    reason: format!("\"{}\": {why}", p.name),
                });
            } else {
                kept_pois.push(p);
                kept_prov.push(prov);
            }
        }
        b.pois = kept_pois;
        b.validate()
            .map_err(|e| ImportError::new(e.first().field.clone(), e.to_string()))?;
        return Ok(ImportResult {
            building: b,
            provenance: kept_prov,
            skipped,
        });
    }
    Ok(ImportResult {
        building,
        provenance,
        skipped,
    })
}
