//! Criterion benches: one RK4 step of one marine vehicle, and 10 000 vehicles stepped once,
//! one by one and batched (`Vehicle::step_all_over_ground`), from a fleet that has stepped 20
//! times already (its current observers running, as in a simulation); 10 000 kinematic
//! vehicles, one by one and batched; one step of a lumped-mass tow cable of 20 and 200
//! segments (throughput in nodes).
//!
//! Inputs are seeded and built outside the timed closures. Run with
//! `cargo bench -p towfleet-dynamics -- --warm-up-time 1 --measurement-time 3`.

use std::hint::black_box;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector2;
use towfleet_dynamics::*;

fn marine() -> VehicleModel {
    VehicleModel::Marine {
        params: MarineParams::preset(Preset::PaperDefault),
        guidance: GuidanceParams::default(),
    }
}

/// Deterministic spread of initial states and commands (splitmix-style hash, no RNG crate).
fn fleet(n: usize) -> (Vec<Vehicle>, Vec<Vector2<f64>>) {
    let h = |i: u64| {
        let mut z = i.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        (z ^ (z >> 31)) as f64 / u64::MAX as f64
    };
    let vehicles = (0..n as u64)
        .map(|i| {
            let s = VehicleState::at_rest(
                100.0 * h(3 * i),
                100.0 * h(3 * i + 1),
                6.0 * h(3 * i + 2) - 3.0,
            );
            Vehicle::new(marine(), s).expect("valid")
        })
        .collect();
    let commands = (0..n as u64)
        .map(|i| Vector2::new(h(7 * i) - 0.5, h(7 * i + 1) - 0.5) * 2.0)
        .collect();
    (vehicles, commands)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("step");
    let (mut one, cmd) = fleet(1);
    g.throughput(Throughput::Elements(1));
    g.bench_function("marine_rk4_1", |b| {
        b.iter(|| {
            one[0].step(
                black_box(cmd[0]),
                black_box(Vector2::zeros()),
                black_box(0.05),
                Integrator::Rk4,
            );
        })
    });
    let (mut many, cmds) = fleet(10_000);
    for _ in 0..20 {
        for (v, c) in many.iter_mut().zip(&cmds) {
            v.step(*c, Vector2::zeros(), 0.05, Integrator::Rk4);
        }
    }
    g.throughput(Throughput::Elements(10_000));
    g.bench_function("marine_rk4_10000", |b| {
        b.iter_batched_ref(
            || many.clone(),
            |vs| {
                for (v, c) in vs.iter_mut().zip(&cmds) {
                    v.step(*c, Vector2::zeros(), 0.05, Integrator::Rk4);
                }
            },
            BatchSize::LargeInput,
        )
    });
    let mut ground = vec![Vector2::zeros(); 10_000];
    g.bench_function("marine_rk4_10000_batched", |b| {
        b.iter_batched_ref(
            || many.clone(),
            |vs| {
                Vehicle::step_all_over_ground(
                    vs,
                    &cmds,
                    Vector2::zeros(),
                    0.05,
                    Integrator::Rk4,
                    &mut ground,
                );
            },
            BatchSize::LargeInput,
        )
    });
    let kin = Vehicle::new(
        VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 }),
        VehicleState::default(),
    )
    .expect("valid");
    let mut kins = vec![kin; 10_000];
    g.bench_function("kinematic_10000", |b| {
        b.iter(|| {
            for (v, c) in kins.iter_mut().zip(&cmds) {
                v.step(*c, Vector2::zeros(), 0.05, Integrator::Euler);
            }
        })
    });
    // The same fleet through `step_all_over_ground`: four kinematic vehicles to an AVX
    // register (the same results bit for bit).
    g.bench_function("kinematic_10000_batched", |b| {
        b.iter(|| {
            Vehicle::step_all_over_ground(
                &mut kins,
                &cmds,
                Vector2::zeros(),
                0.05,
                Integrator::Euler,
                &mut ground,
            );
        })
    });
    g.finish();
}

/// A steel cable hanging from a ship towing at 1.5 m/s with a depressor, settled: one
/// semi-implicit step at the simulation's 0.02 s.
fn cable(c: &mut Criterion) {
    let mut g = c.benchmark_group("cable");
    for segments in [20usize, 200] {
        let params = CableParams {
            length: 100.0,
            ..CableParams::default()
        };
        let mut cable = LumpedCable::new(
            params,
            segments,
            nalgebra::Vector3::zeros(),
            nalgebra::Vector3::new(0.0, 0.0, 100.0),
            LowerEnd::Free(EndBody {
                mass: 500.0,
                wet_weight: 3000.0,
                drag_area: 0.3,
            }),
        )
        .expect("valid");
        let top = EndState {
            position: nalgebra::Vector3::zeros(),
            velocity: nalgebra::Vector3::zeros(),
        };
        let water = nalgebra::Vector3::new(1.5, 0.0, 0.0);
        for _ in 0..2_000 {
            cable.step(0.02, top, top, water, nalgebra::Vector3::zeros());
        }
        g.throughput(Throughput::Elements(segments as u64 + 1));
        g.bench_function(format!("lumped_step_{segments}"), |b| {
            b.iter(|| {
                cable.step(
                    black_box(0.02),
                    top,
                    top,
                    black_box(water),
                    nalgebra::Vector3::zeros(),
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench, cable);
criterion_main!(benches);
