//! Guidance to force: surge tracking, the ±π wrap, force bounds, heading hold, kinematic agents.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use towfleet_dynamics::*;

fn marine(preset: Preset, s: VehicleState) -> Vehicle {
    let model = VehicleModel::Marine {
        params: MarineParams::preset(preset),
        guidance: GuidanceParams::default(),
    };
    Vehicle::new(model, s).unwrap()
}

/// PaperDefault from rest, v_d = (1, 0): |u − 1| < 0.05 within 3 s (measured 2.3 s) and stays there, with no
/// overshoot above 1.05 m/s and the heading kept at 0.
#[test]
fn paper_default_reaches_one_metre_per_second() {
    let mut v = marine(Preset::PaperDefault, VehicleState::default());
    let dt = 0.05;
    let mut reached = None;
    for k in 1..=1200 {
        v.step(
            Vector2::new(1.0, 0.0),
            Vector2::zeros(),
            dt,
            Integrator::Rk4,
        );
        let t = k as f64 * dt;
        let u = v.state.nu.x;
        assert!(u < 1.05, "overshoot {u} at {t}");
        if (u - 1.0).abs() < 0.05 {
            reached.get_or_insert(t);
        } else {
            assert!(reached.is_none(), "left the band at {t}: u = {u}");
        }
    }
    let t = reached.expect("reaches 1 m/s");
    println!("reached |u - 1| < 0.05 at t = {t} s");
    assert!(t <= 3.0, "took {t} s");
    assert!(
        (v.state.nu.x - 1.0).abs() < 1e-3,
        "final u {}",
        v.state.nu.x
    );
    assert!(v.state.eta.z.abs() < 1e-9 && v.state.nu.y.abs() < 1e-9);
}

/// ψ = 170°, desired −170°: the short way is +20° through 180°. r must be positive until ψ
/// crosses ±180°, and ψ never gets near 0 (the long way would sweep through it). The bound is
/// |ψ| > 135°: with sideslip compensation the heading overshoots the course by the sideslip
/// angle during the turn (about 10° here), which is not the long way.
#[test]
fn heading_control_turns_the_short_way_across_pi() {
    for preset in [Preset::PaperDefault, Preset::Towfish, Preset::CyberShip2] {
        let psi0 = 170f64.to_radians();
        let mut v = marine(preset, VehicleState::at_rest(0.0, 0.0, psi0));
        let target = -170f64.to_radians();
        let vd = Vector2::new(target.cos(), target.sin()) * 0.5 * v.max_speed();
        let mut crossed = false;
        // 60 s: CyberShip II's sway decays slowly (d22/m22 ≈ 0.03 1/s), and at half its u_max the
        // sideslip compensation is only partly faded in, so its heading takes over 40 s to come
        // within 1° of the course.
        for _ in 0..3000 {
            v.step(vd, Vector2::zeros(), 0.02, Integrator::Rk4);
            let psi = v.state.eta.z;
            assert!(
                psi.abs() > 135f64.to_radians(),
                "{preset}: ψ = {psi} went the long way"
            );
            crossed |= psi < 0.0;
            if !crossed {
                assert!(
                    v.state.nu.z >= 0.0,
                    "{preset}: r = {} before crossing",
                    v.state.nu.z
                );
            }
        }
        assert!(crossed, "{preset}: never crossed ±π");
        assert!(
            wrap_angle(v.state.eta.z - target).abs() < 1f64.to_radians(),
            "{preset}: ψ = {}",
            v.state.eta.z
        );
    }
}

#[test]
fn reference_reduces_surge_with_heading_error() {
    let c = GuidanceController::new(GuidanceParams::default());
    let s = VehicleState::at_rest(0.0, 0.0, 0.0);
    let (u, psi) = c.reference(Vector2::new(1.0, 0.0), &s, 1.0);
    assert_eq!((u, psi), (1.0, 0.0));
    // u_d = |v_d| cos³(e_ψ) (GuidanceParams::heading_slowdown = 3).
    let (u, psi) = c.reference(Vector2::new(1.0, 1.0), &s, 1.0);
    assert!(
        (u - 2f64.sqrt() * (PI / 4.0).cos().powi(3)).abs() < 1e-12
            && (psi - PI / 4.0).abs() < 1e-15
    );
    let (u, _) = c.reference(Vector2::new(-1.0, 0.1), &s, 1.0);
    assert_eq!(u, 0.0, "turn on the spot when pointing away at speed");
    // Slow and behind (|v_d| < reverse_below = 0.3 m/s): back up, bow kept on the line.
    let (u, psi) = c.reference(Vector2::new(-0.2, 0.0), &s, 1.0);
    assert!(
        (u + 0.2).abs() < 1e-12 && psi.abs() < 1e-12,
        "reverse: u = {u}, ψ = {psi}"
    );
    // Below hover_speed·u_max = 0.005 m/s: hold the heading, creep along it.
    let (u, psi) = c.reference(Vector2::new(0.003, 0.003), &s, 1.0);
    assert!((u - 0.003).abs() < 1e-15 && psi == 0.0);
    // The thresholds scale with u_max: |v_d| = 0.0042 m/s is below a 2 m/s vehicle's hover
    // speed (0.01 m/s) and above a 0.3 m/s vessel's (0.0015 m/s), which steers onto it.
    let (_, psi) = c.reference(Vector2::new(0.003, 0.003), &s, 2.0);
    assert!(psi == 0.0);
    let (_, psi) = c.reference(Vector2::new(0.003, 0.003), &s, 0.3);
    assert!((psi - PI / 4.0).abs() < 1e-12, "ψ_d = {psi}");
}

/// Below the speed threshold the heading reference is held: a tiny noisy v_d does not spin the
/// vehicle.
#[test]
fn tiny_desired_velocity_holds_heading() {
    let mut v = marine(Preset::PaperDefault, VehicleState::at_rest(0.0, 0.0, 0.5));
    for k in 0..400 {
        let noise = Vector2::new((k as f64 * 1.7).sin(), (k as f64 * 2.3).cos()) * 1e-4;
        v.step(noise, Vector2::zeros(), 0.05, Integrator::Rk4);
    }
    assert!(
        (v.state.eta.z - 0.5).abs() < 1e-9,
        "ψ drifted to {}",
        v.state.eta.z
    );
    assert!(v.position().norm() < 1e-9);
    // After a real command, the held heading is the last commanded one.
    for _ in 0..400 {
        v.step(
            Vector2::new(0.0, 1.0),
            Vector2::zeros(),
            0.05,
            Integrator::Rk4,
        );
    }
    for _ in 0..400 {
        v.step(Vector2::zeros(), Vector2::zeros(), 0.05, Integrator::Rk4);
    }
    assert!(
        (v.state.eta.z - PI / 2.0).abs() < 1e-2,
        "ψ = {}",
        v.state.eta.z
    );
    assert!(v.state.nu.x.abs() < 1e-2);
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    /// The references equal the module docs' formulas written out with atan2 and cos:
    /// ψ_d = wrap(atan2(v_d) − β), β = atan2(w·v, u) with w = clamp((u − m)/m, 0, 1), m =
    /// sideslip_min_surge·u_max (u_max = 1 here), e = wrap(ψ_d − ψ),
    /// u_d = |v_d|·max(0, cos e)³, or, below `reverse_below` with the goal behind,
    /// u_d = −|v_d|·(−cos e)³ with ψ_d turned by π.
    #[test]
    fn reference_matches_the_documented_formulas(
        speed in 0.03..2.0f64, dir in -PI..PI, psi in -PI..PI,
        u in -0.5..1.5f64, v in -0.5..0.5f64,
    ) {
        let c = GuidanceController::new(GuidanceParams::default());
        let s = VehicleState { eta: Vector3::new(0.0, 0.0, psi), nu: Vector3::new(u, v, 0.0) };
        let vd = Vector2::new(speed * dir.cos(), speed * dir.sin());
        let (u_d, psi_d) = c.reference(vd, &s, 1.0);
        let m = GuidanceParams::default().sideslip_min_surge;
        let w = ((u - m) / m).clamp(0.0, 1.0);
        let beta = if w > 0.0 { (w * v).atan2(u) } else { 0.0 };
        let mut want_psi = wrap_angle(vd.y.atan2(vd.x) - beta);
        let ce = wrap_angle(want_psi - psi).cos();
        let want_u = if ce < 0.0 && speed < GuidanceParams::default().reverse_below {
            want_psi = wrap_angle(want_psi + PI);
            -speed * (-ce).powi(3)
        } else {
            speed * ce.max(0.0).powi(3)
        };
        prop_assert!((u_d - want_u).abs() < 1e-12, "u_d {u_d} vs {want_u}");
        prop_assert!(wrap_angle(psi_d - want_psi).abs() < 1e-12, "psi_d {psi_d} vs {want_psi}");
    }

    /// Whatever the state and command, τ respects Assumption 1's bounds and has no sway part.
    #[test]
    fn force_never_exceeds_limits(
        preset in prop::sample::select(Preset::ALL.to_vec()),
        u in -3.0..3.0f64, v in -2.0..2.0f64, r in -3.0..3.0f64, psi in -10.0..10.0f64,
        vx in -5.0..5.0f64, vy in -5.0..5.0f64, dt in 0.001..0.5f64,
    ) {
        let p = MarineParams::preset(preset);
        let mut c = GuidanceController::new(GuidanceParams::default());
        let s = VehicleState { eta: Vector3::new(0.0, 0.0, psi), nu: Vector3::new(u, v, r) };
        for _ in 0..5 {
            let tau = c.force(&p, &s, Vector2::new(vx, vy), dt);
            prop_assert!(tau.x.abs() <= p.limits.tau_u_max);
            prop_assert!(tau.z.abs() <= p.limits.tau_r_max);
            prop_assert_eq!(tau.y, 0.0);
        }
    }

    /// Closed loop from random states under random commands: τ stays bounded along the run,
    /// the state stays finite, and u never exceeds u_max by more than 5 % (a transient).
    #[test]
    fn closed_loop_stays_bounded(
        u in -0.5..1.0f64, r in -0.5..0.5f64, psi in -PI..PI, heading in -PI..PI, frac in 0.0..1.5f64,
    ) {
        let mut veh = marine(Preset::PaperDefault, VehicleState { eta: Vector3::new(0.0, 0.0, psi), nu: Vector3::new(u, 0.0, r) });
        let vd = Vector2::new(heading.cos(), heading.sin()) * frac;
        let lim = MarineParams::preset(Preset::PaperDefault).limits;
        for _ in 0..400 {
            veh.step(vd, Vector2::zeros(), 0.05, Integrator::Rk4);
            let t = veh.last_force();
            prop_assert!(t.x.abs() <= lim.tau_u_max && t.z.abs() <= lim.tau_r_max);
            prop_assert!(veh.is_finite());
            prop_assert!(veh.state.nu.x <= lim.u_max * 1.05, "u = {}", veh.state.nu.x);
        }
    }
}

#[test]
fn kinematic_vehicle_is_speed_capped_and_points_along_motion() {
    let model = VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 });
    let mut v = Vehicle::new(model, VehicleState::default()).unwrap();
    v.step(
        Vector2::new(3.0, 4.0),
        Vector2::zeros(),
        0.5,
        Integrator::Rk4,
    );
    assert!((v.position() - Vector2::new(0.3, 0.4)).norm() < 1e-15);
    assert!((v.state.eta.z - 4f64.atan2(3.0)).abs() < 1e-15);
    assert!((v.state.nu.xy() - Vector2::new(1.0, 0.0)).norm() < 1e-15);
    assert_eq!(v.max_speed(), 1.0);
    assert_eq!(v.last_force(), Vector3::zeros());
    // Zero command keeps the heading; a current carries the vehicle.
    let psi = v.state.eta.z;
    v.step(
        Vector2::zeros(),
        Vector2::new(0.2, 0.0),
        1.0,
        Integrator::Euler,
    );
    assert_eq!(v.state.eta.z, psi);
    assert!((v.position() - Vector2::new(0.5, 0.4)).norm() < 1e-15);
}

#[test]
fn step_ignores_bad_input_without_panicking() {
    let mut v = marine(Preset::PaperDefault, VehicleState::default());
    let before = v.state;
    v.step(
        Vector2::new(1.0, 0.0),
        Vector2::zeros(),
        -1.0,
        Integrator::Rk4,
    );
    v.step(
        Vector2::new(1.0, 0.0),
        Vector2::zeros(),
        f64::NAN,
        Integrator::Rk4,
    );
    assert_eq!(v.state, before);
    v.step(
        Vector2::new(f64::NAN, 0.0),
        Vector2::new(f64::INFINITY, 0.0),
        0.1,
        Integrator::Rk4,
    );
    assert!(v.is_finite());
    assert!(v.position().norm() < 1e-12);
}

/// The gains are the model's, read every step: a vehicle whose model's guidance is edited after
/// it was built steps bit for bit as one built with the edited gains, and differently from one
/// left with the old gains.
#[test]
fn edited_guidance_gains_take_effect_on_the_next_step() {
    let params = MarineParams::preset(Preset::PaperDefault);
    let edited = GuidanceParams {
        surge_gain: 0.7,
        heading_gain: 0.4,
        current_observer: 1.5,
        ..GuidanceParams::default()
    };
    let build = |guidance| {
        Vehicle::new(
            VehicleModel::Marine { params, guidance },
            VehicleState::at_rest(0.0, 0.0, 0.3),
        )
        .unwrap()
    };
    let (mut changed, mut reference, mut old) = (
        build(GuidanceParams::default()),
        build(edited),
        build(GuidanceParams::default()),
    );
    changed.model = VehicleModel::Marine {
        params,
        guidance: edited,
    };
    let current = Vector2::new(0.1, -0.05);
    for _ in 0..200 {
        for v in [&mut changed, &mut reference, &mut old] {
            v.step(Vector2::new(0.6, 0.8), current, 0.05, Integrator::Rk4);
        }
    }
    assert_eq!(changed.state, reference.state);
    assert_eq!(
        changed.controller().current_estimate(),
        reference.controller().current_estimate()
    );
    assert_ne!(changed.state, old.state);
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::Off)),
        ..ProptestConfig::default()
    })]

    /// `Vehicle::brake_turn_time` is an upper bound of α / r_max, within π/2 times it, for
    /// α the angle between the heading's line and the velocity through the water, computed
    /// here with `atan2` from the earth-frame vectors (a current and a heading of any sign).
    #[test]
    fn brake_turn_time_bounds_the_turn_onto_the_motion(
        psi in -PI..PI,
        u in -2.0f64..2.0,
        v in -2.0f64..2.0,
        cx in -0.5f64..0.5,
        cy in -0.5f64..0.5,
    ) {
        let mut veh = marine(Preset::Towfish, VehicleState::at_rest(0.0, 0.0, psi));
        veh.state.nu = Vector3::new(u, v, 0.0);
        let current = Vector2::new(cx, cy);
        let w = veh.ground_velocity() - current;
        prop_assume!(w.norm() > 1e-6);
        let h = Vector2::new(psi.cos(), psi.sin());
        let along = h.dot(&w).abs();
        let across = (h.x * w.y - h.y * w.x).abs();
        let alpha = across.atan2(along);
        let r_max = MarineParams::preset(Preset::Towfish).limits.r_max;
        let t = veh.brake_turn_time(current);
        prop_assert!(t >= alpha / r_max * (1.0 - 1e-9) - 1e-12, "{t} < {}", alpha / r_max);
        prop_assert!(t <= FRAC_PI_2 * alpha / r_max + 1e-12, "{t} > π/2·{}", alpha / r_max);
    }
}

/// A kinematic vehicle, and a marine one at rest in the water (carried by the current at its
/// speed), have nothing to turn for.
#[test]
fn no_brake_turn_without_motion_through_the_water() {
    let k = Vehicle::new(
        VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 }),
        VehicleState::at_rest(0.0, 0.0, 0.3),
    )
    .unwrap();
    assert_eq!(k.brake_turn_time(Vector2::new(0.3, 0.1)), 0.0);
    let mut m = marine(Preset::PaperDefault, VehicleState::at_rest(0.0, 0.0, 0.0));
    m.state.nu = Vector3::new(0.3, 0.0, 0.0);
    assert_eq!(m.brake_turn_time(Vector2::new(0.3, 0.0)), 0.0);
}
