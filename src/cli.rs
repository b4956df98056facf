//! What every binary does before its work.

/// Restores the default SIGPIPE action, so that `fig2_dru_response | head` ends
/// quietly when `head` closes the pipe, as command-line tools do, instead of
/// panicking on a failed write to stdout; and sets up malloc
/// ([`crate::memory::configure`]).
pub fn init() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to its default at program start, before
    // any thread is spawned, is async-signal-safe and touches no Rust state.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    crate::memory::configure();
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
