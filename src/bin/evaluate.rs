//! Evaluate any saved run: load the networks a sweep saved
//! (`analysis/data/networks/<binary>/<unit>-seed<k>.json`, any task), play
//! greedy episodes with the units in evaluation mode over the run's channel
//! (or another one: `--flip-prob`, `--flip-bits`), print the return and the
//! protocol, and write a recording: the Matrix games' inputs, messages and
//! answers per episode; the speaker-listener's listener animated on a `step`
//! timeline with the goal and the message at each step.
//!
//! `--final` replays the run's final evaluation exactly (the same episodes,
//! from the stream position saved beside the networks): its return equals the
//! last `eval_return` of the run's table.
//!
//! `cargo run --bin evaluate -- analysis/data/networks/fig10_error_correction/dru-seed0.json --final`;
//! `cargo run --bin evaluate -- analysis/data/networks/fig10_error_correction/ste-seed0.json --flip-prob 0.9`.

use std::path::PathBuf;

use anyhow::Context as _;
use clap::Parser;
use dialbits::communication::channel::Channel;
use dialbits::experiments::saved::{read_final_eval, SavedRun};
use dialbits::flags::ViewerArgs;
use dialbits::reports::evaluate::{protocol_lines, EvaluationReport, Recording};
use dialbits::rng::{derive_seed, rng_from_seed};

/// Evaluates a saved run: greedy episodes, units in evaluation mode; prints the
/// return and the protocol and writes a recording of the episodes.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// The saved networks (`<out>/data/networks/<binary>/<unit>-seed<k>.json`)
    run: PathBuf,
    /// Episodes to play [default: the run's evaluation episodes]
    #[arg(long)]
    episodes: Option<usize>,
    /// Replay the run's final evaluation exactly (its episodes, from the saved stream position)
    #[arg(long, conflicts_with_all = ["seed", "episodes"])]
    r#final: bool,
    /// Seed of the evaluation episodes (fresh ones; ignored with --final)
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Evaluate over a bit-flip channel: probability that a message copy is corrupted, in [0, 1]
    #[arg(long)]
    flip_prob: Option<f64>,
    /// Bits flipped per corruption (with --flip-prob; default 1)
    #[arg(long, requires = "flip_prob")]
    flip_bits: Option<usize>,
    /// Episodes to count for the protocol (observation x message)
    #[arg(long, default_value_t = 1000)]
    protocol_episodes: usize,
    /// Episodes to show in the recording
    #[arg(long, default_value_t = 4)]
    show: usize,
    /// Where to write the recording [default: recordings/evaluate.rrd]
    #[arg(long)]
    recording: Option<PathBuf>,
    /// Do not write a recording
    #[arg(long)]
    no_recording: bool,
    /// Rerun's own options: send the recording to a viewer instead of a file
    #[command(flatten)]
    viewer: ViewerArgs,
}

fn run(args: Args) -> anyhow::Result<()> {
    // The run, as saved; then the channel asked for.
    let (mut run, header) = SavedRun::load(&args.run)?;
    if let Some(p) = args.flip_prob {
        let k = args.flip_bits.unwrap_or(1);
        run.set_channel(Channel::BitFlip { p, k })
            .context("--flip-prob/--flip-bits")?;
    }
    if args.episodes == Some(0) || args.protocol_episodes == 0 {
        anyhow::bail!("--episodes and --protocol-episodes must be at least 1");
    }

    // The episodes: the final evaluation's stream, or fresh ones from --seed.
    let (episodes, mut rng, replayed) = if args.r#final {
        let fe = read_final_eval(&args.run).context("--final needs the run's final-evaluation file")?;
        (fe.episodes, fe.stream()?, Some(fe))
    } else {
        let episodes = args
            .episodes
            .unwrap_or(dialbits::learning::config::TrainConfig::default().eval_episodes);
        (episodes, rng_from_seed(derive_seed(args.seed, &["evaluate"])), None)
    };
    let trainer = run.trainer();
    let ev = trainer.evaluate(episodes, &mut rng)?;
    let mut prng = rng_from_seed(derive_seed(args.seed, &["evaluate", "protocol"]));
    let protocol = trainer.protocol(args.protocol_episodes, &mut prng)?;

    let report = EvaluationReport {
        run: args.run.clone(),
        header,
        task: run.task().describe(),
        channel: run.channel(),
        episodes,
        evaluation: ev,
        protocol,
        replayed,
    };
    print!("{}", report.text());
    for line in protocol_lines(&report.protocol.sent, 16) {
        println!("  {line}");
    }

    // The recording: the notebook page, the protocol and the episodes.
    if !args.no_recording {
        let path = args
            .viewer
            .file(args.recording.as_deref())?
            .unwrap_or_else(|| dialbits::recording::record::default_path("evaluate"));
        let rec = Recording::open(&args.viewer, &path, &report)?;
        let mut show_rng = rng_from_seed(derive_seed(args.seed, &["evaluate", "show"]));
        rec.episodes(&run, &report, args.show, &mut show_rng)?;
        if let Some(p) = rec.finish()? {
            println!("recording: {}", p.display());
        }
    }
    if let Some(fe) = &report.replayed {
        if fe.eval_return.to_bits() != report.evaluation.mean_return.to_bits() {
            anyhow::bail!(
                "the replayed final evaluation returned {} but the run's was {}",
                report.evaluation.mean_return,
                fe.eval_return
            );
        }
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(run)
}
