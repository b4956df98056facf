//! Paper Figure 11: the protocols the agents invent for the noisy channel.
//!
//! Claim 7 of the spec: DRU and ST-DRU map each input to messages that never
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
//! `cargo run --release --bin fig11_confusion_matrices`, then
//! `rerun recordings/fig11_confusion_matrices.rrd`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use disco::analysis::{confusable_share, overlap_share, protocol_markdown, stray_share, write_atomic};
use disco::config::{TrainArgs, TrainConfig};
use disco::dial::{run_matrix, MatrixTrainer};
use disco::discretize::UnitKind;
use disco::experiment::networks_dir;
use disco::presets::MatrixPreset;
use disco::record::Recorder;
use disco::rng::{derive_seed, rng_from_seed};
use rerun::blueprint::{Blueprint, Grid, Horizontal, TensorView, TextDocumentView};

/// The paper's description of Figure 11.
const PAPER_WORDS: &str = "This figure shows the communication protocol for each of the discretization methods before and after errors are introduced. For the Straight Through Estimator we see that for both possible input numbers the same message is generated. The Gumbel Softmax and the Straight Through Gumbel Softmax show a communication protocol where in almost all cases the same input is mapped on the same message. For the Gumbel Softmax 1% of the inputs are mapped on different output messages. This causes an overlap between the messages for both input numbers after introducing errors in 0.5% of the cases. The remaining cases result in an output message that is completely distinguishable from the other input number before and after introducing errors. For the Straight Through Gumbel Softmax 0.5% of the input numbers are mapped onto different numbers. This causes an overlap between the messages for both input numbers after introducing errors in 0.3% of the cases. The remaining cases result in an output message that is completely distinguishable from the other input number before and after introducing errors. The Discretize Regularize Unit and the Discretize Regularize Unit adapted with a Straight Through Estimator produce an communication protocol that always maps the same input number on the same message. After introducing errors, we see that the output messages do not show any overlap between the two possible input messages.";

/// The learned protocols of the error-correction game (paper Figure 11): input
/// number x message, before and after the channel's bit flips, per unit.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Units to show, comma-separated
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = UnitKind::ALL.to_vec())]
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
}

fn run(args: Args) -> anyhow::Result<()> {
    let preset = MatrixPreset::error_correction();
    if args.messages == 0 {
        anyhow::bail!("--messages must be at least 1");
    }
    let episodes = args.messages.div_ceil(preset.setup.agents);
    let nets = networks_dir(&args.out_dir, preset.binary);

    let mut views = Vec::new();
    for u in &args.units {
        for what in ["sent", "received"] {
            views.push(
                TensorView::new(format!(
                    "{} {}",
                    u.label(),
                    if what == "sent" {
                        "before errors"
                    } else {
                        "after errors"
                    }
                ))
                .with_origin(format!("/protocol/{what}/{u}"))
                .into(),
            );
        }
    }
    let blueprint = Blueprint::new(Horizontal::new([
        TextDocumentView::new("Notebook").with_origin("/notebook").into(),
        Grid::new(views).with_grid_columns(2).into(),
    ]))
    .with_auto_views(false);
    let path = args
        .recording
        .clone()
        .unwrap_or_else(|| disco::record::default_path("fig11_confusion_matrices"));
    let rec = Recorder::create("fig11_confusion_matrices", &path, blueprint)?;

    let mut md = String::new();
    let mut summary = String::from("| unit | eval return | stray sent messages | overlap after errors | read wrong by a majority decoder | source |\n|---|---|---|---|---|---|\n");
    for &u in &args.units {
        // Networks: fig10's saved run, or a run trained here with fig10's seed.
        let file = nets.join(format!("{u}-seed{}.json", args.seed_index));
        let seed = derive_seed(
            args.base_seed,
            &[preset.experiment, u.name(), &args.seed_index.to_string()],
        );
        let (trainer, source) = if file.exists() {
            (MatrixTrainer::load(&file)?, format!("`{}`", file.display()))
        } else {
            let mut train = TrainConfig {
                iterations: preset.iterations,
                ..TrainConfig::default()
            };
            args.train.apply(&mut train);
            println!(
                "{}: no {}, training {} iterations",
                u.label(),
                file.display(),
                train.iterations
            );
            let out =
                run_matrix(&preset.setup, &train, u, seed, 5e-5, |_, _| {}).with_context(|| format!("training {u}"))?;
            out.trainer.save(seed, &file)?;
            (out.trainer, format!("trained here ({} iterations)", train.iterations))
        };
        let bits = trainer.setup().bits;
        let mut rng = rng_from_seed(derive_seed(seed, &["fig11"]));
        let ev = trainer.evaluate(episodes, &mut rng, 0, true);
        let sent = ev.sent_codes.expect("asked for codes");
        let received = ev.received_codes.expect("asked for codes");
        let overlap = overlap_share(&received);
        let stray = stray_share(&sent);
        let confusable = confusable_share(&received);
        for (what, m) in [("sent", &sent), ("received", &received)] {
            rec.matrix(
                &format!("protocol/{what}/{u}"),
                m.nrows(),
                m.ncols(),
                m.iter().map(|&c| c as f32).collect(),
                ["input number", "message"],
                true,
            )?;
            println!("{} {what}:\n{}", u.label(), protocol_markdown(m, bits));
        }
        println!(
            "{}: overlap after errors {:.4}, stray sent {:.4}, return {:.3}\n",
            u.label(),
            overlap,
            stray,
            ev.mean_return
        );
        summary.push_str(&format!(
            "| {} | {:.3} | {:.2}% | {:.2}% | {:.2}% | {source} |\n",
            u.label(),
            ev.mean_return,
            100.0 * stray,
            100.0 * overlap,
            100.0 * confusable
        ));
        md.push_str(&format!(
            "### {}\n\nBefore errors (as sent):\n\n{}\nAfter errors (as received):\n\n{}\n",
            u.label(),
            protocol_markdown(&sent, bits),
            protocol_markdown(&received, bits)
        ));
    }
    let page = format!(
        "# Figure 11: the protocols of the error-correction game\n\n\
         N = 10, M = 2, 3-bit messages, each copy corrupted with probability 1/2 by one flip. \
         {} sent messages per unit ({} episodes), seed index {}. Rows: input number; columns: \
         message, bit 0 most significant. *Overlap*: the share of received messages that \
         occur for both inputs; *read wrong*: the received messages a majority decoder (each \
         message read as the input that sends it most often) gets wrong.\n\n## The paper's words\n\n*“{PAPER_WORDS}”*\n\n## Outcome\n\n{summary}\n{md}",
        episodes * preset.setup.agents,
        episodes,
        args.seed_index
    );
    rec.markdown("notebook", &page)?;
    let out = args.out_dir.join("fig11_protocols.md");
    write_atomic(&out, page.as_bytes())?;
    print!("{summary}");
    println!("written: {}", out.display());
    if let Some(p) = rec.finish()? {
        println!("recording: {}", p.display());
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    disco::cli::init();
    run(Args::parse())
}
