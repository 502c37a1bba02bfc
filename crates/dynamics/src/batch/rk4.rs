//! The batched RK4 step: [`crate::MarineParams::rk4_step`] and the finish of a marine
//! [`crate::Vehicle::step`] on [`L`] lanes, operation for operation.

use nalgebra::{Vector2, Vector3};

use super::lanes::L;
use super::{Batch, LANES, Stepped};
use crate::model::{SMALL_ANGLE, SMALLER_ANGLE, VehicleState, rotate_small};

/// A state in lanes: η = (x, y, ψ), ν = (u, v, r).
#[derive(Clone, Copy)]
struct S {
    x: L,
    y: L,
    psi: L,
    u: L,
    v: L,
    r: L,
}

impl S {
    /// `self + k·a`, as [`crate::OdeState::add_scaled`].
    #[inline(always)]
    fn add_scaled(&self, a: L, k: &S) -> S {
        S {
            x: self.x + k.x * a,
            y: self.y + k.y * a,
            psi: self.psi + k.psi * a,
            u: self.u + k.u * a,
            v: self.v + k.v * a,
            r: self.r + k.r * a,
        }
    }
}

/// The model's coefficients in lanes.
struct P {
    m22: L,
    neg_m11: L,
    munk: L,
    d11: L,
    d22: L,
    d33: L,
    quu: L,
    qvv: L,
    qrr: L,
    inv_m: [L; 3],
}

/// [`rk4_lanes`] compiled with AVX (four lanes per instruction, three-operand forms).
#[target_feature(enable = "avx")]
pub(super) fn rk4_batch_avx(b: &Batch<'_>, current: Vector2<f64>, h: f64) -> [Stepped; LANES] {
    rk4_lanes(b, current, h)
}

/// The lane-wise RK4 step and finish.
#[inline(always)]
fn rk4_lanes(b: &Batch<'_>, current: Vector2<f64>, h: f64) -> [Stepped; LANES] {
    let pr = &b.params;
    let m11 = L::from_fn(|i| pr[i].m11);
    let m22 = L::from_fn(|i| pr[i].m22);
    let m33 = L::from_fn(|i| pr[i].m33);
    let one = L::splat(1.0);
    let p = P {
        m22,
        neg_m11: -m11,
        munk: m11 - m22,
        d11: L::from_fn(|i| pr[i].d11),
        d22: L::from_fn(|i| pr[i].d22),
        d33: L::from_fn(|i| pr[i].d33),
        quu: L::from_fn(|i| pr[i].quadratic[0]),
        qvv: L::from_fn(|i| pr[i].quadratic[1]),
        qrr: L::from_fn(|i| pr[i].quadratic[2]),
        inv_m: [one / m11, one / m22, one / m33],
    };
    let tau = [
        L::from_fn(|i| b.tau[i].x),
        L::from_fn(|i| b.tau[i].y),
        L::from_fn(|i| b.tau[i].z),
    ];
    let s0 = S {
        x: L::from_fn(|i| b.states[i].eta.x),
        y: L::from_fn(|i| b.states[i].eta.y),
        psi: L::from_fn(|i| b.states[i].eta.z),
        u: L::from_fn(|i| b.states[i].nu.x),
        v: L::from_fn(|i| b.states[i].nu.y),
        r: L::from_fn(|i| b.states[i].nu.z),
    };
    let trig = (L::from_fn(|i| b.trig[i].0), L::from_fn(|i| b.trig[i].1));
    // The same test as the scalar step: one branch for the whole batch (the current is shared).
    let out = if current.x == 0.0 && current.y == 0.0 {
        rk4::<true>(&s0, trig, h, &p, &tau, (L::splat(0.0), L::splat(0.0)))
    } else {
        let c = (L::splat(current.x), L::splat(current.y));
        rk4::<false>(&s0, trig, h, &p, &tau, c)
    };
    // The finish of `Vehicle::step`: the new heading's (sin, cos) rotated from the old by
    // the increment, and R(ψ)ν with it.
    let (sn, cs) = rotate_lanes(trig, s0.psi, out.psi - s0.psi);
    let (gx, gy) = (cs * out.u - sn * out.v, sn * out.u + cs * out.v);
    let (x, y, psi) = (out.x.to_array(), out.y.to_array(), out.psi.to_array());
    let (u, v, r) = (out.u.to_array(), out.v.to_array(), out.r.to_array());
    let (sn, cs, gx, gy) = (sn.to_array(), cs.to_array(), gx.to_array(), gy.to_array());
    core::array::from_fn(|i| Stepped {
        state: VehicleState {
            eta: Vector3::new(x[i], y[i], psi[i]),
            nu: Vector3::new(u[i], v[i], r[i]),
        },
        trig: (sn[i], cs[i]),
        ground: Vector2::new(gx[i], gy[i]),
    })
}

/// The classical RK4 combination of [`MarineParams::rk4_step_trig`], stage headings rotated
/// from (sin ψ, cos ψ) as there; the stage function is [`still_water`] when `STILL`, else
/// [`in_current`] with the current `c`.
#[inline(always)]
fn rk4<const STILL: bool>(s: &S, trig: (L, L), h: f64, p: &P, tau: &[L; 3], c: (L, L)) -> S {
    let f = |x: &S, t: (L, L)| stage::<STILL>(p, tau, c, x, t);
    let (half, h) = (L::splat(0.5 * h), L::splat(h));
    let k1 = f(s, trig);
    let k2 = f(
        &s.add_scaled(half, &k1),
        rotate_lanes(trig, s.psi, half * k1.psi),
    );
    let k3 = f(
        &s.add_scaled(half, &k2),
        rotate_lanes(trig, s.psi, half * k2.psi),
    );
    let k4 = f(&s.add_scaled(h, &k3), rotate_lanes(trig, s.psi, h * k3.psi));
    let (sixth, third) = (h / L::splat(6.0), h / L::splat(3.0));
    s.add_scaled(sixth, &k1)
        .add_scaled(third, &k2)
        .add_scaled(third, &k3)
        .add_scaled(sixth, &k4)
}

/// The stage function: [`still_water`] when `STILL`, else [`in_current`].
#[inline(always)]
fn stage<const STILL: bool>(p: &P, tau: &[L; 3], c: (L, L), x: &S, t: (L, L)) -> S {
    if STILL {
        still_water(p, tau, x, t)
    } else {
        in_current(p, tau, c, x, t)
    }
}

/// −C(ν)ν − D(ν)ν + τ for the velocity (u, v, r), as `coriolis_force − damping_force + τ`.
#[inline(always)]
fn force(p: &P, tau: &[L; 3], u: L, v: L, r: L) -> [L; 3] {
    let damp_u = (p.d11 + p.quu * u.abs()) * u;
    let damp_v = (p.d22 + p.qvv * v.abs()) * v;
    let damp_r = (p.d33 + p.qrr * r.abs()) * r;
    [
        (p.m22 * v * r - damp_u) + tau[0],
        (p.neg_m11 * u * r - damp_v) + tau[1],
        (p.munk * u * v - damp_r) + tau[2],
    ]
}

/// The derivative of the still-water step (`rk4_still_water`'s stage function).
#[inline(always)]
fn still_water(p: &P, tau: &[L; 3], x: &S, (sn, cs): (L, L)) -> S {
    let f = force(p, tau, x.u, x.v, x.r);
    S {
        x: cs * x.u - sn * x.v,
        y: sn * x.u + cs * x.v,
        psi: x.r,
        u: f[0] * p.inv_m[0],
        v: f[1] * p.inv_m[1],
        r: f[2] * p.inv_m[2],
    }
}

/// The derivative in a current (c_x, c_y) (`rk4_step_trig`'s stage function).
#[inline(always)]
fn in_current(p: &P, tau: &[L; 3], (cx, cy): (L, L), x: &S, (sn, cs): (L, L)) -> S {
    let uc = cs * cx + sn * cy;
    let vc = -sn * cx + cs * cy;
    let f = force(p, tau, x.u - uc, x.v - vc, x.r);
    S {
        x: cs * x.u - sn * x.v,
        y: sn * x.u + cs * x.v,
        psi: x.r,
        u: f[0] * p.inv_m[0] + x.r * vc,
        v: f[1] * p.inv_m[1] + -x.r * uc,
        r: f[2] * p.inv_m[2] + L::splat(0.0),
    }
}

/// δ − δ³/3! + δ⁵/5! and 1 − δ²/2! + δ⁴/4! − δ⁶/6! (`rotate_small`'s shorter series), with
/// d2 = δ².
#[inline(always)]
fn short_series(delta: L, d2: L) -> (L, L) {
    let (one, k) = (L::splat(1.0), L::splat);
    (
        delta * (one - d2 / k(6.0) * (one - d2 / k(20.0))),
        one - d2 / k(2.0) * (one - d2 / k(12.0) * (one - d2 / k(30.0))),
    )
}

/// [`rotate_small`] in every lane: its series where every lane's |δ| allows it, else (a large
/// increment or a NaN in some lane) the scalar function lane by lane.
#[inline(always)]
fn rotate_lanes((s, c): (L, L), psi: L, delta: L) -> (L, L) {
    let size = delta.abs();
    let d2 = delta * delta;
    let one = L::splat(1.0);
    let k = L::splat;
    let (sd, cd) = if size.le(L::splat(SMALLER_ANGLE)).all() {
        short_series(delta, d2)
    } else if size.le(L::splat(SMALL_ANGLE)).all() {
        let (ss, cs) = short_series(delta, d2);
        let sl = delta
            * (one
                - d2 / k(6.0) * (one - d2 / k(20.0) * (one - d2 / k(42.0) * (one - d2 / k(72.0)))));
        let cl =
            one - d2 / k(2.0) * (one - d2 / k(12.0) * (one - d2 / k(30.0) * (one - d2 / k(56.0))));
        let shorter = size.le(L::splat(SMALLER_ANGLE));
        (shorter.select(ss, sl), shorter.select(cs, cl))
    } else {
        let (s, c, psi, delta) = (s.to_array(), c.to_array(), psi.to_array(), delta.to_array());
        let r: [(f64, f64); LANES] =
            core::array::from_fn(|i| rotate_small((s[i], c[i]), psi[i], delta[i]));
        return (L::from_fn(|i| r[i].0), L::from_fn(|i| r[i].1));
    };
    (s * cd + c * sd, c * cd - s * sd)
}
