//! Model identities (energy decay, Munk moment), parameter validation, presets, `wrap_angle`.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use std::f64::consts::PI;

use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use towfleet_dynamics::*;

fn any_preset() -> impl Strategy<Value = MarineParams> {
    prop::sample::select(Preset::ALL.to_vec()).prop_map(MarineParams::preset)
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    /// τ = 0, no current: ½νᵀMν never increases along RK4 steps. RK4 is not exactly
    /// dissipative; its per-step energy error is O(h⁵), so the allowed increase is
    /// E·(h/T)⁵ with T = min(m_ii/d_ii), the fastest time constant (a relative tolerance
    /// tied to step size; measured increases are zero: the dissipation dominates).
    #[test]
    fn kinetic_energy_never_increases(
        p in any_preset(),
        u in -2.0..2.0f64, v in -1.0..1.0f64, r in -1.5..1.5f64, psi in -PI..PI,
        quad in prop::array::uniform3(0.0..1.0f64),
        h in 0.001..0.1f64,
    ) {
        // Quadratic damping up to the linear one at 1 m/s (1 rad/s), scaled to the preset.
        let p = MarineParams { quadratic: [quad[0] * p.d11, quad[1] * p.d22, quad[2] * p.d33], ..p };
        // Power balance: dE/dt = νᵀMν̇ = −νᵀD(ν)ν exactly (C skew-symmetric), to round-off.
        let s0 = VehicleState { eta: Vector3::new(0.0, 0.0, psi), nu: Vector3::new(u, v, r) };
        let nu_dot = p.derivative(&s0, Vector3::zeros(), Vector2::zeros()).nu;
        let power = s0.nu.dot(&(p.mass_matrix() * nu_dot));
        let dissipation = s0.nu.dot(&p.damping_force(&s0.nu));
        prop_assert!((power + dissipation).abs() <= 1e-12 * (1.0 + dissipation.abs() + p.kinetic_energy(&s0.nu)));
        let t_fast = (p.m11 / p.d11).min(p.m22 / p.d22).min(p.m33 / p.d33);
        let mut s = VehicleState { eta: Vector3::new(0.0, 0.0, psi), nu: Vector3::new(u, v, r) };
        let mut e = p.kinetic_energy(&s.nu);
        for _ in 0..50 {
            s = rk4_step(&s, h, |x| p.derivative(x, Vector3::zeros(), Vector2::zeros()));
            let e_new = p.kinetic_energy(&s.nu);
            prop_assert!(e_new <= e * (1.0 + (h / t_fast).powi(5)), "E rose from {e} to {e_new}");
            e = e_new;
        }
    }

    /// The specialised marine RK4 (one `sin_cos`, stage headings by rotation) is the generic
    /// RK4 of `derivative` to rounding, with and without a current, at step sizes up to the
    /// rotation series' limit and beyond it (where it falls back to `sin_cos`).
    #[test]
    fn marine_rk4_matches_generic_rk4(
        p in any_preset(),
        u in -2.0..2.0f64, v in -1.0..1.0f64, r in -3.0..3.0f64, psi in -PI..PI,
        tu in -100.0..100.0f64, tr in -50.0..50.0f64,
        cx in -0.5..0.5f64, cy in -0.5..0.5f64, still in any::<bool>(),
        h in 0.001..0.2f64,
    ) {
        let s = VehicleState { eta: Vector3::new(3.0, -1.0, psi), nu: Vector3::new(u, v, r) };
        let tau = Vector3::new(tu, 0.0, tr);
        // Half the cases in still water (the fast path's own branch).
        let c = if still { Vector2::zeros() } else { Vector2::new(cx, cy) };
        let fast = p.rk4_step(&s, tau, c, h);
        let slow = rk4_step(&s, h, |x| p.derivative(x, tau, c));
        for i in 0..6 {
            let (a, b) = (fast.component(i), slow.component(i));
            prop_assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "component {i}: {a} vs {b}");
        }
    }

    /// `rotate_small` is (sin, cos) of ψ + δ to a few ulp, inside the series range and out.
    #[test]
    fn rotate_small_is_sin_cos_of_the_sum(psi in -4.0..4.0f64, delta in -0.2..0.2f64) {
        let (s, c) = rotate_small(psi.sin_cos(), psi, delta);
        let (s0, c0) = (psi + delta).sin_cos();
        prop_assert!((s - s0).abs() <= 4e-16 && (c - c0).abs() <= 4e-16, "{s} {c} vs {s0} {c0}");
    }

    /// The same within the shorter series' range (|δ| ≤ SMALLER_ANGLE, every step's increment
    /// at 0.01 s) and across its edge.
    #[test]
    fn rotate_small_is_sin_cos_of_the_sum_for_small_steps(
        psi in -4.0..4.0f64, delta in -0.014..0.014f64,
    ) {
        let (s, c) = rotate_small(psi.sin_cos(), psi, delta);
        let (s0, c0) = (psi + delta).sin_cos();
        prop_assert!((s - s0).abs() <= 4e-16 && (c - c0).abs() <= 4e-16, "{s} {c} vs {s0} {c0}");
    }

    /// The yaw row of derivative() is the paper's C matrix: m33 ṙ = (m11 − m22)uv − d33 r + τ_r,
    /// and the whole of M ν̇ equals −C(ν)ν − Dν + τ with C built entry by entry from eq. 2.
    #[test]
    fn yaw_equation_carries_munk_moment(
        p in any_preset(),
        u in -2.0..2.0f64, v in -1.0..1.0f64, r in -1.5..1.5f64, psi in -PI..PI,
        tu in -100.0..100.0f64, tr in -50.0..50.0f64,
    ) {
        let s = VehicleState { eta: Vector3::new(1.0, -2.0, psi), nu: Vector3::new(u, v, r) };
        let tau = Vector3::new(tu, 0.0, tr);
        let d = p.derivative(&s, tau, Vector2::zeros());
        let munk = (p.m11 - p.m22) * u * v;
        let scale = 1.0 + munk.abs() + (p.d33 * r).abs() + tr.abs();
        prop_assert!((p.m33 * d.nu.z - (munk - p.d33 * r + tr)).abs() <= 1e-12 * scale);
        let c = nalgebra::Matrix3::new(
            0.0, 0.0, -p.m22 * v,
            0.0, 0.0, p.m11 * u,
            p.m22 * v, -p.m11 * u, 0.0,
        );
        let dm = nalgebra::Matrix3::from_diagonal(&Vector3::new(p.d11, p.d22, p.d33));
        let rhs = -c * s.nu - dm * s.nu + tau;
        let lhs = p.mass_matrix() * d.nu;
        prop_assert!((lhs - rhs).amax() <= 1e-12 * (1.0 + rhs.amax()));
        // Kinematics, eq. 1.
        let eta_dot = Vector3::new(psi.cos() * u - psi.sin() * v, psi.sin() * u + psi.cos() * v, r);
        prop_assert!((d.eta - eta_dot).amax() <= 1e-14 * (1.0 + eta_dot.amax()));
        // C is skew-symmetric.
        prop_assert_eq!(c + c.transpose(), nalgebra::Matrix3::zeros());
    }

    /// wrap_angle lands in (−π, π] and differs from the input by a multiple of 2π.
    #[test]
    fn wrap_angle_range(a in -1e4..1e4f64) {
        let w = wrap_angle(a);
        prop_assert!(w > -PI && w <= PI);
        let k = (a - w) / std::f64::consts::TAU;
        prop_assert!((k - k.round()).abs() < 1e-9);
    }
}

/// The cached (sin ψ, cos ψ) of a vehicle is that of its current heading, also after the
/// state is edited by hand between steps (the cache is keyed by the heading's bits).
#[test]
fn heading_trig_cache_follows_state_edits() {
    for model in [
        VehicleModel::Marine {
            params: MarineParams::preset(Preset::PaperDefault),
            guidance: GuidanceParams::default(),
        },
        VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 }),
    ] {
        let mut v = Vehicle::new(model, VehicleState::at_rest(0.0, 0.0, 0.3)).unwrap();
        for k in 0..50 {
            v.step(
                Vector2::new(0.5, 0.4),
                Vector2::new(0.05, 0.0),
                0.05,
                Integrator::Rk4,
            );
            if k == 20 {
                v.state.eta.z = -2.0;
            }
            let (s, c) = v.heading_sin_cos();
            let (s0, c0) = v.state.eta.z.sin_cos();
            assert!(
                (s - s0).abs() < 1.3e-14 && (c - c0).abs() < 1.3e-14,
                "step {k}"
            );
            let g = v.ground_velocity() - v.state.ground_velocity();
            assert!(g.norm() < 1e-14, "step {k}: ground velocity off by {g}");
        }
    }
}

/// Along 20,000 steps of a marine vehicle turning at its full yaw rate and wrapping through
/// ±π many times, the cached (sin ψ, cos ψ), rotated step by step and re-anchored every
/// `TRIG_REFRESH_STEPS`, stays within its documented 1.3e-14 of `sin_cos(ψ)`.
#[test]
fn rotated_heading_trig_stays_within_its_bound() {
    let model = VehicleModel::Marine {
        params: MarineParams::preset(Preset::PaperDefault),
        guidance: GuidanceParams::default(),
    };
    let mut v = Vehicle::new(model, VehicleState::at_rest(0.0, 0.0, 0.3)).unwrap();
    let mut worst = 0.0f64;
    for k in 0..20_000 {
        // A desired velocity a quarter-turn ahead of the bow: the vehicle turns all the time.
        let a = v.state.eta.z + std::f64::consts::FRAC_PI_2;
        v.step(
            0.8 * Vector2::new(a.cos(), a.sin()),
            Vector2::zeros(),
            0.01,
            Integrator::Rk4,
        );
        let (s, c) = v.heading_sin_cos();
        let (s0, c0) = v.state.eta.z.sin_cos();
        worst = worst.max((s - s0).abs()).max((c - c0).abs());
        assert!(worst < 1.3e-14, "step {k}: off by {worst:e}");
    }
    assert!(v.state.nu.z.abs() > 0.1, "the vehicle must be turning");
}

#[test]
fn wrap_angle_boundaries() {
    assert_eq!(wrap_angle(PI), PI);
    assert_eq!(wrap_angle(-PI), PI);
    assert_eq!(wrap_angle(0.0), 0.0);
    assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
    assert!((wrap_angle(-190f64.to_radians()) - 170f64.to_radians()).abs() < 1e-12);
    assert!(wrap_angle(f64::NAN).is_nan());
    assert!(wrap_angle(f64::INFINITY).is_nan());
}

/// A constant current, τ = 0: the vehicle ends up drifting with the water (ν_r → 0), so its
/// ground velocity tends to V_c, whatever its heading.
#[test]
fn vehicle_drifts_with_constant_current() {
    let p = MarineParams::preset(Preset::SmallAuv);
    let vc = Vector2::new(0.3, -0.2);
    let mut s = VehicleState::at_rest(0.0, 0.0, 0.7);
    for _ in 0..20_000 {
        s = rk4_step(&s, 0.01, |x| p.derivative(x, Vector3::zeros(), vc));
    }
    assert!(
        (s.ground_velocity() - vc).norm() < 1e-6,
        "{:?}",
        s.ground_velocity()
    );
}

fn invalid_field(p: MarineParams) -> &'static str {
    match p.validate() {
        Err(DynamicsError::InvalidParameter { field, .. }) => field,
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

#[test]
fn validation_names_each_field() {
    let ok = MarineParams::preset(Preset::PaperDefault);
    assert_eq!(ok.validate(), Ok(()));
    let check = |f: &dyn Fn(&mut MarineParams), expected: &str| {
        let mut p = ok;
        f(&mut p);
        assert_eq!(invalid_field(p), expected);
    };
    check(&|p| p.m11 = 0.0, "m11");
    check(&|p| p.m22 = -1.0, "m22");
    check(&|p| p.m33 = f64::NAN, "m33");
    check(&|p| p.d11 = -0.1, "d11");
    check(&|p| p.d22 = f64::INFINITY, "d22");
    check(&|p| p.d33 = -1.0, "d33");
    check(&|p| p.quadratic[0] = -1.0, "d_uu");
    check(&|p| p.quadratic[1] = f64::NAN, "d_vv");
    check(&|p| p.quadratic[2] = -2.0, "d_rr");
    check(&|p| p.limits.u_max = 0.0, "limits.u_max");
    check(&|p| p.limits.v_max = -1.0, "limits.v_max");
    check(&|p| p.limits.r_max = f64::NAN, "limits.r_max");
    check(&|p| p.limits.tau_u_max = 0.0, "limits.tau_u_max");
    check(&|p| p.limits.tau_r_max = -5.0, "limits.tau_r_max");
    // Zero damping is allowed (an undamped model is valid physics).
    let mut p = ok;
    p.d11 = 0.0;
    assert_eq!(p.validate(), Ok(()));
}

#[test]
fn validation_error_carries_value_and_reason() {
    let mut p = MarineParams::preset(Preset::SmallAuv);
    p.m22 = -3.0;
    assert_eq!(
        p.validate(),
        Err(DynamicsError::InvalidParameter {
            field: "m22",
            value: -3.0,
            reason: "must be positive"
        })
    );
    let msg = p.validate().unwrap_err().to_string();
    assert!(msg.contains("m22") && msg.contains("-3"), "{msg}");
}

#[test]
fn other_validations_name_fields() {
    let field = |r: Result<(), DynamicsError>| match r {
        Err(DynamicsError::InvalidParameter { field, .. }) => field,
        other => panic!("{other:?}"),
    };
    assert_eq!(
        field(KinematicParams { speed_max: 0.0 }.validate()),
        "speed_max"
    );
    let g = GuidanceParams {
        heading_gain: -1.0,
        ..Default::default()
    };
    assert_eq!(field(g.validate()), "guidance.heading_gain");
    let dp = DormandPrince45 {
        rtol: 0.0,
        ..Default::default()
    };
    assert_eq!(field(dp.validate()), "rtol");
    let dp = DormandPrince45 {
        h_min: 1.0,
        h_max: 0.5,
        ..Default::default()
    };
    assert_eq!(field(dp.validate()), "h_max");
    let gm = GaussMarkovCurrent::new(Vector2::zeros(), 0.0, 0.1, 1.0, 1);
    assert_eq!(field(gm.map(|_| ())), "current.time_constant");
    let gm = GaussMarkovCurrent::new(Vector2::new(2.0, 0.0), 10.0, 0.1, 1.0, 1);
    assert_eq!(field(gm.map(|_| ())), "current.speed_max");
    let s = VehicleState {
        eta: Vector3::new(f64::NAN, 0.0, 0.0),
        nu: Vector3::zeros(),
    };
    let v = Vehicle::new(
        VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 }),
        s,
    );
    assert_eq!(field(v.map(|_| ())), "state.eta.x");
}

#[test]
fn every_preset_is_valid_and_round_trips_its_name() {
    for p in Preset::ALL {
        assert_eq!(MarineParams::preset(p).validate(), Ok(()), "{p}");
        assert_eq!(p.name().parse::<Preset>(), Ok(p));
    }
    assert_eq!(
        Preset::ALL.map(Preset::name),
        ["cybership2", "small_auv", "towfish", "paper_default"]
    );
}

#[test]
fn unknown_preset_lists_valid_names() {
    let err = "cybership".parse::<Preset>().unwrap_err();
    assert!(matches!(&err, DynamicsError::UnknownPreset { name, .. } if name == "cybership"));
    let msg = err.to_string();
    for n in PRESET_NAMES {
        assert!(msg.contains(n), "{msg}");
    }
}

#[test]
fn paper_default_reaches_one_metre_per_second_at_steady_state() {
    let p = MarineParams::preset(Preset::PaperDefault);
    assert_eq!(p.limits.u_max, 1.0);
    // The force limit must hold 1 m/s against damping with margin for acceleration.
    assert!(p.limits.tau_u_max > p.steady_surge_force(p.limits.u_max));
    assert!(p.limits.tau_r_max > p.d33 * p.limits.r_max);
    for pr in Preset::ALL {
        let p = MarineParams::preset(pr);
        assert!(
            p.limits.tau_u_max > p.steady_surge_force(p.limits.u_max),
            "{pr}"
        );
    }
}

#[test]
fn saturation_clips_and_zeroes_sway() {
    let l = MarineParams::preset(Preset::PaperDefault).limits;
    let t = l.saturate_force(Vector3::new(1e6, 5.0, -1e6));
    assert_eq!(t, Vector3::new(l.tau_u_max, 0.0, -l.tau_r_max));
    assert_eq!(
        l.saturate_force(Vector3::new(f64::NAN, 0.0, 1.0)),
        Vector3::new(0.0, 0.0, 1.0)
    );
    assert_eq!(
        l.velocity_excess(&Vector3::new(0.5, 0.7, 0.0), 0.0),
        Some((Axis::Sway, 0.7))
    );
    assert_eq!(l.velocity_excess(&Vector3::new(0.5, 0.1, 0.0), 0.0), None);
}

#[test]
fn an_external_force_accelerates_the_vehicle_by_f_over_m_in_its_body_axes() {
    // At rest, asked to stay (the guidance gives τ = 0 at rest), a 10 N earth-frame force:
    // after one short step ν ≈ dt·R(ψ)ᵀF/M (eq. 2 with the force added to τ).
    let params = MarineParams::preset(Preset::PaperDefault);
    let model = VehicleModel::Marine {
        params,
        guidance: GuidanceParams::default(),
    };
    let dt = 1e-4;
    for (psi, force, expected) in [
        (0.0, Vector2::new(10.0, 0.0), (10.0 / params.m11, 0.0)),
        (0.0, Vector2::new(0.0, 10.0), (0.0, 10.0 / params.m22)),
        // Heading north (y): an eastward (x) force points to the vehicle's right, −y body
        // in this x-east, y-north frame with ψ counter-clockwise: v̇ = −F/m22.
        (
            std::f64::consts::FRAC_PI_2,
            Vector2::new(10.0, 0.0),
            (0.0, -10.0 / params.m22),
        ),
    ] {
        let mut v = Vehicle::new(model, VehicleState::at_rest(0.0, 0.0, psi)).unwrap();
        v.set_external_force(force);
        v.step(Vector2::zeros(), Vector2::zeros(), dt, Integrator::Rk4);
        let (u, w) = (v.state.nu.x / dt, v.state.nu.y / dt);
        assert!(
            (u - expected.0).abs() < 1e-6,
            "psi {psi}: u̇ {u} against {}",
            expected.0
        );
        assert!(
            (w - expected.1).abs() < 1e-6,
            "psi {psi}: v̇ {w} against {}",
            expected.1
        );
        // The control force reported is the guidance's own, not the cable's.
        assert_eq!(v.last_force().x, 0.0);
    }
    // Without a force the step is the one it always was, bit for bit.
    let mut a = Vehicle::new(model, VehicleState::at_rest(0.0, 0.0, 0.3)).unwrap();
    let mut b = a;
    b.set_external_force(Vector2::zeros());
    for _ in 0..100 {
        a.step(
            Vector2::new(0.5, 0.2),
            Vector2::zeros(),
            0.02,
            Integrator::Rk4,
        );
        b.step(
            Vector2::new(0.5, 0.2),
            Vector2::zeros(),
            0.02,
            Integrator::Rk4,
        );
    }
    assert_eq!(a, b);
}
