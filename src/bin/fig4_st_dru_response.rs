//! Paper Figure 4: response histograms of the straight-through DRU.
//!
//! The paper's claim 8 (the book's claims page): the histograms look as the figure's description says.
//! Expected (sigma = 2, tau = 1, 10 bins of [0, 1]): in training, a Bernoulli(Phi(x / 2)) sample: 52% at +-0.1, 84% at +-2; in evaluation, H(x) exactly.
//! Runs in well under a second.
//!
//! `cargo run --bin fig4_st_dru_response`, then `rerun recordings/fig4_st_dru_response.rrd`.

use clap::Parser;
use dialbits::reports::response::{run_figure, ResponseArgs};

/// response histograms of the straight-through DRU (paper Figure 4): 10,000 outputs at x = +-0.1 and +-2.0, in training
/// and evaluation mode, as histograms in a Rerun recording and a printed table.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    response: ResponseArgs,
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(|args: Args| {
        run_figure(&dialbits::experiments::registry::FIG4, &args.response)?;
        Ok(())
    })
}
