//! # towfleet-dynamics: the vehicle layer
//!
//! Underactuated 3-DOF horizontal-plane vehicles (the paper's Section 2, eq. 1-2 and
//! Assumption 1), their integrators, ocean currents, and the guidance that turns a desired
//! planar velocity from the task layer into bounded forces.
//!
//! ## Model (eq. 1-2)
//!
//! Pose η = [x, y, ψ] (m, m, rad, earth frame) and body velocity ν = [u, v, r] (m/s, m/s,
//! rad/s):
//!
//! ```text
//! η̇ = J(η) ν,            J(η) = R(ψ) = [[cos ψ, −sin ψ, 0], [sin ψ, cos ψ, 0], [0, 0, 1]]   (1)
//! M ν̇ = −C(ν)ν − D(ν)ν + τ,   τ = [τ_u, 0, τ_r]                                                (2)
//! M = diag(m11, m22, m33),  C(ν) = [[0, 0, −m22 v], [0, 0, m11 u], [m22 v, −m11 u, 0]],
//! −C(ν)ν = [m22·v·r, −m11·u·r, (m11 − m22)·u·v],
//! D(ν)ν  = [d11 u + d_uu|u|u, d22 v + d_vv|v|v, d33 r + d_rr|r|r].
//! ```
//!
//! The yaw row of −C(ν)ν is the Munk moment (m11 − m22)uv; with m22 > m11 it is destabilising,
//! and the AUV presets are directionally unstable on a straight course above
//! u² = d22·d33 / (m11(m22 − m11)) (about 0.68 m/s for [`Preset::SmallAuv`]): open loop they
//! drift into a turn, closed loop the heading controller holds them. C is skew-symmetric, so
//! with τ = 0 the kinetic energy ½νᵀMν decays at the rate νᵀD(ν)ν ≥ 0.
//!
//! There is no sway force: the vehicle is underactuated.
//!
//! ## Ocean current
//!
//! An earth-frame current V_c acts through the water-relative velocity (Fossen 2011, §10.3):
//! ν_c = R(ψ)ᵀ[V_c; 0], ν_r = ν − ν_c, and eq. 2 is applied to ν_r:
//! M ν̇_r = −C(ν_r)ν_r − D(ν_r)ν_r + τ. For a constant, irrotational current this is exact with
//! the rigid-body Coriolis matrix parametrised independently of linear velocity (Fossen's
//! Property 10.1); the state keeps ν (over ground), with ν̇ = ν̇_r + ν̇_c and
//! ν̇_c = [r·v_c, −r·u_c, 0]. A slowly varying current ([`GaussMarkovCurrent`]) is sampled once
//! per step and held over it; the term R(ψ)ᵀV̇_c is neglected, which is the usual
//! approximation when the correlation time is long against the vehicle's time constants
//! (m11/d11 ≈ 3 s for the AUV sets).
//!
//! ## Assumption 1
//!
//! |u| ≤ ū, |v| ≤ v̄, |r| ≤ r̄, |τ_u| ≤ τ̄_u, |τ_r| ≤ τ̄_r are the fields of [`Limits`]; see
//! there for which are enforced (forces: saturation; u and r: references) and which are only
//! reported (sway).
//!
//! ## Guidance
//!
//! [`GuidanceController`]: ψ_d = atan2(v_dy, v_dx) − β (course control with the sideslip β
//! removed, faded in above a fraction of ū, [`GuidanceParams::sideslip_min_surge`]),
//! u_d = |v_d|·max(0, cos e_ψ)ⁿ capped at ū (n = 3 by default); slow desired velocities behind
//! the vehicle are followed in reverse, and below a hover speed the heading is held (see
//! [`GuidanceParams`]). Then surge PI and heading cascade controllers with model feed-forward,
//! saturated. A current observer estimates the ocean current from the vehicle's own model and
//! its measured velocity over ground, and the references are computed for the motion through
//! the water (v_d − V̂_c): see [`GuidanceParams::current_observer`].
//! Heading errors use [`wrap_angle`], so turns across ±π go the short way.
//!
//! ## Integration
//!
//! [`rk4_step`] / [`euler_step`] (fixed step, used by [`Vehicle::step`] with τ held over the
//! step) and [`DormandPrince45`] (adaptive, for accuracy-critical runs and reference
//! solutions, with Hairer's continuous extension: [`DormandPrince45::integrate_dense`] samples
//! a trajectory at any times without restarting). [`simulate_open_loop`] takes either
//! ([`OpenLoopMethod`]). All work on stack-allocated [`OdeState`]s; a step allocates nothing.
//!
//! ## Architecture invariant
//!
//! This crate knows nothing of files, TOML, graphs or tasks: it depends on no other towfleet
//! crate and on no serialisation crate. Configuration names map onto [`Preset`] via `FromStr`.

#![deny(missing_docs)]

mod angle;
mod batch;
pub mod cable;
mod current;
mod envelope;
mod error;
mod guidance;
mod integrate;
mod maneuver;
mod model;
mod vehicle;

pub use angle::{ATAN2_DIRECT_LIMIT, ATAN2_DIRECT_MIN, atan2};
pub use batch::{LANES as BATCH_LANES, simd_available};
pub use cable::{
    CableParams, EndBody, EndState, GRAVITY, LowerEnd, LumpedCable, MAX_ACTIVE_SET_PASSES,
    MIN_SEGMENT, SEA_WATER_DENSITY,
};
pub use current::{Current, GaussMarkovCurrent, GaussMarkovDefaults};
pub use envelope::{
    ENVELOPE_DT, ENVELOPE_SAMPLES, PRESET_ENVELOPE_ROUNDING, PRESET_ENVELOPES, REACTION_CREEP,
    REACTION_HORIZON, ReactionEnvelope, SETTLED_COURSE, reaction_distance,
};
pub use error::{DynamicsError, PRESET_NAMES};
pub use guidance::{GuidanceController, GuidanceParams, OBSERVER_WEAK_DAMPING};
pub use integrate::{
    DormandPrince45, Dp45Solution, Dp45Step, Integrator, OdeState, euler_step, rk4_step,
};
pub use maneuver::{
    ForceSchedule, MAX_OPEN_LOOP_STEPS, NewtonParams, OpenLoopMethod, SteadyTurn, Trajectory,
    ZigZag, simulate_open_loop, steady_turn, steady_turn_with, turning_circle, zigzag,
};
pub use model::{
    Axis, Limits, MarineParams, Preset, SMALL_ANGLE, SMALLER_ANGLE, VehicleState, rotate,
    rotate_small, rotate_to_body,
};
pub use vehicle::{KinematicParams, TRIG_REFRESH_STEPS, Vehicle, VehicleModel};

/// The linear-algebra crate of the public API (re-exported so versions always match).
pub use nalgebra;

/// Scalar type of the crate.
pub type Real = f64;

/// Wrap an angle (rad) to (−π, π]. −π maps to π; non-finite input returns NaN.
///
/// ```
/// use std::f64::consts::PI;
/// use towfleet_dynamics::wrap_angle;
/// assert_eq!(wrap_angle(-PI), PI);
/// assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
/// ```
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        return a;
    }
    if !a.is_finite() {
        return f64::NAN;
    }
    let w = a.rem_euclid(TAU); // [0, 2π], 2π only by rounding
    if w > PI { w - TAU } else { w }
}

/// Whether `x` is finite, as `x.is_finite()`, in two instructions: x − x is 0 exactly when x
/// is finite (∞ − ∞ and NaN − NaN are NaN), where `is_finite` compiles to integer bit tests.
/// For the step's loops, on sums of several components (a finite sum means finite terms).
#[inline(always)]
#[allow(clippy::eq_op, reason = "x − x is the test: NaN unless x is finite")]
pub(crate) fn finite(x: f64) -> bool {
    x - x == 0.0
}
