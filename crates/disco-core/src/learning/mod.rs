//! How agents learn: the trainer interface, its configuration, DQN's
//! mechanisms and the DIAL trainers.
//!
//! - [`task`]: `Task` (an environment with its message size and channel) and
//!   `Trainer` (one run), and the one training loop [`task::train_run`].
//! - [`config`]: every hyperparameter, declared once, and the checked config.
//! - [`dqn`]: TD losses, double-Q targets, prioritized replay, the target schedule.
//! - [`dial`]: DIAL on the Matrix games, the speaker-listener and the Switch Riddle.
//! - [`saved`]: the format and task tag every saved run starts with.

pub mod config;
pub mod dial;
pub mod dqn;
pub mod saved;
pub mod task;
