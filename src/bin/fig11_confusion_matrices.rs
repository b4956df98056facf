//! Paper Figure 11: the protocols the agents invent for the noisy channel.
//!
//! The paper's claim 7 (the book's claims page): DRU and ST-DRU map each input to messages that never
//! overlap after a bit flip; STE sends the same message for both inputs; GS and
//! ST-GS overlap in under 1% of the received messages.
//!
//! For each unit, the protocol of the error-correction game (N = 10, M = 2, 3 bits,
//! p = 1/2, one flip) as two matrices of input number x message, counted over
//! `--messages` evaluation messages: as sent (before errors) and as received (after
//! errors), with the share of received messages that could have come from either
//! input (the overlap). It loads the networks `fig10_error_correction` saved
//! (`analysis/data/networks/fig10_error_correction/<unit>-seed<k>.json`), or
//! trains its own runs when they are missing.
//!
//! `cargo run --bin fig11_confusion_matrices`, then
//! `rerun recordings/fig11_confusion_matrices.rrd`.

use std::path::PathBuf;

use clap::Parser;
use dialbits::communication::units::UnitKind;
use dialbits::flags::TrainArgs;
use dialbits::reports::figures::{confusion_matrices, ProtocolArgs};

/// The learned protocols of the error-correction game (paper Figure 11): input
/// number x message, before and after the channel's bit flips, per unit.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Units to show, comma-separated
    #[arg(long, value_delimiter = ',', value_parser = dialbits::flags::unit_choice(), default_values_t = UnitKind::ALL.to_vec())]
    units: Vec<UnitKind>,
    /// Which seed's networks to show (0-based seed index of fig10's sweep)
    #[arg(long, default_value_t = 0)]
    seed_index: usize,
    /// Evaluation messages to count (sent messages; each reaches N - 1 receivers)
    #[arg(long, default_value_t = 10_000)]
    messages: usize,
    /// Base seed (as fig10's) for the runs trained here when no saved networks exist
    #[arg(long, default_value_t = 0)]
    base_seed: u64,
    /// Folder of results (`<out>/data/networks/...`) and of `fig11_protocols.md`
    #[arg(long, default_value = "analysis")]
    out_dir: PathBuf,
    /// Where to write the recording [default: recordings/fig11_confusion_matrices.rrd]
    #[arg(long)]
    recording: Option<PathBuf>,
    #[command(flatten)]
    train: TrainArgs,
    /// Rerun's own options: send the protocols to a viewer instead of a file
    #[command(flatten)]
    viewer: dialbits::flags::ViewerArgs,
}

fn run(args: Args) -> anyhow::Result<()> {
    let recording = args
        .viewer
        .file(args.recording.as_deref())?
        .unwrap_or_else(|| dialbits::recording::record::default_path("fig11_confusion_matrices"));
    let summary = confusion_matrices(&ProtocolArgs {
        units: args.units,
        seed_index: args.seed_index,
        messages: args.messages,
        base_seed: args.base_seed,
        out_dir: args.out_dir.clone(),
        recording: Some(recording.clone()),
        train: args.train,
        viewer: args.viewer.clone(),
    })?;
    print!("{summary}");
    println!("written: {}", args.out_dir.join("fig11_protocols.md").display());
    println!(
        "figure: {}",
        args.out_dir
            .join("figures")
            .join("fig11_confusion_matrices.png")
            .display()
    );
    if args.viewer.live().is_none() {
        println!("recording: {}", recording.display());
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(run)
}
