//! Running a figure's sweep: jobs (unit x seed) in parallel, seeds derived from one
//! base seed, progress bars, recording and result tables.
//!
//! A run's result depends only on its seed, never on the thread count or the
//! order in which runs finish: each run owns its RNGs, and results are sorted
//! back into job order. Each finished run is committed at once (atomically) to
//! `<out>/data/runs/<binary>/` ([`crate::results`]), so an interrupted sweep keeps
//! every run that finished and the next sweep with the same config resumes from
//! them; the figure's whole table is written when every run is on disk.

use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use rayon::prelude::*;
use rerun::blueprint::{
    Blueprint, ContainerLike, Horizontal, Spatial2DView, Tabs, TensorView, TextDocumentView, TimeSeriesView, Vertical,
};
use serde::Serialize;

use crate::analysis::{self, RunTable};
use crate::config::TrainConfig;
use crate::dial::{run_matrix, run_speaker_listener, EvalPoint, MatrixSetup, SlSetup};
use crate::discretize::UnitKind;
use crate::error::{DiscoError, Result};
use crate::record::{config_markdown, Recorder};
use crate::results::{
    count_matrix, count_rows, lookup, message_matrix, message_rows, record_path, Lookup, RunKey, RunRecord, Shard,
    RECORD_FORMAT,
};
use crate::rng::{derive_seed, rng_from_seed};

/// The flags every sweep binary shares.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// Units to run, comma-separated: the paper's dru, ste, gs, st-dru, st-gs and the baselines no-comm (channel cut) and continuous (no discretization)
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = UnitKind::ALL.to_vec())]
    pub units: Vec<UnitKind>,
    /// Seeds per unit (the paper: 5)
    #[arg(long, default_value_t = 5)]
    pub seeds: usize,
    /// Base seed; every run's seed derives from it, the experiment, the unit and the seed index
    #[arg(long, default_value_t = 0)]
    pub base_seed: u64,
    /// Worker threads (runs go in parallel; 0 = one per core)
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Where to write the recording [default: recordings/<binary>.rrd]
    #[arg(long)]
    pub recording: Option<PathBuf>,
    /// Folder for result tables (`<out>/data/`) and summaries
    #[arg(long, default_value = "analysis")]
    pub out_dir: PathBuf,
    /// A small budget that finishes in about a minute (fewer iterations and seeds)
    #[arg(long)]
    pub quick: bool,
    /// Do not write a recording
    #[arg(long)]
    pub no_recording: bool,
    /// Run only slice I of N of the jobs (1-based, e.g. 3/8: jobs 2, 10, 18, ...); slices share --out-dir
    #[arg(long, default_value = "1/1", value_parser = parse_shard)]
    pub shard: Shard,
    /// Retrain runs that are already on disk (and replace results from another config) instead of resuming
    #[arg(long)]
    pub overwrite: bool,
}

fn parse_shard(s: &str) -> std::result::Result<Shard, String> {
    s.parse::<Shard>().map_err(|e| e.to_string())
}

impl SweepArgs {
    /// Checks the values that clap cannot.
    pub fn check(&self) -> Result<()> {
        if self.seeds == 0 {
            return Err(DiscoError::invalid("seeds", 0, "must be at least 1"));
        }
        if self.units.is_empty() {
            return Err(DiscoError::invalid("units", "(none)", "name at least one unit"));
        }
        Ok(())
    }

    /// Threads to use.
    pub fn thread_count(&self) -> usize {
        if self.threads > 0 {
            self.threads
        } else {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        }
    }
}

/// One run of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Job {
    /// The unit.
    pub unit: UnitKind,
    /// Seed index, 0-based.
    pub seed_index: usize,
    /// The run's own seed, derived from the base seed.
    pub seed: u64,
}

/// The jobs of a sweep, units outer, seeds inner.
pub fn jobs(experiment: &str, base_seed: u64, units: &[UnitKind], seeds: usize) -> Vec<Job> {
    units
        .iter()
        .flat_map(|&unit| {
            (0..seeds).map(move |k| Job {
                unit,
                seed_index: k,
                seed: derive_seed(base_seed, &[experiment, unit.name(), &k.to_string()]),
            })
        })
        .collect()
}

/// Runs `f` on every job on `threads` workers; results come back in job order.
pub fn run_parallel<T: Send>(
    jobs: &[Job],
    threads: usize,
    f: impl Fn(&Job) -> Result<T> + Sync + Send,
) -> Result<Vec<T>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| DiscoError::invalid("threads", threads, e.to_string()))?;
    pool.install(|| jobs.par_iter().map(&f).collect())
}

/// Everything that defines a Matrix figure.
#[derive(Debug, Clone, Serialize)]
pub struct Figure {
    /// Binary name (`fig7_complex_matrix`): recording and table file names.
    pub binary: &'static str,
    /// Experiment name in tables (`complex_matrix`).
    pub experiment: &'static str,
    /// Title for the notebook page.
    pub title: &'static str,
    /// The paper's words for the figure (its description).
    pub paper_words: &'static str,
    /// The environment, message size and channel.
    pub task: Task,
    /// The trainer's hyperparameters, resolved.
    pub train: TrainConfig,
    /// EWMA weight for the smoothed amplitude (paper Fig. 8: 5e-5 per iteration).
    pub ewma_alpha: f64,
    /// Episodes for the final protocol (number x message) counts.
    pub protocol_episodes: usize,
}

/// What a figure trains on.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Task {
    /// The Matrix game (one-step, shared parameters).
    Matrix(MatrixSetup),
    /// The speaker-listener scenario (25 steps, replay, target networks).
    SpeakerListener(SlSetup),
}

impl Task {
    /// Validates the task.
    pub fn check(&self) -> Result<()> {
        match self {
            Task::Matrix(s) => s.check(),
            Task::SpeakerListener(s) => s.check(),
        }
    }

    /// One line for the notebook.
    pub fn describe(&self) -> String {
        match self {
            Task::Matrix(s) => format!(
                "Matrix game N = {}, M = {}, {} bits, channel {}",
                s.agents,
                s.numbers,
                s.bits,
                s.channel.label()
            ),
            Task::SpeakerListener(s) => format!(
                "speaker-listener ({:?} integration), {} bits, channel {}",
                s.integration,
                s.bits,
                s.channel.label()
            ),
        }
    }

    /// Axis names of the protocol matrices.
    fn protocol_axes(&self) -> [&'static str; 2] {
        match self {
            Task::Matrix(_) => ["input number", "message"],
            Task::SpeakerListener(_) => ["goal landmark", "message"],
        }
    }
}

/// A finished run.
#[derive(Debug)]
pub struct FinishedRun {
    /// The job.
    pub job: Job,
    /// Its evaluation points.
    pub points: Vec<EvalPoint>,
    /// counts[number][message] as sent, from `protocol_episodes` evaluation episodes.
    pub sent_codes: ndarray::Array2<u64>,
    /// counts[number][message] as received, after the channel.
    pub received_codes: ndarray::Array2<u64>,
    /// The messages of the first evaluation episodes at each evaluation point
    /// (rows: episode x agent, columns: bits), as the recording shows them.
    pub eval_messages: Vec<ndarray::Array2<u8>>,
    /// Wall time of the run (when it was trained).
    pub seconds: f64,
    /// Whether it was loaded from disk rather than trained by this sweep.
    pub from_disk: bool,
}

/// What a Matrix figure produced.
#[derive(Debug)]
pub struct SweepOutcome {
    /// Every run, in job order.
    pub runs: Vec<FinishedRun>,
    /// The figure's whole table (written once every run of the sweep is on disk).
    pub table_path: Option<PathBuf>,
    /// The recording's path (if recorded).
    pub recording_path: Option<PathBuf>,
    /// Wall time of the sweep.
    pub seconds: f64,
    /// Per-unit final-10% mean and std (pooled over seeds), in unit order.
    pub summary: Vec<(UnitKind, f64, f64)>,
    /// Runs trained by this sweep (the others were found on disk).
    pub trained: usize,
}

/// The resolved configuration of a figure, as saved next to its results.
#[derive(Debug, Serialize)]
pub struct ResolvedConfig<'a> {
    /// The figure.
    pub figure: &'a Figure,
    /// Units, seeds, base seed, threads.
    pub units: Vec<&'static str>,
    /// Seeds per unit.
    pub seeds: usize,
    /// Base seed.
    pub base_seed: u64,
    /// Every run's seed.
    pub jobs: &'a [Job],
}

fn sweep_blueprint(task: &Task, units: &[UnitKind]) -> Blueprint {
    let tensor_tabs = |what: &str, title: &str| {
        Tabs::new(
            units
                .iter()
                .map(|u| {
                    TensorView::new(format!("{title}: {}", u.label()))
                        .with_origin(format!("/{what}/{}/seed0", u.name()))
                        .into()
                })
                .collect::<Vec<_>>(),
        )
    };
    Blueprint::new(Vertical::new([
        Horizontal::new([
            TextDocumentView::new("Notebook").with_origin("/notebook").into(),
            TimeSeriesView::new("Evaluation return, mean ± std over seeds")
                .with_origin("/summary/eval/return")
                .into(),
        ])
        .with_column_shares([1.0, 1.4])
        .into(),
        Horizontal::new([
            TimeSeriesView::new("Evaluation return per run")
                .with_origin("/eval/return")
                .into(),
            TimeSeriesView::new("Communication amplitude mean |x| (EWMA), mean over seeds")
                .with_origin("/summary/comm/amplitude_ewma")
                .into(),
            TimeSeriesView::new("TD loss per run").with_origin("/train/loss").into(),
        ])
        .into(),
        Horizontal::new([
            TimeSeriesView::new("Message entropy H(m), bits, per run")
                .with_origin("/comm/message_entropy")
                .into(),
            TimeSeriesView::new("Speaker consistency I(observation; m), bits, per run")
                .with_origin("/comm/speaker_consistency")
                .into(),
            TimeSeriesView::new("Causal influence of a message on the action, bits, per run")
                .with_origin("/comm/causal_influence")
                .into(),
        ])
        .into(),
        Horizontal::new(bottom_row(task, units, tensor_tabs)).into(),
    ]))
    .with_auto_views(false)
}

fn bottom_row(task: &Task, units: &[UnitKind], tensor_tabs: impl Fn(&str, &str) -> Tabs) -> Vec<ContainerLike> {
    let mut row: Vec<ContainerLike> = vec![
        tensor_tabs("messages", "Evaluation messages (rows: agent x episode, cols: bits)").into(),
        tensor_tabs("protocol/sent", "Protocol, input x message").into(),
    ];
    if let Task::SpeakerListener(_) = task {
        row.push(
            Tabs::new(
                units
                    .iter()
                    .map(|u| {
                        Spatial2DView::new(format!("Listener's path: {}", u.label()))
                            .with_origin(format!("/scene/{}/seed0", u.name()))
                            .into()
                    })
                    .collect::<Vec<_>>(),
            )
            .into(),
        );
    }
    row
}

/// Renders the figure's notebook page.
fn notebook(fig: &Figure, sweep: &SweepArgs, jobs: &[Job], outcome: Option<&str>) -> String {
    let mut s = format!(
        "# {}\n\n**Binary** `{}` · **experiment** `{}` · {}\n\n",
        fig.title,
        fig.binary,
        fig.experiment,
        fig.task.describe()
    );
    s.push_str(&format!("## The paper's words\n\n*“{}”*\n\n", fig.paper_words));
    s.push_str("## Outcome\n\n");
    s.push_str(outcome.unwrap_or("*Running…* (this page is rewritten when the sweep finishes)\n"));
    s.push_str(
        "\n## How to read this recording\n\n- **Evaluation return**: greedy actions, units in evaluation mode, every ",
    );
    s.push_str(&format!(
        "{} iterations over {} episodes. The top-right view is the mean over seeds (thick) with mean ± std (thin).\n",
        fig.train.eval_every, fig.train.eval_episodes
    ));
    s.push_str("- **Communication amplitude**: mean |x| of the C-Net's output (the unit's input) during training.\n");
    s.push_str("- **Messages**: bits sent in a few evaluation episodes (one row per agent and episode), for seed 0 of each unit; scrub the timeline to watch the code form.\n");
    s.push_str("- **Communication metrics** (Lowe et al. 2019), at every evaluation: message entropy H(m), speaker consistency I(observation; m), and the causal influence of one message on its receiver's greedy action (the message set by intervention to each observation's message in turn), all in bits.\n");
    s.push_str("- **Protocol**: for each input number (rows), how often each message (columns, bit 0 most significant) was sent at the end of training. The outcome table gives its message entropy and speaker consistency (final protocol) and the final-10% causal influence, mean over seeds.\n- **Baselines**: `No comm.` (channel cut: the floor) and `Continuous` (sigmoid(x), no discretization: the ceiling) run through the same trainer.\n\n");
    s.push_str(&format!(
        "## Configuration (ours: the paper gives none)\n\nUnits: {}; {} seeds each; base seed {}.\n\n",
        sweep.units.iter().map(|u| u.label()).collect::<Vec<_>>().join(", "),
        sweep.seeds,
        sweep.base_seed
    ));
    s.push_str(&config_markdown("Trainer", &fig.train));
    s.push_str(&config_markdown("Environment", &fig.task));
    s.push_str(&format!(
        "\nRun seeds: {}\n",
        jobs.iter()
            .map(|j| format!("{}#{}={}", j.unit, j.seed_index, j.seed))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    s
}

/// Everything a run's result depends on: the key of its record on disk
/// ([`crate::results`]). A run with the same key is never trained twice.
pub fn run_key(fig: &Figure, job: &Job) -> RunKey {
    serde_json::json!({
        "binary": fig.binary,
        "experiment": fig.experiment,
        "unit": job.unit,
        "seed_index": job.seed_index,
        "seed": job.seed,
        "task": fig.task,
        "train": fig.train,
        "ewma_alpha": fig.ewma_alpha,
        "protocol_episodes": fig.protocol_episodes,
    })
}

/// The file stem of a run's outputs (`st-dru-seed3`).
pub fn run_stem(job: &Job) -> String {
    format!("{}-seed{}", job.unit, job.seed_index)
}

/// Where a figure's per-run records and tables go: `<out>/data/runs/<binary>/`.
pub fn runs_dir(out_dir: &Path, binary: &str) -> PathBuf {
    out_dir.join("data").join("runs").join(binary)
}

fn finished_from_record(job: &Job, rec: RunRecord, path: &Path) -> Result<FinishedRun> {
    Ok(FinishedRun {
        job: *job,
        sent_codes: count_matrix(&rec.sent_codes, path)?,
        received_codes: count_matrix(&rec.received_codes, path)?,
        eval_messages: rec
            .messages
            .iter()
            .map(|rows| message_matrix(rows, path))
            .collect::<Result<_>>()?,
        points: rec.points,
        seconds: rec.seconds,
        from_disk: true,
    })
}

/// Commits a finished run: its record (the commit marker), then its table.
fn commit_run(fig: &Figure, runs_dir: &Path, run: &FinishedRun) -> Result<()> {
    let stem = run_stem(&run.job);
    let record = RunRecord {
        format: RECORD_FORMAT,
        key: run_key(fig, &run.job),
        points: run.points.clone(),
        sent_codes: count_rows(&run.sent_codes),
        received_codes: count_rows(&run.received_codes),
        messages: run.eval_messages.iter().map(message_rows).collect(),
        seconds: run.seconds,
    };
    let json = serde_json::to_vec(&record).map_err(|e| DiscoError::Table(e.to_string()))?;
    analysis::write_atomic(&record_path(runs_dir, &stem), &json)?;
    write_run_table(fig, runs_dir, run)
}

fn write_run_table(fig: &Figure, runs_dir: &Path, run: &FinishedRun) -> Result<()> {
    let mut df = analysis::frame(&[RunTable {
        experiment: fig.experiment,
        unit: run.job.unit.name(),
        seed: run.job.seed_index,
        points: &run.points,
    }])?;
    analysis::write_csv(&runs_dir.join(format!("{}.csv", run_stem(&run.job))), &mut df)
}

/// Looks every job up on disk: (finished runs found, jobs to train). An
/// incompatible record is an error unless `overwrite`.
fn look_up_jobs(fig: &Figure, runs_dir: &Path, jobs: &[Job], overwrite: bool) -> Result<(Vec<FinishedRun>, Vec<Job>)> {
    let mut found = Vec::new();
    let mut missing = Vec::new();
    for job in jobs {
        let path = record_path(runs_dir, &run_stem(job));
        match lookup(&path, &run_key(fig, job))? {
            Lookup::Found(rec) if !overwrite => found.push(finished_from_record(job, *rec, &path)?),
            Lookup::Incompatible(why) if !overwrite => return Err(DiscoError::Incompatible { path, why }),
            _ => missing.push(*job),
        }
    }
    Ok((found, missing))
}

/// Runs a figure's sweep: every selected (unit, seed) that is not already on
/// disk, in parallel; recorded and tabled. Runs found on disk with the same key
/// are loaded instead (resume); `--shard I/N` takes one slice of the jobs.
pub fn run_sweep(fig: &Figure, sweep: &SweepArgs) -> Result<SweepOutcome> {
    sweep.check()?;
    fig.task.check()?;
    fig.train.check()?;
    let start = Instant::now();
    let all_jobs = jobs(fig.experiment, sweep.base_seed, &sweep.units, sweep.seeds);
    let jobs: Vec<Job> = all_jobs
        .iter()
        .enumerate()
        .filter(|(i, _)| sweep.shard.contains(*i))
        .map(|(_, j)| *j)
        .collect();
    let data_dir = sweep.out_dir.join("data");
    let runs_dir = runs_dir(&sweep.out_dir, fig.binary);
    let nets_dir = networks_dir(&sweep.out_dir, fig.binary);
    // Every run is looked up before anything is trained or written.
    let (found, to_run) = look_up_jobs(fig, &runs_dir, &jobs, sweep.overwrite)?;
    std::fs::create_dir_all(&runs_dir).map_err(|e| DiscoError::io("create folder", &runs_dir, e))?;
    crate::results::remove_stale_temporaries(&runs_dir)?;

    let rec = if sweep.no_recording {
        Recorder::disabled()
    } else {
        let path = sweep.recording.clone().unwrap_or_else(|| {
            if sweep.shard.is_whole() {
                crate::record::default_path(fig.binary)
            } else {
                let name = format!("{}.shard{}of{}", fig.binary, sweep.shard.index, sweep.shard.count);
                crate::record::default_path(&name)
            }
        });
        Recorder::create(fig.binary, &path, sweep_blueprint(&fig.task, &sweep.units))?
    };
    rec.markdown("notebook", &notebook(fig, sweep, &jobs, None))?;
    for &u in &sweep.units {
        for k in 0..sweep.seeds {
            for what in [
                "eval/return",
                "train/loss",
                "comm/amplitude",
                "comm/message_entropy",
                "comm/speaker_consistency",
                "comm/causal_influence",
            ] {
                rec.series_style(
                    &format!("{what}/{u}/seed{k}"),
                    &format!("{} seed {k}", u.label()),
                    u.color(),
                    1.0,
                )?;
            }
        }
        rec.series_style(
            &format!("summary/eval/return/{u}/mean"),
            &format!("{} mean", u.label()),
            u.color(),
            3.0,
        )?;
        for side in ["plus_std", "minus_std"] {
            rec.series_style(
                &format!("summary/eval/return/{u}/{side}"),
                &format!("{} {side}", u.label()),
                u.color(),
                0.7,
            )?;
        }
        rec.series_style(&format!("summary/comm/amplitude_ewma/{u}"), u.label(), u.color(), 2.0)?;
    }
    // Runs found on disk: their points and messages go to the recording as they were measured.
    for r in &found {
        let (u, k) = (r.job.unit, r.job.seed_index);
        for (i, p) in r.points.iter().enumerate() {
            log_point_scalars(&rec, u, k, p)?;
            if let Some(m) = r.eval_messages.get(i) {
                log_messages(&rec, u, k, m)?;
            }
        }
    }

    let multi = MultiProgress::new();
    let overall = multi.add(ProgressBar::new((to_run.len() * fig.train.iterations) as u64));
    overall.set_style(
        ProgressStyle::with_template("{prefix:>14} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    overall.set_prefix(fig.binary);
    if !found.is_empty() {
        println!(
            "{}: {} of {} runs found on disk (same config), {} to train",
            fig.binary,
            found.len(),
            jobs.len(),
            to_run.len()
        );
    }
    let run_style = ProgressStyle::with_template("{prefix:>14} [{bar:30}] {pos}/{len} it, {per_sec} {msg}")
        .expect("valid template")
        .progress_chars("=> ");

    let ran = run_parallel(&to_run, sweep.thread_count(), |job| {
        let t0 = Instant::now();
        let bar = multi.add(ProgressBar::new(fig.train.iterations as u64));
        bar.set_style(run_style.clone());
        bar.set_prefix(format!("{}#{}", job.unit, job.seed_index));
        let (u, k) = (job.unit, job.seed_index);
        let log_point = |p: &EvalPoint, messages: &ndarray::Array2<u8>| -> Result<()> {
            let delta = (p.iteration as u64).saturating_sub(bar.position());
            bar.inc(delta);
            overall.inc(delta);
            bar.set_message(format!("return {:.3}", p.eval_return));
            log_point_scalars(&rec, u, k, p)?;
            log_messages(&rec, u, k, messages)
        };
        let mut log_err = None;
        let mut eval_messages = Vec::new();
        let mut prng = rng_from_seed(derive_seed(job.seed, &["protocol"]));
        let (points, sent, received) = match &fig.task {
            Task::Matrix(setup) => {
                let outcome = run_matrix(setup, &fig.train, u, job.seed, fig.ewma_alpha, |p, ev| {
                    eval_messages.push(ev.messages.clone());
                    if let Err(e) = log_point(p, &ev.messages) {
                        log_err.get_or_insert(e);
                    }
                })?;
                let proto = outcome.trainer.evaluate(fig.protocol_episodes, &mut prng, 0, true);
                outcome
                    .trainer
                    .save(job.seed, &nets_dir.join(format!("{}.json", run_stem(job))))?;
                let codes = (proto.sent_codes, proto.received_codes);
                (
                    outcome.points,
                    codes.0.expect("asked for codes"),
                    codes.1.expect("asked for codes"),
                )
            }
            Task::SpeakerListener(setup) => {
                let outcome = run_speaker_listener(setup, &fig.train, u, job.seed, fig.ewma_alpha, |p, ev| {
                    eval_messages.push(ev.messages.clone());
                    let r = log_point(p, &ev.messages).and_then(|()| {
                        if k == 0 {
                            if let Some(scene) = ev.scenes.first() {
                                log_scene(&rec, &format!("scene/{u}/seed{k}"), scene)?;
                            }
                        }
                        Ok(())
                    });
                    if let Err(e) = r {
                        log_err.get_or_insert(e);
                    }
                })?;
                let proto = outcome.trainer.evaluate(fig.protocol_episodes, &mut prng, 0)?;
                (outcome.points, proto.sent_codes, proto.received_codes)
            }
        };
        if let Some(e) = log_err {
            return Err(e);
        }
        let run = FinishedRun {
            job: *job,
            points,
            sent_codes: sent,
            received_codes: received,
            eval_messages,
            seconds: t0.elapsed().as_secs_f64(),
            from_disk: false,
        };
        commit_run(fig, &runs_dir, &run)?;
        bar.finish_and_clear();
        Ok(run)
    })?;
    overall.finish_and_clear();

    // Every selected run, in job order.
    let trained = ran.len();
    let mut finished: Vec<FinishedRun> = found.into_iter().chain(ran).collect();
    let order = |j: &Job| all_jobs.iter().position(|x| x == j).unwrap_or(usize::MAX);
    finished.sort_by_key(|r| order(&r.job));
    for r in &finished {
        // A committed record whose table went missing: the table is derived, write it again.
        if r.from_disk && !runs_dir.join(format!("{}.csv", run_stem(&r.job))).exists() {
            write_run_table(fig, &runs_dir, r)?;
        }
        let (u, k) = (r.job.unit, r.job.seed_index);
        rec.set_iteration(fig.train.iterations);
        for (what, m) in [("sent", &r.sent_codes), ("received", &r.received_codes)] {
            rec.matrix(
                &format!("protocol/{what}/{u}/seed{k}"),
                m.nrows(),
                m.ncols(),
                m.iter().map(|&c| c as f32).collect(),
                fig.task.protocol_axes(),
                true,
            )?;
        }
    }

    // Per-unit curves over seeds, and the final-10% summary.
    let mut summary = Vec::new();
    let mut outcome_md = String::from(
        "| unit | final 10%: mean ± std (ours) | paper Table 4 | message entropy (bits) | speaker consistency (bits) | causal influence (bits) |\n\
         |---|---|---|---|---|---|\n",
    );
    for &u in &sweep.units {
        let runs: Vec<&[EvalPoint]> = finished
            .iter()
            .filter(|r| r.job.unit == u)
            .map(|r| r.points.as_slice())
            .collect();
        if runs.is_empty() {
            continue;
        }
        for (it, mean, sd) in analysis::curve_over_seeds(&runs, |p| p.eval_return) {
            rec.set_iteration(it);
            rec.scalar(&format!("summary/eval/return/{u}/mean"), mean)?;
            rec.scalar(&format!("summary/eval/return/{u}/plus_std"), mean + sd)?;
            rec.scalar(&format!("summary/eval/return/{u}/minus_std"), mean - sd)?;
        }
        for (it, mean, _) in analysis::curve_over_seeds(&runs, |p| p.comm_amplitude_ewma) {
            rec.set_iteration(it);
            rec.scalar(&format!("summary/comm/amplitude_ewma/{u}"), mean)?;
        }
        let tail: Vec<f64> = runs
            .iter()
            .flat_map(|r| analysis::final_tenth_points(r).map(|p| p.eval_return))
            .collect();
        let (mean, sd) = mean_std(&tail);
        summary.push((u, mean, sd));
        let paper = analysis::paper_table4(fig.experiment, u.name())
            .map(|(m, s)| format!("{m:.3} ± {s:.3}"))
            .unwrap_or_else(|| "–".into());
        let (h, sc) = protocol_metrics(&finished, u);
        let ci = runs
            .iter()
            .map(|r| analysis::final_mean_of(r, |p| p.causal_influence))
            .sum::<f64>()
            / runs.len() as f64;
        outcome_md.push_str(&format!(
            "| {} | {mean:.3} ± {sd:.3} | {paper} | {h:.2} | {sc:.2} | {ci:.2} |\n",
            u.label()
        ));
    }
    let seconds = start.elapsed().as_secs_f64();
    outcome_md.push_str(&format!(
        "\n{} runs of {} iterations ({} trained now in {:.1} s on {} threads, {} found on disk).\n",
        finished.len(),
        fig.train.iterations,
        trained,
        seconds,
        sweep.thread_count(),
        finished.len() - trained
    ));
    rec.markdown("notebook", &notebook(fig, sweep, &jobs, Some(&outcome_md)))?;

    // The figure's table and pictures: once every run of the sweep is on disk
    // (a slice looks up the other slices' records; the last one to finish writes them).
    let whole = if sweep.shard.is_whole() {
        Some(finished.iter().collect::<Vec<_>>())
    } else {
        None
    };
    let others = match whole {
        Some(_) => None,
        None => {
            let (all_found, missing) = look_up_jobs(fig, &runs_dir, &all_jobs, false)?;
            missing.is_empty().then_some(all_found)
        }
    };
    let complete: Option<Vec<&FinishedRun>> = whole.or_else(|| others.as_ref().map(|v| v.iter().collect()));
    let mut table_path = None;
    if let Some(all) = &complete {
        let tables: Vec<RunTable<'_>> = all
            .iter()
            .map(|r| RunTable {
                experiment: fig.experiment,
                unit: r.job.unit.name(),
                seed: r.job.seed_index,
                points: &r.points,
            })
            .collect();
        let mut df = analysis::frame(&tables)?;
        let path = data_dir.join(format!("{}.csv", fig.binary));
        analysis::write_csv(&path, &mut df)?;
        analysis::write_json(
            &data_dir.join(format!("{}.config.json", fig.binary)),
            &ResolvedConfig {
                figure: fig,
                units: sweep.units.iter().map(|u| u.name()).collect(),
                seeds: sweep.seeds,
                base_seed: sweep.base_seed,
                jobs: &all_jobs,
            },
        )?;
        table_path = Some(path);
        sweep_figures(fig, all, &sweep.out_dir.join("figures"))?;
    }
    let recording_path = rec.finish()?;
    Ok(SweepOutcome {
        runs: finished,
        table_path,
        recording_path,
        seconds,
        summary,
        trained,
    })
}

/// The messages of one evaluation point (at the recorder's current iteration).
fn log_messages(rec: &Recorder, u: UnitKind, k: usize, messages: &ndarray::Array2<u8>) -> Result<()> {
    rec.matrix(
        &format!("messages/{u}/seed{k}"),
        messages.nrows(),
        messages.ncols(),
        messages.iter().map(|&b| f32::from(b)).collect(),
        ["agent x episode", "bit"],
        false,
    )
}

/// A run's scalars at one evaluation point, under the metric names of the tables.
fn log_point_scalars(rec: &Recorder, u: UnitKind, k: usize, p: &EvalPoint) -> Result<()> {
    rec.set_iteration(p.iteration);
    rec.scalar(&format!("eval/return/{u}/seed{k}"), p.eval_return)?;
    rec.scalar(&format!("train/loss/{u}/seed{k}"), p.train_loss)?;
    rec.scalar(&format!("train/epsilon/{u}/seed{k}"), p.epsilon)?;
    if p.train_return.is_finite() {
        rec.scalar(&format!("train/return/{u}/seed{k}"), p.train_return)?;
    }
    rec.scalar(&format!("comm/amplitude/{u}/seed{k}"), p.comm_amplitude)?;
    rec.scalar(&format!("comm/amplitude_ewma/{u}/seed{k}"), p.comm_amplitude_ewma)?;
    rec.scalar(&format!("comm/message_entropy/{u}/seed{k}"), p.message_entropy)?;
    rec.scalar(&format!("comm/speaker_consistency/{u}/seed{k}"), p.speaker_consistency)?;
    rec.scalar(&format!("comm/causal_influence/{u}/seed{k}"), p.causal_influence)
}

/// Where a figure's trained networks are saved: `<out>/data/networks/<binary>/`,
/// one `<unit>-seed<k>.json` per run ([`crate::dial::SavedMatrixRun`]).
pub fn networks_dir(out_dir: &Path, binary: &str) -> PathBuf {
    out_dir.join("data").join("networks").join(binary)
}

/// Draws a speaker-listener scene: landmarks (the goal larger), the listener's path.
pub fn log_scene(rec: &Recorder, path: &str, scene: &crate::dial::Scene) -> Result<()> {
    let colors: Vec<rerun::Color> = crate::env::LANDMARK_COLORS
        .iter()
        .map(|c| rerun::Color::from_rgb((c[0] * 255.0) as u8, (c[1] * 255.0) as u8, (c[2] * 255.0) as u8))
        .collect();
    let radii: Vec<f32> = (0..3).map(|i| if i == scene.goal { 0.08 } else { 0.04 }).collect();
    rec.stream()
        .log(
            format!("{path}/landmarks"),
            &rerun::Points2D::new(scene.landmarks.iter().map(|p| (p[0], p[1])))
                .with_colors(colors)
                .with_radii(radii),
        )
        .map_err(|e| DiscoError::Recording(e.to_string()))?;
    rec.stream()
        .log(
            format!("{path}/listener_path"),
            &rerun::LineStrips2D::new([scene.path.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>()])
                .with_colors([rerun::Color::from_rgb(60, 60, 60)]),
        )
        .map_err(|e| DiscoError::Recording(e.to_string()))?;
    if let Some(end) = scene.path.last() {
        rec.stream()
            .log(
                format!("{path}/listener"),
                &rerun::Points2D::new([(end[0], end[1])])
                    .with_radii([0.075])
                    .with_colors([rerun::Color::from_rgb(64, 64, 64)]),
            )
            .map_err(|e| DiscoError::Recording(e.to_string()))?;
    }
    Ok(())
}

/// Mean and sample standard deviation (0 for fewer than two values).
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (mean, sd)
}

/// Message entropy and speaker consistency (bits) of a unit's final protocols
/// (messages as sent), mean over its seeds.
pub fn protocol_metrics(runs: &[FinishedRun], unit: UnitKind) -> (f64, f64) {
    let of_unit: Vec<&FinishedRun> = runs.iter().filter(|r| r.job.unit == unit).collect();
    let n = of_unit.len().max(1) as f64;
    let h = of_unit
        .iter()
        .map(|r| crate::metrics::message_entropy(&r.sent_codes))
        .sum::<f64>()
        / n;
    let sc = of_unit
        .iter()
        .map(|r| crate::metrics::speaker_consistency(&r.sent_codes))
        .sum::<f64>()
        / n;
    (h, sc)
}

/// Prints what a sweep produced: the summary beside the paper's Table 4, the
/// wall time and where the table and the recording went.
pub fn print_outcome(fig: &Figure, out: &SweepOutcome) {
    print_summary(fig.experiment, &out.summary);
    println!("final protocols, mean over seeds: message entropy H(m) / speaker consistency I(input; m), bits");
    for &(u, _, _) in &out.summary {
        let (h, sc) = protocol_metrics(&out.runs, u);
        println!("{:<8} {h:>6.2} / {sc:.2}", u.label());
    }
    println!(
        "{} runs ({} trained in {:.1} s, {} found on disk)",
        out.runs.len(),
        out.trained,
        out.seconds,
        out.runs.len() - out.trained
    );
    match &out.table_path {
        Some(p) => println!("table: {}", p.display()),
        None => println!("table: not yet (other slices of the sweep are still missing)"),
    }
    if let Some(p) = &out.recording_path {
        println!("recording: {}", p.display());
    }
}

/// Prints a per-unit summary table to stdout.
pub fn print_summary(experiment: &str, summary: &[(UnitKind, f64, f64)]) {
    println!("{:<8} {:>22} {:>22}", "unit", "final 10% (ours)", "paper Table 4");
    for &(u, m, s) in summary {
        let paper = analysis::paper_table4(experiment, u.name())
            .map(|(pm, ps)| format!("{pm:.3} ± {ps:.3}"))
            .unwrap_or_else(|| "-".into());
        println!("{:<8} {:>22} {:>22}", u.label(), format!("{m:.3} ± {s:.3}"), paper);
    }
}

/// The figure's pictures from its whole sweep, in `figures_dir`:
/// `<binary>.png` (evaluation return, mean ± std over seeds per unit),
/// `<binary>_comm.png` (amplitude EWMA and the three communication metrics) and
/// `<binary>_protocols.png` (seed 0's final protocol per unit, as sent and, for
/// a noisy channel, as received). Returns the paths written.
pub fn sweep_figures(fig: &Figure, runs: &[&FinishedRun], figures_dir: &Path) -> Result<Vec<PathBuf>> {
    let mut units: Vec<UnitKind> = Vec::new();
    for r in runs {
        if !units.contains(&r.job.unit) {
            units.push(r.job.unit);
        }
    }
    // Curves are smoothed over about 1% of the evaluations (the raw points are in
    // the recording and the tables).
    let n_points = runs.first().map_or(0, |r| r.points.len());
    let window = (n_points / 100).max(1);
    let curves = |value: fn(&EvalPoint) -> f64| -> Vec<crate::plot::Series> {
        units
            .iter()
            .map(|&u| {
                let of_unit: Vec<&[EvalPoint]> = runs
                    .iter()
                    .filter(|r| r.job.unit == u)
                    .map(|r| r.points.as_slice())
                    .collect();
                let raw: Vec<(f64, f64, f64)> = analysis::curve_over_seeds(&of_unit, value)
                    .into_iter()
                    .map(|(it, m, sd)| (it as f64, m, sd))
                    .collect();
                crate::plot::Series {
                    label: u.label().into(),
                    color: u.color(),
                    points: crate::plot::smooth(&raw, window),
                }
            })
            .collect()
    };
    let panel = |title: &str, y: &str, log_y: bool, value: fn(&EvalPoint) -> f64| crate::plot::CurvePanel {
        title: if window > 1 {
            format!("{title} (moving average over {window} evaluations)")
        } else {
            title.into()
        },
        x_label: "training iteration".into(),
        y_label: y.into(),
        log_y,
        series: curves(value),
    };
    let seeds = runs.iter().map(|r| r.job.seed_index).max().map_or(0, |k| k + 1);
    let mut written = Vec::new();
    let path = figures_dir.join(format!("{}.png", fig.binary));
    crate::plot::curves_png(
        &path,
        &format!("{} (mean ± std over {seeds} seeds)", fig.title),
        &[panel(
            "evaluation return (greedy, units in evaluation mode)",
            "return",
            false,
            |p| p.eval_return,
        )],
        1,
    )?;
    written.push(path);
    let path = figures_dir.join(format!("{}_comm.png", fig.binary));
    crate::plot::curves_png(
        &path,
        &format!("{}: communication (mean ± std over {seeds} seeds)", fig.title),
        &[
            panel("amplitude mean |x|, EWMA (log scale)", "amplitude", true, |p| {
                p.comm_amplitude_ewma
            }),
            panel("message entropy H(m)", "bits", false, |p| p.message_entropy),
            panel("speaker consistency I(observation; m)", "bits", false, |p| {
                p.speaker_consistency
            }),
            panel("causal influence of a message on the action", "bits", false, |p| {
                p.causal_influence
            }),
        ],
        2,
    )?;
    written.push(path);
    let noisy = match &fig.task {
        Task::Matrix(s) => s.channel != crate::channel::Channel::Identity,
        Task::SpeakerListener(s) => s.channel != crate::channel::Channel::Identity,
    };
    let [rows_label, _] = fig.task.protocol_axes();
    let mut heat = Vec::new();
    for r in runs.iter().filter(|r| r.job.seed_index == 0) {
        let mut both = vec![("sent", &r.sent_codes)];
        if noisy {
            both.push(("received", &r.received_codes));
        }
        for (what, m) in both {
            heat.push(crate::plot::HeatPanel {
                title: format!("{} ({what})", r.job.unit.label()),
                values: m.mapv(|c| c as f64),
                x_label: format!("message (0..{})", m.ncols().saturating_sub(1)),
                y_label: rows_label.into(),
            });
        }
    }
    if !heat.is_empty() {
        let path = figures_dir.join(format!("{}_protocols.png", fig.binary));
        let cols = if noisy { 2 } else { 4 };
        crate::plot::heatmaps_png(&path, &format!("{}: final protocols of seed 0", fig.title), &heat, cols)?;
        written.push(path);
    }
    Ok(written)
}
