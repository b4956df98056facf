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
//! | [`nn`] | linear layers, one-hot gathers, the two-input network, Adam and RMSprop, target updates |
//! | [`env`] | the environments (`MatrixGame`), PettingZoo-style parallel API |
//! | [`channel`] | what happens to a message between sender and receiver (identity, bit flips, cut) |
//! | [`dial`] | the DIAL trainer: one iteration, evaluation, a whole run |
//! | [`record`] | the Rerun recording: entity paths, timelines, helpers |
//! | [`metrics`] | communication metrics: message entropy, speaker consistency, causal influence |
//! | [`analysis`] | result tables, Table 4, IQM and bootstrap confidence intervals |
//! | [`results`] | finished runs on disk: records, resume, shards |
//! | [`experiment`] | runs in parallel, seeds, progress bars, output paths, figure pictures |
//! | [`figures`] | figures made from other figures' results (Figs. 8 and 11) |
//! | [`plot`] | PNG figures (plotters) |
//! | [`rng`] | the one seeded RNG type and per-run seed derivation |

pub mod analysis;
pub mod channel;
pub mod cli;
pub mod config;
pub mod dial;
pub mod discretize;
pub mod env;
pub mod error;
pub mod experiment;
pub mod figures;
pub mod metrics;
pub mod nn;
pub mod plot;
pub mod presets;
pub mod record;
pub mod response;
pub mod results;
pub mod rng;

pub use error::{DiscoError, Result};
