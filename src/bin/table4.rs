//! Paper Table 4: the mean and standard deviation of the evaluation return over the
//! final 10% of training iterations, pooled over seeds, per experiment and unit.
//!
//! Reads every run table under `analysis/data/runs/` (whatever sweeps or shards
//! wrote them; give `--data-dir` several times to merge folders of disjoint
//! shards), or the published run sets committed in `analysis/runs/` (`--from`,
//! no run record needed), computes the summary with polars, prints it and
//! writes `analysis/table4.md`: our numbers beside the paper's, with the
//! interquartile mean and a 95% bootstrap confidence interval over seeds, the
//! number of seeds, and the final communication metrics; then judges the
//! paper's claims on the same runs (`dialbits::reports::claims`, each verdict with its
//! bootstrap share) and writes `analysis/claims.md`, and the result
//! sentences the book quotes to `analysis/findings.md`.
//!
//! `cargo run --bin table4`, or from the committed data alone:
//! `cargo run --bin table4 -- --from analysis/runs/defaults --from analysis/runs/beyond --from analysis/runs/switch --from analysis/runs/switch4 --seeds 5`
//! (the committed `analysis/table4.md` and `analysis/claims.md`, byte for byte).

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use dialbits::learning::config::TrainConfig;
use dialbits::recording::tables::write_atomic;
use dialbits::reports::analysis::{read_all, sources_label, table4_markdown, table4_rows};
use dialbits::reports::claims::{document, judge, markdown, Evidence};
use dialbits::reports::table4_page::table4_document;

/// Summarise every result table into the paper's Table 4 (ours beside the paper's) and judge the claims.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Folder of results (its runs/<binary>/*.csv tables, one row per evaluation point); repeat to merge the folders of disjoint shards
    #[arg(long, default_value = "analysis/data", action = clap::ArgAction::Append, conflicts_with = "from")]
    data_dir: Vec<PathBuf>,
    /// A published run set instead (`analysis/runs/defaults` for its `.points.csv.xz` and `.runs.csv.xz`); repeat to merge sets of different experiments
    #[arg(long, action = clap::ArgAction::Append)]
    from: Vec<PathBuf>,
    /// With --from: only the first this many seeds of every cell (the 5-seed tables from a 20-seed set)
    #[arg(long, requires = "from", value_parser = clap::value_parser!(u64).range(1..))]
    seeds: Option<u64>,
    /// Also publish the runs of --data-dir as the set at this prefix (`analysis/runs/defaults` writes `defaults.points.csv.xz` and `defaults.runs.csv.xz`)
    #[arg(long, conflicts_with = "from")]
    publish: Option<PathBuf>,
    /// The setting's name in a published set's `setting` column
    #[arg(long, default_value = "defaults", requires = "publish")]
    setting: String,
    /// Where to write the Markdown table
    #[arg(long, default_value = "analysis/table4.md")]
    output: PathBuf,
    /// Where to write the claims' verdicts (Markdown) [default: claims.md beside --output]
    #[arg(long)]
    claims: Option<PathBuf>,
    /// Where to write every run's scores in marl-eval's JSON layout [default: marl_eval.json beside --output]
    #[arg(long)]
    marl_eval: Option<PathBuf>,
}

/// Paths as an error message names them: `a`, `b`.
fn joined(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|d| d.display().to_string())
        .collect::<Vec<_>>()
        .join("`, `")
}

fn run(args: Args) -> anyhow::Result<()> {
    if let Some(prefix) = &args.publish {
        let [dir] = args.data_dir.as_slice() else {
            anyhow::bail!("--publish writes one results folder: give one --data-dir");
        };
        let done = dialbits::reports::published::export(dir, &args.setting, prefix)
            .with_context(|| format!("publishing the runs of `{}`", dir.display()))?;
        println!(
            "published {} runs ({} points, {:.2} MB) as {}.{{points,runs}}.csv.xz",
            done.runs,
            done.points,
            done.bytes as f64 / 1e6,
            prefix.display()
        );
    }
    let params = TrainConfig::default().unit_params();
    let (all, evidence, what) = if args.from.is_empty() {
        let dirs = joined(&args.data_dir);
        let all = read_all(&args.data_dir).with_context(|| format!("reading the runs in `{dirs}`"))?;
        let evidence = Evidence::read(&args.data_dir, params)
            .with_context(|| format!("reading the runs in `{dirs}` to judge the claims"))?;
        (all, evidence, dirs)
    } else {
        let sets = joined(&args.from);
        let published = dialbits::reports::published::read(&args.from, args.seeds.map(|n| n as usize))
            .with_context(|| format!("reading the published runs `{sets}`"))?;
        let evidence = published.evidence(params).context("the claims' evidence")?;
        (published.points, evidence, sets)
    };
    let rows = table4_rows(all.clone()).with_context(|| format!("computing Table 4 from `{what}`"))?;
    let md = table4_document(&rows, &sources_label(&rows));
    write_atomic(&args.output, md.as_bytes()).context("writing the Markdown table")?;
    print!("{}", table4_markdown(&rows));
    println!("written: {}", args.output.display());
    let export = args
        .marl_eval
        .clone()
        .unwrap_or_else(|| args.output.with_file_name("marl_eval.json"));
    dialbits::recording::tables::write_json(
        &export,
        &dialbits::reports::seeds::MarlEvalExport::of_runs(&all, &rows)?,
    )
    .context("writing the marl-eval export")?;
    println!("written: {}", export.display());
    let judged = judge(&evidence);
    let claims = args
        .claims
        .clone()
        .unwrap_or_else(|| args.output.with_file_name("claims.md"));
    write_atomic(&claims, document(&judged, &sources_label(&rows)).as_bytes()).context("writing the claims")?;
    print!("\n{}", markdown(&judged));
    println!("written: {}", claims.display());
    let findings = args.output.with_file_name("findings.md");
    write_atomic(
        &findings,
        dialbits::reports::findings::findings(&rows, &judged, &evidence).as_bytes(),
    )
    .context("writing the findings")?;
    println!("written: {}", findings.display());
    Ok(())
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(run)
}
