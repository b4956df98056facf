//! Paper Figure 6: DIAL on the Simple Matrix game.
//!
//! Claim 1 of the spec: every unit but GS ends near the maximum return of 3; GS is lowest
//! (paper Table 4: DRU 2.924, STE 2.999, GS 2.685, ST-DRU 2.944, ST-GS 2.906).
//!
//! The setup (`registry::SIMPLE_MATRIX`): N = 3 agents, M = 4 numbers, 2-bit messages,
//! a perfect channel; (5 units + 2 baselines) x 5 seeds x 80k iterations, in parallel over the cores;
//! `--quick` runs 20k iterations x 2 seeds in about a minute. The README's "Results" has our numbers.
//!
//! `cargo run --bin fig6_simple_matrix`, then `rerun recordings/fig6_simple_matrix.rrd`;
//! `cargo run --bin table4` summarises every table in `analysis/data/`.

use clap::Parser;
use disco::config::TrainArgs;
use disco::dial::MatrixArgs;
use std::sync::Arc;

use disco::experiment::{print_outcome, run_sweep};
use disco::registry::{self, Experiment};
use disco::sweep::SweepArgs;

/// DIAL on the Simple Matrix game (paper Figure 6): DIAL with each discretization unit on the Matrix game
/// (N = 3, M = 4, 2-bit messages). Writes a Rerun recording and a result
/// table (analysis/data/fig6_simple_matrix.csv) and prints the final-10% returns beside the
/// paper's Table 4.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    sweep: SweepArgs,
    #[command(flatten)]
    train: TrainArgs,
    /// The game: agents, numbers, bits and the channel's bit flips
    #[command(flatten)]
    game: MatrixArgs,
}

fn run(args: Args) -> anyhow::Result<()> {
    // Config: the experiment, the shared trainer defaults with this figure's
    // budget, then the user's flags.
    let mut sweep = args.sweep.clone();
    let setup = args.game.apply(registry::SIMPLE_MATRIX)?;
    let fig = Experiment::SimpleMatrix.figure(Arc::new(setup), &mut sweep, &args.train)?;

    // Training, recording and tables: every (unit, seed) run in parallel.
    let out = run_sweep(&fig, &sweep)?;

    print_outcome(&fig, &out);
    Ok(())
}

fn main() -> anyhow::Result<()> {
    disco::cli::init();
    run(Args::parse())?;
    // With --serve, the web viewer stays up until Ctrl-C.
    disco::record::keep_serving();
    Ok(())
}
