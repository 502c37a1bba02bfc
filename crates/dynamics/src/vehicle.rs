//! [`Vehicle`]: one agent behind a single interface, either a speed-capped kinematic point
//! (the paper's Case 1, large swarms) or the marine model with its guidance controller.

use nalgebra::{Vector2, Vector3};

use crate::batch::{Batch, GuidanceLanes, LANES as BATCH_LANES, Stepped, rk4_batch};
#[cfg(target_arch = "x86_64")]
use crate::batch::{GuidanceBatch, guidance_batch};
use crate::error::{self, DynamicsError};
use crate::guidance::{GuidanceController, GuidanceParams};
use crate::integrate::Integrator;
use crate::model::{MarineParams, VehicleState, rotate_small};
use crate::wrap_angle;

/// A marine [`Vehicle::step`] updates its cached (sin ψ, cos ψ) by rotating the last one by
/// the step's heading increment ([`rotate_small`], about 30 instructions against `sin_cos`'s
/// 100) and recomputes it by `sin_cos` every this many steps (default 32). Each rotation is
/// within 4·10⁻¹⁶ of `sin_cos` of the new heading, so the cache never drifts more than
/// 32 · 4·10⁻¹⁶ ≈ 1.3·10⁻¹⁴ from it (`tests/model.rs` checks it along a long turning run).
pub const TRIG_REFRESH_STEPS: u32 = 32;

/// A single integrator ẋ = sat(v_d, speed_max) (+ current), heading along the velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinematicParams {
    /// Speed cap on the commanded velocity (m/s, > 0).
    pub speed_max: f64,
}

impl KinematicParams {
    /// Below this commanded speed the heading is kept (1e-6, m/s).
    pub const HEADING_SPEED_THRESHOLD: f64 = 1e-6;

    /// Reject a non-positive or non-finite speed cap.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        error::positive("speed_max", self.speed_max)
    }
}

/// Which kind of vehicle, with its parameters.
// Stored by value in every vehicle (Copy, no heap, one cache-friendly array): the few hundred
// bytes a kinematic vehicle carries unused are cheaper than a pointer chase per step.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VehicleModel {
    /// Speed-capped single integrator.
    Kinematic(KinematicParams),
    /// 3-DOF marine model (eq. 1-2) tracked by the guidance controller.
    Marine {
        /// Model parameters and limits.
        params: MarineParams,
        /// Guidance gains.
        guidance: GuidanceParams,
    },
}

impl VehicleModel {
    /// The speed bound (m/s): `speed_max`, or `limits.u_max` for a marine vehicle.
    pub fn max_speed(&self) -> f64 {
        match self {
            VehicleModel::Kinematic(k) => k.speed_max,
            VehicleModel::Marine { params, .. } => params.limits.u_max,
        }
    }

    /// Validate the parameters of either kind.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        match self {
            VehicleModel::Kinematic(k) => k.validate(),
            VehicleModel::Marine { params, guidance } => {
                params.validate()?;
                guidance.validate()
            }
        }
    }
}

/// One vehicle: model, state, and (private) controller memory.
///
/// Two vehicles are equal when their model, state, controller memory and last force are: the
/// cached heading trigonometry is not compared (it is the heading's sine and cosine to
/// rounding, computed differently by the two models).
#[derive(Clone, Copy, Debug)]
pub struct Vehicle {
    /// Model and parameters. Changing them is allowed; the guidance gains are re-read every
    /// step (invalid values do not panic but can make the state non-finite).
    pub model: VehicleModel,
    /// Current state; ψ is kept in (−π, π].
    pub state: VehicleState,
    controller: GuidanceController,
    pub(crate) last_force: Vector3<f64>,
    /// (sin ψ, cos ψ) of the heading `trig_psi` it was computed for, to rounding: [`Vehicle::step`]
    /// computes it once per step for the next step's guidance, integration and ground velocity
    /// (for a marine vehicle the last one rotated by the step's increment, see
    /// [`TRIG_REFRESH_STEPS`]; v/|v| of the commanded velocity for a kinematic one, whose heading
    /// is atan2 of it). It is used only while `state.eta.z == trig_psi`
    /// (bitwise), so a user's edit of `state` can never read a stale value.
    pub(crate) trig: (f64, f64),
    pub(crate) trig_psi: f64,
    /// Marine steps since `trig` was last computed by `sin_cos` (see [`TRIG_REFRESH_STEPS`]).
    trig_age: u32,
    /// An external force on a marine vehicle (N, earth frame, at its centre of gravity), e.g. a
    /// tow cable's pull; see [`Vehicle::set_external_force`].
    external: Vector2<f64>,
}

impl PartialEq for Vehicle {
    fn eq(&self, other: &Self) -> bool {
        self.model == other.model
            && self.state == other.state
            && self.controller == other.controller
            && self.last_force == other.last_force
            && self.external == other.external
    }
}

impl Vehicle {
    /// A vehicle with validated parameters and a finite initial state (ψ is wrapped).
    ///
    /// # Example
    /// ```
    /// use nalgebra::Vector2;
    /// use towfleet_dynamics::*;
    /// let model = VehicleModel::Marine {
    ///     params: MarineParams::preset(Preset::PaperDefault),
    ///     guidance: GuidanceParams::default(),
    /// };
    /// let mut v = Vehicle::new(model, VehicleState::at_rest(0.0, 0.0, 0.0)).unwrap();
    /// for _ in 0..200 {
    ///     v.step(Vector2::new(1.0, 0.0), Vector2::zeros(), 0.05, Integrator::Rk4);
    /// }
    /// assert!((v.state.nu.x - 1.0).abs() < 0.05);
    /// ```
    pub fn new(model: VehicleModel, state: VehicleState) -> Result<Vehicle, DynamicsError> {
        model.validate()?;
        let names = ["state.eta.x", "state.eta.y", "state.eta.psi"];
        for (i, n) in names.into_iter().enumerate() {
            error::finite(n, state.eta[i])?;
        }
        let names = ["state.nu.u", "state.nu.v", "state.nu.r"];
        for (i, n) in names.into_iter().enumerate() {
            error::finite(n, state.nu[i])?;
        }
        let guidance = match model {
            VehicleModel::Marine { guidance, .. } => guidance,
            VehicleModel::Kinematic(_) => GuidanceParams::default(),
        };
        let mut state = state;
        state.eta.z = wrap_angle(state.eta.z);
        Ok(Vehicle {
            model,
            state,
            controller: GuidanceController::new(guidance),
            last_force: Vector3::zeros(),
            trig: state.eta.z.sin_cos(),
            trig_psi: state.eta.z,
            trig_age: 0,
            external: Vector2::zeros(),
        })
    }

    /// Sets an external planar force (N, earth frame, acting at the centre of gravity: no yaw
    /// moment) that acts on a marine vehicle from its next [`step`](Self::step) on, until set
    /// again: eq. 2 becomes M ν̇ = … + τ + [R(ψ)ᵀ F; 0], with R(ψ) at the start of the step and
    /// held over it, as τ is. The guidance does not know the force (to it, a disturbance).
    /// Ignored by a kinematic vehicle, which has no mass. Non-finite components count as 0.
    pub fn set_external_force(&mut self, force: Vector2<f64>) {
        self.external = finite_or_zero(force);
    }

    /// The external force set by [`set_external_force`](Self::set_external_force) (N).
    pub fn external_force(&self) -> Vector2<f64> {
        self.external
    }

    /// How long a marine vehicle must turn before its surge force can brake its motion through
    /// the water (s; 0 for a kinematic vehicle, and for one at rest in the water): α / r_max,
    /// with α ∈ [0, π/2] the angle between its heading's line (fore or aft: it brakes with
    /// reverse thrust as well) and its velocity through the water ν_r = ν − R(ψ)ᵀV_c,
    /// `current` V_c (m/s, earth frame). Its thrust acts along the heading only; a vehicle
    /// sliding sideways (sway after a turn, or spinning on the spot with way on) goes on at
    /// its speed until it has turned. A yaw rate r_max that is not a positive
    /// finite number counts as no turn at all (0).
    ///
    /// The angle is bounded from above without a transcendental call: α ≤ (π/2)·sin α on
    /// [0, π/2] (Jordan's inequality), sin α = |v_r| / |ν_r|; exact across the heading, at
    /// most π/2 times α along it. (The smaller of this and tan α, within 1.38·α, was measured
    /// too: no cheaper, and no safer, on the runs of
    /// `crates/sim/tests/marine.rs`'s wall test.)
    ///
    /// ```
    /// use nalgebra::{Vector2, Vector3};
    /// use towfleet_dynamics::*;
    /// let model = VehicleModel::Marine {
    ///     params: MarineParams::preset(Preset::PaperDefault),
    ///     guidance: GuidanceParams::default(),
    /// };
    /// let mut v = Vehicle::new(model, VehicleState::at_rest(0.0, 0.0, 0.0)).unwrap();
    /// // Pure sway at 0.2 m/s: a quarter turn at r_max = 1 rad/s before it can brake.
    /// v.state.nu = Vector3::new(0.0, 0.2, 0.0);
    /// assert!((v.brake_turn_time(Vector2::zeros()) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    /// // Straight ahead: none.
    /// v.state.nu = Vector3::new(0.8, 0.0, 0.0);
    /// assert_eq!(v.brake_turn_time(Vector2::zeros()), 0.0);
    /// ```
    #[inline]
    pub fn brake_turn_time(&self, current: Vector2<f64>) -> f64 {
        let VehicleModel::Marine { params, .. } = &self.model else {
            return 0.0;
        };
        let r_max = params.limits.r_max;
        if !(r_max > 0.0 && r_max < f64::INFINITY) {
            return 0.0;
        }
        let (s, c) = self.heading_sin_cos();
        let nu = &self.state.nu;
        // ν_r = ν − R(ψ)ᵀV_c.
        let u = nu.x - (c * current.x + s * current.y);
        let v = nu.y - (-s * current.x + c * current.y);
        let speed = (u * u + v * v).sqrt();
        if !(speed > 0.0 && speed < f64::INFINITY) {
            return 0.0;
        }
        // α ≤ (π/2)·sin α; |v_r| ≤ |ν_r| up to rounding, hence the cap at a quarter turn.
        core::f64::consts::FRAC_PI_2 * (v.abs() / speed).min(1.0) / r_max
    }

    /// (sin ψ, cos ψ) of the current heading: the value cached by the last step (within
    /// 1.3·10⁻¹⁴ of `sin_cos`, see [`TRIG_REFRESH_STEPS`]), or `sin_cos` if the state was
    /// changed since.
    #[inline]
    pub fn heading_sin_cos(&self) -> (f64, f64) {
        if self.trig_psi.to_bits() == self.state.eta.z.to_bits() {
            self.trig
        } else {
            self.state.eta.z.sin_cos()
        }
    }

    /// Earth-frame velocity over ground [ẋ, ẏ] = R(ψ)[u, v] (m/s), as
    /// [`VehicleState::ground_velocity`] but with the cached (sin ψ, cos ψ).
    #[inline]
    pub fn ground_velocity(&self) -> Vector2<f64> {
        let (s, c) = self.heading_sin_cos();
        let nu = &self.state.nu;
        Vector2::new(c * nu.x - s * nu.y, s * nu.x + c * nu.y)
    }

    /// Advance by `dt` (s) following the desired earth-frame planar velocity `v_desired` (m/s),
    /// with `current` (m/s, earth frame).
    ///
    /// Marine: τ is computed once per step by the guidance controller (zero-order hold,
    /// saturated) and the model integrated with `integrator`, the current held constant.
    /// Kinematic: position += dt·(sat(v_desired, speed_max) + current), ψ = direction of the
    /// commanded velocity when its speed exceeds [`KinematicParams::HEADING_SPEED_THRESHOLD`],
    /// ν = R(ψ)ᵀ(ground velocity) with r the mean yaw rate over the step (so ν = [speed, 0, 0]
    /// in still water).
    ///
    /// `dt <= 0` or non-finite: no-op. Non-finite `v_desired` or `current` is treated as zero.
    /// Never panics; check [`Vehicle::is_finite`] to detect a diverged state.
    pub fn step(
        &mut self,
        v_desired: Vector2<f64>,
        current: Vector2<f64>,
        dt: f64,
        integrator: Integrator,
    ) {
        self.step_over_ground(v_desired, current, dt, integrator);
    }

    /// [`step`](Self::step), returning the velocity over ground after it (m/s): for a marine
    /// vehicle [`ground_velocity`](Self::ground_velocity), R(ψ)ν of the new state; for a
    /// kinematic one the velocity it moved with, sat(v_desired, speed_max) + current, exactly
    /// (`ground_velocity` gives it back through the body frame, to rounding). The engine's
    /// loop takes this, which saves rotating a kinematic velocity into the body frame and
    /// back. Zero when the step is a no-op.
    #[inline]
    pub fn step_over_ground(
        &mut self,
        v_desired: Vector2<f64>,
        current: Vector2<f64>,
        dt: f64,
        integrator: Integrator,
    ) -> Vector2<f64> {
        // `dt < ∞` rather than `is_finite`: two comparisons (NaN fails both), where
        // `is_finite` compiled to some thirty instructions of bit tests here.
        if !(dt > 0.0 && dt < f64::INFINITY) {
            return Vector2::zeros();
        }
        let v_desired = finite_or_zero(v_desired);
        let current = finite_or_zero(current);
        if let VehicleModel::Kinematic(k) = &self.model {
            let speed_max = k.speed_max;
            return self.step_kinematic(speed_max, v_desired, current, dt);
        }
        self.step_marine(v_desired, current, dt, integrator)
    }

    /// The marine step of [`step_over_ground`](Self::step_over_ground) (inputs finite, `dt`
    /// positive).
    #[inline]
    fn step_marine(
        &mut self,
        v_desired: Vector2<f64>,
        current: Vector2<f64>,
        dt: f64,
        integrator: Integrator,
    ) -> Vector2<f64> {
        let Some((tau, trig)) = self.marine_force(v_desired, dt) else {
            return Vector2::zeros();
        };
        let VehicleModel::Marine { params, .. } = &self.model else {
            return Vector2::zeros();
        };
        let next = match integrator {
            Integrator::Rk4 => params.rk4_step_trig(&self.state, trig, tau, current, dt),
            Integrator::Euler => {
                integrator.step(&self.state, dt, |x| params.derivative(x, tau, current))
            }
        };
        self.finish_marine(trig, next)
    }

    /// The guidance half of a marine step: τ for this step (the guidance force, kept as
    /// [`last_force`](Self::last_force), plus the external force in the body frame) and the
    /// heading's (sin ψ, cos ψ); `None` for a kinematic vehicle.
    #[inline]
    fn marine_force(
        &mut self,
        v_desired: Vector2<f64>,
        dt: f64,
    ) -> Option<(Vector3<f64>, (f64, f64))> {
        let VehicleModel::Marine { params, guidance } = &self.model else {
            return None;
        };
        let trig = self.heading_sin_cos();
        let tau = self
            .controller
            .force_trig(guidance, params, &self.state, trig, v_desired, dt);
        self.last_force = tau;
        Some((self.with_external(tau, trig), trig))
    }

    /// τ plus the external force in the body frame (R(ψ)ᵀF with `trig` = (sin ψ, cos ψ)), when
    /// there is one.
    #[inline]
    fn with_external(&self, mut tau: Vector3<f64>, (s, c): (f64, f64)) -> Vector3<f64> {
        if self.external.x != 0.0 || self.external.y != 0.0 {
            let f = self.external;
            tau.x += c * f.x + s * f.y;
            tau.y += -s * f.x + c * f.y;
        }
        tau
    }

    /// The batched guidance of the marine vehicles `pending[..n]` (unused lanes repeating the
    /// first), or `None` where the batched kernels do not run.
    #[inline]
    fn guidance_lanes(
        vehicles: &[Vehicle],
        pending: &[usize; BATCH_LANES],
        n: usize,
        trig: &[(f64, f64); BATCH_LANES],
        desired: &[Vector2<f64>; BATCH_LANES],
        dt: f64,
    ) -> Option<GuidanceLanes> {
        #[cfg(target_arch = "x86_64")]
        {
            let vehicle = |lane: usize| &vehicles[pending[if lane < n { lane } else { 0 }]];
            let model = |lane: usize| match &vehicle(lane).model {
                VehicleModel::Marine { params, guidance } => Some((params, guidance)),
                VehicleModel::Kinematic(_) => None,
            };
            let [Some(a), Some(b), Some(c), Some(d)] = [model(0), model(1), model(2), model(3)]
            else {
                return None;
            };
            let batch = GuidanceBatch {
                gains: [a.1, b.1, c.1, d.1],
                params: [a.0, b.0, c.0, d.0],
                states: core::array::from_fn(|lane| &vehicle(lane).state),
                trig: *trig,
                desired: *desired,
                controllers: core::array::from_fn(|lane| &vehicle(lane).controller),
            };
            guidance_batch(&batch, dt)
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (vehicles, pending, n, trig, desired, dt);
            None
        }
    }

    /// The state half of a marine step: takes the integrated state `next` (ψ wrapped here),
    /// updates the cached trigonometry from `trig` of the old heading, and returns the velocity
    /// over ground.
    #[inline]
    fn finish_marine(&mut self, trig: (f64, f64), mut next: VehicleState) -> Vector2<f64> {
        let psi = self.state.eta.z;
        // The next heading's (sin, cos): this one's rotated by the step's increment,
        // re-anchored by `sin_cos` every TRIG_REFRESH_STEPS steps.
        let delta = next.eta.z - psi;
        next.eta.z = wrap_angle(next.eta.z);
        self.state = next;
        self.trig = if self.trig_age < TRIG_REFRESH_STEPS {
            self.trig_age += 1;
            rotate_small(trig, psi, delta)
        } else {
            self.trig_age = 0;
            next.eta.z.sin_cos()
        };
        self.trig_psi = next.eta.z;
        self.ground_velocity()
    }

    /// [`step_over_ground`](Self::step_over_ground) for every vehicle of `vehicles`, vehicle
    /// `i` following `commands[i]` (m/s, earth frame; a missing command counts as zero) and
    /// its velocity over ground written to `ground[i]` (where `ground` is long enough): the
    /// same results bit for bit, in less work. Marine vehicles integrated by RK4 are stepped
    /// [`BATCH_LANES`] at a time, one per lane of an AVX register, guidance and RK4 step
    /// alike (a lane whose guidance leaves the common path, e.g. to keep station, runs the
    /// scalar controller); so are runs of [`BATCH_LANES`] consecutive kinematic vehicles (a
    /// lane at rest, keeping its heading, runs the scalar step). Euler steps of marine
    /// vehicles, a lone marine vehicle, other kinematic vehicles and CPUs without AVX
    /// ([`simd_available`](crate::simd_available)) run one by one. Measured by `cargo xtask
    /// instructions` (docs/benchmarks.md): 22 % fewer instructions for the marine
    /// `cruise-marine` workload; the integrate stage of the kinematic `large` from 274 to 190
    /// instructions per vehicle-step.
    ///
    /// ```
    /// use nalgebra::Vector2;
    /// use towfleet_dynamics::*;
    /// let model = VehicleModel::Marine {
    ///     params: MarineParams::preset(Preset::SmallAuv),
    ///     guidance: GuidanceParams::default(),
    /// };
    /// let start = |y| Vehicle::new(model, VehicleState::at_rest(0.0, y, 0.0)).unwrap();
    /// let mut fleet: Vec<Vehicle> = (0..5).map(|i| start(i as f64)).collect();
    /// let mut alone = fleet.clone();
    /// let commands = [Vector2::new(0.5, 0.1); 5];
    /// let mut ground = [Vector2::zeros(); 5];
    /// Vehicle::step_all_over_ground(&mut fleet, &commands, Vector2::zeros(), 0.05, Integrator::Rk4, &mut ground);
    /// for (v, w) in alone.iter_mut().zip(&ground) {
    ///     assert_eq!(v.step_over_ground(commands[0], Vector2::zeros(), 0.05, Integrator::Rk4), *w);
    /// }
    /// assert_eq!(alone, fleet);
    /// ```
    pub fn step_all_over_ground(
        vehicles: &mut [Vehicle],
        commands: &[Vector2<f64>],
        current: Vector2<f64>,
        dt: f64,
        integrator: Integrator,
        ground: &mut [Vector2<f64>],
    ) {
        let command = |i: usize| commands.get(i).copied().unwrap_or_else(Vector2::zeros);
        let mut put = |ground: &mut [Vector2<f64>], i: usize, w: Vector2<f64>| {
            if let Some(g) = ground.get_mut(i) {
                *g = w;
            }
        };
        let dt_ok = dt > 0.0 && dt < f64::INFINITY;
        let batched = dt_ok && integrator == Integrator::Rk4;
        let current = finite_or_zero(current);
        // Indices of marine vehicles waiting for a full batch.
        let mut pending = [0usize; BATCH_LANES];
        let mut waiting = 0;
        let mut i = 0;
        while i < vehicles.len() {
            let kinematic = matches!(vehicles[i].model, VehicleModel::Kinematic(_));
            if kinematic
                && dt_ok
                && Self::step_kinematic_lanes(vehicles, commands, current, dt, ground, i)
            {
                i += BATCH_LANES;
                continue;
            }
            let v = &mut vehicles[i];
            if !batched || !matches!(v.model, VehicleModel::Marine { .. }) {
                let w = v.step_over_ground(command(i), current, dt, integrator);
                put(ground, i, w);
                i += 1;
                continue;
            }
            pending[waiting] = i;
            waiting += 1;
            if waiting == BATCH_LANES {
                Self::step_batch(
                    vehicles, &pending, waiting, &command, current, dt, &mut put, ground,
                );
                waiting = 0;
            }
            i += 1;
        }
        match waiting {
            0 => {}
            // One vehicle: the scalar step is cheaper than a batch of copies.
            1 => {
                let i = pending[0];
                let w = vehicles[i].step_over_ground(command(i), current, dt, integrator);
                put(ground, i, w);
            }
            n => Self::step_batch(
                vehicles, &pending, n, &command, current, dt, &mut put, ground,
            ),
        }
    }

    /// Steps vehicles `first..first + BATCH_LANES` in the lanes of one kinematic batch when
    /// they are all kinematic (with commands and room for their ground velocities), `dt`
    /// positive and finite, `current` finite; a lane off the batch's path runs the scalar
    /// step. False, with nothing done, where there is no such batch (or no AVX).
    #[inline]
    fn step_kinematic_lanes(
        vehicles: &mut [Vehicle],
        commands: &[Vector2<f64>],
        current: Vector2<f64>,
        dt: f64,
        ground: &mut [Vector2<f64>],
        first: usize,
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            let range = first..first + BATCH_LANES;
            let (Some(vs), Some(cs), Some(ws)) = (
                vehicles.get_mut(range.clone()),
                commands.get(range.clone()),
                ground.get_mut(range),
            ) else {
                return false;
            };
            let Some(done) = crate::batch::kinematic_batch(vs, cs, current, dt, ws) else {
                return false;
            };
            // Every lane on the batch's path (the common case): nothing left to step.
            if done == (1 << BATCH_LANES) - 1 {
                return true;
            }
            for (lane, (v, w)) in vs.iter_mut().zip(ws.iter_mut()).enumerate() {
                if done & (1 << lane) == 0 {
                    // The integrator does not matter to a kinematic step.
                    *w = v.step_over_ground(cs[lane], current, dt, Integrator::Euler);
                }
            }
            true
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (vehicles, commands, current, dt, ground, first);
            false
        }
    }

    /// Steps the marine vehicles `pending[..n]` (n ≥ 1; RK4, `dt` positive and finite,
    /// `current` finite) as one batch, the unused lanes repeating the first vehicle.
    #[allow(
        clippy::too_many_arguments,
        reason = "the private body of step_all_over_ground"
    )]
    #[inline]
    fn step_batch(
        vehicles: &mut [Vehicle],
        pending: &[usize; BATCH_LANES],
        n: usize,
        command: &impl Fn(usize) -> Vector2<f64>,
        current: Vector2<f64>,
        dt: f64,
        put: &mut impl FnMut(&mut [Vector2<f64>], usize, Vector2<f64>),
        ground: &mut [Vector2<f64>],
    ) {
        // The unused lanes repeat lane 0.
        let lane_of = |lane: usize| if lane < n { lane } else { 0 };
        let desired: [Vector2<f64>; BATCH_LANES] =
            core::array::from_fn(|lane| finite_or_zero(command(pending[lane_of(lane)])));
        let trig: [(f64, f64); BATCH_LANES] =
            core::array::from_fn(|lane| vehicles[pending[lane_of(lane)]].heading_sin_cos());
        // The guidance in lanes where it takes its common path, the scalar controller in the
        // others (and everywhere without AVX).
        let lanes = Self::guidance_lanes(vehicles, pending, n, &trig, &desired, dt);
        let mut tau = [Vector3::zeros(); BATCH_LANES];
        for lane in 0..n {
            let v = &mut vehicles[pending[lane]];
            tau[lane] = match &lanes {
                Some(l) if l.ok[lane] => {
                    let c = &mut v.controller;
                    c.current = l.current[lane];
                    c.held_heading = Some(l.held[lane]);
                    c.predicted = l.predicted[lane];
                    c.surge_integral = l.surge_integral[lane];
                    c.heading_integral = l.heading_integral[lane];
                    v.last_force = l.tau[lane];
                    v.with_external(l.tau[lane], trig[lane])
                }
                _ => v
                    .marine_force(desired[lane], dt)
                    .map_or(Vector3::zeros(), |(t, _)| t),
            };
        }
        for lane in n..BATCH_LANES {
            tau[lane] = tau[0];
        }
        let vehicle = |lane: usize| &vehicles[pending[lane_of(lane)]];
        let params = |lane: usize| match &vehicle(lane).model {
            VehicleModel::Marine { params, .. } => Some(params),
            VehicleModel::Kinematic(_) => None,
        };
        let [Some(a), Some(b), Some(c), Some(d)] = [params(0), params(1), params(2), params(3)]
        else {
            // Not reached: only marine vehicles are batched.
            return;
        };
        let batch = Batch {
            params: [a, b, c, d],
            states: core::array::from_fn(|lane| &vehicle(lane).state),
            trig,
            tau,
        };
        let stepped = rk4_batch(&batch, current, dt);
        for (lane, out) in stepped.iter().enumerate().take(n) {
            let i = pending[lane];
            let w = vehicles[i].finish_batched(out);
            put(ground, i, w);
        }
    }

    /// [`finish_marine`](Self::finish_marine) from a batch's result, which has the rotated
    /// trigonometry and the velocity over ground computed in its lanes: the same state and
    /// cache, bit for bit.
    #[inline]
    fn finish_batched(&mut self, out: &Stepped) -> Vector2<f64> {
        let mut next = out.state;
        next.eta.z = wrap_angle(next.eta.z);
        self.state = next;
        self.trig_psi = next.eta.z;
        if self.trig_age < TRIG_REFRESH_STEPS {
            self.trig_age += 1;
            self.trig = out.trig;
            out.ground
        } else {
            self.trig_age = 0;
            self.trig = next.eta.z.sin_cos();
            self.ground_velocity()
        }
    }

    /// The kinematic step of [`step_over_ground`](Self::step_over_ground) (inputs finite,
    /// `dt` positive).
    #[inline(always)]
    fn step_kinematic(
        &mut self,
        speed_max: f64,
        v_desired: Vector2<f64>,
        current: Vector2<f64>,
        dt: f64,
    ) -> Vector2<f64> {
        let speed = v_desired.norm();
        let v = if speed > speed_max {
            v_desired * (speed_max / speed)
        } else {
            v_desired
        };
        let ground = v + current;
        let psi_old = self.state.eta.z;
        let vn = v.norm();
        let (psi, (s, c)) = if vn > KinematicParams::HEADING_SPEED_THRESHOLD {
            // Heading along v: cos ψ = vₓ/|v|, sin ψ = v_y/|v|, no trigonometry needed
            // (atan2 gives −π for v = (−1, −0), which the wrap maps to π).
            (wrap_angle(crate::atan2(v.y, v.x)), (v.y / vn, v.x / vn))
        } else {
            (psi_old, self.heading_sin_cos())
        };
        let body = Vector2::new(c * ground.x + s * ground.y, -s * ground.x + c * ground.y);
        self.state.eta.x += dt * ground.x;
        self.state.eta.y += dt * ground.y;
        self.state.eta.z = psi;
        self.trig = (s, c);
        self.trig_psi = psi;
        self.state.nu = Vector3::new(body.x, body.y, wrap_angle(psi - psi_old) / dt);
        self.last_force = Vector3::zeros();
        ground
    }

    /// Planar position [x, y] (m).
    pub fn position(&self) -> Vector2<f64> {
        self.state.position()
    }

    /// The vehicle's speed bound (m/s): `speed_max` or `limits.u_max`.
    pub fn max_speed(&self) -> f64 {
        self.model.max_speed()
    }

    /// τ applied during the last step (N, N, N·m); zero for kinematic vehicles.
    pub fn last_force(&self) -> Vector3<f64> {
        self.last_force
    }

    /// The first velocity bound of Assumption 1 exceeded by more than the relative `margin`
    /// (e.g. 0.01 for 1 %), with its value; always `None` for kinematic vehicles, whose speed
    /// cap is enforced exactly.
    pub fn velocity_excess(&self, margin: f64) -> Option<(crate::Axis, f64)> {
        match &self.model {
            VehicleModel::Kinematic(_) => None,
            VehicleModel::Marine { params, .. } => {
                params.limits.velocity_excess(&self.state.nu, margin)
            }
        }
    }

    /// Whether the state is finite (a diverged vehicle is reported, not a panic).
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.state.is_finite()
    }

    /// The guidance controller's state (read only): its integrators, held heading and current
    /// estimate. The gains a step uses are the model's (`model`'s `guidance`, read every step);
    /// the controller's own [`GuidanceController::params`] are those the vehicle was built with.
    pub fn controller(&self) -> &GuidanceController {
        &self.controller
    }

    /// Clear the controller's integrators and held heading.
    pub fn reset_controller(&mut self) {
        self.controller.reset();
    }
}

#[inline]
fn finite_or_zero(a: Vector2<f64>) -> Vector2<f64> {
    // One test for the common case: x + y is finite when both are (or, rarely, it overflows,
    // and then each is looked at).
    if crate::finite(a.x + a.y) || (a.x.is_finite() && a.y.is_finite()) {
        a
    } else {
        Vector2::zeros()
    }
}
