//! # disco: learned discrete communication between reinforcement-learning agents
//!
//! A reference implementation of Vanneste et al., "An Analysis of Discretization
//! Methods for Communication Learning with Multi-Agent Reinforcement Learning"
//! (ALA 2022). Agents learn to talk with DIAL: the receivers' Q-learning loss
//! sends its gradient back through a discretization unit into the senders'
//! message networks.
//!
//! The modules follow the paper's seams, data flowing one way through them:
//!
//! | module | owns |
//! |---|---|
//! | [`discretize`] | the five units (DRU, STE, GS, ST-DRU, ST-GS) and two baselines (no-comm, continuous): train forward, surrogate backward, eval forward |
//! | [`nn`] | linear layers, one-hot gathers, the two-input network (plain or dueling head) with caches reused between iterations, Adam, RMSprop and SGD, target updates, the element-wise SIMD kernels; [`nn::gemm`]: the product kernels (AVX-512, AVX2 + FMA, portable: the same bits); [`nn::recurrent`]: a GRU layer, a grouped batch norm and DIAL's recurrent Q-network, with backward through time |
//! | [`dqn`] | the training regimes' DQN mechanisms: TD losses, double-Q targets, prioritized replay, the target schedule |
//! | [`env`](mod@env) | the environments (`MatrixGame`, `SpeakerListener`, `SwitchRiddle`), PettingZoo-style parallel API |
//! | [`channel`] | what happens to a message between sender and receiver (identity, bit flips, cut) |
//! | [`task`] | the trainer interface (`Task`, `Trainer`) and the one training loop |
//! | [`dial`] | the DIAL trainers behind that interface: the Matrix, speaker-listener and Switch Riddle episode shapes over one message path |
//! | [`schema`] | the result row (`EvalPoint`) and its one column list (tables, records, entity paths) |
//! | [`config`] | every hyperparameter, declared once (doc, default, flag, check), and the checked config |
//! | [`registry`] | the experiments as data (the paper's four, DIAL's Switch Riddle): task, budget, Table 4 row, best return, the paper's words, own trainer defaults |
//! | [`search`] | the hyperparameter search: search spaces and their configs, rankings, Kendall's W |
//! | [`sweep`] | what a sweep is made of: its flags, jobs and seeds, the `Figure` it runs, a finished run, output paths |
//! | [`experiment`] | the sweep driver, in stages: plan, look up, train what is missing, commit, log, summarise |
//! | [`results`] | finished runs on disk: records, resume, shards |
//! | [`runlog`] | every Rerun entity path, the sweep's blueprint, notebook and logging |
//! | [`record`] | the Rerun recording: a file or live through Rerun's own options, its name and properties, the blueprint with view properties, timelines, helpers |
//! | [`metrics`] | communication metrics: message entropy, speaker consistency, causal influence |
//! | [`diagnostics`] | the gradient diagnostics: each unit's estimate against the exact gradient of its discrete objective (cosine, bias, variance) |
//! | [`tables`] | result tables on disk: the tidy frame, atomic CSV and JSON writes, checked reads |
//! | [`analysis`] | every summary of the tables (polars): Table 4, curves over seeds, IQM and bootstrap confidence intervals |
//! | [`noise`] | the noise-robustness sweep: channels, return and information against p, the BSC capacity |
//! | [`mechanism`] | Table 4's "why the units differ": the train/eval gap and the gradient diagnostics early and late |
//! | [`seeds`] | per-seed outcomes beside Table 4: working protocols with Wilson intervals, the probability of improvement, the marl-eval export |
//! | [`claims`] | the paper's eight claims and the authors' later finding, each judged by a written rule from the result tables, calibrated on controls ([`claims::controls`]) and reported with a bootstrap share |
//! | [`settings`] | the shared settings of the claims-by-setting map, and the rule that chose one of them |
//! | [`published`] | the run data behind every verdict as committed files (`analysis/runs/`): export, read back, import for a resume |
//! | [`findings`] | the README's result sentences, generated from Table 4 and the claims |
//! | [`figures`] | the figures' pictures, and figures made from other figures' results (Figs. 8 and 11) |
//! | [`plot`] | PNG figures (plotters) |
//! | [`response`] | the units' response histograms (Figs. 2-5) |
//! | [`saved`] | a saved run of any task, and where its final evaluation drew from |
//! | [`evaluate`](mod@evaluate) | what the `evaluate` binary reports and records of a saved run |
//! | [`rng`] | the one seeded RNG type and per-run seed derivation |
//! | [`cli`] | what every binary does before its work |
//! | [`error`] | the typed errors |
//!
//! A new environment is one module with a [`task::Task`] and a
//! [`task::Trainer`] implementation and one [`registry`] entry; every sweep,
//! table, figure, resume, shard and benchmark picks it up.

pub mod analysis;
pub mod channel;
pub mod claims;
pub mod cli;
pub mod config;
pub mod diagnostics;
pub mod dial;
pub mod discretize;
pub mod dqn;
pub mod env;
pub mod error;
pub mod evaluate;
pub mod experiment;
pub mod figures;
pub mod findings;
pub mod mechanism;
pub mod metrics;
pub mod nn;
pub mod noise;
pub mod plot;
pub mod published;
pub mod record;
pub mod registry;
pub mod response;
pub mod results;
pub mod rng;
pub mod runlog;
pub mod saved;
pub mod schema;
pub mod search;
pub mod seeds;
pub mod settings;
pub mod sweep;
pub mod tables;
pub mod task;

pub use error::{DiscoError, Result};
