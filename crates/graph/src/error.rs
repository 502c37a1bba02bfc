//! The crate's error type ([`GraphError`], fatal: the input cannot be used) and warning type
//! ([`GraphWarning`], non-fatal findings a user should read before flying a formation).

use crate::{LinkId, NodeId};

/// Everything that can make a graph-layer input unusable.
///
/// Every variant names what is wrong (which node, which link, which cycle, which sizes), so a
/// caller can point at the offending entry of a scenario file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GraphError {
    /// A link refers to a node index that does not exist.
    #[error("link {link} refers to node {node}, but the graph has only {nodes} nodes")]
    NodeOutOfRange {
        /// Position of the link in the input list (its future [`LinkId`]).
        link: usize,
        /// The offending node index.
        node: usize,
        /// Number of nodes of the graph.
        nodes: usize,
    },
    /// A link joins a node to itself (its column of `D` would be zero).
    #[error("link {link} is a self-loop on node {node}")]
    SelfLoop {
        /// Position of the link in the input list.
        link: usize,
        /// The node it loops on.
        node: usize,
    },
    /// A row of an incidence matrix has a different length from the first row.
    #[error("incidence row {row} has {found} entries, expected {expected}")]
    RaggedIncidence {
        /// Index of the offending row (node).
        row: usize,
        /// Length of row 0.
        expected: usize,
        /// Length of this row.
        found: usize,
    },
    /// A column of an incidence matrix is not exactly one `+1` and one `-1` with zeros elsewhere.
    #[error(
        "incidence column {column} must hold exactly one +1 and one -1, found {plus} (+1), \
         {minus} (-1) and {invalid} entries other than -1, 0, 1"
    )]
    BadIncidenceColumn {
        /// Index of the offending column (link).
        column: usize,
        /// Number of `+1` entries found.
        plus: usize,
        /// Number of `-1` entries found.
        minus: usize,
        /// Number of entries that are not `-1`, `0` or `+1`.
        invalid: usize,
    },
    /// A slice passed to the graph has the wrong length.
    #[error("{what} has length {found}, expected {expected}")]
    LengthMismatch {
        /// Which argument (for example `"x (node positions)"`).
        what: &'static str,
        /// Length the graph requires.
        expected: usize,
        /// Length that was passed.
        found: usize,
    },
    /// A numeric input is NaN or infinite.
    #[error("{what}[{index}] is not finite")]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// Index of the offending entry.
        index: usize,
    },
    /// A scalar parameter is outside its valid range.
    #[error("parameter {name} = {value} is invalid: {requirement}")]
    InvalidParameter {
        /// Parameter name as documented.
        name: &'static str,
        /// The value passed.
        value: f64,
        /// What the parameter must satisfy.
        requirement: &'static str,
    },
    /// The desired link displacements are not consistent around a cycle (eq. 11 fails): no node
    /// placement `x` gives `z = (Dᵀ ⊗ I_p) x` equal to them.
    #[error(
        "desired displacements are infeasible (eq. 11): around the cycle closed by link {link:?} \
         through nodes {cycle_nodes:?} they sum to a mismatch of norm {mismatch:e} (tolerance {tol:e})"
    )]
    Infeasible {
        /// The non-tree link whose fundamental cycle has the largest mismatch.
        link: LinkId,
        /// Nodes of that cycle, from the link's tail through the spanning tree to its head.
        cycle_nodes: Vec<NodeId>,
        /// Links of that cycle: the tree path from tail to head, then `link` itself.
        cycle_links: Vec<LinkId>,
        /// Norm of the signed sum of desired displacements around the cycle (unit of `z`).
        mismatch: f64,
        /// The tolerance it exceeded.
        tol: f64,
    },
    /// The graph is not connected: its components cannot agree on a formation.
    #[error("the graph has {components} connected components; a formation needs one")]
    Disconnected {
        /// Number of connected components.
        components: usize,
    },
    /// The operation needs more nodes (for example λ2 needs two).
    #[error("the graph has {nodes} nodes, this needs at least {required}")]
    TooFewNodes {
        /// Number of nodes of the graph.
        nodes: usize,
        /// Minimum required.
        required: usize,
    },
    /// The dense symmetric eigensolver did not converge.
    #[error("symmetric eigendecomposition of a {size} x {size} matrix did not converge")]
    EigenNoConvergence {
        /// Matrix dimension.
        size: usize,
    },
    /// The singular value decomposition did not converge.
    #[error("singular value decomposition of a {rows} x {cols} matrix did not converge")]
    SvdNoConvergence {
        /// Rows of the matrix.
        rows: usize,
        /// Columns of the matrix.
        cols: usize,
    },
}

/// Non-fatal findings: the formation can be flown, but probably not as the user expects.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum GraphWarning {
    /// Two links join the same pair of nodes (in the same or in reverse direction).
    ///
    /// In `u = −(D ⊗ I_p) ψ` both links act, so the pair's gain is doubled (the paper's Case 1
    /// matrix has this: its columns 2 and 4, counted from 1 as the paper does, are links 2→3
    /// and 3→2, here `LinkId(1)` and `LinkId(3)`; the Display counts from 0, towfleet-sim's
    /// scenario warning from 1).
    ParallelLinks {
        /// The earlier link.
        first: LinkId,
        /// The later link joining the same pair.
        second: LinkId,
        /// `true` if `second` is `first` reversed, `false` if it repeats it.
        reversed: bool,
    },
    /// A distance-based formation on a graph that is not infinitesimally rigid in the plane:
    /// the distances do not fix the shape, which can shear or fold.
    NotRigid {
        /// Rank of the rigidity matrix at the formation's positions.
        rank: usize,
        /// Rank required for infinitesimal rigidity (`2N − 3`).
        required: usize,
    },
    /// A distance-based formation on a graph with fewer distinct links than the `2N − 3`
    /// rows an infinitesimally rigid framework needs (found by counting, without an SVD).
    TooFewLinks {
        /// Distinct node pairs joined by a link.
        links: usize,
        /// `2N − 3`.
        required: usize,
    },
    /// The rigidity SVD of a distance-based formation was skipped: it is above
    /// [`crate::RIGIDITY_MAX_RANK`] or [`crate::RIGIDITY_MAX_ENTRIES`].
    RigiditySkipped {
        /// Nodes `N`.
        nodes: usize,
        /// Links `ℓ`.
        links: usize,
    },
    /// Rigidity could only be checked for planar formations (`p = 2`).
    RigidityUnchecked {
        /// Dimension `p` of the formation.
        dimension: usize,
    },
    /// A link's two vehicles have the same target position (desired `z_k = 0`): they would
    /// collide, and a distance target `d = 0` makes `ψ` degenerate.
    CoincidentTargets {
        /// The link.
        link: LinkId,
    },
}

impl core::fmt::Display for GraphWarning {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::ParallelLinks {
                first,
                second,
                reversed,
            } => write!(
                f,
                "links {} and {} (0-based link ids) join the same nodes{}: their gain in u = -(D (x) I) psi is doubled",
                first.0,
                second.0,
                if *reversed { " (reversed)" } else { "" }
            ),
            Self::NotRigid { rank, required } => write!(
                f,
                "distance-based formation on a graph that is not infinitesimally rigid \
                 (rigidity rank {rank}, need {required}): the shape is not fixed"
            ),
            Self::TooFewLinks { links, required } => write!(
                f,
                "distance-based formation on a graph that is not infinitesimally rigid \
                 ({links} distinct links, need at least 2N - 3 = {required}): the shape is not fixed"
            ),
            Self::RigiditySkipped { nodes, links } => write!(
                f,
                "rigidity of the distance-based formation not checked: the rigidity matrix \
                 ({links} links x {} coordinates) is above the size the check runs \
                 (rank {}, {} entries); the shape is fixed only if the graph is rigid",
                2 * nodes,
                crate::RIGIDITY_MAX_RANK,
                crate::RIGIDITY_MAX_ENTRIES
            ),
            Self::RigidityUnchecked { dimension } => {
                write!(
                    f,
                    "rigidity is only checked in the plane, not in dimension {dimension}"
                )
            }
            Self::CoincidentTargets { link } => {
                write!(f, "link {} has coincident target positions", link.0)
            }
        }
    }
}
