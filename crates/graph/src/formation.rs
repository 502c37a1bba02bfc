//! Formation shapes as data ([`Formation`], the paper's `X^f`), planar shape generators (line
//! abreast, wedge, circle, grid) and graphs that suit them (nearest-k, minimally rigid).

use nalgebra::{SVector, Vector2};

use crate::{Graph, GraphError};

/// Desired node positions `X^f = [x^f_1, …, x^f_N]` (the paper writes them as columns).
///
/// Generators put node 0 in front (the leader, travel direction `+x`) where the shape has a
/// front, and `+y` to the left (port).
#[derive(Debug, Clone, PartialEq)]
pub struct Formation<const P: usize> {
    /// `x^f_i`, one per node (m).
    pub positions: Vec<SVector<f64, P>>,
}

impl<const P: usize> Formation<P> {
    /// A formation from the columns of the paper's `X^f` (one `[f64; P]` per node).
    ///
    /// # Example
    /// The paper's Case 1: `X^f = [[3, 0], [0, 3], [0, −3]]ᵀ`.
    /// ```
    /// use towfleet_graph::{Formation, Graph};
    /// let xf = Formation::from_columns(&[[3.0, 0.0], [0.0, 3.0], [0.0, -3.0]]);
    /// let g = Graph::from_links(3, &[(0, 1), (1, 2), (0, 2)])?;
    /// let zd = xf.desired_displacements(&g)?;
    /// assert_eq!(zd[0], nalgebra::Vector2::new(3.0, -3.0)); // x^f_1 − x^f_2
    /// # Ok::<(), towfleet_graph::GraphError>(())
    /// ```
    pub fn from_columns(xf: &[[f64; P]]) -> Self {
        Self {
            positions: xf.iter().map(|c| SVector::from(*c)).collect(),
        }
    }

    /// A formation from positions.
    pub fn new(positions: Vec<SVector<f64, P>>) -> Self {
        Self { positions }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// `true` if the formation has no nodes.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Mean of the positions (zero for an empty formation).
    pub fn centroid(&self) -> SVector<f64, P> {
        if self.positions.is_empty() {
            return SVector::zeros();
        }
        self.positions.iter().sum::<SVector<f64, P>>() / self.positions.len() as f64
    }

    /// Desired link displacements `z^d = (Dᵀ ⊗ I_p) X^f`: `z^d_k = x^f_tail − x^f_head`.
    /// Feasible (eq. 11) by construction.
    ///
    /// # Errors
    /// [`GraphError::LengthMismatch`] if the formation has not `g.node_count()` positions.
    pub fn desired_displacements(&self, g: &Graph) -> Result<Vec<SVector<f64, P>>, GraphError> {
        let mut z = vec![SVector::zeros(); g.link_count()];
        g.relative(&self.positions, &mut z)?;
        Ok(z)
    }

    /// Desired link distances `d_k = |x^f_tail − x^f_head|`.
    ///
    /// # Errors
    /// As [`Formation::desired_displacements`].
    pub fn desired_distances(&self, g: &Graph) -> Result<Vec<f64>, GraphError> {
        Ok(self
            .desired_displacements(g)?
            .iter()
            .map(|z| z.norm())
            .collect())
    }
}

impl Formation<2> {
    /// `n` vehicles side by side across the travel direction, `spacing` (m) apart, centred on
    /// the origin; node 0 leftmost (`+y`).
    pub fn line_abreast(n: usize, spacing: f64) -> Self {
        let mid = n.saturating_sub(1) as f64 / 2.0;
        Self::new(
            (0..n)
                .map(|i| Vector2::new(0.0, (mid - i as f64) * spacing))
                .collect(),
        )
    }

    /// A wedge (V) with node 0 at the apex (origin) and the others alternating left (odd
    /// nodes, `+y`) and right arm, `spacing` (m) apart along each arm; `angle` (rad) is the
    /// half-angle between each arm and the `−x` axis.
    ///
    /// The paper's Case 1 shape, translated, is `wedge(3, 3·√2, π/4)`.
    pub fn wedge(n: usize, spacing: f64, angle: f64) -> Self {
        let (s, c) = angle.sin_cos();
        Self::new(
            (0..n)
                .map(|j| {
                    let rank = j.div_ceil(2) as f64;
                    let side = if j % 2 == 1 { 1.0 } else { -1.0 };
                    Vector2::new(-rank * spacing * c, side * rank * spacing * s)
                })
                .collect(),
        )
    }

    /// `n` vehicles evenly on a circle of `radius` (m) about the origin, node 0 at `(radius, 0)`,
    /// counter-clockwise.
    pub fn circle(n: usize, radius: f64) -> Self {
        Self::new(
            (0..n)
                .map(|i| {
                    let a = core::f64::consts::TAU * i as f64 / n as f64;
                    Vector2::new(radius * a.cos(), radius * a.sin())
                })
                .collect(),
        )
    }

    /// A `rows × cols` grid, `spacing` (m) apart; node `r·cols + c` at
    /// `(−r·spacing, ((cols − 1)/2 − c)·spacing)`: row 0 in front, columns left to right.
    pub fn grid(rows: usize, cols: usize, spacing: f64) -> Self {
        let mid = cols.saturating_sub(1) as f64 / 2.0;
        let mut positions = Vec::with_capacity(rows * cols);
        for r in 0..rows {
            for c in 0..cols {
                positions.push(Vector2::new(
                    -(r as f64) * spacing,
                    (mid - c as f64) * spacing,
                ));
            }
        }
        Self::new(positions)
    }
}

/// Two anchor directions whose sine of angle is below this are treated as collinear by
/// [`Graph::minimally_rigid`] (default `1e-6`, dimensionless).
pub const COLLINEAR_SINE_TOL: f64 = 1e-6;

impl Graph {
    /// Links every node to its `k` nearest other nodes (Euclidean, ties by lower index), as
    /// undirected pairs `(i, j)`, `i < j`, without duplicates: between `k·N/2` and `k·N` links.
    /// `k ≥ N − 1` gives the complete graph.
    ///
    /// Method: nodes sorted along the first coordinate, each scans outward until the gap in
    /// that coordinate exceeds its current `k`-th distance; about `O(N √N)` for spread-out
    /// planar positions, `O(N²)` worst case. Non-finite coordinates sort last.
    pub fn nearest_k<const P: usize>(positions: &[SVector<f64, P>], k: usize) -> Graph {
        let n = positions.len();
        let k = k.min(n.saturating_sub(1));
        let key = |i: usize| positions[i].get(0).copied().unwrap_or(0.0);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| key(a).total_cmp(&key(b)).then(a.cmp(&b)));
        let mut links = Vec::with_capacity(n * k);
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
        for (rank, &i) in order.iter().enumerate() {
            best.clear();
            let consider = |j: usize, best: &mut Vec<(f64, usize)>| -> bool {
                let gap = key(j) - key(i);
                let worst = if best.len() == k {
                    best[k - 1].0
                } else {
                    f64::INFINITY
                };
                if gap * gap > worst {
                    return false;
                }
                let d = (positions[j] - positions[i]).norm_squared();
                let d = if d.is_nan() { f64::INFINITY } else { d };
                if best.len() < k || (d, j) < best[k - 1] {
                    let at = best.partition_point(|e| *e < (d, j));
                    best.insert(at, (d, j));
                    best.truncate(k);
                }
                true
            };
            if k == 0 {
                continue;
            }
            let (mut lo, mut hi) = (rank, rank + 1);
            let (mut go_lo, mut go_hi) = (true, true);
            while go_lo || go_hi {
                if go_hi {
                    match order.get(hi) {
                        Some(&j) => {
                            go_hi = consider(j, &mut best);
                            hi += 1;
                        }
                        None => go_hi = false,
                    }
                }
                if go_lo {
                    if lo == 0 {
                        go_lo = false;
                    } else {
                        lo -= 1;
                        go_lo = consider(order[lo], &mut best);
                    }
                }
            }
            links.extend(best.iter().map(|&(_, j)| (i.min(j), i.max(j))));
        }
        links.sort_unstable();
        links.dedup();
        Self::build(n, links)
    }

    /// A minimally rigid planar graph on `positions` (Henneberg type-1 / Laman construction):
    /// nodes are inserted in order of distance from node 0 (ties by index); the first two are
    /// linked, and each further node is linked to its nearest inserted node `a` and to the
    /// nearest inserted node `b ≠ a` not collinear with it and `a` (sine of the angle above
    /// [`COLLINEAR_SINE_TOL`]). A node whose inserted candidates are all collinear with it is
    /// deferred until more nodes are in; if no node can be inserted without a collinear step,
    /// the first pending one takes its two nearest anchors anyway.
    ///
    /// `2N − 3` links for `N ≥ 2`, each `(anchor, new node)`. Adding a node with two
    /// non-collinear anchors preserves infinitesimal rigidity, so the result is infinitesimally
    /// rigid unless the positions force a collinear step (for example a line abreast, which no
    /// planar graph makes rigid). `O(N²)` when nothing is deferred, `O(N³)` worst case.
    pub fn minimally_rigid(positions: &[Vector2<f64>]) -> Graph {
        let n = positions.len();
        if n < 2 {
            return Self::build(n, Vec::new());
        }
        let d0 = |j: usize| {
            let d = (positions[j] - positions[0]).norm_squared();
            if d.is_nan() { f64::INFINITY } else { d }
        };
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| d0(a).total_cmp(&d0(b)).then(a.cmp(&b)));
        let mut links = Vec::with_capacity(2 * n - 3);
        links.push((order[0], order[1]));
        let mut inserted = vec![order[0], order[1]];
        let mut pending: Vec<usize> = order[2..].to_vec();
        while !pending.is_empty() {
            let mut rest = Vec::with_capacity(pending.len());
            for &i in &pending {
                match anchors(positions, &inserted, i, true) {
                    Some((a, b)) => {
                        links.extend([(a, i), (b, i)]);
                        inserted.push(i);
                    }
                    None => rest.push(i),
                }
            }
            if rest.len() == pending.len() {
                // No progress: insert the first pending node with a degenerate anchor pair.
                let i = rest.remove(0);
                if let Some((a, b)) = anchors(positions, &inserted, i, false) {
                    links.extend([(a, i), (b, i)]);
                }
                inserted.push(i);
            }
            pending = rest;
        }
        Self::build(n, links)
    }
}

/// The nearest inserted node `a` to `i`, and the nearest other inserted node `b` (if
/// `strict`, only one not collinear with `i` and `a`). `None` if there is no such pair.
fn anchors(
    positions: &[Vector2<f64>],
    inserted: &[usize],
    i: usize,
    strict: bool,
) -> Option<(usize, usize)> {
    let p = positions[i];
    let dist = |j: usize| {
        let d = (positions[j] - p).norm_squared();
        if d.is_nan() { f64::INFINITY } else { d }
    };
    let closest = |it: &mut dyn Iterator<Item = usize>| {
        it.min_by(|&x, &y| dist(x).total_cmp(&dist(y)).then(x.cmp(&y)))
    };
    let a = closest(&mut inserted.iter().copied())?;
    let u = positions[a] - p;
    let b = closest(&mut inserted.iter().copied().filter(|&j| {
        j != a && {
            let w = positions[j] - p;
            !strict || (u.x * w.y - u.y * w.x).abs() > COLLINEAR_SINE_TOL * u.norm() * w.norm()
        }
    }))?;
    Some((a, b))
}
