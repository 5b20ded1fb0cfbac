//! Static structures in a file: `[[world.obstacles]]` (the simulated site) and
//! `[[planning.obstacles]]` (the planning problem), each
//!
//! ```toml
//! [[world.obstacles]]
//! kind = "circle"            # a piling, a mooring
//! centre = [4.0, -2.0]       # m, world frame (x north, y east)
//! radius = 0.3               # m, > 0 and ≤ MAX_RADIUS
//!
//! [[world.obstacles]]
//! kind = "polygon"           # a hull section, a pier face
//! vertices = [[6.0, 1.0], [6.0, 3.0], [7.0, 3.0], [7.0, 1.0]]   # convex, either sense
//! ```
//!
//! A key that does not belong to the kind is an error; the geometry is checked by
//! [`thaus_core::obstacle::Obstacle`] (convex, at most
//! [`MAX_VERTICES`](thaus_core::obstacle::MAX_VERTICES) vertices).

use serde::Deserialize;
use thaus_core::InputError;
use thaus_core::obstacle::Obstacle;

use crate::fields::{must, must_not};

/// The largest number of structures in one list: each is a constraint per stage for the
/// planner and a distance per step for the simulator.
pub const MAX_OBSTACLES: usize = 32;

/// The kind of a structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleKind {
    /// A disc: `centre`, `radius`.
    Circle,
    /// A convex polygon: `vertices`.
    Polygon,
}

/// One `[[…obstacles]]` entry, as serde reads it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// `circle` or `polygon`.
    pub kind: ObstacleKind,
    /// The circle's centre (m).
    #[serde(default, deserialize_with = "crate::de::exact_opt")]
    pub centre: Option<[f64; 2]>,
    /// The circle's radius (m).
    #[serde(default)]
    pub radius: Option<f64>,
    /// The polygon's vertices (m), in order.
    #[serde(default, deserialize_with = "crate::de::exact_vec_opt")]
    pub vertices: Option<Vec<[f64; 2]>>,
}

/// The structures of `specs`, the list at key `field` (`world.obstacles`).
pub fn obstacles(field: &str, specs: &[ObstacleSpec]) -> Result<Vec<Obstacle>, InputError> {
    if specs.len() > MAX_OBSTACLES {
        return Err(thaus_core::validate::out_of_range(
            field,
            specs.len() as f64,
            &format!("at most {MAX_OBSTACLES} structures"),
        ));
    }
    specs
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let f = format!("{field}[{i}]");
            match s.kind {
                ObstacleKind::Circle => {
                    must(&format!("{f}.centre"), "circle", &s.centre)?;
                    must(&format!("{f}.radius"), "circle", &s.radius)?;
                    must_not(&format!("{f}.vertices"), "circle", &s.vertices)?;
                    let (c, r) = (s.centre.unwrap_or_default(), s.radius.unwrap_or_default());
                    if r > crate::MAX_RADIUS {
                        return Err(thaus_core::validate::out_of_range(
                            &format!("{f}.radius"),
                            r,
                            &format!("≤ {} m", crate::MAX_RADIUS),
                        ));
                    }
                    Obstacle::circle(&f, c, r)
                }
                ObstacleKind::Polygon => {
                    must(&format!("{f}.vertices"), "polygon", &s.vertices)?;
                    must_not(&format!("{f}.centre"), "polygon", &s.centre)?;
                    must_not(&format!("{f}.radius"), "polygon", &s.radius)?;
                    Obstacle::polygon(&f, s.vertices.as_deref().unwrap_or_default())
                }
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Vec<Obstacle>, String> {
        #[derive(Deserialize)]
        struct F {
            obstacles: Vec<ObstacleSpec>,
        }
        let f: F = toml::from_str(text).map_err(|e| e.to_string())?;
        obstacles("world.obstacles", &f.obstacles).map_err(|e| e.to_string())
    }

    #[test]
    fn both_kinds_parse_and_bad_keys_are_named() {
        let ok = parse(
            r#"
            [[obstacles]]
            kind = "circle"
            centre = [4.0, -2.0]
            radius = 0.3
            [[obstacles]]
            kind = "polygon"
            vertices = [[6.0, 1.0], [6.0, 3.0], [7.0, 3.0], [7.0, 1.0]]
            "#,
        )
        .unwrap();
        assert_eq!(ok.len(), 2);
        assert_eq!(ok[1].faces().len(), 4);
        for (text, key) in [
            (
                "kind = \"circle\"\ncentre = [0.0, 0.0]",
                "world.obstacles[0].radius",
            ),
            (
                "kind = \"circle\"\ncentre = [0.0, 0.0]\nradius = -1.0",
                "world.obstacles[0].radius",
            ),
            (
                "kind = \"circle\"\ncentre = [0.0, 0.0]\nradius = 1e9",
                "world.obstacles[0].radius",
            ),
            (
                "kind = \"circle\"\ncentre = [0.0, 0.0]\nradius = 1.0\nvertices = [[0.0, 0.0]]",
                "world.obstacles[0].vertices",
            ),
            (
                "kind = \"polygon\"\nvertices = [[0.0, 0.0], [1.0, 0.0]]",
                "world.obstacles[0].vertices",
            ),
            (
                "kind = \"polygon\"\nvertices = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]\nradius = 1.0",
                "world.obstacles[0].radius",
            ),
        ] {
            let e = parse(&format!("[[obstacles]]\n{text}")).unwrap_err();
            assert!(e.starts_with(key), "{text}: {e}");
        }
        // Unknown keys and kinds, and a short coordinate, are refused by serde.
        assert!(parse("[[obstacles]]\nkind = \"square\"").is_err());
        assert!(parse("[[obstacles]]\nkind = \"circle\"\ncentre = [0.0]\nradius = 1.0").is_err());
        assert!(
            parse("[[obstacles]]\nkind = \"circle\"\ncenter = [0.0, 0.0]\nradius = 1.0").is_err()
        );
    }
}
