//! Paper Figure 3: response histograms of the Gumbel-Softmax.
//!
//! Claim 8 of the spec: the histograms look as the figure's description says.
//! Expected (sigma = 2, tau = 1, 10 bins of [0, 1]): in training, uniform on (0, 1) at x = +-0.1 and about 45% in the end bin on the input's side at x = +-2; in evaluation, a Bernoulli(sigmoid(x)) sample: 52.5% / 47.5% at +-0.1, 88% / 12% at +-2.
//! Runs in well under a second.
//!
//! `cargo run --release --bin fig3_gs_response`, then `rerun recordings/fig3_gs_response.rrd`.

use clap::Parser;
use disco::discretize::UnitKind;
use disco::response::{run_figure, ResponseArgs, ResponseFigure};

/// The paper's description of Figure 3.
const PAPER_WORDS: &str = "The figure shows four histograms. On each histogram, we see the output of the Gumbel Softmax for 10000 times a positive input and 10000 times a negative input. On the left we see the output when the Gumbel Softmax is in training mode and on the right we see the output when the Gumbel Softmax is in evaluation mode. The top left histogram shows the outputs of the Gumbel Softmax in train mode for an input of plus and minus 0.1. We see that the outputs for both the positive and negative inputs are uniformly distributed between 0 and 1. On the histogram on the bottom left we see the outputs of the Gumbel Softmax for an input of plus and minus 2.0. We see that for the negative inputs a little less than 50% of the inputs results in an output of 0. The remaining inputs have fewer cases the more the output approaches 1. For the positive inputs we see the same but mirrored around 0.5. A little less than 50% of the cases results in an output of 1 with the remaining cases resulting in an output between 0 and 1. The amount of cases decreases towards a value of 0. On the top and bottom right histograms we see the output of the Gumbel Softmax in evaluation mode. The top histogram shows the outputs for an input of plus or minus 0.1. We see that approximately 50% of both the positive and negative inputs results in an output of 0 and the other 50% results in an output of 1. In the bottom histogram we see the outputs for an input of plus or minus 2.0. We see that over 80% of the negative inputs results in an output of 0, the remaining cases resulting in an output of 1. For the positive inputs we see that over 80% of inputs results in an output of 1, the remaining cases resulting in an output of 0.";

/// response histograms of the Gumbel-Softmax (paper Figure 3): 10,000 outputs at x = +-0.1 and +-2.0, in training
/// and evaluation mode, as histograms in a Rerun recording and a printed table.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    response: ResponseArgs,
}

fn run(args: Args) -> anyhow::Result<()> {
    let fig = ResponseFigure {
        binary: "fig3_gs_response",
        unit: UnitKind::Gs,
        title: "Figure 3: response histograms of the Gumbel-Softmax",
        paper_words: PAPER_WORDS,
    };
    run_figure(&fig, &args.response)?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    disco::cli::init();
    run(Args::parse())
}
