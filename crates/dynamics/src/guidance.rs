//! Guidance to force: a desired earth-frame planar velocity becomes surge and heading
//! references (u_d, ψ_d), tracked by surge and heading controllers that produce a bounded τ.
//!
//! References: ψ_d = atan2(v_dy, v_dx), u_d = min(|v_d|, u_max)·max(0, cos e_ψ)ⁿ with
//! e_ψ = wrap_angle(ψ_d − ψ), so the vehicle slows while pointing away and turns on the spot
//! (u_d = 0) when the error exceeds 90°, except at low desired speed, where it backs up (see
//! [`GuidanceParams::reverse_below`]; the speed thresholds are fractions of u_max). Below
//! `speed_threshold` the last heading reference
//! is held (no atan2 of noise) and u_d = 0.
//!
//! Heading (cascade P–P with model feed-forward, equivalent to PD on ψ):
//! r_d = clip(k_ψ e_ψ, ±r_max),
//! τ_r = m33·(k_r (r_d − r) + k_ψi ∫e_ψ) + d33 r_d + d_rr|r_d|r_d − (m11 − m22)·u·v.
//!
//! Surge (PI with damping feed-forward and Coriolis cancellation):
//! τ_u = m11·(k_u (u_d − u) + k_ui ∫(u_d − u)) + d11 u_d + d_uu|u_d|u_d − m22·v·r.
//!
//! Both are saturated at Assumption 1's τ limits; the integrals only run inside a small error
//! band and while the channel is not saturated (conditional-integration anti-windup). The
//! wrap of e_ψ makes the heading loop always turn the short way across ±π.
//!
//! Current. The controller measures the velocity over ground (Assumption 3) and is not told the
//! current: it estimates it. A model-based observer predicts the body-frame velocity over ground
//! ν̂ from the applied τ, the vehicle's own model (eq. 2 in the water-relative velocity) and the
//! current estimate V̂_c, and corrects both from the prediction error ẽ = ν − ν̂ (a velocity
//! observer with a bias state, Fossen 2011 §11.3):
//!
//! ν̂̇ = f(ψ, ν̂, τ, V̂_c) + L ẽ,  V̂̇_c = R(ψ) Γ ẽ_xy,
//!
//! per axis (surge, sway) Γ = ω²·m/d and L = max(0, 2ω − d/m) with d the damping slope at the
//! current speed, which places the error dynamics' poles at −ω (double) for the linearised
//! model: ω is [`GuidanceParams::current_observer`]. A vehicle with a damping slope below
//! ω/2 on either axis (CyberShip II) takes a weak-damping form instead, with the model
//! evaluated at the measured ν, L = 2ω and a gradient update along the full sensitivity, for
//! which the standard form was unstable (see [`OBSERVER_WEAK_DAMPING`]). The references are
//! then computed for the
//! water-relative motion: the desired velocity through the water is v_d − V̂_c and the surge,
//! sideslip and coupling terms use ν_r = ν − R(ψ)ᵀV̂_c. A vehicle keeping station in a
//! current thus points into it and holds the speed of the current through the water, and one
//! underway crabs onto its course over ground. |V̂_c| is kept below u_max.

use nalgebra::{Vector2, Vector3};

use crate::model::{MarineParams, VehicleState, clip};
use crate::wrap_angle;

/// Gains and thresholds of the [`GuidanceController`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuidanceParams {
    /// Below this desired speed, as a fraction of u_max, the heading reference is held
    /// (default 1e-3, dimensionless: 1 mm/s for u_max = 1 m/s).
    pub speed_threshold: f64,
    /// Below this desired speed, as a fraction of u_max, a vehicle whose desired velocity lies
    /// behind it (|e_ψ| > 90°) backs up instead of turning round: ψ_d = atan2(−v_d),
    /// u_d = |v_d| cos e_ψ < 0 (default 0.3, dimensionless; 0 disables). The paper's vehicles
    /// steer with two reversible horizontal propellers (Section 2), so slow reversing is
    /// within their means; without it an underactuated vehicle cannot settle on a point and
    /// orbits it. Relative to u_max so that a slow vessel (0.3 m/s) does not back up at every
    /// speed it has.
    pub reverse_below: f64,
    /// Below this desired speed, as a fraction of u_max, the vehicle keeps station: it holds
    /// its heading and follows only the component of v_d along it, u_d = v_d·(cos ψ, sin ψ)
    /// (default 0.005, dimensionless). Near a goal the direction of a small v_d swings with
    /// every centimetre of error; chasing it would spin the vehicle on the spot. Low enough
    /// that a follower whose formation gain is capped (the approach rule of the sim layer)
    /// still corrects a few centimetres of error instead of holding it.
    pub hover_speed: f64,
    /// Steer the course (direction of the velocity over ground) rather than the heading onto
    /// v_d, by subtracting the sideslip angle β = atan2(v, u) from ψ_d while u exceeds
    /// `sideslip_min_surge`·u_max, fully from twice that (default true). Without it a turning
    /// AUV crabs sideways off its path.
    pub sideslip_compensation: bool,
    /// Sideslip compensation fades in above this fraction of u_max in water-relative surge and
    /// is complete at twice it (default 0.3, dimensionless): at low speed β = atan2(v, u) is
    /// dominated by the sway of turning, not by a crab angle, and steering on it makes a vehicle
    /// that keeps station in a current weave (measured: at 0.3 u_max a 0.3 m/s current kept the
    /// paper's Case 3 AUVs swinging ±28° about the current for 75 s).
    pub sideslip_min_surge: f64,
    /// Exponent n of the surge reduction u_d = |v_d|·max(0, cos e_ψ)ⁿ (default 3,
    /// dimensionless): the vehicle all but stops to turn when the heading error is large, so it
    /// can settle on a point closer than its turning radius instead of orbiting it.
    pub heading_slowdown: f64,
    /// Heading gain k_ψ: yaw-rate reference per heading error (default 1.0, 1/s).
    pub heading_gain: f64,
    /// Yaw-rate gain k_r (default 4.0, 1/s).
    pub yaw_rate_gain: f64,
    /// Heading integral gain k_ψi (default 0.0, 1/s²); off by default, useful in a current.
    pub heading_integral_gain: f64,
    /// Heading error band inside which the heading integral runs (default 0.2, rad).
    pub heading_integral_band: f64,
    /// Surge gain k_u (default 3.0, 1/s): a 0.33 s surge time constant, fast enough for the
    /// formation and barrier references of the paper reproduction to be tracked without orbiting.
    pub surge_gain: f64,
    /// Surge integral gain k_ui (default 0.2, 1/s²).
    pub surge_integral_gain: f64,
    /// Surge error band inside which the surge integral runs (default 0.1, m/s).
    pub surge_integral_band: f64,
    /// Feed-forward cancellation of the Coriolis terms m22·v·r and the Munk moment
    /// (m11 − m22)·u·v with the measured velocity (default true).
    pub cancel_coupling: bool,
    /// Bandwidth ω of the current observer (default 0.5, rad/s; 0 turns the estimation off and
    /// the controller then tracks v_d as if the water were still). The estimate of a constant
    /// current settles with a time constant of about 2/ω (4 s at the default).
    pub current_observer: f64,
}

impl Default for GuidanceParams {
    fn default() -> Self {
        Self {
            speed_threshold: 1e-3,
            reverse_below: 0.3,
            hover_speed: 0.005,
            sideslip_compensation: true,
            sideslip_min_surge: 0.3,
            heading_slowdown: 3.0,
            heading_gain: 1.0,
            yaw_rate_gain: 4.0,
            heading_integral_gain: 0.0,
            heading_integral_band: 0.2,
            surge_gain: 3.0,
            surge_integral_gain: 0.2,
            surge_integral_band: 0.1,
            cancel_coupling: true,
            current_observer: 0.5,
        }
    }
}

impl GuidanceParams {
    /// Reject negative or non-finite gains and thresholds, naming the field.
    pub fn validate(&self) -> Result<(), crate::DynamicsError> {
        use crate::error::non_negative;
        non_negative("guidance.speed_threshold", self.speed_threshold)?;
        non_negative("guidance.reverse_below", self.reverse_below)?;
        non_negative("guidance.hover_speed", self.hover_speed)?;
        non_negative("guidance.sideslip_min_surge", self.sideslip_min_surge)?;
        non_negative("guidance.heading_slowdown", self.heading_slowdown)?;
        non_negative("guidance.heading_gain", self.heading_gain)?;
        non_negative("guidance.yaw_rate_gain", self.yaw_rate_gain)?;
        non_negative("guidance.heading_integral_gain", self.heading_integral_gain)?;
        non_negative("guidance.heading_integral_band", self.heading_integral_band)?;
        non_negative("guidance.surge_gain", self.surge_gain)?;
        non_negative("guidance.surge_integral_gain", self.surge_integral_gain)?;
        non_negative("guidance.surge_integral_band", self.surge_integral_band)?;
        non_negative("guidance.current_observer", self.current_observer)
    }
}

/// The damping slope per unit mass, as a fraction of the observer's bandwidth ω, below which
/// the current observer takes its weak-damping form (default 0.5: an axis with d/m < ω/2).
///
/// The standard form predicts ν̂ with its own dynamics and designs Γ = ω²·m/d per axis, for a
/// model in which the current reaches the velocity only through the damping. Along a weakly
/// damped axis that gain is large (CyberShip II: d22/m22 = 0.026 1/s, Γ_v = 9.5 at ω = 0.5),
/// and the paths the design leaves out dominate: a current error reaches the predicted yaw
/// rate through the Munk moment ((m11 − m22)/m33·u_r = 0.87 1/s for CyberShip II at
/// 0.3 m/s) and from there the sway through the Coriolis term (m11/m22)·u·r. CyberShip II's
/// estimate grew without bound on a straight run at u_max in still water (doubling in about
/// 1.5 s from t ≈ 10 s) and sat at its cap u_max from t ≈ 25 s on.
///
/// The weak form is built to be stable whatever the coupling (Fossen 2011 §11.3's velocity
/// observer made an adaptive observer with the measured state as regressor):
/// - the prediction evaluates the model at the measured ν, so that the prediction error
///   obeys ẽ̇ = −2ω·ẽ + B·c̃ (injection 2ω on every axis), the coupling terms gone;
/// - the update is V̂̇_c = R(ψ)·g·B_xyᵀ·ẽ_xy, with B_xy = [[a_u, r(1 − m22/m11)],
///   [r(m11/m22 − 1), a_v]] the sensitivity of (u̇, v̇) to the body-frame current and one
///   gain g = ω²/max(a_u, a_v)² for both axes.
///
/// With c̃ = V_c − V̂_c constant in the earth frame, and to first order in c̃ (B taken at the
/// present state), V = |ẽ_xy|²/2 + |c̃|²/(2g) then has V̇ = −2ω|ẽ_xy|² ≤ 0 (one g for both axes keeps the metric of c̃ fixed while the body turns),
/// and the yaw error is a stable filter of c̃ that feeds nothing back. Without a turn the
/// poles per axis are those of s² + 2ω·s + ω²·(a/max(a_u, a_v))²: a double pole at −ω on the
/// better damped axis (its gain no higher than the standard form's, whatever the step), a
/// slower estimate on the other (CyberShip II: a_v/a_u = 0.93). `crates/sim/tests/current.rs`
/// keeps every preset's estimate within 0.01 m/s of still water from four starting headings;
/// `crates/dynamics/tests/current.rs` estimates a 0.3·u_max current to 2 % for every preset,
/// and holds vehicles with damping slopes from 0.005 to 0.3 1/s (and quadratic damping)
/// within 5 % of u_max in still water and 5 % of a cross current. The three other presets
/// (d/m ≥ 0.33 1/s) take the standard form at the default ω. The batched guidance leaves a
/// vehicle in the weak form to this scalar controller.
pub const OBSERVER_WEAK_DAMPING: f64 = 0.5;

/// The weak form's update of V̂_c ([`OBSERVER_WEAK_DAMPING`]) in the body frame (m/s²,
/// surge and sway): g·B_xyᵀ·ẽ_xy from the prediction error `e` (m/s, m/s, rad/s) at bandwidth
/// `w` (rad/s), with the damping slopes `a_u`, `a_v` (1/s) and the yaw rate `r` (rad/s); zero
/// unless both slopes are positive.
#[inline(always)]
fn weak_observer_update(
    p: &MarineParams,
    w: f64,
    (a_u, a_v): (f64, f64),
    r: f64,
    e: Vector3<f64>,
) -> (f64, f64) {
    if !(a_u > 0.0 && a_v > 0.0) {
        return (0.0, 0.0);
    }
    let (b_uv, b_vu) = (r * (1.0 - p.m22 / p.m11), r * (p.m11 / p.m22 - 1.0));
    let a = if a_u >= a_v { a_u } else { a_v };
    let g = w * w / (a * a);
    let bu = a_u * e.x + b_vu * e.y;
    let bv = b_uv * e.x + a_v * e.y;
    (g * bu, g * bv)
}

/// Surge and heading controller with its integrator state and held heading; `Copy`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuidanceController {
    params: GuidanceParams,
    pub(crate) surge_integral: f64,
    pub(crate) heading_integral: f64,
    pub(crate) held_heading: Option<f64>,
    /// The current observer's estimate V̂_c (m/s, earth frame).
    pub(crate) current: Vector2<f64>,
    /// The observer's prediction ν̂ of this step's body-frame velocity over ground (m/s, m/s,
    /// rad/s); `None` before the first step.
    pub(crate) predicted: Option<Vector3<f64>>,
}

impl GuidanceController {
    /// A controller with zero integrators and no held heading.
    pub fn new(p: GuidanceParams) -> Self {
        Self {
            params: p,
            surge_integral: 0.0,
            heading_integral: 0.0,
            held_heading: None,
            current: Vector2::new(0.0, 0.0),
            predicted: None,
        }
    }

    /// The current estimate V̂_c (m/s, earth frame): zero with the observer off.
    pub fn current_estimate(&self) -> Vector2<f64> {
        self.current
    }

    /// The gains in use.
    pub fn params(&self) -> &GuidanceParams {
        &self.params
    }

    /// Replace the gains, keeping the integrator state.
    pub fn set_params(&mut self, p: GuidanceParams) {
        self.params = p;
    }

    /// Clear integrators and the held heading.
    pub fn reset(&mut self) {
        *self = Self::new(self.params);
    }

    /// Surge and heading references (u_d in m/s, ψ_d in (−π, π]) for the desired earth-frame
    /// velocity `v_desired` (m/s) of a vehicle of surge bound `u_max` (m/s, which scales the
    /// sideslip threshold). u_d is not capped at u_max here; [`GuidanceController::force`]
    /// caps it. A non-finite `v_desired` is treated as zero.
    pub fn reference(&self, v_desired: Vector2<f64>, s: &VehicleState, u_max: f64) -> (f64, f64) {
        self.reference_trig(&self.params, v_desired, s, s.eta.z.sin_cos(), u_max)
    }

    /// [`GuidanceController::reference`] with the gains `p` and `(sn, cs)` = (sin ψ, cos ψ) of
    /// `s` given.
    pub(crate) fn reference_trig(
        &self,
        p: &GuidanceParams,
        v_desired: Vector2<f64>,
        s: &VehicleState,
        (sn, cs): (f64, f64),
        u_max: f64,
    ) -> (f64, f64) {
        let speed = v_desired.norm();
        let held = wrap_angle(self.held_heading.unwrap_or(s.eta.z));
        let (threshold, hover, reverse) = (
            p.speed_threshold * u_max,
            p.hover_speed * u_max,
            p.reverse_below * u_max,
        );
        // Not finite, or below the threshold (NaN fails both comparisons).
        #[allow(
            clippy::manual_range_contains,
            reason = "measured faster than contains"
        )]
        if !(speed >= threshold && speed < f64::INFINITY) {
            return (0.0, held);
        }
        let psi = s.eta.z;
        // v_d in the body frame: along the bow and to starboard.
        let along = cs * v_desired.x + sn * v_desired.y;
        let across = -sn * v_desired.x + cs * v_desired.y;
        if speed < hover {
            // Station keeping: hold the heading, creep along it (forward or back).
            return (along, held);
        }
        // Course control: steer the velocity over ground, not the bow, onto v_d by removing
        // the sideslip β = atan2(v, u) (Fossen 2011, §10.3) while moving ahead. The error
        // e = ψ_d − ψ = atan2(v_d) − β − ψ is the angle of the body-frame v_d rotated by −β,
        // i.e. of (along, across)·(u, −v)-conjugate: one atan2, and cos e without a cosine.
        let (u, v) = (s.nu.x, s.nu.y);
        // Faded in over surges from `sideslip_min_surge`·u_max to twice that: the heading is
        // turned by β_w = atan2(w·v, u), w ∈ [0, 1], so the reference has no jump at the
        // threshold (a vehicle keeping station in a current sits right at a constant surge).
        let m = p.sideslip_min_surge * u_max;
        let w = if p.sideslip_compensation && u > m {
            if m > 0.0 { ((u - m) / m).min(1.0) } else { 1.0 }
        } else {
            0.0
        };
        let (ex, ey) = if w > 0.0 {
            let v = w * v;
            (along * u + across * v, across * u - along * v)
        } else {
            (along, across)
        };
        let e = crate::atan2(ey, ex);
        let norm = (ex * ex + ey * ey).sqrt();
        let psi_d = wrap_angle(psi + e);
        let n = p.heading_slowdown;
        // cⁿ, with the default n = 3 multiplied out (powf is the costliest call of a step).
        let pow = |c: f64| if n == 3.0 { c * c * c } else { c.powf(n) };
        // cos e = ex/|(ex, ey)|; where that norm is not a positive finite number (a non-finite
        // state, or an overflow of ex² for absurd speeds) the cosine itself, which gives the
        // old behaviour: NaN in, u_d = 0 out.
        let c = if norm > 0.0 && norm.is_finite() {
            ex / norm
        } else {
            e.cos()
        };
        if c < 0.0 && speed < reverse {
            return (-speed * pow(-c), wrap_angle(psi_d + std::f64::consts::PI));
        }
        (speed * pow(positive_part(c)), psi_d)
    }

    /// Bounded force τ = [τ_u, 0, τ_r] (N, N, N·m) for this step, updating the integrators over
    /// `dt` (s; non-positive or non-finite `dt` updates nothing). Never exceeds `params.limits`.
    pub fn force(
        &mut self,
        params: &MarineParams,
        s: &VehicleState,
        v_desired: Vector2<f64>,
        dt: f64,
    ) -> Vector3<f64> {
        let g = self.params;
        self.force_trig(&g, params, s, s.eta.z.sin_cos(), v_desired, dt)
    }

    /// [`GuidanceController::force`] with the gains `g` (read in place of the controller's own:
    /// a [`crate::Vehicle`] passes its model's, which saves copying them every step) and `trig`
    /// = (sin ψ, cos ψ) of `s` given.
    pub(crate) fn force_trig(
        &mut self,
        g: &GuidanceParams,
        params: &MarineParams,
        s: &VehicleState,
        trig: (f64, f64),
        v_desired: Vector2<f64>,
        dt: f64,
    ) -> Vector3<f64> {
        let lim = params.limits;
        let observe = g.current_observer > 0.0 && dt > 0.0 && dt < f64::INFINITY;
        // The observer's correction from this step's prediction error ẽ = ν − ν̂.
        let (sn, cs) = trig;
        let mut injection = Vector3::zeros();
        let mut weak = false;
        if observe && let Some(p) = self.predicted {
            let e = s.nu - p;
            let w = g.current_observer;
            let ur = s.nu.x - (cs * self.current.x + sn * self.current.y);
            let vr = s.nu.y - (-sn * self.current.x + cs * self.current.y);
            // Damping slopes per unit mass at the present water speed (1/s).
            let a_u = positive_part(params.d11 + params.quadratic[0] * ur.abs()) / params.m11;
            let a_v = positive_part(params.d22 + params.quadratic[1] * vr.abs()) / params.m22;
            let floor = OBSERVER_WEAK_DAMPING * w;
            weak = !(a_u >= floor && a_v >= floor);
            let (gu, gv) = if weak {
                weak_observer_update(params, w, (a_u, a_v), s.nu.z, e)
            } else {
                let gain = |a: f64| if a > 0.0 { w * w / a } else { 0.0 };
                (gain(a_u) * e.x, gain(a_v) * e.y)
            };
            let mut c = self.current + dt * Vector2::new(cs * gu - sn * gv, sn * gu + cs * gv);
            let n = c.norm();
            // `n < ∞`: finite (a norm is ≥ 0 or NaN, which fails the comparison).
            if n < f64::INFINITY {
                if n > lim.u_max {
                    c *= lim.u_max / n;
                }
            } else {
                c = Vector2::zeros();
            }
            self.current = c;
            injection = if weak {
                2.0 * w * e
            } else {
                Vector3::new(
                    positive_part(2.0 * w - a_u) * e.x,
                    positive_part(2.0 * w - a_v) * e.y,
                    2.0 * w * e.z,
                )
            };
        }
        // The motion through the water: v_d − V̂_c, and ν_r = ν − R(ψ)ᵀV̂_c.
        let c = self.current;
        let relative = VehicleState {
            eta: s.eta,
            nu: Vector3::new(
                s.nu.x - (cs * c.x + sn * c.y),
                s.nu.y - (-sn * c.x + cs * c.y),
                s.nu.z,
            ),
        };
        let ground = s;
        let s = &relative;
        let (u_ref, psi_d) = self.reference_trig(g, v_desired - c, s, trig, lim.u_max);
        if psi_d.is_finite() {
            self.held_heading = Some(psi_d);
        }
        let u_d = u_ref.clamp(-lim.u_max, lim.u_max);
        let (u, v, r) = (s.nu.x, s.nu.y, s.nu.z);
        let cancel = if g.cancel_coupling { 1.0 } else { 0.0 };

        let e_psi = wrap_angle(psi_d - s.eta.z);
        let r_d = clip(g.heading_gain * e_psi, lim.r_max);
        let tau_r = params.m33
            * (g.yaw_rate_gain * (r_d - r) + g.heading_integral_gain * self.heading_integral)
            + (params.d33 + params.quadratic[2] * r_d.abs()) * r_d
            - cancel * (params.m11 - params.m22) * u * v;

        let e_u = u_d - u;
        let tau_u = params.m11 * (g.surge_gain * e_u + g.surge_integral_gain * self.surge_integral)
            + params.steady_surge_force(u_d)
            - cancel * params.m22 * v * r;

        let tau = lim.saturate_force(Vector3::new(tau_u, 0.0, tau_r));
        if observe {
            // Predict the next step's velocity over ground: ν̂ + dt·(f(ψ, ν̂, τ, V̂_c) + L ẽ),
            // f at the measured ν in the weak form ([`OBSERVER_WEAK_DAMPING`]).
            let p = self.predicted.unwrap_or(ground.nu);
            // The heading is the state's own, so its (sin ψ, cos ψ) is `trig`.
            let f = params.derivative_trig(
                &VehicleState {
                    eta: ground.eta,
                    nu: if weak { ground.nu } else { p },
                },
                trig,
                tau,
                c,
            );
            let next = p + dt * (f.nu + injection);
            // A finite sum means finite terms (the common case in one test); else look at each.
            let finite =
                crate::finite(next.x + next.y + next.z) || next.iter().all(|x| x.is_finite());
            self.predicted = finite.then_some(next);
        }
        if dt > 0.0 && dt < f64::INFINITY {
            if e_u.abs() < g.surge_integral_band && tau_u.abs() < lim.tau_u_max {
                self.surge_integral += e_u * dt;
            }
            if e_psi.abs() < g.heading_integral_band && tau_r.abs() < lim.tau_r_max {
                self.heading_integral += e_psi * dt;
            }
        }
        tau
    }
}

/// max(x, 0) by a comparison: x where x > 0, else +0 (NaN and −0 included). The same value as
/// `x.max(0.0)` but for the sign of a zero, and the same operation in every lane of the batched
/// guidance (`f64::max` does not specify which zero it returns).
#[inline(always)]
pub(crate) fn positive_part(x: f64) -> f64 {
    if x > 0.0 { x } else { 0.0 }
}
