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
//!
//! One path to every output, and no finished run held in memory: the driver
//! keeps only the runs' jobs. Every table, summary, figure and protocol is
//! made from the runs as read back from their records and tables, one run
//! at a time where a run is needed whole, so a run trained now and the same
//! run found on disk give byte-identical outputs, and a sweep holds at most
//! one unit's tables of points at a time (the curves over its seeds). The recording gets each unit's
//! seed aggregates as soon as its seeds are all on disk (at once for a unit
//! found whole), before the per-run series of runs found on disk.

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
    /// Every run's job, in job order; each run is on disk ([`Self::load`]).
    pub jobs: Vec<Job>,
    /// Where the runs' records are.
    pub runs_dir: PathBuf,
    /// The figure's whole table (written once every run of the sweep is on disk).
    pub table_path: Option<PathBuf>,
    /// The recording's path (if recorded).
    pub recording_path: Option<PathBuf>,
    /// Wall time from the sweep's start to its summary (of the whole queue, with [`run_sweeps`]).
    pub seconds: f64,
    /// Per-unit summary of this sweep's runs (the same computation as Table 4), in unit order.
    pub summary: Vec<Table4Row>,
    /// Per unit (in unit order): its final protocols' message entropy and
    /// speaker consistency in bits, mean over seeds ([`analysis::protocol_metrics`]).
    pub protocols: Vec<(UnitKind, f64, f64)>,
    /// Runs trained by this sweep (the others were found on disk).
    pub trained: usize,
    /// How the training queue this sweep trained in used its cores (`None`
    /// when it trained nothing).
    pub queue: Option<QueueUse>,
}

/// How a training queue used its worker threads: its wall time, and of the
/// threads' time (wall x threads) how much went to jobs and how much of that
/// to training iterations. The rest of a job is its evaluations, metrics,
/// gradient probes, recording and writing; the rest of the threads' time is
/// idle (a queue's last jobs leave a core without work).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QueueUse {
    /// Wall seconds from the first job's start to the last one's end.
    pub wall_seconds: f64,
    /// Worker threads.
    pub threads: usize,
    /// Seconds the workers spent in jobs, summed over workers.
    pub job_seconds: f64,
    /// Seconds spent in training iterations, summed over jobs.
    pub step_seconds: f64,
}

impl QueueUse {
    /// The threads' time: wall x threads.
    pub fn capacity(&self) -> f64 {
        self.wall_seconds * self.threads as f64
    }

    /// The share of the threads' time spent in jobs (the cores busy).
    pub fn busy_share(&self) -> f64 {
        self.job_seconds / self.capacity()
    }

    /// The share of the threads' time that is not training iterations:
    /// evaluations, metrics, gradient probes, recording, writing, and idle.
    pub fn overhead_share(&self) -> f64 {
        1.0 - self.step_seconds / self.capacity()
    }

    /// One line for a sweep's report.
    pub fn words(&self) -> String {
        format!(
            "training queue: {:.1} s wall on {} threads; the cores busy {:.1}% of it; training iterations {:.1}% of the threads' time, everything else (evaluations, metrics, gradient probes, recording, writing, idle) {:.1}%",
            self.wall_seconds,
            self.threads,
            100.0 * self.busy_share(),
            100.0 * self.step_seconds / self.capacity(),
            100.0 * self.overhead_share()
        )
    }
}

impl SweepOutcome {
    /// One run of the sweep, read back from its record.
    pub fn load(&self, job: &Job) -> Result<FinishedRun> {
        load_run(&self.runs_dir, job)
    }

    /// Every run of the sweep, read back from their records, in job order
    /// (for small sweeps: this holds them all).
    pub fn runs(&self) -> Result<Vec<FinishedRun>> {
        self.jobs.iter().map(|j| self.load(j)).collect()
    }

    /// A unit's final protocols' (message entropy, speaker consistency), bits.
    pub fn protocol_metrics(&self, unit: UnitKind) -> (f64, f64) {
        protocol_of(&self.protocols, unit)
    }
}

/// A unit's (message entropy, speaker consistency) among per-unit protocol
/// metrics (NaN for a unit without runs).
fn protocol_of(protocols: &[(UnitKind, f64, f64)], unit: UnitKind) -> (f64, f64) {
    protocols
        .iter()
        .find(|p| p.0 == unit)
        .map_or((f64::NAN, f64::NAN), |p| (p.1, p.2))
}

/// A run read back from its record in `runs_dir`.
pub fn load_run(runs_dir: &Path, job: &Job) -> Result<FinishedRun> {
    let path = record_path(runs_dir, &run_stem(job));
    finished_from_record(job, RunRecord::read(&path)?, &path)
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

    /// Stage 2: looks jobs up on disk: (jobs whose run is found, jobs to
    /// train). An incompatible record is an error unless `overwrite`. Writes
    /// nothing, and keeps no run: a found run is read again when it is needed.
    fn look_up(&self, jobs: &[Job], overwrite: bool) -> Result<(Vec<Job>, Vec<Job>)> {
        let mut found = Vec::new();
        let mut missing = Vec::new();
        for job in jobs {
            let path = record_path(&self.runs_dir, &run_stem(job));
            match lookup(&path, &self.fig.run_key(job))? {
                Lookup::Found(_) if !overwrite => found.push(*job),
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

    /// A run of this sweep, read back from its record.
    fn load(&self, job: &Job) -> Result<FinishedRun> {
        load_run(&self.runs_dir, job)
    }

    /// A committed record whose (derived) table went missing gets its table again.
    fn restore_tables(&self, jobs: &[Job]) -> Result<()> {
        for j in jobs.iter().filter(|j| !self.table_path(j).exists()) {
            self.write_run_table(&self.load(j)?)?;
        }
        Ok(())
    }

    /// Logs `unit`'s seed aggregates (mean ± std of the return, mean of the
    /// amplitude) once its runs of this sweep are all on disk, from their tables.
    fn log_aggregates(&self, unit: UnitKind, log: &RunLog) -> Result<()> {
        let paths: Vec<PathBuf> = self
            .jobs
            .iter()
            .filter(|j| j.unit == unit)
            .map(|j| self.table_path(j))
            .collect();
        if paths.is_empty() {
            return Ok(());
        }
        let curves = analysis::Curves::of(&tables::read_runs(&paths)?)?;
        log.return_curve(unit, &curves.get(unit.name(), "eval_return"))?;
        log.amplitude_curve(unit, &curves.get(unit.name(), "comm_amplitude_ewma"))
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
    })
}

/// Runs one figure's sweep: see the module doc.
pub fn run_sweep(fig: &Figure, sweep: &SweepArgs) -> Result<SweepOutcome> {
    Ok(run_sweeps(&[(fig, sweep)])?
        .pop()
        .expect("one sweep in, one outcome out"))
}

/// One sweep between planning and summary: its plan, its recording, the
/// jobs left to train, and per unit how many of its jobs are still training
/// (its aggregates are logged when that reaches 0).
struct Staged<'a> {
    plan: Plan<'a>,
    sweep: &'a SweepArgs,
    log: RunLog,
    to_train: Vec<Job>,
    pending: std::sync::Mutex<Vec<(UnitKind, usize)>>,
}

/// Several sweeps (`reproduce`'s figures, `search`'s configs) with one queue
/// of training jobs: every sweep is planned and looked up first (a bad flag
/// or an incompatible record fails before anything trains or is written),
/// then opened, then all missing runs are trained on the largest of the
/// sweeps' thread counts, the most expensive first
/// (iterations x [`crate::learning::task::Task::cost_per_iteration`]), so short runs of
/// one figure fill the cores while the last long runs of another finish;
/// then each sweep is summarised and written as [`run_sweep`] would (a sweep
/// with nothing to train at once, before the queue). Each outcome's
/// `seconds` is the wall time from the start to its summary.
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
    // Where a quick look goes, said once per folder (stderr: stdout has the tables).
    let mut quick_dirs: Vec<&Path> = sweeps
        .iter()
        .filter(|s| s.1.quick)
        .map(|s| s.1.out_dir.as_path())
        .collect();
    quick_dirs.dedup();
    for d in quick_dirs {
        eprintln!(
            "--quick: writing under {} (a quick look never writes over the committed outputs; --out-dir to choose)",
            d.display()
        );
    }
    let mut looked_up = Vec::with_capacity(sweeps.len());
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
        let (found, to_train) = plan.look_up(&plan.jobs, sweep.overwrite)?;
        looked_up.push((plan, sweep, found, to_train));
    }
    let threads = sweeps.iter().map(|(_, s)| s.thread_count()).max().unwrap_or(1);
    // A sweep found whole on disk is written (and its recording closed) as
    // soon as it is opened, so that the recordings open at once are those of
    // the sweeps that train: memory stays flat in the seed count.
    let mut written: Vec<Option<SweepOutcome>> = Vec::with_capacity(looked_up.len());
    let mut training = Vec::new();
    for (plan, sweep, found, to_train) in looked_up {
        let st = stage(plan, sweep, &found, to_train)?;
        // (What a stage read is freed before the next.)
        crate::memory::release_freed_memory();
        if st.to_train.is_empty() {
            written.push(Some(write_outcome(st, (0, None), start, threads)?));
        } else {
            written.push(None);
            training.push(st);
        }
    }
    let (trained, queue) = train_missing(&training, threads)?;
    let mut rest = training.into_iter().zip(trained);
    written
        .into_iter()
        .map(|o| match o {
            Some(o) => Ok(o),
            None => {
                let (st, n_trained) = rest.next().expect("one outcome per sweep that trained");
                write_outcome(st, (n_trained, Some(queue)), start, threads)
            }
        })
        .collect()
}

/// Stages 4 and 5 of a sweep whose every job is on disk: its protocols and
/// summary, its notebook's outcome, its whole figure, its recording closed.
fn write_outcome(
    st: Staged<'_>,
    (n_trained, queue): (usize, Option<QueueUse>),
    start: Instant,
    threads: usize,
) -> Result<SweepOutcome> {
    let (fig, sweep, plan, log) = (st.plan.fig, st.sweep, &st.plan, &st.log);
    // Every job of the sweep is on disk now, in job order.
    let jobs = plan.jobs.clone();
    let protocols = log_protocols(plan, &jobs, &sweep.units, log)?;
    let summary = summarise(plan, &jobs, &sweep.units)?;
    let seconds = start.elapsed().as_secs_f64();
    let outcome = outcome_markdown(fig, (&summary, &protocols), jobs.len(), n_trained, seconds, threads);
    log.notebook(fig, sweep, &plan.jobs, Some(&outcome))?;
    let table_path = write_whole_figure(plan, sweep)?;
    let runs_dir = plan.runs_dir.clone();
    let recording_path = st.log.finish()?;
    crate::memory::release_freed_memory();
    Ok(SweepOutcome {
        jobs,
        runs_dir,
        table_path,
        recording_path,
        seconds,
        summary,
        protocols,
        trained: n_trained,
        queue,
    })
}

/// Opens a looked-up sweep: its folders prepared, its recording opened with
/// the units found whole's aggregates first (so the views a user sees first
/// fill first), then every found run's series (none of it read without a
/// recording).
fn stage<'a>(plan: Plan<'a>, sweep: &'a SweepArgs, found: &[Job], to_train: Vec<Job>) -> Result<Staged<'a>> {
    plan.prepare()?;
    plan.restore_tables(found)?;
    let log = RunLog::open(plan.fig, sweep, &plan.jobs)?;
    let pending: Vec<(UnitKind, usize)> = sweep
        .units
        .iter()
        .map(|&u| (u, to_train.iter().filter(|j| j.unit == u).count()))
        .collect();
    if log.records() {
        for &(u, _) in pending.iter().filter(|p| p.1 == 0) {
            plan.log_aggregates(u, &log)?;
        }
        for j in found {
            log.loaded_run(&plan.load(j)?)?;
            // (With the sink before the next run: a sweep's found runs are
            // never all queued in memory.)
            log.flush()?;
        }
    }
    if !found.is_empty() {
        println!(
            "{}: {} of {} runs found on disk (same config), {} to train",
            plan.fig.binary,
            found.len(),
            plan.jobs.len(),
            to_train.len()
        );
    }
    Ok(Staged {
        plan,
        sweep,
        log,
        to_train,
        pending: std::sync::Mutex::new(pending),
    })
}

/// Stage 3: trains every sweep's missing jobs from one queue, most expensive
/// first, with progress bars, each run logged as it goes and committed as
/// soon as it finishes (a unit's aggregates logged when its last seed is).
/// Returns how many runs each sweep trained, and how the queue used its threads.
fn train_missing(staged: &[Staged<'_>], threads: usize) -> Result<(Vec<usize>, QueueUse)> {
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
    // Seconds in jobs and in training iterations, summed over the workers.
    let used = std::sync::Mutex::new((0.0f64, 0.0f64));
    let queue_start = Instant::now();
    let ran = run_parallel(&queue, threads, cost, |&(i, job)| {
        let job_start = Instant::now();
        let (plan, log) = (&staged[i].plan, &staged[i].log);
        let bar = multi.add(ProgressBar::new(iterations(i) as u64));
        bar.set_style(run_style.clone());
        let fig_tag = if names.len() == 1 {
            String::new()
        } else {
            format!("{} ", plan.fig.experiment)
        };
        bar.set_prefix(format!("{fig_tag}{}#{}", job.unit, job.seed_index));
        let (run, step_seconds) = train_one(plan, &job, log, |it, ret| {
            let delta = (it as u64).saturating_sub(bar.position());
            bar.inc(delta);
            overall.inc(delta);
            bar.set_message(format!("return {ret:.3}"));
        })?;
        plan.commit(&run)?;
        // The run is on disk and in the recording now: nothing of it is kept.
        drop(run);
        let unit_done = {
            let mut pending = staged[i].pending.lock().expect("a worker panicked");
            let left = pending.iter_mut().find(|p| p.0 == job.unit).expect("a sweep's unit");
            left.1 -= 1;
            left.1 == 0
        };
        if unit_done && log.records() {
            plan.log_aggregates(job.unit, log)?;
        }
        bar.finish_and_clear();
        let mut used = used.lock().expect("a worker panicked");
        used.0 += job_start.elapsed().as_secs_f64();
        used.1 += step_seconds;
        Ok(i)
    })?;
    overall.finish_and_clear();
    let mut per_sweep = vec![0; staged.len()];
    for i in ran {
        per_sweep[i] += 1;
    }
    let (job_seconds, step_seconds) = used.into_inner().expect("a worker panicked");
    let queue = QueueUse {
        wall_seconds: queue_start.elapsed().as_secs_f64(),
        threads: threads.clamp(1, queue.len().max(1)),
        job_seconds,
        step_seconds,
    };
    Ok((per_sweep, queue))
}

/// Trains one job: logs every evaluation (and seed 0's scenes), counts the
/// final protocol and saves the networks. Returns the run and its seconds in training iterations.
fn train_one(plan: &Plan<'_>, job: &Job, log: &RunLog, progress: impl Fn(usize, f64)) -> Result<(FinishedRun, f64)> {
    let fig = plan.fig;
    let t0 = Instant::now();
    let mut eval_messages = Vec::new();
    let TrainedRun {
        points,
        trainer,
        final_eval,
        step_seconds,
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
    let run = FinishedRun {
        job: *job,
        points,
        sent_codes: proto.sent,
        received_codes: proto.received,
        eval_messages,
        seconds: t0.elapsed().as_secs_f64(),
    };
    Ok((run, step_seconds))
}

/// Stage 4: every run's final protocol to the recording, one run read back
/// at a time (the recording flushed after each, so neither holds a sweep's
/// protocols); returns per unit the protocols' message entropy and speaker
/// consistency, mean over its seeds.
fn log_protocols(plan: &Plan<'_>, jobs: &[Job], units: &[UnitKind], log: &RunLog) -> Result<Vec<(UnitKind, f64, f64)>> {
    let axes = plan.fig.task.protocol_axes();
    let mut per_run = Vec::with_capacity(jobs.len());
    for j in jobs {
        let run = plan.load(j)?;
        log.protocol(&run, plan.fig.train.iterations, axes)?;
        log.flush()?;
        per_run.push((j.unit, analysis::protocol_metric_pair(&run.sent_codes)));
    }
    Ok(units
        .iter()
        .map(|&u| {
            let (h, sc) = analysis::mean_pairs(per_run.iter().filter(|r| r.0 == u).map(|r| r.1));
            (u, h, sc)
        })
        .collect())
}

/// The per-unit summary of this sweep's runs, read back from their tables
/// with the very computation of Table 4 (so the two cannot disagree), one
/// unit's runs at a time.
fn summarise(plan: &Plan<'_>, jobs: &[Job], units: &[UnitKind]) -> Result<Vec<Table4Row>> {
    let paths: Vec<PathBuf> = jobs.iter().map(|j| plan.table_path(j)).collect();
    let rows = analysis::table4_of_cells(tables::group_by_cell(paths), |_, _| Ok(()))?;
    Ok(units
        .iter()
        .filter_map(|u| rows.iter().find(|r| r.unit == u.name()).cloned())
        .collect())
}

/// The notebook's outcome: the summary beside the paper, the final protocols'
/// metrics and the wall time.
fn outcome_markdown(
    fig: &Figure,
    (summary, protocols): (&[Table4Row], &[(UnitKind, f64, f64)]),
    runs: usize,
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
        let (h, sc) = protocol_of(protocols, u);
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
        runs,
        fig.train.iterations,
        trained,
        seconds,
        threads,
        runs - trained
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
/// table (its runs' tables one after another), its resolved config and its
/// pictures, from the runs' tables and records as read back. Returns the
/// table's path.
fn write_whole_figure(plan: &Plan<'_>, sweep: &SweepArgs) -> Result<Option<PathBuf>> {
    let all: Vec<Job> = if sweep.shard.is_whole() {
        plan.jobs.clone()
    } else {
        let (found, missing) = plan.look_up(&plan.all_jobs, false)?;
        if !missing.is_empty() {
            return Ok(None);
        }
        // Another slice's run may be committed (its record) without its
        // table yet, or for good if that slice was killed between the two.
        plan.restore_tables(&found)?;
        found
    };
    let fig = plan.fig;
    let paths: Vec<PathBuf> = all.iter().map(|j| plan.table_path(j)).collect();
    let path = plan.data_dir.join(format!("{}.csv", fig.binary));
    tables::concat_csv(&paths, &path)?;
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
    let source = crate::reports::figures::RunSource {
        jobs: &all,
        load: &|j| plan.load(j),
    };
    let cells = tables::group_by_cell(paths);
    crate::reports::figures::sweep_figures(fig, &source, &cells, &sweep.out_dir.join("figures"))?;
    Ok(Some(path))
}

/// Prints what a sweep produced: the summary beside the paper's Table 4, the
/// wall time and where the table and the recording went.
pub fn print_outcome(fig: &Figure, out: &SweepOutcome) {
    println!("{}: {}", fig.binary, fig.task.describe());
    print_summary(fig.experiment, &out.summary);
    println!("final protocols, mean over seeds: message entropy H(m) / speaker consistency I(input; m), bits");
    for row in &out.summary {
        let u = UnitKind::from_name(&row.unit).expect("a sweep's unit");
        let (h, sc) = out.protocol_metrics(u);
        println!("{:<8} {h:>6.2} / {sc:.2}", u.label());
    }
    println!(
        "{} runs ({} trained in {:.1} s, {} found on disk)",
        out.jobs.len(),
        out.trained,
        out.seconds,
        out.jobs.len() - out.trained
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
