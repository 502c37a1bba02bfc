//! Properties of the built-in potentials: `ψ = ∇P` (finite differences), `P ≥ 0`, the sector /
//! passivity conditions around eq. (29), and the bound and curl-freeness of the bounded variant.
//!
//! Case counts: `PROPTEST_CASES` if set, else 256.

use nalgebra::{SVector, Vector2, Vector3};
use proptest::prelude::*;
use towfleet_graph::{
    BoundedPotential, DisplacementPotential, DistancePotential, Graph, GraphError, LinkId,
    Potential,
};

fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(256);
    ProptestConfig::with_cases(cases)
}

const K: LinkId = LinkId(0);

/// `|ψ_b| = max · s/√(1 + s²)` is `< max` exactly; in floating point the ratio rounds to 1
/// for large `s` and the product may round up by an ulp or two.
const BOUND_ROUNDING: f64 = 1.0 + 4.0 * f64::EPSILON;

fn vec3() -> impl Strategy<Value = Vector3<f64>> {
    prop::array::uniform3(-10.0..10.0f64).prop_map(Vector3::from)
}

fn vec2() -> impl Strategy<Value = Vector2<f64>> {
    prop::array::uniform2(-10.0..10.0f64).prop_map(Vector2::from)
}

/// Central-difference gradient of `value` (step `h = 1e-5 (1 + |z|)`).
fn fd_gradient<const P: usize>(pot: &impl Potential<P>, z: &SVector<f64, P>) -> SVector<f64, P> {
    let h = 1e-5 * (1.0 + z.norm());
    SVector::from_fn(|i, _| {
        let mut e = SVector::<f64, P>::zeros();
        e[i] = h;
        (pot.value(K, &(z + e)) - pot.value(K, &(z - e))) / (2.0 * h)
    })
}

/// `ψ = ∇P` to finite-difference accuracy. With `|z| ≤ 20`, `|P| ≤ 2e5`: rounding in the
/// difference is below `1e-16 · P / h ≈ 1e-6`, truncation `h² |P'''| ≲ 1e-7`; an error in a
/// factor of `ψ` or `P` would be of order `|ψ|`.
fn assert_gradient<const P: usize>(
    pot: &impl Potential<P>,
    z: &SVector<f64, P>,
) -> Result<(), TestCaseError> {
    let psi = pot.psi(K, z);
    let fd = fd_gradient(pot, z);
    let scale = 1.0 + psi.norm() + pot.value(K, z).abs();
    prop_assert!(
        (psi - fd).norm() <= 2e-6 * scale,
        "psi {psi:?} vs fd {fd:?} at {z:?}"
    );
    prop_assert!(pot.value(K, z) >= 0.0);
    Ok(())
}

/// 2-D curl `∂ψ_y/∂x − ∂ψ_x/∂y` by central differences, and the Jacobian scale.
///
/// Step `h = 1e-7 (1 + |z|)`: the bounded field turns over within `max / |∇ψ|`, which can be a
/// few mm here, so truncation needs a small step; rounding stays below `ε |ψ| / h ≈ 1e-8`.
fn curl(pot: &impl Potential<2>, z: &Vector2<f64>) -> (f64, f64) {
    let h = 1e-7 * (1.0 + z.norm());
    let (ex, ey) = (Vector2::new(h, 0.0), Vector2::new(0.0, h));
    let dx = (pot.psi(K, &(z + ex)) - pot.psi(K, &(z - ex))) / (2.0 * h);
    let dy = (pot.psi(K, &(z + ey)) - pot.psi(K, &(z - ey))) / (2.0 * h);
    (dx.y - dy.x, dx.norm() + dy.norm())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn displacement_potential(z in vec3(), zd in vec3(), gain in 0.0..5.0f64, max in 0.1..5.0f64) {
        let pot = DisplacementPotential::new(vec![zd], gain).expect("valid");
        assert_gradient(&pot, &z)?;
        let psi = pot.psi(K, &z);
        // Sector condition in the target's coordinates: (z − z^d)·ψ = K |z − z^d|² ≥ 0.
        prop_assert!((z - zd).dot(&psi) >= 0.0);
        let bounded = BoundedPotential::new(pot.clone(), max).expect("valid");
        let b = bounded.psi(K, &z);
        prop_assert!(b.norm() <= max * BOUND_ROUNDING);
        prop_assert!((z - zd).dot(&b) >= 0.0);
        prop_assert!(b.norm() <= psi.norm() * (1.0 + 1e-15));
        // Same direction: ψ_b = c ψ with c > 0.
        prop_assert!((b - psi * (b.dot(&psi) / psi.norm_squared().max(f64::MIN_POSITIVE))).norm()
            <= 1e-12 * (1.0 + b.norm()));
    }

    #[test]
    fn passivity_with_zero_target_is_the_literal_sector_condition(
        z in vec3(), gain in 0.0..5.0f64, max in 0.1..5.0f64
    ) {
        // Eq. (29)'s sector reading z·ψ(z) ≥ 0 for rendezvous targets (z^d = 0, d = 0).
        let disp = DisplacementPotential::new(vec![Vector3::zeros()], gain).expect("valid");
        let dist = DistancePotential::new(vec![0.0], gain).expect("valid");
        prop_assert!(z.dot(&disp.psi(K, &z)) >= 0.0);
        prop_assert!(z.dot(&Potential::<3>::psi(&dist, K, &z)) >= 0.0);
        let bd = BoundedPotential::new(disp, max).expect("valid");
        let bs = BoundedPotential::new(dist, max).expect("valid");
        prop_assert!(z.dot(&bd.psi(K, &z)) >= 0.0);
        prop_assert!(z.dot(&Potential::<3>::psi(&bs, K, &z)) >= 0.0);
    }

    #[test]
    fn distance_potential(z in vec3(), d in 0.0..10.0f64, gain in 0.0..5.0f64, max in 0.1..5.0f64) {
        let pot = DistancePotential::new(vec![d], gain).expect("valid");
        assert_gradient::<3>(&pot, &z)?;
        let psi: Vector3<f64> = pot.psi(K, &z);
        let stretch = z.norm_squared() - d * d;
        // Sector condition: ψ points outward when the link is too long, inward when too short.
        prop_assert!(stretch * z.dot(&psi) >= 0.0);
        let bounded = BoundedPotential::new(pot, max).expect("valid");
        let b: Vector3<f64> = bounded.psi(K, &z);
        prop_assert!(b.norm() <= max * BOUND_ROUNDING);
        prop_assert!(stretch * z.dot(&b) >= 0.0);
    }

    #[test]
    fn bounded_built_ins_are_curl_free(z in vec2(), zd in vec2(), d in 0.0..10.0f64, max in 0.1..5.0f64) {
        // Curl-free means ψ_b is a gradient, hence passive from ż to ψ_b with some storage.
        let disp = BoundedPotential::new(DisplacementPotential::new(vec![zd], 2.0).expect("ok"), max)
            .expect("ok");
        let (c, scale) = curl(&disp, &z);
        prop_assert!(c.abs() <= 1e-6 * (1.0 + scale), "curl {c}, scale {scale}");
        let dist = BoundedPotential::new(DistancePotential::new(vec![d], 0.5).expect("ok"), max)
            .expect("ok");
        let (c, scale) = curl(&dist, &z);
        prop_assert!(c.abs() <= 1e-6 * (1.0 + scale), "curl {c}, scale {scale}");
    }

    #[test]
    fn passivity_inequality_along_a_path(
        z0 in vec2(), z1 in vec2(), zd in vec2(), d in 0.0..10.0f64
    ) {
        // ∫ ψᵀ ż dt = P(z(T)) − P(z(0)) ≥ −P(z(0)) along the path z(t) = z0 + t (z1 − z0) + bend,
        // integrated by the composite Simpson rule.
        let disp = DisplacementPotential::new(vec![zd], 1.5).expect("ok");
        let dist = DistancePotential::new(vec![d], 0.1).expect("ok");
        let bend = Vector2::new(-(z1 - z0).y, (z1 - z0).x) * 0.3;
        let path = |t: f64| z0 + (z1 - z0) * t + bend * (core::f64::consts::PI * t).sin();
        let dpath = |t: f64| (z1 - z0) + bend * (core::f64::consts::PI * (core::f64::consts::PI * t).cos());
        let supply = |pot: &dyn Potential<2>| {
            let m = 2000;
            let h = 1.0 / m as f64;
            (0..=m).map(|j| {
                let t = j as f64 * h;
                let w = if j == 0 || j == m { 1.0 } else if j % 2 == 1 { 4.0 } else { 2.0 };
                w * pot.psi(K, &path(t)).dot(&dpath(t))
            }).sum::<f64>() * h / 3.0
        };
        for pot in [&disp as &dyn Potential<2>, &dist] {
            let (p0, p1) = (pot.value(K, &z0), pot.value(K, &z1));
            let s = supply(pot);
            prop_assert!((s - (p1 - p0)).abs() <= 1e-6 * (1.0 + p0.abs() + p1.abs()),
                "supply {s} vs storage change {}", p1 - p0);
            prop_assert!(s >= -p0 - 1e-6 * (1.0 + p0));
        }
    }
}

#[test]
fn literal_z_dot_psi_fails_for_nonzero_targets() {
    // Why the tests state the sector condition in target coordinates: at z = z^d / 2 the
    // displacement feedback pulls outward (z·ψ < 0), and a too-short distance link pushes out.
    let zd = Vector2::new(2.0, 0.0);
    let disp = DisplacementPotential::new(vec![zd], 1.0).expect("ok");
    assert_eq!(disp.psi(K, &(zd / 2.0)), Vector2::new(-1.0, 0.0));
    let dist = DistancePotential::new(vec![2.0], 1.0).expect("ok");
    let z = Vector2::new(1.0, 0.0);
    assert_eq!(dist.psi(K, &z), Vector2::new(-3.0, 0.0));
}

#[test]
fn bounded_saturates_smoothly() {
    let pot = BoundedPotential::new(
        DisplacementPotential::new(vec![Vector2::zeros()], 1.0).expect("ok"),
        2.0,
    )
    .expect("ok");
    // Small: unchanged to O(|ψ|³); large: approaches the bound, never beyond.
    let small = pot.psi(K, &Vector2::new(1e-3, 0.0));
    assert!((small.x - 1e-3).abs() <= 1e-9 && small.y == 0.0);
    assert_eq!(pot.psi(K, &Vector2::zeros()), Vector2::zeros());
    let big = pot.psi(K, &Vector2::new(0.0, 50.0));
    let want = 50.0 / (1.0 + 625.0f64).sqrt();
    assert!((big.y - want).abs() <= 1e-14 && big.x == 0.0, "{big:?}");
    // Huge ψ (beyond SATURATION_FAR, even beyond overflow of |ψ|²) is exactly at the bound.
    for y in [1e9, 1e200, f64::MAX] {
        let huge = pot.psi(K, &Vector2::new(0.0, -y));
        assert!(
            (huge.y + 2.0).abs() <= 4.0 * f64::EPSILON && huge.x == 0.0,
            "{huge:?}"
        );
    }
}

#[test]
fn invalid_parameters_are_errors() {
    assert!(matches!(
        DisplacementPotential::new(vec![Vector2::zeros()], -1.0),
        Err(GraphError::InvalidParameter { name: "gain", .. })
    ));
    assert!(matches!(
        DistancePotential::new(vec![1.0, f64::NAN], 1.0),
        Err(GraphError::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        BoundedPotential::new(DistancePotential::new(vec![], 1.0).expect("ok"), 0.0),
        Err(GraphError::InvalidParameter { name: "max", .. })
    ));
    // Public fields can be set wrong; evaluation checks them and sizes before use.
    let g = Graph::ring(3);
    let mut pot = DistancePotential::new(vec![1.0; 3], 1.0).expect("ok");
    pot.gain = f64::INFINITY;
    let x = [Vector2::zeros(); 3];
    let mut u = [Vector2::zeros(); 3];
    assert!(matches!(
        g.formation_feedback(&pot, &x, &mut u),
        Err(GraphError::InvalidParameter { name: "gain", .. })
    ));
    // A link beyond the potential's parameters exerts no force instead of panicking.
    assert_eq!(
        pot.psi(LinkId(7), &Vector2::new(1.0, 0.0)),
        Vector2::zeros()
    );
}

#[test]
fn energy_and_feedback_through_trait_objects() {
    let g = Graph::ring(4);
    let pot: Box<dyn Potential<2>> =
        Box::new(DistancePotential::new(vec![1.0; 4], 1.0).expect("ok"));
    let square = [
        Vector2::new(0.0, 0.0),
        Vector2::new(1.0, 0.0),
        Vector2::new(1.0, 1.0),
        Vector2::new(0.0, 1.0),
    ];
    assert_eq!(g.potential_energy(&pot, &square), Ok(0.0));
    let mut u = [Vector2::new(9.0, 9.0); 4];
    g.formation_feedback(&pot, &square, &mut u).expect("ok");
    assert_eq!(u, [Vector2::zeros(); 4]);
    let stretched = square.map(|p| p * 2.0);
    // Each link: |z|² − d² = 3, P = 9/4.
    assert_eq!(g.potential_energy(&pot, &stretched), Ok(9.0));
}
