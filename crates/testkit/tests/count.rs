//! The counting allocator counts what a closure allocates, and only that.

use towfleet_testkit::{CountingAllocator, count_allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn counts_allocations_and_reallocations_inside_the_closure_only() {
    let (v, n) = count_allocations(|| vec![1u8, 2, 3]);
    assert_eq!(n, 1, "one allocation for the vec");
    let mut v = v;
    let ((), n) = count_allocations(|| v.extend_from_slice(&[0; 4096]));
    assert_eq!(n, 1, "one reallocation when the vec grows");
    let mut r: Vec<u8> = Vec::with_capacity(64);
    let ((), n) = count_allocations(|| r.extend_from_slice(&[7; 64]));
    assert_eq!(n, 0, "no allocation within the reserved capacity");
    // Outside a counting region nothing is counted.
    let _outside = vec![0u64; 100];
    let ((), n) = count_allocations(|| ());
    assert_eq!(n, 0);
}
