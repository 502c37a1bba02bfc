//! Evaluating and composing a per-vehicle stack allocates nothing, for every method, proven
//! with a counting global allocator.
//!
//! The count is global, so this binary runs without libtest (`harness = false`): libtest's
//! main thread allocates after spawning a test, and under load those allocations landed in
//! the counted window.

use nalgebra::Vector2;
use towfleet_task::{
    BarrierParams, ComposeOptions, Composer, FormationTask, Method, ObstacleTask, PinvOptions,
    SeparationTask, Stack, TargetTask, Task, TaskContext, pseudo_inverse,
};
use towfleet_testkit::{CountingAllocator, count_allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn evaluation_and_composition_allocate_nothing() {
    let obstacle = ObstacleTask {
        centre: Vector2::new(1.0, 0.0),
        params: BarrierParams::default(),
    };
    let neighbour = SeparationTask {
        neighbour: Vector2::new(0.5, 0.6),
        params: BarrierParams::default(),
    };
    let formation = FormationTask::new(Vector2::new(0.3, -0.2));
    let target = TargetTask::new(Vector2::new(5.0, 0.0));
    // Conflicting barriers (the least-violation path) are in the window too.
    let squeeze = ObstacleTask {
        centre: Vector2::new(0.2, 0.1),
        params: BarrierParams::default(),
    };
    let mut composer = Composer::new();
    let mut stack = Stack::with_capacity(8, 4);
    stack.set_speed_bound(1.0);
    let mut sum = Vector2::zeros();
    let fill = |stack: &mut Stack, ctx: &TaskContext| {
        stack.clear();
        stack.push(obstacle.evaluate(ctx));
        stack.push(neighbour.evaluate(ctx));
        stack.push(squeeze.evaluate(ctx));
        stack.end_level();
        stack.push(formation.evaluate(ctx));
        stack.end_level();
        stack.push(target.evaluate(ctx));
        stack.end_level();
    };
    // Warm-up: the composer grows to this stack once.
    fill(&mut stack, &TaskContext::at(Vector2::new(0.4, 0.1)));
    composer.compose(&stack, &ComposeOptions::default());
    let ((), allocations) = count_allocations(|| {
        for k in 0..1000 {
            let ctx = TaskContext::at(Vector2::new(0.4 + 1e-3 * k as f64, 0.1));
            fill(&mut stack, &ctx);
            for method in Method::ALL {
                let c = composer.compose(&stack, &ComposeOptions::with_method(method));
                sum += c.velocity;
            }
            sum += pseudo_inverse(&stack.evals()[0].jacobian, &PinvOptions::default()).matrix
                * Vector2::new(1.0, 0.0);
        }
    });
    assert!(sum.iter().all(|x| x.is_finite()));
    assert_eq!(allocations, 0, "allocations during 1000 evaluations");
}

fn main() {
    evaluation_and_composition_allocate_nothing();
    println!("no_alloc: evaluation_and_composition_allocate_nothing: ok");
}
