//! Paper Figure 8: the communication amplitude in the Complex Matrix game.
//!
//! The paper's claim 4 (the book's claims page): STE's amplitude (mean |x| of the C-Net's output) stays
//! below 0.5; DRU and GS approach 1.8; ST-DRU and ST-GS exceed 2.0. Smoothed per
//! iteration by an EWMA with alpha = 5e-5, as the paper.
//!
//! Reuses `analysis/data/fig7_complex_matrix.csv` when it exists (its
//! `comm_amplitude_ewma` column); otherwise runs the Complex Matrix sweep first,
//! with the same flags as `fig7_complex_matrix`.
//!
//! `cargo run --bin fig8_comm_amplitude`, then
//! `rerun recordings/fig8_comm_amplitude.rrd`.

use clap::Parser;
use dialbits::experiments::registry::Experiment;
use dialbits::experiments::sweep::SweepArgs;
use dialbits::flags::TrainArgs;
use dialbits::reports::figures::comm_amplitude;
use dialbits::sweeps::driver::run_sweep;

/// Communication amplitude in the Complex Matrix game (paper Figure 8): mean |x| of
/// the C-Net's output over training, EWMA-smoothed, mean over seeds per unit.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Re-run the Complex Matrix sweep even if its table exists
    #[arg(long)]
    rerun: bool,
    #[command(flatten)]
    sweep: SweepArgs,
    #[command(flatten)]
    train: TrainArgs,
}

fn run(args: Args) -> anyhow::Result<()> {
    let experiment = Experiment::ComplexMatrix;
    let table = args
        .sweep
        .out_dir
        .join("data")
        .join(format!("{}.csv", experiment.entry().binary));
    if args.rerun || !table.exists() {
        println!("no {} yet: running the Complex Matrix sweep first", table.display());
        let mut sweep = args.sweep.clone();
        // The sweep's own recording goes where fig7's would.
        sweep.recording = None;
        let fig = experiment.figure(experiment.task(), &mut sweep, &args.train)?;
        run_sweep(&fig, &sweep)?;
    }

    let viewer = &args.sweep.viewer;
    let path = viewer
        .file(args.sweep.recording.as_deref())?
        .unwrap_or_else(|| dialbits::recording::record::default_path("fig8_comm_amplitude"));
    let figures = args.sweep.out_dir.join("figures");
    let outcome = comm_amplitude(&table, Some((viewer, &path)), &figures)?;
    print!("{outcome}");
    if viewer.live().is_none() {
        println!("recording: {}", path.display());
    }
    println!("figure: {}", figures.join("fig8_comm_amplitude.png").display());
    Ok(())
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(run)
}
