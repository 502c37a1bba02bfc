//! A counting global allocator proves that stepping vehicles and integrating with DP45
//! allocate nothing after construction.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{Vector2, Vector3};
use towfleet_dynamics::*;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator and only counts.
#[allow(unsafe_code)] // reason: a GlobalAlloc impl is unsafe by definition; test-only.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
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
    let before = ALLOCS.load(Ordering::SeqCst);
    for k in 0..1000 {
        let c = current.sample(0.05);
        let vd = Vector2::new((k as f64 * 0.01).cos(), (k as f64 * 0.01).sin());
        a.step(vd, c, 0.05, Integrator::Rk4);
        b.step(vd, c, 0.05, Integrator::Euler);
    }
    let sol = dp
        .integrate(
            |_t, x: &VehicleState| p.derivative(x, Vector3::new(50.0, 0.0, 10.0), Vector2::zeros()),
            0.0,
            VehicleState::default(),
            10.0,
        )
        .unwrap();
    let st = steady_turn(&p, 100.0, 20.0).unwrap();
    let after = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "allocations in the hot path");
    assert!(a.is_finite() && b.is_finite() && sol.y.is_finite() && st.stable);
}
