//! Environments, with a PettingZoo-style parallel API: `reset(seed)` gives every
//! agent's observation, `step(actions)` gives observations, rewards, terminations
//! and truncations per agent.

mod matrix;

pub use matrix::{MatrixGame, MatrixObs, MatrixStep, DIFFERENT, SAME};
