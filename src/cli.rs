//! What every binary does before its work.

/// Restores the default SIGPIPE action, so that `fig2_dru_response | head` ends
/// quietly when `head` closes the pipe, as command-line tools do, instead of
/// panicking on a failed write to stdout.
pub fn init() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to its default at program start, before
    // any thread is spawned, is async-signal-safe and touches no Rust state.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
