//! Open-loop maneuvering: piecewise-constant force schedules, the turning circle and the
//! zig-zag test, a one-vehicle open-loop simulator, and the steady turn solved from the model.

use nalgebra::{Matrix3, Vector3};

use crate::current::Current;
use crate::error::{self, DynamicsError};
use crate::integrate::{DormandPrince45, Integrator};
use crate::model::{MarineParams, VehicleState};
use crate::wrap_angle;

/// Piecewise-constant τ(t): segment i applies (τ_u, τ_r) from its start time until the next
/// segment's start; before the first start τ = 0.
#[derive(Clone, Debug, PartialEq)]
pub struct ForceSchedule {
    segments: Vec<(f64, f64, f64)>,
}

impl ForceSchedule {
    /// From `(t_start (s), tau_u (N), tau_r (N·m))` segments with finite values and strictly
    /// increasing start times.
    pub fn new(segments: Vec<(f64, f64, f64)>) -> Result<Self, DynamicsError> {
        for &(t, tu, tr) in &segments {
            error::finite("schedule.t_start", t)?;
            error::finite("schedule.tau_u", tu)?;
            error::finite("schedule.tau_r", tr)?;
        }
        if let Some(w) = segments.windows(2).find(|w| w[1].0 <= w[0].0) {
            return Err(DynamicsError::InvalidParameter {
                field: "schedule.t_start",
                value: w[1].0,
                reason: "start times must be strictly increasing",
            });
        }
        Ok(Self { segments })
    }

    /// The segments.
    pub fn segments(&self) -> &[(f64, f64, f64)] {
        &self.segments
    }

    /// τ = [τ_u, 0, τ_r] at time `t` (s).
    pub fn at(&self, t: f64) -> Vector3<f64> {
        let i = self.segments.partition_point(|s| s.0 <= t);
        match i.checked_sub(1).and_then(|j| self.segments.get(j)) {
            Some(&(_, tu, tr)) => Vector3::new(tu, 0.0, tr),
            None => Vector3::zeros(),
        }
    }
}

/// Turning-circle test: constant τ = [τ_u, 0, τ_r] from t = 0.
pub fn turning_circle(tau_u: f64, tau_r: f64) -> Result<ForceSchedule, DynamicsError> {
    ForceSchedule::new(vec![(0.0, tau_u, tau_r)])
}

/// Zig-zag test (the moment-driven analogue of the rudder zig-zag): constant τ_u with
/// τ_r = ±δ, switching sign when the heading change from the initial heading reaches
/// ±`heading_switch_deg` (degrees). Starts with +δ.
pub fn zigzag(tau_u: f64, delta_tau_r: f64, heading_switch_deg: f64) -> ZigZag {
    ZigZag {
        tau_u,
        delta_tau_r,
        switch_angle: heading_switch_deg.to_radians(),
        psi0: None,
        sign: 1.0,
        switches: 0,
    }
}

/// State machine of the zig-zag test; see [`zigzag`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZigZag {
    /// Surge force (N).
    pub tau_u: f64,
    /// Magnitude of the yaw moment (N·m).
    pub delta_tau_r: f64,
    /// Heading change that triggers a switch (rad).
    pub switch_angle: f64,
    psi0: Option<f64>,
    sign: f64,
    switches: usize,
}

impl ZigZag {
    /// τ for state `s`; the first call records the initial heading.
    pub fn force(&mut self, s: &VehicleState) -> Vector3<f64> {
        let psi0 = *self.psi0.get_or_insert(s.eta.z);
        let dpsi = wrap_angle(s.eta.z - psi0);
        if self.sign > 0.0 && dpsi >= self.switch_angle {
            self.sign = -1.0;
            self.switches += 1;
        } else if self.sign < 0.0 && dpsi <= -self.switch_angle {
            self.sign = 1.0;
            self.switches += 1;
        }
        Vector3::new(self.tau_u, 0.0, self.sign * self.delta_tau_r)
    }

    /// Number of switches so far.
    pub fn switches(&self) -> usize {
        self.switches
    }

    /// The heading the test started from (rad), once known.
    pub fn initial_heading(&self) -> Option<f64> {
        self.psi0
    }
}

/// A sampled trajectory: `states[i]` at time `t[i]`, with the force `forces[i]` applied over
/// `[t[i], t[i+1])` (the last force is the one that would be applied next).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Sample times (s).
    pub t: Vec<f64>,
    /// States.
    pub states: Vec<VehicleState>,
    /// Saturated forces (N, N, N·m).
    pub forces: Vec<Vector3<f64>>,
}

/// Largest number of steps [`simulate_open_loop`] accepts (10⁸).
pub const MAX_OPEN_LOOP_STEPS: usize = 100_000_000;

/// How [`simulate_open_loop`] integrates between samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OpenLoopMethod {
    /// One fixed step of the sample interval.
    Fixed(Integrator),
    /// Dormand–Prince 5(4) with error control over each sample interval (the force is held
    /// over the interval, so the integration restarts at each sample, where the input jumps;
    /// the step-size control carries its proposed step across). For accuracy-critical runs and
    /// reference solutions.
    Adaptive(DormandPrince45),
}

impl From<Integrator> for OpenLoopMethod {
    fn from(i: Integrator) -> Self {
        OpenLoopMethod::Fixed(i)
    }
}

impl From<DormandPrince45> for OpenLoopMethod {
    fn from(d: DormandPrince45) -> Self {
        OpenLoopMethod::Adaptive(d)
    }
}

/// Simulate one marine vehicle under open-loop forces `force(t, state)` (saturated at the
/// limits, held over each sample interval) for `duration` (s), sampled every `dt` (s), with
/// the `current` sampled once per interval, integrated by `method` (a fixed-step
/// [`Integrator`] or the adaptive [`DormandPrince45`]). Records every sample (this allocates;
/// it is not the hot loop).
///
/// # Example: the same turn, RK4 and Dormand–Prince
/// ```
/// use nalgebra::Vector3;
/// use towfleet_dynamics::*;
/// let p = MarineParams::preset(Preset::PaperDefault);
/// let start = VehicleState::at_rest(0.0, 0.0, 0.0);
/// let turn = |_t: f64, _s: &VehicleState| Vector3::new(60.0, 0.0, 10.0);
/// let rk4 = simulate_open_loop(&p, start, turn, &mut Current::None, 0.01, 20.0, Integrator::Rk4).unwrap();
/// let dp = DormandPrince45 { rtol: 1e-10, atol: 1e-12, ..Default::default() };
/// let ref_ = simulate_open_loop(&p, start, turn, &mut Current::None, 0.5, 20.0, dp).unwrap();
/// let (a, b) = (rk4.states.last().unwrap(), ref_.states.last().unwrap());
/// assert!((a.eta - b.eta).norm() < 1e-6);
/// ```
pub fn simulate_open_loop<F: FnMut(f64, &VehicleState) -> Vector3<f64>>(
    params: &MarineParams,
    initial: VehicleState,
    mut force: F,
    current: &mut Current,
    dt: f64,
    duration: f64,
    method: impl Into<OpenLoopMethod>,
) -> Result<Trajectory, DynamicsError> {
    let method = method.into();
    if let OpenLoopMethod::Adaptive(dp) = &method {
        dp.validate()?;
    }
    let mut h_next = match &method {
        OpenLoopMethod::Adaptive(dp) => dp.h_init,
        OpenLoopMethod::Fixed(_) => dt,
    };
    params.validate()?;
    error::positive("dt", dt)?;
    error::non_negative("duration", duration)?;
    let steps_f = (duration / dt - 1e-9).ceil().max(0.0);
    if steps_f > MAX_OPEN_LOOP_STEPS as f64 {
        return Err(DynamicsError::InvalidParameter {
            field: "duration",
            value: duration,
            reason: "needs more than MAX_OPEN_LOOP_STEPS steps",
        });
    }
    let n = steps_f as usize;
    let mut traj = Trajectory {
        t: Vec::with_capacity(n + 1),
        states: Vec::with_capacity(n + 1),
        forces: Vec::with_capacity(n + 1),
    };
    let mut s = initial;
    for k in 0..=n {
        let t = k as f64 * dt;
        let tau = params.limits.saturate_force(force(t, &s));
        traj.t.push(t);
        traj.states.push(s);
        traj.forces.push(tau);
        if k == n {
            break;
        }
        let c = current.sample(dt);
        s = match &method {
            OpenLoopMethod::Fixed(integrator) => {
                integrator.step(&s, dt, |x| params.derivative(x, tau, c))
            }
            OpenLoopMethod::Adaptive(dp) => {
                let dp = DormandPrince45 {
                    h_init: h_next.min(dt),
                    ..*dp
                };
                let sol = dp.integrate(|_, x| params.derivative(x, tau, c), t, s, t + dt)?;
                h_next = sol.h_next.max(dp.h_min);
                sol.y
            }
        };
        s.eta.z = wrap_angle(s.eta.z);
        if !s.is_finite() {
            return Err(DynamicsError::NonFiniteState { t: t + dt });
        }
    }
    Ok(traj)
}

/// Settings of the Newton solve in [`steady_turn_with`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonParams {
    /// Convergence when the Newton step satisfies |Δν|∞ ≤ tol·(1 + |ν|∞) (default 1e-12,
    /// dimensionless).
    pub tol: f64,
    /// Iteration budget (default 100).
    pub max_iter: usize,
}

impl Default for NewtonParams {
    fn default() -> Self {
        Self {
            tol: 1e-12,
            max_iter: 100,
        }
    }
}

/// A steady turn: ν̇ = 0 under constant τ in still water.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SteadyTurn {
    /// Surge speed (m/s).
    pub u: f64,
    /// Sway speed (m/s).
    pub v: f64,
    /// Yaw rate (rad/s).
    pub r: f64,
    /// Turning radius √(u² + v²)/|r| (m); infinite on a straight course.
    pub radius: f64,
    /// Speed √(u² + v²) (m/s).
    pub speed: f64,
    /// Whether the steady state is asymptotically stable (Routh–Hurwitz on the Jacobian of
    /// ν̇), i.e. whether a constant-τ simulation can settle on it.
    pub stable: bool,
    /// Newton iterations used.
    pub iterations: usize,
}

/// Steady turn for constant (τ_u, τ_r) (N, N·m) with default [`NewtonParams`].
///
/// Solves the three equations of eq. 2 with ν̇ = 0:
/// m22·v·r − d11 u − d_uu|u|u + τ_u = 0, −m11·u·r − d22 v − d_vv|v|v = 0,
/// (m11 − m22)·u·v − d33 r − d_rr|r|r + τ_r = 0.
/// A directionally unstable vehicle can have several steady states for one τ; this returns
/// a stable one when damped Newton finds one (from the straight-course guess, then from a scan
/// of yaw-rate guesses), otherwise an unstable one, flagged by [`SteadyTurn::stable`].
pub fn steady_turn(
    params: &MarineParams,
    tau_u: f64,
    tau_r: f64,
) -> Result<SteadyTurn, DynamicsError> {
    steady_turn_with(params, tau_u, tau_r, &NewtonParams::default())
}

/// [`steady_turn`] with explicit Newton settings.
pub fn steady_turn_with(
    params: &MarineParams,
    tau_u: f64,
    tau_r: f64,
    newton: &NewtonParams,
) -> Result<SteadyTurn, DynamicsError> {
    params.validate()?;
    error::finite("tau_u", tau_u)?;
    error::finite("tau_r", tau_r)?;
    error::positive("newton.tol", newton.tol)?;
    let tau = Vector3::new(tau_u, 0.0, tau_r);
    let residual = |nu: &Vector3<f64>| params.coriolis_force(nu) - params.damping_force(nu) + tau;
    // Straight-course surge speed, then a linear guess for r and v.
    let u0 = {
        let (a, b) = (params.quadratic[0], params.d11);
        if a > 0.0 {
            tau_u.signum() * (-b + (b * b + 4.0 * a * tau_u.abs()).sqrt()) / (2.0 * a)
        } else if b > 0.0 {
            tau_u / b
        } else {
            0.0
        }
    };
    let r0 = if params.d33 > 0.0 {
        tau_r / params.d33
    } else {
        0.0
    };
    let guess = |r: f64| {
        let v = if params.d22 > 0.0 {
            -params.m11 * u0 * r / params.d22
        } else {
            0.0
        };
        Vector3::new(u0, v, r)
    };
    // The straight-course guess first; if Newton does not reach a stable steady state from
    // it, a scan of yaw-rate guesses of the sign of τ_r (a directionally unstable vehicle can
    // have several steady states, and damped Newton can stall between them).
    let mut first: Option<SteadyTurn> = None;
    let mut last_err = None;
    let sign = if tau_r < 0.0 { -1.0 } else { 1.0 };
    let r_scale = r0.abs().max(params.limits.r_max).max(1e-3);
    let scan =
        (1..=STEADY_TURN_SCAN).map(|k| sign * r_scale * 4.0 * k as f64 / STEADY_TURN_SCAN as f64);
    for r in core::iter::once(r0).chain(scan) {
        match newton_solve(params, &residual, guess(r), newton) {
            Ok(st) if st.stable => return Ok(st),
            Ok(st) => {
                first.get_or_insert(st);
            }
            Err(e) => last_err = Some(e),
        }
    }
    match (first, last_err) {
        (Some(st), _) => Ok(st),
        (None, Some(e)) => Err(e),
        (None, None) => Err(DynamicsError::NoConvergence {
            what: "steady turn",
            iterations: 0,
            residual: f64::NAN,
        }),
    }
}

/// Number of extra yaw-rate guesses tried by [`steady_turn_with`] (16).
const STEADY_TURN_SCAN: usize = 16;

fn newton_solve<R: Fn(&Vector3<f64>) -> Vector3<f64>>(
    params: &MarineParams,
    residual: &R,
    mut nu: Vector3<f64>,
    newton: &NewtonParams,
) -> Result<SteadyTurn, DynamicsError> {
    let mut f = residual(&nu);
    for it in 1..=newton.max_iter {
        let j = jacobian(params, &nu);
        let Some(step) = j.lu().solve(&(-f)) else {
            return Err(DynamicsError::NoConvergence {
                what: "steady turn (singular Jacobian)",
                iterations: it,
                residual: f.norm(),
            });
        };
        // Damped Newton: halve the step until the residual decreases.
        let mut lambda = 1.0;
        let mut cand = nu + step;
        let mut f_cand = residual(&cand);
        for _ in 0..30 {
            if f_cand.norm() <= f.norm() {
                break;
            }
            lambda *= 0.5;
            cand = nu + step * lambda;
            f_cand = residual(&cand);
        }
        nu = cand;
        f = f_cand;
        if !nu.iter().all(|c| c.is_finite()) {
            break;
        }
        if (step * lambda).amax() <= newton.tol * (1.0 + nu.amax()) {
            let speed = nu.x.hypot(nu.y);
            let radius = if nu.z == 0.0 {
                f64::INFINITY
            } else {
                speed / nu.z.abs()
            };
            let minv = Vector3::new(1.0 / params.m11, 1.0 / params.m22, 1.0 / params.m33);
            let a = Matrix3::from_diagonal(&minv) * jacobian(params, &nu);
            return Ok(SteadyTurn {
                u: nu.x,
                v: nu.y,
                r: nu.z,
                radius,
                speed,
                stable: is_hurwitz(&a),
                iterations: it,
            });
        }
    }
    Err(DynamicsError::NoConvergence {
        what: "steady turn",
        iterations: newton.max_iter,
        residual: f.norm(),
    })
}

/// ∂/∂ν of −C(ν)ν − D(ν)ν.
fn jacobian(p: &MarineParams, nu: &Vector3<f64>) -> Matrix3<f64> {
    let (u, v, r) = (nu.x, nu.y, nu.z);
    let [quu, qvv, qrr] = p.quadratic;
    Matrix3::new(
        -p.d11 - 2.0 * quu * u.abs(),
        p.m22 * r,
        p.m22 * v,
        -p.m11 * r,
        -p.d22 - 2.0 * qvv * v.abs(),
        -p.m11 * u,
        (p.m11 - p.m22) * v,
        (p.m11 - p.m22) * u,
        -p.d33 - 2.0 * qrr * r.abs(),
    )
}

/// Routh–Hurwitz for a 3×3 matrix: all eigenvalues in the open left half-plane iff, with
/// characteristic polynomial λ³ + a2 λ² + a1 λ + a0, a2 > 0, a0 > 0 and a2·a1 > a0.
fn is_hurwitz(a: &Matrix3<f64>) -> bool {
    let a2 = -a.trace();
    let a1 = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)] + a[(0, 0)] * a[(2, 2)]
        - a[(0, 2)] * a[(2, 0)]
        + a[(1, 1)] * a[(2, 2)]
        - a[(1, 2)] * a[(2, 1)];
    let a0 = -a.determinant();
    a2 > 0.0 && a0 > 0.0 && a2 * a1 > a0
}
