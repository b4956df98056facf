//! Paper Figure 9: DIAL on the MPE speaker-listener scenario.
//!
//! The paper's claim 5 (the book's claims page): STE is worst; GS and DRU are best; all pass a first
//! plateau near -40 (paper Table 4: DRU -22.330, STE -32.224, GS -21.533,
//! ST-DRU -29.966, ST-GS -24.211). Scale from the reference environment: a
//! listener heading for the goal scores about -12, one parking at the landmarks'
//! centroid about -29.
//!
//! The setup (`registry::SPEAKER_LISTENER`): 3-bit messages from the speaker's
//! C-Net to the listener's A-Net, v3 physics, DQN with replay and soft target
//! updates; (5 units + 2 baselines) x 5 seeds x 20k iterations (one environment step and one
//! update each), 10 evaluation episodes every 50 iterations. The recording draws
//! the listener's path in evaluation episodes.
//!
//! `cargo run --bin fig9_speaker_listener`, then
//! `rerun recordings/fig9_speaker_listener.rrd`.

use clap::Parser;
use dialbits::environments::Integration;
use dialbits::flags::TrainArgs;
use std::sync::Arc;

use dialbits::experiments::registry::{self, Experiment};
use dialbits::experiments::sweep::SweepArgs;
use dialbits::sweeps::driver::{print_outcome, run_sweep};

/// DIAL on the speaker-listener scenario (paper Figure 9): the speaker tells the
/// listener which landmark is the goal through a 3-bit discrete channel. Writes a
/// Rerun recording and a result table (analysis/data/fig9_speaker_listener.csv)
/// and prints the final-10% returns beside the paper's Table 4.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    sweep: SweepArgs,
    #[command(flatten)]
    train: TrainArgs,
    /// Bits per message [default: 3]
    #[arg(long)]
    bits: Option<usize>,
    /// Physics integration order of the reference: v3 (the paper's era) or v4
    #[arg(long, value_parser = dialbits::flags::choice::<Integration>(Integration::ALL.iter().map(|i| i.name())))]
    integration: Option<Integration>,
}

fn run(args: Args) -> anyhow::Result<()> {
    // Config: the experiment, the shared trainer defaults with this figure's
    // budget and evaluation protocol, then the user's flags.
    let mut sweep = args.sweep.clone();
    let mut setup = registry::SPEAKER_LISTENER;
    if let Some(b) = args.bits {
        setup.bits = b;
    }
    if let Some(i) = args.integration {
        setup.integration = i;
    }
    let fig = Experiment::SpeakerListener.figure(Arc::new(setup), &mut sweep, &args.train)?;

    // Training, recording and tables: every (unit, seed) run in parallel.
    let out = run_sweep(&fig, &sweep)?;

    print_outcome(&fig, &out);
    Ok(())
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(run)
}
