//! Where memory comes from (glibc's malloc; nothing elsewhere): set up once
//! before any thread is spawned ([`configure`]), and handed back to the
//! system between a sweep's stages ([`release_freed_memory`]). Results do not
//! depend on any of it.

/// Arrays up to this size come from malloc's heap, not from a fresh `mmap` each.
pub const MMAP_THRESHOLD: usize = 64 << 20;
/// Freed memory at the heap's top is kept until there is this much of it.
pub const TRIM_THRESHOLD: usize = 256 << 20;
/// malloc's arenas (glibc makes one per thread, up to 8 per core, each
/// keeping its own freed memory): one, so that what polars' and Rerun's
/// threads free is reused by the next reader instead of staying resident in
/// an arena of its own. Measured from the published runs (`reproduce
/// --threads 1`): 20 seeds peak at 1.87x the memory of 5 with glibc's
/// default, 1.32x with three arenas, 1.13-1.19x with one. Training does not
/// slow down measurably: four 20k-iteration Complex Matrix runs on two
/// threads took 9.12 s (one arena) against 9.62 s (glibc's 16), the means of
/// six alternated pairs within the clock's drift.
pub const ARENAS: usize = 1;

/// Keeps freed memory for reuse: an evaluation's arrays of a few hundred KB
/// (the Complex Matrix's communication metrics push 2,048 rows through the
/// A-Net) were mapped afresh and page-faulted in on every call, 35-45% of the
/// metrics' time; and caps the arenas at [`ARENAS`]. Called at program start
/// ([`crate::cli::init`]), before any thread is spawned.
pub fn configure() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes glibc's allocation thresholds; called at
    // program start, before any thread is spawned.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD as libc::c_int);
        libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD as libc::c_int);
    }
    set_arenas(ARENAS);
}

/// Caps malloc's arenas at `n` (glibc's `M_ARENA_MAX`; nothing elsewhere).
/// glibc reads the cap once, when a thread first needs an arena of its
/// own, so it is set before any thread is spawned ([`configure`]).
fn set_arenas(n: usize) {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes glibc's arena cap; called at program start,
    // before any thread is spawned.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, n.max(1) as libc::c_int);
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    let _ = n;
}

/// Hands the memory that malloc keeps free (in every arena, any size) back
/// to the system (glibc's `malloc_trim`; nothing elsewhere). [`configure`] keeps
/// freed memory for reuse, which a training step wants; a sweep calls this
/// between stages (after a figure's outputs are written), so that a stage's
/// freed frames and buffers, which grow with the seed count, do not stay
/// resident through the next. Results do not depend on it.
pub fn release_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns free pages of malloc's arenas to the
    // system; it is thread-safe and changes no allocation in use.
    unsafe {
        libc::malloc_trim(0);
    }
}
