//! The DIAL trainer (Foerster et al. 2016, with the paper's split A-Net / C-Net).
//!
//! Data flows one way: observation -> C-Net -> logits x -> discretization unit
//! -> messages m -> channel -> every other agent's A-Net (own observation plus
//! received messages) -> Q-values. The receivers' TD loss flows back the same
//! way: A-Net -> dL/dm' -> channel backward -> unit backward (the surrogate) ->
//! the senders' C-Net. Without that inter-agent gradient the C-Net learns nothing.

mod agent;
mod matrix;
pub mod rial;
mod speaker_listener;
mod switch_riddle;

pub use agent::{amplitude, greedy, send_backward, send_train, update, Learner, MessageCache};
pub use matrix::{MatrixSetup, MatrixTrainer, Played, SavedMatrixRun};
pub use speaker_listener::{SavedSlRun, SlEvalOutcome, SlSetup, SlTrainer};
pub use switch_riddle::{
    agreement, decisions, dial_switch_defaults, normalised, table_key, table_row, Agreement, Decision, SavedSwitchRun,
    SwitchPlayed, SwitchSetup, SwitchTrainer, EMPTY_MESSAGE, GRU_LAYERS,
};
