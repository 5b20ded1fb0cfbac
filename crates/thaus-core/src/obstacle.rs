//! Static structures of a work site, in the world frame (x north, y east; docs/spec.md §1):
//! circles (pilings, moorings) and convex polygons (a hull section, a pier face).
//!
//! Only geometry lives here; the chance constraints built on it are in `thaus-rhc`, the
//! repulsion in `thaus-reactive`, the collision count in `thaus-sim`.
//!
//! A convex polygon with vertices v₀ … v_{n−1}, stored counter-clockwise in the (x, y)
//! plane (positive shoelace area; a clockwise input is reversed), is the intersection of
//! its faces' half-planes: face k, from v_k to v_{k+1}, has the outward unit normal n_k
//! and offset c_k = n_kᵀv_k, and
//!
//! ```text
//! p ∈ polygon  ⟺  n_kᵀp ≤ c_k for every k.
//! ```
//!
//! So n_kᵀp ≥ c_k + r for any one face k puts the whole disc of radius r about p outside
//! the polygon: the linear constraint of one face implies the polygon constraint. That is
//! why a chance constraint on one face is conservative for the polygon.
//!
//! ```
//! use nalgebra::Vector2;
//! use thaus_core::obstacle::Obstacle;
//!
//! let pier = Obstacle::polygon("pier", &[[0.0, 0.0], [0.0, 2.0], [1.0, 2.0], [1.0, 0.0]])?;
//! let p = Vector2::new(3.0, 1.0);
//! assert!((pier.signed_distance(&p) - 2.0).abs() < 1e-12);
//! let face = pier.faces()[pier.separating_face(&p)];
//! assert_eq!(face.normal, Vector2::new(1.0, 0.0));
//! let bad = Obstacle::circle("piling", [0.0, 0.0], -1.0);
//! assert_eq!(bad.unwrap_err().field(), "piling.radius");
//! # Ok::<(), thaus_core::InputError>(())
//! ```

use nalgebra::Vector2;

use crate::validate::{self, InputError};

/// The largest number of vertices accepted for one polygon; more is almost certainly a
/// mistake (a tessellated mesh), and every vertex is a face the planner may consider.
pub const MAX_VERTICES: usize = 64;

/// One face of a convex polygon: the points q with `normal`ᵀq ≤ `offset` are on the
/// polygon's side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Face {
    /// The outward unit normal n_k.
    pub normal: Vector2<f64>,
    /// c_k = n_kᵀv_k.
    pub offset: f64,
}

impl Face {
    /// n_kᵀp − c_k: how far `p` is outside this face's half-plane (negative on the
    /// polygon's side).
    pub fn margin(&self, p: &Vector2<f64>) -> f64 {
        self.normal.dot(p) - self.offset
    }
}

/// A static structure.
#[derive(Debug, Clone, PartialEq)]
pub enum Obstacle {
    /// A disc (a piling, a mooring).
    Circle {
        /// The centre (m).
        centre: Vector2<f64>,
        /// The radius (m), positive.
        radius: f64,
    },
    /// A convex polygon.
    Polygon {
        /// The vertices, counter-clockwise in the (x, y) plane.
        vertices: Vec<Vector2<f64>>,
        /// The faces, face k from vertex k to vertex k + 1 (mod n).
        faces: Vec<Face>,
    },
}

impl Obstacle {
    /// A circle; `field` names it in errors (`field.centre[0]`, `field.radius`).
    pub fn circle(field: &str, centre: [f64; 2], radius: f64) -> Result<Self, InputError> {
        validate::finite(&format!("{field}.centre[0]"), centre[0])?;
        validate::finite(&format!("{field}.centre[1]"), centre[1])?;
        validate::positive(&format!("{field}.radius"), radius)?;
        Ok(Self::Circle {
            centre: Vector2::new(centre[0], centre[1]),
            radius,
        })
    }

    /// A convex polygon from its vertices in order, either sense; `field` names it in
    /// errors (`field.vertices[k][j]`, `field.vertices`). Refused: fewer than three or
    /// more than [`MAX_VERTICES`] vertices, a non-finite coordinate, repeated or collinear
    /// consecutive vertices, and a polygon that is not convex (or winds more than once).
    pub fn polygon(field: &str, vertices: &[[f64; 2]]) -> Result<Self, InputError> {
        let name = format!("{field}.vertices");
        let n = vertices.len();
        if !(3..=MAX_VERTICES).contains(&n) {
            return Err(validate::out_of_range(
                &name,
                n as f64,
                &format!("3 to {MAX_VERTICES} vertices"),
            ));
        }
        let mut v = Vec::with_capacity(n);
        for (k, q) in vertices.iter().enumerate() {
            validate::finite(&format!("{name}[{k}][0]"), q[0])?;
            validate::finite(&format!("{name}[{k}][1]"), q[1])?;
            v.push(Vector2::new(q[0], q[1]));
        }
        // Orientation from the shoelace area; then every turn, in the order given, must
        // have its sign and the turning must add up to one revolution (a pentagram turns
        // twice).
        let area2: f64 = (0..n).map(|k| cross(&v[k], &v[(k + 1) % n])).sum();
        let sense = if area2 < 0.0 { -1.0 } else { 1.0 };
        let value = vertices
            .iter()
            .map(|q| format!("[{}, {}]", validate::compact(q[0]), validate::compact(q[1])))
            .collect::<Vec<_>>()
            .join(", ");
        let invalid = |reason: String| InputError::Invalid {
            field: name.clone(),
            value: format!("[{value}]"),
            reason,
        };
        let scale = v.iter().map(|q| q.norm()).fold(1.0, f64::max);
        let mut turning = 0.0;
        for k in 0..n {
            let e0 = v[(k + 1) % n] - v[k];
            let e1 = v[(k + 2) % n] - v[(k + 1) % n];
            if e0.norm() <= 1e-9 * scale {
                return Err(invalid(format!(
                    "vertices {k} and {} coincide",
                    (k + 1) % n
                )));
            }
            let turn = sense * cross(&e0, &e1);
            if turn <= 1e-12 * e0.norm() * e1.norm() {
                return Err(invalid(format!(
                    "must be a convex polygon with no three consecutive vertices collinear; \
                     it is not at vertex {}",
                    (k + 1) % n
                )));
            }
            turning += turn.atan2(e0.dot(&e1));
        }
        if (turning - std::f64::consts::TAU).abs() > 1e-6 {
            return Err(invalid(
                "the vertices wind more than once; give a convex polygon's vertices in order"
                    .into(),
            ));
        }
        if sense < 0.0 {
            v.reverse();
        }
        let faces = (0..n)
            .map(|k| {
                let e = v[(k + 1) % n] - v[k];
                // Counter-clockwise in (x, y): the outward normal is the edge turned by −90°.
                let normal = Vector2::new(e.y, -e.x).normalize();
                Face {
                    normal,
                    offset: normal.dot(&v[k]),
                }
            })
            .collect();
        Ok(Self::Polygon { vertices: v, faces })
    }

    /// The polygon's faces; none for a circle.
    pub fn faces(&self) -> &[Face] {
        match self {
            Self::Circle { .. } => &[],
            Self::Polygon { faces, .. } => faces,
        }
    }

    /// The face whose half-plane `p` is furthest outside, max_k n_kᵀp − c_k (0 for a
    /// circle). For a point outside the polygon its margin is positive; it is the face the
    /// planners linearise about.
    pub fn separating_face(&self, p: &Vector2<f64>) -> usize {
        let mut best = (0, f64::NEG_INFINITY);
        for (k, f) in self.faces().iter().enumerate() {
            let m = f.margin(p);
            if m > best.1 {
                best = (k, m);
            }
        }
        best.0
    }

    /// The Euclidean distance from `p` to the structure, negative inside (minus the depth
    /// to the boundary).
    pub fn signed_distance(&self, p: &Vector2<f64>) -> f64 {
        let (d, _) = self.distance_and_direction(p);
        d
    }

    /// The signed distance from `p` (as [`signed_distance`](Self::signed_distance)) and the
    /// unit direction in which it grows fastest (away from the structure). At a circle's
    /// centre, or on a polygon's medial axis inside, one of the equal directions is taken.
    pub fn distance_and_direction(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>) {
        match self {
            Self::Circle { centre, radius } => {
                let d = p - centre;
                let r = d.norm();
                let dir = if r > 0.0 { d / r } else { Vector2::x() };
                (r - radius, dir)
            }
            Self::Polygon { vertices, faces } => {
                let k = self.separating_face(p);
                if faces[k].margin(p) <= 0.0 {
                    // Inside: the nearest face is the least violated one.
                    return (faces[k].margin(p), faces[k].normal);
                }
                // Outside: the nearest point of the boundary, over the edge segments.
                let n = vertices.len();
                let mut best = (f64::INFINITY, Vector2::x());
                for k in 0..n {
                    let a = vertices[k];
                    let e = vertices[(k + 1) % n] - a;
                    let s = ((p - a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
                    let d = p - (a + e * s);
                    let r = d.norm();
                    if r < best.0 {
                        best = (r, if r > 0.0 { d / r } else { faces[k].normal });
                    }
                }
                best
            }
        }
    }
}

fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Obstacle {
        Obstacle::polygon("p", &[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]).unwrap()
    }

    #[test]
    fn either_sense_gives_the_same_faces() {
        let ccw = square();
        let cw = Obstacle::polygon("p", &[[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]]).unwrap();
        let mut a: Vec<_> = ccw.faces().iter().map(|f| (f.normal, f.offset)).collect();
        let mut b: Vec<_> = cw.faces().iter().map(|f| (f.normal, f.offset)).collect();
        let key = |x: &(Vector2<f64>, f64)| (x.0.x * 10.0 + x.0.y).to_bits();
        a.sort_by_key(key);
        b.sort_by_key(key);
        assert_eq!(a, b);
        // Every vertex lies on its own faces and inside the others.
        for f in ccw.faces() {
            for q in [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]] {
                assert!(f.margin(&Vector2::new(q[0], q[1])) <= 1e-15);
            }
        }
    }

    #[test]
    fn signed_distance_inside_outside_and_at_a_corner() {
        let s = square();
        assert!((s.signed_distance(&Vector2::new(0.5, 0.5)) + 0.5).abs() < 1e-15);
        assert!((s.signed_distance(&Vector2::new(0.5, 3.0)) - 2.0).abs() < 1e-15);
        let corner = s.signed_distance(&Vector2::new(2.0, 2.0));
        assert!((corner - 2f64.sqrt()).abs() < 1e-15);
        let (_, dir) = s.distance_and_direction(&Vector2::new(2.0, 2.0));
        assert!((dir - Vector2::new(1.0, 1.0).normalize()).norm() < 1e-15);
        let c = Obstacle::circle("c", [1.0, 1.0], 0.5).unwrap();
        assert!((c.signed_distance(&Vector2::new(1.0, 3.0)) - 1.5).abs() < 1e-15);
    }

    #[test]
    fn the_separating_face_of_an_outside_point_separates_it() {
        let hex: Vec<[f64; 2]> = (0..6)
            .map(|k| {
                let a = k as f64 * std::f64::consts::PI / 3.0;
                [2.0 + a.cos(), -1.0 + 1.5 * a.sin()]
            })
            .collect();
        let h = Obstacle::polygon("h", &hex).unwrap();
        for i in 0..40 {
            for j in 0..40 {
                let p = Vector2::new(-2.0 + 0.2 * i as f64, -5.0 + 0.2 * j as f64);
                let d = h.signed_distance(&p);
                let m = h.faces()[h.separating_face(&p)].margin(&p);
                // The face margin never exceeds the true distance (it is conservative) and
                // is positive exactly outside.
                assert!(m <= d + 1e-12, "{p:?}: margin {m} > distance {d}");
                if d.abs() > 1e-9 {
                    assert_eq!(m > 0.0, d > 0.0, "{p:?}");
                }
            }
        }
    }

    #[test]
    fn bad_polygons_are_named() {
        let e = Obstacle::polygon("w.obstacles[1]", &[[0.0, 0.0], [1.0, 0.0]]).unwrap_err();
        assert_eq!(e.field(), "w.obstacles[1].vertices");
        let e = Obstacle::polygon("o", &[[0.0, 0.0], [1.0, f64::NAN], [0.0, 1.0]]).unwrap_err();
        assert_eq!(e.field(), "o.vertices[1][1]");
        // Not convex: an arrow head.
        let e =
            Obstacle::polygon("o", &[[0.0, 0.0], [2.0, 1.0], [0.0, 2.0], [0.5, 1.0]]).unwrap_err();
        assert!(e.to_string().contains("convex"), "{e}");
        // Collinear and repeated vertices.
        assert!(Obstacle::polygon("o", &[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]]).is_err());
        assert!(Obstacle::polygon("o", &[[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]).is_err());
        // A pentagram winds twice.
        let star: Vec<[f64; 2]> = (0..5)
            .map(|k| {
                let a = k as f64 * 4.0 * std::f64::consts::PI / 5.0;
                [a.cos(), a.sin()]
            })
            .collect();
        assert!(Obstacle::polygon("o", &star).is_err());
        assert_eq!(
            Obstacle::circle("c", [0.0, f64::INFINITY], 1.0)
                .unwrap_err()
                .field(),
            "c.centre[1]"
        );
    }
}
