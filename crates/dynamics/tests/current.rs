//! Gauss–Markov current: reproducible, bounded, with the stated statistics.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use nalgebra::Vector2;
use towfleet_dynamics::*;

#[test]
fn same_seed_same_bits_other_seed_differs() {
    let make =
        |seed| GaussMarkovCurrent::new(Vector2::new(0.2, 0.0), 60.0, 0.05, 0.5, seed).unwrap();
    let (mut a, mut b, mut c) = (make(7), make(7), make(8));
    let mut differs = false;
    for _ in 0..1000 {
        let (x, y, z) = (a.sample(0.1), b.sample(0.1), c.sample(0.1));
        assert_eq!(x.x.to_bits(), y.x.to_bits());
        assert_eq!(x.y.to_bits(), y.y.to_bits());
        differs |= x != z;
    }
    assert!(differs);
}

/// Stationary statistics: mean ≈ `mean`, per-axis standard deviation ≈ `sigma`, and the lag-T
/// autocorrelation ≈ e⁻¹. 2·10⁶ samples with dt = T/20 give ~10⁵ correlation times, so the
/// standard errors are about 0.5 % of σ; the bands are 5 standard errors.
#[test]
fn stationary_statistics_match_parameters() {
    let (t_c, sigma, dt) = (10.0, 0.1, 0.5);
    let mean = Vector2::new(0.3, -0.1);
    let mut g = GaussMarkovCurrent::new(mean, t_c, sigma, 10.0, 42).unwrap();
    for _ in 0..1000 {
        g.sample(dt);
    }
    let n = 2_000_000;
    let lag = (t_c / dt) as usize;
    let mut xs = Vec::with_capacity(n);
    for _ in 0..n {
        xs.push(g.sample(dt) - mean);
    }
    let m = xs.iter().sum::<Vector2<f64>>() / n as f64;
    let var = xs.iter().map(|x| x.x * x.x).sum::<f64>() / n as f64;
    let ac = xs.windows(lag + 1).map(|w| w[0].x * w[lag].x).sum::<f64>() / (n - lag) as f64 / var;
    // Standard error of the mean of a GM process: σ·sqrt(2T/(n dt)).
    let se_mean = sigma * (2.0 * t_c / (n as f64 * dt)).sqrt();
    assert!(m.norm() < 5.0 * se_mean, "mean offset {m:?}");
    assert!(
        (var.sqrt() / sigma - 1.0).abs() < 0.025,
        "sd {}",
        var.sqrt()
    );
    assert!((ac - (-1.0f64).exp()).abs() < 0.025, "autocorrelation {ac}");
}

#[test]
fn speed_bound_holds() {
    let mut g = GaussMarkovCurrent::new(Vector2::new(0.4, 0.0), 5.0, 0.5, 0.5, 3).unwrap();
    let mut hit = false;
    for _ in 0..10_000 {
        let c = g.sample(0.5);
        assert!(c.norm() <= 0.5 * (1.0 + 1e-12));
        hit |= c.norm() > 0.499;
    }
    assert!(hit, "the bound should be active at this intensity");
    let mut cur = Current::GaussMarkov(g);
    let a = cur.at();
    assert_eq!(cur.sample(0.0), a, "dt = 0 does not advance");
    assert_eq!(
        Current::Constant(Vector2::new(1.0, 2.0)).sample(1.0),
        Vector2::new(1.0, 2.0)
    );
    assert_eq!(Current::None.at(), Vector2::zeros());
}

/// The guidance's current observer: a vehicle of every preset asked to hold a point in a
/// constant current of 0.3·u_max (four directions) estimates it to within 2 % of its speed after
/// 20 observer time constants (2/ω each), lies along it and holds the point to within 5 cm.
/// (Its benefit shows on formations: `crates/sim/tests/current.rs`.)
#[test]
fn observer_estimates_a_constant_current_and_the_vehicle_holds_station() {
    for preset in Preset::ALL {
        let params = MarineParams::preset(preset);
        let u_max = params.limits.u_max;
        for k in 0..4 {
            let a = std::f64::consts::FRAC_PI_2 * k as f64 + 0.3;
            let current = 0.3 * u_max * Vector2::new(a.cos(), a.sin());
            let hold = |observer: f64| {
                let guidance = GuidanceParams {
                    current_observer: observer,
                    ..GuidanceParams::default()
                };
                let model = VehicleModel::Marine { params, guidance };
                let mut v = Vehicle::new(model, VehicleState::default()).unwrap();
                let (dt, t_end) = (0.01, 20.0 * 2.0 / 0.5);
                for _ in 0..(t_end / dt) as usize {
                    // Go-to-point at the turn-limited gain 0.5·r_max (the sim layer's rule).
                    let gain = 0.5 * params.limits.r_max;
                    v.step(-gain * v.position(), current, dt, Integrator::Rk4);
                }
                (
                    v.position().norm(),
                    v.controller().current_estimate(),
                    v.state.eta.z,
                )
            };
            let (off, estimate, psi) = hold(0.5);
            let err = (estimate - current).norm();
            assert!(
                err <= 0.02 * current.norm(),
                "{preset:?} {k}: estimate {estimate:?} vs {current:?}"
            );
            assert!(off < 0.05, "{preset:?} {k}: {off} m off the point");
            // Bow into the current, or stern into it (a vehicle below `reverse_below` may back
            // up into it): the hull lies along the current either way.
            let into = towfleet_dynamics::wrap_angle(psi - (-current.y).atan2(-current.x));
            let along = into.abs().min(std::f64::consts::PI - into.abs());
            assert!(
                along < 0.2,
                "{preset:?} {k}: heading {into} rad off the current"
            );
            let (_, none, _) = hold(0.0);
            assert_eq!(none, Vector2::zeros(), "the observer off estimates nothing");
        }
    }
}

/// The observer's weak-damping form (`OBSERVER_WEAK_DAMPING`) on vehicles made weak on one
/// axis, on both, or with quadratic damping (CyberShip II's inertia with damping slopes from
/// 0.005 to 0.3 1/s): from a start facing away from a point 10 m off, sent to it and held there
/// (go-to-point at the turn-limited gain, as above, 400 s at 0.01 s), the estimate stays
/// within 5 % of u_max in still water (measured: 0.0131 m/s, 4.4 %, at slopes of 0.005 1/s,
/// its transient while the vehicle turns about; at most 0.0009 m/s from 0.01 1/s on), and in
/// a 0.3·u_max cross current it ends within 5 % of the current (measured: at most 3.3 %).
/// With the standard gains 8 of these 20 checks failed, most with the estimate at its cap u_max.
#[test]
fn weakly_damped_vehicles_keep_a_bounded_estimate_and_find_the_current() {
    let base = MarineParams::preset(Preset::CyberShip2);
    let slopes = [
        (0.005, 0.005),
        (0.01, 0.1),
        (0.1, 0.01),
        (0.02, 0.2),
        (0.3, 0.03),
    ];
    let mut failed = Vec::new();
    for (a_u, a_v) in slopes {
        for quadratic in [[0.0; 3], [5.0, 20.0, 0.5]] {
            let params = MarineParams {
                d11: a_u * base.m11,
                d22: a_v * base.m22,
                quadratic,
                ..base
            };
            let u_max = params.limits.u_max;
            let model = VehicleModel::Marine {
                params,
                guidance: GuidanceParams::default(),
            };
            for current in [Vector2::zeros(), 0.3 * u_max * Vector2::new(0.0, 1.0)] {
                let mut v = Vehicle::new(
                    model,
                    VehicleState {
                        eta: nalgebra::Vector3::new(-10.0, 0.0, 3.0),
                        nu: nalgebra::Vector3::zeros(),
                    },
                )
                .expect("valid");
                let gain = 0.5 * params.limits.r_max;
                let mut worst: f64 = 0.0;
                for _ in 0..40_000 {
                    v.step(-gain * v.position(), current, 0.01, Integrator::Rk4);
                    let n = v.controller().current_estimate().norm();
                    worst = if n.is_nan() || n > worst { n } else { worst };
                }
                let what = format!("slopes ({a_u}, {a_v}) 1/s, quadratic {quadratic:?}");
                if current == Vector2::zeros() {
                    if worst.is_nan() || worst > 0.05 * u_max {
                        failed.push(format!("{what}: |V̂_c| reached {worst} m/s in still water"));
                    }
                } else {
                    let err = (v.controller().current_estimate() - current).norm();
                    if err.is_nan() || err > 0.05 * current.norm() {
                        failed.push(format!("{what}: estimate off by {err} m/s after 400 s"));
                    }
                }
            }
        }
    }
    assert!(failed.is_empty(), "{failed:#?}");
}
