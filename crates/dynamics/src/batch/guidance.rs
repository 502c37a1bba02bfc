//! The batched guidance: [`GuidanceController::force`](crate::GuidanceController::force) for
//! four vehicles on [`L`] lanes, operation for operation, on its common path: the current
//! observer running (ω > 0, a prediction from the last step) in its standard form (both damping
//! slopes at least `OBSERVER_WEAK_DAMPING`·ω), a finite desired speed through
//! the water, and, steering (at or above the hover speed), cⁿ with the default n = 3 and an
//! arctangent inside [`crate::atan2`]'s reduced range; below the hover speed (keeping station)
//! or the threshold (stopping), the held heading. A lane off that path is reported not `ok`;
//! the caller computes it with the scalar controller (nothing here writes any state).

use core::f64::consts::PI;

use nalgebra::{Vector2, Vector3};

use super::lanes::{L, M, atan2, wrap};
use super::{GuidanceLanes, LANES};
use crate::guidance::{GuidanceController, GuidanceParams, OBSERVER_WEAK_DAMPING};
use crate::model::{MarineParams, VehicleState};

/// The inputs of a batched guidance step, per lane: the gains and the model the step reads, the
/// state, (sin ψ, cos ψ), the desired velocity over ground (m/s, finite) and the controller.
pub(crate) struct GuidanceBatch<'a> {
    pub gains: [&'a GuidanceParams; LANES],
    pub params: [&'a MarineParams; LANES],
    pub states: [&'a VehicleState; LANES],
    pub trig: [(f64, f64); LANES],
    pub desired: [Vector2<f64>; LANES],
    pub controllers: [&'a GuidanceController; LANES],
}

/// The guidance of every lane over the step `dt` (s, positive and finite), or `None` without
/// AVX.
pub(crate) fn guidance_batch(b: &GuidanceBatch<'_>, dt: f64) -> Option<GuidanceLanes> {
    if !super::has_avx() {
        return None;
    }
    #[allow(
        unsafe_code,
        reason = "calling an AVX-compiled function, which needs the CPU check made just above"
    )]
    // SAFETY: `guidance_avx` only requires AVX, which the CPU has (checked above).
    Some(unsafe { guidance_avx(b, dt) })
}

macro_rules! gather {
    ($a:expr, $($f:tt)+) => {
        L::from_fn(|i| $a[i].$($f)+)
    };
}

/// max(x, 0) as [`crate::guidance::positive_part`]: x where x > 0, else +0.
#[inline(always)]
fn positive(x: L) -> L {
    let zero = L::splat(0.0);
    x.gt(zero).select(x, zero)
}

/// [`crate::model::clip`]: `b` above b, −b below −b, 0 for NaN, else x.
#[inline(always)]
fn clip(x: L, b: L) -> L {
    x.gt(b)
        .select(b, x.lt(-b).select(-b, x.ne(x).select(L::splat(0.0), x)))
}

/// `f64::clamp(x, lo, hi)`: lo below lo, then hi above hi.
#[inline(always)]
fn clamp(x: L, lo: L, hi: L) -> L {
    let x = x.lt(lo).select(lo, x);
    x.gt(hi).select(hi, x)
}

/// [`guidance_batch`]'s body, compiled with AVX.
#[target_feature(enable = "avx")]
fn guidance_avx(b: &GuidanceBatch<'_>, dt: f64) -> GuidanceLanes {
    let (g, pr, st, ctl) = (&b.gains, &b.params, &b.states, &b.controllers);
    let (zero, one, k) = (L::splat(0.0), L::splat(1.0), L::splat);
    let dtl = k(dt);
    let (sn, cs) = (L::from_fn(|i| b.trig[i].0), L::from_fn(|i| b.trig[i].1));
    let (nu_x, nu_y, nu_z) = (gather!(st, nu.x), gather!(st, nu.y), gather!(st, nu.z));
    let psi = gather!(st, eta.z);
    let (m11, m22, m33) = (gather!(pr, m11), gather!(pr, m22), gather!(pr, m33));
    let (d11, d22, d33) = (gather!(pr, d11), gather!(pr, d22), gather!(pr, d33));
    let (quu, qvv, qrr) = (
        gather!(pr, quadratic[0]),
        gather!(pr, quadratic[1]),
        gather!(pr, quadratic[2]),
    );
    let u_max = gather!(pr, limits.u_max);
    let (tau_u_max, tau_r_max) = (gather!(pr, limits.tau_u_max), gather!(pr, limits.tau_r_max));

    // The observer's correction from the prediction error ẽ = ν − ν̂ (`force_trig`).
    let w = gather!(g, current_observer);
    let predicted = |c: usize| L::from_fn(|i| ctl[i].predicted.map_or(0.0, |p| p[c]));
    let (px, py, pz) = (predicted(0), predicted(1), predicted(2));
    let mut ok = w.gt(zero) & M::from_fn(|i| ctl[i].predicted.is_some());
    let (c0x, c0y) = (gather!(ctl, current.x), gather!(ctl, current.y));
    let (ex_, ey_, ez_) = (nu_x - px, nu_y - py, nu_z - pz);
    let ur = nu_x - (cs * c0x + sn * c0y);
    let vr = nu_y - (-sn * c0x + cs * c0y);
    let a_u = positive(d11 + quu * ur.abs()) / m11;
    let a_v = positive(d22 + qvv * vr.abs()) / m22;
    let ww = w * w;
    let gain_u = a_u.gt(zero).select(ww / a_u, zero);
    let gain_v = a_v.gt(zero).select(ww / a_v, zero);
    let (gu, gv) = (gain_u * ex_, gain_v * ey_);
    // A lane with a damping slope below `OBSERVER_WEAK_DAMPING`·ω takes the observer's
    // weak-damping form, in the scalar code.
    let floor = k(OBSERVER_WEAK_DAMPING) * w;
    ok = ok & floor.le(a_u) & floor.le(a_v);
    let cx = c0x + dtl * (cs * gu - sn * gv);
    let cy = c0y + dtl * (sn * gu + cs * gv);
    let n = (cx * cx + cy * cy).sqrt();
    let (finite_n, over, shrink) = (n.lt(k(f64::INFINITY)), n.gt(u_max), u_max / n);
    let cx = finite_n.select(over.select(cx * shrink, cx), zero);
    let cy = finite_n.select(over.select(cy * shrink, cy), zero);
    let two_w = k(2.0) * w;
    let inj = (
        positive(two_w - a_u) * ex_,
        positive(two_w - a_v) * ey_,
        two_w * ez_,
    );

    // The motion through the water: ν_r = ν − R(ψ)ᵀV̂_c, v_d − V̂_c (`reference_trig`).
    let ru = nu_x - (cs * cx + sn * cy);
    let rv = nu_y - (-sn * cx + cs * cy);
    let rr = nu_z;
    let vdx = L::from_fn(|i| b.desired[i].x) - cx;
    let vdy = L::from_fn(|i| b.desired[i].y) - cy;
    let speed = (vdx * vdx + vdy * vdy).sqrt();
    let threshold = gather!(g, speed_threshold) * u_max;
    let hover = gather!(g, hover_speed) * u_max;
    let reverse = gather!(g, reverse_below) * u_max;
    // Not finite: the scalar code (NaN fails `lt`). Below the threshold, stop; below the hover
    // speed, creep along the bow; both holding the last heading (`reference_trig`).
    ok = ok & speed.lt(k(f64::INFINITY));
    let stop = !threshold.le(speed);
    let still = stop | !hover.le(speed);
    let along = cs * vdx + sn * vdy;
    let across = -sn * vdx + cs * vdy;
    let m = gather!(g, sideslip_min_surge) * u_max;
    let compensate = M::from_fn(|i| g[i].sideslip_compensation) & ru.gt(m);
    let fade = (ru - m) / m;
    let weight = compensate.select(m.gt(zero).select(fade.lt(one).select(fade, one), one), zero);
    let faded = weight.gt(zero);
    let wv = weight * rv;
    let ex = faded.select(along * ru + across * wv, along);
    let ey = faded.select(across * ru - along * wv, across);
    let (e, reduced) = atan2(ey, ex);
    let norm = (ex * ex + ey * ey).sqrt();
    let psi_d = wrap(psi + e);
    ok = ok
        & (still
            | (reduced
                & gather!(g, heading_slowdown).eq(k(3.0))
                & norm.gt(zero)
                & norm.lt(k(f64::INFINITY))));
    let c = ex / norm;
    let backwards = !still & c.lt(zero) & speed.lt(reverse);
    let cube = |x: L| x * x * x;
    let u_ref = backwards.select(-speed * cube(-c), speed * cube(positive(c)));
    let psi_d = if backwards.any() {
        backwards.select(wrap(psi_d + k(PI)), psi_d)
    } else {
        psi_d
    };
    let (u_ref, psi_d) = if still.any() {
        let held = wrap(L::from_fn(|i| {
            ctl[i].held_heading.unwrap_or(b.states[i].eta.z)
        }));
        (
            still.select(stop.select(zero, along), u_ref),
            still.select(held, psi_d),
        )
    } else {
        (u_ref, psi_d)
    };
    ok = ok & psi_d.finite();

    // Surge and heading controllers, saturated (`force_trig`).
    let u_d = clamp(u_ref, -u_max, u_max);
    let cancel = M::from_fn(|i| g[i].cancel_coupling).select(one, zero);
    let e_psi = wrap(psi_d - psi);
    let r_d = clip(gather!(g, heading_gain) * e_psi, gather!(pr, limits.r_max));
    let (si, hi) = (gather!(ctl, surge_integral), gather!(ctl, heading_integral));
    let tau_r = m33
        * (gather!(g, yaw_rate_gain) * (r_d - rr) + gather!(g, heading_integral_gain) * hi)
        + (d33 + qrr * r_d.abs()) * r_d
        - cancel * (m11 - m22) * ru * rv;
    let e_u = u_d - ru;
    let tau_u = m11 * (gather!(g, surge_gain) * e_u + gather!(g, surge_integral_gain) * si)
        + (d11 + quu * u_d.abs()) * u_d
        - cancel * m22 * rv * rr;
    let (tu, tr) = (clip(tau_u, tau_u_max), clip(tau_r, tau_r_max));

    // The next step's prediction ν̂ + dt·(f(ψ, ν̂, τ, V̂_c) + L ẽ) (`derivative_trig`).
    let uc = cs * cx + sn * cy;
    let vc = -sn * cx + cs * cy;
    let (qu, qv, qr) = (px - uc, py - vc, pz);
    let fx = (m22 * qv * qr - (d11 + quu * qu.abs()) * qu) + tu;
    let fy = (-m11 * qu * qr - (d22 + qvv * qv.abs()) * qv) + zero;
    let fz = ((m11 - m22) * qu * qv - (d33 + qrr * qr.abs()) * qr) + tr;
    let dx = fx / m11 + pz * vc;
    let dy = fy / m22 + -pz * uc;
    let dz = fz / m33 + zero;
    let nx = px + dtl * (dx + inj.0);
    let ny = py + dtl * (dy + inj.1);
    let nz = pz + dtl * (dz + inj.2);
    let next_finite = (nx.finite() & ny.finite() & nz.finite()).to_array();

    // The integrals, inside their bands and while unsaturated.
    let si = (e_u.abs().lt(gather!(g, surge_integral_band)) & tau_u.abs().lt(tau_u_max))
        .select(si + e_u * dtl, si);
    let hi = (e_psi.abs().lt(gather!(g, heading_integral_band)) & tau_r.abs().lt(tau_r_max))
        .select(hi + e_psi * dtl, hi);

    let (tu, tr, cx, cy) = (tu.to_array(), tr.to_array(), cx.to_array(), cy.to_array());
    let (nx, ny, nz) = (nx.to_array(), ny.to_array(), nz.to_array());
    GuidanceLanes {
        ok: ok.to_array(),
        tau: core::array::from_fn(|i| Vector3::new(tu[i], 0.0, tr[i])),
        current: core::array::from_fn(|i| Vector2::new(cx[i], cy[i])),
        held: psi_d.to_array(),
        predicted: core::array::from_fn(|i| {
            next_finite[i].then(|| Vector3::new(nx[i], ny[i], nz[i]))
        }),
        surge_integral: si.to_array(),
        heading_integral: hi.to_array(),
    }
}
