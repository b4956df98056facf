//! The paper's experiments, as data: environment, message size, channel, budget.
//!
//! Budgets are read off the paper's figures (the text gives none); the quick
//! budgets are ours, for a look in about a minute. Every binary and the
//! `reproduce` sweep take their experiment from here, so that one experiment has
//! one definition.

use serde::Serialize;

use crate::channel::Channel;
use crate::config::{TrainArgs, TrainConfig};
use crate::dial::MatrixSetup;
use crate::experiment::{Figure, SweepArgs, Task};

/// EWMA weight per iteration of the smoothed amplitude (paper Fig. 8: 5e-5).
pub const EWMA_ALPHA: f64 = 5e-5;

/// A figure from its names, task, config and protocol episodes.
fn figure(
    binary: &'static str,
    experiment: &'static str,
    (title, paper_words): (&'static str, &'static str),
    task: Task,
    train: TrainConfig,
    protocol_episodes: usize,
) -> Figure {
    Figure {
        binary,
        experiment,
        title,
        paper_words,
        task,
        train,
        ewma_alpha: EWMA_ALPHA,
        protocol_episodes,
    }
}

/// The shared trainer defaults with a budget, `--quick`'s smaller budget (which
/// also caps the seeds per unit), then the user's flags, in that order.
fn resolve(base: TrainConfig, quick: (usize, usize), sweep: &mut SweepArgs, flags: &TrainArgs) -> TrainConfig {
    let mut train = base;
    if sweep.quick {
        train.iterations = quick.0;
        sweep.seeds = sweep.seeds.min(quick.1);
    }
    flags.apply(&mut train);
    train
}

/// A Matrix experiment of the paper.
#[derive(Debug, Clone, Serialize)]
pub struct MatrixPreset {
    /// The figure binary that runs it.
    pub binary: &'static str,
    /// The figure's title (notebook pages, pictures).
    pub title: &'static str,
    /// The paper's description of the figure.
    pub paper_words: &'static str,
    /// Experiment name in tables.
    pub experiment: &'static str,
    /// Environment and channel.
    pub setup: MatrixSetup,
    /// Training iterations (read off the paper's figure).
    pub iterations: usize,
    /// `--quick` iterations.
    pub quick_iterations: usize,
    /// `--quick` seeds per unit.
    pub quick_seeds: usize,
}

impl MatrixPreset {
    /// This experiment's trainer config: defaults, budget, `--quick`, the user's flags.
    pub fn train_config(&self, sweep: &mut SweepArgs, flags: &TrainArgs) -> TrainConfig {
        let base = TrainConfig {
            iterations: self.iterations,
            ..TrainConfig::default()
        };
        resolve(base, (self.quick_iterations, self.quick_seeds), sweep, flags)
    }

    /// The figure of this experiment with a (possibly changed) task and a resolved
    /// config; the final protocol is counted over 2,000 evaluation episodes.
    pub fn figure(&self, task: Task, train: TrainConfig) -> Figure {
        figure(
            self.binary,
            self.experiment,
            (self.title, self.paper_words),
            task,
            train,
            2_000,
        )
    }

    /// Simple Matrix (Fig. 6): N = 3, M = 4, 2 bits, about 80k iterations.
    pub fn simple_matrix() -> Self {
        Self {
            binary: "fig6_simple_matrix",
            title: "Figure 6: DIAL on the Simple Matrix game",
            paper_words: "This figure shows the evolution of the mean return during training. We see that only the Straight Through Estimator method is able to achieve the maximum reward of 3 after 70k training iterations. The Discretize Regularize Unit, Straight Through Discretize Regularize Unit and the Straight Through Gumbel Softmax reach a reward of 2.9 after 40k training iterations. The Gumbel Softmax achieves the worst results. It reaches a reward of 2.7 after 20k training iterations.",
            experiment: "simple_matrix",
            setup: MatrixSetup {
                agents: 3,
                numbers: 4,
                bits: 2,
                channel: Channel::Identity,
            },
            iterations: 80_000,
            quick_iterations: 20_000,
            quick_seeds: 2,
        }
    }

    /// Complex Matrix (Figs. 7, 8): N = 5, M = 256, 8 bits, about 100k iterations.
    pub fn complex_matrix() -> Self {
        Self {
            binary: "fig7_complex_matrix",
            title: "Figure 7: DIAL on the Complex Matrix game",
            paper_words: "This figure shows the evolution of the mean return during training. We see that only the Straight Through Estimator method is able to achieve the maximum reward of 5 after 5k training iterations. The Discretize Regularize Unit, the Gumbel Softmax, the Straight Through Discretize Regularize Unit and the Straight Through Gumbel Softmax achieve a reward around 2.5 until they start improving after 15k training iterations. They reach a reward of 4.6 after 80k training iterations.",
            experiment: "complex_matrix",
            setup: MatrixSetup {
                agents: 5,
                numbers: 256,
                bits: 8,
                channel: Channel::Identity,
            },
            iterations: 100_000,
            quick_iterations: 20_000,
            quick_seeds: 2,
        }
    }

    /// Error correction (Figs. 10, 11): N = 10, M = 2, 3 bits, a copy corrupted with
    /// probability 1/2 by one flipped bit, about 50k iterations.
    pub fn error_correction() -> Self {
        Self {
            binary: "fig10_error_correction",
            title: "Figure 10: error correction over a noisy channel",
            paper_words: "This figure shows the evolution of the mean return during training. We see that only the Straight Through Estimator method is unable to learn in this environment. The Straight Through Estimator achieves a reward of 5 with peaks of 6.5. The other methods are able to reach a reward close to the maximum reward of 10. They reach their maximum return after 40k training iterations.",
            experiment: "error_correction",
            setup: MatrixSetup {
                agents: 10,
                numbers: 2,
                bits: 3,
                channel: Channel::BitFlip { p: 0.5, k: 1 },
            },
            iterations: 50_000,
            quick_iterations: 10_000,
            quick_seeds: 2,
        }
    }
}

/// The speaker-listener experiment of the paper (Fig. 9).
#[derive(Debug, Clone, Serialize)]
pub struct SlPreset {
    /// The figure binary that runs it.
    pub binary: &'static str,
    /// The figure's title (notebook pages, pictures).
    pub title: &'static str,
    /// The paper's description of the figure.
    pub paper_words: &'static str,
    /// Experiment name in tables.
    pub experiment: &'static str,
    /// Message size, channel, integration order.
    pub setup: crate::dial::SlSetup,
    /// Training iterations (environment steps; read off the paper's figure).
    pub iterations: usize,
    /// Evaluate every this many iterations (the paper: 50).
    pub eval_every: usize,
    /// Episodes per evaluation (the paper: 10).
    pub eval_episodes: usize,
    /// `--quick` iterations.
    pub quick_iterations: usize,
    /// `--quick` seeds per unit.
    pub quick_seeds: usize,
}

impl SlPreset {
    /// This experiment's trainer config: defaults, budget and evaluation protocol,
    /// `--quick`, the user's flags.
    pub fn train_config(&self, sweep: &mut SweepArgs, flags: &TrainArgs) -> TrainConfig {
        let base = TrainConfig {
            iterations: self.iterations,
            eval_every: self.eval_every,
            eval_episodes: self.eval_episodes,
            ..TrainConfig::default()
        };
        resolve(base, (self.quick_iterations, self.quick_seeds), sweep, flags)
    }

    /// The figure of this experiment with a (possibly changed) task and a resolved
    /// config; the final protocol is counted over 100 evaluation episodes.
    pub fn figure(&self, task: Task, train: TrainConfig) -> Figure {
        figure(
            self.binary,
            self.experiment,
            (self.title, self.paper_words),
            task,
            train,
            100,
        )
    }

    /// Speaker-listener (Fig. 9): 3-bit messages, a perfect channel, v3 physics,
    /// about 20k iterations, 10 evaluation episodes every 50 iterations.
    pub fn speaker_listener() -> Self {
        Self {
            binary: "fig9_speaker_listener",
            title: "Figure 9: DIAL on the speaker-listener scenario",
            paper_words: "This figure shows the evolution of the mean return during training. We see that all of the methods reach a first plateau at a return of -40 after 1k training iterations. Afterwards the curve of the Gumbel Softmax keeps rising until reaching a return of -20 after 17.5k training iterations. The other methods remain at a return of -40 until 11k training iterations have been done. Then the curves of the Discretize Regularize Unit, the Straight Through Discretize Regularize Unit and the Straight Through Gumbel Softmax start rising as well. The Discretize Regularize Unit and the Straight Through Gumbel Softmax manage to reach a return of -25 after 17.5k training iterations. The Discretize Regularize Unit reaches a return of -27 and the Straight Through Estimator reaches a return of -30.",
            experiment: "speaker_listener",
            setup: crate::dial::SlSetup {
                bits: 3,
                channel: Channel::Identity,
                integration: crate::env::Integration::V3,
            },
            iterations: 20_000,
            eval_every: 50,
            eval_episodes: 10,
            quick_iterations: 10_000,
            quick_seeds: 2,
        }
    }
}
