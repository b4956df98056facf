//! Paper Figure 5: response histograms of the straight-through Gumbel-Softmax.
//!
//! Claim 8 of the spec: the histograms look as the figure's description says.
//! Expected (sigma = 2, tau = 1, 10 bins of [0, 1]): a Bernoulli(sigmoid(x)) sample in both modes: 52.5% at +-0.1, 88% at +-2.
//! Runs in well under a second.
//!
//! `cargo run --release --bin fig5_st_gs_response`, then `rerun recordings/fig5_st_gs_response.rrd`.

use clap::Parser;
use disco::discretize::UnitKind;
use disco::response::{run_figure, ResponseArgs, ResponseFigure};

/// The paper's description of Figure 5.
const PAPER_WORDS: &str = "The figure shows four histograms. On each histogram, we see the output of the Gumbel Softmax adapted with a Straight Through Estimator for 10000 times a positive input and 10000 times a negative input. On the left we see the output when the Gumbel Softmax adapted with a Straight Through Estimator is in training mode and on the right we see the output when the Gumbel Softmax adapted with a Straight Through Estimator is in evaluation mode. The top left histogram shows the outputs of the Gumbel Softmax adapted with a Straight Through Estimator in train mode for an input of plus and minus 0.1. We see that around 50% of both the negative and positive input values results in an output of 0 and the remaining cases result in an output of 1. On the bottom left histogram we see the outputs for an input of plus and minus 2.0. Here, around 85% of the negative inputs result in an output of 0, the remaining cases resulting in an output of 1. Similarly, around 85% of the positive inputs result in an output of 1, the remaining cases resulting in an output of 0. On the right two histograms we see the output when the Gumbel Softmax adapted with a Straight Through Estimator is in evaluation mode. For both the input of 0.1 and the input of 2.0 we see the same results as for the Gumbel Softmax adapted with a Straight Through Estimator in train mode.";

/// response histograms of the straight-through Gumbel-Softmax (paper Figure 5): 10,000 outputs at x = +-0.1 and +-2.0, in training
/// and evaluation mode, as histograms in a Rerun recording and a printed table.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    response: ResponseArgs,
}

fn run(args: Args) -> anyhow::Result<()> {
    let fig = ResponseFigure {
        binary: "fig5_st_gs_response",
        unit: UnitKind::StGs,
        title: "Figure 5: response histograms of the straight-through Gumbel-Softmax",
        paper_words: PAPER_WORDS,
    };
    run_figure(&fig, &args.response)?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    disco::cli::init();
    run(Args::parse())
}
