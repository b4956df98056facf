//! The whole paper in one command: Figs. 2-5 (response histograms), the four
//! DIAL experiments (Figs. 6, 7, 9, 10) with the two baselines, Fig. 8 from
//! Fig. 7's runs, Fig. 11 from Fig. 10's networks, then Table 4, every figure as
//! a Rerun recording and a PNG in `analysis/figures/`.
//!
//! Resumable: every finished run is committed to `analysis/data/runs/<binary>/`
//! with the key of its config; running the command again skips the runs that
//! are on disk with the same key and trains only what is missing (an
//! interrupted run loses only the runs in flight). A run on disk from another
//! config is an error before anything is trained (`--overwrite` replaces it).
//! `--shard I/N` runs slice I of N of every sweep, so a cluster's job array can
//! split the work over one shared `--out-dir`; a final run without `--shard`
//! then finds every run on disk and only writes the figures and Table 4 (the
//! book's sweeps page has a Slurm example).
//!
//! Expect (the README's two commands, the book's quick start): about 20 minutes on 2 cores of an
//! AVX2 EPYC at the paper's budgets (5 seeds x 9 methods x 4 experiments, 180 runs: 20 min 25 s
//! on 2026-12-22); `--quick` in about 90 seconds.
//!
//! The tables it rewrites keep the rows of the published sets it does not
//! train (the Switch Riddle's, imported from `--runs-dir`), and every figure
//! is drawn at the published precision, so on a clean clone the full run
//! leaves `git status` clean. `--quick` writes under `analysis/quick/`
//! (ignored by git), never over the committed outputs.
//!
//! `cargo run --bin reproduce`

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use dialbits::experiments::registry::response_figures;
use dialbits::experiments::registry::Experiment;
use dialbits::experiments::sweep::{runs_dir, Figure, SweepArgs};
use dialbits::flags::TrainArgs;
use dialbits::learning::config::TrainConfig;
use dialbits::recording::tables::write_atomic;
use dialbits::reports::analysis::{sources_label, table4_by_cell, table4_markdown};
use dialbits::reports::claims::{document, judge, markdown, Evidence};
use dialbits::reports::figures::{comm_amplitude, confusion_matrices, ProtocolArgs};
use dialbits::reports::response::{run_figure, ResponseArgs};
use dialbits::reports::seeds::MarlEvalExport;
use dialbits::reports::table4_page::table4_document;
use dialbits::sweeps::driver::{print_outcome, run_sweeps};

/// Reproduce the whole paper (Figs. 2-11 and Table 4) with the baselines; resumable and shardable.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Experiments to run, comma-separated (all four by default)
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = Experiment::PAPER.to_vec())]
    experiments: Vec<Experiment>,
    /// Skip the response histograms (Figs. 2-5)
    #[arg(long)]
    no_responses: bool,
    /// Folder for the recordings (one per figure)
    #[arg(long, default_value = "recordings")]
    recordings_dir: PathBuf,
    /// The published run sets' folder: the sets of the experiments this command does not train (the Switch Riddle's) are imported from here before Table 4, so the committed tables it rewrites keep their rows (only into the default --out-dir analysis, not with --quick)
    #[arg(long, default_value = "analysis/runs")]
    runs_dir: PathBuf,
    #[command(flatten)]
    sweep: SweepArgs,
    #[command(flatten)]
    train: TrainArgs,
}

/// Where a figure's recording goes (none with `--no-recording`); a slice's carries its shard.
fn rec_path(args: &Args, binary: &str) -> Option<PathBuf> {
    (!args.sweep.no_recording).then(|| {
        if args.sweep.shard.is_whole() {
            args.recordings_dir.join(format!("{binary}.rrd"))
        } else {
            let s = args.sweep.shard;
            args.recordings_dir
                .join(format!("{binary}.shard{}of{}.rrd", s.index, s.count))
        }
    })
}

/// Figs. 2-5: the units' response histograms (cheap; slice 1 draws them).
fn responses(args: &Args) -> anyhow::Result<()> {
    if args.no_responses || args.sweep.shard.index != 1 {
        return Ok(());
    }
    for fig in response_figures() {
        let binary = fig.binary;
        let mut response = ResponseArgs::defaults();
        // (A response figure always records: it is its only output besides the table.)
        response.recording = Some(args.recordings_dir.join(format!("{binary}.rrd")));
        response.viewer = args.sweep.viewer.clone();
        response.out_dir = args.sweep.out_dir.clone();
        run_figure(&fig, &response).with_context(|| format!("drawing {binary}"))?;
    }
    Ok(())
}

/// Every selected experiment's figure and sweep, configured and checked
/// before anything is trained or written (a bad flag fails here).
fn configure(args: &Args) -> anyhow::Result<Vec<(Experiment, Figure, SweepArgs)>> {
    args.experiments
        .iter()
        .map(|&e| {
            let mut sweep = args.sweep.clone();
            let fig = e
                .figure(e.task(), &mut sweep, &args.train)
                .with_context(|| format!("configuring {}", e.entry().binary))?;
            if args.sweep.viewer.live().is_none() {
                // (Live, every figure's recording goes to the viewer.)
                sweep.recording = rec_path(args, fig.binary);
            }
            sweep
                .check()
                .with_context(|| format!("configuring {}", e.entry().binary))?;
            Ok((e, fig, sweep))
        })
        .collect()
}

/// The DIAL experiments at the paper's budgets (or --quick), every unit and
/// baseline, trained from one queue (the longest runs first, so both cores
/// stay busy to the end); returns those whose sweep is whole on disk, and a
/// line each.
fn experiments(planned: &[(Experiment, Figure, SweepArgs)]) -> anyhow::Result<(Vec<Experiment>, Vec<String>)> {
    let (mut complete, mut report) = (Vec::new(), Vec::new());
    let sweeps: Vec<(&Figure, &SweepArgs)> = planned.iter().map(|(_, f, s)| (f, s)).collect();
    let outcomes = run_sweeps(&sweeps).context("running the experiments")?;
    for ((e, fig, _), outcome) in planned.iter().zip(&outcomes) {
        println!("\n== {}", fig.title);
        print_outcome(fig, outcome);
        report.push(format!(
            "{}: {} runs, {} trained",
            fig.binary,
            outcome.jobs.len(),
            outcome.trained
        ));
        if outcome.table_path.is_some() {
            complete.push(*e);
        }
    }
    if let Some(seconds) = outcomes.iter().map(|o| o.seconds).reduce(f64::max) {
        report.push(format!("sweeps (training queue and summaries): {seconds:.0} s wall"));
    }
    // One queue trained every sweep that had runs to train.
    if let Some(queue) = outcomes.iter().find_map(|o| o.queue) {
        report.push(queue.words());
    }
    Ok((complete, report))
}

/// Figs. 8 and 11 from the runs of Figs. 7 and 10, once those are whole.
fn derived_figures(args: &Args, complete: &[Experiment]) -> anyhow::Result<()> {
    let out = &args.sweep.out_dir;
    if complete.contains(&Experiment::ComplexMatrix) {
        let binary = Experiment::ComplexMatrix.entry().binary;
        let table = out.join("data").join(format!("{binary}.csv"));
        let rec = rec_path(args, "fig8_comm_amplitude");
        let rec = rec.as_deref().map(|p| (&args.sweep.viewer, p));
        let md = comm_amplitude(&table, rec, &out.join("figures")).context("drawing Figure 8")?;
        println!("\n== Figure 8: communication amplitude\n{md}");
    }
    if complete.contains(&Experiment::ErrorCorrection) {
        let summary = confusion_matrices(&ProtocolArgs {
            units: args.sweep.units.clone(),
            seed_index: 0,
            messages: 10_000,
            base_seed: args.sweep.base_seed,
            out_dir: out.clone(),
            recording: rec_path(args, "fig11_confusion_matrices"),
            train: args.train.clone(),
            viewer: args.sweep.viewer.clone(),
        })
        .context("drawing Figure 11")?;
        println!("\n== Figure 11: protocols of the error-correction game\n{summary}");
    }
    Ok(())
}

/// Table 4 from every run on disk, once every selected experiment is whole.
fn write_table4(args: &Args, complete: &[Experiment]) -> anyhow::Result<()> {
    if complete.len() != args.experiments.len() {
        println!(
            "\nslice {} done; Table 4 waits for the other slices (rerun without --shard once all are done)",
            args.sweep.shard
        );
        return Ok(());
    }
    let out = &args.sweep.out_dir;
    let data = out.join("data");
    import_kept_sets(args)?;
    // One cell's (figure and unit's) runs in memory at a time.
    let mut export = MarlEvalExport::default();
    let rows = table4_by_cell(std::slice::from_ref(&data), |df, rows| {
        export.merge(MarlEvalExport::of_runs(df, rows)?);
        Ok(())
    })
    .context("computing Table 4")?;
    let md = table4_document(&rows, &sources_label(&rows));
    let path = out.join("table4.md");
    write_atomic(&path, md.as_bytes())?;
    let export_path = out.join("marl_eval.json");
    dialbits::recording::tables::write_json(&export_path, &export)?;
    println!("written: {}", export_path.display());
    drop(export);
    println!("\n== Table 4\n{}", table4_markdown(&rows));
    println!("written: {}", path.display());
    let mut train = TrainConfig::default();
    args.train.apply(&mut train);
    let evidence = Evidence::read(std::slice::from_ref(&data), train.unit_params())
        .context("reading the runs to judge the claims")?;
    let judged = judge(&evidence);
    let path = out.join("claims.md");
    write_atomic(&path, document(&judged, &sources_label(&rows)).as_bytes())?;
    let findings = out.join("findings.md");
    write_atomic(
        &findings,
        dialbits::reports::findings::findings(&rows, &judged, &evidence).as_bytes(),
    )?;
    println!("\n== The paper's claims\n{}", markdown(&judged));
    println!("written: {}", path.display());
    Ok(())
}

/// The published sets of the experiments `reproduce` does not train: Table
/// 4, the claims and the findings are written with their rows, as the
/// committed ones are (`table4 --from`).
const KEPT_SETS: [&str; 2] = ["switch", "switch4"];

/// The results folder whose tables are the committed ones (`--out-dir`'s default).
const COMMITTED_OUT_DIR: &str = "analysis";

/// Imports [`KEPT_SETS`] (those published under `--runs-dir`) into the
/// results folder, runs already there left as they are, when that folder is
/// the committed `analysis/` (whose tables are rebuilt with those rows). A
/// `--quick` run, or one into another `--out-dir`, imports nothing.
fn import_kept_sets(args: &Args) -> anyhow::Result<()> {
    if args.sweep.quick || args.sweep.out_dir != std::path::Path::new(COMMITTED_OUT_DIR) {
        return Ok(());
    }
    for name in KEPT_SETS {
        let prefix = args.runs_dir.join(name);
        if !dialbits::reports::published::points_path(&prefix).exists() {
            continue;
        }
        let set = dialbits::reports::published::read(std::slice::from_ref(&prefix), None)
            .with_context(|| format!("reading the published set {}", prefix.display()))?;
        let n = dialbits::reports::published::import(&set, &args.sweep.out_dir)
            .with_context(|| format!("importing the published set {}", prefix.display()))?;
        if n > 0 {
            println!(
                "imported {n} runs of the published set {} (not trained here), so Table 4 keeps their rows",
                prefix.display()
            );
        }
    }
    Ok(())
}

fn run(args: Args) -> anyhow::Result<()> {
    if args.sweep.recording.is_some() || args.sweep.viewer.save.is_some() {
        anyhow::bail!(
            "--recording/--save name one file; reproduce writes one recording per figure: use --recordings-dir"
        );
    }
    if args.experiments.is_empty() {
        anyhow::bail!("--experiments: name at least one experiment");
    }
    args.sweep.check()?;
    let start = Instant::now();
    // What a killed run left half-written (never a result) goes, before and after.
    let orphans = || -> anyhow::Result<usize> {
        let mut n = 0;
        for dir in [&args.sweep.out_dir, &args.recordings_dir] {
            n += dialbits::io::remove_orphan_temporaries(dir).with_context(|| format!("cleaning {}", dir.display()))?;
        }
        Ok(n)
    };
    let removed = orphans()?;
    if removed > 0 {
        println!("removed {removed} temporary files that killed runs left");
    }
    let planned = configure(&args)?;
    responses(&args)?;
    let (complete, report) = experiments(&planned)?;
    derived_figures(&args, &complete)?;
    write_table4(&args, &complete)?;
    orphans()?;
    for line in &report {
        println!("{line}");
    }
    println!(
        "whole reproduction: {:.1} s wall on {} threads; runs in {}",
        start.elapsed().as_secs_f64(),
        args.sweep.thread_count(),
        runs_dir(&args.sweep.out_dir, "<binary>").display()
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(run)
}
