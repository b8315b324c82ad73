//! OpenStreetMap Simple Indoor Tagging (`.osm` XML, as JOSM or the OSM API
//! write it) to a building.
//!
//! What becomes a POI (at the node, or at the centroid of the closed way):
//! - `indoor=room` with a `name` (kind from `room=*` / `amenity=*`:
//!   toilets -> restroom, office -> office, entrance -> entrance, others
//!   -> room); unnamed toilets are kept as "Toilets" (with women / men
//!   when tagged), other unnamed rooms are skipped;
//! - `highway=elevator` ("Elevator") and `stairs=yes` / `highway=steps`
//!   with a level ("Stairs");
//! - named `entrance=*` / `door=*` nodes (exits when `entrance=exit` or
//!   `emergency`).
//!
//! Levels: `level=0`, `-1`, or several (`0;1`, `-1;0`): such a POI is put
//! on each of its levels. Elements without a `level` are skipped (Simple
//! Indoor Tagging requires one). Everything else (corridors, walls,
//! building outlines, parking) is not a POI and is left out silently,
//! except that building outlines give the address and the extent. Each POI
//! keeps its source (`osm:way/ID`) and the ODbL attribution.

use std::collections::HashMap;

use roxmltree::{Document, Node};
use wayfinder_api::building::{GeoPoint, PoiKind};
use wayfinder_api::catalog::SkippedItem;

use super::{Candidate, ImportError, ImportResult, assemble};

/// The licence and attribution of OpenStreetMap data.
pub const OSM_LICENCE: &str = "ODbL 1.0, (c) OpenStreetMap contributors";

/// Imports an `.osm` file; `name` overrides (or supplies) the building's
/// name.
pub fn import(xml: &str, name: Option<&str>) -> Result<ImportResult, ImportError> {
    let doc = Document::parse(xml)
        .map_err(|e| ImportError::malformed(format!("not valid OSM XML: {e}")))?;
    let root = doc.root_element();
    if root.tag_name().name() != "osm" {
        return Err(ImportError::new(
            "",
            format!(
                "not an OSM file: the root element is <{}>, not <osm>",
                root.tag_name().name()
            ),
        ));
    }
    let mut nodes: HashMap<&str, GeoPoint> = HashMap::new();
    for n in root.children().filter(|n| n.has_tag_name("node")) {
        let (Some(id), Some(lat), Some(lon)) =
            (n.attribute("id"), n.attribute("lat"), n.attribute("lon"))
        else {
            continue;
        };
        if let (Ok(lat), Ok(lon)) = (lat.parse(), lon.parse()) {
            nodes.insert(id, GeoPoint { lat, lon });
        }
    }
    let mut candidates = Vec::new();
    let mut skipped = Vec::new();
    let mut extent = Vec::new();
    let mut address: Option<(f64, String)> = None;
    let mut building_name: Option<String> = None;
    for el in root.children().filter(|n| n.is_element()) {
        let kind = el.tag_name().name();
        if kind != "node" && kind != "way" {
            continue;
        }
        let id = el.attribute("id").unwrap_or("?");
        let source = format!("osm:{kind}/{id}");
        let tags = tags_of(&el);
        let position = match kind {
            "node" => nodes.get(id).copied(),
            _ => way_centroid(&el, &nodes, &mut extent),
        };
        if tags.contains_key("building") || tags.get("indoor") == Some(&"area") {
            if let Some(a) = address_of(&tags) {
                let area = way_area(&el, &nodes);
                if address.as_ref().is_none_or(|(best, _)| area > *best) {
                    address = Some((area, a));
                }
            }
            if let Some(n) = tags.get("name")
                && building_name.is_none()
                && !tags.contains_key("indoor")
                && tags.get("building") != Some(&"yes")
            {
                building_name = Some((*n).to_string());
            }
            if !tags.contains_key("indoor") && !tags.contains_key("level") {
                continue;
            }
        }
        let Some((poi_kind, default_name)) = classify(&tags) else {
            continue;
        };
        let name = match (tags.get("name"), default_name) {
            (Some(n), _) if !n.trim().is_empty() => (*n).to_string(),
            (_, Some(d)) => d,
            _ => {
                skipped.push(SkippedItem {
                    source,
                    reason: format!("{} without a name", describe(&tags)),
                });
                continue;
            }
        };
        let Some(level_tag) = tags.get("level") else {
            skipped.push(SkippedItem {
                source,
                reason: format!("\"{name}\" has no level tag"),
            });
            continue;
        };
        let levels = match parse_levels(level_tag) {
            Ok(l) => l,
            Err(why) => {
                skipped.push(SkippedItem {
                    source,
                    reason: format!("\"{name}\": {why}"),
                });
                continue;
            }
        };
        let Some(at) = position else {
            skipped.push(SkippedItem {
                source,
                reason: format!("\"{name}\": its nodes are not in the file"),
            });
            continue;
        };
        let mut aliases = Vec::new();
        for key in ["short_name", "alt_name", "ref", "official_name"] {
            if let Some(v) = tags.get(key) {
                aliases.extend(
                    v.split(';')
                        .map(|s| s.trim().to_string())
                        .filter(|s| !s.is_empty()),
                );
            }
        }
        for level in levels {
            candidates.push(Candidate {
                name: name.clone(),
                kind: poi_kind,
                level,
                at,
                aliases: aliases.clone(),
                source: source.clone(),
            });
        }
    }
    if candidates.is_empty() && skipped.is_empty() {
        return Err(ImportError::new(
            "",
            "the file has no indoor POIs (indoor=room, highway=elevator, entrance=*)",
        ));
    }
    // The file's bounds, if given, frame the building too.
    if let Some(b) = root.children().find(|n| n.has_tag_name("bounds")) {
        for (lat, lon) in [("minlat", "minlon"), ("maxlat", "maxlon")] {
            if let (Some(Ok(lat)), Some(Ok(lon))) = (
                b.attribute(lat).map(str::parse::<f64>),
                b.attribute(lon).map(str::parse::<f64>),
            ) {
                extent.push(GeoPoint { lat, lon });
            }
        }
    }
    let name = name
        .map(str::to_string)
        .or(building_name)
        .unwrap_or_default();
    assemble(
        &name,
        address.map(|a| a.1),
        OSM_LICENCE,
        &HashMap::new(),
        &extent,
        candidates,
        skipped,
    )
}

fn tags_of<'a>(el: &Node<'a, 'a>) -> HashMap<&'a str, &'a str> {
    el.children()
        .filter(|n| n.has_tag_name("tag"))
        .filter_map(|t| Some((t.attribute("k")?, t.attribute("v")?)))
        .collect()
}

/// The POI kind of an element and, for kinds worth keeping without a name,
/// the name to give it; None: not a POI.
fn classify(tags: &HashMap<&str, &str>) -> Option<(PoiKind, Option<String>)> {
    let get = |k: &str| tags.get(k).copied();
    if get("highway") == Some("elevator") {
        return Some((PoiKind::Elevator, Some("Elevator".into())));
    }
    if get("stairs") == Some("yes") || get("highway") == Some("steps") {
        return Some((PoiKind::Stairs, Some("Stairs".into())));
    }
    if get("indoor") == Some("room") {
        let toilets = get("room") == Some("toilets") || get("amenity") == Some("toilets");
        if toilets {
            let who = match (get("female"), get("male")) {
                (Some("yes"), Some("no")) => "Toilets (women)",
                (Some("no"), Some("yes")) => "Toilets (men)",
                _ => "Toilets",
            };
            return Some((PoiKind::Restroom, Some(who.into())));
        }
        let kind = match get("room") {
            Some("office") => PoiKind::Office,
            Some("entrance") => PoiKind::Entrance,
            Some("kitchen") => PoiKind::Kitchen,
            _ => PoiKind::Room,
        };
        return Some((kind, None));
    }
    if get("entrance").is_some() || get("door").is_some_and(|d| d != "no") {
        let kind = match get("entrance") {
            Some("exit" | "emergency") => PoiKind::Exit,
            _ => PoiKind::Entrance,
        };
        return Some((kind, None));
    }
    None
}

fn describe(tags: &HashMap<&str, &str>) -> String {
    ["indoor", "room", "entrance", "door", "highway"]
        .iter()
        .filter_map(|k| tags.get(k).map(|v| format!("{k}={v}")))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `0`, `-1`, `0;1`, `-1;0` (and ranges `0-2`) to level numbers.
fn parse_levels(text: &str) -> Result<Vec<i32>, String> {
    let mut out = Vec::new();
    for part in text.split(';').map(str::trim).filter(|s| !s.is_empty()) {
        // A range a-b (a may be negative: -2-0).
        let range = part
            .char_indices()
            .skip(1)
            .find(|&(_, c)| c == '-')
            .map(|(i, _)| (&part[..i], &part[i + 1..]));
        match range {
            Some((a, b)) => {
                let (a, b): (i32, i32) = (
                    a.parse()
                        .map_err(|_| format!("level \"{text}\" is not a level number"))?,
                    b.parse()
                        .map_err(|_| format!("level \"{text}\" is not a level number"))?,
                );
                if b < a || b - a > 50 {
                    return Err(format!("level range \"{part}\" is not usable"));
                }
                out.extend(a..=b);
            }
            None => {
                let v: f64 = part
                    .parse()
                    .map_err(|_| format!("level \"{text}\" is not a level number"))?;
                if v.fract() != 0.0 {
                    return Err(format!(
                        "level {v} is a mezzanine (half level), not supported"
                    ));
                }
                out.push(v as i32);
            }
        }
    }
    out.sort_unstable();
    out.dedup();
    if out.is_empty() {
        return Err(format!("level \"{text}\" is empty"));
    }
    Ok(out)
}

fn way_points(way: &Node, nodes: &HashMap<&str, GeoPoint>) -> Option<Vec<GeoPoint>> {
    way.children()
        .filter(|n| n.has_tag_name("nd"))
        .map(|nd| nd.attribute("ref").and_then(|r| nodes.get(r).copied()))
        .collect()
}

/// Area-weighted centroid of a closed way (the mean of its nodes if open
/// or degenerate); its nodes join the extent.
fn way_centroid(
    way: &Node,
    nodes: &HashMap<&str, GeoPoint>,
    extent: &mut Vec<GeoPoint>,
) -> Option<GeoPoint> {
    let pts = way_points(way, nodes)?;
    if pts.is_empty() {
        return None;
    }
    extent.extend(&pts);
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    let (x0, y0) = (pts[0].lon, pts[0].lat);
    for w in pts.windows(2) {
        let (xa, ya, xb, yb) = (w[0].lon - x0, w[0].lat - y0, w[1].lon - x0, w[1].lat - y0);
        let cross = xa * yb - xb * ya;
        a += cross;
        cx += (xa + xb) * cross;
        cy += (ya + yb) * cross;
    }
    if a.abs() > 1e-18 {
        Some(GeoPoint {
            lat: y0 + cy / (3.0 * a),
            lon: x0 + cx / (3.0 * a),
        })
    } else {
        let n = pts.len() as f64;
        Some(GeoPoint {
            lat: pts.iter().map(|p| p.lat).sum::<f64>() / n,
            lon: pts.iter().map(|p| p.lon).sum::<f64>() / n,
        })
    }
}

/// Absolute area of a way in square degrees (for picking the largest).
fn way_area(way: &Node, nodes: &HashMap<&str, GeoPoint>) -> f64 {
    let Some(pts) = way_points(way, nodes) else {
        return 0.0;
    };
    pts.windows(2)
        .map(|w| w[0].lon * w[1].lat - w[1].lon * w[0].lat)
        .sum::<f64>()
        .abs()
        / 2.0
}

fn address_of(tags: &HashMap<&str, &str>) -> Option<String> {
    let street = tags.get("addr:street")?;
    let number = tags
        .get("addr:housenumber")
        .map_or(String::new(), |n| format!("{n} "));
    let city = match (tags.get("addr:postcode"), tags.get("addr:city")) {
        (Some(p), Some(c)) => format!(", {p} {c}"),
        (None, Some(c)) => format!(", {c}"),
        _ => String::new(),
    };
    Some(format!("{number}{street}{city}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    const CASERNE: &str = "../../shared/data/osm-indoor-caserne-de-bonne/caserne.osm";

    fn caserne() -> String {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(CASERNE);
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    #[test]
    fn every_named_room_of_the_caserne_de_bonne_becomes_a_poi_on_its_level() {
        let xml = caserne();
        let r = import(&xml, Some("Caserne de Bonne")).expect("import");
        let b = &r.building;
        assert!(b.validate().is_ok());
        assert_eq!(r.provenance.len(), b.pois.len());
        assert!(
            r.provenance
                .iter()
                .all(|p| p.licence.as_deref() == Some(OSM_LICENCE))
        );
        // Every named indoor=room with a level, on each of its levels
        // (independently of the importer: straight from the XML).
        let doc = Document::parse(&xml).expect("xml");
        let mut expected = 0;
        for el in doc
            .root_element()
            .children()
            .filter(|n| n.has_tag_name("way"))
        {
            let tags = tags_of(&el);
            if tags.get("indoor") != Some(&"room") || !tags.contains_key("name") {
                continue;
            }
            let source = format!("osm:way/{}", el.attribute("id").expect("id"));
            let Some(level) = tags.get("level") else {
                assert!(
                    r.skipped
                        .iter()
                        .any(|s| s.source == source && s.reason.contains("no level")),
                    "{source} reported"
                );
                continue;
            };
            for l in level.split(';') {
                let l: i32 = l.parse().expect("level");
                expected += 1;
                let found = b.pois.iter().zip(&r.provenance).any(|(p, prov)| {
                    prov.source.as_deref() == Some(source.as_str())
                        && p.level == l
                        && (p.name == tags["name"] || p.aliases.iter().any(|a| a == tags["name"]))
                });
                assert!(found, "{} ({source}) on level {l}", tags["name"]);
            }
        }
        assert!(expected >= 38, "{expected}");
        // Names that two POIs share are made unique, the plain name an alias.
        let monoprix: Vec<_> = b
            .pois
            .iter()
            .filter(|p| p.name.starts_with("Monoprix"))
            .collect();
        assert_eq!(monoprix.len(), 2);
        assert!(
            monoprix
                .iter()
                .all(|p| p.aliases.contains(&"Monoprix".to_string()))
        );
        assert!(b.pois.iter().any(|p| p.kind == PoiKind::Elevator));
        assert!(
            b.pois
                .iter()
                .any(|p| p.kind == PoiKind::Restroom && p.name.contains("women"))
        );
        assert!(
            b.pois
                .iter()
                .any(|p| p.name == "Entrée Vercors" && p.kind == PoiKind::Entrance)
        );
        assert!(
            r.skipped
                .iter()
                .any(|s| s.reason.contains("without a name"))
        );
        let levels: Vec<i32> = b.levels.iter().map(|l| l.level).collect();
        assert_eq!(levels, [-1, 0, 1, 2]);
        // The centre is about 300 m x 200 m; the address from the largest outline.
        assert!(
            b.levels[0].size[0] > 200.0 && b.levels[0].size[0] < 500.0,
            "{:?}",
            b.levels[0].size
        );
        assert!(
            b.address.as_deref().is_some_and(|a| a.contains("Grenoble")),
            "{:?}",
            b.address
        );
        assert!((b.origin.lat - 45.18).abs() < 0.01 && (b.origin.lon - 5.72).abs() < 0.01);
    }

    #[test]
    fn bad_files_say_why() {
        assert!(
            import("<osm>", None)
                .expect_err("xml")
                .message
                .contains("XML")
        );
        assert!(
            import("<gpx/>", None)
                .expect_err("root")
                .message
                .contains("<gpx>")
        );
        let e = import(&caserne(), None).expect_err("no name");
        assert_eq!(e.field, "name");
        assert_eq!(parse_levels("-1;0"), Ok(vec![-1, 0]));
        assert_eq!(parse_levels("-2-0"), Ok(vec![-2, -1, 0]));
        assert!(parse_levels("0.5").is_err());
        assert!(parse_levels("ground").is_err());
    }
}
