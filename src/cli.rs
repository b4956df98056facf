//! What every binary does before its work.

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
    set_arenas(ARENAS);
}

/// Caps malloc's arenas at `n` (glibc's `M_ARENA_MAX`; nothing elsewhere).
/// glibc reads the cap once, when a thread first needs an arena of its
/// own, so it is set before any thread is spawned ([`init`]).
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
/// to the system (glibc's `malloc_trim`; nothing elsewhere). [`init`] keeps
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

/// A figure binary's `main`: [`init`], its flags parsed, its `run`, then (with
/// `--serve`) the web viewer kept up until Ctrl-C. Every binary keeps its own
/// `main`, its `//!` doc and its flags' struct, and hands them here.
pub fn figure_main<A: clap::Parser>(run: impl FnOnce(A) -> anyhow::Result<()>) -> anyhow::Result<()> {
    init();
    run(A::parse())?;
    crate::recording::record::keep_serving();
    Ok(())
}

/// The flags of a Matrix figure binary (Figs. 6, 7, 10): the sweep's, the
/// trainer's and the game's.
#[derive(clap::Args, Debug)]
pub struct MatrixFigureArgs {
    #[command(flatten)]
    sweep: crate::experiments::sweep::SweepArgs,
    #[command(flatten)]
    train: crate::flags::TrainArgs,
    /// The game: agents, numbers, bits and the channel's bit flips
    #[command(flatten)]
    game: crate::flags::MatrixArgs,
}

/// A Matrix figure: the experiment's game with the user's game flags, the
/// shared trainer defaults with the experiment's budget and the user's
/// trainer flags; every (unit, seed) run trained in parallel, recorded and
/// tabled; the outcome printed beside the paper's Table 4.
pub fn run_matrix_figure(
    experiment: crate::experiments::registry::Experiment,
    game: crate::learning::dial::MatrixSetup,
    args: MatrixFigureArgs,
) -> anyhow::Result<()> {
    let mut sweep = args.sweep;
    let setup = args.game.apply(game)?;
    let fig = experiment.figure(std::sync::Arc::new(setup), &mut sweep, &args.train)?;
    let out = crate::sweeps::driver::run_sweep(&fig, &sweep)?;
    crate::sweeps::driver::print_outcome(&fig, &out);
    Ok(())
}
