//! The paper's hyperparameter search, identical for every unit.
//!
//! The paper: "the hyperparameters and network architectures are identical for
//! each of the discretization methods since our hyperparameter search showed
//! that the best hyperparameters and network architecture were not influenced
//! by the choice in discretization method". This binary runs a search space
//! (a JSON file, `dialbits::sweeps::search`: one grid, flag name -> list of values, or a
//! list of grids pooled) on one experiment: every config x unit x seed, each
//! an ordinary resumable, shardable sweep run in `<out-dir>/search/<experiment>/<config id>/`.
//! Then, per experiment, `<out-dir>/search/<experiment>.md` and `.png`: the
//! final-10% return of every config and unit (a heatmap), the ranking of the
//! configs for each unit, whether one config is best for every unit, Kendall's
//! W of the units' rankings with its p-value, and the claims of the experiment
//! judged for every config (`dialbits::reports::claims`).
//!
//! Nothing is tuned per unit: a config applies to all of them. The book's
//! claims page has the study we ran and its commands, e.g.
//! `cargo run --bin search -- --experiment complex_matrix --space analysis/search/complex_matrix.json --iterations 30000 --seeds 3`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use dialbits::communication::units::UnitKind;
use dialbits::experiments::registry::Experiment;
use dialbits::experiments::sweep::{Figure, SweepArgs};
use dialbits::flags::TrainArgs;
use dialbits::recording::tables::write_atomic;
use dialbits::reports::analysis::{table4, Table4Row};
use dialbits::reports::claims::{about, judge, Evidence, Judgement};
use dialbits::reports::plot::{heatmaps_png, HeatPanel};
use dialbits::sweeps::driver::run_sweeps;
use dialbits::sweeps::search::{config_dir, kendall_w, ranks, read_space, SearchConfig};

/// Run a hyperparameter search (identical for every unit) on one experiment and summarise it.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// The search space: a JSON file holding one grid (flag name -> list of values, e.g. {"lr": [3e-4, 1e-3], "regime": ["dial", "rllib"]}) or a list of grids whose configs are pooled ([{}, {"lr": [3e-3]}] is the defaults and one change)
    #[arg(long)]
    space: PathBuf,
    /// The experiment to search
    #[arg(long, value_enum)]
    experiment: Experiment,
    /// Draw this many configs of the space (seeded by --search-seed, without replacement) instead of running all
    #[arg(long)]
    sample: Option<usize>,
    /// Seed of --sample's draw
    #[arg(long, default_value_t = 0)]
    search_seed: u64,
    /// Also write one Rerun recording per config, <recordings-dir>/search/<experiment>/<config id>.rrd (by default a search writes its tables and summary only)
    #[arg(long)]
    record: bool,
    /// Folder of the per-config recordings with --record
    #[arg(long, default_value = "recordings")]
    recordings_dir: PathBuf,
    #[command(flatten)]
    sweep: SweepArgs,
    #[command(flatten)]
    train: TrainArgs,
}

/// A config's outcome: Table 4's rows and the experiment's claims.
struct Outcome {
    config: SearchConfig,
    rows: Vec<Table4Row>,
    claims: Vec<Judgement>,
}

fn run(args: Args) -> anyhow::Result<()> {
    if args.sweep.recording.is_some() {
        anyhow::bail!(
            "--recording names one file; a search writes one per config: use --record (and --recordings-dir)"
        );
    }
    // Config: the experiment's budget and the user's flags, then every config
    // of the space on top, all checked before anything trains or is written.
    let e = args.experiment;
    let mut sweep = args.sweep.clone();
    args.train.check_units(&sweep.units)?;
    let base = e.train_config(&mut sweep, &args.train);
    let configs = read_space(&args.space, &base, args.sample, args.search_seed)
        .with_context(|| format!("reading the search space `{}`", args.space.display()))?;
    let name = e.entry().name;
    let mut figures = Vec::new();
    for c in &configs {
        let cfg = c.apply(&base, &args.space)?;
        let fig = e
            .figure_with(e.task(), cfg)
            .with_context(|| format!("config {} ({})", c.id, c.label()))?;
        figures.push(fig);
    }
    sweep.check()?;
    println!(
        "search of {}: {} configs x {} units x {} seeds = {} runs",
        name,
        configs.len(),
        sweep.units.len(),
        sweep.seeds,
        configs.len() * sweep.units.len() * sweep.seeds
    );

    train_configs(&args, name, &sweep, &configs, &figures)?;
    if !sweep.shard.is_whole() {
        println!(
            "\nslice {} done; the summary waits for every slice (rerun without --shard once all are done)",
            sweep.shard
        );
        return Ok(());
    }

    // Summary: Table 4 and the claims of every config.
    let mut outcomes = Vec::new();
    for c in &configs {
        let data = config_dir(&sweep.out_dir, name, &c.id).join("data");
        let rows = table4(std::slice::from_ref(&data)).with_context(|| format!("summarising config {}", c.id))?;
        let params = c.apply(&base, &args.space)?.unit_params();
        let evidence = Evidence::read(std::slice::from_ref(&data), params)?;
        let claims = about(&judge(&evidence), e).into_iter().cloned().collect();
        outcomes.push(Outcome {
            config: c.clone(),
            rows,
            claims,
        });
    }
    let md_path = sweep.out_dir.join("search").join(format!("{name}.md"));
    let png_path = md_path.with_extension("png");
    let md = summary(&args, e, &sweep, &outcomes, &png_path)?;
    write_atomic(&md_path, md.as_bytes())?;
    print!("\n{md}");
    println!("written: {} and {}", md_path.display(), png_path.display());
    Ok(())
}

/// Trains every config: each is one sweep in its own folder (resumable,
/// shardable), all trained from one queue, the longest runs first.
fn train_configs(
    args: &Args,
    name: &str,
    sweep: &SweepArgs,
    configs: &[SearchConfig],
    figures: &[Figure],
) -> anyhow::Result<()> {
    let mut per_config = Vec::with_capacity(configs.len());
    for (i, c) in configs.iter().enumerate() {
        println!("[{}/{}] {} ({})", i + 1, configs.len(), c.id, c.label());
        let mut s = sweep.clone();
        s.out_dir = config_dir(&sweep.out_dir, name, &c.id);
        s.no_recording = !args.record;
        if args.record {
            s.recording = Some(
                args.recordings_dir
                    .join("search")
                    .join(name)
                    .join(format!("{}.rrd", c.id)),
            );
        }
        per_config.push(s);
    }
    let sweeps: Vec<(&Figure, &SweepArgs)> = figures.iter().zip(&per_config).collect();
    run_sweeps(&sweeps).context("training the search's configs")?;
    Ok(())
}

fn score(o: &Outcome, u: UnitKind) -> f64 {
    o.rows.iter().find(|r| r.unit == u.name()).map_or(f64::NAN, |r| {
        r.scores.iter().sum::<f64>() / r.scores.len().max(1) as f64
    })
}

/// The summary's Markdown; draws the heatmap to `png`.
fn summary(
    args: &Args,
    e: Experiment,
    sweep: &SweepArgs,
    outcomes: &[Outcome],
    png: &std::path::Path,
) -> anyhow::Result<String> {
    let units = &sweep.units;
    let iterations = outcomes
        .first()
        .and_then(|o| o.rows.first())
        .map_or(0, |r| r.iterations);
    let mut s = format!(
        "# Search: {}\n\nSpace `{}`: {} configs x {} units x {} seeds, {} iterations, identical for every unit. \
         Numbers are the final-10% return (mean of the per-seed means). Heatmap: `{}`.\n\n",
        e.entry().title,
        args.space.display(),
        outcomes.len(),
        units.len(),
        sweep.seeds,
        iterations,
        png.file_name().map(|f| f.to_string_lossy()).unwrap_or_default()
    );
    s.push_str("| # | config | settings |");
    for u in units {
        s.push_str(&format!(" {} |", u.label()));
    }
    s.push_str("\n|---|---|---|");
    s.push_str(&"---|".repeat(units.len()));
    s.push('\n');
    for (i, o) in outcomes.iter().enumerate() {
        s.push_str(&format!("| {} | `{}` | {} |", i + 1, o.config.id, o.config.label()));
        for &u in units {
            s.push_str(&format!(" {:.3} |", score(o, u)));
        }
        s.push('\n');
    }

    s.push_str(&rankings(units, outcomes));
    s.push_str(&claims_table(outcomes));
    heatmap(e, units, outcomes, png)?;
    Ok(s)
}

/// The configs ranked for each paper unit, whether one is best for all, and Kendall's W.
fn rankings(units: &[UnitKind], outcomes: &[Outcome]) -> String {
    let mut s = String::new();
    // Rankings of the configs for each paper unit, and their agreement.
    let paper: Vec<UnitKind> = units.iter().copied().filter(|u| UnitKind::PAPER.contains(u)).collect();
    let table: Vec<Vec<f64>> = paper
        .iter()
        .map(|&u| outcomes.iter().map(|o| score(o, u)).collect())
        .collect();
    s.push_str("\n## The configs ranked for each unit (best first, by config #)\n\n| unit | ranking |\n|---|---|\n");
    let mut bests = Vec::new();
    for (u, row) in paper.iter().zip(&table) {
        let r = ranks(row);
        let mut order: Vec<usize> = (0..row.len()).collect();
        order.sort_by(|&a, &b| r[a].total_cmp(&r[b]));
        bests.push(order.first().copied());
        let text: Vec<String> = order.iter().map(|&i| format!("{} ({:.3})", i + 1, row[i])).collect();
        s.push_str(&format!("| {} | {} |\n", u.label(), text.join(", ")));
    }
    let one_best = bests.windows(2).all(|w| w[0] == w[1]) && !bests.is_empty();
    s.push_str(&format!(
        "\nOne config best for every unit (the paper's statement): **{}**{}.\n",
        if one_best { "yes" } else { "no" },
        if one_best {
            format!(" (config {})", bests[0].map_or(0, |i| i + 1))
        } else {
            String::new()
        }
    ));
    match kendall_w(&table) {
        Some((w, p)) => s.push_str(&format!(
            "Agreement of the units' rankings: Kendall's W = {w:.3} ({} units ranking {} configs; chi-square p = {p:.2e}; 1 = identical rankings, 0 = none).\n",
            paper.len(),
            outcomes.len()
        )),
        None => s.push_str("Agreement of the units' rankings: needs at least two units and two configs.\n"),
    }

    s
}

/// The experiment's claims for every config, with the numbers behind each verdict.
fn claims_table(outcomes: &[Outcome]) -> String {
    let mut s = String::new();
    // The claims of this experiment, per config.
    if let Some(first) = outcomes.first().filter(|o| !o.claims.is_empty()) {
        s.push_str("\n## The claims for every config\n\n| # | settings |");
        for j in &first.claims {
            s.push_str(&format!(" claim {} |", j.id));
        }
        s.push_str("\n|---|---|");
        s.push_str(&"---|".repeat(first.claims.len()));
        s.push('\n');
        for (i, o) in outcomes.iter().enumerate() {
            s.push_str(&format!("| {} | {} |", i + 1, o.config.label()));
            for j in &o.claims {
                s.push_str(&format!(" {} |", j.verdict_text()));
            }
            s.push('\n');
        }
        s.push_str("\nThe numbers behind each verdict:\n\n");
        for (i, o) in outcomes.iter().enumerate() {
            for j in &o.claims {
                s.push_str(&format!("- config {} claim {}: {}\n", i + 1, j.id, j.numbers()));
            }
        }
    }

    s
}

/// The heatmap: configs x units, scaled from the lowest to the highest cell.
fn heatmap(e: Experiment, units: &[UnitKind], outcomes: &[Outcome], png: &std::path::Path) -> anyhow::Result<()> {
    let values = ndarray::Array2::from_shape_fn((outcomes.len(), units.len()), |(i, j)| score(&outcomes[i], units[j]));
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let scaled = values.mapv(|v| if v.is_finite() { v - lo } else { 0.0 });
    heatmaps_png(
        png,
        &format!("Search: {} (final-10% return)", e.entry().title),
        &[HeatPanel {
            title: format!(
                "white = {lo:.3}, dark = {hi:.3}; columns: {}",
                units.iter().map(|u| u.label()).collect::<Vec<_>>().join(", ")
            ),
            values: scaled,
            x_label: "unit".into(),
            y_label: "config #".into(),
            x_ticks: units.iter().map(|u| u.label().to_string()).collect(),
            y_ticks: (1..=values.nrows()).map(|i| i.to_string()).collect(),
            max: None,
        }],
        1,
    )?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(run)
}
