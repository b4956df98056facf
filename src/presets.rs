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
use crate::experiment::SweepArgs;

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

    /// Simple Matrix (Fig. 6): N = 3, M = 4, 2 bits, about 80k iterations.
    pub fn simple_matrix() -> Self {
        Self {
            binary: "fig6_simple_matrix",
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

    /// Speaker-listener (Fig. 9): 3-bit messages, a perfect channel, v3 physics,
    /// about 20k iterations, 10 evaluation episodes every 50 iterations.
    pub fn speaker_listener() -> Self {
        Self {
            binary: "fig9_speaker_listener",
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
