//! A downstream planner's own task, in a TOML-configured run: keep every vehicle inside a
//! rectangle (a survey area, a permitted corridor). The planner implements
//! [`TaskSource`] for [`KeepInBox`], registers it under the name `keep-in-box`
//! ([`register`]) and loads scenarios through the library with
//! `config::load_str_with(&registry, ...)`; the scenario puts it in its `[[stack]]` like any
//! built-in source.
//!
//! Each wall is a set-based task: σ = distance to the wall inside the box, valid while σ ≥ 0,
//! read as a barrier (σ̇ ≥ −Λσ: the approach slows exponentially, so the wall is never
//! crossed), evaluated within `band` of the wall. Put at the safety level, the walls are kept
//! together with the obstacle and separation barriers (every constraint of a level at once).
//!
//! `cargo run -p towfleet-example-planner --bin keep-in-box` runs `keep-in-box.toml`.

use towfleet::nalgebra::{Matrix2, Vector2};
use towfleet::sim::registry::{ParamError, Registry, TaskParams};
use towfleet::sim::source::{SourceBox, TaskOut, TaskSource, WorldView};
use towfleet::task::{TaskContext, TaskEval, TaskKind};

/// Keep every vehicle in [x_min, x_max] × [y_min, y_max] (m).
#[derive(Clone, Debug, PartialEq)]
pub struct KeepInBox {
    /// Lower corner (m).
    pub min: Vector2<f64>,
    /// Upper corner (m).
    pub max: Vector2<f64>,
    /// Barrier gain Λ (1/s): the allowed approach speed to a wall is Λ·σ.
    pub gain: f64,
    /// A wall is evaluated while the vehicle is within this distance of it (m).
    pub band: f64,
}

impl KeepInBox {
    /// Builds the source from a task's TOML parameters: `x_min`, `x_max`, `y_min`, `y_max`
    /// (m, required), `gain` (1/s, default 1) and `band` (m, default 2).
    pub fn from_params(p: &TaskParams<'_>) -> Result<Self, ParamError> {
        let need = |key: &str| {
            p.f64(key)?
                .ok_or_else(|| ParamError::new(key, format!("missing parameter `{key}` (m)")))
        };
        let (x0, x1, y0, y1) = (
            need("x_min")?,
            need("x_max")?,
            need("y_min")?,
            need("y_max")?,
        );
        if x0 >= x1 {
            return Err(ParamError::new("x_max", "must be greater than x_min"));
        }
        if y0 >= y1 {
            return Err(ParamError::new("y_max", "must be greater than y_min"));
        }
        Ok(Self {
            min: Vector2::new(x0, y0),
            max: Vector2::new(x1, y1),
            gain: p.positive("gain")?.unwrap_or(1.0),
            band: p.positive("band")?.unwrap_or(2.0),
        })
    }
}

impl TaskSource for KeepInBox {
    fn name(&self) -> &str {
        "keep-in-box"
    }

    fn push(
        &self,
        _world: &WorldView<'_>,
        _vehicle: usize,
        ctx: &TaskContext,
        out: &mut TaskOut<'_>,
    ) {
        let p = ctx.position;
        // (inward normal, distance to the wall inside the box)
        let walls = [
            (Vector2::new(1.0, 0.0), p.x - self.min.x),
            (Vector2::new(-1.0, 0.0), self.max.x - p.x),
            (Vector2::new(0.0, 1.0), p.y - self.min.y),
            (Vector2::new(0.0, -1.0), self.max.y - p.y),
        ];
        for (n, sigma) in walls {
            if sigma < self.band {
                out.push(TaskEval {
                    jacobian: Matrix2::new(n.x, n.y, 0.0, 0.0),
                    rate: Vector2::new(-self.gain * sigma, 0.0),
                    activation: 1.0,
                    kind: TaskKind::SetBased,
                    speed_limit: f64::INFINITY,
                    weight: 1.0,
                });
            }
        }
    }
}

/// Registers `keep-in-box` in `registry`.
pub fn register(registry: &mut Registry) {
    registry.register("keep-in-box", |p| {
        Ok(SourceBox::new(KeepInBox::from_params(p)?))
    });
}

/// The built-in sources plus this planner's.
pub fn registry() -> Registry {
    let mut r = Registry::builtin();
    register(&mut r);
    r
}

/// The example scenario (`keep-in-box.toml`).
pub const SCENARIO: &str = include_str!("../keep-in-box.toml");
