//! The claims by setting: every claim of the paper judged under each shared
//! setting of `dialbits::experiments::settings` (the defaults, Adam lr 3e-4, Adam lr 3e-3, the
//! rllib regime), at 5 and at 20 seeds, from the published run sets alone;
//! beside them, a column for each divergence-study arm in its second stage
//! (`dialbits::experiments::arms::Arm::plan`: all four experiments at 10
//! seeds), and the study's page `analysis/divergences.md`.
//!
//! Claim: none of the paper's; this asks which shared setting makes the most
//! of its claims hold, and whether any makes all of them hold. `--train`
//! runs the units the claims judge (the paper's five and the two baselines;
//! `--units` for others; the methods beyond the paper at the defaults are
//! the set `analysis/runs/beyond`, beside the defaults').
//! Expect each setting's 560 runs (4 experiments x 7 units x 20 seeds) to
//! take about an hour on 2 cores (the rllib regime longer), resumable: `--train` first
//! imports the setting's committed set into `--work-dir`, trains only what is
//! missing, and writes the set (`analysis/runs/<setting>.*.csv.xz`) back with
//! every run on disk, so a session that ends mid-way loses only the runs in
//! flight once the set is committed. `--export` writes the sets from the work
//! folder without training (to publish what a running `--train` has
//! finished). Without either, it only judges the committed sets and writes
//! `analysis/claims_by_setting.md`.
//!
//! `cargo run --bin claims_by_setting -- --train --settings lr3e-4`, then
//! `cargo run --bin claims_by_setting`

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Parser;
use dialbits::communication::units::UnitKind;
use dialbits::experiments::arms::{self, Arm};
use dialbits::experiments::registry::Experiment;
use dialbits::experiments::settings::{by_name, Setting, SETTINGS};
use dialbits::experiments::sweep::{Figure, SweepArgs};
use dialbits::flags::TrainArgs;
use dialbits::learning::config::TrainConfig;
use dialbits::learning::dial::SlSetup;
use dialbits::recording::tables::write_atomic;
use dialbits::reports::claims::controls::SdReading;
use dialbits::reports::claims::{
    at_least_the_papers, judge, paper_judgements, rules, share_text, table4_text, Judgement, Subclaim, Verdict,
    RESAMPLES,
};
use dialbits::reports::{divergences, published};
use dialbits::sweeps::driver::run_sweeps;

/// Judge the paper's claims under each shared setting, at 5 and 20 seeds, from the published run sets.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Settings to train, export or judge, comma-separated (all by default): defaults, lr3e-4, lr3e-3, rllib
    #[arg(long, value_delimiter = ',')]
    settings: Vec<String>,
    /// Divergence-study arms to train or export instead of settings, comma-separated (`dialbits::experiments::arms`; `all` for every arm): each on its own experiments and seeds, published as `analysis/runs/<arm>`
    #[arg(long, value_delimiter = ',', conflicts_with = "settings")]
    arms: Vec<String>,
    /// Train every missing run of the settings (resumable), then publish their sets
    #[arg(long)]
    train: bool,
    /// Publish the settings' sets from the work folder's runs without training
    #[arg(long, conflicts_with = "train")]
    export: bool,
    /// Seeds per unit of the map
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(5..=1000))]
    seeds: u64,
    /// Units --train runs, comma-separated [default: the ones the claims judge, the paper's five and the two baselines]
    #[arg(long, value_delimiter = ',', value_parser = dialbits::flags::unit_choice())]
    units: Vec<dialbits::communication::units::UnitKind>,
    /// Worker threads for --train (0 = one per core)
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Where --train keeps its run records (one results folder per setting)
    #[arg(long, default_value = "analysis/data/map")]
    work_dir: PathBuf,
    /// Where --train --arms keeps its run records (one results folder per arm)
    #[arg(long, default_value = "analysis/data/arms")]
    arms_work_dir: PathBuf,
    /// The published sets' folder
    #[arg(long, default_value = "analysis/runs")]
    runs_dir: PathBuf,
    /// Where to write the map
    #[arg(long, default_value = "analysis/claims_by_setting.md")]
    output: PathBuf,
    /// Where to write the divergence study's page (the arms beside the map's settings)
    #[arg(long, default_value = "analysis/divergences.md")]
    divergences: PathBuf,
    /// Where to write the claims over the optimisation budget (every learning-rate set cut at 10%, 20%, ... of the paper's budgets)
    #[arg(long, default_value = "analysis/budget.md")]
    budget: PathBuf,
    /// Where to draw the same as one heatmap per claim (PNG)
    #[arg(long, default_value = "analysis/figures/budget_heatmaps.png")]
    budget_figure: PathBuf,
}

/// The flags a setting's sweeps are parsed from: the same as `reproduce`'s
/// command line, so a run trained by either has the same key.
#[derive(Parser, Debug)]
struct SettingFlags {
    #[command(flatten)]
    sweep: SweepArgs,
    #[command(flatten)]
    train: TrainArgs,
}

fn setting_flags(s: &Setting, args: &Args) -> anyhow::Result<SettingFlags> {
    let claims_units: Vec<UnitKind> = UnitKind::PAPER.into_iter().chain(UnitKind::BASELINES).collect();
    let units = if args.units.is_empty() {
        &claims_units
    } else {
        &args.units
    };
    let out = args.work_dir.join(s.name);
    sweep_flags(
        &format!("setting `{}`", s.name),
        &out,
        args.seeds as usize,
        &prefix(args, s),
        units,
        s.flags,
        args,
    )
}

/// A sweep's flags as a figure binary would be given them: `seeds` of
/// `units` into `out`, the published set `set` imported first when it
/// exists (its runs are not trained again), then `flags`.
fn sweep_flags(
    what: &str,
    out: &Path,
    seeds: usize,
    set: &Path,
    units: &[UnitKind],
    flags: &[&str],
    args: &Args,
) -> anyhow::Result<SettingFlags> {
    let mut argv: Vec<String> = vec![
        "claims_by_setting".into(),
        "--seeds".into(),
        seeds.to_string(),
        "--threads".into(),
        args.threads.to_string(),
        "--no-recording".into(),
        "--out-dir".into(),
        out.display().to_string(),
        "--units".into(),
        units.iter().map(|u| u.name()).collect::<Vec<_>>().join(","),
    ];
    if published::points_path(set).exists() {
        argv.push("--resume-from".into());
        argv.push(set.display().to_string());
    }
    argv.extend(flags.iter().map(|f| f.to_string()));
    SettingFlags::try_parse_from(&argv).with_context(|| format!("the flags of {what}: {argv:?}"))
}

/// Trains the planned sweeps in one queue and prints a line for each.
fn run_planned(name: &str, planned: &[(Figure, SweepArgs)]) -> anyhow::Result<()> {
    let sweeps: Vec<(&Figure, &SweepArgs)> = planned.iter().map(|(f, s)| (f, s)).collect();
    let outcomes = run_sweeps(&sweeps).with_context(|| format!("training `{name}`"))?;
    for ((fig, _), o) in planned.iter().zip(&outcomes) {
        println!("{} under {name}: {} runs, {:.0} s", fig.binary, o.jobs.len(), o.seconds);
    }
    Ok(())
}

fn prefix(args: &Args, s: &Setting) -> PathBuf {
    args.runs_dir.join(s.name)
}

fn train(s: &Setting, args: &Args) -> anyhow::Result<()> {
    let flags = setting_flags(s, args)?;
    let mut planned: Vec<(Figure, SweepArgs)> = Vec::new();
    for e in Experiment::PAPER {
        let mut sweep = flags.sweep.clone();
        let fig = e
            .figure(e.task(), &mut sweep, &flags.train)
            .with_context(|| format!("configuring {} under `{}`", e.entry().binary, s.name))?;
        sweep.check()?;
        planned.push((fig, sweep));
    }
    run_planned(s.name, &planned)?;
    export(s, args)
}

fn export(s: &Setting, args: &Args) -> anyhow::Result<()> {
    let data = args.work_dir.join(s.name).join("data");
    let pre = prefix(args, s);
    let done = published::export(&data, s.name, &pre).with_context(|| format!("publishing `{}`", s.name))?;
    println!(
        "{}: {} runs, {} points, {:.1} MB in {}.{{points,runs}}.csv.xz",
        s.name,
        done.runs,
        done.points,
        done.bytes as f64 / 1e6,
        pre.display()
    );
    Ok(())
}

/// A column of the map: its label, its judgements, how many runs and seeds it has.
struct MapColumn {
    label: String,
    seeds: usize,
    runs: usize,
    judged: Vec<Judgement>,
}

/// A setting's columns: at the first five seeds and at all its seeds (if more).
fn columns_of(args: &Args, s: &Setting) -> anyhow::Result<Vec<MapColumn>> {
    let pre = prefix(args, s);
    if !published::points_path(&pre).exists() {
        return Ok(Vec::new());
    }
    let params = TrainConfig::default().unit_params();
    let mut out = Vec::new();
    for seeds in [Some(5), None] {
        let set =
            published::read(std::slice::from_ref(&pre), seeds).with_context(|| format!("reading `{}`", s.name))?;
        let found = set.runs.iter().map(|r| r.id.2 + 1).max().unwrap_or(0);
        if seeds.is_none() && found <= 5 {
            break;
        }
        out.push(MapColumn {
            label: format!("{} ({found} seeds)", s.name),
            seeds: found,
            runs: set.runs.len(),
            judged: judge(&set.evidence(params)?),
        });
    }
    Ok(out)
}

/// The list of the arms in their second stage under the map (empty without one).
fn second_stage_list(promoted: &[Arm]) -> String {
    if promoted.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "\nThe divergence study's arms in their second stage (`analysis/divergences.md`: an arm that brings a \
         divergence into the paper's range runs every experiment at 10 seeds and is a column here; its Complex Matrix \
         runs keep every second evaluation point, as every arm's set, so a score there is the mean of the final 10%'s \
         50 points):\n\n",
    );
    for a in promoted {
        md.push_str(&format!(
            "- `{}` ({}): {} (flags: `{}`), earned by {}\n",
            a.name,
            a.hypothesis,
            a.what,
            a.flags.join(" "),
            a.second_stage.join(", ")
        ));
    }
    md
}

/// A second-stage arm's column: its published set at all its seeds (`None`
/// before it has one).
fn arm_column(args: &Args, a: &Arm) -> anyhow::Result<Option<MapColumn>> {
    let pre = args.runs_dir.join(a.name);
    if !published::points_path(&pre).exists() {
        return Ok(None);
    }
    let set = published::read(std::slice::from_ref(&pre), None).with_context(|| format!("reading `{}`", a.name))?;
    let found = set.runs.iter().map(|r| r.id.2 + 1).max().unwrap_or(0);
    Ok(Some(MapColumn {
        label: format!("`{}` ({found} seeds)", a.name),
        seeds: found,
        runs: set.runs.len(),
        judged: judge(&set.evidence(TrainConfig::default().unit_params())?),
    }))
}

/// The claims of `paper` (by id) that `keep` selects, as "1, 4" or "none".
fn ids(paper: &[Judgement], keep: impl Fn(usize) -> bool) -> String {
    let picked: Vec<&str> = (0..paper.len()).filter(|&i| keep(i)).map(|i| paper[i].id).collect();
    if picked.is_empty() {
        "none".to_string()
    } else {
        picked.join(", ")
    }
}

/// Whether claim `i` of `paper` is one the map counts: the paper's, judged on
/// training runs (not the units alone, not the 2023 finding).
fn trained(paper: &[Judgement], i: usize) -> bool {
    rules::counted(paper[i].id)
}

/// How many of the claims judged on training runs hold in a column.
fn held_trained(paper: &[Judgement], c: &MapColumn) -> usize {
    (0..paper.len())
        .filter(|&i| trained(paper, i) && c.judged[i].verdict == Verdict::Holds)
        .count()
}

/// The map's summary: how many of the claims judged on training runs hold
/// per column (claim 8, judged on the units alone, apart), the most, which
/// claims no column makes hold although the paper's own numbers do (what the
/// map leaves unexplained, with where those numbers come from), and what is
/// not complete yet (or that nothing is missing).
fn summary(columns: &[MapColumn], missing: &[String], paper: &[Judgement]) -> String {
    let mut md = held_counts(columns, paper);
    md.push_str(&units_alone(columns, paper));
    md.push_str(&later_finding(columns, paper));
    if columns.is_empty() {
        md.push('\n');
    } else {
        md.push_str(&held_lists(columns, paper));
    }
    md.push_str(&completeness(columns, missing));
    md
}

/// The map in one paragraph (the README quotes it): the most counted claims
/// any column makes hold, how many the paper's own Table 4 supports (std
/// across seeds), and for how many some column's evidence is at least as
/// strong as the paper's.
fn headline(columns: &[MapColumn], readings: &[(SdReading, Vec<Judgement>)]) -> String {
    let Some((_, paper)) = readings.first() else {
        return String::new();
    };
    let counted: Vec<usize> = (0..paper.len()).filter(|&i| trained(paper, i)).collect();
    let most = columns.iter().map(|c| held_trained(paper, c)).max().unwrap_or(0);
    let held = if columns.is_empty() {
        "no column is published yet".to_string()
    } else if most == 0 {
        "none holds in any".to_string()
    } else {
        format!("at most {most} hold in any one")
    };
    let supported = ids(paper, |i| {
        trained(paper, i) && paper[i].table4.is_some_and(|t| t.verdict == Verdict::Holds)
    });
    let n_supported = counted
        .iter()
        .filter(|&&i| paper[i].table4.is_some_and(|t| t.verdict == Verdict::Holds))
        .count();
    let as_strong = ids(paper, |i| {
        trained(paper, i)
            && columns
                .iter()
                .any(|c| at_least_the_papers(&c.judged[i], &paper[i]) == Some(true))
    });
    format!(
        "\nIn short: of the paper's {} claims judged on training runs, {held} of the {} columns. \
         The paper's own Table 4 (std across seeds) supports {n_supported} of them ({supported}); \
         the claims for which some column's evidence is at least as strong as the paper's own: {as_strong}.\n",
        counted.len(),
        columns.len(),
    )
}

/// Per column, how many of the trained claims hold (and how many are judged
/// while a column is partial); the most, and whether any makes all hold.
fn held_counts(columns: &[MapColumn], paper: &[Judgement]) -> String {
    let n_trained = (0..paper.len()).filter(|&i| trained(paper, i)).count();
    let per_column: Vec<String> = columns
        .iter()
        .map(|c| {
            let judged = (0..paper.len())
                .filter(|&i| trained(paper, i) && c.judged[i].verdict != Verdict::NotJudged)
                .count();
            let of = if judged == n_trained {
                String::new()
            } else {
                format!(" ({judged} judged so far)")
            };
            format!("{} {}{of}", c.label, held_trained(paper, c))
        })
        .collect();
    let mut md = format!(
        "\nOf the {n_trained} claims judged on training runs, those that hold (at >= 95% of the resamples): {}",
        per_column.join("; ")
    );
    let most = columns.iter().map(|c| held_trained(paper, c)).max().unwrap_or(0);
    let best: Vec<&str> = columns
        .iter()
        .filter(|c| held_trained(paper, c) == most)
        .map(|c| c.label.as_str())
        .collect();
    if !columns.is_empty() && best.len() == columns.len() {
        md.push_str(&format!(". Every column makes {most} of them hold"));
    } else if best.is_empty() {
        md.push_str(". The most: none");
    } else {
        md.push_str(&format!(". The most: {} ({most})", best.join(", ")));
    }
    md.push_str(if columns.iter().any(|c| held_trained(paper, c) == n_trained) {
        "; some column makes every one hold."
    } else {
        "; no column makes every one hold."
    });
    md
}

/// The claims judged on the units alone, with their verdict when every column agrees.
fn units_alone(columns: &[MapColumn], paper: &[Judgement]) -> String {
    (0..paper.len())
        .filter(|&i| rules::UNITS_ALONE.contains(&paper[i].id))
        .map(|i| {
            let verdicts: Vec<Verdict> = columns.iter().map(|c| c.judged[i].verdict).collect();
            match (verdicts.windows(2).all(|w| w[0] == w[1]), verdicts.first()) {
                (true, Some(v)) => format!(
                    " Claim {} is judged on the units alone (no training), the same in every column: {}.",
                    paper[i].id,
                    v.label()
                ),
                _ => format!(" Claim {} is judged on the units alone (no training).", paper[i].id),
            }
        })
        .collect()
}

/// The 2023 finding's verdict per column, beside the counts (not among them).
fn later_finding(columns: &[MapColumn], paper: &[Judgement]) -> String {
    let Some(i) = paper.iter().position(|p| p.id == rules::LATER) else {
        return String::new();
    };
    let per: Vec<String> = columns
        .iter()
        .map(|c| format!("{} {}", c.label, c.judged[i].verdict.label()))
        .collect();
    format!(
        " The authors' 2023 finding is judged beside the claims and not counted: {}.",
        if per.is_empty() {
            "no column".to_string()
        } else {
            per.join("; ")
        }
    )
}

/// Which counted claims hold in every column, in some, on the paper's Table
/// 4 (std across seeds) but in none, and nowhere; and which the paper's
/// Table 4 does not speak to (its figure descriptions only).
fn held_lists(columns: &[MapColumn], paper: &[Judgement]) -> String {
    let holds_in = |i: usize| -> Vec<bool> { columns.iter().map(|c| c.judged[i].verdict == Verdict::Holds).collect() };
    let paper_holds = |i: usize| paper[i].table4.is_some_and(|t| t.verdict == Verdict::Holds);
    let unexplained = |i: usize| paper_holds(i) && !holds_in(i).iter().any(|&h| h);
    let pick = |keep: &dyn Fn(usize) -> bool| ids(paper, |i| trained(paper, i) && keep(i));
    // The same paragraph (README.md quotes it as one block).
    format!(
        " Held in every column: {}. Held in some column but not all: {}. Held on the paper's own Table 4 (std across seeds) but in no column (unexplained by these columns): {}. Held neither on the paper's Table 4 nor in any column: {}. Not supported by the paper's Table 4 at all (judged there on its figure descriptions only, so not counted as the paper's numbers' support): {}.\n",
        pick(&|i| holds_in(i).iter().all(|&h| h)),
        pick(&|i| {
            let h = holds_in(i);
            h.iter().any(|&x| x) && !h.iter().all(|&x| x)
        }),
        pick(&|i| unexplained(i)),
        pick(&|i| paper[i].table4.is_some() && !paper_holds(i) && !holds_in(i).iter().any(|&h| h)),
        pick(&|i| paper[i].table4.is_none()),
    )
}

/// Per counted claim: the paper's own share on its Table 4 under each
/// reading, and the columns whose evidence is at least as strong (our share
/// of the same parts at least the paper's), under each.
fn against_the_paper(columns: &[MapColumn], readings: &[(SdReading, Vec<Judgement>)]) -> String {
    let mut md = String::from(
        "\n## Our evidence against the paper's own\n\n\
         A 95% bar is not one the paper itself clears: on its own Table 4 some claims hold in fewer of the \
         resamples. Here each claim's share on its Table 4 parts alone, the paper's under each reading of its \
         std (across the five seeds, or pooled over the final 10% of evaluation points as ours is), and the \
         columns whose share of the same parts is at least the paper's: where our evidence is at least as \
         strong as the paper's own. `-`: the paper's Table 4 has no part of the claim.\n\n| claim |",
    );
    for (r, _) in readings {
        md.push_str(&format!(" the paper, {} | ours at least as strong |", r.label()));
    }
    md.push_str("\n|---|");
    md.push_str(&"---|---|".repeat(readings.len()));
    md.push('\n');
    let Some((_, first)) = readings.first() else {
        return md;
    };
    for (i, p) in first.iter().enumerate() {
        if !trained(first, i) {
            continue;
        }
        md.push_str(&format!("| {} |", p.id));
        for (_, js) in readings {
            let Some(t) = js[i].table4 else {
                md.push_str(" - | - |");
                continue;
            };
            let strong: Vec<&str> = columns
                .iter()
                .filter(|c| at_least_the_papers(&c.judged[i], &js[i]) == Some(true))
                .map(|c| c.label.as_str())
                .collect();
            // The first column with the largest share (ties to the left).
            let most = columns
                .iter()
                .filter_map(|c| c.judged[i].table4.map(|o| (c.label.as_str(), o)))
                .fold(None, |m: Option<(&str, Subclaim)>, x| match m {
                    Some(m) if m.1.share >= x.1.share => Some(m),
                    _ => Some(x),
                });
            let strong = match (strong.is_empty(), most) {
                (false, _) => strong.join(", "),
                (true, Some((_, o))) if o.share == 0.0 => "none (0% in every column)".to_string(),
                (true, Some((label, o))) => format!("none (the most: {label}, {})", share_text(o.verdict, o.share)),
                (true, None) => "none".to_string(),
            };
            md.push_str(&format!(" {} | {strong} |", share_text(t.verdict, t.share)));
        }
        md.push('\n');
    }
    md
}

/// What is not complete yet (partial columns, settings without a set), or that nothing is missing.
fn completeness(columns: &[MapColumn], missing: &[String]) -> String {
    let mut notes: Vec<String> = columns
        .iter()
        .filter(|c| c.runs < 4 * 7 * c.seeds)
        .map(|c| format!("{} has {} of {} runs", c.label, c.runs, 4 * 7 * c.seeds))
        .collect();
    if !missing.is_empty() {
        notes.push(format!("no published runs of {}", missing.join(", ")));
    }
    if notes.is_empty() {
        "\nComplete: every column has every run of its seeds (4 experiments x 7 methods).\n".to_string()
    } else {
        format!(
            "\nNot complete yet (a cell is judged on the seeds it has; a claim whose units lack runs is not judged): {}.\n",
            notes.join("; ")
        )
    }
}

fn map(args: &Args, settings: &[Setting]) -> anyhow::Result<String> {
    let readings = paper_judgements();
    let paper = &readings[0].1;
    let mut columns: Vec<MapColumn> = Vec::new();
    let mut missing = Vec::new();
    for s in settings {
        let c = columns_of(args, s)?;
        if c.is_empty() {
            missing.push(format!("`{}`", s.name));
        }
        columns.extend(c);
    }
    let promoted: Vec<Arm> = arms::ARMS.into_iter().filter(|a| !a.second_stage.is_empty()).collect();
    for a in &promoted {
        match arm_column(args, a)? {
            Some(c) => columns.push(c),
            None => missing.push(format!("`{}`", a.name)),
        }
    }
    let mut md = format!(
        "# The paper's claims by setting\n\n\
         Every claim judged by `dialbits::reports::claims` under each shared setting (`dialbits::experiments::settings` says why each is here) \
         on all four experiments at the paper's budgets, every unit and baseline, from the published run sets \
         `analysis/runs/<setting>.*.csv.xz` alone (`cargo run --bin claims_by_setting`). A cell is the verdict \
         and, in brackets, the share of {RESAMPLES} stratified bootstrap resamples of the seeds in which the whole \
         claim holds; at 5 seeds, the first five seeds of the same runs. The last two columns are the same rules on \
         the paper's own numbers, its Table 4 as 5 seeds at its mean and standard deviation, read as across the \
         seeds or as pooled over the final 10% of evaluation points; only the claims' Table 4 parts count there \
         (the parts written from the figure descriptions are in `claims.md`, marked). The 2023 row is the \
         authors' later finding, beside the claims and not counted among them.\n\n",
    );
    md.push_str("| claim |");
    for c in &columns {
        md.push_str(&format!(" {} |", c.label));
    }
    for (r, _) in &readings {
        md.push_str(&format!(" the paper's Table 4, {} |", r.label()));
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(columns.len() + readings.len()));
    md.push('\n');
    for (i, p) in paper.iter().enumerate() {
        md.push_str(&format!("| {} |", p.id));
        for c in &columns {
            md.push_str(&format!(" {} |", c.judged[i].verdict_text()));
        }
        for (_, js) in &readings {
            md.push_str(&format!(" {} |", table4_text(&js[i])));
        }
        md.push('\n');
    }
    md.push_str(&headline(&columns, &readings));
    md.push_str(&summary(&columns, &missing, paper));
    md.push_str(&against_the_paper(&columns, &readings));
    md.push_str(&second_stage_list(&promoted));
    md.push_str("\nThe settings:\n\n");
    for s in settings {
        md.push_str(&format!(
            "- `{}`: {} (flags: {})\n",
            s.name,
            s.why,
            if s.flags.is_empty() {
                "none".to_string()
            } else {
                format!("`{}`", s.flags.join(" "))
            }
        ));
    }
    Ok(md)
}

/// The flags of one stage of an arm (`experiment` at `seeds`), as
/// `fig7_complex_matrix` and the other figure binaries would be given them,
/// so that a run trained by either has the same key.
fn arm_flags(arm: &Arm, seeds: usize, units: &[UnitKind], args: &Args) -> anyhow::Result<SettingFlags> {
    let out = args.arms_work_dir.join(arm.name);
    let set = args.runs_dir.join(arm.name);
    sweep_flags(
        &format!("arm `{}`", arm.name),
        &out,
        seeds,
        &set,
        units,
        arm.flags,
        args,
    )
}

/// Trains every missing run of an arm's plan (resumable), then publishes its set.
fn train_arm(arm: &Arm, args: &Args) -> anyhow::Result<()> {
    let mut planned: Vec<(Figure, SweepArgs)> = Vec::new();
    // The first stage and the checks beyond it (`arms::D3_D4_CHECK`), or
    // the second stage that holds them (`Arm::plan`).
    for p in arm.plan() {
        let (e, seeds) = (p.experiment, p.seeds);
        let flags = arm_flags(arm, seeds, &p.units, args)?;
        let mut sweep = flags.sweep.clone();
        let task = match (e, arm.bits) {
            (Experiment::SpeakerListener, Some(bits)) => std::sync::Arc::new(SlSetup {
                bits,
                ..dialbits::experiments::registry::SPEAKER_LISTENER
            })
                as std::sync::Arc<dyn dialbits::learning::task::Task>,
            (_, Some(_)) => anyhow::bail!("arm `{}`: bits are the speaker-listener's only", arm.name),
            _ => e.task(),
        };
        let fig = e
            .figure(task, &mut sweep, &flags.train)
            .with_context(|| format!("configuring {} under arm `{}`", e.entry().binary, arm.name))?;
        sweep.check()?;
        planned.push((fig, sweep));
    }
    run_planned(arm.name, &planned)?;
    export_arm(arm, args)
}

/// Publishes an arm's set from its work folder's runs.
fn export_arm(arm: &Arm, args: &Args) -> anyhow::Result<()> {
    let data = args.arms_work_dir.join(arm.name).join("data");
    let pre = args.runs_dir.join(arm.name);
    let done = published::export_thinned(&data, arm.name, &pre, &arms::thin)
        .with_context(|| format!("publishing arm `{}`", arm.name))?;
    println!(
        "{}: {} runs, {} points, {:.1} MB in {}.{{points,runs}}.csv.xz",
        arm.name,
        done.runs,
        done.points,
        done.bytes as f64 / 1e6,
        pre.display()
    );
    Ok(())
}

fn run(args: Args) -> anyhow::Result<()> {
    if !args.arms.is_empty() {
        let chosen: Vec<Arm> = if args.arms.iter().any(|a| a == "all") {
            arms::ARMS.to_vec()
        } else {
            args.arms.iter().map(|n| arms::by_name(n)).collect::<Result<_, _>>()?
        };
        for a in &chosen {
            if args.train {
                train_arm(a, &args)?;
            } else if args.export {
                export_arm(a, &args)?;
            }
        }
    }
    let settings: Vec<Setting> = if !args.arms.is_empty() {
        Vec::new()
    } else if args.settings.is_empty() {
        SETTINGS.to_vec()
    } else {
        args.settings.iter().map(|n| by_name(n)).collect::<Result<_, _>>()?
    };
    for s in &settings {
        if args.train {
            train(s, &args)?;
        } else if args.export {
            export(s, &args)?;
        }
    }
    let all: Vec<Setting> = SETTINGS.to_vec();
    let md = map(&args, &all)?;
    write_atomic(Path::new(&args.output), md.as_bytes()).context("writing the map")?;
    print!("{md}");
    println!("written: {}", args.output.display());
    let page = divergences_page(&args)?;
    write_atomic(&args.divergences, page.as_bytes()).context("writing the divergence study's page")?;
    println!("written: {}", args.divergences.display());
    let page = budget_page(&args)?;
    write_atomic(&args.budget, page.as_bytes()).context("writing the budget page")?;
    println!("written: {}", args.budget.display());
    Ok(())
}

/// The learning-rate columns of the budget page: each set that differs from
/// the defaults only in `--lr`, smallest first (an arm's set has only the
/// experiments of its first stage).
const LR_SETS: [(&str, &str); 5] = [
    ("1e-4", "h1-lr1e-4"),
    ("2e-4", "h1-lr2e-4"),
    ("3e-4", "lr3e-4"),
    ("1e-3", "defaults"),
    ("3e-3", "lr3e-3"),
];

/// Every claim over the optimisation budget, for each learning-rate set published.
fn budget_page(args: &Args) -> anyhow::Result<String> {
    let params = TrainConfig::default().unit_params();
    let mut rows = Vec::new();
    for (lr, name) in LR_SETS {
        let pre = args.runs_dir.join(name);
        if !published::points_path(&pre).exists() {
            continue;
        }
        let set =
            published::read(std::slice::from_ref(&pre), None).with_context(|| format!("reading {}", pre.display()))?;
        let seeds = set.runs.iter().map(|r| r.id.2 + 1).max().unwrap_or(0);
        let ev = set.evidence(params)?;
        rows.push(dialbits::reports::budget::rows_of(
            format!("{lr} (`{name}`, {seeds} seeds)"),
            &ev,
        ));
    }
    let paper = paper_judgements();
    dialbits::reports::budget::heatmaps(&rows, &paper, &args.budget_figure).context("drawing the budget heatmaps")?;
    println!("written: {}", args.budget_figure.display());
    Ok(dialbits::reports::budget::page(&rows, &paper))
}

/// The divergence study's page: the map's settings at all their seeds (the
/// references), then every arm with a published set.
fn divergences_page(args: &Args) -> anyhow::Result<String> {
    let params = TrainConfig::default().unit_params();
    let mut rows: Vec<(String, Option<Arm>, dialbits::reports::claims::Evidence, f64)> = Vec::new();
    let mut read = |label: String, arm: Option<Arm>, pre: PathBuf| -> anyhow::Result<()> {
        let set =
            published::read(std::slice::from_ref(&pre), None).with_context(|| format!("reading {}", pre.display()))?;
        let minutes = set.runs.iter().map(|r| r.seconds).sum::<f64>() / 60.0;
        rows.push((label, arm, set.evidence(params)?, minutes));
        Ok(())
    };
    for s in SETTINGS {
        let pre = prefix(args, &s);
        if published::points_path(&pre).exists() {
            read(s.name.to_string(), None, pre)?;
        }
    }
    let mut missing = Vec::new();
    for a in arms::ARMS {
        let pre = args.runs_dir.join(a.name);
        if published::points_path(&pre).exists() {
            read(format!("`{}`", a.name), Some(a), pre)?;
        } else {
            missing.push(a.name);
        }
    }
    let columns: Vec<divergences::Column<'_>> = rows
        .iter()
        .map(|(label, arm, ev, minutes)| divergences::Column {
            label: label.clone(),
            arm: *arm,
            evidence: ev,
            core_minutes: *minutes,
        })
        .collect();
    Ok(divergences::page(&columns, &missing))
}

fn main() -> anyhow::Result<()> {
    dialbits::cli::figure_main(run)
}
