//! Paper Figure 7: DIAL on the Complex Matrix game.
//!
//! Claims 2-4 of the spec: STE alone is near the maximum of 5, after about 5k iterations,
//! while the noisy units sit near 2.5 until about 15k; ST-DRU beats DRU and ST-GS beats GS
//! (paper Table 4: DRU 4.600, STE 4.972, GS 4.588, ST-DRU 4.672, ST-GS 4.764).
//! Fig. 8 (`fig8_comm_amplitude`) reads the amplitude columns of this figure's table.
//!
//! The setup (`registry::COMPLEX_MATRIX`): N = 5 agents, M = 256 numbers, 8-bit messages,
//! a perfect channel; (5 units + 2 baselines) x 5 seeds x 100k iterations, in parallel over the cores;
//! `--quick` runs 20k iterations x 2 seeds in about a minute. The README's "Results" has our numbers.
//!
//! `cargo run --bin fig7_complex_matrix`, then `rerun recordings/fig7_complex_matrix.rrd`;
//! `cargo run --bin table4` summarises every table in `analysis/data/`.

use clap::Parser;
use disco::config::TrainArgs;
use disco::dial::MatrixArgs;
use std::sync::Arc;

use disco::experiment::{print_outcome, run_sweep};
use disco::registry::{self, Experiment};
use disco::sweep::SweepArgs;

/// DIAL on the Complex Matrix game (paper Figure 7): DIAL with each discretization unit on the Matrix game
/// (N = 5, M = 256, 8-bit messages). Writes a Rerun recording and a result
/// table (analysis/data/fig7_complex_matrix.csv) and prints the final-10% returns beside the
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
    let setup = args.game.apply(registry::COMPLEX_MATRIX)?;
    let fig = Experiment::ComplexMatrix.figure(Arc::new(setup), &mut sweep, &args.train)?;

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
