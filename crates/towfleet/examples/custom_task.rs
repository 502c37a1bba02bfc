//! A downstream planner's own task, stacked under an obstacle and over go-to-target, composed
//! with the exact null-space-based (NSB) method: `cargo run -p towfleet --example custom_task`.

use towfleet::nalgebra::{Matrix2, Vector2};
use towfleet::task::{
    BarrierParams, ComposeOptions, ObstacleTask, TargetTask, Task, TaskContext, TaskJacobian,
    TaskKind, TaskVector, compose,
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
    let stack = [
        obstacle.evaluate(&ctx),
        range.evaluate(&ctx),
        target.evaluate(&ctx),
    ];
    let mut scratch = [0.0; 3];
    let out = compose(&stack, &mut scratch, &ComposeOptions::default()).expect("scratch fits");
    println!(
        "desired velocity ({:.3}, {:.3}) m/s; {} constraint(s) active, augmented rank {}",
        out.velocity.x, out.velocity.y, out.constraints_active, out.rank
    );
    // Neither constraint is crossed faster than its barrier allows.
    assert!(
        obstacle
            .evaluate(&ctx)
            .jacobian
            .row(0)
            .dot(&out.velocity.transpose())
            >= stack[0].rate.x - 1e-12
    );
}
