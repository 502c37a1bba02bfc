//! Property tests on random multigraphs: incidence and Laplacian identities, the matrix-free
//! products against dense ones, and feasibility of generated / perturbed displacement sets.
//!
//! Case counts: `PROPTEST_CASES` if set (so `cargo xtask proptest` can raise it), else 256.

use nalgebra::{DMatrix, SVector, Vector2, Vector3};
use proptest::prelude::*;
use towfleet_graph::{
    DisplacementPotential, DistancePotential, Formation, Graph, GraphError, LinkId, NodeId,
    TargetPotential, check_feasible,
};

/// Eigenvalues of `L` below this count as zero. Safe: every nonzero Laplacian eigenvalue of a
/// component with `n ≤ 30` nodes and diameter `D ≤ 29` is at least `4 / (n D) > 4e-3` (Mohar
/// 1991), while faer's eigenvalue error here is about `1e-14 · ‖L‖`.
const ZERO_EIGENVALUE: f64 = 1e-8;

/// Absolute feasibility tolerance for displacements from `|X^f| ≤ 100`: rounding along a tree
/// path of at most 30 links leaves at most about `30 · 2.2e-16 · 200 ≈ 1.3e-12`.
const FEAS_TOL: f64 = 1e-9;

fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(256);
    ProptestConfig::with_cases(cases)
}

/// Random multigraph: 1..=30 nodes, up to 2N random links, some repeated or reversed.
fn multigraph() -> impl Strategy<Value = Graph> {
    (1usize..=30)
        .prop_flat_map(|n| {
            (
                Just(n),
                prop::collection::vec((0..n, 0..n, 0u8..4), 0..=2 * n),
            )
        })
        .prop_map(|(n, raw)| {
            let mut links = Vec::new();
            for (a, b, dup) in raw {
                if a == b {
                    continue;
                }
                links.push((a, b));
                match dup {
                    0 => links.push((a, b)),
                    1 => links.push((b, a)),
                    _ => {}
                }
            }
            Graph::from_links(n, &links).expect("valid by construction")
        })
}

/// Random multigraph with at least 3 nodes and at least one cycle (a triangle is added).
fn cyclic_multigraph() -> impl Strategy<Value = Graph> {
    (multigraph(), any::<prop::sample::Index>(), any::<u64>()).prop_map(|(g, idx, salt)| {
        let n = g.node_count().max(3);
        let a = idx.index(n);
        let b = (a + 1 + (salt as usize) % (n - 1)) % n;
        let c = (0..n).find(|&c| c != a && c != b).expect("n >= 3");
        let mut links: Vec<_> = g.links().collect();
        links.extend([(a, b), (b, c), (c, a)]);
        Graph::from_links(n, &links).expect("valid by construction")
    })
}

fn points<const P: usize>(n: usize, range: f64) -> impl Strategy<Value = Vec<SVector<f64, P>>> {
    prop::collection::vec(prop::array::uniform::<_, P>(-range..range), n)
        .prop_map(|v| v.into_iter().map(SVector::from).collect())
}

fn graph_and_points<const P: usize>(
    graphs: impl Strategy<Value = Graph>,
) -> impl Strategy<Value = (Graph, Vec<SVector<f64, P>>)> {
    graphs.prop_flat_map(|g| {
        let n = g.node_count();
        (Just(g), points::<P>(n, 100.0))
    })
}

/// Dense `u = −(L ⊗ I_p) x`, with the entrywise magnitude `Σ_j |L_ij| |x_j|` for tolerances.
fn dense_minus_lx<const P: usize>(
    l: &DMatrix<f64>,
    x: &[SVector<f64, P>],
) -> Vec<(SVector<f64, P>, f64)> {
    (0..x.len())
        .map(|i| {
            let mut u = SVector::<f64, P>::zeros();
            let mut scale = 0.0;
            for (j, xj) in x.iter().enumerate() {
                u -= xj * l[(i, j)];
                scale += l[(i, j)].abs() * xj.abs().max();
            }
            (u, scale)
        })
        .collect()
}

fn check_matrix_free<const P: usize>(
    g: &Graph,
    x: &[SVector<f64, P>],
) -> Result<(), TestCaseError> {
    let d = g.incidence_dense();
    let mut z = vec![SVector::<f64, P>::zeros(); g.link_count()];
    g.relative(x, &mut z).expect("sizes match");
    // z = (Dᵀ ⊗ I) x against the dense product, column by column of D.
    for (k, zk) in z.iter().enumerate() {
        let mut dense = SVector::<f64, P>::zeros();
        for (i, xi) in x.iter().enumerate() {
            dense += xi * d[(i, k)];
        }
        prop_assert!((zk - dense).norm() <= 1e-13 * (1.0 + dense.norm()), "z_{k}");
    }
    let mut u = vec![SVector::<f64, P>::zeros(); g.node_count()];
    g.feedback(&z, &mut u).expect("sizes match");
    let expected = dense_minus_lx(&g.laplacian_dense(), x);
    for (i, (ui, (ei, scale))) in u.iter().zip(&expected).enumerate() {
        prop_assert!(
            (ui - ei).abs().max() <= 1e-13 * (1.0 + scale),
            "u_{i} = {ui:?}, dense {ei:?}"
        );
    }
    // The fused pass with ψ(z) = z gives the same u bit for bit.
    let zero = DisplacementPotential::new(vec![SVector::<f64, P>::zeros(); g.link_count()], 1.0)
        .expect("valid");
    let mut fused = vec![SVector::<f64, P>::zeros(); g.node_count()];
    g.formation_feedback(&zero, x, &mut fused)
        .expect("sizes match");
    prop_assert_eq!(&fused, &u);
    Ok(())
}

fn is_bridge(g: &Graph, k: usize) -> bool {
    let without: Vec<_> = g
        .links()
        .enumerate()
        .filter(|&(j, _)| j != k)
        .map(|(_, l)| l)
        .collect();
    let h = Graph::from_links(g.node_count(), &without).expect("valid");
    h.components() > g.components()
}

proptest! {
    #![proptest_config(config())]

    /// The node-range feedback, over any split of the nodes into two ranges, is the
    /// whole-graph feedback bit for bit (a random displacement potential, random positions).
    #[test]
    fn node_range_feedback_is_the_whole_pass_bit_for_bit(
        g in multigraph(),
        seed in prop::collection::vec(-5.0f64..5.0, 124),
        split in any::<prop::sample::Index>(),
    ) {
        let n = g.node_count();
        let x: Vec<Vector2<f64>> = (0..n).map(|i| Vector2::new(seed[2 * i], seed[2 * i + 1])).collect();
        let desired: Vec<Vector2<f64>> = (0..g.link_count())
            .map(|k| Vector2::new(seed[60 + k % 30], seed[90 + k % 30]))
            .collect();
        let pot = DisplacementPotential::new(desired, 0.7).expect("valid");
        let mut whole = vec![Vector2::zeros(); n];
        g.formation_feedback(&pot, &x, &mut whole).expect("sizes");
        let cut = split.index(n + 1);
        let mut parts = vec![Vector2::new(f64::NAN, f64::NAN); n];
        let (a, b) = parts.split_at_mut(cut);
        g.formation_feedback_nodes(&pot, &x, 0, a).expect("sizes");
        g.formation_feedback_nodes(&pot, &x, cut, b).expect("sizes");
        let bits = |v: &[Vector2<f64>]| v.iter().flat_map(|p| [p.x.to_bits(), p.y.to_bits()]).collect::<Vec<_>>();
        prop_assert_eq!(bits(&parts), bits(&whole));
        // A range past the last node is an error, not a panic.
        let mut extra = vec![Vector2::zeros(); 2];
        prop_assert!(g.formation_feedback_nodes(&pot, &x, n, &mut extra).is_err());
    }

    /// The fused pass (feedback and link errors together) is the two separate passes bit for
    /// bit, for displacement and distance targets; wrong lengths are errors, not panics.
    #[test]
    fn feedback_with_errors_is_the_separate_passes_bit_for_bit(
        g in multigraph(),
        seed in prop::collection::vec(-5.0f64..5.0, 124),
        distance in any::<bool>(),
    ) {
        let n = g.node_count();
        let l = g.link_count();
        let x: Vec<Vector2<f64>> = (0..n).map(|i| Vector2::new(seed[2 * i], seed[2 * i + 1])).collect();
        let pot = if distance {
            let d = (0..l).map(|k| seed[60 + k % 30].abs()).collect();
            TargetPotential::Distance(DistancePotential::new(d, 0.7).expect("valid"))
        } else {
            let d = (0..l)
                .map(|k| Vector2::new(seed[60 + k % 30], seed[90 + k % 30]))
                .collect();
            TargetPotential::Displacement(DisplacementPotential::new(d, 0.7).expect("valid"))
        };
        let mut u = vec![Vector2::zeros(); n];
        g.formation_feedback(&pot, &x, &mut u).expect("sizes");
        let ends: Vec<(usize, usize)> = g.links().collect();
        let mut errors = vec![0.0; l];
        let worst = pot.link_errors_squared(&ends, &x, 0, &mut errors);
        let mut fused_u = vec![Vector2::new(f64::NAN, f64::NAN); n];
        let mut fused_errors = vec![f64::NAN; l];
        let fused_worst = g
            .formation_feedback_with_errors(&pot, &x, &mut fused_u, &mut fused_errors)
            .expect("sizes");
        let bits = |v: &[Vector2<f64>]| v.iter().flat_map(|p| [p.x.to_bits(), p.y.to_bits()]).collect::<Vec<_>>();
        prop_assert_eq!(bits(&fused_u), bits(&u));
        let ebits = |v: &[f64]| v.iter().map(|e| e.to_bits()).collect::<Vec<_>>();
        prop_assert_eq!(ebits(&fused_errors), ebits(&errors));
        prop_assert_eq!(fused_worst.to_bits(), worst.to_bits());
        let mut short = vec![0.0; l + 1];
        prop_assert!(g.formation_feedback_with_errors(&pot, &x, &mut fused_u, &mut short).is_err());
    }

    #[test]
    fn column_sums_of_d_vanish(g in multigraph()) {
        let d = g.incidence_dense();
        prop_assert_eq!(d.nrows(), g.node_count());
        prop_assert_eq!(d.ncols(), g.link_count());
        for k in 0..d.ncols() {
            prop_assert_eq!(d.column(k).sum(), 0.0);
            prop_assert_eq!(d.column(k).abs().sum(), 2.0);
        }
    }

    #[test]
    fn laplacian_is_symmetric_psd_with_kernel_ones(g in multigraph()) {
        let d = g.incidence_dense();
        let l = g.laplacian_dense();
        prop_assert_eq!(&l, &(&d * d.transpose()));
        prop_assert_eq!(&l, &l.transpose());
        let ones = nalgebra::DVector::from_element(g.node_count(), 1.0);
        prop_assert_eq!((&l * ones).abs().max(), 0.0);
        let eig = g.laplacian_eigenvalues().expect("converges");
        let norm = l.abs().row_sum().max();
        prop_assert!(eig[0] >= -1e-12 * (1.0 + norm), "smallest eigenvalue {}", eig[0]);
        prop_assert!(eig.windows(2).all(|w| w[0] <= w[1]));
    }

    #[test]
    fn zero_eigenvalues_count_components(g in multigraph()) {
        let eig = g.laplacian_eigenvalues().expect("converges");
        let zeros = eig.iter().filter(|&&e| e.abs() < ZERO_EIGENVALUE).count();
        prop_assert_eq!(zeros, g.components());
        prop_assert_eq!(g.is_connected(), g.components() == 1);
        if g.node_count() >= 2 {
            let l2 = g.algebraic_connectivity().expect("N >= 2");
            prop_assert_eq!(l2 > ZERO_EIGENVALUE, g.is_connected());
        }
    }

    #[test]
    fn neighbors_are_the_columns_of_d(g in multigraph()) {
        let d = g.incidence_dense();
        for i in 0..g.node_count() {
            let mut row = vec![0.0; g.link_count()];
            for (LinkId(k), NodeId(j), sign) in g.neighbors(NodeId(i)) {
                row[k] += sign;
                let (t, h) = g.link(LinkId(k));
                prop_assert!((t.0, h.0) == (i, j) || (t.0, h.0) == (j, i));
            }
            prop_assert_eq!(g.degree(NodeId(i)), g.neighbors(NodeId(i)).count());
            for (k, r) in row.iter().enumerate() {
                prop_assert_eq!(*r, d[(i, k)]);
            }
        }
    }

    #[test]
    fn matrix_free_matches_dense_p2((g, x) in graph_and_points::<2>(multigraph())) {
        check_matrix_free::<2>(&g, &x)?;
    }

    #[test]
    fn matrix_free_matches_dense_p3((g, x) in graph_and_points::<3>(multigraph())) {
        check_matrix_free::<3>(&g, &x)?;
    }

    #[test]
    fn displacements_from_any_formation_are_feasible(
        (g, xf) in graph_and_points::<2>(multigraph())
    ) {
        let zd = Formation::new(xf).desired_displacements(&g).expect("sizes match");
        prop_assert_eq!(check_feasible(&g, &zd, FEAS_TOL), Ok(()));
    }

    #[test]
    fn displacements_from_any_formation_are_feasible_p3(
        (g, xf) in graph_and_points::<3>(multigraph())
    ) {
        let zd = Formation::new(xf).desired_displacements(&g).expect("sizes match");
        prop_assert_eq!(check_feasible(&g, &zd, FEAS_TOL), Ok(()));
    }

    #[test]
    fn perturbed_cycle_link_is_reported_with_its_mismatch(
        (g, xf) in graph_and_points::<2>(cyclic_multigraph()),
        pick in any::<prop::sample::Index>(),
        angle in 0.0..core::f64::consts::TAU,
        size in 1e-3..10.0f64,
    ) {
        let l = g.link_count();
        let start = pick.index(l);
        let k = (0..l)
            .map(|j| (start + j) % l)
            .find(|&k| !is_bridge(&g, k))
            .expect("the added triangle has no bridges");
        let delta = Vector2::new(angle.cos(), angle.sin()) * size;
        let mut zd = Formation::new(xf).desired_displacements(&g).expect("sizes match");
        zd[k] += delta;
        let err = check_feasible(&g, &zd, FEAS_TOL).expect_err("a perturbed cycle is infeasible");
        let GraphError::Infeasible { link, cycle_nodes, cycle_links, mismatch, tol } = err else {
            return Err(TestCaseError::fail(format!("wrong error {err:?}")));
        };
        prop_assert_eq!(tol, FEAS_TOL);
        prop_assert!((mismatch - size).abs() <= FEAS_TOL, "mismatch {mismatch}, perturbation {size}");
        prop_assert_eq!(cycle_links.last(), Some(&link));
        prop_assert!(cycle_links.contains(&LinkId(k)), "cycle {cycle_links:?} misses link {k}");
        // The reported cycle is a closed walk, and the signed sum of z^d around it has norm
        // `mismatch`: it is exactly the perturbation.
        prop_assert_eq!(cycle_nodes.len(), cycle_links.len());
        let m = cycle_nodes.len();
        let mut sum = Vector2::zeros();
        for (s, lk) in cycle_links.iter().enumerate() {
            let (a, b) = (cycle_nodes[s], cycle_nodes[(s + 1) % m]);
            let (t, h) = g.link(*lk);
            if (t, h) == (a, b) {
                sum += zd[lk.0];
            } else {
                prop_assert_eq!((t, h), (b, a), "link {:?} does not join {:?}", lk, (a, b));
                sum -= zd[lk.0];
            }
        }
        prop_assert!((sum.norm() - mismatch).abs() <= FEAS_TOL);
    }

    #[test]
    fn arbitrary_displacements_are_feasible_only_on_forests(
        (g, zd) in multigraph().prop_flat_map(|g| {
            let l = g.link_count();
            (Just(g), points::<3>(l, 100.0))
        })
    ) {
        // Random continuous displacements: every cycle's sum is nonzero with probability 1,
        // so they are feasible exactly when the graph has no cycle (l = N − components).
        let forest = g.link_count() + g.components() == g.node_count();
        let result = check_feasible(&g, &zd, FEAS_TOL);
        if forest {
            prop_assert_eq!(result, Ok(()));
        } else {
            prop_assert!(matches!(result, Err(GraphError::Infeasible { .. })), "{:?}", result);
        }
    }
}

#[test]
fn length_mismatch_is_an_error_not_a_panic() {
    let g = Graph::ring(4);
    let x = vec![Vector3::<f64>::zeros(); 3];
    let mut z = vec![Vector3::<f64>::zeros(); 4];
    assert_eq!(
        g.relative(&x, &mut z),
        Err(GraphError::LengthMismatch {
            what: "x (node values)",
            expected: 4,
            found: 3
        })
    );
    let mut u = vec![Vector3::<f64>::zeros(); 4];
    assert!(matches!(
        g.feedback(&z[..3], &mut u),
        Err(GraphError::LengthMismatch {
            expected: 4,
            found: 3,
            ..
        })
    ));
    let pot = DisplacementPotential::new(vec![Vector3::zeros(); 3], 1.0).expect("valid");
    assert!(matches!(
        g.formation_feedback(&pot, &u.clone(), &mut u),
        Err(GraphError::LengthMismatch {
            what: "desired displacements",
            expected: 4,
            found: 3
        })
    ));
}
