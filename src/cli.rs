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
