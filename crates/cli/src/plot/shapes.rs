//! The polygon and polyline obstacles in the plots: the `paths` figure fills polygons as it
//! fills the discs, draws polylines as thick lines, and dashes the line at each shape's margin
//! from its boundary as it dashes a disc's safety circle; the `clearance` figure's obstacle
//! line includes the shapes' margins.
//!
//! Shapes can be far larger than the runs (a 10 km coastline beside a 100 m run), and plotters
//! does not clip, so every shape is clipped to the figure's frame first: a polygon by
//! Sutherland–Hodgman (exact for any polygon against the convex frame; its fill is even–odd),
//! lines segment by segment. The margin line is the shape's outline offset by the margin: each
//! edge moved out along its normal, joined by an arc round a convex corner and at the
//! crossing of the two offset edges in a concave one (a polyline is offset on both sides and
//! round both ends). It is exact where the shape is wider than twice its margin; in a
//! narrower bay the drawn line crosses itself.

use plotters::prelude::*;
use towfleet_sim::nalgebra::Vector2;
use towfleet_sim::{Sample, SceneInfo, ShapeIndex, ShapeObstacle};

use super::{Bounds, Chart, DrawResult};

/// The frame `b` (of the runs, targets and discs) with every shape whose bounding box fits
/// within `b` grown by its own size on each side; larger shapes (a coastline) are clipped to
/// the frame instead of shrinking the runs to a speck.
pub(super) fn frame_with_shapes(b: Bounds, scene: &SceneInfo) -> Bounds {
    let empty = b.x0 > b.x1;
    let (w, h) = (b.x1 - b.x0, b.y1 - b.y0);
    let room = Bounds {
        x0: b.x0 - w,
        x1: b.x1 + w,
        y0: b.y0 - h,
        y1: b.y1 + h,
    };
    let mut out = b;
    for s in &scene.shapes {
        let mut sb = Bounds::empty();
        for p in &s.points {
            sb.add(p.x - s.margin, p.y - s.margin);
            sb.add(p.x + s.margin, p.y + s.margin);
        }
        let fits = sb.x0 >= room.x0 && sb.x1 <= room.x1 && sb.y0 >= room.y0 && sb.y1 <= room.y1;
        if empty || fits {
            out.add(sb.x0, sb.y0);
            out.add(sb.x1, sb.y1);
        }
    }
    out
}

/// `points` (a closed polygon) clipped to the rectangle `r` (Sutherland–Hodgman).
pub(super) fn clip_polygon(points: &[Vector2<f64>], r: &Bounds) -> Vec<(f64, f64)> {
    let mut poly: Vec<(f64, f64)> = points.iter().map(|p| (p.x, p.y)).collect();
    // Each side of the frame: inside test and the crossing of a segment with it.
    type Side = (
        fn(&Bounds, (f64, f64)) -> bool,
        fn(&Bounds, (f64, f64), (f64, f64)) -> (f64, f64),
    );
    let sides: [Side; 4] = [
        (
            |r, p| p.0 >= r.x0,
            |r, a, b| (r.x0, a.1 + (b.1 - a.1) * (r.x0 - a.0) / (b.0 - a.0)),
        ),
        (
            |r, p| p.0 <= r.x1,
            |r, a, b| (r.x1, a.1 + (b.1 - a.1) * (r.x1 - a.0) / (b.0 - a.0)),
        ),
        (
            |r, p| p.1 >= r.y0,
            |r, a, b| (a.0 + (b.0 - a.0) * (r.y0 - a.1) / (b.1 - a.1), r.y0),
        ),
        (
            |r, p| p.1 <= r.y1,
            |r, a, b| (a.0 + (b.0 - a.0) * (r.y1 - a.1) / (b.1 - a.1), r.y1),
        ),
    ];
    for (inside, cross) in sides {
        if poly.is_empty() {
            break;
        }
        let mut next = Vec::with_capacity(poly.len() + 4);
        for k in 0..poly.len() {
            let (a, b) = (poly[(k + poly.len() - 1) % poly.len()], poly[k]);
            match (inside(r, a), inside(r, b)) {
                (true, true) => next.push(b),
                (true, false) => next.push(cross(r, a, b)),
                (false, true) => {
                    next.push(cross(r, a, b));
                    next.push(b);
                }
                (false, false) => {}
            }
        }
        poly = next;
    }
    poly
}

/// The open chain `points` clipped to the rectangle `r`: the visible pieces (Liang–Barsky on
/// each segment; consecutive visible segments join into one piece).
pub(super) fn clip_line(points: &[(f64, f64)], r: &Bounds) -> Vec<Vec<(f64, f64)>> {
    let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut open = false;
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut visible = true;
        for (p, q) in [
            (-dx, a.0 - r.x0),
            (dx, r.x1 - a.0),
            (-dy, a.1 - r.y0),
            (dy, r.y1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    visible = false;
                }
            } else {
                let t = q / p;
                if p < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
            }
        }
        if !visible || t0 > t1 {
            open = false;
            continue;
        }
        let start = (a.0 + t0 * dx, a.1 + t0 * dy);
        let end = (a.0 + t1 * dx, a.1 + t1 * dy);
        match pieces.last_mut() {
            Some(piece) if open && t0 == 0.0 => piece.push(end),
            _ => pieces.push(vec![start, end]),
        }
        open = t1 == 1.0;
    }
    pieces
}

/// The outline of `points` offset outwards by `margin` (m), as a closed chain (first point
/// repeated at the end): a polygon's outside (its orientation from its signed area), both
/// sides of a polyline and round its ends. Arcs in steps of at most 10°.
pub(super) fn offset_outline(
    points: &[Vector2<f64>],
    closed: bool,
    margin: f64,
) -> Vec<(f64, f64)> {
    // A loop whose outside is on the right of every edge.
    let mut ring: Vec<Vector2<f64>> = points.to_vec();
    if closed {
        let twice: f64 = (0..ring.len())
            .map(|k| {
                let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
                a.x * b.y - a.y * b.x
            })
            .sum();
        if twice < 0.0 {
            ring.reverse();
        }
    } else {
        // Out along the polyline and back: its right side on the way out is one bank, on
        // the way back the other.
        let back: Vec<Vector2<f64>> = points[1..points.len().saturating_sub(1)]
            .iter()
            .rev()
            .copied()
            .collect();
        ring.extend(back);
    }
    let n = ring.len();
    let mut out = Vec::with_capacity(2 * n + 8);
    if n < 2 {
        return out;
    }
    let right = |d: Vector2<f64>| Vector2::new(d.y, -d.x);
    for k in 0..n {
        let (prev, v, next) = (ring[(k + n - 1) % n], ring[k], ring[(k + 1) % n]);
        let (d_in, d_out) = ((v - prev).normalize(), (next - v).normalize());
        let (n_in, n_out) = (right(d_in), right(d_out));
        let cross = d_in.x * d_out.y - d_in.y * d_out.x;
        let dot = d_in.dot(&d_out);
        if cross > 1e-12 || (dot < 0.0 && cross.abs() <= 1e-12) {
            // A left turn (or a reversal, a polyline's end): the right side goes round the
            // vertex, clockwise from n_in to n_out.
            let turn = if cross.abs() <= 1e-12 {
                std::f64::consts::PI
            } else {
                cross.atan2(dot)
            };
            let steps = (turn / 10f64.to_radians()).ceil().max(1.0) as usize;
            let a0 = n_in.y.atan2(n_in.x);
            for j in 0..=steps {
                let a = a0 + turn * j as f64 / steps as f64;
                let p = v + margin * Vector2::new(a.cos(), a.sin());
                out.push((p.x, p.y));
            }
        } else if cross < -1e-12 {
            // A right turn: the offset edges cross (bevelled if nearly reversing).
            let s = 1.0 + n_in.dot(&n_out);
            if s > 0.1 {
                let p = v + margin * (n_in + n_out) / s;
                out.push((p.x, p.y));
            } else {
                let (p, q) = (v + margin * n_in, v + margin * n_out);
                out.push((p.x, p.y));
                out.push((q.x, q.y));
            }
        } else {
            let p = v + margin * n_in;
            out.push((p.x, p.y));
        }
    }
    if let Some(&first) = out.first() {
        out.push(first);
    }
    out
}

/// Draws the shapes of `scene` clipped to `frame`; `labelled` says whether the legend already
/// has its obstacle and safety entries (from the discs), and is updated.
pub(super) fn draw_shapes<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    scene: &SceneInfo,
    frame: &Bounds,
    legend: bool,
    labelled: &mut (bool, bool),
) -> DrawResult<DB> {
    let fill = RGBColor(120, 120, 120).mix(0.6);
    let wall = RGBColor(110, 110, 110);
    let safety = RGBColor(200, 30, 30);
    for s in &scene.shapes {
        let closed = s.kind == "polygon";
        if closed {
            let clipped = clip_polygon(&s.points, frame);
            if clipped.len() >= 3 {
                let drawn =
                    chart.draw_series(std::iter::once(Polygon::new(clipped, fill.filled())))?;
                if legend && !labelled.0 {
                    labelled.0 = true;
                    drawn
                        .label("obstacle")
                        .legend(move |(x, y)| Circle::new((x + 10, y), 6, fill.filled()));
                }
            }
        } else {
            let line: Vec<(f64, f64)> = s.points.iter().map(|p| (p.x, p.y)).collect();
            for (j, piece) in clip_line(&line, frame).into_iter().enumerate() {
                let drawn = chart.draw_series(LineSeries::new(piece, wall.stroke_width(4)))?;
                if legend && !labelled.0 && j == 0 {
                    labelled.0 = true;
                    drawn.label("obstacle").legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], wall.stroke_width(4))
                    });
                }
            }
        }
        if s.margin > 0.0 {
            let outline = offset_outline(&s.points, closed, s.margin);
            for (j, piece) in clip_line(&outline, frame).into_iter().enumerate() {
                let drawn = chart.draw_series(DashedLineSeries::new(
                    piece,
                    6,
                    4,
                    safety.stroke_width(1),
                ))?;
                if legend && !labelled.1 && j == 0 {
                    labelled.1 = true;
                    drawn.label("safety distance").legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], safety.stroke_width(1))
                    });
                }
            }
        }
    }
    Ok(())
}

/// The shapes of `scene` as an index for clearance queries (`None` without shapes). Shapes
/// the scene describes are valid (they come from a validated scenario); one that is not is
/// left out.
pub(super) fn index(scene: &SceneInfo) -> Option<ShapeIndex> {
    if scene.shapes.is_empty() {
        return None;
    }
    let shapes: Vec<ShapeObstacle> = scene
        .shapes
        .iter()
        .filter_map(|s| {
            let built = if s.kind == "polygon" {
                ShapeObstacle::polygon(s.points.clone())
            } else {
                ShapeObstacle::polyline(s.points.clone())
            };
            built.ok().map(|mut o| {
                o.margin = s.margin;
                o
            })
        })
        .collect();
    let edges: usize = shapes.iter().map(|s| s.shape.edge_count()).sum();
    // Cells about the mean edge length: a few edges per cell.
    let length: f64 = shapes
        .iter()
        .flat_map(|s| {
            let p = s.shape.points();
            (0..s.shape.edge_count()).map(move |k| (p[(k + 1) % p.len()] - p[k]).norm())
        })
        .sum();
    Some(ShapeIndex::new(&shapes, length / edges.max(1) as f64))
}

/// The smallest margin of any vehicle among `s` to any shape (signed distance to the boundary
/// − margin − rᵢ, m), exact.
pub(super) fn min_shape_margin(index: &ShapeIndex, s: &[Sample], radii: &[f64]) -> Option<f64> {
    s.iter()
        .zip(radii)
        .filter_map(|(v, &r)| index.clearance(Vector2::new(v.x, v.y), r).map(|c| c.margin))
        .reduce(f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> Bounds {
        Bounds {
            x0: 0.0,
            x1: 10.0,
            y0: 0.0,
            y1: 5.0,
        }
    }

    #[test]
    fn polygons_are_clipped_to_the_frame() {
        let big = [
            Vector2::new(-5.0, -5.0),
            Vector2::new(20.0, -5.0),
            Vector2::new(20.0, 2.0),
            Vector2::new(-5.0, 2.0),
        ];
        let c = clip_polygon(&big, &frame());
        assert!(
            c.iter()
                .all(|&(x, y)| (0.0..=10.0).contains(&x) && (0.0..=5.0).contains(&y))
        );
        let area: f64 = (0..c.len())
            .map(|k| {
                let (a, b) = (c[k], c[(k + 1) % c.len()]);
                a.0 * b.1 - a.1 * b.0
            })
            .sum::<f64>()
            / 2.0;
        assert!((area.abs() - 20.0).abs() < 1e-9, "{area}");
        let away = [
            Vector2::new(30.0, 30.0),
            Vector2::new(31.0, 30.0),
            Vector2::new(31.0, 31.0),
        ];
        assert!(clip_polygon(&away, &frame()).is_empty());
    }

    #[test]
    fn lines_are_clipped_into_pieces() {
        let line = [
            (-1.0, 1.0),
            (5.0, 1.0),
            (5.0, 9.0),
            (6.0, 9.0),
            (6.0, 1.0),
            (12.0, 1.0),
        ];
        let pieces = clip_line(&line, &frame());
        assert_eq!(pieces.len(), 2, "{pieces:?}");
        assert_eq!(pieces[0], vec![(0.0, 1.0), (5.0, 1.0), (5.0, 5.0)]);
        assert_eq!(pieces[1], vec![(6.0, 5.0), (6.0, 1.0), (10.0, 1.0)]);
    }

    #[test]
    fn the_offset_outline_keeps_the_margin() {
        // A square (clockwise, to exercise the orientation) and an L-shaped polyline.
        let square = [
            Vector2::new(0.0, 0.0),
            Vector2::new(0.0, 2.0),
            Vector2::new(2.0, 2.0),
            Vector2::new(2.0, 0.0),
        ];
        for &(x, y) in &offset_outline(&square, true, 0.5) {
            let (dx, dy) = ((x - 1.0).abs() - 1.0, (y - 1.0).abs() - 1.0);
            let d = dx.max(0.0).hypot(dy.max(0.0)) + dx.max(dy).min(0.0);
            assert!((d - 0.5).abs() < 1e-9, "({x}, {y}) at {d}");
        }
        let l = [
            Vector2::new(0.0, 0.0),
            Vector2::new(4.0, 0.0),
            Vector2::new(4.0, 3.0),
        ];
        let pl = towfleet_sim::ShapeObstacle::polyline(l.to_vec()).expect("valid");
        let towfleet_sim::Shape::Polyline(g) = &pl.shape else {
            unreachable!()
        };
        for &(x, y) in &offset_outline(&l, false, 0.3) {
            let d = g.nearest(Vector2::new(x, y)).distance;
            assert!((d - 0.3).abs() < 1e-9, "({x}, {y}) at {d}");
        }
    }
}
