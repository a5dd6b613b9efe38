//! The process's allocator settings (glibc only; elsewhere nothing changes).
//!
//! glibc serves blocks above its mmap threshold with fresh `mmap`s and returns
//! the heap's top to the system above its trim threshold, so a loop that frees
//! and reallocates multi-megabyte arrays, as MADDPG's `[1024, O]` minibatches
//! are, takes page faults on every pass. Measured on 40 MADDPG episodes
//! (docs/PERFORMANCE.md): system time 2.8 s → 0.03 s; with the leaner gather,
//! ≈ 19 % less CPU in all. Values are
//! unaffected: where memory comes from changes no arithmetic.

/// Largest block served by `mmap` (glibc's maximum, 32 MiB on 64-bit).
pub const MMAP_THRESHOLD: i32 = 32 << 20;
/// Free memory kept at the heap's top before it is returned (1 GiB).
pub const TRIM_THRESHOLD: i32 = 1 << 30;

/// Keeps freed memory for reuse instead of returning it to the system
/// ([`MMAP_THRESHOLD`], [`TRIM_THRESHOLD`]). Call once, before any work.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters; called before any threads start.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD);
        libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD);
    }
}
