//! Infinitesimal rigidity in the plane: the rank of the rigidity matrix at given positions,
//! needed before a distance-based formation can be expected to hold its shape.

use nalgebra::Vector2;

use crate::{Graph, GraphError};

/// A singular value of the rigidity matrix counts towards its rank if it exceeds this times
/// the largest one (default `1e-9`, dimensionless). Positions perturbed from a degenerate
/// (for example collinear) configuration by less than about this fraction of the formation's
/// size are reported as degenerate.
pub const RIGIDITY_RELATIVE_TOL: f64 = 1e-9;

/// Largest rank the pre-flight rigidity SVD is asked to reveal (default 200: `min(ℓ, 2N)`,
/// so a minimally rigid graph is checked up to N = 101). The dense SVD of [`rigidity_2d`]
/// costs `O(ℓ N²)` time and `O(ℓ N)` memory: 2,000 vehicles on a ring took 65 s, a complete
/// graph on 8,000 would need 12 GB. At these limits it takes well under a second.
pub const RIGIDITY_MAX_RANK: usize = 200;

/// Largest rigidity matrix the pre-flight check decomposes (default 10⁶ entries `ℓ · 2N`, 8 MB;
/// a complete graph is checked up to N = 100). Above this or [`RIGIDITY_MAX_RANK`],
/// [`validate_formation`] does not run the SVD: a graph with fewer than `2N − 3` distinct
/// links is reported not rigid by counting (`O(ℓ log ℓ)`, exact: the rank is at most the
/// number of distinct rows), any other is reported unchecked
/// ([`GraphWarning::RigiditySkipped`]).
///
/// [`validate_formation`]: crate::validate_formation
/// [`GraphWarning::RigiditySkipped`]: crate::GraphWarning::RigiditySkipped
pub const RIGIDITY_MAX_ENTRIES: usize = 1_000_000;

/// True when the rigidity SVD of `g` is within [`RIGIDITY_MAX_RANK`] and
/// [`RIGIDITY_MAX_ENTRIES`], so that [`validate_formation`](crate::validate_formation) runs it.
pub fn rigidity_svd_affordable(g: &Graph) -> bool {
    let (l, c) = (g.link_count(), 2 * g.node_count());
    l.min(c) <= RIGIDITY_MAX_RANK && l.saturating_mul(c) <= RIGIDITY_MAX_ENTRIES
}

/// The number of distinct node pairs joined by a link of `g` (parallel and reversed links
/// count once: they add no rank to the rigidity matrix). `O(ℓ log ℓ)`.
pub fn distinct_pairs(g: &Graph) -> usize {
    let mut pairs: Vec<(usize, usize)> = g.links().map(|(t, h)| (t.min(h), t.max(h))).collect();
    pairs.sort_unstable();
    pairs.dedup();
    pairs.len()
}

/// The rigidity-matrix rank each connected part rigid on its own needs: Σ (2N_c − 3) over the
/// parts of N_c ≥ 2 nodes (a lone node needs none). The rank of the whole matrix is the sum of
/// the parts' (their rows share no column), so it reaches this exactly when every part is
/// infinitesimally rigid, which is what a formation of several teams needs (each team forms
/// on its own; their relative placement is not controlled). For a connected graph it is
/// [`Rigidity::required`], 2N − 3.
pub fn required_rank_per_part(g: &Graph) -> usize {
    let labels = g.component_labels();
    let parts = labels.iter().copied().max().map_or(0, |m| m + 1);
    let mut sizes = vec![0usize; parts];
    for &c in &labels {
        sizes[c] += 1;
    }
    sizes
        .iter()
        .map(|&n| if n >= 2 { 2 * n - 3 } else { 0 })
        .sum()
}

/// The outcome of a planar rigidity test, see [`rigidity_2d`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigidity {
    /// Numerical rank of the `ℓ × 2N` rigidity matrix.
    pub rank: usize,
    /// Rank needed for infinitesimal rigidity: `2N − 3` for `N ≥ 2`, 0 for `N ≤ 1`.
    pub required: usize,
    /// Largest singular value (m; 0 if there are no links).
    pub sigma_max: f64,
    /// The absolute threshold used, `RIGIDITY_RELATIVE_TOL · sigma_max` (m).
    pub threshold: f64,
}

impl Rigidity {
    /// `true` if `rank == required`.
    pub fn is_rigid(&self) -> bool {
        self.rank == self.required
    }
}

/// Rank of the planar rigidity matrix `R` of `g` at `positions` and what rigidity requires.
///
/// Row `k` of `R` (link `(i, j)`) holds `(p_i − p_j)ᵀ` in columns `2i, 2i+1` and `(p_j − p_i)ᵀ`
/// in columns `2j, 2j+1`; `R ṗ = 0` are the infinitesimal motions that keep every link length.
/// The trivial motions (2 translations, 1 rotation) are always there, so rank ≤ `2N − 3`, with
/// equality exactly when the framework is infinitesimally rigid. Method: singular values of the
/// dense `R` by faer's SVD, `O(ℓ N²)` time, `O(ℓ N)` memory; rank counts the singular values
/// above [`RIGIDITY_RELATIVE_TOL`] times the largest.
///
/// Pitfalls stated for distance-based formations: rigidity is a property of the graph *at* the
/// positions (collinear or coincident positions lose it); even a rigid graph fixes the shape
/// only up to reflection (flipped shapes are equilibria too), and only minimally rigid graphs
/// avoid conflicting (unrealisable) distance sets, which make the formation drift.
///
/// # Errors
/// [`GraphError::LengthMismatch`] if `positions.len() != g.node_count()`,
/// [`GraphError::NonFinite`] for a non-finite position, [`GraphError::SvdNoConvergence`].
pub fn rigidity_2d(g: &Graph, positions: &[Vector2<f64>]) -> Result<Rigidity, GraphError> {
    let n = g.node_count();
    if positions.len() != n {
        return Err(GraphError::LengthMismatch {
            what: "positions",
            expected: n,
            found: positions.len(),
        });
    }
    if let Some(index) = positions
        .iter()
        .position(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(GraphError::NonFinite {
            what: "positions",
            index,
        });
    }
    let required = if n >= 2 { 2 * n - 3 } else { 0 };
    let l = g.link_count();
    if l == 0 {
        return Ok(Rigidity {
            rank: 0,
            required,
            sigma_max: 0.0,
            threshold: 0.0,
        });
    }
    let mut r = faer::Mat::<f64>::zeros(l, 2 * n);
    for (k, (i, j)) in g.links().enumerate() {
        let d = positions[i] - positions[j];
        r[(k, 2 * i)] = d.x;
        r[(k, 2 * i + 1)] = d.y;
        r[(k, 2 * j)] = -d.x;
        r[(k, 2 * j + 1)] = -d.y;
    }
    let sv = r
        .singular_values()
        .map_err(|_| GraphError::SvdNoConvergence {
            rows: l,
            cols: 2 * n,
        })?;
    let sigma_max = sv.iter().copied().fold(0.0, f64::max);
    let threshold = RIGIDITY_RELATIVE_TOL * sigma_max;
    let rank = if sigma_max > 0.0 {
        sv.iter().filter(|&&s| s > threshold).count()
    } else {
        0
    };
    Ok(Rigidity {
        rank,
        required,
        sigma_max,
        threshold,
    })
}

/// Rank of the planar rigidity matrix, see [`rigidity_2d`]; 0 if the input is invalid (wrong
/// number of positions, non-finite position) or the SVD fails.
pub fn rigidity_rank_2d(g: &Graph, positions: &[Vector2<f64>]) -> usize {
    rigidity_2d(g, positions).map_or(0, |r| r.rank)
}

/// `true` if `g` at `positions` is infinitesimally rigid in the plane (rank `2N − 3` for
/// `N ≥ 2`; a single node or the empty graph is rigid); `false` also for invalid input.
pub fn is_infinitesimally_rigid_2d(g: &Graph, positions: &[Vector2<f64>]) -> bool {
    rigidity_2d(g, positions).is_ok_and(|r| r.is_rigid())
}
