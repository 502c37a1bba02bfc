//! The 3-DOF horizontal-plane marine model of the paper's eq. 1-2, its parameters and presets.
//!
//! See the crate documentation for the equations. Everything here is per-vehicle and uses
//! nalgebra static types only: [`MarineParams::derivative`] allocates nothing.

use core::str::FromStr;

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::error::{self, DynamicsError, PRESET_NAMES};
use crate::integrate::OdeState;

/// State of one vehicle: pose η = [x, y, ψ] (m, m, rad, earth frame, ψ from the x axis towards
/// y) and body-frame velocity over ground ν = [u, v, r] (m/s, m/s, rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleState {
    /// η = [x, y, ψ] (m, m, rad).
    pub eta: Vector3<f64>,
    /// ν = [u, v, r] (m/s, m/s, rad/s), velocity over ground in the body frame.
    pub nu: Vector3<f64>,
}

impl VehicleState {
    /// At rest at position (x, y) (m) with heading ψ (rad).
    pub fn at_rest(x: f64, y: f64, psi: f64) -> Self {
        Self {
            eta: Vector3::new(x, y, psi),
            nu: Vector3::zeros(),
        }
    }

    /// Planar position [x, y] (m).
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.eta.x, self.eta.y)
    }

    /// Earth-frame velocity over ground [ẋ, ẏ] = R(ψ)[u, v] (m/s).
    pub fn ground_velocity(&self) -> Vector2<f64> {
        rotate(self.eta.z, Vector2::new(self.nu.x, self.nu.y))
    }

    /// Whether all six components are finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        let (e, n) = (&self.eta, &self.nu);
        // One test for the common case (called every step): a sum of finite numbers is finite
        // unless it overflows, and any NaN or infinity makes it non-finite; only then look at
        // the six components.
        crate::finite(e.x + e.y + e.z + n.x + n.y + n.z)
            || (e.x.is_finite()
                & e.y.is_finite()
                & e.z.is_finite()
                & n.x.is_finite()
                & n.y.is_finite()
                & n.z.is_finite())
    }
}

impl Default for VehicleState {
    fn default() -> Self {
        Self::at_rest(0.0, 0.0, 0.0)
    }
}

/// Rotate a planar body-frame vector into the earth frame: R(ψ)·a (the upper-left block of the
/// paper's J(η), eq. 1).
#[inline]
pub fn rotate(psi: f64, a: Vector2<f64>) -> Vector2<f64> {
    let (s, c) = psi.sin_cos();
    Vector2::new(c * a.x - s * a.y, s * a.x + c * a.y)
}

/// Largest angle increment (rad) that [`rotate_small`] handles by its series (default 0.05):
/// there the truncation errors of the series, below |δ|¹¹/11! ≈ 1.2·10⁻²² for sin and
/// |δ|¹⁰/10! ≈ 2.7·10⁻²⁰ for cos, are far below one ulp; larger increments call `sin_cos`.
pub const SMALL_ANGLE: f64 = 0.05;

/// Largest angle increment (rad) for which [`rotate_small`] uses its shorter series (default
/// 0.0125, the increments h·r of a 0.01 s step at 1.25 rad/s): δ − δ³/3! + δ⁵/5! and
/// 1 − δ²/2! + δ⁴/4! − δ⁶/6!, whose truncation errors, below |δ|⁷/7! ≈ 9.5·10⁻¹⁸ and
/// |δ|⁸/8! ≈ 1.5·10⁻²⁰, are still far below one ulp of 1.
pub const SMALLER_ANGLE: f64 = 0.0125;

/// (sin(ψ + δ), cos(ψ + δ)) from `trig` = (sin ψ, cos ψ) by the angle-sum formulas, with sin δ
/// and cos δ from their Taylor series when |δ| ≤ [`SMALL_ANGLE`] (shorter ones up to
/// [`SMALLER_ANGLE`]); otherwise (or for a
/// non-finite δ) `(psi + delta).sin_cos()`. The absolute error is a few ulp of 1 (within
/// 4·10⁻¹⁶ of `sin_cos(ψ + δ)`, property-tested), not a relative error near a zero crossing.
#[inline]
pub fn rotate_small((s, c): (f64, f64), psi: f64, delta: f64) -> (f64, f64) {
    let size = delta.abs();
    // `!(size <= …)`: beyond the small angle, or NaN (which fails the comparison), in one test.
    #[allow(
        clippy::neg_cmp_op_on_partial_ord,
        reason = "the negation is the NaN test"
    )]
    if !(size <= SMALL_ANGLE) {
        return (psi + delta).sin_cos();
    }
    let d2 = delta * delta;
    let (sd, cd) = if size <= SMALLER_ANGLE {
        // δ − δ³/3! + δ⁵/5! and 1 − δ²/2! + δ⁴/4! − δ⁶/6! (see SMALLER_ANGLE).
        (
            delta * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0)),
            1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0)),
        )
    } else {
        // Horner forms of δ − δ³/3! + … + δ⁹/9! and 1 − δ²/2! + … + δ⁸/8!.
        (
            delta * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0)))),
            1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0))),
        )
    };
    (s * cd + c * sd, c * cd - s * sd)
}

/// Rotate a planar earth-frame vector into the body frame: R(ψ)ᵀ·a.
#[inline]
pub fn rotate_to_body(psi: f64, a: Vector2<f64>) -> Vector2<f64> {
    let (s, c) = psi.sin_cos();
    Vector2::new(c * a.x + s * a.y, -s * a.x + c * a.y)
}

/// The bounds of the paper's Assumption 1.
///
/// How each is applied:
/// - `tau_u_max`, `tau_r_max`: hard actuator saturation. [`crate::Vehicle::step`], the guidance
///   controller and [`crate::simulate_open_loop`] clip τ with [`Limits::saturate_force`];
///   [`MarineParams::derivative`] itself is the unsaturated physics.
/// - `u_max`: the guidance never asks for more surge than this; the state is not clamped (a
///   current or a transient may exceed it, and [`Limits::velocity_excess`] reports that).
/// - `r_max`: the heading controller's yaw-rate reference is clipped to it.
/// - `v_max`: sway is not actuated, so it cannot be enforced; it is reported only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Largest surge speed |u| the guidance requests (m/s).
    pub u_max: f64,
    /// Sway speed bound |v|, reported not enforced (m/s).
    pub v_max: f64,
    /// Largest yaw rate |r| the heading controller requests (rad/s).
    pub r_max: f64,
    /// Surge force saturation |τ_u| (N).
    pub tau_u_max: f64,
    /// Yaw moment saturation |τ_r| (N·m).
    pub tau_r_max: f64,
}

/// Which velocity bound was exceeded (see [`Limits::velocity_excess`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    /// Surge, u.
    Surge,
    /// Sway, v.
    Sway,
    /// Yaw rate, r.
    Yaw,
}

impl Limits {
    /// Reject non-finite or non-positive bounds, naming the field.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        error::positive("limits.u_max", self.u_max)?;
        error::positive("limits.v_max", self.v_max)?;
        error::positive("limits.r_max", self.r_max)?;
        error::positive("limits.tau_u_max", self.tau_u_max)?;
        error::positive("limits.tau_r_max", self.tau_r_max)
    }

    /// Clip τ = [τ_u, τ_y, τ_r] to the actuator bounds. The sway component is set to 0 (the
    /// vehicle is underactuated); a non-finite component becomes 0.
    #[inline]
    pub fn saturate_force(&self, tau: Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            clip(tau.x, self.tau_u_max),
            0.0,
            clip(tau.z, self.tau_r_max),
        )
    }

    /// The first velocity component whose magnitude exceeds its bound by more than the
    /// relative `margin` (dimensionless, e.g. 0.01 for 1 %), with its value, or `None`.
    pub fn velocity_excess(&self, nu: &Vector3<f64>, margin: f64) -> Option<(Axis, f64)> {
        let f = 1.0 + margin.max(0.0);
        if nu.x.abs() > self.u_max * f {
            Some((Axis::Surge, nu.x))
        } else if nu.y.abs() > self.v_max * f {
            Some((Axis::Sway, nu.y))
        } else if nu.z.abs() > self.r_max * f {
            Some((Axis::Yaw, nu.z))
        } else {
            None
        }
    }
}

/// Clip `x` to [−bound, bound]; NaN becomes 0.
#[inline]
pub(crate) fn clip(x: f64, bound: f64) -> f64 {
    // Comparisons rather than `f64::clamp`, whose check of its bounds (a panic on a NaN or
    // negative `bound`) and NaN handling cost more than the clip itself here: the same value
    // for every `bound` ≥ 0, and no panic for the others.
    if x > bound {
        bound
    } else if x < -bound {
        -bound
    } else if x.is_nan() {
        0.0
    } else {
        x
    }
}

/// Parameters of the 3-DOF model of eq. 2: diagonal inertia (rigid body plus added mass) M,
/// diagonal linear damping D, optional quadratic damping, and the bounds of Assumption 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarineParams {
    /// Surge inertia m11 = m − X_u̇ (kg).
    pub m11: f64,
    /// Sway inertia m22 = m − Y_v̇ (kg).
    pub m22: f64,
    /// Yaw inertia m33 = I_z − N_ṙ (kg·m²).
    pub m33: f64,
    /// Linear surge damping d11 = −X_u (kg/s).
    pub d11: f64,
    /// Linear sway damping d22 = −Y_v (kg/s).
    pub d22: f64,
    /// Linear yaw damping d33 = −N_r (kg·m²/s).
    pub d33: f64,
    /// Quadratic damping [d_uu (kg/m), d_vv (kg/m), d_rr (kg·m²)] acting as d_uu|u|u etc.
    /// (default 0 for every preset).
    pub quadratic: [f64; 3],
    /// Bounds of Assumption 1.
    pub limits: Limits,
}

/// Named parameter sets. Parse from the config names with [`FromStr`]; [`Preset::name`] gives
/// the name back.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Preset {
    /// CyberShip II, a 1:70 scale model supply ship (1.255 m, 23.8 kg): inertia and linear
    /// damping from Skjetne, Smogeli and Fossen (2004), "A nonlinear ship manoeuvering model:
    /// identification and adaptive control with experiments for a model ship", Modeling,
    /// Identification and Control 25(1). Only the linear damping is kept, as given in issue 4.
    /// Limits are assumed (not from that paper): 0.3 m/s, 2 N, 1.5 N·m.
    /// Name `"cybership2"`.
    CyberShip2,
    /// The underactuated AUV set widely used in tracking-control studies (m11 = 215 kg,
    /// m22 = 265 kg, m33 = 80 kg·m², d11 = 70 kg/s, d22 = 100 kg/s, d33 = 50 kg·m²/s), values as
    /// listed in issue 4; the original hull is not identified here. Limits assumed: 2 m/s,
    /// 300 N, 150 N·m. Name `"small_auv"`.
    SmallAuv,
    /// A controllable two-part towfish (secondary towed body, about 2 m, 100 kg). The numbers
    /// are **assumed**, of published scale for such bodies but not taken from one source; they
    /// are chosen so the straight course is directionally stable up to u_max (large sway/yaw
    /// damping from the tail fins), unlike the AUV sets. The cable is neglected, as in the
    /// paper's Section 2 ("in a small area ... the towfish is regarded as an AUV").
    /// Limits: 1 m/s (the paper's Section 4 maximum velocity), 80 N, 60 N·m. Name `"towfish"`.
    Towfish,
    /// The set used by the paper reproduction. The paper gives no numbers: this is the
    /// [`Preset::SmallAuv`] model with the paper's Section 4 maximum velocity, u_max = 1 m/s,
    /// v_max = 0.5 m/s, r_max = 1 rad/s, τ_u ≤ 200 N (steady 1 m/s needs d11·1 = 70 N) and
    /// τ_r ≤ 150 N·m (steady 1 rad/s needs d33·1 = 50 N·m plus the Munk moment).
    /// Name `"paper_default"`.
    PaperDefault,
}

impl Preset {
    /// Every preset, in the order of [`PRESET_NAMES`].
    pub const ALL: [Preset; 4] = [
        Preset::CyberShip2,
        Preset::SmallAuv,
        Preset::Towfish,
        Preset::PaperDefault,
    ];

    /// The config name: `"cybership2"`, `"small_auv"`, `"towfish"` or `"paper_default"`.
    pub fn name(self) -> &'static str {
        match self {
            Preset::CyberShip2 => PRESET_NAMES[0],
            Preset::SmallAuv => PRESET_NAMES[1],
            Preset::Towfish => PRESET_NAMES[2],
            Preset::PaperDefault => PRESET_NAMES[3],
        }
    }
}

impl core::fmt::Display for Preset {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Preset {
    type Err = DynamicsError;

    /// Parse a config name (exact, lower case); an unknown name yields
    /// [`DynamicsError::UnknownPreset`] listing the valid names.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| DynamicsError::UnknownPreset {
                name: s.to_owned(),
                valid: PRESET_NAMES,
            })
    }
}

impl MarineParams {
    /// The parameter set of a [`Preset`].
    pub fn preset(p: Preset) -> MarineParams {
        match p {
            Preset::CyberShip2 => MarineParams {
                m11: 25.8,
                m22: 33.8,
                m33: 2.76,
                d11: 0.7225,
                d22: 0.8897,
                d33: 1.9,
                quadratic: [0.0; 3],
                limits: Limits {
                    u_max: 0.3,
                    v_max: 0.3,
                    r_max: 0.5,
                    tau_u_max: 2.0,
                    tau_r_max: 1.5,
                },
            },
            Preset::SmallAuv => MarineParams {
                m11: 215.0,
                m22: 265.0,
                m33: 80.0,
                d11: 70.0,
                d22: 100.0,
                d33: 50.0,
                quadratic: [0.0; 3],
                limits: Limits {
                    u_max: 2.0,
                    v_max: 1.0,
                    r_max: 1.0,
                    tau_u_max: 300.0,
                    tau_r_max: 150.0,
                },
            },
            Preset::Towfish => MarineParams {
                m11: 120.0,
                m22: 190.0,
                m33: 40.0,
                d11: 40.0,
                d22: 200.0,
                d33: 60.0,
                quadratic: [0.0; 3],
                limits: Limits {
                    u_max: 1.0,
                    v_max: 0.5,
                    r_max: 0.8,
                    tau_u_max: 80.0,
                    tau_r_max: 60.0,
                },
            },
            Preset::PaperDefault => MarineParams {
                limits: Limits {
                    u_max: 1.0,
                    v_max: 0.5,
                    r_max: 1.0,
                    tau_u_max: 200.0,
                    tau_r_max: 150.0,
                },
                ..MarineParams::preset(Preset::SmallAuv)
            },
        }
    }

    /// Reject non-positive or non-finite inertia, negative or non-finite damping and invalid
    /// limits, naming the field ([`DynamicsError::InvalidParameter`]).
    pub fn validate(&self) -> Result<(), DynamicsError> {
        error::positive("m11", self.m11)?;
        error::positive("m22", self.m22)?;
        error::positive("m33", self.m33)?;
        error::non_negative("d11", self.d11)?;
        error::non_negative("d22", self.d22)?;
        error::non_negative("d33", self.d33)?;
        error::non_negative("d_uu", self.quadratic[0])?;
        error::non_negative("d_vv", self.quadratic[1])?;
        error::non_negative("d_rr", self.quadratic[2])?;
        self.limits.validate()
    }

    /// Inertia matrix M = diag(m11, m22, m33).
    pub fn mass_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::new(self.m11, self.m22, self.m33))
    }

    /// The paper's Coriolis–centripetal matrix C(ν) (eq. 2), including added mass:
    /// `[[0, 0, −m22 v], [0, 0, m11 u], [m22 v, −m11 u, 0]]`. It is skew-symmetric.
    pub fn coriolis_matrix(&self, nu: &Vector3<f64>) -> Matrix3<f64> {
        let (u, v) = (nu.x, nu.y);
        Matrix3::new(
            0.0,
            0.0,
            -self.m22 * v,
            0.0,
            0.0,
            self.m11 * u,
            self.m22 * v,
            -self.m11 * u,
            0.0,
        )
    }

    /// −C(ν)ν = [m22·v·r, −m11·u·r, (m11 − m22)·u·v]; the yaw row is the Munk moment.
    #[inline]
    pub fn coriolis_force(&self, nu: &Vector3<f64>) -> Vector3<f64> {
        let (u, v, r) = (nu.x, nu.y, nu.z);
        Vector3::new(
            self.m22 * v * r,
            -self.m11 * u * r,
            (self.m11 - self.m22) * u * v,
        )
    }

    /// Damping force D(ν)ν = [d11 u + d_uu|u|u, d22 v + d_vv|v|v, d33 r + d_rr|r|r].
    #[inline]
    pub fn damping_force(&self, nu: &Vector3<f64>) -> Vector3<f64> {
        let [quu, qvv, qrr] = self.quadratic;
        Vector3::new(
            (self.d11 + quu * nu.x.abs()) * nu.x,
            (self.d22 + qvv * nu.y.abs()) * nu.y,
            (self.d33 + qrr * nu.z.abs()) * nu.z,
        )
    }

    /// Body-frame acceleration of the water-relative velocity,
    /// ν̇_r = M⁻¹(−C(ν_r)ν_r − D(ν_r)ν_r + τ) (eq. 2 written in ν_r).
    #[inline]
    pub fn relative_acceleration(&self, nu_r: &Vector3<f64>, tau: &Vector3<f64>) -> Vector3<f64> {
        let f = self.coriolis_force(nu_r) - self.damping_force(nu_r) + tau;
        Vector3::new(f.x / self.m11, f.y / self.m22, f.z / self.m33)
    }

    /// The state derivative (η̇, ν̇) returned as a [`VehicleState`] (`eta` holds η̇, `nu` holds
    /// ν̇), for force τ (N, N, N·m, used as given: saturate it first) and an earth-frame
    /// current V_c (m/s).
    ///
    /// η̇ = R(ψ)ν (eq. 1); ν_c = R(ψ)ᵀ[V_c; 0], ν_r = ν − ν_c; ν̇ = ν̇_r + ν̇_c with ν̇_r from
    /// eq. 2 in the relative velocity and ν̇_c = [r·v_c, −r·u_c, 0], the rotation of a current
    /// that is constant in the earth frame. See the crate docs for the approximation used when
    /// the current varies slowly. With V_c = 0 this is exactly eq. 1-2.
    #[inline]
    pub fn derivative(
        &self,
        s: &VehicleState,
        tau: Vector3<f64>,
        current: Vector2<f64>,
    ) -> VehicleState {
        self.derivative_trig(s, s.eta.z.sin_cos(), tau, current)
    }

    /// [`MarineParams::derivative`] with `trig` = (sin ψ, cos ψ) of `s` given: the same
    /// arithmetic, bit for bit, when `trig` is `s.eta.z.sin_cos()`.
    #[inline]
    pub(crate) fn derivative_trig(
        &self,
        s: &VehicleState,
        (sn, cs): (f64, f64),
        tau: Vector3<f64>,
        current: Vector2<f64>,
    ) -> VehicleState {
        let nu = s.nu;
        let eta_dot = Vector3::new(cs * nu.x - sn * nu.y, sn * nu.x + cs * nu.y, nu.z);
        let uc = cs * current.x + sn * current.y;
        let vc = -sn * current.x + cs * current.y;
        let nu_r = Vector3::new(nu.x - uc, nu.y - vc, nu.z);
        let nu_r_dot = self.relative_acceleration(&nu_r, &tau);
        let nu_c_dot = Vector3::new(nu.z * vc, -nu.z * uc, 0.0);
        VehicleState {
            eta: eta_dot,
            nu: nu_r_dot + nu_c_dot,
        }
    }

    /// One classical RK4 step of size `h` (s) of eq. 1-2 with τ and V_c held constant: the
    /// same scheme as [`crate::integrate::rk4_step`] on [`MarineParams::derivative`], computed
    /// with one `sin_cos` per step instead of four. The stage headings ψ + δ differ from ψ by
    /// δ = (h/2)·r or h·r, and their sine and cosine come from rotating (sin ψ, cos ψ) by δ
    /// ([`rotate_small`]); M⁻¹ is formed once. The result agrees with the generic path to
    /// rounding (a property test checks 1e-12 relative), and is as deterministic.
    #[inline]
    pub fn rk4_step(
        &self,
        s: &VehicleState,
        tau: Vector3<f64>,
        current: Vector2<f64>,
        h: f64,
    ) -> VehicleState {
        self.rk4_step_trig(s, s.eta.z.sin_cos(), tau, current, h)
    }

    /// [`MarineParams::rk4_step`] with `trig` = (sin ψ, cos ψ) of `s` given.
    #[inline]
    pub(crate) fn rk4_step_trig(
        &self,
        s: &VehicleState,
        trig: (f64, f64),
        tau: Vector3<f64>,
        current: Vector2<f64>,
        h: f64,
    ) -> VehicleState {
        let inv_m = Vector3::new(1.0 / self.m11, 1.0 / self.m22, 1.0 / self.m33);
        // Component by component: nalgebra's `==` folds an iterator (the same test).
        if current.x == 0.0 && current.y == 0.0 {
            return self.rk4_still_water(s, trig, tau, h, inv_m);
        }
        let f = |x: &VehicleState, (sn, cs): (f64, f64)| {
            let nu = x.nu;
            let eta_dot = Vector3::new(cs * nu.x - sn * nu.y, sn * nu.x + cs * nu.y, nu.z);
            let uc = cs * current.x + sn * current.y;
            let vc = -sn * current.x + cs * current.y;
            let nu_r = Vector3::new(nu.x - uc, nu.y - vc, nu.z);
            let force = self.coriolis_force(&nu_r) - self.damping_force(&nu_r) + tau;
            VehicleState {
                eta: eta_dot,
                nu: force.component_mul(&inv_m) + Vector3::new(nu.z * vc, -nu.z * uc, 0.0),
            }
        };
        let psi = s.eta.z;
        let k1 = f(s, trig);
        let k2 = f(
            &s.add_scaled(0.5 * h, &k1),
            rotate_small(trig, psi, 0.5 * h * k1.eta.z),
        );
        let k3 = f(
            &s.add_scaled(0.5 * h, &k2),
            rotate_small(trig, psi, 0.5 * h * k2.eta.z),
        );
        let k4 = f(&s.add_scaled(h, &k3), rotate_small(trig, psi, h * k3.eta.z));
        s.add_scaled(h / 6.0, &k1)
            .add_scaled(h / 3.0, &k2)
            .add_scaled(h / 3.0, &k3)
            .add_scaled(h / 6.0, &k4)
    }

    /// [`MarineParams::rk4_step_trig`] in still water (V_c = 0): the same stages without the
    /// current's terms (ν_r = ν, ν̇_c = 0), which in still water only add and subtract zeros.
    #[inline]
    fn rk4_still_water(
        &self,
        s: &VehicleState,
        trig: (f64, f64),
        tau: Vector3<f64>,
        h: f64,
        inv_m: Vector3<f64>,
    ) -> VehicleState {
        let f = |x: &VehicleState, (sn, cs): (f64, f64)| {
            let nu = x.nu;
            let force = self.coriolis_force(&nu) - self.damping_force(&nu) + tau;
            VehicleState {
                eta: Vector3::new(cs * nu.x - sn * nu.y, sn * nu.x + cs * nu.y, nu.z),
                nu: force.component_mul(&inv_m),
            }
        };
        let psi = s.eta.z;
        let k1 = f(s, trig);
        let k2 = f(
            &s.add_scaled(0.5 * h, &k1),
            rotate_small(trig, psi, 0.5 * h * k1.eta.z),
        );
        let k3 = f(
            &s.add_scaled(0.5 * h, &k2),
            rotate_small(trig, psi, 0.5 * h * k2.eta.z),
        );
        let k4 = f(&s.add_scaled(h, &k3), rotate_small(trig, psi, h * k3.eta.z));
        s.add_scaled(h / 6.0, &k1)
            .add_scaled(h / 3.0, &k2)
            .add_scaled(h / 3.0, &k3)
            .add_scaled(h / 6.0, &k4)
    }

    /// Kinetic energy ½νᵀMν (J). With τ = 0 and no current it never increases:
    /// Ė = νᵀ(−C(ν)ν − D(ν)ν) = −νᵀD(ν)ν ≤ 0, C being skew-symmetric.
    #[inline]
    pub fn kinetic_energy(&self, nu: &Vector3<f64>) -> f64 {
        0.5 * (self.m11 * nu.x * nu.x + self.m22 * nu.y * nu.y + self.m33 * nu.z * nu.z)
    }

    /// The steady surge force needed to hold surge speed `u` on a straight course in still
    /// water: d11·u + d_uu·|u|·u (N).
    pub fn steady_surge_force(&self, u: f64) -> f64 {
        (self.d11 + self.quadratic[0] * u.abs()) * u
    }
}

#[cfg(test)]
mod tests {
    use super::clip;

    /// `clip` is `f64::clamp(−b, b)` bit for bit for every b ≥ 0 (signed zeros and infinities
    /// included), NaN becomes 0, and a NaN or negative bound (which `clamp` panics on) does not
    /// panic.
    #[test]
    fn clip_is_clamp_for_valid_bounds_and_never_panics() {
        let values = [
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.0,
            -2.0,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for &b in &[0.0, 0.5, 1.0, 3.0, f64::INFINITY] {
            for &x in &values {
                assert_eq!(clip(x, b).to_bits(), x.clamp(-b, b).to_bits(), "{x} {b}");
            }
            assert_eq!(clip(f64::NAN, b), 0.0);
        }
        for &b in &[-1.0, f64::NAN] {
            for &x in &values {
                assert!(!clip(x, b).is_nan() || x.is_nan());
            }
        }
    }
}
