//! DIAL's own benchmark: the Switch Riddle (Foerster et al. 2016), for all
//! five discretization units and both baselines.
//!
//! n prisoners, one of them in the room each day for 4n - 6 days; the one in
//! the room sends one bit to tomorrow's, and may Tell that everyone has been
//! in (+1 if true, -1 if not). Recurrent agents share one network (two GRU
//! layers of 128), trained with DIAL's settings (its paper's: RMSProp
//! 5e-4, epsilon 0.05, gamma 1, components clipped at 10, the target copied
//! every 100 iterations of 32 episodes). Returns are normalised by the oracle.
//!
//! What to expect (DIAL's paper and its PyTorch port): with DRU (DIAL's unit) and n = 3, a normalised
//! score near 1 within 5k iterations (the PyTorch port: 0.9 by 300, 1.0 from
//! about 1,200); without communication about 0.71-0.73. The book's Switch
//! Riddle page has our numbers. The recording logs every evaluation, the
//! messages, and each run's decision table (day x visit x incoming bit x
//! action -> message counts); the table is printed and compared with the
//! paper's n = 3 protocol in `analysis/<binary>_protocols.md`.
//!
//! `cargo run --bin switch_riddle` (n = 3: 9 methods x 5 seeds x 5k
//! iterations), `--agents 4` (40k iterations, written as `switch_riddle_4`),
//! `--quick` for a look in a few minutes.

use std::sync::Arc;

use anyhow::Context;
use clap::Parser;
use dialbits::experiments::registry::{self, Experiment};
use dialbits::experiments::sweep::SweepArgs;
use dialbits::flags::TrainArgs;
use dialbits::learning::dial::SwitchSetup;
use dialbits::reports::figures::switch_protocols;
use dialbits::sweeps::driver::{print_outcome, run_sweep};

/// DIAL on the Switch Riddle: n prisoners, a one-bit switch from the prisoner
/// in the room to the next day's, recurrent agents sharing one network. Every
/// unit and baseline trains with DIAL's own settings (the defaults below marked
/// "switch riddle"); returns are normalised by the oracle (1 = as good as
/// knowing when everyone has been in). Writes a Rerun recording, a result
/// table (analysis/data/switch_riddle.csv), a PNG, and the learned protocols
/// beside the paper's (analysis/switch_riddle_protocols.md).
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    sweep: SweepArgs,
    #[command(flatten)]
    train: TrainArgs,
    /// Prisoners: 3 (6 days, 5k iterations) or 4 (10 days, 40k iterations, tables named switch_riddle_4)
    #[arg(long, default_value_t = 3)]
    agents: usize,
    /// Bits per message: the switch is one bit, so any other value is an error [default: 1]
    #[arg(long)]
    bits: Option<usize>,
}

fn run(args: Args) -> anyhow::Result<()> {
    // Config: the experiment of this many prisoners, DIAL's settings, then the user's flags.
    let mut sweep = args.sweep.clone();
    let (experiment, mut setup): (Experiment, SwitchSetup) = match args.agents {
        3 => (Experiment::SwitchRiddle, registry::SWITCH_RIDDLE_3),
        4 => (Experiment::SwitchRiddle4, registry::SWITCH_RIDDLE_4),
        n => {
            let mut s = registry::SWITCH_RIDDLE_3;
            s.agents = n;
            s.check().context("--agents")?;
            anyhow::bail!(
                "--agents {n}: this figure runs the paper's n = 3 or n = 4 (the environment itself takes any n >= 3)"
            )
        }
    };
    if let Some(b) = args.bits {
        setup.bits = b;
    }
    let fig = experiment.figure(Arc::new(setup.clone()), &mut sweep, &args.train)?;

    // Training, recording and tables: every (unit, seed) run in parallel.
    let out = run_sweep(&fig, &sweep)?;
    print_outcome(&fig, &out);

    // The learned protocols, beside the paper's for n = 3.
    if out.table_path.is_some() {
        let path = sweep.out_dir.join(format!("{}_protocols.md", fig.binary));
        let md = switch_protocols(&fig, &setup, (&out.runs()?, &out.summary), &path)?;
        println!("\n{md}\nwritten: {}", path.display());
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(run)
}
