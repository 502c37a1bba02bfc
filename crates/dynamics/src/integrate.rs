//! Time integration: fixed-step RK4 and Euler, and adaptive Dormand–Prince 5(4).
//!
//! All integrators work on any [`OdeState`], a small `Copy` state (a nalgebra static vector or
//! [`VehicleState`]); stage values live on the stack, so a step allocates nothing.

use nalgebra::SVector;

use crate::error::{self, DynamicsError};
use crate::model::VehicleState;

/// A small, fixed-size, `Copy` state an integrator can advance.
pub trait OdeState: Copy {
    /// Number of scalar components.
    const DIM: usize;
    /// `self + a·x`.
    fn add_scaled(&self, a: f64, x: &Self) -> Self;
    /// Component `i` (0 ≤ i < DIM); out-of-range indices return 0.
    fn component(&self, i: usize) -> f64;

    /// Whether every component is finite.
    fn all_finite(&self) -> bool {
        (0..Self::DIM).all(|i| self.component(i).is_finite())
    }
}

impl<const N: usize> OdeState for SVector<f64, N> {
    const DIM: usize = N;
    #[inline]
    fn add_scaled(&self, a: f64, x: &Self) -> Self {
        self + x * a
    }
    #[inline]
    fn component(&self, i: usize) -> f64 {
        self.get(i).copied().unwrap_or(0.0)
    }
}

impl OdeState for VehicleState {
    const DIM: usize = 6;
    #[inline]
    fn add_scaled(&self, a: f64, x: &Self) -> Self {
        VehicleState {
            eta: self.eta + x.eta * a,
            nu: self.nu + x.nu * a,
        }
    }
    #[inline]
    fn component(&self, i: usize) -> f64 {
        match i {
            0..=2 => self.eta[i],
            3..=5 => self.nu[i - 3],
            _ => 0.0,
        }
    }
}

/// Fixed-step integration schemes for [`crate::Vehicle::step`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Integrator {
    /// Classical 4th-order Runge–Kutta (default).
    #[default]
    Rk4,
    /// Explicit (forward) Euler, first order; for comparison and cheap kinematic runs.
    Euler,
}

impl Integrator {
    /// Every scheme, in documentation order.
    pub const ALL: [Integrator; 2] = [Integrator::Rk4, Integrator::Euler];

    /// The configuration names, in the order of [`Integrator::ALL`].
    pub const NAMES: &'static [&'static str] = &["rk4", "euler"];

    /// The configuration name: `"rk4"` or `"euler"`.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Rk4 => Self::NAMES[0],
            Integrator::Euler => Self::NAMES[1],
        }
    }

    /// Parses a configuration name (see [`Integrator::name`]).
    pub fn from_name(name: &str) -> Option<Integrator> {
        Self::ALL.into_iter().find(|i| i.name() == name)
    }

    /// One step of size `h` of ẏ = f(y) (autonomous; the caller holds inputs constant).
    #[inline]
    pub fn step<X: OdeState, F: FnMut(&X) -> X>(self, y: &X, h: f64, f: F) -> X {
        match self {
            Integrator::Rk4 => rk4_step(y, h, f),
            Integrator::Euler => euler_step(y, h, f),
        }
    }
}

/// One classical RK4 step of size `h` (s) of the autonomous system ẏ = f(y).
///
/// Local error O(h⁵), global error O(h⁴). Four evaluations of `f`, no allocation.
#[inline]
pub fn rk4_step<X: OdeState, F: FnMut(&X) -> X>(y: &X, h: f64, mut f: F) -> X {
    let k1 = f(y);
    let k2 = f(&y.add_scaled(0.5 * h, &k1));
    let k3 = f(&y.add_scaled(0.5 * h, &k2));
    let k4 = f(&y.add_scaled(h, &k3));
    y.add_scaled(h / 6.0, &k1)
        .add_scaled(h / 3.0, &k2)
        .add_scaled(h / 3.0, &k3)
        .add_scaled(h / 6.0, &k4)
}

/// One forward-Euler step of size `h` (s) of ẏ = f(y).
#[inline]
pub fn euler_step<X: OdeState, F: FnMut(&X) -> X>(y: &X, h: f64, mut f: F) -> X {
    let k = f(y);
    y.add_scaled(h, &k)
}

/// Adaptive Dormand–Prince 5(4) (Hairer, Nørsett and Wanner, *Solving ODEs I*, §II.4–II.5):
/// 7 stages with FSAL, 5th-order solution propagated (local extrapolation), error estimated
/// from the embedded 4th-order solution and measured in the RMS norm
/// `sqrt(mean_i (e_i / (atol + rtol·max(|y_i|, |y_new_i|)))²)`; a step is accepted when that
/// norm is ≤ 1. Step-size update `h ← h·clamp(safety·err^(−1/5), fac_min, fac_max)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DormandPrince45 {
    /// Relative tolerance (default 1e-6, dimensionless).
    pub rtol: f64,
    /// Absolute tolerance (default 1e-9, units of the state).
    pub atol: f64,
    /// Smallest step allowed before [`DynamicsError::StepSizeUnderflow`] (default 1e-10, s).
    /// The final step, shortened to land on `t1`, is exempt.
    pub h_min: f64,
    /// Largest step (default 1.0, s).
    pub h_max: f64,
    /// First trial step (default 1e-2, s), clipped to `h_max` and to the interval.
    pub h_init: f64,
    /// Safety factor of the step update (default 0.9, dimensionless).
    pub safety: f64,
    /// Smallest step-size ratio per update (default 0.2, dimensionless).
    pub fac_min: f64,
    /// Largest step-size ratio per update (default 5.0, dimensionless).
    pub fac_max: f64,
    /// Step budget, accepted plus rejected (default 1 000 000).
    pub max_steps: usize,
}

impl Default for DormandPrince45 {
    fn default() -> Self {
        Self {
            rtol: 1e-6,
            atol: 1e-9,
            h_min: 1e-10,
            h_max: 1.0,
            h_init: 1e-2,
            safety: 0.9,
            fac_min: 0.2,
            fac_max: 5.0,
            max_steps: 1_000_000,
        }
    }
}

/// Result of [`DormandPrince45::integrate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dp45Solution<X> {
    /// State at `t1`.
    pub y: X,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Evaluations of the right-hand side.
    pub evaluations: usize,
    /// Last step size proposed by the error control (s), useful to continue an integration.
    pub h_next: f64,
}

/// One accepted step of [`DormandPrince45::integrate_dense`], with its continuous extension:
/// Hairer's 4th-order dense output for DOPRI5 (*Solving ODEs I*, §II.6), exact at both ends of
/// the step and continuous from one step to the next, at no extra evaluation of f.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dp45Step<X> {
    /// Start of the step (s).
    pub t0: f64,
    /// Step size (s).
    pub h: f64,
    /// The five coefficient states of the interpolant.
    r: [X; 5],
}

impl<X: OdeState> Dp45Step<X> {
    /// End of the step (s).
    pub fn t1(&self) -> f64 {
        self.t0 + self.h
    }

    /// The state at time `t` (s), for t in [t0, t0 + h] (extrapolated outside).
    pub fn at(&self, t: f64) -> X {
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        let [r1, r2, r3, r4, r5] = &self.r;
        // y(θ) = r1 + θ(r2 + (1 − θ)(r3 + θ(r4 + (1 − θ) r5))).
        let a = r4.add_scaled(th1, r5);
        let b = r3.add_scaled(th, &a);
        let c = r2.add_scaled(th1, &b);
        r1.add_scaled(th, &c)
    }
}

// Dense-output coefficients of DOPRI5 (Hairer's dopri5.f).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

// Dormand–Prince 5(4) tableau.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// E = b(5th) − b*(4th).
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

impl DormandPrince45 {
    /// Reject non-finite or non-positive tolerances and step bounds, naming the field.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        error::positive("rtol", self.rtol)?;
        error::non_negative("atol", self.atol)?;
        error::positive("h_min", self.h_min)?;
        error::positive("h_max", self.h_max)?;
        error::positive("h_init", self.h_init)?;
        error::positive("safety", self.safety)?;
        error::positive("fac_min", self.fac_min)?;
        error::positive("fac_max", self.fac_max)?;
        if self.h_max < self.h_min {
            return Err(DynamicsError::InvalidParameter {
                field: "h_max",
                value: self.h_max,
                reason: "must be at least h_min",
            });
        }
        if self.fac_min > 1.0 || self.fac_max < 1.0 {
            return Err(DynamicsError::InvalidParameter {
                field: if self.fac_min > 1.0 {
                    "fac_min"
                } else {
                    "fac_max"
                },
                value: if self.fac_min > 1.0 {
                    self.fac_min
                } else {
                    self.fac_max
                },
                reason: "need fac_min <= 1 <= fac_max",
            });
        }
        Ok(())
    }

    /// Integrate ẏ = f(t, y) from (t0, y0) to t1 > t0 (s) with error control.
    ///
    /// Errors: invalid settings or `t1 <= t0` / non-finite times
    /// ([`DynamicsError::InvalidParameter`]), a required step below `h_min`
    /// ([`DynamicsError::StepSizeUnderflow`]), the step budget exhausted
    /// ([`DynamicsError::TooManySteps`]), a non-finite state ([`DynamicsError::NonFiniteState`]).
    /// No allocation.
    ///
    /// # Example
    /// ```
    /// use nalgebra::Vector2;
    /// use towfleet_dynamics::DormandPrince45;
    /// // Harmonic oscillator over one period returns to its start.
    /// let dp = DormandPrince45 { rtol: 1e-10, atol: 1e-12, ..Default::default() };
    /// let sol = dp
    ///     .integrate(|_t, y: &Vector2<f64>| Vector2::new(y.y, -y.x), 0.0, Vector2::new(1.0, 0.0),
    ///                std::f64::consts::TAU)
    ///     .unwrap();
    /// assert!((sol.y - Vector2::new(1.0, 0.0)).norm() < 1e-8);
    /// ```
    pub fn integrate<X: OdeState, F: FnMut(f64, &X) -> X>(
        &self,
        f: F,
        t0: f64,
        y0: X,
        t1: f64,
    ) -> Result<Dp45Solution<X>, DynamicsError> {
        self.integrate_dense(f, t0, y0, t1, |_| {})
    }

    /// [`integrate`](Self::integrate), calling `on_step` with every accepted step and its
    /// continuous extension ([`Dp45Step::at`]), so a trajectory can be sampled at any times
    /// without restarting the integration (and without limiting its steps to the samples).
    ///
    /// # Example: sampling a trajectory
    /// ```
    /// use nalgebra::Vector2;
    /// use towfleet_dynamics::DormandPrince45;
    /// let dp = DormandPrince45 { rtol: 1e-9, atol: 1e-12, ..Default::default() };
    /// let times: Vec<f64> = (0..=100).map(|k| 0.0628 * k as f64).collect();
    /// let mut samples = Vec::new();
    /// let mut next = 0;
    /// dp.integrate_dense(|_t, y: &Vector2<f64>| Vector2::new(y.y, -y.x), 0.0,
    ///     Vector2::new(1.0, 0.0), 6.28, |step| {
    ///         while next < times.len() && times[next] <= step.t1() {
    ///             samples.push(step.at(times[next]));
    ///             next += 1;
    ///         }
    ///     }).unwrap();
    /// for (t, y) in times.iter().zip(&samples) {
    ///     assert!((y.x - t.cos()).abs() < 1e-7, "t = {t}");
    /// }
    /// ```
    pub fn integrate_dense<X: OdeState, F: FnMut(f64, &X) -> X, S: FnMut(&Dp45Step<X>)>(
        &self,
        mut f: F,
        t0: f64,
        y0: X,
        t1: f64,
        mut on_step: S,
    ) -> Result<Dp45Solution<X>, DynamicsError> {
        self.validate()?;
        error::finite("t0", t0)?;
        error::finite("t1", t1)?;
        if t1 <= t0 {
            return Err(DynamicsError::InvalidParameter {
                field: "t1",
                value: t1,
                reason: "must be greater than t0",
            });
        }
        if !y0.all_finite() {
            return Err(DynamicsError::NonFiniteState { t: t0 });
        }
        let mut t = t0;
        let mut y = y0;
        let mut h = self.h_init.min(self.h_max).min(t1 - t0);
        let mut k1 = f(t, &y);
        let mut evaluations = 1;
        let (mut steps, mut rejected) = (0usize, 0usize);
        // Tolerance on "reached t1", relative to the interval.
        let t_eps = 1e-14 * (t1.abs().max(t0.abs()).max(1.0));
        while t1 - t > t_eps {
            if steps + rejected >= self.max_steps {
                return Err(DynamicsError::TooManySteps {
                    t,
                    max_steps: self.max_steps,
                });
            }
            let last = h >= t1 - t;
            if last {
                h = t1 - t;
            }
            let y2 = y.add_scaled(h * A21, &k1);
            let k2 = f(t + C2 * h, &y2);
            let y3 = y.add_scaled(h * A31, &k1).add_scaled(h * A32, &k2);
            let k3 = f(t + C3 * h, &y3);
            let y4 = y
                .add_scaled(h * A41, &k1)
                .add_scaled(h * A42, &k2)
                .add_scaled(h * A43, &k3);
            let k4 = f(t + C4 * h, &y4);
            let y5 = y
                .add_scaled(h * A51, &k1)
                .add_scaled(h * A52, &k2)
                .add_scaled(h * A53, &k3)
                .add_scaled(h * A54, &k4);
            let k5 = f(t + C5 * h, &y5);
            let y6 = y
                .add_scaled(h * A61, &k1)
                .add_scaled(h * A62, &k2)
                .add_scaled(h * A63, &k3)
                .add_scaled(h * A64, &k4)
                .add_scaled(h * A65, &k5);
            let k6 = f(t + h, &y6);
            let y_new = y
                .add_scaled(h * B1, &k1)
                .add_scaled(h * B3, &k3)
                .add_scaled(h * B4, &k4)
                .add_scaled(h * B5, &k5)
                .add_scaled(h * B6, &k6);
            let k7 = f(t + h, &y_new);
            evaluations += 6;
            // Error estimate e = h Σ E_i k_i, scaled RMS norm.
            let mut sum = 0.0;
            for i in 0..X::DIM {
                let e = h
                    * (E1 * k1.component(i)
                        + E3 * k3.component(i)
                        + E4 * k4.component(i)
                        + E5 * k5.component(i)
                        + E6 * k6.component(i)
                        + E7 * k7.component(i));
                let sc = self.atol + self.rtol * y.component(i).abs().max(y_new.component(i).abs());
                let q = if sc > 0.0 {
                    e / sc
                } else if e == 0.0 {
                    0.0
                } else {
                    f64::INFINITY
                };
                sum += q * q;
            }
            let err = (sum / X::DIM.max(1) as f64).sqrt();
            if err.is_nan() || !y_new.all_finite() {
                return Err(DynamicsError::NonFiniteState { t: t + h });
            }
            let factor = if err == 0.0 {
                self.fac_max
            } else {
                (self.safety * err.powf(-0.2)).clamp(self.fac_min, self.fac_max)
            };
            if err <= 1.0 {
                // Dense output: r1 = y, r2 = y₁ − y, r3 = h k1 − r2, r4 = r2 − h k7 − r3,
                // r5 = h Σ dᵢ kᵢ.
                let ydiff = y_new.add_scaled(-1.0, &y);
                let zero = y.add_scaled(-1.0, &y);
                let bspl = zero.add_scaled(h, &k1).add_scaled(-1.0, &ydiff);
                let r4 = ydiff.add_scaled(-h, &k7).add_scaled(-1.0, &bspl);
                let r5 = zero
                    .add_scaled(h * D1, &k1)
                    .add_scaled(h * D3, &k3)
                    .add_scaled(h * D4, &k4)
                    .add_scaled(h * D5, &k5)
                    .add_scaled(h * D6, &k6)
                    .add_scaled(h * D7, &k7);
                on_step(&Dp45Step {
                    t0: t,
                    h,
                    r: [y, ydiff, bspl, r4, r5],
                });
                t = if last { t1 } else { t + h };
                y = y_new;
                k1 = k7; // FSAL
                steps += 1;
                h = (h * factor).min(self.h_max);
            } else {
                rejected += 1;
                h *= factor.min(1.0);
                if h < self.h_min && t1 - t > self.h_min {
                    return Err(DynamicsError::StepSizeUnderflow {
                        t,
                        h,
                        h_min: self.h_min,
                    });
                }
            }
        }
        Ok(Dp45Solution {
            y,
            steps,
            rejected,
            evaluations,
            h_next: h,
        })
    }
}
