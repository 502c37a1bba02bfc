//! Convergence of RK4 and Euler, tolerance of Dormand–Prince 5(4), and its failure modes.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use nalgebra::{Vector1, Vector2, Vector3};
use towfleet_dynamics::*;

/// A turning trajectory of the paper-default AUV: constant τ, starting at 1 m/s and 0.3 rad/s.
fn setup() -> (MarineParams, VehicleState, Vector3<f64>, f64) {
    let p = MarineParams::preset(Preset::PaperDefault);
    let s0 = VehicleState {
        eta: Vector3::new(0.0, 0.0, 0.0),
        nu: Vector3::new(1.0, 0.0, 0.3),
    };
    (p, s0, Vector3::new(100.0, 0.0, 20.0), 20.0)
}

fn reference(p: &MarineParams, s0: VehicleState, tau: Vector3<f64>, t_end: f64) -> VehicleState {
    let dp = DormandPrince45 {
        rtol: 1e-13,
        atol: 1e-13,
        h_max: 0.05,
        ..Default::default()
    };
    dp.integrate(
        |_t, x: &VehicleState| p.derivative(x, tau, Vector2::zeros()),
        0.0,
        s0,
        t_end,
    )
    .expect("reference solution")
    .y
}

fn max_err(a: &VehicleState, b: &VehicleState) -> f64 {
    (a.eta - b.eta).amax().max((a.nu - b.nu).amax())
}

fn fixed(integrator: Integrator, h: f64) -> f64 {
    let (p, s0, tau, t_end) = setup();
    let n = (t_end / h).round() as usize;
    let mut s = s0;
    for _ in 0..n {
        s = integrator.step(&s, h, |x| p.derivative(x, tau, Vector2::zeros()));
    }
    max_err(&s, &reference(&p, s0, tau, t_end))
}

/// Halving the step divides RK4's global error by ≈ 2⁴ = 16. Measured 15.80 (0.1 → 0.05 s) and
/// 15.91 (0.05 → 0.025 s); the band [14.5, 17.5] is ±9 % around 16.
#[test]
fn rk4_global_error_falls_sixteen_fold() {
    let e: Vec<f64> = [0.1, 0.05, 0.025]
        .iter()
        .map(|&h| fixed(Integrator::Rk4, h))
        .collect();
    for w in e.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (14.5..=17.5).contains(&ratio),
            "ratio {ratio}, errors {e:?}"
        );
    }
    // And the trajectory really turns: heading changes by more than a radian.
    let (p, s0, tau, t_end) = setup();
    assert!(reference(&p, s0, tau, t_end).eta.z.abs() > 1.0);
}

/// Euler is first order: the error halves with the step (band [1.8, 2.2]).
#[test]
fn euler_global_error_halves() {
    let e: Vec<f64> = [0.01, 0.005]
        .iter()
        .map(|&h| fixed(Integrator::Euler, h))
        .collect();
    let ratio = e[0] / e[1];
    assert!((1.8..=2.2).contains(&ratio), "ratio {ratio}");
}

/// DP45 meets its tolerance: the global error at t_end is at most 1× the tolerance scale
/// rtol·|y|∞ + atol (measured 0.09–0.21× of it at the three settings).
#[test]
fn dp45_meets_requested_tolerance() {
    let (p, s0, tau, t_end) = setup();
    let y_ref = reference(&p, s0, tau, t_end);
    let scale_y = y_ref.eta.amax().max(y_ref.nu.amax());
    let mut last_steps = 0;
    for (rtol, atol) in [(1e-4, 1e-7), (1e-6, 1e-9), (1e-8, 1e-11)] {
        let dp = DormandPrince45 {
            rtol,
            atol,
            ..Default::default()
        };
        let sol = dp
            .integrate(
                |_t, x: &VehicleState| p.derivative(x, tau, Vector2::zeros()),
                0.0,
                s0,
                t_end,
            )
            .expect("integrates");
        let err = max_err(&sol.y, &y_ref);
        let tol = rtol * scale_y + atol;
        assert!(err <= tol, "rtol {rtol}: error {err:e} > tolerance {tol:e}");
        assert!(
            sol.steps > last_steps,
            "tighter tolerance must take more steps"
        );
        assert_eq!(sol.evaluations, 1 + 6 * (sol.steps + sol.rejected));
        last_steps = sol.steps;
    }
}

/// Exponential decay against its closed form, with a time-dependent right-hand side too.
#[test]
fn dp45_exact_solutions() {
    let dp = DormandPrince45 {
        rtol: 1e-10,
        atol: 1e-12,
        ..Default::default()
    };
    let sol = dp
        .integrate(|_t, y: &Vector1<f64>| -y * 2.0, 0.0, Vector1::new(1.0), 3.0)
        .unwrap();
    assert!((sol.y.x - (-6.0f64).exp()).abs() < 1e-11);
    // ẏ = cos t, y(0) = 0 → sin t.
    let sol = dp
        .integrate(
            |t, _y: &Vector1<f64>| Vector1::new(t.cos()),
            0.0,
            Vector1::new(0.0),
            10.0,
        )
        .unwrap();
    assert!((sol.y.x - 10f64.sin()).abs() < 1e-9);
}

#[test]
fn dp45_reports_step_underflow() {
    // Stiff decay with a large h_min: the error control cannot reach the tolerance.
    let dp = DormandPrince45 {
        rtol: 1e-12,
        atol: 1e-14,
        h_min: 0.1,
        h_init: 0.5,
        ..Default::default()
    };
    let r = dp.integrate(
        |_t, y: &Vector1<f64>| -y * 1000.0,
        0.0,
        Vector1::new(1.0),
        10.0,
    );
    match r {
        Err(DynamicsError::StepSizeUnderflow { h, h_min, .. }) => assert!(h < h_min),
        other => panic!("expected StepSizeUnderflow, got {other:?}"),
    }
}

#[test]
fn dp45_reports_budget_and_bad_input() {
    let dp = DormandPrince45 {
        max_steps: 5,
        h_max: 0.01,
        ..Default::default()
    };
    let r = dp.integrate(|_t, y: &Vector1<f64>| -y, 0.0, Vector1::new(1.0), 1.0);
    assert!(
        matches!(r, Err(DynamicsError::TooManySteps { max_steps: 5, .. })),
        "{r:?}"
    );
    let dp = DormandPrince45::default();
    let r = dp.integrate(|_t, y: &Vector1<f64>| -y, 1.0, Vector1::new(1.0), 1.0);
    assert!(matches!(
        r,
        Err(DynamicsError::InvalidParameter { field: "t1", .. })
    ));
    let r = dp.integrate(|_t, y: &Vector1<f64>| -y, 0.0, Vector1::new(f64::NAN), 1.0);
    assert!(matches!(r, Err(DynamicsError::NonFiniteState { .. })));
    // A right-hand side that blows up is reported, not a panic or a hang.
    let r = dp.integrate(
        |_t, y: &Vector1<f64>| y.map(|v| v * v * 1e3),
        0.0,
        Vector1::new(1.0),
        10.0,
    );
    assert!(r.is_err(), "{r:?}");
}

/// The continuous extension of DP45: 4th order, exact at the step ends, continuous across
/// steps; sampled on a fine grid it follows the exact solution of y'' = −y to the tolerance.
#[test]
fn dp45_dense_output_is_accurate_and_continuous() {
    use towfleet_dynamics::{DormandPrince45, Dp45Step};
    let dp = DormandPrince45 {
        rtol: 1e-10,
        atol: 1e-12,
        ..Default::default()
    };
    let mut steps: Vec<Dp45Step<Vector2<f64>>> = Vec::new();
    dp.integrate_dense(
        |_t, y: &Vector2<f64>| Vector2::new(y.y, -y.x),
        0.0,
        Vector2::new(1.0, 0.0),
        10.0,
        |s| steps.push(*s),
    )
    .expect("integrates");
    assert!(steps.len() > 10);
    let mut worst = 0.0f64;
    for s in &steps {
        for k in 0..=20 {
            let t = s.t0 + s.h * k as f64 / 20.0;
            let y = s.at(t);
            worst = worst.max((y - Vector2::new(t.cos(), -t.sin())).norm());
        }
    }
    assert!(worst < 1e-8, "dense output error {worst}");
    for w in steps.windows(2) {
        let (a, b) = (w[0].at(w[0].t1()), w[1].at(w[1].t0));
        assert!(
            (a - b).norm() < 1e-15,
            "jump {} at t = {}",
            (a - b).norm(),
            w[1].t0
        );
    }
}

/// The interpolant's own order: on one fixed step h, the mid-step error of the dense output
/// for y' = y falls like h⁵ (local error of a 4th-order continuous extension).
#[test]
fn dp45_dense_output_mid_step_error_falls_like_h5() {
    use towfleet_dynamics::DormandPrince45;
    let mid_error = |h: f64| {
        // One step only: h_init = h_max = interval.
        let dp = DormandPrince45 {
            h_init: h,
            h_max: h,
            rtol: 1.0,
            atol: 1.0,
            ..Default::default()
        };
        let mut e = 0.0;
        dp.integrate_dense(
            |_t, y: &nalgebra::Vector1<f64>| *y,
            0.0,
            nalgebra::Vector1::new(1.0),
            h,
            |s| e = (s.at(0.5 * h).x - (0.5 * h).exp()).abs(),
        )
        .expect("one step");
        e
    };
    let (e1, e2) = (mid_error(0.2), mid_error(0.1));
    let order = (e1 / e2).log2();
    assert!(
        order > 4.5 && order < 5.5,
        "observed order {order} ({e1} / {e2})"
    );
}
