//! Criterion bench: one vehicle's stack obstacle + formation + go-to-target, evaluated and
//! composed (the per-vehicle work of one NSB step), for each composition method.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;
use std::hint::black_box;
use towfleet_task::{
    BarrierParams, ComposeOptions, FormationTask, Method, ObstacleTask, TargetTask, Task,
    TaskContext, compose,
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
            let mut scratch = [0.0; 3];
            b.iter(|| {
                let ctx = black_box(ctx);
                let evals = [
                    obstacle.evaluate(&ctx),
                    formation.evaluate(&ctx),
                    target.evaluate(&ctx),
                ];
                compose(&evals, &mut scratch, &opts).map(|c| c.velocity)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
