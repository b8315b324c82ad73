//! HULOP / NavCog MapService GeoJSON (property keys of the Japanese MLIT
//! pedestrian-network specification) to a building.
//!
//! - `公共施設の情報` (public facility): a POI named by `名称:en`, else
//!   `名称`, else `名称:ja`, placed at its entrance (`出入口情報` whose
//!   `対応施設ID` is the facility; the entrance's node gives the floor),
//!   else at its own point. A facility that is the building itself (its
//!   name is the building's) gives the building's name, and its entrance
//!   becomes an `entrance` POI named by the entrance's `出入口の名称`.
//! - `公共用トイレの情報` (public toilet): a `restroom` POI ("Restroom",
//!   "Accessible restroom" when `多目的トイレ` = 2), floor from `階層`.
//! - Floors (`高さ`, `階層`): 1 = ground floor = level 0, 2 = level 1...,
//!   -1 (B1) = level -1.
//! - `ノード情報` nodes and `リンクの情報` links are the routing graph:
//!   positions for entrances, not POIs (Wayfinder plans on its own map);
//!   they are reported as skipped in one line each kind.
//!
//! Each POI keeps its source (`hulop:施設ID`) and the MapService licence.

use std::collections::HashMap;

use serde_json::Value;
use wayfinder_api::building::{GeoPoint, PoiKind};
use wayfinder_api::catalog::SkippedItem;

use super::{Candidate, ImportError, ImportResult, assemble};

/// The licence of the HULOP MapService sample data.
pub const HULOP_LICENCE: &str =
    "MIT, (c) 2014, 2017 IBM Corporation, Carnegie Mellon University and others";

const FACILITY: &str = "公共施設の情報";
const TOILET: &str = "公共用トイレの情報";
const ENTRANCE: &str = "出入口情報";
const NODE: &str = "ノード情報";
const LINK: &str = "リンクの情報";

/// Imports a MapService GeoJSON FeatureCollection; `name` overrides (or
/// supplies) the building's name.
pub fn import(json: &str, name: Option<&str>) -> Result<ImportResult, ImportError> {
    let doc: Value = serde_json::from_str(json)
        .map_err(|e| ImportError::malformed(format!("not valid JSON: {e}")))?;
    if doc["type"] != "FeatureCollection" {
        return Err(ImportError::new("type", "not a GeoJSON FeatureCollection"));
    }
    let features = doc["features"]
        .as_array()
        .ok_or_else(|| ImportError::new("features", "missing or not an array"))?;
    let point = |f: &Value| -> Option<GeoPoint> {
        let c = f["geometry"]["coordinates"].as_array()?;
        if f["geometry"]["type"] != "Point" || c.len() < 2 {
            return None;
        }
        Some(GeoPoint {
            lon: c[0].as_f64()?,
            lat: c[1].as_f64()?,
        })
    };
    let text = |v: &Value| {
        v.as_str()
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(str::to_string)
    };
    let category = |f: &Value| {
        f["properties"]["category"]
            .as_str()
            .unwrap_or("")
            .to_string()
    };

    let mut nodes: HashMap<String, (GeoPoint, Option<i32>)> = HashMap::new();
    let mut entrances: HashMap<String, Vec<&Value>> = HashMap::new();
    let mut extent = Vec::new();
    let (mut links, mut graph_nodes) = (0usize, 0usize);
    for (k, f) in features.iter().enumerate() {
        let p = &f["properties"];
        match category(f).as_str() {
            NODE => {
                graph_nodes += 1;
                let id = text(&p["ノードID"]).ok_or_else(|| {
                    ImportError::new(format!("features[{k}]"), "a node without ノードID")
                })?;
                let at = point(f).ok_or_else(|| {
                    ImportError::new(format!("features[{k}]"), "a node without a point")
                })?;
                extent.push(at);
                nodes.insert(id, (at, floor(&p["高さ"])));
            }
            ENTRANCE => {
                if let Some(facility) = text(&p["対応施設ID"]) {
                    entrances.entry(facility).or_default().push(f);
                }
            }
            LINK => {
                links += 1;
                if let Some(c) = f["geometry"]["coordinates"].as_array() {
                    extent.extend(c.iter().filter_map(|xy| {
                        Some(GeoPoint {
                            lon: xy.get(0)?.as_f64()?,
                            lat: xy.get(1)?.as_f64()?,
                        })
                    }));
                }
            }
            _ => {}
        }
    }

    let mut candidates = Vec::new();
    let mut skipped = Vec::new();
    let mut building_name = name.map(str::to_string);
    for (k, f) in features.iter().enumerate() {
        let p = &f["properties"];
        let cat = category(f);
        if cat != FACILITY && cat != TOILET {
            continue;
        }
        let id = text(&p["施設ID"]).unwrap_or_else(|| format!("features[{k}]"));
        let source = format!("hulop:{id}");
        let facility_name = text(&p["名称:en"])
            .or_else(|| text(&p["名称"]))
            .or_else(|| text(&p["名称:ja"]));
        // Where to go: the facility's entrance (its node), else its point.
        let door = entrances.get(&id).and_then(|list| list.first().copied());
        let door_node = door
            .and_then(|e| text(&e["properties"]["対応ノードID"]))
            .and_then(|n| nodes.get(&n).copied());
        let own_floor = floor(&p["階層"]);
        let (at, level) = match (door_node, point(f)) {
            (Some((at, node_floor)), _) => (at, own_floor.or(node_floor)),
            (None, Some(at)) => (at, own_floor),
            (None, None) => {
                skipped.push(SkippedItem {
                    source,
                    reason: "no entrance node and no point".into(),
                });
                continue;
            }
        };
        let Some(level) = level
            .or_else(|| (nodes.values().all(|n| n.1 == Some(0)) || nodes.is_empty()).then_some(0))
        else {
            skipped.push(SkippedItem {
                source,
                reason: format!(
                    "{} has no floor",
                    facility_name.as_deref().unwrap_or("a facility")
                ),
            });
            continue;
        };
        if cat == TOILET {
            let accessible = p["多目的トイレ"].as_str() == Some("2");
            candidates.push(Candidate {
                name: if accessible {
                    "Accessible restroom"
                } else {
                    "Restroom"
                }
                .into(),
                kind: PoiKind::Restroom,
                level,
                at,
                aliases: if accessible {
                    vec!["Restroom".into()]
                } else {
                    Vec::new()
                },
                source,
            });
            continue;
        }
        let Some(fname) = facility_name else {
            skipped.push(SkippedItem {
                source,
                reason: "a facility without a name".into(),
            });
            continue;
        };
        // The facility that is the building itself: the one named as asked,
        // else one called a building ("... building", "...ビル").
        let is_building = match name {
            Some(b) => b.trim().eq_ignore_ascii_case(&fname),
            None => {
                building_name.is_none()
                    && (fname.to_lowercase().contains("building")
                        || p["名称:ja"]
                            .as_str()
                            .is_some_and(|ja| ja.trim().ends_with("ビル")))
            }
        };
        if is_building {
            building_name.get_or_insert(fname.clone());
            let door_name = door
                .and_then(|e| text(&e["properties"]["出入口の名称"]))
                .unwrap_or_else(|| "Entrance".into());
            candidates.push(Candidate {
                name: door_name,
                kind: PoiKind::Entrance,
                level,
                at,
                aliases: Vec::new(),
                source: format!(
                    "hulop:{}",
                    door.and_then(|e| text(&e["properties"]["出入口ID"]))
                        .unwrap_or(id)
                ),
            });
            continue;
        }
        let ja = text(&p["名称:ja"]).filter(|ja| *ja != fname);
        candidates.push(Candidate {
            name: fname,
            kind: PoiKind::Room,
            level,
            at,
            aliases: ja.into_iter().collect(),
            source,
        });
    }
    if graph_nodes > 0 {
        skipped.push(SkippedItem {
            source: "hulop:nodes".into(),
            reason: format!("{graph_nodes} routing nodes: positions of entrances, not POIs"),
        });
    }
    if links > 0 {
        skipped.push(SkippedItem {
            source: "hulop:links".into(),
            reason: format!("{links} routing links: Wayfinder plans on its own map"),
        });
    }
    let mut level_names = HashMap::new();
    for c in &candidates {
        level_names.insert(c.level, floor_name(c.level));
    }
    assemble(
        building_name.as_deref().unwrap_or(""),
        None,
        HULOP_LICENCE,
        &level_names,
        &extent,
        candidates,
        skipped,
    )
}

/// A HULOP floor (`"1"` = ground, `"-1"` = B1) as a level number.
fn floor(v: &Value) -> Option<i32> {
    let f: i32 = match v {
        Value::String(s) => s.trim().parse().ok()?,
        Value::Number(n) => n.as_i64()? as i32,
        _ => return None,
    };
    Some(if f > 0 { f - 1 } else { f })
}

fn floor_name(level: i32) -> String {
    if level >= 0 {
        format!("{}F", level + 1)
    } else {
        format!("B{}", -level)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> String {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../shared/data/hulop-mapservice-sample/MapData-sample.geojson");
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    #[test]
    fn the_mapservice_sample_becomes_a_building_with_its_facilities() {
        let r = import(&sample(), None).expect("import");
        let b = &r.building;
        assert_eq!(b.name, "Sample building");
        assert!(b.validate().is_ok());
        let names: Vec<(&str, PoiKind, i32)> = b
            .pois
            .iter()
            .map(|p| (p.name.as_str(), p.kind, p.level))
            .collect();
        assert!(
            names.contains(&("Auditorium", PoiKind::Room, 0)),
            "{names:?}"
        );
        assert!(
            names.contains(&("Entrance", PoiKind::Entrance, 0)),
            "{names:?}"
        );
        assert!(
            names.iter().any(|n| n.1 == PoiKind::Restroom && n.2 == 0),
            "{names:?}"
        );
        assert_eq!(b.levels[0].name.as_deref(), Some("1F"));
        assert!(
            r.provenance
                .iter()
                .all(|p| p.licence.as_deref() == Some(HULOP_LICENCE))
        );
        assert!(
            r.provenance
                .iter()
                .any(|p| p.source.as_deref() == Some("hulop:EDITOR_poi_1486112550616"))
        );
        assert!(r.skipped.iter().any(|s| s.reason.contains("routing links")));
        // The Auditorium is placed at its entrance node, west of the centre.
        let auditorium = b
            .pois
            .iter()
            .find(|p| p.name == "Auditorium")
            .expect("auditorium");
        let entrance = b
            .pois
            .iter()
            .find(|p| p.name == "Entrance")
            .expect("entrance");
        assert!(
            auditorium.at[1] > entrance.at[1],
            "the auditorium's door lies north of the entrance"
        );
    }

    #[test]
    fn bad_files_say_why() {
        assert!(
            import("{", None)
                .expect_err("json")
                .message
                .contains("JSON")
        );
        assert_eq!(
            import("{\"type\": \"Feature\"}", None)
                .expect_err("type")
                .field,
            "type"
        );
        assert_eq!(floor(&Value::from("1")), Some(0));
        assert_eq!(floor(&Value::from("-1")), Some(-1));
        assert_eq!(floor(&Value::from("3")), Some(2));
    }
}
