//! A counting global allocator proves that stepping vehicles and integrating with DP45
//! allocate nothing after construction.
//!
//! The count is global, so this binary runs without libtest (`harness = false`): libtest's
//! main thread allocates after spawning a test, and under load those allocations landed in
//! the counted window.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use nalgebra::{Vector2, Vector3};
use towfleet_dynamics::*;
use towfleet_testkit::{CountingAllocator, count_allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn steps_and_dp45_do_not_allocate() {
    let marine = VehicleModel::Marine {
        params: MarineParams::preset(Preset::PaperDefault),
        guidance: GuidanceParams::default(),
    };
    let mut a = Vehicle::new(marine, VehicleState::default()).unwrap();
    let mut b = Vehicle::new(
        VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 }),
        VehicleState::default(),
    )
    .unwrap();
    let mut current = Current::GaussMarkov(
        GaussMarkovCurrent::new(Vector2::new(0.1, 0.0), 30.0, 0.05, 0.3, 1).unwrap(),
    );
    let p = MarineParams::preset(Preset::SmallAuv);
    let dp = DormandPrince45::default();
    let ((sol, st), allocations) = count_allocations(|| {
        for k in 0..1000 {
            let c = current.sample(0.05);
            let vd = Vector2::new((k as f64 * 0.01).cos(), (k as f64 * 0.01).sin());
            a.step(vd, c, 0.05, Integrator::Rk4);
            b.step(vd, c, 0.05, Integrator::Euler);
        }
        let sol = dp
            .integrate(
                |_t, x: &VehicleState| {
                    p.derivative(x, Vector3::new(50.0, 0.0, 10.0), Vector2::zeros())
                },
                0.0,
                VehicleState::default(),
                10.0,
            )
            .unwrap();
        let st = steady_turn(&p, 100.0, 20.0).unwrap();
        (sol, st)
    });
    assert_eq!(allocations, 0, "allocations in the hot path");
    assert!(a.is_finite() && b.is_finite() && sol.y.is_finite() && st.stable);
}

fn main() {
    steps_and_dp45_do_not_allocate();
    println!("no_alloc: steps_and_dp45_do_not_allocate: ok");
}
