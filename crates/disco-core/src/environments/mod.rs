//! Environments, with a PettingZoo-style parallel API: `reset(seed)` gives every
//! agent's observation, `step(actions)` gives observations, rewards, terminations
//! and truncations per agent.

mod matrix;
mod speaker_listener;
mod switch_riddle;

pub use matrix::{MatrixGame, MatrixObs, MatrixStep, DIFFERENT, SAME};
pub use speaker_listener::{
    Integration, SpeakerListener, SpeakerListenerState, SpeakerListenerStep, EPISODE_STEPS, LANDMARK_COLORS,
    LISTENER_ACTIONS, LISTENER_OBS, SPEAKER_OBS,
};
pub use switch_riddle::{
    all_visited_probability, exact_value, horizon, oracle_expectation, paper_protocol_n3, play_scripted,
    ScriptedPolicy, SwitchAction, SwitchObs, SwitchRiddle, SwitchStep,
};
