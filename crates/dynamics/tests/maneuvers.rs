//! Turning circle against the solved steady turn (every preset), zig-zag and force schedules.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use nalgebra::{Matrix3, Vector2, Vector3};
use towfleet_dynamics::*;

/// Kåsa algebraic circle fit: least squares of x² + y² + D x + E y + F = 0.
fn fit_circle(points: &[Vector2<f64>]) -> (Vector2<f64>, f64) {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for p in points {
        let row = Vector3::new(p.x, p.y, 1.0);
        a += row * row.transpose();
        b -= row * (p.x * p.x + p.y * p.y);
    }
    let sol = a.lu().solve(&b).expect("well-posed fit");
    let c = Vector2::new(-sol.x / 2.0, -sol.y / 2.0);
    (c, (c.norm_squared() - sol.z).sqrt())
}

/// For each preset: constant τ = (0.5 τ̄_u, 0.3 τ̄_r) from rest until steady, then the radius
/// (circle fitted to the last full revolution) and ground speed (mean chord speed over it)
/// match `steady_turn` to within 1 %.
#[test]
fn turning_circle_matches_steady_turn_for_every_preset() {
    for preset in Preset::ALL {
        let p = MarineParams::preset(preset);
        let (tu, tr) = (0.5 * p.limits.tau_u_max, 0.3 * p.limits.tau_r_max);
        let st = steady_turn(&p, tu, tr).expect("steady turn");
        assert!(
            st.stable,
            "{preset}: chosen turn must be stable to be reachable"
        );
        let sched = turning_circle(tu, tr).unwrap();
        let (dt, duration) = (0.02, 600.0);
        let traj = simulate_open_loop(
            &p,
            VehicleState::at_rest(0.0, 0.0, 0.0),
            |t, _s| sched.at(t),
            &mut Current::None,
            dt,
            duration,
            Integrator::Rk4,
        )
        .unwrap();
        let period = std::f64::consts::TAU / st.r.abs();
        let k = (period / dt).ceil() as usize + 1;
        assert!(
            k < traj.states.len() / 4,
            "{preset}: need several revolutions"
        );
        let tail = &traj.states[traj.states.len() - k..];
        let points: Vec<Vector2<f64>> = tail.iter().map(|s| s.position()).collect();
        let (_, radius) = fit_circle(&points);
        let speed = points
            .windows(2)
            .map(|w| (w[1] - w[0]).norm() / dt)
            .sum::<f64>()
            / (k - 1) as f64;
        let last = tail.last().unwrap();
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        println!(
            "{preset}: tau ({tu}, {tr}) radius sim {radius:.5} model {:.5}; speed sim {speed:.5} model {:.5}",
            st.radius, st.speed
        );
        assert!(
            rel(radius, st.radius) < 0.01,
            "{preset}: radius {radius} vs {}",
            st.radius
        );
        assert!(
            rel(speed, st.speed) < 0.01,
            "{preset}: speed {speed} vs {}",
            st.speed
        );
        assert!((last.nu - Vector3::new(st.u, st.v, st.r)).amax() < 1e-3 * (1.0 + st.speed));
    }
}

/// The steady turn satisfies the model equations (ν̇ = 0) to round-off.
#[test]
fn steady_turn_solves_the_model() {
    for preset in Preset::ALL {
        let p = MarineParams {
            quadratic: [5.0, 10.0, 2.0],
            ..MarineParams::preset(preset)
        };
        for (fu, fr) in [(0.5, 0.3), (0.8, -0.5), (0.2, 0.1)] {
            let (tu, tr) = (fu * p.limits.tau_u_max, fr * p.limits.tau_r_max);
            let st = steady_turn(&p, tu, tr).expect("steady turn");
            let s = VehicleState {
                eta: Vector3::zeros(),
                nu: Vector3::new(st.u, st.v, st.r),
            };
            let d = p.derivative(&s, Vector3::new(tu, 0.0, tr), Vector2::zeros());
            assert!(d.nu.amax() < 1e-9, "{preset} ({fu}, {fr}): ν̇ = {:?}", d.nu);
            assert_eq!(st.r.signum(), tr.signum());
            assert!((st.radius - st.speed / st.r.abs()).abs() < 1e-12 * st.radius);
        }
    }
    // A straight course: infinite radius.
    let st = steady_turn(&MarineParams::preset(Preset::Towfish), 40.0, 0.0).unwrap();
    assert_eq!(st.radius, f64::INFINITY);
    assert!((st.u - 1.0).abs() < 1e-12);
}

#[test]
fn force_schedule_is_piecewise_constant() {
    let s = ForceSchedule::new(vec![(0.0, 10.0, 0.0), (5.0, 10.0, 2.0), (8.0, 0.0, -1.0)]).unwrap();
    assert_eq!(s.at(-1.0), Vector3::zeros());
    assert_eq!(s.at(0.0), Vector3::new(10.0, 0.0, 0.0));
    assert_eq!(s.at(4.999), Vector3::new(10.0, 0.0, 0.0));
    assert_eq!(s.at(5.0), Vector3::new(10.0, 0.0, 2.0));
    assert_eq!(s.at(100.0), Vector3::new(0.0, 0.0, -1.0));
    let bad = ForceSchedule::new(vec![(1.0, 0.0, 0.0), (1.0, 0.0, 0.0)]);
    assert!(matches!(
        bad,
        Err(DynamicsError::InvalidParameter {
            field: "schedule.t_start",
            ..
        })
    ));
}

/// 20°/20° zig-zag: the moment switches each time the heading change reaches ±20°, and the
/// heading overshoots the switch angle but stays bounded (never turns through a full circle).
#[test]
fn zigzag_switches_on_heading() {
    let p = MarineParams::preset(Preset::Towfish);
    let mut zz = zigzag(40.0, 20.0, 20.0);
    let mut last_sign = 1.0;
    let mut switches_seen = 0;
    let traj = simulate_open_loop(
        &p,
        VehicleState {
            eta: Vector3::new(0.0, 0.0, 3.0),
            nu: Vector3::new(1.0, 0.0, 0.0),
        },
        |_t, s| zz.force(s),
        &mut Current::None,
        0.02,
        120.0,
        Integrator::Rk4,
    )
    .unwrap();
    let mut max_dev: f64 = 0.0;
    for (s, f) in traj.states.iter().zip(&traj.forces) {
        let dpsi = wrap_angle(s.eta.z - 3.0);
        max_dev = max_dev.max(dpsi.abs());
        if f.z.signum() != last_sign {
            // A switch happens only at the heading threshold.
            assert!(dpsi.abs() >= 20f64.to_radians() - 1e-9, "switch at {dpsi}");
            last_sign = f.z.signum();
            switches_seen += 1;
        }
    }
    assert!(switches_seen >= 4, "only {switches_seen} switches");
    assert!(
        max_dev > 20f64.to_radians() && max_dev < 60f64.to_radians(),
        "overshoot {max_dev}"
    );
}
