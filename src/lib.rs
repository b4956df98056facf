//! # disco: learned discrete communication between reinforcement-learning agents
//!
//! A reference implementation of Vanneste et al., "An Analysis of Discretization
//! Methods for Communication Learning with Multi-Agent Reinforcement Learning"
//! (ALA 2022). Agents learn to talk with DIAL: the receivers' Q-learning loss
//! sends its gradient back through a discretization unit into the senders'
//! message networks.
//!
//! The suite is built on the core crate `disco_core` (units, channels,
//! networks, environments, DQN, the DIAL trainers: no rerun, polars or
//! clap), whose folders it re-exports under its own name
//! (`dialbits::communication` is `disco_core::communication`). Data flows one
//! way, down this table: each folder uses only those below it.
//!
//! | folder | owns |
//! |---|---|
//! | [`cli`] | what every binary does: its entry point, the Matrix figures' shared run |
//! | [`sweeps`] | the sweep driver, the noise sweep, the search: what trains, records and summarises |
//! | [`reports`] | Table 4 and its statistics, the claims and their published run sets, the figures and plots, the response histograms, `evaluate`'s report |
//! | [`recording`] | Rerun recordings and their layout, result tables |
//! | [`experiments`] | the experiments as data (registry), sweeps' jobs and flags, finished runs on disk, saved runs, the map's settings |
//! | [`flags`] | the flags every binary shares: the trainer's, a Matrix game's, Rerun's |
//! | [`error`] | the typed errors (the core's, and polars' as a table error) |
//! | [`learning`] | (core) the `Task` / `Trainer` interface, the config, DQN, the DIAL trainers |
//! | [`environments`] | (core) the Matrix game, the speaker-listener, the Switch Riddle |
//! | [`communication`] | (core) the units, channels, message bits, gradient diagnostics, metrics |
//! | [`networks`] | (core) layers, networks, optimisers, kernels |
//! | [`schema`], [`rng`], [`io`] | (core) the result row, the seeded RNG, atomic writes |
//!
//! A new environment is one module with a [`learning::task::Task`] and a
//! [`learning::task::Trainer`] implementation and one
//! [`experiments::registry`] entry; every sweep, table, figure, resume,
//! shard and benchmark picks it up.

pub mod cli;
pub mod error;
pub mod experiments;
pub mod flags;
pub mod memory;
pub mod recording;
pub mod reports;
pub mod sweeps;

pub use error::{DiscoError, Result};

// The core's rooms, under the suite's name too: `dialbits::communication::units`
// is `disco_core::communication::units`.
pub use disco_core::{communication, environments, io, learning, networks, rng, schema};
