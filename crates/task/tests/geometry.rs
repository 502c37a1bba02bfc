//! Property tests of the polygon and polyline distance (issue 14): against a brute-force
//! reference over random shapes and points (the nearest of many points sampled densely along
//! every edge, plus an independent inside test by the winding number), and the gradient against
//! central finite differences away from the medial axis.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use std::f64::consts::TAU;

use nalgebra::Vector2;
use proptest::prelude::*;
use towfleet_task::geometry::{Feature, Polygon, Polyline};

/// A star-shaped polygon (simple, convex or not) of `radii.len()` vertices round the origin.
fn star(radii: &[f64], jitter: &[f64]) -> Vec<Vector2<f64>> {
    let n = radii.len();
    (0..n)
        .map(|k| {
            let a = TAU * (k as f64 + 0.4 * jitter[k]) / n as f64;
            Vector2::new(radii[k] * a.cos(), radii[k] * a.sin())
        })
        .collect()
}

/// Brute force: the least distance to `samples` points per edge, including both ends.
fn sampled_distance(points: &[Vector2<f64>], closed: bool, p: Vector2<f64>) -> f64 {
    let n = points.len();
    let edges = if closed { n } else { n - 1 };
    let samples = 4000;
    let mut best = f64::INFINITY;
    for k in 0..edges {
        let (a, b) = (points[k], points[(k + 1) % n]);
        for s in 0..=samples {
            let q = a + (b - a) * (s as f64 / samples as f64);
            best = best.min((p - q).norm());
        }
    }
    best
}

/// Winding number of the closed chain round `p` (sum of turned angles / 2π).
fn winding(points: &[Vector2<f64>], p: Vector2<f64>) -> i64 {
    let n = points.len();
    let mut total = 0.0;
    for k in 0..n {
        let (a, b) = (points[k] - p, points[(k + 1) % n] - p);
        total += (a.x * b.y - a.y * b.x).atan2(a.dot(&b));
    }
    (total / TAU).round() as i64
}

fn shape() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (3usize..12).prop_flat_map(|n| {
        (
            prop::collection::vec(0.5..5.0f64, n),
            prop::collection::vec(-1.0..1.0f64, n),
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// |distance| equals the brute-force distance to within the sampling's resolution (edge
    /// length / 4000, at most 10 m / 4000 here), never below it by more than rounding (the
    /// samples lie on the shape), and its sign says inside exactly when the winding number is
    /// not zero.
    #[test]
    fn polygon_distance_matches_brute_force(
        (radii, jitter) in shape(), x in -7.0..7.0f64, y in -7.0..7.0f64,
    ) {
        let pts = star(&radii, &jitter);
        let poly = Polygon::new(pts.clone()).unwrap();
        let p = Vector2::new(x, y);
        let n = poly.nearest(p);
        let brute = sampled_distance(&pts, true, p);
        prop_assert!(n.distance.abs() <= brute + 1e-12, "{} vs {brute}", n.distance);
        prop_assert!(n.distance.abs() >= brute - 10.0 / 4000.0, "{} vs {brute}", n.distance);
        // The sign, where p is clearly off the boundary.
        if brute > 1e-6 {
            prop_assert_eq!(n.distance < 0.0, winding(&pts, p) != 0, "at {:?}", p);
        }
        // The nearest point lies on the shape at that distance.
        prop_assert!(((p - n.point).norm() - n.distance.abs()).abs() < 1e-12);
        prop_assert!((n.gradient.norm() - 1.0).abs() < 1e-12);
    }

    /// The same for open polylines (no inside: the distance is never negative).
    #[test]
    fn polyline_distance_matches_brute_force(
        (radii, jitter) in shape(), x in -7.0..7.0f64, y in -7.0..7.0f64,
    ) {
        let pts = star(&radii, &jitter);
        let line = Polyline::new(pts.clone()).unwrap();
        let p = Vector2::new(x, y);
        let n = line.nearest(p);
        let brute = sampled_distance(&pts, false, p);
        prop_assert!(n.distance >= 0.0);
        prop_assert!(n.distance <= brute + 1e-12 && n.distance >= brute - 10.0 / 4000.0);
    }

    /// The gradient equals central finite differences of the signed distance (h = 1e-6 m,
    /// tolerance 1e-4) wherever p is away from the medial axis: the two nearest edges are more
    /// than 1e-3 m apart in distance (a kink of the distance lies between them otherwise), and
    /// p is more than 1e-3 m off the boundary.
    #[test]
    fn gradient_matches_finite_differences_away_from_the_medial_axis(
        (radii, jitter) in shape(), x in -7.0..7.0f64, y in -7.0..7.0f64,
    ) {
        let pts = star(&radii, &jitter);
        let poly = Polygon::new(pts.clone()).unwrap();
        let p = Vector2::new(x, y);
        let n = poly.nearest(p);
        // Distances to every edge, sorted: the medial axis is where the two least are equal
        // at distinct nearest points.
        let m = pts.len();
        let mut d: Vec<(f64, Vector2<f64>)> = (0..m)
            .map(|k| {
                let one = Polyline::new(vec![pts[k], pts[(k + 1) % m]]).unwrap().nearest(p);
                (one.distance, one.point)
            })
            .collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0));
        let shared = (d[0].1 - d[1].1).norm() < 1e-9; // both nearest at one vertex: no kink
        prop_assume!(n.distance.abs() > 1e-3 && (shared || d[1].0 - d[0].0 > 1e-3));
        let h = 1e-6;
        let f = |q: Vector2<f64>| poly.nearest(q).distance;
        let fd = Vector2::new(
            (f(p + Vector2::new(h, 0.0)) - f(p - Vector2::new(h, 0.0))) / (2.0 * h),
            (f(p + Vector2::new(0.0, h)) - f(p - Vector2::new(0.0, h))) / (2.0 * h),
        );
        prop_assert!((fd - n.gradient).norm() < 1e-4, "fd {fd:?} vs {:?}", n.gradient);
    }

    /// Continuity where the nearest feature changes: along a short path across the normal
    /// line at a vertex the distance moves by at most the path's step.
    #[test]
    fn distance_is_lipschitz((radii, jitter) in shape(), x in -7.0..7.0f64, y in -7.0..7.0f64,
                             dx in -1.0..1.0f64, dy in -1.0..1.0f64) {
        let poly = Polygon::new(star(&radii, &jitter)).unwrap();
        let p = Vector2::new(x, y);
        let q = p + Vector2::new(dx, dy) * 1e-3;
        let (a, b) = (poly.nearest(p).distance, poly.nearest(q).distance);
        prop_assert!((a - b).abs() <= (q - p).norm() * (1.0 + 1e-9) + 1e-15);
    }
}

/// Brute force: do segments [a, b] and [c, d] share a point? Exact for these inputs by
/// sampling the least distance between them (the distance of two segments is reached at an
/// end of one of them).
fn segments_touch(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>, d: Vector2<f64>) -> bool {
    let seg = |p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>| {
        Polyline::new(vec![a, b]).unwrap().nearest(p).distance
    };
    let cross = |o: Vector2<f64>, p: Vector2<f64>, q: Vector2<f64>| {
        (p - o).x * (q - o).y - (p - o).y * (q - o).x
    };
    let proper = cross(a, b, c).signum() * cross(a, b, d).signum() < 0.0
        && cross(c, d, a).signum() * cross(c, d, b).signum() < 0.0;
    proper
        || seg(a, c, d)
            .min(seg(b, c, d))
            .min(seg(c, a, b))
            .min(seg(d, a, b))
            < 1e-12
}

/// Random chains of points on a grid of 0.5 m (so that touching and collinear edges occur).
fn chain() -> impl Strategy<Value = Vec<(i32, i32)>> {
    prop::collection::vec((-6i32..6, -6i32..6), 3..9)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// `self_intersection` finds a pair exactly when one of the O(n²) pairs of edges meets
    /// (consecutive edges only by folding back onto each other), and the pair it names does.
    #[test]
    fn self_intersection_matches_every_pair(grid in chain()) {
        let pts: Vec<Vector2<f64>> =
            grid.iter().map(|&(x, y)| Vector2::new(0.5 * x as f64, 0.5 * y as f64)).collect();
        let Ok(poly) = Polygon::new(pts.clone()) else { return Ok(()) };
        let n = pts.len();
        let edge = |k: usize| (pts[k], pts[(k + 1) % n]);
        let meets = |i: usize, j: usize| {
            let ((a, b), (c, d)) = (edge(i), edge(j));
            let consecutive = j == i + 1 || (i == 0 && j == n - 1);
            if consecutive {
                let (first, second) = if j == i + 1 { (i, j) } else { (j, i) };
                let ((u, v), (_, w)) = (edge(first), edge(second));
                let cross = (v - u).x * (w - v).y - (v - u).y * (w - v).x;
                cross == 0.0 && (v - u).dot(&(w - v)) < 0.0
            } else {
                segments_touch(a, b, c, d)
            }
        };
        let any = (0..n).any(|i| (i + 1..n).any(|j| meets(i, j)));
        let found = poly.self_intersection();
        prop_assert_eq!(found.is_some(), any, "{:?}", pts);
        if let Some((i, j)) = found {
            prop_assert!(i < j && meets(i, j));
        }
        // A simple polygon's signed area is positive exactly when it runs counter-clockwise:
        // the winding number round an inside point is +1.
        if found.is_none() {
            prop_assert!(poly.signed_area() != 0.0);
        }
    }

    /// `segment_nearest` is the one-edge polyline's nearest point, its ends exact.
    #[test]
    fn segment_nearest_is_the_polyline_of_one_edge(
        ax in -5.0..5.0f64, ay in -5.0..5.0f64, bx in -5.0..5.0f64, by in -5.0..5.0f64,
        x in -8.0..8.0f64, y in -8.0..8.0f64,
    ) {
        let (a, b, p) = (Vector2::new(ax, ay), Vector2::new(bx, by), Vector2::new(x, y));
        prop_assume!((a - b).norm() > 1e-6);
        let s = towfleet_task::geometry::segment_nearest(p, a, b);
        let n = Polyline::new(vec![a, b]).unwrap().nearest(p);
        prop_assert!((s.distance_squared.sqrt() - n.distance).abs() < 1e-12);
        prop_assert!((0.0..=1.0).contains(&s.t));
        if s.t == 0.0 { prop_assert_eq!(s.point, a); }
        if s.t == 1.0 { prop_assert_eq!(s.point, b); }
    }
}

/// Features on a concave polygon: outside a convex corner the vertex is nearest; in the notch
/// of the reflex corner the two edges are (at equal distance: a point of the medial axis).
#[test]
fn features_on_a_concave_polygon() {
    // An L: the reflex vertex at (1, 1).
    let l = Polygon::new(vec![
        Vector2::new(0.0, 0.0),
        Vector2::new(2.0, 0.0),
        Vector2::new(2.0, 1.0),
        Vector2::new(1.0, 1.0),
        Vector2::new(1.0, 2.0),
        Vector2::new(0.0, 2.0),
    ])
    .unwrap();
    let n = l.nearest(Vector2::new(2.5, 1.5));
    assert_eq!(n.feature, Feature::Vertex(2));
    assert!((n.distance - 0.5f64.hypot(0.5)).abs() < 1e-15);
    let n = l.nearest(Vector2::new(1.5, 1.5));
    assert!(matches!(n.feature, Feature::Edge(2) | Feature::Edge(3)));
    assert!((n.distance - 0.5).abs() < 1e-15);
    let n = l.nearest(Vector2::new(1.5, 0.5));
    assert!(n.distance < 0.0, "inside the L");
    assert!((n.distance + 0.5).abs() < 1e-15);
}
