//! A four-quadrant arctangent for the step's hot loops: the same values as `f64::atan2` to
//! within two ulp, in about a third of its instructions, and the same bits on every platform
//! (it calls no `libm`).
//!
//! The step takes one arctangent per vehicle (the kinematic heading, the marine course
//! error), and glibc's `atan2` costs about 125 instructions a call (`cargo xtask
//! instructions`): 7 % of a kinematic vehicle-step. [`atan2`] reduces the argument to
//! |t| ≤ tan(π/8)-ish by the classical three ranges and evaluates Cephes' rational
//! approximation of atan (Moshier, *Methods and Programs for Mathematical Functions*, 1989;
//! `atan.c`: relative error below 2.2·10⁻¹⁶ on its range). Arguments it does not reduce
//! safely (a NaN, an infinity, both components below [`ATAN2_DIRECT_MIN`], one above
//! [`ATAN2_DIRECT_LIMIT`]) go to
//! `f64::atan2`, so every IEEE special case is the standard one.

use core::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// tan(3π/8) = 1 + √2: above it the argument is reduced by −x/y.
pub(crate) const T3P8: f64 = 2.414_213_562_373_095;
/// Between 0.66 and tan(3π/8), (y − x)/(y + x) about π/4 (Cephes' split).
pub(crate) const SPLIT: f64 = 0.66;
/// The low part of π/2 (π/2 − fl(π/2)), added back after the reduction by −x/y.
pub(crate) const PIO2_LO: f64 = 6.123_233_995_736_766e-17;

/// A component at or above this magnitude (or a NaN, an infinity) sends [`atan2`] to
/// `f64::atan2`: below it y + x and tan(3π/8)·x cannot overflow.
pub const ATAN2_DIRECT_LIMIT: f64 = 1e300;

/// Both components below this magnitude (zeros and subnormals included) send [`atan2`] to
/// `f64::atan2`: above it the reduction's comparisons are made in full precision.
pub const ATAN2_DIRECT_MIN: f64 = 1e-300;

// Cephes atan.c, P(z)/Q(z) with z = t²: atan t = t + t·z·P(z)/Q(z) on |t| ≤ 0.66.
pub(crate) const P0: f64 = -8.750_608_600_031_904e-1;
pub(crate) const P1: f64 = -1.615_753_718_733_365e1;
pub(crate) const P2: f64 = -7.500_855_792_314_705e1;
pub(crate) const P3: f64 = -1.228_866_684_490_136e2;
pub(crate) const P4: f64 = -6.485_021_904_942_025e1;
pub(crate) const Q0: f64 = 2.485_846_490_142_306e1;
pub(crate) const Q1: f64 = 1.650_270_098_316_988_5e2;
pub(crate) const Q2: f64 = 4.328_810_604_912_903e2;
pub(crate) const Q3: f64 = 4.853_903_996_359_137e2;
pub(crate) const Q4: f64 = 1.945_506_571_482_614e2;

/// atan2(y, x) (rad, in (−π, π]): the angle of the vector (x, y), as `f64::atan2`, within two
/// ulp of it (property-tested over random and special arguments, `tests/angle.rs`), and
/// bit-identical across platforms for finite arguments between [`ATAN2_DIRECT_MIN`] and
/// [`ATAN2_DIRECT_LIMIT`].
///
/// ```
/// use towfleet_dynamics::atan2;
/// let a = atan2(1.0, -1.0);
/// assert!((a - 3.0 * std::f64::consts::FRAC_PI_4).abs() < 1e-15);
/// assert_eq!(atan2(0.0, -1.0), std::f64::consts::PI);
/// ```
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    // NaN fails the comparisons; (0, 0) has signed-zero cases of its own.
    if !(ax < ATAN2_DIRECT_LIMIT && ay < ATAN2_DIRECT_LIMIT)
        || (ax < ATAN2_DIRECT_MIN && ay < ATAN2_DIRECT_MIN)
    {
        return y.atan2(x);
    }
    // The angle a ∈ [0, π/2] of (ax, ay): a = base + atan t, |t| ≤ 0.66.
    let (base, lo, t) = if ay > T3P8 * ax {
        (FRAC_PI_2, PIO2_LO, -ax / ay)
    } else if ay <= SPLIT * ax {
        (0.0, 0.0, ay / ax)
    } else {
        (FRAC_PI_4, 0.5 * PIO2_LO, (ay - ax) / (ay + ax))
    };
    let z = t * t;
    let p = (((P0 * z + P1) * z + P2) * z + P3) * z + P4;
    let q = ((((z + Q0) * z + Q1) * z + Q2) * z + Q3) * z + Q4;
    let a = base + (t + (t * (z * p / q) + lo));
    // Into the quadrant of (x, y): x < 0 (or −0) mirrors about π/2, y < 0 about 0.
    let a = if x.is_sign_negative() { PI - a } else { a };
    if y.is_sign_negative() { -a } else { a }
}
