//! [`L`], four f64 in an AVX register, and [`M`], a lane mask: the operations the batched
//! kernels are written in. Each is one AVX instruction (or a short fixed sequence) performing
//! exactly the scalar IEEE operation in every lane: `+ − × ÷ √`, negation and `abs` as sign-bit
//! operations, ordered comparisons, and selections, which copy a lane unchanged.
//!
//! Safety: the intrinsics need AVX. Every operation is `inline(always)` and is only reached from
//! the kernels' `#[target_feature(enable = "avx")]` entry points, which the callers run only
//! after `is_x86_feature_detected!("avx")`; inlined there, they are compiled with AVX.

#![allow(
    unsafe_code,
    reason = "AVX intrinsics, reached only after the CPU check"
)]

use core::arch::x86_64::{
    __m256d, _CMP_EQ_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _CMP_LT_OQ, _CMP_NEQ_UQ, _mm256_add_pd,
    _mm256_and_pd, _mm256_andnot_pd, _mm256_blendv_pd, _mm256_castsi256_pd, _mm256_cmp_pd,
    _mm256_div_pd, _mm256_movemask_pd, _mm256_mul_pd, _mm256_or_pd, _mm256_set_epi64x,
    _mm256_set_pd, _mm256_set1_pd, _mm256_sqrt_pd, _mm256_storeu_pd, _mm256_sub_pd, _mm256_xor_pd,
};

use core::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use super::LANES;
use crate::angle::{P0, P1, P2, P3, P4, PIO2_LO, Q0, Q1, Q2, Q3, Q4, SPLIT, T3P8};
use crate::{ATAN2_DIRECT_LIMIT, ATAN2_DIRECT_MIN, wrap_angle};

/// One f64 per lane.
#[derive(Clone, Copy)]
pub(super) struct L(__m256d);

/// A mask: every bit of a lane set (true) or clear (false).
#[derive(Clone, Copy)]
pub(super) struct M(__m256d);

macro_rules! lane_op {
    ($trait:ident, $f:ident, $intrinsic:ident) => {
        impl core::ops::$trait for L {
            type Output = L;
            #[inline(always)]
            fn $f(self, o: L) -> L {
                // SAFETY: see the module docs (AVX, checked by the caller).
                L(unsafe { $intrinsic(self.0, o.0) })
            }
        }
    };
}
lane_op!(Add, add, _mm256_add_pd);
lane_op!(Sub, sub, _mm256_sub_pd);
lane_op!(Mul, mul, _mm256_mul_pd);
lane_op!(Div, div, _mm256_div_pd);

impl core::ops::Neg for L {
    type Output = L;
    /// The sign bit flipped, as scalar negation.
    #[inline(always)]
    fn neg(self) -> L {
        // SAFETY: see the module docs.
        L(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
    }
}

macro_rules! cmp {
    ($(#[$doc:meta])* $f:ident, $pred:ident) => {
        $(#[$doc])*
        #[inline(always)]
        pub(super) fn $f(self, o: L) -> M {
            // SAFETY: see the module docs.
            M(unsafe { _mm256_cmp_pd::<$pred>(self.0, o.0) })
        }
    };
}

#[allow(
    dead_code,
    reason = "the full set of lane operations; not every one is used"
)]
impl L {
    /// Every lane `x`.
    #[inline(always)]
    pub(super) fn splat(x: f64) -> L {
        // SAFETY: see the module docs.
        L(unsafe { _mm256_set1_pd(x) })
    }
    /// Lane i = `f(i)`.
    #[inline(always)]
    pub(super) fn from_fn(f: impl Fn(usize) -> f64) -> L {
        // SAFETY: see the module docs.
        L(unsafe { _mm256_set_pd(f(3), f(2), f(1), f(0)) })
    }
    /// The lanes as an array.
    #[inline(always)]
    pub(super) fn to_array(self) -> [f64; LANES] {
        let mut a = [0.0; LANES];
        // SAFETY: `a` has room for the four f64 an unaligned store writes; AVX as above.
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }
    /// The sign bit cleared, as `f64::abs`.
    #[inline(always)]
    pub(super) fn abs(self) -> L {
        // SAFETY: see the module docs.
        L(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
    }
    /// The correctly rounded square root, as `f64::sqrt`.
    #[inline(always)]
    pub(super) fn sqrt(self) -> L {
        // SAFETY: see the module docs.
        L(unsafe { _mm256_sqrt_pd(self.0) })
    }
    cmp!(
        /// `self < o` (false where either is NaN).
        lt, _CMP_LT_OQ
    );
    cmp!(
        /// `self <= o` (false where either is NaN).
        le, _CMP_LE_OQ
    );
    cmp!(
        /// `self > o` (false where either is NaN).
        gt, _CMP_GT_OQ
    );
    cmp!(
        /// `self == o` (false where either is NaN).
        eq, _CMP_EQ_OQ
    );
    cmp!(
        /// `self != o` (true where either is NaN), as Rust's `!=`.
        ne, _CMP_NEQ_UQ
    );
    /// Lanes whose sign bit is set (negative numbers, −0, NaNs with the sign bit), as
    /// `f64::is_sign_negative`.
    #[inline(always)]
    pub(super) fn sign_negative(self) -> M {
        // SAFETY: see the module docs. An arithmetic shift is AVX2; instead, compare the sign
        // bit isolated by a mask with zero.
        unsafe {
            let sign = _mm256_and_pd(self.0, _mm256_set1_pd(-0.0));
            M(_mm256_cmp_pd::<_CMP_NEQ_UQ>(sign, _mm256_set1_pd(0.0)))
        }
    }
    /// Lanes that are finite numbers: `x − x == 0`, as [`crate::finite`].
    #[inline(always)]
    #[allow(clippy::eq_op, reason = "x − x is the test: NaN unless x is finite")]
    pub(super) fn finite(self) -> M {
        (self - self).eq(L::splat(0.0))
    }
}

#[allow(
    dead_code,
    reason = "the full set of mask operations; not every one is used"
)]
impl M {
    /// Lane i = `f(i)`.
    #[inline(always)]
    pub(super) fn from_fn(f: impl Fn(usize) -> bool) -> M {
        let bits = |i: usize| if f(i) { -1i64 } else { 0 };
        // SAFETY: see the module docs.
        M(unsafe { _mm256_castsi256_pd(_mm256_set_epi64x(bits(3), bits(2), bits(1), bits(0))) })
    }
    /// The lanes as booleans.
    #[inline(always)]
    pub(super) fn to_array(self) -> [bool; LANES] {
        let m = self.bits();
        [m & 1 != 0, m & 2 != 0, m & 4 != 0, m & 8 != 0]
    }
    /// Bit i set where lane i is true.
    #[inline(always)]
    pub(super) fn bits(self) -> i32 {
        // SAFETY: see the module docs.
        unsafe { _mm256_movemask_pd(self.0) }
    }
    /// Whether every lane is true.
    #[inline(always)]
    pub(super) fn all(self) -> bool {
        self.bits() == 0b1111
    }
    /// Whether some lane is true.
    #[inline(always)]
    pub(super) fn any(self) -> bool {
        self.bits() != 0
    }
    /// Lane by lane: `a` where true, else `b` (a copy of the lane: no arithmetic).
    #[inline(always)]
    pub(super) fn select(self, a: L, b: L) -> L {
        // SAFETY: see the module docs.
        L(unsafe { _mm256_blendv_pd(b.0, a.0, self.0) })
    }
    /// Lane by lane: `a` where `x`'s sign bit is set, else `b`.
    #[inline(always)]
    pub(super) fn select_by_sign(x: L, a: L, b: L) -> L {
        // SAFETY: see the module docs (blendv reads each lane's top bit, the sign).
        L(unsafe { _mm256_blendv_pd(b.0, a.0, x.0) })
    }
}

impl core::ops::BitAnd for M {
    type Output = M;
    #[inline(always)]
    fn bitand(self, o: M) -> M {
        // SAFETY: see the module docs.
        M(unsafe { _mm256_and_pd(self.0, o.0) })
    }
}

impl core::ops::BitOr for M {
    type Output = M;
    #[inline(always)]
    fn bitor(self, o: M) -> M {
        // SAFETY: see the module docs.
        M(unsafe { _mm256_or_pd(self.0, o.0) })
    }
}

impl core::ops::Not for M {
    type Output = M;
    #[inline(always)]
    fn not(self) -> M {
        // SAFETY: see the module docs.
        M(unsafe {
            _mm256_xor_pd(
                self.0,
                _mm256_castsi256_pd(_mm256_set_epi64x(-1, -1, -1, -1)),
            )
        })
    }
}

/// [`wrap_angle`] in every lane: unchanged inside (−π, π], else the scalar function.
#[inline(always)]
pub(super) fn wrap(a: L) -> L {
    let inside = a.gt(L::splat(-PI)) & a.le(L::splat(PI));
    if inside.all() {
        return a;
    }
    let v = a.to_array();
    L::from_fn(|i| wrap_angle(v[i]))
}

/// [`crate::atan2`] in every lane where it reduces the argument itself (both components below
/// [`ATAN2_DIRECT_LIMIT`], not both below [`ATAN2_DIRECT_MIN`]); the mask says where.
#[inline(always)]
pub(super) fn atan2(y: L, x: L) -> (L, M) {
    let (ax, ay) = (x.abs(), y.abs());
    let (limit, min) = (L::splat(ATAN2_DIRECT_LIMIT), L::splat(ATAN2_DIRECT_MIN));
    let reduced = ax.lt(limit) & ay.lt(limit) & !(ax.lt(min) & ay.lt(min));
    let above = ay.gt(L::splat(T3P8) * ax);
    let below = ay.le(L::splat(SPLIT) * ax);
    let k = L::splat;
    let t = above.select(-ax / ay, below.select(ay / ax, (ay - ax) / (ay + ax)));
    let base = above.select(k(FRAC_PI_2), below.select(k(0.0), k(FRAC_PI_4)));
    let lo = above.select(k(PIO2_LO), below.select(k(0.0), k(0.5 * PIO2_LO)));
    let z = t * t;
    let p = (((k(P0) * z + k(P1)) * z + k(P2)) * z + k(P3)) * z + k(P4);
    let q = ((((z + k(Q0)) * z + k(Q1)) * z + k(Q2)) * z + k(Q3)) * z + k(Q4);
    let a = base + (t + (t * (z * p / q) + lo));
    let a = M::select_by_sign(x, k(PI) - a, a);
    (M::select_by_sign(y, -a, a), reduced)
}
