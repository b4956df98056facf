//! Paper Figure 10: error correction over a noisy channel.
//!
//! The paper's claim 6 (the book's claims page): STE fails (about 5 of 10), the other four reach about 9.9
//! (paper Table 4: DRU 9.904, STE 5.140, GS 9.892, ST-DRU 9.906, ST-GS 9.842).
//! The trained networks are saved for `fig11_confusion_matrices`.
//!
//! The setup (`registry::ERROR_CORRECTION`): N = 10 agents, M = 2 numbers, 3-bit messages,
//! each message copy corrupted with probability 1/2 by one flipped bit (in training and evaluation); (5 units + 2 baselines) x 5 seeds x 50k iterations, in parallel over the cores;
//! `--quick` runs 10k iterations x 2 seeds in about a minute. The book's Results page has our numbers.
//!
//! `cargo run --bin fig10_error_correction`, then `rerun recordings/fig10_error_correction.rrd`;
//! `cargo run --bin table4` summarises every table in `analysis/data/`.

use clap::Parser;
use dialbits::cli::{figure_main, run_matrix_figure, MatrixFigureArgs};
use dialbits::experiments::registry::{Experiment, ERROR_CORRECTION};

/// error correction over a noisy channel (paper Figure 10): DIAL with each discretization unit on the Matrix game
/// (N = 10, M = 2, 3-bit messages, half the copies with one bit flipped). Writes a Rerun recording and a result
/// table (analysis/data/fig10_error_correction.csv) and prints the final-10% returns beside the
/// paper's Table 4.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    figure: MatrixFigureArgs,
}

fn main() -> anyhow::Result<()> {
    figure_main(|args: Args| run_matrix_figure(Experiment::ErrorCorrection, ERROR_CORRECTION, args.figure))
}
