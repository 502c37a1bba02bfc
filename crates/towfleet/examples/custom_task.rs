//! A downstream planner's own task, at the level of an obstacle barrier (both kept at once) and
//! over go-to-target, composed by hand with the exact null-space-based (NSB) method:
//! `cargo run -p towfleet --example custom_task`. (To run such a task inside a TOML-configured
//! simulation, make it a task source: see the `towfleet-example-planner` crate.)

use towfleet::nalgebra::{Matrix2, Vector2};
use towfleet::task::{
    BarrierParams, ComposeOptions, Composer, ObstacleTask, Stack, TargetTask, Task, TaskContext,
    TaskJacobian, TaskKind, TaskVector,
};

/// Keep within `range` metres of the leader (acoustic modem range): a set-based task
/// σ = range − |η − leader| ≥ 0, i.e. the vehicle may not drift farther than `range`.
struct KeepInRange {
    leader: Vector2<f64>,
    range: f64,
}

impl Task for KeepInRange {
    fn name(&self) -> &str {
        "keep-in-range"
    }
    fn dim(&self) -> usize {
        1
    }
    fn value(&self, ctx: &TaskContext) -> TaskVector {
        Vector2::new(self.range - (ctx.position - self.leader).norm(), 0.0)
    }
    fn jacobian(&self, ctx: &TaskContext) -> TaskJacobian {
        // ∂σ/∂η = −r̂ᵀ (zero at the leader itself, where the task cannot bind anyway).
        let r = ctx.position - self.leader;
        let n = r.norm();
        let u = if n > 0.0 { r / n } else { Vector2::zeros() };
        Matrix2::new(-u.x, -u.y, 0.0, 0.0)
    }
    fn desired(&self, _: &TaskContext) -> TaskVector {
        Vector2::zeros()
    }
    fn kind(&self) -> TaskKind {
        TaskKind::SetBased
    }
}

fn main() {
    let ctx = TaskContext::at(Vector2::new(5.9, 0.2));
    let obstacle = ObstacleTask {
        centre: Vector2::new(6.5, 0.0),
        params: BarrierParams::default(),
    };
    let range = KeepInRange {
        leader: Vector2::new(0.0, 0.0),
        range: 6.0,
    };
    let target = TargetTask::new(Vector2::new(15.0, 0.0));
    // (obstacle + range) / target: the two constraints share the top level.
    let mut stack = Stack::new();
    stack.push(obstacle.evaluate(&ctx));
    stack.push(range.evaluate(&ctx));
    stack.end_level();
    stack.push(target.evaluate(&ctx));
    stack.end_level();
    let out = Composer::new().compose(&stack, &ComposeOptions::default());
    println!(
        "desired velocity ({:.3}, {:.3}) m/s; {} constraint(s) active, augmented rank {}",
        out.velocity.x, out.velocity.y, out.constraints_active, out.rank
    );
    // Neither constraint is crossed faster than its barrier allows.
    for e in &stack.evals()[..2] {
        assert!(e.jacobian.row(0).dot(&out.velocity.transpose()) >= e.rate.x - 1e-12);
    }
}
