//! What a figure's sweep is made of: its flags ([`SweepArgs`]), its jobs
//! (unit x seed, each with a seed derived from one base seed), the figure it
//! runs ([`Figure`]: task, checked config, names), a finished run, and where
//! its outputs go. The driver that runs a sweep is [`crate::sweeps::driver`]; the
//! recording is [`crate::recording::runlog`]; the pictures are [`crate::reports::figures`].

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::ser::SerializeStruct;
use serde::Serialize;

use crate::communication::units::UnitKind;
use crate::error::{DiscoError, Result};
use crate::experiments::results::{RunKey, Shard};
use crate::learning::config::{Checked, TrainConfig};
use crate::learning::task::Task;
use crate::rng::derive_seed;
use crate::schema::EvalPoint;

/// EWMA weight per update of the smoothed communication amplitude (paper
/// Fig. 8: 5e-5 per iteration).
pub const EWMA_ALPHA: f64 = 5e-5;

/// Most worker threads a sweep accepts (a typo like `--threads 100000` would
/// otherwise start that many threads).
pub const MAX_THREADS: usize = 256;

/// The flags every sweep binary shares.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// Units to run, comma-separated: the paper's dru, ste, gs, st-dru, st-gs, the baselines no-comm (channel cut) and continuous (no discretization), and beyond the paper reinforce (the score-function estimator) and rial (message Q-learning, no gradient through the channel)
    #[arg(long, value_delimiter = ',', value_parser = crate::flags::unit_choice(), default_values_t = UnitKind::ALL.to_vec())]
    pub units: Vec<UnitKind>,
    /// Seeds per unit (the paper: 5)
    #[arg(long, default_value_t = 5)]
    pub seeds: usize,
    /// Base seed; every run's seed derives from it, the experiment, the unit and the seed index
    #[arg(long, default_value_t = 0)]
    pub base_seed: u64,
    /// Worker threads (runs go in parallel; 0 = one per core; at most the number of runs and 256)
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Where to write the recording [default: recordings/<binary>.rrd]
    #[arg(long)]
    pub recording: Option<PathBuf>,
    /// Folder for result tables (`<out>/data/`) and summaries [default: analysis; with --quick, analysis/quick, which git ignores, so a quick look never writes over the committed outputs]
    #[arg(
        long,
        default_value = "analysis",
        hide_default_value = true,
        default_value_if("quick", "true", Some(QUICK_OUT_DIR))
    )]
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
    /// Published run sets (`analysis/runs/<set>`) to import into --out-dir first, so their runs are found on disk and not trained again (a sweep continued on another machine); repeatable
    #[arg(long, action = clap::ArgAction::Append)]
    pub resume_from: Vec<PathBuf>,
    /// Rerun's own options: watch the sweep live (`--connect`, `--spawn`, `--serve`) instead of writing a file
    #[command(flatten)]
    pub viewer: crate::flags::ViewerArgs,
}

fn parse_shard(s: &str) -> std::result::Result<Shard, String> {
    s.parse::<Shard>().map_err(|e| e.to_string())
}

/// Where a `--quick` run writes unless `--out-dir` says otherwise (ignored by git).
pub const QUICK_OUT_DIR: &str = "analysis/quick";

impl SweepArgs {
    /// The defaults of every flag with results under `out_dir`, no recording
    /// (tests, benchmarks and programs that build a sweep themselves).
    pub fn defaults(out_dir: &Path) -> Self {
        Self {
            units: UnitKind::ALL.to_vec(),
            seeds: 5,
            base_seed: 0,
            threads: 0,
            recording: None,
            out_dir: out_dir.to_path_buf(),
            quick: false,
            no_recording: true,
            shard: Shard::WHOLE,
            overwrite: false,
            resume_from: Vec::new(),
            viewer: Default::default(),
        }
    }

    /// Checks the values that clap cannot: at least one unit and seed, and a
    /// thread count no larger than the runs of the sweep (or [`MAX_THREADS`]).
    pub fn check(&self) -> Result<()> {
        self.viewer.file(self.recording.as_deref())?;
        if self.seeds == 0 {
            return Err(DiscoError::invalid("seeds", 0, "must be at least 1"));
        }
        if self.units.is_empty() {
            return Err(DiscoError::invalid("units", "(none)", "name at least one unit"));
        }
        let runs = self.units.len() * self.seeds;
        if self.threads > runs.min(MAX_THREADS) {
            return Err(DiscoError::invalid(
                "threads",
                self.threads,
                format!("more threads than the {runs} runs of the sweep (or {MAX_THREADS}) would only idle"),
            ));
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

/// The seed of run `seed_index` of `unit` in `experiment`'s sweep from `base_seed`.
pub fn job_seed(experiment: &str, base_seed: u64, unit: UnitKind, seed_index: usize) -> u64 {
    derive_seed(base_seed, &[experiment, unit.name(), &seed_index.to_string()])
}

/// The jobs of a sweep, units outer, seeds inner.
pub fn jobs(experiment: &str, base_seed: u64, units: &[UnitKind], seeds: usize) -> Vec<Job> {
    units
        .iter()
        .flat_map(|&unit| {
            (0..seeds).map(move |k| Job {
                unit,
                seed_index: k,
                seed: job_seed(experiment, base_seed, unit, k),
            })
        })
        .collect()
}

/// Runs `f` on every job on `threads` workers, taking the jobs from one queue
/// ordered by `cost`, most expensive first (equal costs keep their order), so
/// that the cheap jobs fill the end and no worker idles while another finishes
/// a long one. Results come back in the jobs' order. After a job fails no new
/// job starts, and the first error is returned.
pub fn run_parallel<J: Sync, T: Send>(
    jobs: &[J],
    threads: usize,
    cost: impl Fn(&J) -> f64,
    f: impl Fn(&J) -> Result<T> + Sync,
) -> Result<Vec<T>> {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|&a, &b| cost(&jobs[b]).total_cmp(&cost(&jobs[a])));
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let results: Vec<std::sync::Mutex<Option<Result<T>>>> = jobs.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, jobs.len().max(1)) {
            scope.spawn(|| {
                while !failed.load(Ordering::Relaxed) {
                    let Some(&i) = order.get(next.fetch_add(1, Ordering::Relaxed)) else {
                        break;
                    };
                    let r = f(&jobs[i]);
                    if r.is_err() {
                        failed.store(true, Ordering::Relaxed);
                    }
                    *results[i].lock().expect("a worker panicked") = Some(r);
                }
            });
        }
    });
    let mut out = Vec::with_capacity(jobs.len());
    let mut first_error = None;
    for r in results {
        match r.into_inner().expect("a worker panicked") {
            Some(Ok(v)) => out.push(v),
            Some(Err(e)) => {
                first_error.get_or_insert(e);
            }
            None => {}
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

/// Everything that defines a figure's sweep.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Binary name (`fig7_complex_matrix`): recording and table file names.
    pub binary: &'static str,
    /// Experiment name in tables (`complex_matrix`).
    pub experiment: &'static str,
    /// Title for the notebook page.
    pub title: &'static str,
    /// The paper's words for the figure (its description).
    pub paper_words: &'static str,
    /// What it trains on.
    pub task: Arc<dyn Task>,
    /// The trainer's hyperparameters, resolved and checked.
    pub train: Checked<TrainConfig>,
    /// EWMA weight for the smoothed amplitude (paper Fig. 8: 5e-5).
    pub ewma_alpha: f64,
    /// Episodes for the final protocol (observation x message) counts.
    pub protocol_episodes: usize,
}

impl Figure {
    /// A figure of `task` with `train` checked once (a bad task or value is an
    /// error before anything is written).
    pub fn new(
        binary: &'static str,
        experiment: &'static str,
        (title, paper_words): (&'static str, &'static str),
        task: Arc<dyn Task>,
        train: TrainConfig,
        protocol_episodes: usize,
    ) -> Result<Self> {
        task.check()?;
        task.check_config(&train)?;
        Ok(Self {
            binary,
            experiment,
            title,
            paper_words,
            task,
            train: train.checked()?,
            ewma_alpha: EWMA_ALPHA,
            protocol_episodes,
        })
    }

    /// Everything a run's result depends on: the key of its record on disk
    /// ([`crate::experiments::results`]). A run with the same key is never trained twice.
    pub fn run_key(&self, job: &Job) -> RunKey {
        serde_json::json!({
            "binary": self.binary,
            "experiment": self.experiment,
            "unit": job.unit,
            "seed_index": job.seed_index,
            "seed": job.seed,
            "task": self.task.to_json(),
            "train": *self.train,
            "ewma_alpha": self.ewma_alpha,
            "protocol_episodes": self.protocol_episodes,
        })
    }
}

impl Serialize for Figure {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Figure", 8)?;
        st.serialize_field("binary", self.binary)?;
        st.serialize_field("experiment", self.experiment)?;
        st.serialize_field("title", self.title)?;
        st.serialize_field("paper_words", self.paper_words)?;
        st.serialize_field("task", &self.task.to_json())?;
        st.serialize_field("train", &*self.train)?;
        st.serialize_field("ewma_alpha", &self.ewma_alpha)?;
        st.serialize_field("protocol_episodes", &self.protocol_episodes)?;
        st.end()
    }
}

/// A finished run.
#[derive(Debug)]
pub struct FinishedRun {
    /// The job.
    pub job: Job,
    /// Its evaluation points.
    pub points: Vec<EvalPoint>,
    /// counts\[observation\]\[message\] as sent, from `protocol_episodes` evaluation episodes.
    pub sent_codes: ndarray::Array2<u64>,
    /// counts\[observation\]\[message\] as received, after the channel.
    pub received_codes: ndarray::Array2<u64>,
    /// The messages of the first evaluation episodes at each evaluation point
    /// (rows: episode x agent, columns: bits), as the recording shows them.
    pub eval_messages: Vec<ndarray::Array2<u8>>,
    /// Wall time of the run (when it was trained).
    pub seconds: f64,
}

/// The resolved configuration of a figure, as saved next to its results.
#[derive(Debug, Serialize)]
pub struct ResolvedConfig<'a> {
    /// The figure.
    pub figure: &'a Figure,
    /// Units.
    pub units: Vec<&'static str>,
    /// Seeds per unit.
    pub seeds: usize,
    /// Base seed.
    pub base_seed: u64,
    /// Every run's seed.
    pub jobs: &'a [Job],
}

/// The file stem of a run's outputs (`st-dru-seed3`).
pub fn run_stem(job: &Job) -> String {
    format!("{}-seed{}", job.unit, job.seed_index)
}

/// Where a figure's per-run records and tables go: `<out>/data/runs/<binary>/`.
pub fn runs_dir(out_dir: &Path, binary: &str) -> PathBuf {
    out_dir.join("data").join("runs").join(binary)
}

/// Where a figure's trained networks are saved: `<out>/data/networks/<binary>/`,
/// one `<unit>-seed<k>.json` per run ([`crate::learning::task::Trainer::save`]).
pub fn networks_dir(out_dir: &Path, binary: &str) -> PathBuf {
    out_dir.join("data").join("networks").join(binary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// One worker takes the jobs most expensive first (ties in their order);
    /// results come back in the jobs' order whatever the thread count.
    #[test]
    fn the_queue_runs_the_longest_jobs_first_and_returns_in_job_order() {
        let costs = [1.0, 5.0, 3.0, 5.0, 0.5];
        let started = Mutex::new(Vec::new());
        let out = run_parallel(
            &[0usize, 1, 2, 3, 4],
            1,
            |&j| costs[j],
            |&j| {
                started.lock().unwrap().push(j);
                Ok(j * 10)
            },
        )
        .unwrap();
        assert_eq!(*started.lock().unwrap(), vec![1, 3, 2, 0, 4]);
        assert_eq!(out, vec![0, 10, 20, 30, 40]);
        let jobs: Vec<usize> = (0..40).collect();
        let two = run_parallel(&jobs, 2, |&j| (j % 7) as f64, |&j| Ok(j * j)).unwrap();
        assert_eq!(two, jobs.iter().map(|j| j * j).collect::<Vec<_>>());
    }

    /// After a failing job no new job starts, and its error is returned.
    #[test]
    fn a_failed_job_stops_the_queue() {
        let started = Mutex::new(Vec::new());
        let r = run_parallel(
            &[0usize, 1, 2, 3],
            1,
            |_| 1.0,
            |&j| {
                started.lock().unwrap().push(j);
                if j == 1 {
                    Err(DiscoError::invalid("job", j, "fails"))
                } else {
                    Ok(j)
                }
            },
        );
        assert!(r.unwrap_err().to_string().contains("fails"));
        assert_eq!(*started.lock().unwrap(), vec![0, 1]);
    }
}
