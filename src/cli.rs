//! What every binary does before its work.

/// Arrays up to this size come from malloc's heap, not from a fresh `mmap` each.
pub const MMAP_THRESHOLD: usize = 64 << 20;
/// Freed memory at the heap's top is kept until there is this much of it.
pub const TRIM_THRESHOLD: usize = 256 << 20;

/// Restores the default SIGPIPE action, so that `fig2_dru_response | head` ends
/// quietly when `head` closes the pipe, as command-line tools do, instead of
/// panicking on a failed write to stdout; and keeps freed memory for reuse
/// (glibc): an evaluation's arrays of a few hundred KB (the Complex Matrix's
/// communication metrics push 2,048 rows through the A-Net) were mapped afresh
/// and page-faulted in on every call, 35-45% of the metrics' time. Results do
/// not depend on it; only where memory comes from.
pub fn init() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to its default at program start, before
    // any thread is spawned, is async-signal-safe and touches no Rust state.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes glibc's allocation thresholds; called at
    // program start, before any thread is spawned.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD as libc::c_int);
        libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD as libc::c_int);
    }
}
