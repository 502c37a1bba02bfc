//! The paper's Case 1 incidence matrix reproduced exactly: its Laplacian, spectrum, the
//! reversed duplicate link (columns 2 and 4) and the doubled gain it causes.

use nalgebra::{DMatrix, Vector2};
use towfleet_graph::{
    DisplacementPotential, Formation, Graph, GraphWarning, LinkId, NodeId, TargetKind,
    check_feasible, validate_formation,
};

fn case1() -> Graph {
    Graph::from_incidence_rows(&[vec![1, 0, 1, 0], vec![-1, 1, 0, -1], vec![0, -1, -1, 1]])
        .expect("the paper's matrix is a valid incidence matrix")
}

#[test]
fn laplacian_is_the_papers() {
    let g = case1();
    let expected =
        DMatrix::from_row_slice(3, 3, &[2.0, -1.0, -1.0, -1.0, 3.0, -2.0, -1.0, -2.0, 3.0]);
    assert_eq!(g.laplacian_dense(), expected);
    let d = g.incidence_dense();
    assert_eq!(&d * d.transpose(), expected);
    assert_eq!(
        d,
        DMatrix::from_row_slice(
            3,
            4,
            &[
                1.0, 0.0, 1.0, 0.0, -1.0, 1.0, 0.0, -1.0, 0.0, -1.0, -1.0, 1.0
            ]
        )
    );
}

#[test]
fn eigenvalues_are_0_3_5() {
    let eig = case1().laplacian_eigenvalues().expect("converges");
    assert_eq!(eig.len(), 3);
    for (got, want) in eig.iter().zip([0.0, 3.0, 5.0]) {
        assert!(
            (got - want).abs() <= 1e-12,
            "eigenvalue {got}, expected {want}"
        );
    }
    let l2 = case1().algebraic_connectivity().expect("N = 3");
    assert!((l2 - 3.0).abs() <= 1e-12);
}

#[test]
fn columns_2_and_4_are_one_link_reversed() {
    let g = case1();
    assert_eq!(g.link(LinkId(1)), (NodeId(1), NodeId(2))); // column 2: node 2 → 3 (1-based)
    assert_eq!(g.link(LinkId(3)), (NodeId(2), NodeId(1))); // column 4: node 3 → 2
    assert_eq!(g.parallel_links(), vec![(LinkId(1), LinkId(3), true)]);
    let xf = Formation::from_columns(&[[3.0, 0.0], [0.0, 3.0], [0.0, -3.0]]);
    let report = validate_formation(&g, &xf, TargetKind::Displacement);
    assert!(report.is_ok(), "{report:?}");
    assert_eq!(
        report.warnings,
        vec![GraphWarning::ParallelLinks {
            first: LinkId(1),
            second: LinkId(3),
            reversed: true
        }]
    );
    let zd = xf.desired_displacements(&g).expect("3 positions");
    assert_eq!(zd[3], -zd[1]);
    assert_eq!(check_feasible(&g, &zd, 1e-12), Ok(()));
}

#[test]
fn reversed_column_doubles_the_auv_link_gain() {
    // With the reversed duplicate, u equals the triangle's feedback with gain 2 on the
    // AUV1-AUV2 link and gain 1 on the links to the towfish.
    let g = case1();
    let xf = Formation::from_columns(&[[3.0, 0.0], [0.0, 3.0], [0.0, -3.0]]);
    let x = [
        Vector2::new(0.0, 0.0),
        Vector2::new(-1.0, 0.0),
        Vector2::new(1.0, 0.0),
    ];
    let pot = DisplacementPotential::from_formation(&xf, &g, 1.0).expect("valid");
    let mut u = [Vector2::zeros(); 3];
    g.formation_feedback(&pot, &x, &mut u).expect("sizes match");

    let e: Vec<Vector2<f64>> = x.iter().zip(&xf.positions).map(|(a, b)| a - b).collect();
    let by_hand = [
        -(e[0] - e[1]) - (e[0] - e[2]),
        (e[0] - e[1]) - 2.0 * (e[1] - e[2]),
        (e[0] - e[2]) + 2.0 * (e[1] - e[2]),
    ];
    for (got, want) in u.iter().zip(&by_hand) {
        assert!((got - want).norm() <= 1e-12, "{got:?} vs {want:?}");
    }
    // Concretely: e = x − X^f = (−3, 0), (−1, −3), (1, 3).
    assert!(
        (u[1] - Vector2::new(2.0, 15.0)).norm() <= 1e-12,
        "{:?}",
        u[1]
    );
}
