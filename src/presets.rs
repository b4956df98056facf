//! The paper's experiments, as data: environment, message size, channel, budget.
//!
//! Budgets are read off the paper's figures (the text gives none); the quick
//! budgets are ours, for a look in about a minute. Every binary and the
//! `reproduce` sweep take their experiment from here, so that one experiment has
//! one definition.

use serde::Serialize;

use crate::channel::Channel;
use crate::dial::MatrixSetup;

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
