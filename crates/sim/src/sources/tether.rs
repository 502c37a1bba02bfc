//! The tether of a towed vehicle (issue 15): the towfish stays within its secondary cable's
//! reach of the depressor, which the ship drags along.

use towfleet_task::{BarrierParams, Task, TaskContext, TetherTask};

use crate::SimError;
use crate::source::{TaskOut, TaskSource, WorldView};

/// Keep the towfish within the secondary cable's horizontal reach of the depressor
/// ([`crate::tow::Tow::tether`]): a [`TetherTask`] (σ = reach − |η − A| ≥ margin, the anchor's
/// velocity in the reference), for the towfish only, while σ is within the band. Without a
/// `[tow]` it adds nothing. Built-in name `tether`; the default stack of a scenario with a tow
/// has it in the safety level, and a `[[stack]]` may put it at any level (a level of its own
/// above the obstacles, or below them so that obstacles win).
#[derive(Clone, Debug, Default)]
pub struct TetherSource {
    /// Margin kept inside the reach (m; default 0).
    pub margin: Option<f64>,
    /// Gain Λ (1/s; default: `avoidance.gain`).
    pub gain: Option<f64>,
    /// Band δ (m; default: `avoidance.activation_band`, raised to 1.1·v_max/Λ).
    pub band: Option<f64>,
    params: BarrierParams,
}

impl TetherSource {
    /// A tether keeping `margin` (m) inside the reach, with gain Λ (1/s) and band δ (m);
    /// `None` takes the default (0 m) or the scenario's `[avoidance]` value.
    pub fn new(margin: Option<f64>, gain: Option<f64>, band: Option<f64>) -> Self {
        Self {
            margin,
            gain,
            band,
            ..Self::default()
        }
    }
}

impl TaskSource for TetherSource {
    fn name(&self) -> &str {
        "tether"
    }

    fn init(&mut self, world: &WorldView<'_>) -> Result<(), SimError> {
        self.params = BarrierParams {
            safety_distance: self.margin.unwrap_or(0.0),
            ..super::barriers::resolve(world, self.gain, self.band)
        };
        Ok(())
    }

    #[inline(always)]
    fn push(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
        let Some(t) = world.tether.filter(|t| t.vehicle == i) else {
            return;
        };
        let task = TetherTask {
            anchor: t.anchor,
            velocity: t.velocity,
            reach: t.reach,
            params: self.params,
        };
        let e = task.evaluate(ctx);
        if e.activation > 0.0 {
            // A positive reference (the depressor pulling away faster than the band allows)
            // asks for a speed: plan within the vehicle's speed, as for a moving obstacle.
            out.demands_speed |= e.rate.x > 0.0;
            out.push(e);
        }
    }
}
