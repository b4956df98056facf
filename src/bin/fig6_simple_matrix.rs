//! Paper Figure 6: DIAL on the Simple Matrix game.
//!
//! The paper's claim 1 (the book's claims page): every unit but GS ends near the maximum return of 3; GS is lowest
//! (paper Table 4: DRU 2.924, STE 2.999, GS 2.685, ST-DRU 2.944, ST-GS 2.906).
//!
//! The setup (`registry::SIMPLE_MATRIX`): N = 3 agents, M = 4 numbers, 2-bit messages,
//! a perfect channel; (5 units + 2 baselines) x 5 seeds x 80k iterations, in parallel over the cores;
//! `--quick` runs 20k iterations x 2 seeds in about a minute. The book's Results page has our numbers.
//!
//! `cargo run --bin fig6_simple_matrix`, then `rerun recordings/fig6_simple_matrix.rrd`;
//! `cargo run --bin table4` summarises every table in `analysis/data/`.

use clap::Parser;
use dialbits::cli::{figure_main, run_matrix_figure, MatrixFigureArgs};
use dialbits::experiments::registry::{Experiment, SIMPLE_MATRIX};

/// DIAL on the Simple Matrix game (paper Figure 6): DIAL with each discretization unit on the Matrix game
/// (N = 3, M = 4, 2-bit messages). Writes a Rerun recording and a result
/// table (analysis/data/fig6_simple_matrix.csv) and prints the final-10% returns beside the
/// paper's Table 4.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    figure: MatrixFigureArgs,
}

fn main() -> anyhow::Result<()> {
    figure_main(|args: Args| run_matrix_figure(Experiment::SimpleMatrix, SIMPLE_MATRIX, args.figure))
}
