//! The paper's experiments, as data: one [`Experiment`] variant each, and
//! one [`Entry`] carrying everything the suite knows of it: its figure
//! binary, title and the paper's words, its task (environment, message size,
//! channel), budget and evaluation protocol, the paper's Table 4 row and the
//! best return that normalises its scores. The paper's words and readings of
//! the figures that are not experiments of their own live here too: the
//! response histograms (Figs. 2-5), the amplitude (Fig. 8) and the protocols
//! (Fig. 11), so every fact taken from the paper is in this one file.
//!
//! Budgets are read off the paper's figures (the text gives none); the quick
//! budgets are ours, for a look in about a minute. Every binary, `reproduce`,
//! Table 4 and Fig. 11 ask this module, so one experiment has one definition.
//! A new experiment is one variant, one entry and (for a new environment) one
//! [`Task`] implementation.

use std::sync::Arc;

use crate::communication::channel::Channel;
use crate::communication::units::UnitKind;
use crate::environments::Integration;
use crate::error::Result;
use crate::experiments::sweep::{job_seed, Figure, SweepArgs};
use crate::flags::TrainArgs;
use crate::learning::config::TrainConfig;
use crate::learning::dial::{dial_switch_defaults, MatrixSetup, SlSetup, SwitchSetup};
use crate::learning::task::Task;

/// The Simple Matrix game (Fig. 6): N = 3, M = 4, 2 bits.
pub const SIMPLE_MATRIX: MatrixSetup = MatrixSetup {
    agents: 3,
    numbers: 4,
    bits: 2,
    channel: Channel::Identity,
};

/// The Complex Matrix game (Figs. 7, 8): N = 5, M = 256, 8 bits.
pub const COMPLEX_MATRIX: MatrixSetup = MatrixSetup {
    agents: 5,
    numbers: 256,
    bits: 8,
    channel: Channel::Identity,
};

/// The error-correction game (Figs. 10, 11): N = 10, M = 2, 3 bits, each copy
/// corrupted with probability 1/2 by one flipped bit.
pub const ERROR_CORRECTION: MatrixSetup = MatrixSetup {
    agents: 10,
    numbers: 2,
    bits: 3,
    channel: Channel::BitFlip { p: 0.5, k: 1 },
};

/// The speaker-listener scenario (Fig. 9): 3 bits, a perfect channel, v3 physics.
pub const SPEAKER_LISTENER: SlSetup = SlSetup {
    bits: 3,
    channel: Channel::Identity,
    integration: Integration::V3,
};

/// DIAL's Switch Riddle with 3 prisoners (Foerster et al. 2016; 6 days).
pub const SWITCH_RIDDLE_3: SwitchSetup = SwitchSetup {
    agents: 3,
    bits: 1,
    channel: Channel::Identity,
};

/// DIAL's Switch Riddle with 4 prisoners (10 days).
pub const SWITCH_RIDDLE_4: SwitchSetup = SwitchSetup {
    agents: 4,
    bits: 1,
    channel: Channel::Identity,
};

/// The paper's experiments, by the names of the result tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, clap::ValueEnum, serde::Serialize)]
pub enum Experiment {
    /// Fig. 6: N = 3, M = 4, 2 bits
    #[value(name = "simple_matrix")]
    SimpleMatrix,
    /// Figs. 7 and 8: N = 5, M = 256, 8 bits
    #[value(name = "complex_matrix")]
    ComplexMatrix,
    /// Fig. 9: MPE speaker-listener, 3 bits
    #[value(name = "speaker_listener")]
    SpeakerListener,
    /// Figs. 10 and 11: N = 10, M = 2, 3 bits over a bit-flipping channel
    #[value(name = "error_correction")]
    ErrorCorrection,
    /// DIAL's benchmark (Foerster et al. 2016): the Switch Riddle, 3 prisoners
    #[value(name = "switch_riddle")]
    SwitchRiddle,
    /// The Switch Riddle with 4 prisoners
    #[value(name = "switch_riddle_4")]
    SwitchRiddle4,
}

/// Everything the suite knows of one experiment.
#[derive(Debug)]
pub struct Entry {
    /// Experiment name in tables (`complex_matrix`).
    pub name: &'static str,
    /// The figure binary that runs it (`fig7_complex_matrix`).
    pub binary: &'static str,
    /// The figure's title (notebook pages, pictures).
    pub title: &'static str,
    /// The paper's description of the figure.
    pub paper_words: &'static str,
    /// The paper's Table 4 row: (mean, std) per unit, in [`UnitKind::PAPER`]
    /// order (none for an experiment the paper did not run).
    pub paper_table4: Option<[(f64, f64); 5]>,
    /// The experiment's own trainer defaults, set after the regime's and
    /// before the user's flags (the Switch Riddle's are DIAL's; none: ours).
    pub defaults: Option<fn(&mut TrainConfig)>,
    /// The best return, the top of the normalised score: the game's maximum
    /// (N agents all right) for the Matrix games; for the speaker-listener a
    /// scripted goal-seeking listener on our environment (-12.29,
    /// `tests/speaker_listener.rs`; the reference scores -12).
    pub best_return: f64,
    /// The best return is an oracle's (the Switch Riddle's normalised 1: the
    /// return of a team that knows when everyone has been in), so the
    /// findings say how far each unit gets towards it and which reach it.
    pub best_is_oracle: bool,
    /// Training iterations (read off the paper's figure).
    pub iterations: usize,
    /// Evaluation every this many iterations (the shared default when `None`).
    pub eval_every: Option<usize>,
    /// Episodes per evaluation (the shared default when `None`).
    pub eval_episodes: Option<usize>,
    /// `--quick` iterations.
    pub quick_iterations: usize,
    /// `--quick` seeds per unit (at most).
    pub quick_seeds: usize,
    /// Evaluation episodes over which the final protocol is counted.
    pub protocol_episodes: usize,
}

const ENTRIES: [Entry; 6] = [
    Entry {
        name: "simple_matrix",
        binary: "fig6_simple_matrix",
        title: "Figure 6: DIAL on the Simple Matrix game",
        paper_words: "This figure shows the evolution of the mean return during training. We see that only the Straight Through Estimator method is able to achieve the maximum reward of 3 after 70k training iterations. The Discretize Regularize Unit, Straight Through Discretize Regularize Unit and the Straight Through Gumbel Softmax reach a reward of 2.9 after 40k training iterations. The Gumbel Softmax achieves the worst results. It reaches a reward of 2.7 after 20k training iterations.",
        paper_table4: Some([(2.924, 0.152), (2.999, 0.005), (2.685, 0.275), (2.944, 0.112), (2.906, 0.123)]),
        defaults: None,
        best_return: 3.0,
        best_is_oracle: false,
        iterations: 80_000,
        eval_every: None,
        eval_episodes: None,
        quick_iterations: 20_000,
        quick_seeds: 2,
        protocol_episodes: 2_000,
    },
    Entry {
        name: "complex_matrix",
        binary: "fig7_complex_matrix",
        title: "Figure 7: DIAL on the Complex Matrix game",
        paper_words: "This figure shows the evolution of the mean return during training. We see that only the Straight Through Estimator method is able to achieve the maximum reward of 5 after 5k training iterations. The Discretize Regularize Unit, the Gumbel Softmax, the Straight Through Discretize Regularize Unit and the Straight Through Gumbel Softmax achieve a reward around 2.5 until they start improving after 15k training iterations. They reach a reward of 4.6 after 80k training iterations.",
        paper_table4: Some([(4.600, 0.118), (4.972, 0.018), (4.588, 0.048), (4.672, 0.134), (4.764, 0.047)]),
        defaults: None,
        best_return: 5.0,
        best_is_oracle: false,
        iterations: 100_000,
        eval_every: None,
        eval_episodes: None,
        quick_iterations: 20_000,
        quick_seeds: 2,
        protocol_episodes: 2_000,
    },
    Entry {
        name: "speaker_listener",
        binary: "fig9_speaker_listener",
        title: "Figure 9: DIAL on the speaker-listener scenario",
        paper_words: "This figure shows the evolution of the mean return during training. We see that all of the methods reach a first plateau at a return of -40 after 1k training iterations. Afterwards the curve of the Gumbel Softmax keeps rising until reaching a return of -20 after 17.5k training iterations. The other methods remain at a return of -40 until 11k training iterations have been done. Then the curves of the Discretize Regularize Unit, the Straight Through Discretize Regularize Unit and the Straight Through Gumbel Softmax start rising as well. The Discretize Regularize Unit and the Straight Through Gumbel Softmax manage to reach a return of -25 after 17.5k training iterations. The Discretize Regularize Unit reaches a return of -27 and the Straight Through Estimator reaches a return of -30.",
        paper_table4: Some([
            (-22.330, 4.514),
            (-32.224, 6.833),
            (-21.533, 4.758),
            (-29.966, 9.430),
            (-24.211, 5.177),
        ]),
        defaults: None,
        best_return: -12.29,
        best_is_oracle: false,
        iterations: 20_000,
        eval_every: Some(50),
        eval_episodes: Some(10),
        quick_iterations: 10_000,
        quick_seeds: 2,
        protocol_episodes: 100,
    },
    Entry {
        name: "error_correction",
        binary: "fig10_error_correction",
        title: "Figure 10: error correction over a noisy channel",
        paper_words: "This figure shows the evolution of the mean return during training. We see that only the Straight Through Estimator method is unable to learn in this environment. The Straight Through Estimator achieves a reward of 5 with peaks of 6.5. The other methods are able to reach a reward close to the maximum reward of 10. They reach their maximum return after 40k training iterations.",
        paper_table4: Some([(9.904, 0.051), (5.140, 0.413), (9.892, 0.051), (9.906, 0.048), (9.842, 0.059)]),
        defaults: None,
        best_return: 10.0,
        best_is_oracle: false,
        iterations: 50_000,
        eval_every: None,
        eval_episodes: None,
        quick_iterations: 10_000,
        quick_seeds: 2,
        protocol_episodes: 2_000,
    },
    Entry {
        name: "switch_riddle",
        binary: "switch_riddle",
        title: "The Switch Riddle (DIAL's benchmark), 3 prisoners",
        paper_words: SWITCH_PAPER_WORDS,
        paper_table4: None,
        defaults: Some(dial_switch_defaults),
        best_return: 1.0,
        best_is_oracle: true,
        iterations: 5_000,
        eval_every: Some(10),
        eval_episodes: Some(32),
        quick_iterations: 1_000,
        quick_seeds: 2,
        protocol_episodes: 2_000,
    },
    Entry {
        name: "switch_riddle_4",
        binary: "switch_riddle_4",
        title: "The Switch Riddle (DIAL's benchmark), 4 prisoners",
        paper_words: SWITCH_PAPER_WORDS,
        paper_table4: None,
        defaults: Some(dial_switch_defaults),
        best_return: 1.0,
        best_is_oracle: true,
        iterations: 40_000,
        eval_every: Some(50),
        eval_episodes: Some(32),
        quick_iterations: 2_000,
        quick_seeds: 2,
        protocol_episodes: 2_000,
    },
];

/// What the Switch Riddle's figure quotes: DIAL's paper (Foerster et al. 2016),
/// its results in our words, and what its PyTorch port reaches.
pub const SWITCH_PAPER_WORDS: &str = "Foerster et al. (2016), Learning to Communicate with Deep Multi-Agent Reinforcement Learning, in our words: for n = 3 all four communicating variants (DIAL, DIAL-NS, RIAL, RIAL-NS) reach the optimum, a normalised score of 1 (the oracle), within 5k epochs of 32 parallel episodes, and DIAL with parameter sharing gets there fastest. For n = 4, DIAL with parameter sharing is best, and RIAL without parameter sharing fails to beat NoComm. The PyTorch port's DIAL (n = 3, 20 runs): about 0.9 by 300 iterations, 0.99 by 800, 1.0 from about 1,200. Without communication about 0.71-0.73 normalised is reachable.";

impl Experiment {
    /// The experiments of the paper's Table 4, in its order: what `reproduce`
    /// runs by default and what the claims are judged on.
    pub const PAPER: [Experiment; 4] = [
        Experiment::SimpleMatrix,
        Experiment::ComplexMatrix,
        Experiment::SpeakerListener,
        Experiment::ErrorCorrection,
    ];

    /// Every experiment: the paper's, then DIAL's Switch Riddle (n = 3, 4).
    pub const ALL: [Experiment; 6] = [
        Experiment::SimpleMatrix,
        Experiment::ComplexMatrix,
        Experiment::SpeakerListener,
        Experiment::ErrorCorrection,
        Experiment::SwitchRiddle,
        Experiment::SwitchRiddle4,
    ];

    /// What the suite knows of this experiment.
    pub fn entry(self) -> &'static Entry {
        &ENTRIES[self as usize]
    }

    /// The experiment of a table name (`complex_matrix`); `None` for another
    /// experiment (a researcher's own task has no paper facts).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|e| e.entry().name == name)
    }

    /// The paper's task of this experiment.
    pub fn task(self) -> Arc<dyn Task> {
        match self {
            Experiment::SimpleMatrix => Arc::new(SIMPLE_MATRIX),
            Experiment::ComplexMatrix => Arc::new(COMPLEX_MATRIX),
            Experiment::SpeakerListener => Arc::new(SPEAKER_LISTENER),
            Experiment::ErrorCorrection => Arc::new(ERROR_CORRECTION),
            Experiment::SwitchRiddle => Arc::new(SWITCH_RIDDLE_3),
            Experiment::SwitchRiddle4 => Arc::new(SWITCH_RIDDLE_4),
        }
    }

    /// The paper's Table 4 cell of a unit (none for the baselines).
    pub fn paper_cell(self, unit: UnitKind) -> Option<(f64, f64)> {
        let i = UnitKind::PAPER.iter().position(|&u| u == unit)?;
        Some(self.entry().paper_table4?[i])
    }

    /// This experiment's trainer config: the shared defaults with its budget and
    /// evaluation protocol, `--regime`'s defaults, the experiment's own
    /// defaults, `--quick`'s smaller budget (which also caps the seeds per
    /// unit), then the user's other flags, in that order. Not yet checked.
    pub fn train_config(self, sweep: &mut SweepArgs, flags: &TrainArgs) -> TrainConfig {
        let e = self.entry();
        let d = TrainConfig::default();
        let mut train = TrainConfig {
            iterations: e.iterations,
            eval_every: e.eval_every.unwrap_or(d.eval_every),
            eval_episodes: e.eval_episodes.unwrap_or(d.eval_episodes),
            ..d
        };
        if let Some(r) = flags.regime {
            train.set_regime(r);
        }
        if let Some(own) = e.defaults {
            own(&mut train);
        }
        if sweep.quick {
            train.iterations = e.quick_iterations;
            sweep.seeds = sweep.seeds.min(e.quick_seeds);
        }
        flags.apply_values(&mut train);
        train
    }

    /// The figure of this experiment on `task` (the paper's, or one changed by
    /// a binary's flags), with its config resolved and checked.
    pub fn figure(self, task: Arc<dyn Task>, sweep: &mut SweepArgs, flags: &TrainArgs) -> Result<Figure> {
        flags.check_units(&sweep.units)?;
        let train = self.train_config(sweep, flags);
        self.figure_with(task, train)
    }

    /// The figure of this experiment on `task` with a resolved config (a
    /// search's config), checked.
    pub fn figure_with(self, task: Arc<dyn Task>, train: TrainConfig) -> Result<Figure> {
        let e = self.entry();
        Figure::new(
            e.binary,
            e.name,
            (e.title, e.paper_words),
            task,
            train,
            e.protocol_episodes,
        )
    }

    /// The seed of run `seed_index` of `unit` in this experiment's sweep from
    /// `base_seed` (what a figure made from another's runs, Fig. 11, asks).
    pub fn run_seed(self, base_seed: u64, unit: UnitKind, seed_index: usize) -> u64 {
        job_seed(self.entry().name, base_seed, unit, seed_index)
    }
}

/// The paper's description of Figure 8.
pub const FIG8_PAPER_WORDS: &str = "This figure shows the evolution of the communication amplitude through training. We see that the curve of the Straight Through Estimator rises slowly throughout training, reaching a maximum value of around 0.4. The curves of the other methods starts rising quickly at around 15k training iterations. The Discretize Regularize Unit and the Gumbel Softmax reach a maximum value of around 1.8. The Discretize Regularize Unit adapted with a Straight Through Estimator and the Gumbel Softmax Straight Through Estimator reach a maximum value of around 2.1.";

/// The paper's reading of each of its units' amplitude in Fig. 8 (claim 4).
pub const FIG8_PAPER_READINGS: [(UnitKind, &str); 5] = [
    (UnitKind::Dru, "approaches 1.8"),
    (UnitKind::Ste, "below 0.5 (max about 0.4)"),
    (UnitKind::Gs, "approaches 1.8"),
    (UnitKind::StDru, "exceeds 2.0 (about 2.1)"),
    (UnitKind::StGs, "exceeds 2.0 (about 2.1)"),
];

/// The paper's reading of a unit's amplitude (claim 4); a unit the paper
/// did not run says so.
pub fn fig8_paper_reading(u: UnitKind) -> &'static str {
    match FIG8_PAPER_READINGS.iter().find(|(k, _)| *k == u) {
        Some((_, reading)) => reading,
        None if u.is_baseline() => "– (baseline, not in the paper)",
        None => "– (not in the paper)",
    }
}

/// The paper's description of Figure 11.
pub const FIG11_PAPER_WORDS: &str = "This figure shows the communication protocol for each of the discretization methods before and after errors are introduced. For the Straight Through Estimator we see that for both possible input numbers the same message is generated. The Gumbel Softmax and the Straight Through Gumbel Softmax show a communication protocol where in almost all cases the same input is mapped on the same message. For the Gumbel Softmax 1% of the inputs are mapped on different output messages. This causes an overlap between the messages for both input numbers after introducing errors in 0.5% of the cases. The remaining cases result in an output message that is completely distinguishable from the other input number before and after introducing errors. For the Straight Through Gumbel Softmax 0.5% of the input numbers are mapped onto different numbers. This causes an overlap between the messages for both input numbers after introducing errors in 0.3% of the cases. The remaining cases result in an output message that is completely distinguishable from the other input number before and after introducing errors. The Discretize Regularize Unit and the Discretize Regularize Unit adapted with a Straight Through Estimator produce an communication protocol that always maps the same input number on the same message. After introducing errors, we see that the output messages do not show any overlap between the two possible input messages.";

/// Everything one response figure needs to say about itself.
#[derive(Debug, Clone, Copy)]
pub struct ResponseFigure {
    /// Binary name, for file names.
    pub binary: &'static str,
    /// The unit.
    pub unit: UnitKind,
    /// Title.
    pub title: &'static str,
    /// The paper's description of the figure (empty for STE, which it does not plot).
    pub paper_words: &'static str,
}

/// The paper's four response figures (Figs. 2-5), in order.
pub fn response_figures() -> [ResponseFigure; 4] {
    [FIG2, FIG3, FIG4, FIG5]
}

/// Paper Figure 2.
pub const FIG2: ResponseFigure = ResponseFigure {
    binary: "fig2_dru_response",
    unit: UnitKind::Dru,
    title: "Figure 2: response histograms of the DRU",
    paper_words: "The figure shows four histograms. On each histogram, we see the output of the Discretize Regularize Unit for 10000 times a positive input and 10000 times a negative input. On the left we see the output when the Discretize Regularize Unit is in training mode and on the right we see the output when the Discretize Regularize Unit is in evaluation mode. The top left histogram shows the outputs of the Discretize Regularize Unit in train mode for an input of plus and minus 0.1. We see that the outputs for the positive and negative input overlaps a lot. We see that a little over 25% of the outputs of both the positive and negative inputs results in an output of 0 and 1. The other inputs are resulting in outputs between 0 and 1 with almost the same number of cases for each output value but slightly more cases towards 0 and 1. On the histogram on the bottom left we see the outputs of the Discretize Regularize Unit for an input of plus and minus 2.0. We see that there is a lot less overlap between the positive and negative input. Around 60% of the cases of the negative input results in an output of 0 and around 60% of the cases of the positive input results in an output of 1. The remaining cases result in an output between 0 and 1 with the outputs of the positive and negative input still overlapping. On the top and bottom right histograms we see the output of the Discretize Regularize Unit in evaluation mode for an input of plus and minus 0.1 and plus or minus 2.0 respectively. Here, we see that all of the negative inputs result in an output of 0 and all of the positive outputs result in an output of 1.",
};

/// Paper Figure 3.
pub const FIG3: ResponseFigure = ResponseFigure {
    binary: "fig3_gs_response",
    unit: UnitKind::Gs,
    title: "Figure 3: response histograms of the Gumbel-Softmax",
    paper_words: "The figure shows four histograms. On each histogram, we see the output of the Gumbel Softmax for 10000 times a positive input and 10000 times a negative input. On the left we see the output when the Gumbel Softmax is in training mode and on the right we see the output when the Gumbel Softmax is in evaluation mode. The top left histogram shows the outputs of the Gumbel Softmax in train mode for an input of plus and minus 0.1. We see that the outputs for both the positive and negative inputs are uniformly distributed between 0 and 1. On the histogram on the bottom left we see the outputs of the Gumbel Softmax for an input of plus and minus 2.0. We see that for the negative inputs a little less than 50% of the inputs results in an output of 0. The remaining inputs have fewer cases the more the output approaches 1. For the positive inputs we see the same but mirrored around 0.5. A little less than 50% of the cases results in an output of 1 with the remaining cases resulting in an output between 0 and 1. The amount of cases decreases towards a value of 0. On the top and bottom right histograms we see the output of the Gumbel Softmax in evaluation mode. The top histogram shows the outputs for an input of plus or minus 0.1. We see that approximately 50% of both the positive and negative inputs results in an output of 0 and the other 50% results in an output of 1. In the bottom histogram we see the outputs for an input of plus or minus 2.0. We see that over 80% of the negative inputs results in an output of 0, the remaining cases resulting in an output of 1. For the positive inputs we see that over 80% of inputs results in an output of 1, the remaining cases resulting in an output of 0.",
};

/// Paper Figure 4.
pub const FIG4: ResponseFigure = ResponseFigure {
    binary: "fig4_st_dru_response",
    unit: UnitKind::StDru,
    title: "Figure 4: response histograms of the straight-through DRU",
    paper_words: "The figure shows four histograms. On each histogram, we see the output of the Discretize Regularize Unit adapted with a Straight Through Estimator for 10000 times a positive input and 10000 times a negative input. On the left we see the output when the Discretize Regularize Unit adapted with a Straight Through Estimator is in training mode and on the right we see the output when the Discretize Regularize Unit adapted with a Straight Through Estimator is in evaluation mode. The top left histogram shows the outputs of the Discretize Regularize Unit adapted with a Straight Through Estimator in train mode for an input of plus and minus 0.1. We see that around 50% of both the negative and positive input values results in an output of 0 and the remaining cases result in an output of 1. On the bottom left histogram we see the outputs for an input of plus and minus 2.0. Here, around 80% of the negative inputs result in an output of 0, the remaining cases resulting in an output of 1. Similarly, around 80% of the positive inputs result in an output of 1, the remaining cases resulting in an output of 0. On the right two histograms we see the output when the Discretize Regularize Unit adapted with a Straight Through Estimator is in evaluation mode. For both the input of 0.1 and the input of 2.0 we see that all of the negative inputs result in an output of 0 and all of the positive inputs result in an output of 1.",
};

/// Paper Figure 5.
pub const FIG5: ResponseFigure = ResponseFigure {
    binary: "fig5_st_gs_response",
    unit: UnitKind::StGs,
    title: "Figure 5: response histograms of the straight-through Gumbel-Softmax",
    paper_words: "The figure shows four histograms. On each histogram, we see the output of the Gumbel Softmax adapted with a Straight Through Estimator for 10000 times a positive input and 10000 times a negative input. On the left we see the output when the Gumbel Softmax adapted with a Straight Through Estimator is in training mode and on the right we see the output when the Gumbel Softmax adapted with a Straight Through Estimator is in evaluation mode. The top left histogram shows the outputs of the Gumbel Softmax adapted with a Straight Through Estimator in train mode for an input of plus and minus 0.1. We see that around 50% of both the negative and positive input values results in an output of 0 and the remaining cases result in an output of 1. On the bottom left histogram we see the outputs for an input of plus and minus 2.0. Here, around 85% of the negative inputs result in an output of 0, the remaining cases resulting in an output of 1. Similarly, around 85% of the positive inputs result in an output of 1, the remaining cases resulting in an output of 0. On the right two histograms we see the output when the Gumbel Softmax adapted with a Straight Through Estimator is in evaluation mode. For both the input of 0.1 and the input of 2.0 we see the same results as for the Gumbel Softmax adapted with a Straight Through Estimator in train mode.",
};

/// The paper's Table 4 cell of an experiment and unit by their table names.
pub fn paper_cell(experiment: &str, unit: &str) -> Option<(f64, f64)> {
    let u = UnitKind::from_name(unit).ok()?;
    Experiment::from_name(experiment)?.paper_cell(u)
}

/// The best return of an experiment by its table name ([`Entry::best_return`]).
pub fn best_return(experiment: &str) -> Option<f64> {
    Experiment::from_name(experiment).map(|e| e.entry().best_return)
}

/// Where an experiment sorts in tables: the paper's order, then others.
pub fn table_rank(experiment: &str) -> usize {
    Experiment::from_name(experiment).map_or(Experiment::ALL.len(), |e| e as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::dqn::Regime;
    use crate::networks::{ClipMode, OptimizerKind};

    #[test]
    fn every_entry_is_found_by_its_name_and_its_facts_are_the_papers() {
        for e in Experiment::ALL {
            assert_eq!(Experiment::from_name(e.entry().name), Some(e));
            assert!(e.task().check().is_ok(), "{e:?}");
        }
        assert_eq!(paper_cell("complex_matrix", "ste"), Some((4.972, 0.018)));
        assert_eq!(paper_cell("error_correction", "st-gs"), Some((9.842, 0.059)));
        assert_eq!(paper_cell("error_correction", "no-comm"), None);
        assert_eq!(paper_cell("toy", "ste"), None);
        assert_eq!(best_return("speaker_listener"), Some(-12.29));
        assert_eq!(table_rank("error_correction"), 3);
        assert_eq!(table_rank("switch_riddle"), 4);
        assert_eq!(table_rank("toy"), 6);
        assert_eq!(paper_cell("switch_riddle", "dru"), None);
        assert_eq!(best_return("switch_riddle_4"), Some(1.0));
    }

    /// The Switch Riddle's own defaults (DIAL's) come after the regime's and
    /// before every flag: `--regime dial` keeps them, a flag overrides one.
    #[test]
    fn the_switch_riddle_trains_with_dials_settings_unless_told_otherwise() {
        let mut sweep = SweepArgs::defaults(std::path::Path::new("/tmp/unused"));
        let flags = TrainArgs {
            regime: Some(Regime::Dial),
            lr: Some(1e-3),
            ..TrainArgs::default()
        };
        let t = Experiment::SwitchRiddle.train_config(&mut sweep, &flags);
        assert_eq!(
            (t.optimizer, t.clip, t.gamma, t.a_hidden),
            (OptimizerKind::Rmsprop, ClipMode::Value, 1.0, 128)
        );
        assert_eq!(
            (t.epsilon(1), t.epsilon(4_000), t.target_update_every),
            (0.05, 0.05, 100)
        );
        assert_eq!(
            (t.lr, t.iterations, t.eval_every, t.eval_episodes),
            (1e-3, 5_000, 10, 32)
        );
        let m = Experiment::ComplexMatrix.train_config(&mut sweep, &TrainArgs::default());
        assert_eq!((m.optimizer, m.clip), (OptimizerKind::Adam, ClipMode::Norm));
        let rllib = TrainArgs {
            regime: Some(Regime::Rllib),
            ..TrainArgs::default()
        };
        let bad = Experiment::SwitchRiddle.figure(Experiment::SwitchRiddle.task(), &mut sweep, &rllib);
        assert!(bad.unwrap_err().to_string().contains("regime"));
    }

    #[test]
    fn quick_caps_seeds_and_flags_come_last() {
        let mut sweep = SweepArgs::defaults(std::path::Path::new("/tmp/unused"));
        sweep.quick = true;
        let flags = TrainArgs {
            iterations: Some(123),
            ..TrainArgs::default()
        };
        let t = Experiment::SpeakerListener.train_config(&mut sweep, &flags);
        assert_eq!((t.iterations, t.eval_every, t.eval_episodes), (123, 50, 10));
        assert_eq!(sweep.seeds, 2);
    }
}
