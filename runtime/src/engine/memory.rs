//! The allocator's behaviour in a long-running executor.
//!
//! glibc's `malloc` hands large blocks back to the kernel when they are
//! freed (blocks over its mmap threshold are unmapped, and the heap's top
//! is trimmed), so a loop that builds and drops the same large structures,
//! such as loading a mission, page-faults fresh, zeroed memory in again
//! every time: in a profile of loading a 1,000-state mission about a
//! tenth of the time was page faults. (A transition allocates nothing, so
//! it gains nothing.) A real-time executor keeps what it has touched.

/// Makes glibc's `malloc` keep freed memory for reuse: no trimming of the
/// heap and no `mmap` for blocks under 64 MiB, so the process's steady
/// state touches no new pages. The peak heap stays mapped until exit.
/// Called first thing by the `mission` binary (and so by its skill hosts);
/// a no-op off glibc.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; it is called before
    // any other thread exists.
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 64 << 20);
    }
}
