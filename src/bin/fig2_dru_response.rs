//! Paper Figure 2: response histograms of the DRU.
//!
//! The paper's claim 8 (the book's claims page): the histograms look as the figure's description says.
//! Expected (sigma = 2, tau = 1, 10 bins of [0, 1]): in training, sigmoid(x + n) spreads over (0, 1) with about 12-15% in each end bin at x = +-0.1 and about 46% in the end bin on the input's side at x = +-2; in evaluation, H(x) exactly.
//! Runs in well under a second.
//!
//! `cargo run --bin fig2_dru_response`, then `rerun recordings/fig2_dru_response.rrd`.

use clap::Parser;
use dialbits::reports::response::{run_figure, ResponseArgs};

/// response histograms of the DRU (paper Figure 2): 10,000 outputs at x = +-0.1 and +-2.0, in training
/// and evaluation mode, as histograms in a Rerun recording and a printed table.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    response: ResponseArgs,
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(|args: Args| {
        run_figure(&dialbits::experiments::registry::FIG2, &args.response)?;
        Ok(())
    })
}
