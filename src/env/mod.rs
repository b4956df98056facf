//! Environments, with a PettingZoo-style parallel API: `reset(seed)` gives every
//! agent's observation, `step(actions)` gives observations, rewards, terminations
//! and truncations per agent.

mod matrix;
mod speaker_listener;

pub use matrix::{MatrixGame, MatrixObs, MatrixStep, DIFFERENT, SAME};
pub use speaker_listener::{
    Integration, SpeakerListener, SpeakerListenerState, SpeakerListenerStep, EPISODE_STEPS, LANDMARK_COLORS,
    LISTENER_ACTIONS, LISTENER_OBS, SPEAKER_OBS,
};
