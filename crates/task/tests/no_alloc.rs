//! Evaluating and composing a per-vehicle stack allocates nothing, for every method, proven
//! with a counting global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Vector2;
use towfleet_task::{
    BarrierParams, ComposeOptions, FormationTask, Method, ObstacleTask, PinvOptions,
    SeparationTask, TargetTask, Task, TaskContext, compose, pseudo_inverse,
};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts calls.
#[allow(
    unsafe_code,
    reason = "a counting global allocator is the only way to observe allocations"
)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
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
    let before = ALLOCATIONS.load(Ordering::SeqCst);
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
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(sum.iter().all(|x| x.is_finite()));
    assert_eq!(after - before, 0, "allocations during 1000 evaluations");
}
