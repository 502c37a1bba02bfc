//! The communication-range task: a follower keeps within acoustic range of its team's leader
//! (the paper's Assumption 2: at most 6 m).

use nalgebra::{Matrix2, Vector2};
use towfleet_task::{TaskContext, TaskEval, TaskKind};

use crate::SimError;
use crate::source::{TaskOut, TaskSource, WorldView};

/// The paper's Assumption 2: the largest leader–follower distance (default 6.0, m).
pub const DEFAULT_COMM_RANGE: f64 = 6.0;

/// Keep within `range` of the team's leader: a set-based task σ = range − |η − η_leader| ≥ 0
/// with J = −r̂ᵀ, read as a barrier (σ̇ ≥ −Λσ outside the boundary, a push back Λ(−σ) beyond
/// it), evaluated while σ < δ. The leader moves: σ̇ = −r̂·(η̇ − v_leader), so the reference is
/// −Λσ − r̂·v_leader (the leader's velocity of the last step), as a moving obstacle's is; a
/// leader drawing away faster than the band allows makes it positive, and the follower's
/// composition is then bounded by its speed (`TaskOut::demands_speed`). For every vehicle
/// whose team has a leader, except the leader. Built-in name `comm-range`.
#[derive(Clone, Debug)]
pub struct CommRangeSource {
    /// The range (m, default [`DEFAULT_COMM_RANGE`]).
    pub range: f64,
    /// Gain Λ (1/s; default: `avoidance.gain`).
    pub gain: Option<f64>,
    /// Influence band δ inside the range (m; default: `avoidance.activation_band`, raised to
    /// 1.1·v_max/Λ as the barriers' is).
    pub band: Option<f64>,
    resolved: (f64, f64),
}

impl Default for CommRangeSource {
    fn default() -> Self {
        Self {
            range: DEFAULT_COMM_RANGE,
            gain: None,
            band: None,
            resolved: (1.0, 1.0),
        }
    }
}

impl CommRangeSource {
    /// Keep within `range` (m) of the leader, with gain Λ (1/s) and band δ (m); `None` takes
    /// the scenario's `[avoidance]` value.
    pub fn new(range: f64, gain: Option<f64>, band: Option<f64>) -> Self {
        Self {
            range,
            gain,
            band,
            ..Self::default()
        }
    }
}

impl TaskSource for CommRangeSource {
    fn name(&self) -> &str {
        "comm-range"
    }

    fn init(&mut self, world: &WorldView<'_>) -> Result<(), SimError> {
        if !(self.range.is_finite() && self.range > 0.0) {
            return Err(SimError::InvalidValue {
                field: "comm-range.range".into(),
                value: self.range,
                reason: "must be a finite number > 0",
            });
        }
        let p = super::barriers::resolve(world, self.gain, self.band);
        self.resolved = (p.gain, p.activation_band);
        Ok(())
    }

    #[inline(always)]
    fn push(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
        let Some(l) = world.leader_of(i).filter(|&l| l != i) else {
            return;
        };
        let (gain, band) = self.resolved;
        let r = ctx.position - world.positions[l];
        let dist = r.norm();
        let sigma = self.range - dist;
        if sigma >= band || dist == 0.0 || !dist.is_finite() {
            return;
        }
        let u: Vector2<f64> = r / dist;
        // The band is where the barrier may bind: with the leader's term it also binds
        // earlier when the leader draws away.
        let rate = -gain * sigma - u.dot(&world.velocities[l]);
        out.demands_speed |= rate > 0.0;
        out.push(TaskEval {
            jacobian: Matrix2::new(-u.x, -u.y, 0.0, 0.0),
            rate: Vector2::new(rate, 0.0),
            activation: 1.0,
            kind: TaskKind::SetBased,
            speed_limit: f64::INFINITY,
            weight: 1.0,
        });
    }
}
