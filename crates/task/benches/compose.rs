//! Criterion bench: one vehicle's stack obstacle + formation + go-to-target, evaluated and
//! composed (the per-vehicle work of one NSB step), for each composition method.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;
use std::hint::black_box;
use towfleet_task::{
    BarrierParams, ComposeOptions, Composer, FormationTask, Method, ObstacleTask, Stack,
    TargetTask, Task, TaskContext,
};

fn bench(c: &mut Criterion) {
    let obstacle = ObstacleTask {
        centre: Vector2::new(6.0, 0.0),
        params: BarrierParams::default(),
    };
    let formation = FormationTask::new(Vector2::new(0.8, 0.3));
    let target = TargetTask::new(Vector2::new(15.0, 0.0));
    // Inside the activation band, so the obstacle task is active and projected.
    let ctx = TaskContext::at(Vector2::new(5.4, 0.3));
    let mut group = c.benchmark_group("compose_obstacle_formation_target");
    for method in Method::ALL {
        let opts = ComposeOptions::with_method(method);
        group.bench_function(method.name(), |b| {
            let mut composer = Composer::new();
            let mut stack = Stack::with_capacity(3, 3);
            b.iter(|| {
                let ctx = black_box(ctx);
                stack.clear();
                stack.push(obstacle.evaluate(&ctx));
                stack.end_level();
                stack.push(formation.evaluate(&ctx));
                stack.end_level();
                stack.push(target.evaluate(&ctx));
                stack.end_level();
                composer.compose(&stack, &opts).velocity
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
