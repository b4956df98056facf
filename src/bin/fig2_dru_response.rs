//! Paper Figure 2: response histograms of the DRU.
//!
//! Claim 8 of the spec: the histograms look as the figure's description says.
//! Expected (sigma = 2, tau = 1, 10 bins of [0, 1]): in training, sigmoid(x + n) spreads over (0, 1) with about 12-15% in each end bin at x = +-0.1 and about 46% in the end bin on the input's side at x = +-2; in evaluation, H(x) exactly.
//! Runs in well under a second.
//!
//! `cargo run --release --bin fig2_dru_response`, then `rerun recordings/fig2_dru_response.rrd`.

use clap::Parser;
use disco::discretize::UnitKind;
use disco::response::{run_figure, ResponseArgs, ResponseFigure};

/// The paper's description of Figure 2.
const PAPER_WORDS: &str = "The figure shows four histograms. On each histogram, we see the output of the Discretize Regularize Unit for 10000 times a positive input and 10000 times a negative input. On the left we see the output when the Discretize Regularize Unit is in training mode and on the right we see the output when the Discretize Regularize Unit is in evaluation mode. The top left histogram shows the outputs of the Discretize Regularize Unit in train mode for an input of plus and minus 0.1. We see that the outputs for the positive and negative input overlaps a lot. We see that a little over 25% of the outputs of both the positive and negative inputs results in an output of 0 and 1. The other inputs are resulting in outputs between 0 and 1 with almost the same number of cases for each output value but slightly more cases towards 0 and 1. On the histogram on the bottom left we see the outputs of the Discretize Regularize Unit for an input of plus and minus 2.0. We see that there is a lot less overlap between the positive and negative input. Around 60% of the cases of the negative input results in an output of 0 and around 60% of the cases of the positive input results in an output of 1. The remaining cases result in an output between 0 and 1 with the outputs of the positive and negative input still overlapping. On the top and bottom right histograms we see the output of the Discretize Regularize Unit in evaluation mode for an input of plus and minus 0.1 and plus or minus 2.0 respectively. Here, we see that all of the negative inputs result in an output of 0 and all of the positive outputs result in an output of 1.";

/// response histograms of the DRU (paper Figure 2): 10,000 outputs at x = +-0.1 and +-2.0, in training
/// and evaluation mode, as histograms in a Rerun recording and a printed table.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    response: ResponseArgs,
}

fn run(args: Args) -> anyhow::Result<()> {
    let fig = ResponseFigure {
        binary: "fig2_dru_response",
        unit: UnitKind::Dru,
        title: "Figure 2: response histograms of the DRU",
        paper_words: PAPER_WORDS,
    };
    run_figure(&fig, &args.response)?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    disco::cli::init();
    run(Args::parse())
}
