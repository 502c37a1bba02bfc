//! Built-in tasks: obstacle avoidance (eq. 37-42), go-to-target (eq. 43-47), formation velocity
//! (Fig. 7) and vehicle–vehicle separation.
//!
//! The obstacle and separation tasks are set-based (valid set σ = |η − P| ≥ d), read as a
//! first-order barrier: the paper's eq. 41 reference Λ(d − σ) is kept with its sign, so outside
//! the set it bounds the approach speed, σ̇ ≥ −Λ(σ − d), and inside it pushes back out. The
//! composition's gating applies the task only while the lower tasks would approach faster than
//! that. The approach slows smoothly and exponentially toward the boundary, which gives a
//! vehicle with inertia room to brake, and the composed velocity is continuous in the state
//! (no chattering). See [`BarrierParams`].

use nalgebra::{Matrix2, Vector2};

use crate::task::{Task, TaskContext, TaskEval, TaskJacobian, TaskKind, TaskVector};

/// Below this distance to the centre (default 1e-9, m) the direction r̂ of eq. 39 is undefined
/// (eq. 40) and [`barrier_normal`] falls back to the opposite of the vehicle's heading.
pub const CENTRE_EPSILON: f64 = 1e-9;

/// Parameters of a distance barrier (obstacle or separation task).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BarrierParams {
    /// Safety distance d from the centre (m, default 0.5: the paper's Case 3 value). The valid
    /// set is |η − P| ≥ d.
    pub safety_distance: f64,
    /// Influence band δ outside the safety distance (m, default 1.0): the task is evaluated
    /// (activation 1) only while σ < d + δ. Beyond, it could only be active for an approach
    /// faster than Λδ; a simulation keeps δ ≥ v_max/Λ so that the task never drops out while
    /// it constrains.
    pub activation_band: f64,
    /// Gain Λ of eq. 41 (1/s, default 1.0): the allowed approach speed is Λ(σ − d) and a
    /// vehicle inside d is pushed back at Λ(d − σ).
    pub gain: f64,
}

impl Default for BarrierParams {
    fn default() -> Self {
        Self {
            safety_distance: 0.5,
            activation_band: 1.0,
            gain: 1.0,
        }
    }
}

/// The activation of a barrier at distance σ: 1 inside the influence band (σ < d + δ), else 0.
#[inline]
pub fn barrier_activation(sigma: f64, params: &BarrierParams) -> f64 {
    if sigma < params.safety_distance + params.activation_band.max(0.0) {
        1.0
    } else {
        0.0
    }
}

/// The unit normal r̂ = (η − P)/|η − P| of eq. 39, and the distance |η − P|.
///
/// At the centre (|η − P| < [`CENTRE_EPSILON`], where eq. 40 fails) r̂ is taken as the opposite
/// of the vehicle's heading, so a vehicle that reached the centre is pushed back the way it came;
/// the result is always a finite unit vector.
#[inline]
pub fn barrier_normal(
    position: &Vector2<f64>,
    centre: &Vector2<f64>,
    heading: f64,
) -> (Vector2<f64>, f64) {
    let r = position - centre;
    let dist = r.norm();
    if dist.is_finite() && dist >= CENTRE_EPSILON {
        (r / dist, dist)
    } else {
        at_centre(heading, dist)
    }
}

/// [`barrier_normal`] at the centre, kept out of line (`cold`) so that the compiler does not
/// compute the heading's sine and cosine speculatively on every call.
#[cold]
#[inline(never)]
fn at_centre(heading: f64, dist: f64) -> (Vector2<f64>, f64) {
    let h = if heading.is_finite() { heading } else { 0.0 };
    (
        Vector2::new(-h.cos(), -h.sin()),
        if dist.is_finite() { dist } else { 0.0 },
    )
}

#[inline]
fn barrier_jacobian(n: &Vector2<f64>) -> TaskJacobian {
    Matrix2::new(n.x, n.y, 0.0, 0.0)
}

/// The evaluation of a distance barrier σ = |r| ≥ d ([`ObstacleTask`], [`SeparationTask`])
/// from the offset `r` = η − centre (m) and its length `dist` = |r| (m, `r.norm()`) already at
/// hand, bit for bit what their `evaluate` gives (which computes them first). For sources
/// that measured the distance to filter their candidates: no third square root per pair.
#[inline]
pub fn barrier_eval(r: Vector2<f64>, dist: f64, params: &BarrierParams, heading: f64) -> TaskEval {
    // ε ≤ dist < ∞ is `is_finite() && dist >= ε` in two comparisons (NaN fails both), where
    // `is_finite` compiles to bit tests (and `Range::contains` measured 0.4 % slower).
    #[allow(
        clippy::manual_range_contains,
        reason = "measured faster than contains"
    )]
    let (n, dist) = if dist >= CENTRE_EPSILON && dist < f64::INFINITY {
        (r / dist, dist)
    } else {
        at_centre(heading, dist)
    };
    TaskEval {
        jacobian: barrier_jacobian(&n),
        rate: Vector2::new(params.gain * (params.safety_distance - dist), 0.0),
        activation: barrier_activation(dist, params),
        kind: TaskKind::SetBased,
        speed_limit: f64::INFINITY,
        weight: 1.0,
    }
}

/// Obstacle avoidance (eq. 37-42): σ₁ = |η − P₀|, J₁ = r̂ᵀ, v₁ = J₁†Λ₁(d − σ₁), N₁ = I − r̂r̂ᵀ.
/// Set-based: it acts only inside d or when the lower tasks would cross d.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObstacleTask {
    /// Obstacle centre P₀ (m).
    pub centre: Vector2<f64>,
    /// Safety distance, band and gain.
    pub params: BarrierParams,
}

/// Vehicle–vehicle separation: σ = |ηᵢ − ηⱼ| ≥ d_min against one neighbour j, the neighbour
/// treated as a point obstacle at its current position (each vehicle of the pair carries its
/// own copy, so the pair separates symmetrically).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeparationTask {
    /// The neighbour's position ηⱼ (m).
    pub neighbour: Vector2<f64>,
    /// Minimum distance, band and gain.
    pub params: BarrierParams,
}

/// Implements [`Task`] for a distance barrier around the point in field `$centre`.
macro_rules! barrier_task {
    ($ty:ty, $centre:ident, $name:literal) => {
        impl Task for $ty {
            fn name(&self) -> &str {
                $name
            }
            fn dim(&self) -> usize {
                1
            }
            fn value(&self, ctx: &TaskContext) -> TaskVector {
                Vector2::new(
                    barrier_normal(&ctx.position, &self.$centre, ctx.heading).1,
                    0.0,
                )
            }
            fn jacobian(&self, ctx: &TaskContext) -> TaskJacobian {
                barrier_jacobian(&barrier_normal(&ctx.position, &self.$centre, ctx.heading).0)
            }
            fn desired(&self, _ctx: &TaskContext) -> TaskVector {
                Vector2::new(self.params.safety_distance, 0.0)
            }
            fn gain(&self) -> f64 {
                self.params.gain
            }
            fn kind(&self) -> TaskKind {
                TaskKind::SetBased
            }
            fn activation(&self, ctx: &TaskContext) -> f64 {
                let (_, dist) = barrier_normal(&ctx.position, &self.$centre, ctx.heading);
                barrier_activation(dist, &self.params)
            }
            /// Same as the default, with r̂ and σ computed once ([`barrier_eval`]).
            #[inline]
            fn evaluate(&self, ctx: &TaskContext) -> TaskEval {
                let r = ctx.position - self.$centre;
                barrier_eval(r, r.norm(), &self.params, ctx.heading)
            }
        }
    };
}

barrier_task!(ObstacleTask, centre, "obstacle");
barrier_task!(SeparationTask, neighbour, "separation");

/// A moving obstacle: a disc whose centre P(t) moves at velocity v_o (m/s). σ = |η − P(t)|
/// depends on time, σ̇ = J(η̇ − v_o) with J = r̂ᵀ, so the barrier σ̇ ≥ Λ(d − σ) of eq. 41
/// becomes J η̇ ≥ Λ(d − σ) + J v_o: the reference gains the term −∂σ/∂t = r̂·v_o. An obstacle
/// approaching faster than Λ(σ − d) gives a positive reference (the vehicle must move away);
/// one moving away relaxes it. With v_o = 0 it is [`ObstacleTask`] exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovingObstacleTask {
    /// Obstacle centre P(t) now (m).
    pub centre: Vector2<f64>,
    /// Its velocity Ṗ (m/s).
    pub velocity: Vector2<f64>,
    /// Safety distance, band and gain.
    pub params: BarrierParams,
}

impl Task for MovingObstacleTask {
    fn name(&self) -> &str {
        "moving obstacle"
    }
    fn dim(&self) -> usize {
        1
    }
    fn value(&self, ctx: &TaskContext) -> TaskVector {
        Vector2::new(
            barrier_normal(&ctx.position, &self.centre, ctx.heading).1,
            0.0,
        )
    }
    fn jacobian(&self, ctx: &TaskContext) -> TaskJacobian {
        barrier_jacobian(&barrier_normal(&ctx.position, &self.centre, ctx.heading).0)
    }
    fn desired(&self, _ctx: &TaskContext) -> TaskVector {
        Vector2::new(self.params.safety_distance, 0.0)
    }
    /// σ̇_d = −∂σ/∂t = r̂·v_o (m/s).
    fn desired_rate(&self, ctx: &TaskContext) -> TaskVector {
        let (n, _) = barrier_normal(&ctx.position, &self.centre, ctx.heading);
        Vector2::new(n.dot(&self.velocity), 0.0)
    }
    fn gain(&self) -> f64 {
        self.params.gain
    }
    fn kind(&self) -> TaskKind {
        TaskKind::SetBased
    }
    fn activation(&self, ctx: &TaskContext) -> f64 {
        let (_, dist) = barrier_normal(&ctx.position, &self.centre, ctx.heading);
        barrier_activation(dist, &self.params)
    }
    /// Same as the default, with r̂ and σ computed once.
    #[inline]
    fn evaluate(&self, ctx: &TaskContext) -> TaskEval {
        let (n, dist) = barrier_normal(&ctx.position, &self.centre, ctx.heading);
        TaskEval {
            jacobian: barrier_jacobian(&n),
            rate: Vector2::new(
                self.params.gain * (self.params.safety_distance - dist) + n.dot(&self.velocity),
                0.0,
            ),
            activation: barrier_activation(dist, &self.params),
            kind: TaskKind::SetBased,
            speed_limit: f64::INFINITY,
            weight: 1.0,
        }
    }
}

/// A tether: stay within `reach` of a moving anchor (a towfish on its cable, within reach of
/// the depressor). σ = reach − |η − A(t)| ≥ d (the params' safety distance, a margin kept from
/// the full reach), J = −r̂ᵀ with r̂ = (η − A)/|η − A|, σ̇ = J η̇ + r̂·v_A, so the barrier
/// σ̇ ≥ Λ(d − σ) (eq. 41 turned inside out) is J η̇ ≥ Λ(d − σ) − r̂·v_A. Active within the band
/// (σ < d + δ). At the anchor itself (|η − A| below [`CENTRE_EPSILON`]) the task is inactive:
/// the vehicle is as far from the edge as it can be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TetherTask {
    /// The anchor A(t) now (m).
    pub anchor: Vector2<f64>,
    /// Its velocity (m/s).
    pub velocity: Vector2<f64>,
    /// The distance allowed (m).
    pub reach: f64,
    /// Margin d kept from the reach (m), band δ (m) and gain Λ (1/s).
    pub params: BarrierParams,
}

impl TetherTask {
    fn geometry(&self, ctx: &TaskContext) -> (Vector2<f64>, f64) {
        let r = ctx.position - self.anchor;
        let dist = r.norm();
        if dist.is_finite() && dist >= CENTRE_EPSILON {
            (r / dist, self.reach - dist)
        } else {
            (Vector2::zeros(), self.reach)
        }
    }
}

impl Task for TetherTask {
    fn name(&self) -> &str {
        "tether"
    }
    fn dim(&self) -> usize {
        1
    }
    fn value(&self, ctx: &TaskContext) -> TaskVector {
        Vector2::new(self.geometry(ctx).1, 0.0)
    }
    fn jacobian(&self, ctx: &TaskContext) -> TaskJacobian {
        barrier_jacobian(&-self.geometry(ctx).0)
    }
    fn desired(&self, _ctx: &TaskContext) -> TaskVector {
        Vector2::new(self.params.safety_distance, 0.0)
    }
    /// σ̇_d = −∂σ/∂t = −r̂·v_A (m/s).
    fn desired_rate(&self, ctx: &TaskContext) -> TaskVector {
        Vector2::new(-self.geometry(ctx).0.dot(&self.velocity), 0.0)
    }
    fn gain(&self) -> f64 {
        self.params.gain
    }
    fn kind(&self) -> TaskKind {
        TaskKind::SetBased
    }
    fn activation(&self, ctx: &TaskContext) -> f64 {
        let (n, sigma) = self.geometry(ctx);
        if n == Vector2::zeros() {
            0.0
        } else {
            barrier_activation(sigma, &self.params)
        }
    }
}

/// Go to target (eq. 43-47): σ₂ = η, σ₂,d = P_target, J₂ = I, v₂ = Λ₂(P_target − η), N₂ = 0,
/// with |v₂| saturated at `speed_max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetTask {
    /// Target P_target (m).
    pub target: Vector2<f64>,
    /// Gain Λ₂ (1/s, default 1.0).
    pub gain: f64,
    /// Speed bound on v₂ (m/s, default 1.0: the paper's maximum vehicle speed).
    pub speed_max: f64,
}

impl TargetTask {
    /// A target task with the default gain and speed bound.
    pub fn new(target: Vector2<f64>) -> Self {
        Self {
            target,
            gain: 1.0,
            speed_max: 1.0,
        }
    }
}

impl Task for TargetTask {
    fn name(&self) -> &str {
        "target"
    }
    fn value(&self, ctx: &TaskContext) -> TaskVector {
        ctx.position
    }
    fn jacobian(&self, _ctx: &TaskContext) -> TaskJacobian {
        Matrix2::identity()
    }
    fn desired(&self, _ctx: &TaskContext) -> TaskVector {
        self.target
    }
    fn gain(&self) -> f64 {
        self.gain
    }
    fn speed_limit(&self) -> f64 {
        self.speed_max
    }
}

/// Formation as a task (Fig. 7): J = I, σ̇_d = tᵢ, the graph layer's internal feedback
/// tᵢ = uᵢ + v(t) (eq. 21), Λσ̃ = 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FormationTask {
    /// The formation velocity tᵢ supplied by the graph layer (m/s).
    pub velocity: Vector2<f64>,
    /// Speed bound (m/s, default ∞).
    pub speed_max: f64,
}

impl FormationTask {
    /// A formation task with reference velocity `velocity` and no speed bound.
    pub fn new(velocity: Vector2<f64>) -> Self {
        Self {
            velocity,
            speed_max: f64::INFINITY,
        }
    }
}

impl Task for FormationTask {
    fn name(&self) -> &str {
        "formation"
    }
    fn value(&self, ctx: &TaskContext) -> TaskVector {
        ctx.position
    }
    fn jacobian(&self, _ctx: &TaskContext) -> TaskJacobian {
        Matrix2::identity()
    }
    fn desired(&self, ctx: &TaskContext) -> TaskVector {
        ctx.position
    }
    fn desired_rate(&self, _ctx: &TaskContext) -> TaskVector {
        self.velocity
    }
    fn speed_limit(&self) -> f64 {
        self.speed_max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What the barrier sources rely on to share one square root per candidate: the squared
    /// distance's root is `norm()`, a negated offset has the same norm, and `barrier_eval` on
    /// them is the task's own `evaluate`, bit for bit (also at the centre).
    #[test]
    fn barrier_eval_from_a_measured_distance_is_evaluate_bit_for_bit() {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 20.0 - 10.0
        };
        for k in 0..10_000 {
            let p = Vector2::new(next(), next());
            let c = if k % 100 == 0 {
                p
            } else {
                Vector2::new(next(), next())
            };
            let params = BarrierParams {
                safety_distance: next().abs(),
                activation_band: next().abs(),
                gain: next().abs(),
            };
            let mut ctx = TaskContext::at(p);
            ctx.heading = next();
            let r = p - c;
            let dist = r.norm_squared().sqrt();
            assert_eq!(dist.to_bits(), r.norm().to_bits());
            assert_eq!((-r).norm().to_bits(), dist.to_bits());
            let want = ObstacleTask { centre: c, params }.evaluate(&ctx);
            let got = barrier_eval(r, dist, &params, ctx.heading);
            assert_eq!(format!("{got:?}"), format!("{want:?}"), "case {k}");
            let sep = SeparationTask {
                neighbour: c,
                params,
            }
            .evaluate(&ctx);
            assert_eq!(format!("{sep:?}"), format!("{want:?}"), "case {k}");
        }
    }

    #[test]
    fn eq39_jacobian_hand_value() {
        // η = (3, 4), P₀ = (0, 0): r̂ = (0.6, 0.8), σ₁ = 5.
        let t = ObstacleTask {
            centre: Vector2::zeros(),
            params: BarrierParams::default(),
        };
        let ctx = TaskContext::at(Vector2::new(3.0, 4.0));
        assert_eq!(t.value(&ctx), Vector2::new(5.0, 0.0));
        assert_eq!(t.jacobian(&ctx), Matrix2::new(0.6, 0.8, 0.0, 0.0));
    }

    #[test]
    fn moving_obstacle_reference_gains_the_approach_speed() {
        // η = (3, 4), P = (0, 0) moving at v_o = (1, 2): r̂ = (0.6, 0.8), σ = 5, d = 0.5, Λ = 1.
        // Eq. 41 with −∂σ/∂t: ρ = Λ(d − σ) + r̂·v_o = −4.5 + 2.2 = −2.3.
        let params = BarrierParams::default();
        let t = MovingObstacleTask {
            centre: Vector2::zeros(),
            velocity: Vector2::new(1.0, 2.0),
            params,
        };
        let ctx = TaskContext::at(Vector2::new(3.0, 4.0));
        let e = t.evaluate(&ctx);
        assert_eq!(e.jacobian, Matrix2::new(0.6, 0.8, 0.0, 0.0));
        assert!((e.rate.x + 2.3).abs() < 1e-12, "{}", e.rate.x);
        // The trait's parts (σ̇_d + Λσ̃, eq. 33) agree with the fused evaluation.
        let parts = t.desired_rate(&ctx).x + t.gain() * (t.desired(&ctx).x - t.value(&ctx).x);
        assert!((parts - e.rate.x).abs() < 1e-12);
        // At rest it is the fixed obstacle task, bit for bit.
        let still = MovingObstacleTask {
            velocity: Vector2::zeros(),
            ..t
        };
        let fixed = ObstacleTask {
            centre: Vector2::zeros(),
            params,
        };
        assert_eq!(still.evaluate(&ctx), fixed.evaluate(&ctx));
    }

    #[test]
    fn tether_reference_keeps_the_vehicle_inside_a_moving_reach() {
        // η = (3, 4) from an anchor at the origin moving at (1, 0): r̂ = (0.6, 0.8), σ =
        // 6 − 5 = 1, d = 0.5, Λ = 1: ρ = Λ(d − σ) − r̂·v_A = −0.5 − 0.6 = −1.1, J = −r̂ᵀ.
        let t = TetherTask {
            anchor: Vector2::zeros(),
            velocity: Vector2::new(1.0, 0.0),
            reach: 6.0,
            params: BarrierParams {
                safety_distance: 0.5,
                activation_band: 1.0,
                gain: 1.0,
            },
        };
        let ctx = TaskContext::at(Vector2::new(3.0, 4.0));
        let e = t.evaluate(&ctx);
        assert_eq!(e.jacobian, Matrix2::new(-0.6, -0.8, 0.0, 0.0));
        assert!((e.rate.x + 1.1).abs() < 1e-12, "{}", e.rate.x);
        assert_eq!(e.activation, 1.0);
        assert_eq!(e.kind, TaskKind::SetBased);
        // Deep inside (σ ≥ d + δ) or at the anchor: inactive.
        assert_eq!(t.activation(&TaskContext::at(Vector2::new(1.0, 0.0))), 0.0);
        assert_eq!(t.activation(&TaskContext::at(Vector2::zeros())), 0.0);
    }

    #[test]
    fn eq40_at_centre_is_finite() {
        let t = ObstacleTask {
            centre: Vector2::new(1.0, 1.0),
            params: BarrierParams::default(),
        };
        let mut ctx = TaskContext::at(Vector2::new(1.0, 1.0));
        ctx.heading = std::f64::consts::FRAC_PI_2;
        let e = t.evaluate(&ctx);
        assert!(e.jacobian.iter().all(|x| x.is_finite()));
        // Pushed back against the heading (−y) at rate Λ·d = 0.5.
        assert!((e.jacobian[(0, 0)]).abs() < 1e-15 && (e.jacobian[(0, 1)] + 1.0).abs() < 1e-15);
        assert_eq!(e.rate, Vector2::new(0.5, 0.0));
        assert_eq!(e.activation, 1.0);
    }

    #[test]
    fn activation_covers_the_influence_band() {
        let p = BarrierParams {
            safety_distance: 1.0,
            activation_band: 0.5,
            gain: 1.0,
        };
        assert_eq!(barrier_activation(0.2, &p), 1.0);
        assert_eq!(barrier_activation(1.49, &p), 1.0);
        assert_eq!(barrier_activation(1.5, &p), 0.0);
        assert_eq!(barrier_activation(9.0, &p), 0.0);
    }

    #[test]
    fn set_based_reference_bounds_the_approach() {
        let t = ObstacleTask {
            centre: Vector2::zeros(),
            params: BarrierParams::default(),
        };
        // Outside d: the allowed approach speed Λ(σ − d) = 0.2 m/s (a negative reference).
        let e = t.evaluate(&TaskContext::at(Vector2::new(0.7, 0.0)));
        assert!((e.rate.x + 0.2).abs() < 1e-15);
        // Inside d: push out at Λ(d − σ) = 0.5 − 0.2 = 0.3 (eq. 41).
        let e = t.evaluate(&TaskContext::at(Vector2::new(0.2, 0.0)));
        assert!((e.rate.x - 0.3).abs() < 1e-15);
    }

    #[test]
    fn barrier_evaluate_matches_the_trait_default() {
        // The overridden `evaluate` must equal the default built from value/jacobian/desired.
        struct Default_(ObstacleTask);
        impl Task for Default_ {
            fn dim(&self) -> usize {
                1
            }
            fn value(&self, c: &TaskContext) -> TaskVector {
                self.0.value(c)
            }
            fn jacobian(&self, c: &TaskContext) -> TaskJacobian {
                self.0.jacobian(c)
            }
            fn desired(&self, c: &TaskContext) -> TaskVector {
                self.0.desired(c)
            }
            fn gain(&self) -> f64 {
                self.0.gain()
            }
            fn kind(&self) -> TaskKind {
                self.0.kind()
            }
            fn activation(&self, c: &TaskContext) -> f64 {
                self.0.activation(c)
            }
        }
        let t = ObstacleTask {
            centre: Vector2::new(1.0, -2.0),
            params: BarrierParams::default(),
        };
        for p in [
            Vector2::new(1.3, -2.2),
            Vector2::new(1.0, -2.0),
            Vector2::new(4.0, 0.0),
        ] {
            let ctx = TaskContext::at(p);
            assert_eq!(t.evaluate(&ctx), Default_(t).evaluate(&ctx));
        }
    }

    #[test]
    fn eq46_target_velocity() {
        let t = TargetTask {
            target: Vector2::new(15.0, 0.0),
            gain: 0.5,
            speed_max: 10.0,
        };
        let e = t.evaluate(&TaskContext::at(Vector2::new(3.0, 4.0)));
        // v₂ = Λ₂(p_target − η) = 0.5·(12, −4) = (6, −2), J₂ = I.
        assert_eq!(e.rate, Vector2::new(6.0, -2.0));
        assert_eq!(e.jacobian, Matrix2::identity());
        assert_eq!(e.speed_limit, 10.0);
    }
}
