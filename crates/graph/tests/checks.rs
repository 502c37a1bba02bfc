//! Hand-checked tests of the pre-flight checks: construction errors, feasibility errors,
//! connectivity, rigidity, the validators, and the shape / graph generators.

use nalgebra::Vector2;
use towfleet_graph::{
    Formation, Graph, GraphError, GraphWarning, LinkId, NodeId, TargetKind, check_feasible,
    is_infinitesimally_rigid_2d, required_rank_per_part, rigidity_2d, rigidity_rank_2d,
    validate_displacements, validate_formation,
};

fn v(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

// ---- construction -------------------------------------------------------------------------

#[test]
fn link_to_missing_node_is_named() {
    assert_eq!(
        Graph::from_links(3, &[(0, 1), (1, 3)]),
        Err(GraphError::NodeOutOfRange {
            link: 1,
            node: 3,
            nodes: 3
        })
    );
}

#[test]
fn self_loop_is_named() {
    assert_eq!(
        Graph::from_links(3, &[(0, 1), (2, 2)]),
        Err(GraphError::SelfLoop { link: 1, node: 2 })
    );
}

fn bad_column(rows: &[Vec<i32>], column: usize, plus: usize, minus: usize, invalid: usize) {
    assert_eq!(
        Graph::from_incidence_rows(rows),
        Err(GraphError::BadIncidenceColumn {
            column,
            plus,
            minus,
            invalid
        })
    );
}

#[test]
fn bad_incidence_columns_are_named() {
    // Column 1 has two +1.
    bad_column(&[vec![1, 1], vec![-1, 1], vec![0, -1]], 1, 2, 1, 0);
    // Column 0 has no -1.
    bad_column(&[vec![1, 1], vec![0, -1]], 0, 1, 0, 0);
    // Column 2 is all zero.
    bad_column(&[vec![1, 0, 0], vec![-1, 1, 0], vec![0, -1, 0]], 2, 0, 0, 0);
    // Column 0 has a 2.
    bad_column(&[vec![2], vec![-1]], 0, 0, 1, 1);
}

#[test]
fn ragged_incidence_rows_are_named() {
    assert_eq!(
        Graph::from_incidence_rows(&[vec![1, 0], vec![-1], vec![0, 1]]),
        Err(GraphError::RaggedIncidence {
            row: 1,
            expected: 2,
            found: 1
        })
    );
}

#[test]
fn bad_ids_do_not_panic() {
    let g = Graph::ring(3);
    assert_eq!(g.neighbors(NodeId(3)).count(), 0);
    assert_eq!(g.degree(NodeId(99)), 0);
    assert_eq!(g.get_link(LinkId(3)), None);
    assert_eq!(g.get_link(LinkId(2)), Some((NodeId(2), NodeId(0))));
}

// ---- connectivity -------------------------------------------------------------------------

#[test]
fn disconnected_graph_is_reported() {
    // Two triangles and an isolated node.
    let g = Graph::from_links(7, &[(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3)]).expect("ok");
    assert_eq!(g.components(), 3);
    assert!(!g.is_connected());
    assert_eq!(g.component_labels(), vec![0, 0, 0, 1, 1, 1, 2]);
    let l2 = g.algebraic_connectivity().expect("N >= 2");
    assert!(l2.abs() <= 1e-12, "λ2 = {l2}");
    let xf = Formation::circle(7, 5.0);
    let report = validate_formation(&g, &xf, TargetKind::Displacement);
    assert_eq!(
        report.errors,
        vec![GraphError::Disconnected { components: 3 }]
    );
    assert!(report.clone().into_result().is_err());
}

#[test]
fn algebraic_connectivity_of_known_graphs() {
    // Complete graph K_n: λ2 = n. Ring C_n: λ2 = 2 − 2 cos(2π/n). Path P_n: 2 − 2 cos(π/n).
    let k6 = Graph::complete(6).algebraic_connectivity().expect("ok");
    assert!((k6 - 6.0).abs() <= 1e-12, "{k6}");
    let c8 = Graph::ring(8).algebraic_connectivity().expect("ok");
    let want = 2.0 - 2.0 * (core::f64::consts::TAU / 8.0).cos();
    assert!((c8 - want).abs() <= 1e-12, "{c8} vs {want}");
    let path = Graph::from_links(5, &[(0, 1), (1, 2), (2, 3), (3, 4)]).expect("ok");
    let want = 2.0 - 2.0 * (core::f64::consts::PI / 5.0).cos();
    let got = path.algebraic_connectivity().expect("ok");
    assert!((got - want).abs() <= 1e-12, "{got} vs {want}");
    assert_eq!(
        Graph::ring(1).algebraic_connectivity(),
        Err(GraphError::TooFewNodes {
            nodes: 1,
            required: 2
        })
    );
}

#[test]
fn algebraic_connectivity_of_a_thousand_node_ring() {
    // The dense faer path at the size of a large scenario; λ2(C_n) = 2 − 2 cos(2π/n) (double).
    let n = 1000;
    let start = std::time::Instant::now();
    let eig = Graph::ring(n).laplacian_eigenvalues().expect("converges");
    let elapsed = start.elapsed();
    let want = 2.0 - 2.0 * (core::f64::consts::TAU / n as f64).cos();
    assert!(eig[0].abs() <= 1e-12, "{}", eig[0]);
    assert!(
        (eig[1] - want).abs() <= 1e-12 && (eig[2] - want).abs() <= 1e-12,
        "{eig:?}"
    );
    assert!((eig[n - 1] - 4.0).abs() <= 1e-12);
    eprintln!("dense Laplacian spectrum, N = {n}: {elapsed:?}");
}

// ---- feasibility --------------------------------------------------------------------------

#[test]
fn inconsistent_triangle_names_link_cycle_and_mismatch() {
    // Triangle 0→1→2→0: z sums to (0, 0.5) around it.
    let g = Graph::ring(3);
    let zd = [v(1.0, 0.0), v(-1.0, 1.0), v(0.0, -0.5)];
    let err = check_feasible(&g, &zd, 1e-9).expect_err("infeasible");
    let GraphError::Infeasible {
        link,
        cycle_nodes,
        cycle_links,
        mismatch,
        tol,
    } = err
    else {
        panic!("wrong error {err:?}");
    };
    assert!((mismatch - 0.5).abs() <= 1e-15, "{mismatch}");
    assert_eq!(tol, 1e-9);
    // BFS from node 0 uses links 0 (0→1) and 2 (2→0); link 1 (1→2) closes the cycle.
    assert_eq!(link, LinkId(1));
    assert_eq!(cycle_nodes, vec![NodeId(1), NodeId(0), NodeId(2)]);
    assert_eq!(cycle_links, vec![LinkId(0), LinkId(2), LinkId(1)]);
}

#[test]
fn worst_cycle_is_reported() {
    // Two triangles sharing node 0; the second is off by 2, the first by 0.1.
    let g = Graph::from_links(5, &[(0, 1), (1, 2), (2, 0), (0, 3), (3, 4), (4, 0)]).expect("ok");
    let zd = [
        v(1.0, 0.0),
        v(0.0, 1.0),
        v(-1.0, -1.1),
        v(2.0, 0.0),
        v(0.0, 2.0),
        v(0.0, -2.0),
    ];
    let Err(GraphError::Infeasible {
        mismatch,
        cycle_links,
        ..
    }) = check_feasible(&g, &zd, 1e-9)
    else {
        panic!("expected infeasible");
    };
    assert!((mismatch - 2.0).abs() <= 1e-15, "{mismatch}");
    assert!(cycle_links.contains(&LinkId(4)));
    assert!(!cycle_links.contains(&LinkId(1)));
    // Within a loose tolerance both cycles pass.
    assert_eq!(check_feasible(&g, &zd, 2.5), Ok(()));
}

#[test]
fn repeated_link_with_different_targets_is_a_two_cycle() {
    let g = Graph::from_links(2, &[(0, 1), (1, 0)]).expect("ok");
    assert_eq!(
        check_feasible(&g, &[v(1.0, 0.0), v(-1.0, 0.0)], 1e-12),
        Ok(())
    );
    let Err(GraphError::Infeasible {
        mismatch,
        cycle_nodes,
        ..
    }) = check_feasible(&g, &[v(1.0, 0.0), v(1.0, 0.0)], 1e-12)
    else {
        panic!("expected infeasible");
    };
    assert_eq!(mismatch, 2.0);
    assert_eq!(cycle_nodes, vec![NodeId(1), NodeId(0)]);
}

#[test]
fn feasibility_input_errors() {
    let g = Graph::ring(3);
    assert!(matches!(
        check_feasible(&g, &[v(0.0, 0.0); 2], 1e-9),
        Err(GraphError::LengthMismatch {
            expected: 3,
            found: 2,
            ..
        })
    ));
    assert!(matches!(
        check_feasible(&g, &[v(0.0, 0.0), v(f64::NAN, 0.0), v(0.0, 0.0)], 1e-9),
        Err(GraphError::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        check_feasible(&g, &[v(0.0, 0.0); 3], -1.0),
        Err(GraphError::InvalidParameter { name: "tol", .. })
    ));
}

#[test]
fn validate_displacements_gathers_errors_and_warnings() {
    // Disconnected (node 3 isolated), infeasible triangle, and a zero target.
    let g = Graph::from_links(4, &[(0, 1), (1, 2), (2, 0)]).expect("ok");
    let report = validate_displacements(&g, &[v(1.0, 0.0), v(-1.0, 1.0), v(0.0, -0.5)], 1e-9);
    assert_eq!(report.errors.len(), 2, "{report:?}");
    assert!(matches!(report.errors[0], GraphError::Infeasible { .. }));
    assert_eq!(report.errors[1], GraphError::Disconnected { components: 2 });
    let report = validate_displacements(
        &Graph::ring(3),
        &[v(1.0, 0.0), v(-1.0, 0.0), v(0.0, 0.0)],
        1e-9,
    );
    assert!(report.is_ok());
    assert_eq!(
        report.warnings,
        vec![GraphWarning::CoincidentTargets { link: LinkId(2) }]
    );
}

// ---- rigidity -----------------------------------------------------------------------------

fn rigid(n: usize, links: &[(usize, usize)], positions: &[Vector2<f64>]) -> (bool, usize) {
    let g = Graph::from_links(n, links).expect("ok");
    (
        is_infinitesimally_rigid_2d(&g, positions),
        rigidity_rank_2d(&g, positions),
    )
}

#[test]
fn triangle_is_rigid() {
    let p = [v(0.0, 0.0), v(1.0, 0.0), v(0.3, 0.8)];
    assert_eq!(rigid(3, &[(0, 1), (1, 2), (2, 0)], &p), (true, 3));
}

#[test]
fn path_of_three_is_not_rigid() {
    let p = [v(0.0, 0.0), v(1.0, 0.0), v(0.3, 0.8)];
    assert_eq!(rigid(3, &[(0, 1), (1, 2)], &p), (false, 2));
}

#[test]
fn four_cycle_is_not_rigid_until_a_diagonal_is_added() {
    let square = [v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)];
    let cycle = [(0, 1), (1, 2), (2, 3), (3, 0)];
    assert_eq!(rigid(4, &cycle, &square), (false, 4));
    let braced = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)];
    assert_eq!(rigid(4, &braced, &square), (true, 5));
}

#[test]
fn collinear_triangle_is_not_infinitesimally_rigid() {
    // A triangle graph on three collinear points flexes infinitesimally.
    let p = [v(0.0, 0.0), v(1.0, 0.0), v(2.5, 0.0)];
    assert_eq!(rigid(3, &[(0, 1), (1, 2), (2, 0)], &p), (false, 2));
}

#[test]
fn rigidity_small_and_bad_inputs() {
    assert_eq!(rigid(1, &[], &[v(0.0, 0.0)]), (true, 0));
    assert_eq!(rigid(2, &[(0, 1)], &[v(0.0, 0.0), v(1.0, 0.0)]), (true, 1));
    assert_eq!(rigid(2, &[], &[v(0.0, 0.0), v(1.0, 0.0)]), (false, 0));
    assert_eq!(rigid(2, &[(0, 1)], &[v(1.0, 0.0), v(1.0, 0.0)]), (false, 0));
    let g = Graph::ring(3);
    assert!(matches!(
        rigidity_2d(&g, &[v(0.0, 0.0)]),
        Err(GraphError::LengthMismatch {
            expected: 3,
            found: 1,
            ..
        })
    ));
    assert!(!is_infinitesimally_rigid_2d(&g, &[v(0.0, 0.0)]));
}

#[test]
fn distance_formation_on_non_rigid_graph_warns() {
    let xf = Formation::new(vec![v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)]);
    let report = validate_formation(&Graph::ring(4), &xf, TargetKind::Distance);
    assert!(report.is_ok());
    assert_eq!(
        report.warnings,
        vec![GraphWarning::NotRigid {
            rank: 4,
            required: 5
        }]
    );
    // The same graph for displacement targets needs no rigidity.
    let report = validate_formation(&Graph::ring(4), &xf, TargetKind::Displacement);
    assert_eq!(report.warnings, vec![]);
    // Coincident targets and the dimension caveat.
    let xf3 = Formation::from_columns(&[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]);
    let report = validate_formation(&Graph::ring(2), &xf3, TargetKind::Distance);
    assert_eq!(
        report.warnings,
        vec![
            GraphWarning::CoincidentTargets { link: LinkId(0) },
            GraphWarning::RigidityUnchecked { dimension: 3 }
        ]
    );
}

// ---- generators ---------------------------------------------------------------------------

#[test]
fn generated_shapes() {
    assert_eq!(
        Formation::line_abreast(3, 2.0).positions,
        vec![v(0.0, 2.0), v(0.0, 0.0), v(0.0, -2.0)]
    );
    // The paper's Case 1 shape relative to the leader.
    let w = Formation::wedge(3, 3.0 * 2f64.sqrt(), core::f64::consts::FRAC_PI_4);
    let want = [v(0.0, 0.0), v(-3.0, 3.0), v(-3.0, -3.0)];
    for (got, want) in w.positions.iter().zip(&want) {
        assert!((got - want).norm() <= 1e-12, "{got:?}");
    }
    let c = Formation::circle(4, 2.0);
    assert!((c.positions[1] - v(0.0, 2.0)).norm() <= 1e-12);
    assert!(c.centroid().norm() <= 1e-12);
    let g = Formation::grid(2, 3, 1.0);
    assert_eq!(g.len(), 6);
    assert_eq!(g.positions[0], v(0.0, 1.0));
    assert_eq!(g.positions[5], v(-1.0, -1.0));
}

#[test]
fn minimally_rigid_graphs_are_rigid_with_2n_minus_3_links() {
    for xf in [
        Formation::circle(12, 10.0),
        Formation::wedge(9, 2.0, 0.5),
        Formation::grid(4, 5, 3.0),
    ] {
        let g = Graph::minimally_rigid(&xf.positions);
        assert_eq!(g.link_count(), 2 * xf.len() - 3);
        assert!(is_infinitesimally_rigid_2d(&g, &xf.positions), "{xf:?}");
        assert!(
            validate_formation(&g, &xf, TargetKind::Distance)
                .warnings
                .is_empty()
        );
    }
    // A straight line cannot be rigid in the plane, whatever the graph.
    let line = Formation::line_abreast(5, 1.0);
    let g = Graph::minimally_rigid(&line.positions);
    assert!(!is_infinitesimally_rigid_2d(&g, &line.positions));
    assert!(!is_infinitesimally_rigid_2d(
        &Graph::complete(5),
        &line.positions
    ));
}

#[test]
fn complete_and_ring() {
    assert_eq!(Graph::complete(4).link_count(), 6);
    assert_eq!(Graph::ring(5).link_count(), 5);
    assert_eq!(Graph::ring(2).link_count(), 1);
    assert_eq!(Graph::ring(0).link_count(), 0);
    assert_eq!(Graph::complete(0).components(), 0);
}

#[test]
fn nearest_k_matches_brute_force() {
    // Deterministic scattered points (a Weyl sequence), compared with an all-pairs search.
    let n = 200;
    let pts: Vec<Vector2<f64>> = (0..n)
        .map(|i| {
            let i = i as f64;
            v(
                (i * 0.618_033_988_7).fract() * 50.0,
                (i * 0.414_213_562_3).fract() * 30.0,
            )
        })
        .collect();
    for k in [1, 3, 4, 7] {
        let g = Graph::nearest_k(&pts, k);
        let mut want = Vec::new();
        for i in 0..n {
            let mut others: Vec<(f64, usize)> = (0..n)
                .filter(|&j| j != i)
                .map(|j| ((pts[j] - pts[i]).norm_squared(), j))
                .collect();
            others.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            want.extend(others[..k].iter().map(|&(_, j)| (i.min(j), i.max(j))));
        }
        want.sort_unstable();
        want.dedup();
        assert_eq!(g.links().collect::<Vec<_>>(), want, "k = {k}");
    }
    assert_eq!(Graph::nearest_k(&pts[..4], 10).link_count(), 6);
    assert_eq!(Graph::nearest_k::<2>(&[], 3).node_count(), 0);
}

// ---- bounded rigidity check -----------------------------------------------------------------

fn circle(n: usize) -> Formation<2> {
    Formation::new(
        (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                v(10.0 * a.cos(), 10.0 * a.sin())
            })
            .collect(),
    )
}

/// Above the SVD's size, too few distinct links are reported by counting, without the SVD
/// (a ring of 5,000 took minutes with it); the count ignores parallel links.
#[test]
fn a_large_sparse_graph_is_not_rigid_by_counting() {
    let n = 5000;
    let g = Graph::ring(n);
    assert!(!towfleet_graph::rigidity_svd_affordable(&g));
    let report = validate_formation(&g, &circle(n), TargetKind::Distance);
    assert_eq!(
        report.warnings,
        vec![GraphWarning::TooFewLinks {
            links: n,
            required: 2 * n - 3
        }]
    );
    // The same ring with every link doubled: still n distinct pairs.
    let mut links: Vec<(usize, usize)> = (0..n).map(|i| (i, (i + 1) % n)).collect();
    links.extend((0..n).map(|i| ((i + 1) % n, i)));
    let doubled = Graph::from_links(n, &links).expect("valid");
    assert_eq!(towfleet_graph::distinct_pairs(&doubled), n);
}

/// Above the SVD's size with enough links to be rigid: skipped with a warning, not run.
#[test]
fn a_large_rigid_candidate_is_skipped_with_a_warning() {
    let n = towfleet_graph::RIGIDITY_MAX_RANK;
    let xf = circle(n);
    let g = Graph::minimally_rigid(&xf.positions);
    assert_eq!(g.link_count(), 2 * n - 3);
    assert!(!towfleet_graph::rigidity_svd_affordable(&g));
    let report = validate_formation(&g, &xf, TargetKind::Distance);
    assert!(
        report
            .warnings
            .iter()
            .any(|w| matches!(w, GraphWarning::RigiditySkipped { nodes, .. } if *nodes == n)),
        "{:?}",
        report.warnings
    );
    // Within the limits the SVD runs: the same construction on fewer nodes is rigid.
    let small = circle(40);
    let g = Graph::minimally_rigid(&small.positions);
    assert!(towfleet_graph::rigidity_svd_affordable(&g));
    assert!(
        validate_formation(&g, &small, TargetKind::Distance)
            .warnings
            .is_empty()
    );
}

/// A distance formation of several teams (the graph's connected parts) needs each part rigid,
/// not the whole framework, which never is: two triangles pass (regression: "rigidity rank 6,
/// need 9" for two rigid triangles, found black-box), a triangle beside a 4-ring does not, and
/// the need is the sum of the parts' 2N_c − 3.
#[test]
fn each_team_of_a_distance_formation_must_be_rigid_on_its_own() {
    let two_triangles =
        Graph::from_links(6, &[(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3)]).expect("graph");
    // A triangle at the origin, and the rest of the nodes 10 m to the right.
    let triangle_and = |rest: &[(f64, f64)]| {
        let mut p = vec![v(0.0, 0.0), v(2.0, 0.0), v(1.0, 1.5)];
        p.extend(rest.iter().map(|&(x, y)| v(x, y)));
        Formation::new(p)
    };
    let xf = triangle_and(&[(10.0, 0.0), (12.0, 0.0), (11.0, 1.5)]);
    // The graph layer reports the two parts as an error (one formation needs one part); the
    // simulation takes them as two teams. The rigidity finding is the point here.
    let report = validate_formation(&two_triangles, &xf, TargetKind::Distance);
    assert_eq!(
        report.errors,
        vec![GraphError::Disconnected { components: 2 }]
    );
    assert_eq!(report.warnings, vec![], "two rigid teams");
    assert_eq!(required_rank_per_part(&two_triangles), 6);
    let triangle_and_ring =
        Graph::from_links(7, &[(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 6), (6, 3)])
            .expect("graph");
    let xf = triangle_and(&[(10.0, 0.0), (12.0, 0.0), (12.0, 2.0), (10.0, 2.0)]);
    let report = validate_formation(&triangle_and_ring, &xf, TargetKind::Distance);
    assert_eq!(
        report.warnings,
        vec![GraphWarning::NotRigid {
            rank: 7,
            required: 3 + 5
        }]
    );
    // A lone vehicle needs nothing; a connected graph needs 2N − 3.
    assert_eq!(
        required_rank_per_part(&Graph::from_links(3, &[(0, 1)]).expect("graph")),
        1
    );
    assert_eq!(required_rank_per_part(&Graph::ring(5)), 7);
}
