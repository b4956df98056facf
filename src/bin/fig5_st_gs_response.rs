//! Paper Figure 5: response histograms of the straight-through Gumbel-Softmax.
//!
//! The paper's claim 8 (the book's claims page): the histograms look as the figure's description says.
//! Expected (sigma = 2, tau = 1, 10 bins of [0, 1]): a Bernoulli(sigmoid(x)) sample in both modes: 52.5% at +-0.1, 88% at +-2.
//! Runs in well under a second.
//!
//! `cargo run --bin fig5_st_gs_response`, then `rerun recordings/fig5_st_gs_response.rrd`.

use clap::Parser;
use dialbits::reports::response::{run_figure, ResponseArgs};

/// response histograms of the straight-through Gumbel-Softmax (paper Figure 5): 10,000 outputs at x = +-0.1 and +-2.0, in training
/// and evaluation mode, as histograms in a Rerun recording and a printed table.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    response: ResponseArgs,
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(|args: Args| {
        run_figure(&dialbits::experiments::registry::FIG5, &args.response)?;
        Ok(())
    })
}
