//! Noise-robustness curves (beyond the paper): the error-correction game
//! (N = 10, M = 2, 3 bits) over flip probabilities p in {0, 0.1, ..., 0.5} and
//! flip counts k in {1, 2}, every unit and baseline, 5 seeds, 20k iterations
//! per run; the final return and the mutual information between the input
//! and a received message against p, with the binary symmetric channel's
//! capacity per bit (1 - H(p)) drawn for reference.
//!
//! Each channel is one sweep (`noise_p<p>_k<k>`), trained from one queue,
//! resumable and shardable like every sweep, under `analysis/noise/` (its own
//! folder, so Table 4 of `analysis/data` stays the paper's). Writes
//! `analysis/noise/noise_sweep.md` and `analysis/noise/figures/noise_sweep.png`.
//! The book's "Beyond the paper" page has our numbers.
//!
//! `cargo run --bin noise_sweep` (about 17 minutes on 2 cores); `--quick` for a look.

use std::sync::Arc;

use anyhow::Context as _;
use clap::Parser;
use dialbits::experiments::registry::{self, Experiment};
use dialbits::experiments::sweep::{Figure, SweepArgs};
use dialbits::flags::TrainArgs;
use dialbits::recording::tables::write_atomic;
use dialbits::sweeps::driver::run_sweeps;
use dialbits::sweeps::noise::{configs, figure, markdown, points, NOISE_SWEEP_ITERATIONS};

/// The error-correction game over the channel's flip probability and flip count (noise-robustness curves).
#[derive(Parser, Debug)]
#[command(version, mut_arg("out_dir", |a| a.default_value("analysis/noise")))]
struct Args {
    #[command(flatten)]
    sweep: SweepArgs,
    #[command(flatten)]
    train: TrainArgs,
    /// Flip probabilities p, comma-separated, each in [0, 1]
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5])]
    probs: Vec<f64>,
    /// Bits flipped per corruption k, comma-separated, each in 1..=bits
    #[arg(long, value_delimiter = ',', default_values_t = vec![1, 2])]
    flips: Vec<usize>,
    /// Bits per message
    #[arg(long, default_value_t = 3)]
    bits: usize,
}

fn run(args: Args) -> anyhow::Result<()> {
    // Config: one error-correction sweep per channel, our budget unless --iterations.
    let e = Experiment::ErrorCorrection;
    if args.sweep.recording.is_some() || args.sweep.viewer.save.is_some() {
        anyhow::bail!("--recording/--save name one file; noise_sweep writes one recording per channel (recordings/noise_p<p>_k<k>.rrd)");
    }
    let base = dialbits::learning::dial::MatrixSetup {
        bits: args.bits,
        ..registry::ERROR_CORRECTION
    };
    base.check()?;
    args.train.check_units(&args.sweep.units)?;
    let channels = configs(&args.probs, &args.flips, args.bits)?;
    let mut planned: Vec<(Figure, SweepArgs)> = Vec::new();
    for c in &channels {
        let mut sweep = args.sweep.clone();
        let mut train = e.train_config(&mut sweep, &args.train);
        if args.train.iterations.is_none() && !sweep.quick {
            train.iterations = NOISE_SWEEP_ITERATIONS;
        }
        // One name per channel for its tables, figures and recording (a binary's lifetime).
        let name: &'static str = Box::leak(c.name().into_boxed_str());
        let title: &'static str =
            Box::leak(format!("Noise sweep: error correction, p = {}, k = {}", c.p, c.k).into_boxed_str());
        let fig = Figure::new(
            name,
            name,
            (title, e.entry().paper_words),
            Arc::new(c.setup(base.clone())),
            train,
            e.entry().protocol_episodes,
        )
        .with_context(|| format!("configuring {name}"))?;
        sweep.check()?;
        planned.push((fig, sweep));
    }

    // Training: every channel's runs from one queue, longest first.
    let pairs: Vec<(&Figure, &SweepArgs)> = planned.iter().map(|(f, s)| (f, s)).collect();
    let outcomes = run_sweeps(&pairs).context("running the noise sweep")?;
    if outcomes.iter().any(|o| o.table_path.is_none()) {
        println!(
            "slice {} done; the summary waits for the other slices (rerun without --shard once all are done)",
            args.sweep.shard
        );
        return Ok(());
    }

    // The outcome: a table and the curves.
    let pts = points(&channels, &outcomes, &args.sweep.units)?;
    let iterations = planned.first().map_or(0, |(f, _)| f.train.iterations);
    let md = markdown(&pts, &base, iterations);
    let out = &args.sweep.out_dir;
    let md_path = out.join("noise_sweep.md");
    write_atomic(&md_path, md.as_bytes())?;
    let png = out.join("figures").join("noise_sweep.png");
    figure(&pts, &args.flips, &args.sweep.units, &png)?;
    print!("{md}");
    println!("written: {}\nfigure: {}", md_path.display(), png.display());
    Ok(())
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(run)
}
