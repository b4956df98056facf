//! The trainer interface: what a sweep needs of any environment and its DIAL
//! trainer, and the one training loop that drives them.
//!
//! A [`Task`] is an environment with its message size and channel (the Matrix
//! game, the speaker-listener scenario, a test's toy game): it describes
//! itself, validates itself and builds a fresh [`Trainer`] for a unit and a
//! seed (or loads a saved one). A [`Trainer`] is one run: it trains one
//! iteration at a time, evaluates greedily, measures the communication
//! metrics, counts its final protocol and saves its networks. Every sweep,
//! table, figure, resume, shard and benchmark goes through these two traits
//! only, so a new environment is one module with one implementation of each
//! and one entry in the suite's registry (`dialbits::experiments::registry`).

use std::fmt::Debug;
use std::path::Path;

use ndarray::Array2;

use crate::communication::diagnostics::GradientDiagnostics;
use crate::communication::metrics::CommMetrics;
use crate::communication::units::UnitKind;
use crate::error::Result;
use crate::learning::config::{Checked, TrainConfig};
use crate::rng::{derive_seed, rng_from_seed, Rng};
use crate::schema::EvalPoint;

/// A listener's path in one evaluation episode, for drawing (tasks with a
/// spatial scene; the Matrix games have none).
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Landmark positions.
    pub landmarks: Vec<[f32; 2]>,
    /// Landmark colours (RGB in [0, 1]).
    pub colors: Vec<[f64; 3]>,
    /// The goal's index.
    pub goal: usize,
    /// The agent's positions, from the start through every step.
    pub path: Vec<[f32; 2]>,
}

/// What one greedy evaluation measured, the same for every task.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Mean episode return.
    pub mean_return: f64,
    /// Mean |x| of the senders' logits.
    pub amplitude: f64,
    /// Messages of the first evaluation episodes, one row per (episode, sender),
    /// bits as 0/1, as the recording shows them.
    pub messages: Array2<u8>,
    /// The first episodes' scenes (empty for tasks without one).
    pub scenes: Vec<Scene>,
}

/// A run's protocol, counted over many evaluation episodes.
#[derive(Debug, Clone)]
pub struct Protocol {
    /// Mean episode return over those episodes.
    pub mean_return: f64,
    /// counts\[observation\]\[message\] as sent.
    pub sent: Array2<u64>,
    /// counts\[observation\]\[message\] as received, after the channel.
    pub received: Array2<u64>,
}

/// One run of DIAL on one task: networks, optimizer state, environment, RNG.
pub trait Trainer: Send {
    /// One training iteration; reports its loss, amplitude and finished
    /// training returns into `window`.
    fn train_iteration(&mut self, window: &mut TrainWindow) -> Result<()>;
    /// Greedy evaluation over `episodes` fresh episodes, units in evaluation mode.
    fn evaluate(&self, episodes: usize, rng: &mut Rng) -> Result<Evaluation>;
    /// The mean return over `episodes` fresh greedy episodes with the units in
    /// training mode (noise and relaxation on, no exploration): beside
    /// [`Trainer::evaluate`]'s, the train/eval gap.
    fn train_mode_return(&self, episodes: usize, rng: &mut Rng) -> Result<f64>;
    /// Each unit's gradient estimate against the exact gradient
    /// ([`crate::communication::diagnostics`]); `None` where the task has none (the default) or
    /// the unit none (the baselines).
    fn gradient_diagnostics(&self, _rng: &mut Rng) -> Result<Option<GradientDiagnostics>> {
        Ok(None)
    }
    /// The communication metrics of the current networks (their own stream `rng`).
    fn comm_metrics(&self, rng: &mut Rng) -> Result<CommMetrics>;
    /// The protocol: observation x message counts over `episodes` evaluation episodes.
    fn protocol(&self, episodes: usize, rng: &mut Rng) -> Result<Protocol>;
    /// Writes the trained networks to `path` (JSON, atomically).
    fn save(&self, path: &Path) -> Result<()>;
    /// Replaces the channel between senders and receivers (the `evaluate`
    /// binary's `--flip-prob`/`--flip-bits`); checked against the message size.
    fn set_channel(&mut self, _channel: crate::communication::channel::Channel) -> Result<()> {
        Err(crate::error::DiscoError::invalid(
            "channel",
            "given",
            "this task's trainer cannot change its channel",
        ))
    }
}

/// Where a run's final evaluation drew its episodes from: the run's
/// evaluation stream (seeded from its seed) at the word it had reached, so
/// that a saved run's final evaluation can be replayed exactly (`evaluate
/// --final`). Saved beside the networks as `<run>.final_eval.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FinalEvaluation {
    /// The iteration it was made at (the run's last).
    pub iteration: usize,
    /// Its episodes.
    pub episodes: usize,
    /// The evaluation stream's seed.
    pub stream_seed: u64,
    /// The stream's ChaCha word position before it (decimal: JSON numbers stop at 2^53).
    pub word_pos: String,
    /// Its mean return, as the run record has it.
    pub eval_return: f64,
}

impl FinalEvaluation {
    /// The evaluation stream where the final evaluation began.
    pub fn stream(&self) -> Result<Rng> {
        let pos: u128 = self
            .word_pos
            .parse()
            .map_err(|_| crate::error::DiscoError::invalid("word_pos", &self.word_pos, "not a stream position"))?;
        let mut rng = rng_from_seed(self.stream_seed);
        rng.set_word_pos(pos);
        Ok(rng)
    }
}

/// A trained run: its evaluation points, its trainer and where its final
/// evaluation drew from.
pub struct TrainedRun {
    /// One point per evaluation.
    pub points: Vec<EvalPoint>,
    /// The trained networks.
    pub trainer: Box<dyn Trainer>,
    /// The final evaluation's stream.
    pub final_eval: FinalEvaluation,
    /// Wall seconds spent in training iterations (the rest of the run's time
    /// is its evaluations and what `on_eval` did): for the sweep's overhead
    /// figures, never recorded (it differs from one run of a seed to the next).
    pub step_seconds: f64,
}

/// An environment with its message size and channel: what a figure trains on.
pub trait Task: Debug + Send + Sync {
    /// One line for the notebook (`Matrix game N = 5, M = 256, 8 bits, channel identity`).
    fn describe(&self) -> String;
    /// The task as JSON: part of every run's key (resume) and of the saved config.
    fn to_json(&self) -> serde_json::Value;
    /// Validates the task.
    fn check(&self) -> Result<()>;
    /// The checks a trainer config must pass on this task beyond its own
    /// (a regime or head the task's trainer does not have), so a figure
    /// refuses it before it writes anything.
    fn check_config(&self, _train: &TrainConfig) -> Result<()> {
        Ok(())
    }
    /// The checks a unit must pass on this task (a message too wide for it,
    /// a method the task's trainer does not implement), so a sweep refuses
    /// it before it trains or writes anything. By default a task's trainer
    /// sends messages through the unit's pathwise gradient only: the
    /// score-function method and RIAL are refused (the built-in tasks
    /// implement both).
    fn check_unit(&self, unit: UnitKind, train: &TrainConfig) -> Result<()> {
        let built = unit.build(train.unit_params())?;
        match built.discretizer().estimator() {
            crate::communication::units::Estimator::Pathwise => Ok(()),
            other => Err(crate::error::DiscoError::invalid(
                "units",
                unit.name(),
                format!("this task's trainer has only the pathwise units' message path, not the {other:?} method (name other --units)"),
            )),
        }
    }
    /// Names of the protocol matrices' axes (rows, columns).
    fn protocol_axes(&self) -> [&'static str; 2];
    /// Whether the channel corrupts messages (then the protocol is also shown as received).
    fn noisy_channel(&self) -> bool;
    /// An estimate of one training iteration's cost: the multiply-adds of its
    /// dense products, forward and backward. Only its ratios matter: sweeps
    /// order their queue of runs by iterations x this, longest first.
    fn cost_per_iteration(&self, train: &TrainConfig) -> f64;
    /// Whether its trainers measure the gradient diagnostics
    /// ([`Trainer::gradient_diagnostics`]; the recordings lay out their views).
    fn has_gradient_diagnostics(&self) -> bool {
        false
    }
    /// Whether evaluations draw a scene ([`Evaluation::scenes`]).
    fn has_scenes(&self) -> bool {
        false
    }
    /// A fresh run of `unit` with networks initialised from `seed`.
    fn build(&self, train: &Checked<TrainConfig>, unit: UnitKind, seed: u64) -> Result<Box<dyn Trainer>>;
    /// A run saved by [`Trainer::save`]; a file of another task or shape is a clear error.
    fn load(&self, path: &Path) -> Result<Box<dyn Trainer>>;
}

/// Trains one run of `unit` on `task`: `train.iterations` iterations,
/// evaluating every `eval_every` (and at the end), each point handed to
/// `on_eval` with its evaluation (progress, recording). The evaluations and
/// the metrics draw from their own streams (`eval`, `metrics` of the run's
/// seed), so measuring changes neither training nor the returns.
/// `ewma_alpha` smooths the training amplitude per update (paper Fig. 8: 5e-5).
pub fn train_run(
    task: &dyn Task,
    train: &Checked<TrainConfig>,
    unit: UnitKind,
    seed: u64,
    ewma_alpha: f64,
    mut on_eval: impl FnMut(&EvalPoint, &Evaluation) -> Result<()>,
) -> Result<TrainedRun> {
    let mut trainer = task.build(train, unit, seed)?;
    let stream_seed = derive_seed(seed, &["eval"]);
    let mut eval_rng = rng_from_seed(stream_seed);
    let mut final_eval = None;
    let mut metric_rng = rng_from_seed(derive_seed(seed, &["metrics"]));
    let mut train_mode_rng = rng_from_seed(derive_seed(seed, &["train-mode"]));
    let mut gradient_rng = rng_from_seed(derive_seed(seed, &["gradient"]));
    let mut points = Vec::with_capacity(train.iterations / train.eval_every + 1);
    let mut window = TrainWindow::new(ewma_alpha);
    // Timed per stretch between evaluations: two clock reads per evaluation.
    let (mut step_seconds, mut stretch) = (0.0, std::time::Instant::now());
    for it in 1..=train.iterations {
        trainer.train_iteration(&mut window)?;
        if it % train.eval_every == 0 || it == train.iterations {
            step_seconds += stretch.elapsed().as_secs_f64();
            let word_pos = eval_rng.get_word_pos();
            let ev = trainer.evaluate(train.eval_episodes, &mut eval_rng)?;
            if it == train.iterations {
                final_eval = Some(FinalEvaluation {
                    iteration: it,
                    episodes: train.eval_episodes,
                    stream_seed,
                    word_pos: word_pos.to_string(),
                    eval_return: ev.mean_return,
                });
            }
            let measured = Measured {
                eval_return: ev.mean_return,
                eval_amplitude: ev.amplitude,
                train_mode_return: trainer.train_mode_return(train.eval_episodes, &mut train_mode_rng)?,
                epsilon: f64::from(train.epsilon(it)),
                comm: trainer.comm_metrics(&mut metric_rng)?,
                gradient: trainer
                    .gradient_diagnostics(&mut gradient_rng)?
                    .unwrap_or(GradientDiagnostics::NONE),
            };
            let p = window.point(it, &measured);
            on_eval(&p, &ev)?;
            points.push(p);
            stretch = std::time::Instant::now();
        }
    }
    let final_eval = final_eval.expect("the last iteration is always evaluated");
    Ok(TrainedRun {
        points,
        trainer,
        final_eval,
        step_seconds,
    })
}

/// Reads a saved run from `path` (JSON): a missing file, or one that is not a
/// saved `what` run (another task's, a corrupt one), is a clear error naming it.
pub fn read_saved<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| crate::error::DiscoError::io("read", path, e))?;
    serde_json::from_str(&text).map_err(|e| crate::error::DiscoError::Malformed {
        path: path.to_path_buf(),
        why: format!("not a saved {what} run: {e}"),
    })
}

/// A loaded run's setup against the one asked for: a run of another task or
/// shape is a clear error naming the file and both.
pub fn expect_setup<S: Task + PartialEq>(path: &Path, saved: &S, wanted: &S) -> Result<()> {
    if saved == wanted {
        return Ok(());
    }
    Err(crate::error::DiscoError::Malformed {
        path: path.to_path_buf(),
        why: format!("a run of {}, not of {}", saved.describe(), wanted.describe()),
    })
}

/// What one evaluation point measured beside training: every column of an
/// [`crate::schema::EvalPoint`] that is not the training window's.
#[derive(Debug, Clone)]
pub struct Measured {
    /// Mean greedy return, units in evaluation mode.
    pub eval_return: f64,
    /// Mean |x| in those episodes.
    pub eval_amplitude: f64,
    /// Mean greedy return, units in training mode.
    pub train_mode_return: f64,
    /// Exploration epsilon.
    pub epsilon: f64,
    /// The communication metrics.
    pub comm: CommMetrics,
    /// The gradient diagnostics ([`GradientDiagnostics::NONE`] where there are none).
    pub gradient: GradientDiagnostics,
}

/// What training measured between two evaluations, and the per-update EWMA of the
/// amplitude (bias-corrected, as pandas' `adjust=True`): the training columns of
/// an [`crate::schema::EvalPoint`].
#[derive(Debug, Clone)]
pub struct TrainWindow {
    alpha: f64,
    loss: f64,
    amp: f64,
    updates: usize,
    ret: f64,
    returns: usize,
    ew_num: f64,
    ew_den: f64,
}

impl TrainWindow {
    /// An empty window; `alpha` is the EWMA weight per update.
    pub fn new(alpha: f64) -> Self {
        Self {
            alpha,
            loss: 0.0,
            amp: 0.0,
            updates: 0,
            ret: 0.0,
            returns: 0,
            ew_num: 0.0,
            ew_den: 0.0,
        }
    }

    /// One update's loss and amplitude.
    pub fn update(&mut self, loss: f64, amplitude: f64) {
        self.loss += loss;
        self.amp += amplitude;
        self.updates += 1;
        self.ew_num = (1.0 - self.alpha) * self.ew_num + amplitude;
        self.ew_den = (1.0 - self.alpha) * self.ew_den + 1.0;
    }

    /// One training return (an episode's, or a batch's mean).
    pub fn training_return(&mut self, r: f64) {
        self.ret += r;
        self.returns += 1;
    }

    /// The evaluation point at `iteration` with what the evaluation
    /// measured; starts the next window (the EWMA goes on).
    pub fn point(&mut self, iteration: usize, m: &Measured) -> crate::schema::EvalPoint {
        let c = self.updates.max(1) as f64;
        let comm = &m.comm;
        let p = crate::schema::EvalPoint {
            iteration,
            eval_return: m.eval_return,
            comm_amplitude: self.amp / c,
            comm_amplitude_ewma: if self.ew_den > 0.0 {
                self.ew_num / self.ew_den
            } else {
                0.0
            },
            eval_amplitude: m.eval_amplitude,
            train_loss: self.loss / c,
            train_return: if self.returns == 0 {
                f64::NAN
            } else {
                self.ret / self.returns as f64
            },
            epsilon: m.epsilon,
            message_entropy: comm.message_entropy,
            speaker_consistency: comm.speaker_consistency,
            causal_influence: comm.causal_influence,
            eval_train_mode_return: m.train_mode_return,
            grad_cosine: m.gradient.cosine,
            grad_bias: m.gradient.bias,
            grad_variance: m.gradient.variance,
            grad_norm: m.gradient.norm,
        };
        (self.loss, self.amp, self.updates, self.ret, self.returns) = (0.0, 0.0, 0, 0.0, 0);
        p
    }
}
