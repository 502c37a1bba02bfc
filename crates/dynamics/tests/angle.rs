//! `towfleet_dynamics::atan2` against `f64::atan2`: within two ulp of it everywhere, and the
//! standard value for every IEEE special case.

use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
use towfleet_dynamics::{ATAN2_DIRECT_LIMIT, ATAN2_DIRECT_MIN, atan2};

/// Distance in ulp between two finite doubles of the same sign (or both zero).
fn ulps(a: f64, b: f64) -> u64 {
    if a == b {
        return 0;
    }
    if a.is_sign_negative() != b.is_sign_negative() {
        // Across zero: the sum of both distances to zero.
        return ulps(a.abs(), 0.0) + ulps(b.abs(), 0.0);
    }
    let (x, y) = (a.abs().to_bits(), b.abs().to_bits());
    x.abs_diff(y)
}

/// Two ulp, the bound the module documents.
const MAX_ULPS: u64 = 2;

fn check(y: f64, x: f64) -> Result<(), TestCaseError> {
    let (got, want) = (atan2(y, x), y.atan2(x));
    prop_assert!(
        got > -PI - 1e-15 && got <= PI,
        "atan2({y}, {x}) = {got} out of range"
    );
    let d = ulps(got, want);
    prop_assert!(
        d <= MAX_ULPS,
        "atan2({y:e}, {x:e}) = {got:e}, std {want:e}: {d} ulp"
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20_000))]

    /// Any direction of a unit-scale vector.
    #[test]
    fn within_two_ulp_on_the_circle(a in -PI..PI, r in 1e-3..1e3f64) {
        check(r * a.sin(), r * a.cos())?;
    }

    /// Components of unrelated magnitudes (ratios from 1e-30 to 1e30), every quadrant.
    #[test]
    fn within_two_ulp_for_any_ratio(
        ey in -30.0..30.0f64, ex in -30.0..30.0f64, my in 1.0..10.0f64, mx in 1.0..10.0f64,
        sy in any::<bool>(), sx in any::<bool>(),
    ) {
        let y = if sy { -my } else { my } * 10f64.powf(ey);
        let x = if sx { -mx } else { mx } * 10f64.powf(ex);
        check(y, x)?;
    }

    /// Near the reduction's seams (tan(3π/8) and 0.66) and near the axes and diagonals.
    #[test]
    fn within_two_ulp_near_the_seams(k in 0usize..6, e in -1e-6..1e-6f64, x in 1e-3..1e3f64) {
        let t = [2.414_213_562_373_095, 0.66, 1.0, 0.0, 1e-9, 1e9][k] + e;
        check(t * x, x)?;
        check(-t * x, -x)?;
        check(x, -t * x)?;
    }
}

/// Every deterministic sample of a fine sweep of directions is within two ulp.
#[test]
fn a_sweep_of_directions_is_within_two_ulp() {
    let n = 200_000;
    let mut worst = 0;
    for k in 0..n {
        let a = -PI + 2.0 * PI * (k as f64 + 0.5) / n as f64;
        let (y, x) = (a.sin(), a.cos());
        worst = worst.max(ulps(atan2(y, x), y.atan2(x)));
    }
    eprintln!("worst {worst} ulp");
    assert!(worst <= MAX_ULPS, "worst {worst} ulp");
}

/// Signed zeros, infinities and NaN give the standard values.
#[test]
fn special_cases_are_the_standard_ones() {
    let vals = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        f64::MIN_POSITIVE,
        5e-324,
        -5e-324,
        ATAN2_DIRECT_LIMIT,
        ATAN2_DIRECT_MIN,
        -1e-310,
        f64::MAX,
        -f64::MAX,
    ];
    for &y in &vals {
        for &x in &vals {
            let (got, want) = (atan2(y, x), y.atan2(x));
            if want.is_nan() {
                assert!(got.is_nan(), "atan2({y}, {x}) = {got}, want NaN");
            } else {
                assert!(
                    ulps(got, want) <= MAX_ULPS
                        && got.is_sign_negative() == want.is_sign_negative(),
                    "atan2({y:e}, {x:e}) = {got:e}, std {want:e}"
                );
            }
        }
    }
    assert_eq!(atan2(0.0, -0.0), PI);
    assert_eq!(atan2(-0.0, -0.0), -PI);
    assert_eq!(atan2(1.0, 0.0), FRAC_PI_2);
    assert_eq!(atan2(1.0, -0.0), FRAC_PI_2);
    assert!((atan2(1.0, 1.0) - FRAC_PI_4).abs() <= f64::EPSILON);
}
