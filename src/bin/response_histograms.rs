//! Response histograms for any unit, including the STE, which the paper describes
//! but does not plot (its training output is H(x), like the DRU in evaluation).
//!
//! `cargo run --bin response_histograms -- --unit ste`, then
//! `rerun recordings/response_ste.rrd`.

use clap::Parser;
use dialbits::communication::units::UnitKind;
use dialbits::reports::response::{run_figure, ResponseArgs, ResponseFigure};

/// Response histograms of one discretization unit: 10,000 outputs at x = +-0.1 and
/// +-2.0, in training and evaluation mode (as the paper's Figs. 2-5).
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// The unit
    #[arg(long, value_parser = dialbits::flags::unit_choice(), default_value_t = UnitKind::Ste)]
    unit: UnitKind,
    #[command(flatten)]
    response: ResponseArgs,
}

fn run(args: Args) -> anyhow::Result<()> {
    // The output's name, `response_<unit>` (leaked: one name for the process's life).
    let binary: &'static str = Box::leak(format!("response_{}", args.unit.name()).into_boxed_str());
    let fig = ResponseFigure {
        binary,
        unit: args.unit,
        title: "Response histograms",
        paper_words: "",
    };
    run_figure(&fig, &args.response)?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(run)
}
