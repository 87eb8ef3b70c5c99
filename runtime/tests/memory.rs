//! `keep_freed_memory`: a block built, dropped and built again comes back
//! from the heap without page faults (glibc's default unmaps a block this
//! large when it is freed, and every page faults in again).

/// Minor page faults of this process so far.
fn minor_faults() -> i64 {
    // SAFETY: getrusage fills the struct it is given.
    unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut u);
        u.ru_minflt
    }
}

/// Builds and touches 8 MiB; returns the page faults that took.
fn touch_8_mib() -> i64 {
    let before = minor_faults();
    let v = vec![1u8; 8 << 20];
    std::hint::black_box(&v);
    let after = minor_faults();
    drop(v);
    after - before
}

#[test]
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn memory_freed_is_reused_without_page_faults() {
    mission_runtime::engine::memory::keep_freed_memory();
    let first = touch_8_mib();
    let again = touch_8_mib();
    // The first time faults each of its 2,048 pages in; the second reuses
    // them (allow for a few from the test harness's own threads).
    assert!(first > 1_000, "first build: {first} faults");
    assert!(again < 200, "second build: {again} faults (the first took {first})");
}
