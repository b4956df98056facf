//! The MPE speaker-listener scenario (`simple_speaker_listener`), as the reference
//! code (OpenAI's MPE and PettingZoo) computes it; `tests/speaker_listener.rs`
//! replays recorded PettingZoo episodes against it.
//!
//! Two agents, three landmarks in the plane. The speaker (agent 0) does not move
//! and sees only the goal landmark's colour; the listener (agent 1) sees its own
//! velocity and each landmark's position relative to itself, and moves with one
//! of five discrete forces. Both get `-||p_listener - p_goal||^2` every step; an
//! episode is truncated after 25 steps. The message channel is DIAL's, not the
//! environment's: the listener's observation here is its first 8 numbers, and the
//! message reaches it through the trainer. The state is kept in f64, as the
//! reference (numpy) keeps it, so that trajectories agree to 1e-6 over an episode.

use rand::Rng as _;
use serde::{Deserialize, Serialize};

use crate::error::{DiscoError, Result};
use crate::rng::{rng_from_seed, Rng};

/// Landmark colours, in landmark order.
pub const LANDMARK_COLORS: [[f64; 3]; 3] = [[0.65, 0.15, 0.15], [0.15, 0.65, 0.15], [0.15, 0.15, 0.65]];
/// Episode length (PettingZoo's `max_cycles`).
pub const EPISODE_STEPS: usize = 25;
/// Width of the speaker's observation.
pub const SPEAKER_OBS: usize = 3;
/// Width of the listener's observation without the message.
pub const LISTENER_OBS: usize = 8;
/// The listener's actions: no-op, -x, +x, -y, +y.
pub const LISTENER_ACTIONS: usize = 5;

const DT: f64 = 0.1;
const DAMPING: f64 = 0.25;
const MASS: f64 = 1.0;
const SENSITIVITY: f64 = 5.0;

/// Which integration order (the reference changed it between versions).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integration {
    /// openai MPE and PettingZoo <= 1.22 (`_v3`): velocity first, then position.
    V3,
    /// PettingZoo >= 1.23 and mpe2 (`_v4`): position first, then velocity.
    V4,
}

crate::named::named!(Integration, "integration", [V3 => "v3", V4 => "v4"]);

/// The full state of the scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpeakerListenerState {
    /// The speaker's position (it never moves).
    pub speaker_pos: [f64; 2],
    /// The listener's position.
    pub listener_pos: [f64; 2],
    /// The listener's velocity.
    pub listener_vel: [f64; 2],
    /// Landmark positions.
    pub landmarks: [[f64; 2]; 3],
    /// The goal landmark's index.
    pub goal: usize,
    /// Steps taken in this episode.
    pub t: usize,
}

/// What `step` returns.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeakerListenerStep {
    /// The speaker's observation (goal colour).
    pub speaker_obs: [f64; SPEAKER_OBS],
    /// The listener's observation (velocity, relative landmark positions).
    pub listener_obs: [f64; LISTENER_OBS],
    /// Each agent's reward (the same for both).
    pub rewards: [f64; 2],
    /// Never terminates.
    pub terminations: [bool; 2],
    /// Truncated after 25 steps.
    pub truncations: [bool; 2],
}

/// The scenario.
#[derive(Debug, Clone)]
pub struct SpeakerListener {
    integration: Integration,
    state: SpeakerListenerState,
    rng: Rng,
}

impl SpeakerListener {
    /// A scenario with the given integration order.
    pub fn new(integration: Integration) -> Self {
        Self {
            integration,
            state: SpeakerListenerState {
                speaker_pos: [0.0; 2],
                listener_pos: [0.0; 2],
                listener_vel: [0.0; 2],
                landmarks: [[0.0; 2]; 3],
                goal: 0,
                t: 0,
            },
            rng: rng_from_seed(0),
        }
    }

    /// The state.
    pub fn state(&self) -> &SpeakerListenerState {
        &self.state
    }

    /// Sets the full state (tests, fixtures).
    pub fn set_state(&mut self, state: SpeakerListenerState) -> Result<()> {
        if state.goal >= 3 {
            return Err(DiscoError::invalid("goal", state.goal, "a landmark index in 0..3"));
        }
        self.state = state;
        Ok(())
    }

    /// Draws a fresh episode from `rng`: goal uniform, every position uniform in [-1, 1]^2.
    pub fn reset_with(&mut self, rng: &mut Rng) -> ([f64; SPEAKER_OBS], [f64; LISTENER_OBS]) {
        let mut p = || [rng.random_range(-1.0f64..1.0), rng.random_range(-1.0f64..1.0)];
        let speaker_pos = p();
        let listener_pos = p();
        let landmarks = [p(), p(), p()];
        self.state = SpeakerListenerState {
            speaker_pos,
            listener_pos,
            listener_vel: [0.0; 2],
            landmarks,
            goal: rng.random_range(0..3),
            t: 0,
        };
        self.observe()
    }

    /// PettingZoo-style reset from a seed.
    pub fn reset(&mut self, seed: u64) -> ([f64; SPEAKER_OBS], [f64; LISTENER_OBS]) {
        self.rng = rng_from_seed(seed);
        let mut rng = self.rng.clone();
        let obs = self.reset_with(&mut rng);
        self.rng = rng;
        obs
    }

    /// Both agents' observations of the current state.
    pub fn observe(&self) -> ([f64; SPEAKER_OBS], [f64; LISTENER_OBS]) {
        let s = &self.state;
        let mut l = [0.0; LISTENER_OBS];
        l[0] = s.listener_vel[0];
        l[1] = s.listener_vel[1];
        for (i, lm) in s.landmarks.iter().enumerate() {
            l[2 + 2 * i] = lm[0] - s.listener_pos[0];
            l[3 + 2 * i] = lm[1] - s.listener_pos[1];
        }
        (LANDMARK_COLORS[s.goal], l)
    }

    /// The reward of the current state: -||p_listener - p_goal||^2.
    pub fn reward(&self) -> f64 {
        let s = &self.state;
        let g = s.landmarks[s.goal];
        let dx = s.listener_pos[0] - g[0];
        let dy = s.listener_pos[1] - g[1];
        -(dx * dx + dy * dy)
    }

    /// The listener acts (the speaker's only action is its message, which is DIAL's).
    pub fn step(&mut self, listener_action: usize) -> Result<SpeakerListenerStep> {
        if listener_action >= LISTENER_ACTIONS {
            return Err(DiscoError::invalid(
                "action",
                listener_action,
                "listener actions are 0..5",
            ));
        }
        if self.state.t >= EPISODE_STEPS {
            return Err(DiscoError::invalid(
                "step",
                self.state.t,
                "the episode is over: reset first",
            ));
        }
        let mut u = [0.0f64; 2];
        match listener_action {
            1 => u[0] = -1.0,
            2 => u[0] = 1.0,
            3 => u[1] = -1.0,
            4 => u[1] = 1.0,
            _ => {}
        }
        let s = &mut self.state;
        for ((p, v), u) in s.listener_pos.iter_mut().zip(s.listener_vel.iter_mut()).zip(u) {
            let f = u * SENSITIVITY;
            match self.integration {
                Integration::V3 => {
                    *v *= 1.0 - DAMPING;
                    *v += (f / MASS) * DT;
                    *p += *v * DT;
                }
                Integration::V4 => {
                    *p += *v * DT;
                    *v *= 1.0 - DAMPING;
                    *v += (f / MASS) * DT;
                }
            }
        }
        s.t += 1;
        let truncated = s.t >= EPISODE_STEPS;
        let r = self.reward();
        let (speaker_obs, listener_obs) = self.observe();
        Ok(SpeakerListenerStep {
            speaker_obs,
            listener_obs,
            rewards: [r, r],
            terminations: [false; 2],
            truncations: [truncated; 2],
        })
    }
}
