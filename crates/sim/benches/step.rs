//! Criterion bench: one simulation step of each bench workload (`case3`, `medium`, and `large`
//! at 1,000 and 10,000 vehicles), the simulation built outside the timed closure.

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use towfleet_sim::{Simulation, bench};

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("sim_step");
    group.sample_size(20);
    for (name, vehicles) in [
        ("case3", None),
        ("medium", None),
        ("large", Some(1_000)),
        ("large", Some(10_000)),
    ] {
        let sc = bench::workload(name, vehicles).expect("workload builds");
        let n = sc.vehicles.len();
        let mut sim = Simulation::new(&sc).expect("valid workload");
        sim.step_n(10).expect("warm-up");
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(format!("{name}_{n}"), |b| {
            b.iter_batched_ref(|| sim.clone(), |s| s.step_n(1), BatchSize::LargeInput)
        });
    }
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
