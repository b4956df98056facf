//! # disco-core: the parts of learned discrete communication
//!
//! The core of disco, a reference implementation of
//! Vanneste et al., "An Analysis of Discretization Methods for Communication
//! Learning with Multi-Agent Reinforcement Learning" (ALA 2022): the five
//! discretization units, the channels between agents, the networks and their
//! optimisers, the environments, DQN and the DIAL trainers. It depends on
//! ndarray, rand, serde and thiserror only: no recording, table or plotting
//! library. The `disco` suite crate builds its figures, sweeps, Rerun
//! recordings and claims on top of it.
//!
//! | folder | owns |
//! |---|---|
//! | [`communication`] | what a message is and what happens to it: the units ([`communication::units`]), the channels, the exact-gradient diagnostics, the communication metrics, message bits |
//! | [`networks`] | layers, the two-input Q-network, the recurrent Q-network, optimisers, the product and element-wise kernels |
//! | [`environments`] | the Matrix game, the speaker-listener, the Switch Riddle, PettingZoo-style parallel API |
//! | [`learning`] | the trainer interface ([`learning::task`]), every hyperparameter ([`learning::config`]), DQN's mechanisms, the DIAL trainers ([`learning::dial`]) |
//! | [`schema`] | the result row (`EvalPoint`) and its one column list |
//! | [`rng`] | the one seeded RNG type and per-run seed derivation |
//! | [`io`] | whole-or-absent file writes |
//! | [`error`] | the typed errors |
//!
//! Data flows one way: `communication` and `networks` know nothing of the
//! environments; `environments` nothing of learning; `learning` brings them
//! together.
//!
//! A training run in a few lines: the Complex Matrix game (3 agents, 3
//! numbers, 2 bits) with the straight-through estimator, evaluated every 100
//! iterations.
//!
//! ```
//! use disco_core::communication::{channel::Channel, units::UnitKind};
//! use disco_core::learning::config::TrainConfig;
//! use disco_core::learning::dial::MatrixSetup;
//! use disco_core::learning::task::train_run;
//!
//! let game = MatrixSetup { agents: 3, numbers: 3, bits: 2, channel: Channel::Identity };
//! let cfg = TrainConfig { iterations: 300, ..TrainConfig::default() }.checked()?;
//! let run = train_run(&game, &cfg, UnitKind::Ste, 7, 5e-5, |point, _| {
//!     println!("iteration {}: return {:.2}", point.iteration, point.eval_return);
//!     Ok(())
//! })?;
//! assert_eq!(run.points.len(), 3);
//! assert!(run.points[2].eval_return <= 5.0);
//! # Ok::<(), disco_core::DiscoError>(())
//! ```

pub mod communication;
pub mod environments;
pub mod error;
pub mod io;
pub mod learning;
mod named;
pub mod networks;
pub mod rng;
pub mod schema;

pub use error::{DiscoError, Result};
