//! Distance to polygons and polylines (issue 14, first part): the nearest feature (edge or
//! vertex), the distance and its gradient, for obstacles that are not discs (a breakwater, an
//! island, a pier, a coastline, the banks of a channel).
//!
//! For a point p and a segment [a, b] with t = clamp((p − a)·(b − a)/|b − a|², 0, 1), the
//! nearest point is q = a + t(b − a); the nearest feature is the edge's interior for
//! 0 < t < 1 and a vertex otherwise. The distance to a shape is the least over its segments;
//! its gradient is (p − q)/|p − q|, the unit vector from the nearest point towards p. Both are
//! continuous where the nearest feature changes from an edge to its end vertex (the two give
//! the same q there); the gradient jumps only on the medial axis (points with two nearest
//! features at distinct points), where the distance itself stays continuous.
//!
//! A [`Polygon`] is closed and has an inside: its signed distance is negative inside (even–odd
//! rule, which for a simple polygon is the usual inside), and its gradient still points away
//! from the boundary towards the outside (for p inside, −(p − q)/|p − q|). A [`Polyline`] is
//! open (a pier, a coastline, a bank) and has no inside.
//!
//! The queries are O(edges) and allocate nothing; an index over the edges' bounding boxes for
//! large coastlines belongs to the simulation layer's candidate lists.

use nalgebra::Vector2;

/// Below this distance (m) the gradient is undefined (p lies on the shape): [`Nearest::gradient`]
/// is then the edge's normal (left of its direction) rather than a division by ~0.
pub const ON_SHAPE: f64 = 1e-12;

/// Which feature of a shape is nearest: the interior of edge k (from vertex k to k + 1), or
/// vertex k.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    /// The open edge from vertex `k` to vertex `k + 1` (wrapping for a polygon).
    Edge(usize),
    /// Vertex `k`.
    Vertex(usize),
}

/// The nearest point of a shape to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearest {
    /// Distance (m): ≥ 0 for a polyline; signed for a polygon (negative inside).
    pub distance: f64,
    /// The nearest point on the shape (m).
    pub point: Vector2<f64>,
    /// ∂distance/∂p (unit vector): away from the shape (for a polygon, towards its outside).
    pub gradient: Vector2<f64>,
    /// The nearest feature.
    pub feature: Feature,
}

/// An open chain of segments through at least two points (m).
#[derive(Clone, Debug, PartialEq)]
pub struct Polyline {
    points: Vec<Vector2<f64>>,
}

/// A closed polygon (convex or not) through at least three points (m), the last joined to the
/// first.
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    points: Vec<Vector2<f64>>,
}

/// Why a shape cannot be built.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ShapeError {
    /// Too few points for the shape (a polyline needs 2, a polygon 3).
    #[error("{found} points: a {shape} needs at least {needed}")]
    TooFewPoints {
        /// "polyline" or "polygon".
        shape: &'static str,
        /// Points needed.
        needed: usize,
        /// Points given.
        found: usize,
    },
    /// A coordinate is not finite.
    #[error("point {index} is not finite")]
    NonFinite {
        /// The point's index.
        index: usize,
    },
    /// Two consecutive points coincide (a zero-length edge has no direction).
    #[error("points {index} and {next} coincide: an edge of zero length")]
    ZeroLengthEdge {
        /// The first point's index.
        index: usize,
        /// The next point's index.
        next: usize,
    },
}

fn check(points: &[Vector2<f64>], closed: bool) -> Result<(), ShapeError> {
    let (shape, needed) = if closed {
        ("polygon", 3)
    } else {
        ("polyline", 2)
    };
    if points.len() < needed {
        return Err(ShapeError::TooFewPoints {
            shape,
            needed,
            found: points.len(),
        });
    }
    if let Some(index) = points
        .iter()
        .position(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(ShapeError::NonFinite { index });
    }
    let edges = if closed {
        points.len()
    } else {
        points.len() - 1
    };
    for index in 0..edges {
        let next = (index + 1) % points.len();
        if points[index] == points[next] {
            return Err(ShapeError::ZeroLengthEdge { index, next });
        }
    }
    Ok(())
}

/// The nearest point of segment [a, b] to p: (squared distance, point, t ∈ [0, 1]).
#[inline]
fn segment(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> (f64, Vector2<f64>, f64) {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    let q = a + ab * t;
    ((p - q).norm_squared(), q, t)
}

/// Least distance over the edges `(k, k + 1)` for k in `0..edges` (indices mod n).
fn nearest(points: &[Vector2<f64>], edges: usize, p: Vector2<f64>) -> Nearest {
    let n = points.len();
    let (mut best, mut at, mut edge, mut t_best) = (f64::INFINITY, points[0], 0, 0.0);
    for k in 0..edges {
        let (d2, q, t) = segment(p, points[k], points[(k + 1) % n]);
        if d2 < best {
            (best, at, edge, t_best) = (d2, q, k, t);
        }
    }
    let feature = if t_best <= 0.0 {
        Feature::Vertex(edge)
    } else if t_best >= 1.0 {
        Feature::Vertex((edge + 1) % n)
    } else {
        Feature::Edge(edge)
    };
    let distance = best.sqrt();
    let gradient = if distance > ON_SHAPE {
        (p - at) / distance
    } else {
        let d = points[(edge + 1) % n] - points[edge];
        Vector2::new(-d.y, d.x).normalize()
    };
    Nearest {
        distance,
        point: at,
        gradient,
        feature,
    }
}

impl Polyline {
    /// A polyline through `points` (m): at least 2, finite, no two consecutive equal.
    pub fn new(points: Vec<Vector2<f64>>) -> Result<Self, ShapeError> {
        check(&points, false)?;
        Ok(Self { points })
    }

    /// The points (m).
    pub fn points(&self) -> &[Vector2<f64>] {
        &self.points
    }

    /// Number of edges (points − 1).
    pub fn edge_count(&self) -> usize {
        self.points.len() - 1
    }

    /// The nearest point to `p` (m), its distance (≥ 0) and gradient. O(edges), no allocation.
    pub fn nearest(&self, p: Vector2<f64>) -> Nearest {
        nearest(&self.points, self.edge_count(), p)
    }
}

impl Polygon {
    /// A closed polygon through `points` (m): at least 3, finite, no two consecutive equal
    /// (the last is joined to the first; do not repeat the first point at the end).
    pub fn new(points: Vec<Vector2<f64>>) -> Result<Self, ShapeError> {
        check(&points, true)?;
        Ok(Self { points })
    }

    /// The vertices (m).
    pub fn points(&self) -> &[Vector2<f64>] {
        &self.points
    }

    /// Number of edges (= vertices).
    pub fn edge_count(&self) -> usize {
        self.points.len()
    }

    /// Whether `p` lies inside (even–odd rule; points on the boundary may go either way).
    pub fn contains(&self, p: Vector2<f64>) -> bool {
        let n = self.points.len();
        let mut inside = false;
        for k in 0..n {
            let (a, b) = (self.points[k], self.points[(k + 1) % n]);
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
                if p.x < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// The nearest boundary point to `p` (m), the signed distance (negative inside) and its
    /// gradient (towards the outside). O(edges), no allocation.
    pub fn nearest(&self, p: Vector2<f64>) -> Nearest {
        let mut out = nearest(&self.points, self.edge_count(), p);
        if self.contains(p) {
            out.distance = -out.distance;
            if out.distance < -ON_SHAPE {
                out.gradient = -out.gradient;
            }
        }
        out
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "a test panics on failure by design")]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(x, y)
    }

    #[test]
    fn unit_square_by_hand() {
        let sq = Polygon::new(vec![v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)]).unwrap();
        // Outside, facing edge 0 (y = 0): distance 0.5, gradient −y.
        let n = sq.nearest(v(0.3, -0.5));
        assert_eq!(n.feature, Feature::Edge(0));
        assert!((n.distance - 0.5).abs() < 1e-15 && (n.gradient - v(0.0, -1.0)).norm() < 1e-15);
        // Outside a corner: the vertex (1, 1), distance √2·0.5.
        let n = sq.nearest(v(1.5, 1.5));
        assert_eq!(n.feature, Feature::Vertex(2));
        assert!((n.distance - 0.5 * 2f64.sqrt()).abs() < 1e-15);
        // Inside: negative, gradient towards the nearest side (x = 1), i.e. +x.
        let n = sq.nearest(v(0.9, 0.5));
        assert!((n.distance + 0.1).abs() < 1e-15, "{}", n.distance);
        assert!((n.gradient - v(1.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn polyline_has_no_inside() {
        let pier = Polyline::new(vec![v(0.0, 0.0), v(10.0, 0.0)]).unwrap();
        let n = pier.nearest(v(5.0, -2.0));
        assert_eq!((n.distance, n.feature), (2.0, Feature::Edge(0)));
        let n = pier.nearest(v(-3.0, 4.0));
        assert_eq!((n.distance, n.feature), (5.0, Feature::Vertex(0)));
    }

    #[test]
    fn bad_shapes_are_typed_errors() {
        assert!(matches!(
            Polygon::new(vec![v(0.0, 0.0), v(1.0, 0.0)]),
            Err(ShapeError::TooFewPoints { needed: 3, .. })
        ));
        assert!(matches!(
            Polyline::new(vec![v(0.0, 0.0), v(f64::NAN, 0.0)]),
            Err(ShapeError::NonFinite { index: 1 })
        ));
        assert!(matches!(
            Polygon::new(vec![v(0.0, 0.0), v(1.0, 0.0), v(0.0, 0.0)]),
            Err(ShapeError::ZeroLengthEdge { index: 2, next: 0 })
        ));
    }
}
