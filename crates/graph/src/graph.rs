//! The directed multigraph [`Graph`]: incidence algebra `z = (Dᵀ ⊗ I_p) x` (eq. 10) and
//! `u = −(D ⊗ I_p) ψ` (eq. 27) matrix-free, dense `D` and `L = D Dᵀ`, connectivity and the
//! algebraic connectivity λ2.

use nalgebra::{DMatrix, SVector};

use crate::GraphError;
use crate::potential::{Potential, TargetPotential};

/// Index of a node (vehicle) of a [`Graph`], `0..node_count()`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub usize);

/// Index of a link (column of the incidence matrix `D`) of a [`Graph`], `0..link_count()`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LinkId(pub usize);

/// One entry of a node's adjacency list: link, node at its other end, and `d_ik`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Incident {
    link: usize,
    other: usize,
    sign: f64,
}

/// A directed multigraph of `N` nodes and `ℓ` links, the paper's incidence matrix `D` (eq. 5).
///
/// Link `k = (tail, head)` has `d_tail,k = +1` and `d_head,k = −1`, so `z_k = x_tail − x_head`
/// (eq. 4). Duplicate and reversed links are allowed (multigraph); each acts on its own in
/// `u = −(D ⊗ I_p) ψ`, so a link listed twice has twice the gain (see the crate docs on the
/// paper's Case 1 matrix).
///
/// Storage is sparse: the link list plus a CSR-like node → incident-links index, `O(N + ℓ)`
/// memory. All indices are validated at construction, so evaluation never indexes out of range.
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    nodes: usize,
    links: Vec<(usize, usize)>,
    /// `offsets[i]..offsets[i + 1]` is node `i`'s range in `incident`.
    offsets: Vec<usize>,
    incident: Vec<Incident>,
}

impl Graph {
    /// A graph with `nodes` nodes and the given `(tail, head)` links.
    ///
    /// # Errors
    /// [`GraphError::NodeOutOfRange`] if an endpoint is `>= nodes`, [`GraphError::SelfLoop`] if
    /// `tail == head`. Duplicate and reversed links are accepted.
    ///
    /// # Example
    /// ```
    /// use towfleet_graph::{Graph, LinkId, NodeId};
    /// let g = Graph::from_links(3, &[(0, 1), (1, 2), (0, 2)])?;
    /// assert_eq!(g.link(LinkId(1)), (NodeId(1), NodeId(2)));
    /// assert!(g.is_connected());
    /// # Ok::<(), towfleet_graph::GraphError>(())
    /// ```
    pub fn from_links(nodes: usize, links: &[(usize, usize)]) -> Result<Graph, GraphError> {
        for (k, &(t, h)) in links.iter().enumerate() {
            for node in [t, h] {
                if node >= nodes {
                    return Err(GraphError::NodeOutOfRange {
                        link: k,
                        node,
                        nodes,
                    });
                }
            }
            if t == h {
                return Err(GraphError::SelfLoop { link: k, node: t });
            }
        }
        Ok(Self::build(nodes, links.to_vec()))
    }

    /// A graph from the paper's `N × ℓ` incidence matrix, given row by row (row `i` = node `i`).
    ///
    /// # Errors
    /// [`GraphError::RaggedIncidence`] if rows differ in length; [`GraphError::BadIncidenceColumn`]
    /// naming the first column that is not exactly one `+1`, one `−1` and zeros.
    ///
    /// # Example
    /// The paper's Case 1 matrix (columns 2 and 4 are the same link reversed):
    /// ```
    /// use towfleet_graph::Graph;
    /// let g = Graph::from_incidence_rows(&[
    ///     vec![1, 0, 1, 0],
    ///     vec![-1, 1, 0, -1],
    ///     vec![0, -1, -1, 1],
    /// ])?;
    /// assert_eq!(g.links().collect::<Vec<_>>(), vec![(0, 1), (1, 2), (0, 2), (2, 1)]);
    /// # Ok::<(), towfleet_graph::GraphError>(())
    /// ```
    pub fn from_incidence_rows(rows: &[Vec<i32>]) -> Result<Graph, GraphError> {
        let nodes = rows.len();
        let cols = rows.first().map_or(0, Vec::len);
        for (row, r) in rows.iter().enumerate() {
            if r.len() != cols {
                return Err(GraphError::RaggedIncidence {
                    row,
                    expected: cols,
                    found: r.len(),
                });
            }
        }
        let mut links = Vec::with_capacity(cols);
        for column in 0..cols {
            let (mut plus, mut minus, mut invalid) = (0, 0, 0);
            let (mut tail, mut head) = (0, 0);
            for (i, r) in rows.iter().enumerate() {
                match r.get(column).copied().unwrap_or(0) {
                    0 => {}
                    1 => {
                        plus += 1;
                        tail = i;
                    }
                    -1 => {
                        minus += 1;
                        head = i;
                    }
                    _ => invalid += 1,
                }
            }
            if plus != 1 || minus != 1 || invalid != 0 {
                return Err(GraphError::BadIncidenceColumn {
                    column,
                    plus,
                    minus,
                    invalid,
                });
            }
            links.push((tail, head));
        }
        Ok(Self::build(nodes, links))
    }

    /// Builds the CSR index; `links` must already be validated.
    pub(crate) fn build(nodes: usize, links: Vec<(usize, usize)>) -> Graph {
        let mut offsets = vec![0usize; nodes + 1];
        for &(t, h) in &links {
            offsets[t + 1] += 1;
            offsets[h + 1] += 1;
        }
        for i in 0..nodes {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let placeholder = Incident {
            link: 0,
            other: 0,
            sign: 0.0,
        };
        let mut incident = vec![placeholder; 2 * links.len()];
        for (k, &(t, h)) in links.iter().enumerate() {
            incident[fill[t]] = Incident {
                link: k,
                other: h,
                sign: 1.0,
            };
            fill[t] += 1;
            incident[fill[h]] = Incident {
                link: k,
                other: t,
                sign: -1.0,
            };
            fill[h] += 1;
        }
        Graph {
            nodes,
            links,
            offsets,
            incident,
        }
    }

    /// The complete graph on `n` nodes: links `(i, j)` for every `i < j`, `n(n − 1)/2` links.
    pub fn complete(n: usize) -> Graph {
        let mut links = Vec::with_capacity(n * n.saturating_sub(1) / 2);
        for i in 0..n {
            for j in i + 1..n {
                links.push((i, j));
            }
        }
        Self::build(n, links)
    }

    /// The ring `0 → 1 → … → n−1 → 0` (`n` links for `n ≥ 3`; one link for `n = 2`; none below).
    pub fn ring(n: usize) -> Graph {
        let links = match n {
            0 | 1 => Vec::new(),
            2 => vec![(0, 1)],
            _ => (0..n).map(|i| (i, (i + 1) % n)).collect(),
        };
        Self::build(n, links)
    }

    /// Number of nodes `N`.
    pub fn node_count(&self) -> usize {
        self.nodes
    }

    /// Number of links `ℓ` (columns of `D`).
    pub fn link_count(&self) -> usize {
        self.links.len()
    }

    /// `(tail, head)` of link `k`: `d_tail,k = +1`, `d_head,k = −1`.
    ///
    /// # Panics
    /// If `k.0 >= link_count()`, like slice indexing. Ids produced by this graph (from
    /// [`Graph::neighbors`], [`Graph::link_ids`]) are always valid; use [`Graph::get_link`] for
    /// ids from elsewhere.
    pub fn link(&self, k: LinkId) -> (NodeId, NodeId) {
        let (t, h) = self.links[k.0];
        (NodeId(t), NodeId(h))
    }

    /// `(tail, head)` of link `k`, or `None` if `k` is not a link of this graph.
    pub fn get_link(&self, k: LinkId) -> Option<(NodeId, NodeId)> {
        self.links.get(k.0).map(|&(t, h)| (NodeId(t), NodeId(h)))
    }

    /// All links as `(tail, head)` index pairs, in link order.
    pub fn links(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.links.iter().copied()
    }

    /// All link ids `0..ℓ`.
    pub fn link_ids(&self) -> impl Iterator<Item = LinkId> + use<> {
        (0..self.links.len()).map(LinkId)
    }

    /// Links incident to node `i`, as `(link, node at the other end, d_ik)` with `d_ik = +1` if
    /// `i` is the tail, `−1` if the head. Empty if `i` is not a node of this graph.
    pub fn neighbors(&self, i: NodeId) -> impl Iterator<Item = (LinkId, NodeId, f64)> + '_ {
        let range = match (self.offsets.get(i.0), self.offsets.get(i.0 + 1)) {
            (Some(&a), Some(&b)) => a..b,
            _ => 0..0,
        };
        self.incident
            .get(range)
            .unwrap_or(&[])
            .iter()
            .map(|e| (LinkId(e.link), NodeId(e.other), e.sign))
    }

    /// Number of links incident to node `i` (the Laplacian diagonal `L_ii`), 0 for a bad id.
    pub fn degree(&self, i: NodeId) -> usize {
        match (self.offsets.get(i.0), self.offsets.get(i.0 + 1)) {
            (Some(&a), Some(&b)) => b - a,
            _ => 0,
        }
    }

    /// `z_k = x_tail − x_head` for every link: `z = (Dᵀ ⊗ I_p) x` (eq. 4, 9, 10).
    ///
    /// `O(ℓ)`, no allocation, no Kronecker product.
    ///
    /// # Errors
    /// [`GraphError::LengthMismatch`] unless `x.len() == node_count()` and
    /// `z.len() == link_count()`.
    pub fn relative<const P: usize>(
        &self,
        x: &[SVector<f64, P>],
        z: &mut [SVector<f64, P>],
    ) -> Result<(), GraphError> {
        self.check_len("x (node values)", x.len(), self.nodes)?;
        self.check_len("z (link values)", z.len(), self.links.len())?;
        for (zk, &(t, h)) in z.iter_mut().zip(&self.links) {
            *zk = x[t] - x[h];
        }
        Ok(())
    }

    /// `u_i = −Σ_k d_ik ψ_k`: `u = −(D ⊗ I_p) ψ` (eq. 25-27).
    ///
    /// `O(N + ℓ)`, no allocation: `u` is zeroed, then each link subtracts `ψ_k` from its tail and
    /// adds it to its head.
    ///
    /// # Errors
    /// [`GraphError::LengthMismatch`] unless `psi.len() == link_count()` and
    /// `u.len() == node_count()`.
    pub fn feedback<const P: usize>(
        &self,
        psi: &[SVector<f64, P>],
        u: &mut [SVector<f64, P>],
    ) -> Result<(), GraphError> {
        self.check_len("psi (link values)", psi.len(), self.links.len())?;
        self.check_len("u (node values)", u.len(), self.nodes)?;
        u.fill(SVector::zeros());
        for (p, &(t, h)) in psi.iter().zip(&self.links) {
            u[t] -= p;
            u[h] += p;
        }
        Ok(())
    }

    /// The whole external feedback in one pass: `u = −(D ⊗ I_p) ψ((Dᵀ ⊗ I_p) x)` with
    /// `ψ_k = potential.psi(k, z_k)` (eq. 10, 25-28).
    ///
    /// `O(N + ℓ)`, no allocation, no intermediate `z` or `ψ` buffers.
    ///
    /// # Errors
    /// [`GraphError::LengthMismatch`] on slice lengths, and whatever
    /// [`Potential::check`] reports for this graph's link count.
    pub fn formation_feedback<const P: usize, Q: Potential<P> + ?Sized>(
        &self,
        potential: &Q,
        x: &[SVector<f64, P>],
        u: &mut [SVector<f64, P>],
    ) -> Result<(), GraphError> {
        self.check_len("x (node values)", x.len(), self.nodes)?;
        self.check_len("u (node values)", u.len(), self.nodes)?;
        potential.check(self.links.len())?;
        u.fill(SVector::zeros());
        for (k, &(t, h)) in self.links.iter().enumerate() {
            let p = potential.psi(LinkId(k), &(x[t] - x[h]));
            u[t] -= p;
            u[h] += p;
        }
        Ok(())
    }

    /// [`Graph::formation_feedback`] with `potential` a [`TargetPotential`], and every link's
    /// squared error ([`TargetPotential::link_errors_squared`]) into `errors`, in one pass over
    /// the links: each link's relative position z_k (and, for a displacement target,
    /// z_k − z_kᵈ) is formed once for both. Bit for bit the two separate passes' results
    /// (`tests/properties.rs`). Returns the largest squared error (0 without links).
    ///
    /// # Errors
    /// [`GraphError::LengthMismatch`] on slice lengths (`errors` one per link), and whatever
    /// [`Potential::check`] reports for this graph's link count.
    pub fn formation_feedback_with_errors<const P: usize>(
        &self,
        potential: &TargetPotential<P>,
        x: &[SVector<f64, P>],
        u: &mut [SVector<f64, P>],
        errors: &mut [f64],
    ) -> Result<f64, GraphError> {
        self.check_len("x (node values)", x.len(), self.nodes)?;
        self.check_len("u (node values)", u.len(), self.nodes)?;
        self.check_len("errors (link values)", errors.len(), self.links.len())?;
        potential.check(self.links.len())?;
        u.fill(SVector::zeros());
        let mut worst = 0.0f64;
        match potential {
            TargetPotential::Displacement(p) => {
                let links = self.links.iter().zip(&p.desired).zip(errors.iter_mut());
                for ((&(t, h), d), e) in links {
                    // ψ_k = g (z_k − z_kᵈ) as `DisplacementPotential::psi`, |z_k − z_kᵈ|² as
                    // `link_errors_squared`: the same difference for both.
                    let w = x[t] - x[h] - d;
                    *e = w.norm_squared();
                    let psi = w * p.gain;
                    u[t] -= psi;
                    u[h] += psi;
                    // `>`, not `f64::max`, as `link_errors_squared`.
                    if *e > worst {
                        worst = *e;
                    }
                }
            }
            TargetPotential::Distance(p) => {
                let links = self.links.iter().zip(&p.desired).zip(errors.iter_mut());
                for (k, ((&(t, h), d), e)) in links.enumerate() {
                    let z = x[t] - x[h];
                    let r = z.norm() - d;
                    *e = r * r;
                    let psi = Potential::<P>::psi(p, LinkId(k), &z);
                    u[t] -= psi;
                    u[h] += psi;
                    if *e > worst {
                        worst = *e;
                    }
                }
            }
        }
        Ok(worst)
    }

    /// [`Graph::formation_feedback`] for the nodes `first..first + u.len()` only, into `u`:
    /// each node gathers `−d_ik ψ_k(z_k)` over its incident links in link order, so the result
    /// is bit-identical to the whole-graph pass (which scatters in link order) however the
    /// nodes are split. Disjoint ranges can run on different threads; a link's ψ is then
    /// evaluated once from each end, `O(Σ deg)` for the range.
    ///
    /// # Errors
    /// [`GraphError::LengthMismatch`] if `x` is not one value per node or the range runs past
    /// the last node, and whatever [`Potential::check`] reports.
    pub fn formation_feedback_nodes<const P: usize, Q: Potential<P> + ?Sized>(
        &self,
        potential: &Q,
        x: &[SVector<f64, P>],
        first: usize,
        u: &mut [SVector<f64, P>],
    ) -> Result<(), GraphError> {
        self.check_len("x (node values)", x.len(), self.nodes)?;
        if first.saturating_add(u.len()) > self.nodes {
            return Err(GraphError::LengthMismatch {
                what: "u (node range)",
                expected: self.nodes.saturating_sub(first),
                found: u.len(),
            });
        }
        potential.check(self.links.len())?;
        for (i, ui) in (first..).zip(u.iter_mut()) {
            let mut acc = SVector::zeros();
            let xi = x[i];
            for e in &self.incident[self.offsets[i]..self.offsets[i + 1]] {
                // z_k = x_tail − x_head, with i at the tail (d_ik = +1) or the head.
                let xo = x[e.other];
                if e.sign > 0.0 {
                    acc -= potential.psi(LinkId(e.link), &(xi - xo));
                } else {
                    acc += potential.psi(LinkId(e.link), &(xo - xi));
                }
            }
            *ui = acc;
        }
        Ok(())
    }

    /// Total formation potential `Σ_k P_k(z_k)` at node values `x`, `O(ℓ)`, no allocation.
    ///
    /// # Errors
    /// As [`Graph::formation_feedback`].
    pub fn potential_energy<const P: usize, Q: Potential<P> + ?Sized>(
        &self,
        potential: &Q,
        x: &[SVector<f64, P>],
    ) -> Result<f64, GraphError> {
        self.check_len("x (node values)", x.len(), self.nodes)?;
        potential.check(self.links.len())?;
        Ok(self
            .links
            .iter()
            .enumerate()
            .map(|(k, &(t, h))| potential.value(LinkId(k), &(x[t] - x[h])))
            .sum())
    }

    fn check_len(
        &self,
        what: &'static str,
        found: usize,
        expected: usize,
    ) -> Result<(), GraphError> {
        if found == expected {
            Ok(())
        } else {
            Err(GraphError::LengthMismatch {
                what,
                expected,
                found,
            })
        }
    }

    /// The dense `N × ℓ` incidence matrix `D` (eq. 5). For inspection and tests: `O(N ℓ)` memory.
    pub fn incidence_dense(&self) -> DMatrix<f64> {
        let mut d = DMatrix::zeros(self.nodes, self.links.len());
        for (k, &(t, h)) in self.links.iter().enumerate() {
            d[(t, k)] = 1.0;
            d[(h, k)] = -1.0;
        }
        d
    }

    /// The dense `N × N` Laplacian `L = D Dᵀ`: `L_ii` = number of links at `i`, `L_ij` = minus
    /// the number of links joining `i` and `j` (either direction). `O(N² + ℓ)`.
    pub fn laplacian_dense(&self) -> DMatrix<f64> {
        let mut l = DMatrix::zeros(self.nodes, self.nodes);
        for &(t, h) in &self.links {
            l[(t, t)] += 1.0;
            l[(h, h)] += 1.0;
            l[(t, h)] -= 1.0;
            l[(h, t)] -= 1.0;
        }
        l
    }

    /// For each node, the index of its connected component (`0..components()`, numbered in
    /// order of each component's smallest node). `O(N + ℓ)`, by breadth-first search.
    pub fn component_labels(&self) -> Vec<usize> {
        const UNSEEN: usize = usize::MAX;
        let mut label = vec![UNSEEN; self.nodes];
        let mut queue = Vec::with_capacity(self.nodes);
        let mut next = 0;
        for start in 0..self.nodes {
            if label[start] != UNSEEN {
                continue;
            }
            label[start] = next;
            queue.clear();
            queue.push(start);
            let mut head = 0;
            while let Some(&i) = queue.get(head) {
                head += 1;
                for e in &self.incident[self.offsets[i]..self.offsets[i + 1]] {
                    if label[e.other] == UNSEEN {
                        label[e.other] = next;
                        queue.push(e.other);
                    }
                }
            }
            next += 1;
        }
        label
    }

    /// Number of connected components (isolated nodes count; 0 for the empty graph).
    /// Equals the number of zero eigenvalues of `L`. `O(N + ℓ)`.
    pub fn components(&self) -> usize {
        self.component_labels().iter().max().map_or(0, |&m| m + 1)
    }

    /// `true` if the graph has at least one node and a single connected component.
    pub fn is_connected(&self) -> bool {
        self.components() == 1
    }

    /// The algebraic connectivity λ2: the second smallest eigenvalue of `L = D Dᵀ`.
    ///
    /// λ2 > 0 exactly when the graph is connected; it bounds the convergence rate of the
    /// consensus / displacement formation dynamics `ẋ = −(L ⊗ I_p) x + …`.
    ///
    /// Method: the dense Laplacian is assembled into a `faer::Mat` and all eigenvalues are
    /// computed by faer's self-adjoint eigensolver (tridiagonalisation + divide and conquer),
    /// eigenvalues only. Cost `O(N³)` time and `O(N²)` memory: measured 0.45 s and 8 MB for
    /// `N = 1000` (about 8× the time per doubling of `N`, so a few seconds for 2000 and too
    /// slow beyond ~5000). Meant for pre-flight checks, not for the simulation loop; for very
    /// large graphs use [`Graph::is_connected`] (`O(N + ℓ)`).
    ///
    /// # Errors
    /// [`GraphError::TooFewNodes`] for `N < 2`; [`GraphError::EigenNoConvergence`] if faer's
    /// solver fails.
    pub fn algebraic_connectivity(&self) -> Result<f64, GraphError> {
        let eig = self.laplacian_eigenvalues()?;
        match eig.get(1) {
            Some(&l2) => Ok(l2),
            None => Err(GraphError::TooFewNodes {
                nodes: self.nodes,
                required: 2,
            }),
        }
    }

    /// All eigenvalues of `L = D Dᵀ`, nondecreasing, by faer's dense self-adjoint eigensolver
    /// (`O(N³)`, see [`Graph::algebraic_connectivity`]).
    ///
    /// # Errors
    /// [`GraphError::TooFewNodes`] for `N = 0`; [`GraphError::EigenNoConvergence`].
    pub fn laplacian_eigenvalues(&self) -> Result<Vec<f64>, GraphError> {
        let n = self.nodes;
        if n == 0 {
            return Err(GraphError::TooFewNodes {
                nodes: 0,
                required: 1,
            });
        }
        let mut l = faer::Mat::<f64>::zeros(n, n);
        for &(t, h) in &self.links {
            l[(t, t)] += 1.0;
            l[(h, h)] += 1.0;
            l[(t, h)] -= 1.0;
            l[(h, t)] -= 1.0;
        }
        l.self_adjoint_eigenvalues(faer::Side::Lower)
            .map_err(|_| GraphError::EigenNoConvergence { size: n })
    }

    /// Pairs of links joining the same two nodes, as `(earlier, later, reversed)`.
    ///
    /// Each such pair doubles that pair's gain in `u = −(D ⊗ I_p) ψ`. `O(ℓ log ℓ)`.
    pub fn parallel_links(&self) -> Vec<(LinkId, LinkId, bool)> {
        let mut keyed: Vec<((usize, usize), usize)> = self
            .links
            .iter()
            .enumerate()
            .map(|(k, &(t, h))| ((t.min(h), t.max(h)), k))
            .collect();
        keyed.sort_unstable();
        let mut out = Vec::new();
        let mut start = 0;
        while start < keyed.len() {
            let mut end = start + 1;
            while end < keyed.len() && keyed[end].0 == keyed[start].0 {
                end += 1;
            }
            let first = keyed[start].1;
            for &(_, later) in &keyed[start + 1..end] {
                let reversed = self.links[later] != self.links[first];
                out.push((LinkId(first), LinkId(later), reversed));
            }
            start = end;
        }
        out
    }
}
