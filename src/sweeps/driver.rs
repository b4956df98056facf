//! Running a figure's sweep: jobs (unit x seed) in parallel, seeds derived
//! from one base seed, progress bars, recording and result tables.
//!
//! [`run_sweep`] reads as its stages: plan the jobs, look them up on disk,
//! open the recording and log what was found, train what is missing (each
//! run committed at once), then summarise with polars and write the figure's
//! table and pictures once every run is on disk. It drives any
//! [`crate::learning::task::Task`] through the trainer interface and never asks which
//! task it is.
//!
//! A run's result depends only on its seed, never on the thread count or the
//! order in which runs finish: each run owns its RNGs, and results are sorted
//! back into job order. Each finished run is committed at once (atomically) to
//! `<out>/data/runs/<binary>/` ([`crate::experiments::results`]), so an interrupted sweep keeps
//! every run that finished and the next sweep with the same config resumes from
//! them; the figure's whole table is written when every run is on disk.

use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

use crate::communication::units::UnitKind;
use crate::error::{DiscoError, Result};
use crate::experiments::results::{
    count_matrix, count_rows, lookup, message_matrix, message_rows, record_path, Lookup, RunRecord, RECORD_FORMAT,
};
use crate::experiments::sweep::{
    jobs, networks_dir, run_parallel, run_stem, runs_dir, Figure, FinishedRun, Job, ResolvedConfig, SweepArgs,
};
use crate::learning::task::{train_run, TrainedRun};
use crate::recording::runlog::RunLog;
use crate::recording::tables;
use crate::reports::analysis::{self, Table4Row};
use crate::rng::{derive_seed, rng_from_seed};

/// What a figure's sweep produced.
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
    /// Per-unit summary of this sweep's runs (the same computation as Table 4), in unit order.
    pub summary: Vec<Table4Row>,
    /// Runs trained by this sweep (the others were found on disk).
    pub trained: usize,
}

/// Stage 1: the sweep's jobs and where their results go.
struct Plan<'a> {
    fig: &'a Figure,
    /// Every job of the sweep (all slices), in order.
    all_jobs: Vec<Job>,
    /// This slice's jobs.
    jobs: Vec<Job>,
    data_dir: PathBuf,
    runs_dir: PathBuf,
    nets_dir: PathBuf,
}

impl<'a> Plan<'a> {
    fn new(fig: &'a Figure, sweep: &SweepArgs) -> Self {
        let all_jobs = jobs(fig.experiment, sweep.base_seed, &sweep.units, sweep.seeds);
        let jobs = all_jobs
            .iter()
            .enumerate()
            .filter(|(i, _)| sweep.shard.contains(*i))
            .map(|(_, j)| *j)
            .collect();
        Self {
            fig,
            all_jobs,
            jobs,
            data_dir: sweep.out_dir.join("data"),
            runs_dir: runs_dir(&sweep.out_dir, fig.binary),
            nets_dir: networks_dir(&sweep.out_dir, fig.binary),
        }
    }

    /// Stage 2: looks jobs up on disk: (finished runs found, jobs to train).
    /// An incompatible record is an error unless `overwrite`. Writes nothing.
    fn look_up(&self, jobs: &[Job], overwrite: bool) -> Result<(Vec<FinishedRun>, Vec<Job>)> {
        let mut found = Vec::new();
        let mut missing = Vec::new();
        for job in jobs {
            let path = record_path(&self.runs_dir, &run_stem(job));
            match lookup(&path, &self.fig.run_key(job))? {
                Lookup::Found(rec) if !overwrite => found.push(finished_from_record(job, *rec, &path)?),
                Lookup::Incompatible(why) if !overwrite => return Err(DiscoError::Incompatible { path, why }),
                _ => missing.push(*job),
            }
        }
        Ok((found, missing))
    }

    /// Creates the runs folder and removes what a killed process left there.
    fn prepare(&self) -> Result<()> {
        std::fs::create_dir_all(&self.runs_dir).map_err(|e| DiscoError::io("create folder", &self.runs_dir, e))?;
        crate::experiments::results::remove_stale_temporaries(&self.runs_dir)?;
        Ok(())
    }

    /// Commits a finished run: its record (the commit marker), then its table.
    fn commit(&self, run: &FinishedRun) -> Result<()> {
        let record = RunRecord {
            format: RECORD_FORMAT,
            key: self.fig.run_key(&run.job),
            points: run.points.clone(),
            sent_codes: count_rows(&run.sent_codes),
            received_codes: count_rows(&run.received_codes),
            messages: run.eval_messages.iter().map(message_rows).collect(),
            seconds: run.seconds,
        };
        let json = serde_json::to_vec(&record).map_err(|e| DiscoError::Table(e.to_string()))?;
        tables::write_atomic(&record_path(&self.runs_dir, &run_stem(&run.job)), &json)?;
        self.write_run_table(run)
    }

    fn table_path(&self, job: &Job) -> PathBuf {
        self.runs_dir.join(format!("{}.csv", run_stem(job)))
    }

    fn write_run_table(&self, run: &FinishedRun) -> Result<()> {
        let mut df = tables::frame(&[self.labelled(run)])?;
        tables::write_csv(&self.table_path(&run.job), &mut df)
    }

    fn labelled<'r>(&self, run: &'r FinishedRun) -> tables::RunTable<'r> {
        tables::RunTable {
            experiment: self.fig.experiment,
            unit: run.job.unit.name(),
            seed: run.job.seed_index,
            points: &run.points,
        }
    }

    /// Every selected run in job order; a committed record whose (derived)
    /// table went missing gets its table again.
    fn in_job_order(&self, found: Vec<FinishedRun>, trained: Vec<FinishedRun>) -> Result<Vec<FinishedRun>> {
        let mut runs: Vec<FinishedRun> = found.into_iter().chain(trained).collect();
        let order = |j: &Job| self.all_jobs.iter().position(|x| x == j).unwrap_or(usize::MAX);
        runs.sort_by_key(|r| order(&r.job));
        for r in runs.iter().filter(|r| r.from_disk) {
            if !self.table_path(&r.job).exists() {
                self.write_run_table(r)?;
            }
        }
        Ok(runs)
    }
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

/// Runs one figure's sweep: see the module doc.
pub fn run_sweep(fig: &Figure, sweep: &SweepArgs) -> Result<SweepOutcome> {
    Ok(run_sweeps(&[(fig, sweep)])?
        .pop()
        .expect("one sweep in, one outcome out"))
}

/// One sweep between planning and summary: its plan, its recording, the runs
/// found on disk and the jobs left to train.
struct Staged<'a> {
    plan: Plan<'a>,
    sweep: &'a SweepArgs,
    log: RunLog,
    found: Vec<FinishedRun>,
    to_train: Vec<Job>,
}

/// Several sweeps (`reproduce`'s figures, `search`'s configs) with one queue
/// of training jobs: every sweep is planned, looked up and opened first (a
/// bad flag fails before anything trains), then all missing runs are trained
/// on the largest of the sweeps' thread counts, the most expensive first
/// (iterations x [`crate::learning::task::Task::cost_per_iteration`]), so short runs of
/// one figure fill the cores while the last long runs of another finish;
/// then each sweep is summarised and written as [`run_sweep`] would. Each
/// outcome's `seconds` is the whole queue's wall time.
pub fn run_sweeps(sweeps: &[(&Figure, &SweepArgs)]) -> Result<Vec<SweepOutcome>> {
    let start = Instant::now();
    // Every sweep and each of its units is checked before any is imported,
    // planned, trained or written.
    for &(fig, sweep) in sweeps {
        sweep.check()?;
        for &u in &sweep.units {
            fig.task.check_unit(u, &fig.train)?;
        }
    }
    let mut staged = Vec::with_capacity(sweeps.len());
    for &(fig, sweep) in sweeps {
        if !sweep.resume_from.is_empty() {
            let set = crate::reports::published::read(&sweep.resume_from, None)?;
            let n = crate::reports::published::import(&set, &sweep.out_dir)?;
            if n > 0 {
                println!(
                    "{}: {n} published runs imported into {}",
                    fig.binary,
                    sweep.out_dir.display()
                );
            }
        }
        let plan = Plan::new(fig, sweep);
        // Every run is looked up before anything is trained or written.
        let (found, to_train) = plan.look_up(&plan.jobs, sweep.overwrite)?;
        plan.prepare()?;
        let log = RunLog::open(fig, sweep, &plan.jobs)?;
        for r in &found {
            log.loaded_run(r)?;
        }
        if !found.is_empty() {
            println!(
                "{}: {} of {} runs found on disk (same config), {} to train",
                fig.binary,
                found.len(),
                plan.jobs.len(),
                to_train.len()
            );
        }
        staged.push(Staged {
            plan,
            sweep,
            log,
            found,
            to_train,
        });
    }
    let threads = sweeps.iter().map(|(_, s)| s.thread_count()).max().unwrap_or(1);
    let mut trained = train_missing(&staged, threads)?;
    let mut outcomes = Vec::with_capacity(staged.len());
    for (st, ran) in staged.into_iter().zip(trained.iter_mut()) {
        let ran = std::mem::take(ran);
        let (fig, sweep, plan, log) = (st.plan.fig, st.sweep, &st.plan, &st.log);
        let n_trained = ran.len();
        let runs = plan.in_job_order(st.found, ran)?;
        let summary = summarise(plan, &runs, &sweep.units, log)?;
        let seconds = start.elapsed().as_secs_f64();
        let outcome = outcome_markdown(fig, &summary, &runs, n_trained, seconds, threads);
        log.notebook(fig, sweep, &plan.jobs, Some(&outcome))?;
        let table_path = write_whole_figure(plan, sweep, &runs)?;
        let recording_path = st.log.finish()?;
        outcomes.push(SweepOutcome {
            runs,
            table_path,
            recording_path,
            seconds,
            summary,
            trained: n_trained,
        });
    }
    Ok(outcomes)
}

/// Stage 3: trains every sweep's missing jobs from one queue, most expensive
/// first, with progress bars, each run logged as it goes and committed as
/// soon as it finishes. Returns each sweep's new runs.
fn train_missing(staged: &[Staged<'_>], threads: usize) -> Result<Vec<Vec<FinishedRun>>> {
    let queue: Vec<(usize, Job)> = staged
        .iter()
        .enumerate()
        .flat_map(|(i, st)| st.to_train.iter().map(move |j| (i, *j)))
        .collect();
    let iterations = |i: usize| staged[i].plan.fig.train.iterations;
    let multi = MultiProgress::new();
    let total: usize = queue.iter().map(|&(i, _)| iterations(i)).sum();
    let overall = multi.add(ProgressBar::new(total as u64));
    overall.set_style(
        ProgressStyle::with_template("{prefix:>14} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let names: Vec<&str> = staged.iter().map(|st| st.plan.fig.binary).collect();
    overall.set_prefix(if names.len() == 1 {
        names[0].to_string()
    } else {
        format!("{} sweeps", names.len())
    });
    let run_style = ProgressStyle::with_template("{prefix:>14} [{bar:30}] {pos}/{len} it, {per_sec} {msg}")
        .expect("valid template")
        .progress_chars("=> ");
    let cost = |&(i, _): &(usize, Job)| {
        let fig = staged[i].plan.fig;
        fig.train.iterations as f64 * fig.task.cost_per_iteration(&fig.train)
    };
    let ran = run_parallel(&queue, threads, cost, |&(i, job)| {
        let (plan, log) = (&staged[i].plan, &staged[i].log);
        let bar = multi.add(ProgressBar::new(iterations(i) as u64));
        bar.set_style(run_style.clone());
        let fig_tag = if names.len() == 1 {
            String::new()
        } else {
            format!("{} ", plan.fig.experiment)
        };
        bar.set_prefix(format!("{fig_tag}{}#{}", job.unit, job.seed_index));
        let run = train_one(plan, &job, log, |it, ret| {
            let delta = (it as u64).saturating_sub(bar.position());
            bar.inc(delta);
            overall.inc(delta);
            bar.set_message(format!("return {ret:.3}"));
        })?;
        plan.commit(&run)?;
        // Its messages are in the record and the recording now; a queue of many
        // sweeps would otherwise hold every run's until the last one finishes.
        let run = FinishedRun {
            eval_messages: Vec::new(),
            ..run
        };
        bar.finish_and_clear();
        Ok((i, run))
    })?;
    overall.finish_and_clear();
    let mut per_sweep: Vec<Vec<FinishedRun>> = staged.iter().map(|_| Vec::new()).collect();
    for (i, run) in ran {
        per_sweep[i].push(run);
    }
    Ok(per_sweep)
}

/// Trains one job: logs every evaluation (and seed 0's scenes), counts the
/// final protocol and saves the networks.
fn train_one(plan: &Plan<'_>, job: &Job, log: &RunLog, progress: impl Fn(usize, f64)) -> Result<FinishedRun> {
    let fig = plan.fig;
    let t0 = Instant::now();
    let mut eval_messages = Vec::new();
    let TrainedRun {
        points,
        trainer,
        final_eval,
    } = train_run(&*fig.task, &fig.train, job.unit, job.seed, fig.ewma_alpha, |p, ev| {
        progress(p.iteration, p.eval_return);
        eval_messages.push(ev.messages.clone());
        log.point(job, p, &ev.messages)?;
        match ev.scenes.first() {
            Some(scene) if job.seed_index == 0 => log.scene(job, scene),
            _ => Ok(()),
        }
    })?;
    let mut prng = rng_from_seed(derive_seed(job.seed, &["protocol"]));
    let proto = trainer.protocol(fig.protocol_episodes, &mut prng)?;
    let stem = run_stem(job);
    trainer.save(&plan.nets_dir.join(format!("{stem}.json")))?;
    crate::recording::tables::write_json(&plan.nets_dir.join(format!("{stem}.final_eval.json")), &final_eval)?;
    Ok(FinishedRun {
        job: *job,
        points,
        sent_codes: proto.sent,
        received_codes: proto.received,
        eval_messages,
        seconds: t0.elapsed().as_secs_f64(),
        from_disk: false,
    })
}

/// Stage 4: the protocols and per-unit curves to the recording, and the
/// per-unit summary of this sweep's runs, read back from their tables with
/// the very computation of Table 4 (so the two cannot disagree).
fn summarise(plan: &Plan<'_>, runs: &[FinishedRun], units: &[UnitKind], log: &RunLog) -> Result<Vec<Table4Row>> {
    let axes = plan.fig.task.protocol_axes();
    for r in runs {
        log.protocol(r, plan.fig.train.iterations, axes)?;
    }
    let paths: Vec<PathBuf> = runs.iter().map(|r| plan.table_path(&r.job)).collect();
    let df = tables::read_runs(&paths)?;
    let curves = analysis::Curves::of(&df)?;
    for &u in units {
        log.return_curve(u, &curves.get(u.name(), "eval_return"))?;
        log.amplitude_curve(u, &curves.get(u.name(), "comm_amplitude_ewma"))?;
    }
    let rows = analysis::table4_rows(df)?;
    Ok(units
        .iter()
        .filter_map(|u| rows.iter().find(|r| r.unit == u.name()).cloned())
        .collect())
}

/// The notebook's outcome: the summary beside the paper, the final protocols'
/// metrics and the wall time.
fn outcome_markdown(
    fig: &Figure,
    summary: &[Table4Row],
    runs: &[FinishedRun],
    trained: usize,
    seconds: f64,
    threads: usize,
) -> String {
    let mut md = String::from(
        "| unit | final 10%: mean ± std (ours) | paper Table 4 | message entropy (bits) | speaker consistency (bits) | causal influence (bits) |\n\
         |---|---|---|---|---|---|\n",
    );
    for row in summary {
        let u = UnitKind::from_name(&row.unit).expect("a sweep's unit");
        let (h, sc) = protocol_metrics(runs, u);
        md.push_str(&format!(
            "| {} | {:.3} ± {:.3} | {} | {h:.2} | {sc:.2} | {:.2} |\n",
            u.label(),
            row.mean,
            row.std,
            paper_text(fig.experiment, u),
            row.causal_influence
        ));
    }
    md.push_str(&format!(
        "\n{} runs of {} iterations ({} trained now in {:.1} s on {} threads, {} found on disk).\n",
        runs.len(),
        fig.train.iterations,
        trained,
        seconds,
        threads,
        runs.len() - trained
    ));
    md
}

fn paper_text(experiment: &str, u: UnitKind) -> String {
    crate::experiments::registry::paper_cell(experiment, u.name())
        .map(|(m, s)| format!("{m:.3} ± {s:.3}"))
        .unwrap_or_else(|| "–".into())
}

/// Stage 5: once every run of the sweep is on disk (a slice looks up the other
/// slices' records; the last one to finish writes them), the figure's whole
/// table, its resolved config and its pictures. Returns the table's path.
fn write_whole_figure(plan: &Plan<'_>, sweep: &SweepArgs, runs: &[FinishedRun]) -> Result<Option<PathBuf>> {
    let others;
    let all: Vec<&FinishedRun> = if sweep.shard.is_whole() {
        runs.iter().collect()
    } else {
        let (found, missing) = plan.look_up(&plan.all_jobs, false)?;
        if !missing.is_empty() {
            return Ok(None);
        }
        others = found;
        others.iter().collect()
    };
    let fig = plan.fig;
    let tables: Vec<tables::RunTable<'_>> = all.iter().map(|r| plan.labelled(r)).collect();
    let mut df = tables::frame(&tables)?;
    let path = plan.data_dir.join(format!("{}.csv", fig.binary));
    tables::write_csv(&path, &mut df)?;
    tables::write_json(
        &plan.data_dir.join(format!("{}.config.json", fig.binary)),
        &ResolvedConfig {
            figure: fig,
            units: sweep.units.iter().map(|u| u.name()).collect(),
            seeds: sweep.seeds,
            base_seed: sweep.base_seed,
            jobs: &plan.all_jobs,
        },
    )?;
    crate::reports::figures::sweep_figures(fig, &all, df, &sweep.out_dir.join("figures"))?;
    Ok(Some(path))
}

/// Message entropy and speaker consistency (bits) of a unit's final protocols
/// (messages as sent), mean over its seeds ([`analysis::protocol_metrics`]).
pub fn protocol_metrics(runs: &[FinishedRun], unit: UnitKind) -> (f64, f64) {
    analysis::protocol_metrics(runs.iter().filter(|r| r.job.unit == unit).map(|r| &r.sent_codes))
}

/// Prints what a sweep produced: the summary beside the paper's Table 4, the
/// wall time and where the table and the recording went.
pub fn print_outcome(fig: &Figure, out: &SweepOutcome) {
    println!("{}: {}", fig.binary, fig.task.describe());
    print_summary(fig.experiment, &out.summary);
    println!("final protocols, mean over seeds: message entropy H(m) / speaker consistency I(input; m), bits");
    for row in &out.summary {
        let u = UnitKind::from_name(&row.unit).expect("a sweep's unit");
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
pub fn print_summary(experiment: &str, summary: &[Table4Row]) {
    println!("{:<8} {:>22} {:>22}", "unit", "final 10% (ours)", "paper Table 4");
    for r in summary {
        let u = UnitKind::from_name(&r.unit).expect("a sweep's unit");
        let paper = crate::experiments::registry::paper_cell(experiment, &r.unit)
            .map(|(pm, ps)| format!("{pm:.3} ± {ps:.3}"))
            .unwrap_or_else(|| "-".into());
        println!(
            "{:<8} {:>22} {:>22}",
            u.label(),
            format!("{:.3} ± {:.3}", r.mean, r.std),
            paper
        );
    }
}
