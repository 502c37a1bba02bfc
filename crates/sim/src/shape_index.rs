//! [`ShapeIndex`]: the edges of every polygon and polyline obstacle of a scenario in one table,
//! indexed by their bounding boxes in a uniform grid, so that "which edges lie within r of this
//! point" costs what lies near the point, not the whole shape: a vehicle along a 10,000-edge
//! coastline looks at the few edges beside it.
//!
//! - **Edges.** Edge e runs from a to b (m) and belongs to one shape; the edges of a shape are
//!   consecutive (shape order, then point order), so a sorted list of edge indices groups them
//!   by shape. A polygon's edges know their outward unit normal (from the sign of its area) and
//!   their neighbours on both sides (cyclically); a polyline's know their neighbours along it.
//! - **Grid.** Each edge is entered in every cell its bounding box overlaps. The cell side is at
//!   least the one asked for, and grows (doubling) until there are at most
//!   [`MAX_CELLS_PER_EDGE`]·n + 64 cells and [`MAX_ENTRIES_PER_EDGE`]·n + 64 entries for n
//!   edges, so memory stays O(n) whatever the shapes (a few long edges across a wide scene, or
//!   a long thin coastline). A box query visits the cells it overlaps and reports each edge
//!   once: in the lowest cell (row and column) of the overlap of its box with the query's, so
//!   no set of seen edges is kept.
//! - **Sign.** Inside a polygon is decided by the even–odd rule, by a ray towards +x through
//!   the cells of the point's row only (a crossing is counted in the cell that holds its x),
//!   the same arithmetic as [`towfleet_task::geometry::Polygon::contains`]. Near the boundary the
//!   nearest feature decides it (the pseudo-normal test: the point lies outside where
//!   (p − q)·n ≥ 0, with n the edge's outward normal, or at a vertex the sum of its two edges'
//!   normals), which is exact for a simple polygon, hence
//!   [`Scenario::validate`](crate::Scenario::validate) refuses polygons that are not.
//!
//! Building allocates (O(n)); the queries [`ShapeIndex::for_each_near`] and the edge look-ups
//! used in a step allocate nothing. [`ShapeIndex::clearance`] (exact, by rings of cells around
//! the point) and [`ShapeIndex::violation`] (within a radius) allocate a little, for
//! validation and plots.

use nalgebra::Vector2;
use towfleet_task::geometry::{SegmentNearest, segment_nearest, segments_meet};

use crate::scenario::{Shape, ShapeObstacle};

/// Cells per edge at most (default 4): bounds the grid's memory when the edges are sparse.
pub const MAX_CELLS_PER_EDGE: usize = 4;

/// Grid entries (an edge in a cell) per edge at most (default 16): the cell side grows until
/// the edges' bounding boxes overlap at most this many cells on average, so a few long
/// diagonal edges cannot fill the grid.
pub const MAX_ENTRIES_PER_EDGE: usize = 16;

/// "No neighbour" (the ends of a polyline).
pub(crate) const NONE: u32 = u32::MAX;

/// One edge of a shape, from `a` to `b` (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Edge {
    pub(crate) a: Vector2<f64>,
    pub(crate) b: Vector2<f64>,
    /// Outward unit normal of a polygon's edge (zero for a polyline's).
    pub(crate) normal: Vector2<f64>,
    /// The shape (index into the scenario's shapes).
    pub(crate) shape: u32,
    /// The edge ending at `a` ([`NONE`] at a polyline's start).
    pub(crate) prev: u32,
    /// The edge starting at `b` ([`NONE`] at a polyline's end).
    pub(crate) next: u32,
}

/// What the index keeps of a shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ShapeMeta {
    /// The margin a vehicle's body keeps from the boundary (m).
    pub(crate) margin: f64,
    /// A polygon (it has an inside), or a polyline.
    pub(crate) polygon: bool,
}

/// The smallest clearance of a point to the shapes ([`ShapeIndex::clearance`],
/// [`ShapeIndex::violation`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeClearance {
    /// The shape (index into the scenario's shapes).
    pub shape: usize,
    /// Signed distance from the point to the shape's boundary (m): negative inside a polygon.
    pub distance: f64,
    /// The nearest point of the boundary (m).
    pub point: Vector2<f64>,
    /// `distance` − the shape's margin − the radius asked about (m): negative when a body of
    /// that radius at the point is inside the margin.
    pub margin: f64,
}

/// The edges of a scenario's polygons and polylines, in a uniform grid over their bounding
/// boxes (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct ShapeIndex {
    pub(crate) edges: Vec<Edge>,
    pub(crate) shapes: Vec<ShapeMeta>,
    /// The largest margin (m).
    max_margin: f64,
    cell: f64,
    inv_cell: f64,
    origin: Vector2<f64>,
    nx: usize,
    ny: usize,
    /// `start[c]..start[c + 1]` indexes `items` for cell c.
    start: Vec<u32>,
    items: Vec<u32>,
    /// Each edge's lowest cell (column, row): where a box query reports it.
    lo_cell: Vec<(u32, u32)>,
}

impl ShapeIndex {
    /// The index of `shapes` with grid cells of side at least `cell` (m; about the radius of the
    /// queries to come; a side that is not finite and positive gives one cell).
    pub fn new(shapes: &[ShapeObstacle], cell: f64) -> Self {
        let mut edges = Vec::with_capacity(shapes.iter().map(|s| s.shape.edge_count()).sum());
        let mut metas = Vec::with_capacity(shapes.len());
        for (s, obstacle) in shapes.iter().enumerate() {
            let points = obstacle.shape.points();
            let n = points.len();
            let (polygon, count, ccw) = match &obstacle.shape {
                Shape::Polygon(p) => (true, p.edge_count(), p.signed_area() >= 0.0),
                Shape::Polyline(p) => (false, p.edge_count(), true),
            };
            let first = edges.len();
            for k in 0..count {
                let (a, b) = (points[k], points[(k + 1) % n]);
                let d = (b - a).normalize();
                let normal = match (polygon, ccw) {
                    (false, _) => Vector2::zeros(),
                    (true, true) => Vector2::new(d.y, -d.x),
                    (true, false) => Vector2::new(-d.y, d.x),
                };
                let id = |j: usize| (first + j) as u32;
                let (prev, next) = if polygon {
                    (id((k + count - 1) % count), id((k + 1) % count))
                } else {
                    (
                        if k > 0 { id(k - 1) } else { NONE },
                        if k + 1 < count { id(k + 1) } else { NONE },
                    )
                };
                edges.push(Edge {
                    a,
                    b,
                    normal,
                    shape: s as u32,
                    prev,
                    next,
                });
            }
            metas.push(ShapeMeta {
                margin: obstacle.margin,
                polygon,
            });
        }
        let mut index = Self {
            max_margin: metas.iter().map(|m| m.margin).fold(0.0, f64::max),
            edges,
            shapes: metas,
            ..Self::default()
        };
        index.build_grid(cell);
        index
    }

    /// Number of edges.
    pub fn edge_count(&self) -> usize {
        self.edges.len()
    }

    /// True without edges.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// The side of the grid's cells (m).
    pub fn cell(&self) -> f64 {
        self.cell
    }

    fn build_grid(&mut self, cell: f64) {
        let n = self.edges.len();
        self.start.clear();
        self.items.clear();
        self.lo_cell.clear();
        if n == 0 {
            self.nx = 0;
            self.ny = 0;
            self.start.push(0);
            return;
        }
        let (mut lo, mut hi) = (self.edges[0].a, self.edges[0].a);
        for e in &self.edges {
            lo = lo.inf(&e.a).inf(&e.b);
            hi = hi.sup(&e.a).sup(&e.b);
        }
        self.origin = lo;
        let extent = hi - lo;
        let mut side = if cell.is_finite() && cell > 0.0 {
            cell
        } else {
            f64::INFINITY
        };
        // Grow the side until the box fits the cell budget and the edges' boxes the entry
        // budget (one cell, at an infinite side, always does).
        loop {
            self.set_side(side, extent);
            let cells_ok = self.nx.saturating_mul(self.ny) <= MAX_CELLS_PER_EDGE * n + 64;
            if cells_ok && (side.is_infinite() || self.entries() <= MAX_ENTRIES_PER_EDGE * n + 64) {
                break;
            }
            side *= 2.0;
        }
        let cells = self.nx * self.ny;
        self.start.resize(cells + 1, 0);
        let ranges: Vec<((usize, usize), (usize, usize))> =
            self.edges.iter().map(|e| self.box_cells(e)).collect();
        for &((x0, y0), (x1, y1)) in &ranges {
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    self.start[iy * self.nx + ix + 1] += 1;
                }
            }
        }
        for c in 0..cells {
            self.start[c + 1] += self.start[c];
        }
        let mut cursor = self.start.clone();
        self.items.resize(self.start[cells] as usize, 0);
        for (e, &((x0, y0), (x1, y1))) in ranges.iter().enumerate() {
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    let c = iy * self.nx + ix;
                    self.items[cursor[c] as usize] = e as u32;
                    cursor[c] += 1;
                }
            }
            self.lo_cell.push((x0 as u32, y0 as u32));
        }
    }

    fn set_side(&mut self, side: f64, extent: Vector2<f64>) {
        self.cell = side;
        self.inv_cell = 1.0 / side;
        // Saturating: a tiny side (a margin of 5e-324 m) makes 1/side infinite and the count
        // `usize::MAX`, which the cell budget then rejects (the side grows).
        self.nx = ((extent.x * self.inv_cell).floor() as usize).saturating_add(1);
        self.ny = ((extent.y * self.inv_cell).floor() as usize).saturating_add(1);
    }

    /// Entries the edges' boxes would make with the current side.
    fn entries(&self) -> usize {
        self.edges
            .iter()
            .map(|e| {
                let ((x0, y0), (x1, y1)) = self.box_cells(e);
                (x1 - x0 + 1).saturating_mul(y1 - y0 + 1)
            })
            .fold(0usize, usize::saturating_add)
    }

    /// The cells (lowest, highest) of an edge's bounding box.
    fn box_cells(&self, e: &Edge) -> ((usize, usize), (usize, usize)) {
        (
            self.cell_coords(&e.a.inf(&e.b)),
            self.cell_coords(&e.a.sup(&e.b)),
        )
    }

    #[inline]
    fn cell_coords(&self, p: &Vector2<f64>) -> (usize, usize) {
        // As in `Grid`: truncation is floor for the non-negative values kept; negatives and
        // NaN clamp to 0 (`as usize` saturates).
        let fx = (p.x - self.origin.x) * self.inv_cell;
        let fy = (p.y - self.origin.y) * self.inv_cell;
        (
            (fx as usize).min(self.nx - 1),
            (fy as usize).min(self.ny - 1),
        )
    }

    #[inline]
    fn cell_items(&self, ix: usize, iy: usize) -> &[u32] {
        let c = iy * self.nx + ix;
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// Calls `f(e)` once for every edge e whose bounding box overlaps a cell that the square of
    /// half-side `radius` (m) around `p` overlaps: a superset of the edges with a point within
    /// `radius` of `p` (the caller measures the distances). Allocates nothing.
    pub fn for_each_near(&self, p: &Vector2<f64>, radius: f64, mut f: impl FnMut(usize)) {
        if self.nx == 0 || !(p.x.is_finite() && p.y.is_finite()) {
            return;
        }
        let r = radius.max(0.0);
        // A point far outside the box would map onto a border cell: skip if the square misses
        // the box.
        let far = self.origin + Vector2::new(self.nx as f64, self.ny as f64) * self.cell;
        if p.x < self.origin.x - r || p.y < self.origin.y - r || p.x > far.x + r || p.y > far.y + r
        {
            return;
        }
        let (x0, y0) = self.cell_coords(&Vector2::new(p.x - r, p.y - r));
        let (x1, y1) = self.cell_coords(&Vector2::new(p.x + r, p.y + r));
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                for &e in self.cell_items(ix, iy) {
                    let (ex, ey) = self.lo_cell[e as usize];
                    if ix == (ex as usize).max(x0) && iy == (ey as usize).max(y0) {
                        f(e as usize);
                    }
                }
            }
        }
    }

    /// An upper bound on how many edges [`for_each_near`](Self::for_each_near) can report for
    /// any point at `radius` (m): the most grid entries in any block of cells such a query
    /// spans, at most the edge count. O(cells) (a two-dimensional prefix sum).
    pub fn max_near(&self, radius: f64) -> usize {
        let n = self.edges.len();
        if self.nx == 0 || !radius.is_finite() {
            return n;
        }
        // A query spans at most ⌊2r / cell⌋ + 2 cells along each axis.
        let span = (2.0 * radius.max(0.0) * self.inv_cell).floor();
        if span >= (self.nx.max(self.ny)) as f64 {
            return n;
        }
        let wx = (span as usize + 2).min(self.nx);
        let wy = (span as usize + 2).min(self.ny);
        let (nx, ny) = (self.nx, self.ny);
        // sum[(y, x)]: entries of the cells below row y and left of column x.
        let mut sum = vec![0usize; (nx + 1) * (ny + 1)];
        for iy in 0..ny {
            for ix in 0..nx {
                let c = self.cell_items(ix, iy).len();
                sum[(iy + 1) * (nx + 1) + ix + 1] =
                    c + sum[iy * (nx + 1) + ix + 1] + sum[(iy + 1) * (nx + 1) + ix]
                        - sum[iy * (nx + 1) + ix];
            }
        }
        let mut most = 0;
        for y in 0..=ny - wy {
            for x in 0..=nx - wx {
                let at = |yy: usize, xx: usize| sum[yy * (nx + 1) + xx];
                let block = at(y + wy, x + wx) + at(y, x) - at(y, x + wx) - at(y + wy, x);
                most = most.max(block);
            }
        }
        most.min(n)
    }

    /// The nearest point of edge `e` to `p`.
    #[inline(always)]
    pub(crate) fn nearest_on(&self, e: usize, p: Vector2<f64>) -> SegmentNearest {
        let edge = &self.edges[e];
        segment_nearest(p, edge.a, edge.b)
    }

    /// For the nearest point `s` of edge `e` of a polygon, the nearest of the whole polygon
    /// to `p`: whether `p` lies outside (or on the boundary), by the pseudo-normal at the
    /// nearest feature (the edge's outward normal, or at a vertex the sum of its two edges').
    #[inline]
    pub(crate) fn outside(&self, e: usize, s: &SegmentNearest, p: Vector2<f64>) -> bool {
        let edge = &self.edges[e];
        let n = if s.t <= 0.0 {
            edge.normal + self.edges[edge.prev as usize].normal
        } else if s.t >= 1.0 {
            edge.normal + self.edges[edge.next as usize].normal
        } else {
            edge.normal
        };
        (p - s.point).dot(&n) >= 0.0
    }

    /// The outward unit normal at the nearest point `s` of edge `e` of a polygon (the edge's, or
    /// at a vertex the normalised sum of its two edges').
    pub(crate) fn outward(&self, e: usize, s: &SegmentNearest) -> Vector2<f64> {
        let edge = &self.edges[e];
        let n = if s.t <= 0.0 {
            edge.normal + self.edges[edge.prev as usize].normal
        } else if s.t >= 1.0 {
            edge.normal + self.edges[edge.next as usize].normal
        } else {
            edge.normal
        };
        let norm = n.norm();
        if norm > 0.0 { n / norm } else { edge.normal }
    }

    /// The lowest-index shape whose boundary the segment from `from` to `to` (m) meets: a
    /// point's motion over one step that reached or crossed an edge of a polygon or polyline
    /// (touching counts; a segment along an edge counts where they overlap). `None` when it
    /// meets none, and for a non-finite end. Exact orientation signs, no tolerance
    /// ([`segments_meet`]).
    /// Allocates nothing.
    pub fn crossed(&self, from: Vector2<f64>, to: Vector2<f64>) -> Option<usize> {
        let d = to - from;
        if !(d.x.is_finite() && d.y.is_finite() && from.x.is_finite() && from.y.is_finite()) {
            return None;
        }
        let mid = from + d * 0.5;
        // A square of half-side max(|dx|, |dy|)/2 about the middle covers the segment's box.
        let half = 0.5 * d.x.abs().max(d.y.abs());
        let mut best: Option<usize> = None;
        self.for_each_near(&mid, half, |e| {
            let edge = &self.edges[e];
            let shape = edge.shape as usize;
            if best.is_some_and(|b| b <= shape) {
                return;
            }
            if segments_meet(from, to, edge.a, edge.b) {
                best = Some(shape);
            }
        });
        best
    }

    /// A lower bound on the distance from `p` (m) to every edge (m), at most `radius` (m): the
    /// smallest distance to the edges within `radius` of `p`, or `radius` when there are none
    /// (the edges [`for_each_near`](Self::for_each_near) does not report are farther). 0 for
    /// a non-finite `p`. Allocates nothing.
    pub fn distance_bound(&self, p: Vector2<f64>, radius: f64) -> f64 {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return 0.0;
        }
        let mut d2 = radius * radius;
        self.for_each_near(&p, radius, |e| {
            let s = self.nearest_on(e, p);
            if s.distance_squared < d2 {
                d2 = s.distance_squared;
            }
        });
        d2.sqrt().min(radius)
    }

    /// The polygons that contain `p` (even–odd), in increasing order, into `out` (cleared).
    pub fn polygons_containing(&self, p: Vector2<f64>, out: &mut Vec<usize>) {
        out.clear();
        if self.nx == 0 || !(p.x.is_finite() && p.y.is_finite()) {
            return;
        }
        let (x0, iy) = self.cell_coords(&p);
        for ix in x0..self.nx {
            for &e in self.cell_items(ix, iy) {
                let edge = &self.edges[e as usize];
                if !self.shapes[edge.shape as usize].polygon {
                    continue;
                }
                let (a, b) = (edge.a, edge.b);
                if (a.y > p.y) != (b.y > p.y) {
                    // The arithmetic of `Polygon::contains`, crossing counted in its own cell.
                    let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
                    let held = x.clamp(a.x.min(b.x), a.x.max(b.x));
                    if p.x < x && self.cell_coords(&Vector2::new(held, p.y)).0 == ix {
                        out.push(edge.shape as usize);
                    }
                }
            }
        }
        out.sort_unstable();
        // Keep the shapes crossed an odd number of times, once each.
        let mut kept = 0;
        let mut k = 0;
        while k < out.len() {
            let s = out[k];
            let mut end = k;
            while end < out.len() && out[end] == s {
                end += 1;
            }
            if (end - k) % 2 == 1 {
                out[kept] = s;
                kept += 1;
            }
            k = end;
        }
        out.truncate(kept);
    }

    /// The least key over edges of the shapes `keep` admits, key = distance − `offset(shape)`,
    /// exactly: rings of cells around `p`, outwards, until the nearest unseen edge cannot
    /// beat the best. (edge, nearest point, key).
    fn ring_min(
        &self,
        p: Vector2<f64>,
        keep: impl Fn(usize) -> bool,
        offset: impl Fn(usize) -> f64,
    ) -> Option<(usize, SegmentNearest, f64)> {
        if self.nx == 0 || !(p.x.is_finite() && p.y.is_finite()) {
            return None;
        }
        let (cx, cy) = self.cell_coords(&p);
        let (cx, cy) = (cx as i64, cy as i64);
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        let mut best: Option<(usize, SegmentNearest, f64)> = None;
        let visit = |ix: i64, iy: i64, best: &mut Option<(usize, SegmentNearest, f64)>| {
            if ix < 0 || iy < 0 || ix >= nx || iy >= ny {
                return;
            }
            for &e in self.cell_items(ix as usize, iy as usize) {
                let e = e as usize;
                let shape = self.edges[e].shape as usize;
                if !keep(shape) {
                    continue;
                }
                let s = self.nearest_on(e, p);
                let key = s.distance_squared.sqrt() - offset(shape);
                if best.is_none_or(|(be, _, bk)| key < bk || (key == bk && e < be)) {
                    *best = Some((e, s, key));
                }
            }
        };
        let mut k: i64 = 0;
        loop {
            if k == 0 {
                visit(cx, cy, &mut best);
            } else {
                for ix in cx - k..=cx + k {
                    visit(ix, cy - k, &mut best);
                    visit(ix, cy + k, &mut best);
                }
                for iy in cy - k + 1..cy + k {
                    visit(cx - k, iy, &mut best);
                    visit(cx + k, iy, &mut best);
                }
            }
            let all = cx - k <= 0 && cy - k <= 0 && cx + k >= nx - 1 && cy + k >= ny - 1;
            // Edges not seen yet lie wholly in rings beyond k: at least k cells away.
            let bound = k as f64 * self.cell - self.max_margin;
            if all || best.is_some_and(|(_, _, key)| key <= bound) {
                return best;
            }
            k += 1;
        }
    }

    /// The smallest clearance of a body of `radius` (m) at `p` (m) to the shapes, exactly:
    /// the least over shapes of (signed distance to the boundary − margin − radius), negative
    /// inside a polygon. `None` without shapes (or for a non-finite `p`). Cost: the rings of
    /// cells out to the nearest edge, and the point's row.
    pub fn clearance(&self, p: Vector2<f64>, radius: f64) -> Option<ShapeClearance> {
        let margin = |s: usize| self.shapes[s].margin;
        let (e, s, key) = self.ring_min(p, |_| true, margin)?;
        let shape = self.edges[e].shape as usize;
        let mut best = ShapeClearance {
            shape,
            distance: key + margin(shape),
            point: s.point,
            margin: key - radius,
        };
        self.inside_beats(p, radius, &mut best);
        Some(best)
    }

    /// The shape whose margin a body of `radius` (m) at `p` (m) violates most, if any: within
    /// the largest margin + `radius` of its boundary, or inside a polygon. Cost: the edges
    /// within that distance, the point's row, and for a polygon that contains `p` the rings
    /// out to its boundary.
    pub fn violation(&self, p: Vector2<f64>, radius: f64) -> Option<ShapeClearance> {
        let mut best: Option<ShapeClearance> = None;
        self.for_each_near(&p, self.max_margin + radius, |e| {
            let s = self.nearest_on(e, p);
            let shape = self.edges[e].shape as usize;
            let distance = s.distance_squared.sqrt();
            let m = distance - self.shapes[shape].margin - radius;
            let better = best.is_none_or(|b| m < b.margin || (m == b.margin && shape < b.shape));
            if m < 0.0 && better {
                best = Some(ShapeClearance {
                    shape,
                    distance,
                    point: s.point,
                    margin: m,
                });
            }
        });
        let mut c = best.unwrap_or(ShapeClearance {
            shape: usize::MAX,
            distance: f64::INFINITY,
            point: p,
            margin: f64::INFINITY,
        });
        self.inside_beats(p, radius, &mut c);
        (c.margin < 0.0).then_some(c)
    }

    /// Replaces `best` with the clearance inside a polygon that contains `p` if that is smaller.
    fn inside_beats(&self, p: Vector2<f64>, radius: f64, best: &mut ShapeClearance) {
        let mut inside = Vec::new();
        self.polygons_containing(p, &mut inside);
        for &shape in &inside {
            if let Some((_, s, d)) = self.ring_min(p, |k| k == shape, |_| 0.0) {
                let m = -d - self.shapes[shape].margin - radius;
                if m < best.margin || (m == best.margin && shape < best.shape) {
                    *best = ShapeClearance {
                        shape,
                        distance: -d,
                        point: s.point,
                        margin: m,
                    };
                }
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "a test panics on failure by design")]
mod tests {
    use super::*;
    use towfleet_task::geometry::{Polygon, Polyline};

    fn rng(mut s: u64) -> impl FnMut() -> f64 {
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// A few star polygons (simple, concave) and wiggly polylines, seeded.
    fn scene(seed: u64) -> Vec<ShapeObstacle> {
        let mut r = rng(seed);
        let mut shapes = Vec::new();
        for k in 0..6 {
            let c = Vector2::new(12.0 * k as f64, 5.0 * r());
            let n = 5 + (r() * 9.0) as usize;
            let pts: Vec<Vector2<f64>> = (0..n)
                .map(|j| {
                    let a = std::f64::consts::TAU * j as f64 / n as f64;
                    let rad = 1.5 + 3.0 * r();
                    c + Vector2::new(rad * a.cos(), rad * a.sin())
                })
                .collect();
            let mut s = ShapeObstacle::polygon(if k % 2 == 0 {
                pts
            } else {
                pts.into_iter().rev().collect()
            })
            .unwrap();
            s.margin = 0.3 * r();
            shapes.push(s);
        }
        for k in 0..3 {
            let y0 = 12.0 + 6.0 * k as f64;
            let pts: Vec<Vector2<f64>> = (0..200)
                .map(|j| Vector2::new(-5.0 + 0.4 * j as f64, y0 + 2.0 * (0.3 * j as f64).sin()))
                .collect();
            shapes.push(ShapeObstacle::polyline(pts).unwrap());
        }
        shapes
    }

    fn brute_distance(s: &ShapeObstacle, p: Vector2<f64>) -> f64 {
        match &s.shape {
            Shape::Polygon(g) => g.nearest(p).distance,
            Shape::Polyline(g) => g.nearest(p).distance,
        }
    }

    #[test]
    fn near_queries_are_the_brute_force_set_once_each() {
        let shapes = scene(7);
        // 5e-324: 1/side is infinite, the cell count saturates and the side grows (a margin
        // of 5e-324 m in a config once overflowed the count).
        for cell in [0.3, 1.0, 4.0, f64::INFINITY, 5e-324] {
            let index = ShapeIndex::new(&shapes, cell);
            let mut r = rng(99);
            for _ in 0..300 {
                let p = Vector2::new(-10.0 + 90.0 * r(), -8.0 + 40.0 * r());
                let radius = 3.0 * r();
                let mut found = Vec::new();
                index.for_each_near(&p, radius, |e| found.push(e));
                let mut sorted = found.clone();
                sorted.sort_unstable();
                sorted.dedup();
                assert_eq!(sorted.len(), found.len(), "an edge reported twice");
                let within: Vec<usize> = (0..index.edge_count())
                    .filter(|&e| index.nearest_on(e, p).distance_squared.sqrt() <= radius)
                    .collect();
                assert!(within.iter().all(|e| sorted.binary_search(e).is_ok()));
                assert!(found.len() <= index.max_near(radius), "cell {cell}");
            }
        }
    }

    #[test]
    fn clearance_and_inside_match_the_geometry() {
        let shapes = scene(3);
        let index = ShapeIndex::new(&shapes, 1.0);
        let mut r = rng(5);
        let mut inside_seen = 0;
        for _ in 0..400 {
            let p = Vector2::new(-10.0 + 90.0 * r(), -8.0 + 40.0 * r());
            let mut inside = Vec::new();
            index.polygons_containing(p, &mut inside);
            for (k, s) in shapes.iter().enumerate() {
                if let Shape::Polygon(g) = &s.shape {
                    assert_eq!(inside.contains(&k), g.contains(p), "{p:?} polygon {k}");
                }
            }
            inside_seen += inside.len();
            let c = index.clearance(p, 0.2).unwrap();
            let brute = shapes
                .iter()
                .map(|s| brute_distance(s, p) - s.margin - 0.2)
                .fold(f64::INFINITY, f64::min);
            assert!((c.margin - brute).abs() < 1e-12, "{} {brute}", c.margin);
            assert_eq!(index.violation(p, 0.2).is_some(), brute < 0.0);
            // The pseudo-normal test at the nearest edge of each polygon near p.
            for (k, s) in shapes.iter().enumerate() {
                if !matches!(s.shape, Shape::Polygon(_)) {
                    continue;
                }
                let (e, sn, d) = index.ring_min(p, |j| j == k, |_| 0.0).unwrap();
                if d > 1e-9 {
                    assert_eq!(index.outside(e, &sn, p), !inside.contains(&k));
                }
            }
        }
        assert!(inside_seen > 10, "the samples hit few polygons");
    }

    #[test]
    fn a_polyline_has_neighbours_and_a_polygon_wraps() {
        let square = ShapeObstacle {
            name: None,
            shape: Shape::Polygon(
                Polygon::new(vec![
                    Vector2::new(0.0, 0.0),
                    Vector2::new(1.0, 0.0),
                    Vector2::new(1.0, 1.0),
                    Vector2::new(0.0, 1.0),
                ])
                .unwrap(),
            ),
            margin: 0.1,
        };
        let pier = ShapeObstacle {
            name: None,
            shape: Shape::Polyline(
                Polyline::new(vec![
                    Vector2::new(5.0, 0.0),
                    Vector2::new(6.0, 0.0),
                    Vector2::new(7.0, 1.0),
                ])
                .unwrap(),
            ),
            margin: 0.1,
        };
        let index = ShapeIndex::new(&[square, pier], 1.0);
        assert_eq!(index.edge_count(), 6);
        assert_eq!((index.edges[0].prev, index.edges[0].next), (3, 1));
        assert_eq!((index.edges[4].prev, index.edges[4].next), (NONE, 5));
        assert_eq!((index.edges[5].prev, index.edges[5].next), (4, NONE));
        // Counter-clockwise: the first edge (y = 0) faces −y.
        assert_eq!(index.edges[0].normal, Vector2::new(0.0, -1.0));
        let c = index.clearance(Vector2::new(0.5, 0.5), 0.0).unwrap();
        assert_eq!((c.shape, c.distance, c.margin), (0, -0.5, -0.6));
    }

    /// `crossed`: a step across an edge, one ending on it, one along it (collinear overlap)
    /// and one onto its line beyond its end; the lowest shape when two are crossed; nothing
    /// for a step that stops short, passes a polyline's end, or has a non-finite end.
    #[test]
    fn crossed_finds_the_steps_that_meet_a_boundary() {
        let wall = ShapeObstacle::polyline(vec![Vector2::new(1.0, -1.0), Vector2::new(1.0, 1.0)])
            .expect("valid");
        let square = ShapeObstacle::polygon(vec![
            Vector2::new(1.5, -1.0),
            Vector2::new(3.0, -1.0),
            Vector2::new(3.0, 1.0),
            Vector2::new(1.5, 1.0),
        ])
        .expect("valid");
        let index = ShapeIndex::new(&[wall, square], 1.0);
        let v = Vector2::new;
        assert_eq!(index.crossed(v(0.9, 0.0), v(1.1, 0.0)), Some(0));
        assert_eq!(
            index.crossed(v(0.9, 0.0), v(1.0, 0.0)),
            Some(0),
            "ends on it"
        );
        assert_eq!(index.crossed(v(1.0, 0.5), v(1.0, 0.7)), Some(0), "along it");
        assert_eq!(
            index.crossed(v(0.0, 0.0), v(2.0, 0.0)),
            Some(0),
            "both: the lowest"
        );
        assert_eq!(index.crossed(v(1.2, 0.0), v(1.6, 0.0)), Some(1));
        assert_eq!(
            index.crossed(v(0.9, 0.0), v(0.99, 0.0)),
            None,
            "short of it"
        );
        assert_eq!(
            index.crossed(v(0.9, 1.2), v(1.1, 1.2)),
            None,
            "past its end"
        );
        assert_eq!(
            index.crossed(v(1.0, 1.5), v(1.0, 1.7)),
            None,
            "on its line, beyond"
        );
        assert_eq!(index.crossed(v(0.5, 0.0), v(0.5, 0.0)), None, "at rest");
        assert_eq!(index.crossed(v(0.9, 0.0), v(f64::NAN, 0.0)), None);
        assert_eq!(index.crossed(v(0.9, 0.0), v(f64::INFINITY, 0.0)), None);
        // The clearance bound: the nearest edge's distance, capped at the radius asked.
        assert_eq!(index.distance_bound(v(0.5, 0.0), 2.0), 0.5);
        assert_eq!(index.distance_bound(v(1.25, 0.0), 2.0), 0.25);
        assert_eq!(index.distance_bound(v(-5.0, 0.0), 2.0), 2.0);
        assert_eq!(index.distance_bound(v(f64::NAN, 0.0), 2.0), 0.0);
    }
}
