//! towfleet graph layer: the graph theory of the paper's Section 3.1 (eq. 3-29, Arcak's
//! passivity framework) as a reusable library.
//!
//! # The math
//!
//! `N` agents with values `x_i ∈ ℝ^p` (positions, `p = 2` or `3`) are joined by `ℓ` directed
//! links. Link `k = (tail, head)` is column `k` of the `N × ℓ` incidence matrix `D` (eq. 5):
//! `d_tail,k = +1`, `d_head,k = −1`, zeros elsewhere, so `1ᵀ D = 0`. The link variables are
//!
//! ```text
//! z_k = Σ_i d_ik x_i = x_tail − x_head          (eq. 4, 9)
//! z   = (Dᵀ ⊗ I_p) x                           (eq. 10)
//! ```
//!
//! and the external feedback with one nonlinearity `ψ_k = ∇P_k` per link is
//!
//! ```text
//! u_i = −Σ_k d_ik ψ_k(z_k)                      (eq. 25)
//! u   = −(D ⊗ I_p) ψ(z),   ψ_k = ∇P_k(z_k)      (eq. 27, 28)
//! ```
//!
//! With `ψ(z) = z`, `u = −(D Dᵀ ⊗ I_p) x = −(L ⊗ I_p) x`, where `L = D Dᵀ` is the graph
//! Laplacian: symmetric positive semidefinite, `L 1 = 0`, and the number of zero eigenvalues is
//! the number of connected components. The agent closes the loop with the internal feedback
//! `t_i = u_i + v(t)` (eq. 21), done by the simulation layer.
//!
//! [`Graph::relative`] and [`Graph::feedback`] (and the fused [`Graph::formation_feedback`])
//! compute these products from the link list without forming `D` or any Kronecker product:
//! `O(N + ℓ)` time, no allocation: a few nanoseconds per link, about 0.1 ms for 10,000
//! vehicles on a nearest-4 graph (24,000 links; see `benches/feedback.rs`).
//!
//! # Target sets and potentials
//!
//! A [`Potential`] gives `P_k ≥ 0` and `ψ_k = ∇P_k` per link (the extension point). Built-ins:
//! [`DisplacementPotential`] (`ψ_k = K (z_k − z_k^d)`, with `z^d = (Dᵀ ⊗ I_p) X^f` from a
//! [`Formation`]), [`DistancePotential`] (`ψ_k = g (|z_k|² − d_k²) z_k`) and the speed-bounding
//! wrapper [`BoundedPotential`].
//!
//! Passivity (eq. 28-29). Eq. (29) as printed, `z_kᵀ ∇P_k = z_kᵀ ψ_k`, restates (28). What makes
//! `ż_k ↦ ψ_k` passive is `ψ_k = ∇P_k` with `P_k ≥ 0` (storage `P_k`). The sector condition
//! "`ψ_k` in the sector `[0, ∞]`" holds in the coordinates centred on the target set:
//! `(z − z^d)·ψ ≥ 0` (displacement) and `(|z|² − d²)·(z·ψ) ≥ 0` (distance); the literal
//! `z·ψ(z) ≥ 0` holds only for a zero target (`z^d = 0`, `d = 0`: rendezvous), and fails e.g. at
//! `z = z^d / 2`. The tests check all three statements.
//!
//! # Multigraphs and the paper's Case 1 matrix
//!
//! The paper's Case 1 uses
//!
//! ```text
//!     ⎡  1  0  1  0 ⎤
//! D = ⎢ −1  1  0 −1 ⎥      L = D Dᵀ = ⎡  2 −1 −1 ⎤   eigenvalues 0, 3, 5
//!     ⎣  0 −1 −1  1 ⎦                 ⎢ −1  3 −2 ⎥
//!                                     ⎣ −1 −2  3 ⎦
//! ```
//!
//! Its columns 2 and 4 are the same link reversed (node 2 → 3 and node 3 → 2, 1-based). Both
//! act in `u = −(D ⊗ I_p) ψ`: with `ψ_4(z_4) = ψ_4(−z_2) = −ψ_2(z_2)` (odd `ψ`, as for
//! displacement targets `z^d_4 = −z^d_2`), column 4 contributes exactly what column 2 does, so
//! the link between AUV 1 and AUV 2 has twice the gain of the links to the towfish (this is the
//! `−2` in `L`). [`Graph::from_incidence_rows`] accepts it, [`Graph::parallel_links`] and
//! [`validate_formation`] report it ([`GraphWarning::ParallelLinks`]).
//!
//! # Checks before flying a formation
//!
//! - connectivity: [`Graph::components`], [`Graph::is_connected`], and the algebraic
//!   connectivity λ2 of `L` ([`Graph::algebraic_connectivity`], faer dense symmetric eigensolver);
//! - feasibility (eq. 11), `z^d ∈ R(Dᵀ ⊗ I_p)`: [`check_feasible`] names the worst cycle and its
//!   mismatch;
//! - for distance-based targets, infinitesimal rigidity in the plane (rank of the rigidity
//!   matrix `= 2N − 3`): [`rigidity_2d`]. Known pitfalls: rigidity holds at given positions
//!   (collinear shapes lose it); even rigid formations can converge to a flipped (reflected)
//!   shape; inconsistent distances make the formation drift or rotate steadily;
//! - [`validate_formation`] and [`validate_displacements`] gather all of it into errors
//!   ([`GraphError`]) and warnings ([`GraphWarning`]).
//!
//! # Example
//! ```
//! use nalgebra::Vector2;
//! use towfleet_graph::{DisplacementPotential, Formation, Graph};
//!
//! let g = Graph::from_incidence_rows(&[
//!     vec![1, 0, 1, 0],
//!     vec![-1, 1, 0, -1],
//!     vec![0, -1, -1, 1],
//! ])?;
//! let xf = Formation::from_columns(&[[3.0, 0.0], [0.0, 3.0], [0.0, -3.0]]);
//! let potential = DisplacementPotential::from_formation(&xf, &g, 1.0)?;
//! let x = [Vector2::new(0.0, 0.0), Vector2::new(-1.0, 0.0), Vector2::new(1.0, 0.0)];
//! let mut u = [Vector2::zeros(); 3];
//! g.formation_feedback(&potential, &x, &mut u)?;
//! // u = −K (L ⊗ I)(x − X^f); the total is zero (1ᵀ D = 0).
//! assert!((u[0] + u[1] + u[2]).norm() < 1e-12);
//! # Ok::<(), towfleet_graph::GraphError>(())
//! ```
//!
//! Architecture invariant: this crate knows nothing of files, TOML or the simulation; it takes
//! validated numbers and returns numbers, typed errors and warnings.

#![deny(missing_docs)]

mod checks;
mod error;
mod formation;
mod graph;
mod potential;
mod rigidity;

pub use checks::{
    DEFAULT_FEASIBILITY_TOL, FormationReport, TargetKind, check_feasible, validate_displacements,
    validate_formation,
};
pub use error::{GraphError, GraphWarning};
pub use formation::{COLLINEAR_SINE_TOL, Formation};
pub use graph::{Graph, LinkId, NodeId};
pub use potential::{
    BoundedPotential, DisplacementPotential, DistancePotential, Potential, SATURATION_FAR,
    TargetPotential,
};

/// The linear-algebra crates of the public API (re-exported so versions always match).
pub use faer;
pub use nalgebra;
pub use rigidity::{
    RIGIDITY_MAX_ENTRIES, RIGIDITY_MAX_RANK, RIGIDITY_RELATIVE_TOL, Rigidity, distinct_pairs,
    is_infinitesimally_rigid_2d, required_rank_per_part, rigidity_2d, rigidity_rank_2d,
    rigidity_svd_affordable,
};
