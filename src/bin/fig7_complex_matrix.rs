//! Paper Figure 7: DIAL on the Complex Matrix game.
//!
//! The paper's claims 2-4 (the book's claims page): STE alone is near the maximum of 5, after about 5k iterations,
//! while the noisy units sit near 2.5 until about 15k; ST-DRU beats DRU and ST-GS beats GS
//! (paper Table 4: DRU 4.600, STE 4.972, GS 4.588, ST-DRU 4.672, ST-GS 4.764).
//! Fig. 8 (`fig8_comm_amplitude`) reads the amplitude columns of this figure's table.
//!
//! The setup (`registry::COMPLEX_MATRIX`): N = 5 agents, M = 256 numbers, 8-bit messages,
//! a perfect channel; (5 units + 2 baselines) x 5 seeds x 100k iterations, in parallel over the cores;
//! `--quick` runs 20k iterations x 2 seeds in about a minute. The book's Results page has our numbers.
//!
//! `cargo run --bin fig7_complex_matrix`, then `rerun recordings/fig7_complex_matrix.rrd`;
//! `cargo run --bin table4` summarises every table in `analysis/data/`.

use clap::Parser;
use dialbits::cli::{figure_main, run_matrix_figure, MatrixFigureArgs};
use dialbits::experiments::registry::{Experiment, COMPLEX_MATRIX};

/// DIAL on the Complex Matrix game (paper Figure 7): DIAL with each discretization unit on the Matrix game
/// (N = 5, M = 256, 8-bit messages). Writes a Rerun recording and a result
/// table (analysis/data/fig7_complex_matrix.csv) and prints the final-10% returns beside the
/// paper's Table 4.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    figure: MatrixFigureArgs,
}

fn main() -> anyhow::Result<()> {
    figure_main(|args: Args| run_matrix_figure(Experiment::ComplexMatrix, COMPLEX_MATRIX, args.figure))
}
