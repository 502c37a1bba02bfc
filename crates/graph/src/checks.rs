//! Pre-flight checks: feasibility of desired displacements (eq. 11) by a spanning forest, and
//! the gathering validators [`validate_formation`] / [`validate_displacements`] that sort what
//! they find into errors and warnings.

use nalgebra::{SVector, Vector2};

use crate::{
    Formation, Graph, GraphError, GraphWarning, LinkId, NodeId, distinct_pairs,
    required_rank_per_part, rigidity_2d, rigidity_svd_affordable,
};

/// Default absolute tolerance on a cycle's displacement mismatch in the validators
/// (default `1e-9`, unit of `z`, m). Rounding alone leaves about `cycle length · ε · |z|`.
pub const DEFAULT_FEASIBILITY_TOL: f64 = 1e-9;

/// Checks that desired displacements `z^d` are feasible (eq. 11): `z^d ∈ R(Dᵀ ⊗ I_p)`, i.e.
/// their signed sum around every cycle of `g` vanishes.
///
/// Method: a breadth-first spanning forest assigns node values (`x = 0` at each root, then
/// `x_head = x_tail − z^d_k` along tree links); every non-tree link `k` then has mismatch
/// `|z^d_k − (x_tail − x_head)|`, which is the norm of the signed sum of `z^d` around its
/// fundamental cycle. The worst link is reported if it exceeds `tol`. `O(N + ℓ)`, plus the
/// length of the reported cycle. Trees and forests are always feasible.
///
/// `tol` is absolute, in the unit of `z` (m); see [`DEFAULT_FEASIBILITY_TOL`].
///
/// # Errors
/// [`GraphError::Infeasible`] naming the worst link, its cycle (nodes and links) and its
/// mismatch; [`GraphError::LengthMismatch`], [`GraphError::NonFinite`],
/// [`GraphError::InvalidParameter`] (bad `tol`) on bad input.
///
/// # Example
/// ```
/// use nalgebra::Vector2;
/// use towfleet_graph::{check_feasible, Graph, GraphError};
/// let g = Graph::ring(3);
/// let ok = [Vector2::new(1.0, 0.0), Vector2::new(-1.0, 1.0), Vector2::new(0.0, -1.0)];
/// check_feasible(&g, &ok, 1e-9)?;
/// let bad = [Vector2::new(1.0, 0.0), Vector2::new(-1.0, 1.0), Vector2::new(0.0, -0.5)];
/// assert!(matches!(check_feasible(&g, &bad, 1e-9), Err(GraphError::Infeasible { .. })));
/// # Ok::<(), GraphError>(())
/// ```
pub fn check_feasible<const P: usize>(
    g: &Graph,
    desired: &[SVector<f64, P>],
    tol: f64,
) -> Result<(), GraphError> {
    if !(tol.is_finite() && tol >= 0.0) {
        return Err(GraphError::InvalidParameter {
            name: "tol",
            value: tol,
            requirement: "finite and >= 0",
        });
    }
    let l = g.link_count();
    if desired.len() != l {
        return Err(GraphError::LengthMismatch {
            what: "desired displacements",
            expected: l,
            found: desired.len(),
        });
    }
    if let Some(index) = desired
        .iter()
        .position(|d| !d.iter().all(|v| v.is_finite()))
    {
        return Err(GraphError::NonFinite {
            what: "desired displacements",
            index,
        });
    }
    let forest = Forest::new(g, desired);
    let mut worst: Option<(usize, f64)> = None;
    for (k, (t, h)) in g.links().enumerate() {
        if forest.is_tree_link[k] {
            continue;
        }
        let mismatch = (desired[k] - (forest.x[t] - forest.x[h])).norm();
        if worst.is_none_or(|(_, w)| mismatch > w) {
            worst = Some((k, mismatch));
        }
    }
    match worst {
        Some((k, mismatch)) if mismatch > tol => {
            let (cycle_nodes, cycle_links) = forest.fundamental_cycle(g, k);
            Err(GraphError::Infeasible {
                link: LinkId(k),
                cycle_nodes,
                cycle_links,
                mismatch,
                tol,
            })
        }
        _ => Ok(()),
    }
}

/// A breadth-first spanning forest with node values integrated along its links.
struct Forest<const P: usize> {
    x: Vec<SVector<f64, P>>,
    /// The tree link from a node to its parent (`None` at roots).
    parent_link: Vec<Option<usize>>,
    parent: Vec<usize>,
    depth: Vec<usize>,
    is_tree_link: Vec<bool>,
}

impl<const P: usize> Forest<P> {
    fn new(g: &Graph, desired: &[SVector<f64, P>]) -> Self {
        let n = g.node_count();
        let mut f = Forest {
            x: vec![SVector::zeros(); n],
            parent_link: vec![None; n],
            parent: (0..n).collect(),
            depth: vec![0; n],
            is_tree_link: vec![false; g.link_count()],
        };
        let mut seen = vec![false; n];
        let mut queue = Vec::with_capacity(n);
        for root in 0..n {
            if seen[root] {
                continue;
            }
            seen[root] = true;
            queue.clear();
            queue.push(root);
            let mut head = 0;
            while let Some(&i) = queue.get(head) {
                head += 1;
                for (LinkId(k), NodeId(j), sign) in g.neighbors(NodeId(i)) {
                    if seen[j] {
                        continue;
                    }
                    seen[j] = true;
                    // z_k = x_tail − x_head; sign = +1 if i is the tail.
                    f.x[j] = f.x[i] - desired[k] * sign;
                    f.parent_link[j] = Some(k);
                    f.parent[j] = i;
                    f.depth[j] = f.depth[i] + 1;
                    f.is_tree_link[k] = true;
                    queue.push(j);
                }
            }
        }
        f
    }

    /// The cycle closed by non-tree link `k = (t, h)`: nodes from `t` up to the common
    /// ancestor and down to `h`; links along that path, then `k`.
    fn fundamental_cycle(&self, g: &Graph, k: usize) -> (Vec<NodeId>, Vec<LinkId>) {
        let (NodeId(t), NodeId(h)) = g.link(LinkId(k));
        let (mut a, mut b) = (t, h);
        let (mut up_a, mut up_b) = (vec![a], vec![b]);
        let (mut links_a, mut links_b) = (Vec::new(), Vec::new());
        while a != b {
            let step_a = self.depth[a] >= self.depth[b];
            let node = if step_a { &mut a } else { &mut b };
            let Some(pl) = self.parent_link[*node] else {
                break; // different trees: cannot happen for a link, stop defensively
            };
            *node = self.parent[*node];
            if step_a {
                links_a.push(LinkId(pl));
                up_a.push(a);
            } else {
                links_b.push(LinkId(pl));
                up_b.push(b);
            }
        }
        up_b.pop(); // the common ancestor is already the end of up_a
        let nodes = up_a
            .into_iter()
            .chain(up_b.into_iter().rev())
            .map(NodeId)
            .collect();
        let links = links_a
            .into_iter()
            .chain(links_b.into_iter().rev())
            .chain(core::iter::once(LinkId(k)))
            .collect();
        (nodes, links)
    }
}

/// Which target set a formation is meant for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TargetKind {
    /// Displacement-based, `z_k → z_k^d` (needs a connected graph and a heading reference).
    Displacement,
    /// Distance-based, `|z_k| → d_k` (needs, in addition, an infinitesimally rigid graph).
    Distance,
}

impl TargetKind {
    /// Both kinds, in documentation order.
    pub const ALL: [TargetKind; 2] = [TargetKind::Displacement, TargetKind::Distance];

    /// The configuration names, in the order of [`TargetKind::ALL`].
    pub const NAMES: &'static [&'static str] = &["displacement", "distance"];

    /// The configuration name: `"displacement"` or `"distance"`.
    pub fn name(self) -> &'static str {
        match self {
            TargetKind::Displacement => Self::NAMES[0],
            TargetKind::Distance => Self::NAMES[1],
        }
    }

    /// Parses a configuration name (see [`TargetKind::name`]).
    pub fn from_name(name: &str) -> Option<TargetKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// What a validator found: errors make the formation unusable, warnings deserve reading.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FormationReport {
    /// Fatal findings.
    pub errors: Vec<GraphError>,
    /// Non-fatal findings.
    pub warnings: Vec<GraphWarning>,
}

impl FormationReport {
    /// `true` if there are no errors (warnings allowed).
    pub fn is_ok(&self) -> bool {
        self.errors.is_empty()
    }

    /// The warnings if there are no errors, otherwise the first error.
    ///
    /// # Errors
    /// The first entry of [`FormationReport::errors`].
    pub fn into_result(self) -> Result<Vec<GraphWarning>, GraphError> {
        match self.errors.into_iter().next() {
            Some(e) => Err(e),
            None => Ok(self.warnings),
        }
    }

    fn graph_findings(&mut self, g: &Graph) {
        let components = g.components();
        if components != 1 {
            self.errors.push(GraphError::Disconnected { components });
        }
        for (first, second, reversed) in g.parallel_links() {
            self.warnings.push(GraphWarning::ParallelLinks {
                first,
                second,
                reversed,
            });
        }
    }
}

/// Checks a formation `X^f` on graph `g` for the given target set, gathering every finding.
///
/// Errors: wrong number of positions, non-finite position, disconnected graph.
/// Warnings: parallel (duplicate or reversed) links, which double a gain; links whose two
/// target positions coincide; for [`TargetKind::Distance`], a graph not infinitesimally rigid
/// at `X^f` in the plane (or [`GraphWarning::RigidityUnchecked`] for `p ≠ 2`).
/// Displacements taken from a formation are feasible by construction; for desired
/// displacements given directly use [`validate_displacements`].
///
/// Cost `O(N + ℓ log ℓ)`, plus, for distance-based formations, the rigidity SVD `O(ℓ N²)` up
/// to [`crate::RIGIDITY_MAX_RANK`] and [`crate::RIGIDITY_MAX_ENTRIES`]. Above them the SVD is not run: fewer than `2N − 3` distinct links
/// give [`GraphWarning::TooFewLinks`] (never rigid, by counting), more give
/// [`GraphWarning::RigiditySkipped`].
pub fn validate_formation<const P: usize>(
    g: &Graph,
    formation: &Formation<P>,
    kind: TargetKind,
) -> FormationReport {
    let mut report = FormationReport::default();
    let n = g.node_count();
    if formation.len() != n {
        report.errors.push(GraphError::LengthMismatch {
            what: "formation positions",
            expected: n,
            found: formation.len(),
        });
        return report;
    }
    if let Some(index) = formation
        .positions
        .iter()
        .position(|p| !p.iter().all(|v| v.is_finite()))
    {
        report.errors.push(GraphError::NonFinite {
            what: "formation positions",
            index,
        });
        return report;
    }
    report.graph_findings(g);
    for (k, (t, h)) in g.links().enumerate() {
        if formation.positions[t] == formation.positions[h] {
            report
                .warnings
                .push(GraphWarning::CoincidentTargets { link: LinkId(k) });
        }
    }
    if kind == TargetKind::Distance {
        if P == 2 {
            let planar: Vec<Vector2<f64>> = formation
                .positions
                .iter()
                .map(|p| Vector2::new(p[0], p.get(1).copied().unwrap_or(0.0)))
                .collect();
            // Each connected part is a team of its own: each must be rigid, not the whole.
            let required = required_rank_per_part(g);
            if rigidity_svd_affordable(g) {
                match rigidity_2d(g, &planar) {
                    Ok(r) if r.rank != required => report.warnings.push(GraphWarning::NotRigid {
                        rank: r.rank,
                        required,
                    }),
                    Ok(_) => {}
                    Err(e) => report.errors.push(e),
                }
            } else {
                let pairs = distinct_pairs(g);
                report.warnings.push(if pairs < required {
                    // Fewer rows than the rank rigidity needs: not rigid, no SVD needed.
                    GraphWarning::TooFewLinks {
                        links: pairs,
                        required,
                    }
                } else {
                    GraphWarning::RigiditySkipped {
                        nodes: n,
                        links: g.link_count(),
                    }
                });
            }
        } else {
            report
                .warnings
                .push(GraphWarning::RigidityUnchecked { dimension: P });
        }
    }
    report
}

/// Checks desired displacements given directly (not from an `X^f`), gathering every finding.
///
/// Errors: wrong length, non-finite entry, bad `tol`, disconnected graph, infeasible
/// displacements (eq. 11, see [`check_feasible`]). Warnings: parallel links, desired
/// displacements of norm `<= tol` (coincident targets).
pub fn validate_displacements<const P: usize>(
    g: &Graph,
    desired: &[SVector<f64, P>],
    tol: f64,
) -> FormationReport {
    let mut report = FormationReport::default();
    if let Err(e) = check_feasible(g, desired, tol) {
        let bad_input = !matches!(e, GraphError::Infeasible { .. });
        report.errors.push(e);
        if bad_input {
            return report;
        }
    }
    report.graph_findings(g);
    for (k, d) in desired.iter().enumerate() {
        if d.norm() <= tol {
            report
                .warnings
                .push(GraphWarning::CoincidentTargets { link: LinkId(k) });
        }
    }
    report
}
