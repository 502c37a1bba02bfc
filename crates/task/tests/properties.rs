//! Property tests of the task layer's algebra: the four Moore–Penrose conditions, the null-space
//! projector identities, damped-pseudoinverse bounds, strict priority of the exact composition
//! and totality (finite output for every finite input). Case counts follow `PROPTEST_CASES`
//! (`cargo xtask proptest` raises it).

use nalgebra::{Matrix2, SMatrix, Vector2};
use proptest::prelude::*;
use towfleet_task::pinv::{Damping, PinvOptions, SmallSvd, null_space_projector, pseudo_inverse};
use towfleet_task::{
    ComposeOptions, Composer, Composition, Method, Stack, TaskEval, TaskKind, compose,
    task_velocity,
};

/// A random R × C matrix B·diag(s)·C of rank ≤ k, with singular-value scales spanning
/// `decades` orders of magnitude: well-conditioned, ill-conditioned and rank-deficient cases.
fn matrix<const R: usize, const C: usize>() -> impl Strategy<Value = SMatrix<f64, R, C>> {
    let n = R.min(C);
    (
        proptest::collection::vec(-1.0f64..1.0, R * n),
        proptest::collection::vec(-1.0f64..1.0, n * C),
        proptest::collection::vec(0u32..8, n),
        0usize..=n,
        -3.0f64..3.0,
    )
        .prop_map(move |(b, c, exps, rank, scale)| {
            let b = nalgebra::DMatrix::from_row_slice(R, n, &b);
            let c = nalgebra::DMatrix::from_row_slice(n, C, &c);
            let mut s = nalgebra::DMatrix::zeros(n, n);
            for i in 0..rank {
                s[(i, i)] = 10f64.powi(-(exps[i] as i32));
            }
            let m = b * s * c * 10f64.powf(scale);
            SMatrix::<f64, R, C>::from_fn(|i, j| m[(i, j)])
        })
}

/// Reference singular values from nalgebra's SVD (descending).
fn reference_sigma<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>) -> Vec<f64> {
    let d = nalgebra::DMatrix::from_fn(R, C, |i, j| a[(i, j)]);
    let mut s: Vec<f64> = d.singular_values().iter().copied().collect();
    s.sort_by(|x, y| y.total_cmp(x));
    s
}

fn check_moore_penrose<const R: usize, const C: usize>(
    a: SMatrix<f64, R, C>,
) -> Result<(), TestCaseError> {
    let opts = PinvOptions::default();
    let p = pseudo_inverse(&a, &opts);
    let x = p.matrix;
    prop_assert!(x.iter().all(|v| v.is_finite()));
    let sig = reference_sigma(&a);
    let smax = sig[0];
    let tau = opts.threshold(smax);
    // Skip ranks that sit on the threshold (ambiguous in floating point).
    prop_assume!(
        sig.iter()
            .all(|&s| s == 0.0 || (s / tau).log10().abs() > 1.0)
    );
    let kept: Vec<f64> = sig.iter().copied().filter(|&s| s > tau).collect();
    prop_assert_eq!(p.rank, kept.len(), "rank, σ = {:?}", sig);
    if kept.is_empty() {
        prop_assert!(x.amax() == 0.0 || x.amax() < 1e-300);
        return Ok(());
    }
    let kappa = smax / kept[kept.len() - 1];
    let tol = 1e-13 * kappa * (R.max(C) as f64);
    let an = a.amax();
    let xn = x.amax();
    // Truncation drops singular values ≤ τ, so AXA − A is of that size.
    prop_assert!(
        (a * x * a - a).amax() <= tau + tol * an,
        "AXA = A: {} > {} (σ = {:?})",
        (a * x * a - a).amax(),
        tau + tol * an,
        sig
    );
    prop_assert!(
        (x * a * x - x).amax() <= tol * xn,
        "XAX = X: {} (σ = {:?})",
        (x * a * x - x).amax(),
        sig
    );
    let ax = a * x;
    let xa = x * a;
    prop_assert!(
        (ax - ax.transpose()).amax() <= tol,
        "(AX)ᵀ = AX: σ = {:?}",
        sig
    );
    prop_assert!(
        (xa - xa.transpose()).amax() <= tol,
        "(XA)ᵀ = XA: σ = {:?}",
        sig
    );
    prop_assert!((p.sigma_max - smax).abs() <= 1e-12 * smax);
    Ok(())
}

fn check_projector<const R: usize, const C: usize>(
    a: SMatrix<f64, R, C>,
) -> Result<(), TestCaseError> {
    let opts = PinvOptions::default();
    let n = null_space_projector(&a, &opts);
    let an = a.amax();
    // J N is the part of J along the truncated singular values (each ≤ τ) plus round-off.
    let tau = opts.threshold(reference_sigma(&a)[0]);
    prop_assert!(
        (a * n).amax() <= tau + 1e-13 * an * (C as f64),
        "J N = 0: {}",
        (a * n).amax()
    );
    prop_assert!((n * n - n).amax() <= 1e-13, "N² = N");
    prop_assert!((n - n.transpose()).amax() <= 1e-14, "Nᵀ = N");
    Ok(())
}

proptest! {
    // Matrices with a singular value within a decade of the threshold are skipped (rank is
    // ambiguous there); at high case counts that needs more than the default reject budget.
    #![proptest_config(ProptestConfig { max_global_rejects: 1 << 20, ..ProptestConfig::default() })]

    #[test]
    fn moore_penrose_1x2(a in matrix::<1, 2>()) { check_moore_penrose(a)?; }
    #[test]
    fn moore_penrose_2x2(a in matrix::<2, 2>()) { check_moore_penrose(a)?; }
    #[test]
    fn moore_penrose_2x3(a in matrix::<2, 3>()) { check_moore_penrose(a)?; }
    #[test]
    fn moore_penrose_3x2(a in matrix::<3, 2>()) { check_moore_penrose(a)?; }
    #[test]
    fn moore_penrose_4x4(a in matrix::<4, 4>()) { check_moore_penrose(a)?; }
    #[test]
    fn moore_penrose_3x6(a in matrix::<3, 6>()) { check_moore_penrose(a)?; }

    #[test]
    fn projector_identities_2x2(a in matrix::<2, 2>()) { check_projector(a)?; }
    #[test]
    fn projector_identities_1x2(a in matrix::<1, 2>()) { check_projector(a)?; }
    #[test]
    fn projector_identities_3x4(a in matrix::<3, 4>()) { check_projector(a)?; }

    /// Damped least squares: finite, and every filtered σ/(σ² + λ²) ≤ 1/(2λ).
    #[test]
    fn damped_pinv_is_bounded(a in matrix::<2, 3>(), lambda in 1e-6f64..1.0) {
        let p = pseudo_inverse(&a, &PinvOptions::damped(Damping::Constant { lambda }));
        prop_assert!(p.matrix.iter().all(|v| v.is_finite()));
        let s = SmallSvd::new(&p.matrix).sigma_max();
        prop_assert!(s <= 1.0 / (2.0 * lambda) * (1.0 + 1e-12));
    }

    /// Variable damping vanishes outside the singular region and equals Moore–Penrose there.
    #[test]
    fn variable_damping_off_when_well_conditioned(
        a in -3.2f64..3.2, b in -3.2f64..3.2, s1 in 0.2f64..5.0, s2 in 0.2f64..5.0,
    ) {
        let rot = |t: f64| Matrix2::new(t.cos(), -t.sin(), t.sin(), t.cos());
        let m = rot(a) * Matrix2::new(s1, 0.0, 0.0, s2) * rot(b);
        let exact = pseudo_inverse(&m, &PinvOptions::default());
        let v = pseudo_inverse(&m, &PinvOptions::damped(Damping::Variable { epsilon: 0.1, lambda_max: 0.3 }));
        prop_assert_eq!(v.damping, 0.0);
        prop_assert!((v.matrix - exact.matrix).amax() <= 1e-12 * exact.matrix.amax());
        prop_assert!((exact.matrix * m - Matrix2::identity()).amax() <= 1e-13 * s1.max(s2) / s1.min(s2));
    }

    /// Totality: any finite entries, huge or tiny, give finite results and never panic.
    #[test]
    fn pinv_total_on_finite_input(
        e in proptest::collection::vec(prop_oneof![Just(0.0), -1e150f64..1e150, -1e-150f64..1e-150], 4),
        damping in prop_oneof![Just(Damping::None), (0.0f64..2.0).prop_map(|l| Damping::Constant { lambda: l }),
            (0.0f64..1.0, 0.0f64..1.0).prop_map(|(e, l)| Damping::Variable { epsilon: e, lambda_max: l })],
    ) {
        let a = Matrix2::new(e[0], e[1], e[2], e[3]);
        let p = pseudo_inverse(&a, &PinvOptions::damped(damping));
        prop_assert!(p.matrix.iter().all(|v| v.is_finite()));
        prop_assert!(p.sigma_min.is_finite() && p.sigma_max.is_finite() && p.damping.is_finite());
        let n = null_space_projector(&a, &PinvOptions::default());
        prop_assert!(n.iter().all(|v| v.is_finite()));
    }
}

/// A random equality task: a 1- or 2-row Jacobian (possibly rank-deficient) and a reference.
fn equality_task() -> impl Strategy<Value = TaskEval> {
    (matrix::<2, 2>(), any::<bool>(), -2.0f64..2.0, -2.0f64..2.0).prop_map(
        |(mut j, one_row, r0, r1)| {
            if one_row {
                j.row_mut(1).fill(0.0);
            }
            let m = j.amax();
            if m > 0.0 {
                j /= m;
            }
            TaskEval::equality(j, Vector2::new(r0, if one_row { 0.0 } else { r1 }))
        },
    )
}

fn velocity(stack: &[TaskEval]) -> Vector2<f64> {
    compose(stack, &ComposeOptions::default()).velocity
}

proptest! {
    /// Strict priority of the exact form: adding a lower task, or changing the lowest one, never
    /// changes what any higher task achieves (Jᵢv).
    #[test]
    fn exact_composition_keeps_priority(
        stack in proptest::collection::vec(equality_task(), 1..5),
        extra in equality_task(),
        changed in equality_task(),
    ) {
        let v0 = velocity(&stack);
        let mut longer = stack.clone();
        longer.push(extra);
        let v1 = velocity(&longer);
        let mut other = longer.clone();
        *other.last_mut().expect("non-empty") = changed;
        let v2 = velocity(&other);
        // Tolerance: N₁..ₖ is exact up to round-off ε/σ_min, where σ_min is the smallest kept
        // singular value of a projected Jacobian JₖN₁..ₖ₋₁ (near an algorithmic singularity the
        // removed direction is the difference of nearly equal rows), times the size of the
        // unprojected lower velocities vₖ = Jₖ†·rate.
        let opts = PinvOptions::default();
        let sigma_min = [&stack[..], &longer[..], &other[..]].iter().map(|st| {
            compose(st, &ComposeOptions::default()).sigma_min
        }).fold(1.0f64, f64::min);
        let scale = (1.0 + other.iter().chain(std::iter::once(&extra))
            .map(|t| task_velocity(t, &opts).norm()).sum::<f64>()) / sigma_min;
        // Plus truncation: singular values of Jᵢ at or below τᵢ = rtol·σ_max(Jᵢ) count as zero,
        // so Jᵢ moves by up to τᵢ·|v_lower| along them.
        let lower = task_velocity(&extra, &opts).norm() + task_velocity(&changed, &opts).norm();
        for t in &stack {
            let j = t.jacobian;
            let tol = 1e-13 * scale + opts.threshold(SmallSvd::new(&j).sigma_max()) * lower;
            prop_assert!((j * v1 - j * v0).norm() <= tol, "adding a lower task moved a higher one");
            prop_assert!((j * v2 - j * v1).norm() <= tol, "changing the lowest task moved a higher one");
        }
    }

    /// Every method returns a finite velocity for any stack, set-based tasks included.
    #[test]
    fn composition_is_total(
        stack in proptest::collection::vec((equality_task(), any::<bool>(), 0.0f64..1.0), 0..6),
        method in prop_oneof![Just(Method::Exact), Just(Method::Nested), Just(Method::WeightedSum), Just(Method::Layered)],
    ) {
        let evals: Vec<TaskEval> = stack.into_iter().map(|(mut t, set, a)| {
            if set { t.kind = TaskKind::SetBased; t.jacobian.row_mut(1).fill(0.0); t.rate.y = 0.0; t.rate.x = t.rate.x.abs(); }
            t.activation = a;
            t
        }).collect();
        let c = compose(&evals, &ComposeOptions::with_method(method));
        prop_assert!(c.velocity.iter().all(|v| v.is_finite()));
        prop_assert!(c.rank <= 2);
    }
}

proptest! {
    /// The closed-form fast paths (identity and one-row Jacobians, line/plane null spaces) agree
    /// with the general SVD path, which `Damping::Constant { lambda: 0 }` forces with the same
    /// filter (λ = 0 is the truncated Moore–Penrose inverse).
    #[test]
    fn fast_paths_match_the_svd_path(
        stack in proptest::collection::vec((equality_task(), any::<bool>(), any::<bool>()), 1..5),
    ) {
        let evals: Vec<TaskEval> = stack.into_iter().map(|(mut t, set, identity)| {
            if identity { t.jacobian = nalgebra::Matrix2::identity(); }
            if set { t.kind = TaskKind::SetBased; t.jacobian.row_mut(1).fill(0.0); t.rate.y = 0.0; }
            t
        }).collect();
        let fast = compose(&evals, &ComposeOptions::default());
        let general_opts = ComposeOptions {
            pinv: PinvOptions::damped(Damping::Constant { lambda: 0.0 }),
            ..ComposeOptions::default()
        };
        let slow = compose(&evals, &general_opts);
        let scale = 1.0 + evals.iter().map(|t| task_velocity(t, &PinvOptions::default()).norm()).sum::<f64>();
        prop_assert!((fast.velocity - slow.velocity).norm() <= 1e-9 * scale / fast.sigma_min.min(1.0),
            "fast {} vs svd {}", fast.velocity, slow.velocity);
        prop_assert_eq!(fast.rank, slow.rank);
        prop_assert_eq!(fast.constraints_active, slow.constraints_active);
    }
}

/// `t` composed alone (a fast path) and under an active barrier that never binds (the general
/// path: the level's problem is solved and finds the barrier slack). The barrier, v_x ≥ b, lies
/// beyond anything the task asks: b = −max(10⁹, 4·|v|) with v the task's velocity alone (a
/// nearly singular J, σ_min ≈ 10⁻⁹ above the rank tolerance, asks for 1.4·10⁹ m/s, which a
/// fixed b = −10⁹ bound).
fn alone_and_general(t: TaskEval, method: Method) -> (Composition, Composition) {
    let opts = ComposeOptions::with_method(method);
    let one = compose(&[t], &opts);
    let bound = -(1e9f64).max(4.0 * one.velocity.norm());
    let mut slack = TaskEval::equality(Matrix2::new(1.0, 0.0, 0.0, 0.0), Vector2::new(bound, 0.0));
    slack.kind = TaskKind::SetBased;
    let two = compose(&[slack, t], &opts);
    // The barrier was active (activation 1) but gated off: it counts in neither.
    assert_eq!(two.constraints_active, 0);
    (one, two)
}

fn any_method() -> impl Strategy<Value = Method> {
    prop_oneof![
        Just(Method::Exact),
        Just(Method::Nested),
        Just(Method::WeightedSum),
        Just(Method::Layered)
    ]
}

proptest! {
    /// The one-task fast path gives what the general composition gives for that task plus a
    /// second, inactive one (which takes the general path).
    #[test]
    fn single_task_fast_path_matches_the_general_path(
        t in equality_task(),
        a in 0.0f64..1.0,
        method in any_method(),
    ) {
        let mut t = t;
        t.activation = a;
        let (one, two) = alone_and_general(t, method);
        prop_assert!((one.velocity - two.velocity).norm() <= 1e-12 * (1.0 + one.velocity.norm()));
        prop_assert_eq!(one.rank, two.rank);
        prop_assert_eq!(one.active, two.active);
    }

    /// The closed form for one fully active J = I task (the go-to-target or formation task of
    /// a vehicle with nothing near) gives the general path's velocity and rank report exactly.
    #[test]
    fn identity_task_closed_form_matches_the_general_path(
        r0 in -3.0f64..3.0, r1 in -3.0f64..3.0, limit in 0.0f64..4.0, capped in any::<bool>(),
        method in any_method(),
    ) {
        let mut t = TaskEval::equality(Matrix2::identity(), Vector2::new(r0, r1));
        if capped {
            t.speed_limit = limit;
        }
        let (one, two) = alone_and_general(t, method);
        prop_assert_eq!(one.velocity, two.velocity);
        prop_assert_eq!((one.rank, one.rank_loss, one.active), (two.rank, two.rank_loss, two.active));
        prop_assert_eq!(one.sigma_min, two.sigma_min);
    }
}

/// A barrier row n·v ≥ b (n unit) as a set-based task, fully active.
fn barrier(angle: f64, bound: f64) -> TaskEval {
    let mut t = TaskEval::equality(
        Matrix2::new(angle.cos(), angle.sin(), 0.0, 0.0),
        Vector2::new(bound, 0.0),
    );
    t.kind = TaskKind::SetBased;
    t
}

/// The top-level barriers (angle, slack) made jointly feasible at `w` (b = n·w − slack), in
/// one level above the `lower` equality tasks, one level each.
fn feasible_stack(
    barriers: &[(f64, f64)],
    w: Vector2<f64>,
    lower: &[TaskEval],
) -> (Vec<TaskEval>, Stack) {
    let tasks: Vec<TaskEval> = barriers
        .iter()
        .map(|&(a, slack)| barrier(a, Vector2::new(a.cos(), a.sin()).dot(&w) - slack))
        .collect();
    let mut stack = Stack::new();
    for t in &tasks {
        stack.push(*t);
    }
    stack.end_level();
    for t in lower {
        stack.push(*t);
        stack.end_level();
    }
    (tasks, stack)
}

/// The composition kept every barrier of `tasks` and relaxed none.
fn barriers_hold(tasks: &[TaskEval], c: &Composition) -> Result<(), TestCaseError> {
    prop_assert!(
        !c.infeasible,
        "a jointly feasible set was relaxed by {}",
        c.relaxation
    );
    for t in tasks {
        let jv = t.jacobian.row(0).transpose().dot(&c.velocity);
        // Rounding of J·v is relative to |v| (an ill-conditioned lower task can ask for
        // 10⁷ m/s): 10⁻¹² of it, beside the absolute 10⁻⁹.
        let tol = 1e-9 * (1.0 + t.rate.x.abs()) + 1e-12 * c.velocity.norm();
        prop_assert!(
            jv >= t.rate.x - tol,
            "J·v = {} < ρ = {} (v = {})",
            jv,
            t.rate.x,
            c.velocity
        );
    }
    Ok(())
}

proptest! {
    /// The set-based path: one or several barriers at the top level, all jointly feasible by
    /// construction (a point w satisfies every one, within the speed bound), and any equality
    /// tasks below: the composed velocity keeps Jᵢ·v ≥ ρᵢ for every barrier, under the exact and
    /// the nested form, with or without the speed bound, with or without the blocked turn.
    #[test]
    fn top_level_barriers_hold_when_jointly_feasible(
        barriers in proptest::collection::vec((-3.2f64..3.2, 0.0f64..1.5), 1..7),
        w in (-1.0f64..1.0, -1.0f64..1.0),
        lower in proptest::collection::vec(equality_task(), 1..3),
        bounded in any::<bool>(),
        nested in any::<bool>(),
        turn in prop_oneof![Just(0.0), 0.0f64..std::f64::consts::FRAC_PI_2],
    ) {
        let w = Vector2::new(w.0, w.1);
        let (tasks, mut stack) = feasible_stack(&barriers, w, &lower);
        if bounded {
            stack.set_speed_bound(w.norm() + 0.5);
        }
        let method = if nested { Method::Nested } else { Method::Exact };
        let opts = ComposeOptions { blocked_turn: turn, ..ComposeOptions::with_method(method) };
        let c = Composer::new().compose(&stack, &opts);
        barriers_hold(&tasks, &c)?;
        if bounded {
            prop_assert!(c.velocity.norm() <= stack.speed_bound() * (1.0 + 1e-9));
        }
    }

    /// The same about a speed disc's centre (a vehicle bounded through the water, in a current
    /// c): barriers jointly feasible at w inside the disc |v − c| ≤ R keep holding, and the
    /// composed velocity keeps within the disc.
    #[test]
    fn top_level_barriers_hold_within_a_disc_about_a_centre(
        barriers in proptest::collection::vec((-3.2f64..3.2, 0.0f64..1.5), 1..7),
        w in (-1.0f64..1.0, -1.0f64..1.0),
        centre in (-0.9f64..0.9, -0.9f64..0.9),
        room in 0.0f64..0.5,
        lower in proptest::collection::vec(equality_task(), 1..3),
        nested in any::<bool>(),
        turn in prop_oneof![Just(0.0), 0.0f64..std::f64::consts::FRAC_PI_2],
    ) {
        let (w, centre) = (Vector2::new(w.0, w.1), Vector2::new(centre.0, centre.1));
        let (tasks, mut stack) = feasible_stack(&barriers, w, &lower);
        let radius = (w - centre).norm() + room;
        stack.set_speed_disc(centre, radius);
        let method = if nested { Method::Nested } else { Method::Exact };
        let opts = ComposeOptions { blocked_turn: turn, ..ComposeOptions::with_method(method) };
        let c = Composer::new().compose(&stack, &opts);
        barriers_hold(&tasks, &c)?;
        prop_assert!((c.velocity - centre).norm() <= radius * (1.0 + 1e-9) + 1e-12,
            "|v − c| = {} > R = {}", (c.velocity - centre).norm(), radius);
    }

    /// Barriers that cannot all hold are relaxed, reported, and the velocity stays finite.
    #[test]
    fn conflicting_barriers_are_reported(
        a in -3.2f64..3.2,
        push in 0.05f64..1.0,
    ) {
        // n·v ≥ push and −n·v ≥ push: no velocity does both.
        let stack = Stack::from_levels(&[&[barrier(a, push), barrier(a + std::f64::consts::PI, push)],
            &[TaskEval::velocity(Vector2::new(1.0, 0.0))]]);
        let c = Composer::new().compose(&stack, &ComposeOptions::default());
        prop_assert!(c.infeasible);
        prop_assert!((c.relaxation - push).abs() < 1e-6, "relaxation {}", c.relaxation);
        prop_assert!(c.velocity.iter().all(|x| x.is_finite()));
    }
}

/// Zero tolerances: only the min(R, C) true singular values may be inverted (the C − R extra
/// Jacobi columns of a wide matrix are not singular values), so the result is finite and a
/// Moore–Penrose inverse for every uniform random matrix.
fn check_zero_tolerance<const R: usize, const C: usize>(
    a: SMatrix<f64, R, C>,
) -> Result<(), TestCaseError> {
    let opts = PinvOptions {
        relative_tolerance: 0.0,
        absolute_tolerance: 0.0,
        damping: Damping::None,
    };
    prop_assert!(opts.validate().is_ok());
    let p = pseudo_inverse(&a, &opts);
    let x = p.matrix;
    prop_assert!(x.iter().all(|v| v.is_finite()), "pinv not finite: {}", x);
    let n = null_space_projector(&a, &opts);
    prop_assert!(n.iter().all(|v| v.is_finite()));
    let sig = reference_sigma(&a);
    let k = R.min(C);
    prop_assert_eq!(
        p.rank,
        sig.iter().take(k).filter(|&&s| s > 0.0).count().min(k)
    );
    let kappa = sig[0] / sig[k - 1];
    prop_assume!(kappa < 1e8);
    let tol = 1e-12 * kappa;
    prop_assert!((a * x * a - a).amax() <= tol * (1.0 + a.amax()), "AXA = A");
    prop_assert!((x * a * x - x).amax() <= tol * (1.0 + x.amax()), "XAX = X");
    let ax = a * x;
    let xa = x * a;
    prop_assert!((ax - ax.transpose()).amax() <= tol, "AX symmetric");
    prop_assert!((xa - xa.transpose()).amax() <= tol, "XA symmetric");
    // N = I − A†A: A N = 0 for a full-rank A.
    prop_assert!((a * n).amax() <= tol * (1.0 + a.amax()), "A N = 0");
    // The run-time sized path (faer's thin SVD, min(R, C) values only) agrees, finite too.
    let dm = towfleet_task::faer::Mat::from_fn(R, C, |i, j| a[(i, j)]);
    let d = towfleet_task::pinv::pseudo_inverse_dyn(dm.as_ref(), &opts).expect("finite input");
    prop_assert_eq!(d.rank, p.rank);
    for i in 0..C {
        for j in 0..R {
            let (xd, xs) = (d.matrix[(i, j)], x[(i, j)]);
            prop_assert!(xd.is_finite(), "dyn pinv not finite");
            prop_assert!(
                (xd - xs).abs() <= tol * (1.0 + x.amax()),
                "dyn {xd} vs static {xs}"
            );
        }
    }
    let (nd, rank) =
        towfleet_task::pinv::null_space_projector_dyn(dm.as_ref(), &opts).expect("finite input");
    prop_assert_eq!(rank, p.rank);
    for i in 0..C {
        for j in 0..C {
            prop_assert!((nd[(i, j)] - n[(i, j)]).abs() <= tol, "dyn N vs static N");
        }
    }
    Ok(())
}

fn uniform<const R: usize, const C: usize>() -> impl Strategy<Value = SMatrix<f64, R, C>> {
    proptest::collection::vec(-1.0f64..1.0, R * C)
        .prop_map(|v| SMatrix::<f64, R, C>::from_row_slice(&v))
}

proptest! {
    #[test]
    fn zero_tolerance_wide_1x2(a in uniform::<1, 2>()) { check_zero_tolerance(a)?; }
    #[test]
    fn zero_tolerance_wide_1x3(a in uniform::<1, 3>()) { check_zero_tolerance(a)?; }
    #[test]
    fn zero_tolerance_wide_2x3(a in uniform::<2, 3>()) { check_zero_tolerance(a)?; }
    #[test]
    fn zero_tolerance_tall_3x2(a in uniform::<3, 2>()) { check_zero_tolerance(a)?; }
    #[test]
    fn zero_tolerance_square_2x2(a in uniform::<2, 2>()) { check_zero_tolerance(a)?; }
    #[test]
    fn zero_tolerance_square_3x3(a in uniform::<3, 3>()) { check_zero_tolerance(a)?; }
}

/// The matrix that gave σ = [7.6e-160, 5.709, 2.899] and an infinite pseudoinverse.
#[test]
fn zero_tolerance_regression_wide_2x3() {
    let a = nalgebra::Matrix2x3::new(1.0, -3.0, -3.0, -3.0, -3.0, -2.0);
    let opts = PinvOptions {
        relative_tolerance: 0.0,
        absolute_tolerance: 0.0,
        damping: Damping::None,
    };
    let p = pseudo_inverse(&a, &opts);
    assert!(p.matrix.iter().all(|v| v.is_finite()), "{}", p.matrix);
    assert_eq!(p.rank, 2);
    assert!((a * p.matrix - nalgebra::Matrix2::identity()).amax() < 1e-14);
    let n = null_space_projector(&a, &opts);
    // Rank 2 in 3 columns: a one-dimensional null space, N of trace 1.
    assert!((n.trace() - 1.0).abs() < 1e-14, "{n}");
}

#[test]
fn invalid_tolerances_are_rejected() {
    for (r, a) in [
        (-1e-9, 0.0),
        (f64::NAN, 0.0),
        (0.0, f64::INFINITY),
        (0.0, -1.0),
    ] {
        let opts = PinvOptions {
            relative_tolerance: r,
            absolute_tolerance: a,
            damping: Damping::None,
        };
        assert!(opts.validate().is_err(), "{r} {a}");
    }
    assert!(
        PinvOptions::damped(Damping::Variable {
            epsilon: 0.0,
            lambda_max: 0.1
        })
        .validate()
        .is_err()
    );
    assert!(PinvOptions::default().validate().is_ok());
}
