//! Without `#[global_allocator]`, counting refuses to report a (meaningless) zero.

#[test]
#[should_panic(expected = "not the global allocator")]
fn counting_without_the_allocator_installed_panics() {
    let _ = towfleet_testkit::count_allocations(|| Vec::<u8>::with_capacity(8));
}
