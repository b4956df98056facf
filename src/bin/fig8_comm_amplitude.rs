//! Paper Figure 8: the communication amplitude in the Complex Matrix game.
//!
//! Claim 4 of the spec: STE's amplitude (mean |x| of the C-Net's output) stays
//! below 0.5; DRU and GS approach 1.8; ST-DRU and ST-GS exceed 2.0. Smoothed per
//! iteration by an EWMA with alpha = 5e-5, as the paper.
//!
//! Reuses `analysis/data/fig7_complex_matrix.csv` when it exists (its
//! `comm_amplitude_ewma` column); otherwise runs the Complex Matrix sweep first,
//! with the same flags as `fig7_complex_matrix`.
//!
//! `cargo run --release --bin fig8_comm_amplitude`, then
//! `rerun recordings/fig8_comm_amplitude.rrd`.

use std::collections::BTreeMap;

use clap::Parser;
use disco::analysis::read_table;
use disco::config::TrainArgs;
use disco::discretize::UnitKind;
use disco::experiment::{run_sweep, Figure, SweepArgs, Task};
use disco::presets::MatrixPreset;
use disco::record::Recorder;
use polars::prelude::*;
use rerun::blueprint::{Blueprint, Horizontal, TextDocumentView, TimeSeriesView};

/// The paper's description of Figure 8.
const PAPER_WORDS: &str = "This figure shows the evolution of the communication amplitude through training. We see that the curve of the Straight Through Estimator rises slowly throughout training, reaching a maximum value of around 0.4. The curves of the other methods starts rising quickly at around 15k training iterations. The Discretize Regularize Unit and the Gumbel Softmax reach a maximum value of around 1.8. The Discretize Regularize Unit adapted with a Straight Through Estimator and the Gumbel Softmax Straight Through Estimator reach a maximum value of around 2.1.";

/// The paper's reading of each unit's amplitude (claim 4).
fn paper_reading(u: UnitKind) -> &'static str {
    match u {
        UnitKind::Ste => "below 0.5 (max about 0.4)",
        UnitKind::Dru | UnitKind::Gs => "approaches 1.8",
        UnitKind::StDru | UnitKind::StGs => "exceeds 2.0 (about 2.1)",
    }
}

/// Communication amplitude in the Complex Matrix game (paper Figure 8): mean |x| of
/// the C-Net's output over training, EWMA-smoothed, mean over seeds per unit.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Re-run the Complex Matrix sweep even if its table exists
    #[arg(long)]
    rerun: bool,
    #[command(flatten)]
    sweep: SweepArgs,
    #[command(flatten)]
    train: TrainArgs,
}

fn run(args: Args) -> anyhow::Result<()> {
    let preset = MatrixPreset::complex_matrix();
    let table = args.sweep.out_dir.join("data").join(format!("{}.csv", preset.binary));
    if args.rerun || !table.exists() {
        println!("no {} yet: running the Complex Matrix sweep first", table.display());
        let mut sweep = args.sweep.clone();
        let train = preset.train_config(&mut sweep, &args.train);
        // The sweep's own recording goes where fig7's would.
        sweep.recording = None;
        let fig = Figure {
            binary: preset.binary,
            experiment: preset.experiment,
            title: "Figure 7: DIAL on the Complex Matrix game (run by fig8)",
            paper_words: "",
            task: Task::Matrix(preset.setup.clone()),
            train,
            ewma_alpha: 5e-5,
            protocol_episodes: 2_000,
        };
        run_sweep(&fig, &sweep)?;
    }

    // Read the amplitude column: unit -> iteration -> values over seeds.
    let df = read_table(&table)?;
    let units = df.column("unit")?.str()?.clone();
    let its = df.column("iteration")?.cast(&DataType::UInt64)?;
    let its = its.u64()?;
    let amp = anyhow::Context::with_context(df.column("comm_amplitude_ewma"), || {
        format!("{} has no comm_amplitude_ewma column", table.display())
    })?
    .cast(&DataType::Float64)?;
    let amp = amp.f64()?;
    let mut curves: BTreeMap<UnitKind, BTreeMap<u64, Vec<f64>>> = BTreeMap::new();
    for i in 0..df.height() {
        let (Some(u), Some(it), Some(a)) = (units.get(i), its.get(i), amp.get(i)) else {
            anyhow::bail!("{}: empty cell in row {i}", table.display());
        };
        let u = UnitKind::from_name(u)?;
        curves.entry(u).or_default().entry(it).or_default().push(a);
    }

    let path = args
        .sweep
        .recording
        .clone()
        .unwrap_or_else(|| disco::record::default_path("fig8_comm_amplitude"));
    let blueprint = Blueprint::new(Horizontal::new([
        TextDocumentView::new("Notebook").with_origin("/notebook").into(),
        TimeSeriesView::new("Communication amplitude (EWMA, alpha = 5e-5), mean over seeds")
            .with_origin("/comm/amplitude_ewma")
            .into(),
    ]))
    .with_auto_views(false);
    let rec = Recorder::create("fig8_comm_amplitude", &path, blueprint)?;
    let mut outcome = String::from("| unit | max (ours) | final (ours) | paper |\n|---|---|---|---|\n");
    println!("{:<8} {:>10} {:>10}  paper", "unit", "max", "final");
    for (u, by_it) in &curves {
        rec.series_style(&format!("comm/amplitude_ewma/{u}"), u.label(), u.color(), 2.0)?;
        let mut max = f64::MIN;
        let mut last = f64::NAN;
        for (&it, vals) in by_it {
            let m = vals.iter().sum::<f64>() / vals.len() as f64;
            rec.set_iteration(it as usize);
            rec.scalar(&format!("comm/amplitude_ewma/{u}"), m)?;
            max = max.max(m);
            last = m;
        }
        println!("{:<8} {max:>10.3} {last:>10.3}  {}", u.label(), paper_reading(*u));
        outcome.push_str(&format!(
            "| {} | {max:.3} | {last:.3} | {} |\n",
            u.label(),
            paper_reading(*u)
        ));
    }
    let md = format!(
        "# Figure 8: communication amplitude in the Complex Matrix game\n\n\
         **Binary** `fig8_comm_amplitude`, from `{}`.\n\n## The paper's words\n\n*“{PAPER_WORDS}”*\n\n\
         ## Outcome\n\nMean over seeds of the per-iteration EWMA (alpha = 5e-5, bias-corrected) \
         of mean |x| during training.\n\n{outcome}",
        table.display()
    );
    rec.markdown("notebook", &md)?;
    if let Some(p) = rec.finish()? {
        println!("recording: {}", p.display());
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    disco::cli::init();
    run(Args::parse())
}
