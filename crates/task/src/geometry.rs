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
//! large coastlines belongs to the simulation layer's candidate lists, which evaluate the
//! edges near a vehicle one by one with [`segment_nearest`]. [`Polygon::self_intersection`]
//! finds the polygons that are not simple (their inside is ambiguous).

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
    /// Two edges of a polygon cross, touch or overlap (edge k runs from point k to k + 1): the
    /// polygon is not simple ([`Polygon::self_intersection`]).
    #[error(
        "edges {edge} and {other} (edge k runs from point k to point k + 1) cross or touch: the polygon is not simple"
    )]
    SelfIntersecting {
        /// The first edge.
        edge: usize,
        /// The other edge.
        other: usize,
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

/// The nearest point of a segment [a, b] to a point p ([`segment_nearest`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentNearest {
    /// |p − q|² (m²).
    pub distance_squared: f64,
    /// The nearest point q (m): exactly `a` where t = 0 and exactly `b` where t = 1, so that
    /// two edges sharing a vertex give the same point, bit for bit, when it is nearest.
    pub point: Vector2<f64>,
    /// Where q lies along the segment (dimensionless, t ∈ [0, 1]: 0 at a, 1 at b); the nearest
    /// feature is the edge's interior for 0 < t < 1, else the vertex.
    pub t: f64,
}

/// The nearest point of the segment [a, b] (m) to p (m): t = clamp((p − a)·(b − a)/|b − a|², 0, 1),
/// q = a + t(b − a). O(1), no allocation; `a ≠ b` (a zero-length segment gives t = NaN → q = a).
#[inline]
pub fn segment_nearest(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> SegmentNearest {
    let ab = b - a;
    let s = (p - a).dot(&ab) / ab.norm_squared();
    let (t, q) = if s >= 1.0 {
        (1.0, b)
    } else if s > 0.0 {
        (s, a + ab * s)
    } else {
        (0.0, a)
    };
    SegmentNearest {
        distance_squared: (p - q).norm_squared(),
        point: q,
        t,
    }
}

/// The nearest point of segment [a, b] to p: (squared distance, point, t ∈ [0, 1]).
#[inline]
fn segment(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> (f64, Vector2<f64>, f64) {
    let s = segment_nearest(p, a, b);
    (s.distance_squared, s.point, s.t)
}

/// (b − a) × (c − a): positive when a → b → c turns counter-clockwise (m²).
#[inline]
fn orient(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>) -> f64 {
    let (u, v) = (b - a, c - a);
    u.x * v.y - u.y * v.x
}

/// Whether the closed segments [a, b] and [c, d] (m) have a point in common (orientation tests
/// in f64, no tolerance: a proper crossing, or an end of one on the other, which covers
/// collinear overlaps). For a polygon's simplicity check and the simulation's crossing check.
pub fn segments_meet(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>, d: Vector2<f64>) -> bool {
    let (o1, o2) = (orient(a, b, c), orient(a, b, d));
    let (o3, o4) = (orient(c, d, a), orient(c, d, b));
    let opposite = |x: f64, y: f64| (x > 0.0 && y < 0.0) || (x < 0.0 && y > 0.0);
    if opposite(o1, o2) && opposite(o3, o4) {
        return true;
    }
    let within = |p: Vector2<f64>, q: Vector2<f64>, r: Vector2<f64>| {
        r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    };
    (o1 == 0.0 && within(a, b, c))
        || (o2 == 0.0 && within(a, b, d))
        || (o3 == 0.0 && within(c, d, a))
        || (o4 == 0.0 && within(c, d, b))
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

    /// The signed area (m²): positive when the vertices run counter-clockwise, negative
    /// clockwise (shoelace formula). For a simple polygon its sign gives the side of every
    /// edge that is outside: the right of the edge's direction when counter-clockwise.
    pub fn signed_area(&self) -> f64 {
        let n = self.points.len();
        let o = self.points[0];
        let mut twice = 0.0;
        for k in 1..n - 1 {
            twice += orient(o, self.points[k], self.points[k + 1]);
        }
        0.5 * twice
    }

    /// The first pair of edges `(i, j)`, i < j, that meet other than at the vertex two
    /// consecutive edges share (or, consecutive, that fold back onto each other), or `None` for
    /// a simple polygon. A polygon that is not simple has no unambiguous inside (even–odd and
    /// winding disagree where it overlaps itself), and the nearest feature no longer tells on
    /// which side a point lies.
    ///
    /// A sweep over the edges sorted by their least x: each edge is tested against the edges
    /// whose x-extent overlaps its own, so O(n log n + k) for the k pairs of overlapping
    /// x-extents (a coastline: a few per edge; O(n²) only for shapes whose edges all overlap
    /// in x). Allocates O(n) (a one-off check, not for a hot loop).
    pub fn self_intersection(&self) -> Option<(usize, usize)> {
        let n = self.points.len();
        let edge = |k: usize| (self.points[k], self.points[(k + 1) % n]);
        let mut order: Vec<usize> = (0..n).collect();
        let lo = |k: usize| {
            let (a, b) = edge(k);
            a.x.min(b.x)
        };
        order.sort_by(|&i, &j| lo(i).total_cmp(&lo(j)).then(i.cmp(&j)));
        let mut active: Vec<usize> = Vec::new();
        let mut found: Option<(usize, usize)> = None;
        for &k in &order {
            let (a, b) = edge(k);
            let x0 = a.x.min(b.x);
            active.retain(|&j| {
                let (c, d) = edge(j);
                c.x.max(d.x) >= x0
            });
            for &j in &active {
                let (c, d) = edge(j);
                if a.y.max(b.y) < c.y.min(d.y) || c.y.max(d.y) < a.y.min(b.y) {
                    continue;
                }
                let (i, m) = (j.min(k), j.max(k));
                let meets = if m == i + 1 || (i == 0 && m == n - 1) {
                    // Consecutive: they share a vertex; they must not fold back onto each
                    // other (collinear, turning by π). A triangle's edges are all consecutive.
                    let (first, second) = if m == i + 1 { (i, m) } else { (m, i) };
                    let (u, v) = edge(first);
                    let (_, w) = edge(second);
                    orient(u, v, w) == 0.0 && (v - u).dot(&(w - v)) < 0.0
                } else {
                    segments_meet(a, b, c, d)
                };
                if meets && found.is_none_or(|f| (i, m) < f) {
                    found = Some((i, m));
                }
            }
            active.push(k);
        }
        found
    }

    /// [`Polygon::self_intersection`] as an error: `Err(ShapeError::SelfIntersecting)` for a
    /// polygon that is not simple.
    pub fn check_simple(&self) -> Result<(), ShapeError> {
        match self.self_intersection() {
            None => Ok(()),
            Some((edge, other)) => Err(ShapeError::SelfIntersecting { edge, other }),
        }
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
    fn segment_ends_are_exact() {
        let (a, b) = (v(0.1, 0.7), v(1.3, -0.2));
        let s = segment_nearest(v(5.0, -3.0), a, b);
        assert_eq!((s.t, s.point), (1.0, b));
        let s = segment_nearest(v(-5.0, 3.0), a, b);
        assert_eq!((s.t, s.point), (0.0, a));
        let s = segment_nearest(v(0.7, 0.25), a, b);
        assert!(s.t > 0.0 && s.t < 1.0);
    }

    #[test]
    fn simple_and_self_intersecting_polygons() {
        let sq = Polygon::new(vec![v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)]).unwrap();
        assert_eq!(sq.self_intersection(), None);
        assert!((sq.signed_area() - 1.0).abs() < 1e-15);
        // A bow tie: edges 0 and 2 cross.
        let bow = Polygon::new(vec![v(0.0, 0.0), v(1.0, 1.0), v(1.0, 0.0), v(0.0, 1.0)]).unwrap();
        assert_eq!(bow.self_intersection(), Some((0, 2)));
        assert!(matches!(
            bow.check_simple(),
            Err(ShapeError::SelfIntersecting { edge: 0, other: 2 })
        ));
        // Clockwise: negative area, still simple.
        let cw = Polygon::new(vec![v(0.0, 0.0), v(0.0, 1.0), v(1.0, 1.0), v(1.0, 0.0)]).unwrap();
        assert!(cw.signed_area() < 0.0 && cw.self_intersection().is_none());
        // A vertex touching a non-adjacent edge.
        let touch = Polygon::new(vec![
            v(0.0, 0.0),
            v(4.0, 0.0),
            v(4.0, 2.0),
            v(2.0, 0.0),
            v(0.0, 2.0),
        ])
        .unwrap();
        assert!(touch.self_intersection().is_some());
        // A spike folding back onto its own edge (consecutive, collinear, reversed).
        let fold = Polygon::new(vec![v(0.0, 0.0), v(2.0, 0.0), v(1.0, 0.0), v(1.0, 1.0)]).unwrap();
        assert!(fold.self_intersection().is_some());
        // A degenerate (collinear) triangle.
        let flat = Polygon::new(vec![v(0.0, 0.0), v(2.0, 0.0), v(1.0, 0.0)]).unwrap();
        assert!(flat.self_intersection().is_some());
        // A concave but simple U.
        let u = Polygon::new(vec![
            v(0.0, 0.0),
            v(3.0, 0.0),
            v(3.0, 3.0),
            v(2.0, 3.0),
            v(2.0, 1.0),
            v(1.0, 1.0),
            v(1.0, 3.0),
            v(0.0, 3.0),
        ])
        .unwrap();
        assert_eq!(u.self_intersection(), None);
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
