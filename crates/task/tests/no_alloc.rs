//! Evaluating and composing a per-vehicle stack allocates nothing, for every method, proven
//! with a counting global allocator.

use nalgebra::Vector2;
use towfleet_task::{
    BarrierParams, ComposeOptions, FormationTask, Method, ObstacleTask, PinvOptions,
    SeparationTask, TargetTask, Task, TaskContext, compose, pseudo_inverse,
};
use towfleet_testkit::{CountingAllocator, count_allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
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
    let mut scratch = [0.0; 4];
    let mut sum = Vector2::zeros();
    let ((), allocations) = count_allocations(|| {
        for k in 0..1000 {
            let ctx = TaskContext::at(Vector2::new(0.4 + 1e-3 * k as f64, 0.1));
            let stack = [
                obstacle.evaluate(&ctx),
                neighbour.evaluate(&ctx),
                formation.evaluate(&ctx),
                target.evaluate(&ctx),
            ];
            for method in Method::ALL {
                let c = compose(&stack, &mut scratch, &ComposeOptions::with_method(method))
                    .expect("scratch fits");
                sum += c.velocity;
            }
            sum += pseudo_inverse(&stack[0].jacobian, &PinvOptions::default()).matrix
                * Vector2::new(1.0, 0.0);
        }
    });
    assert!(sum.iter().all(|x| x.is_finite()));
    assert_eq!(allocations, 0, "allocations during 1000 evaluations");
}
