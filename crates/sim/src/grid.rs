//! A uniform spatial grid for "what is within r of this point" queries: obstacles near a vehicle
//! and neighbours near a vehicle, in O(1) per query for bounded density, never all pairs.
//!
//! Points are bucketed by a counting sort into cells of side `cell` over their bounding box.
//! The cell count is capped at [`MAX_CELLS_PER_POINT`]·n + 64 (the cell side grows when the
//! points spread out), so memory stays O(n). Buffers are kept between rebuilds: after warm-up a
//! rebuild allocates only if the point count or the cell count grew beyond what it has seen.
//! Within a cell, points are stored in increasing index order, so queries are deterministic.

use core::ops::Range;

use nalgebra::Vector2;

/// Cells per point at most (default 4): bounds memory when points are sparse.
pub const MAX_CELLS_PER_POINT: usize = 4;

/// Relative margin between a distance and the cell side that [`Grid::for_each_close_pair`]
/// covers (default 1e-6, dimensionless): rebuilt with cells of at least d·(1 + `PAIR_SLACK`),
/// it visits every pair within d. The margin absorbs the rounding of the cell look-up (at most
/// about 1e-10 of a cell within the cell budget), so that two points within d never land two
/// cells apart.
pub const PAIR_SLACK: f64 = 1e-6;

/// A uniform grid over a set of points.
#[derive(Clone, Debug, Default)]
pub struct Grid {
    cell: f64,
    /// 1 / cell: cell look-ups multiply instead of dividing (four look-ups per query).
    inv_cell: f64,
    origin: Vector2<f64>,
    nx: usize,
    ny: usize,
    /// `start[c]..start[c + 1]` indexes `items` for cell c.
    start: Vec<u32>,
    items: Vec<u32>,
    cell_of: Vec<u32>,
}

impl Grid {
    /// An empty grid.
    pub fn new() -> Self {
        Self::default()
    }

    /// Reserves room for rebuilds over up to `n` points, so that they never allocate (the
    /// cell count is capped by [`MAX_CELLS_PER_POINT`]·n + 64).
    pub fn reserve(&mut self, n: usize) {
        let cells = MAX_CELLS_PER_POINT * n + 64;
        self.start.reserve(cells + 1);
        self.items.reserve(n);
        self.cell_of.reserve(n);
    }

    /// Rebuilds the grid over `points` with cells of side at least `cell` (m). A side that is
    /// not finite and positive (an unbounded reach) gives one cell holding every point, so that
    /// every query returns all points: slow, but never misses one.
    pub fn rebuild(&mut self, points: &[Vector2<f64>], cell: f64) {
        let n = points.len();
        self.items.clear();
        self.cell_of.clear();
        let cell = if cell.is_finite() && cell > 0.0 {
            cell
        } else {
            f64::INFINITY
        };
        if n == 0 {
            self.nx = 0;
            self.ny = 0;
            self.start.clear();
            self.start.push(0);
            return;
        }
        let (mut lo, mut hi) = (points[0], points[0]);
        for p in points {
            if p.x.is_finite() && p.y.is_finite() {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
        }
        let extent = hi - lo;
        // Within u32 too: `start` holds u32 offsets and `cell_coords` converts through u32.
        let max_cells = (MAX_CELLS_PER_POINT * n + 64).min(u32::MAX as usize);
        let mut side = cell;
        // Grow the side until the box fits the cell budget.
        loop {
            // Saturating: far-apart points or a tiny side give `usize::MAX`, which the budget
            // rejects (the side grows).
            let nx = ((extent.x / side).floor() as usize).saturating_add(1);
            let ny = ((extent.y / side).floor() as usize).saturating_add(1);
            if nx.saturating_mul(ny) <= max_cells {
                self.nx = nx;
                self.ny = ny;
                break;
            }
            side *= 2.0;
        }
        self.cell = side;
        self.inv_cell = 1.0 / side;
        self.origin = lo;
        let cells = self.nx * self.ny;
        self.start.clear();
        self.start.resize(cells + 1, 0);
        for p in points {
            let c = self.cell_index(p) as u32;
            self.cell_of.push(c);
            self.start[c as usize + 1] += 1;
        }
        for c in 0..cells {
            self.start[c + 1] += self.start[c];
        }
        self.items.resize(n, 0);
        // Stable placement: `start[c]` serves as the running cursor of cell c, then is shifted
        // back to the cell's beginning.
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = self.start[c as usize];
            self.items[slot as usize] = i as u32;
            self.start[c as usize] += 1;
        }
        for c in (1..=cells).rev() {
            self.start[c] = self.start[c - 1];
        }
        self.start[0] = 0;
    }

    fn cell_index(&self, p: &Vector2<f64>) -> usize {
        let (ix, iy) = self.cell_coords(p);
        iy * self.nx + ix
    }

    #[inline(always)]
    fn cell_coords(&self, p: &Vector2<f64>) -> (usize, usize) {
        // Truncation is floor for the non-negative values kept; negatives and NaN clamp to
        // cell 0, values past the last cell to it. This avoids a libm `floor` call per query.
        // Clamped as floats first (`>` and `<` select: NaN fails both tests), the conversion
        // is to u32, cheaper than to usize (`rebuild` keeps `nx`·`ny` within u32).
        let clamp = |f: f64, last: usize| {
            let last = last as f64;
            let f = if f > 0.0 { f } else { 0.0 };
            (if f < last { f } else { last }) as u32 as usize
        };
        (
            clamp((p.x - self.origin.x) * self.inv_cell, self.nx - 1),
            clamp((p.y - self.origin.y) * self.inv_cell, self.ny - 1),
        )
    }

    /// Calls `f(i)` for every point i whose cell overlaps the square of half-side `radius`
    /// around `p` (a superset of the points within `radius`; the caller checks distances).
    /// Cells are visited row by row, points in increasing index order within a cell.
    pub fn for_each_near(&self, p: &Vector2<f64>, radius: f64, mut f: impl FnMut(usize)) {
        if self.nx == 0 || !(p.x.is_finite() && p.y.is_finite()) {
            return;
        }
        let r = radius.max(0.0);
        let lo = self.cell_coords(&Vector2::new(p.x - r, p.y - r));
        let hi = self.cell_coords(&Vector2::new(p.x + r, p.y + r));
        // A point far outside the box maps onto a border cell; skip if the disc misses the box.
        let (bx0, by0) = (self.origin.x - r, self.origin.y - r);
        let (bx1, by1) = (
            self.origin.x + self.cell * self.nx as f64 + r,
            self.origin.y + self.cell * self.ny as f64 + r,
        );
        if p.x < bx0 || p.y < by0 || p.x > bx1 || p.y > by1 {
            return;
        }
        // The cells lo.0..=hi.0 of one row are consecutive in `items`: one slice per row.
        for iy in lo.1..=hi.1 {
            let row = iy * self.nx;
            let (a, b) = (
                self.start[row + lo.0] as usize,
                self.start[row + hi.0 + 1] as usize,
            );
            for &i in &self.items[a..b] {
                f(i as usize);
            }
        }
    }

    /// Calls `f(i, j)` once for every unordered pair of points i ≠ j whose cells are the same
    /// or adjacent (the eight neighbours): a superset of the pairs within d of each other for
    /// a grid rebuilt with `cell` ≥ d·(1 + [`PAIR_SLACK`]) (the side is at least `cell`). The
    /// caller checks distances. Each cell visits the pairs within
    /// it and those with its right neighbour and the three cells above it (a half stencil):
    /// every pair once, in half the tests of a query per point.
    pub fn for_each_close_pair(&self, f: impl FnMut(usize, usize)) {
        self.for_each_close_pair_in_rows(0..self.ny, f);
    }

    /// The cell rows of the grid (0 without points): [`for_each_close_pair_in_rows`] of
    /// disjoint ranges covering `0..rows()` visits every close pair once between them.
    ///
    /// [`for_each_close_pair_in_rows`]: Self::for_each_close_pair_in_rows
    pub fn rows(&self) -> usize {
        self.ny
    }

    /// [`for_each_close_pair`](Self::for_each_close_pair) for the pairs visited from the cells
    /// of rows `rows` (those within the rows, and with the row above the last): for splitting
    /// the work into bands of rows.
    pub fn for_each_close_pair_in_rows(&self, rows: Range<usize>, mut f: impl FnMut(usize, usize)) {
        let (nx, ny) = (self.nx, self.ny);
        for iy in rows.start..rows.end.min(ny) {
            let row = iy * nx;
            for ix in 0..nx {
                let c = row + ix;
                let here = &self.items[self.start[c] as usize..self.start[c + 1] as usize];
                if here.is_empty() {
                    continue;
                }
                // The right neighbour, and the row above from ix − 1 to ix + 1: one slice each
                // (cells of a row are consecutive in `items`).
                let right = if ix + 1 < nx {
                    &self.items[self.start[c + 1] as usize..self.start[c + 2] as usize]
                } else {
                    &[]
                };
                let above = if iy + 1 < ny {
                    let up = row + nx;
                    let (a, b) = (ix.saturating_sub(1), (ix + 1).min(nx - 1));
                    &self.items[self.start[up + a] as usize..self.start[up + b + 1] as usize]
                } else {
                    &[]
                };
                for (k, &i) in here.iter().enumerate() {
                    let i = i as usize;
                    for &j in &here[k + 1..] {
                        f(i, j as usize);
                    }
                    for &j in right.iter().chain(above) {
                        f(i, j as usize);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_exactly_the_brute_force_set() {
        let mut s = 0x1234_5678_u64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let pts: Vec<Vector2<f64>> = (0..500)
            .map(|_| Vector2::new(rnd() * 50.0, rnd() * 20.0))
            .collect();
        let mut g = Grid::new();
        g.rebuild(&pts, 1.5);
        for q in pts.iter().take(50) {
            let mut found = Vec::new();
            g.for_each_near(q, 1.5, |i| {
                if (pts[i] - q).norm() <= 1.5 {
                    found.push(i)
                }
            });
            found.sort_unstable();
            let brute: Vec<usize> = (0..pts.len())
                .filter(|&i| (pts[i] - q).norm() <= 1.5)
                .collect();
            assert_eq!(found, brute);
        }
        // A query far away finds nothing.
        let mut any = false;
        g.for_each_near(&Vector2::new(1e6, 1e6), 1.0, |_| any = true);
        assert!(!any);
    }

    #[test]
    fn queries_from_outside_the_box_and_over_many_cells_match_brute_force() {
        // The cell look-up clamps below the origin, past the last cell and at the box's edges:
        // query centres on every side of the points' box, radii from a fraction of a cell to
        // wider than the box.
        let mut rng = towfleet_testkit::Rng(0x9e37_79b9);
        let pts: Vec<Vector2<f64>> = (0..300)
            .map(|_| Vector2::new(rng.uniform(-10.0, 20.0), rng.uniform(4.0, 16.0)))
            .collect();
        let mut g = Grid::new();
        g.rebuild(&pts, 0.7);
        for _ in 0..400 {
            let q = Vector2::new(rng.uniform(-20.0, 30.0), rng.uniform(-5.0, 25.0));
            let r = 0.2 + rng.uniform(0.0, 1.0) * rng.uniform(0.0, 40.0);
            let mut found = Vec::new();
            g.for_each_near(&q, r, |i| {
                if (pts[i] - q).norm() <= r {
                    found.push(i)
                }
            });
            found.sort_unstable();
            let brute: Vec<usize> = (0..pts.len())
                .filter(|&i| (pts[i] - q).norm() <= r)
                .collect();
            assert_eq!(found, brute, "query {q:?}, radius {r}");
        }
    }

    #[test]
    fn close_pairs_are_each_pair_within_the_cell_once() {
        let mut rng = towfleet_testkit::Rng(0x2545_f491);
        for (count, cell, w, h) in [
            (400, 1.3, 40.0, 25.0),
            (60, 0.4, 3.0, 2.0),
            (50, 5.0, 1.0, 40.0),
        ] {
            let pts: Vec<Vector2<f64>> = (0..count)
                .map(|_| Vector2::new(rng.uniform(0.0, w), rng.uniform(0.0, h)))
                .collect();
            let mut g = Grid::new();
            g.rebuild(&pts, cell);
            let mut seen = std::collections::BTreeMap::new();
            g.for_each_close_pair(|i, j| {
                assert_ne!(i, j);
                *seen.entry((i.min(j), i.max(j))).or_insert(0) += 1;
            });
            assert!(seen.values().all(|&n| n == 1), "a pair visited twice");
            for i in 0..count {
                for j in i + 1..count {
                    if (pts[i] - pts[j]).norm() <= cell {
                        assert!(
                            seen.contains_key(&(i, j)),
                            "pair ({i}, {j}) missed, cell {cell}"
                        );
                    }
                }
            }
        }
        // Points exactly d apart along both axes and diagonally, from far origins: every pair
        // within d is visited with cells of d·(1 + PAIR_SLACK).
        for (d, far) in [(1.0, 0.0), (0.3, 1e5), (2.5, -7e3)] {
            let mut pts = Vec::new();
            for a in 0..12 {
                for b in 0..12 {
                    pts.push(Vector2::new(far + a as f64 * d, far + b as f64 * d * 0.5));
                }
            }
            let mut g = Grid::new();
            g.rebuild(&pts, d * (1.0 + PAIR_SLACK));
            let mut seen = std::collections::BTreeSet::new();
            g.for_each_close_pair(|i, j| {
                seen.insert((i.min(j), i.max(j)));
            });
            for i in 0..pts.len() {
                for j in i + 1..pts.len() {
                    if (pts[i] - pts[j]).norm() <= d {
                        assert!(seen.contains(&(i, j)), "pair ({i}, {j}) missed, d {d}");
                    }
                }
            }
        }
        // Bands of rows visit the same pairs between them.
        let pts: Vec<Vector2<f64>> = (0..300)
            .map(|_| Vector2::new(rng.uniform(0.0, 30.0), rng.uniform(0.0, 30.0)))
            .collect();
        let mut g = Grid::new();
        g.rebuild(&pts, 1.1);
        let mut whole = Vec::new();
        g.for_each_close_pair(|i, j| whole.push((i, j)));
        let mut bands = Vec::new();
        let rows = g.rows();
        for start in (0..rows).step_by(7) {
            g.for_each_close_pair_in_rows(start..start + 7, |i, j| bands.push((i, j)));
        }
        assert!(rows > 7);
        assert_eq!(bands, whole);
        // No points, one point: no pairs.
        let mut g = Grid::new();
        g.rebuild(&[], 1.0);
        g.for_each_close_pair(|_, _| panic!("no pairs"));
        g.rebuild(&[Vector2::new(1.0, 1.0)], 1.0);
        g.for_each_close_pair(|_, _| panic!("no pairs"));
    }

    #[test]
    fn an_unbounded_cell_holds_every_point() {
        let pts = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(1e6, -3.0),
            Vector2::new(-5.0, 2.0),
        ];
        for cell in [f64::INFINITY, f64::NAN, 0.0, -1.0] {
            let mut g = Grid::new();
            g.rebuild(&pts, cell);
            for (q, r) in [
                (Vector2::new(7.0, 7.0), 1.0),
                (Vector2::new(0.0, 0.0), f64::INFINITY),
            ] {
                let mut found = Vec::new();
                g.for_each_near(&q, r, |i| found.push(i));
                found.sort_unstable();
                assert_eq!(found, vec![0, 1, 2], "cell {cell}, radius {r}");
            }
        }
    }

    #[test]
    fn a_tiny_side_or_far_points_do_not_overflow_the_cell_count() {
        // 2 m / 5e-324 m and 2e308 m / 1 m are infinite: the count saturates, the budget grows
        // the side.
        for (pts, cell) in [
            (vec![Vector2::new(0.0, 0.0), Vector2::new(1.0, 2.0)], 5e-324),
            (
                vec![Vector2::new(-1e308, 0.0), Vector2::new(1e308, 1e308)],
                1.0,
            ),
        ] {
            let mut g = Grid::new();
            g.rebuild(&pts, cell);
            assert!(g.nx * g.ny <= MAX_CELLS_PER_POINT * 2 + 64, "cell {cell}");
            let mut found = Vec::new();
            g.for_each_near(&pts[1], 0.5, |i| found.push(i));
            assert!(found.contains(&1), "cell {cell}");
        }
    }

    #[test]
    fn sparse_points_respect_the_cell_budget() {
        let pts = vec![Vector2::new(0.0, 0.0), Vector2::new(1e9, 1e9)];
        let mut g = Grid::new();
        g.rebuild(&pts, 0.1);
        assert!(g.nx * g.ny <= MAX_CELLS_PER_POINT * 2 + 64);
        let mut found = Vec::new();
        g.for_each_near(&Vector2::new(1e9, 1e9), 0.1, |i| found.push(i));
        assert!(found.contains(&1));
    }
}
