//! The planar level solver (`towfleet_task::planar::project`) against a well-kept conic solver
//! (clarabel) as the oracle, on random feasible and infeasible sets of half-planes, including
//! degenerate ones: parallel and repeated constraints, a vehicle exactly between two neighbours
//! (opposite normals), constraints through the preferred velocity, with and without a speed disc.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::Vector2;
use proptest::prelude::*;
use towfleet_task::planar::{HalfPlane, RELAXATION_MARGIN, project};

/// Whether the oracle reached an optimum (to its full or reduced accuracy).
fn solved(st: SolverStatus) -> bool {
    matches!(st, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

/// Solves min ½xᵀPx + qᵀx s.t. Ax + s = b, s ∈ cones; `None` unless solved.
fn solve(
    p: &[[f64; 3]],
    q: &[f64],
    a: &[[f64; 3]],
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    n: usize,
) -> Option<(SolverStatus, Vec<f64>)> {
    // clarabel takes the upper triangle of P.
    let pm = csc(p.len(), n, |i, j| if i <= j { p[i][j] } else { 0.0 });
    let am = csc(a.len(), n, |i, j| a[i][j]);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .max_iter(200)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&pm, q, &am, b, cones, settings).ok()?;
    solver.solve();
    Some((solver.solution.status, solver.solution.x.clone()))
}

/// A dense m × n matrix as CSC, zeros dropped.
fn csc(m: usize, n: usize, f: impl Fn(usize, usize) -> f64) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..m {
            let x = f(i, j);
            if x != 0.0 {
                rowval.push(i);
                nzval.push(x);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// Constraint rows of the oracle for n·v ≥ b (as −n·v + s = −b, s ≥ 0), optionally with the
/// relaxation variable t (third column) for soft constraints, and the disc |v| ≤ r.
fn rows(
    planes: &[HalfPlane],
    hard: usize,
    relax: Option<f64>,
    with_t: bool,
    radius: f64,
) -> (Vec<[f64; 3]>, Vec<f64>, Vec<SupportedConeT<f64>>) {
    let mut a = Vec::new();
    let mut b = Vec::new();
    for (i, c) in planes.iter().enumerate() {
        let soft = i >= hard;
        let t_col = if with_t && soft { -1.0 } else { 0.0 };
        a.push([-c.normal.x, -c.normal.y, t_col]);
        b.push(-(c.bound - if soft { relax.unwrap_or(0.0) } else { 0.0 }));
    }
    let mut cones = Vec::new();
    if !a.is_empty() {
        cones.push(SupportedConeT::NonnegativeConeT(a.len()));
    }
    if with_t {
        // t ≥ 0
        a.push([0.0, 0.0, -1.0]);
        b.push(0.0);
        cones = vec![SupportedConeT::NonnegativeConeT(a.len())];
    }
    if radius.is_finite() {
        a.push([0.0, 0.0, 0.0]);
        b.push(radius);
        a.push([-1.0, 0.0, 0.0]);
        b.push(0.0);
        a.push([0.0, -1.0, 0.0]);
        b.push(0.0);
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    (a, b, cones)
}

/// The oracle's closest point to p in the (optionally relaxed) set.
fn oracle_projection(
    planes: &[HalfPlane],
    hard: usize,
    relax: Option<f64>,
    p: Vector2<f64>,
    radius: f64,
) -> Option<(SolverStatus, Vector2<f64>)> {
    let (a, b, cones) = rows(planes, hard, relax, false, radius);
    let pm = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let (st, x) = solve(&pm, &[-p.x, -p.y], &a, &b, &cones, 2)?;
    Some((st, Vector2::new(x[0], x[1])))
}

/// The oracle's least uniform relaxation t* of the soft constraints.
fn oracle_relaxation(planes: &[HalfPlane], hard: usize, radius: f64) -> Option<f64> {
    let (a, b, cones) = rows(planes, hard, None, true, radius);
    let pm = [[0.0; 3]; 3];
    let (st, x) = solve(&pm, &[0.0, 0.0, 1.0], &a, &b, &cones, 3)?;
    solved(st).then_some(x[2])
}

fn plane() -> impl Strategy<Value = HalfPlane> {
    // Angles from a small set (parallel, opposite and repeated lines) or anywhere.
    let angle = prop_oneof![
        (0usize..8).prop_map(|k| k as f64 * std::f64::consts::FRAC_PI_4),
        -std::f64::consts::PI..std::f64::consts::PI,
    ];
    let bound = prop_oneof![Just(0.0), -2.0f64..1.0, -0.3f64..0.3];
    (angle, bound).prop_map(|(a, b)| HalfPlane {
        normal: Vector2::new(a.cos(), a.sin()),
        bound: b,
    })
}

fn case() -> impl Strategy<Value = (Vec<HalfPlane>, usize, Vector2<f64>, f64)> {
    (
        proptest::collection::vec(plane(), 0..8),
        0usize..4,
        (-2.0f64..2.0, -2.0f64..2.0),
        prop_oneof![Just(f64::INFINITY), 0.3f64..3.0],
    )
        .prop_map(|(planes, hard, (px, py), r)| {
            let hard = hard.min(planes.len());
            (planes, hard, Vector2::new(px, py), r)
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// Feasible sets: the same point as the oracle; infeasible ones: the same least relaxation
    /// and a point of the relaxed set as close to p as the oracle's.
    #[test]
    fn matches_the_conic_oracle((planes, hard, p, radius) in case()) {
        let mut scratch = Vec::new();
        let ours = project(&planes, hard, p, radius, &mut scratch);
        prop_assert!(ours.velocity.iter().all(|x| x.is_finite()));
        let Some((status, oracle)) = oracle_projection(&planes, 0, None, p, radius) else {
            return Ok(());
        };
        if solved(status) {
            prop_assert!(ours.feasible(), "feasible set reported infeasible: t = {}", ours.relaxation);
            // Ours is feasible and no farther from p than the oracle's (which is accurate in
            // its objective, less so in a direction along a curved boundary): for the
            // 1-strongly convex ½|v − p|² that puts ours within √(2ε) of the true optimum.
            for c in &planes {
                prop_assert!(c.violation(&ours.velocity) <= 1e-9, "violates {:?}", c);
            }
            prop_assert!(ours.velocity.norm() <= radius * (1.0 + 1e-12));
            let f = |v: Vector2<f64>| 0.5 * (v - p).norm_squared();
            // The oracle is accurate to about 1e-8 (its tolerances): agree to 1e-6, or be no
            // worse in the objective than its rounding allows.
            prop_assert!((ours.velocity - oracle).norm() < 1e-6
                || f(ours.velocity) <= f(oracle) + 1e-7 * (1.0 + f(oracle)),
                "ours {} (f = {}) oracle {} (f = {})", ours.velocity, f(ours.velocity), oracle, f(oracle));
            prop_assert!((ours.velocity - oracle).norm() < 1e-4);
        } else if matches!(status, SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible) {
            // The hard part may be infeasible on its own: then everything is relaxed. Whether
            // it is, by its own least relaxation (0 when feasible): the projection onto it can
            // stop unsolved (clarabel's MaxIterations on a feasible set), which is no proof of
            // infeasibility; a case the oracle cannot decide is skipped.
            let Some(t_hard) = oracle_relaxation(&planes[..hard], 0, radius) else {
                return Ok(());
            };
            let h = if t_hard <= 1e-9 { hard } else { 0 };
            let Some(t_star) = oracle_relaxation(&planes, h, radius) else { return Ok(()); };
            let scale = 1.0 + p.norm() + planes.iter().map(|c| c.bound.abs()).fold(0.0, f64::max);
            prop_assert!(!ours.feasible());
            prop_assert!((ours.relaxation - t_star).abs() < 1e-6 + 2.0 * RELAXATION_MARGIN * scale,
                "t ours {} oracle {}", ours.relaxation, t_star);
            for (i, c) in planes.iter().enumerate() {
                let allowed = if i >= h { ours.relaxation } else { 0.0 };
                prop_assert!(c.violation(&ours.velocity) <= allowed + 1e-7,
                    "constraint {} violated by {} > {}", i, c.violation(&ours.velocity), allowed);
            }
            // The oracle's point counts only if it keeps the set it was asked about: at its
            // reduced accuracy (AlmostSolved) on a sliver of a relaxed set it can lie 10⁻⁶
            // outside the disc, and so closer to p than any point of the set.
            if let Some((st, closest)) =
                oracle_projection(&planes, h, Some(ours.relaxation), p, radius)
                && solved(st)
                && closest.norm() <= radius * (1.0 + 1e-9)
                && planes.iter().enumerate().all(|(i, c)| {
                    let allowed = if i >= h { ours.relaxation } else { 0.0 };
                    c.violation(&closest) <= allowed + 1e-9
                })
            {
                let f = |v: Vector2<f64>| 0.5 * (v - p).norm_squared();
                prop_assert!((ours.velocity - closest).norm() < 1e-6
                    || f(ours.velocity) <= f(closest) + 1e-7 * (1.0 + f(closest)),
                    "ours {} oracle {}", ours.velocity, closest);
            }
        }
    }
}

/// A vehicle exactly between two neighbours, both approaching: opposite normals, bounds ≤ 0.
#[test]
fn exactly_between_two_neighbours() {
    let planes = [
        HalfPlane {
            normal: Vector2::new(1.0, 0.0),
            bound: -0.2,
        },
        HalfPlane {
            normal: Vector2::new(-1.0, 0.0),
            bound: -0.2,
        },
    ];
    let p = project(
        &planes,
        0,
        Vector2::new(1.0, 0.5),
        f64::INFINITY,
        &mut Vec::new(),
    );
    assert!(p.feasible());
    assert!(
        (p.velocity - Vector2::new(0.2, 0.5)).norm() < 1e-15,
        "{}",
        p.velocity
    );
    // Squeezed: both push out (bounds > 0): least violation 0.1 each side, x = 0.
    let planes = [
        HalfPlane {
            normal: Vector2::new(1.0, 0.0),
            bound: 0.1,
        },
        HalfPlane {
            normal: Vector2::new(-1.0, 0.0),
            bound: 0.1,
        },
    ];
    let p = project(
        &planes,
        0,
        Vector2::new(1.0, 0.5),
        f64::INFINITY,
        &mut Vec::new(),
    );
    assert!((p.relaxation - 0.1).abs() < 1e-6);
    assert!(
        p.velocity.x.abs() < 1e-6 && (p.velocity.y - 0.5).abs() < 1e-6,
        "{}",
        p.velocity
    );
}
